//! The commands, one file each (its arguments and its `run`), and what they share; `main.rs`
//! only dispatches. Binary-only: progress lines and terminal output live here, never in the
//! library, which does the work.

/// `println!` for command output: when stdout is closed early (`ztmesh info x.ztm | head`), the
/// command stops quietly with status 0 instead of panicking as `println!` does on a broken pipe;
/// any other write error ends it with a message and status 1.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout().lock(), $($arg)*) {
            $crate::cli::stdout_failed(e);
        }
    }};
}
pub(crate) use out;

/// What [`out!`] does when stdout cannot be written.
pub fn stdout_failed(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("ztmesh: writing to stdout: {e}");
    std::process::exit(1);
}

/// The most payload bytes one frame of a stream read from standard input may hold
/// (`decode -`, `verify -`): the size the daemon takes for a whole input mesh, and far more than
/// a coded frame needs; without it a hostile stream could make one frame hold about 2 GiB
/// before its end arrives.
pub const STREAM_FRAME_LIMIT: usize = 256 << 20;

/// The most [`read_stdin`] takes: a command that needs a whole stream (`info -`) reads it into
/// memory, and a live stream piped in would never end.
pub const STDIN_LIMIT: u64 = 1 << 30;

/// All of standard input, at most [`STDIN_LIMIT`] bytes (more is a [`Error::Limit`] that says
/// what to do instead).
pub fn read_stdin() -> ztmesh::Result<Vec<u8>> {
    read_at_most(std::io::stdin().lock(), STDIN_LIMIT)
}

/// All of `src` as standard input, if it holds at most `limit` bytes.
fn read_at_most(src: impl std::io::Read, limit: u64) -> ztmesh::Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    src.take(limit + 1).read_to_end(&mut bytes).map_err(|e| Error::io("standard input", e))?;
    if bytes.len() as u64 > limit {
        return Err(Error::Limit(format!(
            "standard input holds more than {} MiB: save it to a file (decode -, verify - and truncate - read it frame by frame)",
            limit >> 20
        )));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    /// Standard input is read whole up to the limit, and refused past it, having read no more
    /// than one byte beyond it.
    #[test]
    fn standard_input_is_read_up_to_its_limit() {
        let limit = 3 << 20;
        let exactly = vec![7u8; limit as usize];
        assert_eq!(super::read_at_most(&exactly[..], limit).unwrap(), exactly);
        let mut src = std::io::Cursor::new(vec![7u8; 2 * limit as usize]);
        let e = super::read_at_most(&mut src, limit).unwrap_err().to_string();
        assert!(e.contains("more than 3 MiB") && e.contains("save it to a file"), "{e}");
        assert_eq!(src.position(), limit + 1);
    }
}

pub mod codec_args;
pub mod decode;
pub mod dump_coeffs;
pub mod encode;
pub mod eval;
pub mod info;
pub mod memory;
pub mod metrics;
pub mod send;
pub mod serve;
pub mod truncate;
pub mod verify;

use std::path::{Path, PathBuf};
use ztmesh::Error;

/// `OUTPUT.partial` beside `OUTPUT` (`out.ztm` → `out.ztm.partial`): the name an output is
/// written under until it is complete.
pub fn partial_path(output: &Path) -> PathBuf {
    let mut name = output.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    output.with_file_name(name)
}

pub fn read(path: &Path) -> ztmesh::Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Writes `bytes` to `path` by way of [`partial_path`] and a rename, so that `path` holds its
/// old contents or the new ones, never a part: `truncate s.ztm -o s.ztm` on a full disk must
/// not lose the stream it is cutting.
pub fn write(path: &Path, bytes: &[u8]) -> ztmesh::Result<()> {
    let tmp = partial_path(path);
    // Errors name the output asked for: the temporary name is ours, not the user's.
    let written = std::fs::write(&tmp, bytes)
        .map_err(|e| Error::io(path, e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// A flag value that must be a positive, finite number (a PSNR peak, a frame rate): 0, a
/// negative value, NaN or infinity would make every figure computed from it meaningless.
pub fn positive_finite(s: &str) -> Result<f64, String> {
    finite_number(s, |v| v > 0.0, "a positive finite number")
}

/// A flag value that must be finite and not negative (a bit rate, where 0 keeps the base
/// mesh only).
pub fn non_negative_finite(s: &str) -> Result<f64, String> {
    finite_number(s, |v| v >= 0.0, "a finite number ≥ 0")
}

fn finite_number(s: &str, ok: fn(f64) -> bool, what: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && ok(v) => Ok(v),
        Ok(v) => Err(format!("{v} is not {what}")),
        Err(e) => Err(e.to_string()),
    }
}

/// The metric grid sizes accepted: mpeg-pcc-mmetric uses 1024. The sample count grows with the
/// square of the grid, about 6·4096² ≈ 10^8 samples for a closed surface at the largest.
pub const GRID_SIZES: std::ops::RangeInclusive<i64> = 2..=4096;
