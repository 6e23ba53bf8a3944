//! The geofence as MAVLink's fence protocol carries it (MISSION_TYPE_FENCE items): inclusion
//! and exclusion polygons (`MAV_CMD_NAV_FENCE_POLYGON_VERTEX_*`, one item per vertex, param1
//! the vertex count) and circles (`MAV_CMD_NAV_FENCE_CIRCLE_*`, param1 the radius), plus the
//! return point, which is stored and not used. Decoded and checked once at upload
//! ([`Fence::from_items`]); in local NED about a home for the checks ([`Fence::local`]).
//!
//! Inside means what PX4's geofence means: inside at least one inclusion zone (if there are
//! any) and outside every exclusion zone.

use nalgebra::Vector3;

use crate::geo::Geo;
use crate::items::RawItem;

pub const CMD_FENCE_RETURN_POINT: u16 = 5000;
pub const CMD_FENCE_POLYGON_INCLUSION: u16 = 5001;
pub const CMD_FENCE_POLYGON_EXCLUSION: u16 = 5002;
pub const CMD_FENCE_CIRCLE_INCLUSION: u16 = 5003;
pub const CMD_FENCE_CIRCLE_EXCLUSION: u16 = 5004;

/// One zone, geodetic.
#[derive(Clone, Debug, PartialEq)]
pub enum Zone {
    Polygon {
        inclusion: bool,
        /// (lat, lon) in degrees, in order.
        vertices_deg: Vec<(f64, f64)>,
    },
    Circle {
        inclusion: bool,
        center_deg: (f64, f64),
        radius_m: f64,
    },
}

/// An uploaded fence (empty: none).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Fence {
    zones: Vec<Zone>,
}

/// Why a fence upload is refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FenceError {
    #[error("item {0}: command {1} is not a fence item")]
    NotAFenceItem(u16, u16),
    #[error("item {0}: latitude/longitude out of range")]
    BadPosition(u16),
    #[error("item {0}: a polygon needs 3 or more vertices, this says {1}")]
    TooFewVertices(u16, f32),
    #[error("item {0}: the polygon ends before its {1} vertices")]
    PolygonCut(u16, usize),
    #[error("item {0}: circle radius {1} m is negative or not a number")]
    BadRadius(u16, f32),
}

fn lat_lon(r: &RawItem) -> Result<(f64, f64), FenceError> {
    let (lat, lon) = (f64::from(r.x) * 1e-7, f64::from(r.y) * 1e-7);
    if (-90.0..=90.0).contains(&lat) && (-180.0..=180.0).contains(&lon) {
        Ok((lat, lon))
    } else {
        Err(FenceError::BadPosition(r.seq))
    }
}

impl Fence {
    /// From the uploaded items, in order.
    pub fn from_items(items: &[RawItem]) -> Result<Fence, FenceError> {
        let mut zones = Vec::new();
        let mut i = 0;
        while i < items.len() {
            let r = &items[i];
            match r.command {
                CMD_FENCE_POLYGON_INCLUSION | CMD_FENCE_POLYGON_EXCLUSION => {
                    let n = r.params[0];
                    if !(n >= 3.0 && n.fract() == 0.0) {
                        return Err(FenceError::TooFewVertices(r.seq, n));
                    }
                    let n = n as usize;
                    let group = items.get(i..i.saturating_add(n)).filter(|g| {
                        g.iter()
                            .all(|v| v.command == r.command && v.params[0] == r.params[0])
                    });
                    let Some(group) = group else {
                        return Err(FenceError::PolygonCut(r.seq, n));
                    };
                    let vertices_deg = group.iter().map(lat_lon).collect::<Result<_, _>>()?;
                    zones.push(Zone::Polygon {
                        inclusion: r.command == CMD_FENCE_POLYGON_INCLUSION,
                        vertices_deg,
                    });
                    i += n;
                }
                CMD_FENCE_CIRCLE_INCLUSION | CMD_FENCE_CIRCLE_EXCLUSION => {
                    // PX4 stores a circle of radius 0 (MAVSDK's geofence example sends one); a
                    // negative or non-finite radius is refused.
                    let radius = r.params[0];
                    if !(radius.is_finite() && radius >= 0.0) {
                        return Err(FenceError::BadRadius(r.seq, radius));
                    }
                    zones.push(Zone::Circle {
                        inclusion: r.command == CMD_FENCE_CIRCLE_INCLUSION,
                        center_deg: lat_lon(r)?,
                        radius_m: f64::from(radius),
                    });
                    i += 1;
                }
                CMD_FENCE_RETURN_POINT => {
                    lat_lon(r)?;
                    i += 1;
                }
                c => return Err(FenceError::NotAFenceItem(r.seq, c)),
            }
        }
        Ok(Fence { zones })
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.zones.is_empty()
    }

    #[must_use]
    pub fn zones(&self) -> &[Zone] {
        &self.zones
    }

    /// The fence in local NED about `home` (north, east; metres).
    #[must_use]
    pub fn local(&self, home: &Geo) -> LocalFence {
        let xy = |(lat, lon): (f64, f64)| {
            let v = home.ned_to(&Geo {
                lat_deg: lat,
                lon_deg: lon,
                alt_m: home.alt_m,
            });
            (v.x, v.y)
        };
        LocalFence {
            zones: self
                .zones
                .iter()
                .map(|z| match z {
                    Zone::Polygon {
                        inclusion,
                        vertices_deg,
                    } => LocalZone::Polygon {
                        inclusion: *inclusion,
                        vertices_m: vertices_deg.iter().map(|v| xy(*v)).collect(),
                    },
                    Zone::Circle {
                        inclusion,
                        center_deg,
                        radius_m,
                    } => LocalZone::Circle {
                        inclusion: *inclusion,
                        center_m: xy(*center_deg),
                        radius_m: *radius_m,
                    },
                })
                .collect(),
        }
    }
}

/// A zone in local NED (north, east), metres.
#[derive(Clone, Debug, PartialEq)]
pub enum LocalZone {
    Polygon {
        inclusion: bool,
        vertices_m: Vec<(f64, f64)>,
    },
    Circle {
        inclusion: bool,
        center_m: (f64, f64),
        radius_m: f64,
    },
}

impl LocalZone {
    fn inclusion(&self) -> bool {
        match self {
            LocalZone::Polygon { inclusion, .. } | LocalZone::Circle { inclusion, .. } => {
                *inclusion
            }
        }
    }

    /// Whether (north, east) is inside the zone (its edge counts as inside for a circle).
    #[must_use]
    pub fn contains(&self, p: (f64, f64)) -> bool {
        match self {
            LocalZone::Circle {
                center_m, radius_m, ..
            } => (p.0 - center_m.0).hypot(p.1 - center_m.1) <= *radius_m,
            LocalZone::Polygon { vertices_m, .. } => point_in_polygon(p, vertices_m),
        }
    }
}

/// Even-odd rule (a ray cast east from `p`).
fn point_in_polygon(p: (f64, f64), v: &[(f64, f64)]) -> bool {
    let mut inside = false;
    let mut j = v.len().saturating_sub(1);
    for i in 0..v.len() {
        let (a, b) = (v[i], v[j]);
        if (a.0 > p.0) != (b.0 > p.0) {
            let east_at = a.1 + (p.0 - a.0) * (b.1 - a.1) / (b.0 - a.0);
            if p.1 < east_at {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// The fence about a home.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LocalFence {
    zones: Vec<LocalZone>,
}

impl LocalFence {
    /// Its zones.
    #[must_use]
    pub fn zones(&self) -> &[LocalZone] {
        &self.zones
    }

    /// Whether a local NED position keeps the fence: inside an inclusion zone (when there is
    /// one) and outside every exclusion zone.
    #[must_use]
    pub fn allows(&self, pos_ned_m: &Vector3<f64>) -> bool {
        let p = (pos_ned_m.x, pos_ned_m.y);
        let mut had_inclusion = false;
        let mut in_inclusion = false;
        for z in &self.zones {
            if z.inclusion() {
                had_inclusion = true;
                in_inclusion |= z.contains(p);
            } else if z.contains(p) {
                return false;
            }
        }
        !had_inclusion || in_inclusion
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.zones.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::DEFAULT_HOME;
    use proptest::prelude::*;

    fn item(seq: u16, command: u16, p1: f32, north_m: f64, east_m: f64) -> RawItem {
        let g = DEFAULT_HOME.offset(&Vector3::new(north_m, east_m, 0.0));
        let (x, y, _) = g.to_int();
        RawItem {
            seq,
            frame: 3,
            command,
            current: 0,
            autocontinue: 1,
            params: [p1, 0.0, 0.0, 0.0],
            x,
            y,
            z: 0.0,
        }
    }

    fn square(first_seq: u16, command: u16, c: (f64, f64), half_m: f64) -> Vec<RawItem> {
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .iter()
            .enumerate()
            .map(|(k, (n, e))| {
                item(
                    first_seq + k as u16,
                    command,
                    4.0,
                    c.0 + n * half_m,
                    c.1 + e * half_m,
                )
            })
            .collect()
    }

    fn at(n: f64, e: f64) -> Vector3<f64> {
        Vector3::new(n, e, -10.0)
    }

    #[test]
    fn inclusion_square_with_an_exclusion_circle_inside() {
        let mut items = square(0, CMD_FENCE_POLYGON_INCLUSION, (0.0, 0.0), 100.0);
        items.push(item(4, CMD_FENCE_CIRCLE_EXCLUSION, 20.0, 50.0, 0.0));
        let f = Fence::from_items(&items)
            .expect("valid")
            .local(&DEFAULT_HOME);
        assert!(f.allows(&at(0.0, 0.0)));
        assert!(f.allows(&at(99.0, -99.0)));
        assert!(!f.allows(&at(101.0, 0.0)), "outside the square");
        assert!(!f.allows(&at(0.0, -100.5)));
        assert!(!f.allows(&at(50.0, 10.0)), "inside the exclusion circle");
        assert!(f.allows(&at(50.0, 21.0)));
    }

    #[test]
    fn two_inclusion_zones_are_a_union_and_no_inclusion_allows_all_but_exclusions() {
        let mut items = square(0, CMD_FENCE_POLYGON_INCLUSION, (0.0, 0.0), 10.0);
        items.push(item(4, CMD_FENCE_CIRCLE_INCLUSION, 10.0, 100.0, 0.0));
        let f = Fence::from_items(&items)
            .expect("valid")
            .local(&DEFAULT_HOME);
        assert!(f.allows(&at(0.0, 0.0)) && f.allows(&at(105.0, 0.0)));
        assert!(!f.allows(&at(50.0, 0.0)));
        let f = Fence::from_items(&square(0, CMD_FENCE_POLYGON_EXCLUSION, (50.0, 0.0), 10.0))
            .expect("valid")
            .local(&DEFAULT_HOME);
        assert!(f.allows(&at(0.0, 0.0)) && f.allows(&at(1000.0, 0.0)));
        assert!(!f.allows(&at(50.0, 5.0)));
        assert!(Fence::default().local(&DEFAULT_HOME).allows(&at(1e6, 0.0)));
    }

    #[test]
    fn bad_fences_are_refused() {
        let mut tri = square(0, CMD_FENCE_POLYGON_INCLUSION, (0.0, 0.0), 10.0);
        tri.truncate(3);
        assert_eq!(Fence::from_items(&tri), Err(FenceError::PolygonCut(0, 4)));
        let mut two = square(0, CMD_FENCE_POLYGON_INCLUSION, (0.0, 0.0), 10.0);
        for v in &mut two {
            v.params[0] = 2.0;
        }
        assert!(matches!(
            Fence::from_items(&two),
            Err(FenceError::TooFewVertices(0, _))
        ));
        let c = item(0, CMD_FENCE_CIRCLE_EXCLUSION, -5.0, 0.0, 0.0);
        assert!(matches!(
            Fence::from_items(&[c]),
            Err(FenceError::BadRadius(0, _))
        ));
        let c = item(0, CMD_FENCE_CIRCLE_EXCLUSION, f32::NAN, 0.0, 0.0);
        assert!(Fence::from_items(&[c]).is_err());
        // Radius 0: stored, as PX4 does; only its centre is inside it.
        let c = item(0, CMD_FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 0.0);
        let f = Fence::from_items(&[c]).expect("a circle of radius 0");
        assert_eq!(f.zones().len(), 1);
        let w = item(0, 16, 0.0, 0.0, 0.0);
        assert_eq!(
            Fence::from_items(&[w]),
            Err(FenceError::NotAFenceItem(0, 16))
        );
        let mut far = item(0, CMD_FENCE_CIRCLE_INCLUSION, 5.0, 0.0, 0.0);
        far.x = i32::MAX;
        assert_eq!(Fence::from_items(&[far]), Err(FenceError::BadPosition(0)));
    }

    proptest! {
        /// Against an independent formulation: a convex polygon contains a point exactly when
        /// the point is on the inner side of every edge (cross products of one sign).
        #[test]
        fn polygon_test_agrees_with_the_half_plane_test_on_convex_polygons(
            n in 3usize..12, r in 5.0f64..500.0, p in (-600.0f64..600.0, -600.0f64..600.0),
        ) {
            let v: Vec<(f64, f64)> = (0..n)
                .map(|k| {
                    let a = k as f64 / n as f64 * std::f64::consts::TAU;
                    (r * a.cos(), r * a.sin())
                })
                .collect();
            let cross = |a: (f64, f64), b: (f64, f64)| {
                (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0)
            };
            let c: Vec<f64> = (0..n).map(|k| cross(v[k], v[(k + 1) % n])).collect();
            // Leave out points within a millimetre of an edge.
            prop_assume!(c.iter().all(|x| x.abs() > 1e-3 * r));
            let inside = c.iter().all(|x| *x > 0.0) || c.iter().all(|x| *x < 0.0);
            prop_assert_eq!(point_in_polygon(p, &v), inside);
        }

        #[test]
        fn any_items_decode_or_are_refused_without_panic(
            raw in proptest::collection::vec(
                (5000u16..5006, any::<f32>(), any::<i32>(), any::<i32>()), 0..20),
        ) {
            let items: Vec<RawItem> = raw
                .iter()
                .enumerate()
                .map(|(k, (c, p1, x, y))| RawItem {
                    seq: k as u16, frame: 3, command: *c, current: 0, autocontinue: 1,
                    params: [*p1, 0.0, 0.0, 0.0], x: *x, y: *y, z: 0.0,
                })
                .collect();
            if let Ok(f) = Fence::from_items(&items) {
                let _ = f.local(&DEFAULT_HOME).allows(&at(1.0, 2.0));
            }
        }
    }
}
