//! MAVFTP: not implemented. Every request gets a NAK at once so clients (MAVProxy) fall back
//! to the parameter protocol instead of waiting for a time-out.

use mavlink::dialects::common::{FILE_TRANSFER_PROTOCOL_DATA, MavMessage};

use super::{Out, Sender};

const OP_NAK: u8 = 129;
const OP_OPEN_FILE_RO: u8 = 4;
const ERR_FAIL: u8 = 1;
const ERR_FILE_NOT_FOUND: u8 = 10;

/// The NAK answering `f` (sequence + 1, the request's session and opcode, one error byte).
#[must_use]
pub fn nak(from: &Sender, f: &FILE_TRANSFER_PROTOCOL_DATA) -> Vec<Out> {
    let p = &f.payload;
    let mut out = [0u8; 251];
    let seq = u16::from_le_bytes([p[0], p[1]]).wrapping_add(1);
    out[0..2].copy_from_slice(&seq.to_le_bytes());
    out[2] = p[2];
    out[3] = OP_NAK;
    out[4] = 1; // payload size: the error code
    out[5] = p[3]; // the request's opcode
    out[12] = if p[3] == OP_OPEN_FILE_RO {
        ERR_FILE_NOT_FOUND
    } else {
        ERR_FAIL
    };
    vec![Out::Reply(MavMessage::FILE_TRANSFER_PROTOCOL(
        FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: from.sysid,
            target_component: from.compid,
            payload: out,
        },
    ))]
}
