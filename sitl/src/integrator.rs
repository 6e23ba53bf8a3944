//! Fixed-step classical Runge-Kutta (RK4) over any state with component-wise `+` and `× f64`
//! (the typed states of [`crate::rigid`], or a nalgebra vector).

use std::ops::{Add, Mul};

/// One RK4 step of `ẋ = f(x)` from `x` over `h` seconds.
#[must_use]
pub fn rk4<S>(x: &S, h: f64, mut f: impl FnMut(&S) -> S) -> S
where
    S: Copy + Add<Output = S> + Mul<f64, Output = S>,
{
    let x = *x;
    let k1 = f(&x);
    let k2 = f(&(x + k1 * (0.5 * h)));
    let k3 = f(&(x + k2 * (0.5 * h)));
    let k4 = f(&(x + k3 * h));
    x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn fourth_order_on_harmonic_oscillator() {
        // x'' = -x from (1, 0): error after 1 s falls by ~16x when h halves.
        let run = |h: f64| {
            let mut x = Vector2::new(1.0, 0.0);
            let n = (1.0 / h).round() as usize;
            for _ in 0..n {
                x = rk4(&x, h, |s| Vector2::new(s[1], -s[0]));
            }
            (x[0] - 1f64.cos()).abs()
        };
        let ratio = run(0.02) / run(0.01);
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn exact_for_quadratic_motion() {
        // Constant acceleration is integrated exactly.
        let mut x = Vector2::new(0.0, 0.0);
        for _ in 0..1000 {
            x = rk4(&x, 0.001, |s| Vector2::new(s[1], 9.81));
        }
        assert!((x[0] - 0.5 * 9.81).abs() < 1e-12);
    }
}
