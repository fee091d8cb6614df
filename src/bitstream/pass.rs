//! Pass units (spec §7.4).
//!
//! ```text
//! pass_unit(n)
//!   for c in 0..num_components
//!     if (n == 0 && lod0_flag[c])        lod0_size uv, lod0_data            (RLGR, §9.4)
//!     if (tree_flag[c] && n <= k0[c])    dominant_size uv, dominant_data    (arith, §9.5)
//!     if (tree_flag[c] && n < k0[c])     refinement_field uv,               (size·2 + rlgr_flag)
//!                                        refinement_data
//! ```
//! Which sections are present follows from the header alone, so none carries a type tag.
//!
//! **Sub-passes (§7.4.1).** Each section is a sub-pass: a unit may stop after any whole section,
//! and the decoder then decodes what is there and stops (a *partial* pass, which must be the
//! frame's last). Sections are in the order above, component by component, so a cut keeps the
//! earlier components' pass whole: in the local frame, the normal component's. [`section_ends`]
//! lists the cut points.

use super::reader::{ByteReader, put_uv};
use crate::error::{Result, decode_error};
use crate::zerotree::component::Refinement;
use crate::zerotree::{ComponentPass, ComponentPlan, PassUnit};

pub fn write(unit: &PassUnit, out: &mut Vec<u8>) {
    for cp in &unit.comps {
        if let Some(b) = &cp.lod0 {
            put_uv(out, b.len() as u64);
            out.extend_from_slice(b);
        }
        if let Some(b) = &cp.dominant {
            put_uv(out, b.len() as u64);
            out.extend_from_slice(b);
        }
        if let Some(r) = &cp.refinement {
            put_uv(out, (r.bytes.len() as u64) << 1 | r.rlgr as u64);
            out.extend_from_slice(&r.bytes);
        }
    }
}

/// Reads pass unit `n`. A unit that stops at a section boundary before its last section is a
/// sub-pass cut (§7.4.1): the missing sections are `None` and the unit is marked partial.
pub fn read(data: &[u8], n: u32, plans: &[ComponentPlan]) -> Result<PassUnit> {
    let mut r = ByteReader::new(data);
    let mut comps = Vec::with_capacity(plans.len());
    let mut partial = false;
    for p in plans {
        let mut cp = ComponentPass::default();
        if n == 0 && p.lod0 {
            partial |= r.is_empty();
            if !partial {
                cp.lod0 = Some(r.sized("pass: lod0")?.to_vec());
            }
        }
        if p.has_dominant(n) {
            partial |= r.is_empty();
            if !partial {
                cp.dominant = Some(r.sized("pass: dominant")?.to_vec());
            }
        }
        if p.has_refinement(n) {
            partial |= r.is_empty();
            if !partial {
                let field = r.uv("pass: refinement")? as usize;
                let bytes = r.bytes(field >> 1, "pass: refinement")?.to_vec();
                cp.refinement = Some(Refinement { rlgr: field & 1 == 1, bytes });
            }
        }
        comps.push(cp);
    }
    if !r.is_empty() {
        return decode_error(format!("pass: {} trailing bytes in pass unit {n}", r.remaining()));
    }
    Ok(PassUnit { index: n, comps, partial })
}

/// The byte offsets at which pass unit `n` may be cut (§7.4.1): the end of each section, in
/// order; the last is the unit's length.
pub fn section_ends(data: &[u8], n: u32, plans: &[ComponentPlan]) -> Result<Vec<usize>> {
    let mut r = ByteReader::new(data);
    let mut ends = Vec::new();
    for p in plans {
        if n == 0 && p.lod0 {
            r.sized("pass: lod0")?;
            ends.push(r.pos());
        }
        if p.has_dominant(n) {
            r.sized("pass: dominant")?;
            ends.push(r.pos());
        }
        if p.has_refinement(n) {
            let field = r.uv("pass: refinement")? as usize;
            r.bytes(field >> 1, "pass: refinement")?;
            ends.push(r.pos());
        }
    }
    if !r.is_empty() {
        return decode_error(format!("pass: {} trailing bytes in pass unit {n}", r.remaining()));
    }
    Ok(ends)
}
