//! Naming frames on disk: expanding an input into numbered frame files, and printf-style output
//! patterns (`out_%04d.ply`).

use crate::error::{Error, Result};
use crate::mesh::MeshFormat;
use std::path::{Path, PathBuf};

/// A `%d` / `%0Nd` pattern split around its one conversion.
struct Pattern<'a> {
    prefix: &'a str,
    width: usize,
    suffix: &'a str,
}

fn split_pattern(p: &str) -> Result<Option<Pattern<'_>>> {
    let Some(at) = p.find('%') else { return Ok(None) };
    let rest = &p[at + 1..];
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    let after = &rest[digits.len()..];
    if !after.starts_with('d') || after[1..].contains('%') {
        return Err(Error::Config(format!("{p}: a frame pattern has exactly one %d or %0Nd")));
    }
    let width = digits.parse().unwrap_or(0);
    Ok(Some(Pattern { prefix: &p[..at], width, suffix: &after[1..] }))
}

/// Whether a path names a printf-style pattern.
pub fn is_pattern(p: &Path) -> bool {
    p.to_str().is_some_and(|s| s.contains('%'))
}

/// Formats a pattern with a frame number; a path without `%` is returned as is.
pub fn format_pattern(pattern: &Path, n: u32) -> Result<PathBuf> {
    let s = pattern.to_str().ok_or_else(|| Error::Config("output pattern is not UTF-8".into()))?;
    match split_pattern(s)? {
        Some(p) => Ok(PathBuf::from(format!("{}{:0w$}{}", p.prefix, n, p.suffix, w = p.width))),
        None => Ok(pattern.to_path_buf()),
    }
}

/// The digits at the end of a file stem (`frame_0012.ply` → `0012`), if any.
fn stem_digits(path: &Path) -> Option<&str> {
    let stem = path.file_stem()?.to_str()?;
    let digits = stem.len() - stem.bytes().rev().take_while(u8::is_ascii_digit).count();
    Some(&stem[digits..]).filter(|d| !d.is_empty())
}

/// The trailing number of a file stem (`frame_0012` → 12); `None` where there is none or it
/// does not fit a `u64`. The daemon's watcher numbers its files by it too.
pub fn stem_number(path: &Path) -> Option<u64> {
    stem_digits(path)?.parse().ok()
}

/// A frame's number from its digits, or an error naming a file whose number is too large to
/// order (it would have been skipped, or taken for frame 0).
fn frame_number(digits: &str, path: &Path) -> Result<u64> {
    digits.parse().map_err(|_| {
        Error::Config(format!("{}: the frame number {digits} is too large (at most {})", path.display(), u64::MAX))
    })
}

/// The frame files an input names, in frame order: one mesh file; a directory (every mesh file
/// in it with a number at the end of its name, sorted by that number); or a printf pattern
/// (`frames/f_%04d.ply`: every file that matches, sorted by number).
pub fn expand_inputs(input: &Path) -> Result<Vec<PathBuf>> {
    let list = |dir: &Path| -> Result<Vec<PathBuf>> {
        let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        let mut v = Vec::new();
        for e in rd {
            v.push(e.map_err(|e| Error::io(dir, e))?.path());
        }
        Ok(v)
    };
    let mut frames: Vec<(u64, PathBuf)> = Vec::new();
    if let Some(s) = input.to_str().filter(|s| s.contains('%')) {
        let p = split_pattern(s)?.expect("contains %");
        let full = Path::new(s);
        let dir = full.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let file_prefix = Path::new(p.prefix).file_name().and_then(|f| f.to_str()).unwrap_or("");
        let file_prefix = if p.prefix.ends_with('/') { "" } else { file_prefix };
        for path in list(dir)? {
            let Some(name) = path.file_name().and_then(|n| n.to_str()) else { continue };
            let Some(mid) = name.strip_prefix(file_prefix).and_then(|r| r.strip_suffix(p.suffix)) else { continue };
            if mid.is_empty() || !mid.chars().all(|c| c.is_ascii_digit()) || (p.width > 0 && mid.len() != p.width) {
                continue;
            }
            frames.push((frame_number(mid, &path)?, path));
        }
    } else if input.is_dir() {
        for path in list(input)? {
            if MeshFormat::from_path(&path).is_some() {
                if let Some(digits) = stem_digits(&path) {
                    frames.push((frame_number(digits, &path)?, path));
                }
            }
        }
    } else {
        // One mesh: a missing or unreadable one is reported now, before any work is planned.
        std::fs::metadata(input).map_err(|e| Error::io(input, e))?;
        return Ok(vec![input.to_path_buf()]);
    }
    frames.sort();
    if frames.is_empty() {
        return Err(Error::Config(format!("{}: no numbered mesh files found", input.display())));
    }
    // Two files of one number are two sequences in one directory (`a_0001.ply`, `b_0001.ply`),
    // or one frame in two formats or spellings (`f_1.ply`, `f_01.ply`): taken as they were
    // listed they would interleave into one stream, so the input must name one.
    if let Some(w) = frames.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(Error::Config(format!(
            "{}: {} and {} are both frame {}; give a pattern (such as {}) that names one sequence",
            input.display(),
            w[0].1.display(),
            w[1].1.display(),
            w[0].0,
            suggested_pattern(&w[0].1),
        )));
    }
    Ok(frames.into_iter().map(|(_, p)| p).collect())
}

/// A pattern for the sequence `path` belongs to: its name with the trailing digits as `%0Nd`.
fn suggested_pattern(path: &Path) -> String {
    let (Some(digits), Some(name)) = (stem_digits(path), path.file_name().and_then(|n| n.to_str())) else {
        return "frame_%04d.ply".into();
    };
    let stem_end = name.len() - path.extension().map_or(0, |e| e.len() + 1);
    let at = stem_end - digits.len();
    let dir =
        path.parent().filter(|d| !d.as_os_str().is_empty()).map(|d| format!("{}/", d.display())).unwrap_or_default();
    format!("{dir}{}%0{}d{}", &name[..at], digits.len(), &name[stem_end..])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_patterns() {
        assert_eq!(format_pattern(Path::new("out_%04d.ply"), 7).unwrap(), PathBuf::from("out_0007.ply"));
        assert_eq!(format_pattern(Path::new("d/f%d.obj"), 12).unwrap(), PathBuf::from("d/f12.obj"));
        assert!(format_pattern(Path::new("a%s.ply"), 1).is_err());
        assert!(format_pattern(Path::new("a%d%d.ply"), 1).is_err());
    }

    #[test]
    fn a_missing_single_mesh_is_an_io_error_naming_it() {
        let e = expand_inputs(Path::new("no/such/mesh.ply")).unwrap_err();
        assert!(matches!(e, Error::Io { .. }) && e.to_string().starts_with("no/such/mesh.ply: "), "{e}");
    }

    #[test]
    fn verify_expand_directory_and_pattern() {
        let d = std::env::temp_dir().join(format!("ztmesh-frames-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        for n in [10, 2, 1] {
            std::fs::write(d.join(format!("f_{n:04}.ply")), b"").unwrap();
        }
        std::fs::write(d.join("notes.txt"), b"").unwrap();
        let got = expand_inputs(&d).unwrap();
        let names: Vec<_> = got.iter().map(|p| p.file_name().unwrap().to_str().unwrap().to_string()).collect();
        assert_eq!(names, ["f_0001.ply", "f_0002.ply", "f_0010.ply"]);
        let pat = d.join("f_%04d.ply");
        assert_eq!(expand_inputs(&pat).unwrap(), got);
        assert!(expand_inputs(&d.join("g_%04d.ply")).is_err());
        // A second sequence in the directory: refused, naming both files and a pattern; the
        // pattern then takes one sequence.
        std::fs::write(d.join("g_0002.ply"), b"").unwrap();
        let e = expand_inputs(&d).unwrap_err().to_string();
        assert!(e.contains("f_0002.ply and ") && e.contains("g_0002.ply are both frame 2"), "{e}");
        assert!(e.contains(&format!("{}/f_%04d.ply", d.display())), "{e}");
        assert_eq!(expand_inputs(&pat).unwrap(), got);
        // `%d` matches any width, so `f_2.ply` is frame 2 again.
        std::fs::write(d.join("f_2.ply"), b"").unwrap();
        assert!(expand_inputs(&d.join("f_%d.ply")).unwrap_err().to_string().contains("both frame 2"));
        assert_eq!(expand_inputs(&pat).unwrap(), got, "a width picks one spelling");
        // A number past u64 is named, not skipped (directory) or taken for 0 (pattern).
        let big = "f_99999999999999999999.ply";
        std::fs::write(d.join(big), b"").unwrap();
        for input in [d.clone(), d.join("f_%d.ply")] {
            let e = expand_inputs(&input).unwrap_err().to_string();
            assert!(e.contains(big) && e.contains("too large"), "{e}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }
}
