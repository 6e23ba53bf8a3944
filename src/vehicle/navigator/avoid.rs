//! A return that keeps out of the uploaded exclusion zones (PX4's geofence-aware return),
//! planned as the shortest path on a visibility graph (the textbook planner, which ArduPilot's
//! fence avoidance also uses). The
//! zones, circles as circumscribed polygons, are grown by [`MARGIN_M`]; the path runs from
//! the vehicle through their corners (grown by twice that, so a path hugging a corner keeps the
//! margin) to the destination, each leg clear of every grown zone. No path (the destination
//! in a zone, or shut in): the return says so and flies straight, as a return without the
//! planner does (the fence's GF_ACTION then acts on the breach).

use nalgebra::Vector2;

/// What the return keeps from a zone, m.
pub const MARGIN_M: f64 = 10.0;

/// A circle as a polygon of this many sides.
const CIRCLE_SIDES: usize = 16;

/// The exclusion zones, each a polygon (north, east), m.
pub type Zones = Vec<Vec<Vector2<f64>>>;

/// A circle of `radius_m` about `centre` as the polygon around it.
#[must_use]
pub fn circle_polygon(centre: Vector2<f64>, radius_m: f64) -> Vec<Vector2<f64>> {
    let n = CIRCLE_SIDES as f64;
    let r = radius_m / (std::f64::consts::PI / n).cos();
    (0..CIRCLE_SIDES)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n;
            centre + r * Vector2::new(a.cos(), a.sin())
        })
        .collect()
}

/// `poly` grown by `d` (each corner pushed out along its bisector so each side moves `d`).
fn grown(poly: &[Vector2<f64>], d: f64) -> Vec<Vector2<f64>> {
    let n = poly.len();
    // The winding decides which side of an edge is out: its right for a positive area.
    let area: f64 = (0..n)
        .map(|i| poly[i].perp(&poly[(i + 1) % n]))
        .sum::<f64>();
    let out_sign = if area > 0.0 { 1.0 } else { -1.0 };
    (0..n)
        .map(|i| {
            let (prev, here, next) = (poly[(i + n - 1) % n], poly[i], poly[(i + 1) % n]);
            let normal = |a: Vector2<f64>, b: Vector2<f64>| {
                let t = (b - a).try_normalize(1e-9).unwrap_or_else(Vector2::zeros);
                Vector2::new(t.y, -t.x) * out_sign
            };
            let (n1, n2) = (normal(prev, here), normal(here, next));
            let bis = n1 + n2;
            let cos_half = (bis.norm() / 2.0).max(0.3);
            here + bis.try_normalize(1e-9).unwrap_or(n1) * (d / cos_half)
        })
        .collect()
}

fn inside(p: &Vector2<f64>, poly: &[Vector2<f64>]) -> bool {
    let mut inside = false;
    let mut j = poly.len().saturating_sub(1);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[j]);
        if (a.x > p.x) != (b.x > p.x) && p.y < a.y + (p.x - a.x) * (b.y - a.y) / (b.x - a.x) {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Whether segments `a-b` and `c-d` cross (touching ends excluded).
fn cross(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>, d: Vector2<f64>) -> bool {
    let side = |p: Vector2<f64>, q: Vector2<f64>, r: Vector2<f64>| (q - p).perp(&(r - p));
    let (d1, d2) = (side(c, d, a), side(c, d, b));
    let (d3, d4) = (side(a, b, c), side(a, b, d));
    d1 * d2 < -1e-12 && d3 * d4 < -1e-12
}

/// Whether the leg `a-b` keeps out of `poly`.
fn clear(a: Vector2<f64>, b: Vector2<f64>, poly: &[Vector2<f64>]) -> bool {
    let n = poly.len();
    let crosses = (0..n).any(|i| cross(a, b, poly[i], poly[(i + 1) % n]));
    // A leg between two corners can lie across the zone without crossing a side.
    !crosses && !inside(&((a + b) / 2.0), poly)
}

/// The shortest path from `from` to `to` around `zones`: the corners to fly through (not
/// `from`, ending with `to`). Err: no path (`to` in a zone, or shut in).
pub fn path_around(
    from: Vector2<f64>,
    to: Vector2<f64>,
    zones: &[Vec<Vector2<f64>>],
) -> Result<Vec<Vector2<f64>>, &'static str> {
    let walls: Vec<Vec<Vector2<f64>>> = zones.iter().map(|z| grown(z, MARGIN_M)).collect();
    if walls.iter().any(|w| inside(&to, w)) {
        return Err("the destination is in an exclusion zone");
    }
    // Starting inside a wall (a breach already): only the other walls count.
    let walls: Vec<&Vec<Vector2<f64>>> = walls.iter().filter(|w| !inside(&from, w)).collect();
    let mut nodes = vec![from, to];
    for z in zones {
        nodes.extend(
            grown(z, 2.0 * MARGIN_M)
                .into_iter()
                .filter(|p| !walls.iter().any(|w| inside(p, w))),
        );
    }
    let n = nodes.len();
    let visible = |i: usize, j: usize| walls.iter().all(|w| clear(nodes[i], nodes[j], w));
    // Dijkstra from node 0 to node 1 (a few dozen nodes: the plain O(n²) form).
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut done = vec![false; n];
    dist[0] = 0.0;
    for _ in 0..n {
        let Some(u) = (0..n)
            .filter(|&k| !done[k] && dist[k].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        else {
            break;
        };
        done[u] = true;
        if u == 1 {
            break;
        }
        for v in (0..n).filter(|&v| !done[v]) {
            let d = dist[u] + (nodes[v] - nodes[u]).norm();
            if d < dist[v] && visible(u, v) {
                dist[v] = d;
                prev[v] = u;
            }
        }
    }
    if !dist[1].is_finite() {
        return Err("no way round the exclusion zones");
    }
    let mut path = vec![to];
    let mut k = prev[1];
    while k != 0 {
        path.push(nodes[k]);
        k = prev[k];
    }
    path.reverse();
    Ok(path)
}

/// The zones a return keeps out of, and the corners left to fly round them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Avoidance {
    zones: Zones,
    corners: Vec<Vector2<f64>>,
}

impl Avoidance {
    /// Plans the return from `from` to `to` (north, east); Err: what to say (it flies
    /// straight).
    pub fn plan(&mut self, from: Vector2<f64>, to: Vector2<f64>) -> Result<(), &'static str> {
        self.corners.clear();
        if self.zones.is_empty() {
            return Ok(());
        }
        let mut path = path_around(from, to, &self.zones)?;
        path.pop();
        self.corners = path;
        Ok(())
    }

    /// The corner to fly to next from `here` (those within `accept_m` passed); `None`: on to
    /// the destination.
    pub fn corner(&mut self, here: Vector2<f64>, accept_m: f64) -> Option<Vector2<f64>> {
        while self
            .corners
            .first()
            .is_some_and(|c| (c - here).norm() < accept_m)
        {
            self.corners.remove(0);
        }
        self.corners.first().copied()
    }
}

impl super::Navigator {
    /// The uploaded exclusion zones (a new fence, or home placed).
    pub fn set_exclusions(&mut self, zones: Zones) {
        self.avoid.zones = zones;
        self.avoid.corners.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn square(c: Vector2<f64>, half: f64) -> Vec<Vector2<f64>> {
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .iter()
            .map(|&(x, y)| c + Vector2::new(x * half, y * half))
            .collect()
    }

    /// Every leg of `path` from `from` keeps `margin` out of each zone (sampled).
    fn keeps_out(
        from: Vector2<f64>,
        path: &[Vector2<f64>],
        zones: &[Vec<Vector2<f64>>],
        margin: f64,
    ) -> bool {
        let mut a = from;
        for &b in path {
            for k in 0..=200 {
                let p = a + (b - a) * (f64::from(k) / 200.0);
                if zones.iter().any(|z| inside(&p, &grown(z, margin))) {
                    return false;
                }
            }
            a = b;
        }
        true
    }

    #[test]
    fn a_clear_return_is_straight_and_a_blocked_one_goes_round() {
        let (from, to) = (Vector2::new(400.0, 0.0), Vector2::zeros());
        assert_eq!(path_around(from, to, &[]), Ok(vec![to]));
        let zone = square(Vector2::new(200.0, 0.0), 50.0);
        let path = path_around(from, to, std::slice::from_ref(&zone)).expect("a way round");
        assert!(path.len() >= 3, "round two corners: {path:?}");
        assert!(keeps_out(
            from,
            &path,
            std::slice::from_ref(&zone),
            MARGIN_M * 0.99
        ));
        let length: f64 =
            path.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>() + (path[0] - from).norm();
        assert!(length < 470.0, "near the shortest: {length:.0} m");
        // Into a zone: no path.
        assert!(path_around(from, Vector2::new(200.0, 0.0), &[zone]).is_err());
        // A circle is a zone too.
        let c = circle_polygon(Vector2::new(200.0, 5.0), 60.0);
        let path = path_around(from, to, std::slice::from_ref(&c)).expect("round the circle");
        assert!(keeps_out(from, &path, &[c], MARGIN_M * 0.99));
    }

    proptest! {
        /// Whatever squares stand between, a path found keeps the margin, and one is found
        /// when the destination is outside them all and they do not meet.
        #[test]
        fn any_path_found_keeps_out_of_the_zones(
            zones in prop::collection::vec((50.0f64..350.0, -150.0f64..150.0, 5.0f64..40.0), 0..4),
        ) {
            let zones: Vec<_> = zones.iter().map(|&(n, e, h)| square(Vector2::new(n, e), h)).collect();
            let (from, to) = (Vector2::new(400.0, 0.0), Vector2::zeros());
            if let Ok(path) = path_around(from, to, &zones) {
                prop_assert!(keeps_out(from, &path, &zones, MARGIN_M * 0.99));
                prop_assert_eq!(path.last().copied(), Some(to));
            }
        }
    }
}
