//! Displacement bits against an HEVC anchor (issue 8): the same integer coefficients coded by
//! the `paper` and `ctx` zerotree profiles, by `x265 --lossless` on the V-DMC TM v4 packing
//! ([`ztmesh::eval::hevc`]), and their order-0 entropy.
//!
//! `cargo run --release --example hevc_anchor -- [--frames N] [--qps 22,27,32] [--skip-tm]
//! [--curves-only] [--points] [--tangent-delay N]`
//!
//! Needs x265 (`apt-get install x265`). Three tables:
//! 1. the packing checked against the TM: its own basketball_player coefficients
//!    (`../shared/anchors/vdmc-tm-v4`), packed here and coded by x265, beside the HEVC bits the
//!    TM reports for them (REFERENCE.md: x265 lands within about 1% of HM);
//! 2. every shared sequence at base ratios 0.03 and 0.12, L = 2 and 3, global and local frames,
//!    and each QP: bits of all passes of each profile (section sizes included), of x265 (all
//!    intra, one picture per frame) and order-0, summed over the first N frames (default 3);
//! 3. pass-by-pass: one `ctx` stream per setting, cut after each pass, against the anchor coded
//!    separately at the stream's QP and each coarser QP (+6, +12, +18, +24), as BD-rate on
//!    displacement bits vs D1 PSNR of the decoded mesh against the input. A frame with fewer
//!    passes than the others is whole at the later cuts. `--curves-only` prints this table
//!    alone, `--points` also prints each curve's points (to stderr).
use std::path::{Path, PathBuf};
use ztmesh::bitstream::pass;
use ztmesh::codec::encode::{Analysis, encode_analysis, remesh_stage, wavelet_stage};
use ztmesh::eval::hevc;
use ztmesh::metrics::bdrate::{Fit, bd_rate};
use ztmesh::metrics::{MetricsConfig, compare};
use ztmesh::quant::Coefficients;
use ztmesh::remesh::BaseTarget;
use ztmesh::wavelet::DisplacementFrame;
use ztmesh::zerotree::{Profile, ZerotreeEncoder};
use ztmesh::{EncoderConfig, Mesh};

/// Bits of all pass units of one profile, each with its size prefix (as in a frame). `ctx` follows
/// the frame header's plans (its components' pass delays included).
fn zerotree_bits(a: &Analysis, profile: Profile) -> u64 {
    let (tree, c, n0) = (&a.geometry.tree, &a.coefficients, a.geometry.hierarchy.base_vertices());
    let mut enc = match profile {
        Profile::Ctx => ZerotreeEncoder::with_plans(tree, c, n0, profile, a.header.plans.clone()),
        Profile::Paper => ZerotreeEncoder::new(tree, c, n0, profile),
    };
    let mut bits = 0;
    while let Some((unit, _)) = enc.encode_pass() {
        let mut bytes = Vec::new();
        pass::write(&unit, &mut bytes);
        bits += 8 * (bytes.len() as u64 + if bytes.len() < 128 { 1 } else { 2 });
    }
    bits
}

fn work_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("ztmesh-hevc-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn frames_of(dir: &Path, n: usize) -> Vec<Mesh> {
    let paths = ztmesh::io::frames::expand_inputs(dir).expect("sequence");
    paths.into_iter().take(n).map(|p| ztmesh::mesh::load(&p).expect("load")).collect()
}

fn tm_check(work: &Path) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/anchors/vdmc-tm-v4");
    let csv = std::fs::read_to_string(dir.join("basketball_player_tm_v4_ai.csv")).expect("anchor CSV");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).expect("column");
    println!("| rate point | frame | TM HEVC bits (HM) | x265 bits, this packing | x265 / HM |");
    println!("|---|---|---:|---:|---:|");
    let (mut hm_all, mut ours_all) = (0.0, 0.0);
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        let (rate, frame) = (c[col("rate")], c[col("frame")]);
        let hm: f64 = c[col("tm_disp_hevc_bits")].parse().expect("bits");
        let path = dir.join(format!("basketball_player_{rate}_{frame}.npz"));
        let Ok(bytes) = std::fs::read(&path) else { continue };
        let arrays = ztmesh::io::npz::read(&bytes).expect("npz");
        let get = |k: &str| &arrays.iter().find(|a| a.name == k).unwrap_or_else(|| panic!("{k}")).data;
        let mut values = get("lod0").clone();
        values.extend_from_slice(get("level1"));
        values.extend_from_slice(get("level2"));
        let pic = hevc::pack(&Coefficients { comps: vec![values] }).expect("pack");
        let ours = hevc::x265_bits(&[pic], work).expect("x265") as f64;
        hm_all += hm;
        ours_all += ours;
        println!("| {rate} | {frame} | {hm:.0} | {ours:.0} | {:.3} |", ours / hm);
    }
    println!("| all | | {hm_all:.0} | {ours_all:.0} | {:.3} |\n", ours_all / hm_all);
}

struct Setting {
    seq: String,
    ratio: f64,
    levels: u8,
    frame: DisplacementFrame,
    tangent_delay: u8,
}

/// The analyses of `meshes` at each QP, from one front-end run per mesh.
fn analyses(meshes: &[Mesh], s: &Setting, qps: &[i32]) -> Vec<Vec<Analysis>> {
    let base = EncoderConfig {
        levels: s.levels,
        base: BaseTarget::Ratio(s.ratio),
        frame: s.frame,
        tangent_delay: s.tangent_delay,
        ..Default::default()
    };
    let workers = ztmesh::parallel::default_workers(meshes.len());
    let mut out: Vec<Option<Vec<Analysis>>> = (0..meshes.len()).map(|_| None).collect();
    ztmesh::parallel::run_jobs(
        meshes.len(),
        workers,
        |i| {
            let r = remesh_stage(&meshes[i], &base).expect("remesh");
            qps.iter()
                .map(|&q| wavelet_stage(r.clone(), &EncoderConfig { qp: [q; 3], ..base.clone() }).expect("wavelet"))
                .collect::<Vec<_>>()
        },
        |i, a| {
            out[i] = Some(a);
            std::ops::ControlFlow::Continue(())
        },
    );
    // out[frame][qp] -> [qp][frame]
    let per_frame: Vec<Vec<Analysis>> = out.into_iter().map(|a| a.expect("ran")).collect();
    (0..qps.len()).map(|k| per_frame.iter().map(|f| f[k].clone()).collect()).collect()
}

fn mode_name(f: DisplacementFrame) -> &'static str {
    match f {
        DisplacementFrame::Global => "global",
        DisplacementFrame::Local => "local",
        DisplacementFrame::Normal => "normal",
    }
}

fn main() {
    let (mut frames, mut qps, mut skip_tm, mut curves_only, mut points) =
        (3usize, vec![22, 27, 32], false, false, false);
    let mut tangent_delay = ztmesh::codec::encode::DEFAULT_TANGENT_DELAY;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--frames" => frames = args.next().expect("N").parse().expect("N"),
            "--qps" => qps = args.next().expect("list").split(',').map(|q| q.parse().expect("QP")).collect(),
            "--skip-tm" => skip_tm = true,
            "--curves-only" => (skip_tm, curves_only) = (true, true),
            "--points" => points = true,
            "--tangent-delay" => tangent_delay = args.next().expect("N").parse().expect("N"),
            other => panic!("unknown argument {other}"),
        }
    }
    let work = work_dir();
    if !skip_tm {
        tm_check(&work);
    }
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dynamic");
    if !curves_only {
        println!(
            "| sequence | base ratio | L | frame | QP | coefficients | paper bits | ctx bits | HEVC bits | order-0 bits | ctx / HEVC | paper / HEVC | order-0 / HEVC |"
        );
        println!("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    }
    let mut worst: f64 = 0.0;
    let mut curves = Vec::new();
    for seq in ["basketball_player", "mitch", "samba", "collision"] {
        let meshes = frames_of(&data.join(seq), frames);
        for ratio in [0.03, 0.12] {
            for levels in [2u8, 3] {
                for frame in [DisplacementFrame::Global, DisplacementFrame::Local] {
                    let s = Setting { seq: seq.into(), ratio, levels, frame, tangent_delay };
                    let curve = levels == 2
                        && frame == DisplacementFrame::Local
                        && (seq == "basketball_player" || seq == "mitch");
                    if curves_only {
                        if curve {
                            curves.push((s, meshes.clone()));
                        }
                        continue;
                    }
                    let per_qp = analyses(&meshes, &s, &qps);
                    for (q, frames_at_q) in qps.iter().zip(&per_qp) {
                        let (mut paper, mut ctx, mut order0, mut n) = (0u64, 0u64, 0f64, 0usize);
                        let mut pictures = Vec::new();
                        for a in frames_at_q {
                            paper += zerotree_bits(a, Profile::Paper);
                            ctx += zerotree_bits(a, Profile::Ctx);
                            order0 += hevc::order0_bits(&a.coefficients);
                            n += a.coefficients.comps.iter().map(Vec::len).sum::<usize>();
                            pictures.push(hevc::pack(&a.coefficients).expect("pack"));
                        }
                        let h = hevc::x265_bits(&pictures, &work).expect("x265") as f64;
                        worst = worst.max(ctx as f64 / h);
                        println!(
                            "| {} | {ratio} | {levels} | {} | {q} | {n} | {paper} | {ctx} | {h:.0} | {order0:.0} | {:.3} | {:.3} | {:.3} |",
                            s.seq,
                            mode_name(frame),
                            ctx as f64 / h,
                            paper as f64 / h,
                            order0 / h
                        );
                    }
                    if curve {
                        curves.push((s, meshes.clone()));
                    }
                }
            }
        }
    }
    if !curves_only {
        println!("\nWorst ctx / HEVC over all rows: {worst:.3}\n");
    }
    pass_curves(&curves, qps[0], &work, points);
    let _ = std::fs::remove_dir_all(&work);
}

/// Table 3 (see the module docs).
fn pass_curves(curves: &[(Setting, Vec<Mesh>)], q0: i32, work: &Path, points: bool) {
    println!(
        "| sequence | base ratio | L | QP | ctx passes | anchor QPs | BD-rate (D1), ctx passes vs HEVC at each QP |"
    );
    println!("|---|---:|---:|---:|---:|---|---:|");
    let metrics = MetricsConfig::default();
    let anchor_qps: Vec<i32> = (0..5).map(|k| q0 + 6 * k).collect();
    for (s, meshes) in curves {
        let per_qp = analyses(meshes, s, &anchor_qps);
        // The ctx stream at q0, cut after each pass: displacement bits and mean D1.
        // A frame with fewer passes than another is whole at the later cuts: cut k is every frame
        // cut after min(k, its passes).
        let encoded: Vec<_> = per_qp[0].iter().map(|a| encode_analysis(a.clone(), None).expect("encode")).collect();
        let most = encoded.iter().map(|e| e.pass_ends.len() - 1).max().unwrap_or(0);
        let mut ctx_rate = vec![0.0; most];
        let mut ctx_d1 = vec![0.0; most];
        for (mesh, enc) in meshes.iter().zip(&encoded) {
            let (start, passes) = (enc.pass_ends[0], enc.pass_ends.len() - 1);
            let mut d1 = 0.0;
            for k in 1..=most {
                if k <= passes {
                    let dec = ztmesh::decode_frame(enc.truncated(k), &Default::default()).expect("decode");
                    d1 = compare(mesh, &dec.mesh, &metrics).expect("metrics").d1_psnr;
                }
                ctx_rate[k - 1] += 8.0 * (enc.pass_ends[k.min(passes)] - start) as f64;
                ctx_d1[k - 1] += d1 / meshes.len() as f64;
            }
        }
        // The anchor at each QP: x265 bits of the coefficients, D1 of their lossless decode.
        let (mut a_rate, mut a_d1) = (Vec::new(), Vec::new());
        for frames_at_q in per_qp.iter().rev() {
            let pictures: Vec<_> = frames_at_q.iter().map(|a| hevc::pack(&a.coefficients).expect("pack")).collect();
            a_rate.push(hevc::x265_bits(&pictures, work).expect("x265") as f64);
            let d1: f64 = meshes
                .iter()
                .zip(frames_at_q)
                .map(|(m, a)| {
                    compare(m, &encode_analysis(a.clone(), None).expect("encode").reconstruction(), &metrics)
                        .expect("metrics")
                        .d1_psnr
                })
                .sum();
            a_d1.push(d1 / meshes.len() as f64);
        }
        if points {
            let show = |r: &[f64], d: &[f64]| {
                r.iter().zip(d).map(|(r, d)| format!("{r:.0} b {d:.3} dB")).collect::<Vec<_>>().join(", ")
            };
            eprintln!("{} {}: anchor {}", s.seq, s.ratio, show(&a_rate, &a_d1));
            eprintln!("{} {}: ctx passes {}", s.seq, s.ratio, show(&ctx_rate, &ctx_d1));
        }
        let bd = match bd_rate(&a_rate, &a_d1, &ctx_rate, &ctx_d1, Fit::Pchip) {
            Ok(x) => format!("{:+.1}%", 100.0 * x),
            Err(e) => format!("n/a ({e})"),
        };
        println!(
            "| {} | {} | {} | {q0} | {} | {} | {bd} |",
            s.seq,
            s.ratio,
            s.levels,
            ctx_rate.len(),
            anchor_qps.iter().map(|q| q.to_string()).collect::<Vec<_>>().join(", ")
        );
    }
}
