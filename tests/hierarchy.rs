//! The subdivision hierarchy and the edge trees on real base meshes, and against the V-DMC Test
//! Model's own hierarchy.

mod common;

use std::collections::{HashMap, HashSet};
use ztmesh::codec::analyze;
use ztmesh::io::npz;
use ztmesh::remesh::Hierarchy;
use ztmesh::zerotree::EdgeTree;
use ztmesh::{EncoderConfig, mesh::synth};

/// Every node at levels ≥ 2 has exactly one parent, roots are the unique base edges, and child
/// counts are 4 for interior edges and 3 on the boundary.
fn check_tree(h: &Hierarchy) {
    let tree = EdgeTree::build(h);
    let n0 = h.base_vertices();
    assert_eq!(tree.len(), h.total_vertices() - n0, "one node per coefficient");
    let mut parent_of = vec![usize::MAX; tree.len()];
    for i in 0..tree.len() {
        for &c in tree.children(i) {
            assert_eq!(parent_of[c as usize], usize::MAX, "node {c} has two parents");
            parent_of[c as usize] = i;
            assert!(c as usize > i, "children come after parents in scan order");
        }
    }
    let roots = tree.roots();
    for (i, &p) in parent_of.iter().enumerate() {
        assert_eq!(p == usize::MAX, i < roots, "node {i}: only roots lack a parent");
    }
    let mut edge_faces: HashMap<(u32, u32), usize> = HashMap::new();
    for f in &h.faces[0] {
        for k in 0..3 {
            let (a, b) = (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]));
            *edge_faces.entry((a, b)).or_default() += 1;
        }
    }
    assert_eq!(roots, edge_faces.len(), "one tree per unique base edge");
    if h.levels >= 2 {
        for r in 0..roots {
            let [p, q] = h.parent(r + n0);
            assert_eq!(tree.children(r).len(), 2 + edge_faces[&(p, q)], "root {r}");
        }
    }
    // Parent edges are edges of the previous level's mesh.
    for k in 1..=h.levels as usize {
        let edges: HashSet<(u32, u32)> = h.faces[k - 1]
            .iter()
            .flat_map(|f| (0..3).map(move |i| (f[i].min(f[(i + 1) % 3]), f[i].max(f[(i + 1) % 3]))))
            .collect();
        for v in h.level_range(k) {
            let [p, q] = h.parent(v);
            assert!(edges.contains(&(p, q)), "vertex {v}: parent edge is a level-{} edge", k - 1);
        }
        assert_eq!(h.level_range(k).len(), edges.len(), "level {k}: one vertex per edge");
    }
}

#[test]
fn trees_on_generated_and_real_bases() {
    let m = synth::icosphere(2);
    check_tree(&Hierarchy::build(m.positions.len(), &m.faces, 3).unwrap());
    for rel in [common::BASKETBALL, common::BUNNY_HOLES] {
        let Some(m) = common::load(rel) else { return };
        let a = analyze(&m, &EncoderConfig::default()).unwrap();
        check_tree(&a.geometry.hierarchy);
    }
}

#[test]
fn subdivision_order_matches_the_vdmc_test_model() {
    let Some(dir) = common::anchors() else { return };
    for name in
        ["basketball_player_r1_fr0011.npz", "basketball_player_r3_fr0012.npz", "basketball_player_r5_fr0013.npz"]
    {
        let arrays = npz::read(&std::fs::read(dir.join(name)).unwrap()).unwrap();
        let get = |k: &str| arrays.iter().find(|a| a.name == k).unwrap_or_else(|| panic!("{name}: {k}"));
        let n0 = get("lod0").data.len();
        let faces: Vec<[u32; 3]> =
            get("base_faces").data.chunks(3).map(|c| [c[0] as u32, c[1] as u32, c[2] as u32]).collect();
        let h = Hierarchy::build(n0, &faces, 2).unwrap();
        for k in 1..=2 {
            let want: Vec<[u32; 2]> =
                get(&format!("level{k}_parents")).data.chunks(2).map(|c| [c[0] as u32, c[1] as u32]).collect();
            let got: Vec<[u32; 2]> = h.level_range(k).map(|v| h.parent(v)).collect();
            assert_eq!(got, want, "{name}: level {k} parents differ from the TM's");
        }
        check_tree(&h);
    }
}
