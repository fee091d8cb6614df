//! The daemon's counters, rendered in Prometheus text format at `/metrics`.

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// Pipeline stages with latency counters.
pub const STAGES: [&str; 4] = ["remesh", "wavelet", "zerotree", "mux"];

/// Shared counters; every field is safe to bump from any task.
#[derive(Debug, Default)]
pub struct Stats {
    /// Frames taken from the ingest sources.
    pub frames_in: AtomicU64,
    /// Frames coded.
    pub frames_coded: AtomicU64,
    /// Frames that could not be read or coded.
    pub frames_failed: AtomicU64,
    /// Frames a relay client skipped because it fell behind.
    pub frames_dropped: AtomicU64,
    /// Segments closed.
    pub segments_written: AtomicU64,
    /// Finished segments deleted under the retention limits.
    pub segments_deleted: AtomicU64,
    /// Bytes of the finished segments on disk.
    pub segment_bytes: AtomicU64,
    /// Watched files removed once their frames were in closed segments (`--remove-ingested`).
    pub ingest_files_removed: AtomicU64,
    /// Live relay clients connected.
    pub clients: AtomicU64,
    /// Live clients answered 503 because `--max-clients` were connected.
    pub clients_refused: AtomicU64,
    /// TCP ingest connections open.
    pub ingest_connections: AtomicU64,
    /// TCP ingest connections closed at once because `--max-ingest-connections` were open.
    pub ingest_refused: AtomicU64,
    /// Receipts a TCP ingest client asked for but never got: it read too few of them.
    pub receipts_dropped: AtomicU64,
    /// Relay HTTP connections open.
    pub http_connections: AtomicU64,
    /// Relay HTTP connections closed for sending no request in time.
    pub http_timeouts: AtomicU64,
    /// Relay HTTP connections closed because their client took none of a response in time.
    pub http_stalls: AtomicU64,
    /// Bytes the relay sent to clients.
    pub bytes_out: AtomicU64,
    /// Per stage ([`STAGES`]): total microseconds.
    pub stage_us: [AtomicU64; 4],
    /// Per stage: frames timed.
    pub stage_n: [AtomicU64; 4],
    /// Frames waiting between ingest and coding.
    pub queue_ingest: AtomicU64,
    /// Coded frames waiting for the mux.
    pub queue_mux: AtomicU64,
    /// The most coded frames the mux has held for reordering at once.
    pub queue_mux_max: AtomicU64,
    /// The bound on it ([`super::reorder_window`]).
    pub reorder_window: AtomicU64,
    /// Ingest-to-relay latency: total microseconds.
    pub latency_us: AtomicU64,
    /// Ingest-to-relay latency: the largest, microseconds.
    pub latency_max_us: AtomicU64,
    /// Ingest-to-relay latency histogram: bucket k counts latencies ≤ [`bucket_bound_us`]`(k)`.
    pub latency_buckets: [AtomicU64; BUCKETS],
}

/// Latency histogram buckets: 2 per octave from 1 ms (to about 46 s), the last one open-ended.
pub const BUCKETS: usize = 32;

/// Upper bound of latency bucket `k`, in microseconds: 1000 · 2^(k/2).
pub fn bucket_bound_us(k: usize) -> f64 {
    1000.0 * 2f64.powf(k as f64 / 2.0)
}

impl Stats {
    /// The segment counters, from the writer.
    pub fn segments(&self, w: &super::segment::SegmentWriter) {
        self.segments_written.store(w.closed(), Relaxed);
        self.segments_deleted.store(w.deleted(), Relaxed);
        self.segment_bytes.store(w.bytes_on_disk(), Relaxed);
        self.ingest_files_removed.store(w.removed(), Relaxed);
    }

    /// Records one frame's time in stage `i` (an index into [`STAGES`]).
    pub fn stage(&self, i: usize, d: std::time::Duration) {
        self.stage_us[i].fetch_add(d.as_micros() as u64, Relaxed);
        self.stage_n[i].fetch_add(1, Relaxed);
    }

    /// Records one frame's ingest-to-relay latency.
    pub fn latency(&self, d: std::time::Duration) {
        let us = d.as_micros() as u64;
        self.latency_us.fetch_add(us, Relaxed);
        self.latency_max_us.fetch_max(us, Relaxed);
        let k = (0..BUCKETS - 1).find(|&k| us as f64 <= bucket_bound_us(k)).unwrap_or(BUCKETS - 1);
        self.latency_buckets[k].fetch_add(1, Relaxed);
    }

    /// The latency quantile q (0..1) from the histogram: the bound of the bucket holding it.
    pub fn latency_quantile_us(&self, q: f64) -> Option<f64> {
        let counts: Vec<u64> = self.latency_buckets.iter().map(|b| b.load(Relaxed)).collect();
        let total: u64 = counts.iter().sum();
        if total == 0 {
            return None;
        }
        let want = (q * total as f64).ceil().max(1.0) as u64;
        let mut acc = 0;
        for (k, c) in counts.iter().enumerate() {
            acc += c;
            if acc >= want {
                return Some(bucket_bound_us(k));
            }
        }
        None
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
        counter(
            &mut s,
            "segments_deleted_total",
            "Old segments deleted to keep within --keep-segments and --keep-mib.",
            self.segments_deleted.load(Relaxed),
        );
        counter(
            &mut s,
            "ingest_files_removed_total",
            "Watched files removed once their frames were in closed segments (--remove-ingested).",
            self.ingest_files_removed.load(Relaxed),
        );
        gauge(
            &mut s,
            "segment_bytes",
            "Bytes of the finished segments on disk (an earlier run's included).",
            self.segment_bytes.load(Relaxed),
        );
        counter(&mut s, "relay_bytes_total", "Bytes sent to relay clients.", self.bytes_out.load(Relaxed));
        gauge(&mut s, "relay_clients", "Connected live clients.", self.clients.load(Relaxed));
        counter(
            &mut s,
            "relay_clients_refused_total",
            "Live clients refused because --max-clients were connected.",
            self.clients_refused.load(Relaxed),
        );
        gauge(&mut s, "http_connections", "Open relay HTTP connections.", self.http_connections.load(Relaxed));
        counter(
            &mut s,
            "http_idle_closed_total",
            "Relay HTTP connections closed after --http-timeout-secs without a request.",
            self.http_timeouts.load(Relaxed),
        );
        counter(
            &mut s,
            "http_stalled_closed_total",
            "Relay HTTP connections closed after --http-timeout-secs in which the client took none of a response.",
            self.http_stalls.load(Relaxed),
        );
        gauge(&mut s, "ingest_connections", "Open TCP ingest connections.", self.ingest_connections.load(Relaxed));
        counter(
            &mut s,
            "ingest_receipts_dropped_total",
            "Receipts not delivered to TCP ingest clients that did not read them.",
            self.receipts_dropped.load(Relaxed),
        );
        counter(
            &mut s,
            "ingest_connections_refused_total",
            "TCP ingest connections closed because --max-ingest-connections were open.",
            self.ingest_refused.load(Relaxed),
        );
        gauge(&mut s, "queue_depth_ingest", "Frames waiting for coding.", self.queue_ingest.load(Relaxed));
        gauge(
            &mut s,
            "queue_depth_mux",
            "Coded frames waiting for the mux (reordering).",
            self.queue_mux.load(Relaxed),
        );
        gauge(
            &mut s,
            "queue_depth_mux_max",
            "The most coded frames held for reordering at once.",
            self.queue_mux_max.load(Relaxed),
        );
        gauge(
            &mut s,
            "reorder_window",
            "Frames allowed between ingest and the mux (bounds the reordering).",
            self.reorder_window.load(Relaxed),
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
        let _ = writeln!(s, "# HELP ztmesh_latency_seconds Ingest to relay, per frame.");
        let _ = writeln!(s, "# TYPE ztmesh_latency_seconds histogram");
        let mut acc = 0;
        for (k, b) in self.latency_buckets.iter().enumerate() {
            acc += b.load(Relaxed);
            let le = if k == BUCKETS - 1 { "+Inf".to_string() } else { format!("{}", bucket_bound_us(k) / 1e6) };
            let _ = writeln!(s, "ztmesh_latency_seconds_bucket{{le=\"{le}\"}} {acc}");
        }
        let _ = writeln!(s, "ztmesh_latency_seconds_sum {}", self.latency_us.load(Relaxed) as f64 / 1e6);
        // The count is the +Inf bucket as read above, as the format requires (a count kept
        // apart could be a frame ahead of the buckets while one is being recorded).
        let _ = writeln!(s, "ztmesh_latency_seconds_count {acc}");
        let max = self.latency_max_us.load(Relaxed);
        gauge(&mut s, "latency_max_microseconds", "Largest ingest-to-relay latency seen.", max);
        for (q, name) in [(0.5, "p50"), (0.99, "p99")] {
            let v = self.latency_quantile_us(q).unwrap_or(0.0) as u64;
            gauge(&mut s, &format!("latency_{name}_microseconds"), "Latency quantile (histogram bucket bound).", v);
        }
        process_metrics(&mut s);
        s
    }
}

/// The process's resident memory and file descriptors, under the names Prometheus's own
/// process collectors use, so that "memory flat over time" and "descriptors left for the
/// segment writer" can be watched where the daemon runs. From `/proc` (Linux); absent where
/// it cannot be read.
fn process_metrics(s: &mut String) {
    let mut gauge = |name: &str, help: &str, v: u64| {
        let _ = writeln!(s, "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {v}");
    };
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kib =
        status.lines().find_map(|l| l.strip_prefix("VmRSS:")?.trim().strip_suffix("kB")?.trim().parse::<u64>().ok());
    if let Some(kib) = kib {
        gauge("process_resident_memory_bytes", "Resident memory size in bytes.", kib * 1024);
    }
    if let Ok(fds) = std::fs::read_dir("/proc/self/fd") {
        gauge("process_open_fds", "Number of open file descriptors.", fds.count() as u64);
    }
    let limits = std::fs::read_to_string("/proc/self/limits").unwrap_or_default();
    let max = limits
        .lines()
        .find(|l| l.starts_with("Max open files"))
        .and_then(|l| l.split_whitespace().nth(3)?.parse().ok());
    if let Some(max) = max {
        gauge("process_max_fds", "Maximum number of open file descriptors.", max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks `text` against the Prometheus text exposition format (0.0.4) as a scraper reads
    /// it: every sample belongs to a family declared once by `# TYPE` before it (and described
    /// once by `# HELP`), a family's samples are contiguous and named as its type allows, names
    /// and labels are well formed, values are numbers, and a histogram's buckets rise to a
    /// `+Inf` bucket equal to its count. Returns the families, in order.
    fn check_exposition(text: &str) -> Vec<(String, String)> {
        let name_ok = |n: &str| {
            let mut b = n.bytes();
            b.next().is_some_and(|c| c.is_ascii_alphabetic() || c == b'_' || c == b':')
                && b.all(|c| c.is_ascii_alphanumeric() || c == b'_' || c == b':')
        };
        let mut families: Vec<(String, String)> = Vec::new();
        let mut helped = std::collections::HashSet::new();
        let mut buckets: Vec<(f64, f64)> = Vec::new();
        assert!(text.ends_with('\n'), "the exposition ends with a line feed");
        for line in text.lines() {
            if let Some(rest) = line.strip_prefix("# HELP ") {
                let (name, help) = rest.split_once(' ').expect("HELP has a text");
                assert!(name_ok(name) && !help.is_empty() && helped.insert(name.to_string()), "{line}");
                continue;
            }
            if let Some(rest) = line.strip_prefix("# TYPE ") {
                let (name, kind) = rest.split_once(' ').expect("TYPE has a type");
                assert!(name_ok(name), "{line}");
                assert!(["counter", "gauge", "histogram", "summary", "untyped"].contains(&kind), "{line}");
                assert!(!families.iter().any(|f| f.0 == name), "{name} declared twice");
                families.push((name.to_string(), kind.to_string()));
                continue;
            }
            assert!(!line.starts_with('#') && !line.is_empty(), "stray line {line:?}");
            let (series, value) = line.rsplit_once(' ').expect("a sample has a value");
            let value: f64 = match value {
                "+Inf" => f64::INFINITY,
                "-Inf" => f64::NEG_INFINITY,
                v => v.parse().unwrap_or_else(|_| panic!("{line}: value {v:?}")),
            };
            let (name, labels) = match series.split_once('{') {
                Some((n, l)) => (n, l.strip_suffix('}').unwrap_or_else(|| panic!("{line}: labels"))),
                None => (series, ""),
            };
            let mut le = None;
            for pair in labels.split(',').filter(|p| !p.is_empty()) {
                let (k, v) = pair.split_once('=').unwrap_or_else(|| panic!("{line}: label {pair}"));
                let v = v.strip_prefix('"').and_then(|v| v.strip_suffix('"')).expect("a quoted label value");
                assert!(name_ok(k) && !v.contains(['"', '\\', '\n']), "{line}");
                if k == "le" {
                    le = Some(if v == "+Inf" { f64::INFINITY } else { v.parse::<f64>().expect("le") });
                }
            }
            let (family, kind) = families.last().unwrap_or_else(|| panic!("{name}: a sample before any TYPE"));
            // A sample belongs to the family declared last, so a family's samples are contiguous.
            let suffix = name.strip_prefix(family.as_str()).unwrap_or_else(|| panic!("{name} outside {family}"));
            let allowed: &[&str] = match kind.as_str() {
                "histogram" => &["_bucket", "_sum", "_count"],
                "summary" => &["", "_sum", "_count"],
                _ => &[""],
            };
            assert!(allowed.contains(&suffix), "{name} in {kind} {family}");
            if kind == "histogram" {
                match suffix {
                    "_bucket" => {
                        let le = le.unwrap_or_else(|| panic!("{line}: a bucket without le"));
                        if let Some(&(l, c)) = buckets.last() {
                            assert!(le > l && value >= c, "{line}: buckets must rise");
                        }
                        buckets.push((le, value));
                    }
                    "_count" => {
                        let last = buckets.last().expect("buckets before the count");
                        assert!(last.0 == f64::INFINITY && last.1 == value, "{line}: count is not the +Inf bucket");
                        buckets.clear();
                    }
                    _ => {}
                }
            }
        }
        families
    }

    /// The exposition parses as Prometheus reads it, at rest and with traffic counted.
    #[test]
    fn verify_exposition_format() {
        let st = Stats::default();
        let empty = check_exposition(&st.render());
        for ms in [3u64, 40, 700, 90_000] {
            st.latency(std::time::Duration::from_millis(ms));
        }
        st.stage(0, std::time::Duration::from_millis(12));
        st.frames_in.fetch_add(4, Relaxed);
        let busy = check_exposition(&st.render());
        assert_eq!(empty, busy, "the same families whatever the counts");
        for (name, kind) in &busy {
            assert!(name.ends_with("_total") == (kind == "counter"), "{name} is a {kind}");
        }
        assert!(busy.iter().any(|f| f.1 == "histogram") && busy.iter().any(|f| f.1 == "summary"));
    }

    #[test]
    fn verify_latency_quantiles_and_render() {
        let st = Stats::default();
        for ms in [1u64, 2, 3, 4, 5, 6, 7, 8, 9, 500] {
            st.latency(std::time::Duration::from_millis(ms));
        }
        // The median (5th of 10, 5 ms) sits in the bucket bounded by 1000·2^(5/2) µs ≈ 5.66 ms.
        assert_eq!(st.latency_quantile_us(0.5).unwrap().round(), bucket_bound_us(5).round());
        assert!(st.latency_quantile_us(0.99).unwrap() >= 500_000.0);
        let text = st.render();
        assert!(text.contains("ztmesh_latency_seconds_bucket{le=\"+Inf\"} 10"), "{text}");
        assert!(text.contains("ztmesh_latency_p50_microseconds 5656"), "{text}");
        // This process's own memory and descriptors (a test binary has a few MiB and fds 0-2).
        let value = |name: &str| -> u64 {
            text.lines().find_map(|l| l.strip_prefix(&format!("{name} "))?.parse().ok()).unwrap_or(0)
        };
        assert!(value("process_resident_memory_bytes") > 1 << 20, "{text}");
        let (open, max) = (value("process_open_fds"), value("process_max_fds"));
        assert!(open >= 3 && max >= open, "{open} of {max}");
    }
}
