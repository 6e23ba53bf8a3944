//! Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED (local NED, its offset form, and PX4's
//! level body frames) and
//! SET_POSITION_TARGET_GLOBAL_INT, each a [`VehicleCommand::OffboardSetpoint`]. Fields the
//! type mask ignores, and NaN fields, are "not set": hold here, zero velocity and
//! acceleration, keep the heading.

use mavlink::dialects::common::{
    MavFrame, SET_POSITION_TARGET_GLOBAL_INT_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mission::geo::Geo;
use nalgebra::Vector3;

use super::Out;
use crate::control::Setpoint;
use crate::vehicle::{Vehicle, VehicleCommand};

const IGNORE_POSITION: u16 = 0b111;
const IGNORE_VELOCITY: u16 = 0b111 << 3;
const IGNORE_ACCELERATION: u16 = 0b111 << 6;
const IGNORE_YAW: u16 = 1 << 10;

fn send(v: &mut Vehicle, sp: Setpoint) -> Vec<Out> {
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
    let v3 = |a: f32, b: f32, c: f32| Vector3::new(f64::from(a), f64::from(b), f64::from(c));
    let given = |ignore: u16, x: Vector3<f64>| {
        (mask & ignore == 0 && x.iter().all(|c| c.is_finite())).then_some(x)
    };
    let sp = Setpoint {
        pos_ned_m: given(IGNORE_POSITION, v3(m.x, m.y, m.z))
            .map_or(here, |p| frame.position_ned(p, here, yaw)),
        vel_ned_mps: given(IGNORE_VELOCITY, v3(m.vx, m.vy, m.vz))
            .map_or_else(Vector3::zeros, |x| frame.rate_ned(x, yaw)),
        acc_ned_mps2: given(IGNORE_ACCELERATION, v3(m.afx, m.afy, m.afz))
            .map_or_else(Vector3::zeros, |x| frame.rate_ned(x, yaw)),
        yaw_rad: if mask & IGNORE_YAW == 0 && m.yaw.is_finite() {
            f64::from(m.yaw)
        } else {
            yaw
        },
    };
    send(v, sp)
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
    send(v, Setpoint::hold(pos, yaw))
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
