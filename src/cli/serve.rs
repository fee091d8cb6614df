//! `ztmesh serve`: flags and an optional TOML file into a [`ztmesh::daemon::ServeConfig`], then
//! the daemon on a tokio runtime until SIGINT or SIGTERM has drained it.

use super::codec_args::{DisplaceArg, FrameArg, ProfileArg};
use clap::Args;
use std::path::PathBuf;
use ztmesh::{Error, Result};

/// The longest `--segment-seconds` accepted (about 115 days).
const MAX_SEGMENT_SECONDS: f64 = 1e7;
/// The largest `--keep-mib` (1 PiB): MiB to bytes must not overflow.
const MAX_KEEP_MIB: u64 = 1 << 30;

#[derive(Args)]
pub struct ServeArgs {
    /// Watch this directory for numbered frame files (OBJ, PLY, GLB).
    #[arg(long)]
    watch: Option<PathBuf>,
    /// Accept length-prefixed frames (4-byte big-endian length, then a mesh file) on this address. A connection that opens with the 4 bytes ZTR1 gets a receipt line per frame: `stored N SEGMENT INDEX` once it is in a closed segment, or `rejected N REASON`
    #[arg(long)]
    tcp: Option<std::net::SocketAddr>,
    /// Read length-prefixed frames from stdin.
    #[arg(long)]
    stdin: bool,
    /// Where rolling .ztm segments are written (required, here or in --config).
    #[arg(long)]
    out: Option<PathBuf>,
    /// HTTP address for /live, /segments and /metrics (port 0 picks one).
    #[arg(long, default_value = "127.0.0.1:8930")]
    listen: std::net::SocketAddr,
    /// Close a segment after this many frames.
    #[arg(long, default_value_t = 300)]
    segment_frames: u32,
    /// Close a segment after this many seconds.
    #[arg(long)]
    segment_seconds: Option<f64>,
    /// Keep only the newest N closed segments in --out (an earlier run's count too), deleting
    /// the oldest after each close (default: keep all).
    #[arg(long)]
    keep_segments: Option<u32>,
    /// Keep at most this many MiB of closed segments in --out, deleting the oldest after each
    /// close; the newest is kept whatever its size (default: no limit).
    #[arg(long)]
    keep_mib: Option<u64>,
    /// Remove each watched file once its frame is in a closed segment (if unchanged since it
    /// was taken); malformed files stay.
    #[arg(long)]
    remove_ingested: bool,
    /// Frames in flight per CPU stage (default: the number of cores).
    #[arg(long)]
    in_flight: Option<usize>,
    /// Capacity of each queue between stages.
    #[arg(long, default_value_t = 4)]
    queue: usize,
    /// A watched file must stay unchanged this long before it is taken (0..=600000).
    #[arg(long, default_value_t = 200)]
    settle_ms: u64,
    /// Frames the relay keeps for slow clients.
    #[arg(long, default_value_t = 32)]
    relay_buffer: usize,
    /// Live clients served at once; one more is answered 503.
    #[arg(long, default_value_t = 256)]
    max_clients: usize,
    /// TCP ingest connections read at once; one more is closed at once.
    #[arg(long, default_value_t = 16)]
    max_ingest_connections: usize,
    /// The largest frame taken from any source, in MiB (1..=256); a larger one is counted
    /// as failed.
    #[arg(long, default_value_t = 256)]
    max_frame_mib: u32,
    /// Seconds (1..=3600) a relay HTTP connection may wait for a request (the first, or the
    /// next on a kept-alive connection), or have its client take none of a response, before
    /// it is closed.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=3600))]
    http_timeout_secs: u64,
    /// Frame rate recorded in the segments' and the live stream's sequence header (1..=1000);
    /// a live client's `kbps=R` with no `fps` goes by it.
    #[arg(long, default_value_t = 30)]
    fps: u32,
    /// A TOML file with any of these settings (same names, `-` or `_`); flags given on the
    /// command line override it.
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    codec: super::codec_args::CodecArgs,
}

/// A TOML integer as `T`: non-negative and within `T`'s range, or `bad()`.
fn int<T: TryFrom<i64>>(v: &toml::Value, bad: impl Fn() -> Error) -> Result<T> {
    v.as_integer().filter(|n| *n >= 0).and_then(|n| T::try_from(n).ok()).ok_or_else(bad)
}

/// Applies the TOML settings `text` (of the file `path`) to `a`, except those `explicit` says
/// the command line gave (which win). Every flag of `serve` is a key, with `-` or `_`; an
/// unknown key, or a value of the wrong type or out of its type's range, is an error that names
/// it (a value was cast before, so `bitdepth = 268` read as 12). The ranges of the settings
/// themselves are checked later, for flags and file alike.
fn apply_config(a: &mut ServeArgs, path: &std::path::Path, text: &str, explicit: impl Fn(&str) -> bool) -> Result<()> {
    let table: toml::Table = text.parse().map_err(|e| Error::Config(format!("{}: {e}", path.display())))?;
    let bad = |k: &str, v: &toml::Value| Error::Config(format!("{}: bad value for {k}: {v}", path.display()));
    for (key, v) in &table {
        let k = key.replace('-', "_");
        if explicit(&k) {
            continue;
        }
        // This key's error, for `int`.
        let this = || bad(&k, v);
        let s = || v.as_str().map(str::to_string).ok_or_else(|| bad(&k, v));
        let n = || v.as_integer().filter(|n| *n >= 0).ok_or_else(|| bad(&k, v));
        let f = || v.as_float().or(v.as_integer().map(|i| i as f64)).ok_or_else(|| bad(&k, v));
        match k.as_str() {
            "watch" => a.watch = Some(PathBuf::from(s()?)),
            "tcp" => a.tcp = Some(s()?.parse().map_err(|_| bad(&k, v))?),
            "stdin" => a.stdin = v.as_bool().ok_or_else(|| bad(&k, v))?,
            "out" => a.out = Some(PathBuf::from(s()?)),
            "listen" => a.listen = s()?.parse().map_err(|_| bad(&k, v))?,
            "segment_frames" => a.segment_frames = int(v, this)?,
            "segment_seconds" => a.segment_seconds = Some(f()?),
            "keep_segments" => a.keep_segments = Some(n()?.min(u32::MAX as i64) as u32),
            "keep_mib" => a.keep_mib = Some(int(v, this)?),
            "remove_ingested" => a.remove_ingested = v.as_bool().ok_or_else(|| bad(&k, v))?,
            "in_flight" => a.in_flight = Some(int(v, this)?),
            "queue" => a.queue = int(v, this)?,
            "settle_ms" => a.settle_ms = int(v, this)?,
            "relay_buffer" => a.relay_buffer = int(v, this)?,
            "max_clients" => a.max_clients = int(v, this)?,
            "max_ingest_connections" => a.max_ingest_connections = int(v, this)?,
            "max_frame_mib" => a.max_frame_mib = n()?.min(u32::MAX as i64) as u32,
            "http_timeout_secs" => a.http_timeout_secs = int(v, this)?,
            "fps" => a.fps = int(v, this)?,
            "levels" => a.codec.levels = int(v, this)?,
            "bitdepth" => a.codec.bitdepth = int(v, this)?,
            "qp" => {
                a.codec.qp = match v {
                    toml::Value::Array(a) => a
                        .iter()
                        .map(|q| q.as_integer().and_then(|q| i32::try_from(q).ok()).ok_or_else(|| bad(&k, v)))
                        .collect::<Result<_>>()?,
                    _ => vec![int(v, this)?],
                }
            }
            "base_ratio" => a.codec.base_ratio = Some(f()?),
            "base_faces" => a.codec.base_faces = Some(int(v, this)?),
            "passes" => a.codec.passes = Some(int(v, this)?),
            "update_weight" => a.codec.update_weight = f()? as f32,
            "fit_iterations" => a.codec.fit_iterations = int(v, this)?,
            "tangent_delay" => match n()? {
                d if d <= ztmesh::limits::MAX_PASS_DELAY as i64 => a.codec.tangent_delay = d as u8,
                _ => return Err(bad(&k, v)),
            },
            "frame_threads" => match n()? {
                t @ 1..=256 => a.codec.frame_threads = Some(t as u16),
                _ => return Err(bad(&k, v)),
            },
            "fit_level" => match n()? {
                l @ 1..=6 => a.codec.fit_level = l as u8,
                _ => return Err(bad(&k, v)),
            },
            "displace" => {
                a.codec.displace = match s()?.as_str() {
                    "normal" => DisplaceArg::Normal,
                    "closest" => DisplaceArg::Closest,
                    _ => return Err(bad(&k, v)),
                }
            }
            "frame" => {
                a.codec.frame = match s()?.as_str() {
                    "global" => FrameArg::Global,
                    "local" => FrameArg::Local,
                    "normal" => FrameArg::Normal,
                    _ => return Err(bad(&k, v)),
                }
            }
            "profile" => {
                a.codec.profile = match s()?.as_str() {
                    "ctx" => ProfileArg::Ctx,
                    "paper" => ProfileArg::Paper,
                    _ => return Err(bad(&k, v)),
                }
            }
            _ => return Err(Error::Config(format!("{}: unknown setting {key:?}", path.display()))),
        }
    }
    Ok(())
}

/// Runs `serve`. `matches` are the command line's own (`serve`'s), which tell a flag given
/// there, which overrides the config file, from a default, which does not.
pub fn run(mut a: ServeArgs, matches: Option<&clap::ArgMatches>) -> Result<()> {
    if let Some(path) = a.config.clone() {
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let explicit =
            |id: &str| matches.is_some_and(|m| m.value_source(id) == Some(clap::parser::ValueSource::CommandLine));
        apply_config(&mut a, &path, &text, explicit)?;
    }
    let ServeArgs {
        watch,
        tcp,
        stdin,
        out,
        listen,
        segment_frames,
        segment_seconds,
        keep_segments,
        keep_mib,
        remove_ingested,
        in_flight,
        queue,
        settle_ms,
        relay_buffer,
        max_clients,
        max_ingest_connections,
        max_frame_mib,
        http_timeout_secs,
        fps,
        config: _,
        codec,
    } = a;
    let out = out.ok_or_else(|| Error::Config("serve needs --out DIR (or out = \"DIR\" in --config)".into()))?;
    if watch.is_none() && tcp.is_none() && !stdin {
        return Err(Error::Config("serve needs a source: --watch DIR, --tcp ADDR or --stdin".into()));
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let mut cfg = ztmesh::daemon::ServeConfig::new(out, listen);
    cfg.watch = watch;
    cfg.tcp_ingest = tcp;
    cfg.stdin = stdin;
    cfg.segments.frames = segment_frames;
    // Checked here, where it is still seconds: a Duration from 1e30 or infinity panics.
    cfg.segments.max_age = match segment_seconds {
        None => None,
        Some(t) if t > 0.0 && t <= MAX_SEGMENT_SECONDS => Some(std::time::Duration::from_secs_f64(t)),
        Some(t) => {
            return Err(Error::Config(format!("serve: segment-seconds {t} is outside (0, {MAX_SEGMENT_SECONDS}]")));
        }
    };
    if let Some(mib) = keep_mib
        && !(1..=MAX_KEEP_MIB).contains(&mib)
    {
        return Err(Error::Config(format!("serve: keep-mib {mib} is outside [1, {MAX_KEEP_MIB}]")));
    }
    cfg.segments.keep = ztmesh::daemon::Retention { segments: keep_segments, bytes: keep_mib.map(|m| m << 20) };
    cfg.remove_ingested = remove_ingested;
    cfg.in_flight = in_flight.unwrap_or(cfg.in_flight);
    cfg.queue = queue;
    cfg.settle = std::time::Duration::from_millis(settle_ms);
    cfg.relay_buffer = relay_buffer;
    cfg.max_clients = max_clients;
    cfg.max_ingest_connections = max_ingest_connections;
    let most = ztmesh::daemon::ingest::MAX_FRAME_BYTES >> 20;
    if !(1..=most).contains(&max_frame_mib) {
        return Err(Error::Config(format!("serve: max-frame-mib {max_frame_mib} is outside [1, {most}]")));
    }
    cfg.max_frame_bytes = max_frame_mib << 20;
    cfg.http_timeout = std::time::Duration::from_secs(http_timeout_secs);
    cfg.fps = fps;
    cfg.encoder = codec.config()?;
    let rt =
        tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(|e| Error::io("tokio runtime", e))?;
    let report = rt.block_on(async { ztmesh::daemon::run(cfg, shutdown_signal()?).await });
    // The daemon has drained and closed its segments. A read of stdin still pending
    // cannot be cancelled (tokio reads it on a blocking thread), and dropping the
    // runtime would wait for it, so an idle stdin kept the process alive after SIGTERM.
    rt.shutdown_background();
    let report = report?;
    eprintln!(
        "ztmesh serve: {} frames in, {} coded, {} failed, {} segments{}",
        report.frames_in,
        report.frames_coded,
        report.frames_failed,
        report.segments_closed,
        match report.segments_deleted {
            0 => String::new(),
            n => format!(" ({n} old ones deleted under --keep-segments / --keep-mib)"),
        }
    );
    Ok(())
}

/// Resolves on SIGINT or SIGTERM.
/// Installs the SIGINT and SIGTERM handlers now (inside the runtime, before the daemon says it
/// is listening: a signal that arrived before them would kill the process outright) and
/// returns a future that resolves at the first of them, which starts the drain. A second one
/// while the daemon drains ends the process at once, with status 1: the operator's way out of
/// a long drain. The open segment is then left as its `.partial` file, as after a crash.
fn shutdown_signal() -> Result<impl std::future::Future<Output = ()> + Send + 'static> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = signal(SignalKind::terminate()).map_err(|e| Error::io("SIGTERM handler", e))?;
        let mut int = signal(SignalKind::interrupt()).map_err(|e| Error::io("SIGINT handler", e))?;
        Ok(async move {
            tokio::select! {
                _ = int.recv() => {}
                _ = term.recv() => {}
            }
            tokio::spawn(async move {
                tokio::select! {
                    _ = int.recv() => {}
                    _ = term.recv() => {}
                }
                eprintln!("ztmesh serve: second signal: exiting without draining");
                std::process::exit(1);
            });
        })
    }
    #[cfg(not(unix))]
    Ok(async {
        let _ = tokio::signal::ctrl_c().await;
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Serve {
        #[command(flatten)]
        args: ServeArgs,
    }

    fn apply(text: &str) -> Result<ServeArgs> {
        let mut a = Serve::parse_from(["serve"]).args;
        apply_config(&mut a, std::path::Path::new("serve.toml"), text, |_| false).map(|()| a)
    }

    /// Every flag of `serve` is a key of its TOML file: one of a few plain values of each type
    /// is taken for it (the file lacked `profile` before, so a profile could only be a flag).
    #[test]
    fn every_flag_is_a_config_key() {
        let candidates = ["1", "2", "0.5", "true", "\"x\"", "\"127.0.0.1:0\"", "\"normal\"", "\"ctx\"", "[16, 16, 16]"];
        let cmd = <Serve as clap::CommandFactory>::command();
        let mut keys = 0;
        for arg in cmd.get_arguments() {
            let Some(long) = arg.get_long() else { continue };
            if long == "config" || long == "help" {
                continue;
            }
            let taken = candidates.iter().any(|v| apply(&format!("{long} = {v}")).is_ok());
            let unknown = candidates
                .iter()
                .all(|v| apply(&format!("{long} = {v}")).is_err_and(|e| e.to_string().contains("unknown setting")));
            assert!(taken && !unknown, "--{long} has no key in the config file");
            keys += 1;
        }
        assert!(keys >= 30, "{keys} flags");
        assert!(apply("bogus = 1").is_err_and(|e| e.to_string().contains("unknown setting \"bogus\"")));
    }

    /// A value out of its setting's type is an error that names the key: it was cast, so that
    /// `bitdepth = 268` read as 12 and `fps = 4294967326` as 30.
    #[test]
    fn out_of_type_values_are_refused_not_wrapped() {
        for (key, v) in [
            ("bitdepth", "268"),
            ("levels", "259"),
            ("fps", "4294967326"),
            ("fit-iterations", "258"),
            ("qp", "[4294967312]"),
        ] {
            let e = apply(&format!("{key} = {v}")).err().map(|e| e.to_string()).unwrap_or_default();
            assert!(e.contains(&format!("bad value for {}", key.replace('-', "_"))), "{key} = {v}: {e:?}");
        }
        assert_eq!(apply("bitdepth = 14").unwrap().codec.bitdepth, 14);
        assert!(matches!(apply("profile = \"paper\"").unwrap().codec.profile, ProfileArg::Paper));
        assert!(apply("profile = \"fast\"").is_err());
    }
}
