//! PX4's follow-target mode (AUTO, sub-mode FOLLOW_TARGET): the vehicle keeps `FLW_TGT_DST`
//! from a target that a ground station reports in FOLLOW_TARGET messages, at `FLW_TGT_FA` from
//! the target's course (0 in front, 90 to its right, 180 behind), `FLW_TGT_HT` above home (or
//! above the target: `FLW_TGT_ALT_M` 2), its nose to the target.
//!
//! The target estimate is a fixed-gain filter (gain `1 − FLW_TGT_RS`: 0 follows each report,
//! nearer 1 smooths more) of position and velocity, propagated between reports; the velocity
//! comes from the report when it says it has one (`est_capabilities` bit 1, as MAVSDK does not
//! set it for its position-only reports), else from successive positions. When the course
//! changes, the follow point goes round the target at no more than `FLW_TGT_MAX_VEL` (0: at
//! once). A target silent for [`TARGET_TIMEOUT_S`] of sim time is lost: the vehicle holds where
//! it is until reports come again. Terrain following (`FLW_TGT_ALT_M` 1) has no terrain here:
//! it flies as 0.

use nalgebra::Vector3;

use super::{NavInput, Navigator};
use crate::control::{Setpoint, wrap_pi};
use crate::params::{ParamError, Params};
use crate::time::SimTime;
use ::mission::geo::Geo;

/// A target silent this long (sim time) is lost, s.
pub const TARGET_TIMEOUT_S: f64 = 3.0;
/// Below this speed the target's course is not updated, m/s.
const COURSE_MIN_SPEED_MPS: f64 = 0.5;
/// Nearer than this, the nose is not turned to the target, m.
const YAW_MIN_DISTANCE_M: f64 = 1.0;
/// PX4's minimum safety altitude above home (`MINIMUM_SAFETY_ALTITUDE`), m. Below it PX4
/// stops horizontally and climbs at [`EMERGENCY_ASCENT_MPS`] (its emergency ascent); so does
/// this vehicle, the ascent latched until [`ASCENT_RELEASE_M`] above it.
pub const MIN_SAFETY_ALT_M: f64 = 1.0;
/// PX4's `EMERGENCY_ASCENT_SPEED`, m/s.
pub const EMERGENCY_ASCENT_MPS: f64 = 0.5;
/// The emergency ascent ends this far above the safety altitude, m (a latch: a vehicle
/// hovering at the threshold would stop and go at each crossing).
pub const ASCENT_RELEASE_M: f64 = 0.25;
/// The follow altitude is never lower than this above home, m: the safety altitude and a
/// margin. PX4 flies the follow altitude it is asked for, so a target reported at or below
/// home's ground (MAVSDK's example: `FLW_TGT_ALT_M` 2, the target 8 m below home, height 8 m)
/// has it go down to the safety altitude and stop and go there, ascent after ascent. Here the
/// follow altitude is clamped above the safety altitude by a margin bigger than the loop's
/// settling and the estimate's noise (0.2 m measured), so the ascent is the exception it is
/// meant to be. Flown at the safety altitude itself (the clamp before), the vehicle dipped
/// under it every few steps and went after the target in fits.
pub const MIN_FOLLOW_ALT_M: f64 = MIN_SAFETY_ALT_M + 0.5;
/// PX4's `ALT_ACCEPTANCE_THRESHOLD`, m: farther than this from the follow altitude, the
/// vehicle only climbs or descends; it moves horizontally once within it.
pub const ALT_ACCEPT_M: f64 = 3.0;

/// FLW_TGT_*.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FollowParams {
    pub height_m: f64,
    pub distance_m: f64,
    pub angle_rad: f64,
    /// FLW_TGT_ALT_M: true = 3D (height above the target), false = above home.
    pub above_target: bool,
    /// 0: no limit.
    pub max_tangential_mps: f64,
    pub responsiveness: f64,
}

impl FollowParams {
    pub fn from_params(p: &Params) -> Result<FollowParams, ParamError> {
        Ok(FollowParams {
            height_m: p.get("FLW_TGT_HT")?,
            distance_m: p.get("FLW_TGT_DST")?,
            angle_rad: p.get("FLW_TGT_FA")?.to_radians(),
            above_target: p.get("FLW_TGT_ALT_M")? == 2.0,
            max_tangential_mps: p.get("FLW_TGT_MAX_VEL")?,
            responsiveness: p.get("FLW_TGT_RS")?,
        })
    }
}

impl FollowParams {
    /// PX4's defaults.
    pub const PX4: FollowParams = FollowParams {
        height_m: 8.0,
        distance_m: 8.0,
        angle_rad: std::f64::consts::PI,
        above_target: false,
        max_tangential_mps: 5.0,
        responsiveness: 0.1,
    };
}

/// One FOLLOW_TARGET report, in local NED.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TargetFix {
    pub pos_ned_m: Vector3<f64>,
    pub vel_ned_mps: Option<Vector3<f64>>,
    pub time: SimTime,
}

/// The shortest time over which a velocity is taken from two reported positions, s. MAVSDK
/// re-sends its last target position once a wall second and sends a new one at once, so an
/// old and a new report can arrive 10 ms apart (its timestamps are 0: arrival is all there
/// is): their difference over 10 ms read as a velocity of hundreds of m/s, and the follow
/// setpoint ran away with it.
const VEL_BASELINE_S: f64 = 0.5;

/// The target as estimated at `time`.
#[derive(Copy, Clone, Debug, PartialEq)]
struct Estimate {
    pos_ned_m: Vector3<f64>,
    vel_ned_mps: Vector3<f64>,
    time: SimTime,
    /// The report the next position-difference velocity is taken from (position, time).
    anchor: (Vector3<f64>, SimTime),
}

impl Estimate {
    fn first(fix: &TargetFix) -> Estimate {
        Estimate {
            pos_ned_m: fix.pos_ned_m,
            vel_ned_mps: fix.vel_ned_mps.unwrap_or_else(Vector3::zeros),
            time: fix.time,
            anchor: (fix.pos_ned_m, fix.time),
        }
    }

    /// Propagated to `now`, at most [`TARGET_TIMEOUT_S`] on (past it the target is lost).
    fn at(&self, now: SimTime) -> Vector3<f64> {
        let dt = now.secs_since(self.time).clamp(0.0, TARGET_TIMEOUT_S);
        self.pos_ned_m + self.vel_ned_mps * dt
    }

    /// The estimate with a new report folded in (gain `k`).
    fn update(&self, fix: &TargetFix, k: f64) -> Estimate {
        let dt = fix.time.secs_since(self.time);
        if dt <= 0.0 {
            return *self;
        }
        let predicted = self.at(fix.time);
        let pos = predicted + (fix.pos_ned_m - predicted) * k;
        let (anchor_pos, anchor_time) = self.anchor;
        let since_anchor = fix.time.secs_since(anchor_time);
        let (measured_vel, anchor) = match fix.vel_ned_mps {
            Some(v) => (Some(v), (fix.pos_ned_m, fix.time)),
            None if since_anchor >= VEL_BASELINE_S => (
                Some((fix.pos_ned_m - anchor_pos) / since_anchor),
                (fix.pos_ned_m, fix.time),
            ),
            None => (None, self.anchor),
        };
        Estimate {
            pos_ned_m: pos,
            vel_ned_mps: measured_vel.map_or(self.vel_ned_mps, |m| {
                self.vel_ned_mps + (m - self.vel_ned_mps) * k
            }),
            time: fix.time,
            anchor,
        }
    }
}

/// Following: the target estimate and where round it the vehicle is.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Follow {
    estimate: Option<Estimate>,
    course_rad: Option<f64>,
    /// Bearing of the follow point from the target (from north, towards east).
    angle_rad: Option<f64>,
    /// In PX4's emergency ascent (below the safety altitude, until the release height).
    ascending: bool,
    /// Where the vehicle stops while it does not follow (the target lost, or the ascent):
    /// its braking stop point when it stopped following (PX4: no horizontal position, zero
    /// velocity), not the last follow setpoint, which the vehicle swung back to.
    stop: Option<Vector3<f64>>,
}

impl Follow {
    pub const NEW: Follow = Follow {
        estimate: None,
        course_rad: None,
        angle_rad: None,
        ascending: false,
        stop: None,
    };

    /// Whether a target is being followed now (reported within the timeout).
    #[must_use]
    pub fn tracking(&self, now: SimTime) -> bool {
        self.estimate
            .is_some_and(|e| now.secs_since(e.time) <= TARGET_TIMEOUT_S)
    }

    /// The target's estimated position now.
    #[must_use]
    pub fn target(&self, now: SimTime) -> Option<Vector3<f64>> {
        self.estimate.map(|e| e.at(now))
    }
}

impl Navigator {
    /// A FOLLOW_TARGET report (kept whatever the task: following starts from the latest).
    pub fn follow_report(&mut self, fix: TargetFix) {
        self.follow_fix = Some(fix);
    }

    /// A FOLLOW_TARGET report `at` (AMSL), its velocity NED if it says, into local NED about
    /// `home`.
    pub fn follow_report_at(&mut self, home: &Geo, at: &Geo, vel: Option<[f64; 3]>, now: SimTime) {
        self.follow_report(TargetFix {
            pos_ned_m: home.ned_to(at),
            vel_ned_mps: vel.map(Vector3::from),
            time: now,
        });
    }

    /// One step of following: the setpoint and the new state.
    pub(super) fn follow_step(&mut self, f: Follow, inp: &NavInput) -> (Setpoint, Follow) {
        let p = self.limits.follow;
        let mut f = f;
        if let Some(fix) = self.follow_fix
            && f.estimate.is_none_or(|e| fix.time > e.time)
            && inp.now.secs_since(fix.time) <= TARGET_TIMEOUT_S
        {
            let k = (1.0 - p.responsiveness).clamp(0.05, 1.0);
            f.estimate = Some(match (f.estimate, f.tracking(inp.now)) {
                (Some(e), true) => e.update(&fix, k),
                _ => Estimate::first(&fix),
            });
        }
        let here = inp.here;
        let height_m = inp.home.z - here.z;
        if height_m < MIN_SAFETY_ALT_M {
            f.ascending = true;
        } else if height_m >= MIN_SAFETY_ALT_M + ASCENT_RELEASE_M {
            f.ascending = false;
        }
        let tracked = f.estimate.filter(|_| f.tracking(inp.now));
        let Some(e) = tracked.filter(|_| !f.ascending) else {
            // No target (yet, or any more), or too low: stop where braking takes it (and
            // climb, in the ascent).
            let stop = *f.stop.get_or_insert_with(|| {
                self.carrot = Some(here);
                super::hold::stop_point(&here, &inp.vel_ned_mps)
            });
            let sp = self.follow_stopped(stop, f.ascending, inp);
            if f.ascending {
                // Held where the climb has got to, if the ascent ends with no target.
                f.stop = Some(Vector3::new(stop.x, stop.y, sp.pos_ned_m.z));
            }
            return (sp, f);
        };
        f.stop = None;
        self.follow_target(e, f, inp)
    }

    /// Stopped at `stop`; in the emergency ascent, climbing at [`EMERGENCY_ASCENT_MPS`].
    fn follow_stopped(&mut self, stop: Vector3<f64>, ascending: bool, inp: &NavInput) -> Setpoint {
        let here = inp.here;
        if !ascending {
            let speed = self.limits.cruise_mps;
            return self.chase(&stop, &here, inp.dt_s, inp.yaw_rad, speed);
        }
        let mut sp = self.chase(
            &Vector3::new(stop.x, stop.y, here.z),
            &here,
            inp.dt_s,
            inp.yaw_rad,
            self.limits.cruise_mps,
        );
        let c = self.carrot.get_or_insert(here);
        c.z = c.z.min(here.z) - EMERGENCY_ASCENT_MPS * inp.dt_s;
        sp.pos_ned_m.z = c.z;
        sp.vel_ned_mps.z = -EMERGENCY_ASCENT_MPS;
        sp
    }

    /// Following the target estimated as `e`.
    fn follow_target(&mut self, e: Estimate, f: Follow, inp: &NavInput) -> (Setpoint, Follow) {
        let p = self.limits.follow;
        let mut f = f;
        let here = inp.here;
        let target = e.at(inp.now);
        let v = e.vel_ned_mps;
        let from_target = here.xy() - target.xy();
        // The first step: round the target from where the vehicle is, not a swing to behind it.
        let angle_now = f.angle_rad.unwrap_or(if from_target.norm() > 1e-3 {
            from_target.y.atan2(from_target.x)
        } else {
            0.0
        });
        if v.xy().norm() > COURSE_MIN_SPEED_MPS {
            f.course_rad = Some(v.y.atan2(v.x));
        }
        let course = *f.course_rad.get_or_insert(wrap_pi(angle_now - p.angle_rad));
        let wanted = wrap_pi(course + p.angle_rad);
        let max_turn = if p.max_tangential_mps > 0.0 {
            p.max_tangential_mps / p.distance_m * inp.dt_s
        } else {
            f64::INFINITY
        };
        let angle = wrap_pi(angle_now + wrap_pi(wanted - angle_now).clamp(-max_turn, max_turn));
        f.angle_rad = Some(angle);
        let z = if p.above_target {
            target.z - p.height_m
        } else {
            inp.home.z - p.height_m
        }
        .min(inp.home.z - MIN_FOLLOW_ALT_M);
        let to_target = target.xy() - here.xy();
        let yaw = if to_target.norm() > YAW_MIN_DISTANCE_M {
            to_target.y.atan2(to_target.x)
        } else {
            inp.yaw_rad
        };
        if (z - here.z).abs() >= ALT_ACCEPT_M {
            // The follow altitude first (PX4's rule): the height only, no horizontal motion.
            let c = self.carrot_or(&here);
            let up_only = Vector3::new(c.x, c.y, z);
            return (self.chase(&up_only, &here, inp.dt_s, yaw, 0.0), f);
        }
        let point = Vector3::new(
            target.x + p.distance_m * angle.cos(),
            target.y + p.distance_m * angle.sin(),
            z,
        );
        // Chase the point in the target's frame: the setpoint moves with the target, and
        // closes on the point at up to the cruise speed, braking into it as into any target.
        if let Some(c) = self.carrot.as_mut() {
            c.x += v.x * inp.dt_s;
            c.y += v.y * inp.dt_s;
        }
        let mut sp = self.chase(&point, &here, inp.dt_s, yaw, self.limits.cruise_mps);
        sp.vel_ned_mps.x += v.x;
        sp.vel_ned_mps.y += v.y;
        (sp, f)
    }
}

#[cfg(test)]
#[path = "follow_tests.rs"]
mod tests;
