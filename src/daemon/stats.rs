//! The daemon's counters, rendered in Prometheus text format at `/metrics`.

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// Pipeline stages with latency counters.
pub const STAGES: [&str; 3] = ["front_end", "zerotree", "mux"];

/// Shared counters; every field is safe to bump from any task.
#[derive(Debug, Default)]
pub struct Stats {
    pub frames_in: AtomicU64,
    pub frames_coded: AtomicU64,
    pub frames_failed: AtomicU64,
    /// Frames a relay client skipped because it fell behind.
    pub frames_dropped: AtomicU64,
    pub segments_written: AtomicU64,
    pub clients: AtomicU64,
    pub bytes_out: AtomicU64,
    /// Per stage: total microseconds and count.
    pub stage_us: [AtomicU64; 3],
    pub stage_n: [AtomicU64; 3],
    /// Frames waiting between stages (ingest → coding, coding → mux).
    pub queue_ingest: AtomicU64,
    pub queue_mux: AtomicU64,
    /// Ingest-to-relay latency: total microseconds, count, and the largest.
    pub latency_us: AtomicU64,
    pub latency_n: AtomicU64,
    pub latency_max_us: AtomicU64,
}

impl Stats {
    pub fn stage(&self, i: usize, d: std::time::Duration) {
        self.stage_us[i].fetch_add(d.as_micros() as u64, Relaxed);
        self.stage_n[i].fetch_add(1, Relaxed);
    }

    pub fn latency(&self, d: std::time::Duration) {
        let us = d.as_micros() as u64;
        self.latency_us.fetch_add(us, Relaxed);
        self.latency_n.fetch_add(1, Relaxed);
        self.latency_max_us.fetch_max(us, Relaxed);
    }

    /// Prometheus text exposition format (version 0.0.4).
    pub fn render(&self) -> String {
        let mut s = String::new();
        let counter = |s: &mut String, name: &str, help: &str, v: u64| {
            let _ = writeln!(s, "# HELP ztmesh_{name} {help}\n# TYPE ztmesh_{name} counter\nztmesh_{name} {v}");
        };
        let gauge = |s: &mut String, name: &str, help: &str, v: u64| {
            let _ = writeln!(s, "# HELP ztmesh_{name} {help}\n# TYPE ztmesh_{name} gauge\nztmesh_{name} {v}");
        };
        counter(&mut s, "frames_in_total", "Frames taken by ingest.", self.frames_in.load(Relaxed));
        counter(&mut s, "frames_coded_total", "Frames coded and muxed.", self.frames_coded.load(Relaxed));
        counter(
            &mut s,
            "frames_failed_total",
            "Malformed frames, logged and skipped.",
            self.frames_failed.load(Relaxed),
        );
        counter(
            &mut s,
            "frames_dropped_total",
            "Frames relay clients skipped after falling behind.",
            self.frames_dropped.load(Relaxed),
        );
        counter(
            &mut s,
            "segments_written_total",
            "Segments closed and renamed into place.",
            self.segments_written.load(Relaxed),
        );
        counter(&mut s, "relay_bytes_total", "Bytes sent to relay clients.", self.bytes_out.load(Relaxed));
        gauge(&mut s, "relay_clients", "Connected live clients.", self.clients.load(Relaxed));
        gauge(&mut s, "queue_depth_ingest", "Frames waiting for coding.", self.queue_ingest.load(Relaxed));
        gauge(
            &mut s,
            "queue_depth_mux",
            "Coded frames waiting for the mux (reordering).",
            self.queue_mux.load(Relaxed),
        );
        let _ = writeln!(
            s,
            "# HELP ztmesh_stage_seconds Time spent per pipeline stage.\n# TYPE ztmesh_stage_seconds summary"
        );
        for (i, name) in STAGES.iter().enumerate() {
            let _ = writeln!(
                s,
                "ztmesh_stage_seconds_sum{{stage=\"{name}\"}} {}",
                self.stage_us[i].load(Relaxed) as f64 / 1e6
            );
            let _ = writeln!(s, "ztmesh_stage_seconds_count{{stage=\"{name}\"}} {}", self.stage_n[i].load(Relaxed));
        }
        let _ = writeln!(
            s,
            "# HELP ztmesh_latency_seconds Ingest to relay, per frame.\n# TYPE ztmesh_latency_seconds summary"
        );
        let _ = writeln!(s, "ztmesh_latency_seconds_sum {}", self.latency_us.load(Relaxed) as f64 / 1e6);
        let _ = writeln!(s, "ztmesh_latency_seconds_count {}", self.latency_n.load(Relaxed));
        gauge(
            &mut s,
            "latency_max_microseconds",
            "Largest ingest-to-relay latency seen.",
            self.latency_max_us.load(Relaxed),
        );
        s
    }
}
