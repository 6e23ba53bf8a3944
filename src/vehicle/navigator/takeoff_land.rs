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
        let c = self.carrot.get_or_insert(*here);
        // No horizontal position (NaN xy: a GPS failure) is no horizontal velocity either:
        // level, and drift (PX4's DESCEND).
        if !(xy.0.is_finite() && xy.1.is_finite()) {
            c.x = xy.0;
            c.y = xy.1;
            c.z = (c.z + land_mps * dt_s).min(here.z + 1.0);
            return Setpoint {
                pos_ned_m: *c,
                vel_ned_mps: Vector3::new(f64::NAN, f64::NAN, land_mps),
                acc_ned_mps2: Vector3::zeros(),
                yaw_rad: yaw,
            };
        }
        let to = Vector3::new(xy.0 - c.x, xy.1 - c.y, 0.0);
        if to.norm() > LAND_XY_REACHED_M {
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
        Setpoint {
            pos_ned_m: *c,
            vel_ned_mps: Vector3::new(0.0, 0.0, land_mps),
            acc_ned_mps2: Vector3::zeros(),
            yaw_rad: yaw,
        }
    }
}
