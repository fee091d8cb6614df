//! The `ztmesh` binary end to end: a numbered sequence in, a stream out, verify, truncate,
//! decode to one file per frame, info, and clear failures.

mod common;

use common::ztmesh;
use std::path::Path;
use ztmesh::mesh::{self, synth};

/// `truncate --kbps R` without `--fps` cuts at the frame rate the stream records (its
/// sequence header; `encode --fps`), and `--fps` still overrides it: each gives the bytes of
/// the per-frame byte budget that rate comes to.
#[test]
fn truncate_at_a_bit_rate_takes_the_streams_frame_rate() {
    let d = common::fresh_dir("cli-kbps");
    std::fs::create_dir_all(d.join("in")).unwrap();
    for i in 0..2u32 {
        mesh::save(&synth::remeshed_blob(3, i), &d.join(format!("in/f_{i}.ply"))).unwrap();
    }
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    let (ok, log) = ztmesh(&["encode", &p("in"), "-o", &p("s.ztm"), "--levels", "2", "--fps", "10"]);
    assert!(ok, "{log}");
    let frame = std::fs::metadata(p("s.ztm")).unwrap().len() / 2;
    // A budget of about half a frame: 1/2 frame at 10 frames/s, 1/4 at 20.
    let kbps = (frame * 8 * 10 / 2 / 1000).to_string();
    let bytes_at = |fps: u64| (kbps.parse::<u64>().unwrap() * 1000 / 8 / fps).to_string();
    let cut = |name: &str, args: &[&str]| {
        let out = p(name);
        let (ok, log) = ztmesh(&[&["truncate", &p("s.ztm"), "-o", &out][..], args].concat());
        assert!(ok, "{args:?}: {log}");
        std::fs::read(out).unwrap()
    };
    let at_stream = cut("r.ztm", &["--kbps", &kbps]);
    assert_eq!(at_stream, cut("b10.ztm", &["--bytes-per-frame", &bytes_at(10)]));
    let at_20 = cut("r20.ztm", &["--kbps", &kbps, "--fps", "20"]);
    assert_eq!(at_20, cut("b20.ztm", &["--bytes-per-frame", &bytes_at(20)]));
    assert!(at_20.len() < at_stream.len(), "twice the frame rate, half the bytes a frame");
    // --fps alone is no budget.
    let (ok, log) = ztmesh(&["truncate", &p("s.ztm"), "-o", &p("x.ztm"), "--fps", "20"]);
    assert!(!ok && log.contains("--kbps"), "{log}");
}

/// The exit statuses the README gives: 0 for success, 1 for an error the command reports
/// (here a missing input, and damage `verify` finds), 2 for a command line clap refuses.
#[test]
fn exit_statuses_are_as_documented() {
    let d = common::fresh_dir("cli-status");
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    let status = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_ztmesh")).args(args).output().expect("run ztmesh").status.code()
    };
    mesh::save(&synth::remeshed_blob(2, 0), &d.join("m.ply")).unwrap();
    assert_eq!(status(&["encode", &p("m.ply"), "-o", &p("s.ztm"), "--levels", "1"]), Some(0));
    assert_eq!(status(&["verify", &p("s.ztm")]), Some(0));
    let mut bytes = std::fs::read(p("s.ztm")).unwrap();
    let at = bytes.len() - 40;
    bytes[at] ^= 0x40;
    std::fs::write(p("bad.ztm"), &bytes).unwrap();
    assert_eq!(status(&["verify", &p("bad.ztm")]), Some(1));
    assert_eq!(status(&["decode", &p("missing.ztm"), "-o", &p("o.ply")]), Some(1));
    assert_eq!(status(&["encode", &p("m.ply")]), Some(2), "no -o");
    assert_eq!(status(&["encode", &p("m.ply"), "-o", &p("x.ztm"), "--levels", "x"]), Some(2));
    assert_eq!(status(&["frobnicate"]), Some(2));
    // An output that is a directory is refused before any frame is coded (the rename at the
    // end failed, after the whole encode).
    std::fs::create_dir_all(d.join("out.ztm")).unwrap();
    let (ok, log) = ztmesh(&["encode", &p("m.ply"), "-o", &p("out.ztm"), "--levels", "1"]);
    assert!(!ok && log.contains("is a directory") && !log.contains("[1/1]"), "{log}");
}

/// Two streams joined byte for byte (`cat a.ztm b.ztm`) repeat frame indices 0 and 1. `verify`
/// tells it; `decode` writes the first stream's frames and not the second's over them (they
/// were silently written over before), failing; `truncate` leaves the repeats out, saying so.
#[test]
fn joined_streams_do_not_overwrite_frames() {
    let d = common::fresh_dir("cli-joined");
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    for (name, first) in [("a", 0u32), ("b", 10)] {
        std::fs::create_dir_all(d.join(name)).unwrap();
        for i in 0..2 {
            mesh::save(&synth::remeshed_blob(3, first + i), &d.join(format!("{name}/f_{i}.ply"))).unwrap();
        }
        let (ok, log) = ztmesh(&["encode", &p(name), "-o", &p(&format!("{name}.ztm")), "--levels", "1"]);
        assert!(ok, "{log}");
    }
    let joined = [std::fs::read(p("a.ztm")).unwrap(), std::fs::read(p("b.ztm")).unwrap()].concat();
    std::fs::write(p("j.ztm"), joined).unwrap();
    let (ok, log) = ztmesh(&["verify", &p("j.ztm")]);
    assert!(!ok && log.contains("frame 0 follows frame 1: frame indices do not increase"), "{log}");
    let (ok, log) = ztmesh(&["decode", &p("j.ztm"), "-o", &p("o_%d.ply")]);
    assert!(!ok && log.contains("frame 0 follows frame 1") && log.contains("not written"), "{log}");
    let (ok, log) = ztmesh(&["decode", &p("a.ztm"), "-o", &p("a_%d.ply")]);
    assert!(ok, "{log}");
    for i in 0..2 {
        let (o, a) =
            (std::fs::read(p(&format!("o_{i}.ply"))).unwrap(), std::fs::read(p(&format!("a_{i}.ply"))).unwrap());
        assert!(o == a, "frame {i} is the first stream's");
    }
    let (ok, log) = ztmesh(&["truncate", &p("j.ztm"), "-o", &p("t.ztm"), "--passes", "1"]);
    assert!(ok && log.contains("left out"), "{log}");
    let (ok, log) = ztmesh(&["verify", &p("t.ztm")]);
    assert!(ok && log.contains("2 frames, 0 with damage"), "{log}");
}

#[test]
fn sequence_encode_verify_truncate_decode() {
    let d = common::fresh_dir("cli");
    std::fs::create_dir_all(d.join("in")).unwrap();
    for i in 0..3u32 {
        mesh::save(&synth::remeshed_blob(3, i), &d.join(format!("in/frame_{:04}.ply", i + 5))).unwrap();
    }
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    let (ok, log) =
        ztmesh(&["encode", &p("in/frame_%04d.ply"), "-o", &p("s.ztm"), "--levels", "2", "--base-faces", "120"]);
    assert!(ok, "{log}");
    assert!(log.contains("[3/3]"), "progress per frame: {log}");
    let (ok, log) = ztmesh(&["encode", &p("in"), "-o", &p("s.glb"), "--levels", "2", "--base-faces", "120"]);
    assert!(ok, "{log}");
    let (ok, log) = ztmesh(&["verify", &p("s.ztm")]);
    assert!(ok && log.contains("3 frames, 0 with damage"), "{log}");
    let (ok, log) = ztmesh(&["truncate", &p("s.ztm"), "-o", &p("t.ztm"), "--passes", "2"]);
    assert!(ok, "{log}");
    // A byte budget below a frame's header and base mesh keeps them anyway, and says so.
    let (ok, log) = ztmesh(&["truncate", &p("s.ztm"), "-o", &p("tiny.ztm"), "--bytes-per-frame", "10"]);
    assert!(ok && log.contains("3 of 3 frames are over the 10-byte budget"), "{log}");
    let (ok, log) = ztmesh(&["truncate", &p("s.ztm"), "-o", &p("big.ztm"), "--bytes-per-frame", "100000000"]);
    assert!(ok && !log.contains("over the"), "{log}");
    let (ok, log) = ztmesh(&["info", &p("t.ztm"), "--json"]);
    assert!(ok, "{log}");
    let v: serde_json::Value = serde_json::from_str(&log).unwrap();
    assert!(v["frames"].as_array().unwrap().iter().all(|f| f["passes"] == 2), "{v}");
    // The stream's rate: its frames' container bytes, and as kbit/s at the recorded 30 frames/s
    // (the bytes `truncate --kbps` budgets), in JSON and in the text.
    let total: u64 = v["frames"].as_array().unwrap().iter().map(|f| f["bytes"].as_u64().unwrap()).sum();
    assert_eq!(v["rate"]["bytes"].as_u64(), Some(total), "{v}");
    let kbps = total as f64 / 3.0 * 8.0 * 30.0 / 1000.0;
    assert!((v["rate"]["kbps"].as_f64().unwrap() - kbps).abs() < 1e-9, "{v}");
    let (ok, log) = ztmesh(&["info", &p("t.ztm")]);
    let line = format!(
        "3 frames, {total} bytes of frame data ({:.0} a frame), {kbps:.1} kbit/s at 30 frames/s",
        total as f64 / 3.0
    );
    assert!(ok && log.contains(&line), "{line}\n{log}");
    // A bare frame has no sequence header, so no frame rate to give kbit/s at.
    let (_, frames, _) = ztmesh::container::read_all(std::fs::read(p("t.ztm")).unwrap()).unwrap();
    std::fs::write(p("bare.bin"), frames[0].bitstream().unwrap()).unwrap();
    let (ok, log) = ztmesh(&["info", &p("bare.bin")]);
    assert!(ok && log.contains("1 frames, ") && log.contains("no frame rate recorded"), "{log}");
    // GLB's unit views carry CRCs (version 2 of its extension): a clean file is clean, and a
    // flipped bit in the last frame's passes (the end of the BIN chunk) is found.
    let (ok, log) = ztmesh(&["verify", &p("s.glb")]);
    assert!(ok && log.contains("0 with damage") && !log.contains("no CRCs"), "{log}");
    let mut glb = std::fs::read(p("s.glb")).unwrap();
    let at = glb.len() - 20;
    glb[at] ^= 0x04;
    std::fs::write(p("bad.glb"), &glb).unwrap();
    let (ok, log) = ztmesh(&["verify", &p("bad.glb")]);
    assert!(!ok && log.contains("fails its CRC-32") && log.contains("1 with damage"), "{log}");
    for stream in ["t.ztm", "s.glb"] {
        let (ok, log) = ztmesh(&["decode", &p(stream), "-o", &p("out_%02d.obj")]);
        assert!(ok, "{log}");
        for i in 0..3 {
            let m = mesh::load(Path::new(&p(&format!("out_{i:02}.obj")))).unwrap();
            assert!(m.faces.len() >= 120 * 16, "frame {i}: {} faces", m.faces.len());
        }
    }
    // A sequence cannot go to one output file; a damaged stream fails verify.
    let (ok, log) = ztmesh(&["decode", &p("s.ztm"), "-o", &p("one.ply")]);
    assert!(!ok && log.contains("pattern"), "{log}");
    // A level the stream does not have is refused once, by name, before any frame is decoded.
    let (ok, log) = ztmesh(&["decode", &p("s.ztm"), "-o", &p("lv_%02d.ply"), "--level", "3"]);
    assert!(!ok && log.contains("--level 3") && log.contains("has 2 subdivision levels"), "{log}");
    assert!(!log.contains("did not decode") && !d.join("lv_00.ply").exists(), "{log}");
    let (ok, log) = ztmesh(&["decode", &p("s.ztm"), "-o", &p("lv_%02d.ply"), "--level", "1"]);
    assert!(ok && d.join("lv_02.ply").exists(), "{log}");
    let mut bytes = std::fs::read(p("s.ztm")).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 0x40;
    std::fs::write(p("bad.ztm"), &bytes).unwrap();
    let (ok, log) = ztmesh(&["verify", &p("bad.ztm")]);
    assert!(!ok && log.contains("CRC mismatch"), "{log}");
    // A file that is no stream at all is named, by verify as by the others.
    std::fs::write(p("empty.ztm"), b"").unwrap();
    let cut = p("cut.ztm");
    for cmd in
        [&["verify"][..], &["info"], &["decode", "-o", &p("e_%02d.ply")], &["truncate", "--passes", "1", "-o", &cut]]
    {
        let empty = p("empty.ztm");
        let (ok, log) = ztmesh(&[&cmd[..1], &[empty.as_str()], &cmd[1..]].concat());
        assert!(!ok && log.contains("empty.ztm: container: not a ztmesh stream"), "{cmd:?}: {log}");
    }
    let (ok, log) = ztmesh(&["decode", &p("bad.ztm"), "-o", &p("bad_%02d.ply")]);
    assert!(ok && log.contains("warning"), "a damaged stream still decodes what it can: {log}");
    // But a decode that can write nothing fails: a stream cut before any frame could decode
    // (the longest such prefix), and one that is only the signature.
    let whole = std::fs::read(p("s.ztm")).unwrap();
    let decodable = |n: usize| {
        ztmesh::container::read_all(whole[..n].to_vec())
            .is_ok_and(|(_, f, _)| f.iter().any(|f| f.bitstream().is_some()))
    };
    let cut = (8..whole.len()).take_while(|&n| !decodable(n)).last().unwrap();
    assert!(decodable(cut + 1) && cut > 100, "frame 0 decodes from byte {}", cut + 1);
    for (name, bytes, why) in
        [("cut.ztm", &whole[..cut], "cannot be decoded"), ("sig.ztm", &whole[..8], "holds no frame")]
    {
        std::fs::write(p(name), bytes).unwrap();
        let (ok, log) = ztmesh(&["decode", &p(name), "-o", &p("cut_%02d.ply")]);
        assert!(!ok && log.contains(why), "{name}: {log}");
    }
    assert!(!d.join("cut_00.ply").exists());
    // Nor does `truncate` write a stream with no frame in it from one with frames it lost.
    let (ok, log) = ztmesh(&["truncate", &p("cut.ztm"), "-o", &p("cut_t.ztm"), "--passes", "1"]);
    assert!(!ok && log.contains("no frame of the stream can be carried over"), "{log}");
    assert!(!d.join("cut_t.ztm").exists());
    let (ok, log) = ztmesh(&["encode", &p("in/missing.ply"), "-o", &p("x.ztm")]);
    assert!(!ok && log.contains("missing.ply"), "{log}");
    // A frame that parses but has nothing to code fails the encode, naming that frame.
    std::fs::create_dir_all(d.join("mixed")).unwrap();
    mesh::save(&synth::remeshed_blob(3, 0), &d.join("mixed/frame_0000.ply")).unwrap();
    std::fs::write(d.join("mixed/frame_0001.obj"), "").unwrap();
    // A file that happens to be called what `m` with its extension swapped would be is no
    // business of the encoder's (it once wrote its work in progress there).
    std::fs::write(d.join("m.partial"), "mine").unwrap();
    let (ok, log) = ztmesh(&["encode", &p("mixed"), "-o", &p("m.ztm"), "--levels", "2"]);
    assert!(!ok && log.contains("frame_0001.obj: mesh: no faces left"), "{log}");
    assert!(!d.join("m.ztm").exists(), "a failed encode leaves no output");
    // Nor its work in progress (it used to leave `m.partial` behind, holding the first frame).
    assert!(!d.join("m.ztm.partial").exists(), "a failed encode leaves no partial file");
    assert_eq!(std::fs::read_to_string(d.join("m.partial")).unwrap(), "mine");
    // An output that cannot be created is named as the user gave it, not by its temporary name.
    for cmd in [
        &["encode", &p("mixed/frame_0000.ply"), "-o", &p("nodir/x.ztm")][..],
        &["truncate", &p("s.ztm"), "-o", &p("nodir/x.ztm"), "--passes", "1"],
    ] {
        let (ok, log) = ztmesh(cmd);
        assert!(!ok && log.contains("nodir/x.ztm: ") && !log.contains("partial"), "{log}");
    }
}

/// A fresh directory with `frames` generated frames in `in/f_{i}.ply` and their stream,
/// `s.ztm`, encoded at L = 2.
fn blob_stream(tag: &str, frames: u32) -> std::path::PathBuf {
    let d = common::fresh_dir(tag);
    std::fs::create_dir_all(d.join("in")).unwrap();
    for i in 0..frames {
        mesh::save(&synth::remeshed_blob(3, i), &d.join(format!("in/f_{i}.ply"))).unwrap();
    }
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    let (ok, log) = ztmesh(&["encode", &p("in"), "-o", &p("s.ztm"), "--levels", "2"]);
    assert!(ok, "{log}");
    d
}

/// `metrics` of two sequences (a directory and a pattern): one line per frame with the
/// figures `metrics` gives that pair alone, then the mean of the frames' PSNRs; `--json` the
/// same numbers. Sides that do not pair up (a frame missing on one side, or one missing on
/// each) are refused rather than measured against the wrong frames.
#[test]
fn metrics_of_a_sequence_measures_each_pair_and_averages() {
    let d = blob_stream("cli_seqmetrics", 3);
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    std::fs::create_dir_all(d.join("out")).unwrap();
    let (ok, log) = ztmesh(&["decode", &p("s.ztm"), "-o", &p("out/d_%03d.ply"), "--passes", "3"]);
    assert!(ok, "{log}");
    let figures = ["--grid", "128"];
    let psnr_of = |line: &str| -> f64 {
        let at = line.find("D1 PSNR ").expect("a D1 figure") + 8;
        line[at..].split(' ').next().unwrap().parse().unwrap()
    };
    let (ok, log) = ztmesh(&[&["metrics", &p("in"), &p("out/d_%03d.ply")][..], &figures].concat());
    assert!(ok, "{log}");
    let lines: Vec<&str> = log.lines().collect();
    assert_eq!(lines.len(), 4, "{log}");
    let mut sum = 0.0;
    for (i, line) in lines.iter().take(3).enumerate() {
        let (r, o) = (p(&format!("in/f_{i}.ply")), p(&format!("out/d_{i:03}.ply")));
        assert!(line.starts_with(&format!("frame {i}: {r} ~ {o}: ")), "{log}");
        let (ok, alone) = ztmesh(&[&["metrics", &r, &o][..], &figures].concat());
        assert!(ok, "{alone}");
        assert_eq!(psnr_of(line), psnr_of(&alone), "frame {i}: {log}\n{alone}");
        assert!(psnr_of(&alone) < 99.0, "3 passes are lossy: {alone}");
        sum += psnr_of(&alone);
    }
    assert!(lines[3].starts_with("mean of 3 frames: "), "{log}");
    assert!((psnr_of(lines[3]) - sum / 3.0).abs() < 1e-4, "{log}");
    let (ok, log) = ztmesh(&[&["metrics", &p("in"), &p("out"), "--json"][..], &figures].concat());
    assert!(ok, "{log}");
    let v: serde_json::Value = serde_json::from_str(&log).unwrap();
    assert_eq!(v["frames"], 3);
    let per: Vec<f64> = v["per_frame"].as_array().unwrap().iter().map(|f| f["d1_psnr"].as_f64().unwrap()).collect();
    assert_eq!(v["d1_psnr"].as_f64().unwrap(), per.iter().sum::<f64>() / 3.0);
    assert_eq!(v["per_frame"][2]["distorted"], p("out/d_002.ply"));
    // A ztmesh stream in the GLB carriage is no mesh to measure (its glTF mesh is the base-mesh
    // preview) or to code; the plain GLB that `decode` writes is.
    let (ok, log) = ztmesh(&["encode", &p("in/f_0.ply"), "-o", &p("f0.glb"), "--levels", "2"]);
    assert!(ok, "{log}");
    for cmd in [&["metrics", &p("in/f_0.ply"), &p("f0.glb")][..], &["encode", &p("f0.glb"), "-o", &p("again.ztm")]] {
        let (ok, log) = ztmesh(cmd);
        assert!(!ok && log.contains("f0.glb") && log.contains("GLB carriage"), "{cmd:?}: {log}");
    }
    // A .ztm is named as a stream to decode, not as an unknown mesh extension.
    let (ok, log) = ztmesh(&["metrics", &p("in/f_0.ply"), &p("s.ztm")]);
    assert!(!ok && log.contains("s.ztm") && log.contains("a ztmesh stream, not a mesh"), "{log}");
    let (ok, log) = ztmesh(&["decode", &p("f0.glb"), "-o", &p("f0_plain.glb")]);
    assert!(ok, "{log}");
    let (ok, log) = ztmesh(&[&["metrics", &p("in/f_0.ply"), &p("f0_plain.glb")][..], &figures].concat());
    assert!(ok && log.contains("D1 PSNR"), "{log}");
    // A frame missing on one side: the counts differ.
    std::fs::rename(d.join("out/d_001.ply"), d.join("d_001.ply")).unwrap();
    let (ok, log) = ztmesh(&[&["metrics", &p("in"), &p("out")][..], &figures].concat());
    assert!(!ok && log.contains("names 3 frame(s)") && log.contains("names 2"), "{log}");
    // And one more at the end: the counts agree, the numbers do not.
    std::fs::rename(d.join("d_001.ply"), d.join("out/d_003.ply")).unwrap();
    let (ok, log) = ztmesh(&[&["metrics", &p("in"), &p("out")][..], &figures].concat());
    assert!(!ok && log.contains("do not pair up") && log.contains("d_002.ply"), "{log}");
}

/// The `.ztm` stream at `from` written again to `to`, each frame's chunks as `edit` leaves them
/// and under the index it returns (given the frame's own).
fn remux(from: &Path, to: &Path, mut edit: impl FnMut(u32, &mut ztmesh::bitstream::FrameParts) -> u32) {
    use ztmesh::container::{self, Muxer};
    let (seq, frames, _) = container::read_all(std::fs::read(from).unwrap()).unwrap();
    let mut out = Vec::new();
    let mut mux = container::ztm::ZtmMuxer::new(&mut out, &seq.unwrap(), true).unwrap();
    for f in &frames {
        let mut parts = f.parts.clone().unwrap();
        let index = edit(f.index, &mut parts);
        mux.write_frame(index, &parts).unwrap();
    }
    mux.finish().unwrap();
    drop(mux);
    std::fs::write(to, &out).unwrap();
}

/// A frame whose chunks are intact but whose base mesh does not decode (a crafted or buggy
/// stream): `decode` reports it by index, still writes the other frames, and fails naming how
/// many did not decode. (Before, the first such frame stopped the whole decode.)
#[test]
fn decode_writes_the_frames_that_decode_and_fails_for_the_others() {
    let d = blob_stream("cli_badframe", 3);
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    remux(&d.join("s.ztm"), &d.join("bad.ztm"), |index, parts| {
        if index == 1 {
            // The base unit's body garbled; the muxer gives the chunk a fresh CRC.
            for b in parts.base.iter_mut().skip(8) {
                *b = !*b;
            }
        }
        index
    });
    let (ok, log) = ztmesh(&["decode", &p("bad.ztm"), "-o", &p("o_%d.ply")]);
    assert!(!ok, "{log}");
    assert!(log.contains("frame 1:") && log.contains("1 of 3 frames did not decode"), "{log}");
    assert!(d.join("o_0.ply").exists() && d.join("o_2.ply").exists() && !d.join("o_1.ply").exists(), "{log}");
    // `info` still lists every frame, and says why the one asked about has no pass detail; a
    // frame the stream does not hold is an error.
    let (ok, log) = ztmesh(&["info", &p("bad.ztm"), "--frame", "1"]);
    assert!(ok && log.contains("3 frames") && log.contains("no pass detail: frame 1 does not decode"), "{log}");
    let (ok, log) = ztmesh(&["info", &p("bad.ztm"), "--frame", "9"]);
    assert!(!ok && log.contains("no frame 9 (3 in the stream, frames 0 to 2)"), "{log}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A stream whose frame indices start past 0, as a daemon's segments after the first do
/// (their indices go on from the segment before): `info`, `dump-coeffs` and `render` take its
/// first frame by default, and an index it lacks is an error that gives the ones it has.
/// (They took frame 0 by default before: `info` showed no pass detail, the others failed.)
#[test]
fn frame_choices_default_to_the_streams_first_frame() {
    let d = blob_stream("cli_firstframe", 3);
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    remux(&d.join("s.ztm"), &d.join("later.ztm"), |index, _| index + 5);
    let (ok, log) = ztmesh(&["info", &p("later.ztm")]);
    assert!(ok && log.contains("ztmesh frame:") && !log.contains("no pass detail"), "{log}");
    let (ok, first) = ztmesh(&["info", &p("later.ztm"), "--frame", "5", "--json"]);
    let (_, default) = ztmesh(&["info", &p("later.ztm"), "--json"]);
    assert!(ok && first == default, "{first}\n{default}");
    let (ok, log) = ztmesh(&["dump-coeffs", &p("later.ztm"), "-o", &p("c.npz")]);
    assert!(ok && d.join("c.npz").exists(), "{log}");
    let (ok, log) =
        ztmesh(&["render", &p("later.ztm"), "-o", &p("r"), "--passes", "1", "--width", "16", "--height", "16"]);
    assert!(ok && d.join("r/pass_1.png").exists(), "{log}");
    for cmd in [
        &["info", &p("later.ztm"), "--frame", "0"][..],
        &["dump-coeffs", &p("later.ztm"), "-o", &p("c.npz"), "--index", "0"],
        &["render", &p("later.ztm"), "-o", &p("r"), "--frame", "0"],
    ] {
        let (ok, log) = ztmesh(cmd);
        assert!(!ok && log.contains("no frame 0 (3 in the stream, frames 5 to 7)"), "{cmd:?}: {log}");
    }
    // A mesh has no frames to pick from.
    let (ok, log) = ztmesh(&["dump-coeffs", &p("in/f_0.ply"), "-o", &p("m.npz"), "--index", "1"]);
    assert!(!ok && log.contains("--index 1") && log.contains("is a mesh"), "{log}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `ztmesh info s.ztm | head` must not panic: a reader that closes its end early (here before
/// the first line) ends the command quietly with status 0. Until this was fixed, `println!`
/// panicked with "failed printing to stdout: Broken pipe" and exit status 101.
#[test]
fn closed_stdout_ends_quietly() {
    use std::process::{Command, Stdio};
    let d = common::fresh_dir("pipe");
    let input = d.join("f.ply");
    mesh::save(&synth::remeshed_blob(3, 0), &input).unwrap();
    let stream = d.join("s.ztm");
    let (ok, log) = ztmesh(&["encode", input.to_str().unwrap(), "-o", stream.to_str().unwrap(), "--levels", "2"]);
    assert!(ok, "{log}");
    for args in [vec!["info", stream.to_str().unwrap()], vec!["info", stream.to_str().unwrap(), "--json"]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Close the read end at once: the child is still reading the stream when it first prints.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{args:?}: status {:?}, stderr {stderr}", out.status);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// A generated frame saved as `f.ply` in a fresh directory, encoded with fixed flags (`base`)
/// plus each call's own.
struct EncodeDir {
    dir: std::path::PathBuf,
    base: &'static [&'static str],
}

impl EncodeDir {
    fn new(name: &str, base: &'static [&'static str]) -> EncodeDir {
        let e = EncodeDir { dir: common::fresh_dir(name), base };
        mesh::save(&synth::remeshed_blob(3, 0), Path::new(&e.path("f.ply"))).unwrap();
        e
    }

    fn path(&self, s: &str) -> String {
        self.dir.join(s).to_str().unwrap().to_string()
    }

    /// `ztmesh encode f.ply -o out`, the fixed flags, then `extra`: (success, log).
    fn encode(&self, out: &str, extra: &[&str]) -> (bool, String) {
        let mut args = vec!["encode".to_string(), self.path("f.ply"), "-o".into(), self.path(out)];
        args.extend(self.base.iter().chain(extra).map(|s| s.to_string()));
        ztmesh(&args.iter().map(String::as_str).collect::<Vec<_>>())
    }

    /// Encodes each `(out, extra)`, each of which must succeed.
    fn encode_all(&self, runs: &[(&str, &[&str])]) {
        for (out, extra) in runs {
            let (ok, log) = self.encode(out, extra);
            assert!(ok, "{out}: {log}");
        }
    }

    /// The bytes of output `s`.
    fn read(&self, s: &str) -> Vec<u8> {
        std::fs::read(self.path(s)).unwrap()
    }

    /// `extra` must be refused with a message that names `flag`.
    fn refuses(&self, extra: &[&str], flag: &str) {
        let (ok, log) = self.encode("bad.ztm", extra);
        assert!(!ok && log.contains(flag), "{log}");
    }
}

/// `--fit-level` reaches the fit: at L = 3, fitting on level 3 instead of the default 2 moves
/// the base, so the stream differs; an out-of-range level is refused by name.
#[test]
fn fit_level_is_honoured_and_checked() {
    let e = EncodeDir::new("cli_fit_level", &["--levels", "3", "--base-faces", "120"]);
    e.encode_all(&[("l2.ztm", &[]), ("l2b.ztm", &["--fit-level", "2"]), ("l3.ztm", &["--fit-level", "3"])]);
    assert_eq!(e.read("l2.ztm"), e.read("l2b.ztm"), "2 is the default");
    assert_ne!(e.read("l2.ztm"), e.read("l3.ztm"), "level 3 fits a different base");
    e.refuses(&["--fit-level", "0"], "fit-level");
}

/// `--frame-threads` is accepted and changes nothing in the stream (a lone mesh gets every
/// core by default); 0 is refused by name.
#[test]
fn frame_threads_change_nothing_and_are_checked() {
    let e = EncodeDir::new("cli_frame_threads", &["--levels", "3", "--base-ratio", "0.5"]);
    e.encode_all(&[("d.ztm", &[]), ("t1.ztm", &["--frame-threads", "1"]), ("t3.ztm", &["--frame-threads", "3"])]);
    assert_eq!(e.read("d.ztm"), e.read("t1.ztm"));
    assert_eq!(e.read("d.ztm"), e.read("t3.ztm"));
    e.refuses(&["--frame-threads", "0"], "frame-threads");
}

/// `--tangent-delay` reaches the encoder: 2 is the default, 0 changes a local-frame stream, a
/// global frame has nothing to delay, and an out-of-range delay is refused by name.
#[test]
fn tangent_delay_is_honoured_and_checked() {
    // Closest-point displacements: along the normal, the generated surface has no tangential
    // components to delay.
    let e = EncodeDir::new("cli_tangent_delay", &["--levels", "2", "--displace", "closest"]);
    e.encode_all(&[
        ("d.ztm", &[]),
        ("d2.ztm", &["--tangent-delay", "2"]),
        ("d0.ztm", &["--tangent-delay", "0"]),
        ("g.ztm", &["--frame", "global"]),
        ("g2.ztm", &["--frame", "global", "--tangent-delay", "5"]),
    ]);
    assert_eq!(e.read("d.ztm"), e.read("d2.ztm"), "2 is the default");
    assert_ne!(e.read("d.ztm"), e.read("d0.ztm"), "0 aligns the tangential passes with the normal's");
    assert_eq!(e.read("g.ztm"), e.read("g2.ztm"), "a global frame has no tangential components");
    e.refuses(&["--tangent-delay", "8"], "tangent-delay");
}

/// Numbers that would make every figure meaningless, or the work unbounded, are refused by
/// name before anything runs: a frame rate of 0, a metric grid of 10^5 (about 6·10^10
/// samples), a PSNR peak of 0 or −1, 0 metric threads, an eval frame rate of infinity, a truncation rate of NaN
/// or −5 kbit/s or at 0 frames/s.
#[test]
fn meaningless_or_unbounded_numbers_are_refused() {
    let e = EncodeDir::new("cli_numbers", &[]);
    e.refuses(&["--fps", "0"], "--fps");
    let f = e.path("f.ply");
    for (args, flag) in [
        (vec!["metrics", &f, &f, "--grid", "100000"], "--grid"),
        (vec!["metrics", &f, &f, "--grid", "1"], "--grid"),
        (vec!["metrics", &f, &f, "--peak", "0"], "--peak"),
        (vec!["metrics", &f, &f, "--peak=-1"], "--peak"),
        (vec!["metrics", &f, &f, "--threads", "0"], "--threads"),
        (vec!["eval", &f, "-o", "unused", "--fps", "inf"], "--fps"),
        (vec!["eval", &f, "-o", "unused", "--grid", "5000"], "--grid"),
        // Both were taken as 1 before.
        (vec!["eval", &f, "-o", "unused", "--frames", "0"], "--frames"),
        (vec!["eval", &f, "-o", "unused", "--threads", "0"], "--threads"),
        // truncate's rate: NaN kbps was reported as "needs --kbps with --fps > 0".
        (vec!["truncate", &f, "-o", "unused", "--kbps", "nan", "--fps", "30"], "--kbps"),
        (vec!["truncate", &f, "-o", "unused", "--kbps=-5", "--fps", "30"], "--kbps"),
        (vec!["truncate", &f, "-o", "unused", "--kbps", "100", "--fps", "0"], "--fps"),
    ] {
        let (ok, log) = ztmesh(&args);
        assert!(!ok && log.contains(flag) && log.contains("invalid value"), "{args:?}: {log}");
    }
    let (ok, log) = ztmesh(&["metrics", &f, &f, "--grid", "64", "--peak", "2"]);
    assert!(ok, "{log}");
    // Normal mode codes one component: three different QPs would be two dropped unread.
    let (ok, log) = e.encode("n.ztm", &["--frame", "normal", "--qp", "16,20,24"]);
    assert!(!ok && log.contains("--qp 16,20,24") && log.contains("give one QP"), "{log}");
    let (ok, log) = e.encode("n.ztm", &["--frame", "normal", "--qp", "16,16,16"]);
    assert!(ok, "{log}");
    // A bad rate target or base size is the command's error, not the first frame's.
    for (extra, what) in [
        (["--target-psnr", "nan"], "target PSNR"),
        (["--target-bytes", "0"], "target bytes"),
        (["--base-ratio", "0"], "base ratio"),
        (["--base-faces", "0"], "base face count"),
    ] {
        let (ok, log) = e.encode("bad.ztm", &extra);
        assert!(!ok && log.contains(what) && !log.contains("f.ply"), "{extra:?}: {log}");
    }
}

/// `dump-coeffs` from a stream (a chosen frame) and from a mesh (through the encoder's front
/// end, with its flags, the displacement coordinates `--frame` among them): the arrays the
/// README lists. A lossless stream's frame gives exactly what the front end gives for its
/// input. (Until the command-line check in `main.rs` came, every `dump-coeffs` run failed:
/// its frame index and the encoder's `--frame` shared one argument id.)
#[test]
fn dump_coeffs_from_a_stream_and_from_a_mesh() {
    use ztmesh::io::npz::{self, Array};
    let d = blob_stream("cli_dump", 2);
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    let dump = |input: &str, out: &str, extra: &[&str]| -> Vec<Array> {
        let mut args = vec!["dump-coeffs", input, "-o", out];
        args.extend_from_slice(extra);
        let (ok, log) = ztmesh(&args);
        assert!(ok, "{args:?}: {log}");
        npz::read(&std::fs::read(out).unwrap()).unwrap()
    };
    let shape = |a: &[Array], key: &str| a.iter().find(|x| x.name == key).map(|x| x.shape.clone());
    for index in ["0", "1"] {
        let a = dump(&p("s.ztm"), &p(&format!("s{index}.npz")), &["--index", index]);
        let n0 = shape(&a, "base_positions").unwrap()[0];
        assert_eq!(shape(&a, "lod0"), Some(vec![n0, 3]));
        assert_eq!(shape(&a, "qp"), Some(vec![3]));
        for k in 1..=2 {
            let n = shape(&a, &format!("level{k}")).unwrap();
            assert!(n[0] > 0 && n[1] == 3, "level {k}: {n:?}");
            assert_eq!(shape(&a, &format!("level{k}_parents")), Some(vec![n[0], 2]));
        }
        assert_eq!(shape(&a, "level3"), None);
    }
    let (s0, s1) = (std::fs::read(p("s0.npz")).unwrap(), std::fs::read(p("s1.npz")).unwrap());
    assert_ne!(s0, s1, "--index picks the frame");
    let m = dump(&p("in/f_0.ply"), &p("m0.npz"), &["--levels", "2"]);
    assert_eq!(m, npz::read(&s0).unwrap(), "the lossless stream's frame 0 is the front end's output");
    // The encoder's flags apply to a mesh input: normal mode has one component.
    let n = dump(&p("in/f_0.ply"), &p("n0.npz"), &["--levels", "2", "--frame", "normal"]);
    assert_eq!(shape(&n, "qp"), Some(vec![1]));
    assert_eq!(shape(&n, "lod0").map(|s| s.len()), Some(1));
    let (ok, log) = ztmesh(&["dump-coeffs", &p("s.ztm"), "-o", &p("x.npz"), "--index", "5"]);
    assert!(!ok && log.contains("no frame 5 (2 in the stream, frames 0 to 1)"), "{log}");
    // A plain glTF mesh in a .glb is a mesh, not a stream (`.glb` is also the GLB carriage's
    // extension: it was taken for a stream, and refused).
    let input = ztmesh::mesh::load(std::path::Path::new(&p("in/f_0.ply"))).unwrap();
    ztmesh::mesh::save(&input, std::path::Path::new(&p("f_0.glb"))).unwrap();
    assert_eq!(dump(&p("f_0.glb"), &p("g0.npz"), &["--levels", "2"]), m, "the same mesh as a GLB");
    // The carriage itself is a stream.
    let (ok, log) = ztmesh(&["encode", &p("in/f_0.ply"), "-o", &p("s.glb"), "--levels", "2"]);
    assert!(ok, "{log}");
    assert_eq!(dump(&p("s.glb"), &p("c0.npz"), &[]), m, "the GLB carriage's frame 0");
    // `-`: a stream from standard input gives the file's arrays; a mesh there is refused.
    let (ok, _, log) = common::ztmesh_piped(
        &["dump-coeffs", "-", "-o", &p("i1.npz"), "--index", "1"],
        &std::fs::read(p("s.ztm")).unwrap(),
    );
    assert!(ok, "{log}");
    assert_eq!(std::fs::read(p("i1.npz")).unwrap(), s1, "frame 1 from standard input");
    let (ok, log) =
        common::ztmesh_with_stdin(&["dump-coeffs", "-", "-o", &p("y.npz")], &std::fs::read(p("in/f_0.ply")).unwrap());
    assert!(!ok && log.contains("standard input is not a ztmesh stream"), "{log}");
    let _ = std::fs::remove_dir_all(&d);
}

/// The README's demo: `ztmesh demo -o DIR` writes the input, the stream and one decode per
/// pass prefix, says every pass decodes to the encoder's values, and its stream verifies.
#[test]
fn demo_writes_its_files_and_its_stream_verifies() {
    let d = common::fresh_dir("cli_demo");
    let out = d.join("demo");
    let (ok, log) = ztmesh(&["demo", "-o", out.to_str().unwrap()]);
    assert!(ok, "{log}");
    assert!(log.contains("all passes decode to the encoder's coefficients and reconstruction exactly: yes"), "{log}");
    let input = mesh::load(&out.join("input.ply")).unwrap();
    let passes = (0..)
        .take_while(|k| out.join(format!("decoded_pass{k}.ply")).exists())
        .map(|k| mesh::load(&out.join(format!("decoded_pass{k}.ply"))).unwrap())
        .collect::<Vec<_>>();
    assert!(passes.len() >= 2, "{log}");
    assert!(passes.iter().all(|m| m.faces.len() == passes[0].faces.len() && m.faces.len() > input.faces.len() / 2));
    // Every row of the table is a pass prefix that was written.
    assert_eq!(
        log.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| passes")).count(),
        passes.len(),
        "{log}"
    );
    let (ok, log) = ztmesh(&["verify", out.join("blob.ztm").to_str().unwrap()]);
    assert!(ok && log.contains("1 frames, 0 with damage"), "{log}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `truncate s.ztm -o s.ztm` cuts a stream in place. When the new file cannot be written
/// whole (here a file-size limit, as a full disk would), the stream must still be there as it
/// was: the output is written beside it and renamed over it only once complete. (Before, the
/// output was written in place, and a failed write left the stream cut short.)
#[cfg(unix)]
#[test]
fn truncate_in_place_keeps_the_stream_when_the_write_fails() {
    let d = blob_stream("cli_inplace", 3);
    let s = d.join("s.ztm");
    let before = std::fs::read(&s).unwrap();
    assert!(before.len() > 2048, "the stream must be larger than the limit: {} bytes", before.len());
    // One block (512 bytes, or 1 KiB where `sh` counts in KiB): less than the output.
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -f 1 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["truncate", s.to_str().unwrap(), "-o", s.to_str().unwrap(), "--passes", "99"])
        .output()
        .unwrap();
    assert!(!out.status.success(), "the write should have failed: {out:?}");
    assert_eq!(std::fs::read(&s).unwrap(), before, "the stream was damaged by a failed in-place truncate");
    // Without the limit the same command succeeds, in place, and leaves no partial file.
    let (ok, log) = ztmesh(&["truncate", s.to_str().unwrap(), "-o", s.to_str().unwrap(), "--passes", "2"]);
    assert!(ok, "{log}");
    assert!(std::fs::read(&s).unwrap().len() < before.len());
    assert!(!d.join("s.ztm.partial").exists());
    let (ok, log) = ztmesh(&["verify", s.to_str().unwrap()]);
    assert!(ok && log.contains("3 frames, 0 with damage"), "{log}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `decode -` follows a `.ztm` stream on standard input as it arrives, as a viewer piping in
/// a relay's live stream would: the first frame is written while the rest has not been sent,
/// every frame comes out once the input ends, and the usual refusals hold.
#[test]
fn decode_from_standard_input_writes_each_frame_as_it_arrives() {
    use std::io::Write;
    use std::process::{Command, Stdio};
    use ztmesh::container::{self, Muxer};
    let d = blob_stream("cli_stdin", 3);
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    // The same stream, with the offset where the first frame's chunks end.
    let (seq, frames, _) = container::read_all(std::fs::read(p("s.ztm")).unwrap()).unwrap();
    let seq_info = seq.unwrap();
    assert_eq!(seq_info.frame_count, 3);
    let mut mux = container::ztm::ZtmMuxer::new(Vec::new(), &seq_info, false).unwrap();
    let mut first_end = 0;
    for f in &frames {
        mux.write_frame(f.index, f.parts.as_ref().unwrap()).unwrap();
        if first_end == 0 {
            first_end = mux.position() as usize;
        }
    }
    mux.finish().unwrap();
    let bytes = mux.into_inner();
    let mut child = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["decode", "-", "-o", &p("live_%02d.ply"), "--passes", "3"])
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(&bytes[..first_end]).unwrap();
    stdin.flush().unwrap();
    let first = d.join("live_00.ply");
    let t = std::time::Instant::now();
    while !first.exists() && t.elapsed() < std::time::Duration::from_secs(60) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(first.exists(), "frame 0 was not written while the stream was still open");
    assert!(!d.join("live_01.ply").exists(), "frame 1 written before it was sent");
    stdin.write_all(&bytes[first_end..]).unwrap();
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("frame 2, 3 of"), "{log}");
    for i in 0..3 {
        // Frame 0 may still be in the middle of being written when it first exists: read now.
        let m = mesh::load(&d.join(format!("live_{i:02}.ply"))).unwrap();
        assert!(!m.faces.is_empty());
    }
    // Several frames need a pattern: refused before any is written where the sequence header
    // gives the count, at the second frame where it does not (a live stream); something that
    // is not a .ztm stream is named as such.
    let (ok, log) = common::ztmesh_with_stdin(&["decode", "-", "-o", &p("one.ply")], &bytes);
    assert!(!ok && log.contains("holds 3 frames") && log.contains("pattern"), "{log}");
    assert!(!d.join("one.ply").exists(), "a frame was written before the refusal");
    let mut live_seq = seq_info.clone();
    live_seq.frame_count = 0;
    let mut live = container::ztm::ZtmMuxer::new(Vec::new(), &live_seq, false).unwrap();
    for f in &frames {
        live.write_frame(f.index, f.parts.as_ref().unwrap()).unwrap();
    }
    live.finish().unwrap();
    let (ok, log) = common::ztmesh_with_stdin(&["decode", "-", "-o", &p("one.ply")], &live.into_inner());
    assert!(!ok && log.contains("more than one frame") && log.contains("pattern"), "{log}");
    assert!(d.join("one.ply").exists(), "the live stream's first frame is written");
    let (ok, log) = common::ztmesh_with_stdin(&["decode", "-", "-o", &p("g.ply")], b"garbage");
    assert!(!ok && log.contains("standard input") && log.contains("signature"), "{log}");
    let (ok, log) = common::ztmesh_with_stdin(&["decode", "-", "-o", &p("lv_%d.ply"), "--level", "3"], &bytes);
    assert!(!ok && log.contains("--level 3") && log.contains("2 subdivision levels"), "{log}");
    assert!(!d.join("lv_0.ply").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// `info -` reads the stream from standard input: the same report as `info FILE`, text and
/// JSON, and input that is not a stream is named as standard input.
#[test]
fn info_reads_standard_input() {
    let d = blob_stream("cli_info_stdin", 2);
    let s = d.join("s.ztm");
    let bytes = std::fs::read(&s).unwrap();
    for extra in [&[][..], &["--json"][..], &["--frame", "1"][..]] {
        let file_args = [&["info", s.to_str().unwrap()][..], extra].concat();
        let (ok, want) = ztmesh(&file_args);
        assert!(ok, "{want}");
        let (ok, got, log) = common::ztmesh_piped(&[&["info", "-"][..], extra].concat(), &bytes);
        assert!(ok, "{log}");
        assert_eq!(String::from_utf8(got).unwrap(), want, "{extra:?}");
    }
    let (ok, log) = common::ztmesh_with_stdin(&["info", "-"], b"garbage");
    assert!(!ok && log.contains("standard input") && log.contains("signature"), "{log}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `truncate -` cuts a `.ztm` stream from standard input frame by frame as it arrives, and `-o -`
/// writes standard output: a file cut to a file, to standard output, and standard input cut to
/// a file give the same bytes; standard input to standard output gives the same frames without
/// the trailing index (a live stream may never end), and frame 0 comes out before the rest of
/// the input is sent.
#[test]
fn truncate_reads_standard_input_and_writes_standard_output() {
    use std::io::{Read, Write};
    use std::process::{Command, Stdio};
    use ztmesh::container;
    let d = blob_stream("cli_truncate_pipe", 3);
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    let input = std::fs::read(p("s.ztm")).unwrap();
    let (ok, log) = ztmesh(&["truncate", &p("s.ztm"), "-o", &p("t.ztm"), "--passes", "2"]);
    assert!(ok, "{log}");
    let want = std::fs::read(p("t.ztm")).unwrap();
    let (ok, out, log) = common::ztmesh_piped(&["truncate", &p("s.ztm"), "-o", "-", "--passes", "2"], &[]);
    assert!(ok && out == want, "file to standard output: {log}");
    let (ok, _, log) = common::ztmesh_piped(&["truncate", "-", "-o", &p("u.ztm"), "--passes", "2"], &input);
    assert!(ok && log.contains("frame 2: 2 of"), "{log}");
    assert!(std::fs::read(p("u.ztm")).unwrap() == want, "standard input to a file");
    assert!(!d.join("u.ztm.partial").exists());
    let (ok, out, log) = common::ztmesh_piped(&["truncate", "-", "-o", "-", "--passes", "2"], &input);
    assert!(ok && log.contains("standard output: 3 frames"), "{log}");
    let frames = |b: Vec<u8>| container::read_all(b).unwrap().1;
    assert_eq!(frames(out.clone()), frames(want.clone()));
    assert!(out.len() < want.len() && want.starts_with(&out), "the same stream, less the index");
    // Frames whose header and base alone are over a byte budget are named, as for a file.
    let (ok, _, log) = common::ztmesh_piped(&["truncate", "-", "-o", "-", "--bytes-per-frame", "10"], &input);
    assert!(
        ok && log.contains("3 of 3 frames are over the 10-byte budget") && log.contains("(frames 0, 1, 2)"),
        "{log}"
    );
    // Frame 0 is written while the rest of the input is still to come.
    let (_, all, _) = container::read_all(input.clone()).unwrap();
    // Where frame 0's chunks end: the stream's first bytes are its signature, sequence header
    // and frame 0, as a muxer writes them.
    let head = {
        let seq = container::read_all(input.clone()).unwrap().0.unwrap();
        let mut m = container::ztm::ZtmMuxer::new(Vec::new(), &seq, false).unwrap();
        container::Muxer::write_frame_noted(&mut m, all[0].index, all[0].parts.as_ref().unwrap(), all[0].rate.as_ref())
            .unwrap();
        m.into_inner()
    };
    let first_end = head.len();
    assert!(input.starts_with(&head));
    let mut child = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["truncate", "-", "-o", "-", "--passes", "1"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let got = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let sink = got.clone();
    let reader = std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = stdout.read(&mut buf) {
            if n == 0 {
                break;
            }
            sink.lock().unwrap().extend_from_slice(&buf[..n]);
        }
    });
    stdin.write_all(&input[..first_end]).unwrap();
    stdin.flush().unwrap();
    let t = std::time::Instant::now();
    let one_frame = || container::read_all(got.lock().unwrap().clone()).is_ok_and(|r| r.1.len() == 1);
    while !one_frame() && t.elapsed() < std::time::Duration::from_secs(60) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(one_frame(), "frame 0 was not written while the input was still open");
    stdin.write_all(&input[first_end..]).unwrap();
    drop(stdin);
    assert!(child.wait().unwrap().success());
    reader.join().unwrap();
    assert_eq!(frames(got.lock().unwrap().clone()).len(), 3);
    // GLB cannot be written as frames arrive; input that is not a .ztm stream is named as
    // standard input, and leaves no output behind.
    let (ok, _, log) = common::ztmesh_piped(&["truncate", "-", "-o", &p("x.glb"), "--passes", "1"], &input);
    assert!(!ok && log.contains("GLB"), "{log}");
    let (ok, _, log) = common::ztmesh_piped(&["truncate", "-", "-o", &p("g.ztm"), "--passes", "1"], b"garbage");
    assert!(!ok && log.contains("standard input") && log.contains("signature"), "{log}");
    assert!(!d.join("g.ztm").exists() && !d.join("g.ztm.partial").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// `verify -` checks a `.ztm` stream on standard input frame by frame as it arrives (a relay's
/// live stream can be watched): the first frame's line comes out while the rest has not been
/// sent, and damage fails the command as `verify FILE` does.
#[test]
fn verify_from_standard_input_reports_each_frame_as_it_arrives() {
    use std::io::{BufRead, Write};
    use std::process::{Command, Stdio};
    let d = blob_stream("cli_verify_stdin", 3);
    let bytes = std::fs::read(d.join("s.ztm")).unwrap();
    let lay = ztmesh::container::ztm::chunk_layout(&bytes);
    let first_end = lay.iter().find(|c| c.kind == ztmesh::container::chunk::ChunkType::FrameEnd).unwrap().end;
    let mut child = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["verify", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines() {
            let _ = tx.send(line.unwrap());
        }
    });
    stdin.write_all(&bytes[..first_end]).unwrap();
    stdin.flush().unwrap();
    let line = rx.recv_timeout(std::time::Duration::from_secs(60)).expect("no line while the stream was open");
    assert!(line.starts_with("frame 0: decodes"), "{line}");
    stdin.write_all(&bytes[first_end..]).unwrap();
    drop(stdin);
    assert!(child.wait().unwrap().success());
    reader.join().unwrap();
    let rest: Vec<String> = rx.try_iter().collect();
    assert_eq!(rest.last().map(String::as_str), Some("3 frames, 0 with damage, 0 stream issues"), "{rest:?}");
    // A flipped bit in the last frame's chunks: reported, and the command fails.
    let mut bad = bytes.clone();
    let at = lay[lay.len() - 3].end - 6;
    bad[at] ^= 0x10;
    let (ok, log) = common::ztmesh_with_stdin(&["verify", "-"], &bad);
    assert!(!ok && log.contains("3 frames, 1 with damage"), "{log}");
    let _ = std::fs::remove_dir_all(&d);
}
