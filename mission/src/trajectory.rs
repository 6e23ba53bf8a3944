//! A time-parameterised desired trajectory: segments flown one after the other, each smooth in
//! position, velocity and acceleration and starting and ending at rest, so the whole is too.
//! After the last segment the trajectory holds its final point.
//!
//! - `Hover`: stay put;
//! - `Climb`: straight up (or down), a minimum-jerk (quintic) profile
//!   `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`;
//! - `Circle`: round a circle of radius `R` (centre `R` north of the start point), `turns`
//!   times, the angular speed ramping up and down with the same quintic over `ramp_s` at each
//!   end; with `climb_m` ≠ 0 it is a helix whose height follows the angle.
//!
//! Frames: NED, metres, origin at home on the ground; heights are positive up.

use nalgebra::Vector3;
use std::f64::consts::TAU;

/// One piece of trajectory.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Segment {
    Hover {
        duration_s: f64,
    },
    Climb {
        duration_s: f64,
        height_m: f64,
    },
    Circle {
        duration_s: f64,
        radius_m: f64,
        turns: f64,
        ramp_s: f64,
        climb_m: f64,
        clockwise: bool,
    },
}

impl Segment {
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        match *self {
            Segment::Hover { duration_s }
            | Segment::Climb { duration_s, .. }
            | Segment::Circle { duration_s, .. } => duration_s,
        }
    }
}

/// A sample of the trajectory.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TrajectoryPoint {
    pub pos_ned_m: Vector3<f64>,
    pub vel_ned_mps: Vector3<f64>,
    pub acc_ned_mps2: Vector3<f64>,
    pub yaw_rad: f64,
}

/// Segments with their start times and points.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    segments: Vec<(f64, Vector3<f64>, Segment)>,
    end: Vector3<f64>,
    yaw_rad: f64,
}

/// Minimum-jerk profile and its first two derivatives (in τ).
fn quintic(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (
        10.0 * t3 - 15.0 * t2 * t2 + 6.0 * t3 * t2,
        30.0 * t2 - 60.0 * t3 + 30.0 * t2 * t2,
        60.0 * t - 180.0 * t2 + 120.0 * t3,
    )
}

/// ∫₀^τ s: 2.5τ⁴ − 3τ⁵ + τ⁶ (so ∫₀¹ s = ½).
fn quintic_integral(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    let t4 = t * t * t * t;
    2.5 * t4 - 3.0 * t4 * t + t4 * t * t
}

impl Trajectory {
    /// The trajectory from `start_ned_m`; segments must have been validated (positive
    /// durations, circle ramps fitting the segment).
    #[must_use]
    pub fn new(start_ned_m: Vector3<f64>, yaw_rad: f64, segments: &[Segment]) -> Trajectory {
        let mut t = 0.0;
        let mut p = start_ned_m;
        let mut out = Vec::with_capacity(segments.len());
        for s in segments {
            out.push((t, p, *s));
            let end = Self::eval(s, &p, s.duration_s(), yaw_rad).pos_ned_m;
            t += s.duration_s();
            p = end;
        }
        Trajectory {
            segments: out,
            end: p,
            yaw_rad,
        }
    }

    /// When the last segment ends.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.segments
            .last()
            .map_or(0.0, |(t, _, s)| t + s.duration_s())
    }

    /// The setpoint at time `t_s`.
    #[must_use]
    pub fn sample(&self, t_s: f64) -> TrajectoryPoint {
        let found = self
            .segments
            .iter()
            .rev()
            .find(|(t0, _, _)| t_s >= *t0)
            .filter(|(t0, _, s)| t_s <= t0 + s.duration_s());
        match found {
            Some((t0, p0, s)) => Self::eval(s, p0, t_s - t0, self.yaw_rad),
            None if t_s < 0.0 && !self.segments.is_empty() => {
                let (_, p0, s) = &self.segments[0];
                Self::eval(s, p0, 0.0, self.yaw_rad)
            }
            None => TrajectoryPoint {
                pos_ned_m: self.end,
                vel_ned_mps: Vector3::zeros(),
                acc_ned_mps2: Vector3::zeros(),
                yaw_rad: self.yaw_rad,
            },
        }
    }

    fn eval(s: &Segment, p0: &Vector3<f64>, t: f64, yaw_rad: f64) -> TrajectoryPoint {
        let still = |p: Vector3<f64>| TrajectoryPoint {
            pos_ned_m: p,
            vel_ned_mps: Vector3::zeros(),
            acc_ned_mps2: Vector3::zeros(),
            yaw_rad,
        };
        match *s {
            Segment::Hover { .. } => still(*p0),
            Segment::Climb {
                duration_s,
                height_m,
            } => {
                let (s, ds, dds) = quintic(t / duration_s);
                TrajectoryPoint {
                    pos_ned_m: p0 + Vector3::new(0.0, 0.0, -height_m * s),
                    vel_ned_mps: Vector3::new(0.0, 0.0, -height_m * ds / duration_s),
                    acc_ned_mps2: Vector3::new(0.0, 0.0, -height_m * dds / duration_s.powi(2)),
                    yaw_rad,
                }
            }
            Segment::Circle {
                duration_s,
                radius_m,
                turns,
                ramp_s,
                climb_m,
                clockwise,
            } => {
                let total = TAU * turns;
                if total == 0.0 || radius_m == 0.0 {
                    return still(*p0);
                }
                // Angular speed Ω in the middle: the two ramps each cover half their time.
                let omega = total / (duration_s - ramp_s);
                let t = t.clamp(0.0, duration_s);
                let (phi, dphi, ddphi) = if ramp_s > 0.0 && t < ramp_s {
                    let (s, ds, _) = quintic(t / ramp_s);
                    (
                        omega * ramp_s * quintic_integral(t / ramp_s),
                        omega * s,
                        omega * ds / ramp_s,
                    )
                } else if ramp_s > 0.0 && t > duration_s - ramp_s {
                    let u = (duration_s - t) / ramp_s;
                    let (s, ds, _) = quintic(u);
                    (
                        total - omega * ramp_s * quintic_integral(u),
                        omega * s,
                        -omega * ds / ramp_s,
                    )
                } else {
                    (omega * ramp_s * 0.5 + omega * (t - ramp_s), omega, 0.0)
                };
                // Bearing from the centre: the start point is due south of it.
                let d = if clockwise { 1.0 } else { -1.0 };
                let th = std::f64::consts::PI + d * phi;
                let (sn, cs) = th.sin_cos();
                let centre = p0 + Vector3::new(radius_m, 0.0, 0.0);
                let k = climb_m / total;
                TrajectoryPoint {
                    pos_ned_m: centre + Vector3::new(radius_m * cs, radius_m * sn, -k * phi),
                    vel_ned_mps: Vector3::new(
                        -radius_m * sn * d * dphi,
                        radius_m * cs * d * dphi,
                        -k * dphi,
                    ),
                    acc_ned_mps2: Vector3::new(
                        -radius_m * (sn * d * ddphi + cs * dphi * dphi),
                        radius_m * (cs * d * ddphi - sn * dphi * dphi),
                        -k * ddphi,
                    ),
                    yaw_rad,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_like() -> Trajectory {
        Trajectory::new(
            Vector3::zeros(),
            0.0,
            &[
                Segment::Climb {
                    duration_s: 120.0,
                    height_m: 50.0,
                },
                Segment::Circle {
                    duration_s: 100.0,
                    radius_m: 10.0,
                    turns: 1.0,
                    ramp_s: 20.0,
                    climb_m: 5.0,
                    clockwise: true,
                },
                Segment::Hover { duration_s: 20.0 },
            ],
        )
    }

    #[test]
    fn velocity_and_acceleration_are_the_derivatives() {
        let tr = paper_like();
        let h = 1e-5;
        let mut t = 0.0;
        while t < 250.0 {
            let (a, b, c) = (tr.sample(t - h), tr.sample(t), tr.sample(t + h));
            let v = (c.pos_ned_m - a.pos_ned_m) / (2.0 * h);
            let acc = (c.vel_ned_mps - a.vel_ned_mps) / (2.0 * h);
            assert!(
                (v - b.vel_ned_mps).norm() < 1e-5,
                "t {t}: v {v} vs {}",
                b.vel_ned_mps
            );
            assert!(
                (acc - b.acc_ned_mps2).norm() < 1e-4,
                "t {t}: a {acc} vs {}",
                b.acc_ned_mps2
            );
            t += 0.37;
        }
    }

    #[test]
    fn continuous_at_segment_boundaries_and_at_rest_there() {
        let tr = paper_like();
        for t in [0.0, 120.0, 220.0, 240.0] {
            let (a, b) = (tr.sample(t - 1e-9), tr.sample(t + 1e-9));
            assert!((a.pos_ned_m - b.pos_ned_m).norm() < 1e-6, "t {t}");
            assert!(
                b.vel_ned_mps.norm() < 1e-6 && b.acc_ned_mps2.norm() < 1e-4,
                "t {t}"
            );
        }
    }

    #[test]
    fn shapes() {
        let tr = paper_like();
        assert_eq!(tr.duration_s(), 240.0);
        assert!((tr.sample(120.0).pos_ned_m - Vector3::new(0.0, 0.0, -50.0)).norm() < 1e-12);
        // One full turn brings it back over the start, 5 m higher; half way it is 2R north.
        assert!((tr.sample(220.0).pos_ned_m - Vector3::new(0.0, 0.0, -55.0)).norm() < 1e-9);
        let mid = tr.sample(170.0).pos_ned_m;
        assert!(
            (mid.x - 20.0).abs() < 1e-9 && (mid.z + 52.5).abs() < 1e-9,
            "{mid}"
        );
        // Radius stays R; speed in the middle is Ω R with Ω = 2π / (100 − 20).
        for t in [125.0, 150.0, 190.0, 215.0] {
            let p = tr.sample(t).pos_ned_m;
            assert!(((p - Vector3::new(10.0, 0.0, p.z)).norm() - 10.0).abs() < 1e-9);
        }
        let v = tr.sample(170.0).vel_ned_mps;
        assert!((v.xy().norm() - 10.0 * TAU / 80.0).abs() < 1e-9);
        // Clockwise seen from above: from south of the centre it heads west first.
        assert!(tr.sample(130.0).pos_ned_m.y < 0.0);
        // After the end it holds the last point; before the start, the first.
        assert_eq!(tr.sample(1000.0).pos_ned_m, tr.sample(240.0).pos_ned_m);
        assert_eq!(tr.sample(-5.0).pos_ned_m, Vector3::zeros());
    }
}
