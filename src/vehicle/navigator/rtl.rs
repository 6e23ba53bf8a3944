//! Return to launch: climb to the return altitude (fixed when RTL starts: the higher of
//! RTL_RETURN_ALT and where the vehicle was), fly over home, land there. A VTOL on the wing
//! flies home on the wing and transitions back within its braking distance of home; the
//! multicopter then flies over home before the descent. "Home" is the return's destination:
//! with rally points uploaded, the closest of them and home (RTL_TYPE 0), or the closest rally
//! point (RTL_TYPE 1). RTL_TYPE 2 and 3 may fly the mission instead ([`super::rtl_mission`]).

use nalgebra::Vector3;

use ::mission::do_command::DoCommand;

use super::{NavAction, NavInput, Navigator, Task};
use crate::control::Setpoint;

/// How a return goes, chosen when it starts.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(super) enum Route {
    /// To this point (home or a rally point), and down there.
    Direct(Vector3<f64>),
    /// To the mission's landing start at the return altitude, then its landing (RTL_TYPE 3).
    LandingStart { seq: usize, at: Vector3<f64> },
}

impl Route {
    /// Where it lands (or its landing starts).
    pub(super) fn point(self) -> Vector3<f64> {
        match self {
            Route::Direct(d) => d,
            Route::LandingStart { at, .. } => at,
        }
    }
}

/// Where an RTL is.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RtlPhase {
    Climb,
    Return,
    /// On the wing, round the chosen approach loiter down to its altitude
    /// ([`super::approach`]).
    ApproachLoiter,
    /// Over home: down to RTL_DESCEND_ALT (if higher) at the auto descent speed, then
    /// RTL_LAND_DELAY there.
    Approach,
    /// The landing.
    Descend,
}

impl Navigator {
    /// Home, local NED: where a return goes, what relative altitudes and the fence's
    /// distances are measured from.
    #[must_use]
    pub fn home_ned(&self) -> Vector3<f64> {
        self.home_ned_m
    }

    /// DO_SET_HOME: home moves to `at` (local NED), for the next return (PX4's: one flying
    /// now goes on to where it was going).
    pub fn set_home(&mut self, at: Vector3<f64>) {
        self.home_ned_m = at;
    }

    pub(super) fn rtl_step(
        &mut self,
        alt: f64,
        phase: RtlPhase,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Setpoint {
        let here = &inp.here;
        let Some((route, alt)) = self.route(alt, phase, inp, actions) else {
            let reverse = self.task == (Task::RtlMission { reverse: true });
            return self.rtl_mission_step(reverse, inp, actions);
        };
        // The climb holds where the RTL started: a target that moved with the vehicle held
        // nothing (the vehicle drifted, and on a noisy estimate the carrot never caught it).
        let (x, y) = *self.rtl_climb_xy.get_or_insert((here.x, here.y));
        let up = Vector3::new(x, y, -alt);
        let dest = route.point();
        let over_home = Vector3::new(dest.x, dest.y, up.z);
        let cruise = self.limits.cruise_mps;
        let winged = inp.vtol.fixed_wing || inp.vtol.transitioning;
        if let Some(sp) = self.rtl_detour((alt, phase), &dest, winged, inp, actions) {
            return sp;
        }
        match phase {
            RtlPhase::Climb => {
                if self.at(&up, here, self.limits.accept_m) {
                    self.task = Task::Rtl {
                        alt,
                        phase: RtlPhase::Return,
                    };
                }
                self.chase(&up, here, inp.dt_s, inp.yaw_rad, cruise)
            }
            RtlPhase::Return if matches!(route, Route::LandingStart { .. }) => {
                // Over the mission's landing start (on the wing or not): its landing next.
                if let Route::LandingStart { seq, .. } = route
                    && self.at(&over_home, here, self.limits.accept_m)
                {
                    self.start_leg(seq);
                    self.task = Task::RtlMission { reverse: false };
                }
                self.chase(&over_home, here, inp.dt_s, inp.yaw_rad, cruise)
            }
            RtlPhase::Return if winged => {
                // On the wing (PX4's VTOL return): home at the return altitude, the back
                // transition once within its braking distance of home, and the multicopter
                // flies the rest before it descends (never a descent far from home).
                let near = (over_home - here).xy().norm() < inp.vtol.brake_m;
                if near && !inp.vtol.transitioning {
                    actions.push(NavAction::Do(DoCommand::VtolTransition {
                        to_fixed_wing: false,
                    }));
                }
                self.chase(&over_home, here, inp.dt_s, inp.yaw_rad, cruise)
            }
            RtlPhase::Return | RtlPhase::ApproachLoiter => {
                if self.at(&over_home, here, self.limits.accept_m) {
                    self.rtl_waiting_since = None;
                    self.task = Task::Rtl {
                        alt,
                        phase: RtlPhase::Approach,
                    };
                }
                self.chase(&over_home, here, inp.dt_s, inp.yaw_rad, cruise)
            }
            RtlPhase::Approach => {
                let low = Vector3::new(dest.x, dest.y, -alt.min(self.limits.rtl_descend_alt_m));
                if self.at(&low, here, self.limits.accept_m) {
                    let since = *self.rtl_waiting_since.get_or_insert(inp.now);
                    let delay = self.limits.rtl_land_delay_s;
                    if delay >= 0.0 && inp.now.secs_since(since) >= delay {
                        self.task = Task::Rtl {
                            alt,
                            phase: RtlPhase::Descend,
                        };
                    }
                }
                self.chase(&low, here, inp.dt_s, inp.yaw_rad, cruise)
            }
            RtlPhase::Descend => {
                if inp.landed {
                    actions.push(NavAction::Landed);
                }
                self.descend((dest.x, dest.y), here, inp.dt_s, inp.yaw_rad)
            }
        }
    }

    /// A return's way round before its destination: the corners round the exclusion zones,
    /// then, on the wing, the approach loiter. `None`: straight on.
    fn rtl_detour(
        &mut self,
        (alt, phase): (f64, RtlPhase),
        dest: &Vector3<f64>,
        winged: bool,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Option<Setpoint> {
        let accept = self.fw_accept_m.unwrap_or(self.limits.accept_m);
        if phase == RtlPhase::Return
            && let Some(c) = self.avoid.corner(inp.here.xy(), accept)
        {
            let at = Vector3::new(c.x, c.y, -alt);
            let cruise = self.limits.cruise_mps;
            return Some(self.chase(&at, &inp.here, inp.dt_s, inp.yaw_rad, cruise));
        }
        match (self.rtl_approach, winged, phase) {
            (Some(a), true, RtlPhase::Return | RtlPhase::ApproachLoiter) => {
                Some(self.approach_step(a, (alt, phase), dest, inp, actions))
            }
            _ => None,
        }
    }

    /// The return's route and altitude, chosen at its first step (the altitude `alt` asked,
    /// or the cone's near the destination). `None`: RTL_TYPE 2 flies the mission instead (the
    /// task is now that).
    fn route(
        &mut self,
        alt: f64,
        phase: RtlPhase,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Option<(Route, f64)> {
        if let Some(r) = self.rtl_route {
            return Some((r, alt));
        }
        if self.limits.rtl_type == 2
            && let Some(task) = self.mission_return(inp)
        {
            self.task = task;
            return None;
        }
        let route = *self.rtl_route.insert(self.rtl_destination(inp));
        if let Route::Direct(d) = route {
            self.rtl_approach = self.choose_approach(&d, inp);
        }
        // Round the exclusion zones to where it goes (to the approach loiter, if any).
        let to = self.rtl_approach.map_or(route.point(), |a| a.centre);
        if let Err(why) = self.avoid.plan(inp.here.xy(), to.xy()) {
            actions.push(NavAction::Warn(why));
        }
        let alt = match route {
            Route::Direct(d) if !inp.vtol.fixed_wing && !inp.vtol.transitioning => {
                self.cone_alt(alt, &d, &inp.here)
            }
            _ => alt,
        };
        self.task = Task::Rtl { alt, phase };
        Some((route, alt))
    }

    /// PX4's return cone (RTL_CONE_ANG, a multicopter's): within RTL_MIN_DIST of the
    /// destination the return climbs only to `distance / tan(angle)` above it (at least twice
    /// NAV_ACC_RAD; within NAV_ACC_RAD, twice the distance), never above `alt` (RTL_RETURN_ALT
    /// or where the vehicle is) and never below where the vehicle is.
    fn cone_alt(&self, alt: f64, dest: &Vector3<f64>, here: &Vector3<f64>) -> f64 {
        let l = &self.limits;
        let d = (dest - here).xy().norm();
        if l.rtl_cone_deg <= 0.0 || d > l.rtl_min_dist_m {
            return alt;
        }
        let above = if d <= l.accept_m {
            2.0 * d
        } else {
            let cone = d / l.rtl_cone_deg.clamp(1.0, 89.0).to_radians().tan();
            (alt + dest.z).min(cone).max(2.0 * l.accept_m)
        };
        (above - dest.z).max(-here.z)
    }

    /// Where the return goes (PX4's RTL_TYPE): home or the closest rally point from here (0,
    /// and 2 without a mission), the closest rally point, home if there is none (1), the
    /// closest of home, the rally points and the mission's landing start (3).
    fn rtl_destination(&self, inp: &NavInput) -> Route {
        let here = inp.here.xy();
        let dist = |p: &Vector3<f64>| (p.xy() - here).norm();
        // RTL_APPR_FORCE on the wing: only the points with approaches, if any has one.
        let forced = self.limits.rtl_approach_force && inp.vtol.fixed_wing;
        let rally: Vec<Vector3<f64>> = self
            .rally
            .iter()
            .map(|r| inp.origin.ned_to(&r.at))
            .collect();
        let with = |p: &Vector3<f64>| !self.approaches_of(p, inp).is_empty();
        let any = rally.iter().chain([&inp.home]).any(with);
        let allowed = |p: &Vector3<f64>| !(forced && any) || with(p);
        let rally = rally
            .into_iter()
            .filter(allowed)
            .min_by(|a, b| dist(a).total_cmp(&dist(b)));
        let direct = match rally {
            Some(r) if self.limits.rtl_type == 1 || !allowed(&inp.home) => r,
            Some(r) if dist(&r) < dist(&inp.home) => r,
            _ => inp.home,
        };
        let landing = (self.limits.rtl_type == 3)
            .then(|| self.landing_start())
            .flatten()
            .and_then(|k| self.position_from(k, inp));
        match landing {
            Some((seq, at)) if dist(&at) < dist(&direct) => Route::LandingStart { seq, at },
            _ => Route::Direct(direct),
        }
    }
}
