//! `ztmesh serve`: the streaming transcoder daemon and its pass-level relay.
//!
//! ```text
//! ingest ─▶ [q] ─▶ remesh ─▶ [q] ─▶ wavelet ─▶ [q] ─▶ zerotree ─▶ [q] ─▶ mux ─▶ segments
//! (dir, TCP,       (parse, clean,    (frame, lift,      (all passes,       (frame     (atomic)
//!  stdin)           decimate,         quantize)          all components)    order)
//!                   subdivide,                                               │
//!                   displace)                                                ▼
//!                                                           relay broadcast ──▶ clients
//! ```
//!
//! Stages are tokio tasks joined by bounded channels, so when coding falls behind the queues
//! fill and ingest waits: backpressure reaches the source. The CPU stages run on the blocking
//! pool, each with [`ServeConfig::in_flight`] frames at once. Frames carry a sequence number
//! and the mux puts them back in order. A malformed frame is logged with its name and the
//! reason, counted, and skipped. A TCP sender that asks for receipts ([`ingest::Receipt`]) is
//! told when each frame is in a closed segment, or why it was rejected. Closed segments can be
//! kept to the newest N or M bytes ([`Retention`]), and watched files removed once their frames
//! are in a closed segment ([`ServeConfig::remove_ingested`]). On shutdown (SIGINT or
//! SIGTERM in the CLI) ingest stops, the frames in flight drain, the open segment closes, and
//! [`run`] returns, waiting for no peer: a frame still arriving is dropped (it was never taken)
//! and relay responses get [`RELAY_SHUTDOWN_GRACE`].

pub mod ingest;
pub mod journal;
pub mod relay;
pub mod segment;
pub mod send;
pub mod stats;

use crate::bitstream::FrameParts;
use crate::codec::encode::{encode_analysis, remesh_stage, wavelet_stage};
use crate::codec::sequence::{carriage_refusal, sequence_info};
use crate::error::{Error, Result};
use crate::{EncoderConfig, mesh};
use ingest::RawFrame;
use segment::SegmentWriter;
pub use segment::{Retention, SegmentPolicy};
use stats::Stats;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::{Semaphore, broadcast, mpsc, watch};

/// Daemon settings.
#[derive(Clone, Debug)]
pub struct ServeConfig {
    /// Watch this directory for numbered frame files.
    pub watch: Option<PathBuf>,
    /// Accept length-prefixed frames on this TCP address.
    pub tcp_ingest: Option<SocketAddr>,
    /// Read length-prefixed frames from stdin.
    pub stdin: bool,
    /// Where segments go.
    pub out_dir: PathBuf,
    /// When a segment is closed, and how many finished ones are kept.
    pub segments: SegmentPolicy,
    /// HTTP address of the relay, `/metrics` and `/segments`.
    pub listen: SocketAddr,
    /// How each frame is coded.
    pub encoder: EncoderConfig,
    /// Frames in flight per CPU stage. Default: the number of cores.
    pub in_flight: usize,
    /// Capacity of each inter-stage queue. Default: 4.
    pub queue: usize,
    /// How long a watched file must stay unchanged before it is taken, at most [`MAX_SETTLE`].
    /// Default: 200 ms.
    pub settle: Duration,
    /// Frames the relay keeps for slow clients. Default: 32.
    pub relay_buffer: usize,
    /// Live clients served at once; one more is answered 503. Default: 256.
    pub max_clients: usize,
    /// TCP ingest connections open at once; one more is closed at once. Each may hold a frame
    /// of up to `max_frame_bytes` while it arrives, so this bounds ingest's memory.
    /// Default: 16.
    pub max_ingest_connections: usize,
    /// The largest frame taken from any source, in bytes; a larger one is counted as failed.
    /// Default and most: [`ingest::MAX_FRAME_BYTES`] (256 MiB).
    pub max_frame_bytes: u32,
    /// How long a relay HTTP connection may wait for a request (the first one, or the next on
    /// a kept-alive connection), or have its client take none of a response, before it is
    /// closed. A live stream waiting for its next frame is not waiting for a request, nor is a
    /// response being written. Default: 10 s.
    pub http_timeout: Duration,
    /// Frame rate recorded in the segments' sequence headers. Default: 30.
    pub fps: u32,
    /// Remove each watched file once its frame is in a closed segment (if it is unchanged
    /// since it was taken); malformed ones stay. Default: false (the files are the capture
    /// system's).
    pub remove_ingested: bool,
}

impl ServeConfig {
    /// A configuration with every default, writing to `out_dir` and serving on `listen`, with
    /// no ingest source set.
    pub fn new(out_dir: PathBuf, listen: SocketAddr) -> Self {
        ServeConfig {
            watch: None,
            tcp_ingest: None,
            stdin: false,
            out_dir,
            segments: SegmentPolicy { frames: 300, max_age: None, keep: Retention::default() },
            listen,
            encoder: EncoderConfig::default(),
            in_flight: std::thread::available_parallelism().map_or(2, |n| n.get()),
            queue: 4,
            settle: Duration::from_millis(200),
            relay_buffer: 32,
            max_clients: 256,
            max_ingest_connections: 16,
            max_frame_bytes: ingest::MAX_FRAME_BYTES,
            http_timeout: relay::DEFAULT_HTTP_TIMEOUT,
            fps: 30,
            remove_ingested: false,
        }
    }
}

impl ServeConfig {
    /// Checks the daemon's own settings (the encoder's are checked by
    /// [`EncoderConfig::validate`]): each becomes a channel, a semaphore or a buffer, so an
    /// absurd value would be an allocation or a panic at start, not a clear error.
    pub fn validate(&self) -> Result<()> {
        let check = |name: &str, v: usize, max: usize| {
            if (1..=max).contains(&v) {
                Ok(())
            } else {
                Err(Error::Config(format!("serve: {name} {v} is outside [1, {max}]")))
            }
        };
        check("in-flight", self.in_flight, 256)?;
        check("queue", self.queue, 4096)?;
        check("relay-buffer", self.relay_buffer, 1 << 16)?;
        check("max-clients", self.max_clients, 1 << 20)?;
        check("max-ingest-connections", self.max_ingest_connections, 4096)?;
        check("max-frame-bytes", self.max_frame_bytes as usize, ingest::MAX_FRAME_BYTES as usize)?;
        check("segment-frames", self.segments.frames as usize, 1 << 24)?;
        if let Some(n) = self.segments.keep.segments {
            check("keep-segments", n as usize, u32::MAX as usize)?;
        }
        if self.remove_ingested && self.watch.is_none() {
            return Err(Error::Config("serve: remove-ingested needs a watched directory (--watch)".into()));
        }
        if self.segments.keep.bytes == Some(0) {
            return Err(Error::Config("serve: keep-bytes 0 is outside [1, inf)".into()));
        }
        check("fps", self.fps as usize, 1000)?;
        if !(Duration::from_secs(1)..=Duration::from_secs(3600)).contains(&self.http_timeout) {
            return Err(Error::Config(format!("serve: http-timeout {:?} is outside [1 s, 3600 s]", self.http_timeout)));
        }
        // A watcher that waits longer than this for a file to settle takes no frame a capture
        // rig would wait for: a setting this large is a typo, and the daemon would sit idle.
        if self.settle > MAX_SETTLE {
            return Err(Error::Config(format!(
                "serve: settle-ms {} is outside [0, {}]",
                self.settle.as_millis(),
                MAX_SETTLE.as_millis()
            )));
        }
        Ok(())
    }
}

/// The longest [`ServeConfig::settle`]: ten minutes.
pub const MAX_SETTLE: Duration = Duration::from_secs(600);

/// How long a listener (TCP ingest, the relay) waits after a failed accept before it tries
/// again.
pub const ACCEPT_RETRY: Duration = Duration::from_millis(100);

/// A listener's run of failed accepts. They are passing conditions (no file descriptors left
/// for now, a peer that reset before it was taken), so the listener waits [`ACCEPT_RETRY`] and
/// goes on; only the first failure of a run is logged.
#[derive(Debug)]
struct AcceptFailures {
    /// The listener, for the log: "ingest", "relay".
    what: &'static str,
    failing: bool,
}

impl AcceptFailures {
    fn new(what: &'static str) -> Self {
        AcceptFailures { what, failing: false }
    }

    fn accepted(&mut self) {
        self.failing = false;
    }

    fn failed(&mut self, e: &std::io::Error) {
        if !std::mem::replace(&mut self.failing, true) {
            tracing::warn!(error = %e, "{} accept failed; retrying every {} ms", self.what, ACCEPT_RETRY.as_millis());
        }
    }
}

/// How long the relay's open responses get to finish at shutdown.
pub const RELAY_SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct ServeReport {
    /// Frames taken from the ingest sources.
    pub frames_in: u64,
    /// Frames coded and written to a segment.
    pub frames_coded: u64,
    /// Frames that could not be read or coded (each was logged with its reason).
    pub frames_failed: u64,
    /// Segments this run closed.
    pub segments_closed: u64,
    /// Finished segments it deleted under [`Retention`].
    pub segments_deleted: u64,
}

/// How many frames may be between ingest and the mux at once: enough to keep every CPU stage
/// and queue busy (`2 × (in_flight + queue)`), and the most the mux may hold for reordering.
pub fn reorder_window(cfg: &ServeConfig) -> usize {
    2 * (cfg.in_flight.max(1) + cfg.queue.max(1))
}

/// Where a frame came from, carried with it through the stages.
#[derive(Debug)]
struct Meta {
    seq: u64,
    name: String,
    arrived: Instant,
    file: Option<journal::FileId>,
    receipt: Option<ingest::Receipt>,
}

type Item<T> = (Meta, std::result::Result<T, String>);

/// One CPU stage: up to `width` items at once on the blocking pool; errors pass through.
fn spawn_stage<T, U>(
    mut rx: mpsc::Receiver<Item<T>>,
    tx: mpsc::Sender<Item<U>>,
    width: usize,
    stage: usize,
    stats: Arc<Stats>,
    f: impl Fn(T) -> std::result::Result<U, String> + Send + Sync + 'static,
) -> tokio::task::JoinHandle<()>
where
    T: Send + 'static,
    U: Send + 'static,
{
    let f = Arc::new(f);
    tokio::spawn(async move {
        let sem = Arc::new(Semaphore::new(width));
        while let Some((meta, item)) = rx.recv().await {
            let permit = sem.clone().acquire_owned().await.expect("semaphore open");
            let (tx, f, stats) = (tx.clone(), f.clone(), stats.clone());
            tokio::spawn(async move {
                let name = meta.name.clone();
                let out = match item {
                    Ok(v) => tokio::task::spawn_blocking(move || {
                        let span =
                            tracing::info_span!("frame", seq = meta.seq, name = %name, stage = stats::STAGES[stage]);
                        let _g = span.enter();
                        let t = Instant::now();
                        let r = f(v);
                        stats.stage(stage, t.elapsed());
                        tracing::debug!(ms = t.elapsed().as_secs_f64() * 1e3, "stage done");
                        r
                    })
                    .await
                    .unwrap_or_else(|e| Err(format!("internal error: {e}"))),
                    Err(e) => Err(e),
                };
                let _ = tx.send((meta, out)).await;
                drop(permit);
            });
        }
        let _ = sem.acquire_many(width as u32).await;
    })
}

/// A coded frame as the relay hands it to clients.
#[derive(Debug)]
pub struct LiveFrame {
    /// The frame's index in the stream.
    pub index: u32,
    /// Its coded parts: header, base mesh and every pass.
    pub parts: FrameParts,
    /// When ingest took it, for the latency counters.
    pub arrived: Instant,
}

/// Prints the startup lines that tools and tests read for the ports: the relay's address
/// first, then TCP ingest's when there is one (both are bound by then, so `:0` shows the port
/// the system chose). One write, and a closed stdout is no error: the daemon does not need it.
fn announce(relay: SocketAddr, tcp_ingest: Option<SocketAddr>) {
    use std::io::Write;
    let mut lines = format!("ztmesh serve: listening on http://{relay}\n");
    if let Some(a) = tcp_ingest {
        lines.push_str(&format!("ztmesh serve: TCP ingest on {a}\n"));
    }
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(lines.as_bytes()).and_then(|()| out.flush());
}

/// Runs the daemon until `shutdown` resolves and the pipeline has drained.
pub async fn run(
    cfg: ServeConfig,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<ServeReport> {
    cfg.validate()?;
    cfg.encoder.validate()?;
    let stats = Arc::new(Stats::default());
    let seq_info = sequence_info(&cfg.encoder, 0, (cfg.fps, 1));
    // The watched files an earlier run finished are not taken again (journal.rs).
    let (journal, finished) = match &cfg.watch {
        Some(dir) => {
            let (j, finished) = journal::Journal::resume(&cfg.out_dir, dir)?;
            if !finished.is_empty() {
                tracing::info!(
                    files = finished.len(),
                    "ingest journal: files an earlier run finished are not taken again"
                );
            }
            (Some(j), finished)
        }
        None => (None, Default::default()),
    };
    let listener =
        tokio::net::TcpListener::bind(cfg.listen).await.map_err(|e| Error::io(format!("listen {}", cfg.listen), e))?;
    let addr = listener.local_addr().map_err(|e| Error::io("listen", e))?;
    // Bound before the startup lines, so that a port of 0 can be reported and a client that
    // has read the lines finds every socket open.
    let tcp_ingest = match cfg.tcp_ingest {
        Some(a) => {
            let l = tokio::net::TcpListener::bind(a).await.map_err(|e| Error::io(format!("ingest {a}"), e))?;
            let bound = l.local_addr().map_err(|e| Error::io("ingest", e))?;
            tracing::info!(addr = %bound, "TCP ingest");
            Some((l, bound))
        }
        None => None,
    };
    announce(addr, tcp_ingest.as_ref().map(|(_, a)| *a));
    tracing::info!(%addr, out = %cfg.out_dir.display(), "serving");
    // Ingest stops on shutdown, or when the mux cannot write (a full disk): then nothing taken
    // in could be kept. `/health` reports it too.
    let (stop_tx, stop_rx) = watch::channel(false);
    let stop_tx = Arc::new(stop_tx);
    let (live_tx, _) = broadcast::channel::<Arc<LiveFrame>>(cfg.relay_buffer.max(1));
    let state = relay::RelayState {
        live: live_tx.clone(),
        stats: stats.clone(),
        seq: seq_info.clone(),
        segments: cfg.out_dir.clone(),
        slots: Arc::new(Semaphore::new(cfg.max_clients)),
        ingest_stopped: stop_rx.clone(),
    };
    let (server_stop_tx, server_stop_rx) = watch::channel(false);
    let listener = relay::LimitedListener::new(
        listener,
        relay::http_connections(cfg.max_clients),
        cfg.http_timeout,
        stats.clone(),
    );
    let server = tokio::spawn(relay::serve(listener, state, server_stop_rx));

    let (raw_tx, mut raw_rx) = mpsc::channel::<RawFrame>(cfg.queue.max(1));
    // Every TCP connection's receipt writer holds a clone until its last receipt is out.
    let (receipts_done, mut receipts_written) = mpsc::channel::<()>(1);
    let mut sources = Vec::new();
    if let Some(dir) = &cfg.watch {
        sources.push(tokio::spawn(ingest::watch_dir(
            dir.clone(),
            ingest::DirState::resuming(finished),
            cfg.settle,
            cfg.max_frame_bytes,
            stats.clone(),
            raw_tx.clone(),
            stop_rx.clone(),
        )));
    }
    if cfg.stdin {
        sources.push(tokio::spawn(ingest::read_framed(
            tokio::io::stdin(),
            "stdin".into(),
            cfg.max_frame_bytes,
            stats.clone(),
            raw_tx.clone(),
            stop_rx.clone(),
            None,
        )));
    }
    if let Some((l, _)) = tcp_ingest {
        sources.push(tokio::spawn(ingest::accept_framed(
            l,
            cfg.max_ingest_connections,
            cfg.max_frame_bytes,
            stats.clone(),
            raw_tx.clone(),
            stop_rx.clone(),
            receipts_done.clone(),
        )));
    }
    drop(raw_tx);
    let on_signal = stop_tx.clone();
    tokio::spawn(async move {
        shutdown.await;
        tracing::info!("shutdown requested: draining the frames in flight");
        let _ = on_signal.send(true);
    });

    // Number the frames as they arrive. A frame enters the pipeline only while fewer than
    // `window` frames are between here and the mux, so a slow frame (a large one among small
    // ones) holds back at most that many coded frames for the reordering, not every frame
    // that arrives while it is coded.
    let (parse_tx, parse_rx) = mpsc::channel::<Item<RawFrame>>(cfg.queue.max(1));
    let window = reorder_window(&cfg);
    let admit = Arc::new(Semaphore::new(window));
    stats.reorder_window.store(window as u64, std::sync::atomic::Ordering::Relaxed);
    let st = stats.clone();
    let gate = admit.clone();
    let numbering = tokio::spawn(async move {
        let mut seq = 0u64;
        while let Some(mut raw) = raw_rx.recv().await {
            // Given back by the mux when it takes this frame out of the reordering (closed
            // when the mux stops).
            match gate.acquire().await {
                Ok(p) => p.forget(),
                Err(_) => return,
            }
            st.frames_in.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            st.queue_ingest.store(
                parse_tx.max_capacity() as u64 - parse_tx.capacity() as u64,
                std::sync::atomic::Ordering::Relaxed,
            );
            tracing::info!(seq, name = %raw.name, bytes = raw.bytes.len(), "frame in");
            let meta = Meta {
                seq,
                name: raw.name.clone(),
                arrived: raw.arrived,
                file: raw.file.clone(),
                receipt: raw.receipt.take(),
            };
            seq += 1;
            if parse_tx.send((meta, Ok(raw))).await.is_err() {
                return;
            }
        }
    });
    let (rm_tx, rm_rx) = mpsc::channel(cfg.queue.max(1));
    let (wv_tx, wv_rx) = mpsc::channel(cfg.queue.max(1));
    let (zt_tx, mut zt_rx) = mpsc::channel::<Item<(FrameParts, usize)>>(cfg.queue.max(1));
    let enc_cfg = Arc::new(cfg.encoder.clone());
    let (c1, c2) = (enc_cfg.clone(), enc_cfg.clone());
    let width = cfg.in_flight.max(1);
    let remesh = spawn_stage(parse_rx, rm_tx, width, 0, stats.clone(), move |raw: RawFrame| {
        if raw.format == mesh::MeshFormat::Glb
            && let Some(why) = carriage_refusal(&raw.bytes)
        {
            return Err(why);
        }
        let m = mesh::parse(&raw.bytes, raw.format).map_err(|e| format!("{}: {}", e.at, e.what))?;
        remesh_stage(&m, &c1).map_err(|e| e.to_string())
    });
    let wavelet =
        spawn_stage(rm_rx, wv_tx, width, 1, stats.clone(), move |r| wavelet_stage(r, &c2).map_err(|e| e.to_string()));
    // The mux needs a frame's chunks only: an encoded frame with its geometry is ~10 MB for a
    // capture frame, its chunks ~20 KB.
    let zt = spawn_stage(wv_rx, zt_tx, width, 2, stats.clone(), move |a| {
        let enc = encode_analysis(a, enc_cfg.max_passes).map_err(|e| e.to_string())?;
        let parts = FrameParts::split(&enc.bytes).map_err(|e| format!("internal: cannot split a coded frame: {e}"))?;
        Ok((parts, enc.bytes.len()))
    });

    // Mux: back into frame order, then segments and the relay.
    let mut segments = SegmentWriter::new(&cfg.out_dir, seq_info, cfg.segments)?;
    if let Some(j) = journal {
        segments = segments.with_journal(j);
    }
    if let (true, Some(dir)) = (cfg.remove_ingested, &cfg.watch) {
        segments = segments.with_removal(dir);
    }
    let mut pending: BTreeMap<u64, Item<(FrameParts, usize)>> = BTreeMap::new();
    let mut next = 0u64;
    // Frame indices continue an earlier run's, as segment numbers do (§11.5: a recording's
    // segments joined in order keep increasing indices).
    let mut index = segments.first_index();
    let mut first_error: Option<Error> = None;
    loop {
        // A segment with an age limit closes on time even while no frame comes.
        let deadline = segments.deadline();
        let next_item = tokio::select! {
            item = zt_rx.recv() => item,
            _ = tokio::time::sleep_until(deadline.unwrap_or_else(Instant::now).into()), if deadline.is_some() => {
                match tokio::task::block_in_place(|| segments.close_if_old()) {
                    Ok(_) => stats.segments(&segments),
                    Err(e) => {
                        tracing::error!(error = %e, "segment close failed; stopping");
                        first_error.get_or_insert(e);
                        break;
                    }
                }
                continue;
            }
        };
        let Some((meta, out)) = next_item else { break };
        pending.insert(meta.seq, (meta, out));
        stats.queue_mux.store(pending.len() as u64, std::sync::atomic::Ordering::Relaxed);
        stats.queue_mux_max.fetch_max(pending.len() as u64, std::sync::atomic::Ordering::Relaxed);
        while let Some((mut meta, out)) = pending.remove(&next) {
            next += 1;
            admit.add_permits(1);
            match out {
                Ok((parts, bytes)) => {
                    let t = Instant::now();
                    if let Err(e) = tokio::task::block_in_place(|| {
                        segments.write(index, &parts, meta.file.take(), meta.receipt.take())
                    }) {
                        tracing::error!(error = %e, "segment write failed; stopping");
                        first_error.get_or_insert(e);
                        break;
                    }
                    stats.stage(3, t.elapsed());
                    stats.segments(&segments);
                    stats.frames_coded.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    stats.latency(meta.arrived.elapsed());
                    tracing::info!(seq = meta.seq, index, name = %meta.name, bytes, passes = parts.passes.len(), "frame coded");
                    let _ = live_tx.send(Arc::new(LiveFrame { index, parts, arrived: meta.arrived }));
                    index += 1;
                }
                Err(reason) => {
                    stats.frames_failed.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    tracing::warn!(name = %meta.name, reason = %reason, "malformed frame skipped");
                    if let Some(file) = meta.file {
                        tokio::task::block_in_place(|| segments.finished_without_frame(file));
                    }
                    if let Some(r) = meta.receipt {
                        r.rejected(&reason);
                    }
                }
            }
        }
        if first_error.is_some() {
            break;
        }
    }
    // Whatever is still in flight has nowhere to go after a write error; on a normal end the
    // queues are empty already. Ingest stops, and the stages' sends to the mux now fail, so
    // every task ends (before this, a full disk left the daemon waiting forever).
    let _ = stop_tx.send(true);
    admit.close();
    drop(zt_rx);
    if let Err(e) = tokio::task::block_in_place(|| segments.close()) {
        first_error.get_or_insert(e);
    }
    stats.segments(&segments);
    for s in sources {
        let _ = s.await;
    }
    let _ = numbering.await;
    let _ = remesh.await;
    let _ = wavelet.await;
    let _ = zt.await;
    // The drained frames' receipts (sent as the last segment closed) go out before the
    // process ends, within the same grace as the relay's: a client that reads none of them
    // does not hold the shutdown.
    drop(receipts_done);
    if tokio::time::timeout(RELAY_SHUTDOWN_GRACE, receipts_written.recv()).await.is_err() {
        tracing::warn!("ingest: receipts still unwritten after the grace period");
    }
    drop(live_tx);
    let _ = server_stop_tx.send(true);
    // Live streams end now and idle connections close, but a response stuck writing to a
    // client that reads nothing would hold the graceful shutdown for ever: it gets
    // RELAY_SHUTDOWN_GRACE, then the server is dropped with its connections.
    let server_abort = server.abort_handle();
    if tokio::time::timeout(RELAY_SHUTDOWN_GRACE, server).await.is_err() {
        tracing::warn!("relay: connections still open after the grace period; closing them");
        server_abort.abort();
    }
    if let Some(e) = first_error {
        return Err(e);
    }
    let load = |c: &std::sync::atomic::AtomicU64| c.load(std::sync::atomic::Ordering::Relaxed);
    tracing::info!(frames = load(&stats.frames_coded), failed = load(&stats.frames_failed), "drained; exiting");
    Ok(ServeReport {
        frames_in: load(&stats.frames_in),
        frames_coded: load(&stats.frames_coded),
        frames_failed: load(&stats.frames_failed),
        segments_closed: segments.closed(),
        segments_deleted: segments.deleted(),
    })
}
