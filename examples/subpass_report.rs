//! Sub-pass truncation against pass-boundary truncation at the same byte budgets (spec §7.4.1,
//! §11.7): `cargo run --release --example subpass_report [-- FRAMES] [--d1]`.
//!
//! Each frame of basketball_player and mitch (the first FRAMES of each, default 5) is encoded
//! at the defaults, then cut to byte budgets from 2% to 95% of its full size, once at the last
//! whole pass that fits and once with as many sections of the next pass as fit (what
//! `truncate --bytes-per-frame` does). Distortion is the vertex PSNR of the decoded mesh against
//! the lossless decode (same connectivity, peak = the largest side of its bounding box), so it
//! isolates what truncation loses. With `--d1` it is instead the D1 PSNR against the input frame
//! (grid sampling, as `eval` measures), which sees what a cut costs on the surface: an error
//! along the surface (the delayed tangential components, spec §8.1) costs it little. Per sequence
//! it prints mean bytes and PSNR per budget, and the BD-rate of the sub-pass curve against the
//! pass-boundary curve (mean curves).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use ztmesh::bitstream::FrameParts;
use ztmesh::container::truncate::{self, Budget};
use ztmesh::metrics::{bdrate, psnr};
use ztmesh::{DecodeOptions, EncoderConfig, Mesh, decode_frame, encode_frame};

const FRACTIONS: [f64; 10] = [0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.55, 0.7, 0.95];

/// Per budget, summed over frames: pass-cut bytes and PSNR, sub-pass-cut bytes and PSNR, and how
/// many frames the sub-pass cut ended mid-pass.
#[derive(Clone, Copy, Default)]
struct Row(f64, f64, f64, f64, usize);

fn vertex_psnr(a: &Mesh, reference: &Mesh) -> f64 {
    let (lo, hi) = reference.bounds().expect("non-empty");
    let peak = (hi - lo).max_element();
    let mse = a.positions.iter().zip(&reference.positions).map(|(p, q)| (*p - *q).length_squared()).sum::<f64>()
        / a.positions.len().max(1) as f64;
    psnr(mse, peak)
}

fn frames(seq: &str, n: usize) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dynamic").join(seq);
    let mut v = ztmesh::io::frames::expand_inputs(&dir).expect("sequence dir");
    v.truncate(n);
    v
}

/// A coded frame: its parts, its lossless decode and its input.
struct Coded {
    parts: FrameParts,
    lossless: Mesh,
    input: Mesh,
}

/// Per budget fraction, the pass cut and the sub-pass cut of every frame, summed. `d1`: D1 PSNR
/// against the input instead of vertex PSNR against the lossless decode (memoised per cut, as
/// many budgets give the same one).
fn measure_budgets(coded: &[Coded], fractions: &[f64], d1: bool) -> Vec<Row> {
    let mut rows = vec![Row::default(); fractions.len()];
    let metrics = ztmesh::metrics::MetricsConfig::default();
    let mut memo: HashMap<(usize, usize), f64> = HashMap::new();
    for (i, Coded { parts, lossless, input }) in coded.iter().enumerate() {
        let full = truncate::frame_bytes(0, parts, parts.passes.len());
        for (row, frac) in rows.iter_mut().zip(fractions) {
            let budget = Budget::BytesPerFrame((full as f64 * frac) as u64);
            let k = truncate::passes_to_keep(0, parts, budget);
            let pass_cut = truncate::cut(parts, k);
            let sub_cut = truncate::cut_to_budget(0, parts, budget);
            let mut measure = |p: &FrameParts| {
                let bytes = p.join(usize::MAX);
                let psnr = *memo.entry((i, bytes.len())).or_insert_with(|| {
                    let d = decode_frame(&bytes, &DecodeOptions::default()).expect("cut decodes");
                    if d1 {
                        ztmesh::metrics::compare(input, &d.mesh, &metrics).expect("metrics").d1_psnr
                    } else {
                        vertex_psnr(&d.mesh, lossless)
                    }
                });
                (truncate::frame_bytes(0, p, p.passes.len()) as f64, psnr)
            };
            let (pb, pp) = measure(&pass_cut);
            let (sb, sp) = measure(&sub_cut.parts);
            *row = Row(row.0 + pb, row.1 + pp, row.2 + sb, row.3 + sp, row.4 + (sub_cut.sections > 0) as usize);
        }
    }
    rows
}

/// BD-rate of the sub-pass curve against the pass-cut curve (mean curves, both monotone in
/// budget, below the lossless clip).
fn bd(rows: &[Row], m: f64) -> String {
    let curve = |col: fn(&Row) -> (f64, f64)| {
        let pts: Vec<(f64, f64)> = rows.iter().map(col).map(|(b, p)| (b / m, p / m)).collect();
        pts.into_iter().filter(|p| p.1 < ztmesh::metrics::PSNR_CLIP - 1.0).unzip::<f64, f64, Vec<f64>, Vec<f64>>()
    };
    let (pr, pp) = curve(|r| (r.0, r.1));
    let (sr, sp) = curve(|r| (r.2, r.3));
    match bdrate::bd_rate(&pr, &pp, &sr, &sp, bdrate::Fit::Pchip) {
        Ok(bd) => format!("{:+.1}%", bd * 100.0),
        Err(e) => format!("n/a ({e:?})"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let d1 = args.iter().any(|a| a == "--d1");
    let n: usize = args.iter().find_map(|a| a.parse().ok()).unwrap_or(5);
    let cfg = EncoderConfig::default();
    // Budgets every 2.5%, for a BD-rate that does not hang on the few budgets of the table.
    let dense: Vec<f64> = (1..40).map(|k| k as f64 * 0.025).collect();
    println!(
        "| sequence | budget (% of full) | pass cut: bytes | pass cut: PSNR (dB) | sub-pass cut: bytes | sub-pass cut: PSNR (dB) | frames cut mid-pass |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for seq in ["basketball_player", "mitch"] {
        let files = frames(seq, n);
        let coded: Vec<Coded> = files
            .iter()
            .map(|f| {
                let input = ztmesh::mesh::load(f).expect("load");
                let parts = FrameParts::split(&encode_frame(&input, &cfg).expect("encode").bytes).expect("split");
                let lossless = decode_frame(&parts.join(usize::MAX), &DecodeOptions::default()).expect("decode").mesh;
                Coded { parts, lossless, input }
            })
            .collect();
        let m = files.len().max(1) as f64;
        let rows = measure_budgets(&coded, &FRACTIONS, d1);
        for (r, frac) in rows.iter().zip(FRACTIONS) {
            println!(
                "| {seq} | {:.0} | {:.0} | {:.2} | {:.0} | {:.2} | {} of {} |",
                frac * 100.0,
                r.0 / m,
                r.1 / m,
                r.2 / m,
                r.3 / m,
                r.4,
                files.len()
            );
        }
        println!("| {seq} | BD-rate, sub-pass vs pass cuts | | | | {} | |", bd(&rows, m));
        let dense_rows = measure_budgets(&coded, &dense, d1);
        let mid: usize = dense_rows.iter().map(|r| r.4).sum();
        println!(
            "| {seq} | BD-rate over {} budgets, 2.5% apart ({mid} of {} cuts mid-pass) | | | | {} | |",
            dense.len(),
            dense.len() * files.len(),
            bd(&dense_rows, m)
        );
    }
}
