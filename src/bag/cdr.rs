//! ROS 2's serialized message: a 4-byte encapsulation header (`00 01 00 00`: plain CDR, little
//! endian) and the CDR body, as rmw writes it on the wire and rosbag2 stores it. The body is
//! cdr-encoding's serde CDR, the crate RustDDS (so the node) serialises with.

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::Serialize;

const CDR_BE: [u8; 2] = [0x00, 0x00];
const CDR_LE: [u8; 2] = [0x00, 0x01];

/// `m` as a serialized message, into `out` (cleared first).
pub fn encode_into<M: Serialize>(m: &M, out: &mut Vec<u8>) -> Result<(), String> {
    out.clear();
    out.extend_from_slice(&[CDR_LE[0], CDR_LE[1], 0, 0]);
    cdr_encoding::to_writer::<M, LittleEndian, _>(&mut *out, m).map_err(|e| e.to_string())
}

pub fn encode<M: Serialize>(m: &M) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    encode_into(m, &mut out)?;
    Ok(out)
}

/// A serialized message back to `M`: plain CDR in either byte order. Bytes left over beyond the
/// alignment padding (at most 3) mean the writer's type had more fields than ours: refused.
pub fn decode<M: DeserializeOwned>(data: &[u8]) -> Result<M, String> {
    if data.len() < 4 {
        return Err(format!("{} bytes: shorter than the 4-byte encapsulation header", data.len()));
    }
    let body = &data[4..];
    let (m, used) = match [data[0], data[1]] {
        CDR_LE => cdr_encoding::from_bytes::<M, LittleEndian>(body),
        CDR_BE => cdr_encoding::from_bytes::<M, BigEndian>(body),
        other => return Err(format!("encapsulation {:02x}{:02x} is not plain CDR (XCDR2 and PL_CDR are not read)", other[0], other[1])),
    }
    .map_err(|e| e.to_string())?;
    let left = body.len() - used.min(body.len());
    if left > 3 {
        return Err(format!("{left} bytes left after the message: the writer's type has fields this build does not know"));
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::msg::*;

    #[test]
    fn a_message_round_trips_and_starts_with_the_cdr_le_header() {
        let m = CorrectedNavigation { mode: "gnss".into(), latitude: 0.5, velocity_covariance: [1.0, 2.0, 3.0, 4.0], ..Default::default() };
        let b = encode(&m).unwrap();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(decode::<CorrectedNavigation>(&b).unwrap(), m);
    }

    #[test]
    fn short_foreign_and_oversized_payloads_are_refused_not_panicking() {
        let b = encode(&Clock { clock: Time { sec: 3, nanosec: 4 } }).unwrap();
        assert!(decode::<Clock>(&b[..2]).unwrap_err().contains("encapsulation header"));
        let mut x = b.clone();
        x[1] = 0x07;
        assert!(decode::<Clock>(&x).unwrap_err().contains("not plain CDR"));
        let mut longer = b.clone();
        longer.extend_from_slice(&[0; 8]);
        assert!(decode::<Clock>(&longer).unwrap_err().contains("left after"));
        assert!(decode::<InsSolution>(&b).is_err(), "a Clock is too short for an InsSolution");
    }
}
