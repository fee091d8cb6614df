//! The most direct test of the displacement coder: the V-DMC TM v4's own quantized coefficients
//! for basketball_player (`../shared/anchors/vdmc-tm-v4`), LoD 0 included, coded with the
//! `paper` and `ctx` profiles, beside the TM's own HEVC and arithmetic-coder bits.
//!
//! `cargo run --release --example anchor_report`

use std::collections::BTreeMap;
use std::path::Path;
use ztmesh::bitstream::pass;
use ztmesh::io::npz;
use ztmesh::quant::Coefficients;
use ztmesh::remesh::Hierarchy;
use ztmesh::zerotree::{EdgeTree, Profile, ZerotreeDecoder, ZerotreeEncoder};

/// Bits of all pass units (section sizes included) for one profile; checks the decode.
fn code(tree: &EdgeTree, coeffs: &Coefficients, n0: usize, profile: Profile) -> u64 {
    let mut enc = ZerotreeEncoder::new(tree, coeffs, n0, profile);
    let mut dec = ZerotreeDecoder::new(tree, enc.plans(), n0, profile);
    let mut bits = 0u64;
    let mut split = [0u64; 3];
    while let Some((unit, stats)) = enc.encode_pass() {
        for st in &stats {
            split[0] += st.lod0_bytes as u64 * 8;
            split[1] += st.dominant_bytes as u64 * 8;
            split[2] += st.subordinate_bytes as u64 * 8;
        }
        let mut bytes = Vec::new();
        pass::write(&unit, &mut bytes);
        bits += bytes.len() as u64 * 8 + 8 * if bytes.len() < 128 { 1 } else { 2 }; // + pass_size
        dec.decode_pass(&unit).expect("own pass decodes");
    }
    assert_eq!(&dec.reconstruction(), coeffs, "lossless");
    if std::env::var("SPLIT").is_ok() {
        eprintln!("{profile:?}: lod0 {} dominant {} refinement {} total {bits}", split[0], split[1], split[2]);
    }
    bits
}

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/anchors/vdmc-tm-v4");
    let csv = std::fs::read_to_string(dir.join("basketball_player_tm_v4_ai.csv")).expect("anchor CSV");
    let mut tm: BTreeMap<(String, String), (f64, f64)> = BTreeMap::new();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        tm.insert(
            (c[col("rate")].to_string(), c[col("frame")].to_string()),
            (c[col("tm_disp_hevc_bits")].parse().unwrap(), c[col("tm_disp_ac_bits_est")].parse().unwrap()),
        );
    }
    println!(
        "| rate point | frames | coefficients | paper bits | ctx bits | TM HEVC bits | TM arithmetic bits | ctx / HEVC | ctx / TM arithmetic | ctx / paper |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut all = [0f64; 4];
    for rate in ["r1", "r2", "r3", "r4", "r5"] {
        let (mut paper, mut ctx, mut hevc, mut ac, mut n, mut coeffs_n) = (0u64, 0u64, 0f64, 0f64, 0, 0usize);
        for frame in ["fr0011", "fr0012", "fr0013"] {
            let path = dir.join(format!("basketball_player_{rate}_{frame}.npz"));
            let arrays = npz::read(&std::fs::read(&path).expect("anchor npz")).expect("npz");
            let get = |k: &str| arrays.iter().find(|a| a.name == k).unwrap_or_else(|| panic!("{k}"));
            let lod0 = &get("lod0").data;
            let faces: Vec<[u32; 3]> =
                get("base_faces").data.chunks(3).map(|c| [c[0] as u32, c[1] as u32, c[2] as u32]).collect();
            let h = Hierarchy::build(lod0.len(), &faces, 2).expect("hierarchy");
            let tree = EdgeTree::build(&h);
            let mut values = lod0.clone();
            values.extend_from_slice(&get("level1").data);
            values.extend_from_slice(&get("level2").data);
            assert_eq!(values.len(), h.total_vertices());
            coeffs_n += values.len();
            let coeffs = Coefficients { comps: vec![values] };
            paper += code(&tree, &coeffs, lod0.len(), Profile::Paper);
            ctx += code(&tree, &coeffs, lod0.len(), Profile::Ctx);
            let (h_bits, a_bits) = tm[&(rate.to_string(), frame.to_string())];
            hevc += h_bits;
            ac += a_bits;
            n += 1;
        }
        for (k, v) in [paper as f64, ctx as f64, hevc, ac].into_iter().enumerate() {
            all[k] += v;
        }
        println!(
            "| {rate} | {n} | {coeffs_n} | {paper} | {ctx} | {hevc:.0} | {ac:.0} | {:.3} | {:.3} | {:.3} |",
            ctx as f64 / hevc,
            ctx as f64 / ac,
            ctx as f64 / paper as f64
        );
    }
    println!(
        "| all | 15 | | {:.0} | {:.0} | {:.0} | {:.0} | {:.3} | {:.3} | {:.3} |",
        all[0],
        all[1],
        all[2],
        all[3],
        all[1] / all[2],
        all[1] / all[3],
        all[1] / all[0]
    );
}
