//! The frame header (spec §7.2, semantics §8.1).

use super::reader::ByteReader;
use crate::error::{Result, decode_error};
use crate::limits::{BITDEPTH_RANGE, MAX_LEVELS, MAX_T0_EXPONENT, QP_RANGE};
use crate::wavelet::DisplacementFrame;
use crate::zerotree::{ComponentPlan, Profile};
use glam::DVec3;

// `delay[c]` is bits 2..4 of `component_flags` (§8.1).
const _: () = assert!(crate::limits::MAX_PASS_DELAY == 7, "delay is 3 bits of component_flags");

/// `frame_magic`: "ZTMF".
pub const MAGIC: [u8; 4] = *b"ZTMF";
/// `version` this decoder implements.
pub const VERSION: u8 = 4;

/// Everything a decoder needs besides the units.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameHeader {
    /// How dominant symbols and refinement bits are coded (`profile`, §8.1).
    pub profile: Profile,
    /// Subdivision levels L, 0..=6.
    pub levels: u8,
    /// Bits per base-mesh coordinate, 6..=16; also the quantization scale's bit depth (§9.6).
    pub bitdepth: u8,
    /// Displacement coordinates (`frame_mode`): global, local or normal only.
    pub frame: DisplacementFrame,
    /// The lifting update weight u, in [0, 1] (§9.8).
    pub update_weight: f32,
    /// Grid → world: `world = grid / scale + origin`.
    pub origin: DVec3,
    /// Grid units per world unit (finite, > 0).
    pub scale: f64,
    /// One per coded component (3, or 1 in normal mode).
    pub qp: Vec<i32>,
    /// One per coded component: LoD-0 and tree flags, delay, start exponent k0.
    pub plans: Vec<ComponentPlan>,
}

impl FrameHeader {
    /// Appends `frame_header()` (spec §7.2).
    pub fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&MAGIC);
        out.push(VERSION);
        out.push(self.profile.code());
        out.push(self.levels);
        out.push(self.bitdepth);
        out.push(self.frame.code());
        out.extend_from_slice(&self.update_weight.to_le_bytes());
        for c in self.origin.to_array() {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out.extend_from_slice(&self.scale.to_le_bytes());
        for (qp, p) in self.qp.iter().zip(&self.plans) {
            out.push(*qp as u8);
            out.push(p.lod0 as u8 | (p.k0.is_some() as u8) << 1 | p.delay << 2);
            if let Some(k) = p.k0 {
                out.push(k);
            }
        }
    }

    /// Reads and checks `frame_header()` (spec §7.2, §8.1): a bad magic, an unsupported
    /// version or a field out of range is an error that names the field.
    pub fn read(r: &mut ByteReader) -> Result<FrameHeader> {
        if r.bytes(4, "header: frame_magic")? != MAGIC {
            return decode_error("header: not a ztmesh frame (bad magic)");
        }
        let version = r.u8("header: version")?;
        if version != VERSION {
            return Err(crate::Error::Unsupported(format!(
                "header: bitstream version {version} (this decoder reads {VERSION})"
            )));
        }
        let profile = r.u8("header: profile")?;
        let profile = Profile::from_code(profile)
            .ok_or_else(|| crate::Error::Unsupported(format!("header: profile {profile}")))?;
        let levels = r.u8("header: levels")?;
        if levels > MAX_LEVELS {
            return decode_error(format!("header: levels {levels} exceeds {MAX_LEVELS}"));
        }
        let bitdepth = r.u8("header: bitdepth")?;
        if !BITDEPTH_RANGE.contains(&bitdepth) {
            return decode_error(format!("header: bitdepth {bitdepth} outside {BITDEPTH_RANGE:?}"));
        }
        let frame = r.u8("header: frame_mode")?;
        let frame = DisplacementFrame::from_code(frame)
            .ok_or_else(|| crate::Error::Decode(format!("header: frame_mode {frame}")))?;
        let update_weight = r.f32("header: update_weight")?;
        if !(0.0..=1.0).contains(&update_weight) {
            return decode_error(format!("header: update_weight {update_weight} outside [0, 1]"));
        }
        let origin = DVec3::new(r.f64("header: origin")?, r.f64("header: origin")?, r.f64("header: origin")?);
        let scale = r.f64("header: scale")?;
        if !(origin.is_finite() && scale.is_finite() && scale > 0.0) {
            return decode_error("header: origin or scale not finite and positive");
        }
        let mut qp = Vec::new();
        let mut plans = Vec::new();
        for _ in 0..frame.components() {
            let q = r.u8("header: qp")? as i32;
            if !QP_RANGE.contains(&q) {
                return decode_error(format!("header: qp {q} outside {QP_RANGE:?}"));
            }
            let flags = r.u8("header: component_flags")?;
            if flags >> 5 != 0 {
                return decode_error(format!("header: component_flags {flags} has reserved bits set"));
            }
            // Bits 2..4: the component's pass delay (§8.1), ctx only and only with passes.
            let delay = flags >> 2;
            if delay != 0 && (profile != Profile::Ctx || flags & 2 == 0) {
                return decode_error(format!(
                    "header: pass delay {delay} on a component without ctx passes (component_flags {flags})"
                ));
            }
            let k0 = if flags & 2 != 0 {
                let k = r.u8("header: k0")?;
                if k > MAX_T0_EXPONENT {
                    return decode_error(format!("header: k0 {k} exceeds {MAX_T0_EXPONENT}"));
                }
                Some(k)
            } else {
                None
            };
            qp.push(q);
            plans.push(ComponentPlan { lod0: flags & 1 != 0, k0, delay, start: 0 });
        }
        // In `paper` the passes code tree nodes only; `ctx` codes LoD 0 in them (§9.3.2) and has
        // no LoD-0 section.
        if profile == Profile::Paper && levels == 0 && plans.iter().any(|p| p.k0.is_some()) {
            return decode_error("header: zerotree passes with 0 subdivision levels");
        }
        if profile == Profile::Ctx && plans.iter().any(|p| p.lod0) {
            return decode_error("header: lod0_flag set in profile ctx (LoD 0 is coded in the passes)");
        }
        crate::zerotree::frame::align(&mut plans, profile);
        Ok(FrameHeader { profile, levels, bitdepth, frame, update_weight, origin, scale, qp, plans })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(profile: Profile, plans: Vec<ComponentPlan>) -> FrameHeader {
        FrameHeader {
            profile,
            levels: 2,
            bitdepth: 12,
            frame: DisplacementFrame::Local,
            update_weight: 0.125,
            origin: DVec3::ZERO,
            scale: 1.0,
            qp: vec![16; 3],
            plans,
        }
    }

    fn plan(k0: Option<u8>, delay: u8) -> ComponentPlan {
        ComponentPlan { lod0: false, k0, delay, start: 0 }
    }

    fn read(bytes: &[u8]) -> Result<FrameHeader> {
        FrameHeader::read(&mut ByteReader::new(bytes))
    }

    #[test]
    fn delays_round_trip_and_set_the_starts() {
        let h = header(Profile::Ctx, vec![plan(Some(9), 0), plan(Some(6), 2), plan(Some(5), 7)]);
        let mut bytes = Vec::new();
        h.write(&mut bytes);
        let back = read(&bytes).unwrap();
        let got: Vec<(u8, u8)> = back.plans.iter().map(|p| (p.delay, p.start)).collect();
        assert_eq!(got, [(0, 0), (2, 5), (7, 11)]);
    }

    #[test]
    fn misplaced_delays_and_reserved_bits_are_refused() {
        // The flags byte of component 1 sits after the fixed fields and component 0's three bytes.
        let flags_at = 4 + 5 + 4 + 32 + 3 + 1;
        let mut bytes = Vec::new();
        header(Profile::Ctx, vec![plan(Some(9), 0), plan(Some(6), 0), plan(Some(5), 0)]).write(&mut bytes);
        assert_eq!(bytes[flags_at], 2, "test layout: component 1's tree_flag");
        for (flags, why) in [(2 | 1 << 5, "reserved"), (1 << 2, "without ctx passes")] {
            let mut b = bytes.clone();
            b[flags_at] = flags;
            if flags & 2 == 0 {
                b.remove(flags_at + 1); // no k0 byte without the tree flag
            }
            let e = read(&b).unwrap_err().to_string();
            assert!(e.contains(why), "{flags:#x}: {e}");
        }
        let mut paper = Vec::new();
        header(Profile::Paper, vec![plan(Some(9), 0), plan(Some(6), 1), plan(Some(5), 0)]).write(&mut paper);
        let e = read(&paper).unwrap_err().to_string();
        assert!(e.contains("without ctx passes"), "{e}");
    }
}
