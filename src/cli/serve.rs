//! `ztmesh serve`: flags and an optional TOML file into a [`ztmesh::daemon::ServeConfig`], then
//! the daemon on a tokio runtime until SIGINT or SIGTERM has drained it.

use super::codec_args::{DisplaceArg, FrameArg};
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
    /// A watched file must stay unchanged this long before it is taken.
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

/// Runs `serve`. `matches` are the command line's own (`serve`'s), which tell a flag given
/// there, which overrides the config file, from a default, which does not.
pub fn run(a: ServeArgs, matches: Option<&clap::ArgMatches>) -> Result<()> {
    let ServeArgs {
        mut watch,
        mut tcp,
        mut stdin,
        mut out,
        mut listen,
        mut segment_frames,
        mut segment_seconds,
        mut keep_segments,
        mut keep_mib,
        mut remove_ingested,
        mut in_flight,
        mut queue,
        mut settle_ms,
        mut relay_buffer,
        mut max_clients,
        mut max_ingest_connections,
        mut max_frame_mib,
        mut http_timeout_secs,
        mut fps,
        config,
        mut codec,
    } = a;
    if let Some(path) = &config {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let table: toml::Table = text.parse().map_err(|e| Error::Config(format!("{}: {e}", path.display())))?;
        let explicit =
            |id: &str| matches.is_some_and(|m| m.value_source(id) == Some(clap::parser::ValueSource::CommandLine));
        let bad = |k: &str, v: &toml::Value| Error::Config(format!("{}: bad value for {k}: {v}", path.display()));
        for (key, v) in &table {
            let k = key.replace('-', "_");
            if explicit(&k) {
                continue;
            }
            let s = || v.as_str().map(str::to_string).ok_or_else(|| bad(&k, v));
            let n = || v.as_integer().filter(|n| *n >= 0).ok_or_else(|| bad(&k, v));
            let f = || v.as_float().or(v.as_integer().map(|i| i as f64)).ok_or_else(|| bad(&k, v));
            match k.as_str() {
                "watch" => watch = Some(PathBuf::from(s()?)),
                "tcp" => tcp = Some(s()?.parse().map_err(|_| bad(&k, v))?),
                "stdin" => stdin = v.as_bool().ok_or_else(|| bad(&k, v))?,
                "out" => out = Some(PathBuf::from(s()?)),
                "listen" => listen = s()?.parse().map_err(|_| bad(&k, v))?,
                "segment_frames" => segment_frames = n()? as u32,
                "segment_seconds" => segment_seconds = Some(f()?),
                "keep_segments" => keep_segments = Some(n()?.min(u32::MAX as i64) as u32),
                "keep_mib" => keep_mib = Some(n()? as u64),
                "remove_ingested" => remove_ingested = v.as_bool().ok_or_else(|| bad(&k, v))?,
                "in_flight" => in_flight = Some(n()? as usize),
                "queue" => queue = n()? as usize,
                "settle_ms" => settle_ms = n()? as u64,
                "relay_buffer" => relay_buffer = n()? as usize,
                "max_clients" => max_clients = n()? as usize,
                "max_ingest_connections" => max_ingest_connections = n()? as usize,
                "max_frame_mib" => max_frame_mib = n()?.min(u32::MAX as i64) as u32,
                "http_timeout_secs" => http_timeout_secs = n()? as u64,
                "fps" => fps = n()? as u32,
                "levels" => codec.levels = n()? as u8,
                "bitdepth" => codec.bitdepth = n()? as u8,
                "qp" => {
                    codec.qp = match v {
                        toml::Value::Array(a) => a
                            .iter()
                            .map(|q| q.as_integer().map(|q| q as i32).ok_or_else(|| bad(&k, v)))
                            .collect::<Result<_>>()?,
                        _ => vec![n()? as i32],
                    }
                }
                "base_ratio" => codec.base_ratio = Some(f()?),
                "base_faces" => codec.base_faces = Some(n()? as usize),
                "passes" => codec.passes = Some(n()? as u32),
                "update_weight" => codec.update_weight = f()? as f32,
                "fit_iterations" => codec.fit_iterations = n()? as u8,
                "tangent_delay" => match n()? {
                    d if d <= ztmesh::limits::MAX_PASS_DELAY as i64 => codec.tangent_delay = d as u8,
                    _ => return Err(bad(&k, v)),
                },
                "frame_threads" => match n()? {
                    t @ 1..=256 => codec.frame_threads = Some(t as u16),
                    _ => return Err(bad(&k, v)),
                },
                "fit_level" => match n()? {
                    l @ 1..=6 => codec.fit_level = l as u8,
                    _ => return Err(bad(&k, v)),
                },
                "displace" => {
                    codec.displace = match s()?.as_str() {
                        "normal" => DisplaceArg::Normal,
                        "closest" => DisplaceArg::Closest,
                        _ => return Err(bad(&k, v)),
                    }
                }
                "frame" => {
                    codec.frame = match s()?.as_str() {
                        "global" => FrameArg::Global,
                        "local" => FrameArg::Local,
                        "normal" => FrameArg::Normal,
                        _ => return Err(bad(&k, v)),
                    }
                }
                _ => return Err(Error::Config(format!("{}: unknown setting {key:?}", path.display()))),
            }
        }
    }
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
