//! Attitude control (PX4's AttitudeControl, after Brescianini, Hehn and D'Andrea's "Nonlinear
//! quadrocopter attitude control", 2013): the tilt first, the heading weighted. The reduced
//! setpoint turns the body z onto the setpoint's body z the shortest way (no yaw); the heading
//! left between it and the full setpoint is taken only `MC_YAW_WEIGHT` of the way. P on the
//! quaternion error to that mixed setpoint gives the body-rate setpoint, each axis limited;
//! the yaw gain is divided by the weight, so a small heading error is corrected as fast as
//! before. A large yaw error therefore never turns the tilt correction onto the wrong axis:
//! a 180 deg heading change turns in place, level. Pure.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// The attitude loop.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AttitudeControl {
    gain: Vector3<f64>,
    rate_max_rps: Vector3<f64>,
    /// MC_YAW_WEIGHT, 0-1.
    yaw_weight: f64,
}

impl AttitudeControl {
    /// `gain`: MC_ROLL_P, MC_PITCH_P, MC_YAW_P; `yaw_weight`: MC_YAW_WEIGHT (1: the full
    /// quaternion error, tilt and heading alike).
    #[must_use]
    pub fn new(gain: Vector3<f64>, rate_max_rps: Vector3<f64>, yaw_weight: f64) -> Self {
        let yaw_weight = yaw_weight.clamp(0.0, 1.0);
        let mut gain = gain;
        // The weight scales the heading error down: the gain makes up for it.
        if yaw_weight > 1e-4 {
            gain.z /= yaw_weight;
        }
        AttitudeControl {
            gain,
            rate_max_rps,
            yaw_weight,
        }
    }

    /// The setpoint flown: the tilt of `attitude_sp`, and its heading `MC_YAW_WEIGHT` of the
    /// way from the reduced setpoint's.
    #[must_use]
    pub fn mixed_setpoint(
        &self,
        attitude: &UnitQuaternion<f64>,
        attitude_sp: &UnitQuaternion<f64>,
    ) -> UnitQuaternion<f64> {
        let e_z = attitude * Vector3::z();
        let e_z_sp = attitude_sp * Vector3::z();
        // Body z upside down from the setpoint's: no shortest tilt to take; the full error
        // has no heading part to weigh then either.
        let Some(tilt) = UnitQuaternion::rotation_between(&e_z, &e_z_sp)
            .filter(|t| t.i.abs() <= 1.0 - 1e-5 && t.j.abs() <= 1.0 - 1e-5)
        else {
            return *attitude_sp;
        };
        let reduced = tilt * attitude;
        // What is left is a turn about the reduced setpoint's body z.
        let mut rest = reduced.inverse() * attitude_sp;
        if rest.w < 0.0 {
            rest = UnitQuaternion::new_unchecked(-rest.into_inner());
        }
        let (w, z) = (rest.w.clamp(-1.0, 1.0), rest.k.clamp(-1.0, 1.0));
        let yaw = nalgebra::Quaternion::new(
            (self.yaw_weight * w.acos()).cos(),
            0.0,
            0.0,
            (self.yaw_weight * z.asin()).sin(),
        );
        reduced * UnitQuaternion::new_normalize(yaw)
    }

    /// The body-rate setpoint (FRD, rad/s) that turns `attitude` towards `attitude_sp` (the
    /// short way round), the tilt first.
    #[must_use]
    pub fn update(
        &self,
        attitude: &UnitQuaternion<f64>,
        attitude_sp: &UnitQuaternion<f64>,
    ) -> Vector3<f64> {
        let q_err = attitude.inverse() * self.mixed_setpoint(attitude, attitude_sp);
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

    use proptest::prelude::*;

    const WEIGHT: f64 = 0.4; // MC_YAW_WEIGHT's default

    fn control() -> AttitudeControl {
        AttitudeControl::new(Vector3::new(6.5, 6.5, 2.8), Vector3::repeat(100.0), WEIGHT)
    }

    /// How fast the angle between the body z and the setpoint's closes (rad/s, > 0 closing)
    /// under the body rate `w`.
    fn tilt_closing(q: &UnitQuaternion<f64>, q_sp: &UnitQuaternion<f64>, w: &Vector3<f64>) -> f64 {
        let (e_z, e_z_sp) = (q * Vector3::z(), q_sp * Vector3::z());
        let de_z = q * w.cross(&Vector3::z());
        let angle = e_z.dot(&e_z_sp).clamp(-1.0, 1.0).acos();
        // d(cos angle)/dt = de_z · e_z_sp = -sin(angle) d(angle)/dt
        de_z.dot(&e_z_sp) / angle.sin().max(1e-12)
    }

    #[test]
    fn small_errors_give_gain_times_angle_and_large_ones_the_rate_limit() {
        let c = AttitudeControl::new(
            Vector3::new(4.0, 4.0, 2.0),
            Vector3::new(2.0, 2.0, 1.0),
            1.0,
        );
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

    #[test]
    fn a_heading_change_in_place_asks_for_no_tilt() {
        let c = control();
        let level = UnitQuaternion::identity();
        let about = UnitQuaternion::from_euler_angles(0.0, 0.0, 179f64.to_radians());
        let w = c.update(&level, &about);
        assert!(w.x.abs() < 1e-12 && w.y.abs() < 1e-12, "{w:?}");
        // Small errors: the weight is made up by the gain (PX4's), so the heading is corrected
        // as fast as the full error would.
        let yawed = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.01);
        assert!((c.update(&level, &yawed).z - 2.8 * 0.01).abs() < 1e-5);
    }

    #[test]
    fn the_full_error_turned_the_tilt_onto_the_wrong_axis() {
        // Tilted 20 deg in roll, asked to level and turn 180 deg: the full quaternion error
        // (weight 1) asks for a pitch rate and no roll rate (the tilt does not close); the
        // reduced one rolls back first.
        let q = UnitQuaternion::from_euler_angles(20f64.to_radians(), 0.0, 0.0);
        let q_sp = UnitQuaternion::from_euler_angles(0.0, 0.0, 180f64.to_radians());
        let full = AttitudeControl::new(Vector3::new(6.5, 6.5, 2.8), Vector3::repeat(100.0), 1.0);
        assert!(tilt_closing(&q, &q_sp, &full.update(&q, &q_sp)).abs() < 1e-6);
        assert!(tilt_closing(&q, &q_sp, &control().update(&q, &q_sp)) > 1.0);
    }

    proptest! {
        /// From any attitude to any setpoint, the rate asked never opens the tilt error: the
        /// heading error cannot turn the tilt correction away from the tilt axis.
        #[test]
        fn the_tilt_error_never_grows_because_of_the_yaw_error(
            r in -3.1f64..3.1, p in -1.5f64..1.5, y in -3.1f64..3.1,
            rs in -1.0f64..1.0, ps in -1.0f64..1.0, ys in -std::f64::consts::PI..std::f64::consts::PI,
        ) {
            let c = control();
            let q = UnitQuaternion::from_euler_angles(r, p, y);
            let q_sp = UnitQuaternion::from_euler_angles(rs, ps, ys);
            let (e_z, e_z_sp) = (q * Vector3::z(), q_sp * Vector3::z());
            let tilt_err = e_z.dot(&e_z_sp).clamp(-1.0, 1.0).acos();
            // Level with the setpoint there is no tilt error to open; upside down from it no
            // shortest tilt (the full error is flown).
            prop_assume!(tilt_err > 1e-3 && tilt_err < 3.1);
            let w = c.update(&q, &q_sp);
            prop_assert!(tilt_closing(&q, &q_sp, &w) >= -1e-9, "{w:?}");
            // The mixed setpoint asks for the setpoint's tilt.
            let m = c.mixed_setpoint(&q, &q_sp);
            prop_assert!((m * Vector3::z() - e_z_sp).norm() < 1e-9);
        }
    }

    /// The tilt error over `secs` of flight from `q` towards `q_sp`, roll and pitch rates
    /// tracked at once and the yaw rate only `yaw_tracked` of it (a multicopter's yaw authority
    /// is a fraction of its roll and pitch authority): the most it reached above where it
    /// started, and where it ended, rad.
    fn tilt_flown(
        c: &AttitudeControl,
        mut q: UnitQuaternion<f64>,
        q_sp: &UnitQuaternion<f64>,
        secs: f64,
        yaw_tracked: f64,
    ) -> (f64, f64) {
        let e_z_sp = q_sp * Vector3::z();
        let tilt =
            |q: &UnitQuaternion<f64>| (q * Vector3::z()).dot(&e_z_sp).clamp(-1.0, 1.0).acos();
        let start = tilt(&q);
        let mut growth: f64 = 0.0;
        let dt = 0.002;
        for _ in 0..(secs / dt).round() as usize {
            let mut w = c.update(&q, q_sp);
            w.z *= yaw_tracked;
            q *= UnitQuaternion::from_scaled_axis(w * dt);
            growth = growth.max(tilt(&q) - start);
        }
        (growth, tilt(&q))
    }

    fn with_defaults(yaw_weight: f64) -> AttitudeControl {
        let (rp, y) = (120f64.to_radians(), 60f64.to_radians());
        AttitudeControl::new(
            Vector3::new(4.0, 4.0, 2.0),
            Vector3::new(rp, rp, y),
            yaw_weight,
        )
    }

    #[test]
    fn in_a_half_turn_the_full_error_spirals_and_the_reduced_one_levels_first() {
        // Tilted 10 deg, asked for level and a half turn: the full quaternion error turns the
        // tilt correction about the heading, so the tilt spirals down slowly; the reduced one
        // takes it out at the roll gain.
        let q = UnitQuaternion::from_euler_angles(10f64.to_radians(), 0.0, 0.0);
        let q_sp = UnitQuaternion::from_euler_angles(0.0, 0.0, 179f64.to_radians());
        let (_, full) = tilt_flown(&with_defaults(1.0), q, &q_sp, 0.5, 0.2);
        assert!(full > 8f64.to_radians(), "{:.1} deg", full.to_degrees());
        let (grew, reduced) = tilt_flown(&with_defaults(WEIGHT), q, &q_sp, 0.5, 0.2);
        assert!(
            reduced < 2f64.to_radians(),
            "{:.1} deg",
            reduced.to_degrees()
        );
        assert!(grew < 1e-9);
    }

    proptest! {
        /// Flown with the defaults' gains and rate limits, the tilt error never grows above
        /// where it started, whatever the heading error.
        #[test]
        fn flown_the_tilt_error_never_grows(
            r in -1.0f64..1.0, p in -1.0f64..1.0, y in -3.1f64..3.1,
            rs in -0.6f64..0.6, ps in -0.6f64..0.6, ys in -std::f64::consts::PI..std::f64::consts::PI,
            yaw_tracked in 0.0f64..1.0,
        ) {
            let q = UnitQuaternion::from_euler_angles(r, p, y);
            let q_sp = UnitQuaternion::from_euler_angles(rs, ps, ys);
            let (growth, _) = tilt_flown(&with_defaults(WEIGHT), q, &q_sp, 2.0, yaw_tracked);
            prop_assert!(growth < 1e-3, "grew {:.3} deg", growth.to_degrees());
        }
    }
}
