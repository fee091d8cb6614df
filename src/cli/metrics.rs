//! `ztmesh metrics` and `ztmesh bdrate`: D1/D2 PSNR of two meshes, BD figures of two RD curves.

use clap::{Args, ValueEnum};
use std::path::PathBuf;
use ztmesh::metrics;
use ztmesh::{Error, Result, mesh};

/// `ztmesh metrics`'s arguments.
#[derive(Args)]
pub struct MetricsArgs {
    /// The reference mesh (the input frame): its bounding box gives the default peak.
    reference: PathBuf,
    /// The mesh measured against it (a decoded frame, for instance).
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
    /// Threads: 2 or more measure the two directions at once (the same numbers; more than
    /// 2 are not used). Default: one per core.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: Option<u16>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs `metrics`.
pub fn run_metrics(a: MetricsArgs) -> Result<()> {
    let MetricsArgs { reference, distorted, grid, vertices, exact, peak, threads, json } = a;
    let cfg = metrics::MetricsConfig {
        sampling: if vertices { metrics::Sampling::Vertices } else { metrics::Sampling::Grid(grid) },
        target: if exact { metrics::Target::Surface } else { metrics::Target::NearestSample },
        peak,
    };
    let threads = threads.map_or_else(|| ztmesh::parallel::default_workers(2), usize::from);
    let r = metrics::compare_with(&mesh::load(&reference)?, &mesh::load(&distorted)?, &cfg, threads)?;
    let v = serde_json::json!({
        "d1_psnr": r.d1_psnr, "d2_psnr": r.d2_psnr, "d1_mse": r.d1_mse, "d2_mse": r.d2_mse,
        "hausdorff": r.hausdorff, "peak": r.peak,
        "a_to_b": {"samples": r.a_to_b.samples, "d1_mse": r.a_to_b.d1_mse, "d2_mse": r.a_to_b.d2_mse, "max": r.a_to_b.max_distance},
        "b_to_a": {"samples": r.b_to_a.samples, "d1_mse": r.b_to_a.d1_mse, "d2_mse": r.b_to_a.d2_mse, "max": r.b_to_a.max_distance},
    });
    if json {
        out!("{}", serde_json::to_string_pretty(&v).expect("json"));
    } else {
        out!(
            "D1 PSNR {:.4} dB   D2 PSNR {:.4} dB   Hausdorff {:.6}   (peak {}, symmetric: worse direction)",
            r.d1_psnr,
            r.d2_psnr,
            r.hausdorff,
            r.peak
        );
        out!("A->B: {} samples, D1 MSE {:.6e}, D2 MSE {:.6e}", r.a_to_b.samples, r.a_to_b.d1_mse, r.a_to_b.d2_mse);
        out!("B->A: {} samples, D1 MSE {:.6e}, D2 MSE {:.6e}", r.b_to_a.samples, r.b_to_a.d1_mse, r.b_to_a.d2_mse);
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
