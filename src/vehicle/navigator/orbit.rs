//! PX4's orbit (MAV_CMD_DO_ORBIT): fly to the nearest point of a circle about a centre, then
//! round it at a tangential speed, clockwise for a positive radius, the heading as the
//! command's ORBIT_YAW_BEHAVIOUR asks. The speed is limited so that the centripetal
//! acceleration stays within [`ORBIT_ACC_MAX_MPS2`] and the cruise speed.

use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;

use super::{NavInput, Navigator};
use crate::control::{Setpoint, wrap_pi};

/// Largest centripetal acceleration on the circle, m/s² (a gentle bank, about 12°).
pub const ORBIT_ACC_MAX_MPS2: f64 = 2.0;
/// Radii PX4 accepts (MC_ORBIT_RAD_MAX's default), m.
pub const ORBIT_RADIUS_M: std::ops::RangeInclusive<f64> = 1.0..=1000.0;

/// ORBIT_YAW_BEHAVIOUR.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum OrbitYaw {
    FrontToCentre,
    InitialHeading,
    Uncontrolled,
    FrontTangent,
}

impl OrbitYaw {
    /// From the command's parameter 3 (NaN: the default, front to the centre; 4 "RC
    /// controlled" has no sticks here and holds the heading as 2 does).
    #[must_use]
    pub fn of(v: Option<f64>) -> OrbitYaw {
        match v.map(|x| x as i64) {
            Some(1) => OrbitYaw::InitialHeading,
            Some(2 | 4) => OrbitYaw::Uncontrolled,
            Some(3) => OrbitYaw::FrontTangent,
            _ => OrbitYaw::FrontToCentre,
        }
    }
}

/// An orbit: its circle, speed and heading, and how far round the vehicle is.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Orbit {
    /// Local NED; z is the orbit's height.
    pub centre: Vector3<f64>,
    /// > 0.
    pub radius_m: f64,
    pub clockwise: bool,
    pub speed_mps: f64,
    pub yaw: OrbitYaw,
    /// The heading when the command came (OrbitYaw::InitialHeading).
    pub initial_yaw_rad: f64,
    /// On the circle at this angle (from north, towards east); `None` while approaching.
    pub angle_rad: Option<f64>,
}

impl Orbit {
    /// DO_ORBIT's orbit about `centre`, from what it asked (radius signed, positive clockwise;
    /// `None`: `current`'s or 10 m; tangential speed, `None`: `current`'s or 1 m/s;
    /// ORBIT_YAW_BEHAVIOUR, `None`: `current`'s or front to the centre) and the heading now.
    /// Err: the radius is out of range.
    pub fn commanded(
        centre: Vector3<f64>,
        (radius_m, speed_mps, yaw): (Option<f64>, Option<f64>, Option<f64>),
        current: Option<Orbit>,
        yaw_now_rad: f64,
    ) -> Result<Orbit, String> {
        let radius = radius_m.unwrap_or(current.map_or(10.0, |o| o.signed_radius_m()));
        if !ORBIT_RADIUS_M.contains(&radius.abs()) {
            return Err(format!("orbit radius {radius} m out of range"));
        }
        let held = current.map_or(OrbitYaw::FrontToCentre, |o| o.yaw);
        Ok(Orbit {
            centre,
            radius_m: radius.abs(),
            clockwise: radius > 0.0,
            speed_mps: speed_mps
                .unwrap_or(current.map_or(1.0, |o| o.speed_mps))
                .abs(),
            yaw: yaw.map_or(held, |y| OrbitYaw::of(Some(y))),
            initial_yaw_rad: yaw_now_rad,
            angle_rad: None,
        })
    }

    /// The signed radius ORBIT_EXECUTION_STATUS reports (positive: clockwise).
    #[must_use]
    pub fn signed_radius_m(&self) -> f64 {
        if self.clockwise {
            self.radius_m
        } else {
            -self.radius_m
        }
    }
}

impl Navigator {
    /// One step of an orbit: the setpoint and the orbit's new state.
    /// The orbit being flown, if the task is one.
    #[must_use]
    pub fn orbit(&self) -> Option<Orbit> {
        match self.task {
            super::Task::Orbit(o) => Some(o),
            _ => None,
        }
    }

    /// An orbit on the wing (PX4's fixed-wing orbit): the circle itself is the path, at the
    /// orbit's height; the tangential speed is the wing's.
    pub(super) fn wing_orbit(&mut self, o: &Orbit, inp: &NavInput) -> Setpoint {
        self.wing_path = Some(crate::control::fixedwing::guidance::Path::Loiter {
            centre: o.centre.xy(),
            radius_m: o.radius_m,
            clockwise: o.clockwise,
        });
        Setpoint::hold(o.centre, inp.yaw_rad)
    }

    pub(super) fn orbit_step(&mut self, o: Orbit, inp: &NavInput) -> (Setpoint, Orbit) {
        let here = inp.here;
        let r = here.xy() - o.centre.xy();
        let angle_here = if r.norm() < 1e-3 { 0.0 } else { r.y.atan2(r.x) };
        let speed = o
            .speed_mps
            .min(self.limits.cruise_mps)
            .min((o.radius_m * ORBIT_ACC_MAX_MPS2).sqrt());
        let dir = if o.clockwise { 1.0 } else { -1.0 };
        let on_circle =
            |a: f64| o.centre + Vector3::new(o.radius_m * a.cos(), o.radius_m * a.sin(), 0.0);
        let Some(angle) = o.angle_rad else {
            // Approach the nearest point of the circle, at the orbit's height.
            let entry = on_circle(angle_here);
            let mut sp = self.chase(&entry, &here, inp.dt_s, inp.yaw_rad, self.limits.cruise_mps);
            sp.yaw_rad = self.orbit_yaw(&o, angle_here, dir, inp.yaw_rad);
            // On the circle within a metre (the entry moves with the vehicle, so the carrot
            // never settles on it as `at` asks of a fixed point: at 5 m/s it crept for 20 s).
            let d = entry - here;
            let on = d.xy().norm() < 1.0 && d.z.abs() < self.limits.mc_alt_accept_m;
            let next = Orbit {
                angle_rad: on.then_some(angle_here),
                ..o
            };
            return (sp, next);
        };
        let w = speed / o.radius_m;
        let angle = (angle + dir * w * inp.dt_s).rem_euclid(TAU);
        let (s, c) = angle.sin_cos();
        let pos = on_circle(angle);
        self.carrot = Some(pos);
        let sp = Setpoint {
            pos_ned_m: pos,
            vel_ned_mps: Vector3::new(-s, c, 0.0) * (dir * speed),
            acc_ned_mps2: -Vector3::new(c, s, 0.0) * (speed * w),
            yaw_rad: self.orbit_yaw(&o, angle, dir, inp.yaw_rad),
        };
        (
            sp,
            Orbit {
                angle_rad: Some(angle),
                ..o
            },
        )
    }

    fn orbit_yaw(&self, o: &Orbit, angle: f64, dir: f64, yaw_now: f64) -> f64 {
        match o.yaw {
            OrbitYaw::FrontToCentre => wrap_pi(angle + PI),
            OrbitYaw::FrontTangent => wrap_pi(angle + dir * PI / 2.0),
            OrbitYaw::InitialHeading => o.initial_yaw_rad,
            OrbitYaw::Uncontrolled => yaw_now,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::SimTime;
    use crate::vehicle::navigator::{NavLimits, Task};
    use mission::geo::DEFAULT_HOME;

    fn limits() -> NavLimits {
        NavLimits {
            cruise_mps: 5.0,
            ..crate::vehicle::navigator::tests::LIMITS
        }
    }

    /// Flies a perfect follower of the setpoints (the vehicle is where the setpoint is).
    #[test]
    fn it_goes_to_the_circle_then_rounds_it_clockwise_facing_the_centre() {
        let mut nav = Navigator::new(limits());
        let centre = Vector3::new(20.0, 0.0, -10.0);
        let orbit = Orbit {
            centre,
            radius_m: 10.0,
            clockwise: true,
            speed_mps: 2.0,
            yaw: OrbitYaw::FrontToCentre,
            initial_yaw_rad: 0.0,
            angle_rad: None,
        };
        let mut here = Vector3::new(0.0, 0.0, -10.0);
        nav.start(Task::Orbit(orbit), &here);
        let mut last_angle = None;
        let mut turned = 0.0;
        for k in 0..25_000u64 {
            let inp = NavInput {
                here,
                vel_ned_mps: Vector3::zeros(),
                landed: false,
                home: Vector3::zeros(),
                origin: DEFAULT_HOME,
                now: SimTime::from_us(k * 4000),
                dt_s: 0.004,
                yaw_rad: 0.0,
                vtol: crate::vehicle::navigator::VtolNav::default(),
            };
            let (sp, _) = nav.step(&inp);
            here = sp.pos_ned_m;
            let Task::Orbit(o) = nav.task() else {
                panic!("still orbiting")
            };
            if let (Some(a), Some(b)) = (last_angle, o.angle_rad) {
                let d: f64 = b - a;
                turned += wrap_pi(d);
                // On the circle, at the speed asked, facing the centre.
                assert!(((here - centre).xy().norm() - 10.0).abs() < 1e-6);
                assert!((sp.vel_ned_mps.norm() - 2.0).abs() < 1e-9);
                let to_centre = (centre - here).xy();
                let facing = nalgebra::Vector2::new(sp.yaw_rad.cos(), sp.yaw_rad.sin());
                assert!((facing.dot(&to_centre) / to_centre.norm() - 1.0).abs() < 1e-6);
            }
            last_angle = o.angle_rad;
        }
        // Entered at the nearest point (due south of the centre), clockwise (angle growing):
        // 100 s, less the 10 m approach (about 3 s): 194 m at 2 m/s on a 62.8 m circle is 3.09
        // turns.
        assert!(turned > 3.0 * TAU && turned < 3.15 * TAU, "{turned}");
    }

    #[test]
    fn the_speed_keeps_the_centripetal_limit() {
        let mut nav = Navigator::new(limits());
        let centre = Vector3::new(0.0, 0.0, -10.0);
        let o = Orbit {
            centre,
            radius_m: 2.0,
            clockwise: false,
            speed_mps: 50.0,
            yaw: OrbitYaw::Uncontrolled,
            initial_yaw_rad: 0.3,
            angle_rad: Some(0.0),
        };
        let inp = NavInput {
            here: centre + Vector3::new(2.0, 0.0, 0.0),
            vel_ned_mps: Vector3::zeros(),
            landed: false,
            home: Vector3::zeros(),
            origin: DEFAULT_HOME,
            now: SimTime::ZERO,
            dt_s: 0.004,
            yaw_rad: 0.3,
            vtol: crate::vehicle::navigator::VtolNav::default(),
        };
        let (sp, next) = nav.orbit_step(o, &inp);
        assert!((sp.vel_ned_mps.norm() - (2.0 * ORBIT_ACC_MAX_MPS2).sqrt()).abs() < 1e-9);
        assert!(
            sp.vel_ned_mps.y < 0.0,
            "counter-clockwise from north is west"
        );
        assert!(next.angle_rad.expect("on the circle") > PI);
        assert_eq!(sp.yaw_rad, 0.3);
    }
}
