//! The geofence the vehicle keeps: the uploaded zones (mission::fence), placed about home, and
//! the distance limits (`GF_MAX_HOR_DIST`, `GF_MAX_VER_DIST`). What a breach does is the
//! failsafe arbiter's (`GF_ACTION`); this says only where the vehicle may be.

use mission::fence::{Fence, LocalFence};
use mission::geo::Geo;
use nalgebra::Vector3;

use super::config::FenceParams;

/// The uploaded fence and its zones in local NED about home.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Geofence {
    uploaded: Fence,
    /// `uploaded` about home (recomputed when either changes).
    local: LocalFence,
}

impl Geofence {
    /// A new fence (an upload, or none: a clear), placed about `home`.
    pub fn set(&mut self, fence: Fence, home: &Geo) {
        self.local = fence.local(home);
        self.uploaded = fence;
    }

    /// Home is known (or moved): the zones placed about it.
    pub fn place(&mut self, home: &Geo) {
        self.local = self.uploaded.local(home);
    }

    /// Whether `pos` (local NED) keeps the zones and `limits` (0: no limit), its distances
    /// from `home` (local NED).
    #[must_use]
    pub fn allows(&self, pos: &Vector3<f64>, home: &Vector3<f64>, limits: &FenceParams) -> bool {
        let from_home = pos - home;
        self.local.allows(pos)
            && (limits.max_hor_m <= 0.0 || from_home.xy().norm() <= limits.max_hor_m)
            && (limits.max_ver_m <= 0.0 || -from_home.z <= limits.max_ver_m)
    }

    /// The exclusion zones as polygons (north, east; a circle as the polygon about it): what
    /// a return keeps out of ([`super::navigator::avoid`]).
    #[must_use]
    pub fn exclusions(&self) -> super::navigator::avoid::Zones {
        use mission::fence::LocalZone;
        use nalgebra::Vector2;
        self.local
            .zones()
            .iter()
            .filter_map(|z| match z {
                LocalZone::Polygon {
                    inclusion: false,
                    vertices_m,
                } => Some(
                    vertices_m
                        .iter()
                        .map(|&(n, e)| Vector2::new(n, e))
                        .collect(),
                ),
                LocalZone::Circle {
                    inclusion: false,
                    center_m,
                    radius_m,
                } => Some(super::navigator::avoid::circle_polygon(
                    Vector2::new(center_m.0, center_m.1),
                    *radius_m,
                )),
                _ => None,
            })
            .collect()
    }

    /// Whether anything limits where the vehicle may be (a zone or a distance limit).
    #[must_use]
    pub fn limits_anything(&self, limits: &FenceParams) -> bool {
        !self.local.is_empty() || limits.max_hor_m > 0.0 || limits.max_ver_m > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mission::geo::DEFAULT_HOME;

    #[test]
    fn distance_limits_and_no_fence() {
        let g = Geofence::default();
        let none = FenceParams {
            max_hor_m: 0.0,
            max_ver_m: 0.0,
        };
        assert!(!g.limits_anything(&none));
        assert!(g.allows(&Vector3::new(1e4, 0.0, -1e3), &Vector3::zeros(), &none));
        let lim = FenceParams {
            max_hor_m: 50.0,
            max_ver_m: 30.0,
        };
        assert!(g.limits_anything(&lim));
        assert!(
            g.allows(&Vector3::new(30.0, 40.0, -30.0), &Vector3::zeros(), &lim),
            "on the limits"
        );
        assert!(!g.allows(&Vector3::new(30.0, 40.1, -10.0), &Vector3::zeros(), &lim));
        assert!(!g.allows(&Vector3::new(0.0, 0.0, -30.1), &Vector3::zeros(), &lim));
        let mut g = g;
        g.set(Fence::default(), &DEFAULT_HOME);
        assert!(!g.limits_anything(&none), "an empty upload limits nothing");
    }
}
