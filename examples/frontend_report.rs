//! The front end's measurement table (issue 3): for each capture sequence, base ratio, level
//! count and front-end variant, the mean bits per frame, D1/D2 PSNR of the lossless (all-passes)
//! reconstruction against the input frame, front-end milliseconds per frame, and the share of the
//! displacement energy in the tangential components of the local frame. Each variant's
//! pass-by-pass curve (bits vs D1 PSNR, summed over frames) also gives a BD-rate against the
//! first variant listed: the bits saved at equal D1 PSNR. The curves use every `--curve-every`-th
//! frame (default 3: frames 1, 4, 7, 10 of 10), since each pass costs one grid-sampled D1/D2
//! comparison (~0.6 s on a capture frame); the other columns use every frame.
//!
//! `cargo run --release --example frontend_report -- [SEQUENCE_DIR ...] [--frames N]
//!  [--ratios 0.03,0.06,0.12] [--levels 2,3] [--qp 16]
//!  [--variants nofit-closest,nofit-normal,fit-closest,fit-normal,fit3-normal,fitl3-normal]`
//!  (the first is the BD anchor)
//!  [--time-only] (only the ms column, with nothing else measured)
//!
//! Defaults: basketball_player and mitch from ../shared/data/dynamic, every frame.
//! Frames run on one worker per core for the bits and metrics; the ms column is timed again one
//! frame at a time, on one core, with nothing else running.
use std::path::PathBuf;
use ztmesh::codec::encode::{encode_analysis, remesh_stage, wavelet_stage};
use ztmesh::metrics::bdrate::{Fit, bd_rate};
use ztmesh::metrics::{MetricsConfig, compare};
use ztmesh::remesh::{BaseTarget, DisplacementMethod, FitConfig};
use ztmesh::{DecodeOptions, EncoderConfig, decode_frame};

#[derive(Clone, Copy)]
struct Variant {
    name: &'static str,
    fit: FitConfig,
    displacement: DisplacementMethod,
}

const FIT: FitConfig = FitConfig { iterations: 2, level: 2 };
const VARIANTS: [(&str, Variant); 6] = [
    (
        "nofit-closest",
        Variant { name: "no fit, closest", fit: FitConfig::OFF, displacement: DisplacementMethod::Closest },
    ),
    ("nofit-normal", Variant { name: "no fit, normal", fit: FitConfig::OFF, displacement: DisplacementMethod::Normal }),
    ("fit-closest", Variant { name: "fit, closest", fit: FIT, displacement: DisplacementMethod::Closest }),
    ("fit-normal", Variant { name: "fit, normal", fit: FIT, displacement: DisplacementMethod::Normal }),
    (
        "fit3-normal",
        Variant {
            name: "fit (3 rounds), normal",
            fit: FitConfig { iterations: 3, level: 2 },
            displacement: DisplacementMethod::Normal,
        },
    ),
    (
        "fitl3-normal",
        Variant {
            name: "fit (level 3), normal",
            fit: FitConfig { iterations: 2, level: 3 },
            displacement: DisplacementMethod::Normal,
        },
    ),
];

/// One frame at one setting: per pass (bits, D1, D2), front-end ms, tangential share parts.
struct FrameOut {
    passes: Vec<(f64, f64, f64)>,
    front_ms: f64,
    tangential: f64,
    energy: f64,
    reverted: usize,
}

fn list(v: &str) -> Vec<f64> {
    v.split(',').map(|x| x.parse().expect("number")).collect()
}

fn main() {
    let mut dirs: Vec<PathBuf> = Vec::new();
    let (mut frames, mut ratios, mut levels, mut qp) = (usize::MAX, vec![0.03, 0.06, 0.12], vec![2u8, 3], 16);
    let mut variants: Vec<Variant> = VARIANTS.iter().map(|v| v.1).collect();
    let mut curve_every = 3usize;
    let mut time_only = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--frames" => frames = args.next().expect("N").parse().expect("N"),
            "--ratios" => ratios = list(&args.next().expect("list")),
            "--levels" => levels = list(&args.next().expect("list")).iter().map(|&l| l as u8).collect(),
            "--qp" => qp = args.next().expect("QP").parse().expect("QP"),
            "--time-only" => time_only = true,
            "--curve-every" => curve_every = args.next().expect("N").parse().expect("N"),
            "--variants" => {
                variants = (args.next().expect("list").split(','))
                    .map(|n| VARIANTS.iter().find(|v| v.0 == n).unwrap_or_else(|| panic!("variant {n}")).1)
                    .collect()
            }
            _ => dirs.push(a.into()),
        }
    }
    if dirs.is_empty() {
        dirs = ["basketball_player", "mitch"].iter().map(|s| PathBuf::from("../shared/data/dynamic").join(s)).collect();
    }
    println!(
        "| sequence | base ratio | L | front end | bits/frame | D1 PSNR | D2 PSNR | front-end ms/frame | tangential energy | BD-rate (D1) vs {} | BD-rate (D1) vs the row above |",
        variants[0].name
    );
    println!("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|");
    for dir in &dirs {
        let mut paths = ztmesh::io::frames::expand_inputs(dir).expect("sequence dir");
        paths.truncate(frames);
        let meshes: Vec<ztmesh::Mesh> = paths.iter().map(|p| ztmesh::mesh::load(p).expect("load")).collect();
        let seq = dir.file_name().map_or("?".into(), |n| n.to_string_lossy().into_owned());
        for &ratio in &ratios {
            for &l in &levels {
                let mut anchor: Option<(Vec<f64>, Vec<f64>)> = None;
                let mut above: Option<(Vec<f64>, Vec<f64>)> = None;
                for &v in &variants {
                    let cfg = EncoderConfig {
                        levels: l,
                        qp: [qp; 3],
                        base: BaseTarget::Ratio(ratio),
                        fit: v.fit,
                        displacement: v.displacement,
                        ..Default::default()
                    };
                    if time_only {
                        // Just the front end, one frame at a time: the ms column without the
                        // metrics' load on the other core.
                        let ms: f64 = (meshes.iter())
                            .map(|m| {
                                wavelet_stage(remesh_stage(m, &cfg).expect("remesh"), &cfg)
                                    .expect("w")
                                    .report
                                    .front_end_ms
                            })
                            .sum();
                        println!(
                            "| {seq} | {ratio} | {l} | {} | | | | {:.1} | | | |",
                            v.name,
                            ms / meshes.len() as f64
                        );
                        continue;
                    }
                    let mut outs = run_frames(&meshes, &cfg, curve_every);
                    // Time the front end alone, one frame at a time, with the other core idle.
                    for (o, m) in outs.iter_mut().zip(&meshes) {
                        let a = wavelet_stage(remesh_stage(m, &cfg).expect("remesh"), &cfg).expect("wavelet");
                        o.front_ms = a.report.front_end_ms;
                    }
                    let n = outs.len() as f64;
                    // The curve: pass k summed over frames (frames with fewer passes keep all).
                    let curves: Vec<&FrameOut> = outs.iter().step_by(curve_every).collect();
                    let most = curves.iter().map(|o| o.passes.len()).max().unwrap_or(0);
                    let (mut rate, mut d1) = (Vec::new(), Vec::new());
                    for k in 0..most {
                        let at = |o: &FrameOut| o.passes[k.min(o.passes.len() - 1)];
                        rate.push(curves.iter().map(|o| at(o).0).sum::<f64>());
                        d1.push(curves.iter().map(|o| at(o).1).sum::<f64>() / curves.len() as f64);
                    }
                    let last = |f: fn(&(f64, f64, f64)) -> f64| {
                        outs.iter().map(|o| f(o.passes.last().expect("a pass"))).sum::<f64>() / n
                    };
                    let bd = |against: &Option<(Vec<f64>, Vec<f64>)>| match against {
                        None => "(anchor)".to_string(),
                        Some((ar, ad)) => match bd_rate(ar, ad, &rate, &d1, Fit::Pchip) {
                            Ok(x) => format!("{:+.1}%", 100.0 * x),
                            Err(e) => format!("n/a ({e})"),
                        },
                    };
                    let (bd_first, bd_above) = (bd(&anchor), bd(&above));
                    let tangential = outs.iter().map(|o| o.tangential).sum::<f64>()
                        / outs.iter().map(|o| o.energy).sum::<f64>().max(f64::MIN_POSITIVE);
                    let reverted: usize = outs.iter().map(|o| o.reverted).sum();
                    println!(
                        "| {seq} | {ratio} | {l} | {}{} | {:.0} | {:.2} | {:.2} | {:.1} | {:.1}% | {bd_first} | {bd_above} |",
                        v.name,
                        if reverted > 0 { format!(" ({reverted} held)") } else { String::new() },
                        last(|p| p.0),
                        last(|p| p.1),
                        last(|p| p.2),
                        outs.iter().map(|o| o.front_ms).sum::<f64>() / n,
                        100.0 * tangential,
                    );
                    if anchor.is_none() {
                        anchor = Some((rate.clone(), d1.clone()));
                    }
                    above = Some((rate, d1));
                }
            }
        }
    }
}

fn run_frames(meshes: &[ztmesh::Mesh], cfg: &EncoderConfig, curve_every: usize) -> Vec<FrameOut> {
    let workers = ztmesh::parallel::default_workers(meshes.len());
    let mut outs: Vec<Option<FrameOut>> = (0..meshes.len()).map(|_| None).collect();
    ztmesh::parallel::run_jobs(
        meshes.len(),
        workers,
        |i| one_frame(&meshes[i], cfg, i % curve_every == 0),
        |i, out| {
            outs[i] = Some(out);
            std::ops::ControlFlow::Continue(())
        },
    );
    outs.into_iter().map(|o| o.expect("every frame ran")).collect()
}

/// `curve`: measure every pass; otherwise only the last (the others get the last's values).
fn one_frame(mesh: &ztmesh::Mesh, cfg: &EncoderConfig, curve: bool) -> FrameOut {
    let r = remesh_stage(mesh, cfg).expect("remesh");
    // Tangential share of the raw displacements in the local frame (before lifting).
    let (mut tangential, mut energy) = (0.0, 0.0);
    if let Some(frames) = &r.geometry.frames {
        for (d, [n, _, _]) in r.displacements.iter().zip(&frames.0) {
            let e = d.length_squared();
            energy += e;
            tangential += e - d.dot(*n).powi(2);
        }
    }
    let reverted = r.report.fit.map_or(0, |f| f.reverted);
    let a = wavelet_stage(r, cfg).expect("wavelet");
    let front_ms = a.report.front_end_ms;
    let enc = encode_analysis(a, None).expect("encode");
    let metrics = MetricsConfig::default();
    let first = if curve { 1 } else { enc.pass_ends.len() - 1 };
    let passes = (first..enc.pass_ends.len())
        .map(|k| {
            let dec = decode_frame(enc.truncated(k), &DecodeOptions::default()).expect("decode");
            let m = compare(mesh, &dec.mesh, &metrics).expect("metrics");
            (enc.pass_ends[k] as f64 * 8.0, m.d1_psnr, m.d2_psnr)
        })
        .collect();
    FrameOut { passes, front_ms, tangential, energy, reverted }
}
