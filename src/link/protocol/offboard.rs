//! Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED (local NED, its offset form, and PX4's
//! level body frames), SET_POSITION_TARGET_GLOBAL_INT and SET_ATTITUDE_TARGET, each a
//! [`VehicleCommand::OffboardSetpoint`]. As PX4 reads them: a component the type mask
//! ignores, or NaN, is "not set" (an axis with neither position nor velocity is not held;
//! a NaN heading with a yaw rate turns at that rate, without one keeps the heading); a
//! setpoint that sets nothing is ignored.

use mavlink::dialects::common::{
    MavFrame, SET_ATTITUDE_TARGET_DATA, SET_POSITION_TARGET_GLOBAL_INT_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mission::geo::Geo;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::Out;
use crate::control::Setpoint;
use crate::vehicle::{OffboardInput, Vehicle, VehicleCommand};

/// POSITION_TARGET_TYPEMASK: the first of the three bits of positions, velocities,
/// accelerations (x, y, z in order).
const IGNORE_POSITION_X: u16 = 1;
const IGNORE_VELOCITY_X: u16 = 1 << 3;
const IGNORE_ACCELERATION_X: u16 = 1 << 6;
const IGNORE_YAW: u16 = 1 << 10;
const IGNORE_YAW_RATE: u16 = 1 << 11;
/// ATTITUDE_TARGET_TYPEMASK.
const IGNORE_BODY_RATE_X: u8 = 1;
const IGNORE_THROTTLE: u8 = 1 << 6;
const IGNORE_ATTITUDE: u8 = 1 << 7;

fn send(v: &mut Vehicle, sp: OffboardInput) -> Vec<Out> {
    // An offboard setpoint is never refused: it is stored until OFFBOARD uses it.
    let _ = v.apply(VehicleCommand::OffboardSetpoint(sp));
    Vec::new()
}

/// How a SET_POSITION_TARGET_LOCAL_NED frame reads its vectors, as PX4 reads them: positions
/// absolute or from the vehicle's position, velocities and accelerations in NED or turned by
/// the vehicle's heading (PX4's "body" frames are level: only the yaw turns them).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LocalFrame {
    pub position_offset: bool,
    pub heading_turned: bool,
}

impl LocalFrame {
    /// The frames PX4 accepts here; `None` for the others (ignored, as PX4 does).
    #[must_use]
    pub fn of(frame: MavFrame) -> Option<LocalFrame> {
        let f = |position_offset, heading_turned| {
            Some(LocalFrame {
                position_offset,
                heading_turned,
            })
        };
        match frame {
            MavFrame::MAV_FRAME_LOCAL_NED => f(false, false),
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED => f(true, false),
            MavFrame::MAV_FRAME_BODY_NED => f(false, true),
            MavFrame::MAV_FRAME_BODY_OFFSET_NED => f(true, true),
            _ => None,
        }
    }

    /// A velocity or acceleration in local NED.
    #[must_use]
    pub fn rate_ned(&self, x: Vector3<f64>, yaw_rad: f64) -> Vector3<f64> {
        if self.heading_turned {
            let (s, c) = yaw_rad.sin_cos();
            Vector3::new(c * x.x - s * x.y, s * x.x + c * x.y, x.z)
        } else {
            x
        }
    }

    /// A position in local NED, from the vehicle at `here`.
    #[must_use]
    pub fn position_ned(&self, x: Vector3<f64>, here: Vector3<f64>, yaw_rad: f64) -> Vector3<f64> {
        if self.position_offset {
            here + self.rate_ned(x, yaw_rad)
        } else {
            x
        }
    }
}

/// A vector of a SET_POSITION_TARGET message whose components the mask (bits `first`,
/// `first << 1`, `first << 2`) may leave out: NaN where it does (or where it is NaN).
fn masked(mask: u16, first: u16, x: [f32; 3]) -> Vector3<f64> {
    Vector3::from_fn(|i, _| {
        if mask & (first << i) == 0 {
            f64::from(x[i])
        } else {
            f64::NAN
        }
    })
}

/// A turned vector whose horizontal part is unset if either of its components is.
fn turned(frame: &LocalFrame, x: Vector3<f64>, yaw_rad: f64) -> Vector3<f64> {
    if !(x.x.is_finite() && x.y.is_finite()) {
        return Vector3::new(f64::NAN, f64::NAN, x.z);
    }
    frame.rate_ned(x, yaw_rad)
}

/// SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED or
/// BODY_OFFSET_NED ([`LocalFrame`]).
pub fn local(v: &mut Vehicle, m: &SET_POSITION_TARGET_LOCAL_NED_DATA) -> Vec<Out> {
    let Some(frame) = LocalFrame::of(m.coordinate_frame) else {
        return Vec::new();
    };
    let snap = v.snapshot();
    let yaw = snap.attitude().euler_angles().2;
    let here = snap.pos_ned_m();
    let mask = m.type_mask.bits();
    let pos = masked(mask, IGNORE_POSITION_X, [m.x, m.y, m.z]);
    let pos_ned_m = if frame.position_offset {
        here + turned(&frame, pos, yaw)
    } else {
        pos
    };
    let vel_ned_mps = turned(
        &frame,
        masked(mask, IGNORE_VELOCITY_X, [m.vx, m.vy, m.vz]),
        yaw,
    );
    let acc_ned_mps2 = turned(
        &frame,
        masked(mask, IGNORE_ACCELERATION_X, [m.afx, m.afy, m.afz]),
        yaw,
    );
    let yaw_rad = if mask & IGNORE_YAW == 0 {
        f64::from(m.yaw)
    } else {
        f64::NAN
    };
    let yaw_rate_rps =
        (mask & IGNORE_YAW_RATE == 0 && m.yaw_rate.is_finite()).then_some(f64::from(m.yaw_rate));
    let any = |x: &Vector3<f64>| x.iter().any(|c| c.is_finite());
    if !(any(&pos_ned_m) || any(&vel_ned_mps) || any(&acc_ned_mps2)) {
        return Vec::new();
    }
    let sp = Setpoint {
        pos_ned_m,
        vel_ned_mps,
        acc_ned_mps2,
        yaw_rad,
    };
    send(v, OffboardInput::Trajectory { sp, yaw_rate_rps })
}

/// SET_ATTITUDE_TARGET: an attitude quaternion with a thrust, or (attitude ignored) body
/// rates with a thrust; the thrust ignored: the hover thrust. A quaternion that is not one,
/// or a message that sets neither, is ignored.
pub fn attitude(v: &mut Vehicle, m: &SET_ATTITUDE_TARGET_DATA) -> Vec<Out> {
    let mask = m.type_mask.bits();
    let thrust = if mask & IGNORE_THROTTLE == 0 && m.thrust.is_finite() {
        f64::from(m.thrust)
    } else {
        v.hover_thrust_fraction()
    };
    let input = if mask & IGNORE_ATTITUDE == 0 {
        let [w, x, y, z] = m.q.map(f64::from);
        let q = Quaternion::new(w, x, y, z);
        if !q.coords.iter().all(|c| c.is_finite()) || (q.norm() - 1.0).abs() > 0.1 {
            return Vec::new();
        }
        OffboardInput::Attitude {
            attitude: UnitQuaternion::from_quaternion(q),
            thrust,
        }
    } else if mask & (0b111 * IGNORE_BODY_RATE_X) != 0b111 * IGNORE_BODY_RATE_X {
        let rates = [m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate];
        let rate_frd_rps = Vector3::from_fn(|i, _| {
            let r = f64::from(rates[i]);
            if mask & (IGNORE_BODY_RATE_X << i) == 0 && r.is_finite() {
                r
            } else {
                0.0
            }
        });
        OffboardInput::Rates {
            rate_frd_rps,
            thrust,
        }
    } else {
        return Vec::new();
    };
    send(v, input)
}

/// SET_POSITION_TARGET_GLOBAL_INT (AMSL or relative altitude): a position to hold.
pub fn global(v: &mut Vehicle, m: &SET_POSITION_TARGET_GLOBAL_INT_DATA) -> Vec<Out> {
    let snap = v.snapshot();
    let origin = snap.home();
    let alt = f64::from(m.alt);
    let alt_amsl = match m.coordinate_frame {
        MavFrame::MAV_FRAME_GLOBAL_INT | MavFrame::MAV_FRAME_GLOBAL => alt,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT => {
            origin.alt_m + alt
        }
        _ => return Vec::new(),
    };
    if !alt_amsl.is_finite() {
        return Vec::new();
    }
    let pos = origin.ned_to(&Geo {
        lat_deg: f64::from(m.lat_int) * 1e-7,
        lon_deg: f64::from(m.lon_int) * 1e-7,
        alt_m: alt_amsl,
    });
    let yaw = if m.yaw.is_finite() {
        f64::from(m.yaw)
    } else {
        snap.attitude().euler_angles().2
    };
    send(v, Setpoint::hold(pos, yaw).into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn px4_s_frames_read_positions_and_rates_as_px4_does() {
        let here = Vector3::new(10.0, 20.0, -5.0);
        let x = Vector3::new(1.0, 0.0, -1.0);
        let local = LocalFrame::of(MavFrame::MAV_FRAME_LOCAL_NED).expect("local");
        assert_eq!(local.position_ned(x, here, FRAC_PI_2), x);
        let offset = LocalFrame::of(MavFrame::MAV_FRAME_LOCAL_OFFSET_NED).expect("offset");
        assert_eq!(offset.position_ned(x, here, FRAC_PI_2), here + x);
        // Heading east: "forward" is east; a body offset of 1 m forward is 1 m east of here.
        let body = LocalFrame::of(MavFrame::MAV_FRAME_BODY_NED).expect("body");
        let fwd = body.rate_ned(Vector3::new(2.0, 0.0, 0.5), FRAC_PI_2);
        assert!((fwd - Vector3::new(0.0, 2.0, 0.5)).norm() < 1e-12, "{fwd}");
        assert_eq!(
            body.position_ned(x, here, FRAC_PI_2),
            x,
            "BODY_NED positions are local"
        );
        let body_off = LocalFrame::of(MavFrame::MAV_FRAME_BODY_OFFSET_NED).expect("body offset");
        let p = body_off.position_ned(x, here, FRAC_PI_2);
        assert!((p - Vector3::new(10.0, 21.0, -6.0)).norm() < 1e-12, "{p}");
        assert_eq!(LocalFrame::of(MavFrame::MAV_FRAME_GLOBAL), None);
    }

    proptest! {
        #[test]
        fn turning_by_the_heading_keeps_length_and_height(
            x in -50.0..50.0f64, y in -50.0..50.0f64, z in -50.0..50.0f64, yaw in -7.0..7.0f64,
        ) {
            let body = LocalFrame::of(MavFrame::MAV_FRAME_BODY_NED).expect("body");
            let v = Vector3::new(x, y, z);
            let t = body.rate_ned(v, yaw);
            prop_assert!((t.norm() - v.norm()).abs() < 1e-9);
            prop_assert_eq!(t.z, z);
            // Turned back by the opposite heading: the same vector.
            prop_assert!((body.rate_ned(t, -yaw) - v).norm() < 1e-9);
        }
    }
}
