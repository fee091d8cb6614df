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
    pub rate_points: Vec<RatePoint>,
    /// Settings the rate points do not fix (profile, update weight).
    pub encoder: EncoderConfig,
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
    pub base_bits: u64,
    pub displacement_bits: u64,
    /// Frame header and chunk framing.
    pub container_bits: u64,
    pub d1_psnr: f64,
    pub d2_psnr: f64,
    pub decode_ms: f64,
}

/// One frame at one rate point: every pass.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameResult {
    pub rate_point: usize,
    pub frame: usize,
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
    pub rate_point: String,
    pub qp: i32,
    pub base_ratio: f64,
    pub levels: u8,
    pub bitdepth: u8,
    /// Passes kept per frame (frames with fewer keep all of theirs).
    pub pass: usize,
    /// Every frame is complete at this pass: the rate point's lossless point.
    pub last: bool,
    pub frames: usize,
    /// Sums over the frames.
    pub total_bits: u64,
    pub base_bits: u64,
    pub displacement_bits: u64,
    pub container_bits: u64,
    pub kbps: f64,
    /// Means of the per-frame PSNRs.
    pub d1_psnr: f64,
    pub d2_psnr: f64,
    /// Mean per-frame encode time (all passes) and decode time (this many passes).
    pub encode_ms: f64,
    pub decode_ms: f64,
}

/// What [`run`] measured.
#[derive(Clone, Debug)]
pub struct EvalReport {
    pub frames: Vec<PathBuf>,
    pub rate_points: Vec<RatePoint>,
    pub results: Vec<FrameResult>,
    pub rows: Vec<Row>,
    pub fps: f64,
    pub wall_s: f64,
}

/// Progress of [`run`], for a bar or a log.
#[derive(Clone, Debug)]
pub struct Progress<'a> {
    pub done: usize,
    pub jobs: usize,
    pub rate_point: &'a str,
    pub frame: &'a std::path::Path,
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
            let input = mesh::load(&frames[f])?;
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
                r.rate_point,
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
    pub frames: usize,
    /// Frames that reached their target.
    pub met: usize,
    /// Mean and largest (by size) of achieved / target − 1.
    pub mean_relative: f64,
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
