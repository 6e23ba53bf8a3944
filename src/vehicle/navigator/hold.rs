//! A hold entered at speed, as PX4's loiter is entered: the hold point is where the vehicle
//! comes to rest braking at [`BRAKE_MPS2`] from its velocity now (PX4's braking stop point),
//! and the setpoint starts from the vehicle itself, not from wherever the task before left it.
//! A follow or an offboard flow leaves its setpoint metres from a fast vehicle; a hold that
//! chased that old setpoint swung the vehicle back through it at full tilt (seen at 1 m
//! height after MAVSDK's follow_me example).

use nalgebra::Vector3;

use super::{BRAKE_MPS2, Navigator, Task};

/// Where a vehicle at `here` moving at `vel_ned_mps` stops braking at [`BRAKE_MPS2`] on each
/// axis group (horizontal, vertical).
#[must_use]
pub fn stop_point(here: &Vector3<f64>, vel_ned_mps: &Vector3<f64>) -> Vector3<f64> {
    let brake = |v: f64| v * v.abs() / (2.0 * BRAKE_MPS2);
    let v_xy = vel_ned_mps.xy();
    let d_xy = v_xy * v_xy.norm() / (2.0 * BRAKE_MPS2);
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
        // 5 m/s horizontally: 12.5 m along (0.6, -0.8); 1 m/s down: 0.5 m.
        assert!(
            (p - Vector3::new(1.0 + 7.5, 2.0 - 10.0, -2.5)).norm() < 1e-12,
            "{p}"
        );
        assert_eq!(stop_point(&here, &Vector3::zeros()), here);
    }
}
