//! The earth's magnetic field at a place: the International Geomagnetic Reference Field
//! (IGRF-13, epoch 2020.0) to degree and order 6, on a spherical earth at the reference radius
//! (geodetic latitude taken as geocentric: under 0.2° of error at mid-latitudes). What the
//! magnetometer model reads at home when the vehicle file gives no field of its own, and what
//! the autopilot's estimator looks up at its origin, as PX4's EKF2 looks up the World Magnetic
//! Model there. The terms beyond degree 6 (a few hundred nT, mostly crustal) are left out: the
//! declination is within a degree or two of the full model's at most places.
//!
//! The field is `−∇V` of the potential `V = a Σₙ (a/r)ⁿ⁺¹ Σₘ (gₙᵐ cos mφ + hₙᵐ sin mφ) Pₙᵐ(cos θ)`
//! (Schmidt semi-normalised Pₙᵐ, θ the colatitude, φ the east longitude), which at `r = a` gives
//! north `X = Σ (g cos + h sin) dPₙᵐ/dθ`, east `Y = Σ m (g sin − h cos) Pₙᵐ / sin θ`, down
//! `Z = −Σ (n + 1)(g cos + h sin) Pₙᵐ`.

/// Highest degree of the model.
const N: usize = 6;

/// IGRF-13's main-field coefficients for 2020.0, nT: `(n, m, gₙᵐ, hₙᵐ)`.
const COEFFS: [(usize, usize, f64, f64); 27] = [
    (1, 0, -29404.8, 0.0),
    (1, 1, -1450.9, 4652.5),
    (2, 0, -2499.6, 0.0),
    (2, 1, 2982.0, -2991.6),
    (2, 2, 1677.0, -734.6),
    (3, 0, 1363.2, 0.0),
    (3, 1, -2381.2, -82.1),
    (3, 2, 1236.2, 241.9),
    (3, 3, 525.7, -543.4),
    (4, 0, 903.0, 0.0),
    (4, 1, 809.5, 281.9),
    (4, 2, 86.3, -158.4),
    (4, 3, -309.4, 199.7),
    (4, 4, 48.0, -349.7),
    (5, 0, -234.3, 0.0),
    (5, 1, 363.2, 47.7),
    (5, 2, 187.8, 208.3),
    (5, 3, -140.7, -121.2),
    (5, 4, -151.2, 32.3),
    (5, 5, 13.5, 98.9),
    (6, 0, 66.0, 0.0),
    (6, 1, 65.5, -19.1),
    (6, 2, 72.9, 25.1),
    (6, 3, -121.5, 52.8),
    (6, 4, -36.2, -64.5),
    (6, 5, 13.5, 8.9),
    (6, 6, -64.7, 68.1),
];

/// Schmidt semi-normalised Pₙᵐ(cos θ) and dPₙᵐ/dθ for n, m ≤ [`N`].
fn legendre(theta: f64) -> ([[f64; N + 1]; N + 1], [[f64; N + 1]; N + 1]) {
    let (s, c) = theta.sin_cos();
    let mut p = [[0.0; N + 1]; N + 1];
    let mut dp = [[0.0; N + 1]; N + 1];
    p[0][0] = 1.0;
    for n in 1..=N {
        // The sectoral term from the one before it (Schmidt's factor is 1 for n = 1).
        let k = if n == 1 {
            1.0
        } else {
            ((2 * n - 1) as f64 / (2 * n) as f64).sqrt()
        };
        p[n][n] = k * s * p[n - 1][n - 1];
        dp[n][n] = k * (c * p[n - 1][n - 1] + s * dp[n - 1][n - 1]);
        for m in 0..n {
            let (nf, mf) = (n as f64, m as f64);
            let a = (2.0 * nf - 1.0) / (nf * nf - mf * mf).sqrt();
            let b = (((nf - 1.0).powi(2) - mf * mf) / (nf * nf - mf * mf)).sqrt();
            let (p2, dp2) = if n >= 2 {
                (p[n - 2][m], dp[n - 2][m])
            } else {
                (0.0, 0.0)
            };
            p[n][m] = a * c * p[n - 1][m] - b * p2;
            dp[n][m] = a * (c * dp[n - 1][m] - s * p[n - 1][m]) - b * dp2;
        }
    }
    (p, dp)
}

/// The field at latitude `lat_deg`, east longitude `lon_deg` on the ground, NED, gauss.
#[must_use]
pub fn field_ned_gauss(lat_deg: f64, lon_deg: f64) -> [f64; 3] {
    // Off the poles (sin θ in a denominator): within 0.01° of them, at 89.99°.
    let lat = lat_deg.clamp(-89.99, 89.99);
    let theta = (90.0 - lat).to_radians();
    let phi = lon_deg.to_radians();
    let (p, dp) = legendre(theta);
    let (mut x, mut y, mut z) = (0.0, 0.0, 0.0);
    for (n, m, g, h) in COEFFS {
        let (sm, cm) = (m as f64 * phi).sin_cos();
        let along = g * cm + h * sm;
        x += along * dp[n][m];
        y += m as f64 * (g * sm - h * cm) * p[n][m] / theta.sin();
        z -= (n + 1) as f64 * along * p[n][m];
    }
    // nT → gauss.
    [x * 1e-5, y * 1e-5, z * 1e-5]
}

/// Declination (east of true north), inclination (below the horizontal), both degrees, and
/// strength (gauss) of a field.
#[must_use]
pub fn declination_inclination_strength(f: &[f64; 3]) -> (f64, f64, f64) {
    let h = f[0].hypot(f[1]);
    (
        f[1].atan2(f[0]).to_degrees(),
        f[2].atan2(h).to_degrees(),
        (h * h + f[2] * f[2]).sqrt(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schmidt_functions_are_the_closed_forms() {
        let t: f64 = 0.7;
        let (s, c) = t.sin_cos();
        let (p, dp) = legendre(t);
        assert!((p[1][0] - c).abs() < 1e-12 && (p[1][1] - s).abs() < 1e-12);
        assert!((p[2][0] - (3.0 * c * c - 1.0) / 2.0).abs() < 1e-12);
        assert!((p[2][1] - 3f64.sqrt() * s * c).abs() < 1e-12);
        assert!((p[2][2] - 3f64.sqrt() / 2.0 * s * s).abs() < 1e-12);
        assert!((p[3][0] - (5.0 * c.powi(3) - 3.0 * c) / 2.0).abs() < 1e-12);
        // The derivatives against a central difference.
        let e = 1e-6;
        let (pa, _) = legendre(t + e);
        let (pb, _) = legendre(t - e);
        for n in 0..=N {
            for m in 0..=n {
                let fd = (pa[n][m] - pb[n][m]) / (2.0 * e);
                assert!(
                    (dp[n][m] - fd).abs() < 1e-6,
                    "dP{n}{m}: {} vs {fd}",
                    dp[n][m]
                );
            }
        }
    }

    #[test]
    fn the_field_is_the_reference_fields_at_known_places() {
        // The full IGRF/WMM for 2020 gives (declination °, inclination °, strength G), rounded:
        // Zurich 47.40 N 8.55 E: +2.9, 63.3, 0.480; Boulder 40.0 N 105.3 W: +8.2, 65.9, 0.521;
        // Sydney 33.9 S 151.2 E: +12.8, −64.5, 0.573. Degree 6 holds them within 2.5° and 5 %
        // (near the magnetic equator, where the inclination is steep in latitude, its
        // truncation costs more: Singapore's −17° reads −13°).
        for (lat, lon, d, i, f) in [
            (47.40, 8.55, 2.9, 63.3, 0.480),
            (40.0, -105.3, 8.2, 65.9, 0.521),
            (-33.9, 151.2, 12.8, -64.5, 0.573),
        ] {
            let (dm, im, fm) = declination_inclination_strength(&field_ned_gauss(lat, lon));
            println!("{lat} {lon}: {dm:.2} {im:.2} {fm:.4}");
            assert!(
                (dm - d).abs() < 2.5 && (im - i).abs() < 2.5 && (fm / f - 1.0).abs() < 0.05,
                "{lat} {lon}: {dm:.1} {im:.1} {fm:.3} vs {d} {i} {f}"
            );
        }
    }
}
