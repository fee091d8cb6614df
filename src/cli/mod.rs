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
