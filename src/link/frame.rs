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

/// `text` as STATUSTEXTs (MAVLink 2's long status texts): one message with id 0 if it fits
/// in 50 bytes, else 50-byte chunks with `id` (not 0) and `chunk_seq` from 0, the last one
/// shorter (an empty one after a text of a multiple of 50 bytes), so a receiver knows the end
/// by a NUL, as the specification says and MAVProxy and MAVSDK join them.
#[must_use]
pub fn statustext_chunks(severity: MavSeverity, text: &str, id: u16) -> Vec<MavMessage> {
    let bytes = text.as_bytes();
    if bytes.len() <= 50 {
        return vec![statustext(severity, text)];
    }
    let id = id.max(1);
    // A text of more than 255 chunks is cut at the last one.
    let n = (bytes.len() / 50 + 1).min(256);
    (0..n)
        .map(|k| {
            let chunk = bytes.get(k * 50..).unwrap_or(&[]);
            statustext_of(severity, chunk, id, k as u8)
        })
        .collect()
}

/// Numbers long status texts (each its own id, never 0) as it cuts them into chunks.
#[derive(Clone, Debug)]
pub struct TextNumbers {
    next_id: u16,
}

impl Default for TextNumbers {
    fn default() -> Self {
        TextNumbers { next_id: 1 }
    }
}

impl TextNumbers {
    /// `text` as the STATUSTEXTs to send ([`statustext_chunks`]).
    pub fn messages(&mut self, severity: MavSeverity, text: &str) -> Vec<MavMessage> {
        let m = statustext_chunks(severity, text, self.next_id);
        if m.len() > 1 {
            self.next_id = self.next_id.wrapping_add(1).max(1);
        }
        m
    }
}

/// STATUSTEXT's `id` of a text that is one message (a chunked text has another).
const ONE_MESSAGE_TEXT: u16 = 0;

/// Puts long status texts back together ([`statustext_chunks`]' other end).
#[derive(Clone, Debug, Default)]
pub struct TextJoiner {
    /// The id of the text being joined and its bytes so far.
    partial: Option<(u16, Vec<u8>)>,
}

impl TextJoiner {
    /// The whole text once `t` completes one (at once for a text of one message). A chunk of
    /// another id drops an unfinished text: its chunks were lost.
    pub fn join(&mut self, t: &STATUSTEXT_DATA) -> Option<String> {
        let bytes: &[u8] = t.text.as_ref();
        let end = bytes.iter().position(|b| *b == 0);
        let chunk = &bytes[..end.unwrap_or(bytes.len())];
        if t.id == ONE_MESSAGE_TEXT {
            return Some(String::from_utf8_lossy(chunk).into_owned());
        }
        let mut so_far = match self.partial.take() {
            Some((id, b)) if id == t.id => b,
            _ => Vec::new(),
        };
        so_far.extend_from_slice(chunk);
        if end.is_some() {
            Some(String::from_utf8_lossy(&so_far).into_owned())
        } else {
            self.partial = Some((t.id, so_far));
            None
        }
    }
}

/// A MAV_SEVERITY from its number (INFO for a number that is none).
#[must_use]
pub fn severity(s: u8) -> MavSeverity {
    use num_traits::FromPrimitive;
    MavSeverity::from_u8(s).unwrap_or(MavSeverity::MAV_SEVERITY_INFO)
}

/// A `STATUSTEXT` with `text` (cut to 50 bytes).
#[must_use]
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    statustext_of(severity, text.as_bytes(), ONE_MESSAGE_TEXT, 0)
}

/// A STATUSTEXT of the first 50 of `bytes` (NUL-padded), with its chunk id and number.
fn statustext_of(severity: MavSeverity, bytes: &[u8], id: u16, chunk_seq: u8) -> MavMessage {
    let mut text = [0u8; 50];
    let n = bytes.len().min(50);
    text[..n].copy_from_slice(&bytes[..n]);
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: text.into(),
        id,
        chunk_seq,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn chunk_text(m: &MavMessage) -> (u16, u8, Vec<u8>) {
        let MavMessage::STATUSTEXT(t) = m else {
            panic!("not a STATUSTEXT")
        };
        let bytes: &[u8] = t.text.as_ref();
        let end = bytes.iter().position(|b| *b == 0).unwrap_or(50);
        (t.id, t.chunk_seq, bytes[..end].to_vec())
    }

    #[test]
    fn a_short_text_is_one_message_with_id_zero() {
        let m = statustext_chunks(MavSeverity::MAV_SEVERITY_INFO, "short", 7);
        assert_eq!(m.len(), 1);
        assert_eq!(chunk_text(&m[0]), (0, 0, b"short".to_vec()));
    }

    proptest! {
        #[test]
        fn long_texts_come_back_whole_from_their_chunks(text in "[ -~]{51,400}", id in any::<u16>()) {
            let chunks = statustext_chunks(MavSeverity::MAV_SEVERITY_INFO, &text, id);
            let mut joined = Vec::new();
            for (k, c) in chunks.iter().enumerate() {
                let (cid, seq, t) = chunk_text(c);
                prop_assert!(cid != 0 && cid == id.max(1) && usize::from(seq) == k);
                // Every chunk but the last is full: MAVProxy ends a text at a short chunk.
                prop_assert_eq!(t.len() == 50, k + 1 < chunks.len());
                joined.extend(t);
            }
            prop_assert_eq!(joined, text.as_bytes().to_vec());
            let mut joiner = TextJoiner::default();
            let whole: Vec<String> = chunks
                .iter()
                .filter_map(|c| match c { MavMessage::STATUSTEXT(t) => joiner.join(t), _ => None })
                .collect();
            prop_assert_eq!(whole, vec![text.clone()]);
        }
    }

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
