use ztmesh::*;
fn main() {
    let path = std::env::args().nth(1);
    let mesh = match &path { Some(p) => mesh::load(std::path::Path::new(p)).unwrap(), None => mesh::synth::blob(5, 0.0) };
    let t = std::time::Instant::now();
    let enc = encode_frame(&mesh, &EncoderConfig::default()).unwrap();
    println!("encode {:?} bytes {} passes {} report {:?}", t.elapsed(), enc.bytes.len(), enc.pass_ends.len() - 1, enc.report);
    for k in 0..enc.pass_ends.len() {
        let dec = decode_frame(enc.truncated(k), &DecodeOptions::default()).unwrap();
        let err: f64 = dec.mesh.positions.iter().zip(&enc.reconstruction.positions).map(|(a, b)| (*a - *b).length_squared()).sum::<f64>() / dec.mesh.positions.len() as f64;
        println!("pass {k}: bytes {} mse {err:.3e}", enc.pass_ends[k]);
    }
    let dec = decode_frame(&enc.bytes, &DecodeOptions::default()).unwrap();
    assert_eq!(dec.coefficients, enc.coefficients);
    assert_eq!(dec.mesh, enc.reconstruction);
    println!("lossless ok; {:?}", enc.stats.iter().map(|s| s.iter().map(|c| c.symbols).collect::<Vec<_>>()).collect::<Vec<_>>().first());
}
