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

/// When a segment closes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentPolicy {
    /// Close after this many frames. Default: 300 (10 s at 30 frames/s).
    pub frames: u32,
    /// Close once the segment is this old, if set.
    pub max_age: Option<Duration>,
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
    /// Final paths of the closed segments.
    pub closed: Vec<PathBuf>,
}

impl SegmentWriter {
    pub fn new(dir: &Path, seq: SequenceInfo, policy: SegmentPolicy) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let next = first_free_number(dir)?;
        if next > 0 {
            tracing::info!(dir = %dir.display(), next, "segments of an earlier run found; numbering after them");
        }
        Ok(SegmentWriter { dir: dir.to_path_buf(), seq, policy, next, open: None, journal: None, closed: Vec::new() })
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
        self.closed.push(o.path.clone());
        self.journal_files(&o.files);
        // Only now is every frame of it safe: its senders may let go of them.
        let name = o.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        for (r, index) in o.receipts {
            r.stored(&name, index);
        }
        Ok(Some(o.path))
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

/// One past the highest segment number among the files in `dir` (0 for none).
fn first_free_number(dir: &Path) -> Result<u32> {
    let mut next = 0u32;
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        // Files only: a directory under a segment's name holds no segment (and writing one
        // there fails, as it should).
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        if let Some(n) = e.file_name().to_str().and_then(segment_number) {
            next = next.max(
                n.checked_add(1)
                    .ok_or_else(|| Error::Config(format!("{}: segment numbers exhausted", dir.display())))?,
            );
        }
    }
    Ok(next)
}

#[cfg(test)]
mod tests {
    use super::*;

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
