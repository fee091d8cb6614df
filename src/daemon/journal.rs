//! The ingest journal: which watched files are finished, kept beside the segments so that a
//! restarted daemon does not take them again.
//!
//! A watched file is *finished* when its frame is in a closed segment (renamed into place and
//! fsynced), or when it was malformed and reported. The journal, `ingested.tsv` in the output
//! directory, gets one line per finished file, appended and fsynced when its segment closes:
//!
//! ```text
//! # ztmesh ingest journal for /captures/take1
//! 1843 1765298501.123456789 frame_0000.ply
//! ```
//!
//! (size in bytes, modification time in seconds and nanoseconds since 1970, file name; tab
//! separated). At start the watcher skips a file that the journal names with the same size and
//! time. A file written again under a finished name (another size or time) is a new frame.
//! Frames still in the open segment at a crash are not in the journal, so they are taken again
//! after the restart: a frame may be coded twice, never lost.
//!
//! At start the journal is rewritten (temporary file, fsync, rename) with only the entries for
//! files still in the directory, so it stays as large as the directory. A journal made for
//! another watched directory (its first line) is replaced. Lines that cannot be parsed (a
//! torn last line after a crash) are dropped.

use crate::error::{Error, Result};
use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

/// The journal's file name in the output directory.
pub const JOURNAL_NAME: &str = "ingested.tsv";

/// Finished files by name, with their size and modification time: what a resuming watcher
/// skips.
pub type Finished = HashMap<String, (u64, SystemTime)>;

/// Lines longer than this are not journal entries (file names are at most 255 bytes here).
const MAX_LINE: usize = 4096;

/// A watched file as the journal identifies it: its name in the watched directory, its size
/// and its modification time.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileId {
    /// The file name in the watched directory.
    pub name: String,
    /// Its size in bytes when it was taken.
    pub len: u64,
    /// Its modification time when it was taken.
    pub modified: SystemTime,
}

impl FileId {
    /// Removes the file `dir/name` if it is still the one this identifies (same size and
    /// modification time): a frame written again under that name since is a new frame, and
    /// stays. Whether it was removed; a file already gone is not an error.
    pub fn remove_if_unchanged(&self, dir: &Path) -> std::io::Result<bool> {
        let path = dir.join(&self.name);
        let meta = match std::fs::metadata(&path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
            Err(e) => return Err(e),
        };
        if !meta.is_file() || meta.len() != self.len || meta.modified()? != self.modified {
            return Ok(false);
        }
        match std::fs::remove_file(&path) {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// The journal line, or `None` for a name that a line cannot hold (a tab or a newline in
    /// it) or a time before 1970: such a file is never journaled, so after a restart it is
    /// taken again.
    fn line(&self) -> Option<String> {
        let t = self.modified.duration_since(SystemTime::UNIX_EPOCH).ok()?;
        if self.name.is_empty() || self.name.contains(['\t', '\n', '\r']) {
            return None;
        }
        Some(format!("{}\t{}.{:09}\t{}\n", self.len, t.as_secs(), t.subsec_nanos(), self.name))
    }

    fn parse(line: &str) -> Option<FileId> {
        let mut f = line.splitn(3, '\t');
        let len = f.next()?.parse().ok()?;
        let (secs, nanos) = f.next()?.split_once('.')?;
        let nanos: u32 = nanos.parse().ok().filter(|n| *n < 1_000_000_000)?;
        let modified = SystemTime::UNIX_EPOCH.checked_add(Duration::new(secs.parse().ok()?, nanos))?;
        let name = f.next()?.to_string();
        // A name, not a path: an entry can only ever name a file in the watched directory.
        let plain = !name.is_empty() && name != "." && name != ".." && !name.contains('/');
        plain.then_some(FileId { name, len, modified })
    }
}

fn header(watch: &Path) -> String {
    format!("# ztmesh ingest journal for {}\n", watch.display())
}

/// Appends finished files to the journal.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: Option<File>,
}

impl Journal {
    /// Reads the journal in `out_dir` for the watched directory `watch` and rewrites it with
    /// the entries whose file is still there, unchanged. Returns the journal, ready to append
    /// to, and those files by name with their size and time (what the watcher skips).
    pub fn resume(out_dir: &Path, watch: &Path) -> Result<(Journal, Finished)> {
        std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
        let path = out_dir.join(JOURNAL_NAME);
        // The header names the directory absolutely, without resolving links: the same
        // whether or not it exists yet (the watcher waits for a missing one), so a journal
        // written while it was missing still matches after it appeared.
        let watch = std::path::absolute(watch).unwrap_or_else(|_| watch.to_path_buf());
        let header = header(&watch);
        let mut done = Finished::new();
        if let Ok(f) = File::open(&path) {
            let mut lines = BufReader::new(f).split(b'\n');
            if lines.next().and_then(|l| l.ok()).is_some_and(|l| l == header.trim_end().as_bytes()) {
                for line in lines {
                    let Ok(line) = line else { break };
                    if line.len() > MAX_LINE {
                        continue;
                    }
                    if let Some(id) = std::str::from_utf8(&line).ok().and_then(FileId::parse) {
                        done.insert(id.name, (id.len, id.modified));
                    }
                }
            }
        }
        // Only what is still in the directory, unchanged, is worth keeping.
        done.retain(|name: &String, (len, modified)| {
            std::fs::metadata(watch.join(name))
                .is_ok_and(|m| m.is_file() && m.len() == *len && m.modified().is_ok_and(|t| t == *modified))
        });
        let mut text = header;
        let mut names: Vec<_> = done.iter().collect();
        names.sort();
        for (name, &(len, modified)) in names {
            text.push_str(&FileId { name: name.clone(), len, modified }.line().expect("parsed from a line"));
        }
        let tmp = out_dir.join(format!(".{JOURNAL_NAME}.tmp"));
        let write = || -> std::io::Result<()> {
            let mut f = File::create(&tmp)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()?;
            std::fs::rename(&tmp, &path)
        };
        write().map_err(|e| Error::io(&path, e))?;
        Ok((Journal { path, file: None }, done))
    }

    /// Appends `files` and fsyncs. An I/O error is returned to be logged: a journal that
    /// misses entries only makes a restart code those frames again.
    pub fn append(&mut self, files: &[FileId]) -> Result<()> {
        let text: String = files.iter().filter_map(FileId::line).collect();
        if text.is_empty() {
            return Ok(());
        }
        let path = &self.path;
        if self.file.is_none() {
            self.file = Some(OpenOptions::new().append(true).open(path).map_err(|e| Error::io(path, e))?);
        }
        let f = self.file.as_mut().expect("opened above");
        f.write_all(text.as_bytes()).and_then(|()| f.sync_data()).map_err(|e| Error::io(path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dirs(name: &str) -> (PathBuf, PathBuf) {
        let root = std::env::temp_dir().join(format!("ztmesh-journal-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let (watch, out) = (root.join("watch"), root.join("out"));
        std::fs::create_dir_all(&watch).unwrap();
        (watch, out)
    }

    /// A file is removed only while it is still the one its `FileId` names: written again
    /// (another size or time) it stays, and a file already gone is no error.
    #[test]
    fn remove_if_unchanged_removes_only_the_file_taken() {
        let (watch, _) = dirs("remove");
        let id = |name: &str| id_of(&watch, name);
        std::fs::write(watch.join("a.ply"), b"frame a").unwrap();
        let a = id("a.ply");
        assert!(a.remove_if_unchanged(&watch).unwrap());
        assert!(!watch.join("a.ply").exists());
        assert!(!a.remove_if_unchanged(&watch).unwrap(), "already gone");
        std::fs::write(watch.join("b.ply"), b"frame b").unwrap();
        let b = id("b.ply");
        std::fs::write(watch.join("b.ply"), b"frame b, written again").unwrap();
        assert!(!b.remove_if_unchanged(&watch).unwrap());
        assert!(watch.join("b.ply").exists());
    }

    fn id_of(watch: &Path, name: &str) -> FileId {
        let m = std::fs::metadata(watch.join(name)).unwrap();
        FileId { name: name.into(), len: m.len(), modified: m.modified().unwrap() }
    }

    #[test]
    fn lines_round_trip_and_odd_names_are_not_journaled() {
        let id = FileId { name: "frame 7.ply".into(), len: 12, modified: SystemTime::UNIX_EPOCH + Duration::new(5, 7) };
        assert_eq!(id.line().as_deref(), Some("12\t5.000000007\tframe 7.ply\n"));
        assert_eq!(FileId::parse(id.line().unwrap().trim_end()), Some(id.clone()));
        assert_eq!(FileId { name: "a\tb.ply".into(), ..id.clone() }.line(), None);
        assert_eq!(FileId { name: "a\nb.ply".into(), ..id }.line(), None);
        for torn in
            ["12\t5.00000", "12\t5", "x\t5.0\ta.ply", "12\t5.1000000000\ta.ply", "12\t5.0\t", "1\t5.0\t../a.ply"]
        {
            assert_eq!(FileId::parse(torn), None, "{torn:?}");
        }
    }

    /// A watched directory that does not exist yet at the first start (the watcher waits for
    /// it), given as a relative path: its journal still matches at the next start, when it
    /// exists (resolving it only where it existed gave two different headers).
    #[test]
    fn a_directory_missing_at_first_start_keeps_its_journal() {
        let root = PathBuf::from(format!("target/ztmesh-journal-missing-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let (watch, out) = (root.join("watch"), root.join("out"));
        let (mut j, done) = Journal::resume(&out, &watch).unwrap();
        assert!(done.is_empty());
        std::fs::create_dir_all(&watch).unwrap();
        std::fs::write(watch.join("f_0.ply"), "x").unwrap();
        j.append(&[id_of(&watch, "f_0.ply")]).unwrap();
        let (_, done) = Journal::resume(&out, &watch).unwrap();
        assert_eq!(done.len(), 1, "{}", std::fs::read_to_string(out.join(JOURNAL_NAME)).unwrap());
        let _ = std::fs::remove_dir_all(&root);
    }

    /// What was appended comes back at the next start for files still there and unchanged;
    /// a removed file, a rewritten one, a torn line and another directory's journal do not.
    #[test]
    fn resume_keeps_what_is_still_there_unchanged() {
        let (watch, out) = dirs("resume");
        for n in ["f_0.ply", "f_1.ply", "f_2.ply"] {
            std::fs::write(watch.join(n), n).unwrap();
        }
        let (mut j, done) = Journal::resume(&out, &watch).unwrap();
        assert!(done.is_empty());
        j.append(&[id_of(&watch, "f_0.ply"), id_of(&watch, "f_1.ply"), id_of(&watch, "f_2.ply")]).unwrap();
        drop(j);
        std::fs::remove_file(watch.join("f_1.ply")).unwrap();
        std::fs::write(watch.join("f_2.ply"), "rewritten, longer").unwrap();
        let mut f = OpenOptions::new().append(true).open(out.join(JOURNAL_NAME)).unwrap();
        f.write_all(b"17\t12").unwrap(); // torn by a crash
        drop(f);
        let (_, done) = Journal::resume(&out, &watch).unwrap();
        let want = id_of(&watch, "f_0.ply");
        assert_eq!(done.into_iter().collect::<Vec<_>>(), [(want.name.clone(), (want.len, want.modified))]);
        // Rewritten with that entry only.
        let text = std::fs::read_to_string(out.join(JOURNAL_NAME)).unwrap();
        assert_eq!(text.lines().count(), 2, "{text}");
        // The same output directory for another watched directory starts afresh.
        let (other, _) = dirs("resume-other");
        std::fs::write(other.join("f_0.ply"), "f_0.ply").unwrap();
        let (_, done) = Journal::resume(&out, &other).unwrap();
        assert!(done.is_empty());
    }
}
