//! The paper's Fig. 5: two triangles ABC and BDC, L = 2, with chosen coefficients. The symbol
//! and refinement-bit sequences per pass below were worked out by hand from the rules (spec
//! §9.3), and the test reads them back out of the coded pass bytes with an independent decoder.
//!
//! Base vertices A=0, B=1, C=2, D=3. Level-1 nodes (one per base edge, in TM order):
//! AB, AC, BC, BD, CD. Each has 3 children (4 for the shared edge BC). Values, one component:
//!
//! | node | value | | node | value |
//! |---|---|---|---|---|
//! | AB | 12 | | first child of AB | 2 |
//! | AC | 0 | | first child of AC | 6 |
//! | BC | −5 | | first child of BC | −3 |
//! | BD | 0 | | children of BD | 0 |
//! | CD | 1 | | first child of CD | 1 |
//!
//! Every other child is 0. cmax = 12, so T0 = 8 and the passes run at T = 8, 4, 2, 1.
//!
//! - T=8: AB POS; AC ZTR (6 < 8); BC ZTR; BD ZTR; CD ZTR; AB's 3 children ZTR (the rest are
//!   inside zerotrees). Refinement of [AB]: 12 ≥ 8+4 → 1.
//! - T=4: AB ZTR (significant, counts as 0; child 2 < 4); AC IZ (child 6); BC NEG; BD ZTR;
//!   CD ZTR; then, in the order of their parents, AC's children (6 → POS, others ZTR) and BC's
//!   4 children (all ZTR: 3 < 4). Refinement of [AB, BC, ACc]: 12 ≥ 14? 0; 5 ≥ 6? 0; 6 ≥ 6 → 1.
//! - T=2: AB IZ (child 2); AC ZTR (its 6 is significant now); BC IZ (child −3); BD ZTR; CD ZTR
//!   (1 < 2); AB's children (2 → POS, others ZTR); BC's children (−3 → NEG, others ZTR).
//!   Refinement of [AB, BC, ACc, ABc, BCc], half = 1: 12 ≥ 13? 0; 5 ≥ 5 → 1; 6 ≥ 7? 0;
//!   2 ≥ 3? 0; 3 ≥ 3 → 1.
//! - T=1: AB ZTR; AC ZTR; BC ZTR; BD ZTR; CD POS; CD's children (1 → POS, others ZTR). No
//!   refinement at T = 1.
//!
//! Reconstructions (centre of the interval, §9.3.4): after T=8: AB = 12 + ... interval [12,16)
//! → 14. After T=4: AB [12,14) → 13, BC [4,6) → −5, ACc [6,8) → 7. After T=2 intervals have
//! length 1: AB 12, BC −5, ACc 6, ABc 2, BCc −3. After T=1: everything exact.

use ztmesh::entropy::arith::BitModel;
use ztmesh::entropy::{AdaptiveModel, BitReader, RangeDecoder, rlgr};
use ztmesh::quant::Coefficients;
use ztmesh::remesh::Hierarchy;
use ztmesh::zerotree::{EdgeTree, Profile, Symbol, ZerotreeDecoder, ZerotreeEncoder};

const AB: usize = 0;
const AC: usize = 1;
const BC: usize = 2;
const BD: usize = 3;
const CD: usize = 4;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Role {
    Root(usize),
    /// The chosen (first) child of a root.
    First(usize),
    /// Any other child of a root.
    Other(usize),
}

use Symbol::*;

/// The hand-derived symbol of each node in each pass; `None` means skipped (inside a zerotree).
fn expected(pass: usize, role: Role) -> Option<Symbol> {
    match (pass, role) {
        (0, Role::Root(AB)) => Some(Pos),
        (0, Role::Root(_)) => Some(Ztr),
        (0, Role::First(AB) | Role::Other(AB)) => Some(Ztr),
        (0, _) => None,

        (1, Role::Root(AB)) => Some(Ztr),
        (1, Role::Root(AC)) => Some(Iz),
        (1, Role::Root(BC)) => Some(Neg),
        (1, Role::Root(_)) => Some(Ztr),
        (1, Role::First(AC)) => Some(Pos),
        (1, Role::Other(AC) | Role::First(BC) | Role::Other(BC)) => Some(Ztr),
        (1, _) => None,

        (2, Role::Root(AB) | Role::Root(BC)) => Some(Iz),
        (2, Role::Root(_)) => Some(Ztr),
        (2, Role::First(AB)) => Some(Pos),
        (2, Role::First(BC)) => Some(Neg),
        (2, Role::Other(AB) | Role::Other(BC)) => Some(Ztr),
        (2, _) => None,

        (3, Role::Root(CD)) => Some(Pos),
        (3, Role::Root(_)) => Some(Ztr),
        (3, Role::First(CD)) => Some(Pos),
        (3, Role::Other(CD)) => Some(Ztr),
        (3, _) => None,
        _ => unreachable!(),
    }
}

const REFINEMENT: [&[i32]; 4] = [&[1], &[0, 0, 1], &[0, 1, 0, 0, 1], &[]];

/// Fig. 5's mesh, its edge trees, each node's role and the chosen coefficients.
fn fig5() -> (Hierarchy, EdgeTree, Vec<Role>, Vec<i32>) {
    let h = Hierarchy::build(4, &[[0, 1, 2], [1, 3, 2]], 2).unwrap();
    let tree = EdgeTree::build(&h);
    assert_eq!(h.parents[..5], [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]], "roots AB, AC, BC, BD, CD");
    let n0 = 4;
    let sizes = [AB, AC, BC, BD, CD].map(|r| tree.children(r).len());
    assert_eq!(sizes, [3, 3, 4, 3, 3], "the shared edge BC has four children");
    let mut roles = vec![Role::Root(0); tree.len()];
    let mut values = vec![0i32; n0 + tree.len()];
    values[..4].copy_from_slice(&[3, 0, -1, 0]);
    let root_values = [12, 0, -5, 0, 1];
    let first_values = [2, 6, -3, 0, 1];
    for r in 0..5 {
        roles[r] = Role::Root(r);
        values[n0 + r] = root_values[r];
        for (i, &c) in tree.children(r).iter().enumerate() {
            roles[c as usize] = if i == 0 { Role::First(r) } else { Role::Other(r) };
            if i == 0 {
                values[n0 + c as usize] = first_values[r];
            }
        }
    }
    (h, tree, roles, values)
}

#[test]
fn fig5_two_triangles_symbols_and_refinement_bits() {
    let (_h, tree, roles, values) = fig5();
    let n0 = 4;
    let coeffs = Coefficients { comps: vec![values.clone()] };
    let mut enc = ZerotreeEncoder::new(&tree, &coeffs, n0, Profile::Paper);
    assert_eq!(enc.plans()[0].k0, Some(3), "T0 = 8");
    assert_eq!(enc.total_passes(), 4);
    let mut model = AdaptiveModel::<4>::new();
    let mut dec = ZerotreeDecoder::new(&tree, enc.plans(), n0, Profile::Paper);
    let after: [&[(usize, i32)]; 4] =
        [&[(AB, 14)], &[(AB, 13), (BC, -5)], &[(AB, 12), (BC, -5)], &[(AB, 12), (BC, -5), (CD, 1)]];
    for pass in 0..4 {
        let (unit, stats) = enc.encode_pass().expect("pass exists");
        // Scan order (spec §9.3.2): the roots, then level by level the children of every visited
        // node not coded ZTR, in visiting order. Visited nodes must have a hand-derived symbol;
        // nodes the scan never reaches must be marked skipped (None) in the table.
        let mut want = Vec::new();
        let mut visited = vec![false; tree.len()];
        let mut level: Vec<usize> = (0..tree.roots()).collect();
        while !level.is_empty() {
            let mut next = Vec::new();
            for &i in &level {
                visited[i] = true;
                let sym = expected(pass, roles[i]).unwrap_or_else(|| panic!("pass {pass}: node {i} visited"));
                want.push(sym);
                if sym != Ztr {
                    next.extend(tree.children(i).iter().map(|&c| c as usize));
                }
            }
            level = next;
        }
        for i in 0..tree.len() {
            assert_eq!(visited[i], expected(pass, roles[i]).is_some(), "pass {pass}: node {i} skip rule");
        }
        let dom = unit.comps[0].dominant.as_ref().expect("dominant section");
        let mut rd = RangeDecoder::new(dom);
        let got: Vec<Symbol> = (0..want.len()).map(|_| [Pos, Neg, Ztr, Iz][rd.get(&mut model).unwrap()]).collect();
        assert_eq!(got, want, "pass {pass} dominant symbols");
        let counts = [Pos, Neg, Ztr, Iz].map(|s| want.iter().filter(|&&w| w == s).count() as u32);
        assert_eq!(stats[0].symbols, counts, "pass {pass}: no symbols beyond the hand-derived ones");
        match &unit.comps[0].refinement {
            Some(r) => {
                let n = REFINEMENT[pass].len();
                let bits: Vec<i32> = if r.rlgr {
                    rlgr::decode(&mut BitReader::new(&r.bytes), n, 1).unwrap()
                } else {
                    let mut br = BitReader::new(&r.bytes);
                    (0..n).map(|_| br.bit().unwrap() as i32).collect()
                };
                assert_eq!(bits, REFINEMENT[pass], "pass {pass} refinement bits");
            }
            None => assert!(REFINEMENT[pass].is_empty() && pass == 3, "only T = 1 has no refinement"),
        }
        // LoD 0 rides in pass 0 only.
        assert_eq!(unit.comps[0].lod0.is_some(), pass == 0);
        dec.decode_pass(&unit).unwrap();
        let rec = dec.reconstruction();
        assert_eq!(rec, enc.reconstruction(), "pass {pass}: encoder and decoder agree");
        for &(node, v) in after[pass] {
            assert_eq!(rec.comps[0][n0 + node], v, "pass {pass}: node {node}");
        }
        let acc_first = n0 + tree.children(AC)[0] as usize;
        let expect_acc = [0, 7, 6, 6][pass];
        assert_eq!(rec.comps[0][acc_first], expect_acc, "pass {pass}: first child of AC");
    }
    assert!(enc.encode_pass().is_none(), "the encoder stops by itself");
    assert_eq!(dec.reconstruction().comps[0], values, "lossless after the last pass");
}

/// The EZW symbol of node i at threshold t (spec §8.4, §9.3.2) straight from the values: the
/// oracle the `ctx` decoding below is checked against.
fn oracle_symbol(tree: &EdgeTree, mags: &[u32], negs: &[bool], significant: &[bool], i: usize, t: u32) -> Symbol {
    let counted = |j: usize| if significant[j] { 0 } else { mags[j] };
    if counted(i) >= t {
        return if negs[i] { Neg } else { Pos };
    }
    let mut stack: Vec<usize> = tree.children(i).iter().map(|&c| c as usize).collect();
    while let Some(j) = stack.pop() {
        if counted(j) >= t {
            return Iz;
        }
        stack.extend(tree.children(j).iter().map(|&c| c as usize));
    }
    Ztr
}

/// Each pass's (node, symbol) list, in scan order.
type PassSymbols = Vec<Vec<(usize, Symbol)>>;

/// Decodes a `ctx` stream of `values` with the test's own reading of spec §9.2.1, §9.3.5 and
/// §9.3.6 (binarised symbols, every context index computed here from the spec's definitions,
/// the binary models of §9.5.3), and checks every symbol and refinement bit against the
/// oracle. Returns the per-pass symbol lists, the number of forced symbols met and how often
/// each κ was used.
fn check_ctx_against_spec(
    h: &Hierarchy,
    tree: &EdgeTree,
    values: &[i32],
    n0: usize,
) -> (PassSymbols, usize, [usize; 3]) {
    let nodes = tree.len();
    // Node order of the passes (§9.3.2): the tree nodes, then LoD 0 as nodes nodes..nodes + n0.
    let ordered: Vec<i32> = values[n0..].iter().chain(&values[..n0]).copied().collect();
    let mags: Vec<u32> = ordered.iter().map(|v| v.unsigned_abs()).collect();
    let negs: Vec<bool> = ordered.iter().map(|&v| v < 0).collect();
    let coeffs = Coefficients { comps: vec![values.to_vec()] };
    let mut enc = ZerotreeEncoder::new(tree, &coeffs, n0, Profile::Ctx);
    let mut dec = ZerotreeDecoder::new(tree, enc.plans(), n0, Profile::Ctx);
    let k0 = enc.plans()[0].k0.expect("a tree component");
    let level: Vec<usize> = (0..nodes).map(|i| h.level_of(n0 + i)).collect();
    // §9.2.1: the other two midpoints of every face a node's vertex is a midpoint of.
    let mut neighbours = vec![Vec::new(); nodes];
    for mids in h.face_mids.iter().flatten() {
        for j in 0..3 {
            let others = [mids[(j + 1) % 3], mids[(j + 2) % 3]].map(|v| v as usize - n0);
            neighbours[mids[j] as usize - n0].extend(others);
        }
    }
    let (mut significant, mut negative) = (vec![false; nodes + n0], vec![false; nodes + n0]);
    let (mut since, mut last) = (vec![0usize; nodes + n0], vec![Ztr; nodes]);
    let mut sig_model = [BitModel::default(); 80];
    let mut ztr_model = [BitModel::default(); 80];
    let mut ztr_sig_model = [BitModel::default(); 120];
    let mut sign_model = [BitModel::default(); 36];
    let mut ref_model = [BitModel::default(); 15];
    let mut lod0_sig_model = [BitModel::default(); 2];
    let mut lod0_sign_model = [BitModel::default(); 3];
    let (mut list, mut lo): (Vec<usize>, Vec<u32>) = (Vec::new(), Vec::new());
    let (mut passes, mut forced_seen, mut kappa_seen) = (Vec::new(), 0, [0usize; 3]);
    for pass in 0..=k0 as usize {
        let t = 1u32 << (k0 as usize - pass);
        let (unit, stats) = enc.encode_pass().expect("pass exists");
        let mut rd = RangeDecoder::new(unit.comps[0].dominant.as_ref().expect("dominant section"));
        let mut new_now = vec![false; nodes];
        let mut coded = [0u32; 4];
        // LoD 0 first, in vertex order: the previous vertex's significance and sign as context.
        for i in nodes..nodes + n0 {
            if significant[i] {
                continue;
            }
            let prev = (i > nodes && significant[i - 1]).then(|| negative[i - 1]);
            let new = rd.get_bit(&mut lod0_sig_model[prev.is_some() as usize]);
            assert_eq!(new, mags[i] >= t, "pass {pass}: LoD-0 vertex {}", i - nodes);
            coded[2] += !new as u32;
            if new {
                let neg = rd.get_bit(&mut lod0_sign_model[prev.map_or(0, |n| 1 + n as usize)]);
                assert_eq!(neg, negs[i], "pass {pass}: LoD-0 sign of vertex {}", i - nodes);
                coded[neg as usize] += 1;
                significant[i] = true;
                negative[i] = neg;
                since[i] = pass;
                list.push(i);
                lo.push(t);
            }
        }
        let mut symbols = Vec::new();
        let mut level_nodes: Vec<usize> = (0..tree.roots()).collect();
        while !level_nodes.is_empty() {
            let mut next = Vec::new();
            for &i in &level_nodes {
                let want = oracle_symbol(tree, &mags, &negs, &significant, i, t);
                let parent = tree.parent(i);
                let pi = parent.map_or(0, |p| {
                    let nu = if significant[p] && negative[p] { 4 } else { 0 };
                    match last[p] {
                        Pos | Neg => 1 + nu,
                        _ if significant[p] && since[p] + 1 == pass => 2 + nu,
                        _ if significant[p] => 3 + nu,
                        _ => 4,
                    }
                });
                let earlier = |p: usize| tree.children(p).iter().take_while(|&&c| c as usize != i).map(|&c| c as usize);
                let beta = match parent {
                    Some(p) => earlier(p).any(|c| new_now[c]),
                    None => neighbours[i].iter().any(|&j| significant[j]),
                };
                let forced = parent.is_some_and(|p| {
                    last[p] == Iz && tree.children(p).last() == Some(&(i as u32)) && earlier(p).all(|c| last[c] == Ztr)
                });
                forced_seen += forced as usize;
                let lv = (level[i] - 1).min(3);
                let pi_unsigned = if pi >= 5 { pi - 4 } else { pi };
                let c = (4 * pi_unsigned + lv) * 2 + beta as usize;
                let leaf = tree.children(i).is_empty();
                let nu = parent.is_some() && neighbours[i].iter().any(|&j| significant[j]);
                let kids = tree.children(i);
                let kappa = match kids.iter().filter(|&&k| significant[k as usize]).count() {
                    0 => 0,
                    n if n == kids.len() => 2,
                    _ => 1,
                };
                let (got, was_coded) = if significant[i] {
                    assert!(!(leaf && forced), "a valid stream never forces a significant leaf");
                    if leaf {
                        (Ztr, false)
                    } else if forced {
                        (Iz, false)
                    } else {
                        kappa_seen[kappa] += 1;
                        (if rd.get_bit(&mut ztr_sig_model[3 * c + kappa]) { Ztr } else { Iz }, true)
                    }
                } else if !leaf && !forced && rd.get_bit(&mut ztr_model[2 * c + nu as usize]) {
                    (Ztr, true)
                } else if (leaf && forced) || rd.get_bit(&mut sig_model[2 * c + (leaf && nu) as usize]) {
                    let rho = match pi {
                        1..=3 => 1,
                        5..=7 => 2,
                        _ => 0,
                    };
                    let sum: i32 = neighbours[i]
                        .iter()
                        .filter(|&&j| significant[j])
                        .map(|&j| if negative[j] { -1 } else { 1 })
                        .sum();
                    let mu = (sum.signum() + 1) as usize;
                    (if rd.get_bit(&mut sign_model[(3 * rho + mu) * 4 + lv]) { Neg } else { Pos }, true)
                } else if leaf {
                    (Ztr, true)
                } else {
                    (Iz, true)
                };
                assert_eq!(got, want, "pass {pass}: node {i}");
                if was_coded {
                    coded[got as usize] += 1;
                }
                symbols.push((i, got));
                last[i] = got;
                if let Pos | Neg = got {
                    significant[i] = true;
                    negative[i] = got == Neg;
                    since[i] = pass;
                    new_now[i] = true;
                    list.push(i);
                    lo.push(t);
                }
                if got != Ztr {
                    next.extend(tree.children(i).iter().map(|&c| c as usize));
                }
            }
            level_nodes = next;
        }
        assert_eq!(stats[0].symbols, coded, "pass {pass}: the coded symbols, no more");
        match &unit.comps[0].refinement {
            Some(r) => {
                assert!(!r.rlgr, "ctx refinement is range coded");
                let mut rd = RangeDecoder::new(&r.bytes);
                for (j, &i) in list.iter().enumerate() {
                    let a = (pass - since[i]).min(2);
                    let ctx = if i >= nodes { 12 + a } else { 4 * a + (level[i] - 1).min(3) };
                    let bit = rd.get_bit(&mut ref_model[ctx]);
                    assert_eq!(bit, mags[i] >= lo[j] + t / 2, "pass {pass}: refinement of node {i}");
                    if bit {
                        lo[j] += t / 2;
                    }
                }
            }
            None => assert_eq!(t, 1, "only T = 1 has no refinement"),
        }
        dec.decode_pass(&unit).unwrap();
        assert_eq!(dec.reconstruction(), enc.reconstruction(), "pass {pass}: encoder and decoder agree");
        passes.push(symbols);
    }
    assert!(enc.encode_pass().is_none());
    assert_eq!(dec.reconstruction().comps[0], values, "lossless after the last pass");
    (passes, forced_seen, kappa_seen)
}

/// Profile `ctx` on Fig. 5's coefficients: the spec-side decoding finds the hand-derived symbols
/// again (the oracle agrees with the hand), and the refinement bits.
#[test]
fn fig5_ctx_binarised_symbols_and_refinement_bits() {
    let (h, tree, roles, values) = fig5();
    let (passes, _, _) = check_ctx_against_spec(&h, &tree, &values, 4);
    assert_eq!(passes.len(), 4);
    for (pass, symbols) in passes.iter().enumerate() {
        for &(i, s) in symbols {
            assert_eq!(Some(s), expected(pass, roles[i]), "pass {pass}: node {i}");
        }
    }
}

/// The forced symbol (§9.3.5): when only the last child of an IZ root is significant, the
/// child's significance is not coded. Deeper trees (L = 3) force nodes with children too.
#[test]
fn ctx_forced_last_children_decode() {
    let (h, tree, _roles, mut values) = fig5();
    let n0 = 4;
    for v in values[n0..].iter_mut() {
        *v = 0;
    }
    // AC = 0 with only its last child set: AC is IZ at every threshold down to the child's.
    let last = *tree.children(AC).last().unwrap() as usize;
    values[n0 + last] = 5;
    values[n0 + AB] = -9;
    let (_, forced, _) = check_ctx_against_spec(&h, &tree, &values, n0);
    assert!(forced >= 1, "the case under test occurs");
    let h3 = Hierarchy::build(4, &[[0, 1, 2], [1, 3, 2]], 3).unwrap();
    let tree3 = EdgeTree::build(&h3);
    let mut v3 = vec![0i32; n0 + tree3.len()];
    for (j, v) in v3.iter_mut().enumerate().skip(n0) {
        // A sparse, deterministic pattern across all three levels.
        *v = match (j * 7919) % 23 {
            0 => 11,
            1 => -6,
            2 => 3,
            3 => -1,
            _ => 0,
        };
    }
    let (_, forced3, _) = check_ctx_against_spec(&h3, &tree3, &v3, n0);
    assert!(forced3 >= 1, "forced symbols at L = 3");
}

/// Dense trees (every value non-zero, magnitudes spread over several bit planes) at L = 3: the
/// spec-side decoding meets every κ (none, some and all of a significant node's children
/// significant) and agrees with the codec.
#[test]
fn ctx_dense_trees_use_every_children_context() {
    let n0 = 4;
    let h = Hierarchy::build(n0, &[[0, 1, 2], [1, 3, 2]], 3).unwrap();
    let tree = EdgeTree::build(&h);
    let values: Vec<i32> = (0..n0 + tree.len())
        .map(|j| {
            let m = [1, 2, 3, 5, 9, 17, 30, 4, 7, 12][(j * 37) % 10];
            if (j * 11) % 3 == 0 { -m } else { m }
        })
        .collect();
    let (_, _, kappa) = check_ctx_against_spec(&h, &tree, &values, n0);
    assert!(kappa.iter().all(|&k| k > 0), "every κ occurs: {kappa:?}");
}

/// In `ctx` the refinement section is always range coded: a unit flagged RLGR is refused with a
/// typed error, not decoded as something else.
#[test]
fn ctx_refuses_an_rlgr_refinement_section() {
    let (_h, tree, _roles, values) = fig5();
    let coeffs = Coefficients { comps: vec![values] };
    let mut enc = ZerotreeEncoder::new(&tree, &coeffs, 4, Profile::Ctx);
    let mut dec = ZerotreeDecoder::new(&tree, enc.plans(), 4, Profile::Ctx);
    let (mut unit, _) = enc.encode_pass().expect("pass 0");
    unit.comps[0].refinement.as_mut().expect("pass 0 refines").rlgr = true;
    let err = dec.decode_pass(&unit).expect_err("RLGR refinement in ctx");
    assert!(err.to_string().contains("RLGR refinement in profile ctx"), "{err}");
}

/// In `ctx`, LoD 0 is coded bit plane by bit plane in the passes (§9.3.2), not exactly up
/// front: after pass n (threshold T) every value, LoD 0 included, is within T of the truth, a
/// LoD-0 value larger than every tree value sets k0, and a cut stream's LoD 0 is not yet exact.
#[test]
fn ctx_lod0_is_embedded() {
    let h = Hierarchy::build(4, &[[0, 1, 2], [1, 3, 2]], 3).unwrap();
    let tree = EdgeTree::build(&h);
    let n0 = 4;
    let mut values = vec![0i32; n0 + tree.len()];
    values[..n0].copy_from_slice(&[-45, 7, 0, 19]);
    for (j, v) in values.iter_mut().enumerate().skip(n0) {
        *v = [9, -3, 0, 0, 1, 0, -12, 0][j % 8];
    }
    let coeffs = Coefficients { comps: vec![values.clone()] };
    let mut enc = ZerotreeEncoder::new(&tree, &coeffs, n0, Profile::Ctx);
    assert_eq!(enc.plans()[0].k0, Some(5), "k0 from LoD 0's 45, above every tree value");
    assert!(!enc.plans()[0].lod0, "no LoD-0 section in ctx");
    let mut dec = ZerotreeDecoder::new(&tree, enc.plans(), n0, Profile::Ctx);
    let mut pass = 0u32;
    while let Some((unit, _)) = enc.encode_pass() {
        assert!(unit.comps[0].lod0.is_none());
        dec.decode_pass(&unit).unwrap();
        let rec = dec.reconstruction();
        let t = 32i32 >> pass;
        for (v, (&r, &x)) in rec.comps[0].iter().zip(&values).enumerate() {
            assert!((r - x).abs() < t.max(1), "pass {pass}: value {v} is {r}, truly {x}");
        }
        if pass == 0 {
            assert_ne!(&rec.comps[0][..n0], &values[..n0], "one pass does not make LoD 0 exact");
            assert_ne!(rec.comps[0][0], 0, "but its largest value is already there, coarsely");
        }
        pass += 1;
    }
    assert_eq!(pass, 6);
    assert_eq!(dec.reconstruction().comps[0], values);
}
