//! `ztmesh send`: frame files to a daemon's TCP ingest, each until its receipt.

use clap::Args;
use std::path::PathBuf;
use ztmesh::io::frames;
use ztmesh::{Error, Result};

/// `ztmesh send`'s arguments.
#[derive(Args)]
pub struct SendArgs {
    /// The daemon's TCP ingest address (HOST:PORT).
    addr: String,
    /// A directory of numbered frames, a printf pattern (frame_%04d.ply) or one mesh file.
    input: PathBuf,
    /// Give up after this many seconds with no progress (no connection, no receipt).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=86400))]
    wait_secs: u64,
}

/// Runs `send`.
pub fn run(a: SendArgs) -> Result<()> {
    let SendArgs { addr, input, wait_secs } = a;
    use ztmesh::daemon::send::{Outcome, Progress, send_frames};
    let files = frames::expand_inputs(&input)?;
    let r = send_frames(&addr, &files, std::time::Duration::from_secs(wait_secs), |p| match p {
        Progress::Connected { n, pending } if n > 1 => {
            eprintln!("ztmesh send: connected again ({n}), sending the {pending} frames with no receipt")
        }
        Progress::Connected { .. } => {}
        Progress::Sent { waiting } if waiting > 0 => {
            eprintln!("ztmesh send: all sent; waiting for {waiting} receipts (a frame's comes when its segment closes)")
        }
        Progress::Sent { .. } => {}
        Progress::Outcome(i, Outcome::Stored { segment, index }) => {
            out!("{}: stored, frame {index} of {segment}", files[i].display())
        }
        Progress::Outcome(i, Outcome::Rejected { reason }) => {
            out!("{}: REJECTED: {reason}", files[i].display())
        }
    })?;
    for (i, o) in r.outcomes.iter().enumerate() {
        if o.is_none() {
            out!("{}: unconfirmed", files[i].display());
        }
    }
    out!(
        "{} frames: {} stored, {} rejected, {} unconfirmed ({} connections)",
        files.len(),
        r.stored(),
        r.rejected(),
        r.unconfirmed(),
        r.connections
    );
    if let Some(status) = &r.http_answer {
        return Err(Error::Config(format!(
            "send: {addr} answered as an HTTP server ({status:?}): that is the relay's --listen address, not the daemon's TCP ingest (--tcp)"
        )));
    }
    if r.connections == 0 {
        let why = r.connect_error.as_deref().unwrap_or("no address to try");
        return Err(Error::Config(format!("send: no connection to {addr} in {wait_secs} s ({why}): nothing was sent")));
    }
    if r.unconfirmed() > 0 {
        // Not lost, perhaps: in a segment still open, or the daemon out of reach.
        eprintln!(
            "ztmesh send: {} frames have no receipt after {wait_secs} s without progress: their segment is still open (the daemon closes it after --segment-frames frames, --segment-seconds or at shutdown), or the daemon is out of reach; send them again to be sure",
            r.unconfirmed()
        );
    }
    if r.stored() < files.len() {
        return Err(Error::Config(format!(
            "send: {} of {} frames not stored ({} rejected, {} unconfirmed)",
            files.len() - r.stored(),
            files.len(),
            r.rejected(),
            r.unconfirmed()
        )));
    }
    Ok(())
}
