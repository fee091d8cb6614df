//! `ztmesh info`: a stream's sequence header, its frames, and one frame's passes.

use super::decode::frames_of;
use clap::Args;
use std::path::{Path, PathBuf};
use ztmesh::codec::info;
use ztmesh::container::truncate;
use ztmesh::{DecodeOptions, Result, decode_frame};

/// `ztmesh info`'s arguments.
#[derive(Args)]
pub struct InfoArgs {
    /// A .ztm or GLB stream, or a bare frame; `-` reads one from standard input (at most
    /// 1 GiB, as the whole stream is read first).
    input: PathBuf,
    /// The frame whose passes to detail (default: the first); one the stream does not
    /// hold is an error.
    #[arg(long)]
    frame: Option<u32>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs `info`.
pub fn run(a: InfoArgs) -> Result<()> {
    let InfoArgs { input, frame, json } = a;
    let (seq, frames, stream_issues) = match input == Path::new("-") {
        true => super::decode::frames_in(super::read_stdin()?, "standard input")?,
        false => frames_of(&input)?,
    };
    let input = if input == Path::new("-") { PathBuf::from("standard input") } else { input };
    let list: Vec<serde_json::Value> = frames
        .iter()
        .map(|f| {
            let bytes = f.parts.as_ref().map_or(0, |p| truncate::frame_bytes(f.index, p, p.passes.len()));
            serde_json::json!({"frame": f.index, "passes": f.parts.as_ref().map(|p| p.passes.len()),
                    "declared_passes": f.declared_passes, "bytes": bytes, "issues": f.issues,
                    "rate_control": f.rate.as_ref().map(ztmesh::eval::rate_json)})
        })
        .collect();
    // A stream with no frame still lists what it has, unless a frame was asked for.
    let chosen = match (frame, frames.is_empty()) {
        (None, true) => None,
        _ => Some(super::decode::pick_frame(&frames, frame, &input.display().to_string())?),
    };
    let frame = chosen.map_or(0, |f| f.index);
    // The chosen frame's pass detail; where it has none (its base mesh lost, or a unit
    // that does not decode), why, so that the listing above still comes out.
    let (detail, no_detail) = match chosen.map(|f| f.bitstream()) {
        Some(Some(b)) => match decode_frame(&b, &DecodeOptions::default()) {
            Ok(d) => (Some(info::describe(&d, b.len())), None),
            Err(e) => (None, Some(format!("frame {frame} does not decode: {e}"))),
        },
        Some(None) => (None, Some(format!("frame {frame} cannot be decoded (see its issues)"))),
        None => (None, None),
    };
    // The stream's rate: what a viewer's link must carry, and what `truncate --kbps` and a
    // relay client's `?kbps=` budget compare with (their per-frame budget is
    // kbps · 1000 / 8 / fps bytes, so the mean here is in the same container bytes).
    let total: u64 = list.iter().filter_map(|f| f["bytes"].as_u64()).sum();
    let mean = if frames.is_empty() { 0.0 } else { total as f64 / frames.len() as f64 };
    let fps = seq.as_ref().and_then(|s| s.frame_rate());
    let rate = serde_json::json!({"bytes": total, "bytes_per_frame": mean, "fps": fps,
        "kbps": fps.map(|f| mean * 8.0 * f / 1000.0)});
    let v = serde_json::json!({
        "rate": rate,
        "sequence": seq.as_ref().map(|s| serde_json::json!({"frame_count": s.frame_count, "fps": [s.fps_num, s.fps_den],
            "profile": s.profile, "levels": s.levels, "bitdepth": s.bitdepth, "frame_mode": s.frame_mode, "qp": s.qp})),
        "frames": list,
        "stream_issues": stream_issues,
        "frame_detail": detail,
        "frame_detail_missing": no_detail,
    });
    if json {
        out!("{}", serde_json::to_string_pretty(&v).expect("json"));
    } else {
        print_info(&v);
    }
    Ok(())
}

fn print_info(v: &serde_json::Value) {
    if let Some(seq) = v["sequence"].as_object() {
        out!("sequence: {}", serde_json::Value::Object(seq.clone()));
    }
    let frames = v["frames"].as_array().cloned().unwrap_or_default();
    let rate = &v["rate"];
    let per_frame = rate["bytes_per_frame"].as_f64().unwrap_or(0.0);
    let at = match (rate["kbps"].as_f64(), rate["fps"].as_f64()) {
        (Some(kbps), Some(fps)) => format!("{kbps:.1} kbit/s at {fps} frames/s"),
        _ => "no frame rate recorded".to_string(),
    };
    out!("{} frames, {} bytes of frame data ({per_frame:.0} a frame), {at}", frames.len(), rate["bytes"]);
    out!("{:>6} {:>7} {:>9} {:>9}", "frame", "passes", "declared", "bytes");
    for f in &frames {
        let s = |k: &str| f[k].to_string();
        out!("{:>6} {:>7} {:>9} {:>9}", s("frame"), s("passes"), s("declared_passes"), s("bytes"));
        for i in f["issues"].as_array().into_iter().flatten() {
            out!("       {}", i.as_str().unwrap_or("?"));
        }
        if let Some(r) = f["rate_control"].as_object() {
            let g = |k: &str| r.get(k).cloned().unwrap_or_default();
            let relative = g("relative").as_f64().unwrap_or(0.0);
            out!(
                "       rate control: {} target {}, achieved {} ({:+.2}%), {} at QP {} with {} passes",
                g("target").as_str().unwrap_or("?"),
                g("value"),
                g("achieved"),
                100.0 * relative,
                if g("met").as_bool() == Some(true) { "met" } else { "missed" },
                g("qp"),
                g("passes")
            );
        }
    }
    for i in v["stream_issues"].as_array().into_iter().flatten() {
        out!("stream: {}", i.as_str().unwrap_or("?"));
    }
    if !v["frame_detail"].is_null() {
        out!();
        print_frame(&v["frame_detail"]);
    } else if let Some(why) = v["frame_detail_missing"].as_str() {
        out!();
        out!("no pass detail: {why}");
    }
}

fn print_frame(v: &serde_json::Value) {
    // serde_json's Display ignores width, so render each value to a string first.
    let s = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    out!(
        "ztmesh frame: {} bytes, profile {}, levels {}, bitdepth {}, frame {}, update weight {}",
        s(&v["bytes"]),
        s(&v["profile"]),
        s(&v["levels"]),
        s(&v["bitdepth"]),
        s(&v["frame"]),
        s(&v["update_weight"])
    );
    out!(
        "base mesh: {} vertices, {} faces ({}, {} bytes); subdivided: {} vertices, {} faces",
        s(&v["base_vertices"]),
        s(&v["base_faces"]),
        s(&v["base_coding"]),
        s(&v["base_bytes"]),
        s(&v["subdivided_vertices"]),
        s(&v["subdivided_faces"])
    );
    for c in v["components"].as_array().into_iter().flatten() {
        out!(
            "component {}: qp {}, LoD 0 {}, T0 {}, first pass {}, delay {}",
            s(&c["name"]),
            s(&c["qp"]),
            s(&c["lod0"]),
            s(&c["t0"]),
            s(&c["first_pass"]),
            s(&c["delay"])
        );
    }
    let mut tail = if v["truncated_bytes"].as_u64().unwrap_or(0) > 0 { " (incomplete final pass ignored)" } else { "" };
    if v["last_pass_partial"].as_bool().unwrap_or(false) {
        tail = " (the last one partial: a sub-pass cut)";
    }
    out!("passes: {} of {}{tail}", s(&v["passes_present"]), s(&v["passes_total"]));
    out!(
        "{:>4} {:>4} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>5}",
        "pass",
        "comp",
        "bytes",
        "lod0",
        "POS",
        "NEG",
        "ZTR",
        "IZ",
        "refine",
        "RLGR"
    );
    for p in v["passes"].as_array().into_iter().flatten() {
        for c in p["components"].as_array().into_iter().flatten() {
            let rlgr = if c["rlgr"].as_bool().unwrap_or(false) { "yes" } else { "no" };
            out!(
                "{:>4} {:>4} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>5}",
                s(&p["pass"]),
                s(&c["component"]),
                s(&c["bytes"]),
                s(&c["lod0_bytes"]),
                s(&c["pos"]),
                s(&c["neg"]),
                s(&c["ztr"]),
                s(&c["iz"]),
                s(&c["refinement_bits"]),
                rlgr
            );
        }
    }
}
