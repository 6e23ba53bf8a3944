//! PX4's figure eight (MAV_CMD_DO_FIGURE_EIGHT), a fixed wing's loiter pattern: two loops of
//! the minor radius `r` whose far ends lie the major radius `R` from the centre, joined by two
//! straight legs that cross at the centre. In the pattern's frame (x along the major axis, at
//! the command's orientation from north; y across it, to its right), loop A's centre is at
//! `x = R − r`, loop B's at `−(R − r)`; a leg leaves each loop where it is tangent to the line
//! through the centre. A positive major radius flies loop A clockwise (seen from above) and
//! loop B counter-clockwise: from the centre to `(R − r, −r)`, round A's tip `(R, 0)` to
//! `(R − r, r)`, back through the centre to `(−(R − r), −r)`, round B's tip to
//! `(−(R − r), r)` and through the centre again (PX4's own test walks those seven points in
//! that order); a negative one mirrors the pattern across the major axis.
//!
//! Pure: the wing's guidance ([`Path`]) flies the segment; this says which one, and moves
//! on when the vehicle is through it: a leg at its tangent point, a loop after the turn from
//! where it was entered to its exit tangent.

use std::f64::consts::{PI, TAU};

use nalgebra::{Vector2, Vector3};

use super::{NavInput, Navigator, Task};
use crate::control::Setpoint;
use crate::control::fixedwing::guidance::Path;
use crate::control::wrap_pi;

/// The loops' centres stay at least this many minor radii out (PX4 asks for a major radius
/// of at least twice the minor one; at exactly twice, the two loops touch at the centre and
/// the legs vanish).
const MIN_MAJOR_OVER_MINOR: f64 = 2.1;

/// A figure eight being flown.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FigureEight {
    /// Local NED; z is the pattern's height.
    pub centre: Vector3<f64>,
    /// > 0 (the sign is `mirrored`).
    pub major_m: f64,
    pub minor_m: f64,
    /// From north towards east, rad.
    pub orientation_rad: f64,
    /// A negative major radius: loop A counter-clockwise.
    pub mirrored: bool,
    /// 0: the leg into loop A, 1: loop A, 2: the leg into loop B, 3: loop B.
    segment: u8,
    /// In a loop: the turn still to fly before its exit and the angle about the loop's centre
    /// at the last step, rad (`None`: not yet in it).
    turn: Option<(f64, f64)>,
}

impl FigureEight {
    /// From the command's numbers: the major radius signed (`None`: 2.5 × the minor radius,
    /// clockwise), the minor radius (`None` or ≤ 0: `loiter_radius_m`, NAV_LOITER_RAD), the
    /// orientation (`None`: 0, north).
    #[must_use]
    pub fn new(
        centre: Vector3<f64>,
        (major_m, minor_m, orientation_rad): (Option<f64>, Option<f64>, Option<f64>),
        loiter_radius_m: f64,
    ) -> FigureEight {
        let minor = minor_m.filter(|r| *r > 0.0).unwrap_or(loiter_radius_m);
        let major = major_m.filter(|r| *r != 0.0).unwrap_or(2.5 * minor);
        FigureEight {
            centre,
            major_m: major.abs().max(MIN_MAJOR_OVER_MINOR * minor),
            minor_m: minor,
            orientation_rad: orientation_rad.unwrap_or(0.0),
            mirrored: major < 0.0,
            segment: 0,
            turn: None,
        }
    }

    /// The pattern's frame to north-east, about the centre.
    fn ne_of(&self, p: Vector2<f64>) -> Vector2<f64> {
        let y = if self.mirrored { -p.y } else { p.y };
        let (s, c) = self.orientation_rad.sin_cos();
        self.centre.xy() + Vector2::new(c * p.x - s * y, s * p.x + c * y)
    }

    /// North-east to the pattern's frame.
    fn pattern_of(&self, ne: Vector2<f64>) -> Vector2<f64> {
        let d = ne - self.centre.xy();
        let (s, c) = self.orientation_rad.sin_cos();
        let (x, y) = (c * d.x + s * d.y, -s * d.x + c * d.y);
        Vector2::new(x, if self.mirrored { -y } else { y })
    }

    /// Loop A's (`a`) or B's centre in the pattern's frame, and the angle (from +x towards
    /// +y, about that centre) of its entry and exit tangent points.
    fn lobe(&self, a: bool) -> (Vector2<f64>, f64, f64) {
        let d = self.major_m - self.minor_m;
        // The legs leave a loop acos(r / d) either side of the direction back to the centre.
        let phi = (self.minor_m / d).clamp(-1.0, 1.0).acos();
        if a {
            (Vector2::new(d, 0.0), PI + phi, PI - phi)
        } else {
            (Vector2::new(-d, 0.0), -phi, phi)
        }
    }

    /// A point of loop `a` at `angle`, in the pattern's frame.
    fn on_lobe(&self, a: bool, angle: f64) -> Vector2<f64> {
        let (c, _, _) = self.lobe(a);
        c + self.minor_m * Vector2::new(angle.cos(), angle.sin())
    }

    /// Whether loop `a` is flown clockwise seen from above (A clockwise, B not; mirrored,
    /// the other way round).
    fn clockwise(&self, a: bool) -> bool {
        a != self.mirrored
    }

    /// The segment to fly from `here_ne` (north, east), having moved on past any segment the
    /// vehicle is through.
    pub fn path(&mut self, here_ne: Vector2<f64>) -> Path {
        let p = self.pattern_of(here_ne);
        // At most one segment per step: each needs the vehicle's own progress along it.
        match self.segment {
            0 | 2 => {
                let into_a = self.segment == 0;
                let (from, to) = self.leg(into_a);
                if (p - to).dot(&(to - from)) >= 0.0 {
                    self.segment += 1;
                    self.turn = None;
                }
            }
            _ => {
                let a = self.segment == 1;
                let (c, _, exit) = self.lobe(a);
                let r = p - c;
                let angle = r.y.atan2(r.x);
                // In the pattern's frame loop A turns towards +y from +x (angles grow), B the
                // other way.
                let dir = if a { 1.0 } else { -1.0 };
                let left = match self.turn {
                    // Entered here: the turn to the exit, the far side round.
                    None => (dir * (exit - angle)).rem_euclid(TAU),
                    Some((left, last)) => left - dir * wrap_pi(angle - last),
                };
                if left <= 0.0 {
                    self.segment = (self.segment + 1) % 4;
                    self.turn = None;
                } else {
                    self.turn = Some((left, angle));
                }
            }
        }
        self.segment_path()
    }

    /// The leg into loop A (`into_a`) or B: from the other loop's exit tangent through the
    /// centre to this one's entry tangent, in the pattern's frame.
    fn leg(&self, into_a: bool) -> (Vector2<f64>, Vector2<f64>) {
        let (_, _, exit_other) = self.lobe(!into_a);
        let (_, entry, _) = self.lobe(into_a);
        (
            self.on_lobe(!into_a, exit_other),
            self.on_lobe(into_a, entry),
        )
    }

    fn segment_path(&self) -> Path {
        match self.segment {
            0 | 2 => {
                let (from, to) = self.leg(self.segment == 0);
                Path::Line {
                    from: self.ne_of(from),
                    to: self.ne_of(to),
                }
            }
            s => {
                let a = s == 1;
                let (c, _, _) = self.lobe(a);
                Path::Loiter {
                    centre: self.ne_of(c),
                    radius_m: self.minor_m,
                    clockwise: self.clockwise(a),
                }
            }
        }
    }

    /// The seven points PX4's test checks, in the order it expects them, north-east: the
    /// centre, A's near side, A's tip, A's far side, the centre, B's, and the centre again.
    #[must_use]
    pub fn checkpoints(&self) -> [Vector2<f64>; 9] {
        let (big, r) = (self.major_m, self.minor_m);
        let d = big - r;
        let pt = |x: f64, y: f64| self.ne_of(Vector2::new(x, y));
        [
            pt(0.0, 0.0),
            pt(d, -r),
            pt(big, 0.0),
            pt(d, r),
            pt(0.0, 0.0),
            pt(-d, -r),
            pt(-big, 0.0),
            pt(-d, r),
            pt(0.0, 0.0),
        ]
    }
}

impl Navigator {
    /// A figure eight's step: its segment is the wing's path; the setpoint holds its centre
    /// (its height is the wing's).
    pub(super) fn figure_eight_step(&mut self, mut f: FigureEight, inp: &NavInput) -> Setpoint {
        self.wing_path = Some(f.path(inp.here.xy()));
        self.task = Task::FigureEight(f);
        Setpoint::hold(f.centre, inp.yaw_rad)
    }

    /// NAV_LOITER_RAD, m.
    #[must_use]
    pub fn loiter_radius_m(&self) -> f64 {
        self.limits.loiter_radius_m
    }

    /// On the wing, the path to fly instead of the setpoint's point (`None`: to the point).
    #[must_use]
    pub fn wing_path(&self) -> Option<Path> {
        self.wing_path
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Walks the pattern with a point that follows each segment exactly (a perfect wing),
    /// `step_m` at a time: the points passed, north-east.
    fn walk(mut f: FigureEight, laps: usize, step_m: f64) -> Vec<Vector2<f64>> {
        let mut p = f.ne_of(f.on_lobe(false, f.lobe(false).2));
        let mut out = vec![p];
        let mut segments = 0;
        let mut last = f.segment;
        while segments < 4 * laps {
            let path = f.path(p);
            if f.segment != last {
                segments += 1;
                last = f.segment;
            }
            p = match path {
                Path::Line { from, to } => p + (to - from).normalize() * step_m,
                Path::Loiter {
                    centre,
                    radius_m,
                    clockwise,
                } => {
                    let r = p - centre;
                    let a = r.y.atan2(r.x) + if clockwise { 1.0 } else { -1.0 } * step_m / radius_m;
                    centre + radius_m * Vector2::new(a.cos(), a.sin())
                }
            };
            out.push(p);
            assert!(out.len() < 100_000, "stuck in segment {}", f.segment);
        }
        out
    }

    /// PX4's test's rule: the checkpoints are met in order, each within 10 m (a square).
    fn meets_in_order(f: &FigureEight, track: &[Vector2<f64>]) -> bool {
        let pts = f.checkpoints();
        let mut next = 0;
        for p in track {
            if next < pts.len() {
                let d = p - pts[next];
                if d.x.abs() < 10.0 && d.y.abs() < 10.0 {
                    next += 1;
                }
            }
        }
        next == pts.len()
    }

    #[test]
    fn the_pattern_passes_px4s_seven_points_in_order_both_ways() {
        for (major, orientation) in [(150.0, 0.0), (-150.0, 30f64.to_radians())] {
            let asked = (Some(major), Some(50.0), Some(orientation));
            let f = FigureEight::new(Vector3::new(200.0, 0.0, -20.0), asked, 80.0);
            let track = walk(f, 2, 1.0);
            assert!(meets_in_order(&f, &track), "major {major}");
        }
    }

    #[test]
    fn a_positive_major_radius_turns_loop_a_clockwise_and_its_tip_is_the_major_radius_out() {
        let f = FigureEight::new(Vector3::zeros(), (Some(150.0), Some(50.0), None), 80.0);
        // Orientation 0: the major axis is north; A's tip is 150 m north.
        assert!((f.checkpoints()[2] - Vector2::new(150.0, 0.0)).norm() < 1e-9);
        assert!(f.clockwise(true) && !f.clockwise(false));
        // The legs leave the loops at their tangents: 75 m out, 43.3 m across.
        let (from, to) = f.leg(true);
        assert!((to - Vector2::new(75.0, -43.30127)).norm() < 1e-4, "{to}");
        assert!(
            (from - Vector2::new(-75.0, 43.30127)).norm() < 1e-4,
            "{from}"
        );
        // Defaults: NaN major is 2.5 minor; no minor is the loiter radius.
        let d = FigureEight::new(Vector3::zeros(), (None, None, None), 80.0);
        assert_eq!(
            (d.major_m, d.minor_m, d.orientation_rad),
            (200.0, 80.0, 0.0)
        );
        let small = FigureEight::new(Vector3::zeros(), (Some(-60.0), Some(50.0), Some(0.0)), 80.0);
        assert!(small.mirrored && (small.major_m - 105.0).abs() < 1e-9);
    }

    proptest! {
        /// Any pattern PX4 accepts is flown lap after lap through its points in order, and a
        /// leg passes through the centre.
        #[test]
        fn any_pattern_is_flown_in_order(
            major in prop_oneof![60.0f64..600.0, -600.0f64..-60.0],
            minor in 20.0f64..150.0,
            orientation in -3.2f64..3.2,
        ) {
            let f = FigureEight::new(Vector3::new(10.0, -20.0, -30.0), (Some(major), Some(minor), Some(orientation)), 80.0);
            let track = walk(f, 2, 0.5);
            prop_assert!(meets_in_order(&f, &track));
            let (from, to) = f.leg(true);
            let t = -from.dot(&(to - from)) / (to - from).norm_squared();
            prop_assert!((from + t * (to - from)).norm() < 1e-6);
        }
    }
}
