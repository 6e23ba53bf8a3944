//! Attitude control (PX4's AttitudeControl): P on the attitude quaternion error → body-rate
//! setpoint, each axis limited. Pure.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// The attitude loop.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AttitudeControl {
    gain: Vector3<f64>,
    rate_max_rps: Vector3<f64>,
}

impl AttitudeControl {
    #[must_use]
    pub fn new(gain: Vector3<f64>, rate_max_rps: Vector3<f64>) -> Self {
        AttitudeControl { gain, rate_max_rps }
    }

    /// The body-rate setpoint (FRD, rad/s) that turns `attitude` towards `attitude_sp` (the
    /// short way round).
    #[must_use]
    pub fn update(
        &self,
        attitude: &UnitQuaternion<f64>,
        attitude_sp: &UnitQuaternion<f64>,
    ) -> Vector3<f64> {
        let q_err = attitude.inverse() * attitude_sp;
        let sign = if q_err.w < 0.0 { -1.0 } else { 1.0 };
        let e = Vector3::new(q_err.i, q_err.j, q_err.k) * (2.0 * sign);
        let rate_sp = self.gain.component_mul(&e);
        Vector3::from_fn(|i, _| rate_sp[i].clamp(-self.rate_max_rps[i], self.rate_max_rps[i]))
    }
}

/// The attitude whose body z is `body_z_ned` and whose heading is `yaw_rad` (PX4's
/// bodyzToAttitude).
#[must_use]
pub fn attitude_from_body_z(body_z_ned: &Vector3<f64>, yaw_rad: f64) -> UnitQuaternion<f64> {
    let z = body_z_ned.normalize();
    let y_c = Vector3::new(-yaw_rad.sin(), yaw_rad.cos(), 0.0);
    let mut x = y_c.cross(&z);
    if x.norm() < 1e-9 {
        x = Vector3::x();
    }
    let x = x.normalize();
    let y = z.cross(&x);
    let m = Matrix3::from_columns(&[x, y, z]);
    // Orthonormal by construction: the closed-form conversion is exact.
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_errors_give_gain_times_angle_and_large_ones_the_rate_limit() {
        let c = AttitudeControl::new(Vector3::new(4.0, 4.0, 2.0), Vector3::new(2.0, 2.0, 1.0));
        let level = UnitQuaternion::identity();
        let rolled = UnitQuaternion::from_euler_angles(0.01, 0.0, 0.0);
        let w = c.update(&level, &rolled);
        assert!((w.x - 0.04).abs() < 1e-6 && w.y.abs() < 1e-12 && w.z.abs() < 1e-12);
        let yawed = UnitQuaternion::from_euler_angles(0.0, 0.0, 3.0);
        assert!((c.update(&level, &yawed).z - 1.0).abs() < 1e-12, "limited");
        // The short way: a setpoint of +350° of yaw turns -10°.
        let back = UnitQuaternion::from_euler_angles(0.0, 0.0, 350f64.to_radians());
        assert!(c.update(&level, &back).z < 0.0);
    }
}
