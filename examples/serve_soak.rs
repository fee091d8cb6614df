//! Soak and throughput measurement of `ztmesh serve` (the README's daemon table).
//!
//! `cargo build --release && cargo run --release --example serve_soak -- SECONDS CLIENTS [--feed-fps F] [SERVE FLAGS]`
//!
//! Starts the release binary with TCP ingest, feeds the frames of basketball_player and mitch
//! (cycled) as fast as the daemon's backpressure lets it, or with `--feed-fps F` at F frames a
//! second, as a capture rig would (the latency is then the pipeline's own, not time spent
//! queued behind backpressure), keeps CLIENTS slow live clients
//! connected (each reads about 64 KiB/s with a bit-rate budget), samples the daemon's resident
//! memory every 10 s, and prints frames/s, latency quantiles and the memory samples.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn metric(addr: &str, name: &str) -> f64 {
    let Ok(mut s) = TcpStream::connect(addr) else { return 0.0 };
    let _ = write!(s, "GET /metrics HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    let mut t = String::new();
    let _ = s.read_to_string(&mut t);
    t.lines().find_map(|l| l.strip_prefix(&format!("ztmesh_{name} "))).and_then(|v| v.parse().ok()).unwrap_or(0.0)
}

fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(60);
    let clients: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    // `--feed-fps F` is the soak's own; everything else after SECONDS CLIENTS goes to the daemon.
    let mut serve_flags: Vec<String> = args.iter().skip(3).cloned().collect();
    let feed_fps: Option<f64> = match serve_flags.iter().position(|a| a == "--feed-fps") {
        Some(i) => {
            let f = serve_flags.get(i + 1).and_then(|v| v.parse().ok()).filter(|&f: &f64| f > 0.0);
            serve_flags.drain(i..(i + 2).min(serve_flags.len()));
            Some(f.expect("--feed-fps takes a positive number"))
        }
        None => None,
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = root.join("../shared/data/dynamic");
    let mut frames = Vec::new();
    for seq in ["basketball_player", "mitch"] {
        let mut v: Vec<_> = std::fs::read_dir(data.join(seq))
            .expect("shared data")
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "ply"))
            .collect();
        v.sort();
        frames.extend(v.into_iter().map(|p| std::fs::read(p).unwrap()));
    }
    let out = std::env::temp_dir().join(format!("ztmesh-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut child = Command::new(root.join("target/release/ztmesh"))
        .args(["serve", "--tcp", "127.0.0.1:0", "--out", out.to_str().unwrap(), "--listen", "127.0.0.1:0"])
        .args(["--segment-frames", "300", "--relay-buffer", "32"])
        // Anything else after SECONDS CLIENTS goes to `ztmesh serve` (encoder flags, say).
        .args(&serve_flags)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("target/release/ztmesh (cargo build --release first)");
    // The startup lines: the relay's address, then TCP ingest's.
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let addr = line.trim().rsplit("http://").next().unwrap().to_string();
    line.clear();
    stdout.read_line(&mut line).unwrap();
    let ingest: std::net::SocketAddr =
        line.trim().strip_prefix("ztmesh serve: TCP ingest on ").and_then(|a| a.parse().ok()).expect("ingest line");
    std::thread::sleep(Duration::from_millis(300));
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for c in 0..clients {
        let (addr, stop) = (addr.clone(), stop.clone());
        std::thread::spawn(move || {
            let Ok(mut s) = TcpStream::connect(&addr) else { return };
            let _ = write!(s, "GET /live?kbps={}&fps=30 HTTP/1.1\r\nHost: x\r\n\r\n", 2000 + 500 * c);
            let mut buf = vec![0u8; 8192];
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                if s.read(&mut buf).map_or(true, |n| n == 0) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(125)); // ~64 KiB/s
            }
        });
    }
    let feeder_stop = stop.clone();
    let feeder = std::thread::spawn(move || {
        let mut s = TcpStream::connect(ingest).expect("ingest");
        let mut n = 0u64;
        let start = Instant::now();
        while !feeder_stop.load(std::sync::atomic::Ordering::Relaxed) {
            if let Some(fps) = feed_fps {
                // Frame n is due n/F seconds after the start (no drift from the sends' own time).
                let due = start + Duration::from_secs_f64(n as f64 / fps);
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
            }
            let f = &frames[(n as usize) % frames.len()];
            if s.write_all(&(f.len() as u32).to_be_bytes()).and_then(|_| s.write_all(f)).is_err() {
                break;
            }
            n += 1;
        }
        n
    });
    let t0 = Instant::now();
    let coded0 = metric(&addr, "frames_coded_total");
    println!("| elapsed (s) | frames coded | frames/s (last 10 s) | RSS (MiB) | dropped for slow clients | clients |");
    println!("|---:|---:|---:|---:|---:|---:|");
    let mut last = (0.0, coded0);
    while t0.elapsed() < Duration::from_secs(seconds) {
        std::thread::sleep(Duration::from_secs(10));
        let e = t0.elapsed().as_secs_f64();
        let coded = metric(&addr, "frames_coded_total");
        println!(
            "| {e:.0} | {coded} | {:.1} | {:.1} | {} | {} |",
            (coded - last.1) / (e - last.0),
            rss_kib(child.id()) as f64 / 1024.0,
            metric(&addr, "frames_dropped_total"),
            metric(&addr, "relay_clients")
        );
        last = (e, coded);
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let coded = metric(&addr, "frames_coded_total") - coded0;
    let p50 = metric(&addr, "latency_p50_microseconds") / 1e3;
    let p99 = metric(&addr, "latency_p99_microseconds") / 1e3;
    let max = metric(&addr, "latency_max_microseconds") / 1e3;
    let sum = metric(&addr, "latency_seconds_sum");
    let cnt = metric(&addr, "latency_seconds_count");
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
    let _ = child.wait();
    let fed = feeder.join().unwrap_or(0);
    println!();
    println!(
        "sustained: {:.1} frames/s over {elapsed:.0} s ({coded} frames coded, {fed} sent); ingest-to-relay latency mean {:.0} ms, p50 ≤ {p50:.0} ms, p99 ≤ {p99:.0} ms (histogram bucket bounds), max {max:.0} ms",
        coded / elapsed,
        1e3 * sum / cnt.max(1.0)
    );
    let _ = std::fs::remove_dir_all(&out);
}
