//! Lateral guidance: PX4's L1 (Park, Deyst & How, 2004) for straight legs and loiter circles.
//! The L1 distance `L = ζ T V / π`, the lateral acceleration `a = 4 ζ² V² sin η / L` with `η`
//! the angle from the ground course to the L1 point; the bank `φ = atan(a / g)`. Local NED;
//! only north and east are used.

use nalgebra::Vector2;

use crate::control::wrap_pi;

/// `FW_L1_PERIOD`, `FW_L1_DAMPING`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct L1Params {
    pub period_s: f64,
    pub damping: f64,
}

impl L1Params {
    /// The L1 distance at ground speed `v`.
    #[must_use]
    pub fn distance_m(&self, v_mps: f64) -> f64 {
        (self.damping * self.period_s * v_mps.max(3.0) / std::f64::consts::PI).max(1.0)
    }
}

/// What the guidance steers along.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Path {
    /// The straight line from `from` through `to` (north, east).
    Line {
        from: Vector2<f64>,
        to: Vector2<f64>,
    },
    /// A circle; `clockwise` seen from above.
    Loiter {
        centre: Vector2<f64>,
        radius_m: f64,
        clockwise: bool,
    },
}

/// Lateral acceleration (m/s², positive to the right of the course) that steers onto `path`.
#[must_use]
pub fn lateral_accel(p: &L1Params, path: &Path, pos: &Vector2<f64>, vel: &Vector2<f64>) -> f64 {
    let v = vel.norm().max(3.0);
    let course = if vel.norm() > 1.0 {
        vel.y.atan2(vel.x)
    } else {
        0.0
    };
    let l1 = p.distance_m(v);
    let k = 4.0 * p.damping * p.damping;
    let steer = |desired: f64| {
        let eta = wrap_pi(desired - course)
            .clamp(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        k * v * v / l1 * eta.sin()
    };
    match *path {
        Path::Line { from, to } => {
            let ab = to - from;
            if ab.norm() < 1e-6 {
                return steer((to - pos).y.atan2((to - pos).x));
            }
            let u = ab / ab.norm();
            let d = pos - from;
            // Positive: right of the line.
            let cross = u.x * d.y - u.y * d.x;
            let eta1 = (cross / l1).clamp(-1.0, 1.0).asin();
            steer(u.y.atan2(u.x) - eta1)
        }
        Path::Loiter {
            centre,
            radius_m,
            clockwise,
        } => {
            let dir = if clockwise { 1.0 } else { -1.0 };
            let r = pos - centre;
            let dist = r.norm().max(1e-6);
            let out = r.y.atan2(r.x);
            if dist > radius_m + l1 {
                // Far: head for the tangent point.
                let to_centre = (-r.y).atan2(-r.x);
                return steer(to_centre - dir * (radius_m / dist).clamp(-1.0, 1.0).asin());
            }
            // On the circle: its tangent, turned in or out by the radius error.
            let err = (dist - radius_m) / (0.5 * l1);
            let desired = out + dir * (std::f64::consts::FRAC_PI_2 + err.atan());
            dir * v * v / radius_m.max(1.0) + steer(desired)
        }
    }
}

/// The bank that makes `accel` (m/s²) in a level turn, limited to `limit_rad`.
#[must_use]
pub fn bank_for(accel_mps2: f64, g: f64, limit_rad: f64) -> f64 {
    (accel_mps2 / g).atan().clamp(-limit_rad, limit_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: L1Params = L1Params {
        period_s: 20.0,
        damping: 0.75,
    };

    #[test]
    fn on_the_line_and_along_it_there_is_nothing_to_do() {
        let path = Path::Line {
            from: Vector2::new(0.0, 0.0),
            to: Vector2::new(1000.0, 0.0),
        };
        let a = lateral_accel(
            &P,
            &path,
            &Vector2::new(100.0, 0.0),
            &Vector2::new(24.0, 0.0),
        );
        assert!(a.abs() < 1e-9);
        // Right of the line (east of a northbound leg): turn left.
        let a = lateral_accel(
            &P,
            &path,
            &Vector2::new(100.0, 30.0),
            &Vector2::new(24.0, 0.0),
        );
        assert!(a < 0.0);
        let a = lateral_accel(
            &P,
            &path,
            &Vector2::new(100.0, -30.0),
            &Vector2::new(24.0, 0.0),
        );
        assert!(a > 0.0);
    }

    #[test]
    fn on_the_circle_it_asks_the_centripetal_acceleration() {
        let path = Path::Loiter {
            centre: Vector2::zeros(),
            radius_m: 80.0,
            clockwise: true,
        };
        // North of the centre flying east: clockwise, on the circle.
        let a = lateral_accel(
            &P,
            &path,
            &Vector2::new(80.0, 0.0),
            &Vector2::new(0.0, 24.0),
        );
        assert!((a - 24.0 * 24.0 / 80.0).abs() < 1e-6, "{a}");
    }

    #[test]
    fn a_simulated_point_mass_converges_onto_the_line_and_the_circle() {
        for path in [
            Path::Line {
                from: Vector2::new(0.0, 0.0),
                to: Vector2::new(0.0, 5000.0),
            },
            Path::Loiter {
                centre: Vector2::new(300.0, 0.0),
                radius_m: 100.0,
                clockwise: false,
            },
        ] {
            let (mut pos, mut vel) = (Vector2::new(-150.0, 0.0), Vector2::new(24.0, 0.0));
            for _ in 0..20_000 {
                let a = lateral_accel(&P, &path, &pos, &vel);
                let bank = bank_for(a, 9.81, 0.6);
                let right = Vector2::new(-vel.y, vel.x) / vel.norm();
                vel += right * 9.81 * bank.tan() * 0.01;
                vel = vel / vel.norm() * 24.0;
                pos += vel * 0.01;
            }
            let err = match path {
                Path::Line { .. } => pos.x.abs(),
                Path::Loiter {
                    centre, radius_m, ..
                } => ((pos - centre).norm() - radius_m).abs(),
            };
            assert!(err < 3.0, "{path:?}: {err}");
        }
    }

    proptest::proptest! {
        #[test]
        fn the_demand_is_finite(px in -1e4f64..1e4, py in -1e4f64..1e4, vx in -50.0f64..50.0, vy in -50.0f64..50.0, r in 0.0f64..500.0) {
            for path in [Path::Line { from: Vector2::zeros(), to: Vector2::new(px * 0.1, 0.0) }, Path::Loiter { centre: Vector2::zeros(), radius_m: r, clockwise: true }] {
                proptest::prop_assert!(lateral_accel(&P, &path, &Vector2::new(px, py), &Vector2::new(vx, vy)).is_finite());
            }
        }
    }
}
