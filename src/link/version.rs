//! Who the vehicle says it is: AUTOPILOT_VERSION with the crate's version and the commit it
//! was built from (`build.rs`), and the capabilities it has.

use mavlink::dialects::common::*;

#[must_use]
pub fn autopilot_version() -> MavMessage {
    let caps = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        // The fence is enforced (the vehicle's geofence failsafe), so it is advertised.
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE;
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: caps,
        uid: 0x5654_4f4c_5349_544c,
        flight_sw_version: flight_sw_version(env!("CARGO_PKG_VERSION")),
        middleware_sw_version: 0,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0,
        product_id: 0,
        flight_custom_version: git_hash_bytes(env!("VTOL_SITL_GIT_HASH")),
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
        uid2: [0; 18],
    })
}

/// MAVLink's version word: major, minor, patch, then the release type (255: official, as
/// PX4 marks a tagged release; 0: a development build, for a `-pre` version).
#[must_use]
pub fn flight_sw_version(cargo_version: &str) -> u32 {
    let (numbers, pre) = cargo_version
        .split_once('-')
        .map_or((cargo_version, false), |(n, _)| (n, true));
    let mut parts = numbers
        .split('.')
        .map(|p| p.parse::<u32>().unwrap_or(0).min(255));
    let mut next = || parts.next().unwrap_or(0);
    let (major, minor, patch) = (next(), next(), next());
    (major << 24) | (minor << 16) | (patch << 8) | if pre { 0 } else { 255 }
}

/// The commit's hash (its first 16 hex digits) as AUTOPILOT_VERSION's custom version bytes,
/// zero if unknown. PX4 copies the hash's first 64 bits as a little-endian integer, so the last
/// of the 16 digits come first, and clients (MAVSDK's `flight_sw_git_hash`) read it that way.
#[must_use]
pub fn git_hash_bytes(hex: &str) -> [u8; 8] {
    let word = hex
        .get(..16)
        .and_then(|h| u64::from_str_radix(h, 16).ok())
        .unwrap_or(0);
    word.to_le_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_version_is_the_crate_s_and_the_hash_the_commit_s() {
        assert_eq!(flight_sw_version("1.2.3"), 0x0102_03FF);
        assert_eq!(flight_sw_version("0.1.0-dev"), 0x0001_0000);
        assert_eq!(
            git_hash_bytes("0a1b2c3d4e5f6789ffff"),
            [0x89, 0x67, 0x5f, 0x4e, 0x3d, 0x2c, 0x1b, 0x0a]
        );
        assert_eq!(git_hash_bytes(""), [0; 8]);
        let MavMessage::AUTOPILOT_VERSION(v) = autopilot_version() else {
            panic!()
        };
        // Built in a git checkout (as CI builds), the hash is there.
        if env!("VTOL_SITL_GIT_HASH").len() == 40 {
            assert_ne!(v.flight_custom_version, [0; 8]);
        }
    }
}
