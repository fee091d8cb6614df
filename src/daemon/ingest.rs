//! Frame ingest: a watched directory, a TCP socket, stdin.
//!
//! **Directory**: mesh files (OBJ, PLY, GLB/glTF by extension) whose names end in a number are
//! taken in numeric order. A file is taken only once it is complete: its size and modification
//! time must be unchanged over `settle` (a writer still appending changes one of them), and files
//! under other names (`frame_0007.ply.tmp`, the usual write-then-rename) are ignored until
//! renamed. **Socket and stdin**: each frame is a 4-byte big-endian length and then a mesh file;
//! the format is detected from its first bytes (`ply`, `glTF`, else OBJ). A length above
//! [`MAX_FRAME_BYTES`] ends the connection.

use crate::mesh::MeshFormat;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};
use tokio::io::{AsyncRead, AsyncReadExt};
use tokio::sync::mpsc;

/// Largest frame accepted over a socket or stdin.
pub const MAX_FRAME_BYTES: u32 = 256 << 20;

/// A frame's bytes as ingest delivers them.
#[derive(Debug)]
pub struct RawFrame {
    /// Where it came from, for logs: a file name or `tcp:ADDR#N`.
    pub name: String,
    pub format: MeshFormat,
    pub bytes: Vec<u8>,
    pub arrived: Instant,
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
    let stem = path.file_stem()?.to_str()?;
    let digits: String = stem.chars().rev().take_while(|c| c.is_ascii_digit()).collect();
    digits.chars().rev().collect::<String>().parse().ok()
}

/// Watches `dir` until `stop` fires, sending complete frame files in numeric order.
pub async fn watch_dir(
    dir: PathBuf,
    settle: Duration,
    tx: mpsc::Sender<RawFrame>,
    mut stop: tokio::sync::watch::Receiver<bool>,
) {
    let mut taken: HashSet<PathBuf> = HashSet::new();
    let mut seen: HashMap<PathBuf, (u64, SystemTime, Instant)> = HashMap::new();
    loop {
        if *stop.borrow() {
            return;
        }
        let mut ready: Vec<(u64, PathBuf)> = Vec::new();
        if let Ok(mut rd) = tokio::fs::read_dir(&dir).await {
            while let Ok(Some(e)) = rd.next_entry().await {
                let path = e.path();
                let Some(n) = frame_number(&path) else { continue };
                if taken.contains(&path) {
                    continue;
                }
                let Ok(meta) = e.metadata().await else { continue };
                let state = (meta.len(), meta.modified().unwrap_or(SystemTime::UNIX_EPOCH));
                let now = Instant::now();
                match seen.get(&path) {
                    Some(&(len, mtime, since)) if (len, mtime) == state => {
                        if now.duration_since(since) >= settle {
                            ready.push((n, path));
                        }
                    }
                    _ => {
                        seen.insert(path, (state.0, state.1, now));
                    }
                }
            }
        }
        ready.sort();
        for (_, path) in ready {
            taken.insert(path.clone());
            seen.remove(&path);
            let name = path.display().to_string();
            let bytes = match tokio::fs::read(&path).await {
                Ok(b) => b,
                Err(e) => {
                    tracing::warn!(file = %name, error = %e, "cannot read frame file; skipped");
                    continue;
                }
            };
            let format = MeshFormat::from_path(&path).unwrap_or(MeshFormat::Obj);
            if tx.send(RawFrame { name, format, bytes, arrived: Instant::now() }).await.is_err() {
                return;
            }
        }
        tokio::select! {
            _ = tokio::time::sleep(settle.min(Duration::from_millis(100)).max(Duration::from_millis(10))) => {}
            _ = stop.changed() => {}
        }
    }
}

/// Reads length-prefixed frames from a byte stream until it ends or `stop` fires.
pub async fn read_framed<R: AsyncRead + Unpin>(
    mut r: R,
    source: String,
    tx: mpsc::Sender<RawFrame>,
    mut stop: tokio::sync::watch::Receiver<bool>,
) {
    for n in 0u64.. {
        let mut len = [0u8; 4];
        let read = tokio::select! {
            r = r.read_exact(&mut len) => r,
            _ = stop.changed() => return,
        };
        if read.is_err() {
            return;
        }
        let len = u32::from_be_bytes(len);
        if len > MAX_FRAME_BYTES {
            tracing::warn!(source = %source, len, "frame length above the limit; closing the connection");
            return;
        }
        let mut bytes = vec![0u8; len as usize];
        if r.read_exact(&mut bytes).await.is_err() {
            tracing::warn!(source = %source, "connection ended inside a frame");
            return;
        }
        let frame = RawFrame { name: format!("{source}#{n}"), format: sniff(&bytes), bytes, arrived: Instant::now() };
        if tx.send(frame).await.is_err() {
            return;
        }
    }
}
