//! The path each mission item asks the vehicle to be on, rebuilt from the mission file, and a
//! sample's distance to it: what a release's position error is measured against.

use mission::files::{FileItem, MissionFile};
use mission::geo::Geo;
use nalgebra::Vector3;

/// The path each item asks the vehicle to be on (local NED from home).
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Leg {
    Point(Vector3<f64>),
    Segment(Vector3<f64>, Vector3<f64>),
    Circle {
        centre: Vector3<f64>,
        radius: f64,
    },
    Vertical {
        x: f64,
        y: f64,
    },
    /// Climb to the return altitude, fly home, descend.
    Rtl {
        from: Vector3<f64>,
        return_z: f64,
    },
    /// Fly over (x, y) at the current altitude, descend.
    Land {
        from: Vector3<f64>,
        x: f64,
        y: f64,
    },
}

pub(super) fn legs(mission: &MissionFile, home: &Geo) -> Vec<Leg> {
    let mut here = Vector3::zeros();
    let target = |it: &FileItem, here: &Vector3<f64>| {
        let alt = it.params[6].unwrap_or(0.0);
        let z = if matches!(it.frame, 0 | 5) {
            home.alt_m - alt
        } else {
            -alt
        };
        match (it.params[4], it.params[5]) {
            (Some(lat), Some(lon)) if lat != 0.0 || lon != 0.0 => {
                let v = home.ned_to(&Geo {
                    lat_deg: lat,
                    lon_deg: lon,
                    alt_m: home.alt_m,
                });
                Vector3::new(v.x, v.y, z)
            }
            _ => Vector3::new(here.x, here.y, z),
        }
    };
    let mut legs: Vec<Leg> = Vec::with_capacity(mission.items.len());
    for it in &mission.items {
        let leg = match it.command {
            22 => {
                let t = target(it, &here);
                here = t;
                Leg::Vertical { x: t.x, y: t.y }
            }
            // VTOL take-off: straight up where it is (the item's point is only the front
            // transition's direction); the next leg starts there.
            84 => {
                let t = target(it, &here);
                here = Vector3::new(here.x, here.y, t.z);
                Leg::Vertical {
                    x: here.x,
                    y: here.y,
                }
            }
            16 => {
                let t = target(it, &here);
                let leg = Leg::Segment(here, t);
                here = t;
                leg
            }
            17 | 19 => {
                let t = target(it, &here);
                here = t;
                Leg::Point(t)
            }
            18 => {
                let (leg, end) = circle(it, target(it, &here), &here);
                here = end;
                leg
            }
            21 | 85 => {
                // Over the landing point at the current altitude, then straight down.
                let t = target(it, &here);
                let leg = Leg::Land {
                    from: here,
                    x: t.x,
                    y: t.y,
                };
                here = Vector3::new(t.x, t.y, 0.0);
                leg
            }
            20 => {
                // PX4's (and our) default RTL_RETURN_ALT is 60 m; never lower than where it is.
                let leg = Leg::Rtl {
                    from: here,
                    return_z: here.z.min(-60.0),
                };
                here = Vector3::zeros();
                leg
            }
            // A delay holds where it is.
            93 => Leg::Point(here),
            // DO_ and CONDITION_ items act at once: the path is still the leg they sit in.
            _ => legs.last().cloned().unwrap_or(Leg::Point(here)),
        };
        legs.push(leg);
    }
    legs
}

/// A loiter circle (NAV_LOITER_TURNS about `c`) as the navigator flies it: entered at the
/// bearing from the centre to where the vehicle is, `turns` round (clockwise, bearing
/// increasing, for a positive radius), left where the turns end. Returns the leg and its end.
fn circle(it: &FileItem, c: Vector3<f64>, here: &Vector3<f64>) -> (Leg, Vector3<f64>) {
    let r_signed = it.params[2].unwrap_or(10.0);
    let r = r_signed.abs();
    let from = here - c;
    let entry = if from.xy().norm() > 1e-3 {
        from.y.atan2(from.x)
    } else {
        std::f64::consts::PI
    };
    let turns = it.params[0].unwrap_or(1.0);
    let end = entry + r_signed.signum() * turns * std::f64::consts::TAU;
    (
        Leg::Circle {
            centre: c,
            radius: r,
        },
        Vector3::new(c.x + r * end.cos(), c.y + r * end.sin(), c.z),
    )
}

/// The point of the leg's path nearest to `p` (local NED): where the vehicle should be. On a
/// vertical leg (take-off, the descent of a landing) that is `p`'s own altitude.
pub(super) fn nearest(leg: &Leg, p: &Vector3<f64>) -> Vector3<f64> {
    let closest = |legs: &[Leg]| {
        legs.iter()
            .map(|l| nearest(l, p))
            .min_by(|a, b| (p - a).norm().total_cmp(&(p - b).norm()))
            .unwrap_or(*p)
    };
    match leg {
        Leg::Point(q) => *q,
        Leg::Segment(a, b) => {
            let ab = b - a;
            let t = if ab.norm_squared() > 0.0 {
                ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            a + ab * t
        }
        Leg::Circle { centre, radius } => {
            let r = Vector3::new(p.x - centre.x, p.y - centre.y, 0.0);
            let dir = if r.norm() > 1e-9 {
                r / r.norm()
            } else {
                Vector3::x()
            };
            Vector3::new(centre.x, centre.y, centre.z) + dir * *radius
        }
        Leg::Vertical { x, y } => Vector3::new(*x, *y, p.z),
        Leg::Rtl { from, return_z } => {
            let up = Vector3::new(from.x, from.y, *return_z);
            let over_home = Vector3::new(0.0, 0.0, *return_z);
            closest(&[
                Leg::Segment(*from, up),
                Leg::Segment(up, over_home),
                Leg::Vertical { x: 0.0, y: 0.0 },
            ])
        }
        Leg::Land { from, x, y } => {
            let over = Vector3::new(*x, *y, from.z);
            closest(&[Leg::Segment(*from, over), Leg::Vertical { x: *x, y: *y }])
        }
    }
}
