//! Frame ingest: a watched directory, a TCP socket, stdin.
//!
//! **Directory**: mesh files (OBJ, PLY, GLB/glTF by extension) whose names end in a number are
//! taken in numeric order. A file is taken only once it is complete: its size and modification
//! time must be unchanged over `settle` (a writer still appending changes one of them), and files
//! under other names (`frame_0007.ply.tmp`, the usual write-then-rename) are ignored until
//! renamed. **Socket and stdin**: each frame is a 4-byte big-endian length and then a mesh file;
//! the format is detected from its first bytes (`ply`, `glTF`, else OBJ). A length above
//! [`MAX_FRAME_BYTES`] ends the connection. At most `max_connections` TCP connections are read
//! at once ([`accept_framed`]); one more is closed at once, logged and counted.
//!
//! **Receipts**: a TCP connection that opens with [`RECEIPTS_MAGIC`] (`ZTR1`, before its first
//! frame) is told what became of each of its frames, one text line per frame on the same
//! connection ([`Receipt`]): `stored N SEGMENT INDEX` once frame N (counted from 0 on this
//! connection) is in a closed segment, fsynced and renamed into place, or `rejected N REASON`.
//! So a sender can keep each frame until it is stored and, after a daemon crash, send again
//! the ones that are not. Without the magic nothing is written back. A frame in flight at a
//! crash gets no receipt; shutdown sends the receipts of the frames it drains.

use super::journal::{FileId, Finished};
use super::stats::Stats;
use super::{ACCEPT_RETRY, AcceptFailures};
use crate::mesh::MeshFormat;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant, SystemTime};
use tokio::io::{AsyncRead, AsyncReadExt};
use tokio::sync::{Semaphore, mpsc};

/// Largest frame accepted over a socket, stdin or from a watched file, by default
/// ([`super::ServeConfig::max_frame_bytes`]), and at most.
pub const MAX_FRAME_BYTES: u32 = 256 << 20;

/// The 4 bytes a TCP ingest connection may open with to ask for [`Receipt`]s. Read as a
/// frame length it is above any frame limit, so a plain framed stream never starts with it.
pub const RECEIPTS_MAGIC: [u8; 4] = *b"ZTR1";
const _: () = assert!(u32::from_be_bytes(RECEIPTS_MAGIC) > MAX_FRAME_BYTES);

/// Receipts queued for one connection at most: a client that asked for receipts but reads none
/// loses the newest beyond these (counted in `ingest_receipts_dropped_total`); ingest and the
/// coder never wait for it.
pub const RECEIPT_QUEUE: usize = 1024;

/// How long one receipt may take to be written to a client that is not reading them before
/// the daemon gives up on that connection's receipts.
pub const RECEIPT_WRITE_TIMEOUT: Duration = Duration::from_secs(30);

/// What a frame's sender is told once the frame is finished: stored or rejected (see the
/// module docs). Used once; a receipt dropped unsent (a frame lost in a crash or a failed
/// segment write) tells nothing, and the sender keeps the frame.
#[derive(Debug)]
pub struct Receipt {
    /// The frame's number on its connection, from 0.
    n: u64,
    tx: mpsc::Sender<String>,
    stats: Arc<Stats>,
}

impl Receipt {
    /// The frame is stream frame `index` of `segment` (a file name in the output directory),
    /// which is closed: fsynced and renamed into place.
    pub fn stored(self, segment: &str, index: u32) {
        self.send(format!("stored {} {segment} {index}\n", self.n));
    }

    /// The frame was not coded; `reason` says why (on one line).
    pub fn rejected(self, reason: &str) {
        let reason: String = reason.chars().map(|c| if c.is_control() { ' ' } else { c }).take(400).collect();
        self.send(format!("rejected {} {reason}\n", self.n));
    }

    fn send(&self, line: String) {
        // Full: the client reads too few; closed: its writer gave up on it. Either way the
        // line is not delivered.
        if self.tx.try_send(line).is_err() {
            self.stats.receipts_dropped.fetch_add(1, Relaxed);
        }
    }
}

/// Writes a connection's receipts as they come, until every [`Receipt`] and the reader are
/// done with the channel. A client that takes none for [`RECEIPT_WRITE_TIMEOUT`], or has gone,
/// gets no more. `_done` is held until then, so that shutdown can wait for the last receipts.
pub async fn write_receipts<W: tokio::io::AsyncWrite + Unpin>(
    mut w: W,
    mut rx: mpsc::Receiver<String>,
    stats: Arc<Stats>,
    _done: mpsc::Sender<()>,
) {
    use tokio::io::AsyncWriteExt;
    while let Some(line) = rx.recv().await {
        match tokio::time::timeout(RECEIPT_WRITE_TIMEOUT, w.write_all(line.as_bytes())).await {
            Ok(Ok(())) => {}
            Ok(Err(_)) | Err(_) => {
                // This one and whatever is still queued are lost to the client.
                rx.close();
                let mut lost = 1;
                while rx.recv().await.is_some() {
                    lost += 1;
                }
                stats.receipts_dropped.fetch_add(lost, Relaxed);
                tracing::warn!(lost, "ingest client not taking its receipts; giving up on them");
                return;
            }
        }
    }
    let _ = tokio::time::timeout(RECEIPT_WRITE_TIMEOUT, w.shutdown()).await;
}

/// A frame's bytes as ingest delivers them.
#[derive(Debug)]
pub struct RawFrame {
    /// Where it came from, for logs: a file name or `tcp:ADDR#N`.
    pub name: String,
    /// The mesh format, from the bytes themselves ([`sniff`]).
    pub format: MeshFormat,
    /// The file's bytes, unparsed.
    pub bytes: Vec<u8>,
    /// When ingest took it, for the latency counters.
    pub arrived: Instant,
    /// For a watched file, what the journal records once its frame is finished.
    pub file: Option<FileId>,
    /// For a TCP frame whose connection asked for receipts, its receipt.
    pub receipt: Option<Receipt>,
}

/// The format of a mesh file from its first bytes.
pub fn sniff(bytes: &[u8]) -> MeshFormat {
    if bytes.starts_with(b"ply") {
        MeshFormat::Ply
    } else if bytes.starts_with(b"glTF") {
        MeshFormat::Glb
    } else if bytes.first() == Some(&b'{') {
        MeshFormat::Gltf
    } else {
        MeshFormat::Obj
    }
}

fn frame_number(path: &Path) -> Option<u64> {
    MeshFormat::from_path(path)?;
    crate::io::frames::stem_number(path)
}

/// How long a settled frame file waits for a lower-numbered one that is still being written:
/// frames are taken in numeric order unless an earlier one takes longer than this to settle
/// (a writer that stalled), so that one slow file cannot hold the stream for ever.
pub const ORDER_HOLD: Duration = Duration::from_secs(10);

/// A frame file not taken yet.
#[derive(Debug)]
struct Pending {
    number: u64,
    len: u64,
    mtime: SystemTime,
    /// Since when its size and time have been what they are.
    unchanged_since: Instant,
    first_seen: Instant,
    /// The latest scan that listed it.
    scan: u64,
}

/// What the directory watcher knows between scans: the files it has taken, and for the others
/// their size and modification time and since when they have been unchanged.
///
/// Entries are kept only for files that the latest scan listed, so this stays as large as the
/// directory is, however long the daemon runs (a capture rig that removes consumed frames
/// leaves it near empty). A file that is removed and later written again under the same name
/// is therefore a new frame.
#[derive(Debug, Default)]
pub struct DirState {
    taken: HashMap<PathBuf, u64>,
    seen: HashMap<PathBuf, Pending>,
    /// Until the first scan: the files an earlier run finished (the journal's), by name, with
    /// their size and time then.
    finished: Finished,
    scan: u64,
    /// Files taken while another listed file had their number, with that file and the number,
    /// until [`DirState::take_shared_numbers`].
    shared: Vec<(PathBuf, PathBuf, u64)>,
}

impl DirState {
    /// A watcher that resumes after an earlier run: a file in `finished` (by name, from the
    /// [`super::journal::Journal`]) is not taken again if its size and time are unchanged.
    pub fn resuming(finished: Finished) -> DirState {
        DirState { finished, ..DirState::default() }
    }

    /// Whether `path` was taken already (its size and time need not be looked up).
    pub fn is_taken(&self, path: &Path) -> bool {
        self.taken.contains_key(path)
    }

    /// One scan's listing: every frame-named file with its size and modification time (`None`
    /// for a file already taken), at `now`. Returns the files that have been unchanged for
    /// `settle` and are not taken yet, in numeric order, and marks them taken. A settled file
    /// numbered above one that is still changing stays back, for up to [`ORDER_HOLD`] after the
    /// earlier one was first seen, so that a slowly written frame is not overtaken.
    pub fn scan(
        &mut self,
        listing: impl IntoIterator<Item = (PathBuf, Option<(u64, SystemTime)>)>,
        now: Instant,
        settle: Duration,
    ) -> Vec<PathBuf> {
        self.scan += 1;
        let scan = self.scan;
        let mut ready: Vec<(u64, PathBuf)> = Vec::new();
        // Every listed frame file's number (numbers only: a rig that keeps its frames lists
        // a hundred thousand files at every scan).
        let mut numbers: Vec<u64> = Vec::new();
        for (path, state) in listing {
            let Some(n) = frame_number(&path) else { continue };
            numbers.push(n);
            if let Some(at) = self.taken.get_mut(&path) {
                *at = scan;
                continue;
            }
            let Some((len, mtime)) = state else { continue };
            if !self.finished.is_empty() {
                let name = path.file_name().and_then(|n| n.to_str());
                if name.and_then(|n| self.finished.get(n)) == Some(&(len, mtime)) {
                    self.taken.insert(path, scan);
                    continue;
                }
            }
            match self.seen.get_mut(&path) {
                Some(e) if (e.len, e.mtime) == (len, mtime) => {
                    e.scan = scan;
                    if now.duration_since(e.unchanged_since) >= settle {
                        ready.push((n, path));
                    }
                }
                Some(e) => (e.len, e.mtime, e.unchanged_since, e.scan) = (len, mtime, now, scan),
                None => {
                    let p = Pending { number: n, len, mtime, unchanged_since: now, first_seen: now, scan };
                    self.seen.insert(path, p);
                }
            }
        }
        self.taken.retain(|_, at| *at == scan);
        self.seen.retain(|_, e| e.scan == scan);
        // What the first scan did not list is gone; what it did is in `taken` or `seen` now.
        self.finished = HashMap::new();
        // The lowest-numbered file still being written, unless it has been for too long.
        let hold = self
            .seen
            .values()
            .filter(|e| now.duration_since(e.unchanged_since) < settle && now.duration_since(e.first_seen) < ORDER_HOLD)
            .map(|e| e.number)
            .min();
        ready.retain(|(n, _)| hold.is_none_or(|h| *n < h));
        ready.sort();
        // Two files of one number (`f_1.ply` beside `f_01.ply`, or one frame in two formats) are
        // both taken, as two frames; `encode` refuses such inputs, so the operator is told.
        for (n, p) in &ready {
            if numbers.iter().filter(|&m| m == n).nth(1).is_none() {
                continue;
            }
            // Rare, so the other file is looked for among all the remembered ones.
            let mut others = self.taken.keys().chain(self.seen.keys());
            if let Some(other) = others.find(|q| *q != p && frame_number(q) == Some(*n)) {
                self.shared.push((p.clone(), other.clone(), *n));
            }
        }
        ready
            .into_iter()
            .map(|(_, p)| {
                self.seen.remove(&p);
                self.taken.insert(p.clone(), scan);
                p
            })
            .collect()
    }

    /// The files taken since the last call while another listed file had their number: each
    /// with that other file and the number.
    pub fn take_shared_numbers(&mut self) -> Vec<(PathBuf, PathBuf, u64)> {
        std::mem::take(&mut self.shared)
    }

    /// Files remembered (taken or waiting to settle).
    pub fn len(&self) -> usize {
        self.taken.len() + self.seen.len()
    }

    /// Whether no file is remembered.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Watches `dir` until `stop` fires, sending complete frame files in numeric order (a settled
/// file waits for a lower-numbered one still being written, up to [`ORDER_HOLD`]).
///
/// A file that cannot be read, or is larger than `max_frame` bytes, is logged with the reason
/// and counted as a frame taken and failed. Shutdown stops the scan at the next file: the files
/// not yet sent are not taken.
pub async fn watch_dir(
    dir: PathBuf,
    mut state: DirState,
    settle: Duration,
    max_frame: u32,
    stats: Arc<Stats>,
    tx: mpsc::Sender<RawFrame>,
    mut stop: tokio::sync::watch::Receiver<bool>,
) {
    // Why the directory could not be listed at the last scan, if it could not: logged when that
    // starts (a mistyped --watch would otherwise leave a daemon that silently takes nothing)
    // and when it ends, not at every scan.
    let mut unlisted: Option<std::io::ErrorKind> = None;
    loop {
        if *stop.borrow() {
            return;
        }
        // A directory that cannot be listed (not yet created, briefly unmounted) is tried again
        // at the next scan, and what was known about it is kept.
        let scan_started = Instant::now();
        let mut listed_in = Duration::ZERO;
        let listed = tokio::fs::read_dir(&dir).await;
        match (&listed, unlisted) {
            (Err(e), last) if last != Some(e.kind()) => {
                tracing::warn!(dir = %dir.display(), error = %e, "watched directory cannot be listed; trying again at every scan");
                unlisted = Some(e.kind());
            }
            (Ok(_), Some(_)) => {
                tracing::info!(dir = %dir.display(), "watched directory can be listed again");
                unlisted = None;
            }
            _ => {}
        }
        if let Ok(mut rd) = listed {
            let mut listing = Vec::new();
            while let Ok(Some(e)) = rd.next_entry().await {
                let path = e.path();
                if frame_number(&path).is_none() {
                    continue;
                }
                // Taken files are only listed (a rig that keeps its frames would otherwise cost
                // a stat per file per scan); the others need their size and time.
                let state = if state.is_taken(&path) {
                    None
                } else {
                    let Ok(meta) = e.metadata().await else { continue };
                    Some((meta.len(), meta.modified().unwrap_or(SystemTime::UNIX_EPOCH)))
                };
                listing.push((path, state));
            }
            let settled = state.scan(listing, Instant::now(), settle);
            listed_in = scan_started.elapsed();
            for (path, other, n) in state.take_shared_numbers() {
                tracing::warn!(
                    file = %path.display(),
                    other = %other.display(),
                    number = n,
                    "frame file has the number of another file in the watched directory; each is coded as a frame of its own"
                );
            }
            for path in settled {
                let name = path.display().to_string();
                let (bytes, file) = match read_frame_file(&path, max_frame).await {
                    Ok(b) => b,
                    Err(reason) => {
                        stats.frames_in.fetch_add(1, Relaxed);
                        stats.frames_failed.fetch_add(1, Relaxed);
                        tracing::warn!(file = %name, reason = %reason, "frame file skipped");
                        continue;
                    }
                };
                let format = MeshFormat::from_path(&path).unwrap_or(MeshFormat::Obj);
                let frame = RawFrame { name, format, bytes, arrived: Instant::now(), file, receipt: None };
                tokio::select! {
                    sent = tx.send(frame) => if sent.is_err() { return },
                    _ = stop.changed() => return,
                }
            }
        }
        tokio::select! {
            _ = tokio::time::sleep(scan_interval(settle, listed_in)) => {}
            _ = stop.changed() => {}
        }
    }
}

/// The pause between two scans of a watched directory: a tenth of a second at most (less for a
/// short settle time, never under 10 ms), and at least four times what listing the directory
/// took, so that a rig that keeps its frames (a hundred thousand files after an hour at 30
/// frames/s) costs the watcher at most a fifth of a core, at the price of a later take.
pub fn scan_interval(settle: Duration, listed_in: Duration) -> Duration {
    settle.min(Duration::from_millis(100)).max(Duration::from_millis(10)).max(4 * listed_in)
}

/// A settled frame file's bytes, or why it cannot be a frame: unreadable (a directory under a
/// frame's name, no permission), or over `max_frame` bytes, which is checked before reading
/// and again while reading (in case it grew).
async fn read_frame_file(path: &Path, max_frame: u32) -> std::result::Result<(Vec<u8>, Option<FileId>), String> {
    let limit = max_frame as u64;
    let too_large = |n: u64| format!("{n} bytes is over the {limit}-byte frame limit");
    let file = tokio::fs::File::open(path).await.map_err(|e| format!("cannot open it: {e}"))?;
    let meta = file.metadata().await.map_err(|e| format!("cannot stat it: {e}"))?;
    let len = meta.len();
    // The file as it was opened: the size and time the journal will match it by.
    let id = match (path.file_name().and_then(|n| n.to_str()), meta.modified()) {
        (Some(name), Ok(modified)) => Some(FileId { name: name.to_string(), len, modified }),
        _ => None,
    };
    if len > limit {
        return Err(too_large(len));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit + 1).read_to_end(&mut bytes).await.map_err(|e| format!("cannot read it: {e}"))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    // A file that changed while it was read is not journaled: the next run takes it again.
    let id = id.filter(|_| bytes.len() as u64 == len);
    Ok((bytes, id))
}

/// TCP ingest: accepts connections until `stop` fires and reads each one's frames
/// ([`read_framed`]), at most `max_connections` at a time, so ingest holds at most that many
/// frames in arrival. A connection beyond the limit is closed at once, logged and counted. One
/// that asked for receipts counts until its last receipt is written.
///
/// Each connection's receipts, if it asks for them, are written by a task of their own that
/// holds a clone of `receipts_done` until they are all out.
pub async fn accept_framed(
    listener: tokio::net::TcpListener,
    max_connections: usize,
    max_frame: u32,
    stats: Arc<Stats>,
    tx: mpsc::Sender<RawFrame>,
    mut stop: tokio::sync::watch::Receiver<bool>,
    receipts_done: mpsc::Sender<()>,
) {
    let slots = Arc::new(Semaphore::new(max_connections));
    let mut failures = AcceptFailures::new("ingest");
    loop {
        let accepted = tokio::select! {
            r = listener.accept() => r,
            _ = stop.changed() => return,
        };
        match accepted {
            Ok((sock, peer)) => {
                failures.accepted();
                let Ok(slot) = slots.clone().try_acquire_owned() else {
                    stats.ingest_refused.fetch_add(1, Relaxed);
                    tracing::warn!(%peer, limit = max_connections, "ingest connection refused: --max-ingest-connections are open already");
                    continue;
                };
                stats.ingest_connections.fetch_add(1, Relaxed);
                let (tx, stop, stats) = (tx.clone(), stop.clone(), stats.clone());
                let (rd, wr) = sock.into_split();
                let (receipt_tx, receipt_rx) = mpsc::channel(RECEIPT_QUEUE);
                // The connection, and its slot, last until its last receipt is out: the
                // writer holds its socket's write half until then, so the limit bounds the
                // descriptors ingest holds, receipts and all.
                let (done, writer_stats) = (receipts_done.clone(), stats.clone());
                tokio::spawn(async move {
                    write_receipts(wr, receipt_rx, writer_stats.clone(), done).await;
                    writer_stats.ingest_connections.fetch_sub(1, Relaxed);
                    drop(slot);
                });
                tokio::spawn(async move {
                    let source = format!("tcp:{peer}");
                    read_framed(rd, source, max_frame, stats, tx, stop, Some(receipt_tx)).await;
                });
            }
            // A failed accept used to end TCP ingest for the rest of the run.
            Err(e) => {
                failures.failed(&e);
                tokio::select! {
                    _ = tokio::time::sleep(ACCEPT_RETRY) => {}
                    _ = stop.changed() => return,
                }
            }
        }
    }
}

/// Reads length-prefixed frames from a byte stream until it ends or `stop` fires.
///
/// A frame announced over `max_frame` bytes, and one the stream ends inside, are logged and
/// counted as taken and failed, and end the connection (what follows cannot be framed).
/// `receipts` is where this stream's receipts go if it opens with [`RECEIPTS_MAGIC`] (`None`
/// for a source with no way back, stdin: there the magic is logged and ignored).
pub async fn read_framed<R: AsyncRead + Unpin>(
    mut r: R,
    source: String,
    max_frame: u32,
    stats: Arc<Stats>,
    tx: mpsc::Sender<RawFrame>,
    mut stop: tokio::sync::watch::Receiver<bool>,
    receipts: Option<mpsc::Sender<String>>,
) {
    let mut asked = false;
    let mut n = 0u64;
    loop {
        let mut len = [0u8; 4];
        let read = tokio::select! {
            r = r.read_exact(&mut len) => r,
            _ = stop.changed() => return,
        };
        if read.is_err() {
            return;
        }
        if n == 0 && !asked && len == RECEIPTS_MAGIC {
            asked = true;
            if receipts.is_none() {
                tracing::warn!(source = %source, "receipts asked for on a source that cannot carry them; going on without");
            }
            continue;
        }
        // Not asked for: nothing is written back. (The sender is kept all the same: the
        // connection stays as it was, open both ways, until this loop ends.)
        let receipt = receipts.as_ref().filter(|_| asked).map(|tx| Receipt { n, tx: tx.clone(), stats: stats.clone() });
        let name = format!("{source}#{n}");
        n += 1;
        // An HTTP request's first bytes read as a length far over any limit: say what it is
        // (a browser or curl pointed at the ingest port instead of the relay's).
        let http = matches!(&len, b"GET " | b"HEAD" | b"POST" | b"PUT " | b"OPTI");
        let len = u32::from_be_bytes(len);
        let failed = |why: &str, receipt: Option<Receipt>| {
            stats.frames_in.fetch_add(1, Relaxed);
            stats.frames_failed.fetch_add(1, Relaxed);
            tracing::warn!(frame = %name, len, "{why}");
            if let Some(r) = receipt {
                r.rejected(why);
            }
        };
        if len > max_frame {
            if http {
                failed(
                    "an HTTP request on the TCP ingest port, not a frame (the relay serves HTTP on --listen); closing the connection",
                    receipt,
                );
            } else {
                failed("frame length above the limit; closing the connection", receipt);
            }
            return;
        }
        // Read as the bytes arrive rather than into a buffer of the announced length: a peer
        // that announces 256 MiB and sends nothing would otherwise get that much allocated, per
        // connection.
        let mut bytes = Vec::with_capacity((len as usize).min(1 << 20));
        // Shutdown does not wait for a frame still arriving: a stalled sender would hold the
        // daemon for ever. Such a frame was never taken, so no frame taken is lost.
        let mut body = (&mut r).take(len as u64);
        let got = tokio::select! {
            got = body.read_to_end(&mut bytes) => Some(got),
            _ = stop.changed() => None,
        };
        let Some(got) = got else {
            tracing::warn!(source = %source, got = bytes.len(), len, "shutdown: dropping a frame still arriving");
            return;
        };
        if got.is_err() || bytes.len() != len as usize {
            failed("connection ended inside a frame", receipt);
            return;
        }
        let frame = RawFrame { name, format: sniff(&bytes), bytes, arrived: Instant::now(), file: None, receipt };
        if tx.send(frame).await.is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(name: &str, len: u64, t: u64) -> (PathBuf, Option<(u64, SystemTime)>) {
        (PathBuf::from(name), Some((len, SystemTime::UNIX_EPOCH + Duration::from_secs(t))))
    }

    /// A file is taken once unchanged for the settle time, once, in numeric order with the
    /// others of its scan; non-frame names are ignored.
    #[test]
    fn takes_settled_files_once_in_numeric_order() {
        let (mut d, t0, settle) = (DirState::default(), Instant::now(), Duration::from_millis(200));
        let at = |ms| t0 + Duration::from_millis(ms);
        let listing = || vec![file("f_10.ply", 5, 1), file("f_9.ply", 5, 1), file("notes.txt", 1, 1)];
        assert!(d.scan(listing(), at(0), settle).is_empty());
        assert!(d.scan(listing(), at(100), settle).is_empty());
        let got = d.scan(listing(), at(250), settle);
        assert_eq!(got, vec![PathBuf::from("f_9.ply"), PathBuf::from("f_10.ply")]);
        assert!(d.scan(listing(), at(500), settle).is_empty(), "taken once");
        // A file still growing is not taken until it stops.
        let mut growing = listing();
        growing.push(file("f_11.ply", 1, 2));
        assert!(d.scan(growing.clone(), at(600), settle).is_empty());
        growing[3] = file("f_11.ply", 2, 3);
        assert!(d.scan(growing.clone(), at(900), settle).is_empty());
        assert_eq!(d.scan(growing, at(1200), settle), vec![PathBuf::from("f_11.ply")]);
    }

    /// Two listed files of one number are both taken, each as a frame, and each is reported
    /// with the other; files of distinct numbers are not.
    #[test]
    fn files_of_one_number_are_both_taken_and_reported() {
        let (mut d, t0, settle) = (DirState::default(), Instant::now(), Duration::from_millis(10));
        let at = |ms| t0 + Duration::from_millis(ms);
        let listing = || vec![file("f_1.ply", 5, 1), file("f_01.ply", 5, 1), file("f_2.ply", 5, 1)];
        assert!(d.scan(listing(), at(0), settle).is_empty());
        let got = d.scan(listing(), at(50), settle);
        assert_eq!(got, ["f_01.ply", "f_1.ply", "f_2.ply"].map(PathBuf::from));
        let p = PathBuf::from;
        assert_eq!(d.take_shared_numbers(), vec![(p("f_01.ply"), p("f_1.ply"), 1), (p("f_1.ply"), p("f_01.ply"), 1)]);
        assert!(d.take_shared_numbers().is_empty(), "reported once");
        assert!(d.scan(listing(), at(100), settle).is_empty());
        assert!(d.take_shared_numbers().is_empty(), "nothing taken, nothing reported");
    }

    /// A settled file waits for a lower-numbered one still being written (before, f_2 went
    /// first and the stream's frames were out of order), but not for longer than ORDER_HOLD.
    #[test]
    fn a_settled_frame_waits_for_an_earlier_one_still_being_written() {
        let (mut d, t0, settle) = (DirState::default(), Instant::now(), Duration::from_millis(200));
        let at = |ms| t0 + Duration::from_millis(ms);
        // f_1 grows by one byte per scan until 1000 ms; f_2 is complete from the start.
        let listing = |ms: u64| vec![file("f_1.ply", 1 + ms.min(1000) / 100, 1), file("f_2.ply", 9, 1)];
        for ms in (0..=1000).step_by(100) {
            assert!(d.scan(listing(ms), at(ms), settle).is_empty(), "{ms} ms: f_2 waits for f_1");
        }
        assert!(d.scan(listing(1100), at(1100), settle).is_empty());
        assert_eq!(d.scan(listing(1200), at(1200), settle), vec![PathBuf::from("f_1.ply"), PathBuf::from("f_2.ply")]);
        // A file that never stops changing holds the later ones for ORDER_HOLD only.
        let mut d = DirState::default();
        let hold = ORDER_HOLD.as_millis() as u64;
        let listing = |ms: u64| vec![file("f_1.ply", ms, 1), file("f_2.ply", 9, 1)];
        let mut ms = 0;
        while ms < hold {
            assert!(d.scan(listing(ms), at(ms), settle).is_empty(), "{ms} ms");
            ms += 100;
        }
        assert_eq!(d.scan(listing(ms), at(ms), settle), vec![PathBuf::from("f_2.ply")]);
    }

    /// Resuming: a file an earlier run finished is not taken if its size and time are those
    /// the journal has; a changed one and an unknown one are. After the first scan the
    /// journal's entries are dropped, so a finished name written again later is a new frame.
    #[test]
    fn resuming_skips_the_files_an_earlier_run_finished() {
        let t = |s| SystemTime::UNIX_EPOCH + Duration::from_secs(s);
        let finished = [("f_0.ply", (5, t(1))), ("f_1.ply", (5, t(1))), ("f_9.ply", (5, t(1)))];
        let mut d = DirState::resuming(finished.into_iter().map(|(n, e)| (n.to_string(), e)).collect());
        let (t0, settle) = (Instant::now(), Duration::from_millis(10));
        let at = |ms| t0 + Duration::from_millis(ms);
        let listing = vec![file("w/f_0.ply", 5, 1), file("w/f_1.ply", 6, 1), file("w/f_2.ply", 5, 1)];
        assert!(d.scan(listing.clone(), at(0), settle).is_empty());
        let got = d.scan(listing, at(20), settle);
        assert_eq!(got, vec![PathBuf::from("w/f_1.ply"), PathBuf::from("w/f_2.ply")]);
        assert!(d.finished.is_empty(), "f_9.ply was not listed: gone");
        assert!(d.scan(vec![file("w/f_9.ply", 5, 1)], at(40), settle).is_empty());
        assert_eq!(d.scan(vec![file("w/f_9.ply", 5, 1)], at(60), settle), vec![PathBuf::from("w/f_9.ply")]);
    }

    #[test]
    fn scans_pause_longer_for_directories_that_take_longer_to_list() {
        let ms = Duration::from_millis;
        assert_eq!(scan_interval(ms(200), ms(1)), ms(100));
        assert_eq!(scan_interval(ms(30), ms(1)), ms(30));
        assert_eq!(scan_interval(ms(0), Duration::ZERO), ms(10));
        assert_eq!(scan_interval(ms(200), ms(60)), ms(240), "listing took 60 ms: at most a fifth of the time");
    }

    /// Frames arrive whole and in order; a frame cut short by the peer, or a length above the
    /// limit, ends the connection without a partial frame, and is counted as failed.
    #[tokio::test]
    async fn framed_reads_whole_frames_only() {
        for (tail, what) in [(&[0u8, 0, 1, 0, 1, 2, 3][..], "cut short"), (&[0xff, 0xff, 0xff, 0xff][..], "too long")] {
            let mut wire = Vec::new();
            for body in [&b"ply one"[..], b"# obj two"] {
                wire.extend_from_slice(&(body.len() as u32).to_be_bytes());
                wire.extend_from_slice(body);
            }
            wire.extend_from_slice(tail);
            let (tx, mut rx) = mpsc::channel(8);
            let (_stop_tx, stop) = tokio::sync::watch::channel(false);
            let stats = Arc::new(Stats::default());
            read_framed(&wire[..], "test".into(), MAX_FRAME_BYTES, stats.clone(), tx, stop, None).await;
            assert_eq!((stats.frames_in.load(Relaxed), stats.frames_failed.load(Relaxed)), (1, 1), "{what}");
            let mut got = Vec::new();
            while let Ok(f) = rx.try_recv() {
                got.push((f.name, f.format, f.bytes));
            }
            assert_eq!(
                got,
                vec![
                    ("test#0".to_string(), MeshFormat::Ply, b"ply one".to_vec()),
                    ("test#1".to_string(), MeshFormat::Obj, b"# obj two".to_vec())
                ],
                "{what}"
            );
        }
    }

    /// `ZTR1` first asks for receipts: the frames after it carry theirs (numbered from 0, the
    /// magic is no frame), and one refused at ingest is answered there. Without the magic, or
    /// on a source with no way back, frames are read the same and nothing is answered.
    #[tokio::test]
    async fn the_receipts_magic_asks_for_receipts() {
        let frames = |magic: bool| {
            let mut wire = Vec::new();
            if magic {
                wire.extend_from_slice(&RECEIPTS_MAGIC);
            }
            for body in [&b"ply one"[..], b"# obj two"] {
                wire.extend_from_slice(&(body.len() as u32).to_be_bytes());
                wire.extend_from_slice(body);
            }
            wire.extend_from_slice(&[0xff, 0xff, 0xff, 0xff]);
            wire
        };
        for (magic, way_back) in [(true, true), (false, true), (true, false)] {
            let (tx, mut rx) = mpsc::channel(8);
            let (rtx, mut rrx) = mpsc::channel(8);
            let (_stop_tx, stop) = tokio::sync::watch::channel(false);
            let stats = Arc::new(Stats::default());
            let wire = frames(magic);
            read_framed(&wire[..], "t".into(), MAX_FRAME_BYTES, stats.clone(), tx, stop, way_back.then_some(rtx)).await;
            let mut names = Vec::new();
            while let Ok(f) = rx.try_recv() {
                names.push(f.name.clone());
                if let Some(r) = f.receipt {
                    r.stored("s.ztm", 7);
                }
            }
            assert_eq!(names, ["t#0", "t#1"], "magic {magic}, way back {way_back}");
            let mut lines = Vec::new();
            while let Ok(l) = rrx.try_recv() {
                lines.push(l);
            }
            if magic && way_back {
                assert_eq!(
                    lines,
                    [
                        "rejected 2 frame length above the limit; closing the connection\n",
                        "stored 0 s.ztm 7\n",
                        "stored 1 s.ztm 7\n"
                    ]
                );
            } else {
                assert!(lines.is_empty(), "magic {magic}, way back {way_back}: {lines:?}");
            }
            assert_eq!(stats.frames_failed.load(Relaxed), 1);
        }
    }

    /// A client that reads no receipts never blocks anyone: past the queue they are dropped
    /// and counted, and a reason is sent on one line.
    #[test]
    fn receipts_beyond_the_queue_are_dropped_and_counted() {
        let (tx, mut rx) = mpsc::channel(2);
        let stats = Arc::new(Stats::default());
        for n in 0..5 {
            Receipt { n, tx: tx.clone(), stats: stats.clone() }.rejected("bad\nframe");
        }
        assert_eq!(stats.receipts_dropped.load(Relaxed), 3);
        assert_eq!(rx.try_recv().unwrap(), "rejected 0 bad frame\n");
    }

    /// What the watcher remembers is what the directory holds: a rig that removes consumed
    /// frames keeps it small over any number of frames (it once grew by one entry per frame
    /// forever), and a name written again after removal is a new frame.
    #[test]
    fn forgets_removed_files() {
        let (mut d, t0, settle) = (DirState::default(), Instant::now(), Duration::from_millis(10));
        for i in 0..1000u64 {
            let name = format!("frame_{i:05}.ply");
            let at = t0 + Duration::from_millis(100 * i);
            assert!(d.scan(vec![file(&name, 10, i)], at, settle).is_empty());
            let got = d.scan(vec![file(&name, 10, i)], at + Duration::from_millis(20), settle);
            assert_eq!(got, vec![PathBuf::from(&name)]);
            assert!(d.len() <= 1, "{} entries after {} frames", d.len(), i + 1);
        }
        let t = t0 + Duration::from_secs(1000);
        assert!(d.scan(vec![], t, settle).is_empty());
        assert!(d.is_empty());
        assert!(d.scan(vec![file("frame_00000.ply", 10, 5)], t, settle).is_empty());
        let again = d.scan(vec![file("frame_00000.ply", 10, 5)], t + Duration::from_millis(20), settle);
        assert_eq!(again, vec![PathBuf::from("frame_00000.ply")], "written again: a new frame");
    }
}
