//! `ztmesh eval`, `plot` and `render`: the figures must agree with an independent encode,
//! and the files must be what other tools read.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use ztmesh::bitstream::FrameParts;
use ztmesh::container::ztm::ZtmMuxer;
use ztmesh::eval::{self, EvalConfig, RatePoint, plot, rate_points};
use ztmesh::mesh::{self, synth};
use ztmesh::metrics::{self, MetricsConfig, Sampling};
use ztmesh::{DecodeOptions, decode_frame, encode_frame};

fn frames_dir(tag: &str, n: u32) -> (PathBuf, Vec<PathBuf>) {
    let d = common::fresh_dir(&format!("eval-{tag}"));
    std::fs::create_dir_all(d.join("in")).unwrap();
    let files: Vec<PathBuf> = (0..n)
        .map(|i| {
            let p = d.join(format!("in/blob_{i:03}.ply"));
            mesh::save(&synth::remeshed_blob(3, i), &p).unwrap();
            p
        })
        .collect();
    (d, files)
}

fn small_metrics() -> MetricsConfig {
    MetricsConfig { sampling: Sampling::Grid(256), ..MetricsConfig::default() }
}

#[test]
fn rows_match_an_independent_encode() {
    let (_d, files) = frames_dir("rows", 3);
    let mut points = rate_points::preset("quick", "").unwrap();
    // A name a plain comma split would cut, which rd.csv must quote.
    points[1].name = "q2, \"high\"".to_string();
    let mut cfg = EvalConfig::new(points.clone());
    cfg.metrics = small_metrics();
    let mut seen = 0;
    let report = eval::run(&files, &cfg, &mut |p| {
        seen += 1;
        assert_eq!(p.done, seen);
        assert_eq!(p.jobs, 6);
    })
    .unwrap();
    assert_eq!(seen, 6);
    for (r, rp) in points.iter().enumerate() {
        let rows: Vec<&eval::Row> = report.rows.iter().filter(|row| row.rate_point == rp.name).collect();
        assert!(rows.len() >= 2, "{}: {} rows", rp.name, rows.len());
        // Passes 1..=P, only the last one flagged, bits growing, quality growing overall.
        for (k, row) in rows.iter().enumerate() {
            assert_eq!(row.pass, k + 1);
            assert_eq!(row.last, k + 1 == rows.len());
            assert_eq!(row.frames, 3);
            assert_eq!(row.total_bits, row.base_bits + row.displacement_bits + row.container_bits);
            if k > 0 {
                assert!(row.total_bits > rows[k - 1].total_bits);
                assert_eq!(row.base_bits, rows[0].base_bits);
            }
        }
        assert!(rows.last().unwrap().d1_psnr > rows[0].d1_psnr + 1.0);
        // The lossless row against an encode done here: same container bits, same PSNR.
        let ecfg = rp.config(&cfg.encoder);
        let (mut bits, mut base, mut d1) = (0u64, 0u64, 0.0);
        for (f, path) in files.iter().enumerate() {
            let input = mesh::load(path).unwrap();
            let enc = encode_frame(&input, &ecfg).unwrap();
            let parts = FrameParts::split(&enc.bytes).unwrap();
            let mut chunks = Vec::new();
            ZtmMuxer::<Vec<u8>>::frame_chunks(f as u32, &parts, &mut chunks);
            bits += chunks.len() as u64 * 8;
            base += parts.base.len() as u64 * 8;
            let dec = decode_frame(&enc.bytes, &DecodeOptions::default()).unwrap();
            assert_eq!(dec.mesh, enc.reconstruction());
            d1 += metrics::compare(&input, &dec.mesh, &cfg.metrics).expect("metrics").d1_psnr / 3.0;
        }
        let last = rows.last().unwrap();
        assert_eq!((last.total_bits, last.base_bits), (bits, base), "{}", rp.name);
        assert!((last.d1_psnr - d1).abs() < 1e-9, "{} vs {d1}", last.d1_psnr);
        assert_eq!(report.results.iter().filter(|f| f.rate_point == r).count(), 3);
    }
    // The CSV reads back through bdrate (last rows only) and the plot reader (every row).
    let csv = report.to_csv();
    let curve = ztmesh::metrics::bdrate::read_curve(&csv).unwrap();
    assert_eq!(curve.rate.len(), points.len());
    let (col, curves) = plot::curves_from_csv(&csv, "ztmesh", None, false).unwrap();
    assert_eq!(col, "kbps");
    assert_eq!(curves.len(), points.len());
    assert_eq!(curves.iter().map(|c| c.points.len()).sum::<usize>(), report.rows.len());
    assert!(
        curves.iter().any(|c| c.label == "ztmesh q2, \"high\""),
        "{:?}",
        curves.iter().map(|c| &c.label).collect::<Vec<_>>()
    );
    let json = report.to_json(&cfg.metrics);
    assert_eq!(json["rows"].as_array().unwrap().len(), report.rows.len());
    assert_eq!(json["per_frame"].as_array().unwrap().len(), 6);
}

#[test]
fn failures_name_the_frame_and_rate_point() {
    let (d, mut files) = frames_dir("fail", 2);
    let bad = d.join("in/broken.ply");
    std::fs::write(&bad, b"ply\nformat ascii 1.0\nelement vertex 3\n").unwrap();
    files.push(bad);
    let cfg = EvalConfig { metrics: small_metrics(), ..EvalConfig::new(rate_points::preset("quick", "").unwrap()) };
    let err = eval::run(&files, &cfg, &mut |_| {}).unwrap_err();
    // A malformed frame is a format error, not an invalid configuration (it used to read so).
    let cause = std::error::Error::source(&err).and_then(|s| s.downcast_ref::<ztmesh::Error>());
    assert!(matches!(cause, Some(ztmesh::Error::Format { .. })), "{err:?}");
    let err = err.to_string();
    assert!(err.contains("broken.ply") && err.contains("rate point q"), "{err}");
    assert!(!err.contains("invalid configuration"), "{err}");
    let bad_point = RatePoint { levels: 9, ..rate_points::preset("quick", "").unwrap()[0].clone() };
    let err = eval::run(&files[..1], &EvalConfig::new(vec![bad_point]), &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("levels"), "{err}");
    assert!(eval::run(&[], &cfg, &mut |_| {}).is_err());
}

fn ztmesh(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ztmesh")).args(args).output().expect("run ztmesh");
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

fn png_size(path: &Path) -> (u32, u32) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let r = dec.read_info().unwrap();
    let info = r.info();
    (info.width, info.height)
}

/// The text content of every `<text>` element.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim().to_string()))
        .collect()
}

#[test]
fn cli_eval_plot_bdrate_render() {
    let (d, _) = frames_dir("cli", 2);
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    std::fs::write(p("points.csv"), "name,qp,base_ratio,levels,bitdepth\nlo,30,0.1,2,12\nhi,18,0.1,2,12\n").unwrap();
    let (ok, log) = ztmesh(&["eval", &p("in"), "--rate-points", &p("points.csv"), "-o", &p("out"), "--grid", "256"]);
    assert!(ok, "{log}");
    assert!(log.contains("eval: [4/4]"), "plain progress lines off a terminal: {log}");
    for f in ["rd.csv", "rd.json", "rd.svg", "rd.png"] {
        assert!(d.join("out").join(f).is_file(), "{f} missing: {log}");
    }
    assert_eq!(png_size(&d.join("out/rd.png")), (1200, 520));
    let svg = std::fs::read_to_string(d.join("out/rd.svg")).unwrap();
    let texts = svg_texts(&svg);
    assert!(texts.contains(&"lo".to_string()) && texts.contains(&"hi".to_string()), "legend: {texts:?}");
    // A curve against itself: 0% BD-rate.
    let (ok, log) = ztmesh(&["bdrate", &p("out/rd.csv"), &p("out/rd.csv")]);
    assert!(ok && log.contains("d1_psnr: BD-rate +0.00%"), "{log}");
    // plot with a comparison curve overlaid.
    std::fs::write(p("other.csv"), "kbps,d1_psnr\n1,40\n2,50\n").unwrap();
    let (ok, log) = ztmesh(&["plot", &p("out/rd.csv"), &format!("anchor={}", p("other.csv")), "-o", &p("cmp.svg")]);
    assert!(ok, "{log}");
    assert!(svg_texts(&std::fs::read_to_string(p("cmp.svg")).unwrap()).contains(&"anchor".to_string()));
    // The name decides the format: .svg or .png (any case); another is refused and nothing is
    // written (an SVG went into `cmp.jpg` before).
    let (ok, log) = ztmesh(&["plot", &p("out/rd.csv"), "-o", &p("cmp.jpg")]);
    assert!(!ok && log.contains("give a .svg or a .png") && !d.join("cmp.jpg").exists(), "{log}");
    let (ok, log) = ztmesh(&["plot", &p("out/rd.csv"), "-o", &p("cmp.PNG")]);
    assert!(ok && std::fs::read(p("cmp.PNG")).unwrap().starts_with(b"\x89PNG"), "{log}");
    let (ok, log) = ztmesh(&["eval", &p("in"), "--rate-points", "nonsense", "-o", &p("x")]);
    assert!(!ok && log.contains("not a preset"), "{log}");

    // render: one PNG per pass count and the sheet, all with the same camera.
    let (ok, log) = ztmesh(&["encode", &p("in"), "-o", &p("s.ztm"), "--levels", "2", "--qp", "20"]);
    assert!(ok, "{log}");
    // Frame 1 of s.ztm rendered into `dir` at 80 × 60, with `extra` flags.
    let render = |dir: &str, extra: &[&str]| {
        let (s, r) = (p("s.ztm"), p(dir));
        let mut args = vec!["render", &s, "--frame", "1", "-o", &r, "--width", "80", "--height", "60"];
        args.extend_from_slice(extra);
        ztmesh(&args)
    };
    let (ok, log) = render("r", &["--passes", "1,3"]);
    assert!(ok, "{log}");
    assert_eq!(png_size(&d.join("r/pass_1.png")), (80, 60));
    assert_eq!(png_size(&d.join("r/pass_3.png")), (80, 60));
    assert_eq!(png_size(&d.join("r/contact_sheet.png")), (8 + 2 * 88, 60 + 34 + 8));
    assert_ne!(std::fs::read(d.join("r/pass_1.png")).unwrap(), std::fs::read(d.join("r/pass_3.png")).unwrap());
    let (ok, log) = ztmesh(&["render", &p("s.ztm"), "--frame", "7", "-o", &p("r")]);
    assert!(!ok && log.contains("no frame 7"), "{log}");
    // A count past the frame's passes renders them all, named by what it shows, once.
    let total = ztmesh::container::read_all(std::fs::read(p("s.ztm")).unwrap()).unwrap().1[1]
        .parts
        .as_ref()
        .unwrap()
        .passes
        .len();
    let many = (total + 5).to_string();
    let (ok, log) = render("r2", &["--passes", &format!("{many},{total}")]);
    assert!(ok && log.contains(&format!("--passes {many}: the frame has {total} passes")), "{log}");
    assert!(
        d.join(format!("r2/pass_{total}.png")).exists() && !d.join(format!("r2/pass_{many}.png")).exists(),
        "{log}"
    );
    assert!(log.contains("1 renders side by side"), "{log}");
    // Image sides out of 1..=4096 are refused by name (100000 used to be a multi-gigabyte
    // allocation, and a side near 2^32 an overflow).
    for (cmd, flag, v) in [("render", "--width", "100000"), ("render", "--height", "0"), ("plot", "--width", "5000")] {
        let target = if cmd == "render" { p("s.ztm") } else { p("out/rd.csv") };
        let (ok, log) = ztmesh(&[cmd, &target, "-o", &p("big.png"), flag, v]);
        assert!(!ok && log.contains(flag) && log.contains("1..=4096"), "{cmd} {flag} {v}: {log}");
    }
}
