//! `cargo bench`: zerotree and whole-frame speed, beside a bare loop of the same range coder.
//!
//! For each mesh (basketball_player_fr0011 and igea_134k from `../shared/data`, or the generated
//! blob when that is absent), at L = 3 and default settings, prints one table row:
//! - zerotree encode and decode throughput in million coefficients per second (all passes);
//! - whole-frame encode (front end included) and decode time;
//! - the bare range coder's decode rate over the same number of symbols, drawn from the same
//!   symbol histogram, and the zerotree decoder's symbol rate as a fraction of it.
//!
//! Every timing is the best of several runs (5 for whole frames, 25 for the zerotree and bare
//! coder loops), and all figures of a row come from the same run.

use std::path::Path;
use std::time::Instant;
use ztmesh::codec::{analyze, encode::encode_analysis};
use ztmesh::entropy::{AdaptiveModel, RangeDecoder, RangeEncoder, SymbolWriter};
use ztmesh::zerotree::{ZerotreeDecoder, ZerotreeEncoder};
use ztmesh::{DecodeOptions, EncoderConfig, Mesh, decode_frame, mesh};

fn best<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("runs > 0"))
}

fn row(name: &str, m: &Mesh) {
    let cfg = EncoderConfig { levels: 3, ..Default::default() };
    let runs = 5;
    // The zerotree and bare-coder loops take milliseconds: more runs, so that the best of them
    // is an undisturbed one on a shared machine.
    let fast_runs = 25;
    let (t_frame_enc, enc) = best(runs, || ztmesh::encode_frame(m, &cfg).expect("encode"));
    let (t_frame_dec, _) = best(runs, || decode_frame(&enc.bytes, &DecodeOptions::default()).expect("decode"));
    let a = analyze(m, &cfg).expect("analyze");
    let tree = &a.geometry.tree;
    let n0 = a.geometry.hierarchy.base_vertices();
    let coeffs = a.coefficients.comps.iter().map(|c| c.len()).sum::<usize>();
    let (t_zt_enc, units) = best(fast_runs, || {
        let mut zt = ZerotreeEncoder::new(tree, &a.coefficients, n0, a.header.profile);
        let mut units = Vec::new();
        while let Some((u, _)) = zt.encode_pass() {
            units.push(u);
        }
        (units, zt.plans().to_vec())
    });
    let (units, plans) = units;
    let (t_zt_dec, symbols) = best(fast_runs, || {
        let mut zt = ZerotreeDecoder::new(tree, &plans, n0, a.header.profile);
        let mut hist = [0u64; 4];
        for u in &units {
            for s in zt.decode_pass(u).expect("decode pass") {
                for (h, c) in hist.iter_mut().zip(s.symbols) {
                    *h += c as u64;
                }
            }
        }
        hist
    });
    let nsym: u64 = symbols.iter().sum();
    // The bare coder: the same number of symbols with the same histogram, i.i.d.
    let mut seq = Vec::with_capacity(nsym as usize);
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    for _ in 0..nsym {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let mut r = s % nsym;
        let mut k = 0;
        while r >= symbols[k] {
            r -= symbols[k];
            k += 1;
        }
        seq.push(k);
    }
    let mut enc_bare = RangeEncoder::new();
    let mut model = AdaptiveModel::<4>::new();
    for &x in &seq {
        enc_bare.put(&mut model, x);
    }
    let bare_bytes = enc_bare.finish();
    let (t_bare, _) = best(fast_runs, || {
        let mut d = RangeDecoder::new(&bare_bytes);
        let mut m = AdaptiveModel::<4>::new();
        let mut acc = 0usize;
        for _ in 0..nsym {
            acc += d.get(&mut m).expect("bare");
        }
        acc
    });
    let _ = encode_analysis(a.clone(), None).expect("encode");
    let bare_rate = nsym as f64 / t_bare / 1e6;
    let zt_sym_rate = nsym as f64 / t_zt_dec / 1e6;
    println!(
        "| {name} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} |",
        a.geometry.hierarchy.total_vertices(),
        nsym,
        coeffs as f64 / t_zt_enc / 1e6,
        coeffs as f64 / t_zt_dec / 1e6,
        t_frame_enc * 1e3,
        t_frame_dec * 1e3,
        bare_rate,
        zt_sym_rate,
        zt_sym_rate / bare_rate
    );
}

fn main() {
    // `cargo test --benches` runs this with --test-threads etc.; only `cargo bench` measures.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    println!(
        "| mesh | subdivided vertices | dominant symbols | zerotree encode (Mcoef/s) | zerotree decode (Mcoef/s) | frame encode (ms) | frame decode (ms) | bare coder decode (Msym/s) | zerotree decode (Msym/s) | ratio |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    let mut any = false;
    for (name, rel) in [
        ("basketball_player_fr0011", "dynamic/basketball_player/basketball_player_fr0011.ply"),
        ("igea_134k", "static/igea_134k.ply"),
    ] {
        let p = shared.join(rel);
        if p.exists() {
            row(name, &mesh::load(&p).expect("load"));
            any = true;
        }
    }
    if !any {
        eprintln!("../shared/data is absent: benchmarking the generated blob instead");
        row("generated blob", &mesh::synth::blob(6, 0.3));
    }
}
