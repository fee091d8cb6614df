//! `ztmesh eval`, `ztmesh plot` and `ztmesh render`.

use clap::Args;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use ztmesh::eval::{self, EvalConfig, plot, rate_points, render};
use ztmesh::io::frames;
use ztmesh::metrics::{MetricsConfig, Sampling};
use ztmesh::{DecodeOptions, Error, Result};

/// The largest plot or render side accepted, in pixels. A render is supersampled (2 × 2 by
/// default) with a depth buffer, about 1 GB at this size, and a contact sheet joins several:
/// a side much larger would be an allocation failure of many gigabytes (or a `u32` overflow)
/// instead of an error.
const MAX_IMAGE_SIDE: i64 = 4096;

#[derive(Args)]
pub struct EvalArgs {
    /// A directory of numbered frames, a printf pattern (frame_%04d.ply) or one mesh.
    sequence: PathBuf,
    /// A preset (ctc, ctc-basketball, ctc-mitch, default, quick) or a CSV file with the columns
    /// name, qp, base_ratio, levels, bitdepth and optionally frame. `ctc` picks the V-DMC CTC
    /// table by the sequence's name.
    #[arg(long, default_value = "ctc")]
    rate_points: String,
    /// Where rd.csv, rd.json, rd.svg and rd.png go.
    #[arg(short, long)]
    output: PathBuf,
    /// Use only the first N frames (N ≥ 1).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    frames: Option<u32>,
    /// Metric grid steps over the largest bounding-box side (2..=4096).
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(super::GRID_SIZES))]
    grid: u32,
    /// PSNR peak (default: each input frame's largest bounding-box side).
    #[arg(long, value_parser = super::positive_finite)]
    peak: Option<f64>,
    /// Frame rate for the kbps column.
    #[arg(long, default_value_t = 30.0, value_parser = super::positive_finite)]
    fps: f64,
    /// Curves to overlay on the plot: LABEL=FILE.csv or FILE.csv (a rate column, d1_psnr or
    /// psnr, optionally d2_psnr; rd.csv files work too). Use the same rate unit (kbps).
    #[arg(long)]
    compare: Vec<String>,
    /// Rate control: each frame's QP and passes for at most N container bytes (the rate points
    /// still fix base ratio, levels and bit depth). rd.json and the summary say how close every
    /// frame landed.
    #[arg(long, conflicts_with = "target_psnr")]
    target_bytes: Option<u64>,
    /// Rate control: each frame's QP and passes for at least this D1 PSNR (dB), in the fewest
    /// bytes.
    #[arg(long)]
    target_psnr: Option<f64>,
    /// Worker threads, 1..=256 (default: one per core).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: Option<u16>,
    /// Lifting update weight in [0, 1].
    #[arg(long, default_value_t = 0.125)]
    update_weight: f32,
}

#[derive(Args)]
pub struct PlotArgs {
    /// RD CSV files: `ztmesh eval`'s rd.csv or any CSV with a rate column and d1_psnr/psnr.
    /// The first is drawn solid, the rest dashed as comparisons. LABEL=FILE sets a label.
    #[arg(required = true)]
    inputs: Vec<String>,
    /// The plot: .svg or .png.
    #[arg(short, long)]
    output: PathBuf,
    /// The rate column (default: the first of kbps, total_bits, bits, rate, bytes).
    #[arg(long)]
    rate_column: Option<String>,
    /// The title drawn above the plot.
    #[arg(long, default_value = "RD")]
    title: String,
    /// Plot width in pixels (1..=4096).
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(1..=MAX_IMAGE_SIDE))]
    width: u32,
    /// Plot height in pixels (1..=4096).
    #[arg(long, default_value_t = 520, value_parser = clap::value_parser!(u32).range(1..=MAX_IMAGE_SIDE))]
    height: u32,
}

#[derive(Args)]
pub struct RenderArgs {
    /// A stream (.ztm, .glb carriage, or a bare frame).
    input: PathBuf,
    /// Pass counts to render, comma-separated.
    #[arg(long, default_value = "1,2,3,4,5", value_delimiter = ',')]
    passes: Vec<u32>,
    /// The frame to render, by its index (default: the stream's first).
    #[arg(long)]
    frame: Option<u32>,
    /// Where pass_K.png and contact_sheet.png go.
    #[arg(short, long)]
    output: PathBuf,
    /// Width of each render in pixels (1..=4096).
    #[arg(long, default_value_t = 360, value_parser = clap::value_parser!(u32).range(1..=MAX_IMAGE_SIDE))]
    width: u32,
    /// Height of each render in pixels (1..=4096).
    #[arg(long, default_value_t = 560, value_parser = clap::value_parser!(u32).range(1..=MAX_IMAGE_SIDE))]
    height: u32,
    /// Camera azimuth about the up axis, degrees (0: from +Z when Y is up).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    azimuth: f64,
    /// Camera elevation, degrees.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    elevation: f64,
    /// The up axis.
    #[arg(long, value_enum, default_value = "y")]
    up: UpAxis,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum UpAxis {
    X,
    Y,
    Z,
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// `LABEL=FILE` or `FILE` (label: the file stem).
fn labelled(arg: &str) -> (String, PathBuf) {
    match arg.split_once('=') {
        Some((l, f)) if !l.is_empty() && !Path::new(arg).exists() => (l.to_string(), PathBuf::from(f)),
        _ => {
            let p = PathBuf::from(arg);
            let stem = p.file_stem().map_or("curve".into(), |s| s.to_string_lossy().into_owned());
            (stem, p)
        }
    }
}

fn read_curves(arg: &str, rate_column: Option<&str>, comparison: bool) -> Result<(String, Vec<plot::Curve>)> {
    let (label, path) = labelled(arg);
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    plot::curves_from_csv(&text, &label, rate_column, comparison)
        .map_err(|e| Error::Config(format!("{}: {e}", path.display())))
}

/// Whether a plot written to `output` is a PNG (`.png`) or an SVG (`.svg`); any other name is
/// an error, as an SVG under `plot.jpg` was written before.
fn plot_is_png(output: &Path) -> Result<bool> {
    match output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("png") => Ok(true),
        Some("svg") => Ok(false),
        _ => Err(Error::Config(format!("plot: -o {}: give a .svg or a .png file", output.display()))),
    }
}

fn write_plot(curves: &[plot::Curve], title: &str, rate_label: &str, output: &Path, size: (u32, u32)) -> Result<()> {
    let bytes = if plot_is_png(output)? {
        plot::png(curves, title, rate_label, size)
    } else {
        plot::svg(curves, title, rate_label, size).map(String::into_bytes)
    }
    .map_err(Error::Config)?;
    write(output, &bytes)
}

pub fn run_eval(a: EvalArgs) -> Result<()> {
    let mut files = frames::expand_inputs(&a.sequence)?;
    if let Some(n) = a.frames {
        files.truncate(n as usize);
    }
    let seq_name = a.sequence.file_name().map_or(String::new(), |s| s.to_string_lossy().into_owned());
    let points = match rate_points::preset(&a.rate_points, &a.sequence.to_string_lossy()) {
        Some(p) => p,
        None => {
            let path = Path::new(&a.rate_points);
            let text = std::fs::read_to_string(path).map_err(|e| {
                Error::Config(format!(
                    "--rate-points {}: not a preset ({}) and not a readable file: {e}",
                    a.rate_points,
                    rate_points::PRESETS.join(", ")
                ))
            })?;
            rate_points::parse(&text).map_err(|e| Error::Config(format!("{}: {e}", path.display())))?
        }
    };
    // Read the comparison curves first, so a bad file fails before minutes of work.
    let comparisons: Vec<plot::Curve> = a
        .compare
        .iter()
        .map(|c| read_curves(c, Some("kbps"), true).map(|(_, c)| c))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect();
    create_dir(&a.output)?;
    let mut cfg = EvalConfig::new(points);
    cfg.encoder.update_weight = a.update_weight;
    cfg.metrics = MetricsConfig { sampling: Sampling::Grid(a.grid), peak: a.peak, ..MetricsConfig::default() };
    cfg.fps = a.fps;
    cfg.workers = a.threads.map(usize::from);
    cfg.target = match (a.target_bytes, a.target_psnr) {
        (Some(n), _) => Some(ztmesh::container::RateTarget::Bytes(n)),
        (_, Some(p)) => Some(ztmesh::container::RateTarget::D1Psnr(p)),
        _ => None,
    };
    let jobs = files.len() * cfg.rate_points.len();
    eprintln!(
        "eval: {} frames x {} rate points ({}) from {}",
        files.len(),
        cfg.rate_points.len(),
        cfg.rate_points.iter().map(|r| r.name.as_str()).collect::<Vec<_>>().join(", "),
        a.sequence.display()
    );
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(jobs as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:36}] {pos}/{len} frames, eta {eta} {msg}")
                .expect("static template")
                .progress_chars("=> "),
        );
        b
    });
    let report = eval::run(&files, &cfg, &mut |p| {
        let last = p.result.points.last().copied().unwrap_or_default();
        let name = p.frame.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
        match &bar {
            Some(b) => {
                b.set_message(format!("{} {name}", p.rate_point));
                b.inc(1);
            }
            None => eprintln!(
                "eval: [{}/{}] {} {name}: {} passes, {} bits, D1 {:.2} dB, D2 {:.2} dB (encode {:.0} ms)",
                p.done,
                p.jobs,
                p.rate_point,
                last.passes,
                last.total_bits,
                last.d1_psnr,
                last.d2_psnr,
                p.result.encode_ms
            ),
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let report = report?;
    write(&a.output.join("rd.csv"), report.to_csv().as_bytes())?;
    let json = serde_json::to_string_pretty(&report.to_json(&cfg.metrics)).expect("json");
    write(&a.output.join("rd.json"), json.as_bytes())?;
    let mut curves = plot::curves_from_report(&report);
    curves.extend(comparisons);
    let title = if seq_name.is_empty() { "ztmesh".to_string() } else { seq_name };
    for ext in ["svg", "png"] {
        write_plot(&curves, &title, "kbps", &a.output.join(format!("rd.{ext}")), (1200, 520))?;
    }
    out!(
        "{:<10} {:>5} {:>12} {:>11} {:>11} {:>9} {:>9} {:>10} {:>10}",
        "rate_point",
        "passes",
        "bits/frame",
        "base",
        "displ.",
        "D1 dB",
        "D2 dB",
        "enc ms",
        "dec ms"
    );
    for r in report.rows.iter().filter(|r| r.last) {
        let n = r.frames.max(1) as u64;
        out!(
            "{:<10} {:>5} {:>12} {:>11} {:>11} {:>9.3} {:>9.3} {:>10.1} {:>10.1}",
            r.rate_point,
            r.pass,
            r.total_bits / n,
            r.base_bits / n,
            r.displacement_bits / n,
            r.d1_psnr,
            r.d2_psnr,
            r.encode_ms,
            r.decode_ms
        );
    }
    if let Some(r) = report.rate_summary() {
        out!(
            "rate control: {} of {} frames met the target; achieved / target - 1: mean {:+.2}%, worst {:+.2}%",
            r.met,
            r.frames,
            100.0 * r.mean_relative,
            100.0 * r.worst_relative
        );
    }
    eprintln!(
        "eval: {} jobs in {:.1} s; wrote rd.csv, rd.json, rd.svg, rd.png to {}",
        jobs,
        report.wall_s,
        a.output.display()
    );
    Ok(())
}

pub fn run_plot(a: PlotArgs) -> Result<()> {
    // Before any CSV is read: the name decides the format.
    plot_is_png(&a.output)?;
    let mut curves = Vec::new();
    let mut rate_label = String::new();
    for (i, input) in a.inputs.iter().enumerate() {
        let (col, c) = read_curves(input, a.rate_column.as_deref(), i > 0)?;
        if i == 0 {
            rate_label = col;
        }
        curves.extend(c);
    }
    write_plot(&curves, &a.title, &rate_label, &a.output, (a.width, a.height))?;
    eprintln!("{}: {} curves", a.output.display(), curves.len());
    Ok(())
}

pub fn run_render(a: RenderArgs) -> Result<()> {
    let bytes = std::fs::read(&a.input).map_err(|e| Error::io(&a.input, e))?;
    let (_, frames, _) = super::decode::frames_in(bytes, &a.input.display().to_string())?;
    let f = super::decode::pick_frame(&frames, a.frame, &a.input.display().to_string())?;
    let bitstream = f.bitstream().ok_or_else(|| Error::Decode(format!("frame {} cannot be decoded", f.index)))?;
    if a.passes.is_empty() {
        return Err(Error::Config("--passes: give at least one pass count".into()));
    }
    let full = ztmesh::decode_frame(&bitstream, &DecodeOptions::default())?;
    let (lo, hi) = full.mesh.bounds().ok_or_else(|| Error::Decode("the decoded mesh is empty".into()))?;
    let up = match a.up {
        UpAxis::X => glam::DVec3::X,
        UpAxis::Y => glam::DVec3::Y,
        UpAxis::Z => glam::DVec3::Z,
    };
    let cam = render::Camera::framing(lo, hi, up, a.azimuth, a.elevation);
    let opts = render::RenderOptions { width: a.width, height: a.height, ..Default::default() };
    create_dir(&a.output)?;
    let parts = ztmesh::bitstream::FrameParts::split(&bitstream)?;
    // A count past the frame's passes renders all of them, named by what it shows: a file
    // called pass_9.png with 8 passes in it would lie, and two such counts would be one image.
    let total = full.total_passes;
    let mut counts: Vec<u32> = Vec::new();
    for &k in &a.passes {
        if k > total {
            eprintln!("warning: --passes {k}: the frame has {total} passes; rendering {total}");
        }
        if !counts.contains(&k.min(total)) {
            counts.push(k.min(total));
        }
    }
    let mut tiles = Vec::new();
    for k in counts {
        let dec = ztmesh::decode_frame(&bitstream, &DecodeOptions { max_passes: Some(k), ..Default::default() })?;
        let img = render::render(&dec.mesh, &cam, &opts);
        let path = a.output.join(format!("pass_{k}.png"));
        write(&path, &render::encode_png(&img).map_err(Error::Config)?)?;
        let used = parts.join(dec.passes as usize).len();
        let plural = if dec.passes == 1 { "" } else { "es" };
        let caption = format!("{} pass{plural}, {:.1} kB", dec.passes, used as f64 / 1000.0);
        eprintln!("{}: {caption}", path.display());
        tiles.push((img, caption));
    }
    let sheet = render::contact_sheet(&tiles, opts.background).map_err(Error::Config)?;
    let path = a.output.join("contact_sheet.png");
    write(&path, &render::encode_png(&sheet).map_err(Error::Config)?)?;
    eprintln!("{}: {} renders side by side", path.display(), tiles.len());
    Ok(())
}
