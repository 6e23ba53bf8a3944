//! Fuzz targets in `bolero`'s form: under plain `cargo test` (stable) each runs for a short
//! while on random inputs; the same targets can be driven by a coverage-guided engine with
//! `cargo bolero test --test it fuzz_targets::TARGET` (needs `cargo install cargo-bolero`; not run
//! in CI). Whatever the bytes: no panic, and the vehicle's snapshot stays well-formed.
//!
//! - `a_datagram_at_a_ground_port`: bytes → frames (with the signature check) → the ground
//!   protocols of a vehicle holding on the ground, then one step;
//! - `a_datagram_at_the_hil_port`: bytes → frames → the HIL decoders;
//! - `fence_items`: bytes → fence items → the fence and its checks.

use std::net::SocketAddr;
use std::time::Instant;

use mavlink::dialects::common::MavMessage;
use nalgebra::Vector3;
use vtol_sitl::control::VehicleState;
use vtol_sitl::link::frame::{Incoming, parse_datagram_with};
use vtol_sitl::link::protocol::{Protocols, Sender};
use vtol_sitl::link::signing::Signing;
use vtol_sitl::params::Params;
use vtol_sitl::time::SimTime;
use vtol_sitl::vehicle::Vehicle;

fn vehicle() -> Vehicle {
    let mut v = Vehicle::new(Params::default()).expect("defaults");
    v.set_origin(mission::geo::DEFAULT_HOME);
    for i in 1..=5u64 {
        v.step(
            VehicleState::still(i * 4000, Vector3::zeros()),
            SimTime::from_us(i * 4000),
        );
    }
    v
}

#[test]
fn a_datagram_at_a_ground_port() {
    let from = Sender {
        endpoint: 0,
        addr: SocketAddr::from(([127, 0, 0, 1], 14550)),
        sysid: 255,
        compid: 190,
    };
    bolero::check!().for_each(|bytes: &[u8]| {
        let mut v = vehicle();
        let mut p = Protocols::default();
        let signing = Signing::new(None);
        let now = Instant::now();
        for (inc, trust) in parse_datagram_with(bytes, |raw| signing.check(raw)) {
            if let Incoming::Msg(_, m) = inc
                && signing.admits(trust, Some(&m))
            {
                let _ = p.handle(&mut v, from, &m, now);
            }
        }
        let _ = p.tick(now);
        v.step(
            VehicleState::still(40_000, Vector3::zeros()),
            SimTime::from_us(40_000),
        );
        let s = v.snapshot();
        assert!(s.mission_current <= s.mission_total.max(1));
        assert!(s.rotor_speed_radps.iter().all(|w| w.is_finite()));
    });
}

#[test]
fn a_datagram_at_the_hil_port() {
    bolero::check!().for_each(|bytes: &[u8]| {
        for (inc, ()) in parse_datagram_with(bytes, |_| ()) {
            match inc {
                Incoming::Msg(_, MavMessage::HIL_STATE_QUATERNION(m)) => {
                    let _ = vtol_sitl::link::hil::decode_state(&m, &mission::geo::DEFAULT_HOME);
                }
                Incoming::Msg(_, MavMessage::HIL_ACTUATOR_CONTROLS(m)) => {
                    let _ = vtol_sitl::link::hil::decode_actuators(&m);
                }
                Incoming::Msg(_, MavMessage::STATUSTEXT(t)) => {
                    let text = vtol_sitl::link::frame::text_of(&t.text);
                    let _ = vtol_sitl::link::hil::decode_notice(&text);
                }
                _ => {}
            }
        }
    });
}

#[test]
fn fence_items() {
    bolero::check!().for_each(|bytes: &[u8]| {
        // 16 bytes an item: command (2), param1 (4), lat (4), lon (4), 2 spare.
        let items: Vec<mission::items::RawItem> = bytes
            .chunks_exact(16)
            .enumerate()
            .map(|(k, c)| mission::items::RawItem {
                seq: k as u16,
                frame: 3,
                command: 5000 + u16::from_le_bytes([c[0], c[1]]) % 6,
                current: 0,
                autocontinue: 1,
                params: [f32::from_le_bytes([c[2], c[3], c[4], c[5]]), 0.0, 0.0, 0.0],
                x: i32::from_le_bytes([c[6], c[7], c[8], c[9]]),
                y: i32::from_le_bytes([c[10], c[11], c[12], c[13]]),
                z: 0.0,
            })
            .collect();
        if let Ok(f) = mission::fence::Fence::from_items(&items) {
            let local = f.local(&mission::geo::DEFAULT_HOME);
            let _ = local.allows(&Vector3::new(1.0, 2.0, -3.0));
        }
    });
}
