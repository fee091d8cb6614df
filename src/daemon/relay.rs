//! The relay: the live stream with a pass budget per client, finished segments with HTTP Range,
//! and `/metrics`.
//!
//! | route | what |
//! |---|---|
//! | `GET /live?passes=K` | the live `.ztm` stream, each frame cut to K passes |
//! | `GET /live?bytes=B` | each frame cut to the whole passes that fit B bytes |
//! | `GET /live?kbps=R&fps=F` | each frame cut to what fits R kbit/s at F frames/s |
//! | `GET /live?kbps=R` | the same at the stream's frame rate (`serve --fps`) |
//! | `GET /live` | every pass |
//! | `GET /segments` | the closed segments, one name per line |
//! | `GET /segments/NAME` | a closed segment, with `Range: bytes=…` support |
//! | `GET /metrics` | Prometheus text |
//! | `GET /health` | 200 `ok` while ingest runs, 503 `draining` once it has stopped |
//!
//! **Slow clients** (the documented policy): every client reads frames from one bounded
//! broadcast buffer of [`super::ServeConfig::relay_buffer`] frames. The coder never waits for a
//! client. A client that falls more than that many frames behind skips the frames it missed,
//! whole: it never gets a partial frame, the pipeline never stalls, and memory stays bounded by
//! the buffer whatever the number of clients. Skipped frames count in `frames_dropped_total`.
//! At most [`super::ServeConfig::max_clients`] live clients are served at once; one more gets
//! 503 and counts in `relay_clients_refused_total`.
//! A live stream starts with the signature and the sequence header, then whole frames from the
//! next frame on: a valid `.ztm` stream at any join time.
//!
//! **Connections** ([`LimitedListener`]): at most [`http_connections`] are open at once (the
//! live clients and [`SPARE_CONNECTIONS`] more for `/metrics` and `/segments`); beyond that
//! new ones wait in the kernel's backlog until one closes. A connection that sends no request
//! for [`super::ServeConfig::http_timeout`] while one is awaited (the first request, or the
//! next one on a kept-alive connection) is closed, and so is one whose client takes none of a
//! response for that long ([`SlotStream`]); a live stream waiting for its next frame is not
//! awaiting a request (a capture may pause). So idle, abandoned or stopped connections can
//! neither take every file descriptor (the segment writer needs one per segment) nor hold
//! their slots for ever: a viewer that stops reading gives its `--max-clients` slot back.

use super::stats::Stats;
use super::{ACCEPT_RETRY, AcceptFailures, LiveFrame};
use crate::container::SequenceInfo;
use crate::container::chunk::{self, ChunkType, SIGNATURE};
use crate::container::truncate::{self, Budget, BudgetRequest};
use crate::container::ztm::{ZtmMuxer, sequence_payload};
use axum::Router;
use axum::body::Body;
use axum::extract::{ConnectInfo, Path, State};
use axum::http::{HeaderMap, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use bytes::Bytes;
use std::path::PathBuf;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::sync::atomic::Ordering::Relaxed;
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::sync::{OwnedSemaphorePermit, Semaphore, broadcast, watch};

/// HTTP connections allowed beyond the live clients, for `/metrics` and `/segments`.
pub const SPARE_CONNECTIONS: usize = 64;

/// [`super::ServeConfig::http_timeout`]'s default.
pub const DEFAULT_HTTP_TIMEOUT: Duration = Duration::from_secs(10);

/// The `TCP_NOTSENT_LOWAT` of relay connections: the kernel holds at most about this many bytes
/// that the client's window has not yet let out, and wakes a waiting writer once they are below
/// half of it. So a slow client's writes complete often, and a stalled one is seen as stalled
/// ([`SlotStream`]). It also keeps a slow live client's backlog in the relay, where whole frames
/// are skipped, rather than in a kernel buffer of megabytes (stale frames the client would
/// still have to read). What is in flight is not limited, so neither is throughput.
pub const NOTSENT_LOWAT: u32 = 128 << 10;

/// Sets [`NOTSENT_LOWAT`] on `io`; whether it took (Linux only).
fn limit_unsent(io: &tokio::net::TcpStream) -> bool {
    #[cfg(any(target_os = "linux", target_os = "android"))]
    {
        match socket2::SockRef::from(io).set_tcp_notsent_lowat(NOTSENT_LOWAT) {
            Ok(()) => true,
            Err(e) => {
                tracing::debug!("relay: TCP_NOTSENT_LOWAT not set ({e}); stalled writes are not timed out");
                false
            }
        }
    }
    #[cfg(not(any(target_os = "linux", target_os = "android")))]
    {
        let _ = io;
        false
    }
}

/// The relay's HTTP connections at most: `max_clients` live clients and the spare ones.
pub fn http_connections(max_clients: usize) -> usize {
    max_clients + SPARE_CONNECTIONS
}

/// A TCP listener that holds at most `slots` connections open: `accept` waits for a free slot
/// before it takes the next connection from the kernel, and the slot goes back when the
/// connection is dropped.
pub struct LimitedListener {
    inner: tokio::net::TcpListener,
    slots: Arc<Semaphore>,
    timeout: Duration,
    stats: Arc<Stats>,
    failures: AcceptFailures,
}

impl LimitedListener {
    /// `slots` connections at most, each closed after `timeout` without progress.
    pub fn new(inner: tokio::net::TcpListener, slots: usize, timeout: Duration, stats: Arc<Stats>) -> LimitedListener {
        let slots = Arc::new(Semaphore::new(slots));
        LimitedListener { inner, slots, timeout, stats, failures: AcceptFailures::new("relay") }
    }
}

impl axum::serve::Listener for LimitedListener {
    type Io = SlotStream;
    type Addr = std::net::SocketAddr;

    async fn accept(&mut self) -> (SlotStream, std::net::SocketAddr) {
        let slot = self.slots.clone().acquire_owned().await.expect("the slots are never closed");
        loop {
            match self.inner.accept().await {
                Ok((io, addr)) => {
                    self.failures.accepted();
                    self.stats.http_connections.fetch_add(1, Relaxed);
                    let stall_timeout = limit_unsent(&io);
                    let stream = SlotStream {
                        io,
                        _slot: slot,
                        stats: self.stats.clone(),
                        timeout: self.timeout,
                        deadline: Box::pin(tokio::time::sleep(self.timeout)),
                        writing: false,
                        stall_timeout,
                        live: Arc::default(),
                    };
                    return (stream, addr);
                }
                Err(e) => {
                    self.failures.failed(&e);
                    tokio::time::sleep(ACCEPT_RETRY).await;
                }
            }
        }
    }

    fn local_addr(&self) -> std::io::Result<std::net::SocketAddr> {
        self.inner.local_addr()
    }
}

/// An accepted connection holding its slot of the [`LimitedListener`], closed (an I/O error
/// of kind `TimedOut`, which ends hyper's connection) after `timeout` during which
///
/// - it waits for request bytes (the first request, or the next one on a kept-alive
///   connection), or
/// - a write is pending and the client takes nothing: the response has stalled.
///
/// The clock restarts whenever bytes are read or a write completes. A connection streaming
/// live frames is not waiting for a request (it waits for frames, which may pause as long as
/// the capture does), and neither is one whose response is being written.
///
/// A pending write tells a stopped client from a slow one only because the socket has
/// `TCP_NOTSENT_LOWAT` ([`NOTSENT_LOWAT`]): the kernel then wakes the writer as soon as its
/// unsent bytes fall below half of that, so a client that reads at all completes a write every
/// `NOTSENT_LOWAT / 2 / rate`. Without it the kernel waits until about a third of the
/// (autotuned, megabytes on loopback) send buffer has drained: a viewer reading steadily at
/// 64 KiB/s saw its writes pending for over 10 s, and a first version of this timeout that ran
/// on such sockets dropped all 20 slow clients of a soak within 40 s. Where the option cannot
/// be set (not Linux), pending writes are not timed out, and a client that stops reading holds
/// its slot.
pub struct SlotStream {
    io: tokio::net::TcpStream,
    _slot: OwnedSemaphorePermit,
    stats: Arc<Stats>,
    timeout: Duration,
    deadline: Pin<Box<tokio::time::Sleep>>,
    /// A response is being written and waits for the client (the last write was `Pending`).
    writing: bool,
    /// Whether a pending write may time out: the socket has [`NOTSENT_LOWAT`].
    stall_timeout: bool,
    /// Set while the connection carries a live stream ([`LiveConnection`]).
    live: Arc<AtomicBool>,
}

impl SlotStream {
    fn progressed(&mut self) {
        let next = tokio::time::Instant::now() + self.timeout;
        self.deadline.as_mut().reset(next);
    }

    /// Whether the deadline has passed (polling it arranges a wake-up for when it does).
    fn expired(&mut self, cx: &mut Context<'_>) -> bool {
        self.deadline.as_mut().poll(cx).is_ready()
    }

    fn after_write(&mut self, cx: &mut Context<'_>, r: Poll<std::io::Result<usize>>) -> Poll<std::io::Result<usize>> {
        if r.is_ready() {
            self.writing = false;
            self.progressed();
            return r;
        }
        if !self.writing {
            // The stall is timed from the write that first waits, not from the last progress
            // (a live stream may have had no frame to write for minutes).
            self.writing = true;
            self.progressed();
        }
        if self.stall_timeout && self.expired(cx) {
            self.stats.http_stalls.fetch_add(1, Relaxed);
            return Poll::Ready(Err(std::io::ErrorKind::TimedOut.into()));
        }
        r
    }
}

impl Drop for SlotStream {
    fn drop(&mut self) {
        self.stats.http_connections.fetch_sub(1, Relaxed);
    }
}

impl AsyncRead for SlotStream {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        let r = Pin::new(&mut self.io).poll_read(cx, buf);
        match r {
            Poll::Ready(Ok(())) if buf.filled().len() > before => self.progressed(),
            Poll::Pending if !self.live.load(Relaxed) && !self.writing && self.expired(cx) => {
                self.stats.http_timeouts.fetch_add(1, Relaxed);
                return Poll::Ready(Err(std::io::ErrorKind::TimedOut.into()));
            }
            _ => {}
        }
        r
    }
}

impl AsyncWrite for SlotStream {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<std::io::Result<usize>> {
        let r = Pin::new(&mut self.io).poll_write(cx, buf);
        self.after_write(cx, r)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.io).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.io).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        let r = Pin::new(&mut self.io).poll_write_vectored(cx, bufs);
        self.after_write(cx, r)
    }

    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }
}

/// The connection's flag "carrying a live stream", handed to the `/live` handler through
/// axum's connection info so that [`SlotStream`] does not time out a stream between frames.
#[derive(Clone)]
struct LiveConnection(Arc<AtomicBool>);

impl axum::extract::connect_info::Connected<axum::serve::IncomingStream<'_, LimitedListener>> for LiveConnection {
    fn connect_info(stream: axum::serve::IncomingStream<'_, LimitedListener>) -> Self {
        LiveConnection(stream.io().live.clone())
    }
}

/// What the HTTP handlers share.
#[derive(Clone)]
pub struct RelayState {
    /// Every coded frame, as it is muxed; each live client subscribes.
    pub live: broadcast::Sender<Arc<LiveFrame>>,
    /// The counters `/metrics` renders.
    pub stats: Arc<Stats>,
    /// The sequence header each live stream starts with.
    pub seq: SequenceInfo,
    /// The segment directory `/segments` serves.
    pub segments: PathBuf,
    /// One permit per live client that may be served (`--max-clients`): each client holds
    /// its memory of the stream, so their number is bounded too.
    pub slots: Arc<Semaphore>,
    /// Turns true when ingest stops (a shutdown signal, or a segment that cannot be written):
    /// `/health` then answers 503, so a load balancer sends no new viewers.
    pub ingest_stopped: watch::Receiver<bool>,
}

#[derive(Clone)]
struct AppState {
    relay: RelayState,
    stop: watch::Receiver<bool>,
}

/// Serves until `stop` turns true; live streams end then too.
pub async fn serve(listener: LimitedListener, relay: RelayState, stop: watch::Receiver<bool>) {
    let app = Router::new()
        .route("/live", get(live))
        .route("/metrics", get(metrics))
        .route("/health", get(health))
        .route("/segments", get(list_segments))
        // As a directory is usually asked for, too.
        .route("/segments/", get(list_segments))
        .route("/segments/{name}", get(segment))
        .with_state(AppState { relay, stop: stop.clone() });
    let mut s = stop;
    let _ = axum::serve(listener, app.into_make_service_with_connect_info::<LiveConnection>())
        .with_graceful_shutdown(async move {
            while !*s.borrow() {
                if s.changed().await.is_err() {
                    return;
                }
            }
        })
        .await;
}

/// A client's budget from its query string: one of `passes=K` (a whole number, or `all`),
/// `bytes=B` (a whole number) and `kbps=R`, with `fps=F` or else at `stream_fps`, the live
/// stream's frame rate. Two budgets at once, a key given twice or an `fps` with no `kbps` is
/// refused rather than read one way silently (`passes=1&bytes=100` used to mean `passes=1`,
/// and `passes=2.5` meant 2).
pub fn parse_budget(query: Option<&str>, stream_fps: Option<f64>) -> Result<Option<Budget>, String> {
    let mut passes = None;
    let mut bytes = None;
    let (mut kbps, mut fps) = (None, None);
    let mut all = false;
    let mut seen: Vec<&str> = Vec::new();
    for kv in query.unwrap_or("").split('&').filter(|s| !s.is_empty()) {
        let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
        if seen.contains(&k) {
            return Err(format!("{k} given twice"));
        }
        seen.push(k);
        let bad = || format!("bad value for {k}: {v:?}");
        let num = |v: &str| v.parse::<f64>().ok().filter(|x| x.is_finite() && *x >= 0.0).ok_or_else(bad);
        match k {
            "passes" if v == "all" => all = true,
            "passes" => passes = Some(v.parse::<u32>().map_err(|_| bad())?),
            "bytes" => bytes = Some(v.parse::<u64>().map_err(|_| bad())?),
            "kbps" => kbps = Some(num(v)?),
            "fps" => fps = Some(num(v)?),
            _ => return Err(format!("unknown parameter {k:?}")),
        }
    }
    if [passes.is_some() || all, bytes.is_some(), kbps.is_some()].iter().filter(|&&b| b).count() > 1 {
        return Err("give one budget: passes, bytes, or kbps (with fps)".into());
    }
    if fps.is_some() && kbps.is_none() {
        return Err("fps goes with kbps".into());
    }
    Ok(match (passes, bytes, kbps) {
        (Some(k), _, _) => Some(Budget::Passes(k)),
        (_, Some(b), _) => Some(Budget::BytesPerFrame(b)),
        (_, _, Some(kbps)) => Some(BudgetRequest::Rate { kbps, fps }.resolve(stream_fps)?),
        _ => None,
    })
}

/// Decrements the client gauge when a live stream ends, however it ends.
/// A live client's place in the counts, and what it was sent and skipped, logged when it leaves.
struct ClientGuard {
    stats: Arc<Stats>,
    frames: u64,
    dropped: u64,
    connection: LiveConnection,
}

impl Drop for ClientGuard {
    fn drop(&mut self) {
        self.connection.0.store(false, Relaxed);
        self.stats.clients.fetch_sub(1, Relaxed);
        tracing::info!(frames = self.frames, dropped = self.dropped, "live client left");
    }
}

async fn live(State(app): State<AppState>, ConnectInfo(connection): ConnectInfo<LiveConnection>, uri: Uri) -> Response {
    let budget = match parse_budget(uri.query(), app.relay.seq.frame_rate()) {
        Ok(b) => b,
        Err(e) => return (StatusCode::BAD_REQUEST, e).into_response(),
    };
    let stats = app.relay.stats.clone();
    let Ok(slot) = app.relay.slots.clone().try_acquire_owned() else {
        stats.clients_refused.fetch_add(1, Relaxed);
        tracing::warn!("live client refused: --max-clients reached");
        return (StatusCode::SERVICE_UNAVAILABLE, "too many live clients").into_response();
    };
    let mut rx = app.relay.live.subscribe();
    let mut stop = app.stop.clone();
    let mut head = SIGNATURE.to_vec();
    chunk::write(&mut head, ChunkType::SequenceHeader, 0, 0, &sequence_payload(&app.relay.seq));
    stats.clients.fetch_add(1, Relaxed);
    tracing::info!(?budget, "live client joined");
    let body = async_stream::stream! {
        connection.0.store(true, Relaxed);
        let mut client = ClientGuard { stats: stats.clone(), frames: 0, dropped: 0, connection };
        let _slot = slot;
        yield Ok::<Bytes, std::io::Error>(Bytes::from(head));
        loop {
            let next = tokio::select! {
                r = rx.recv() => r,
                _ = stop.changed() => break,
            };
            match next {
                Ok(f) => {
                    let k = budget.map_or(f.parts.passes.len(), |b| truncate::passes_to_keep(f.index, &f.parts, b));
                    let mut out = Vec::new();
                    ZtmMuxer::<Vec<u8>>::frame_chunks(f.index, &truncate::cut(&f.parts, k), &mut out);
                    stats.bytes_out.fetch_add(out.len() as u64, Relaxed);
                    client.frames += 1;
                    yield Ok(Bytes::from(out));
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    stats.frames_dropped.fetch_add(n, Relaxed);
                    // A slow client lags again and again: its first drop is a warning, the
                    // rest are counted (and logged at debug) so that 20 of them do not flood
                    // the log; it leaves with its totals.
                    if client.dropped == 0 {
                        tracing::warn!(skipped = n, "slow live client: frames dropped (more are counted, not logged)");
                    } else {
                        tracing::debug!(skipped = n, "slow live client: frames dropped");
                    }
                    client.dropped += n;
                }
                Err(broadcast::error::RecvError::Closed) => break,
            }
        }
    };
    ([(header::CONTENT_TYPE, "application/vnd.ztmesh")], Body::from_stream(body)).into_response()
}

async fn health(State(app): State<AppState>) -> Response {
    if *app.relay.ingest_stopped.borrow() {
        (StatusCode::SERVICE_UNAVAILABLE, "draining\n").into_response()
    } else {
        "ok\n".into_response()
    }
}

async fn metrics(State(app): State<AppState>) -> Response {
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], app.relay.stats.render()).into_response()
}

async fn list_segments(State(app): State<AppState>) -> Response {
    let mut names: Vec<String> = std::fs::read_dir(&app.relay.segments)
        .map(|rd| {
            rd.filter_map(|e| e.ok()?.file_name().into_string().ok())
                .filter(|n| n.starts_with("segment_") && n.ends_with(".ztm"))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names.join("\n").into_response()
}

/// What a `Range` header asks of a body of `len` bytes (RFC 9110 §14).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RangeRequest {
    /// Serve the whole body (200): the header is one the server ignores, as §14.2 lets it:
    /// a unit other than `bytes` (which it *must* ignore), a malformed range set, or several
    /// ranges (served whole rather than as a multipart body).
    Whole,
    /// The inclusive byte range to serve (206).
    Part(u64, u64),
    /// A well-formed single range that the body cannot satisfy (416).
    Unsatisfiable,
}

/// Parses `bytes=a-b`, `bytes=a-` or `bytes=-n` (the unit in any case, §14.1) against a length.
pub fn parse_range(h: &str, len: u64) -> RangeRequest {
    let Some((unit, set)) = h.split_once('=') else { return RangeRequest::Whole };
    if !unit.trim().eq_ignore_ascii_case("bytes") || set.contains(',') {
        return RangeRequest::Whole;
    }
    let Some((a, b)) = set.trim().split_once('-') else { return RangeRequest::Whole };
    // Digits, saturating: a number past u64 is past any body's length.
    let number =
        |s: &str| (!s.is_empty() && s.bytes().all(|c| c.is_ascii_digit())).then(|| s.parse().unwrap_or(u64::MAX));
    let range = match (a.trim(), b.trim()) {
        // A suffix longer than the body is the whole body; a suffix of 0 bytes asks for nothing.
        ("", n) => match number(n) {
            Some(n) => (n > 0 && len > 0).then(|| (len - n.min(len), len - 1)),
            None => return RangeRequest::Whole,
        },
        (s, e) => {
            let (Some(first), Some(last)) = (number(s), if e.is_empty() { Some(u64::MAX) } else { number(e) }) else {
                return RangeRequest::Whole;
            };
            // A last byte before the first is not a valid range-spec (§14.1.2).
            if last < first {
                return RangeRequest::Whole;
            }
            (first < len).then(|| (first, last.min(len - 1)))
        }
    };
    range.map_or(RangeRequest::Unsatisfiable, |(s, e)| RangeRequest::Part(s, e))
}

/// Streams `r` in 64 KiB chunks, so that serving a segment holds one chunk per request, not
/// the whole file.
fn file_body(mut r: impl tokio::io::AsyncRead + Send + Unpin + 'static) -> Body {
    use tokio::io::AsyncReadExt;
    Body::from_stream(async_stream::stream! {
        let mut buf = vec![0u8; 64 << 10];
        loop {
            match r.read(&mut buf).await {
                Ok(0) => break,
                Ok(n) => yield Ok::<Bytes, std::io::Error>(Bytes::copy_from_slice(&buf[..n])),
                Err(e) => {
                    yield Err(e);
                    break;
                }
            }
        }
    })
}

async fn segment(State(app): State<AppState>, Path(name): Path<String>, headers: HeaderMap) -> Response {
    use tokio::io::{AsyncReadExt, AsyncSeekExt};
    let missing = || (StatusCode::NOT_FOUND, "no such segment").into_response();
    if !(name.starts_with("segment_") && name.ends_with(".ztm")) || name.contains('/') || name.contains("..") {
        return missing();
    }
    let Ok(mut file) = tokio::fs::File::open(app.relay.segments.join(&name)).await else { return missing() };
    let len = match file.metadata().await {
        Ok(m) if m.is_file() => m.len(),
        _ => return missing(),
    };
    // Closed segments are never written again (they were renamed into place), so the length
    // read here is the length served.
    let ranges = (header::ACCEPT_RANGES, "bytes".to_string());
    // A header that is not text is one more that the server ignores.
    let request =
        headers.get(header::RANGE).and_then(|v| v.to_str().ok()).map_or(RangeRequest::Whole, |r| parse_range(r, len));
    match request {
        RangeRequest::Whole => ([(header::CONTENT_LENGTH, len.to_string()), ranges], file_body(file)).into_response(),
        RangeRequest::Part(s, e) => {
            if file.seek(std::io::SeekFrom::Start(s)).await.is_err() {
                return (StatusCode::INTERNAL_SERVER_ERROR, "cannot read the segment").into_response();
            }
            let n = e - s + 1;
            (
                StatusCode::PARTIAL_CONTENT,
                [
                    (header::CONTENT_RANGE, format!("bytes {s}-{e}/{len}")),
                    (header::CONTENT_LENGTH, n.to_string()),
                    ranges,
                ],
                file_body(file.take(n)),
            )
                .into_response()
        }
        RangeRequest::Unsatisfiable => {
            (StatusCode::RANGE_NOT_SATISFIABLE, [(header::CONTENT_RANGE, format!("bytes */{len}"))]).into_response()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_ranges() {
        use RangeRequest::{Part, Unsatisfiable, Whole};
        assert_eq!(parse_range("bytes=0-9", 100), Part(0, 9));
        assert_eq!(parse_range("bytes=90-", 100), Part(90, 99));
        assert_eq!(parse_range("bytes=-10", 100), Part(90, 99));
        assert_eq!(parse_range("bytes=-1000", 100), Part(0, 99));
        assert_eq!(parse_range("bytes=50-500", 100), Part(50, 99));
        assert_eq!(parse_range("Bytes=0-9", 100), Part(0, 9), "the unit is case-insensitive");
        assert_eq!(parse_range("bytes=0-99999999999999999999999", 100), Part(0, 99));
        assert_eq!(parse_range("bytes=100-", 100), Unsatisfiable);
        assert_eq!(parse_range("bytes=-0", 100), Unsatisfiable);
        assert_eq!(parse_range("bytes=0-0", 0), Unsatisfiable);
        assert_eq!(parse_range("bytes=99999999999999999999999-", 100), Unsatisfiable);
        // Ignored, so the whole body: an unknown unit (RFC 9110 §14.2: must be ignored), an
        // invalid range (last before first), malformed specs, and several ranges.
        for h in [
            "items=0-1",
            "bytes=5-2",
            "bytes=-",
            "bytes=a-9",
            "bytes=0-9x",
            "bytes 0-9",
            "bytes=0-9,20-29",
            "bytes=+1-2",
        ] {
            assert_eq!(parse_range(h, 100), Whole, "{h}");
        }
    }

    #[test]
    fn verify_budgets() {
        let parse = |q: Option<&str>| parse_budget(q, Some(30.0));
        assert_eq!(parse(Some("passes=1")), Ok(Some(Budget::Passes(1))));
        assert_eq!(parse(Some("passes=all")), Ok(None));
        assert_eq!(parse(None), Ok(None));
        assert_eq!(parse(Some("bytes=5000")), Ok(Some(Budget::BytesPerFrame(5000))));
        assert_eq!(parse(Some("kbps=800&fps=10")), Ok(Some(Budget::BytesPerFrame(10000))));
        // A bit rate alone is at the stream's frame rate: 800 kbit/s at 20 frames/s.
        assert_eq!(parse_budget(Some("kbps=800"), Some(20.0)), Ok(Some(Budget::BytesPerFrame(5000))));
        assert!(parse_budget(Some("kbps=800"), None).unwrap_err().contains("no frame rate"));
        assert!(parse(Some("kbps=800&fps=0")).unwrap_err().contains("frame rate above 0"));
        assert!(parse(Some("bogus=1")).is_err());
        // One budget, each key once, whole numbers where a count is asked for.
        for q in
            ["passes=1&bytes=100", "passes=all&kbps=8&fps=1", "bytes=1&kbps=8&fps=1", "passes=1&passes=2", "fps=30"]
        {
            assert!(parse(Some(q)).is_err(), "{q}");
        }
        for q in ["passes=2.5", "bytes=1e3", "passes=-1", "bytes="] {
            assert!(parse(Some(q)).unwrap_err().starts_with("bad value"), "{q}");
        }
    }

    /// RFC 9110's single byte range, `bytes=a-b`, `bytes=a-` or `bytes=-n`, against a length:
    /// the model the parser is checked against.
    fn model_range(a: Option<u64>, b: Option<u64>, len: u64) -> RangeRequest {
        let part = |r: Option<(u64, u64)>| r.map_or(RangeRequest::Unsatisfiable, |(s, e)| RangeRequest::Part(s, e));
        match (a, b) {
            (None, Some(n)) => part((n > 0 && len > 0).then(|| (len - n.min(len), len - 1))),
            (Some(a), None) => part((a < len).then(|| (a, len - 1))),
            (Some(a), Some(b)) if b < a => RangeRequest::Whole,
            (Some(a), Some(b)) => part((a < len).then(|| (a, b.min(len - 1)))),
            (None, None) => RangeRequest::Whole,
        }
    }

    proptest::proptest! {
        /// Any header, any length: never a panic, and a range that is returned lies in the body.
        #[test]
        fn any_range_header_is_refused_or_in_bounds(
            h in "(bytes=|items=)? ?[0-9]{0,4} ?-? ?[0-9]{0,4} ?(,[-0-9]{0,4})?|\\PC{0,40}",
            len in 0u64..2000,
        ) {
            if let RangeRequest::Part(s, e) = parse_range(&h, len) {
                proptest::prop_assert!(s <= e && e < len, "{h:?} against {len}: {s}..={e}");
            }
        }

        /// Well-formed ranges, at and around the body's ends: what RFC 9110 says.
        #[test]
        fn well_formed_ranges_follow_the_rfc(
            a in proptest::option::of(0u64..300),
            b in proptest::option::of(0u64..300),
            len in 0u64..200,
            pad in proptest::bool::ANY,
        ) {
            let sp = if pad { " " } else { "" };
            let h = format!("bytes={sp}{}-{}{sp}", a.map_or(String::new(), |x| x.to_string()), b.map_or(String::new(), |x| x.to_string()));
            proptest::prop_assert_eq!(parse_range(&h, len), model_range(a, b, len), "{:?} against {}", h, len);
            let upper = h.replacen("bytes", "BYTES", 1);
            proptest::prop_assert_eq!(parse_range(&upper, len), model_range(a, b, len), "{:?}", upper);
            // Several ranges are served as the whole body.
            let two = format!("{h},0-0");
            proptest::prop_assert_eq!(parse_range(&two, len), RangeRequest::Whole, "{:?}", two);
        }

        /// Any query string: a budget or an error naming the parameter, never a panic.
        #[test]
        fn any_query_gives_a_budget_or_an_error(q in "[a-z=&0-9.eE+-]{0,40}|\\PC{0,40}") {
            if let Err(e) = parse_budget(Some(&q), Some(30.0)) {
                proptest::prop_assert!(!e.is_empty());
            }
        }
    }
}
