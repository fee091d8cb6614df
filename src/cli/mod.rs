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

pub mod eval;
pub mod memory;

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
