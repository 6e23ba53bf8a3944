//! The HIL codec: both directions of every HIL message and the plant's notices, in one place.
//! The plant's endpoint ([`crate::plant_link`]) and the vehicle's ([`crate::link::task`]) both
//! go through here, and so does the direct path ([`crate::run::fly_direct`]), so the two paths
//! put the same bits on the same fields.
//!
//! - State (plant → autopilot): [`HilState`] ↔ `HIL_STATE_QUATERNION`, decoded into the
//!   vehicle's [`VehicleState`] local to its origin.
//! - Actuators (autopilot → plant): the vehicle's [`Outputs`] ↔ `HIL_ACTUATOR_CONTROLS`.
//!   `controls[0..4]` are rotors 1-4 as a fraction of the maximum rotor speed (0..1);
//!   `controls[i]` for `i >= 4` is servo output `i + 1` as `(pwm − 1500) / 500` (−1..1); NaN
//!   means "not driven".
//! - Notices (plant → autopilot): a [`PlantNotice`] as a `STATUSTEXT`: `payload NAME released
//!   (output N)` when a station leaves, `crash: touchdown at S m/s, tilt T deg` on a crash. The
//!   vehicle tells the ground with [`notice_text`] (the same words without the output).
//!
//! `HIL_SENSOR` / `HIL_GPS` (raw sensors for an autopilot with its own estimator) are not sent
//! yet.

use mavlink::dialects::common::{
    HIL_ACTUATOR_CONTROLS_DATA, HIL_STATE_QUATERNION_DATA, HilActuatorControlsFlags, MavMessage,
    MavModeFlag, MavSeverity,
};
use mission::geo::Geo;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::frame::statustext;
use crate::control::VehicleState;
use crate::vehicle::{Outputs, PlantNotice};

/// Base UDP port of the autopilot's HIL socket (plus the instance number).
pub const AUTOPILOT_HIL_PORT_BASE: u16 = 4580;
/// Standard gravity, the unit of HIL_STATE_QUATERNION's accelerations (mG).
const G0_MPS2: f64 = 9.80665;

/// What the plant tells the autopilot each step, in SI units.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilState {
    pub time_us: u64,
    pub position: Geo,
    pub vel_ned_mps: Vector3<f64>,
    pub attitude: UnitQuaternion<f64>,
    pub rate_frd_rps: Vector3<f64>,
    pub specific_force_frd_mps2: Vector3<f64>,
    pub airspeed_mps: f64,
}

/// [`HilState`] as `HIL_STATE_QUATERNION`.
#[must_use]
pub fn encode_state(s: &HilState) -> HIL_STATE_QUATERNION_DATA {
    let (lat, lon, alt) = s.position.to_int();
    let q = s.attitude;
    let cm = |v: f64| (v * 100.0).round().clamp(-32767.0, 32767.0) as i16;
    let mg = |v: f64| (v / G0_MPS2 * 1000.0).round().clamp(-32767.0, 32767.0) as i16;
    let air_cm = (s.airspeed_mps * 100.0).round().clamp(0.0, 65535.0) as u16;
    HIL_STATE_QUATERNION_DATA {
        time_usec: s.time_us,
        attitude_quaternion: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        rollspeed: s.rate_frd_rps.x as f32,
        pitchspeed: s.rate_frd_rps.y as f32,
        yawspeed: s.rate_frd_rps.z as f32,
        lat,
        lon,
        alt,
        vx: cm(s.vel_ned_mps.x),
        vy: cm(s.vel_ned_mps.y),
        vz: cm(s.vel_ned_mps.z),
        ind_airspeed: air_cm,
        true_airspeed: air_cm,
        xacc: mg(s.specific_force_frd_mps2.x),
        yacc: mg(s.specific_force_frd_mps2.y),
        zacc: mg(s.specific_force_frd_mps2.z),
    }
}

/// `HIL_STATE_QUATERNION` → the vehicle's state, positions local to `origin`. A quaternion that
/// is not one (NaN, zero) reads as level; NaN rates read as zero.
#[must_use]
pub fn decode_state(m: &HIL_STATE_QUATERNION_DATA, origin: &Geo) -> VehicleState {
    let q = m.attitude_quaternion.map(f64::from);
    let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let attitude = if norm.is_finite() && norm > 0.5 {
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
    } else {
        UnitQuaternion::identity()
    };
    let finite = |v: f32| if v.is_finite() { f64::from(v) } else { 0.0 };
    let g = G0_MPS2 * 1e-3;
    VehicleState {
        time_us: m.time_usec,
        pos_ned_m: origin.ned_to(&Geo::from_int(m.lat, m.lon, m.alt)),
        vel_ned_mps: Vector3::new(f64::from(m.vx), f64::from(m.vy), f64::from(m.vz)) * 0.01,
        attitude,
        rate_frd_rps: Vector3::new(
            finite(m.rollspeed),
            finite(m.pitchspeed),
            finite(m.yawspeed),
        ),
        specific_force_frd_mps2: Vector3::new(
            f64::from(m.xacc),
            f64::from(m.yacc),
            f64::from(m.zacc),
        ) * g,
        landed: false,
        airspeed_mps: Some(f64::from(m.true_airspeed) * 0.01),
    }
}

/// The vehicle's outputs → `HIL_ACTUATOR_CONTROLS` answering the state of `time_usec`.
#[must_use]
pub fn encode_outputs(
    out: &Outputs,
    speed_max_radps: f64,
    time_usec: u64,
    armed: bool,
) -> HIL_ACTUATOR_CONTROLS_DATA {
    let mut controls = [f32::NAN; 16];
    for (c, w) in controls.iter_mut().zip(out.rotor_speed_radps) {
        *c = (w / speed_max_radps).clamp(0.0, 1.0) as f32;
    }
    for (i, pwm) in out.servo_pwm_us.iter().enumerate().skip(4) {
        if let Some(p) = pwm {
            controls[i] = ((f64::from(*p) - 1500.0) / 500.0).clamp(-1.0, 1.0) as f32;
        }
    }
    let mut mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    HIL_ACTUATOR_CONTROLS_DATA {
        time_usec,
        flags: HilActuatorControlsFlags::empty(),
        controls,
        mode,
    }
}

/// What `HIL_ACTUATOR_CONTROLS` asks of the plant.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilActuators {
    pub time_us: u64,
    /// Rotors 1-4 as a fraction (0..1) of the maximum speed; `None` = not driven.
    pub rotor_fraction: [Option<f64>; 4],
    /// PWM per servo output (index 0 = output 1); `None` = not driven.
    pub servo_pwm_us: [Option<u16>; 16],
}

/// `HIL_ACTUATOR_CONTROLS` → what it asks of the plant (values clamped to their ranges).
#[must_use]
pub fn decode_actuators(msg: &HIL_ACTUATOR_CONTROLS_DATA) -> HilActuators {
    let mut out = HilActuators {
        time_us: msg.time_usec,
        rotor_fraction: [None; 4],
        servo_pwm_us: [None; 16],
    };
    for (f, c) in out.rotor_fraction.iter_mut().zip(msg.controls) {
        let c = f64::from(c);
        *f = c.is_finite().then(|| c.clamp(0.0, 1.0));
    }
    for (i, c) in msg.controls.iter().enumerate().skip(4) {
        let c = f64::from(*c);
        if c.is_finite() {
            out.servo_pwm_us[i] = Some((1500.0 + 500.0 * c.clamp(-1.0, 1.0)).round() as u16);
        }
    }
    out
}

/// What a ground station reads for a notice (the vehicle's STATUSTEXT).
#[must_use]
pub fn notice_text(n: &PlantNotice) -> String {
    match n {
        PlantNotice::Released { station, .. } => format!("payload {station} released"),
        PlantNotice::Crashed {
            vertical_speed_mps,
            tilt_deg,
        } => format!("crash: touchdown at {vertical_speed_mps:.1} m/s, tilt {tilt_deg:.0} deg"),
    }
}

/// How loud a notice is.
#[must_use]
pub fn notice_severity(n: &PlantNotice) -> MavSeverity {
    match n {
        PlantNotice::Released { .. } => MavSeverity::MAV_SEVERITY_INFO,
        PlantNotice::Crashed { .. } => MavSeverity::MAV_SEVERITY_CRITICAL,
    }
}

/// A notice as the plant sends it on the HIL link (with the station's servo output).
#[must_use]
pub fn encode_notice(n: &PlantNotice) -> MavMessage {
    let text = match n {
        PlantNotice::Released {
            servo_output: Some(o),
            ..
        } => format!("{} (output {o})", notice_text(n)),
        _ => notice_text(n),
    };
    statustext(notice_severity(n), &text)
}

/// A notice from its text: the plant's (with the output) or the vehicle's (without).
/// Any other text is not a notice.
#[must_use]
pub fn decode_notice(text: &str) -> Option<PlantNotice> {
    if let Some(rest) = text.strip_prefix("payload ") {
        let (body, servo_output) = match rest.rsplit_once(" (output ") {
            Some((b, o)) => (b, Some(o.strip_suffix(')')?.parse::<u8>().ok()?)),
            None => (rest, None),
        };
        let station = body.strip_suffix(" released")?;
        if station.is_empty() || station.contains(' ') {
            return None;
        }
        return Some(PlantNotice::Released {
            station: station.to_string(),
            servo_output,
        });
    }
    let rest = text.strip_prefix("crash: touchdown at ")?;
    let (speed, rest) = rest.split_once(" m/s, tilt ")?;
    let tilt = rest.strip_suffix(" deg")?;
    Some(PlantNotice::Crashed {
        vertical_speed_mps: speed.parse().ok()?,
        tilt_deg: tilt.parse().ok()?,
    })
}

/// Largest step forward in sim time a HIL state may take (the plant steps at the HIL rate,
/// 4 ms at 250 Hz; a second is no step, it is an attack or a broken plant).
pub const MAX_HIL_JUMP_US: u64 = 1_000_000;

/// What to do with a HIL state.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum HilVerdict {
    /// The next state: step the vehicle on it.
    Step,
    /// The state just answered, sent again (the answer was lost): answer again, do not step.
    Resend,
    /// Not from the plant, or not a time that follows: ignore it (and say so).
    Reject(&'static str),
}

/// The autopilot's side of the HIL link's trust: one plant (given, or the first that sends a
/// state: the lockstep peer), and a sim time that only moves forward, by at most
/// [`MAX_HIL_JUMP_US`]. Plant notices count only from that plant.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct HilGate {
    plant: Option<std::net::SocketAddr>,
    last_us: Option<u64>,
}

impl HilGate {
    /// A gate for `plant` (`None`: the first sender of a state).
    #[must_use]
    pub fn new(plant: Option<std::net::SocketAddr>) -> HilGate {
        HilGate {
            plant,
            last_us: None,
        }
    }

    /// A HIL_STATE_QUATERNION from `from` at `time_us`.
    pub fn state(&mut self, from: std::net::SocketAddr, time_us: u64) -> HilVerdict {
        match self.plant {
            Some(p) if p != from => return HilVerdict::Reject("not from the plant"),
            Some(_) => {}
            None => self.plant = Some(from),
        }
        match self.last_us {
            Some(last) if time_us == last => HilVerdict::Resend,
            Some(last) if time_us < last => HilVerdict::Reject("sim time went back"),
            Some(last) if time_us - last > MAX_HIL_JUMP_US => {
                HilVerdict::Reject("sim time jumped ahead")
            }
            _ => {
                self.last_us = Some(time_us);
                HilVerdict::Step
            }
        }
    }

    /// Whether a notice from `from` is the plant's.
    #[must_use]
    pub fn notice_from(&self, from: std::net::SocketAddr) -> bool {
        self.plant == Some(from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::text_of;
    use proptest::prelude::*;

    fn text(m: &MavMessage) -> String {
        match m {
            MavMessage::STATUSTEXT(t) => text_of(&t.text),
            _ => panic!("not a STATUSTEXT"),
        }
    }

    #[test]
    fn actuator_encoding_round_trip() {
        let mut servos = [None; 16];
        servos[8] = Some(1900);
        let out = Outputs {
            rotor_speed_radps: [7.0, 21.0, -1.0, 14.0],
            servo_pwm_us: servos,
        };
        let m = encode_outputs(&out, 14.0, 123, true);
        let a = decode_actuators(&m);
        assert_eq!(a.time_us, 123);
        assert_eq!(
            a.rotor_fraction,
            [Some(0.5), Some(1.0), Some(0.0), Some(1.0)]
        );
        assert_eq!(a.servo_pwm_us[8], Some(1900));
        assert_eq!(a.servo_pwm_us[9], None);
        let mut raw = m;
        raw.controls[3] = f32::NAN;
        assert_eq!(decode_actuators(&raw).rotor_fraction[3], None);
    }

    #[test]
    fn state_units_and_round_trip() {
        let home = mission::geo::DEFAULT_HOME;
        let s = HilState {
            time_us: 1000,
            position: home.offset(&Vector3::new(3.0, -4.0, -10.0)),
            vel_ned_mps: Vector3::new(1.0, 2.0, -0.5),
            attitude: UnitQuaternion::identity(),
            rate_frd_rps: Vector3::zeros(),
            specific_force_frd_mps2: Vector3::new(0.0, 0.0, -G0_MPS2),
            airspeed_mps: 2.29,
        };
        let m = encode_state(&s);
        assert_eq!(m.time_usec, 1000);
        assert_eq!(m.alt, 498_000);
        assert_eq!(m.zacc, -1000, "1 g up");
        assert_eq!(m.attitude_quaternion, [1.0, 0.0, 0.0, 0.0]);
        let v = decode_state(&m, &home);
        assert!((v.pos_ned_m - Vector3::new(3.0, -4.0, -10.0)).norm() < 0.02);
        assert!((v.vel_ned_mps - s.vel_ned_mps).norm() < 1e-9);
    }

    #[test]
    fn notices_round_trip_through_both_texts() {
        let r = PlantNotice::Released {
            station: "right".into(),
            servo_output: Some(9),
        };
        assert_eq!(
            text(&encode_notice(&r)),
            "payload right released (output 9)"
        );
        assert_eq!(
            decode_notice("payload right released (output 9)"),
            Some(r.clone())
        );
        assert_eq!(notice_text(&r), "payload right released");
        assert_eq!(
            decode_notice("payload right released"),
            Some(PlantNotice::Released {
                station: "right".into(),
                servo_output: None
            })
        );
        let c = PlantNotice::Crashed {
            vertical_speed_mps: 34.7,
            tilt_deg: 134.0,
        };
        assert_eq!(
            notice_text(&c),
            "crash: touchdown at 34.7 m/s, tilt 134 deg"
        );
        assert_eq!(decode_notice(&notice_text(&c)), Some(c));
        for t in [
            "payload right already released",
            "Armed",
            "payload  released",
            "",
        ] {
            assert_eq!(decode_notice(t), None, "{t}");
        }
    }

    #[test]
    fn the_gate_trusts_one_plant_and_a_time_that_moves_forward() {
        let plant: std::net::SocketAddr = "127.0.0.1:4560".parse().expect("addr");
        let stranger: std::net::SocketAddr = "127.0.0.1:9999".parse().expect("addr");
        let mut g = HilGate::new(None);
        assert!(!g.notice_from(plant), "no plant yet");
        assert_eq!(
            g.state(plant, 4000),
            HilVerdict::Step,
            "the first sender is the plant"
        );
        assert!(g.notice_from(plant) && !g.notice_from(stranger));
        assert_eq!(
            g.state(stranger, 8000),
            HilVerdict::Reject("not from the plant")
        );
        assert_eq!(g.state(plant, 4000), HilVerdict::Resend);
        assert_eq!(g.state(plant, 8000), HilVerdict::Step);
        assert_eq!(
            g.state(plant, 4000),
            HilVerdict::Reject("sim time went back")
        );
        let far = 8000 + MAX_HIL_JUMP_US + 1;
        assert_eq!(
            g.state(plant, far),
            HilVerdict::Reject("sim time jumped ahead")
        );
        assert_eq!(
            g.state(plant, 12_000),
            HilVerdict::Step,
            "a bad state changes nothing"
        );
        let mut given = HilGate::new(Some(plant));
        assert_eq!(
            given.state(stranger, 0),
            HilVerdict::Reject("not from the plant")
        );
        assert_eq!(given.state(plant, 0), HilVerdict::Step);
    }

    proptest! {
        #[test]
        fn the_gate_only_ever_steps_forward(times in proptest::collection::vec(0u64..5_000_000, 1..100)) {
            let plant: std::net::SocketAddr = "127.0.0.1:4560".parse().expect("addr");
            let mut g = HilGate::new(Some(plant));
            let mut last: Option<u64> = None;
            for t in times {
                if g.state(plant, t) == HilVerdict::Step {
                    prop_assert!(last.is_none_or(|l| t > l && t - l <= MAX_HIL_JUMP_US));
                    last = Some(t);
                }
            }
        }

        #[test]
        fn decode_notice_never_panics(t in ".{0,60}") {
            let _ = decode_notice(&t);
        }

        #[test]
        fn release_notices_round_trip(name in "[a-z][a-z0-9_]{0,20}", out in proptest::option::of(1u8..=16)) {
            let n = PlantNotice::Released { station: name, servo_output: out };
            prop_assert_eq!(decode_notice(&text(&encode_notice(&n))), Some(n));
        }

        #[test]
        fn any_actuator_message_decodes_in_range(c in proptest::array::uniform16(any::<f32>())) {
            let m = HIL_ACTUATOR_CONTROLS_DATA {
                time_usec: 0,
                flags: HilActuatorControlsFlags::empty(),
                controls: c,
                mode: MavModeFlag::empty(),
            };
            let a = decode_actuators(&m);
            for f in a.rotor_fraction.into_iter().flatten() {
                prop_assert!((0.0..=1.0).contains(&f));
            }
            for p in a.servo_pwm_us.into_iter().flatten() {
                prop_assert!((1000..=2000).contains(&p));
            }
        }
    }
}
