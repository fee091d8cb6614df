//! Rate-distortion evaluation: `ztmesh eval`, plots and progressive renders (the paper's
//! Fig. 10–12).
//!
//! [`run`] encodes every frame of a sequence at each [`RatePoint`], cuts each stream after every
//! pass, decodes it and measures D1/D2 PSNR against the input frame. The result is one
//! [`Row`] per (rate point, pass): bits split into base mesh, displacements and container,
//! the mean of the per-frame PSNRs (as the MPEG CTC averages), and the encode and decode times.
//! With the `plots` feature, `plot` draws the curves and `render` draws decoded meshes; neither
//! needs a GPU or system fonts.

pub mod hevc;
#[cfg(feature = "plots")]
pub mod plot;
pub mod rate_points;
#[cfg(feature = "plots")]
pub mod render;

pub use rate_points::RatePoint;

use crate::bitstream::FrameParts;
use crate::container::truncate::frame_bytes;
use crate::container::{RateNote, RateTarget};
use crate::error::{Error, Result};
use crate::metrics::{self, MetricsConfig};
use crate::{DecodeOptions, EncoderConfig, decode_frame, encode_frame, mesh};
use serde_json::{Value, json};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

/// Evaluation settings.
#[derive(Clone, Debug)]
pub struct EvalConfig {
    /// The rate points to encode every frame at.
    pub rate_points: Vec<RatePoint>,
    /// Settings the rate points do not fix (profile, update weight).
    pub encoder: EncoderConfig,
    /// How D1/D2 PSNR are measured.
    pub metrics: MetricsConfig,
    /// Frame rate for the kbps column. Default 30.
    pub fps: f64,
    /// Worker threads; default one per core.
    pub workers: Option<usize>,
    /// Rate control: each frame's QP and passes are chosen for this target (the rate points
    /// still fix the base ratio, levels and bit depth); every frame's landing is reported.
    pub target: Option<RateTarget>,
}

impl EvalConfig {
    /// Settings for `rate_points`, every other one at its default.
    pub fn new(rate_points: Vec<RatePoint>) -> Self {
        EvalConfig {
            rate_points,
            encoder: EncoderConfig::default(),
            metrics: MetricsConfig::default(),
            fps: 30.0,
            workers: None,
            target: None,
        }
    }
}

/// One frame cut after some pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassPoint {
    /// Passes decoded (the frame's own count when the row asks for more).
    pub passes: usize,
    /// Container bytes of the frame cut here, times 8.
    pub total_bits: u64,
    /// The base-mesh unit's bits.
    pub base_bits: u64,
    /// The pass units' bits.
    pub displacement_bits: u64,
    /// Frame header and chunk framing.
    pub container_bits: u64,
    /// D1 (point-to-point) PSNR of the decoded frame against the input, dB.
    pub d1_psnr: f64,
    /// D2 (point-to-plane) PSNR, dB.
    pub d2_psnr: f64,
    /// Milliseconds to decode this many passes.
    pub decode_ms: f64,
}

/// One frame at one rate point: every pass.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameResult {
    /// Index into [`EvalConfig::rate_points`].
    pub rate_point: usize,
    /// Index into [`EvalReport::frames`].
    pub frame: usize,
    /// Milliseconds to encode the frame (all passes).
    pub encode_ms: f64,
    /// `points[k - 1]`: cut after k passes. Never empty: a frame with no pass has one point,
    /// the base-only frame.
    pub points: Vec<PassPoint>,
    /// What rate control aimed at and reached, under [`EvalConfig::target`].
    pub rate: Option<RateNote>,
}

/// One (rate point, pass) row of `rd.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The rate point's name.
    pub rate_point: String,
    /// The rate point's QP (every component's).
    pub qp: i32,
    /// The rate point's base ratio (base faces / input faces).
    pub base_ratio: f64,
    /// The rate point's subdivision levels.
    pub levels: u8,
    /// The rate point's bit depth.
    pub bitdepth: u8,
    /// Passes kept per frame (frames with fewer keep all of theirs).
    pub pass: usize,
    /// Every frame is complete at this pass: the rate point's lossless point.
    pub last: bool,
    /// Frames summed.
    pub frames: usize,
    /// Container bits, summed over the frames.
    pub total_bits: u64,
    /// Base-mesh unit bits, summed.
    pub base_bits: u64,
    /// Pass unit bits, summed.
    pub displacement_bits: u64,
    /// Frame header and chunk framing bits, summed.
    pub container_bits: u64,
    /// The total bits per frame as kbit/s at [`EvalReport::fps`].
    pub kbps: f64,
    /// Mean of the per-frame D1 PSNRs.
    pub d1_psnr: f64,
    /// Mean of the per-frame D2 PSNRs.
    pub d2_psnr: f64,
    /// Mean per-frame encode time (all passes), ms.
    pub encode_ms: f64,
    /// Mean per-frame decode time of this many passes, ms.
    pub decode_ms: f64,
}

/// What [`run`] measured.
#[derive(Clone, Debug)]
pub struct EvalReport {
    /// The input frames, in order.
    pub frames: Vec<PathBuf>,
    /// The rate points, in order.
    pub rate_points: Vec<RatePoint>,
    /// Every (rate point, frame) measured.
    pub results: Vec<FrameResult>,
    /// The rows of `rd.csv`: per rate point, per pass.
    pub rows: Vec<Row>,
    /// The frame rate the kbps column assumes.
    pub fps: f64,
    /// Seconds the whole run took.
    pub wall_s: f64,
}

/// Progress of [`run`], for a bar or a log.
#[derive(Clone, Debug)]
pub struct Progress<'a> {
    /// Frames measured so far, this one included.
    pub done: usize,
    /// Frames to measure in all (frames × rate points).
    pub jobs: usize,
    /// The rate point just measured.
    pub rate_point: &'a str,
    /// The frame just measured.
    pub frame: &'a std::path::Path,
    /// What it measured.
    pub result: &'a FrameResult,
}

/// Measures one frame at one rate point (with rate control to `target`, if given).
pub fn measure_frame(
    input: &mesh::Mesh,
    cfg: &EncoderConfig,
    metrics_cfg: &MetricsConfig,
    index: u32,
    target: Option<RateTarget>,
) -> Result<(f64, Vec<PassPoint>, Option<RateNote>)> {
    let t = Instant::now();
    let (enc, rate) = match target {
        None => (encode_frame(input, cfg)?, None),
        Some(t) => {
            let (e, n) = crate::codec::rate::encode_to_target(input, cfg, t, index, metrics_cfg)?;
            (e, Some(n))
        }
    };
    let encode_ms = t.elapsed().as_secs_f64() * 1e3;
    let parts = FrameParts::split(&enc.bytes)?;
    let base_bits = parts.base.len() as u64 * 8;
    let mut points = Vec::with_capacity(parts.passes.len());
    let mut displacement_bits = 0;
    for k in 1..=parts.passes.len() {
        displacement_bits += parts.passes[k - 1].len() as u64 * 8;
        let t = Instant::now();
        let dec = decode_frame(enc.truncated(k), &DecodeOptions::default())?;
        let decode_ms = t.elapsed().as_secs_f64() * 1e3;
        let m = metrics::compare(input, &dec.mesh, metrics_cfg)?;
        let total_bits = frame_bytes(index, &parts, k) * 8;
        points.push(PassPoint {
            passes: k,
            total_bits,
            base_bits,
            displacement_bits,
            container_bits: total_bits - base_bits - displacement_bits,
            d1_psnr: m.d1_psnr,
            d2_psnr: m.d2_psnr,
            decode_ms,
        });
    }
    if points.is_empty() {
        // No pass at all (every coefficient zero): the base-only frame is the whole stream.
        let dec = decode_frame(&enc.bytes, &DecodeOptions::default())?;
        let m = metrics::compare(input, &dec.mesh, metrics_cfg)?;
        let total_bits = frame_bytes(index, &parts, 0) * 8;
        points.push(PassPoint {
            passes: 0,
            total_bits,
            base_bits,
            displacement_bits: 0,
            container_bits: total_bits - base_bits,
            d1_psnr: m.d1_psnr,
            d2_psnr: m.d2_psnr,
            decode_ms: 0.0,
        });
    }
    Ok((encode_ms, points, rate))
}

/// Encodes, cuts, decodes and measures every frame at every rate point, on one worker per core.
/// The first failure stops the run with the frame and rate point named.
pub fn run(frames: &[PathBuf], cfg: &EvalConfig, progress: &mut dyn FnMut(Progress<'_>)) -> Result<EvalReport> {
    if frames.is_empty() {
        return Err(Error::Config("eval: no frames".into()));
    }
    if cfg.rate_points.is_empty() {
        return Err(Error::Config("eval: no rate points".into()));
    }
    let configs: Vec<EncoderConfig> = cfg.rate_points.iter().map(|r| r.config(&cfg.encoder)).collect();
    for (c, r) in configs.iter().zip(&cfg.rate_points) {
        c.validate().map_err(|e| Error::Config(format!("eval: rate point {}: {e}", r.name)))?;
    }
    let started = Instant::now();
    let jobs = frames.len() * configs.len();
    let workers = cfg.workers.unwrap_or_else(|| crate::parallel::default_workers(jobs));
    let mut results: Vec<Option<FrameResult>> = vec![None; jobs];
    let mut failure = None;
    let mut done = 0;
    // Job j is rate point j / frames, frame j % frames: a rate point's frames finish together.
    crate::parallel::run_jobs(
        jobs,
        workers,
        |j| {
            let (r, f) = (j / frames.len(), j % frames.len());
            let input = crate::codec::sequence::load_frame(&frames[f])?;
            let (encode_ms, points, rate) = measure_frame(&input, &configs[r], &cfg.metrics, f as u32, cfg.target)?;
            Ok::<_, Error>(FrameResult { rate_point: r, frame: f, encode_ms, points, rate })
        },
        |j, res| {
            let (r, f) = (j / frames.len(), j % frames.len());
            match res {
                Ok(fr) => {
                    done += 1;
                    progress(Progress {
                        done,
                        jobs,
                        rate_point: &cfg.rate_points[r].name,
                        frame: &frames[f],
                        result: &fr,
                    });
                    results[j] = Some(fr);
                    ControlFlow::Continue(())
                }
                Err(e) => {
                    // The cause keeps its kind: a frame that does not code is not a bad setting.
                    failure = Some(e.during(format!(
                        "eval: {} at rate point {}",
                        frames[f].display(),
                        cfg.rate_points[r].name
                    )));
                    ControlFlow::Break(())
                }
            }
        },
    );
    if let Some(e) = failure {
        return Err(e);
    }
    let results: Vec<FrameResult> = results.into_iter().flatten().collect();
    let rows = aggregate(&cfg.rate_points, frames.len(), &results, cfg.fps);
    Ok(EvalReport {
        frames: frames.to_vec(),
        rate_points: cfg.rate_points.clone(),
        results,
        rows,
        fps: cfg.fps,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Rows from per-frame results: for pass k, each frame contributes its cut after min(k, its
/// passes), so every row covers every frame and the last row of a rate point is lossless.
pub fn aggregate(points: &[RatePoint], frames: usize, results: &[FrameResult], fps: f64) -> Vec<Row> {
    let mut rows = Vec::new();
    for (r, rp) in points.iter().enumerate() {
        let mine: Vec<&FrameResult> = results.iter().filter(|f| f.rate_point == r).collect();
        let max_passes = mine.iter().map(|f| f.points.len()).max().unwrap_or(0);
        let n = mine.len().max(1) as f64;
        let encode_ms = mine.iter().map(|f| f.encode_ms).sum::<f64>() / n;
        for k in 1..=max_passes {
            let cut: Vec<&PassPoint> =
                mine.iter().filter_map(|f| f.points.get(k.min(f.points.len()).saturating_sub(1))).collect();
            let sum = |g: fn(&PassPoint) -> u64| cut.iter().map(|p| g(p)).sum::<u64>();
            let mean = |g: fn(&PassPoint) -> f64| cut.iter().map(|p| g(p)).sum::<f64>() / n;
            let total_bits = sum(|p| p.total_bits);
            rows.push(Row {
                rate_point: rp.name.clone(),
                qp: rp.qp,
                base_ratio: rp.base_ratio,
                levels: rp.levels,
                bitdepth: rp.bitdepth,
                pass: k,
                last: k == max_passes,
                frames: mine.len().min(frames),
                total_bits,
                base_bits: sum(|p| p.base_bits),
                displacement_bits: sum(|p| p.displacement_bits),
                container_bits: sum(|p| p.container_bits),
                kbps: total_bits as f64 / n * fps / 1000.0,
                d1_psnr: mean(|p| p.d1_psnr),
                d2_psnr: mean(|p| p.d2_psnr),
                encode_ms,
                decode_ms: mean(|p| p.decode_ms),
            });
        }
    }
    rows
}

/// The columns of `rd.csv`, in order.
pub const CSV_COLUMNS: &[&str] = &[
    "rate_point",
    "qp",
    "base_ratio",
    "levels",
    "bitdepth",
    "pass",
    "last",
    "frames",
    "total_bits",
    "base_bits",
    "displacement_bits",
    "container_bits",
    "kbps",
    "d1_psnr",
    "d2_psnr",
    "encode_ms",
    "decode_ms",
];

impl EvalReport {
    /// `rd.csv`: a header, then one line per row. `ztmesh bdrate` reads it (the `last` rows).
    pub fn to_csv(&self) -> String {
        let mut s = CSV_COLUMNS.join(",");
        s.push('\n');
        for r in &self.rows {
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{:.4},{:.4},{:.2},{:.2}\n",
                crate::io::csv::field(&r.rate_point),
                r.qp,
                r.base_ratio,
                r.levels,
                r.bitdepth,
                r.pass,
                r.last as u8,
                r.frames,
                r.total_bits,
                r.base_bits,
                r.displacement_bits,
                r.container_bits,
                r.kbps,
                r.d1_psnr,
                r.d2_psnr,
                r.encode_ms,
                r.decode_ms
            ));
        }
        s
    }

    /// `rd.json`: the settings, the rows, and every frame's per-pass figures.
    pub fn to_json(&self, metrics_cfg: &MetricsConfig) -> Value {
        let rows: Vec<Value> = self
            .rows
            .iter()
            .map(|r| {
                json!({
                    "rate_point": r.rate_point, "qp": r.qp, "base_ratio": r.base_ratio, "levels": r.levels,
                    "bitdepth": r.bitdepth, "pass": r.pass, "last": r.last, "frames": r.frames,
                    "total_bits": r.total_bits, "base_bits": r.base_bits,
                    "displacement_bits": r.displacement_bits, "container_bits": r.container_bits,
                    "kbps": r.kbps, "d1_psnr": r.d1_psnr, "d2_psnr": r.d2_psnr,
                    "encode_ms": r.encode_ms, "decode_ms": r.decode_ms,
                })
            })
            .collect();
        let frames: Vec<Value> = self
            .results
            .iter()
            .map(|f| {
                json!({
                    "rate_point": self.rate_points[f.rate_point].name,
                    "frame": self.frames[f.frame].display().to_string(),
                    "encode_ms": f.encode_ms,
                    "rate_control": f.rate.map(|n| rate_json(&n)),
                    "passes": f.points.iter().map(|p| json!({
                        "pass": p.passes, "total_bits": p.total_bits, "base_bits": p.base_bits,
                        "displacement_bits": p.displacement_bits, "container_bits": p.container_bits,
                        "d1_psnr": p.d1_psnr, "d2_psnr": p.d2_psnr, "decode_ms": p.decode_ms,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        let sampling = match metrics_cfg.sampling {
            metrics::Sampling::Grid(n) => format!("grid {n}"),
            metrics::Sampling::Vertices => "vertices".into(),
        };
        json!({
            "frames": self.frames.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "rate_points": self.rate_points.iter().map(|r| json!({
                "name": r.name, "qp": r.qp, "base_ratio": r.base_ratio, "levels": r.levels,
                "bitdepth": r.bitdepth, "frame": format!("{:?}", r.frame).to_lowercase(),
            })).collect::<Vec<_>>(),
            "metrics": { "sampling": sampling, "target": format!("{:?}", metrics_cfg.target), "peak": metrics_cfg.peak },
            "fps": self.fps,
            "wall_s": self.wall_s,
            "rows": rows,
            "rate_control": self.rate_summary().map(|r| json!({
                "frames": r.frames, "met": r.met, "mean_relative": r.mean_relative, "worst_relative": r.worst_relative,
            })),
            "per_frame": frames,
        })
    }

    /// How close rate control landed over all frames, when it ran.
    pub fn rate_summary(&self) -> Option<RateSummary> {
        let notes: Vec<RateNote> = self.results.iter().filter_map(|f| f.rate).collect();
        if notes.is_empty() {
            return None;
        }
        let rel: Vec<f64> = notes.iter().map(relative).collect();
        Some(RateSummary {
            frames: notes.len(),
            met: notes.iter().filter(|n| n.met).count(),
            mean_relative: rel.iter().sum::<f64>() / rel.len() as f64,
            worst_relative: rel.iter().copied().fold(0.0, |w: f64, r| if r.abs() > w.abs() { r } else { w }),
        })
    }
}

/// Rate control over an eval run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateSummary {
    /// Frames coded under rate control.
    pub frames: usize,
    /// Frames that reached their target.
    pub met: usize,
    /// Mean of achieved / target − 1.
    pub mean_relative: f64,
    /// The largest (by size) of achieved / target − 1.
    pub worst_relative: f64,
}

/// achieved / target − 1 of a note.
pub fn relative(n: &RateNote) -> f64 {
    match n.target {
        RateTarget::Bytes(b) => n.achieved / (b.max(1) as f64) - 1.0,
        RateTarget::D1Psnr(p) => n.achieved / p - 1.0,
    }
}

/// A rate-control note as JSON (`rd.json`, `info --json`).
pub fn rate_json(n: &RateNote) -> Value {
    let (kind, target) = match n.target {
        RateTarget::Bytes(b) => ("bytes", b as f64),
        RateTarget::D1Psnr(p) => ("d1_psnr", p),
    };
    json!({"target": kind, "value": target, "achieved": n.achieved, "met": n.met,
        "qp": n.qp, "passes": n.passes, "relative": relative(n)})
}
