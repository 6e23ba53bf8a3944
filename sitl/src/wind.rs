//! Wind: a constant wind plus optional gusts, each axis a first-order Gauss-Markov process
//! driven by a seeded generator (so the same seed gives the same gusts, bit for bit).
//!
//! Discretised exactly over the integration step `h`:
//! `g_{k+1} = a g_k + σ √(1 − a²) n_k` with `a = exp(−h / T)` and `n_k` standard normal, so the
//! gust has standard deviation σ (`gust_intensity_mps`) and correlation time T.

use nalgebra::Vector3;

use crate::noise::{Gaussian, gauss_markov_step};

/// Wind model parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct WindParams {
    pub velocity_ned_mps: Vector3<f64>,
    pub gust_intensity_mps: f64,
    pub gust_time_constant_s: f64,
    pub seed: u64,
}

impl Default for WindParams {
    fn default() -> Self {
        WindParams {
            velocity_ned_mps: Vector3::zeros(),
            gust_intensity_mps: 0.0,
            gust_time_constant_s: 2.0,
            seed: 1,
        }
    }
}

/// The wind state.
#[derive(Clone, Debug)]
pub struct Wind {
    params: WindParams,
    gust_ned_mps: Vector3<f64>,
    noise: Gaussian,
}

impl Wind {
    #[must_use]
    pub fn new(params: WindParams) -> Wind {
        Wind {
            params,
            gust_ned_mps: Vector3::zeros(),
            noise: Gaussian::new(params.seed),
        }
    }

    /// Wind velocity now (NED).
    #[must_use]
    pub fn velocity_ned_mps(&self) -> Vector3<f64> {
        self.params.velocity_ned_mps + self.gust_ned_mps
    }

    /// Advances the gusts by `h_s` seconds.
    pub fn advance(&mut self, h_s: f64) {
        let sigma = self.params.gust_intensity_mps;
        if sigma <= 0.0 {
            return;
        }
        let tau = self.params.gust_time_constant_s;
        for i in 0..3 {
            let n = self.noise.normal();
            self.gust_ned_mps[i] = gauss_markov_step(self.gust_ned_mps[i], sigma, tau, h_s, n);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_gusts_by_default() {
        let mut w = Wind::new(WindParams {
            velocity_ned_mps: Vector3::new(3.0, -1.0, 0.0),
            ..WindParams::default()
        });
        w.advance(0.001);
        assert_eq!(w.velocity_ned_mps(), Vector3::new(3.0, -1.0, 0.0));
    }

    #[test]
    fn gusts_are_seeded_and_have_the_set_intensity() {
        let p = WindParams {
            gust_intensity_mps: 2.0,
            gust_time_constant_s: 0.5,
            seed: 42,
            ..WindParams::default()
        };
        let (mut a, mut b) = (Wind::new(p), Wind::new(p));
        let mut sum_sq = 0.0;
        let n = 200_000;
        for _ in 0..n {
            a.advance(0.01);
            b.advance(0.01);
            assert_eq!(a.velocity_ned_mps(), b.velocity_ned_mps());
            sum_sq += a.velocity_ned_mps().x.powi(2);
        }
        // 2000 s over a 0.5 s correlation time: ~2000 independent samples, σ² within ~10 %.
        let var = sum_sq / n as f64;
        assert!((3.4..4.6).contains(&var), "variance {var}");
        let c = Wind::new(WindParams { seed: 43, ..p });
        let mut c = c;
        c.advance(0.01);
        let mut a2 = Wind::new(p);
        a2.advance(0.01);
        assert_ne!(c.velocity_ned_mps(), a2.velocity_ned_mps());
    }
}
