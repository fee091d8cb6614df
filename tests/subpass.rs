//! Sub-passes (spec §7.4.1, issue 8 item 2): a pass unit may be cut after any whole section, the
//! decoder takes the prefix, and `truncate` uses those cuts where a byte budget ends mid-pass.

use ztmesh::bitstream::{FrameParts, pass};
use ztmesh::codec::sequence::{self, SharedBuf};
use ztmesh::container::truncate::{self, Budget};
use ztmesh::container::{self, ContainerFormat};
use ztmesh::wavelet::DisplacementFrame;
use ztmesh::{DecodeOptions, EncoderConfig, decode_frame, encode_frame, mesh::synth};

fn cfg() -> EncoderConfig {
    EncoderConfig {
        levels: 2,
        base: ztmesh::remesh::BaseTarget::Faces(80),
        frame: DisplacementFrame::Local,
        qp: [10, 14, 14],
        ..Default::default()
    }
}

fn frame(i: u32) -> FrameParts {
    FrameParts::split(&encode_frame(&synth::remeshed_blob(3, i), &cfg()).unwrap().bytes).unwrap()
}

/// Squared coefficient error of a decode against the lossless one.
fn sse(a: &ztmesh::quant::Coefficients, b: &ztmesh::quant::Coefficients) -> f64 {
    a.comps.iter().zip(&b.comps).flat_map(|(x, y)| x.iter().zip(y)).map(|(&p, &q)| ((p - q) as f64).powi(2)).sum()
}

/// Every cut point of every pass decodes; the error against the lossless coefficients never grows
/// from one cut point to the next, and a cut after a unit's last section is the whole pass.
#[test]
fn every_section_boundary_decodes_and_the_error_only_falls() {
    let parts = frame(0);
    let plans = parts.parse_header().unwrap().plans;
    let full = decode_frame(&parts.join(usize::MAX), &DecodeOptions::default()).unwrap();
    let mut last = f64::INFINITY;
    let mut cuts = 0;
    for k in 0..parts.passes.len() {
        let ends = pass::section_ends(&parts.passes[k], k as u32, &plans).unwrap();
        assert_eq!(*ends.last().unwrap(), parts.passes[k].len());
        for (i, &e) in ends.iter().enumerate() {
            let mut cut = truncate::cut(&parts, k);
            cut.passes.push(parts.passes[k][..e].to_vec());
            let d = decode_frame(&cut.join(usize::MAX), &DecodeOptions::default())
                .unwrap_or_else(|err| panic!("pass {k}, section {i}: {err}"));
            assert_eq!(d.passes as usize, k + 1);
            assert_eq!(d.partial, i + 1 < ends.len(), "pass {k}, section {i}");
            let err = sse(&d.coefficients, &full.coefficients);
            assert!(err <= last, "pass {k}, section {i}: error {err} after {last}");
            last = err;
            cuts += 1;
        }
    }
    assert_eq!(last, 0.0, "the whole stream is lossless");
    assert!(cuts > parts.passes.len(), "{cuts} cut points in {} passes", parts.passes.len());
}

/// A cut inside a section, or anything after a partial pass, is an error, not a silent decode.
#[test]
fn only_whole_sections_and_nothing_after_a_partial_pass() {
    let parts = frame(1);
    let plans = parts.parse_header().unwrap().plans;
    let k = 1;
    let ends = pass::section_ends(&parts.passes[k], k as u32, &plans).unwrap();
    assert!(ends.len() >= 2);
    let mut inside = truncate::cut(&parts, k);
    inside.passes.push(parts.passes[k][..ends[0] - 1].to_vec());
    assert!(decode_frame(&inside.join(usize::MAX), &DecodeOptions::default()).is_err());
    let mut after = truncate::cut(&parts, k);
    after.passes.push(parts.passes[k][..ends[0]].to_vec());
    after.passes.push(parts.passes[k + 1].clone());
    let err = decode_frame(&after.join(usize::MAX), &DecodeOptions::default()).unwrap_err();
    assert!(err.to_string().contains("partial"), "{err}");
}

/// `truncate --bytes-per-frame` keeps whole passes and then as many sections of the next as fit:
/// every frame is within budget, some frames end in a sub-pass cut, the stream verifies, and a
/// cut frame is closer to the lossless one than the same frame cut at the pass boundary.
#[test]
fn byte_budgets_cut_at_sub_pass_boundaries() {
    let frames: Vec<FrameParts> = (0..3).map(frame).collect();
    let out = SharedBuf::default();
    let seq = sequence::sequence_info(&cfg(), frames.len() as u32, (30, 1));
    let mut m = ContainerFormat::Ztm.muxer(out.clone(), &seq).unwrap();
    for (i, f) in frames.iter().enumerate() {
        m.write_frame(i as u32, f).unwrap();
    }
    m.finish().unwrap();
    drop(m);
    let bytes = out.take();
    let full_bytes: Vec<u64> =
        frames.iter().enumerate().map(|(i, f)| truncate::frame_bytes(i as u32, f, f.passes.len())).collect();
    let mut sub_cuts = 0;
    for frac in [0.35, 0.5, 0.65, 0.8] {
        let budget = (full_bytes.iter().copied().min().unwrap() as f64 * frac) as u64;
        let (cut, report) =
            sequence::truncate_container(bytes.clone(), Budget::BytesPerFrame(budget), ContainerFormat::Ztm).unwrap();
        assert!(sequence::verify(cut.clone()).unwrap().is_clean());
        let (_, got, _) = container::read_all(cut).unwrap();
        for (&(index, kept, sections, _, b), f) in report.frames.iter().zip(&got) {
            assert!(b <= budget, "frame {index}: {b} > {budget}");
            let orig = &frames[index as usize];
            let d = decode_frame(&f.bitstream().unwrap(), &DecodeOptions::default()).unwrap();
            assert_eq!(d.partial, sections > 0);
            if sections > 0 {
                sub_cuts += 1;
                let lossless = decode_frame(&orig.join(usize::MAX), &DecodeOptions::default()).unwrap();
                let boundary = decode_frame(&orig.join(kept), &DecodeOptions::default()).unwrap();
                let (e_sub, e_pass) =
                    (sse(&d.coefficients, &lossless.coefficients), sse(&boundary.coefficients, &lossless.coefficients));
                assert!(e_sub < e_pass, "frame {index} at {budget} bytes: {e_sub} vs {e_pass} at the pass boundary");
            }
        }
    }
    assert!(sub_cuts > 0, "no budget ended mid-pass");
}
