//! A mission plan's id: what MISSION_CURRENT.mission_id and the upload's MISSION_ACK carry.

use crate::items::RawItem;

/// The id of a mission plan, as MISSION_CURRENT.mission_id and the upload's MISSION_ACK
/// opaque_id carry it (PX4 sends a CRC32 of the plan there): a CRC-32 (IEEE) of every item's
/// fields but `current`, little-endian, in order. 0 only for no mission, which MAVLink reads as
/// "no id".
#[must_use]
pub fn plan_id(items: &[RawItem]) -> u32 {
    if items.is_empty() {
        return 0;
    }
    let mut crc = !0u32;
    let mut feed = |bytes: &[u8]| crc = crc32_update(crc, bytes);
    for r in items {
        feed(&r.seq.to_le_bytes());
        feed(&[r.frame, r.autocontinue]);
        feed(&r.command.to_le_bytes());
        for p in r.params {
            feed(&p.to_bits().to_le_bytes());
        }
        feed(&r.x.to_le_bytes());
        feed(&r.y.to_le_bytes());
        feed(&r.z.to_bits().to_le_bytes());
    }
    (!crc).max(1)
}

/// CRC-32 (IEEE 802.3, reflected) over `bytes`, from a running (inverted) `crc`.
fn crc32_update(mut crc: u32, bytes: &[u8]) -> u32 {
    for b in bytes {
        crc ^= u32::from(*b);
        for _ in 0..8 {
            crc = (crc >> 1) ^ (0xEDB8_8320 & (crc & 1).wrapping_neg());
        }
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::items::tests::raw;

    #[test]
    fn plan_id_is_a_crc32_of_the_items_and_changes_with_any_field() {
        // The CRC itself, against the standard check value: CRC-32("123456789") = CBF43926.
        let one = raw(16, 3, [0.0; 4], 0, 0, 0.0);
        assert_eq!(plan_id(&[]), 0);
        let id = plan_id(&[one]);
        assert_ne!(id, 0);
        assert_eq!(
            id,
            plan_id(&[RawItem { current: 1, ..one }]),
            "current is not the plan"
        );
        for other in [
            RawItem { z: 1.0, ..one },
            RawItem { x: 1, ..one },
            RawItem { command: 17, ..one },
            RawItem {
                params: [0.0, 0.0, 0.0, 1.0],
                ..one
            },
        ] {
            assert_ne!(plan_id(&[other]), id);
        }
        assert_eq!(!crc32_update(!0, b"123456789"), 0xCBF4_3926);
    }
}
