//! The `.npy` arrays a checkpoint is made of: one-dimensional, little-endian,
//! NumPy format 1.0.

/// An element type of the arrays (little-endian, as NumPy's descr says).
pub(super) trait Elem: Copy {
    const DESCR: &'static str;
    const SIZE: usize;
    fn put(self, out: &mut Vec<u8>);
    fn get(b: &[u8]) -> Self;
}

macro_rules! elem {
    ($t:ty, $descr:literal) => {
        impl Elem for $t {
            const DESCR: &'static str = $descr;
            const SIZE: usize = std::mem::size_of::<$t>();
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get(b: &[u8]) -> Self {
                <$t>::from_le_bytes(b.try_into().expect("element size"))
            }
        }
    };
}
elem!(f64, "<f8");
elem!(u64, "<u8");
elem!(u32, "<u4");
elem!(u16, "<u2");
elem!(u8, "|u1");

const NPY_MAGIC: &[u8] = b"\x93NUMPY\x01\x00";

/// A one-dimensional `.npy` file (format 1.0, header padded to 64 bytes).
pub(super) fn npy<T: Elem>(data: &[T]) -> Vec<u8> {
    let mut header = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': ({},), }}",
        T::DESCR,
        data.len()
    )
    .into_bytes();
    let unpadded = NPY_MAGIC.len() + 2 + header.len() + 1;
    header.resize(header.len() + (64 - unpadded % 64) % 64, b' ');
    header.push(b'\n');
    let mut out = Vec::with_capacity(NPY_MAGIC.len() + 2 + header.len() + data.len() * T::SIZE);
    out.extend_from_slice(NPY_MAGIC);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(&header);
    for &v in data {
        v.put(&mut out);
    }
    out
}

/// The array of a `.npy` file written by [`npy`] (its element type and one dimension).
pub(super) fn parse_npy<T: Elem>(bytes: &[u8]) -> std::result::Result<Vec<T>, String> {
    let bad = |why: &str| Err(format!("not a one-dimensional {} array: {why}", T::DESCR));
    if bytes.len() < 10 || &bytes[..8] != NPY_MAGIC {
        return bad("no .npy 1.0 header");
    }
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let Some(header) = bytes.get(10..10 + len).and_then(|h| std::str::from_utf8(h).ok()) else {
        return bad("a damaged header");
    };
    if !header.contains(&format!("'descr': '{}'", T::DESCR)) || !header.contains("'fortran_order': False") {
        return bad("another element type or order");
    }
    let n = header
        .split_once("'shape': (")
        .and_then(|(_, rest)| rest.split_once(",)"))
        .and_then(|(n, _)| n.trim().parse::<usize>().ok());
    let Some(n) = n else {
        return bad("another shape");
    };
    let data = &bytes[10 + len..];
    if data.len() != n * T::SIZE {
        return bad("the data does not match its shape");
    }
    Ok(data.chunks_exact(T::SIZE).map(T::get).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trips_and_refuses_other_types() {
        let v = [1.5, -0.0, f64::MIN_POSITIVE, 1e300];
        let bytes = npy(&v);
        assert_eq!(&bytes[..8], NPY_MAGIC);
        // The data start is 64-byte aligned within the .npy (NumPy's rule).
        assert_eq!((bytes.len() - v.len() * 8) % 64, 0);
        let back = parse_npy::<f64>(&bytes).unwrap();
        assert!(back.iter().zip(&v).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert!(parse_npy::<u32>(&bytes).is_err());
        assert!(parse_npy::<f64>(&bytes[..bytes.len() - 1]).is_err());
        assert_eq!(parse_npy::<u16>(&npy::<u16>(&[])).unwrap(), Vec::<u16>::new());
    }
}
