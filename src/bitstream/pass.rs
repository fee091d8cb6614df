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

/// Appends `pass_unit(n)` (spec §7.4): the sections the unit holds, each with its size.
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

/// One section of a pass unit.
#[derive(Clone, Copy)]
enum Section {
    Lod0,
    Dominant,
    Refinement,
}

/// The sections pass unit `n` calls for, in order, as (component, section): the one place the
/// layout above is spelled out, for [`read`] and [`section_ends`] alike.
fn layout(n: u32, plans: &[ComponentPlan]) -> impl Iterator<Item = (usize, Section)> + '_ {
    plans.iter().enumerate().flat_map(move |(c, p)| {
        [
            (n == 0 && p.lod0).then_some((c, Section::Lod0)),
            p.has_dominant(n).then_some((c, Section::Dominant)),
            p.has_refinement(n).then_some((c, Section::Refinement)),
        ]
        .into_iter()
        .flatten()
    })
}

/// Reads pass unit `n`. A unit that stops at a section boundary before its last section is a
/// sub-pass cut (§7.4.1): the missing sections are `None` and the unit is marked partial.
pub fn read(data: &[u8], n: u32, plans: &[ComponentPlan]) -> Result<PassUnit> {
    read_sections(data, n, plans).map(|(unit, _)| unit)
}

/// The byte offsets at which pass unit `n` may be cut (§7.4.1): the end of each section, in
/// order; the last is the unit's length.
pub fn section_ends(data: &[u8], n: u32, plans: &[ComponentPlan]) -> Result<Vec<usize>> {
    let (unit, ends) = read_sections(data, n, plans)?;
    if unit.partial {
        return decode_error(format!("pass: unit {n} is already partial"));
    }
    Ok(ends)
}

/// [`read`], also returning where each section present ends.
fn read_sections(data: &[u8], n: u32, plans: &[ComponentPlan]) -> Result<(PassUnit, Vec<usize>)> {
    let mut r = ByteReader::new(data);
    let mut comps = vec![ComponentPass::default(); plans.len()];
    let mut ends = Vec::new();
    let mut partial = false;
    for (c, section) in layout(n, plans) {
        if r.is_empty() {
            partial = true;
            break;
        }
        let cp = &mut comps[c];
        match section {
            Section::Lod0 => cp.lod0 = Some(r.sized("pass: lod0")?.to_vec()),
            Section::Dominant => cp.dominant = Some(r.sized("pass: dominant")?.to_vec()),
            Section::Refinement => {
                let field = r.uv("pass: refinement")? as usize;
                let bytes = r.bytes(field >> 1, "pass: refinement")?.to_vec();
                cp.refinement = Some(Refinement { rlgr: field & 1 == 1, bytes });
            }
        }
        ends.push(r.pos());
    }
    if !r.is_empty() {
        return decode_error(format!("pass: {} trailing bytes in pass unit {n}", r.remaining()));
    }
    Ok((PassUnit { index: n, comps, partial }, ends))
}
