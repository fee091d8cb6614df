//! Command implementations that are too long for `main.rs`'s match; binary-only (progress bars
//! and terminal output live here, never in the library).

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

pub mod decode;
pub mod eval;
pub mod memory;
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
