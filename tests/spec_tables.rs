//! Tables of `spec/bitstream.md` against the code, read from the spec's own text: the limits
//! of §10 against the bounds the decoder enforces, and the chunk types of §11.3 against the
//! demuxer's. A value changed on one side only (as the GLB carriage's pass count was, left at
//! 25 when the tangential delay allowed 32) fails here, naming the row.

use ztmesh::bitstream::ByteReader;
use ztmesh::bitstream::base::cutborder;
use ztmesh::container::{chunk, glb, ztm};
use ztmesh::limits;

/// The spec's text.
fn spec() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/spec/bitstream.md")).expect("spec/bitstream.md")
}

/// The rows of the first table under the heading that starts with `heading` (`"## 10 "`),
/// header row left out, each as its cells.
fn spec_table(heading: &str) -> Vec<Vec<String>> {
    let text = spec();
    let section = text.split(&format!("\n{heading}")).nth(1).unwrap_or_else(|| panic!("{heading}"));
    let section = section.split("\n#").next().unwrap();
    let rows: Vec<Vec<String>> = section
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .filter(|l| !l.starts_with("|---"))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    rows[1..].to_vec()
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
    let rows = spec_table("## 10 ");
    assert!(rows.len() >= 14, "the §10 table: {rows:?}");
    let mut checked = 0;
    for row in &rows {
        let (quantity, limit) = (&row[0], &row[1]);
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
            "GLB carriage length (§12)" => glb::MAX_GLB_BYTES,
            "cut-border work count (§9.10.2)" | "cut-border faces per data byte (§9.10)" => {
                // `a · n + b`: the code's bound at 0 is b, and it grows by a per face or byte.
                let f = if quantity.contains("work") { cutborder::work_limit } else { cutborder::face_limit };
                assert_eq!(affine(limit), (f(1) - f(0), f(0)), "§10 {quantity:?}: {limit:?}");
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

/// §11.3: every listed code is the demuxer's type of that name, ancillary exactly where bit 7
/// is set, and every code the table leaves out is reserved (unknown to the demuxer).
#[test]
fn every_chunk_type_in_the_spec_is_the_demuxers() {
    use ztmesh::container::chunk::ChunkType;
    let rows = spec_table("### 11.3 ");
    assert!(rows.len() >= 8, "the §11.3 table: {rows:?}");
    let mut listed = Vec::new();
    for row in &rows {
        let code = u8::from_str_radix(row[0].trim_start_matches("0x"), 16).expect(&row[0]);
        let kind = ChunkType::from_code(code);
        assert!(
            !matches!(kind, ChunkType::Unknown(_)),
            "§11.3 lists {} ({}), the demuxer does not know it",
            row[1],
            row[0]
        );
        assert_eq!(kind.code(), code);
        // `SequenceHeader` is the spec's SEQUENCE_HEADER.
        let mut name = String::new();
        for (i, c) in format!("{kind:?}").chars().enumerate() {
            if c.is_uppercase() && i > 0 {
                name.push('_');
            }
            name.push(c.to_ascii_uppercase());
        }
        assert_eq!(name, row[1], "§11.3 code {}", row[0]);
        assert_eq!(kind.is_ancillary(), code & 0x80 != 0, "{name}");
        listed.push(code);
    }
    for code in 0..=255u8 {
        if !listed.contains(&code) {
            assert_eq!(ChunkType::from_code(code), ChunkType::Unknown(code), "code {code:#04x} is reserved in §11.3");
        }
    }
}

/// The text of the spec after `marker`, up to the end of its line.
fn spec_after(marker: &str) -> String {
    let text = spec();
    let at = text.find(marker).unwrap_or_else(|| panic!("the spec no longer says {marker:?}"));
    text[at + marker.len()..].lines().next().unwrap().to_string()
}

/// Hex bytes at the start of `s` (`8A 5A 54`, or `0x5A 0x54`), up to the first other word.
fn hex_bytes(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|w| w.trim_start_matches("0x").trim_end_matches([')', '|']))
        .take_while(|w| w.len() == 2 && w.chars().all(|c| c.is_ascii_hexdigit()))
        .map(|w| u8::from_str_radix(w, 16).unwrap())
        .collect()
}

/// The number at the start of `s`, up to the first other character.
fn leading_number(s: &str) -> u64 {
    let digits: String = s.trim_start().chars().take_while(char::is_ascii_digit).collect();
    digits.parse().unwrap_or_else(|_| panic!("a number at the start of {s:?}"))
}

/// The fixed bytes and version numbers the spec gives are the ones the code writes and checks.
#[test]
fn fixed_values_in_the_spec_are_the_codes() {
    use ztmesh::bitstream::header;
    assert_eq!(hex_bytes(&spec_after("`signature` | f(64) = ")), chunk::SIGNATURE, "§11.1 signature");
    assert_eq!(hex_bytes(&spec_after("`sync` | f(32) = ")), chunk::SYNC, "§11.2 sync");
    assert_eq!(hex_bytes(&spec_after("`frame_magic` | f(32) = \"ZTMF\" (")), header::MAGIC, "§7.2 frame_magic");
    assert_eq!(leading_number(&spec_after("- `version`: ")), u64::from(header::VERSION), "§8.1 version");
    assert_eq!(leading_number(&spec_after("# ztmesh bitstream and container — version ")), u64::from(header::VERSION));
    assert_eq!(leading_number(&spec_after("`container_version` | u8 = ")), u64::from(ztm::CONTAINER_VERSION));
    assert_eq!(leading_number(&spec_after("`extensions.ZTMESH_zerotree` holds `version` (")), u64::from(glb::VERSION));
    assert_eq!(glb::EXTENSION, "ZTMESH_zerotree");
    // What the writers put there.
    let seq = ztmesh::codec::sequence::sequence_info(&ztmesh::EncoderConfig::default(), 1, (30, 1));
    assert_eq!(ztm::sequence_payload(&seq)[0], ztm::CONTAINER_VERSION);
    let cfg = ztmesh::EncoderConfig { levels: 1, ..Default::default() };
    let frame = ztmesh::encode_frame(&ztmesh::mesh::synth::blob(2, 0.0), &cfg).unwrap().bytes;
    assert_eq!(
        frame[..5],
        [&header::MAGIC[..], &[header::VERSION]].concat()[..],
        "a frame starts frame_magic, version"
    );
    let out = ztmesh::codec::sequence::SharedBuf::default();
    let mut m = ztmesh::container::ContainerFormat::Ztm.muxer(out.clone(), &seq).unwrap();
    m.write_frame(0, &ztmesh::bitstream::FrameParts::split(&frame).unwrap()).unwrap();
    m.finish().unwrap();
    drop(m);
    let stream = out.take();
    assert_eq!(stream[..8], chunk::SIGNATURE, "a stream starts with the signature");
    assert_eq!(stream[8..12], chunk::SYNC, "then a chunk");
}
