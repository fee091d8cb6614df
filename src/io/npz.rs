//! NumPy `.npz` archives of int32 arrays: a writer, and a reader (stored or deflated entries).
//!
//! An `.npz` is a zip file of `.npy` files. The writer stores entries uncompressed (zip method 0)
//! with CRC-32s, which `numpy.load` reads directly. `.npy` is format version 1.0 with a
//! little-endian `<i4` array, C order, the header padded so the data starts at a multiple of 64.

use crate::error::{Result, decode_error};

/// Largest entry the reader accepts (uncompressed or compressed).
const MAX_ENTRY_BYTES: u64 = 1 << 31;

/// A named int32 array with its shape.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Array {
    /// The array's name in the archive (`NAME.npy`).
    pub name: String,
    /// Its shape, C order.
    pub shape: Vec<usize>,
    /// Its values, `shape.iter().product()` of them.
    pub data: Vec<i32>,
}

impl Array {
    /// An array named `name` of `shape` holding `data`.
    pub fn new(name: impl Into<String>, shape: Vec<usize>, data: Vec<i32>) -> Self {
        let a = Array { name: name.into(), shape, data };
        assert_eq!(a.shape.iter().product::<usize>(), a.data.len(), "npz: shape does not match data");
        a
    }
}

fn npy_bytes(a: &Array) -> Vec<u8> {
    let shape = match a.shape.len() {
        1 => format!("({},)", a.shape[0]),
        _ => format!("({})", a.shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '<i4', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + a.data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in &a.data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Serializes arrays as an `.npz` (entries `NAME.npy`).
pub fn write(arrays: &[Array]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for a in arrays {
        let name = format!("{}.npy", a.name);
        let data = npy_bytes(a);
        let crc = crc32fast::hash(&data);
        let offset = out.len() as u32;
        let common = |v: &mut Vec<u8>| {
            v.extend_from_slice(&20u16.to_le_bytes()); // version needed
            v.extend_from_slice(&0u16.to_le_bytes()); // flags
            v.extend_from_slice(&0u16.to_le_bytes()); // method: stored
            v.extend_from_slice(&0u16.to_le_bytes()); // time
            v.extend_from_slice(&0x21u16.to_le_bytes()); // date: 1980-01-01
            v.extend_from_slice(&crc.to_le_bytes());
            v.extend_from_slice(&(data.len() as u32).to_le_bytes());
            v.extend_from_slice(&(data.len() as u32).to_le_bytes());
            v.extend_from_slice(&(name.len() as u16).to_le_bytes());
            v.extend_from_slice(&0u16.to_le_bytes()); // extra
        };
        out.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        common(&mut out);
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(&data);
        central.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        central.extend_from_slice(&20u16.to_le_bytes()); // made by
        common(&mut central);
        central.extend_from_slice(&[0u8; 8]); // comment len, disk, internal attr, (2 of 4) external
        central.extend_from_slice(&[0u8; 2]);
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(name.as_bytes());
    }
    let cd_offset = out.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    out.extend_from_slice(&[0u8; 4]);
    out.extend_from_slice(&(arrays.len() as u16).to_le_bytes());
    out.extend_from_slice(&(arrays.len() as u16).to_le_bytes());
    out.extend_from_slice(&(central.len() as u32).to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out
}

/// Reads an `.npz` of `<i4` arrays, stored or deflated, checking CRCs. Entries are bounded by
/// their declared sizes, so a hostile archive cannot inflate without limit.
pub fn read(bytes: &[u8]) -> Result<Vec<Array>> {
    let mut out = Vec::new();
    let mut pos = 0usize;
    let u16_at = |p: usize| -> Result<usize> {
        bytes
            .get(p..p + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]) as usize)
            .ok_or(crate::Error::Decode("npz: truncated".into()))
    };
    let u32_at = |p: usize| -> Result<u32> {
        bytes
            .get(p..p + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .ok_or(crate::Error::Decode("npz: truncated".into()))
    };
    while u32_at(pos)? == 0x0403_4b50 {
        let flags = u16_at(pos + 6)?;
        let method = u16_at(pos + 8)?;
        let crc = u32_at(pos + 14)?;
        let mut csize = u32_at(pos + 18)? as u64;
        let mut size = u32_at(pos + 22)? as u64;
        if flags & 8 != 0 {
            return decode_error("npz: entries with data descriptors are not supported");
        }
        let name_len = u16_at(pos + 26)?;
        let extra = u16_at(pos + 28)?;
        let name_start = pos + 30;
        let data_start = name_start + name_len + extra;
        // Zip64 (numpy writes it): the real sizes sit in extra field 0x0001, uncompressed first.
        if size == u32::MAX as u64 || csize == u32::MAX as u64 {
            let ex =
                bytes.get(name_start + name_len..data_start).ok_or(crate::Error::Decode("npz: truncated".into()))?;
            let mut e = 0;
            while e + 4 <= ex.len() {
                let id = u16::from_le_bytes([ex[e], ex[e + 1]]);
                let len = u16::from_le_bytes([ex[e + 2], ex[e + 3]]) as usize;
                let body = ex.get(e + 4..e + 4 + len).ok_or(crate::Error::Decode("npz: bad extra field".into()))?;
                if id == 1 {
                    let mut f = body.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")));
                    if size == u32::MAX as u64 {
                        size = f.next().ok_or(crate::Error::Decode("npz: bad zip64 field".into()))?;
                    }
                    if csize == u32::MAX as u64 {
                        csize = f.next().ok_or(crate::Error::Decode("npz: bad zip64 field".into()))?;
                    }
                }
                e += 4 + len;
            }
        }
        if size > MAX_ENTRY_BYTES || csize > MAX_ENTRY_BYTES {
            return decode_error(format!("npz: entry of {size} bytes exceeds {MAX_ENTRY_BYTES}"));
        }
        let (size, csize) = (size as usize, csize as usize);
        let name = bytes.get(name_start..name_start + name_len).ok_or(crate::Error::Decode("npz: truncated".into()))?;
        let raw = bytes.get(data_start..data_start + csize).ok_or(crate::Error::Decode("npz: truncated".into()))?;
        let data = match method {
            0 => raw.to_vec(),
            8 => miniz_oxide::inflate::decompress_to_vec_with_limit(raw, size)
                .map_err(|e| crate::Error::Decode(format!("npz: inflate failed: {e:?}")))?,
            m => return decode_error(format!("npz: compression method {m} is not supported")),
        };
        // Under `cfg(fuzzing)` the CRC is not checked (as chunk CRCs are not), so mutated
        // entries reach the `.npy` parser.
        if data.len() != size || (!crate::container::chunk::CHECKSUM_DISABLED && crc32fast::hash(&data) != crc) {
            return decode_error("npz: CRC or size mismatch");
        }
        let name = String::from_utf8_lossy(name).trim_end_matches(".npy").to_string();
        out.push(parse_npy(name, &data)?);
        pos = data_start + csize;
    }
    Ok(out)
}

fn parse_npy(name: String, d: &[u8]) -> Result<Array> {
    if d.len() < 10 || &d[..6] != b"\x93NUMPY" {
        return decode_error("npy: bad magic");
    }
    let hl = u16::from_le_bytes([d[8], d[9]]) as usize;
    let header = std::str::from_utf8(d.get(10..10 + hl).ok_or(crate::Error::Decode("npy: truncated header".into()))?)
        .map_err(|_| crate::Error::Decode("npy: header not text".into()))?;
    // As numpy writes them. Another dtype, or Fortran order (whose values this reader would put
    // in the wrong places), is refused rather than misread.
    if !header.contains("'descr': '<i4'") {
        return decode_error("npy: only <i4 arrays are supported");
    }
    if !header.contains("'fortran_order': False") {
        return decode_error("npy: only C-order arrays are supported");
    }
    let shape_txt = header.split("'shape':").nth(1).and_then(|s| s.split(')').next()).unwrap_or("");
    let shape: Vec<usize> =
        shape_txt.trim_start_matches([' ', '(']).split(',').filter_map(|s| s.trim().parse().ok()).collect();
    let body = &d[10 + hl..];
    // The shape's element count, checked: a hostile header's product can overflow, and a
    // wrapped count could match the body and give an array whose shape lies about its data.
    let bytes = shape.iter().try_fold(4usize, |n, &s| n.checked_mul(s));
    if bytes != Some(body.len()) {
        return decode_error(format!("npy: {} data bytes do not match the shape {shape:?}", body.len()));
    }
    let data = body.chunks_exact(4).map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Ok(Array { name, shape, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An archive of one entry `a.npy` holding `npy` (stored, with its CRC).
    fn archive_of(npy: Vec<u8>) -> Vec<u8> {
        // The writer's layout, with the entry's bytes replaced.
        let good = npy_bytes(&Array::new("a", vec![0], vec![]));
        let mut bytes = write(&[Array::new("a", vec![0], vec![])]);
        let at = bytes.windows(good.len()).position(|w| w == good).unwrap();
        bytes.splice(at..at + good.len(), npy.iter().copied());
        let n = npy.len() as u32;
        let crc = crc32fast::hash(&npy);
        // Local header: CRC at 14, sizes at 18 and 22 (the central directory is not read).
        bytes[14..18].copy_from_slice(&crc.to_le_bytes());
        bytes[18..22].copy_from_slice(&n.to_le_bytes());
        bytes[22..26].copy_from_slice(&n.to_le_bytes());
        bytes
    }

    /// A `.npy` with `header` (padded as the writer pads) and `body`.
    fn npy_with(header: &str, body: &[u8]) -> Vec<u8> {
        let mut h = header.to_string();
        while !(10 + h.len() + 1).is_multiple_of(64) {
            h.push(' ');
        }
        h.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(h.len() as u16).to_le_bytes());
        out.extend_from_slice(h.as_bytes());
        out.extend_from_slice(body);
        out
    }

    #[test]
    fn shapes_that_overflow_or_lie_and_other_layouts_are_refused() {
        let ok = npy_with("{'descr': '<i4', 'fortran_order': False, 'shape': (2,), }", &[1, 0, 0, 0, 2, 0, 0, 0]);
        assert_eq!(read(&archive_of(ok)).unwrap(), vec![Array::new("a", vec![2], vec![1, 2])]);
        // 2^32 · 2^32 elements wrap to 0 in a plain product: the empty body matched it.
        let wraps = npy_with("{'descr': '<i4', 'fortran_order': False, 'shape': (4294967296, 4294967296), }", &[]);
        let e = read(&archive_of(wraps)).unwrap_err().to_string();
        assert!(e.contains("do not match the shape"), "{e}");
        let short = npy_with("{'descr': '<i4', 'fortran_order': False, 'shape': (3,), }", &[0; 8]);
        assert!(read(&archive_of(short)).is_err());
        let fortran = npy_with("{'descr': '<i4', 'fortran_order': True, 'shape': (2, 2), }", &[0; 16]);
        assert!(read(&archive_of(fortran)).unwrap_err().to_string().contains("C-order"));
        let big_endian = npy_with("{'descr': '>i4', 'fortran_order': False, 'shape': (1,), }", &[0; 4]);
        assert!(read(&archive_of(big_endian)).unwrap_err().to_string().contains("<i4"));
    }

    #[test]
    fn verify_round_trip() {
        let arrays = vec![
            Array::new("lod0", vec![3], vec![1, -2, 3]),
            Array::new("level1_parents", vec![2, 2], vec![0, 1, 1, 2]),
        ];
        let bytes = write(&arrays);
        assert_eq!(read(&bytes).unwrap(), arrays);
        // Data starts 64-byte aligned inside each .npy.
        let npy = npy_bytes(&arrays[0]);
        assert_eq!((npy.len() - 12) % 64, 0);
    }
}
