//! Equations of motion of the rigid body, NED world / FRD body, pure functions.
//!
//! Translation (the paper's eq. 7, z-up `m_t (ξ̈ + g i_z) = T`, turned to NED once here):
//! `m dv/dt = R (0, 0, −T)ᵀ + m g e_z + F_drag`, with `R` body→world and `e_z` pointing down.
//!
//! Rotation, two formulations of the same physics (selected per vehicle):
//! - **Newton-Euler**, unit quaternion: `q̇ = ½ q ⊗ (0, ω)`, `I ω̇ + ω × (I ω) = τ` with the full
//!   tensor `I` about the moment centre (the default);
//! - **Euler-Lagrange** in Z-Y-X Euler angles η = (φ, θ, ψ), the paper's eq. (9) and (14)
//!   done right (see [`crate::paper`] for what the print gets wrong):
//!   `J_v(η) η̈ + C_v(η, η̇) η̇ = Wᵀ τ` with `ω = W η̇` (eq. 4), `J_v = Wᵀ I W` (eq. 14) and
//!   `C_v` from the Christoffel symbols of `J_v`,
//!   `C_ij = ½ Σ_k (∂J_ij/∂η_k + ∂J_ik/∂η_j − ∂J_jk/∂η_i) η̇_k`. It is singular where
//!   `cos θ = 0`.
//!
//! Both are tested against each other, against conservation of energy and angular momentum,
//! and (diagonal tensor) against the textbook quadrotor equations and Luukkonen's C matrix.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector4};

/// Translational acceleration of the CG, NED: thrust `thrust_n` along body −z, gravity, and
/// quadratic drag `−c |v − w| (v − w)` against the air (`wind_ned_mps`).
#[must_use]
pub fn translational_accel(
    body_to_ned: &Matrix3<f64>,
    thrust_n: f64,
    vel_ned_mps: &Vector3<f64>,
    wind_ned_mps: &Vector3<f64>,
    drag_kgpm: f64,
    mass_kg: f64,
    gravity_mps2: f64,
) -> Vector3<f64> {
    let thrust_ned = body_to_ned.column(2) * -thrust_n;
    let air = vel_ned_mps - wind_ned_mps;
    let drag = air * (-drag_kgpm * air.norm());
    (thrust_ned + drag) / mass_kg + Vector3::new(0.0, 0.0, gravity_mps2)
}

/// `q̇ = ½ q ⊗ (0, ω)` for a quaternion given as (w, x, y, z).
#[must_use]
pub fn quaternion_rate(q_wxyz: &Vector4<f64>, rate_frd_rps: &Vector3<f64>) -> Vector4<f64> {
    let (w, x, y, z) = (q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]);
    let (p, q, r) = (rate_frd_rps.x, rate_frd_rps.y, rate_frd_rps.z);
    0.5 * Vector4::new(
        -x * p - y * q - z * r,
        w * p + y * r - z * q,
        w * q - x * r + z * p,
        w * r + x * q - y * p,
    )
}

/// Body→NED rotation matrix of a (w, x, y, z) quaternion, of any norm: every term is
/// quadratic in q, so dividing by |q|² is normalising (one division, no square root).
#[must_use]
pub fn quaternion_matrix(q_wxyz: &Vector4<f64>) -> Matrix3<f64> {
    let (w, x, y, z) = (q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]);
    let s = 2.0 / q_wxyz.norm_squared();
    Matrix3::new(
        1.0 - s * (y * y + z * z),
        s * (x * y - w * z),
        s * (x * z + w * y),
        s * (x * y + w * z),
        1.0 - s * (x * x + z * z),
        s * (y * z - w * x),
        s * (x * z - w * y),
        s * (y * z + w * x),
        1.0 - s * (x * x + y * y),
    )
}

/// Newton-Euler: `ω̇ = I⁻¹ (τ − ω × I ω)`.
#[must_use]
pub fn angular_accel_newton_euler(
    inertia: &Matrix3<f64>,
    inertia_inv: &Matrix3<f64>,
    rate_frd_rps: &Vector3<f64>,
    torque_frd_nm: &Vector3<f64>,
) -> Vector3<f64> {
    inertia_inv * (torque_frd_nm - rate_frd_rps.cross(&(inertia * rate_frd_rps)))
}

/// Z-Y-X Euler angles (φ, θ, ψ) → body→world rotation, the paper's eq. (1)
/// (`R = R_z(ψ) R_y(θ) R_x(φ)`; valid for NED/FRD as for the paper's z-up frames).
#[must_use]
pub fn euler_matrix(eta: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = eta.x.sin_cos();
    let (st, ct) = eta.y.sin_cos();
    let (sp, cp) = eta.z.sin_cos();
    Matrix3::new(
        ct * cp,
        st * cp * sf - sp * cf,
        st * cp * cf + sp * sf,
        ct * sp,
        st * sp * sf + cp * cf,
        st * sp * cf - cp * sf,
        -st,
        ct * sf,
        ct * cf,
    )
}

/// `W(η)` of eq. (4): body rates from Euler-angle rates, `ω = W η̇`, and its partial
/// derivatives with respect to φ and θ (it does not depend on ψ).
#[must_use]
pub fn euler_rate_matrix(eta: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let (sf, cf) = eta.x.sin_cos();
    let (st, ct) = eta.y.sin_cos();
    let w = Matrix3::new(1.0, 0.0, -st, 0.0, cf, ct * sf, 0.0, -sf, ct * cf);
    let dw_dphi = Matrix3::new(0.0, 0.0, 0.0, 0.0, -sf, ct * cf, 0.0, -cf, -ct * sf);
    let dw_dtheta = Matrix3::new(0.0, 0.0, -ct, 0.0, 0.0, -st * sf, 0.0, 0.0, -st * cf);
    (w, dw_dphi, dw_dtheta)
}

/// `J_v = Wᵀ I W` (eq. 14) and its partial derivatives `∂J/∂φ`, `∂J/∂θ`.
#[must_use]
pub fn el_inertia_matrix(
    eta: &Vector3<f64>,
    inertia: &Matrix3<f64>,
) -> (Matrix3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let (w, wf, wt) = euler_rate_matrix(eta);
    let iw = inertia * w;
    let j = w.transpose() * iw;
    let sym = |dw: Matrix3<f64>| {
        let a = dw.transpose() * iw;
        a + a.transpose()
    };
    (j, sym(wf), sym(wt))
}

/// The Coriolis matrix `C_v(η, η̇)` from the Christoffel symbols of `J_v` (not eq. 19).
#[must_use]
pub fn coriolis_matrix(
    eta: &Vector3<f64>,
    eta_dot: &Vector3<f64>,
    inertia: &Matrix3<f64>,
) -> Matrix3<f64> {
    let (_, jf, jt) = el_inertia_matrix(eta, inertia);
    let dj = [jf, jt, Matrix3::zeros()];
    let mut c = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let mut s = 0.0;
            for (k, djk) in dj.iter().enumerate() {
                s += 0.5 * (djk[(i, j)] + dj[j][(i, k)] - dj[i][(j, k)]) * eta_dot[k];
            }
            c[(i, j)] = s;
        }
    }
    c
}

/// Euler-Lagrange: `η̈ = J_v⁻¹ (Wᵀ τ − C_v η̇)`, or `None` at the gimbal-lock singularity.
///
/// `C_v η̇` is evaluated as `J̇ η̇ − ½ ∇_η (η̇ᵀ J η̇)`, the same vector as the Christoffel
/// form (a unit test checks it against [`coriolis_matrix`]) for a third of the work.
#[must_use]
pub fn euler_accel_lagrange(
    eta: &Vector3<f64>,
    eta_dot: &Vector3<f64>,
    inertia: &Matrix3<f64>,
    torque_frd_nm: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let (w, _, _) = euler_rate_matrix(eta);
    let (j, jf, jt) = el_inertia_matrix(eta, inertia);
    let j_dot = jf * eta_dot.x + jt * eta_dot.y;
    let c_eta_dot = j_dot * eta_dot
        - 0.5
            * Vector3::new(
                eta_dot.dot(&(jf * eta_dot)),
                eta_dot.dot(&(jt * eta_dot)),
                0.0,
            );
    let rhs = w.transpose() * torque_frd_nm - c_eta_dot;
    if eta.y.cos().abs() < 1e-6 {
        return None;
    }
    j.cholesky().map(|ch| ch.solve(&rhs))
}

/// Z-Y-X Euler angles of a rotation (roll, pitch, yaw).
#[must_use]
pub fn euler_of(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (r, p, y) = q.euler_angles();
    Vector3::new(r, p, y)
}

/// Unit quaternion from Z-Y-X Euler angles.
#[must_use]
pub fn quaternion_of_euler(eta: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(eta.x, eta.y, eta.z)
}

/// A unit quaternion as (w, x, y, z).
#[must_use]
pub fn wxyz(q: &UnitQuaternion<f64>) -> Vector4<f64> {
    Vector4::new(q.w, q.i, q.j, q.k)
}

/// A (w, x, y, z) vector as a unit quaternion (normalised).
#[must_use]
pub fn unit_of_wxyz(v: &Vector4<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(v[0], v[1], v[2], v[3]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn full_tensor() -> Matrix3<f64> {
        Matrix3::new(
            9.378, -0.1684, 0.0429, -0.1684, 1.3254, -0.0872, 0.0429, -0.0872, 10.6626,
        )
    }

    #[test]
    fn euler_matrix_matches_nalgebra_and_quaternion() {
        let eta = Vector3::new(0.3, -0.7, 2.1);
        let q = quaternion_of_euler(&eta);
        assert_relative_eq!(
            euler_matrix(&eta),
            *q.to_rotation_matrix().matrix(),
            epsilon = 1e-14
        );
        assert_relative_eq!(
            quaternion_matrix(&wxyz(&q)),
            euler_matrix(&eta),
            epsilon = 1e-14
        );
        assert_relative_eq!(euler_of(&q), eta, epsilon = 1e-12);
    }

    #[test]
    fn w_maps_euler_rates_to_body_rates() {
        // Finite difference of the rotation: Rᵀ Ṙ = [ω]×.
        let eta = Vector3::new(0.4, 0.5, -1.0);
        let eta_dot = Vector3::new(0.3, -0.2, 0.9);
        let h = 1e-6;
        let r0 = euler_matrix(&(eta - eta_dot * h));
        let r1 = euler_matrix(&(eta + eta_dot * h));
        let skew = euler_matrix(&eta).transpose() * (r1 - r0) / (2.0 * h);
        let omega = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]);
        assert_relative_eq!(euler_rate_matrix(&eta).0 * eta_dot, omega, epsilon = 1e-8);
    }

    #[test]
    fn coriolis_is_christoffel_consistent() {
        let eta = Vector3::new(0.3, -0.4, 0.7);
        let eta_dot = Vector3::new(0.5, -0.8, 1.1);
        let inertia = full_tensor();
        let c = coriolis_matrix(&eta, &eta_dot, &inertia);
        // J̇ − 2C is skew-symmetric (passivity), which pins C to the Christoffel form.
        let (_, jf, jt) = el_inertia_matrix(&eta, &inertia);
        let n = jf * eta_dot.x + jt * eta_dot.y - 2.0 * c;
        assert_relative_eq!(n + n.transpose(), Matrix3::zeros(), epsilon = 1e-12);
        // The fast form used in the dynamics gives the same C η̇.
        let tau = Vector3::new(0.2, -0.1, 0.3);
        let (w, _, _) = euler_rate_matrix(&eta);
        let (j, _, _) = el_inertia_matrix(&eta, &inertia);
        let a = euler_accel_lagrange(&eta, &eta_dot, &inertia, &tau).expect("regular");
        assert_relative_eq!(j * a + c * eta_dot, w.transpose() * tau, epsilon = 1e-12);
        // Partial derivatives of J by finite differences.
        let h = 1e-6;
        let dphi = Vector3::new(h, 0.0, 0.0);
        let num = (el_inertia_matrix(&(eta + dphi), &inertia).0
            - el_inertia_matrix(&(eta - dphi), &inertia).0)
            / (2.0 * h);
        assert_relative_eq!(num, jf, epsilon = 1e-8);
    }

    #[test]
    fn diagonal_tensor_reduces_to_textbook_quadrotor() {
        let (ixx, iyy, izz) = (10.4292, 1.434, 11.8074);
        let inertia = Matrix3::from_diagonal(&Vector3::new(ixx, iyy, izz));
        let inv = inertia.try_inverse().expect("invertible");
        let w = Vector3::new(0.3, -0.5, 0.8);
        let tau = Vector3::new(1.0, -2.0, 0.5);
        // Euler's equations, term by term.
        let expect = Vector3::new(
            ((iyy - izz) * w.y * w.z + tau.x) / ixx,
            ((izz - ixx) * w.z * w.x + tau.y) / iyy,
            ((ixx - iyy) * w.x * w.y + tau.z) / izz,
        );
        assert_relative_eq!(
            angular_accel_newton_euler(&inertia, &inv, &w, &tau),
            expect,
            epsilon = 1e-12
        );

        // Luukkonen (2011), "Modelling and control of quadcopter", the paper's reference for
        // C: his matrix differs from the Christoffel one by a part that vanishes in C η̇.
        let (f, t, _) = (0.4, -0.3, 0.0);
        let (df, dt, dp) = (0.6, -0.9, 1.2);
        let (sf, cf) = f64::sin_cos(f);
        let (st, ct) = f64::sin_cos(t);
        let l = Matrix3::new(
            0.0,
            (iyy - izz) * (dt * cf * sf + dp * sf * sf * ct) + (izz - iyy) * dp * cf * cf * ct
                - ixx * dp * ct,
            (izz - iyy) * dp * cf * sf * ct * ct,
            (izz - iyy) * (dt * cf * sf + dp * sf * sf * ct)
                + (iyy - izz) * dp * cf * cf * ct
                + ixx * dp * ct,
            (izz - iyy) * df * cf * sf,
            -ixx * dp * st * ct + iyy * dp * sf * sf * st * ct + izz * dp * cf * cf * st * ct,
            (iyy - izz) * dp * ct * ct * sf * cf - ixx * dt * ct,
            (izz - iyy) * (dt * cf * sf * st + df * sf * sf * ct)
                + (iyy - izz) * df * cf * cf * ct
                + ixx * dp * st * ct
                - iyy * dp * sf * sf * st * ct
                - izz * dp * cf * cf * st * ct,
            (iyy - izz) * df * cf * sf * ct * ct
                - iyy * dt * sf * sf * ct * st
                - izz * dt * cf * cf * ct * st
                + ixx * dt * ct * st,
        );
        let eta = Vector3::new(f, t, 0.9);
        let eta_dot = Vector3::new(df, dt, dp);
        let c = coriolis_matrix(&eta, &eta_dot, &inertia);
        assert_relative_eq!(c * eta_dot, l * eta_dot, epsilon = 1e-12);
    }

    #[test]
    fn lagrange_is_singular_at_gimbal_lock() {
        let eta = Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0);
        assert!(
            euler_accel_lagrange(&eta, &Vector3::zeros(), &full_tensor(), &Vector3::zeros())
                .is_none()
        );
    }

    #[test]
    fn drag_and_gravity() {
        let r = Matrix3::identity();
        let a = translational_accel(
            &r,
            0.0,
            &Vector3::new(0.0, 0.0, 10.0),
            &Vector3::zeros(),
            0.5,
            2.0,
            9.81,
        );
        // drag 0.5 * 10 * 10 = 50 N up on 2 kg.
        assert_relative_eq!(a.z, 9.81 - 25.0, epsilon = 1e-12);
        let hover = translational_accel(
            &r,
            2.0 * 9.81,
            &Vector3::zeros(),
            &Vector3::zeros(),
            0.0,
            2.0,
            9.81,
        );
        assert_relative_eq!(hover.norm(), 0.0, epsilon = 1e-14);
    }
}
