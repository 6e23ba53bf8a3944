//! MAVLink frames on the wire, without the `mavlink` crate's reader and writer: the HIL
//! lockstep frames and parses two messages per step, hundreds of thousands a minute at
//! `--speedup max`, and that crate's frame buffers (zeroed, 280 bytes each way) and its
//! checksum were a tenth of the SITL's time. The messages' payloads are still the crate's
//! (`Message::ser` / `MavMessage::parse`); signing stays with the crate (`frame_signed`).
//!
//! Frame layout (<https://mavlink.io/en/guide/serialization.html>):
//! - MAVLink 2: `FD len incompat compat seq sys comp id0 id1 id2 payload crc0 crc1 [sig 13]`;
//! - MAVLink 1: `FE len seq sys comp id payload crc0 crc1`;
//!
//! the checksum is CRC-16/MCRF4XX (X.25) over everything after the magic byte, then the
//! message's CRC_EXTRA byte. The crate's tests check both ways against this module
//! (`tests` below).

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message as _};

const MAGIC_V2: u8 = 0xFD;
const MAGIC_V1: u8 = 0xFE;
/// The one incompatibility flag MAVLink 2 defines; a frame with any other is dropped, as the
/// specification asks of a receiver that does not understand a flag.
pub const IFLAG_SIGNED: u8 = 0x01;
const SIGNATURE_LEN: usize = 13;

/// CRC-16/MCRF4XX's tables (reflected polynomial 0x8408), built at compile time: `T[0]` is
/// the byte table, `T[k][i]` the CRC of byte `i` followed by `k` zero bytes, for four bytes a
/// step ("slicing by 4"; a byte at a time is a chain of dependent lookups).
const CRC_TABLES: [[u16; 256]; 4] = {
    let mut t = [[0u16; 256]; 4];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u16;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0x8408
            } else {
                c >> 1
            };
            k += 1;
        }
        t[0][i] = c;
        i += 1;
    }
    let mut k = 1;
    while k < 4 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
            i += 1;
        }
        k += 1;
    }
    t
};

fn crc_byte(crc: u16, b: u8) -> u16 {
    (crc >> 8) ^ CRC_TABLES[0][usize::from((crc as u8) ^ b)]
}

/// The MAVLink checksum of `bytes` followed by `extra` (initial value 0xFFFF, no final xor).
#[must_use]
pub fn checksum(bytes: &[u8], extra: u8) -> u16 {
    let [t0, t1, t2, t3] = &CRC_TABLES;
    let mut crc: u16 = 0xFFFF;
    let mut words = bytes.chunks_exact(4);
    for w in &mut words {
        let x = crc ^ u16::from_le_bytes([w[0], w[1]]);
        crc = t3[usize::from(x as u8)]
            ^ t2[usize::from(x >> 8)]
            ^ t1[usize::from(w[2])]
            ^ t0[usize::from(w[3])];
    }
    let crc = words.remainder().iter().fold(crc, |c, &b| crc_byte(c, b));
    crc_byte(crc, extra)
}

/// Appends one unsigned MAVLink 2 frame of `msg` to `out` (payload trailing zeros trimmed,
/// as MAVLink 2 senders do).
pub fn write_v2(out: &mut Vec<u8>, sysid: u8, compid: u8, seq: u8, msg: &MavMessage) {
    let mut payload = [0u8; 255];
    let n = msg.ser(MavlinkVersion::V2, &mut payload);
    let id = msg.message_id().to_le_bytes();
    let start = out.len();
    out.extend_from_slice(&[
        MAGIC_V2, n as u8, 0, 0, seq, sysid, compid, id[0], id[1], id[2],
    ]);
    out.extend_from_slice(&payload[..n]);
    let crc = checksum(&out[start + 1..], MavMessage::extra_crc(msg.message_id()));
    out.extend_from_slice(&crc.to_le_bytes());
}

/// One checksum-valid frame found in a datagram.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Frame<'a> {
    pub version: MavlinkVersion,
    pub header: MavHeader,
    pub message_id: u32,
    /// MAVLink 2 incompatibility flags (0 for MAVLink 1).
    pub incompat_flags: u8,
    pub payload: &'a [u8],
    /// The whole frame as it came, signature included.
    pub bytes: &'a [u8],
}

impl Frame<'_> {
    /// Whether the frame carries a MAVLink 2 signature.
    #[must_use]
    pub fn is_signed(&self) -> bool {
        self.incompat_flags & IFLAG_SIGNED != 0
    }
}

/// The frame that starts at `buf[0]`, if a whole checksum-valid one does.
fn frame_at(buf: &[u8]) -> Option<Frame<'_>> {
    let (version, header_len) = match *buf.first()? {
        MAGIC_V2 => (MavlinkVersion::V2, 10),
        MAGIC_V1 => (MavlinkVersion::V1, 6),
        _ => return None,
    };
    let payload_len = usize::from(*buf.get(1)?);
    let incompat_flags = match version {
        MavlinkVersion::V2 => *buf.get(2)?,
        MavlinkVersion::V1 => 0,
    };
    if incompat_flags & !IFLAG_SIGNED != 0 {
        return None;
    }
    let signature = if incompat_flags & IFLAG_SIGNED != 0 {
        SIGNATURE_LEN
    } else {
        0
    };
    let crc_at = header_len + payload_len;
    let bytes = buf.get(..crc_at + 2 + signature)?;
    let (seq, sys, comp, message_id) = match version {
        MavlinkVersion::V2 => (
            bytes[4],
            bytes[5],
            bytes[6],
            u32::from_le_bytes([bytes[7], bytes[8], bytes[9], 0]),
        ),
        MavlinkVersion::V1 => (bytes[2], bytes[3], bytes[4], u32::from(bytes[5])),
    };
    let sent = u16::from_le_bytes([bytes[crc_at], bytes[crc_at + 1]]);
    if checksum(&bytes[1..crc_at], MavMessage::extra_crc(message_id)) != sent {
        return None;
    }
    Some(Frame {
        version,
        header: MavHeader {
            system_id: u32::from(sys),
            component_id: comp,
            sequence: seq,
        },
        message_id,
        incompat_flags,
        payload: &bytes[header_len..crc_at],
        bytes,
    })
}

/// Every checksum-valid frame in a datagram, in order. Bytes that do not start one (garbage, a
/// corrupted or cut frame) are stepped over one at a time, so a good frame after them is still
/// found.
pub fn frames(buf: &[u8]) -> impl Iterator<Item = Frame<'_>> {
    let mut at = 0;
    std::iter::from_fn(move || {
        while at < buf.len() {
            if let Some(f) = frame_at(&buf[at..]) {
                at += f.bytes.len();
                return Some(f);
            }
            at += 1;
        }
        None
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::*;
    use mavlink::{MavlinkReader, Message};
    use proptest::prelude::*;

    /// The `mavlink` crate's framing: the independent implementation this module must match.
    fn crate_frame(sysid: u8, compid: u8, seq: u8, msg: &MavMessage) -> Vec<u8> {
        let mut buf = Vec::new();
        let header = MavHeader {
            system_id: u32::from(sysid),
            component_id: compid,
            sequence: seq,
        };
        mavlink::write_v2_msg(&mut buf, header, msg).expect("write");
        buf
    }

    fn crate_parse(buf: &[u8]) -> Vec<(MavHeader, u32, Vec<u8>)> {
        let mut reader = MavlinkReader::new(buf);
        let mut out = Vec::new();
        while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
            let header = MavHeader {
                system_id: raw.system_id(),
                component_id: raw.component_id(),
                sequence: raw.sequence(),
            };
            out.push((header, raw.message_id(), raw.payload().to_vec()));
        }
        out
    }

    fn ours(buf: &[u8]) -> Vec<(MavHeader, u32, Vec<u8>)> {
        frames(buf)
            .map(|f| (f.header, f.message_id, f.payload.to_vec()))
            .collect()
    }

    /// Messages of many kinds with random field bytes: a message id from the dialect and a
    /// payload the dialect parses.
    fn any_message() -> impl Strategy<Value = MavMessage> {
        let ids = [
            0u32, 1, 24, 30, 31, 32, 33, 39, 44, 51, 74, 76, 77, 93, 105, 115, 141, 147, 230, 253,
            12901,
        ];
        (
            proptest::sample::select(ids.to_vec()),
            proptest::collection::vec(any::<u8>(), 0..255),
        )
            .prop_filter_map("a payload the dialect parses", |(id, bytes)| {
                MavMessage::parse(MavlinkVersion::V2, id, &bytes).ok()
            })
    }

    #[test]
    fn the_checksum_is_crc16_mcrf4xx() {
        // The catalogue check value of CRC-16/MCRF4XX ("123456789"), before the extra byte.
        let crc = b"123456789".iter().fold(0xFFFFu16, |c, &b| crc_byte(c, b));
        assert_eq!(crc, 0x6F91);
        assert_eq!(checksum(b"abc", 7), mavlink::calculate_crc(b"abc", 7));
    }

    #[test]
    fn a_heartbeat_frames_as_the_crate_frames_it() {
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let mut out = Vec::new();
        write_v2(&mut out, 1, 1, 9, &hb);
        assert_eq!(out, crate_frame(1, 1, 9, &hb));
    }

    proptest! {
        #[test]
        fn the_checksum_is_the_crate_s_for_any_bytes(
            bytes in proptest::collection::vec(any::<u8>(), 0..300), extra in any::<u8>(),
        ) {
            prop_assert_eq!(checksum(&bytes, extra), mavlink::calculate_crc(&bytes, extra));
        }

        #[test]
        fn frames_are_written_byte_for_byte_as_the_crate_writes_them(
            msg in any_message(), sys in any::<u8>(), comp in any::<u8>(), seq in any::<u8>(),
        ) {
            let mut out = Vec::new();
            write_v2(&mut out, sys, comp, seq, &msg);
            prop_assert_eq!(&out, &crate_frame(sys, comp, seq, &msg));
            let found: Vec<_> = frames(&out).collect();
            prop_assert_eq!(found.len(), 1);
            // Compared as bytes again (a NaN field is not equal to itself).
            let back = MavMessage::parse(found[0].version, found[0].message_id, found[0].payload);
            prop_assert_eq!(back.map(|m| crate_frame(sys, comp, seq, &m)).ok(), Some(out.clone()));
        }

        #[test]
        fn datagrams_parse_as_the_crate_parses_them(
            msgs in proptest::collection::vec((any_message(), any::<u8>()), 0..6),
            noise in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..12), 6),
            v1 in any::<bool>(),
        ) {
            // Frames (MAVLink 2, or 1 where the message fits), each after some noise that
            // holds no magic byte.
            let mut buf = Vec::new();
            for ((m, seq), n) in msgs.iter().zip(&noise) {
                buf.extend(n.iter().filter(|b| **b != MAGIC_V1 && **b != MAGIC_V2));
                if v1 && m.message_id() < 256 {
                    let header = MavHeader { system_id: 1, component_id: 1, sequence: *seq };
                    mavlink::write_v1_msg(&mut buf, header, m).expect("write");
                } else {
                    buf.extend(crate_frame(1, 1, *seq, m));
                }
            }
            prop_assert_eq!(ours(&buf), crate_parse(&buf));
            prop_assert_eq!(ours(&buf).len(), msgs.len());
        }

        #[test]
        fn any_bytes_give_only_valid_frames(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            for f in frames(&bytes) {
                let crc_at = f.bytes.len() - 2 - if f.is_signed() { SIGNATURE_LEN } else { 0 };
                let sent = u16::from_le_bytes([f.bytes[crc_at], f.bytes[crc_at + 1]]);
                prop_assert_eq!(mavlink::calculate_crc(&f.bytes[1..crc_at], MavMessage::extra_crc(f.message_id)), sent);
            }
        }

        #[test]
        fn a_corrupted_byte_loses_only_its_frame(
            msgs in proptest::collection::vec(any_message(), 2..5), which in any::<prop::sample::Index>(), bit in 0u8..8,
        ) {
            let framed: Vec<Vec<u8>> = msgs.iter().map(|m| crate_frame(1, 1, 0, m)).collect();
            let buf = framed.concat();
            let mut bad = buf.clone();
            let i = which.index(buf.len());
            bad[i] ^= 1 << bit;
            // Which frame the byte was in; the others are all still found.
            let mut end = 0;
            let hit = framed.iter().position(|f| { end += f.len(); i < end }).expect("in a frame");
            let found = ours(&bad);
            for (k, f) in framed.iter().enumerate() {
                if k != hit {
                    let want = frames(f).next().map(|f| (f.header, f.message_id, f.payload.to_vec()));
                    prop_assert!(found.contains(&want.expect("frame")));
                }
            }
        }
    }
}
