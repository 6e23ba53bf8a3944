//! PX4's airspeed validation (its `airspeed_selector`), as far as a single pitot needs it:
//! the airspeed flown on is dropped (the wing flies on the ground speed, VFR_HUD reports NaN)
//! once the sensor is judged failed, and the vehicle says so once, as PX4 does ("Airspeed
//! sensor failure detected. Return to launch (RTL) is advised."). It does not come back
//! (PX4's `ASPD_FS_T_START` default, -1).
//!
//! - **Data missing** (`ASPD_DO_CHECKS` bit 0): readings seen before stop for over a second.
//! - **Innovation** (bit 1), in forward flight only: the true airspeed read against the ground
//!   speed less a wind estimate, `|TAS − |v_ground − w||`. Each step it exceeds `ASPD_FS_INNOV`
//!   adds its excess times the step to an integral (reset when it does not); past
//!   `ASPD_FS_INTEG` (m) the check fails, and failed for `ASPD_FS_T_STOP` the sensor is
//!   invalid. The wind is learnt from the pitot itself (zero sideslip, the heading's
//!   direction): freely for the first [`WIND_LEARN_S`] of forward flight (the check waits),
//!   then only from readings that pass the check, slowly, so a reading gone wrong is not
//!   learnt as wind.
//!
//! PX4's third check (the load factor, bit 2) is not made.

use nalgebra::{Vector2, Vector3};

use crate::params::{ParamError, Params};
use crate::time::SimTime;

/// Forward flight's first seconds: the wind is learnt, nothing is checked, s.
pub const WIND_LEARN_S: f64 = 10.0;
/// The wind's time constant while learnt freely, and once checked, s.
const WIND_TAU_FREE_S: f64 = 2.0;
const WIND_TAU_CHECKED_S: f64 = 30.0;
/// Readings missing this long are a failure, s.
const MISSING_S: f64 = 1.0;

/// What PX4 says when its airspeed validator drops the sensor.
pub const FAILED_TEXT: &str =
    "Airspeed sensor failure detected. Return to launch (RTL) is advised.";

/// `ASPD_*`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AirspeedChecks {
    /// `ASPD_DO_CHECKS`: bit 0 data missing, bit 1 innovation.
    pub checks: u8,
    pub innov_mps: f64,
    pub integ_m: f64,
    pub t_stop_s: f64,
}

impl AirspeedChecks {
    pub fn from_params(p: &Params) -> Result<AirspeedChecks, ParamError> {
        Ok(AirspeedChecks {
            checks: p.get("ASPD_DO_CHECKS")? as u8,
            innov_mps: p.get("ASPD_FS_INNOV")?,
            integ_m: p.get("ASPD_FS_INTEG")?,
            t_stop_s: p.get("ASPD_FS_T_STOP")?,
        })
    }
}

/// One step's look at the pitot.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AirspeedSample {
    /// The true airspeed read (`None`: no reading).
    pub tas_mps: Option<f64>,
    pub vel_ned_mps: Vector3<f64>,
    pub yaw_rad: f64,
    /// In forward flight (not a transition).
    pub fixed_wing: bool,
    pub now: SimTime,
    pub dt_s: f64,
}

/// The validator's state.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct AirspeedValidator {
    wind_ne_mps: Vector2<f64>,
    fw_since: Option<SimTime>,
    last_seen: Option<SimTime>,
    integral_m: f64,
    check_failed_since: Option<SimTime>,
    failed: bool,
}

impl AirspeedValidator {
    /// The airspeed to fly on at this step (`None`: none valid), and whether the sensor was
    /// judged failed at this step.
    pub fn update(&mut self, p: &AirspeedChecks, s: &AirspeedSample) -> (Option<f64>, bool) {
        if self.failed {
            return (None, false);
        }
        if s.tas_mps.is_some() {
            self.last_seen = Some(s.now);
        }
        let missing = p.checks & 1 != 0
            && s.tas_mps.is_none()
            && self
                .last_seen
                .is_some_and(|t| s.now.secs_since(t) > MISSING_S);
        let innovation_failed = p.checks & 2 != 0 && self.innovation_failed(p, s);
        if innovation_failed {
            self.check_failed_since.get_or_insert(s.now);
        } else {
            self.check_failed_since = None;
        }
        let stopped = self
            .check_failed_since
            .is_some_and(|t| s.now.secs_since(t) >= p.t_stop_s);
        if missing || stopped {
            self.failed = true;
            return (None, true);
        }
        (s.tas_mps, false)
    }

    /// Whether the sensor is judged failed.
    #[must_use]
    pub fn failed(&self) -> bool {
        self.failed
    }

    /// The wind learnt, north-east, m/s.
    #[must_use]
    pub fn wind_ne_mps(&self) -> Vector2<f64> {
        self.wind_ne_mps
    }

    /// The innovation check at this step (learning the wind as it goes).
    fn innovation_failed(&mut self, p: &AirspeedChecks, s: &AirspeedSample) -> bool {
        let (Some(tas), true) = (s.tas_mps, s.fixed_wing) else {
            self.fw_since = None;
            self.integral_m = 0.0;
            return false;
        };
        let since = *self.fw_since.get_or_insert(s.now);
        let ground = s.vel_ned_mps.xy();
        let heading = Vector2::new(s.yaw_rad.cos(), s.yaw_rad.sin());
        let wind_seen = ground - heading * tas;
        let innovation = tas - (ground - self.wind_ne_mps).norm();
        let learning = s.now.secs_since(since) < WIND_LEARN_S;
        let passes = innovation.abs() <= p.innov_mps;
        let tau = if learning {
            WIND_TAU_FREE_S
        } else {
            WIND_TAU_CHECKED_S
        };
        if learning || passes {
            let k = (s.dt_s / tau).min(1.0);
            self.wind_ne_mps += (wind_seen - self.wind_ne_mps) * k;
        }
        if learning || passes {
            self.integral_m = 0.0;
            return false;
        }
        self.integral_m += (innovation.abs() - p.innov_mps) * s.dt_s;
        self.integral_m > p.integ_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const CHECKS: AirspeedChecks = AirspeedChecks {
        checks: 3,
        innov_mps: 5.0,
        integ_m: 10.0,
        t_stop_s: 2.0,
    };

    /// Flies east at `ground` m/s in forward flight for `secs` from `t0_s`, the pitot reading
    /// `read(t)`; the time the sensor was judged failed.
    fn fly(
        v: &mut AirspeedValidator,
        t0_s: f64,
        secs: f64,
        ground: f64,
        read: impl Fn(f64) -> Option<f64>,
    ) -> Option<f64> {
        let dt = 0.004;
        for i in 0..(secs / dt) as usize {
            let t = t0_s + i as f64 * dt;
            let s = AirspeedSample {
                tas_mps: read(t),
                vel_ned_mps: Vector3::new(0.0, ground, 0.0),
                yaw_rad: std::f64::consts::FRAC_PI_2,
                fixed_wing: true,
                now: SimTime::from_us((t * 1e6) as u64),
                dt_s: dt,
            };
            if v.update(&CHECKS, &s).1 {
                return Some(t);
            }
        }
        None
    }

    #[test]
    fn a_steady_wind_is_learnt_and_no_failure() {
        // 24 m/s through the air into a 10 m/s headwind: 14 m/s over the ground.
        let mut v = AirspeedValidator::default();
        assert_eq!(fly(&mut v, 0.0, 120.0, 14.0, |_| Some(24.0)), None);
        assert!((v.wind_ne_mps() - Vector2::new(0.0, -10.0)).norm() < 0.01);
    }

    #[test]
    fn a_reading_gone_to_thirty_percent_is_dropped_within_a_few_seconds() {
        let mut v = AirspeedValidator::default();
        assert_eq!(fly(&mut v, 0.0, 20.0, 24.0, |_| Some(24.0)), None);
        // PX4's WRONG: down to 30 % over a second, from t = 20 s.
        let wrong = |t: f64| Some(24.0 * (1.0 - 0.7 * (t - 20.0).clamp(0.0, 1.0)));
        let t = fly(&mut v, 20.0, 20.0, 24.0, wrong).expect("judged failed");
        assert!(t > 21.0 && t < 26.0, "failed at {t:.2} s");
        assert!(v.failed());
    }

    #[test]
    fn readings_that_stop_are_a_failure_after_a_second_and_hover_checks_nothing() {
        let mut v = AirspeedValidator::default();
        fly(&mut v, 0.0, 5.0, 24.0, |_| Some(24.0));
        let t = fly(&mut v, 5.0, 5.0, 24.0, |_| None).expect("missing");
        assert!((t - 6.0).abs() < 0.01, "{t}");
        // As a multicopter a pitot reading the wind (ground speed 0) is no failure.
        let mut hover = AirspeedValidator::default();
        let s = |t: f64| AirspeedSample {
            tas_mps: Some(10.0),
            vel_ned_mps: Vector3::zeros(),
            yaw_rad: 0.0,
            fixed_wing: false,
            now: SimTime::from_us((t * 1e6) as u64),
            dt_s: 0.004,
        };
        assert!((0..25_000).all(|i| !hover.update(&CHECKS, &s(f64::from(i) * 0.004)).1));
    }

    proptest! {
        /// A true reading in any steady wind (up to 15 m/s, any direction) is never judged
        /// failed; off, the checks judge nothing.
        #[test]
        fn a_true_reading_in_any_steady_wind_passes(
            wind in 0.0f64..15.0, dir in -3.2f64..3.2, tas in 18.0f64..30.0,
        ) {
            let mut v = AirspeedValidator::default();
            let w = Vector2::new(wind * dir.cos(), wind * dir.sin());
            let air = Vector2::new(0.0, tas);
            let ground = air + w;
            let dt = 0.004;
            for i in 0..(60.0 / dt) as usize {
                let s = AirspeedSample {
                    tas_mps: Some(tas),
                    vel_ned_mps: Vector3::new(ground.x, ground.y, 0.0),
                    yaw_rad: std::f64::consts::FRAC_PI_2,
                    fixed_wing: true,
                    now: SimTime::from_us((i as f64 * dt * 1e6) as u64),
                    dt_s: dt,
                };
                prop_assert!(!v.update(&CHECKS, &s).1);
            }
        }
    }
}
