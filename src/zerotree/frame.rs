//! All components of a frame, pass by pass (spec §9.3.1).
//!
//! Each component has its own start exponent: `T0 = 2^k0`, `k0 = floor(log2 cmax)`, and
//! k0 + 1 passes of its own (the last at T = 1). A frame has as many passes as its longest
//! component. Where a shorter component's passes sit is where the profiles differ:
//! - `paper`: they start at frame pass 0, and the component sends nothing once they are done;
//! - `ctx`: they end at the frame's last pass, so in every frame pass all components share one
//!   threshold `T = 2^(K − n)` (K the largest k0), as EZW's single threshold over all subbands
//!   does. A cut stream then has one quantization step for every component, instead of, say,
//!   the small tangential components of a local frame already lossless while the normal one is
//!   still coarse. A component may also run `delay` passes behind that schedule, at
//!   `T = 2^(K + delay − n)`: the encoder delays the tangential components of a local frame,
//!   which move a vertex along the surface and so change D1/D2 far less per bit than the
//!   normal one does (see [`crate::EncoderConfig::tangent_delay`]).
//!
//! LoD 0 (the base vertices' values) differs too:
//! - `paper`: RLGR-coded, exactly, in pass 0's own section; cmax is over levels 1..L;
//! - `ctx`: coded bit plane by bit plane inside the passes, like the tree nodes (§9.3.2), so a
//!   cut stream carries a coarse LoD 0 too instead of paying for an exact one up front; cmax is
//!   over every value.
//!
//! A component whose values are all zero is flagged in the header ([`ComponentPlan`]) and never
//! coded.

use super::Profile;
use super::component::{self, ComponentState, PassStats, Refinement};
use super::tree::EdgeTree;
use crate::entropy::{BitReader, rlgr};
use crate::error::{Result, decode_error};
use crate::limits::MAX_COEFF_MAGNITUDE;
use crate::quant::Coefficients;

/// What the header says about one component (spec §8.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ComponentPlan {
    /// LoD 0 has a non-zero value and is coded in pass 0's LoD-0 section (`paper` only).
    pub lod0: bool,
    /// The zerotree start exponent, `None` if every level-1..L coefficient is zero.
    pub k0: Option<u8>,
    /// How many frame passes the component runs behind the shared threshold (`ctx` only,
    /// spec §8.1 `delay`; at most [`crate::limits::MAX_PASS_DELAY`]).
    pub delay: u8,
    /// The frame pass of the component's first pass: 0 in `paper`, K − k0 + delay in `ctx`
    /// (see the module docs; spec §8.1). Set by [`align`].
    pub start: u8,
}

impl ComponentPlan {
    /// The component's own pass index in frame pass `n` and its k0, if it has a pass there.
    fn own_pass(&self, n: u32) -> Option<(u32, u32)> {
        let k = self.k0? as u32;
        n.checked_sub(self.start as u32).filter(|&i| i <= k).map(|i| (i, k))
    }
    /// Whether pass `n` carries this component's dominant section.
    pub fn has_dominant(&self, n: u32) -> bool {
        self.own_pass(n).is_some()
    }
    /// Whether pass `n` carries this component's refinement section (its threshold is ≥ 2).
    pub fn has_refinement(&self, n: u32) -> bool {
        self.own_pass(n).is_some_and(|(i, k)| i < k)
    }
}

/// Sets each plan's `start` (spec §8.1): in `ctx` every component's passes end `delay` passes
/// after the frame's last undelayed pass, so all of them share the frame pass's threshold (times
/// 2^delay); in `paper` they all start at 0.
pub fn align(plans: &mut [ComponentPlan], profile: Profile) {
    let top = plans.iter().filter_map(|p| p.k0).max().unwrap_or(0);
    for p in plans {
        p.start = match (profile, p.k0) {
            (Profile::Ctx, Some(k)) => top - k + p.delay,
            _ => 0,
        };
    }
}

/// The plan of every component of `coeffs`, whose first `n0` values are LoD 0. In `paper`
/// LoD 0 has its own section and k0 covers the tree nodes; in `ctx` LoD 0 rides in the passes
/// (§9.3.2), so k0 covers every value and there is no LoD-0 section. No component is delayed.
pub fn plan(coeffs: &Coefficients, n0: usize, profile: Profile) -> Vec<ComponentPlan> {
    plan_delayed(coeffs, n0, profile, &[])
}

/// [`plan`], with component c running `delays[c]` passes behind (`ctx` only: `paper` ignores
/// them; missing entries are 0, each is capped at [`crate::limits::MAX_PASS_DELAY`]). A
/// component with no passes gets no delay.
pub fn plan_delayed(coeffs: &Coefficients, n0: usize, profile: Profile, delays: &[u8]) -> Vec<ComponentPlan> {
    let mut plans: Vec<ComponentPlan> = coeffs
        .comps
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let (lod0, coded) = match profile {
                Profile::Paper => (c[..n0].iter().any(|&v| v != 0), &c[n0..]),
                Profile::Ctx => (false, &c[..]),
            };
            let cmax = coded.iter().map(|v| v.unsigned_abs()).max().unwrap_or(0);
            let k0 = (cmax > 0).then(|| (31 - cmax.leading_zeros()) as u8);
            let delay = match (profile, k0) {
                (Profile::Ctx, Some(_)) => delays.get(i).copied().unwrap_or(0).min(crate::limits::MAX_PASS_DELAY),
                _ => 0,
            };
            ComponentPlan { lod0, k0, delay, start: 0 }
        })
        .collect();
    align(&mut plans, profile);
    plans
}

/// The LoD-0 values a component's passes carry: all of them in `ctx`, none in `paper`.
fn lod0_nodes(n0: usize, profile: Profile) -> usize {
    if profile == Profile::Ctx { n0 } else { 0 }
}

/// The values a component's passes code, in node order: the tree nodes, then the last `l0`
/// LoD-0 values (all of them in `ctx`, none in `paper`).
fn coded(c: &[i32], n0: usize, l0: usize) -> impl Iterator<Item = i32> + '_ {
    c[n0..].iter().chain(&c[n0 - l0..n0]).copied()
}

/// One state per component that has passes, for encoder and decoder alike.
fn new_states(plans: &[ComponentPlan], tree: &EdgeTree, n0: usize, profile: Profile) -> Vec<Option<ComponentState>> {
    let l0 = lod0_nodes(n0, profile);
    plans.iter().map(|p| p.k0.map(|k| ComponentState::new(tree, l0, k, profile))).collect()
}

/// The number of passes a frame with these plans has.
pub fn total_passes(plans: &[ComponentPlan]) -> u32 {
    let tree = plans.iter().filter_map(|p| p.k0.map(|k| p.start as u32 + k as u32 + 1)).max().unwrap_or(0);
    let lod0 = plans.iter().any(|p| p.lod0) as u32;
    tree.max(lod0)
}

/// One component's sections in one pass; which are present follows from the plan (spec §7.4).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ComponentPass {
    /// The LoD-0 section (pass 0 with `lod0_flag`), RLGR1.
    pub lod0: Option<Vec<u8>>,
    /// The dominant section, range coded.
    pub dominant: Option<Vec<u8>>,
    /// The refinement section.
    pub refinement: Option<Refinement>,
}

/// One pass of a frame: a section group per component.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PassUnit {
    /// The pass number n.
    pub index: u32,
    /// One section group per component, in component order.
    pub comps: Vec<ComponentPass>,
    /// The unit stops before its last section (a sub-pass cut, spec §7.4.1).
    pub partial: bool,
}

/// Produces a frame's passes one at a time.
pub struct ZerotreeEncoder<'a> {
    tree: &'a EdgeTree,
    n0: usize,
    plans: Vec<ComponentPlan>,
    lod0: Vec<Vec<i32>>,
    mags: Vec<Vec<u32>>,
    negs: Vec<Vec<bool>>,
    states: Vec<Option<ComponentState>>,
    next: u32,
}

impl<'a> ZerotreeEncoder<'a> {
    /// An encoder with [`plan`]'s plans (no component delayed).
    pub fn new(tree: &'a EdgeTree, coeffs: &Coefficients, n0: usize, profile: Profile) -> Self {
        Self::with_plans(tree, coeffs, n0, profile, plan(coeffs, n0, profile))
    }

    /// An encoder following `plans`, which must be [`plan_delayed`]'s for these coefficients
    /// (the frame header's, so that header and passes agree).
    pub fn with_plans(
        tree: &'a EdgeTree,
        coeffs: &Coefficients,
        n0: usize,
        profile: Profile,
        plans: Vec<ComponentPlan>,
    ) -> Self {
        debug_assert_eq!(
            plans.iter().map(|p| p.k0).collect::<Vec<_>>(),
            plan(coeffs, n0, profile).iter().map(|p| p.k0).collect::<Vec<_>>()
        );
        let states = new_states(&plans, tree, n0, profile);
        let l0 = lod0_nodes(n0, profile);
        ZerotreeEncoder {
            tree,
            n0,
            lod0: coeffs.comps.iter().map(|c| c[..n0].to_vec()).collect(),
            mags: coeffs.comps.iter().map(|c| coded(c, n0, l0).map(|v| v.unsigned_abs()).collect()).collect(),
            negs: coeffs.comps.iter().map(|c| coded(c, n0, l0).map(|v| v < 0).collect()).collect(),
            plans,
            states,
            next: 0,
        }
    }

    /// The components' plans, as the frame header records them.
    pub fn plans(&self) -> &[ComponentPlan] {
        &self.plans
    }

    /// Passes the frame has in all (spec §8.1's P).
    pub fn total_passes(&self) -> u32 {
        total_passes(&self.plans)
    }

    /// Passes coded so far.
    pub fn passes_done(&self) -> u32 {
        self.next
    }

    /// Codes the next pass, or `None` when every component is lossless.
    pub fn encode_pass(&mut self) -> Option<(PassUnit, Vec<PassStats>)> {
        let n = self.next;
        if n >= self.total_passes() {
            return None;
        }
        let mut comps = Vec::with_capacity(self.plans.len());
        let mut stats = Vec::with_capacity(self.plans.len());
        for c in 0..self.plans.len() {
            let mut cp = ComponentPass::default();
            let mut st = PassStats::default();
            if n == 0 && self.plans[c].lod0 {
                let bytes = rlgr::encode_to_bytes(&self.lod0[c]);
                st.lod0_bytes = bytes.len() as u32;
                cp.lod0 = Some(bytes);
            }
            if self.plans[c].has_dominant(n) {
                let state = self.states[c].as_mut().expect("planned component has a state");
                let (dom, refinement, s) = component::encode_pass(state, self.tree, &self.mags[c], &self.negs[c]);
                st = PassStats { lod0_bytes: st.lod0_bytes, ..s };
                cp.dominant = Some(dom);
                cp.refinement = refinement;
            }
            comps.push(cp);
            stats.push(st);
        }
        self.next += 1;
        Some((PassUnit { index: n, comps, partial: false }, stats))
    }

    /// The decoder's reconstruction after the passes coded so far, bit for bit.
    pub fn reconstruction(&self) -> Coefficients {
        reconstruct(self.n0, self.tree.len(), self.next, &self.lod0, &self.states)
    }
}

fn reconstruct(
    n0: usize,
    nodes: usize,
    passes: u32,
    lod0: &[Vec<i32>],
    states: &[Option<ComponentState>],
) -> Coefficients {
    let comps = lod0
        .iter()
        .zip(states)
        .map(|(l, s)| {
            let mut v = Vec::with_capacity(n0 + nodes);
            let rec = s.as_ref().map(|s| s.reconstruction()).unwrap_or_default();
            if rec.len() > nodes {
                v.extend_from_slice(&rec[nodes..]); // ctx: LoD 0 from the passes
            } else if passes > 0 && !l.is_empty() {
                v.extend_from_slice(l);
            } else {
                v.resize(n0, 0);
            }
            match s {
                Some(_) => v.extend_from_slice(&rec[..nodes]),
                None => v.resize(n0 + nodes, 0),
            }
            v
        })
        .collect();
    Coefficients { comps }
}

/// Consumes a frame's passes one at a time.
pub struct ZerotreeDecoder<'a> {
    tree: &'a EdgeTree,
    n0: usize,
    plans: Vec<ComponentPlan>,
    lod0: Vec<Vec<i32>>,
    states: Vec<Option<ComponentState>>,
    next: u32,
    /// The last pass decoded was partial; no pass may follow it.
    partial: bool,
}

impl<'a> ZerotreeDecoder<'a> {
    /// A decoder for a frame with these plans (its header's), `n0` base vertices.
    pub fn new(tree: &'a EdgeTree, plans: &[ComponentPlan], n0: usize, profile: Profile) -> Self {
        let states = new_states(plans, tree, n0, profile);
        ZerotreeDecoder {
            tree,
            n0,
            plans: plans.to_vec(),
            lod0: vec![Vec::new(); plans.len()],
            states,
            next: 0,
            partial: false,
        }
    }

    /// Passes the frame has in all (spec §8.1's P).
    pub fn total_passes(&self) -> u32 {
        total_passes(&self.plans)
    }

    /// Passes decoded so far.
    pub fn passes_done(&self) -> u32 {
        self.next
    }

    /// Whether the last pass decoded was a sub-pass cut (§7.4.1).
    pub fn ended_partial(&self) -> bool {
        self.partial
    }

    /// Decodes the next pass. The unit's sections must be those the plan calls for, or a prefix
    /// of them in a partial unit (§7.4.1), which must be the last.
    pub fn decode_pass(&mut self, unit: &PassUnit) -> Result<Vec<PassStats>> {
        let n = self.next;
        if self.partial {
            return decode_error(format!("zerotree: pass {n} follows a partial pass"));
        }
        if n >= self.total_passes() {
            return decode_error(format!("zerotree: pass {n} beyond the frame's {} passes", self.total_passes()));
        }
        if unit.comps.len() != self.plans.len() {
            return decode_error("zerotree: pass unit has the wrong number of components");
        }
        let mut stats = Vec::with_capacity(self.plans.len());
        for (c, cp) in unit.comps.iter().enumerate() {
            let mut st = PassStats::default();
            if let Some(bytes) = &cp.lod0 {
                self.lod0[c] = rlgr::decode(&mut BitReader::new(bytes), self.n0, MAX_COEFF_MAGNITUDE)?;
                st.lod0_bytes = bytes.len() as u32;
            } else if n == 0 {
                self.lod0[c] = vec![0; self.n0];
            }
            if let Some(dom) = &cp.dominant {
                let state = self.states[c]
                    .as_mut()
                    .ok_or(crate::Error::Decode("zerotree: dominant section for an uncoded component".into()))?;
                let s = component::decode_pass(state, self.tree, dom, cp.refinement.as_ref(), unit.partial)?;
                st = PassStats { lod0_bytes: st.lod0_bytes, ..s };
            }
            stats.push(st);
        }
        self.next += 1;
        self.partial = unit.partial;
        Ok(stats)
    }

    /// The reconstructed coefficients after the passes decoded so far.
    pub fn reconstruction(&self) -> Coefficients {
        let lod0: Vec<Vec<i32>> =
            self.lod0.iter().map(|l| if l.is_empty() { vec![0; self.n0] } else { l.clone() }).collect();
        reconstruct(self.n0, self.tree.len(), self.next, &lod0, &self.states)
    }
}
