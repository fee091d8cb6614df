//! Replays the committed fuzz corpus (`fuzz/corpus/<target>/`, seeds and every regression input)
//! through the same harnesses the fuzz targets call, so a fixed crash stays fixed.

use std::path::Path;
use ztmesh::fuzzing;

fn replay(target: &str, harness: fn(&[u8])) -> usize {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus").join(target);
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let p = e.unwrap().path();
        let data = std::fs::read(&p).unwrap();
        harness(&data);
        // Every prefix too: truncation is the commonest real-world damage.
        for cut in (0..data.len()).step_by((data.len() / 64).max(1)) {
            harness(&data[..cut]);
        }
        n += 1;
    }
    n
}

#[test]
fn corpus_replays_without_panics() {
    assert!(replay("decode_frame", fuzzing::decode_frame_bytes) >= 6);
    assert!(replay("base_mesh", fuzzing::base_mesh_unit) >= 3);
    assert!(replay("mesh_parsers", fuzzing::mesh_parsers) >= 4);
    assert!(replay("entropy", fuzzing::entropy_round_trip) >= 1);
    assert!(replay("npz", fuzzing::npz) >= 3);
    assert!(replay("demux", fuzzing::demux) >= 3);
    assert!(replay("tables", fuzzing::tables) >= 5);
}
