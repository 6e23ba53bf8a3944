//! The mixer: the paper's eq. (20) inverted for the X layout, collective thrust and three body
//! torques to four rotor speeds, with saturation handled in priority order.
//!
//! Rotor numbering and spins are the paper's (the plant's `sitl::rotor`; tests/it/control_vs_plant.rs
//! holds the two against each other): 1 front-left CW,
//! 2 front-right CCW, 3 rear-right CW, 4 rear-left CCW. With `s_i = ω_i²`, `a = l sin(π/4) k`:
//! `T = k Σ s_i`, `τ_x = a (s1 − s2 − s3 + s4)`, `τ_y = a (s1 + s2 − s3 − s4)`,
//! `τ_z = b (−s1 + s2 − s3 + s4)`; the inverse is
//! `s_i = T/(4k) + σx_i τ_x/(4a) + σy_i τ_y/(4a) + σz_i τ_z/(4b)`.
//!
//! When the result does not fit in `[ω_min², ω_max²]`: roll and pitch are kept first (scaled
//! down only if their spread alone does not fit), then thrust (shifted as little as possible
//! to fit around them), then yaw (clipped to what is left). What could not be produced is
//! reported per axis, so the controllers stop integrating into it.

use nalgebra::Vector3;

use super::pid::Saturation;

const SIGMA_X: [f64; 4] = [1.0, -1.0, -1.0, 1.0];
const SIGMA_Y: [f64; 4] = [1.0, 1.0, -1.0, -1.0];
const SIGMA_Z: [f64; 4] = [-1.0, 1.0, -1.0, 1.0];

/// The rotor constants the mixer inverts.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MixerParams {
    pub arm_m: f64,
    pub thrust_coefficient: f64,
    pub drag_coefficient: f64,
    pub speed_min_radps: f64,
    pub speed_max_radps: f64,
}

/// What could not be produced, per axis.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub struct MixerSaturation {
    pub thrust: Saturation,
    pub roll: Saturation,
    pub pitch: Saturation,
    pub yaw: Saturation,
}

impl MixerSaturation {
    /// Saturation of torque axis `i` (0 roll, 1 pitch, 2 yaw).
    #[must_use]
    pub fn torque_axis(&self, i: usize) -> Saturation {
        match i {
            0 => self.roll,
            1 => self.pitch,
            _ => self.yaw,
        }
    }

    #[must_use]
    pub fn any(&self) -> bool {
        [self.thrust, self.roll, self.pitch, self.yaw]
            .iter()
            .any(|s| s.upper || s.lower)
    }
}

/// The mixer's result.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MixerOutput {
    pub rotor_speed_radps: [f64; 4],
    /// What those speeds produce.
    pub thrust_n: f64,
    pub torque_frd_nm: Vector3<f64>,
    pub saturation: MixerSaturation,
}

/// The X-layout mixer.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Mixer {
    pub params: MixerParams,
}

impl Mixer {
    #[must_use]
    pub fn new(params: MixerParams) -> Mixer {
        Mixer { params }
    }

    fn a(&self) -> f64 {
        self.params.arm_m * std::f64::consts::FRAC_1_SQRT_2 * self.params.thrust_coefficient
    }

    /// Largest collective thrust.
    #[must_use]
    pub fn max_thrust_n(&self) -> f64 {
        4.0 * self.params.thrust_coefficient * self.params.speed_max_radps.powi(2)
    }

    /// The largest torque about each body axis (FRD, N m): two rotors at full speed, the other
    /// two at the least. PX4's normalised torque setpoints (and its integrator limits,
    /// MC_*R_INT_LIM) are fractions of these.
    #[must_use]
    pub fn max_torque_frd_nm(&self) -> Vector3<f64> {
        let p = &self.params;
        let span = 2.0 * (p.speed_max_radps.powi(2) - p.speed_min_radps.powi(2));
        Vector3::new(self.a() * span, self.a() * span, p.drag_coefficient * span)
    }

    /// Thrust and torques of squared rotor speeds (eq. 20 in FRD).
    #[must_use]
    pub fn wrench(&self, sq: &[f64; 4]) -> (f64, Vector3<f64>) {
        let (k, a, b) = (
            self.params.thrust_coefficient,
            self.a(),
            self.params.drag_coefficient,
        );
        let dot = |s: &[f64; 4]| (0..4).map(|i| s[i] * sq[i]).sum::<f64>();
        (
            k * sq.iter().sum::<f64>(),
            Vector3::new(a * dot(&SIGMA_X), a * dot(&SIGMA_Y), b * dot(&SIGMA_Z)),
        )
    }

    /// Rotor speeds for `thrust_n` (along −z) and `torque_frd_nm`. Non-finite demands count
    /// as zero.
    #[must_use]
    pub fn mix(&self, thrust_n: f64, torque_frd_nm: &Vector3<f64>) -> MixerOutput {
        let clean = |v: f64| if v.is_finite() { v } else { 0.0 };
        let (t_des, tx, ty, tz) = (
            clean(thrust_n),
            clean(torque_frd_nm.x),
            clean(torque_frd_nm.y),
            clean(torque_frd_nm.z),
        );
        let p = &self.params;
        let (lo, hi) = (p.speed_min_radps.powi(2), p.speed_max_radps.powi(2));
        let (k, a, b) = (p.thrust_coefficient, self.a(), p.drag_coefficient);

        // Roll and pitch first.
        let mut rp = [0.0; 4];
        for i in 0..4 {
            rp[i] = SIGMA_X[i] * tx / (4.0 * a) + SIGMA_Y[i] * ty / (4.0 * a);
        }
        let (rp_min, rp_max) = min_max(&rp);
        if rp_max - rp_min > hi - lo {
            let scale = (hi - lo) / (rp_max - rp_min);
            for v in &mut rp {
                *v *= scale;
            }
        }
        let (rp_min, rp_max) = min_max(&rp);
        // Then thrust: as asked, shifted into the room the roll/pitch spread leaves.
        let base = (t_des / (4.0 * k)).clamp(lo - rp_min, (hi - rp_max).max(lo - rp_min));
        // Then yaw, clipped to what is left on every rotor.
        let y_des = tz / (4.0 * b);
        let (mut y_lo, mut y_hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..4 {
            let s = base + rp[i];
            // s + σ y ∈ [lo, hi]
            let (l, h) = if SIGMA_Z[i] > 0.0 {
                (lo - s, hi - s)
            } else {
                (s - hi, s - lo)
            };
            y_lo = y_lo.max(l);
            y_hi = y_hi.min(h);
        }
        let y = if y_lo <= y_hi {
            y_des.clamp(y_lo, y_hi)
        } else {
            0.0
        };

        let mut sq = [0.0; 4];
        for i in 0..4 {
            sq[i] = (base + rp[i] + SIGMA_Z[i] * y).clamp(lo, hi);
        }
        let (thrust, torque) = self.wrench(&sq);
        let sat = |want: f64, got: f64, scale: f64| {
            let tol = 1e-9 * (1.0 + scale);
            Saturation {
                upper: want > got + tol,
                lower: want < got - tol,
            }
        };
        let tq = (a + b) * hi;
        MixerOutput {
            rotor_speed_radps: sq.map(f64::sqrt),
            thrust_n: thrust,
            torque_frd_nm: torque,
            saturation: MixerSaturation {
                thrust: sat(t_des, thrust, k * hi),
                roll: sat(tx, torque.x, tq),
                pitch: sat(ty, torque.y, tq),
                yaw: sat(tz, torque.z, tq),
            },
        }
    }
}

fn min_max(v: &[f64; 4]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn mixer() -> Mixer {
        Mixer::new(MixerParams {
            arm_m: 0.5,
            thrust_coefficient: 1.2,
            drag_coefficient: 0.083,
            speed_min_radps: 0.0,
            speed_max_radps: 14.0,
        })
    }

    #[test]
    fn round_trip_when_unsaturated() {
        let m = mixer();
        let torque = Vector3::new(14.0, -4.6, 1.0);
        let out = m.mix(357.77, &torque);
        assert_relative_eq!(out.thrust_n, 357.77, epsilon = 1e-9);
        assert_relative_eq!(out.torque_frd_nm, torque, epsilon = 1e-9);
        assert!(!out.saturation.any());
    }

    #[test]
    fn yaw_gives_way_first() {
        let m = mixer();
        let out = m.mix(600.0, &Vector3::new(20.0, 0.0, 50.0));
        assert_relative_eq!(out.thrust_n, 600.0, epsilon = 1e-9);
        assert_relative_eq!(out.torque_frd_nm.x, 20.0, epsilon = 1e-9);
        assert!(out.torque_frd_nm.z < 50.0);
        assert!(
            out.saturation.yaw.upper && !out.saturation.roll.upper && !out.saturation.thrust.upper
        );
    }

    #[test]
    fn thrust_gives_way_before_roll_and_pitch() {
        let m = mixer();
        // Near full thrust with a big roll demand: roll kept, thrust reduced.
        let out = m.mix(m.max_thrust_n() * 0.98, &Vector3::new(40.0, 0.0, 0.0));
        assert_relative_eq!(out.torque_frd_nm.x, 40.0, epsilon = 1e-9);
        assert!(out.thrust_n < m.max_thrust_n() * 0.98);
        assert!(out.saturation.thrust.upper && !out.saturation.roll.upper);
        // Near zero thrust: thrust raised to make room (lower saturation).
        let out = m.mix(10.0, &Vector3::new(0.0, -30.0, 0.0));
        assert_relative_eq!(out.torque_frd_nm.y, -30.0, epsilon = 1e-9);
        assert!(out.saturation.thrust.lower);
    }

    #[test]
    fn roll_pitch_scaled_only_when_alone_they_do_not_fit() {
        let m = mixer();
        let out = m.mix(300.0, &Vector3::new(1000.0, 500.0, 0.0));
        // Direction kept, magnitude scaled.
        assert_relative_eq!(
            out.torque_frd_nm.x / out.torque_frd_nm.y,
            2.0,
            epsilon = 1e-9
        );
        assert!(out.saturation.roll.upper && out.saturation.pitch.upper);
        for w in out.rotor_speed_radps {
            assert!((0.0..=14.0 + 1e-12).contains(&w));
        }
    }

    #[test]
    fn nonsense_demands_do_not_escape_the_limits() {
        let m = mixer();
        for (t, tq) in [
            (f64::NAN, Vector3::new(f64::INFINITY, 0.0, 0.0)),
            (-100.0, Vector3::zeros()),
            (1e12, Vector3::new(-1e12, 1e12, -1e12)),
        ] {
            let out = m.mix(t, &tq);
            for w in out.rotor_speed_radps {
                assert!(w.is_finite() && (0.0..=14.0 + 1e-9).contains(&w), "{w}");
            }
        }
    }
}
