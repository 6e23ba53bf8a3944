//! A scalar PID with a filtered derivative and anti-windup.
//!
//! `u = kp e + ki ∫e + kd ė`, where `ė` is either given by the caller (an exact error rate,
//! e.g. `v_sp − v`, or minus a measured rate for derivative-on-measurement) or obtained by
//! differencing the error and low-pass filtering it with cut-off `d_filter_radps` (Simulink's
//! "filter coefficient N"; 0 = no filter).
//!
//! Anti-windup, two mechanisms: the integral stops growing in a direction in which the
//! actuator downstream is saturated (reported by the mixer), and `ki ∫e` is clamped to
//! `±i_limit`.

/// Gains and limits of one PID.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PidGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Largest |ki ∫e|, in output units.
    pub i_limit: f64,
    /// Derivative low-pass cut-off when the error is differenced; 0 = none.
    pub d_filter_radps: f64,
}

/// Saturation of what the PID drives, as reported downstream.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub struct Saturation {
    /// The output could not go higher.
    pub upper: bool,
    /// The output could not go lower.
    pub lower: bool,
}

/// The PID's state.
#[derive(Clone, Debug, PartialEq)]
pub struct Pid {
    pub gains: PidGains,
    integral: f64,
    prev_error: Option<f64>,
    d_filtered: f64,
}

impl Pid {
    #[must_use]
    pub fn new(gains: PidGains) -> Pid {
        Pid {
            gains,
            integral: 0.0,
            prev_error: None,
            d_filtered: 0.0,
        }
    }

    /// Clears the integral and the derivative history.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_error = None;
        self.d_filtered = 0.0;
    }

    /// Clears the integral only (the derivative history stays).
    pub fn clear_integral(&mut self) {
        self.integral = 0.0;
    }

    /// Scales the integral by `f` (part of it moved elsewhere).
    pub fn scale_integral(&mut self, f: f64) {
        self.integral *= f;
    }

    /// The integral term `ki ∫e` now.
    #[must_use]
    pub fn integral_term(&self) -> f64 {
        self.gains.ki * self.integral
    }

    /// One update over `dt_s` seconds. `error_rate`: the error's derivative if known (else the
    /// error is differenced). `sat`: saturation of the output seen at the last update.
    pub fn update(
        &mut self,
        error: f64,
        error_rate: Option<f64>,
        dt_s: f64,
        sat: Saturation,
    ) -> f64 {
        let g = self.gains;
        let d = match error_rate {
            Some(rate) => rate,
            None => {
                let raw = match self.prev_error {
                    Some(prev) if dt_s > 0.0 => (error - prev) / dt_s,
                    _ => 0.0,
                };
                if g.d_filter_radps > 0.0 {
                    let alpha = 1.0 - (-g.d_filter_radps * dt_s).exp();
                    self.d_filtered += alpha * (raw - self.d_filtered);
                } else {
                    self.d_filtered = raw;
                }
                self.d_filtered
            }
        };
        self.prev_error = Some(error);
        let winding_up = (sat.upper && error * g.ki > 0.0) || (sat.lower && error * g.ki < 0.0);
        if g.ki != 0.0 && !winding_up {
            self.integral += error * dt_s;
            let lim = (g.i_limit / g.ki).abs();
            self.integral = self.integral.clamp(-lim, lim);
        }
        g.kp * error + g.ki * self.integral + g.kd * d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(kp: f64, ki: f64, kd: f64) -> PidGains {
        PidGains {
            kp,
            ki,
            kd,
            i_limit: 1e9,
            d_filter_radps: 0.0,
        }
    }

    /// Closed loop on a double integrator x'' = u, unit step; returns the overshoot.
    fn step_overshoot(mut pid: Pid, exact_rate: bool) -> f64 {
        let (mut x, mut v) = (0.0, 0.0);
        let dt = 1e-4;
        let mut peak: f64 = 0.0;
        for _ in 0..200_000 {
            let e = 1.0 - x;
            let u = pid.update(e, exact_rate.then_some(-v), dt, Saturation::default());
            v += u * dt;
            x += v * dt;
            peak = peak.max(x);
        }
        assert!((x - 1.0).abs() < 1e-3, "settles at 1, got {x}");
        peak - 1.0
    }

    #[test]
    fn pd_step_response_has_the_textbook_overshoot() {
        // x'' = kp e + kd ė  ⇒  ζ = kd / (2 √kp), overshoot exp(−πζ/√(1−ζ²)) = 25.4 % at ζ = 0.4.
        let (kp, zeta): (f64, f64) = (4.0, 0.4);
        let kd = 2.0 * zeta * kp.sqrt();
        let expect = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        let os = step_overshoot(Pid::new(gains(kp, 0.0, kd)), true);
        assert!((os - expect).abs() < 0.005, "overshoot {os} vs {expect}");
        // Derivative from differencing the error gives the same loop after the step instant.
        let os = step_overshoot(Pid::new(gains(kp, 0.0, kd)), false);
        assert!(
            (os - expect).abs() < 0.01,
            "differenced overshoot {os} vs {expect}"
        );
    }

    #[test]
    fn integral_removes_a_constant_disturbance() {
        // x'' = u − 1: a PD leaves an offset 1/kp, the integral removes it.
        let mut pid = Pid::new(gains(4.0, 2.0, 4.0));
        let (mut x, mut v) = (0.0, 0.0);
        let dt = 1e-3;
        for _ in 0..60_000 {
            let u = pid.update(-x, Some(-v), dt, Saturation::default());
            v += (u - 1.0) * dt;
            x += v * dt;
        }
        assert!(x.abs() < 1e-6, "offset {x}");
        assert!((pid.integral_term() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn anti_windup_freezes_and_clamps() {
        let mut pid = Pid::new(PidGains {
            i_limit: 0.5,
            ..gains(0.0, 1.0, 0.0)
        });
        let up = Saturation {
            upper: true,
            lower: false,
        };
        for _ in 0..100 {
            pid.update(1.0, Some(0.0), 0.1, up);
        }
        assert_eq!(
            pid.integral_term(),
            0.0,
            "no growth into an upper saturation"
        );
        // The other direction still integrates.
        pid.update(-1.0, Some(0.0), 0.1, up);
        assert!(pid.integral_term() < 0.0);
        for _ in 0..100 {
            pid.update(1.0, Some(0.0), 0.1, Saturation::default());
        }
        assert!(
            (pid.integral_term() - 0.5).abs() < 1e-12,
            "clamped to i_limit"
        );
    }

    #[test]
    fn derivative_filter_smooths() {
        // A unit error step: unfiltered the differenced derivative is 1/dt, filtered far less.
        let mut raw = Pid::new(gains(0.0, 0.0, 1.0));
        let mut filt = Pid::new(PidGains {
            d_filter_radps: 100.0,
            ..gains(0.0, 0.0, 1.0)
        });
        for p in [&mut raw, &mut filt] {
            p.update(0.0, None, 0.001, Saturation::default());
        }
        let a = raw.update(1.0, None, 0.001, Saturation::default());
        let b = filt.update(1.0, None, 0.001, Saturation::default());
        assert!((a - 1000.0).abs() < 1e-9);
        assert!((b - 1000.0 * (1.0 - (-0.1f64).exp())).abs() < 1e-9);
    }
}
