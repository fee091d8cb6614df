//! Rolling `.ztm` segments, written atomically.
//!
//! A segment is written under a hidden temporary name (`.segment_000003.ztm.partial`), and when
//! it closes (N frames, T seconds, or shutdown) its index is written, the file is fsynced,
//! renamed to `segment_000003.ztm`, and the directory is fsynced. A crash therefore leaves either
//! a complete segment under its final name or a `.partial` file: never a segment that lies about
//! its contents. (A `.partial` left by a crash is itself a readable stream prefix.)
//!
//! Numbering continues after the highest segment already in the directory, finished or
//! `.partial`, so a restarted daemon neither replaces the segments of an earlier run nor
//! truncates what a crash left. With a [`Journal`], the watched files whose frames a segment
//! holds are journaled once it is closed, so a restarted watcher does not take them again.
//!
//! **Retention** ([`Retention`]): a daemon beside a capture rig writes a few GB an hour, so it
//! can keep only the newest closed segments, by count and by bytes. After each close the
//! oldest finished segments (an earlier run's included) are deleted until both limits hold;
//! the segment just closed is always kept, and `.partial` files are never touched (a crash's
//! leftovers are for the operator to look at). A relay client still reading a deleted segment
//! reads it to its end (the open file outlives its name); `/segments` no longer lists it.

use super::ingest::Receipt;
use super::journal::{FileId, Journal};
use crate::bitstream::FrameParts;
use crate::container::ztm::ZtmMuxer;
use crate::container::{Muxer, SequenceInfo};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The most unfinished segments of earlier runs named one by one in the start-up log.
const MAX_PARTIAL_NAMED: usize = 10;

/// When a segment closes, and which closed ones stay on disk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentPolicy {
    /// Close after this many frames. Default: 300 (10 s at 30 frames/s).
    pub frames: u32,
    /// Close once the segment is this old, if set.
    pub max_age: Option<Duration>,
    /// Which closed segments are kept. Default: all.
    pub keep: Retention,
}

/// How many closed segments stay on disk: the newest ones within both limits (an unset limit
/// keeps any number). The segment just closed is kept whatever its size.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Retention {
    /// At most this many finished segments.
    pub segments: Option<u32>,
    /// At most this many bytes of finished segments.
    pub bytes: Option<u64>,
}

/// A segment file on disk, finished (or, from [`scan`], an earlier run's `.partial`).
struct Finished {
    path: PathBuf,
    bytes: u64,
}

struct Open {
    mux: ZtmMuxer<BufWriter<File>>,
    tmp: PathBuf,
    path: PathBuf,
    frames: u32,
    opened: Instant,
    /// The watched files of its frames, journaled when it closes.
    files: Vec<FileId>,
    /// Its frames' receipts with their stream indices, sent when it closes.
    receipts: Vec<(Receipt, u32)>,
}

/// Writes frames into rolling segments.
pub struct SegmentWriter {
    dir: PathBuf,
    seq: SequenceInfo,
    policy: SegmentPolicy,
    next: u32,
    open: Option<Open>,
    journal: Option<Journal>,
    /// The watched directory whose frame files are removed once their segment is closed
    /// (`serve --remove-ingested`), and how many were.
    remove_from: Option<PathBuf>,
    removed: u64,
    /// The finished segments on disk, oldest first, an earlier run's, then this one's: listed
    /// only under a retention limit (a daemon that keeps every segment need not remember them),
    /// and counted in bytes always.
    finished: std::collections::VecDeque<Finished>,
    finished_bytes: u64,
    /// Segments this run closed, and finished segments it deleted under [`Retention`].
    closed: u64,
    deleted: u64,
    /// The frame index this run starts at: one past the newest finished segment's last frame.
    first_index: u32,
}

impl SegmentWriter {
    /// A writer into `dir` (created if missing). The finished and `.partial` segments an
    /// earlier run left there are counted, so new ones are numbered after them, and the finished ones
    /// fall under `policy`'s retention limits.
    pub fn new(dir: &Path, seq: SequenceInfo, policy: SegmentPolicy) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let (next, mut finished, partial) = scan(dir)?;
        // The newest segment that can be read says where frame numbering goes on; one that
        // cannot (damaged past reading) is named and the one before it asked.
        let mut first_index = 0;
        for f in finished.iter().rev() {
            match after_last_frame(&f.path) {
                Ok(Some(i)) => {
                    first_index = i;
                    break;
                }
                Ok(None) => {}
                Err(e) => {
                    tracing::warn!(path = %f.path.display(), error = %e, "cannot read an earlier segment's last frame index")
                }
            }
        }
        let finished_bytes = finished.iter().map(|f| f.bytes).sum();
        let n_finished = finished.len();
        if next > 0 {
            tracing::info!(
                dir = %dir.display(),
                next,
                finished = n_finished,
                bytes = finished_bytes,
                first_index,
                "segments of an earlier run found; numbering segments and frames after them"
            );
        }
        // A crash (or a kill) leaves the open segment as its `.partial`: it is never written to
        // again nor deleted, and an operator should know it is there. Its whole frames decode
        // (`ztmesh decode`, `verify`); the watched files and unconfirmed TCP frames it holds are
        // taken again, as their journal entries and receipts came only at a close.
        for p in partial.iter().take(MAX_PARTIAL_NAMED) {
            tracing::warn!(
                path = %p.path.display(),
                bytes = p.bytes,
                "an earlier run's unfinished segment (it crashed or was killed): left as it is; its whole frames decode, and its watched files and unconfirmed TCP frames are taken again"
            );
        }
        if partial.len() > MAX_PARTIAL_NAMED {
            tracing::warn!(more = partial.len() - MAX_PARTIAL_NAMED, "more unfinished segments of earlier runs");
        }
        if policy.keep == Retention::default() {
            finished.clear();
        } else {
            tracing::info!(
                segments = ?policy.keep.segments,
                bytes = ?policy.keep.bytes,
                "retention: the newest finished segments are kept within these limits, the oldest deleted after each close"
            );
        }
        Ok(SegmentWriter {
            dir: dir.to_path_buf(),
            seq,
            policy,
            next,
            open: None,
            journal: None,
            remove_from: None,
            removed: 0,
            finished: finished.into(),
            finished_bytes,
            closed: 0,
            deleted: 0,
            first_index,
        })
    }

    /// Removes the watched files (in `dir`) of the frames written from now on once their
    /// segment is closed, each only if it is unchanged since it was taken.
    pub fn with_removal(mut self, dir: &Path) -> Self {
        self.remove_from = Some(dir.to_path_buf());
        self
    }

    /// Watched files removed (see [`SegmentWriter::with_removal`]).
    pub fn removed(&self) -> u64 {
        self.removed
    }

    /// The index of this run's first frame: one past the last frame of the newest finished
    /// segment an earlier run left (0 for none), so that indices keep increasing across runs.
    pub fn first_index(&self) -> u32 {
        self.first_index
    }

    /// Segments closed by this writer.
    pub fn closed(&self) -> u64 {
        self.closed
    }

    /// Finished segments deleted under the retention limits.
    pub fn deleted(&self) -> u64 {
        self.deleted
    }

    /// The finished segments on disk (as far as this writer knows), oldest first; listed only
    /// under a retention limit (none otherwise).
    pub fn on_disk(&self) -> impl Iterator<Item = &Path> {
        self.finished.iter().map(|f| f.path.as_path())
    }

    /// Their bytes, in all.
    pub fn bytes_on_disk(&self) -> u64 {
        self.finished_bytes
    }

    /// Journals the watched files of the frames written from now on, as their segments close.
    pub fn with_journal(mut self, journal: Journal) -> Self {
        self.journal = Some(journal);
        self
    }

    /// Journals a watched file that is finished without a frame (malformed: it was reported
    /// and would be again).
    pub fn finished_without_frame(&mut self, file: FileId) {
        self.journal_files(&[file]);
    }

    fn journal_files(&mut self, files: &[FileId]) {
        if let Some(j) = &mut self.journal
            && let Err(e) = j.append(files)
        {
            // The frames are safe in their segment; a restart would only code them again.
            tracing::warn!(error = %e, "ingest journal not written; a restart may take these files again");
        }
    }

    /// Appends a frame, opening a segment if none is open and closing it when full or old.
    /// `file` is the watched file it came from, if any, to journal when the segment closes, and
    /// `receipt` its sender's receipt, sent then.
    pub fn write(
        &mut self,
        index: u32,
        frame: &FrameParts,
        file: Option<FileId>,
        receipt: Option<Receipt>,
    ) -> Result<()> {
        self.close_if_old()?;
        if self.open.is_none() {
            let name = format!("segment_{:06}.ztm", self.next);
            self.next = self.next.checked_add(1).ok_or_else(|| Error::Config("segments: numbering overflow".into()))?;
            let tmp = self.dir.join(format!(".{name}.partial"));
            let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
            let mux = ZtmMuxer::new(BufWriter::new(file), &self.seq, true)?;
            let path = self.dir.join(name);
            self.open = Some(Open {
                mux,
                tmp,
                path,
                frames: 0,
                opened: Instant::now(),
                files: Vec::new(),
                receipts: Vec::new(),
            });
        }
        let o = self.open.as_mut().expect("opened above");
        o.mux.write_frame(index, frame)?;
        o.frames += 1;
        o.files.extend(file);
        o.receipts.extend(receipt.map(|r| (r, index)));
        if o.frames >= self.policy.frames {
            self.close()?;
        }
        Ok(())
    }

    /// When the open segment reaches its age limit, if it has one: the mux closes it then even
    /// when no frame arrives (a capture that pauses must not leave its last frames unfinished).
    pub fn deadline(&self) -> Option<Instant> {
        Some(self.open.as_ref()?.opened + self.policy.max_age?)
    }

    /// Closes the open segment if it has reached its age limit.
    pub fn close_if_old(&mut self) -> Result<Option<PathBuf>> {
        match self.deadline() {
            Some(d) if Instant::now() >= d => self.close(),
            _ => Ok(None),
        }
    }

    /// Closes the open segment, if any: index, fsync, rename, fsync the directory.
    pub fn close(&mut self) -> Result<Option<PathBuf>> {
        let Some(mut o) = self.open.take() else { return Ok(None) };
        o.mux.finish()?;
        let file = o.mux.into_inner().into_inner().map_err(|e| Error::io(&o.tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&o.tmp, e))?;
        drop(file);
        std::fs::rename(&o.tmp, &o.path).map_err(|e| Error::io(&o.path, e))?;
        if let Ok(d) = File::open(&self.dir) {
            let _ = d.sync_all();
        }
        self.closed += 1;
        let bytes = std::fs::metadata(&o.path).map_or(0, |m| m.len());
        if self.policy.keep != Retention::default() {
            self.finished.push_back(Finished { path: o.path.clone(), bytes });
        }
        self.finished_bytes += bytes;
        self.prune();
        self.journal_files(&o.files);
        self.remove_ingested(&o.files);
        // Only now is every frame of it safe: its senders may let go of them.
        let name = o.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        for (r, index) in o.receipts {
            r.stored(&name, index);
        }
        Ok(Some(o.path))
    }
}

impl SegmentWriter {
    /// With [`SegmentWriter::with_removal`], removes the watched files of a closed segment's
    /// frames: their frames are durable now. One that cannot be removed is logged and left.
    fn remove_ingested(&mut self, files: &[FileId]) {
        let Some(dir) = &self.remove_from else { return };
        for f in files {
            match f.remove_if_unchanged(dir) {
                Ok(true) => self.removed += 1,
                Ok(false) => tracing::debug!(file = %f.name, "ingested file changed or gone since taken; not removed"),
                Err(e) => tracing::warn!(file = %f.name, error = %e, "ingested file not removed"),
            }
        }
    }

    /// Deletes the oldest finished segments until [`Retention`]'s limits hold, keeping the
    /// newest. A segment that cannot be deleted is logged and forgotten, not retried: the
    /// daemon goes on (its disk use is then the operator's to see to).
    fn prune(&mut self) {
        let Retention { segments, bytes } = self.policy.keep;
        while self.finished.len() > 1
            && (segments.is_some_and(|n| self.finished.len() > n as usize)
                || bytes.is_some_and(|b| self.finished_bytes > b))
        {
            let old = self.finished.pop_front().expect("more than one");
            self.finished_bytes -= old.bytes;
            match std::fs::remove_file(&old.path) {
                Ok(()) => {
                    self.deleted += 1;
                    tracing::info!(segment = %old.path.display(), bytes = old.bytes, "segment deleted (retention)");
                }
                // Deleted by someone else: it is gone, as it was to be.
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => tracing::warn!(segment = %old.path.display(), error = %e, "old segment not deleted"),
            }
        }
    }
}

/// The segment number of a finished (`segment_N.ztm`) or unfinished (`.segment_N.ztm.partial`)
/// segment's file name.
fn segment_number(name: &str) -> Option<u32> {
    let digits = name.strip_prefix('.').and_then(|n| n.strip_suffix(".partial")).unwrap_or(name);
    let digits = digits.strip_prefix("segment_")?.strip_suffix(".ztm")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// One past the last frame index of the finished segment at `path` (`None` if it holds no
/// frame): from its trailing index (§11.6), or, where that is missing or damaged, by reading it
/// through. A new run numbers its frames from there, so that the segments of all runs, joined
/// in order, keep increasing indices (§11.5) as one recording.
fn after_last_frame(path: &Path) -> Result<Option<u32>> {
    use crate::container::Demuxer;
    use std::io::{Seek, SeekFrom};
    let io = |e| Error::io(path, e);
    let mut file = File::open(path).map_err(io)?;
    let last = match crate::container::ztm::read_index(&mut file) {
        Ok(Some(entries)) if !entries.is_empty() => entries.iter().map(|e| e.frame).max(),
        _ => {
            file.seek(SeekFrom::Start(0)).map_err(io)?;
            let mut demux = crate::container::ztm::ZtmDemuxer::new(std::io::BufReader::new(file));
            let mut last = None;
            while let Some(f) = demux.next_frame()? {
                last = last.max(Some(f.index));
            }
            last
        }
    };
    let max = crate::container::chunk::MAX_FRAME_INDEX;
    match last {
        None => Ok(None),
        Some(l) if l < max => Ok(Some(l + 1)),
        Some(l) => Err(Error::Limit(format!(
            "{}: its last frame index {l} leaves no index for the next frame (at most {max})",
            path.display()
        ))),
    }
}

/// One past the highest segment number among the files in `dir` (0 for none), the finished
/// segments there and the `.partial` ones, each oldest (lowest number) first.
fn scan(dir: &Path) -> Result<(u32, Vec<Finished>, Vec<Finished>)> {
    let mut next = 0u32;
    let mut finished = Vec::new();
    let mut partial = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        // Files only: a directory under a segment's name holds no segment (and writing one
        // there fails, as it should).
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        let Some(name) = e.file_name().to_str().map(str::to_string) else { continue };
        if let Some(n) = segment_number(&name) {
            next = next.max(
                n.checked_add(1)
                    .ok_or_else(|| Error::Config(format!("{}: segment numbers exhausted", dir.display())))?,
            );
            let bytes = e.metadata().map_or(0, |m| m.len());
            if name.starts_with('.') {
                partial.push((n, Finished { path: e.path(), bytes }));
            } else {
                finished.push((n, Finished { path: e.path(), bytes }));
            }
        }
    }
    finished.sort_by_key(|f| f.0);
    partial.sort_by_key(|f| f.0);
    Ok((next, finished.into_iter().map(|f| f.1).collect(), partial.into_iter().map(|f| f.1).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(bytes: usize) -> FrameParts {
        FrameParts { header: vec![1; 16], base: vec![2; bytes], passes: vec![vec![3; 8]] }
    }

    /// `Retention::bytes`: after each close the oldest finished segments go until the rest fit
    /// (an earlier run's counts); the newest stays even alone over the limit; `.partial` files
    /// are left alone, and with no limits nothing is deleted.
    #[test]
    fn retention_keeps_the_newest_segments_within_the_byte_limit() {
        let dir = std::env::temp_dir().join(format!("ztmesh-retention-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("segment_000000.ztm"), vec![0u8; 5000]).unwrap();
        std::fs::write(dir.join(".segment_000001.ztm.partial"), b"left by a crash").unwrap();
        let policy = |keep| SegmentPolicy { frames: 1, max_age: None, keep };
        let names = |w: &SegmentWriter| -> Vec<String> {
            w.on_disk().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect()
        };
        let mut w = SegmentWriter::new(&dir, SequenceInfo::default(), policy(Retention::default())).unwrap();
        w.write(0, &frame(1000), None, None).unwrap();
        // With no limit nothing is deleted, nor listed (only counted in bytes).
        let one = std::fs::metadata(dir.join("segment_000002.ztm")).unwrap().len();
        assert_eq!((w.deleted(), w.bytes_on_disk(), names(&w).len()), (0, 5000 + one, 0));
        assert!(dir.join("segment_000000.ztm").exists());
        // Room for two segments of this size, not for the earlier run's 5000 bytes as well.
        let keep = Retention { segments: None, bytes: Some(2 * one + one / 2) };
        let mut w = SegmentWriter::new(&dir, SequenceInfo::default(), policy(keep)).unwrap();
        w.write(0, &frame(1000), None, None).unwrap();
        assert_eq!(names(&w), ["segment_000002.ztm", "segment_000003.ztm"]);
        assert_eq!((w.deleted(), w.bytes_on_disk()), (1, 2 * one));
        w.write(1, &frame(1000), None, None).unwrap();
        assert_eq!(names(&w), ["segment_000003.ztm", "segment_000004.ztm"]);
        // A segment larger than the limit is kept, alone.
        w.write(2, &frame(20_000), None, None).unwrap();
        assert_eq!(names(&w), ["segment_000005.ztm"]);
        assert_eq!(w.deleted(), 4);
        let mut on_disk: Vec<String> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        on_disk.sort();
        assert_eq!(on_disk, [".segment_000001.ztm.partial", "segment_000005.ztm"]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A new run's frames are numbered after the newest finished segment's last frame, read
    /// from its index or, without one, by reading it through; a `.partial` and older segments
    /// do not count, and an empty directory starts at 0.
    #[test]
    fn frame_indices_continue_after_the_newest_segment() {
        let dir = std::env::temp_dir().join(format!("ztmesh-frame-index-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let policy = SegmentPolicy { frames: 3, max_age: None, keep: Retention::default() };
        let mut w = SegmentWriter::new(&dir, SequenceInfo::default(), policy).unwrap();
        assert_eq!(w.first_index(), 0);
        for i in 0..5 {
            w.write(i, &frame(100), None, None).unwrap();
        }
        w.close().unwrap();
        // Frames 0–2 in segment 0, 3–4 in segment 1.
        let w = SegmentWriter::new(&dir, SequenceInfo::default(), policy).unwrap();
        assert_eq!(w.first_index(), 5);
        // The newest without its index (the last 20 bytes, the index pointer, cut off).
        let newest = dir.join("segment_000001.ztm");
        let bytes = std::fs::read(&newest).unwrap();
        std::fs::write(&newest, &bytes[..bytes.len() - 20]).unwrap();
        std::fs::write(dir.join(".segment_000002.ztm.partial"), b"left by a crash").unwrap();
        let mut w = SegmentWriter::new(&dir, SequenceInfo::default(), policy).unwrap();
        assert_eq!(w.first_index(), 5);
        // A newest segment that is not a stream at all: the one before it is asked.
        std::fs::write(dir.join("segment_000009.ztm"), b"garbage").unwrap();
        assert_eq!(SegmentWriter::new(&dir, SequenceInfo::default(), policy).unwrap().first_index(), 5);
        std::fs::remove_file(dir.join("segment_000009.ztm")).unwrap();
        // The run goes on from there, and its segment is numbered after the .partial.
        w.write(5, &frame(100), None, None).unwrap();
        w.close().unwrap();
        let w = SegmentWriter::new(&dir, SequenceInfo::default(), policy).unwrap();
        assert_eq!(w.first_index(), 6);
        assert!(dir.join("segment_000003.ztm").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn segment_numbers_are_read_from_both_names_only() {
        assert_eq!(segment_number("segment_000012.ztm"), Some(12));
        assert_eq!(segment_number(".segment_000003.ztm.partial"), Some(3));
        assert_eq!(segment_number("segment_1234567.ztm"), Some(1234567));
        for other in ["segment_.ztm", "segment_12.ztm.partial", ".segment_12.ztm", "segment_+1.ztm", "notes.ztm"] {
            assert_eq!(segment_number(other), None, "{other}");
        }
    }
}
