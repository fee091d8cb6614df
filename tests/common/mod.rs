//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;
use ztmesh::{Mesh, mesh};

/// `../shared/data` beside the repository, if present. CI always has it: under `CI=true` a
/// missing folder fails the test instead of skipping it.
pub fn shared_data() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if p.is_dir() {
        return Some(p);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true but {} is missing: the shared-data tests must run in CI", p.display());
    }
    eprintln!("skipping: {} is absent", p.display());
    None
}

/// An empty scratch directory for one test, `ztmesh-TAG-PID` under the system's temp dir (any
/// leftover from an earlier run is removed first).
pub fn fresh_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ztmesh-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// `../shared/anchors/vdmc-tm-v4`, under the same rule as [`shared_data`].
pub fn anchors() -> Option<PathBuf> {
    shared_data().map(|d| d.join("../anchors/vdmc-tm-v4"))
}

/// [`ztmesh`] with `input` on its standard input, written from a second thread so that a
/// child busy writing its output never waits on us (an input it stops reading is fine).
#[cfg(feature = "cli")]
pub fn ztmesh_with_stdin(args: &[&str], input: &[u8]) -> (bool, String) {
    let (ok, out, err) = ztmesh_piped(args, input);
    (ok, format!("{}{err}", String::from_utf8_lossy(&out)))
}

/// [`ztmesh_with_stdin`], with standard output as bytes apart from the standard error text.
#[cfg(feature = "cli")]
pub fn ztmesh_piped(args: &[&str], input: &[u8]) -> (bool, Vec<u8>, String) {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut c = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run ztmesh");
    let mut stdin = c.stdin.take().expect("piped stdin");
    let input = input.to_vec();
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(&input);
    });
    let out = c.wait_with_output().expect("run ztmesh");
    writer.join().expect("stdin writer");
    (out.status.success(), out.stdout, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Runs the `ztmesh` binary: (exit status success, stdout then stderr). The binary is built with
/// the `cli` feature (a default one); the suites that call this require it in Cargo.toml.
#[cfg(feature = "cli")]
pub fn ztmesh(args: &[&str]) -> (bool, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ztmesh")).args(args).output().expect("run ztmesh");
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

pub fn load(rel: &str) -> Option<Mesh> {
    let p = shared_data()?.join(rel);
    Some(mesh::load(&p).unwrap_or_else(|e| panic!("{e}")))
}

/// Mean squared distance between corresponding vertices of two meshes with equal vertex counts.
pub fn mse(a: &Mesh, b: &Mesh) -> f64 {
    assert_eq!(a.positions.len(), b.positions.len());
    a.positions.iter().zip(&b.positions).map(|(p, q)| (*p - *q).length_squared()).sum::<f64>()
        / a.positions.len() as f64
}

pub const BASKETBALL: &str = "dynamic/basketball_player/basketball_player_fr0011.ply";
pub const MITCH: &str = "dynamic/mitch/mitch_fr0002.ply";
pub const BUNNY_CLOSED: &str = "static/bunny_3k.ply";
pub const BUNNY_HOLES: &str = "static/stanford_bunny_36k.ply";
pub const RANGEMAP: &str = "static/face_rangemap_86k.ply";
