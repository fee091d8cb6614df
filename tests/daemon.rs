//! `ztmesh serve` end to end on loopback: the frames of basketball_player and mitch with
//! malformed files mixed in, a file written slowly, two relay clients (1 pass and all passes),
//! SIGTERM at the end and SIGTERM mid-stream.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use ztmesh::container;

struct Daemon {
    child: Child,
    addr: String,
    /// TCP ingest's address, as the daemon reported it (`--tcp 127.0.0.1:0` lets it choose).
    ingest: Option<std::net::SocketAddr>,
    stderr: std::sync::Arc<std::sync::Mutex<String>>,
}

fn start(watch: &Path, out: &Path, extra: &[&str]) -> Daemon {
    launch(Command::new(env!("CARGO_BIN_EXE_ztmesh")).args(serve_args(watch, out, extra)))
}

/// [`start`] under a shell's `ulimit -n nofile`: the daemon with few file descriptors.
fn start_with_fd_limit(watch: &Path, out: &Path, extra: &[&str], nofile: u32) -> Daemon {
    let script = format!("ulimit -n {nofile} && exec \"$0\" \"$@\"");
    launch(Command::new("sh").args(["-c", &script, env!("CARGO_BIN_EXE_ztmesh")]).args(serve_args(watch, out, extra)))
}

/// The daemon's flags: the tests' defaults (4 frames a segment unless `extra` says), then `extra`.
fn serve_args(watch: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = ["serve", "--watch", watch.to_str().unwrap(), "--out", out.to_str().unwrap()]
        .into_iter()
        .chain(["--listen", "127.0.0.1:0", "--levels", "2", "--settle-ms", "150"])
        .map(String::from)
        .collect();
    if !extra.contains(&"--segment-frames") {
        args.extend(["--segment-frames".to_string(), "4".to_string()]);
    }
    args.extend(extra.iter().map(|a| a.to_string()));
    args
}

/// Spawns the daemon and reads its startup lines: the relay's address, then TCP ingest's when
/// it has `--tcp`.
fn launch(cmd: &mut Command) -> Daemon {
    let tcp = cmd.get_args().any(|a| a == "--tcp");
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("start ztmesh serve");
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let addr = line.trim().rsplit("http://").next().unwrap().to_string();
    let ingest = tcp.then(|| {
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        let a = line.trim().strip_prefix("ztmesh serve: TCP ingest on ").unwrap_or_else(|| panic!("{line:?}"));
        a.parse().unwrap()
    });
    let stderr = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let (mut e, log) = (child.stderr.take().unwrap(), stderr.clone());
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = e.read(&mut buf) {
            if n == 0 {
                break;
            }
            log.lock().unwrap().push_str(&String::from_utf8_lossy(&buf[..n]));
        }
    });
    Daemon { child, addr, ingest, stderr }
}

/// A plain HTTP/1.1 GET; returns the de-chunked body (reads until the server closes).
fn http_get(addr: &str, path: &str) -> Vec<u8> {
    let (_, head, body) = http_raw(addr, path, "");
    if !head.contains("transfer-encoding: chunked") {
        return body;
    }
    let mut out = Vec::new();
    let mut pos = 0;
    while let Some(eol) = body[pos..].windows(2).position(|w| w == b"\r\n") {
        let n = usize::from_str_radix(std::str::from_utf8(&body[pos..pos + eol]).unwrap().trim(), 16).unwrap_or(0);
        pos += eol + 2;
        if n == 0 || pos + n > body.len() {
            break;
        }
        out.extend_from_slice(&body[pos..pos + n]);
        pos += n + 2;
    }
    out
}

/// A raw HTTP/1.1 GET with extra header lines: (status code, lower-cased headers, body as
/// sent, chunked or not).
fn http_raw(addr: &str, path: &str, extra: &str) -> (u16, String, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\n{extra}Connection: close\r\n\r\n").unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").expect("headers") + 4;
    let head = String::from_utf8_lossy(&raw[..split]).to_lowercase();
    let status = head.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (status, head, raw[split..].to_vec())
}

fn metric(addr: &str, name: &str) -> u64 {
    let text = String::from_utf8(http_get(addr, "/metrics")).unwrap();
    text.lines().find_map(|l| l.strip_prefix(&format!("ztmesh_{name} "))).and_then(|v| v.parse().ok()).unwrap_or(0)
}

fn wait_for(what: &str, timeout: Duration, mut f: impl FnMut() -> bool) {
    let t = Instant::now();
    while !f() {
        assert!(t.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn sigterm(d: &mut Daemon) {
    let ok = Command::new("kill").args(["-TERM", &d.child.id().to_string()]).status().unwrap().success();
    assert!(ok);
    let status = wait_exit(&mut d.child, "daemon did not exit after SIGTERM");
    assert!(status.success(), "the daemon exits 0 after SIGTERM: {status}\n{}", d.stderr.lock().unwrap());
}

/// The child's exit status, waiting up to 60 s; `timed_out` is the failure message.
fn wait_exit(child: &mut Child, timed_out: &str) -> std::process::ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        assert!(t.elapsed() < Duration::from_secs(60), "{timed_out}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Asserts that the daemon closes `s` (end of stream or a reset) within `within`.
fn assert_closed_by_daemon(s: &TcpStream, within: Duration, what: &str) {
    let t = Instant::now();
    s.set_read_timeout(Some(within)).unwrap();
    match (&*s).read(&mut [0u8; 1]) {
        Ok(0) => {}
        Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => {}
        r => panic!("{what}: {r:?} after {:?}", t.elapsed()),
    }
}

/// Every frame in the closed segments, in order, as (index, passes).
fn segment_frames(out: &Path) -> Vec<(u32, usize)> {
    // Everything in the output directory but the ingest journal.
    let mut names: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap() != ztmesh::daemon::journal::JOURNAL_NAME)
        .collect();
    names.sort();
    assert!(names.iter().all(|p| !p.to_str().unwrap().ends_with(".partial")), "no partial segment left: {names:?}");
    let mut frames = Vec::new();
    for p in names {
        let (_, fs, issues) = container::read_all(std::fs::read(&p).unwrap()).unwrap();
        assert!(issues.is_empty(), "{}: {issues:?}", p.display());
        for f in fs {
            let dec = ztmesh::codec::sequence::decode_demuxed(&f, &Default::default()).unwrap().expect("decodes");
            assert_eq!(dec.passes, dec.total_passes);
            frames.push((f.index, dec.passes as usize));
        }
    }
    frames
}

fn frames_of(root: &Path, seq: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root.join("dynamic").join(seq))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ply"))
        .collect();
    v.sort();
    v
}

fn dirs(tag: &str) -> (PathBuf, PathBuf) {
    let d = common::fresh_dir(&format!("daemon-{tag}"));
    std::fs::create_dir_all(d.join("watch")).unwrap();
    (d.join("watch"), d.join("out"))
}

#[test]
fn serve_codes_every_good_frame_reports_bad_ones_and_relays_budgets() {
    let Some(root) = common::shared_data() else { return };
    let (watch, out) = dirs("full");
    let mut d = start(&watch, &out, &[]);
    let addr = d.addr.clone();
    let (a1, a2) = (addr.clone(), addr.clone());
    let one = std::thread::spawn(move || http_get(&a1, "/live?passes=1"));
    let all = std::thread::spawn(move || http_get(&a2, "/live?passes=all"));
    wait_for("two relay clients", Duration::from_secs(10), || metric(&addr, "relay_clients") == 2);

    let good: Vec<PathBuf> =
        frames_of(&root, "basketball_player").into_iter().chain(frames_of(&root, "mitch")).collect();
    let truncated = std::fs::read(&good[0]).unwrap();
    let bad: Vec<(&str, Vec<u8>)> = vec![
        ("truncated", truncated[..truncated.len() / 2].to_vec()),
        ("garbage", b"\x00\x17 this is not a mesh \xff\xfe".to_vec()),
        ("empty", Vec::new()),
        ("nan", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\nnan 1 0\n0 1 0\n3 0 1 2\n".to_vec()),
    ];
    let mut n = 0;
    let mut expected_bad = Vec::new();
    for (i, src) in good.iter().enumerate() {
        if i % 5 == 2 && !bad.is_empty() && expected_bad.len() < bad.len() {
            let (kind, bytes) = &bad[expected_bad.len()];
            let name = format!("bad_{kind}_{n:04}.ply");
            std::fs::write(watch.join(&name), bytes).unwrap();
            expected_bad.push(name);
            n += 1;
        }
        let name = format!("frame_{n:04}.ply");
        if i == 7 {
            // Written slowly, in pieces: it must not be taken half-written.
            let bytes = std::fs::read(src).unwrap();
            let mut f = std::fs::File::create(watch.join(&name)).unwrap();
            for piece in bytes.chunks(bytes.len() / 8 + 1) {
                f.write_all(piece).unwrap();
                f.flush().unwrap();
                std::thread::sleep(Duration::from_millis(40));
            }
        } else {
            std::fs::copy(src, watch.join(&name)).unwrap();
        }
        n += 1;
    }
    let total = good.len() + expected_bad.len();
    wait_for("every frame coded or failed", Duration::from_secs(120), || {
        metric(&addr, "frames_coded_total") + metric(&addr, "frames_failed_total") >= total as u64
    });
    assert_eq!(metric(&addr, "frames_failed_total"), expected_bad.len() as u64);
    sigterm(&mut d);

    let frames = segment_frames(&out);
    assert_eq!(frames.len(), good.len(), "every good frame comes out");
    assert!(frames.iter().enumerate().all(|(i, f)| f.0 == i as u32), "in order: {frames:?}");
    let log = d.stderr.lock().unwrap().clone();
    for name in &expected_bad {
        assert!(
            log.lines().any(|l| l.contains(name.as_str()) && l.contains("malformed")),
            "{name} is reported:\n{log}"
        );
    }
    let (one, all) = (one.join().unwrap(), all.join().unwrap());
    // What a viewer piping the live stream into `ztmesh decode -` gets: every frame, at its budget.
    let dec = out.join("live_dec");
    std::fs::create_dir_all(&dec).unwrap();
    let (ok, log) = common::ztmesh_with_stdin(&["decode", "-", "-o", dec.join("f_%04d.ply").to_str().unwrap()], &one);
    assert!(ok, "{log}");
    assert_eq!(log.lines().filter(|l| l.contains(", 1 of ")).count(), good.len(), "{log}");
    assert_eq!(std::fs::read_dir(&dec).unwrap().count(), good.len());
    for (client, want) in [(one, Some(1usize)), (all, None)] {
        let (_, got, issues) = container::read_all(client).unwrap();
        assert!(issues.is_empty());
        assert_eq!(got.len(), good.len(), "a live client sees every frame");
        for (f, &(index, passes)) in got.iter().zip(&frames) {
            assert_eq!(f.index, index);
            let p = f.parts.as_ref().unwrap().passes.len();
            assert_eq!(p, want.unwrap_or(passes).min(passes), "frame {index}: the client's budget");
        }
    }
}

#[test]
fn sigterm_mid_stream_loses_no_frame_taken() {
    let Some(root) = common::shared_data() else { return };
    let (watch, out) = dirs("term");
    let mut d = start(&watch, &out, &["--in-flight", "2"]);
    for (i, src) in frames_of(&root, "mitch").iter().enumerate() {
        std::fs::copy(src, watch.join(format!("m_{i:04}.ply"))).unwrap();
    }
    let addr = d.addr.clone();
    wait_for("a few frames coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") >= 2);
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    let taken = log.lines().filter(|l| l.contains("frame in")).count();
    let frames = segment_frames(&out);
    assert!(taken >= 2);
    assert_eq!(frames.len(), taken, "every frame taken before SIGTERM is in a closed segment:\n{log}");
}

/// `--remove-ingested`: a watched file is removed once its frame is in a closed segment, the
/// last ones at SIGTERM's drain; a malformed file stays (reported, for the operator).
#[test]
fn remove_ingested_removes_each_watched_file_once_its_segment_is_closed() {
    let (watch, out) = dirs("remove");
    let mut d = start(&watch, &out, &["--segment-frames", "2", "--remove-ingested"]);
    let addr = d.addr.clone();
    for i in 0..3u32 {
        ztmesh::mesh::save(&ztmesh::mesh::synth::remeshed_blob(2, i), &watch.join(format!("f_{i:03}.ply"))).unwrap();
    }
    std::fs::write(watch.join("f_003.ply"), b"not a mesh").unwrap();
    wait_for("three frames and the bad one", Duration::from_secs(60), || {
        metric(&addr, "frames_coded_total") == 3 && metric(&addr, "frames_failed_total") == 1
    });
    // f_000 and f_001 are in the closed segment; f_002 waits in the open one.
    assert_eq!(metric(&addr, "ingest_files_removed_total"), 2);
    let left = || {
        let mut v: Vec<String> =
            std::fs::read_dir(&watch).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        v.sort();
        v
    };
    assert_eq!(left(), ["f_002.ply", "f_003.ply"]);
    sigterm(&mut d);
    assert_eq!(left(), ["f_003.ply"]);
    assert_eq!(segment_frames(&out).len(), 3, "every frame is in a segment");
    // Without a watched directory there is nothing to remove: refused, by name.
    let o = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["serve", "--tcp", "127.0.0.1:0", "--out", out.to_str().unwrap(), "--remove-ingested"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("remove-ingested needs a watched directory"), "{err}");
}

/// A second SIGTERM while the daemon drains a large frame ends it at once, with status 1 (a
/// single SIGTERM waits for the frame: the tests above). `/health` is 200 before the first
/// signal and 503 during the drain.
#[test]
fn a_second_sigterm_ends_the_drain_at_once() {
    let (watch, out) = dirs("term-twice");
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    send_frame(&mut s, &ztmesh::mesh::synth::blob(7, 0.0));
    let log = d.stderr.clone();
    wait_for("the large frame taken", Duration::from_secs(60), || log.lock().unwrap().contains("frame in"));
    let (status, _, body) = http_raw(&d.addr, "/health", "");
    assert_eq!((status, body), (200, b"ok\n".to_vec()));
    let pid = d.child.id().to_string();
    for signal in 0..2 {
        assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
        std::thread::sleep(Duration::from_millis(300));
        if signal == 0 {
            // Draining: a load balancer should send no new viewers.
            let (status, _, body) = http_raw(&d.addr, "/health", "");
            assert_eq!((status, body), (503, b"draining\n".to_vec()));
        }
    }
    let status = wait_exit(&mut d.child, "the daemon did not exit");
    let log = log.lock().unwrap().clone();
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(log.contains("second signal") && !log.contains("frame coded"), "{log}");
}

#[test]
fn tcp_ingest_takes_length_prefixed_frames() {
    let (watch, out) = dirs("tcp");
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    for i in 0..3u32 {
        send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(3, i));
    }
    // A garbage frame and then a lying length that closes the connection.
    s.write_all(&5u32.to_be_bytes()).unwrap();
    s.write_all(b"junk!").unwrap();
    s.write_all(&u32::MAX.to_be_bytes()).unwrap();
    drop(s);
    let addr = d.addr.clone();
    // The garbage frame fails in parsing, the lying length at ingest.
    wait_for("three frames coded", Duration::from_secs(60), || {
        metric(&addr, "frames_coded_total") == 3 && metric(&addr, "frames_failed_total") == 2
    });
    assert_eq!(metric(&addr, "frames_in_total"), 5);
    sigterm(&mut d);
    assert_eq!(segment_frames(&out).len(), 3);
    let log = d.stderr.lock().unwrap().clone();
    assert!(log.contains("above the limit"), "{log}");
}

/// An HTTP request on the TCP ingest port (curl pointed at the wrong port) is named as such in
/// the log, counted as a failed frame and its connection closed; the daemon goes on.
#[test]
fn an_http_request_on_the_ingest_port_is_named() {
    let (watch, out) = dirs("tcp-http");
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    s.write_all(b"GET /live HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let addr = d.addr.clone();
    wait_for("the request counted as failed", Duration::from_secs(30), || metric(&addr, "frames_failed_total") == 1);
    let mut s = TcpStream::connect(d.ingest.unwrap()).unwrap();
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(3, 0));
    wait_for("the next frame coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 1);
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    assert!(log.contains("an HTTP request on the TCP ingest port"), "{log}");
}

/// A TCP sender that opens with `ZTR1` is told what became of each frame: `rejected` for a bad
/// one, and `stored` with the segment and the stream index once the segment holding it is closed
/// (the file is then there under that name, with that frame in it), including the frames that
/// SIGTERM's drain stores. A sender that did not ask gets nothing back.
#[test]
fn tcp_ingest_receipts_say_what_is_stored_and_what_is_rejected() {
    let (watch, out) = dirs("receipts");
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    let mut plain = ingest_socket(&d);
    s.write_all(&ztmesh::daemon::ingest::RECEIPTS_MAGIC).unwrap();
    // Frames 0, 1, 2, then garbage (3), then 4: stream frames 0 to 3 fill segment 0 (4 frames).
    for i in 0..3u32 {
        send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(3, i));
    }
    s.write_all(&5u32.to_be_bytes()).unwrap();
    s.write_all(b"junk!").unwrap();
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(3, 3));
    // The plain connection's garbage frame is rejected too, silently.
    plain.write_all(&5u32.to_be_bytes()).unwrap();
    plain.write_all(b"junk!").unwrap();
    let mut lines = BufReader::new(s.try_clone().unwrap());
    let read_line = |lines: &mut BufReader<TcpStream>| {
        let mut l = String::new();
        lines.read_line(&mut l).unwrap();
        l
    };
    // The rejection comes as soon as the mux reaches it, the rest as the segment closes.
    let mut got: Vec<String> = (0..5).map(|_| read_line(&mut lines)).collect();
    got.sort();
    assert!(got[0].starts_with("rejected 3 ") && got[0].ends_with('\n'), "{got:?}");
    assert_eq!(
        &got[1..],
        [
            "stored 0 segment_000000.ztm 0\n",
            "stored 1 segment_000000.ztm 1\n",
            "stored 2 segment_000000.ztm 2\n",
            "stored 4 segment_000000.ztm 3\n"
        ]
    );
    let (_, frames, issues) = container::read_all(std::fs::read(out.join("segment_000000.ztm")).unwrap()).unwrap();
    assert!(issues.is_empty());
    assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), [0, 1, 2, 3]);
    // Frame 5 stays in the open segment until SIGTERM closes it; its receipt comes then, and
    // the daemon ends the connection after it.
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(3, 5));
    let addr = d.addr.clone();
    wait_for("frame 5 coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 5);
    assert_eq!(metric(&addr, "frames_failed_total"), 2);
    // Coded is not stored: no receipt while its segment is open.
    s.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
    let mut early = String::new();
    assert!(lines.read_line(&mut early).is_err() && early.is_empty(), "a receipt before its segment closed: {early:?}");
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    sigterm(&mut d);
    assert_eq!(read_line(&mut lines), "stored 5 segment_000001.ztm 4\n");
    assert_eq!(read_line(&mut lines), "", "the connection ends after the last receipt");
    assert_eq!(segment_frames(&out).len(), 5);
    plain.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut back = Vec::new();
    let _ = plain.read_to_end(&mut back);
    assert!(back.is_empty(), "nothing is written back unasked: {back:?}");
}

/// Runs `ztmesh send ADDR DIR --wait-secs 30` in the background.
fn spawn_send(addr: std::net::SocketAddr, dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["send", &addr.to_string(), dir.to_str().unwrap(), "--wait-secs", "30"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A `frames` directory beside `watch` with `n` generated frames, `f_0000.ply` on.
fn frame_files(watch: &Path, n: u32) -> PathBuf {
    let frames = watch.parent().unwrap().join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..n {
        std::fs::write(frames.join(format!("f_{i:04}.ply")), blob_ply(3, i)).unwrap();
    }
    frames
}

/// `ztmesh send`'s stdout, then its stderr, and its exit status, once it ends.
fn send_result(mut child: Child) -> (String, std::process::ExitStatus) {
    let status = wait_exit(&mut child, "ztmesh send did not end");
    let mut text = String::new();
    child.stdout.take().unwrap().read_to_string(&mut text).unwrap();
    child.stderr.take().unwrap().read_to_string(&mut text).unwrap();
    (text, status)
}

/// `ztmesh send` with no daemon to reach says so, with the connection's error, instead of
/// blaming a segment still open (which it did, as for frames sent and not yet confirmed).
#[test]
fn send_with_no_daemon_says_it_could_not_connect() {
    let (watch, _) = dirs("send-nowhere");
    let files = frame_files(&watch, 1);
    // A port that was free a moment ago, so almost surely closed now.
    let addr = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["send", &addr.to_string(), files.to_str().unwrap(), "--wait-secs", "1"])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{log}");
    assert!(log.contains(&format!("no connection to {addr}")) && log.contains("nothing was sent"), "{log}");
    assert!(!log.contains("segment is still open"), "{log}");
    // Sent to the relay's HTTP address instead of TCP ingest: said at once, on one connection
    // (it used to reconnect and resend until --wait-secs ran out, then blame an open segment).
    let (watch, out) = dirs("send-to-relay");
    let mut d = start(&watch, &out, &[]);
    let out = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["send", &d.addr, files.to_str().unwrap(), "--wait-secs", "10"])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success() && log.contains("answered as an HTTP server"), "{log}");
    assert!(log.contains("(1 connections)"), "{log}");
    sigterm(&mut d);
}

/// `ztmesh send` reports every frame: stored with its segment and index, or rejected with the
/// reason, and fails unless all are stored; a frame still in the open segment is confirmed by
/// SIGTERM's drain.
#[test]
fn send_reports_each_frame_stored_or_rejected() {
    let (watch, out) = dirs("send");
    let frames = frame_files(&watch, 5);
    std::fs::write(frames.join("f_0002.ply"), b"junk").unwrap();
    let (mut d, _) = start_tcp(&watch, &out, &[]);
    let send = spawn_send(d.ingest.unwrap(), &frames);
    // Four good frames: one segment of four, closed, and no frame waiting.
    let (text, status) = send_result(send);
    assert!(!status.success(), "a rejected frame fails the send:\n{text}");
    for (i, want) in [(0, "stored, frame 0 of segment_000000.ztm"), (1, "stored, frame 1 of segment_000000.ztm")] {
        assert!(text.contains(&format!("f_{i:04}.ply: {want}")), "{text}");
    }
    assert!(text.contains("f_0002.ply: REJECTED: "), "{text}");
    assert!(text.contains("f_0004.ply: stored, frame 3 of segment_000000.ztm"), "{text}");
    assert!(text.contains("5 frames: 4 stored, 1 rejected, 0 unconfirmed (1 connections)"), "{text}");
    // One more frame waits in the open segment until SIGTERM stores it.
    std::fs::remove_file(frames.join("f_0002.ply")).unwrap();
    for i in [0, 1, 3] {
        std::fs::remove_file(frames.join(format!("f_{i:04}.ply"))).unwrap();
    }
    let send = spawn_send(d.ingest.unwrap(), &frames);
    let addr = d.addr.clone();
    wait_for("the frame coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 5);
    sigterm(&mut d);
    let (text, status) = send_result(send);
    assert!(status.success(), "{text}");
    assert!(text.contains("f_0004.ply: stored, frame 4 of segment_000001.ztm"), "{text}");
    assert!(text.contains("all sent; waiting for 1 receipts"), "it says what it waits for: {text}");
}

/// Nothing is lost when the daemon crashes: the frames it had not stored get no receipt, so
/// `ztmesh send` sends them again to the daemon that takes its place on the same port, which
/// stores them.
#[test]
fn send_resends_what_a_crashed_daemon_did_not_store() {
    let (watch, out) = dirs("send-crash");
    let frames = frame_files(&watch, 6);
    let (mut a, _) = start_tcp(&watch, &out, &[]);
    let port = a.ingest.unwrap();
    let send = spawn_send(port, &frames);
    let addr = a.addr.clone();
    // Frames 0–3 are in a closed segment; 4 and 5 are coded into the open one when it crashes.
    wait_for("six frames coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 6);
    a.child.kill().unwrap();
    a.child.wait().unwrap();
    let mut b = start(&watch, &out, &["--tcp", &port.to_string(), "--base-faces", "100", "--segment-seconds", "1"]);
    let (text, status) = send_result(send);
    assert!(status.success(), "{text}");
    for i in 0..4 {
        assert!(text.contains(&format!("f_{i:04}.ply: stored, frame {i} of segment_000000.ztm")), "{text}");
    }
    // The second daemon numbers its segment after the crashed one's .partial (segment 1), and
    // its frames after the last finished segment's (they were 0 and 1 before), so that the
    // finished segments joined in order are one stream with increasing indices.
    assert!(text.contains("f_0004.ply: stored, frame 4 of segment_000002.ztm"), "{text}");
    assert!(text.contains("f_0005.ply: stored, frame 5 of segment_000002.ztm"), "{text}");
    assert!(text.contains("6 frames: 6 stored, 0 rejected, 0 unconfirmed (2 connections)"), "{text}");
    assert!(text.contains("connected again (2), sending the 2 frames with no receipt"), "{text}");
    sigterm(&mut b);
}

/// `--stdin` alone: length-prefixed frames are coded, a garbage one and a ztmesh stream in the
/// GLB carriage are reported by their names, and at the end of stdin the daemon drains and exits 0 with every frame in its segment.
#[test]
fn stdin_ingest_codes_its_frames_and_ends_with_it() {
    let (_, out) = dirs("stdin");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["serve", "--stdin", "--out", out.to_str().unwrap(), "--listen", "127.0.0.1:0"])
        .args(["--levels", "2", "--base-faces", "100"])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut feed = Vec::new();
    for i in 0..3u32 {
        let bytes = blob_ply(2, i);
        feed.extend_from_slice(&(bytes.len() as u32).to_be_bytes());
        feed.extend_from_slice(&bytes);
    }
    feed.extend_from_slice(&6u32.to_be_bytes());
    feed.extend_from_slice(b"junk!!");
    // A ztmesh stream in the GLB carriage is a valid glTF file, but its mesh is the base-mesh
    // preview: refused, not coded as that coarse mesh.
    let (mesh_in, carriage) = (out.with_file_name("blob.ply"), out.with_file_name("blob.glb"));
    std::fs::write(&mesh_in, blob_ply(2, 0)).unwrap();
    let (ok, log) = common::ztmesh(&["encode", mesh_in.to_str().unwrap(), "-o", carriage.to_str().unwrap()]);
    assert!(ok, "{log}");
    let bytes = std::fs::read(&carriage).unwrap();
    feed.extend_from_slice(&(bytes.len() as u32).to_be_bytes());
    feed.extend_from_slice(&bytes);
    let writer = std::thread::spawn(move || stdin.write_all(&feed));
    let status = wait_exit(&mut child, "the daemon did not end with its stdin");
    writer.join().unwrap().unwrap();
    let mut log = String::new();
    child.stderr.take().unwrap().read_to_string(&mut log).unwrap();
    assert!(status.success(), "{status}\n{log}");
    assert!(log.contains("stdin#3") && log.contains("malformed frame skipped"), "{log}");
    assert!(log.lines().any(|l| l.contains("stdin#4") && l.contains("GLB carriage")), "{log}");
    assert_eq!(segment_frames(&out).iter().map(|f| f.0).collect::<Vec<_>>(), [0, 1, 2]);
}

/// SIGTERM ends the daemon whatever its sources are doing: stdin open with nothing on it (tokio
/// cannot cancel that read, and the runtime used to wait for it), a TCP frame half sent by a
/// stalled peer (ingest used to wait for the rest), and a client that reads none of the
/// segment it asked for (the relay's graceful shutdown used to wait for it).
#[test]
fn sigterm_ends_the_daemon_whatever_its_sources_and_clients_do() {
    let (_, out) = dirs("term-idle-stdin");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["serve", "--stdin", "--out", out.to_str().unwrap(), "--listen", "127.0.0.1:0"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let _open_stdin = child.stdin.take().unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let mut d = Daemon { child, addr: String::new(), ingest: None, stderr: Default::default() };
    sigterm(&mut d);

    let (watch, out) = dirs("term-stalls");
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    s.write_all(&100_000u32.to_be_bytes()).unwrap();
    s.write_all(b"ply\nformat ascii 1.0\n").unwrap();
    let addr = d.addr.clone();
    wait_for("the ingest connection", Duration::from_secs(30), || metric(&addr, "ingest_connections") == 1);
    // A large file under a segment's name, asked for and never read.
    std::fs::write(out.join("segment_000099.ztm"), vec![7u8; 32 << 20]).unwrap();
    let mut client = TcpStream::connect(&addr).unwrap();
    write!(client, "GET /segments/segment_000099.ztm HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    // The response has begun (so the relay is sending it) before the signal; the rest is
    // never read.
    client.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    assert_eq!(client.read(&mut [0u8; 1]).unwrap(), 1, "the segment's response starts");
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    assert!(log.contains("dropping a frame still arriving"), "{log}");
    assert!(log.contains("still open after the grace period"), "{log}");
    drop((s, client));
}

/// `--max-frame-mib 1`: a 2 MiB frame over TCP ends its connection and a 2 MiB watched file
/// is skipped, both counted as failed; smaller frames from both sources are coded.
#[test]
fn frames_over_max_frame_mib_are_refused_from_every_source() {
    let (watch, out) = dirs("frame-mib");
    let small = blob_ply(2, 0);
    std::fs::write(watch.join("frame_0000.ply"), &small).unwrap();
    std::fs::write(watch.join("frame_0001.ply"), vec![b'#'; 2 << 20]).unwrap();
    let (mut d, mut s) = start_tcp(&watch, &out, &["--max-frame-mib", "1"]);
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 1));
    s.write_all(&(2u32 << 20).to_be_bytes()).unwrap();
    let addr = d.addr.clone();
    wait_for("two coded, two failed", Duration::from_secs(60), || {
        metric(&addr, "frames_coded_total") == 2 && metric(&addr, "frames_failed_total") == 2
    });
    drop(s);
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    assert!(log.contains("over the 1048576-byte frame limit") && log.contains("above the limit"), "{log}");
}

/// A watched file that cannot be a frame is named, counted as failed and skipped without being
/// read whole: one over the 256 MiB frame limit (a sparse 1 GiB file; the watcher used to read
/// any file into memory whatever its size, and counted none of these) and a directory under a
/// frame's name. The frames around them are coded.
#[test]
fn oversized_and_unreadable_frame_files_are_counted_and_skipped() {
    let (watch, out) = dirs("bad-files");
    let write = |i: u32| {
        let bytes = blob_ply(2, i);
        std::fs::write(watch.join(format!("frame_{i:04}.ply")), bytes).unwrap();
    };
    write(0);
    std::fs::File::create(watch.join("frame_0001.ply")).unwrap().set_len(1 << 30).unwrap();
    std::fs::create_dir(watch.join("frame_0002.ply")).unwrap();
    write(3);
    let mut d = start(&watch, &out, &["--base-faces", "100"]);
    let addr = d.addr.clone();
    wait_for("two frames coded, two failed", Duration::from_secs(60), || {
        metric(&addr, "frames_coded_total") == 2 && metric(&addr, "frames_failed_total") == 2
    });
    assert_eq!(metric(&addr, "frames_in_total"), 4);
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    assert!(log.contains("frame_0001.ply") && log.contains("over the 268435456-byte frame limit"), "{log}");
    assert!(log.contains("frame_0002.ply") && log.contains("cannot read it"), "{log}");
    assert_eq!(segment_frames(&out).len(), 2);
}

/// A watched directory that does not exist yet is reported once (a mistyped `--watch` used to
/// leave a daemon that took nothing and said nothing), and its frames are taken once it is
/// created.
#[test]
fn a_missing_watch_directory_is_reported_and_watched_until_it_appears() {
    let (watch, out) = dirs("late-dir");
    std::fs::remove_dir(&watch).unwrap();
    let mut d = start(&watch, &out, &["--base-faces", "100"]);
    let log = d.stderr.clone();
    wait_for("the missing directory reported", Duration::from_secs(30), || {
        log.lock().unwrap().contains("watched directory cannot be listed")
    });
    std::fs::create_dir(&watch).unwrap();
    std::fs::write(watch.join("frame_0000.ply"), blob_ply(2, 0)).unwrap();
    let addr = d.addr.clone();
    wait_for("the frame coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 1);
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    assert_eq!(log.matches("cannot be listed").count(), 1, "reported once, not at every scan:\n{log}");
    assert!(log.contains("can be listed again"), "{log}");
    assert_eq!(segment_frames(&out).len(), 1);
}

/// SIGTERM with a backlog of settled files in the watched directory drains only the frames
/// already taken; the rest stay untaken (the watcher used to go on sending its whole scan, so
/// the daemon coded all 60 before it exited).
#[test]
fn sigterm_leaves_a_watched_backlog_untaken() {
    let (watch, out) = dirs("term-backlog");
    let bytes = blob_ply(5, 0);
    for i in 0..60 {
        std::fs::write(watch.join(format!("frame_{i:04}.ply")), &bytes).unwrap();
    }
    let mut d = start(&watch, &out, &["--base-faces", "100"]);
    let addr = d.addr.clone();
    wait_for("a frame coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") >= 1);
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    let taken = log.lines().filter(|l| l.contains("frame in")).count();
    assert!(taken < 60, "{taken} of 60 taken after SIGTERM");
    assert_eq!(segment_frames(&out).len(), taken);
}

/// A daemon started on a directory with an earlier run's segments numbers its own after them:
/// it used to start again at 0 and rename its first segment over the old one, and to truncate
/// the `.partial` a crash had left, which it now names in a warning.
#[test]
fn a_restart_keeps_the_earlier_runs_segments() {
    let (watch, out) = dirs("restart");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("segment_000000.ztm"), b"earlier run").unwrap();
    std::fs::write(out.join(".segment_000003.ztm.partial"), b"left by a crash").unwrap();
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 0));
    let addr = d.addr.clone();
    wait_for("the frame coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 1);
    drop(s);
    sigterm(&mut d);
    assert_eq!(std::fs::read(out.join("segment_000000.ztm")).unwrap(), b"earlier run");
    assert_eq!(std::fs::read(out.join(".segment_000003.ztm.partial")).unwrap(), b"left by a crash");
    let (_, frames, issues) = container::read_all(std::fs::read(out.join("segment_000004.ztm")).unwrap()).unwrap();
    assert!(frames.len() == 1 && issues.is_empty(), "{issues:?}");
    // The crash's leftover is named at start, with its size, so an operator knows it is there.
    let log = d.stderr.lock().unwrap().clone();
    let warned = log.lines().find(|l| l.contains("unfinished segment")).unwrap_or_else(|| panic!("{log}"));
    assert!(warned.contains(".segment_000003.ztm.partial") && warned.contains("bytes=15"), "{warned}");
}

/// A frame written slowly is not overtaken by the next one, written whole meanwhile: the
/// watcher holds the settled later file back until the earlier one settles (before, the later
/// frame was taken first and the stream was out of order).
#[test]
fn a_slowly_written_frame_is_not_overtaken_by_the_next() {
    let (watch, out) = dirs("order");
    let mut d = start(&watch, &out, &["--base-faces", "100"]);
    let bytes = |i| blob_ply(2, i);
    let (first, second) = (bytes(0), bytes(1));
    let mut f = std::fs::File::create(watch.join("frame_0000.ply")).unwrap();
    let pieces: Vec<&[u8]> = first.chunks(first.len() / 10 + 1).collect();
    f.write_all(pieces[0]).unwrap();
    f.flush().unwrap();
    std::fs::write(watch.join("frame_0001.ply"), &second).unwrap();
    // Ten pieces 100 ms apart: well inside the 150 ms settle time each, 1 s in all.
    for piece in &pieces[1..] {
        std::thread::sleep(Duration::from_millis(100));
        f.write_all(piece).unwrap();
        f.flush().unwrap();
    }
    drop(f);
    let addr = d.addr.clone();
    wait_for("both coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 2);
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    let taken: Vec<&str> = log.lines().filter(|l| l.contains("frame in")).collect();
    assert!(taken.len() == 2 && taken[0].contains("frame_0000") && taken[1].contains("frame_0001"), "{log}");
    assert_eq!(segment_frames(&out).len(), 2);
}

/// A restarted watcher takes only what the earlier run did not finish: the files whose frames
/// are in its closed segments, and the malformed one it reported, are in the ingest journal
/// and are not taken again (before, a restart took every file in the directory again), while
/// a file rewritten under a finished name and a new file are.
#[test]
fn a_restarted_watcher_takes_only_what_the_earlier_run_did_not_finish() {
    let (watch, out) = dirs("journal");
    let write = |i: u32, m: ztmesh::Mesh| {
        let bytes = ztmesh::mesh::to_bytes(&m, ztmesh::mesh::MeshFormat::Ply);
        std::fs::write(watch.join(format!("frame_{i:04}.ply")), bytes).unwrap();
    };
    for i in 0..3 {
        write(i, ztmesh::mesh::synth::remeshed_blob(2, i));
    }
    std::fs::write(watch.join("frame_0003.ply"), b"ply\nnot really").unwrap();
    let mut d = start(&watch, &out, &["--base-faces", "100"]);
    let addr = d.addr.clone();
    wait_for("three coded, one failed", Duration::from_secs(60), || {
        metric(&addr, "frames_coded_total") == 3 && metric(&addr, "frames_failed_total") == 1
    });
    sigterm(&mut d);
    let journal = std::fs::read_to_string(out.join(ztmesh::daemon::journal::JOURNAL_NAME)).unwrap();
    assert_eq!(journal.lines().filter(|l| !l.starts_with('#')).count(), 4, "{journal}");

    // Between the runs: frame 1 is written again (another mesh), frame 4 is new.
    write(1, ztmesh::mesh::synth::remeshed_blob(3, 1));
    write(4, ztmesh::mesh::synth::remeshed_blob(2, 4));
    let mut d = start(&watch, &out, &["--base-faces", "100"]);
    let addr = d.addr.clone();
    wait_for("two coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") >= 2);
    // Time for several more scans, which must take nothing else.
    std::thread::sleep(Duration::from_millis(1000));
    assert_eq!((metric(&addr, "frames_in_total"), metric(&addr, "frames_failed_total")), (2, 0));
    sigterm(&mut d);
    let log = d.stderr.lock().unwrap().clone();
    assert!(
        log.contains("frame_0001.ply") && log.contains("frame_0004.ply") && !log.contains("frame_0000.ply"),
        "{log}"
    );
    assert_eq!(segment_frames(&out).len(), 5);
}

/// `--segment-seconds 1` closes a segment a second after it opened even when no other frame
/// comes (the age used to be checked only when the next frame arrived, so a capture that
/// paused left its last frames in a `.partial` until it went on).
#[test]
fn an_old_segment_closes_on_time_without_more_frames() {
    let (watch, out) = dirs("segment-age");
    let (mut d, mut s) = start_tcp(&watch, &out, &["--segment-seconds", "1"]);
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 0));
    let addr = d.addr.clone();
    wait_for("the segment closed by age", Duration::from_secs(20), || metric(&addr, "segments_written_total") == 1);
    let (_, frames, issues) = container::read_all(std::fs::read(out.join("segment_000000.ztm")).unwrap()).unwrap();
    assert!(frames.len() == 1 && issues.is_empty(), "{issues:?}");
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 1));
    drop(s);
    wait_for("the next frame coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 2);
    sigterm(&mut d);
    assert_eq!(segment_frames(&out).len(), 2);
}

/// The daemon with TCP ingest on a port it chooses (and a 100-face base), plus `extra` flags,
/// and a connection to that ingest.
fn start_tcp(watch: &Path, out: &Path, extra: &[&str]) -> (Daemon, TcpStream) {
    let mut args = vec!["--tcp", "127.0.0.1:0", "--base-faces", "100"];
    args.extend(extra);
    let d = start(watch, out, &args);
    let s = ingest_socket(&d);
    (d, s)
}

/// A connection to the daemon's TCP ingest, which is listening once its address is reported.
/// (Tests used to pick a free port for it beforehand; another test's connection could take
/// that port before the daemon bound it.)
fn ingest_socket(d: &Daemon) -> TcpStream {
    TcpStream::connect(d.ingest.expect("started with --tcp")).expect("ingest socket")
}

/// The generated test surface at `detail`, frame `frame`, as a PLY file.
fn blob_ply(detail: u32, frame: u32) -> Vec<u8> {
    ztmesh::mesh::to_bytes(&ztmesh::mesh::synth::remeshed_blob(detail, frame), ztmesh::mesh::MeshFormat::Ply)
}

/// Sends `m` as one length-prefixed PLY frame.
fn send_frame(s: &mut TcpStream, m: &ztmesh::Mesh) {
    let bytes = ztmesh::mesh::to_bytes(m, ztmesh::mesh::MeshFormat::Ply);
    s.write_all(&(bytes.len() as u32).to_be_bytes()).unwrap();
    s.write_all(&bytes).unwrap();
}

/// Closed segments are listed and served as they are on disk, whole or by Range (a prefix, a
/// middle, a suffix), with the lengths and Content-Range they claim; an unsatisfiable range is
/// 416; a Range header the server ignores (an unknown unit, several ranges) gets the whole
/// segment; and a name that is not a segment (or tries to leave the directory) is 404.
#[test]
fn segments_are_served_whole_and_by_range() {
    let (watch, out) = dirs("segments");
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    for i in 0..8u32 {
        send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(3, i));
    }
    let addr = d.addr.clone();
    wait_for("two segments", Duration::from_secs(60), || metric(&addr, "segments_written_total") == 2);
    for path in ["/segments", "/segments/"] {
        let (status, _, list) = http_raw(&addr, path, "");
        assert_eq!(status, 200, "{path}");
        assert_eq!(String::from_utf8(list).unwrap(), "segment_000000.ztm\nsegment_000001.ztm");
    }
    let file = std::fs::read(out.join("segment_000001.ztm")).unwrap();
    let len = file.len();
    let (status, head, body) = http_raw(&addr, "/segments/segment_000001.ztm", "");
    assert_eq!((status, body.len()), (200, len));
    assert!(body == file && head.contains("accept-ranges: bytes") && head.contains(&format!("content-length: {len}")));
    let (q, h) = (len / 4, len / 2);
    for (range, lo, hi) in
        [("0-99".to_string(), 0, 99), (format!("{q}-{h}"), q, h), ("-64".to_string(), len - 64, len - 1)]
    {
        let (status, head, body) =
            http_raw(&addr, "/segments/segment_000001.ztm", &format!("Range: bytes={range}\r\n"));
        assert_eq!(status, 206, "{range}");
        assert_eq!(body, file[lo..=hi], "{range}");
        assert!(head.contains(&format!("content-range: bytes {lo}-{hi}/{len}")), "{range}: {head}");
    }
    let (status, head, _) = http_raw(&addr, "/segments/segment_000001.ztm", &format!("Range: bytes={len}-\r\n"));
    assert!(status == 416 && head.contains(&format!("content-range: bytes */{len}")), "{status} {head}");
    for ignored in ["Range: items=0-9\r\n", "Range: bytes=0-9,20-29\r\n"] {
        let (status, _, body) = http_raw(&addr, "/segments/segment_000001.ztm", ignored);
        assert!(status == 200 && body == file, "{ignored:?}: {status}, {} bytes", body.len());
    }
    for bad in ["/segments/segment_000009.ztm", "/segments/..%2Fserve.toml", "/segments/notes.txt"] {
        assert_eq!(http_raw(&addr, bad, "").0, 404, "{bad}");
    }
    drop(s);
    sigterm(&mut d);
}

/// `--segment-frames 1 --keep-segments 2`: after each close the oldest finished segments go,
/// an earlier run's first, until two are left; a crash's `.partial` file is not touched; the
/// metrics count the deletions and the bytes left, and `/segments` lists what is left.
#[test]
fn old_segments_are_deleted_beyond_keep_segments() {
    let (watch, out) = dirs("keep");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("segment_000000.ztm"), b"an earlier run's segment").unwrap();
    std::fs::write(out.join(".segment_000001.ztm.partial"), b"a crash's leftover").unwrap();
    let (mut d, mut s) = start_tcp(&watch, &out, &["--segment-frames", "1", "--keep-segments", "2"]);
    for i in 0..4u32 {
        send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, i));
    }
    let addr = d.addr.clone();
    wait_for("four segments", Duration::from_secs(60), || metric(&addr, "segments_written_total") == 4);
    assert_eq!(metric(&addr, "segments_deleted_total"), 3);
    let mut left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.contains("segment_"))
        .collect();
    left.sort();
    assert_eq!(left, [".segment_000001.ztm.partial", "segment_000004.ztm", "segment_000005.ztm"]);
    let bytes: u64 = left[1..].iter().map(|n| std::fs::metadata(out.join(n)).unwrap().len()).sum();
    assert_eq!(metric(&addr, "segment_bytes"), bytes);
    let (_, _, list) = http_raw(&addr, "/segments", "");
    assert_eq!(String::from_utf8(list).unwrap(), "segment_000004.ztm\nsegment_000005.ztm");
    drop(s);
    sigterm(&mut d);
    // Nothing was open at the drain, so nothing more was closed or deleted.
    assert!(out.join("segment_000004.ztm").exists() && out.join("segment_000005.ztm").exists());
}

/// `--max-clients 2`: a third live client is answered 503 and counted; once a client leaves
/// (noticed at the next frame it would have been sent), a new one is served again.
#[test]
fn live_clients_beyond_the_limit_are_refused() {
    let (watch, out) = dirs("clients");
    let (mut d, mut s) = start_tcp(&watch, &out, &["--max-clients", "2"]);
    let addr = d.addr.clone();
    let live_at = |addr: &str, path: &str| {
        let mut c = TcpStream::connect(addr).unwrap();
        write!(c, "GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
        let mut head = [0u8; 12];
        c.read_exact(&mut head).unwrap();
        (c, String::from_utf8_lossy(&head).to_string())
    };
    let live = |addr: &str| live_at(addr, "/live");
    // A bit rate alone is at the stream's frame rate (`--fps`, 30 by default); a frame rate of
    // 0 is refused, and takes no slot.
    let (_, h0) = live_at(&addr, "/live?kbps=800&fps=0");
    assert!(h0.ends_with("400"), "{h0}");
    let (first, h1) = live_at(&addr, "/live?kbps=800");
    let (_second, h2) = live(&addr);
    assert!(h1.ends_with("200") && h2.ends_with("200"), "{h1} {h2}");
    let (_, h3) = live(&addr);
    assert!(h3.ends_with("503"), "{h3}");
    assert_eq!(metric(&addr, "relay_clients_refused_total"), 1);
    drop(first);
    for i in 0..40u32 {
        send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, i));
        if metric(&addr, "relay_clients") < 2 {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    wait_for("the first client's departure noticed", Duration::from_secs(30), || metric(&addr, "relay_clients") == 1);
    let (_, h4) = live(&addr);
    assert!(h4.ends_with("200"), "{h4}");
    drop(s);
    sigterm(&mut d);
}

/// `--max-clients 1 --http-timeout-secs 1`: a live client that stops reading is closed once the
/// frames it does not take fill its socket, and gives its slot back, so the next viewer is
/// served. Before, it held the only slot for ever (skipping every frame), and every later
/// viewer got 503.
#[test]
fn a_live_client_that_stops_reading_gives_its_slot_back() {
    let (watch, out) = dirs("stopped-live");
    let (mut d, mut s) = start_tcp(&watch, &out, &["--max-clients", "1", "--http-timeout-secs", "1"]);
    let addr = d.addr.clone();
    let mut stopped = TcpStream::connect(&addr).unwrap();
    write!(stopped, "GET /live HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut head = [0u8; 12];
    stopped.read_exact(&mut head).unwrap();
    assert!(head.ends_with(b"200"), "{}", String::from_utf8_lossy(&head));
    assert_eq!(http_raw(&addr, "/live", "").0, 503, "the one slot is taken");
    let t = Instant::now();
    let mut sent = 0u32;
    while metric(&addr, "http_stalled_closed_total") == 0 {
        assert!(t.elapsed() < Duration::from_secs(120), "the stopped live client was not closed after {sent} frames");
        send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(4, sent));
        sent += 1;
        std::thread::sleep(Duration::from_millis(20));
    }
    wait_for("the slot given back", Duration::from_secs(30), || metric(&addr, "relay_clients") == 0);
    let mut next = TcpStream::connect(&addr).unwrap();
    write!(next, "GET /live HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    next.read_exact(&mut head).unwrap();
    assert!(head.ends_with(b"200"), "the next viewer: {}", String::from_utf8_lossy(&head));
    drop((s, stopped, next));
    sigterm(&mut d);
}

/// `--max-ingest-connections 1`: a second ingest connection is closed at once and counted,
/// while the first one's frames are coded; once the first closes, a new one is read again.
#[test]
fn ingest_connections_beyond_the_limit_are_closed() {
    let (watch, out) = dirs("ingest-limit");
    let (mut d, mut s) = start_tcp(&watch, &out, &["--max-ingest-connections", "1"]);
    let addr = d.addr.clone();
    wait_for("the first ingest connection", Duration::from_secs(30), || metric(&addr, "ingest_connections") == 1);
    let port = s.peer_addr().unwrap();
    let second = TcpStream::connect(port).unwrap();
    assert_closed_by_daemon(&second, Duration::from_secs(20), "the daemon closes the second connection");
    assert_eq!(metric(&addr, "ingest_connections_refused_total"), 1);
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 0));
    wait_for("the first connection's frame", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 1);
    drop(s);
    wait_for("the first connection's end", Duration::from_secs(30), || metric(&addr, "ingest_connections") == 0);
    a_third_connection_is_taken(&mut d, port, &out);
    assert!(d.stderr.lock().unwrap().contains("ingest connection refused"));
}

/// Once the one ingest slot is free again: a third connection's frame is coded, and after
/// SIGTERM both frames (the first connection's and this one) are in the segments.
fn a_third_connection_is_taken(d: &mut Daemon, port: std::net::SocketAddr, out: &Path) {
    let mut third = TcpStream::connect(port).unwrap();
    send_frame(&mut third, &ztmesh::mesh::synth::remeshed_blob(2, 1));
    let addr = d.addr.clone();
    wait_for("the third connection's frame", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 2);
    drop(third);
    sigterm(d);
    assert_eq!(segment_frames(out).len(), 2);
}

/// A connection that asked for receipts keeps its ingest slot until its last receipt is out,
/// and then gives it back: under `--max-ingest-connections 1`, while the first sender waits for
/// its frame's segment to close (its side half closed), a second connection is refused; once
/// the receipt has come, a third one is taken.
#[test]
fn a_receipts_connection_holds_its_slot_until_its_receipts_are_out() {
    let (watch, out) = dirs("receipt-slot");
    let (mut d, mut s) = start_tcp(&watch, &out, &["--max-ingest-connections", "1", "--segment-seconds", "3"]);
    let addr = d.addr.clone();
    s.write_all(&ztmesh::daemon::ingest::RECEIPTS_MAGIC).unwrap();
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 0));
    s.shutdown(std::net::Shutdown::Write).unwrap();
    wait_for("the frame coded", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 1);
    let port = s.peer_addr().unwrap();
    let second = TcpStream::connect(port).unwrap();
    assert_closed_by_daemon(&second, Duration::from_secs(20), "the slot is still the first sender's");
    assert_eq!(metric(&addr, "ingest_connections_refused_total"), 1);
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut back = String::new();
    s.read_to_string(&mut back).unwrap();
    assert_eq!(back, "stored 0 segment_000000.ztm 0\n", "its receipt, then the end");
    wait_for("the slot given back", Duration::from_secs(30), || metric(&addr, "ingest_connections") == 0);
    a_third_connection_is_taken(&mut d, port, &out);
}

/// Out of file descriptors, TCP ingest's accepts fail; once connections close it accepts
/// again. (Before, the first failed accept ended TCP ingest for the rest of the run: this
/// test's last frame never came.)
#[test]
fn ingest_goes_on_after_running_out_of_file_descriptors() {
    let (watch, out) = dirs("ingest-fds");
    let extra = ["--tcp", "127.0.0.1:0", "--base-faces", "100", "--max-ingest-connections", "1000"];
    let mut d = start_with_fd_limit(&watch, &out, &extra, 48);
    // /metrics shows the daemon's own descriptor limit and use.
    let text = String::from_utf8(http_get(&d.addr, "/metrics")).unwrap();
    assert!(text.lines().any(|l| l == "process_max_fds 48"), "{text}");
    assert!(text.lines().any(|l| l.starts_with("process_open_fds ")), "{text}");
    // More connections than the daemon has descriptors for; the kernel queues the rest.
    let conns: Vec<TcpStream> = (0..80).map(|_| ingest_socket(&d)).collect();
    let log = d.stderr.clone();
    wait_for("a failed accept", Duration::from_secs(30), || log.lock().unwrap().contains("ingest accept failed"));
    drop(conns);
    let mut s = ingest_socket(&d);
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 0));
    let addr = d.addr.clone();
    wait_for("the frame after the failures", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 1);
    drop(s);
    sigterm(&mut d);
    assert_eq!(segment_frames(&out).len(), 1);
}

/// Idle HTTP connections cannot take the descriptors the coder needs: the relay holds at most
/// `--max-clients` + 64 connections open, so under `ulimit -n 128` with 200 idle ones a frame
/// still comes in over TCP ingest and is coded (before the limit, the relay took every
/// descriptor and the ingest connection was never accepted). An idle connection is closed
/// after 10 s without a request.
#[test]
fn idle_http_connections_leave_the_coder_its_descriptors() {
    let (watch, out) = dirs("http-idle");
    let extra = ["--tcp", "127.0.0.1:0", "--base-faces", "100", "--max-clients", "1"];
    let mut d = start_with_fd_limit(&watch, &out, &extra, 128);
    let mut idle: Vec<TcpStream> = (0..200).map(|_| TcpStream::connect(&d.addr).unwrap()).collect();
    let mut s = ingest_socket(&d);
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 0));
    let log = d.stderr.clone();
    // Well before the idle connections' 10 s are up (a frame this small codes in milliseconds).
    wait_for("the frame coded", Duration::from_secs(8), || log.lock().unwrap().contains("frame coded"));
    let first = idle.remove(0);
    drop(idle);
    assert_closed_by_daemon(&first, Duration::from_secs(30), "the relay closes an idle connection");
    assert!(metric(&d.addr, "http_idle_closed_total") >= 1);
    drop(s);
    sigterm(&mut d);
    assert_eq!(segment_frames(&out).len(), 1);
}

/// `--http-timeout-secs 1`: a kept-alive connection that sends no next request is closed
/// (before, it held its slot for ever), and so is one whose client stops reading a 32 MiB
/// segment (before, it held its slot for ever too); a live stream that only waits for frames
/// stays open through a pause of 3 s and then gets the next frame; and a client reading the
/// segment slowly is not cut off. (Without `TCP_NOTSENT_LOWAT` the kernel leaves the daemon's
/// writes to a slow reader pending for seconds at a time: a version that timed out pending
/// writes then closed it, and every slow client of a soak.)
#[test]
fn idle_and_stalled_connections_are_closed_but_waiting_and_slow_clients_are_not() {
    let (watch, out) = dirs("http-timeout");
    let (mut d, mut s) = start_tcp(&watch, &out, &["--http-timeout-secs", "1"]);
    let addr = d.addr.clone();
    // A response read whole on a kept-alive connection, then nothing.
    let mut kept = TcpStream::connect(&addr).unwrap();
    write!(kept, "GET /segments HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut head = Vec::new();
    let mut byte = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        assert_eq!(kept.read(&mut byte).unwrap(), 1, "the response's headers");
        head.push(byte[0]);
    }
    let head = String::from_utf8_lossy(&head).to_lowercase();
    assert!(head.starts_with("http/1.1 200") && head.contains("content-length: 0"), "{head}");
    // A live client, and a segment read slowly.
    let mut live = TcpStream::connect(&addr).unwrap();
    write!(live, "GET /live HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    live.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut got = vec![0u8; 64 << 10];
    assert!(live.read(&mut got).unwrap() > 0, "the live stream's start");
    std::fs::write(out.join("segment_000099.ztm"), vec![7u8; 32 << 20]).unwrap();
    let mut slow = TcpStream::connect(&addr).unwrap();
    write!(slow, "GET /segments/segment_000099.ztm HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    slow.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut stopped = TcpStream::connect(&addr).unwrap();
    write!(stopped, "GET /segments/segment_000099.ztm HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();

    // 64 KiB every 100 ms for 4 s: about 2.5 MiB of the 32, and data to the end. (It reads at
    // once: a client that takes nothing for the 1 s timeout is a stalled one.)
    let (mut taken, mut chunk) = (0usize, vec![0u8; 64 << 10]);
    for _ in 0..40 {
        std::thread::sleep(Duration::from_millis(100));
        let n = slow.read(&mut chunk).unwrap();
        assert!(n > 0, "the slow download was cut off after {taken} bytes");
        taken += n;
    }
    assert!(taken < 32 << 20);
    assert_closed_by_daemon(&kept, Duration::from_secs(20), "a kept-alive connection with no next request");
    // The stopped client was closed (its socket still holds what the kernel had buffered,
    // then ends), and only it: the slow one goes on.
    wait_for("the stalled download closed", Duration::from_secs(20), || {
        metric(&addr, "http_stalled_closed_total") == 1
    });
    stopped.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut rest = 0usize;
    loop {
        match stopped.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => rest += n,
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => break,
            Err(e) => panic!("the stalled download after {rest} bytes: {e}"),
        }
    }
    assert!(rest < 16 << 20, "the stalled download got {rest} bytes, as if it had not been closed");
    assert!(slow.read(&mut chunk).unwrap() > 0, "the slow download goes on");
    drop(slow);
    // The live stream, idle for three timeouts, takes the next frame.
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, 0));
    assert!(live.read(&mut got).unwrap() > 0, "the live stream goes on after the pause");
    assert_eq!(metric(&addr, "http_idle_closed_total"), 1, "the kept-alive connection alone");
    assert_eq!(metric(&addr, "http_stalled_closed_total"), 1, "the stopped download alone");
    drop((s, live, stopped));
    sigterm(&mut d);
}

/// A large frame followed by many small ones: while the large one is coded the small ones
/// overtake it, and the mux must hold them back to keep frame order. It holds at most the
/// reorder window's worth (before the window, every frame that arrived meanwhile: over 40 of
/// these 60), and every frame still comes out, in order.
#[test]
fn a_slow_frame_holds_back_a_bounded_number_of_frames() {
    let (watch, out) = dirs("window");
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(6, 0));
    for i in 0..60u32 {
        send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, i));
    }
    drop(s);
    let addr = d.addr.clone();
    wait_for("61 frames coded", Duration::from_secs(120), || metric(&addr, "frames_coded_total") == 61);
    let (held, window) = (metric(&addr, "queue_depth_mux_max"), metric(&addr, "reorder_window"));
    sigterm(&mut d);
    assert!(window > 0 && held <= window, "the mux held {held} frames, window {window}");
    let frames = segment_frames(&out);
    assert_eq!(frames.iter().map(|f| f.0).collect::<Vec<_>>(), (0..61).collect::<Vec<_>>());
}

/// A segment that cannot be written stops the daemon with an error that names it, instead of
/// leaving it running with nowhere to put frames (it used to wait forever); the segments
/// closed before are complete.
#[test]
fn a_segment_write_failure_stops_the_daemon() {
    let (watch, out) = dirs("diskfull");
    // Where segment 1 would be written, a directory: creating the file fails, even as root.
    std::fs::create_dir_all(out.join(".segment_000001.ztm.partial")).unwrap();
    let (mut d, mut s) = start_tcp(&watch, &out, &[]);
    for i in 0..8u32 {
        send_frame(&mut s, &ztmesh::mesh::synth::remeshed_blob(2, i));
    }
    let status = wait_exit(&mut d.child, "the daemon kept running after a failed segment write");
    drop(s);
    let log = d.stderr.lock().unwrap().clone();
    assert!(!status.success(), "{status}: {log}");
    assert!(log.contains(".segment_000001.ztm.partial"), "{log}");
    let (_, frames, issues) = container::read_all(std::fs::read(out.join("segment_000000.ztm")).unwrap()).unwrap();
    assert!(issues.is_empty(), "{issues:?}");
    assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
}

/// `serve` with `args` after a watched directory, an output directory and a free port, which
/// must fail at start: its standard error. One that starts instead is stopped within 30 s and
/// fails the test (waiting on it would hang the suite).
fn refused_at_start(watch: &Path, out: &Path, args: &[&str]) -> String {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["serve", "--watch", watch.to_str().unwrap(), "--out", out.to_str().unwrap(), "--listen", "127.0.0.1:0"])
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if t.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{args:?}: the daemon started");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(!status.success(), "{args:?}: {err}");
    err
}

/// The daemon's own sizes are checked before it starts: each names itself and its range
/// (a relay buffer of 10^12 frames used to be an allocation failure at start).
#[test]
fn out_of_range_sizes_are_refused_by_name() {
    let (watch, out) = dirs("sizes");
    for (flag, v) in [
        ("--relay-buffer", "0"),
        ("--relay-buffer", "1000000000000"),
        ("--max-clients", "0"),
        ("--in-flight", "100000"),
        ("--queue", "0"),
        ("--fps", "0"),
        ("--segment-frames", "0"),
        ("--segment-seconds", "1e30"),
        ("--segment-seconds", "0"),
        ("--max-ingest-connections", "0"),
        ("--max-frame-mib", "0"),
        ("--max-frame-mib", "5000"),
        ("--keep-segments", "0"),
        ("--keep-mib", "0"),
        ("--keep-mib", "2000000000"),
        ("--settle-ms", "600001"),
    ] {
        let err = refused_at_start(&watch, &out, &[flag, v]);
        assert!(err.contains(flag.trim_start_matches('-')) && err.contains("outside"), "{flag} {v}: {err}");
    }
    // A base-mesh size that no frame can be coded at is refused at start, not counted as
    // every frame's malformation (it was, from the flag and from a config file alike).
    let config = watch.join("base.toml");
    std::fs::write(&config, "base_ratio = 1.5\n").unwrap();
    for (args, what) in [
        (&["--base-ratio", "0"][..], "base ratio 0 is outside"),
        (&["--base-faces", "0"], "base face count 0 is outside"),
        (&["--config", config.to_str().unwrap()], "base ratio 1.5 is outside"),
    ] {
        let err = refused_at_start(&watch, &out, args);
        assert!(err.contains(what), "{args:?}: {err}");
    }
}

#[test]
fn config_file_is_read_and_flags_override_it() {
    let (watch, out) = dirs("cfg");
    let cfg = watch.parent().unwrap().join("serve.toml");
    std::fs::write(
        &cfg,
        format!("watch = {:?}\nout = {:?}\nsegment-frames = 2\nlevels = 1\nlisten = \"127.0.0.1:1\"\n", watch, out),
    )
    .unwrap();
    // The file's listen address (port 1) would fail; the flag wins.
    let mut child = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
        .args(["serve", "--config", cfg.to_str().unwrap(), "--listen", "127.0.0.1:0", "--settle-ms", "50"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    assert!(line.contains("listening"), "{line}");
    for i in 0..3u32 {
        ztmesh::mesh::save(&ztmesh::mesh::synth::remeshed_blob(2, i), &watch.join(format!("f_{i:03}.ply"))).unwrap();
    }
    let addr = line.trim().rsplit("http://").next().unwrap().to_string();
    wait_for("three frames", Duration::from_secs(60), || metric(&addr, "frames_coded_total") == 3);
    let mut d = Daemon { child, addr, ingest: None, stderr: Default::default() };
    sigterm(&mut d);
    let frames = segment_frames(&out);
    assert_eq!(frames.len(), 3);
    let segments =
        std::fs::read_dir(&out).unwrap().filter(|e| e.as_ref().unwrap().file_name() != "ingested.tsv").count();
    assert_eq!(segments, 2, "segment-frames = 2 from the file");
    // An unknown key is an error that names it.
    std::fs::write(&cfg, "bogus = 1\nout = \"x\"\n").unwrap();
    let o =
        Command::new(env!("CARGO_BIN_EXE_ztmesh")).args(["serve", "--config", cfg.to_str().unwrap()]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("bogus"));
    // So is a tangential delay beyond the header's 3 bits (limits::MAX_PASS_DELAY).
    std::fs::write(&cfg, "tangent-delay = 8\nout = \"x\"\n").unwrap();
    let o =
        Command::new(env!("CARGO_BIN_EXE_ztmesh")).args(["serve", "--config", cfg.to_str().unwrap()]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("tangent"), "{o:?}");
    // And frame threads of 0.
    std::fs::write(&cfg, "frame-threads = 0\nout = \"x\"\n").unwrap();
    let o =
        Command::new(env!("CARGO_BIN_EXE_ztmesh")).args(["serve", "--config", cfg.to_str().unwrap()]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("frame_threads"), "{o:?}");
    // The retention keys are read (0 is refused by name, as the flag is).
    for key in ["keep-segments", "keep_mib"] {
        std::fs::write(&cfg, format!("{key} = 0\nout = {out:?}\nwatch = {watch:?}\nlisten = \"127.0.0.1:0\"\n"))
            .unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_ztmesh"))
            .args(["serve", "--config", cfg.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(&key.replace('_', "-")) && err.contains("outside"), "{key}: {err}");
    }
}
