//! The `ztmesh` command line: parses arguments and calls the library.

mod cli;
use cli::out;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use ztmesh::Result;

#[derive(Parser)]
#[command(name = "ztmesh", version, about = "Zerotree codec for dynamic meshes (subdivision-wavelet displacements)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Encode a mesh, a directory of numbered frames or a printf pattern (frame_%04d.ply) into
    /// one stream (.ztm, or .glb carriage).
    Encode(cli::encode::EncodeArgs),
    /// Decode a stream into meshes (.ply, .obj or .glb by extension); a sequence needs a pattern
    /// such as out_%04d.ply.
    Decode(cli::decode::DecodeArgs),
    /// Print a stream's sequence header, its frames, and one frame's per-pass statistics.
    Info(cli::info::InfoArgs),
    /// Drop passes per frame without re-encoding.
    Truncate(cli::truncate::TruncateArgs),
    /// Check every CRC and report, per frame, what decodes. Exits non-zero on any damage.
    Verify {
        /// A .ztm or GLB stream; `-` reads a .ztm stream from standard input, reporting each
        /// frame as it arrives.
        input: PathBuf,
    },
    /// Write one frame's quantized coefficients, parent edges and base faces as NumPy .npz.
    DumpCoeffs(cli::dump_coeffs::DumpCoeffsArgs),
    /// D1/D2 PSNR and Hausdorff distance between a reference mesh and a distorted one.
    Metrics(cli::metrics::MetricsArgs),
    /// Bjøntegaard delta rate and PSNR of TEST against ANCHOR (CSV files with a rate column
    /// and d1_psnr / d2_psnr / psnr columns).
    Bdrate(cli::metrics::BdrateArgs),
    /// Rate-distortion evaluation: encode every frame at each rate point, decode after every
    /// pass, measure D1/D2 PSNR; writes rd.csv, rd.json, rd.svg and rd.png.
    Eval(cli::eval::EvalArgs),
    /// Draw RD curves (SVG or PNG) from rd.csv files or other codecs' CSV.
    Plot(cli::eval::PlotArgs),
    /// Render a decoded frame after several pass counts, plus a contact sheet (headless).
    Render(cli::eval::RenderArgs),
    /// Send frame files to a daemon's TCP ingest (`serve --tcp`), each kept until the daemon
    /// says it is stored in a closed segment or rejected; after a broken connection the ones
    /// with no receipt are sent again. Exits non-zero unless every frame is stored
    Send(cli::send::SendArgs),
    /// Run the transcoder daemon: ingest frames, code them, write rolling segments, relay live.
    ///
    /// The encoder flags (--levels, --qp, --fit-iterations, ...) apply to every frame. Speed:
    /// on a 2-core machine the defaults code about 14-20 frames/s of 20k-vertex capture frames;
    /// `--levels 2 --fit-iterations 0` about twice as many, for some 3 dB of D1 PSNR at the
    /// lossless point (README, "The daemon"). SIGINT or SIGTERM drains the frames in flight,
    /// closes the segment and exits 0.
    Serve(cli::serve::ServeArgs),
    /// Encode and decode a generated animated surface, pass by pass, and write the results.
    Demo {
        /// Where to write the demo's files.
        #[arg(short, long, default_value = "ztmesh-demo")]
        output: PathBuf,
    },
}

fn run(cli: Cli, matches: Option<clap::ArgMatches>) -> Result<()> {
    let matches = matches.and_then(|m| m.subcommand_matches("serve").cloned());
    match cli.command {
        Command::Encode(a) => cli::encode::run(a)?,
        Command::Decode(a) => cli::decode::run(a)?,
        Command::Info(a) => cli::info::run(a)?,
        Command::Truncate(a) => cli::truncate::run(a)?,
        Command::Send(a) => cli::send::run(a)?,
        Command::Verify { input } => cli::verify::run(input)?,
        Command::DumpCoeffs(a) => cli::dump_coeffs::run(a)?,
        Command::Metrics(a) => cli::metrics::run_metrics(a)?,
        Command::Serve(a) => cli::serve::run(a, matches.as_ref())?,
        Command::Bdrate(a) => cli::metrics::run_bdrate(a)?,
        Command::Eval(a) => cli::eval::run_eval(a)?,
        Command::Plot(a) => cli::eval::run_plot(a)?,
        Command::Render(a) => cli::eval::run_render(a)?,
        Command::Demo { output } => {
            let table = ztmesh::demo::run(&output)?;
            out!("{table}");
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    // Before any thread starts: freed frame buffers stay in the heap for the next frame.
    cli::memory::keep_freed_memory();
    let matches = <Cli as clap::CommandFactory>::command().get_matches();
    let cli = match <Cli as clap::FromArgMatches>::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    match run(cli, Some(matches)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ztmesh: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    /// clap's own consistency checks over every subcommand: two arguments with one id or one
    /// flag (as `dump-coeffs` had, its frame index and the encoder's `--frame` both named
    /// `frame`, which made every `dump-coeffs` run fail), a bad default, and so on.
    #[test]
    fn command_line_definition_is_consistent() {
        <super::Cli as clap::CommandFactory>::command().debug_assert();
    }

    /// Every argument of every subcommand says what it is in `--help` (an argument without a
    /// doc comment shows a bare name there, as `metrics` and `bdrate` showed their files).
    #[test]
    fn every_argument_has_help() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments() {
                let id = arg.get_id().as_str();
                if id != "help" && id != "version" && arg.get_help().is_none() && arg.get_long_help().is_none() {
                    missing.push(format!("{path} {id}"));
                }
            }
            for sub in cmd.get_subcommands() {
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        walk(&<super::Cli as clap::CommandFactory>::command(), "ztmesh", &mut missing);
        assert!(missing.is_empty(), "arguments without help: {missing:?}");
    }

    /// The README's synopses (`ztmesh CMD …` lines in its `sh` blocks, with their indented
    /// continuation lines) name only flags the command has, and every flag of every command is
    /// named somewhere in the README: the docs and the CLI cannot drift apart unseen.
    #[test]
    fn the_readme_names_every_flag_and_only_real_ones() {
        let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
        let cli = <super::Cli as clap::CommandFactory>::command();
        let flags_of = |cmd: &clap::Command| -> Vec<String> {
            cmd.get_arguments().filter_map(|a| a.get_long()).map(|l| format!("--{l}")).collect()
        };
        // `--flag` tokens of a synopsis line (`[--qp 16 | --qp N,T,B]`, `(--passes K | …)`).
        let flags_in = |line: &str| -> Vec<String> {
            let mut out = Vec::new();
            let mut rest = line;
            while let Some(at) = rest.find("--") {
                let name: String = rest[at + 2..].chars().take_while(|c| c.is_ascii_lowercase() || *c == '-').collect();
                if !name.is_empty() {
                    out.push(format!("--{name}"));
                }
                rest = &rest[at + 2 + name.len()..];
            }
            out
        };
        let mut wrong = Vec::new();
        let mut short_in_synopsis: Vec<(String, char)> = Vec::new();
        let mut synopses = 0;
        let mut current: Option<&clap::Command> = None;
        let mut in_sh = false;
        for line in readme.lines() {
            if line.starts_with("```") {
                in_sh = line == "```sh";
                current = None;
                continue;
            }
            if !in_sh {
                continue;
            }
            if let Some(rest) = line.strip_prefix("ztmesh ") {
                let name = rest.split_whitespace().next().unwrap_or("");
                current = cli.get_subcommands().find(|c| c.get_name() == name);
                synopses += current.is_some() as usize;
            } else if !line.starts_with(' ') {
                current = None;
            }
            let Some(cmd) = current else { continue };
            // A comment after the synopsis (`# or ?bytes=B`, or a note set off by spaces:
            // `    (to serve --tcp, …)`) is prose, not flags.
            let code = line.split(" #").next().unwrap().split("    (").next().unwrap();
            for w in code.split_whitespace() {
                let w = w.trim_start_matches(['[', '(']).trim_end_matches([']', ')']);
                if let Some(c) = w.strip_prefix('-').filter(|r| r.len() == 1).and_then(|r| r.chars().next()) {
                    short_in_synopsis.push((cmd.get_name().to_string(), c));
                }
            }
            let have = flags_of(cmd);
            for f in flags_in(code) {
                if f != "--help" && !have.contains(&f) {
                    wrong.push(format!("{} {f}", cmd.get_name()));
                }
            }
        }
        assert!(synopses >= 15, "the README's synopses were found ({synopses})");
        assert!(wrong.is_empty(), "the README's synopses name flags the CLI does not have: {wrong:?}");
        // Named: the flag as a whole word anywhere (`--kbps R`, `--kbps=R`, not `--kbps-max`),
        // or its short form in its command's synopsis (`-o OUT`).
        let as_word = |f: &str| {
            readme.match_indices(f).any(|(at, _)| {
                let next = readme[at + f.len()..].chars().next();
                !matches!(next, Some(c) if c.is_ascii_lowercase() || c == '-')
            })
        };
        let mut unnamed = Vec::new();
        for cmd in cli.get_subcommands() {
            for a in cmd.get_arguments() {
                let Some(long) = a.get_long() else { continue };
                let short_named =
                    a.get_short().is_some_and(|c| short_in_synopsis.contains(&(cmd.get_name().to_string(), c)));
                if long != "help" && !as_word(&format!("--{long}")) && !short_named {
                    unnamed.push(format!("{} --{long}", cmd.get_name()));
                }
            }
        }
        assert!(unnamed.is_empty(), "flags the README never names: {unnamed:?}");
    }
}
