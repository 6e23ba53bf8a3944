//! A hold entered at speed, as PX4's loiter is entered: the hold point is where the vehicle
//! comes to rest braking at [`STOP_MPS2`] from its velocity now (PX4's braking stop point),
//! and the setpoint starts from the vehicle itself, not from wherever the task before left it.
//! A follow or an offboard flow leaves its setpoint metres from a fast vehicle; a hold that
//! chased that old setpoint swung the vehicle back through it at full tilt (seen at 1 m
//! height after MAVSDK's follow_me example).

use nalgebra::Vector3;

use super::{Navigator, Task};

/// The deceleration the stop point is reckoned at, m/s². PX4 reckons its braking stop from
/// MPC_ACC_HOR (3 m/s²) and its jerk limit (MPC_JERK_AUTO 4 m/s³), which lengthens it; 2 m/s²
/// is about that, and inside this position controller's 3 m/s² limit. (The navigator's
/// [`super::BRAKE_MPS2`], 1 m/s², is the gentle profile its setpoints arrive by: stopping at
/// it, a hold entered at 7.5 m/s went on 28 m, 7.5 s, and a landing ordered 5 s later found the
/// vehicle still at 3.5 m/s.)
pub const STOP_MPS2: f64 = 2.0;

/// Where a vehicle at `here` moving at `vel_ned_mps` stops braking at [`STOP_MPS2`] on each
/// axis group (horizontal, vertical).
#[must_use]
pub fn stop_point(here: &Vector3<f64>, vel_ned_mps: &Vector3<f64>) -> Vector3<f64> {
    let brake = |v: f64| v * v.abs() / (2.0 * STOP_MPS2);
    let v_xy = vel_ned_mps.xy();
    let d_xy = v_xy * v_xy.norm() / (2.0 * STOP_MPS2);
    Vector3::new(
        here.x + d_xy.x,
        here.y + d_xy.y,
        here.z + brake(vel_ned_mps.z),
    )
}

impl Navigator {
    /// Holds where the vehicle stops: the setpoint from `here`, braking along the velocity.
    pub fn hold_braking(&mut self, here: &Vector3<f64>, vel_ned_mps: &Vector3<f64>) {
        let target = stop_point(here, vel_ned_mps);
        self.carrot = Some(*here);
        self.start(Task::Hold { target }, here);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stop_point_is_v_squared_over_2a_ahead() {
        let here = Vector3::new(1.0, 2.0, -3.0);
        let p = stop_point(&here, &Vector3::new(3.0, -4.0, 1.0));
        // 5 m/s horizontally: 6.25 m along (0.6, -0.8); 1 m/s down: 0.25 m.
        assert!(
            (p - Vector3::new(1.0 + 3.75, 2.0 - 5.0, -2.75)).norm() < 1e-12,
            "{p}"
        );
        assert_eq!(stop_point(&here, &Vector3::zeros()), here);
    }
}
