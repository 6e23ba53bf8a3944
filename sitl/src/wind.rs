//! Wind: a constant wind, optional Gauss-Markov gusts, Dryden turbulence (MIL-F-8785C) and a
//! discrete "1 − cosine" gust, all seeded (the same seed gives the same wind, bit for bit).
//!
//! - **Gusts** (`gust_intensity_mps`): each NED axis a first-order Gauss-Markov process,
//!   discretised exactly over the step `h`: `g_{k+1} = a g_k + σ √(1 − a²) n_k`,
//!   `a = exp(−h / T)`.
//! - **Dryden turbulence** (`turbulence_w20_mps`, the wind speed 20 ft up: light 15 kt,
//!   moderate 30 kt, severe 45 kt). MIL-F-8785C's low-altitude model (below 1000 ft), with the
//!   altitude h in feet (at least 10 ft):
//!   `σ_w = 0.1 W20`, `σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4`,
//!   `L_w = h`, `L_u = L_v = h / (0.177 + 0.000823 h)^1.2`.
//!   The spectra `Φ_u = σ_u² (2 L_u/π) / (1 + (L_u Ω)²)` and
//!   `Φ_v = σ_v² (L_v/π) (1 + 3 (L_v Ω)²) / (1 + (L_v Ω)²)²` (and `w` as `v`) are frozen into
//!   time at the speed `V` the air passes the vehicle (its airspeed, at least
//!   [`MIN_TURBULENCE_SPEED_MPS`]: a hovering vehicle still has the mean wind blow through):
//!   `u` is a Gauss-Markov process of time constant `L_u/V` (its correlation is `e^{−ξ/L}`
//!   exactly); `v` and `w` are white noise through `(1 + √3 (L/V) s) / (1 + (L/V) s)²`, whose
//!   output variance is `S₀ V / L` for a white input of intensity `S₀`, so `S₀ = σ² L / V`.
//!   `u` lies along the mean wind's horizontal direction (north if there is none), `v` across
//!   it, `w` down.
//! - **Discrete gust** (MIL-F-8785C's): `v = (V_m / 2)(1 − cos(π x / d_m))` over the distance
//!   `x` the air travels from `start_s` (at the mean wind's speed, at least
//!   [`MIN_TURBULENCE_SPEED_MPS`]), `V_m` after `d_m`.

use nalgebra::Vector3;

use crate::noise::{Gaussian, gauss_markov_step};

/// The least speed turbulence is frozen in at, m/s.
pub const MIN_TURBULENCE_SPEED_MPS: f64 = 1.0;
/// MIL-F-8785C's W20 for light, moderate and severe turbulence (15, 30, 45 kt), m/s.
pub const W20_LIGHT_MPS: f64 = 7.716;
pub const W20_MODERATE_MPS: f64 = 15.433;
pub const W20_SEVERE_MPS: f64 = 23.149;
const FT: f64 = 0.3048;

/// A discrete gust.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DiscreteGust {
    /// When it starts, s of sim time.
    pub start_s: f64,
    /// Its full velocity `V_m`, NED m/s.
    pub amplitude_ned_mps: Vector3<f64>,
    /// The distance `d_m` over which it builds up, m.
    pub length_m: f64,
}

/// Wind model parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct WindParams {
    pub velocity_ned_mps: Vector3<f64>,
    pub gust_intensity_mps: f64,
    pub gust_time_constant_s: f64,
    /// Dryden turbulence: the wind speed at 20 ft, m/s (0: none).
    pub turbulence_w20_mps: f64,
    pub discrete_gust: Option<DiscreteGust>,
    pub seed: u64,
}

impl Default for WindParams {
    fn default() -> Self {
        WindParams {
            velocity_ned_mps: Vector3::zeros(),
            gust_intensity_mps: 0.0,
            gust_time_constant_s: 2.0,
            turbulence_w20_mps: 0.0,
            discrete_gust: None,
            seed: 1,
        }
    }
}

/// The Dryden model's figures at an altitude.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DrydenScales {
    pub sigma_u_mps: f64,
    pub sigma_w_mps: f64,
    pub length_u_m: f64,
    pub length_w_m: f64,
}

impl DrydenScales {
    /// MIL-F-8785C's low-altitude intensities and scale lengths at `alt_m` above ground.
    #[must_use]
    pub fn at(w20_mps: f64, alt_m: f64) -> DrydenScales {
        let h_ft = (alt_m / FT).clamp(10.0, 1000.0);
        let k = 0.177 + 0.000_823 * h_ft;
        let sigma_w = 0.1 * w20_mps;
        DrydenScales {
            sigma_u_mps: sigma_w / k.powf(0.4),
            sigma_w_mps: sigma_w,
            length_u_m: h_ft / k.powf(1.2) * FT,
            length_w_m: h_ft * FT,
        }
    }
}

/// One lateral or vertical Dryden component: white noise through
/// `(1 + √3 b s) / (1 + b s)²`, `b = L / V`.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
struct SecondOrder {
    x: f64,
    x_dot: f64,
}

impl SecondOrder {
    fn step(&mut self, sigma: f64, length_m: f64, speed_mps: f64, h: f64, n: f64) -> f64 {
        let b = length_m / speed_mps;
        // White noise of intensity S₀ = σ² b, sampled over h.
        let eta = sigma * (b / h).sqrt() * n;
        // b² x'' + 2 b x' + x = η, semi-implicit Euler (h ≪ b).
        self.x_dot += h * (eta - self.x - 2.0 * b * self.x_dot) / (b * b);
        self.x += h * self.x_dot;
        self.x + 3f64.sqrt() * b * self.x_dot
    }
}

/// The wind state.
#[derive(Clone, Debug)]
pub struct Wind {
    params: WindParams,
    gust_ned_mps: Vector3<f64>,
    /// Dryden u (along the mean wind), and v, w.
    turb_u_mps: f64,
    turb_v: SecondOrder,
    turb_w: SecondOrder,
    turbulence_ned_mps: Vector3<f64>,
    time_s: f64,
    noise: Gaussian,
}

impl Wind {
    #[must_use]
    pub fn new(params: WindParams) -> Wind {
        Wind {
            params,
            gust_ned_mps: Vector3::zeros(),
            turb_u_mps: 0.0,
            turb_v: SecondOrder::default(),
            turb_w: SecondOrder::default(),
            turbulence_ned_mps: Vector3::zeros(),
            time_s: 0.0,
            noise: Gaussian::new(params.seed),
        }
    }

    /// Wind velocity now (NED).
    #[must_use]
    pub fn velocity_ned_mps(&self) -> Vector3<f64> {
        self.params.velocity_ned_mps
            + self.gust_ned_mps
            + self.turbulence_ned_mps
            + self.discrete_gust_ned_mps()
    }

    /// The discrete gust now.
    fn discrete_gust_ned_mps(&self) -> Vector3<f64> {
        let Some(g) = self.params.discrete_gust else {
            return Vector3::zeros();
        };
        let speed = self
            .params
            .velocity_ned_mps
            .norm()
            .max(MIN_TURBULENCE_SPEED_MPS);
        let x = (self.time_s - g.start_s) * speed;
        if x <= 0.0 {
            Vector3::zeros()
        } else if x >= g.length_m {
            g.amplitude_ned_mps
        } else {
            g.amplitude_ned_mps * (0.5 * (1.0 - (std::f64::consts::PI * x / g.length_m).cos()))
        }
    }

    /// Advances the wind by `h_s` seconds, the vehicle `alt_m` above the ground with an
    /// airspeed `airspeed_mps` (for the turbulence's scales).
    pub fn advance(&mut self, h_s: f64, alt_m: f64, airspeed_mps: f64) {
        self.time_s += h_s;
        let sigma = self.params.gust_intensity_mps;
        if sigma > 0.0 {
            let tau = self.params.gust_time_constant_s;
            for i in 0..3 {
                let n = self.noise.normal();
                self.gust_ned_mps[i] = gauss_markov_step(self.gust_ned_mps[i], sigma, tau, h_s, n);
            }
        }
        if self.params.turbulence_w20_mps > 0.0 {
            self.advance_turbulence(h_s, alt_m, airspeed_mps);
        }
    }

    fn advance_turbulence(&mut self, h: f64, alt_m: f64, airspeed_mps: f64) {
        let s = DrydenScales::at(self.params.turbulence_w20_mps, alt_m);
        let speed = airspeed_mps.max(MIN_TURBULENCE_SPEED_MPS);
        let n = self.noise.normal3();
        self.turb_u_mps =
            gauss_markov_step(self.turb_u_mps, s.sigma_u_mps, s.length_u_m / speed, h, n.x);
        let v = self.turb_v.step(s.sigma_u_mps, s.length_u_m, speed, h, n.y);
        let w = self.turb_w.step(s.sigma_w_mps, s.length_w_m, speed, h, n.z);
        let mean = self.params.velocity_ned_mps.xy();
        let along = if mean.norm() > 1e-6 {
            mean.normalize()
        } else {
            nalgebra::Vector2::new(1.0, 0.0)
        };
        self.turbulence_ned_mps = Vector3::new(
            along.x * self.turb_u_mps - along.y * v,
            along.y * self.turb_u_mps + along.x * v,
            w,
        );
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
        w.advance(0.001, 10.0, 0.0);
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
            a.advance(0.01, 10.0, 0.0);
            b.advance(0.01, 10.0, 0.0);
            assert_eq!(a.velocity_ned_mps(), b.velocity_ned_mps());
            sum_sq += a.velocity_ned_mps().x.powi(2);
        }
        // 2000 s over a 0.5 s correlation time: ~2000 independent samples, σ² within ~10 %.
        let var = sum_sq / n as f64;
        assert!((3.4..4.6).contains(&var), "variance {var}");
        let c = Wind::new(WindParams { seed: 43, ..p });
        let mut c = c;
        c.advance(0.01, 10.0, 0.0);
        let mut a2 = Wind::new(p);
        a2.advance(0.01, 10.0, 0.0);
        assert_ne!(c.velocity_ned_mps(), a2.velocity_ned_mps());
    }

    fn turbulence(seed: u64) -> Wind {
        Wind::new(WindParams {
            velocity_ned_mps: Vector3::new(0.0, 5.0, 0.0),
            turbulence_w20_mps: W20_MODERATE_MPS,
            seed,
            ..WindParams::default()
        })
    }

    #[test]
    fn dryden_scales_are_mil_f_8785c_low_altitude() {
        // At 100 ft: σ_w = 0.1 W20; the ratio and lengths by hand.
        let s = DrydenScales::at(W20_MODERATE_MPS, 100.0 * FT);
        let k: f64 = 0.177 + 0.0823;
        assert!((s.sigma_w_mps - 1.5433).abs() < 1e-3);
        assert!((s.sigma_u_mps / s.sigma_w_mps - 1.0 / k.powf(0.4)).abs() < 1e-9);
        assert!((s.length_w_m - 30.48).abs() < 1e-9);
        assert!((s.length_u_m - 100.0 / k.powf(1.2) * FT).abs() < 1e-9);
        // Below 10 ft the model holds at 10 ft.
        assert_eq!(DrydenScales::at(7.7, 0.0), DrydenScales::at(7.7, 10.0 * FT));
    }

    /// Samples of the turbulence's along-wind, across-wind and vertical components at 30 m
    /// and 10 m/s airspeed, every `h`.
    fn samples(h: f64, n: usize) -> [Vec<f64>; 3] {
        let mut w = turbulence(7);
        let mut out = [Vec::new(), Vec::new(), Vec::new()];
        for _ in 0..n {
            w.advance(h, 30.0, 10.0);
            let t = w.velocity_ned_mps() - Vector3::new(0.0, 5.0, 0.0);
            // Along the wind (east), across it (north is to its left: −v), down.
            out[0].push(t.y);
            out[1].push(-t.x);
            out[2].push(t.z);
        }
        out
    }

    fn autocorrelation(x: &[f64], lag: usize) -> f64 {
        let n = x.len() - lag;
        let var = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
        (0..n).map(|i| x[i] * x[i + lag]).sum::<f64>() / n as f64 / var
    }

    #[test]
    fn dryden_components_have_their_intensities_and_correlations() {
        let h = 0.01;
        let [u, v, w] = samples(h, 2_000_000);
        let s = DrydenScales::at(W20_MODERATE_MPS, 30.0);
        let rms = |x: &[f64]| (x.iter().map(|a| a * a).sum::<f64>() / x.len() as f64).sqrt();
        // 20 000 s over time scales of 3-19 s: some thousand independent stretches.
        for (name, x, sigma) in [
            ("u", &u, s.sigma_u_mps),
            ("v", &v, s.sigma_u_mps),
            ("w", &w, s.sigma_w_mps),
        ] {
            let r = rms(x) / sigma;
            assert!((0.92..1.08).contains(&r), "{name}: rms / σ = {r}");
        }
        // At a lag of one scale length: e⁻¹ for u; e⁻¹ (1 − ½) for v and w (Dryden's
        // correlation functions).
        let lag = |l: f64| (l / 10.0 / h).round() as usize;
        let ru = autocorrelation(&u, lag(s.length_u_m));
        let rv = autocorrelation(&v, lag(s.length_u_m));
        let rw = autocorrelation(&w, lag(s.length_w_m));
        let e = (-1.0f64).exp();
        assert!((ru - e).abs() < 0.06, "u {ru}");
        assert!((rv - 0.5 * e).abs() < 0.06, "v {rv}");
        assert!((rw - 0.5 * e).abs() < 0.06, "w {rw}");
        // The same seed, the same bits.
        let (mut a, mut b) = (turbulence(3), turbulence(3));
        for _ in 0..1000 {
            a.advance(0.001, 12.0, 3.0);
            b.advance(0.001, 12.0, 3.0);
        }
        assert_eq!(a.velocity_ned_mps(), b.velocity_ned_mps());
    }

    #[test]
    fn a_discrete_gust_is_one_minus_cosine() {
        let g = DiscreteGust {
            start_s: 2.0,
            amplitude_ned_mps: Vector3::new(0.0, 0.0, -4.0),
            length_m: 20.0,
        };
        let mut w = Wind::new(WindParams {
            velocity_ned_mps: Vector3::new(10.0, 0.0, 0.0),
            discrete_gust: Some(g),
            ..WindParams::default()
        });
        let mut at = |t_end: f64| {
            while w.time_s < t_end - 1e-9 {
                w.advance(0.001, 10.0, 0.0);
            }
            w.velocity_ned_mps()
        };
        assert_eq!(at(2.0), Vector3::new(10.0, 0.0, 0.0), "not yet");
        // Half way (10 m at 10 m/s): half the gust.
        assert!((at(3.0).z + 2.0).abs() < 1e-6);
        assert!((at(4.0).z + 4.0).abs() < 1e-6, "built up");
        assert!((at(9.0).z + 4.0).abs() < 1e-12, "and stays");
    }
}
