//! Ground contact: a flat ground at NED z = 0 (home's ground level). The vehicle rests on its
//! gear with the reference point `gear_height_m` above the ground; it cannot sink, it lifts
//! off when the net force on it points up, and each touchdown is judged by its vertical and
//! horizontal speed and its tilt (a fast sideways touchdown tips a multicopter over).

use nalgebra::{Matrix3, Vector3};

/// A touchdown: how fast and how tilted the vehicle met the ground.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Touchdown {
    pub time_us: u64,
    /// Downward speed of the reference point at contact.
    pub vertical_speed_mps: f64,
    /// Horizontal speed of the reference point at contact.
    pub horizontal_speed_mps: f64,
    /// Angle between body z and the vertical at contact.
    pub tilt_rad: f64,
    /// Faster or more tilted than the vehicle's crash limits.
    pub crash: bool,
}

/// Ground contact parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct GroundParams {
    /// Height of the reference point above the ground when the vehicle rests on it.
    pub gear_height_m: f64,
    /// A touchdown faster than this (downwards) is a crash.
    pub crash_vertical_speed_mps: f64,
    /// A touchdown faster than this sideways is a crash.
    pub crash_horizontal_speed_mps: f64,
    /// A touchdown with more tilt than this is a crash.
    pub crash_tilt_rad: f64,
}

impl GroundParams {
    /// NED z of the reference point when resting.
    #[must_use]
    pub fn rest_z_m(&self) -> f64 {
        -self.gear_height_m
    }

    /// Judges a touchdown with velocity `vel_ned_mps` (of the reference point) and body→NED
    /// `body_to_ned`.
    #[must_use]
    pub fn touchdown(
        &self,
        time_us: u64,
        vel_ned_mps: &Vector3<f64>,
        body_to_ned: &Matrix3<f64>,
    ) -> Touchdown {
        let tilt_rad = tilt_rad(body_to_ned);
        let vertical_speed_mps = vel_ned_mps.z;
        let horizontal_speed_mps = vel_ned_mps.xy().norm();
        Touchdown {
            time_us,
            vertical_speed_mps,
            horizontal_speed_mps,
            tilt_rad,
            crash: vertical_speed_mps > self.crash_vertical_speed_mps
                || horizontal_speed_mps > self.crash_horizontal_speed_mps
                || tilt_rad > self.crash_tilt_rad,
        }
    }
}

/// Angle between body z and the vertical.
#[must_use]
pub fn tilt_rad(body_to_ned: &Matrix3<f64>) -> f64 {
    body_to_ned[(2, 2)].clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn judges_speed_and_tilt() {
        let g = GroundParams {
            gear_height_m: 0.2,
            crash_vertical_speed_mps: 3.0,
            crash_horizontal_speed_mps: 2.0,
            crash_tilt_rad: 60f64.to_radians(),
        };
        let level = Matrix3::identity();
        let down = |v: f64| Vector3::new(0.0, 0.0, v);
        assert!(!g.touchdown(0, &down(2.9), &level).crash);
        assert!(g.touchdown(0, &down(3.1), &level).crash);
        // Slow down, fast sideways: it tips over.
        let sideways = g.touchdown(0, &Vector3::new(2.5, 1.0, 0.5), &level);
        assert!(
            sideways.crash && (sideways.horizontal_speed_mps - 2.5f64.hypot(1.0)).abs() < 1e-12
        );
        assert!(!g.touchdown(0, &Vector3::new(1.0, 1.0, 0.5), &level).crash);
        let tilted = *UnitQuaternion::from_euler_angles(0.0, 61f64.to_radians(), 1.0)
            .to_rotation_matrix()
            .matrix();
        let t = g.touchdown(0, &down(0.5), &tilted);
        assert!(t.crash && (t.tilt_rad - 61f64.to_radians()).abs() < 1e-12);
        assert_eq!(g.rest_z_m(), -0.2);
    }
}
