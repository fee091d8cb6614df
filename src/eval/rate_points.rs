//! Rate points: the encoder settings one RD curve is measured at.
//!
//! A rate point fixes what the V-DMC CTC varies between r1 and r5: the displacement QP, the
//! base-mesh decimation ratio, the subdivision levels and the position bit depth. The zerotree
//! passes then give one RD point per pass within each rate point (the paper's Fig. 10).

use crate::EncoderConfig;
use crate::remesh::BaseTarget;
use crate::wavelet::DisplacementFrame;

/// One rate point.
#[derive(Clone, Debug, PartialEq)]
pub struct RatePoint {
    /// The name that rows and plots show.
    pub name: String,
    /// QP of every coded component.
    pub qp: i32,
    /// Base-mesh faces as a fraction of the input faces.
    pub base_ratio: f64,
    /// Subdivision levels.
    pub levels: u8,
    /// Bits per base-mesh coordinate.
    pub bitdepth: u8,
    /// Displacement coordinates.
    pub frame: DisplacementFrame,
}

impl RatePoint {
    /// `base` with this rate point's settings applied; everything else (profile, update weight)
    /// comes from `base`.
    pub fn config(&self, base: &EncoderConfig) -> EncoderConfig {
        EncoderConfig {
            qp: [self.qp; 3],
            base: BaseTarget::Ratio(self.base_ratio),
            levels: self.levels,
            bitdepth: self.bitdepth,
            frame: self.frame,
            max_passes: None,
            ..base.clone()
        }
    }
}

fn point(name: &str, qp: i32, base_ratio: f64, bitdepth: u8, levels: u8) -> RatePoint {
    RatePoint { name: name.into(), qp, base_ratio, levels, bitdepth, frame: DisplacementFrame::default() }
}

/// The preset names [`preset`] knows.
pub const PRESETS: &[&str] = &["ctc", "ctc-basketball", "ctc-mitch", "default", "quick"];

/// A named preset. `ctc` picks the V-DMC CTC all-intra table (`../shared/REFERENCE.md`) of the
/// sequence whose name `sequence` contains (basketball or mitch), and `default` for any other.
///
/// The CTC rows give QP / decimation / bit depth with two subdivision levels. ztmesh's QP is
/// relative to the grid, like the TM's, so a row means the same step in world units here; the
/// CTC's 1-D mode is not used (every component is coded, in the local frame). With normal
/// projection the tangential components carry about 1% of the displacement energy (README,
/// "Front-end measurements"); a CSV rate point with `frame` = `normal` drops them.
pub fn preset(name: &str, sequence: &str) -> Option<Vec<RatePoint>> {
    let seq = sequence.to_ascii_lowercase();
    Some(match name {
        "ctc" if seq.contains("basketball") => return preset("ctc-basketball", sequence),
        "ctc" if seq.contains("mitch") => return preset("ctc-mitch", sequence),
        "ctc" => return preset("default", sequence),
        "ctc-basketball" => vec![
            point("r1", 32, 0.03, 10, 2),
            point("r2", 28, 0.03, 11, 2),
            point("r3", 22, 0.06, 11, 2),
            point("r4", 23, 0.12, 11, 2),
            point("r5", 22, 0.12, 11, 2),
        ],
        "ctc-mitch" => vec![
            point("r1", 27, 0.03, 11, 2),
            point("r2", 29, 0.06, 10, 2),
            point("r3", 31, 0.12, 10, 2),
            point("r4", 27, 0.12, 11, 2),
            point("r5", 27, 0.24, 11, 2),
        ],
        // A QP ladder at the default base size and bit depth, three levels.
        "default" => vec![
            point("r1", 34, 0.06, 12, 3),
            point("r2", 28, 0.06, 12, 3),
            point("r3", 22, 0.06, 12, 3),
            point("r4", 16, 0.06, 12, 3),
            point("r5", 10, 0.06, 12, 3),
        ],
        // Two cheap points for smoke tests and demos.
        "quick" => vec![point("q1", 28, 0.06, 12, 2), point("q2", 16, 0.06, 12, 2)],
        _ => return None,
    })
}

/// Parses a rate-point CSV: a header naming the columns `name, qp, base_ratio, levels,
/// bitdepth` and optionally `frame` (`global`, `local` or `normal`), in any order, then one
/// row per rate point. Lines starting with `#` are comments.
pub fn parse(text: &str) -> Result<Vec<RatePoint>, String> {
    let table = crate::io::csv::parse(text, "rate points")?;
    let header = &table.header;
    let need = |name: &str| table.column(name).ok_or(format!("rate points: no `{name}` column"));
    let (c_name, c_qp, c_ratio, c_levels, c_depth) =
        (need("name")?, need("qp")?, need("base_ratio")?, need("levels")?, need("bitdepth")?);
    let c_frame = table.column("frame");
    let mut points = Vec::new();
    for r in &table.rows {
        let row = r.line;
        let cell = |i: usize| r.get(i).ok_or(format!("rate points: line {row}: too few columns"));
        let num = |i: usize| -> Result<f64, String> {
            let c = cell(i)?;
            c.parse::<f64>().map_err(|_| format!("rate points: line {row}: `{c}` is not a number"))
        };
        let int = |i: usize, lo: f64, hi: f64| -> Result<f64, String> {
            let v = num(i)?;
            if v.fract() != 0.0 || !(lo..=hi).contains(&v) {
                return Err(format!("rate points: line {row}: {} {v} is not an integer in [{lo}, {hi}]", header[i]));
            }
            Ok(v)
        };
        let ratio = num(c_ratio)?;
        if !(ratio > 0.0 && ratio <= 1.0) {
            return Err(format!("rate points: line {row}: base_ratio {ratio} is outside (0, 1]"));
        }
        let frame = match c_frame.map(cell).transpose()? {
            None | Some("local") => DisplacementFrame::Local,
            Some("global") => DisplacementFrame::Global,
            Some("normal") => DisplacementFrame::Normal,
            Some(other) => {
                return Err(format!("rate points: line {row}: frame `{other}` is not global, local or normal"));
            }
        };
        points.push(RatePoint {
            name: cell(c_name)?.to_string(),
            qp: int(c_qp, *crate::limits::QP_RANGE.start() as f64, *crate::limits::QP_RANGE.end() as f64)? as i32,
            base_ratio: ratio,
            levels: int(c_levels, 0.0, crate::limits::MAX_LEVELS as f64)? as u8,
            bitdepth: int(
                c_depth,
                *crate::limits::BITDEPTH_RANGE.start() as f64,
                *crate::limits::BITDEPTH_RANGE.end() as f64,
            )? as u8,
            frame,
        });
    }
    if points.is_empty() {
        return Err("rate points: no rows".into());
    }
    let mut names: Vec<&str> = points.iter().map(|p| p.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!("rate points: `{}` appears twice", w[0]));
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ctc_follows_the_sequence_name() {
        let b = preset("ctc", "/data/basketball_player").unwrap();
        assert_eq!((b[0].qp, b[0].base_ratio, b[0].bitdepth, b[0].levels), (32, 0.03, 10, 2));
        let m = preset("ctc", "Mitch").unwrap();
        assert_eq!(m[4].base_ratio, 0.24);
        assert_eq!(preset("ctc", "samba"), preset("default", ""));
        assert!(preset("nope", "").is_none());
        for p in PRESETS {
            for r in preset(p, "").unwrap() {
                r.config(&EncoderConfig::default()).validate().unwrap();
            }
        }
    }

    #[test]
    fn parses_and_rejects() {
        let p = parse("# mine\nqp,name,levels,base_ratio,bitdepth,frame\n22,a,2,0.05,11,global\n30,b,3,0.1,12,local\n")
            .unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!((p[0].name.as_str(), p[0].qp, p[0].levels, p[0].frame), ("a", 22, 2, DisplacementFrame::Global));
        assert_eq!(p[1].config(&EncoderConfig::default()).base, BaseTarget::Ratio(0.1));
        let h = "name,qp,base_ratio,levels,bitdepth\n";
        assert!(parse("name,qp\n").unwrap_err().contains("base_ratio"));
        assert!(parse(&format!("{h}a,99,0.1,2,12\n")).unwrap_err().contains("qp"));
        assert!(parse(&format!("{h}a,22,0,2,12\n")).unwrap_err().contains("base_ratio"));
        assert!(parse(&format!("{h}a,22,0.1,2.5,12\n")).unwrap_err().contains("levels"));
        assert!(parse(&format!("{h}a,22,0.1,2\n")).unwrap_err().contains("too few"));
        assert!(parse(&format!("{h}a,22,0.1,2,12\na,20,0.1,2,12\n")).unwrap_err().contains("twice"));
        assert!(parse(h).unwrap_err().contains("no rows"));
        // Quoted names, errors by the file's line.
        let p = parse(&format!("{h}\"low, 3%\",22,0.03,2,12\n")).unwrap();
        assert_eq!(p[0].name, "low, 3%");
        assert!(parse(&format!("{h}\n# note\na,22,0.1,2.5,12\n")).unwrap_err().contains("line 4"));
    }
}
