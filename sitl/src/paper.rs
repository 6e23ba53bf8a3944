//! The paper's conventions, and their conversion to ours, in one place.
//!
//! The paper (sections 3-4) writes its equations z-up: eq. (3) and (7),
//! `m (ξ̈ + g i_z) = T` with `i_z = [0 0 1]ᵀ`, put gravity along −z. It never names its body
//! axes. We read them as **x forward, y left, z up** (FLU): the right-handed frame that goes
//! with a z-up world, and the only one in which Table 1's printed products of inertia come out
//! with the signs it prints while the payloads sit on the wings (see `sitl/vehicles/paper.toml`).
//! Our frames are NED (world) and FRD (body). FLU → FRD is a half turn about x:
//! `(x, y, z) → (x, −y, −z)`, so for a tensor `I_frd = D I_flu D` with `D = diag(1, −1, −1)`:
//! the diagonal and `I_yz` keep their values, `I_xy` and `I_xz` change sign.
//!
//! Roll is the same in both frames (about x, positive right wing down); pitch and yaw change
//! sign (FLU: positive pitch is nose down, positive yaw nose left).
//!
//! Misprints in the paper that this crate does *not* copy (each is derived instead):
//! - eq. (6) reads `J η̇ + C η̇ = τ η̈`; it is `J η̈ + C η̇ = τ` (eq. 9 likewise drops the
//!   dots: `C_v(η, η) η`), and since J = Wᵀ I W is the Jacobian for Euler *rates*, the
//!   generalised force is `Wᵀ τ` with τ the body-axis torque, not τ itself;
//! - eq. (11) gives the kinetic and potential energy with `m_UAV`; the dynamics use the total
//!   mass `m_t` of eq. (8), as eq. (7) does;
//! - eq. (10) and (16) insert the printed products of inertia with a plus sign as tensor
//!   elements; a tensor's off-diagonal elements are the negatives of the products
//!   `∫ x_i x_j dm` (the `tabulated` mass model offers both readings, see
//!   [`ProductsSign`]);
//! - eq. (19), the Coriolis matrix, does not follow from the Lagrangian of eq. (13): even for a
//!   diagonal tensor, row 1 of `C_v η̇` lacks `θ̇² (I_yy − I_zz) sin 2φ / 2` and row 3 differs by
//!   `2 ψ̇ (φ̇ − θ̇)(I_yy − I_zz) sin φ cos φ cos² θ`; for a full tensor it also has terms in
//!   `I_yz − I_zy`, which vanish for any tensor. We derive `C_v` from Christoffel symbols
//!   (see [`crate::dynamics::coriolis_matrix`]); eq. (16), `J_v`, is right once the sign of
//!   the products is;
//! - eq. (20) gives the total thrust as `T = l_m k Σ ω²`; with its own torques
//!   (`τ_φ = sin(π/4) l_m k (…)`, the moment of a per-rotor thrust `k ω²` at arm `l_m`) the
//!   total thrust is `T = k Σ ω²` (l_m would also make T a torque). The text also calls
//!   eq. (20) "equation (18)".

use nalgebra::{Matrix3, Vector3};

/// The half turn about x that takes the paper's FLU body axes to FRD (its own inverse).
#[must_use]
pub fn flu_to_frd(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// A tensor given in the paper's FLU body axes, expressed in FRD axes: `D I D`.
#[must_use]
pub fn tensor_flu_to_frd(i: &Matrix3<f64>) -> Matrix3<f64> {
    let d = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    d * i * d
}

/// How the off-diagonal entries of a table written "as in Table 1" enter the tensor.
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProductsSign {
    /// The entries are products of inertia `∫ x_i x_j dm`; the tensor's off-diagonal elements
    /// are their negatives (physically right).
    Physical,
    /// The entries are used as tensor elements with a plus sign, as the paper's eq. (10) does.
    Paper,
}

/// A matrix written as in Table 1 (moments on the diagonal, products off it, paper FLU axes)
/// turned into the FRD inertia tensor.
#[must_use]
pub fn table_to_tensor_frd(table: &Matrix3<f64>, sign: ProductsSign) -> Matrix3<f64> {
    let mut tensor_flu = *table;
    if sign == ProductsSign::Physical {
        for r in 0..3 {
            for c in 0..3 {
                if r != c {
                    tensor_flu[(r, c)] = -table[(r, c)];
                }
            }
        }
    }
    tensor_flu_to_frd(&tensor_flu)
}

/// The inverse of [`table_to_tensor_frd`] with [`ProductsSign::Physical`]: an FRD tensor
/// written the way Table 1 prints it (for comparing with the paper).
#[must_use]
pub fn tensor_frd_to_table(tensor_frd: &Matrix3<f64>) -> Matrix3<f64> {
    let mut t = tensor_flu_to_frd(tensor_frd);
    for r in 0..3 {
        for c in 0..3 {
            if r != c {
                t[(r, c)] = -t[(r, c)];
            }
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn table_round_trip_and_signs() {
        let table = Matrix3::new(
            9.378, 0.1684, 0.0429, 0.1684, 1.3254, 0.0872, 0.0429, 0.0872, 10.6626,
        );
        let t = table_to_tensor_frd(&table, ProductsSign::Physical);
        // FLU tensor off-diagonals are -products; FLU->FRD flips xy and xz again.
        assert_relative_eq!(t[(0, 1)], 0.1684);
        assert_relative_eq!(t[(0, 2)], 0.0429);
        assert_relative_eq!(t[(1, 2)], -0.0872);
        assert_relative_eq!(tensor_frd_to_table(&t), table);
        let p = table_to_tensor_frd(&table, ProductsSign::Paper);
        assert_relative_eq!(p[(1, 2)], 0.0872);
    }

    #[test]
    fn point_mass_products_survive_the_frame_change() {
        // A point mass at r (FLU): its Table-1 style products are m x_i x_j in FLU, whichever
        // frame the tensor was built in.
        let r_flu = Vector3::new(0.1, 0.7, 0.06);
        let r_frd = flu_to_frd(&r_flu);
        let m = 2.0;
        let tensor_frd = crate::mass::parallel_axis(m, &r_frd);
        let table = tensor_frd_to_table(&tensor_frd);
        assert_relative_eq!(table[(0, 1)], m * r_flu.x * r_flu.y, epsilon = 1e-15);
        assert_relative_eq!(table[(1, 2)], m * r_flu.y * r_flu.z, epsilon = 1e-15);
    }
}
