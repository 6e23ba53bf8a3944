//! PX4's pusher assist for a standard VTOL hovering (`VT_FWD_THRUST_EN`, its
//! `VtolType::pusher_assist`): the multicopter may pitch down only to `VT_PITCH_MIN`; the
//! forward acceleration a steeper pitch-down asked for is given by the pusher instead, with
//! the attitude flattened (pitch 0, the roll kept). The velocity loop closes around the
//! result: it sees the vehicle accelerate as it asked and asks no more tilt.
//!
//! In the heading frame (the setpoint's body z rotated by minus the current heading), the
//! pitch asked is `θ = atan2(z_x, z_z)`; below `θ_min` the pusher's share of its largest thrust
//! is `(sin θ_min − sin θ) · VT_FWD_THRUST_SC`, at most 0.9. At the weight `W` and a pusher of
//! largest thrust `T`, a pitch `θ` accelerates forward by `g sin θ` (the collective held at
//! about the weight) and the pusher by `g · share · T / W`: the two agree when
//! `VT_FWD_THRUST_SC = W / T`.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use super::attitude::attitude_from_body_z;

/// The assist's parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PusherAssist {
    /// `VT_PITCH_MIN`, rad: the lowest pitch the multicopter flies (negative: nose down).
    pub pitch_min_rad: f64,
    /// `VT_FWD_THRUST_SC`: the pusher's share per unit of `sin` pitch it replaces.
    pub scale: f64,
}

impl PusherAssist {
    /// The attitude to fly instead of `attitude_sp` at the current heading `yaw_rad`, and the
    /// pusher's share of its largest thrust (0..0.9).
    #[must_use]
    pub fn apply(
        &self,
        attitude_sp: &UnitQuaternion<f64>,
        yaw_rad: f64,
    ) -> (UnitQuaternion<f64>, f64) {
        if self.scale <= 0.0 {
            return (*attitude_sp, 0.0);
        }
        let to_heading = Rotation3::from_axis_angle(&Vector3::z_axis(), -yaw_rad);
        let z = (to_heading * (attitude_sp * Vector3::z())).normalize();
        let pitch_sp = z.x.atan2(z.z);
        if pitch_sp >= self.pitch_min_rad {
            return (*attitude_sp, 0.0);
        }
        let share = ((self.pitch_min_rad.sin() - pitch_sp.sin()) * self.scale).clamp(0.0, 0.9);
        let roll = -z.y.clamp(-1.0, 1.0).asin();
        // Level in pitch, unless the lowest pitch is nose-up (a tiltrotor's hover).
        let pitch = self.pitch_min_rad.max(0.0);
        let tilt_heading = Vector3::new(
            roll.cos() * pitch.sin(),
            -roll.sin(),
            roll.cos() * pitch.cos(),
        );
        let tilt = to_heading.inverse() * tilt_heading;
        let yaw_sp = attitude_sp.euler_angles().2;
        (attitude_from_body_z(&tilt, yaw_sp), share)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const ASSIST: PusherAssist = PusherAssist {
        pitch_min_rad: -5.0 * std::f64::consts::PI / 180.0,
        scale: 2.0,
    };

    fn tilt_deg(q: &UnitQuaternion<f64>) -> f64 {
        (q * Vector3::z()).angle(&Vector3::z()).to_degrees()
    }

    #[test]
    fn a_pitch_down_beyond_the_limit_is_flown_level_on_the_pusher() {
        // 10 deg nose down, heading east.
        let yaw = std::f64::consts::FRAC_PI_2;
        let sp = UnitQuaternion::from_euler_angles(0.0, -10f64.to_radians(), yaw);
        let (q, share) = ASSIST.apply(&sp, yaw);
        assert!(tilt_deg(&q) < 1e-9, "level: {}", tilt_deg(&q));
        let want = ((-5f64).to_radians().sin() - (-10f64).to_radians().sin()) * 2.0;
        assert!((share - want).abs() < 1e-12, "{share} vs {want}");
        assert!(
            (q.euler_angles().2 - yaw).abs() < 1e-9,
            "the heading is kept"
        );
    }

    #[test]
    fn the_roll_is_kept_and_a_small_pitch_down_or_a_pitch_up_untouched() {
        let sp = UnitQuaternion::from_euler_angles(8f64.to_radians(), -12f64.to_radians(), 0.0);
        let (q, share) = ASSIST.apply(&sp, 0.0);
        assert!(share > 0.0);
        let z = q * Vector3::z();
        assert!(z.x.abs() < 1e-9, "no pitch left: {z}");
        let z_sp = sp * Vector3::z();
        assert!(
            (z.y - z_sp.y).abs() < 1e-9,
            "the roll is the setpoint's: {z} {z_sp}"
        );
        for pitch_deg in [-4.0, 0.0, 15.0] {
            let sp = UnitQuaternion::from_euler_angles(0.0, f64::to_radians(pitch_deg), 0.3);
            assert_eq!(ASSIST.apply(&sp, 0.3), (sp, 0.0));
        }
    }

    #[test]
    fn the_matching_scale_gives_the_acceleration_the_pitch_asked() {
        // A pusher of T = W / SC at full share: share T / m = g sin(pitch) − g sin(pitch_min).
        let g = 9.81;
        let pitch = -20f64.to_radians();
        let sp = UnitQuaternion::from_euler_angles(0.0, pitch, 0.0);
        let (_, share) = ASSIST.apply(&sp, 0.0);
        let accel = share * g / ASSIST.scale;
        let asked = g * (ASSIST.pitch_min_rad.sin() - pitch.sin());
        assert!((accel - asked).abs() < 1e-9, "{accel} vs {asked}");
    }

    proptest! {
        #[test]
        fn the_assist_never_tilts_more_and_its_share_is_bounded(
            roll in -0.8f64..0.8, pitch in -0.8f64..0.8, yaw_sp in -3.2f64..3.2,
            yaw in -3.2f64..3.2, scale in 0.0f64..3.0,
        ) {
            let a = PusherAssist { scale, ..ASSIST };
            let sp = UnitQuaternion::from_euler_angles(roll, pitch, yaw_sp);
            let (q, share) = a.apply(&sp, yaw);
            prop_assert!((0.0..=0.9).contains(&share));
            prop_assert!(tilt_deg(&q) <= tilt_deg(&sp) + 1e-6);
            prop_assert!(q.coords.iter().all(|c| c.is_finite()));
        }
    }
}
