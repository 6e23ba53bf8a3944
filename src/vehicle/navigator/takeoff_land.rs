//! Take-off and landing setpoints. A take-off is a climb to a point ([`super::Task::Takeoff`],
//! flown by the same carrot as a hold); a landing keeps the carrot just below the vehicle so
//! it descends at the land speed over a fixed point until the land detector says landed.

use nalgebra::Vector3;

use super::Navigator;
use crate::control::Setpoint;

impl Navigator {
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
        c.x = xy.0;
        c.y = xy.1;
        // Keep the carrot just below the vehicle so it descends at the land speed.
        c.z = (c.z + land_mps * dt_s).min(here.z + 1.0);
        // No horizontal position (NaN xy: a GPS failure) is no horizontal velocity either:
        // level, and drift (PX4's DESCEND).
        let v_xy = if xy.0.is_finite() && xy.1.is_finite() {
            0.0
        } else {
            f64::NAN
        };
        Setpoint {
            pos_ned_m: *c,
            vel_ned_mps: Vector3::new(v_xy, v_xy, land_mps),
            acc_ned_mps2: Vector3::zeros(),
            yaw_rad: yaw,
        }
    }
}
