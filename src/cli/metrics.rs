//! `ztmesh metrics` and `ztmesh bdrate`: D1/D2 PSNR of two meshes or two sequences, BD figures
//! of two RD curves.

use clap::{Args, ValueEnum};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use ztmesh::codec::sequence::load_frame;
use ztmesh::io::frames;
use ztmesh::metrics;
use ztmesh::{Error, Result};

/// `ztmesh metrics`'s arguments.
#[derive(Args)]
pub struct MetricsArgs {
    /// The reference mesh (the input frame): its bounding box gives the default peak. A
    /// directory of numbered frames or a printf pattern (in_%04d.ply) measures a sequence.
    reference: PathBuf,
    /// The mesh measured against it (a decoded frame, for instance), or for a sequence its
    /// frames (a directory or pattern, out_%04d.ply), paired with the reference's in order.
    distorted: PathBuf,
    /// Grid steps over the largest bounding-box side (mpeg-pcc-mmetric sampling, 2..=4096).
    #[arg(long, default_value_t = 1024, conflicts_with = "vertices",
              value_parser = clap::value_parser!(u32).range(super::GRID_SIZES))]
    grid: u32,
    /// Sample the mesh vertices instead of the grid.
    #[arg(long)]
    vertices: bool,
    /// Measure to the exact closest point of the other surface, not its nearest sample.
    #[arg(long)]
    exact: bool,
    /// PSNR peak (default: the reference's largest bounding-box side).
    #[arg(long, value_parser = super::positive_finite)]
    peak: Option<f64>,
    /// Threads: 2 or more measure the two directions at once, and a sequence's frames one per
    /// thread (the same numbers either way). Default: one per core.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: Option<u16>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs `metrics`: one pair of meshes, or a sequence's frames pair by pair.
pub fn run_metrics(a: MetricsArgs) -> Result<()> {
    let MetricsArgs { reference, distorted, grid, vertices, exact, peak, threads, json } = a;
    let cfg = metrics::MetricsConfig {
        sampling: if vertices { metrics::Sampling::Vertices } else { metrics::Sampling::Grid(grid) },
        target: if exact { metrics::Target::Surface } else { metrics::Target::NearestSample },
        peak,
    };
    let threads = threads.map_or_else(|| ztmesh::parallel::default_workers(usize::MAX), usize::from);
    let sequence = |p: &PathBuf| p.is_dir() || frames::is_pattern(p);
    if sequence(&reference) || sequence(&distorted) {
        return run_sequence(&reference, &distorted, &cfg, threads, json);
    }
    let r = metrics::compare_with(&load_frame(&reference)?, &load_frame(&distorted)?, &cfg, threads)?;
    if json {
        out!("{}", serde_json::to_string_pretty(&metrics_json(&r)).expect("json"));
    } else {
        out!("{}   (peak {}, symmetric: worse direction)", summary_line(&r), r.peak);
        out!("A->B: {} samples, D1 MSE {:.6e}, D2 MSE {:.6e}", r.a_to_b.samples, r.a_to_b.d1_mse, r.a_to_b.d2_mse);
        out!("B->A: {} samples, D1 MSE {:.6e}, D2 MSE {:.6e}", r.b_to_a.samples, r.b_to_a.d1_mse, r.b_to_a.d2_mse);
    }
    Ok(())
}

/// One result's figures, on one line.
fn summary_line(r: &metrics::Metrics) -> String {
    format!("D1 PSNR {:.4} dB   D2 PSNR {:.4} dB   Hausdorff {:.6}", r.d1_psnr, r.d2_psnr, r.hausdorff)
}

fn metrics_json(r: &metrics::Metrics) -> serde_json::Value {
    serde_json::json!({
        "d1_psnr": r.d1_psnr, "d2_psnr": r.d2_psnr, "d1_mse": r.d1_mse, "d2_mse": r.d2_mse,
        "hausdorff": r.hausdorff, "peak": r.peak,
        "a_to_b": {"samples": r.a_to_b.samples, "d1_mse": r.a_to_b.d1_mse, "d2_mse": r.a_to_b.d2_mse, "max": r.a_to_b.max_distance},
        "b_to_a": {"samples": r.b_to_a.samples, "d1_mse": r.b_to_a.d1_mse, "d2_mse": r.b_to_a.d2_mse, "max": r.b_to_a.max_distance},
    })
}

/// The frames of `reference` and `distorted` paired in order: the same count on both sides,
/// and where both name their frames by number, one offset between them throughout (decoded
/// frames are numbered from 0, capture frames often from 1), so that a frame missing on one
/// side with one extra elsewhere is not measured against the wrong one.
fn pair_frames(reference: &Path, distorted: &Path) -> Result<Vec<(PathBuf, PathBuf)>> {
    let (refs, dists) = (frames::expand_inputs(reference)?, frames::expand_inputs(distorted)?);
    if refs.len() != dists.len() {
        return Err(Error::Config(format!(
            "metrics: {} names {} frame(s) and {} names {}; a sequence needs the same number on both sides",
            reference.display(),
            refs.len(),
            distorted.display(),
            dists.len()
        )));
    }
    let numbers: Option<Vec<(u64, u64)>> =
        refs.iter().zip(&dists).map(|(r, d)| Some((frames::stem_number(r)?, frames::stem_number(d)?))).collect();
    if let Some(numbers) = numbers {
        let offset = |&(r, d): &(u64, u64)| i128::from(d) - i128::from(r);
        if let Some(k) = numbers.iter().position(|n| offset(n) != offset(&numbers[0])) {
            return Err(Error::Config(format!(
                "metrics: the frames do not pair up: {} goes with {}, but {} with {}; is a frame missing on one side?",
                refs[0].display(),
                dists[0].display(),
                refs[k].display(),
                dists[k].display()
            )));
        }
    }
    Ok(refs.into_iter().zip(dists).collect())
}

/// `metrics` of a sequence: every pair of frames (one per thread, each measured as `metrics`
/// measures one pair), a line each as they come in order, then the CTC figures: the mean of
/// the frames' PSNRs. A frame that cannot be measured fails the command, naming it: a mean
/// without it would not be the sequence's.
fn run_sequence(
    reference: &Path,
    distorted: &Path,
    cfg: &metrics::MetricsConfig,
    threads: usize,
    json: bool,
) -> Result<()> {
    let pairs = pair_frames(reference, distorted)?;
    let workers = threads.clamp(1, pairs.len());
    // Threads left over go to the two directions of each frame.
    let inner = (threads / workers).max(1);
    let mut results: Vec<metrics::Metrics> = Vec::with_capacity(pairs.len());
    let mut failed = None;
    ztmesh::parallel::run_jobs_in_order(
        pairs.len(),
        workers,
        |i| {
            let (r, d) = &pairs[i];
            metrics::compare_with(&load_frame(r)?, &load_frame(d)?, cfg, inner)
                .map_err(|e| e.during(format!("frame {i} ({} against {})", r.display(), d.display())))
        },
        |i, r| match r {
            Ok(m) => {
                if !json {
                    let (rf, df) = &pairs[i];
                    out!("frame {i}: {} ~ {}: {}", rf.display(), df.display(), summary_line(&m));
                }
                results.push(m);
                ControlFlow::Continue(())
            }
            Err(e) => {
                failed = Some(e);
                ControlFlow::Break(())
            }
        },
    );
    if let Some(e) = failed {
        return Err(e);
    }
    let s = metrics::SequenceMetrics::of(&results).expect("expand_inputs gives at least one frame");
    if json {
        let frames: Vec<serde_json::Value> = pairs
            .iter()
            .zip(&results)
            .map(|((r, d), m)| {
                let mut v = metrics_json(m);
                v["reference"] = r.display().to_string().into();
                v["distorted"] = d.display().to_string().into();
                v
            })
            .collect();
        let v = serde_json::json!({
            "frames": s.frames, "d1_psnr": s.d1_psnr, "d2_psnr": s.d2_psnr, "hausdorff": s.hausdorff,
            "worst_d1_frame": s.worst_d1, "per_frame": frames,
        });
        out!("{}", serde_json::to_string_pretty(&v).expect("json"));
    } else {
        out!(
            "mean of {} frames: D1 PSNR {:.4} dB   D2 PSNR {:.4} dB   (the frames' PSNRs averaged, as the MPEG CTC do; {}, symmetric: worse direction); largest Hausdorff {:.6}; lowest D1 PSNR frame {} ({:.4} dB)",
            s.frames,
            s.d1_psnr,
            s.d2_psnr,
            match cfg.peak {
                Some(p) => format!("peak {p}"),
                None => "each frame's peak its reference's largest bounding-box side".to_string(),
            },
            s.hausdorff,
            s.worst_d1,
            results[s.worst_d1].d1_psnr
        );
    }
    Ok(())
}

/// `ztmesh bdrate`'s arguments.
#[derive(Args)]
pub struct BdrateArgs {
    /// The anchor's RD points (CSV).
    anchor: PathBuf,
    /// The tested codec's RD points (CSV); a negative BD-rate means it needs fewer bits.
    test: PathBuf,
    /// Curve fit: the original cubic (4+ points) or piecewise cubic Hermite (2+ points).
    #[arg(long, value_enum, default_value = "pchip")]
    fit: FitArg,
}

/// Runs `bdrate`.
pub fn run_bdrate(a: BdrateArgs) -> Result<()> {
    let BdrateArgs { anchor, test, fit } = a;
    use ztmesh::metrics::bdrate::{self, Fit};
    let fit = match fit {
        FitArg::Cubic => Fit::Cubic,
        FitArg::Pchip => Fit::Pchip,
    };
    let load = |p: &PathBuf| -> Result<bdrate::Curve> {
        let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
        bdrate::read_curve(&text).map_err(|e| Error::Config(format!("{}: {e}", p.display())))
    };
    let (a, t) = (load(&anchor)?, load(&test)?);
    let mut any = false;
    for (name, ap) in &a.psnr {
        let Some((_, tp)) = t.psnr.iter().find(|(n, _)| n == name) else { continue };
        any = true;
        let rate = bdrate::bd_rate(&a.rate, ap, &t.rate, tp, fit).map_err(|e| Error::Config(e.to_string()))?;
        let psnr = bdrate::bd_psnr(&a.rate, ap, &t.rate, tp, fit).map_err(|e| Error::Config(e.to_string()))?;
        out!("{name}: BD-rate {:+.2}%, BD-PSNR {psnr:+.3} dB", 100.0 * rate);
    }
    if !any {
        return Err(Error::Config("bdrate: the two CSV files share no PSNR column".into()));
    }
    Ok(())
}

/// `bdrate --fit`.
#[derive(Clone, Copy, ValueEnum)]
enum FitArg {
    Cubic,
    Pchip,
}
