//! Rate control (PX4's RateControl): PID on the body rates → angular acceleration → torque
//! `τ = I_nom α + ω × I_nom ω`, with the mixer's saturation fed back to the integrators. Pure.

use nalgebra::{Matrix3, Vector3};

use super::mixer::MixerSaturation;
use super::pid::{Pid, PidGains};

/// The rate loop.
#[derive(Clone, Debug)]
pub struct RateControl {
    pid: [Pid; 3],
    inertia_kgm2: Matrix3<f64>,
}

impl RateControl {
    /// `gains[i].i_limit` is a fraction of the axis' torque authority `max_torque_frd_nm[i]`,
    /// as PX4's MC_*R_INT_LIM: the integral holds at most that torque (it was a fixed angular
    /// acceleration, 3 rad/s^2, which on the pitch axis's small inertia held 3.7 N m, a tenth
    /// of the nose-up moment the wing makes in a fast climb).
    #[must_use]
    pub fn new(
        gains: [PidGains; 3],
        inertia_kgm2: Matrix3<f64>,
        max_torque_frd_nm: Vector3<f64>,
    ) -> Self {
        let pid = std::array::from_fn(|i| {
            let i_limit = gains[i].i_limit * max_torque_frd_nm[i] / inertia_kgm2[(i, i)];
            Pid::new(PidGains {
                i_limit,
                ..gains[i]
            })
        });
        RateControl { pid, inertia_kgm2 }
    }

    /// Clears the three integrals (on the ground, where the body cannot follow a rate).
    pub fn clear_integrals(&mut self) {
        self.pid.iter_mut().for_each(Pid::clear_integral);
    }

    /// The inertia the loop turns angular accelerations into torques with.
    #[must_use]
    pub fn inertia_kgm2(&self) -> Matrix3<f64> {
        self.inertia_kgm2
    }

    pub fn set_inertia_kgm2(&mut self, inertia_kgm2: Matrix3<f64>) {
        self.inertia_kgm2 = inertia_kgm2;
    }

    /// Takes the fraction `k` of the roll and pitch integrals out, returning the torque (FRD,
    /// N m, z = 0) they made: the CG-offset estimator moves it into the offset.
    pub fn take_roll_pitch_integral_torque(&mut self, k: f64) -> Vector3<f64> {
        let alpha = Vector3::new(
            self.pid[0].integral_term() * k,
            self.pid[1].integral_term() * k,
            0.0,
        );
        self.pid[0].scale_integral(1.0 - k);
        self.pid[1].scale_integral(1.0 - k);
        let t = self.inertia_kgm2 * alpha;
        Vector3::new(t.x, t.y, 0.0)
    }

    /// The torque (FRD, N m) that drives `rate` to `rate_sp` over `dt_s`.
    pub fn update(
        &mut self,
        rate: &Vector3<f64>,
        rate_sp: &Vector3<f64>,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> Vector3<f64> {
        let w = *rate;
        let mut alpha = Vector3::zeros();
        for i in 0..3 {
            alpha[i] = self.pid[i].update(rate_sp[i] - w[i], None, dt_s, sat.torque_axis(i));
        }
        let inertia = self.inertia_kgm2;
        inertia * alpha + w.cross(&(inertia * w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(kp: f64) -> PidGains {
        PidGains {
            kp,
            ki: 0.0,
            kd: 0.0,
            i_limit: 1.0,
            d_filter_radps: 0.0,
        }
    }

    #[test]
    fn torque_is_inertia_times_the_rate_error_plus_gyroscopic_terms() {
        let inertia = Matrix3::from_diagonal(&Vector3::new(10.0, 1.4, 11.8));
        let mut c = RateControl::new([gains(10.0); 3], inertia, Vector3::repeat(100.0));
        let sat = MixerSaturation::default();
        let t = c.update(&Vector3::zeros(), &Vector3::new(0.1, 0.0, 0.0), 0.004, &sat);
        assert!((t - Vector3::new(10.0, 0.0, 0.0)).norm() < 1e-9, "{t}");
        // Spinning about x and y with no error: only ω × Iω.
        let w = Vector3::new(0.2, 0.3, 0.0);
        let t = c.update(&w, &w, 0.004, &sat);
        assert!((t - w.cross(&(inertia * w))).norm() < 1e-12);
    }
}
