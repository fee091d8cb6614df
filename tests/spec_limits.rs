//! The limits table of `spec/bitstream.md` §10 against the constants the decoder enforces: each
//! row's bound, read from the spec's text, is the code's. A limit changed on one side only (as
//! the GLB carriage's pass count was, left at 25 when the tangential delay allowed 32) fails
//! here, naming the row.

use ztmesh::bitstream::ByteReader;
use ztmesh::bitstream::base::cutborder;
use ztmesh::container::{chunk, glb, ztm};
use ztmesh::limits;

/// The §10 table's rows: (quantity, limit), as the spec writes them.
fn spec_rows() -> Vec<(String, String)> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/spec/bitstream.md");
    let text = std::fs::read_to_string(path).expect("spec/bitstream.md");
    let section = text.split("\n## 10 ").nth(1).expect("§10").split("\n## ").next().unwrap();
    section
        .lines()
        .filter(|l| l.starts_with('|') && !l.starts_with("|---") && !l.starts_with("| quantity"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            (cells[0].to_string(), cells[1].to_string())
        })
        .collect()
}

/// The number a bound starts with, after `≤`: `2^22`, `2^25 − 1`, `31`. Text after it (a unit,
/// a parenthesis, a second bound after a comma) is not read.
fn bound(limit: &str) -> u64 {
    let s = limit.trim_start_matches('≤').trim();
    let s = s.split([',', '(']).next().unwrap();
    // A unit after the number (`2^26 bytes`).
    let s = s.split(|c: char| c.is_alphabetic()).next().unwrap().trim();
    let (base, minus) = match s.split_once('−') {
        Some((b, m)) => (b.trim(), m.trim().parse::<u64>().expect(m)),
        None => (s, 0),
    };
    let value = match base.split_once('^') {
        Some((b, e)) => b.parse::<u64>().expect(b).pow(e.parse().expect(e)),
        None => base.parse::<u64>().unwrap_or_else(|_| panic!("a bound in {limit:?}")),
    };
    value - minus
}

/// `a · x + b` in a limit's text: (a, b).
fn affine(limit: &str) -> (u64, u64) {
    let rhs = limit.rsplit('≤').next().unwrap();
    let (a, rest) = rhs.split_once('·').expect(limit);
    let b = rest.split_once('+').expect(limit).1;
    (a.trim().parse().expect(a), b.trim().parse().expect(b))
}

#[test]
fn every_limit_in_the_spec_is_the_codes() {
    let rows = spec_rows();
    assert!(rows.len() >= 14, "the §10 table: {rows:?}");
    let mut checked = 0;
    for (quantity, limit) in &rows {
        let code: u64 = match quantity.as_str() {
            "base vertices" => limits::MAX_BASE_VERTICES,
            "base faces" => limits::MAX_BASE_FACES,
            "levels L" => limits::MAX_LEVELS.into(),
            "faces of the level-L mesh (F · 4^L)" => limits::MAX_SUBDIVIDED_FACES,
            "k0" => limits::MAX_T0_EXPONENT.into(),
            "delay" => limits::MAX_PASS_DELAY.into(),
            "coefficient magnitude (LoD 0 included)" => limits::MAX_COEFF_MAGNITUDE.into(),
            "chunk payload (§11.2)" => chunk::MAX_PAYLOAD.into(),
            "frame index (§11.2)" => chunk::MAX_FRAME_INDEX.into(),
            "pass index (§11.2)" => ztm::MAX_PASS_INDEX.into(),
            "passes per frame in a GLB carriage (§12)" => glb::MAX_PASSES as u64,
            "cut-border work count (§9.10.2)" => {
                let (per_face, plus) = affine(limit);
                assert_eq!(
                    (per_face, plus),
                    (cutborder::work_limit(1) - cutborder::work_limit(0), cutborder::work_limit(0))
                );
                checked += 1;
                continue;
            }
            "cut-border faces per data byte (§9.10)" => {
                let (per_byte, plus) = affine(limit);
                assert_eq!(
                    (per_byte, plus),
                    (cutborder::face_limit(1) - cutborder::face_limit(0), cutborder::face_limit(0))
                );
                checked += 1;
                continue;
            }
            "`uv`" => {
                // ≤ 2^32 − 1 in at most 5 bytes: the largest value reads, one more or a sixth
                // byte does not.
                let uv = |bytes: &[u8]| ByteReader::new(bytes).uv("uv").map(u64::from);
                let top = bound(limit);
                assert_eq!(uv(&[0xFF, 0xFF, 0xFF, 0xFF, 0x0F]).unwrap(), top);
                assert!(uv(&[0x80, 0x80, 0x80, 0x80, 0x10]).is_err(), "2^32 is refused");
                assert!(uv(&[0x80, 0x80, 0x80, 0x80, 0x80, 0x00]).is_err(), "a sixth byte is refused");
                assert!(limit.contains("≤ 5 bytes"), "{limit}");
                checked += 1;
                continue;
            }
            other => panic!("§10 has a row the code is not checked against: {other:?}"),
        };
        assert_eq!(bound(limit), code, "§10 {quantity:?}: the spec says {limit:?}, the code {code}");
        checked += 1;
    }
    assert_eq!(checked, rows.len());
}
