//! Heap settings for the `ztmesh` process: keep freed memory for the next frame.
//!
//! Each frame's front end allocates and frees about 26 MB of short-lived buffers (a
//! basketball_player frame: the BVH and its cell grid, the decimator's lists and queue, the
//! subdivided positions, frames and displacements). glibc hands large freed blocks back to the
//! kernel (`munmap`, or trimming the top of the heap), so the next frame faults the same pages
//! back in, zeroed: about 6,600 minor faults per frame in one thread, 3,000–4,000 per frame in
//! `serve`, where 6–8% of the daemon's CPU time went to the kernel.
//!
//! So the binary asks glibc, once at start-up, to serve blocks up to 32 MiB from its heaps and to
//! keep up to [`TRIM_THRESHOLD`] free at a heap's top, in at most [`ARENA_MAX`] arenas (one per
//! busy thread; glibc's default on 2 cores is 16, each keeping its own free memory). Measured
//! with `serve_soak` on 2 cores with 20 slow clients, same day, same build (README, "The
//! daemon"): 13.6 against 12.4 frames/s over 10 minutes; CPU time per frame 142–160 against
//! 153–180 ms in six 45 s runs of each, alternating (three of the six with a larger trim
//! threshold or no arena cap), with 57–80 k minor faults a run against 1.4–2.3 M;
//! resident memory 207–265 against 100–188 MiB, as flat over the 10 minutes.
//!
//! Only the binary does this: a library must not change its host's allocator. A user who sets
//! `GLIBC_TUNABLES` keeps exactly what they set. Elsewhere than glibc this does nothing.

/// Largest block glibc's heaps serve instead of a fresh mapping (glibc's own ceiling for it).
pub const MMAP_THRESHOLD: i32 = 32 << 20;
/// Free memory a heap keeps at its top before it gives some back to the kernel.
pub const TRIM_THRESHOLD: i32 = 64 << 20;
/// Most arenas (heaps) glibc creates.
pub const ARENA_MAX: i32 = 4;

/// Applies the settings above unless `GLIBC_TUNABLES` is set; returns whether it did.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn keep_freed_memory() -> bool {
    if std::env::var_os("GLIBC_TUNABLES").is_some() {
        return false;
    }
    // From glibc's <malloc.h>.
    const M_TRIM_THRESHOLD: i32 = -1;
    const M_MMAP_THRESHOLD: i32 = -3;
    const M_ARENA_MAX: i32 = -8;
    unsafe extern "C" {
        fn mallopt(param: i32, value: i32) -> i32;
    }
    // SAFETY: mallopt only changes malloc's parameters (it takes malloc's own lock); it is
    // called before this program starts any thread, with values glibc documents as valid.
    unsafe {
        mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
            && mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
            && mallopt(M_ARENA_MAX, ARENA_MAX) == 1
    }
}

/// Elsewhere than glibc: nothing to do.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn keep_freed_memory() -> bool {
    false
}

#[cfg(all(test, target_os = "linux", target_env = "gnu"))]
mod tests {
    use super::*;

    /// This thread's minor page faults so far (field 10 of /proc/thread-self/stat).
    fn minor_faults() -> u64 {
        let stat = std::fs::read_to_string("/proc/thread-self/stat").expect("/proc/thread-self/stat");
        // The command name (field 2) is in parentheses and may hold spaces: count after it.
        let after = &stat[stat.rfind(')').expect("stat has a command name") + 2..];
        after.split(' ').nth(7).and_then(|f| f.parse().ok()).expect("minflt")
    }

    /// Faults taken by allocating, filling and freeing 8 MiB.
    fn faults_for_8_mib() -> u64 {
        let before = minor_faults();
        let v = std::hint::black_box(vec![1u8; 8 << 20]);
        drop(v);
        minor_faults() - before
    }

    /// After the settings, a freed 8 MiB block is reused without faulting its 2,048 pages in
    /// again (glibc's defaults map and unmap it each time, or trim it off the heap). The test
    /// binary has no other test, so nothing else allocates while it runs.
    #[test]
    fn freed_blocks_are_reused_without_faults() {
        if std::env::var_os("GLIBC_TUNABLES").is_some() {
            assert!(!keep_freed_memory(), "GLIBC_TUNABLES must win");
            return;
        }
        assert!(keep_freed_memory(), "mallopt refused a setting");
        let first = faults_for_8_mib();
        assert!(first >= 1024, "the first 8 MiB should fault its pages in: {first}");
        let again: u64 = (0..3).map(|_| faults_for_8_mib()).max().expect("three tries");
        assert!(again < 64, "8 MiB faulted {again} pages in again ({first} the first time)");
    }
}
