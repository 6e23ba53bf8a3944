//! Take-off and landing setpoints. A take-off is a climb to a point ([`super::Task::Takeoff`],
//! flown by the same carrot as a hold); a landing keeps the carrot just below the vehicle so
//! it descends at the land speed over a fixed point until the land detector says landed.

use nalgebra::Vector3;

use super::Navigator;
use crate::control::Setpoint;

/// The land point nearer than this (the carrot to it), the descent begins, m.
const LAND_XY_REACHED_M: f64 = 0.05;

impl Navigator {
    /// The landing setpoint over `xy` (NaN: no horizontal position, drift). A landing begun
    /// away from its point (at speed: the point is the braking stop point, PX4's) brakes into
    /// it first, the carrot going there as into a hold, and descends once there: descending at
    /// once from a low height, the vehicle touched down still swinging back to the point (2 m/s
    /// sideways from 1.5 m, a tip-over).
    pub(super) fn descend(
        &mut self,
        xy: (f64, f64),
        here: &Vector3<f64>,
        dt_s: f64,
        yaw: f64,
    ) -> Setpoint {
        let land_mps = self.limits.land_mps;
        self.landing = true;
        // No horizontal position (NaN xy: a GPS failure) is no horizontal velocity either:
        // level, and drift (PX4's DESCEND).
        let has_xy = xy.0.is_finite() && xy.1.is_finite();
        let c = self.carrot.get_or_insert(*here);
        if has_xy && Vector3::new(xy.0 - c.x, xy.1 - c.y, 0.0).norm() > LAND_XY_REACHED_M {
            // Not over the point yet: brake into it at the height the carrot has. (A NaN
            // carrot, left by a descent without a position, is put on the point at once.)
            let target = Vector3::new(xy.0, xy.1, c.z);
            let speed = self.limits.cruise_mps;
            return self.chase(&target, here, dt_s, yaw, speed);
        }
        c.x = xy.0;
        c.y = xy.1;
        // Keep the carrot just below the vehicle so it descends at the land speed.
        c.z = (c.z + land_mps * dt_s).min(here.z + 1.0);
        let v_xy = if has_xy { 0.0 } else { f64::NAN };
        Setpoint {
            pos_ned_m: *c,
            vel_ned_mps: Vector3::new(v_xy, v_xy, land_mps),
            acc_ned_mps2: Vector3::zeros(),
            yaw_rad: yaw,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::Task;
    use super::super::tests::{LIMITS, input_at};
    use super::*;

    #[test]
    fn a_landing_begun_away_from_its_point_brakes_into_it_before_it_descends() {
        // The carrot 6 m short of the land point, 1.5 m up: level until over the point, then
        // down at the land speed.
        let mut nav = Navigator::new(LIMITS);
        let start = Vector3::new(-6.0, 0.0, -1.5);
        nav.start(Task::Land { xy: (0.0, 0.0) }, &start);
        let mut here = start;
        let mut over_at = None;
        for i in 0..5000u64 {
            let (sp, _) = nav.step(&input_at(here, (i + 1) * 4000));
            let over = sp.pos_ned_m.xy().norm() <= LAND_XY_REACHED_M;
            if over_at.is_none() && !over {
                assert!((sp.pos_ned_m.z - start.z).abs() < 1e-9, "{i}: {sp:?}");
            }
            if over {
                over_at.get_or_insert(i);
            }
            here = sp.pos_ned_m;
            if here.z >= 0.0 {
                break;
            }
        }
        assert!(
            over_at.is_some_and(|i| i > 100),
            "braked into it: {over_at:?}"
        );
        assert!(
            here.z >= 0.0 && here.xy().norm() < 1e-6,
            "landed on it: {here}"
        );
    }
}
