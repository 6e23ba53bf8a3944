//! Seeded noise: a standard normal generator (SplitMix64 and Box-Muller), fully determined by
//! its seed, for the wind's gusts and the sensors' errors. The same seed gives the same
//! numbers, bit for bit, on every machine.

/// SplitMix64 (Steele, Lea, Flood 2014): small, fast, and fully determined by its seed.
#[derive(Clone, Debug, PartialEq)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Standard normal samples from a seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Gaussian {
    rng: SplitMix64,
    spare: Option<f64>,
}

impl Gaussian {
    #[must_use]
    pub fn new(seed: u64) -> Gaussian {
        Gaussian {
            rng: SplitMix64(seed),
            spare: None,
        }
    }

    /// A standard normal sample (Box-Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        // u1 in (0, 1]: never ln(0).
        let u1 = 1.0 - self.rng.unit();
        let u2 = self.rng.unit();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }

    /// Three independent standard normal samples.
    pub fn normal3(&mut self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.normal(), self.normal(), self.normal())
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.rng.unit()
    }
}

/// One exact step of a first-order Gauss-Markov process of standard deviation `sigma` and
/// correlation time `tau_s` over `h_s`: `x' = a x + σ √(1 − a²) n`, `a = exp(−h/τ)`.
#[must_use]
pub fn gauss_markov_step(x: f64, sigma: f64, tau_s: f64, h_s: f64, n: f64) -> f64 {
    let a = (-h_s / tau_s).exp();
    a * x + sigma * (1.0 - a * a).sqrt() * n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_are_seeded_with_unit_variance() {
        let (mut a, mut b) = (Gaussian::new(7), Gaussian::new(7));
        let n = 100_000;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for _ in 0..n {
            let x = a.normal();
            assert_eq!(x.to_bits(), b.normal().to_bits());
            sum += x;
            sum_sq += x * x;
        }
        let mean = sum / n as f64;
        let var = sum_sq / n as f64 - mean * mean;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        assert_ne!(Gaussian::new(8).normal(), Gaussian::new(7).normal());
    }
}
