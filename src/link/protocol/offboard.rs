//! Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED) and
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

/// SET_POSITION_TARGET_LOCAL_NED.
pub fn local(v: &mut Vehicle, m: &SET_POSITION_TARGET_LOCAL_NED_DATA) -> Vec<Out> {
    if !matches!(m.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED) {
        return Vec::new();
    }
    let snap = v.snapshot();
    let mask = m.type_mask.bits();
    let v3 = |a: f32, b: f32, c: f32| Vector3::new(f64::from(a), f64::from(b), f64::from(c));
    let given = |ignore: u16, x: Vector3<f64>| {
        (mask & ignore == 0 && x.iter().all(|c| c.is_finite())).then_some(x)
    };
    let sp = Setpoint {
        pos_ned_m: given(IGNORE_POSITION, v3(m.x, m.y, m.z)).unwrap_or_else(|| snap.pos_ned_m()),
        vel_ned_mps: given(IGNORE_VELOCITY, v3(m.vx, m.vy, m.vz)).unwrap_or_else(Vector3::zeros),
        acc_ned_mps2: given(IGNORE_ACCELERATION, v3(m.afx, m.afy, m.afz))
            .unwrap_or_else(Vector3::zeros),
        yaw_rad: if mask & IGNORE_YAW == 0 && m.yaw.is_finite() {
            f64::from(m.yaw)
        } else {
            snap.attitude().euler_angles().2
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
