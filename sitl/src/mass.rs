//! Mass properties: total mass, centre of gravity and inertia tensor of the airframe plus the
//! payload stations that are still attached.
//!
//! Conventions (all FRD body axes):
//! - positions are relative to the airframe **reference point**, a fixed point of the airframe
//!   (for the paper's vehicle: the CG with both payloads attached);
//! - an inertia tensor is the real tensor, `I = ∫ (|r|² E − r rᵀ) dm`: its off-diagonal
//!   elements are the *negatives* of the products of inertia `∫ x_i x_j dm`;
//! - "about the reference point" and "about the CG" are always said in the name.
//!
//! Mass properties are recomputed as one value whenever the set of attached stations changes
//! (see [`MassModel::properties`]); nothing is updated piecemeal.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// A set of payload stations, as a bit mask (station `i` is bit `i`).
#[derive(Copy, Clone, PartialEq, Eq, Hash, Debug, Default)]
pub struct StationSet(u16);

/// Most stations a vehicle may have (every subset is precomputed at load time).
pub const MAX_STATIONS: usize = 8;

impl StationSet {
    /// No station.
    pub const EMPTY: StationSet = StationSet(0);

    /// The first `n` stations.
    #[must_use]
    pub fn first(n: usize) -> StationSet {
        let n = n.min(MAX_STATIONS);
        StationSet(((1u32 << n) - 1) as u16)
    }

    /// The set from its bit mask.
    #[must_use]
    pub fn from_bits(bits: u16) -> StationSet {
        StationSet(bits)
    }

    /// The bit mask.
    #[must_use]
    pub fn bits(self) -> u16 {
        self.0
    }

    #[must_use]
    pub fn contains(self, station: usize) -> bool {
        station < 16 && self.0 & (1 << station) != 0
    }

    #[must_use]
    pub fn with(self, station: usize) -> StationSet {
        StationSet(self.0 | (1 << station))
    }

    #[must_use]
    pub fn without(self, station: usize) -> StationSet {
        StationSet(self.0 & !(1 << station))
    }

    #[must_use]
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    #[must_use]
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Station indices in the set, ascending.
    pub fn iter(self) -> impl Iterator<Item = usize> {
        (0..16).filter(move |i| self.contains(*i))
    }
}

/// A rigid body given by its mass, its CG and its inertia about that CG.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RigidBody {
    pub mass_kg: f64,
    /// CG, FRD, relative to the reference point.
    pub cg_m: Vector3<f64>,
    /// Inertia tensor about the body's own CG, FRD axes.
    pub inertia_cg_kgm2: Matrix3<f64>,
}

impl RigidBody {
    /// Inertia about `point_m` (FRD, relative to the reference point): parallel-axis theorem.
    #[must_use]
    pub fn inertia_about(&self, point_m: &Vector3<f64>) -> Matrix3<f64> {
        self.inertia_cg_kgm2 + parallel_axis(self.mass_kg, &(self.cg_m - point_m))
    }
}

/// `m (|d|² E − d dᵀ)`: the inertia of a point mass `m` at offset `d` from the axis point.
#[must_use]
pub fn parallel_axis(mass_kg: f64, offset_m: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * offset_m.norm_squared() - offset_m * offset_m.transpose()) * mass_kg
}

/// Mass properties of one configuration of the vehicle.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MassProperties {
    pub mass_kg: f64,
    /// CG, FRD, relative to the reference point.
    pub cg_m: Vector3<f64>,
    /// Inertia about the reference point, FRD axes.
    pub inertia_ref_kgm2: Matrix3<f64>,
    /// Inertia about the CG, FRD axes.
    pub inertia_cg_kgm2: Matrix3<f64>,
}

impl MassProperties {
    /// Combines rigid bodies: total mass, CG, inertia about the reference point (sum of each
    /// body's inertia about it) and about the total CG (parallel-axis theorem back from the
    /// reference point).
    #[must_use]
    pub fn combine<'a>(bodies: impl IntoIterator<Item = &'a RigidBody>) -> MassProperties {
        let mut mass_kg = 0.0;
        let mut moment = Vector3::zeros();
        let mut inertia_ref = Matrix3::zeros();
        for b in bodies {
            mass_kg += b.mass_kg;
            moment += b.cg_m * b.mass_kg;
            inertia_ref += b.inertia_about(&Vector3::zeros());
        }
        let cg_m = if mass_kg > 0.0 {
            moment / mass_kg
        } else {
            Vector3::zeros()
        };
        MassProperties {
            mass_kg,
            cg_m,
            inertia_ref_kgm2: inertia_ref,
            inertia_cg_kgm2: inertia_ref - parallel_axis(mass_kg, &cg_m),
        }
    }
}

/// Why an inertia tensor is not physical.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InertiaError {
    #[error("has a non-finite element")]
    NotFinite,
    #[error("is not symmetric (element ({row},{col}) differs from ({col},{row}) by {diff:.3e})")]
    NotSymmetric { row: usize, col: usize, diff: f64 },
    #[error("is not positive definite (principal moments {principal:?})")]
    NotPositiveDefinite { principal: [f64; 3] },
    #[error(
        "violates the triangle inequality of principal moments (I1 + I2 >= I3; principal moments {principal:?})"
    )]
    TriangleInequality { principal: [f64; 3] },
}

/// Principal moments, ascending. The tensor must be symmetric.
#[must_use]
pub fn principal_moments(inertia: &Matrix3<f64>) -> [f64; 3] {
    let eig = SymmetricEigen::new(*inertia);
    let mut p = [eig.eigenvalues[0], eig.eigenvalues[1], eig.eigenvalues[2]];
    p.sort_by(f64::total_cmp);
    p
}

/// Checks that `inertia` can be a rigid body's tensor: finite, symmetric, positive definite
/// (positive semi-definite with `allow_point_mass`, for a body given as a point mass) and
/// satisfying the triangle inequalities of its principal moments. Returns the principal moments.
pub fn check_inertia(
    inertia: &Matrix3<f64>,
    allow_point_mass: bool,
) -> Result<[f64; 3], InertiaError> {
    if inertia.iter().any(|v| !v.is_finite()) {
        return Err(InertiaError::NotFinite);
    }
    let scale = inertia.amax().max(f64::MIN_POSITIVE);
    for row in 0..3 {
        for col in row + 1..3 {
            let diff = (inertia[(row, col)] - inertia[(col, row)]).abs();
            if diff > 1e-9 * scale {
                return Err(InertiaError::NotSymmetric { row, col, diff });
            }
        }
    }
    let p = principal_moments(inertia);
    let tol = 1e-9 * scale;
    let definite = if allow_point_mass {
        p[0] >= -tol
    } else {
        p[0] > tol
    };
    if !definite {
        return Err(InertiaError::NotPositiveDefinite { principal: p });
    }
    // p is ascending, so p[0] + p[1] >= p[2] is the only inequality that can fail.
    if p[0] + p[1] < p[2] - tol {
        return Err(InertiaError::TriangleInequality { principal: p });
    }
    Ok(p)
}

/// How the vehicle's mass properties are given.
#[derive(Clone, Debug, PartialEq)]
pub enum MassModel {
    /// Airframe plus payload stations, combined by the parallel-axis theorem.
    Stations {
        airframe: RigidBody,
        stations: Vec<RigidBody>,
    },
    /// One (mass, inertia) per set of attached stations, written out as in the paper's Table 1.
    /// The CG is the reference point in every configuration and the tensor is taken about it.
    Tabulated {
        /// `(attached stations, mass, inertia about the reference point)`.
        configurations: Vec<(StationSet, f64, Matrix3<f64>)>,
    },
}

impl MassModel {
    /// Mass properties with the stations in `attached` on board, or `None` if a tabulated
    /// model does not list that configuration.
    #[must_use]
    pub fn properties(&self, attached: StationSet) -> Option<MassProperties> {
        match self {
            MassModel::Stations { airframe, stations } => Some(MassProperties::combine(
                std::iter::once(airframe).chain(
                    stations
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| attached.contains(*i))
                        .map(|(_, s)| s),
                ),
            )),
            MassModel::Tabulated { configurations } => configurations
                .iter()
                .find(|(set, _, _)| *set == attached)
                .map(|&(_, mass_kg, inertia)| MassProperties {
                    mass_kg,
                    cg_m: Vector3::zeros(),
                    inertia_ref_kgm2: inertia,
                    inertia_cg_kgm2: inertia,
                }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn point(mass_kg: f64, x: f64, y: f64, z: f64) -> RigidBody {
        RigidBody {
            mass_kg,
            cg_m: Vector3::new(x, y, z),
            inertia_cg_kgm2: Matrix3::zeros(),
        }
    }

    #[test]
    fn station_set_operations() {
        let s = StationSet::first(2);
        assert_eq!(s.bits(), 0b11);
        assert_eq!(s.without(0).iter().collect::<Vec<_>>(), vec![1]);
        assert!(s.without(0).without(1).is_empty());
        assert_eq!(StationSet::EMPTY.with(3).len(), 1);
    }

    #[test]
    fn two_point_masses_dumbbell() {
        // Two 1 kg points at y = ±1: Ixx = Izz = 2 about the middle, Iyy = 0.
        let props =
            MassProperties::combine(&[point(1.0, 0.0, 1.0, 0.0), point(1.0, 0.0, -1.0, 0.0)]);
        assert_relative_eq!(props.cg_m, Vector3::zeros());
        assert_relative_eq!(
            props.inertia_cg_kgm2,
            Matrix3::from_diagonal(&Vector3::new(2.0, 0.0, 2.0))
        );
    }

    #[test]
    fn inertia_about_cg_is_independent_of_reference_point() {
        // The same bodies described from two reference points give the same tensor about the CG.
        let bodies = [point(3.0, 0.2, -0.1, 0.4), point(1.5, -0.5, 0.7, 0.1)];
        let a = MassProperties::combine(&bodies);
        let shift = Vector3::new(1.0, -2.0, 0.5);
        let moved: Vec<_> = bodies
            .iter()
            .map(|b| RigidBody {
                cg_m: b.cg_m + shift,
                ..*b
            })
            .collect();
        let b = MassProperties::combine(&moved);
        assert_relative_eq!(a.inertia_cg_kgm2, b.inertia_cg_kgm2, epsilon = 1e-12);
        assert_relative_eq!(a.cg_m + shift, b.cg_m, epsilon = 1e-12);
        // Products of inertia: the tensor's off-diagonal is -sum(m x y).
        let pxy: f64 = bodies.iter().map(|b| b.mass_kg * b.cg_m.x * b.cg_m.y).sum();
        assert_relative_eq!(a.inertia_ref_kgm2[(0, 1)], -pxy, epsilon = 1e-12);
    }

    #[test]
    fn rejects_non_physical_tensors() {
        let ok = Matrix3::new(2.0, 0.1, 0.0, 0.1, 3.0, 0.0, 0.0, 0.0, 4.0);
        assert!(check_inertia(&ok, false).is_ok());
        let mut asym = ok;
        asym[(0, 1)] = 0.2;
        assert!(matches!(
            check_inertia(&asym, false),
            Err(InertiaError::NotSymmetric { row: 0, col: 1, .. })
        ));
        let neg = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        assert!(matches!(
            check_inertia(&neg, false),
            Err(InertiaError::NotPositiveDefinite { .. })
        ));
        let tri = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0));
        assert!(matches!(
            check_inertia(&tri, false),
            Err(InertiaError::TriangleInequality { .. })
        ));
        let mut nan = ok;
        nan[(2, 2)] = f64::NAN;
        assert_eq!(check_inertia(&nan, false), Err(InertiaError::NotFinite));
        // A point mass is allowed only where asked for.
        assert!(check_inertia(&Matrix3::zeros(), true).is_ok());
        assert!(check_inertia(&Matrix3::zeros(), false).is_err());
        // A thin rod (I1 + I2 = I3 exactly) is on the boundary and allowed.
        let rod = Matrix3::from_diagonal(&Vector3::new(0.0, 1.0, 1.0));
        assert!(check_inertia(&rod, true).is_ok());
    }

    #[test]
    fn tabulated_model_looks_up_configuration() {
        let m = MassModel::Tabulated {
            configurations: vec![(StationSet::first(1), 3.0, Matrix3::identity())],
        };
        assert_eq!(
            m.properties(StationSet::first(1)).map(|p| p.mass_kg),
            Some(3.0)
        );
        assert!(m.properties(StationSet::EMPTY).is_none());
    }
}
