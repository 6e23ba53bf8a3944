//! MAVLink 2 message signing on the ground links (the mavlink crate's `mav2-message-signing`:
//! SHA-256 signatures, a 48-bit timestamp in 10 µs since 2015 per (link, system, component)
//! stream that must only go up, so a replayed frame is refused).
//!
//! Off unless a key is given (`run --signing-key`, `--signing-key-file`). On, the vehicle signs
//! everything it sends and accepts from the ground only frames signed with its key, except
//! HEARTBEAT and RADIO_STATUS, which the spec lets through unsigned. SETUP_SIGNING changes the
//! key, or with an all-zero key switches signing off, only when it arrives signed with the
//! current key: nobody on an unsigned link can take the vehicle over by setting a key of their
//! own (ArduPilot accepts an unsigned SETUP_SIGNING on USB only; there is no USB here). The HIL
//! link is not signed: it is loopback and trusts only its peer (see `hil`).

use std::sync::Arc;

use mavlink::dialects::common::{MavMessage, SETUP_SIGNING_DATA};
use mavlink::{MAVLinkV2MessageRaw, SigningConfig, SigningData};

use super::wire::Frame;
use sha2::{Digest, Sha256};

/// What a frame's signature says.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Trust {
    /// Signed with the vehicle's key, and newer than the last of its stream.
    Signed,
    /// Not signed (or signing is off, when signatures are not checked).
    Unsigned,
    /// Signed, but with another key or an old timestamp (a replay).
    Bad,
}

/// The ground links' signing state.
pub struct Signing {
    data: Option<Arc<SigningData>>,
}

/// A key from the command line: 64 hex digits, or a passphrase hashed with SHA-256 as
/// MAVProxy's `signing setup PASSPHRASE` does.
pub fn parse_key(s: &str) -> Result<[u8; 32], String> {
    let s = s.trim();
    if s.is_empty() {
        return Err("an empty signing key".into());
    }
    let hex = |i: usize| u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok();
    if s.len() == 64 {
        let bytes: Option<Vec<u8>> = (0..32).map(hex).collect();
        if let Some(b) = bytes
            && let Ok(key) = <[u8; 32]>::try_from(b)
        {
            return Ok(key);
        }
    }
    Ok(Sha256::digest(s.as_bytes()).into())
}

fn data_for(key: [u8; 32]) -> Option<Arc<SigningData>> {
    // All zero: no signing (the spec's way to switch it off).
    (key != [0; 32]).then(|| {
        Arc::new(SigningData::from_config(SigningConfig::new(
            key, 0, true, true,
        )))
    })
}

impl Signing {
    #[must_use]
    pub fn new(key: Option<[u8; 32]>) -> Signing {
        Signing {
            data: key.and_then(data_for),
        }
    }

    #[must_use]
    pub fn on(&self) -> bool {
        self.data.is_some()
    }

    /// What signs outgoing frames (None: they go unsigned).
    #[must_use]
    pub fn signer(&self) -> Option<Arc<SigningData>> {
        self.data.clone()
    }

    /// Checks one received frame (once: a good signature advances its stream's timestamp).
    pub fn check(&self, frame: &Frame<'_>) -> Trust {
        let Some(data) = &self.data else {
            return Trust::Unsigned;
        };
        if !frame.is_signed() {
            return Trust::Unsigned;
        }
        // Verified by the crate, on its own frame type (a signed frame is MAVLink 2 and at
        // most MAX_FRAME_SIZE long).
        let mut bytes = [0u8; mavlink::consts::MAX_FRAME_SIZE];
        let n = frame.bytes.len().min(bytes.len());
        bytes[..n].copy_from_slice(&frame.bytes[..n]);
        if data.verify_signature(&MAVLinkV2MessageRaw::from_bytes_unparsed(bytes)) {
            Trust::Signed
        } else {
            Trust::Bad
        }
    }

    /// Whether a frame with this trust may be acted on (`msg`: `None` for a command the
    /// dialect does not know).
    #[must_use]
    pub fn admits(&self, trust: Trust, msg: Option<&MavMessage>) -> bool {
        match trust {
            _ if !self.on() => true,
            Trust::Signed => true,
            Trust::Bad => false,
            Trust::Unsigned => matches!(
                msg,
                Some(MavMessage::HEARTBEAT(_) | MavMessage::RADIO_STATUS(_))
            ),
        }
    }

    /// SETUP_SIGNING: a new key, or off with an all-zero key; only on a signed link.
    pub fn setup(
        &mut self,
        m: &SETUP_SIGNING_DATA,
        trust: Trust,
    ) -> Result<&'static str, &'static str> {
        if !self.on() || trust != Trust::Signed {
            return Err("SETUP_SIGNING refused: the link is not signed");
        }
        self.data = data_for(m.secret_key);
        Ok(if self.on() {
            "Signing key changed"
        } else {
            "Signing off"
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::{frame, frame_signed, parse_datagram_with};
    use mavlink::dialects::common::*;
    use proptest::prelude::*;

    fn arm() -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            param1: 1.0,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        })
    }

    fn trusts(s: &Signing, datagram: &[u8]) -> Vec<Trust> {
        parse_datagram_with(datagram, |r| s.check(r))
            .into_iter()
            .map(|(_, t)| t)
            .collect()
    }

    #[test]
    fn keys_are_hex_or_a_passphrase() {
        let hex = "00".repeat(31) + "ff";
        assert_eq!(parse_key(&hex).expect("hex")[31], 0xff);
        // MAVProxy: sha256("test") is the key of `signing setup test`.
        assert_eq!(
            parse_key("test").expect("passphrase")[..4],
            [0x9f, 0x86, 0xd0, 0x81]
        );
        assert!(parse_key("  ").is_err());
    }

    #[test]
    fn a_good_signature_passes_once_a_wrong_key_or_a_replay_does_not() {
        let vehicle = Signing::new(Some([7; 32]));
        let client = Signing::new(Some([7; 32]));
        let stranger = Signing::new(Some([8; 32]));
        let signed = frame_signed(255, 190, 0, &arm(), client.signer().as_deref());
        assert_eq!(trusts(&vehicle, &signed), vec![Trust::Signed]);
        assert_eq!(trusts(&vehicle, &signed), vec![Trust::Bad], "a replay");
        let newer = frame_signed(255, 190, 1, &arm(), client.signer().as_deref());
        assert_eq!(trusts(&vehicle, &newer), vec![Trust::Signed]);
        let forged = frame_signed(255, 190, 2, &arm(), stranger.signer().as_deref());
        assert_eq!(trusts(&vehicle, &forged), vec![Trust::Bad]);
        let plain = frame(255, 190, 3, &arm());
        assert_eq!(trusts(&vehicle, &plain), vec![Trust::Unsigned]);
        assert!(!vehicle.admits(Trust::Unsigned, Some(&arm())));
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        assert!(vehicle.admits(Trust::Unsigned, Some(&hb)));
        assert!(!vehicle.admits(Trust::Bad, Some(&hb)));
        assert!(vehicle.admits(Trust::Signed, None));
        // Off, everything is admitted, signed or not.
        let off = Signing::new(None);
        assert_eq!(trusts(&off, &forged), vec![Trust::Unsigned]);
        assert!(off.admits(Trust::Unsigned, Some(&arm())));
    }

    #[test]
    fn setup_signing_needs_a_signed_link_and_a_zero_key_switches_it_off() {
        let setup = |key| SETUP_SIGNING_DATA {
            initial_timestamp: 0,
            target_system: 1,
            target_component: 1,
            secret_key: key,
        };
        let mut off = Signing::new(None);
        assert!(off.setup(&setup([1; 32]), Trust::Unsigned).is_err());
        assert!(!off.on(), "nobody sets a key on an unsigned link");
        let mut s = Signing::new(Some([7; 32]));
        assert!(s.setup(&setup([1; 32]), Trust::Unsigned).is_err());
        assert_eq!(
            s.setup(&setup([1; 32]), Trust::Signed),
            Ok("Signing key changed")
        );
        assert_eq!(s.setup(&setup([0; 32]), Trust::Signed), Ok("Signing off"));
        assert!(!s.on());
    }

    proptest! {
        #[test]
        fn any_bytes_check_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let s = Signing::new(Some([3; 32]));
            let _ = trusts(&s, &bytes);
        }
    }
}
