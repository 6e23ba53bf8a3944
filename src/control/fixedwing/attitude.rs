//! Fixed-wing attitude and rate loops (PX4's `fw_att_control` shape): roll and pitch errors to
//! body-rate setpoints over time constants, a coordinated turn's yaw rate `g tan φ / V`, and
//! PI and feed-forward rate loops whose gains scale with `(V_trim / V)²` (the surfaces'
//! authority grows with the dynamic pressure). Surface outputs are normalised −1..1: positive
//! rolls right, pitches up, yaws right.

use nalgebra::Vector3;

/// `FW_R_TC`, `FW_P_TC`, `FW_RR_*`, `FW_PR_*`, `FW_YR_*`, `FW_*_RMAX`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AttitudeParams {
    pub roll_tc_s: f64,
    pub pitch_tc_s: f64,
    pub roll_rate_p: f64,
    pub roll_rate_i: f64,
    pub roll_rate_ff: f64,
    pub pitch_rate_p: f64,
    pub pitch_rate_i: f64,
    pub pitch_rate_ff: f64,
    pub yaw_rate_p: f64,
    pub yaw_rate_ff: f64,
    pub rate_i_max: f64,
    pub rate_max_rps: f64,
    pub airspeed_trim_mps: f64,
    /// Below this the scaling stops growing (the stall speed).
    pub airspeed_scale_min_mps: f64,
    pub gravity_mps2: f64,
}

/// The rate loops' integrators.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct FwAttitude {
    integ: Vector3<f64>,
}

/// Surfaces (aileron, elevator, rudder), −1..1.
pub type SurfaceCmd = Vector3<f64>;

impl FwAttitude {
    pub fn reset(&mut self) {
        self.integ = Vector3::zeros();
    }

    /// Adds `du` (aileron, elevator, rudder, −1..1) to the rate integrators: a trim the
    /// vehicle knows it now needs (the release feed-forward), so the integrators do not have to
    /// find it.
    pub fn add_trim(&mut self, p: &AttitudeParams, du: &Vector3<f64>) {
        self.integ = (self.integ + du).map(|x| x.clamp(-p.rate_i_max, p.rate_i_max));
    }

    /// The surfaces that bring roll and pitch (Z-Y-X Euler) to their setpoints `(roll, pitch)` at airspeed
    /// `tas_mps`, with body rates `rate_frd_rps`.
    pub fn update(
        &mut self,
        p: &AttitudeParams,
        euler: &Vector3<f64>,
        rate_frd_rps: &Vector3<f64>,
        (roll_sp_rad, pitch_sp_rad): (f64, f64),
        tas_mps: f64,
        dt_s: f64,
    ) -> SurfaceCmd {
        let (phi, theta) = (euler.x, euler.y);
        let v = tas_mps.max(p.airspeed_scale_min_mps);
        let roll_dot = (roll_sp_rad - phi) / p.roll_tc_s;
        let pitch_dot = (pitch_sp_rad - theta) / p.pitch_tc_s;
        // The coordinated turn's heading rate at the bank set.
        let yaw_dot = p.gravity_mps2 * phi.tan().clamp(-3.0, 3.0) / v;
        let (sf, cf) = phi.sin_cos();
        let (st, ct) = theta.sin_cos();
        let max = p.rate_max_rps;
        let rate_sp = Vector3::new(
            (roll_dot - yaw_dot * st).clamp(-max, max),
            (pitch_dot * cf + yaw_dot * sf * ct).clamp(-max, max),
            (-pitch_dot * sf + yaw_dot * cf * ct).clamp(-max, max),
        );
        let scale = (p.airspeed_trim_mps / v).powi(2);
        let err = rate_sp - rate_frd_rps;
        let gains_p = Vector3::new(p.roll_rate_p, p.pitch_rate_p, p.yaw_rate_p);
        let gains_i = Vector3::new(p.roll_rate_i, p.pitch_rate_i, 0.0);
        let gains_ff = Vector3::new(p.roll_rate_ff, p.pitch_rate_ff, p.yaw_rate_ff);
        let mut out = Vector3::zeros();
        for k in 0..3 {
            let u = scale * (gains_p[k] * err[k] + gains_ff[k] * rate_sp[k]) + self.integ[k];
            out[k] = u.clamp(-1.0, 1.0);
            // Anti-windup: integrate only where the output is not pushed further into its limit.
            if (u < 1.0 || err[k] < 0.0) && (u > -1.0 || err[k] > 0.0) {
                self.integ[k] = (self.integ[k] + scale * gains_i[k] * err[k] * dt_s)
                    .clamp(-p.rate_i_max, p.rate_i_max);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn params() -> AttitudeParams {
        AttitudeParams {
            roll_tc_s: 0.4,
            pitch_tc_s: 0.4,
            roll_rate_p: 0.1,
            roll_rate_i: 0.1,
            roll_rate_ff: 0.35,
            pitch_rate_p: 0.1,
            pitch_rate_i: 0.2,
            pitch_rate_ff: 0.2,
            yaw_rate_p: 0.2,
            yaw_rate_ff: 0.3,
            rate_i_max: 0.4,
            rate_max_rps: 1.2,
            airspeed_trim_mps: 24.0,
            airspeed_scale_min_mps: 16.0,
            gravity_mps2: 9.81,
        }
    }

    #[test]
    fn errors_move_the_right_surfaces_and_slower_air_moves_them_more() {
        let p = params();
        let level = Vector3::zeros();
        let u = FwAttitude::default().update(&p, &level, &Vector3::zeros(), (0.2, 0.1), 24.0, 0.01);
        assert!(u.x > 0.0 && u.y > 0.0 && u.z == 0.0, "{u}");
        // Banked right, a coordinated turn yaws right.
        let banked = Vector3::new(0.3, 0.0, 0.0);
        let t =
            FwAttitude::default().update(&p, &banked, &Vector3::zeros(), (0.3, 0.0), 24.0, 0.01);
        assert!(t.z > 0.0, "{t}");
        let slow =
            FwAttitude::default().update(&p, &level, &Vector3::zeros(), (0.2, 0.1), 17.0, 0.01);
        assert!(slow.x > u.x && slow.y > u.y);
        let on =
            FwAttitude::default().update(&p, &level, &Vector3::zeros(), (0.0, 0.0), 24.0, 0.01);
        assert_eq!(on, Vector3::zeros());
    }

    proptest::proptest! {
        #[test]
        fn the_surfaces_stay_in_range(r in -3.0f64..3.0, pi in -1.5f64..1.5, w in proptest::array::uniform3(-10.0f64..10.0), v in 0.0f64..80.0) {
            let mut a = FwAttitude::default();
            for _ in 0..20 {
                let u = a.update(&params(), &Vector3::new(r, pi, 0.0), &Vector3::from(w), (-r, -pi), v, 0.02);
                proptest::prop_assert!(u.iter().all(|x| x.is_finite() && x.abs() <= 1.0));
            }
        }
    }
}
