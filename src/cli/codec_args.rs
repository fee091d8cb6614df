//! The encoder's flags, one set for every command that encodes.

use clap::{Args, ValueEnum};
use ztmesh::remesh::BaseTarget;
use ztmesh::wavelet::DisplacementFrame;
use ztmesh::{EncoderConfig, Error, Result};

#[derive(Clone, Copy, ValueEnum)]
pub enum FrameArg {
    Global,
    Local,
    Normal,
}

/// The encoder's settings, shared by `encode`, `dump-coeffs` and `serve`.
#[derive(Args)]
pub struct CodecArgs {
    /// Subdivision levels [0, 6].
    #[arg(long, default_value_t = 3)]
    pub levels: u8,
    /// QP, one value or three comma-separated (normal,tangent,bitangent or x,y,z) [0, 51].
    #[arg(long, default_value = "16", value_delimiter = ',')]
    pub qp: Vec<i32>,
    /// Position bit depth [6, 16].
    #[arg(long, default_value_t = 12)]
    pub bitdepth: u8,
    /// Base mesh size as a fraction of the input faces, in (0, 1].
    #[arg(long, conflicts_with = "base_faces")]
    pub base_ratio: Option<f64>,
    /// Base mesh size as a face count.
    #[arg(long)]
    pub base_faces: Option<usize>,
    /// Stop after this many passes (default: all, lossless).
    #[arg(long)]
    pub passes: Option<u32>,
    /// Lifting update weight in [0, 1] (0 disables the update step).
    #[arg(long, default_value_t = 0.125)]
    pub update_weight: f32,
    /// Displacement coordinates.
    #[arg(long, value_enum, default_value = "local")]
    pub frame: FrameArg,
    /// Local frame, profile ctx: how many passes the tangent and bitangent components run
    /// behind the normal one, in [0, 7] (a cut stream holds them 2^N times coarser; the
    /// lossless point is the same).
    #[arg(long, default_value_t = ztmesh::codec::encode::DEFAULT_TANGENT_DELAY,
          value_parser = clap::value_parser!(u8).range(0..=ztmesh::limits::MAX_PASS_DELAY as i64))]
    pub tangent_delay: u8,
    /// Zerotree coding profile: context-modelled (ctx) or the paper's plain coder.
    #[arg(long, value_enum, default_value = "ctx")]
    pub profile: ProfileArg,
    /// Base-mesh fitting rounds (0: no fitting; the base stays where decimation put it).
    #[arg(long, default_value_t = 2)]
    pub fit_iterations: u8,
    /// Subdivision level the fit measures the surface on, in [1, 6], capped by --levels (2: a
    /// quarter of the level-3 queries; 3 fits a little closer at L = 3 for more time).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=6))]
    pub fit_level: u8,
    /// How subdivided vertices find the input surface: along their normal (falling back to the
    /// closest point), or the closest point.
    #[arg(long, value_enum, default_value = "normal")]
    pub displace: DisplaceArg,
    /// Threads for one frame's surface queries, and for rate control's D1 measurements (the
    /// output is the same for any number).
    /// Default: `encode` gives each frame the cores left over when its frames are coded one
    /// per core (a lone mesh gets them all); elsewhere 1.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub frame_threads: Option<u16>,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum DisplaceArg {
    Normal,
    Closest,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ProfileArg {
    Ctx,
    Paper,
}

impl CodecArgs {
    /// The encoder configuration these flags give, checked.
    pub fn config(&self) -> Result<EncoderConfig> {
        let qp = match self.qp.as_slice() {
            [q] => [*q; 3],
            [a, b, c] => [*a, *b, *c],
            other => return Err(Error::Config(format!("--qp takes 1 or 3 values, got {}", other.len()))),
        };
        let base = match (self.base_ratio, self.base_faces) {
            (_, Some(n)) => BaseTarget::Faces(n),
            (Some(r), None) => BaseTarget::Ratio(r),
            (None, None) => BaseTarget::default(),
        };
        let frame = match self.frame {
            FrameArg::Global => DisplacementFrame::Global,
            FrameArg::Local => DisplacementFrame::Local,
            FrameArg::Normal => DisplacementFrame::Normal,
        };
        // Normal mode codes one component: a second and third QP that differ from the first
        // would be dropped unread.
        if frame == DisplacementFrame::Normal && qp.iter().any(|&q| q != qp[0]) {
            return Err(Error::Config(format!(
                "--qp {}: --frame normal codes the normal component only; give one QP",
                self.qp.iter().map(|q| q.to_string()).collect::<Vec<_>>().join(",")
            )));
        }
        let cfg = EncoderConfig {
            levels: self.levels,
            bitdepth: self.bitdepth,
            qp,
            base,
            max_passes: self.passes,
            update_weight: self.update_weight,
            frame,
            tangent_delay: self.tangent_delay,
            profile: match self.profile {
                ProfileArg::Ctx => ztmesh::zerotree::Profile::Ctx,
                ProfileArg::Paper => ztmesh::zerotree::Profile::Paper,
            },
            fit: ztmesh::remesh::FitConfig { iterations: self.fit_iterations, level: self.fit_level },
            displacement: match self.displace {
                DisplaceArg::Normal => ztmesh::remesh::DisplacementMethod::Normal,
                DisplaceArg::Closest => ztmesh::remesh::DisplacementMethod::Closest,
            },
            frame_threads: self.frame_threads.map_or(1, usize::from),
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Flags {
        #[command(flatten)]
        codec: CodecArgs,
    }

    /// No flags give the library's `EncoderConfig::default()`: a program using the library gets
    /// the stream `ztmesh encode` writes, and the README's one table of defaults holds for both.
    #[test]
    fn no_flags_give_the_librarys_defaults() {
        let cfg = Flags::parse_from(["ztmesh"]).codec.config().unwrap();
        assert_eq!(cfg, EncoderConfig::default());
    }

    /// The README's encoder flag table gives each flag's default as clap has it.
    #[test]
    fn the_readmes_flag_table_gives_clap_defaults() {
        let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
        let cmd = <Flags as clap::CommandFactory>::command();
        let mut checked = 0;
        for line in readme.lines().filter(|l| l.starts_with("| `--")) {
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            let Some(long) = cells[0].split('`').nth(1).and_then(|f| f.strip_prefix("--")) else { continue };
            let Some(arg) = cmd.get_arguments().find(|a| a.get_long() == Some(long)) else { continue };
            let Some(default) = arg.get_default_values().first() else { continue };
            let readme_default = cells.last().unwrap();
            assert_eq!(*readme_default, default.to_str().unwrap(), "README's default for --{long}");
            checked += 1;
        }
        assert!(checked >= 10, "the README's flag table was found ({checked} flags)");
    }
}
