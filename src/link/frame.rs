//! MAVLink framing: datagrams to messages and back, and the char-array helpers. Used by the
//! vehicle's ground endpoints, the plant's HIL endpoint and the ground tool alike.

use mavlink::dialects::common::{
    COMMAND_INT_DATA, COMMAND_LONG_DATA, MavMessage, MavSeverity, STATUSTEXT_DATA,
};
use mavlink::{MavHeader, Message as _, MessageData};

use super::wire::{self, Frame};

/// One thing found in a datagram (short-lived: the size difference does not matter).
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Incoming {
    Msg(MavHeader, MavMessage),
    /// A COMMAND_LONG / COMMAND_INT whose command the dialect does not know (so it cannot be
    /// decoded), kept so the autopilot can answer UNSUPPORTED.
    UnknownCommand {
        header: MavHeader,
        command: u16,
        target_system: u8,
        target_component: u8,
    },
}

/// Parses every MAVLink frame in a datagram (v1 or v2, CRC-checked). Garbage and frames that
/// do not decode are skipped, never an error.
#[must_use]
pub fn parse_datagram_detailed(buf: &[u8]) -> Vec<Incoming> {
    parse_datagram_with(buf, |_| ())
        .into_iter()
        .map(|(i, ())| i)
        .collect()
}

/// [`parse_datagram_detailed`], with `look` applied to each frame (once, in order: the
/// signature check).
pub fn parse_datagram_with<T>(
    buf: &[u8],
    mut look: impl FnMut(&Frame<'_>) -> T,
) -> Vec<(Incoming, T)> {
    let mut out = Vec::new();
    for f in wire::frames(buf) {
        let header = f.header;
        let incoming = match MavMessage::parse(f.version, f.message_id, f.payload) {
            Ok(msg) => Incoming::Msg(header, msg),
            // COMMAND_INT and COMMAND_LONG put the command at byte 28 and the targets after
            // it (MAVLink 2 trims trailing zeros: pad them back).
            Err(_) if is_command(f.message_id) => {
                let mut p = [0u8; 32];
                let n = f.payload.len().min(32);
                p[..n].copy_from_slice(&f.payload[..n]);
                Incoming::UnknownCommand {
                    header,
                    command: u16::from_le_bytes([p[28], p[29]]),
                    target_system: p[30],
                    target_component: p[31],
                }
            }
            Err(_) => continue,
        };
        out.push((incoming, look(&f)));
    }
    out
}

fn is_command(id: u32) -> bool {
    id == COMMAND_INT_DATA::ID || id == COMMAND_LONG_DATA::ID
}

/// The decodable messages of a datagram.
#[must_use]
pub fn parse_datagram(buf: &[u8]) -> Vec<(MavHeader, MavMessage)> {
    parse_datagram_detailed(buf)
        .into_iter()
        .filter_map(|i| match i {
            Incoming::Msg(h, m) => Some((h, m)),
            Incoming::UnknownCommand { .. } => None,
        })
        .collect()
}

/// [`parse_datagram`], each message with its frame's bytes (a datagram may carry several
/// frames: PX4 and this vehicle batch their streams; a telemetry log records each frame with its
/// own timestamp).
#[must_use]
pub fn parse_frames(buf: &[u8]) -> Vec<(MavHeader, MavMessage, Vec<u8>)> {
    parse_datagram_with(buf, |f| f.bytes.to_vec())
        .into_iter()
        .filter_map(|(i, bytes)| match i {
            Incoming::Msg(h, m) => Some((h, m, bytes)),
            Incoming::UnknownCommand { .. } => None,
        })
        .collect()
}

/// Serialises one message (MAVLink 2).
#[must_use]
pub fn frame(sysid: u8, compid: u8, seq: u8, msg: &MavMessage) -> Vec<u8> {
    frame_signed(sysid, compid, seq, msg, None)
}

/// Serialises one message (MAVLink 2), signed with `signing` if given.
#[must_use]
pub fn frame_signed(
    sysid: u8,
    compid: u8,
    seq: u8,
    msg: &MavMessage,
    signing: Option<&mavlink::SigningData>,
) -> Vec<u8> {
    let mut buf = Vec::with_capacity(64);
    let Some(signing) = signing else {
        wire::write_v2(&mut buf, sysid, compid, seq, msg);
        return buf;
    };
    let header = MavHeader {
        system_id: u32::from(sysid),
        component_id: compid,
        sequence: seq,
    };
    // Writing to a Vec cannot fail.
    let _ = mavlink::write_v2_msg_signed(&mut buf, header, msg, Some(signing));
    buf
}

/// The text of a MAVLink char array (a name or a status text): up to the first NUL;
/// invalid UTF-8 reads as empty.
#[must_use]
pub fn text_of<const N: usize>(a: &mavlink::types::CharArray<N>) -> String {
    a.to_str().unwrap_or("").trim_end_matches('\0').to_string()
}

/// A `STATUSTEXT` with `text` (cut to 50 bytes).
#[must_use]
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut bytes = [0u8; 50];
    let t = text.as_bytes();
    let n = t.len().min(50);
    bytes[..n].copy_from_slice(&t[..n]);
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: bytes.into(),
        id: 0,
        chunk_seq: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn every_frame_of_a_datagram_is_found_with_its_bytes() {
        let a = frame(1, 1, 0, &statustext(MavSeverity::MAV_SEVERITY_INFO, "one"));
        let b = frame(1, 1, 1, &statustext(MavSeverity::MAV_SEVERITY_INFO, "two"));
        let found = parse_frames(&[a.clone(), b.clone()].concat());
        assert_eq!(found.len(), 2);
        assert_eq!((found[0].2.clone(), found[1].2.clone()), (a, b));
        assert_eq!(found[1].0.sequence, 1);
    }

    #[test]
    fn garbage_datagrams_parse_to_nothing() {
        assert!(parse_datagram(&[]).is_empty());
        assert!(parse_datagram(&[0xFD; 300]).is_empty());
        assert!(parse_datagram(b"hello, world").is_empty());
        // A valid frame after garbage is still found, and a truncated one is not.
        let good = frame(1, 1, 0, &statustext(MavSeverity::MAV_SEVERITY_INFO, "hi"));
        let mut buf = b"junk".to_vec();
        buf.extend_from_slice(&good);
        assert_eq!(parse_datagram(&buf).len(), 1);
        assert!(parse_datagram(&good[..good.len() - 3]).is_empty());
    }

    proptest! {
        #[test]
        fn any_bytes_parse_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let _ = parse_datagram_detailed(&bytes);
        }

        #[test]
        fn a_frame_survives_surrounding_noise(
            pre in proptest::collection::vec(any::<u8>(), 0..40),
            text in "[a-z ]{1,40}",
        ) {
            let good = frame(1, 1, 7, &statustext(MavSeverity::MAV_SEVERITY_INFO, &text));
            let mut buf: Vec<u8> = pre.into_iter().filter(|b| *b != 0xFD && *b != 0xFE).collect();
            buf.extend_from_slice(&good);
            let found = parse_datagram(&buf);
            prop_assert_eq!(found.len(), 1);
            let MavMessage::STATUSTEXT(t) = &found[0].1 else { panic!("not a STATUSTEXT") };
            prop_assert_eq!(text_of(&t.text), text);
        }
    }
}
