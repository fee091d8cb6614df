//! One component's EZW passes: dominant and subordinate, encoder and decoder (spec §9.3).
//!
//! Pass n of a component with start exponent k0 uses the threshold `T = 2^(k0 − n)`.
//!
//! **Dominant pass** (scan order, spec §9.3.2): breadth first, a whole level before the next, so
//! no child before its parent. Level 1 is visited in node order (the roots); a node of level
//! k + 1 is visited when its parent was visited in this pass and not coded ZTR, in the order of
//! the parents' visits and, under one parent, in child order (§9.2). Nodes inside a zerotree are
//! never touched, so a pass costs time in proportion to the symbols it codes. With `m` a visited
//! node's magnitude (0 once significant: "counted as 0 afterwards"): `m ≥ T` codes POS or NEG
//! and appends the node to the subordinate list with interval `[T, 2T)`; else, if every
//! descendant's `m` is below T, ZTR; else IZ.
//!
//! **Subordinate pass** (T ≥ 2): every list entry, in list order, halves its interval
//! `[lo, lo + T)`: bit 1 if the magnitude is at least `lo + T/2`. At T = 1 intervals have length 1
//! and there is nothing to send. In `paper` the bits go raw or RLGR-coded, whichever is
//! smaller; in `ctx` they are range coded with context (§9.3.6).
//!
//! **Reconstruction** (spec §9.3.4): in `paper` the centre of the interval, `lo + len/2`; in
//! `ctx` `lo + 3·len/8`, nearer zero; `lo` once the interval length is 1 (which gives magnitude 1
//! for coefficients found at T = 1).

use super::Profile;
use super::tree::EdgeTree;
use crate::entropy::arith::BitModel;
use crate::entropy::{AdaptiveModel, BitReader, BitWriter, RangeDecoder, RangeEncoder, SymbolWriter, rlgr};
use crate::error::{Result, decode_error};

/// A dominant-pass symbol (spec §8.4); the discriminant is the arithmetic-coder symbol index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Symbol {
    /// Becomes significant, positive.
    Pos = 0,
    /// Becomes significant, negative.
    Neg = 1,
    /// Zerotree root: it and every descendant are insignificant (not visited further).
    Ztr = 2,
    /// Isolated zero: insignificant, with a significant descendant.
    Iz = 3,
}

impl Symbol {
    fn from_index(i: usize) -> Symbol {
        [Symbol::Pos, Symbol::Neg, Symbol::Ztr, Symbol::Iz][i]
    }

    /// What a `ctx` LoD-0 decision amounts to, for the statistics: a LoD-0 node has no
    /// children, so not significant is ZTR.
    fn of_lod0(new: bool, negative: bool) -> Symbol {
        match (new, negative) {
            (false, _) => Symbol::Ztr,
            (true, false) => Symbol::Pos,
            (true, true) => Symbol::Neg,
        }
    }
}

/// What one component's pass contained, for `ztmesh info`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PassStats {
    /// Count of POS, NEG, ZTR, IZ.
    pub symbols: [u32; 4],
    /// Refinement bits in the subordinate pass.
    pub refinement_bits: u32,
    /// Whether the refinement bits were RLGR-coded (else raw).
    pub rlgr: bool,
    /// Bytes of the dominant section.
    pub dominant_bytes: u32,
    /// Bytes of the refinement section.
    pub subordinate_bytes: u32,
    /// Bytes of the LoD-0 section.
    pub lod0_bytes: u32,
}

/// The subordinate section of a pass: how the refinement bits are coded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refinement {
    /// RLGR-coded (else raw, or range coded in `ctx`), spec §8.3 `rlgr_flag`.
    pub rlgr: bool,
    /// The section's data.
    pub bytes: Vec<u8>,
}

/// The binary models of profile `ctx` (spec §9.3.5, §9.3.6), all adaptive [`BitModel`]s (§9.5.3).
///
/// A node's dominant symbol is binarised: a node not yet significant codes *zerotree?* if it
/// has children, then (unless ZTR) *significant?* and, if significant, the sign; a node already
/// significant codes only *zerotree?* (with children) or nothing (a leaf: its symbol can only
/// be ZTR). Each binary
/// decision has its own models, so the rare ones do not dilute the frequent ones, and binary
/// models learn from the few thousand symbols of a frame far faster than 4-symbol counts.
#[derive(Clone, Debug)]
struct CtxModels {
    /// *significant?* by [`CtxModels::node`] × ν (for a leaf below the roots: a significant
    /// neighbour).
    significance: [BitModel; 2 * NODE_CONTEXTS],
    /// *zerotree?* of a node not significant, by [`CtxModels::node`] × ν (below the roots: a
    /// significant neighbour).
    zerotree: [BitModel; 2 * NODE_CONTEXTS],
    /// *zerotree?* of a node already significant, by [`CtxModels::node`] × κ (none, some or
    /// all of its children significant).
    zerotree_significant: [BitModel; 3 * NODE_CONTEXTS],
    /// *negative?* by parent sign (3) × neighbour sign (3) × level (4).
    sign: [BitModel; 36],
    /// Refinement bits by age (3) × level (4, then LoD 0).
    refinement: [BitModel; 15],
    /// LoD 0's *significant?* by the previous LoD-0 vertex's significance (2).
    lod0_significance: [BitModel; 2],
    /// LoD 0's *negative?* by the previous LoD-0 vertex's sign (none, positive, negative).
    lod0_sign: [BitModel; 3],
}

/// Parent state without its sign π′ (5) × level (4) × β (2): an earlier sibling new in this
/// pass, or for a root a significant neighbour (§9.3.5).
const NODE_CONTEXTS: usize = 40;

impl CtxModels {
    fn new() -> Box<Self> {
        Box::new(CtxModels {
            significance: [BitModel::default(); 2 * NODE_CONTEXTS],
            zerotree: [BitModel::default(); 2 * NODE_CONTEXTS],
            zerotree_significant: [BitModel::default(); 3 * NODE_CONTEXTS],
            sign: [BitModel::default(); 36],
            refinement: [BitModel::default(); 15],
            lod0_significance: [BitModel::default(); 2],
            lod0_sign: [BitModel::default(); 3],
        })
    }

    #[inline]
    fn node(parent: usize, level: usize, sibling: bool) -> usize {
        (parent * 4 + level) * 2 + sibling as usize
    }
}

/// A tree node's significant neighbours, for the `ctx` contexts: how many, and the sum of
/// their signs (+1 positive, −1 negative).
#[derive(Clone, Copy, Debug, Default)]
struct Around {
    significant: u8,
    sign_sum: i8,
}

/// State shared by encoder and decoder: significance, signs, the subordinate list, the models.
#[derive(Clone, Debug)]
pub struct ComponentState {
    /// The start exponent: the first threshold is 2^k0.
    pub k0: u8,
    /// Nodes of the edge trees; in `ctx` the LoD-0 values follow them as nodes
    /// `tree_nodes..tree_nodes + n0` of the same passes (§9.3.2).
    tree_nodes: usize,
    /// Passes completed so far.
    pub passes: u8,
    significant: Vec<bool>,
    negative: Vec<bool>,
    /// `ctx`: per tree node, its significant neighbours (§9.2.1): how many (the roots' β, the
    /// others' ν) and the sum of their signs (μ); counted as nodes become significant, so a
    /// visit reads one pair of bytes instead of a list of nodes.
    around: Vec<Around>,
    /// `ctx`: per tree node with children ([`EdgeTree::inner_nodes`]), how many of its children
    /// are significant (κ), counted likewise.
    sig_children: Vec<u8>,
    sublist: Vec<u32>,
    lo: Vec<u32>,
    profile: Profile,
    /// The dominant model of `paper`.
    model: AdaptiveModel<4>,
    /// The models of `ctx`.
    ctx: Box<CtxModels>,
    /// The parent state (π, §9.3.5) each node's children see, per node with children, set when
    /// the node is coded (a parent's is always from this pass: the scan visits a node only
    /// after its parent).
    child_context: Vec<u8>,
    /// The pass in which each node became significant (`ctx`).
    since: Vec<u8>,
    /// The last pass stopped after its dominant section (a sub-pass cut, §7.4.1): every
    /// interval is still as wide as that pass's threshold.
    unrefined: bool,
    /// Scan buffers: the nodes of this level and the next whose children are visited (not ZTR,
    /// not leaves), kept to avoid reallocation.
    cur: Vec<u32>,
    next: Vec<u32>,
}

impl ComponentState {
    /// The state of a component over `tree` with, in `ctx`, `lod0` LoD-0 values coded in its
    /// passes (0 in `paper`, where LoD 0 has its own section).
    pub fn new(tree: &EdgeTree, lod0: usize, k0: u8, profile: Profile) -> Self {
        let tree_nodes = tree.len();
        let nodes = tree_nodes + lod0;
        let ctx_only = |n: usize| if profile == Profile::Ctx { n } else { 0 };
        ComponentState {
            k0,
            tree_nodes,
            passes: 0,
            significant: vec![false; nodes],
            negative: vec![false; nodes],
            around: vec![Around::default(); ctx_only(tree_nodes + 1)],
            // Only parents have these two (a quarter of the nodes: the leaves of level L come
            // last), so a frame's state has less to zero: 14% of igea_134k's decode was memset.
            sig_children: vec![0; ctx_only(tree.inner_nodes())],
            sublist: Vec::new(),
            lo: Vec::new(),
            profile,
            model: AdaptiveModel::new(),
            ctx: CtxModels::new(),
            child_context: vec![0; ctx_only(tree.inner_nodes())],
            since: vec![0; ctx_only(nodes)],
            unrefined: false,
            cur: Vec::new(),
            next: Vec::new(),
        }
    }

    /// Passes this component has in all: one per threshold 2^k0 .. 1.
    pub fn total_passes(&self) -> u8 {
        self.k0 + 1
    }

    fn threshold(&self) -> u32 {
        1u32 << (self.k0 - self.passes)
    }

    /// The reconstructed signed coefficients after the passes done so far (spec §9.3.4): the
    /// tree nodes, then (in `ctx`) LoD 0.
    pub fn reconstruction(&self) -> Vec<i32> {
        let mut out = vec![0i32; self.significant.len()];
        if self.passes == 0 {
            return out;
        }
        let last_t = 1u32 << (self.k0 - (self.passes - 1));
        // After a whole pass every interval is [lo, lo + T/2); a pass cut before its refinement
        // leaves them [lo, lo + T), the new ones ([T, 2T)) and the older ones alike.
        let len = if self.unrefined { last_t } else { (last_t / 2).max(1) };
        // paper: the interval's centre. ctx: 3/8 of the way in, nearer zero, where more of a
        // Laplacian-like magnitude's probability lies (it also makes an interval of 2 give lo).
        let offset = match self.profile {
            Profile::Paper => len / 2,
            Profile::Ctx => 3 * len / 8,
        };
        for (&node, &lo) in self.sublist.iter().zip(&self.lo) {
            let m = (lo + offset) as i32;
            out[node as usize] = if self.negative[node as usize] { -m } else { m };
        }
        out
    }

    /// κ of node i (spec §9.3.5): 0 if none of its children is significant, 1 if some, 2 if
    /// all. The children are visited after i, so this is their state before this pass.
    #[inline(always)]
    fn children_context(&self, i: usize, tree: &EdgeTree) -> usize {
        match self.sig_children[i] as usize {
            0 => 0,
            n if n >= tree.children(i).len() => 2,
            _ => 1,
        }
    }

    /// The `ctx` sign model of node i (spec §9.3.5): its parent's sign if the parent is
    /// significant, and the sign of the sum of its significant neighbours' signs.
    #[inline]
    fn sign_context(&self, i: usize, at: &NodeCtx) -> usize {
        let parent = match at.pi {
            1..=3 => 1,
            5..=7 => 2,
            _ => 0,
        };
        (parent * 3 + (self.around[i].sign_sum.signum() + 1) as usize) * 4 + at.level
    }

    /// Records node i's coded symbol (before it updates `significant`): in `ctx`, the state its
    /// children will see (§9.3.5's π), and in `under` the sibling flag and what is owed.
    #[inline(always)]
    fn coded(&mut self, i: usize, sym: Symbol, leaf: bool, under: &mut Siblings) {
        if self.profile != Profile::Ctx {
            return;
        }
        if matches!(sym, Symbol::Pos | Symbol::Neg) {
            under.new = true;
        }
        if sym != Symbol::Ztr {
            under.owed = false;
        }
        if !leaf {
            let neg = if sym == Symbol::Neg || (self.significant[i] && self.negative[i]) { 4 } else { 0 };
            self.child_context[i] = match sym {
                Symbol::Pos | Symbol::Neg => 1 + neg,
                _ if self.significant[i] && self.passes - self.since[i] == 1 => 2 + neg,
                _ if self.significant[i] => 3 + neg,
                _ => 4,
            };
        }
    }

    /// Codes node i's dominant symbol: one 4-symbol model in `paper`, binarised in `ctx`
    /// (§9.3.5). Returns whether anything was coded: in `ctx` a significant leaf codes
    /// nothing, and neither does what the parent's IZ forces on its last child.
    #[inline(always)]
    fn put_symbol(&mut self, enc: &mut RangeEncoder, i: usize, tree: &EdgeTree, at: &NodeCtx, sym: Symbol) -> bool {
        if self.profile == Profile::Paper {
            enc.put(&mut self.model, sym as usize);
            return true;
        }
        let (c, leaf, forced) = (at.context(), at.leaf, at.forced);
        if self.significant[i] {
            if leaf || forced {
                return false;
            }
            let k = self.children_context(i, tree);
            enc.put_bit(&mut self.ctx.zerotree_significant[3 * c + k], sym == Symbol::Ztr);
            return true;
        }
        // Not yet significant: a node with children first codes *zerotree?* (unless forced),
        // so the common ZTR costs one decision; then *significant?* (implied for a forced leaf).
        let nu = at.level > 0 && self.around[i].significant > 0;
        if !leaf && !forced {
            enc.put_bit(&mut self.ctx.zerotree[2 * c + nu as usize], sym == Symbol::Ztr);
            if sym == Symbol::Ztr {
                return true;
            }
        }
        let new = matches!(sym, Symbol::Pos | Symbol::Neg);
        if !(leaf && forced) {
            enc.put_bit(&mut self.ctx.significance[2 * c + (leaf && nu) as usize], new);
        }
        if new {
            let s = self.sign_context(i, at);
            enc.put_bit(&mut self.ctx.sign[s], sym == Symbol::Neg);
        }
        true
    }

    /// Decodes node i's dominant symbol, mirroring [`Self::put_symbol`], and whether anything
    /// was coded.
    #[inline(always)]
    fn get_symbol(
        &mut self,
        dec: &mut RangeDecoder,
        i: usize,
        tree: &EdgeTree,
        at: &NodeCtx,
    ) -> Result<(Symbol, bool)> {
        if self.profile == Profile::Paper {
            return Ok((Symbol::from_index(dec.get(&mut self.model)?), true));
        }
        let (c, leaf, forced) = (at.context(), at.leaf, at.forced);
        if self.significant[i] {
            return match (leaf, forced) {
                (true, true) => decode_error(format!("zerotree: IZ parent of node {i} has no significant descendant")),
                (true, false) => Ok((Symbol::Ztr, false)),
                (false, true) => Ok((Symbol::Iz, false)),
                (false, false) => {
                    let k = self.children_context(i, tree);
                    let z = dec.get_bit(&mut self.ctx.zerotree_significant[3 * c + k]);
                    Ok((if z { Symbol::Ztr } else { Symbol::Iz }, true))
                }
            };
        }
        let nu = at.level > 0 && self.around[i].significant > 0;
        if !leaf && !forced && dec.get_bit(&mut self.ctx.zerotree[2 * c + nu as usize]) {
            return Ok((Symbol::Ztr, true));
        }
        if (leaf && forced) || dec.get_bit(&mut self.ctx.significance[2 * c + (leaf && nu) as usize]) {
            let s = self.sign_context(i, at);
            return Ok((if dec.get_bit(&mut self.ctx.sign[s]) { Symbol::Neg } else { Symbol::Pos }, true));
        }
        Ok((if leaf { Symbol::Ztr } else { Symbol::Iz }, true))
    }

    /// The `ctx` refinement model of subordinate-list entry j (spec §9.3.6).
    #[inline]
    fn refinement_context(&self, node: usize, tree: &EdgeTree) -> usize {
        let age = (self.passes - self.since[node]).min(2) as usize;
        if node >= self.tree_nodes { 12 + age } else { age * 4 + tree.level_class(node) }
    }

    /// The `ctx` LoD-0 contexts of LoD-0 node v (§9.3.2): the previous LoD-0 vertex's
    /// significance so far, and its sign (0 none, 1 positive, 2 negative).
    #[inline]
    fn lod0_contexts(&self, v: usize) -> (usize, usize) {
        if v == self.tree_nodes || !self.significant[v - 1] { (0, 0) } else { (1, 1 + self.negative[v - 1] as usize) }
    }

    /// Codes the LoD-0 part of a `ctx` dominant pass (§9.3.2): every LoD-0 value not yet
    /// significant codes *significant?* and, if so, its sign.
    fn put_lod0(&mut self, enc: &mut RangeEncoder, mags: &[u32], negs: &[bool], t: u32, stats: &mut PassStats) {
        for v in self.tree_nodes..self.significant.len() {
            if self.significant[v] {
                continue;
            }
            let (c, sc) = self.lod0_contexts(v);
            let new = mags[v] >= t;
            enc.put_bit(&mut self.ctx.lod0_significance[c], new);
            if new {
                enc.put_bit(&mut self.ctx.lod0_sign[sc], negs[v]);
                self.became_significant(v, negs[v], t);
            }
            stats.symbols[Symbol::of_lod0(new, negs[v]) as usize] += 1;
        }
    }

    /// Decodes the LoD-0 part of a `ctx` dominant pass, mirroring [`Self::put_lod0`].
    fn get_lod0(&mut self, dec: &mut RangeDecoder, t: u32, stats: &mut PassStats) {
        for v in self.tree_nodes..self.significant.len() {
            if self.significant[v] {
                continue;
            }
            let (c, sc) = self.lod0_contexts(v);
            let new = dec.get_bit(&mut self.ctx.lod0_significance[c]);
            let neg = new && dec.get_bit(&mut self.ctx.lod0_sign[sc]);
            if new {
                self.became_significant(v, neg, t);
            }
            stats.symbols[Symbol::of_lod0(new, neg) as usize] += 1;
        }
    }

    /// Node `i` became significant at threshold `t` in this pass.
    #[inline(always)]
    fn became_significant(&mut self, i: usize, negative: bool, t: u32) {
        self.significant[i] = true;
        self.negative[i] = negative;
        if self.profile == Profile::Ctx {
            self.since[i] = self.passes;
        }
        self.sublist.push(i as u32);
        self.lo.push(t);
    }

    /// Tree node i became significant: its neighbours (§9.2.1) and its parent count it.
    #[inline(always)]
    fn count_significant(&mut self, i: usize, tree: &EdgeTree) {
        if self.profile == Profile::Ctx {
            let sign = if self.negative[i] { -1 } else { 1 };
            // Padded lists count into the spare slot at `tree.len()`.
            let list = match tree.neighbour_quad(i) {
                Some(q) => &q[..],
                None => tree.neighbours(i),
            };
            for &j in list {
                let a = &mut self.around[j as usize];
                a.significant = a.significant.saturating_add(1);
                a.sign_sum = a.sign_sum.saturating_add(sign);
            }
            if let Some(p) = tree.parent(i) {
                self.sig_children[p] = self.sig_children[p].saturating_add(1);
            }
        }
    }
}

/// Where a node sits in the dominant scan: what its `ctx` contexts need (spec §9.3.5), set up
/// once per level and per parent instead of looked up for every node.
#[derive(Clone, Copy, Debug)]
struct NodeCtx {
    /// The parent's state π (0 for a root), with its sign for the sign's context.
    pi: usize,
    /// π′: π without the sign, for the node contexts (§9.3.5).
    pi_unsigned: usize,
    /// min(level − 1, 3).
    level: usize,
    /// β: an earlier sibling new in this pass or, for a root, a significant neighbouring root.
    beta: bool,
    /// The last child of an IZ parent whose other children were all ZTR.
    forced: bool,
    /// A node of level L.
    leaf: bool,
}

impl NodeCtx {
    #[inline]
    fn context(&self) -> usize {
        CtxModels::node(self.pi_unsigned, self.level, self.beta)
    }
}

/// The scan's state under one parent (§9.3.5): whether a child visited so far became
/// significant in this pass, and whether a significant descendant is still owed (the parent
/// was coded IZ and every child so far was ZTR).
#[derive(Clone, Copy, Debug, Default)]
struct Siblings {
    new: bool,
    owed: bool,
}

/// One dominant pass's scan (spec §9.3.2), shared by encoder and decoder: the roots in node
/// order, then level by level the children of every node of the level above that was neither
/// ZTR nor a leaf, in the order those parents were visited. Walking parents, not children,
/// gives each child's context from its parent once per parent. `code` codes or decodes node
/// i's symbol and says whether anything was coded.
#[inline(always)]
fn dominant_scan(
    state: &mut ComponentState,
    tree: &EdgeTree,
    t: u32,
    stats: &mut PassStats,
    mut code: impl FnMut(&mut ComponentState, usize, &NodeCtx) -> Result<(Symbol, bool)>,
) -> Result<()> {
    let levels = tree.levels();
    let ctx = state.profile == Profile::Ctx;
    let mut cur = std::mem::take(&mut state.cur);
    let mut next = std::mem::take(&mut state.next);
    cur.clear();
    next.clear();
    let leaf = levels == 1;
    let mut under = Siblings::default();
    for i in 0..tree.roots() {
        let beta = ctx && state.around[i].significant > 0;
        let at = NodeCtx { pi: 0, pi_unsigned: 0, level: 0, beta, forced: false, leaf };
        let (sym, coded) = code(state, i, &at)?;
        if visited(state, tree, i, sym, coded, leaf, t, stats, &mut under)? {
            cur.push(i as u32);
        }
    }
    let mut level = 1;
    while !cur.is_empty() {
        level += 1;
        let lv = (level - 1).min(3);
        // Two copies of the loop, so that the leaf level's checks fold away.
        if level == levels {
            scan_children::<true, _>(state, tree, t, stats, &mut code, &cur, &mut next, lv)?;
        } else {
            scan_children::<false, _>(state, tree, t, stats, &mut code, &cur, &mut next, lv)?;
        }
        std::mem::swap(&mut cur, &mut next);
        next.clear();
    }
    state.cur = cur;
    state.next = next;
    Ok(())
}

/// Visits the children of the nodes in `parents` (one level, in order), appending to `next`
/// those whose own children come next. `LEAF`: the children are of level L.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn scan_children<const LEAF: bool, F>(
    state: &mut ComponentState,
    tree: &EdgeTree,
    t: u32,
    stats: &mut PassStats,
    code: &mut F,
    parents: &[u32],
    next: &mut Vec<u32>,
    level: usize,
) -> Result<()>
where
    F: FnMut(&mut ComponentState, usize, &NodeCtx) -> Result<(Symbol, bool)>,
{
    let ctx = state.profile == Profile::Ctx;
    for &p in parents {
        let p = p as usize;
        let pi = if ctx { state.child_context[p] as usize } else { 0 };
        // The node contexts do not split by the parent's sign; the sign's context does.
        let pi_unsigned = if pi >= 5 { pi - 4 } else { pi };
        // A parent coded IZ (π = 2, 3, 4, 6, 7: visited, not new) owes a significant
        // descendant until a child is found that is not ZTR.
        let mut under = Siblings { new: false, owed: matches!(pi, 2..=4 | 6 | 7) };
        let kids = tree.children(p);
        let last = kids.len().wrapping_sub(1);
        for (j, &c) in kids.iter().enumerate() {
            let c = c as usize;
            let at = NodeCtx { pi, pi_unsigned, level, beta: under.new, forced: under.owed && j == last, leaf: LEAF };
            let (sym, coded) = code(state, c, &at)?;
            if visited(state, tree, c, sym, coded, LEAF, t, stats, &mut under)? {
                next.push(c as u32);
            }
        }
    }
    Ok(())
}

/// Updates the state after node i's symbol; returns whether its children are visited next.
/// The checks can fail only on a decoded `paper` symbol, since `ctx` cannot code either case.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn visited(
    state: &mut ComponentState,
    tree: &EdgeTree,
    i: usize,
    sym: Symbol,
    coded: bool,
    leaf: bool,
    t: u32,
    stats: &mut PassStats,
    under: &mut Siblings,
) -> Result<bool> {
    if coded {
        stats.symbols[sym as usize] += 1;
    }
    state.coded(i, sym, leaf, under);
    match sym {
        Symbol::Pos | Symbol::Neg => {
            if state.significant[i] {
                return decode_error(format!("zerotree: node {i} coded significant twice"));
            }
            state.became_significant(i, sym == Symbol::Neg, t);
            state.count_significant(i, tree);
            Ok(!leaf)
        }
        Symbol::Ztr => Ok(false),
        Symbol::Iz if leaf => decode_error(format!("zerotree: IZ coded for leaf node {i}")),
        Symbol::Iz => Ok(true),
    }
}

/// Encodes one pass of one component; `mags` and `negs` are the true magnitudes and signs.
pub fn encode_pass(
    state: &mut ComponentState,
    tree: &EdgeTree,
    mags: &[u32],
    negs: &[bool],
) -> (Vec<u8>, Option<Refinement>, PassStats) {
    let t = state.threshold();
    let mut stats = PassStats::default();
    // Largest "counted" magnitude among each node's descendants, bottom-up (children have
    // higher indices than their parents).
    let n = tree.len();
    let mut desc = vec![0u32; n];
    for i in (0..n).rev() {
        let mut m = 0;
        for &c in tree.children(i) {
            let c = c as usize;
            let own = if state.significant[c] { 0 } else { mags[c] };
            m = m.max(own).max(desc[c]);
        }
        desc[i] = m;
    }
    let mut enc = RangeEncoder::new();
    state.put_lod0(&mut enc, mags, negs, t, &mut stats);
    dominant_scan(
        state,
        tree,
        t,
        &mut stats,
        #[inline(always)]
        |state, i, at| {
            let m = if state.significant[i] { 0 } else { mags[i] };
            let sym = if m >= t {
                if negs[i] { Symbol::Neg } else { Symbol::Pos }
            } else if desc[i] < t {
                Symbol::Ztr
            } else {
                Symbol::Iz
            };
            Ok((sym, state.put_symbol(&mut enc, i, tree, at, sym)))
        },
    )
    .expect("the encoder's own symbols are consistent");
    let dominant = enc.finish();
    stats.dominant_bytes = dominant.len() as u32;
    let refinement = (t >= 2).then(|| {
        let half = t / 2;
        stats.refinement_bits = state.sublist.len() as u32;
        if state.profile == Profile::Ctx {
            // §9.3.6: every bit range coded with its age and level context.
            let mut enc = RangeEncoder::new();
            for j in 0..state.sublist.len() {
                let node = state.sublist[j] as usize;
                let b = mags[node] >= state.lo[j] + half;
                if b {
                    state.lo[j] += half;
                }
                let c = state.refinement_context(node, tree);
                enc.put_bit(&mut state.ctx.refinement[c], b);
            }
            let bytes = enc.finish();
            stats.subordinate_bytes = bytes.len() as u32;
            return Refinement { rlgr: false, bytes };
        }
        let mut bits = Vec::with_capacity(state.sublist.len());
        for (j, &node) in state.sublist.iter().enumerate() {
            let b = mags[node as usize] >= state.lo[j] + half;
            if b {
                state.lo[j] += half;
            }
            bits.push(b as i32);
        }
        let mut raw = BitWriter::new();
        for &b in &bits {
            raw.put_bit(b == 1);
        }
        let raw = raw.finish();
        let coded = rlgr::encode_to_bytes(&bits);
        stats.refinement_bits = bits.len() as u32;
        let r = if coded.len() < raw.len() {
            Refinement { rlgr: true, bytes: coded }
        } else {
            Refinement { rlgr: false, bytes: raw }
        };
        stats.rlgr = r.rlgr;
        stats.subordinate_bytes = r.bytes.len() as u32;
        r
    });
    state.passes += 1;
    (dominant, refinement, stats)
}

/// Decodes one pass of one component, mirroring [`encode_pass`]. In a `partial` unit the
/// refinement section may be missing (§7.4.1).
pub fn decode_pass(
    state: &mut ComponentState,
    tree: &EdgeTree,
    dominant: &[u8],
    refinement: Option<&Refinement>,
    partial: bool,
) -> Result<PassStats> {
    let t = state.threshold();
    let mut stats = PassStats { dominant_bytes: dominant.len() as u32, ..Default::default() };
    let mut dec = RangeDecoder::new(dominant);
    state.get_lod0(&mut dec, t, &mut stats);
    dominant_scan(
        state,
        tree,
        t,
        &mut stats,
        #[inline(always)]
        |state, i, at| state.get_symbol(&mut dec, i, tree, at),
    )?;
    match (t >= 2, refinement) {
        (true, Some(r)) if state.profile == Profile::Ctx => {
            if r.rlgr {
                return decode_error("zerotree: RLGR refinement in profile ctx");
            }
            let half = t / 2;
            let mut dec = RangeDecoder::new(&r.bytes);
            for j in 0..state.sublist.len() {
                let node = state.sublist[j] as usize;
                let c = state.refinement_context(node, tree);
                if dec.get_bit(&mut state.ctx.refinement[c]) {
                    state.lo[j] += half;
                }
            }
            stats.refinement_bits = state.sublist.len() as u32;
            stats.subordinate_bytes = r.bytes.len() as u32;
        }
        (true, Some(r)) => {
            let n = state.sublist.len();
            let half = t / 2;
            let mut reader = BitReader::new(&r.bytes);
            let bits = if r.rlgr {
                rlgr::decode(&mut reader, n, 1)?
            } else {
                if r.bytes.len() != n.div_ceil(8) {
                    return decode_error(format!("zerotree: {} raw refinement bytes for {n} bits", r.bytes.len()));
                }
                (0..n).map(|j| (r.bytes[j >> 3] >> (7 - (j & 7)) & 1) as i32).collect()
            };
            for (j, &b) in bits.iter().enumerate() {
                if b < 0 {
                    return decode_error("zerotree: negative refinement bit");
                }
                if b == 1 {
                    state.lo[j] += half;
                }
            }
            stats.refinement_bits = n as u32;
            stats.rlgr = r.rlgr;
            stats.subordinate_bytes = r.bytes.len() as u32;
        }
        (false, None) => {}
        (true, None) if partial => state.unrefined = true,
        (true, None) => return decode_error("zerotree: pass lacks its refinement section"),
        (false, Some(_)) => return decode_error("zerotree: refinement section at threshold 1"),
    }
    state.passes += 1;
    Ok(stats)
}
