//! The sending side of TCP ingest with receipts (`ztmesh send`): frame files to a daemon, each
//! kept until the daemon says it is stored or rejected.
//!
//! The sender opens with [`RECEIPTS_MAGIC`], sends every frame (a 4-byte big-endian length,
//! then the file), and reads the receipts as they come ([`super::ingest::Receipt`]). When the
//! connection breaks (the daemon restarted, say) it connects again and sends every frame that
//! has no receipt yet, in order, so a frame the daemon lost in a crash is sent again; one it had
//! stored but not yet confirmed may then be stored twice, never lost. It gives up after `wait`
//! with no progress: no connection, or no receipt. Frames whose segment the daemon has not
//! closed by then are reported as unconfirmed (a daemon with `--segment-seconds` closes
//! segments on time; otherwise the last ones wait for `--segment-frames` more frames or its
//! shutdown).

use super::ingest::RECEIPTS_MAGIC;
use crate::error::{Error, Result};
use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// What the daemon said of one frame file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Stream frame `index` of the closed segment file `segment`.
    Stored {
        /// The segment's file name.
        segment: String,
        /// The frame's index in the stream.
        index: u32,
    },
    /// Not coded, for `reason`.
    Rejected {
        /// Why: the daemon's reason, or the sender's own for a file it could not send.
        reason: String,
    },
}

/// Every file's outcome, in the order given; `None` for a file the daemon has not confirmed.
#[derive(Clone, Debug, Default)]
pub struct SendReport {
    /// Per file, in the order given: what the daemon said, or `None` with no receipt.
    pub outcomes: Vec<Option<Outcome>>,
    /// Connections made (more than one after a daemon restart).
    pub connections: usize,
    /// Why the last attempt to connect failed, if one did (`connection refused`, say): with
    /// no connection at all, it is why nothing was sent.
    pub connect_error: Option<String>,
    /// The status line of an HTTP server that answered instead of the daemon's TCP ingest
    /// (the relay's `--listen` address given for `--tcp`'s): sending stops at once.
    pub http_answer: Option<String>,
}

impl SendReport {
    /// Files the daemon stored in a closed segment.
    pub fn stored(&self) -> usize {
        self.outcomes.iter().filter(|o| matches!(o, Some(Outcome::Stored { .. }))).count()
    }

    /// Files the daemon rejected.
    pub fn rejected(&self) -> usize {
        self.outcomes.iter().filter(|o| matches!(o, Some(Outcome::Rejected { .. }))).count()
    }

    /// Files with no receipt.
    pub fn unconfirmed(&self) -> usize {
        self.outcomes.iter().filter(|o| o.is_none()).count()
    }
}

/// A receipt line: the frame's number on its connection and what became of it. `None` for a
/// line that is not a receipt (ignored, so the daemon may add other lines later).
pub fn parse_receipt(line: &str) -> Option<(u64, Outcome)> {
    let line = line.strip_suffix('\n').unwrap_or(line);
    let (kind, rest) = line.split_once(' ')?;
    match kind {
        "stored" => {
            let mut f = rest.split(' ');
            let (n, segment, index) = (f.next()?.parse().ok()?, f.next()?, f.next()?.parse().ok()?);
            f.next().is_none().then(|| (n, Outcome::Stored { segment: segment.to_string(), index }))
        }
        "rejected" => {
            let (n, reason) = rest.split_once(' ').unwrap_or((rest, ""));
            Some((n.parse().ok()?, Outcome::Rejected { reason: reason.to_string() }))
        }
        _ => None,
    }
}

/// What the receipt reader thread passes on.
enum Event {
    Line(String),
    Closed,
}

/// What [`send_frames`] reports as it goes.
#[derive(Debug)]
pub enum Progress<'a> {
    /// Connection `n` (from 1; more after a break) is open, to send `pending` frames.
    Connected {
        /// The connection's number, from 1.
        n: usize,
        /// Frames to send on it.
        pending: usize,
    },
    /// Every frame is sent on this connection; `waiting` of them have no receipt yet.
    Sent {
        /// Frames sent with no receipt yet.
        waiting: usize,
    },
    /// File `i`'s receipt (or the sender's own rejection of a file it cannot send).
    Outcome(usize, &'a Outcome),
}

/// Records file `i`'s outcome, the first one only; whether it was the first.
fn settle(report: &mut SendReport, on: &mut impl FnMut(Progress), i: usize, o: Outcome, last: &mut Instant) -> bool {
    if report.outcomes[i].is_some() {
        return false;
    }
    on(Progress::Outcome(i, &o));
    report.outcomes[i] = Some(o);
    *last = Instant::now();
    true
}

/// Sends `files` to the daemon's TCP ingest at `addr` and collects their receipts (see the
/// module docs), telling `on` what happens ([`Progress`]). An error only for what is wrong on
/// this side (an address that does not resolve); a file that cannot be read is reported as
/// rejected by the sender, and a daemon out of reach leaves files unconfirmed.
pub fn send_frames(addr: &str, files: &[PathBuf], wait: Duration, mut on: impl FnMut(Progress)) -> Result<SendReport> {
    let mut report =
        SendReport { outcomes: vec![None; files.len()], connections: 0, connect_error: None, http_answer: None };
    let mut last_progress = Instant::now();
    while report.unconfirmed() > 0 && last_progress.elapsed() < wait {
        let Some(stream) = connect(addr, wait.saturating_sub(last_progress.elapsed()), &mut report.connect_error)?
        else {
            break;
        };
        report.connections += 1;
        on(Progress::Connected { n: report.connections, pending: report.unconfirmed() });
        let (tx, rx) = mpsc::channel();
        let reader = stream.try_clone().map_err(|e| Error::io(format!("send {addr}"), e))?;
        std::thread::spawn(move || read_receipts(reader, tx));
        // This connection's frame n is file sent[n].
        let mut sent: Vec<usize> = Vec::new();
        // How many of `sent` have no receipt yet (kept as a count: a send may be long).
        let mut waiting = 0usize;
        let mut w = std::io::BufWriter::new(&stream);
        let mut broken = w.write_all(&RECEIPTS_MAGIC).is_err();
        let mut closed = false;
        for (i, file) in files.iter().enumerate() {
            if broken {
                break;
            }
            if report.outcomes[i].is_some() {
                continue;
            }
            let bytes = match std::fs::read(file) {
                Ok(b) if u32::try_from(b.len()).is_ok() => b,
                Ok(b) => {
                    let reason = format!("{} bytes: too large for a frame", b.len());
                    settle(&mut report, &mut on, i, Outcome::Rejected { reason }, &mut last_progress);
                    continue;
                }
                Err(e) => {
                    let reason = format!("cannot read it: {e}");
                    settle(&mut report, &mut on, i, Outcome::Rejected { reason }, &mut last_progress);
                    continue;
                }
            };
            sent.push(i);
            waiting += 1;
            broken = w.write_all(&(bytes.len() as u32).to_be_bytes()).and_then(|()| w.write_all(&bytes)).is_err();
            // Receipts read so far; the frames keep going out meanwhile.
            while let Ok(ev) = rx.try_recv() {
                match ev {
                    Event::Line(l) => {
                        waiting -= take_line(&l, &sent, &mut report, &mut on, &mut last_progress, &mut closed)
                    }
                    Event::Closed => closed = true,
                }
            }
            broken |= closed;
        }
        broken |= w.flush().is_err();
        drop(w);
        if !broken {
            on(Progress::Sent { waiting });
        }
        // The rest of this connection's receipts, while they keep coming.
        while !closed && waiting > 0 {
            let left = wait.saturating_sub(last_progress.elapsed());
            match rx.recv_timeout(left) {
                Ok(Event::Line(l)) => {
                    waiting -= take_line(&l, &sent, &mut report, &mut on, &mut last_progress, &mut closed)
                }
                Ok(Event::Closed) | Err(mpsc::RecvTimeoutError::Disconnected) => closed = true,
                Err(mpsc::RecvTimeoutError::Timeout) => break,
            }
        }
        let _ = stream.shutdown(std::net::Shutdown::Both);
        if report.http_answer.is_some() {
            // Not the daemon's ingest: sending again would only be answered the same way.
            break;
        }
        if !(broken || closed) {
            // Everything sent and no receipt for `wait`: the rest are in an open segment.
            break;
        }
        // The connection broke: what has no receipt goes again on a new one.
        std::thread::sleep(Duration::from_millis(200));
    }
    Ok(report)
}

/// One line from the other end: a receipt settles its file (1 when that was the file's first
/// outcome, the count of receipts still awaited going down by it); an HTTP status line says
/// the address is no ingest at all, and ends the connection (`closed`). Other lines are
/// ignored.
fn take_line(
    line: &str,
    sent: &[usize],
    report: &mut SendReport,
    on: &mut impl FnMut(Progress),
    last: &mut Instant,
    closed: &mut bool,
) -> usize {
    if line.starts_with("HTTP/") {
        report.http_answer = Some(line.trim_end().to_string());
        *closed = true;
        return 0;
    }
    match receipt_for(line, sent) {
        Some((i, o)) => settle(report, on, i, o, last) as usize,
        None => 0,
    }
}

/// The file a receipt line is about (`sent[n]` for frame n of the connection), with its outcome.
fn receipt_for(line: &str, sent: &[usize]) -> Option<(usize, Outcome)> {
    let (n, o) = parse_receipt(line)?;
    Some((*sent.get(usize::try_from(n).ok()?)?, o))
}

/// A connection to `addr`, trying again every 200 ms for up to `wait`; `None` if there is
/// none by then. Each failed attempt's error is left in `error`.
fn connect(addr: &str, wait: Duration, error: &mut Option<String>) -> Result<Option<TcpStream>> {
    use std::net::ToSocketAddrs;
    let addrs: Vec<_> =
        addr.to_socket_addrs().map_err(|e| Error::Config(format!("send: address {addr:?}: {e}")))?.collect();
    let until = Instant::now() + wait;
    loop {
        for a in &addrs {
            match TcpStream::connect_timeout(a, Duration::from_secs(5)) {
                Ok(s) => {
                    let _ = s.set_nodelay(true);
                    return Ok(Some(s));
                }
                Err(e) => *error = Some(format!("{a}: {e}")),
            }
        }
        if Instant::now() >= until {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Passes each line the daemon writes on, then [`Event::Closed`] at the end.
fn read_receipts(s: TcpStream, tx: mpsc::Sender<Event>) {
    let mut r = BufReader::new(s);
    let mut line = String::new();
    // A line longer than this is no receipt: the connection is treated as closed.
    const MAX_LINE: u64 = 4096;
    loop {
        line.clear();
        match std::io::Read::take(&mut r, MAX_LINE).read_line(&mut line) {
            Ok(0) | Err(_) => break,
            Ok(_) if !line.ends_with('\n') => break,
            Ok(_) => {
                if tx.send(Event::Line(std::mem::take(&mut line))).is_err() {
                    return;
                }
            }
        }
    }
    let _ = tx.send(Event::Closed);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn receipt_lines_parse_and_others_are_ignored() {
        assert_eq!(
            parse_receipt("stored 3 segment_000001.ztm 17\n"),
            Some((3, Outcome::Stored { segment: "segment_000001.ztm".into(), index: 17 }))
        );
        assert_eq!(
            parse_receipt("rejected 0 mesh: no faces left after cleaning\n"),
            Some((0, Outcome::Rejected { reason: "mesh: no faces left after cleaning".into() }))
        );
        for other in ["", "stored", "stored 1 s.ztm", "stored x s.ztm 1", "stored 1 s.ztm 2 3", "hello 1 2", "rejected"]
        {
            assert_eq!(parse_receipt(other), None, "{other:?}");
        }
    }

    proptest::proptest! {
        /// Any line parses or is ignored, never a panic; receipts as the daemon writes them
        /// (`ingest::Receipt`) read back as they were written.
        #[test]
        fn receipts_round_trip_and_other_lines_never_panic(
            junk in "\\PC{0,60}",
            n in proptest::num::u64::ANY,
            segment in "[a-z0-9_.]{1,24}",
            index in proptest::num::u32::ANY,
            reason in "[ -~]{0,40}",
        ) {
            let _ = parse_receipt(&junk);
            proptest::prop_assert_eq!(
                parse_receipt(&format!("stored {n} {segment} {index}\n")),
                Some((n, Outcome::Stored { segment: segment.clone(), index }))
            );
            proptest::prop_assert_eq!(
                parse_receipt(&format!("rejected {n} {reason}\n")),
                Some((n, Outcome::Rejected { reason: reason.clone() }))
            );
        }
    }
}
