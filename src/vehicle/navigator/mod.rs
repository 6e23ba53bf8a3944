//! The navigator: turns the task (from the flight mode) and the mission into a setpoint each
//! step. Pure: sim time is passed in.
//!
//! Targets are local NED (origin: home on the ground). The setpoint is a "carrot" that moves
//! towards the target no faster than the speed limits, with the matching velocity as
//! feed-forward, so the controllers see smooth setpoints.
//!
//! - [`mission`]: mission items in order; DO_ items act at once and hand back a
//!   [`NavAction`]; navigation items complete when their condition holds;
//! - [`takeoff_land`]: the climb to a point and the descent at the land speed;
//! - [`rtl`]: climb, return over home, land;
//! - [`offboard`]: external setpoints and their sim-time freshness.

pub mod approach;
pub mod avoid;
pub mod feasibility;
pub mod figure_eight;
pub mod follow;
pub mod hold;
pub mod manual;
pub mod mission;
pub mod offboard;
pub mod orbit;
pub mod rtl;
mod rtl_mission;
pub mod takeoff_land;
mod vtol_items;

use ::mission::geo::Geo;
use ::mission::items::{DoCommand, Item};
use nalgebra::Vector3;

use crate::control::Setpoint;
use crate::control::fixedwing::guidance::Path;
use crate::time::SimTime;

/// Deceleration of the setpoint into a target, m/s².
pub const BRAKE_MPS2: f64 = 1.0;

/// What the mission asks of the rest of the vehicle.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum NavAction {
    /// A DO_ item: the same command a ground station can send.
    Do(DoCommand),
    /// The mission (or RTL) has landed: disarm.
    Landed,
    /// The mission asks for a return to launch.
    ReturnToLaunch,
    /// To say (a warning).
    Warn(&'static str),
    /// Item `seq` (MAV_CMD `command`) is for `what`, which this vehicle does not have: passed
    /// over (said once per `what` in a mission).
    Skipped {
        seq: u16,
        command: u16,
        what: &'static str,
    },
}

/// Where the mission is (MAVLink's MISSION_STATE).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum MissionState {
    NoMission,
    NotStarted,
    Active,
    Paused,
    Complete,
}

/// Speeds and distances the navigator works with.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct NavLimits {
    pub cruise_mps: f64,
    pub up_mps: f64,
    pub down_mps: f64,
    pub land_mps: f64,
    pub accept_m: f64,
    /// NAV_MC_ALT_RAD and NAV_FW_ALT_RAD: how close in height a waypoint is reached.
    pub mc_alt_accept_m: f64,
    pub fw_alt_accept_m: f64,
    /// RTL_DESCEND_ALT, and RTL_LAND_DELAY (s; negative: never land).
    pub rtl_descend_alt_m: f64,
    pub rtl_land_delay_s: f64,
    /// RTL_TYPE: 0 home or a rally point, the closest; 1 a rally point (home without one);
    /// 2 the mission on to its landing, or back; 3 the closest of home, a rally point and the
    /// mission's landing.
    pub rtl_type: u8,
    /// RTL_CONE_ANG (deg; 0: off) and RTL_MIN_DIST: a multicopter's return near its
    /// destination climbs only to the cone.
    pub rtl_cone_deg: f64,
    pub rtl_min_dist_m: f64,
    /// RTL_APPR_FORCE: on the wing, return only to a point with approaches.
    pub rtl_approach_force: bool,
    /// Largest speed on a loiter circle (the cruise speed if that is lower).
    pub loiter_mps: f64,
    /// NAV_LOITER_RAD, m (the wing's loiter, a figure eight's default minor radius).
    pub loiter_radius_m: f64,
    /// Follow-target (FLW_TGT_*).
    pub follow: follow::FollowParams,
}

/// What the vehicle is doing.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Task {
    /// On the ground.
    Idle,
    /// Hold a point.
    Hold { target: Vector3<f64> },
    /// Climb to `target` then hold.
    Takeoff { target: Vector3<f64> },
    /// Descend at the land speed over `xy` until landed.
    Land { xy: (f64, f64) },
    /// Climb to `alt`, go home, land.
    Rtl { alt: f64, phase: rtl::RtlPhase },
    /// A return along the mission (RTL_TYPE 2, 3): on to its landing, or back.
    RtlMission { reverse: bool },
    /// Fly the mission.
    Mission,
    /// Follow external setpoints.
    Offboard,
    /// Round a circle (DO_ORBIT).
    Orbit(orbit::Orbit),
    /// Follow the target FOLLOW_TARGET reports.
    Follow(follow::Follow),
    /// Fly a figure eight on the wing (DO_FIGURE_EIGHT).
    FigureEight(figure_eight::FigureEight),
}

/// What the navigator needs to know each step.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct NavInput {
    pub here: Vector3<f64>,
    /// The vehicle's velocity (the estimate's), NED, m/s.
    pub vel_ned_mps: Vector3<f64>,
    pub landed: bool,
    /// Home in local NED (the origin's ground point today).
    pub home: Vector3<f64>,
    /// The geodetic origin of local NED (for the mission's geodetic targets).
    pub origin: Geo,
    pub now: SimTime,
    pub dt_s: f64,
    pub yaw_rad: f64,
    /// Where the VTOL is (forward flight changes how targets are flown and reached).
    pub vtol: VtolNav,
}

/// The VTOL's state as the navigator needs it.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct VtolNav {
    /// The vehicle can fly forward (VT_TYPE 2).
    pub capable: bool,
    /// In forward flight: targets are waypoints for the wing (no carrot), reached within
    /// `accept_m` horizontally.
    pub fixed_wing: bool,
    pub transitioning: bool,
    /// The fixed-wing acceptance radius (the L1 distance).
    pub accept_m: f64,
    /// The distance a back transition takes from the present speed.
    pub brake_m: f64,
    /// The wind learnt (north, east, m/s; zero if none): which approach lands into it.
    pub wind_ne_mps: nalgebra::Vector2<f64>,
}

/// A commanded point (DO_REPOSITION, DO_ORBIT) in local NED about `origin`: `None` keeps
/// that coordinate of `here`; an altitude above home (`home_z` its NED z) or AMSL.
#[must_use]
pub fn point_ned(
    origin: &Geo,
    home_z: f64,
    here: &Vector3<f64>,
    lat_lon_deg: Option<(f64, f64)>,
    alt: Option<(f64, ::mission::items::AltRef)>,
) -> Vector3<f64> {
    let mut t = *here;
    if let Some((lat, lon)) = lat_lon_deg {
        let v = origin.ned_to(&Geo {
            lat_deg: lat,
            lon_deg: lon,
            alt_m: origin.alt_m,
        });
        t.x = v.x;
        t.y = v.y;
    }
    if let Some((a, r)) = alt {
        t.z = match r {
            ::mission::items::AltRef::Home => home_z - a,
            ::mission::items::AltRef::Amsl => origin.alt_m - a,
        };
    }
    t
}

/// The mission as the navigator flies it, and where it is in it.
#[derive(Clone, Debug, Default)]
pub(crate) struct MissionProgress {
    items: Vec<Item>,
    current: usize,
    phase: mission::Phase,
    jumps_left: Vec<Option<i32>>,
    /// Items reached since the vehicle last asked.
    reached: Vec<u16>,
    /// What skipped items were for, already said (once each in a mission).
    skipped_said: Vec<&'static str>,
    current_changed: bool,
}

/// The navigator.
#[derive(Clone, Debug)]
pub struct Navigator {
    limits: NavLimits,
    task: Task,
    state: MissionState,
    m: MissionProgress,
    carrot: Option<Vector3<f64>>,
    /// The latest FOLLOW_TARGET report.
    follow_fix: Option<follow::TargetFix>,
    /// The speed to a hold point, if a reposition gave one (else the cruise speed).
    hold_speed_mps: Option<f64>,
    /// Where an RTL's climb holds (where it started).
    rtl_climb_xy: Option<(f64, f64)>,
    /// Since when an RTL waits at RTL_DESCEND_ALT (RTL_LAND_DELAY).
    rtl_waiting_since: Option<SimTime>,
    /// The uploaded rally points, and how the return goes (chosen when it starts), and
    /// whether it started from the mission.
    rally: Vec<approach::RallyPoint>,
    rtl_route: Option<rtl::Route>,
    rtl_approach: Option<approach::ApproachLoiter>,
    /// The exclusion zones and the corners a return flies round them.
    avoid: avoid::Avoidance,
    rtl_from_mission: bool,
    /// Home, local NED (the origin's ground point until DO_SET_HOME moves it).
    home_ned_m: Vector3<f64>,
    /// In forward flight, its acceptance radius (set at each step).
    fw_accept_m: Option<f64>,
    /// The last step flew a landing descent (LAND, a mission's landing, the return's).
    landing: bool,
    /// On the wing, the path the last step asked it to fly instead of to its point (an
    /// orbit's circle, a figure eight's segment).
    wing_path: Option<Path>,
    /// The heading held (the vehicle's at its first state, or a reposition's yaw), rad.
    heading_rad: f64,
    /// The mission's plan id (MISSION_CURRENT.mission_id; 0: none).
    plan_id: u32,
}

impl Navigator {
    #[must_use]
    pub fn new(limits: NavLimits) -> Navigator {
        Navigator {
            limits,
            task: Task::Idle,
            state: MissionState::NoMission,
            m: MissionProgress::default(),
            carrot: None,
            follow_fix: None,
            hold_speed_mps: None,
            rtl_climb_xy: None,
            rtl_waiting_since: None,
            rally: Vec::new(),
            rtl_route: None,
            rtl_approach: None,
            avoid: avoid::Avoidance::default(),
            rtl_from_mission: false,
            home_ned_m: Vector3::zeros(),
            fw_accept_m: None,
            landing: false,
            wing_path: None,
            heading_rad: 0.0,
            plan_id: 0,
        }
    }

    /// Whether the vehicle descends without a horizontal position (a blind LAND).
    #[must_use]
    pub fn blind_descent(&self) -> bool {
        matches!(self.task, Task::Land { xy } if xy.0.is_nan())
    }

    /// The heading held, rad.
    #[must_use]
    pub fn heading(&self) -> f64 {
        self.heading_rad
    }

    /// Hold `yaw_rad` (wrapped to ±π).
    pub fn set_heading(&mut self, yaw_rad: f64) {
        self.heading_rad = crate::control::wrap_pi(yaw_rad);
    }

    /// The mission's plan id.
    #[must_use]
    pub fn plan_id(&self) -> u32 {
        self.plan_id
    }

    /// The uploaded mission's plan id.
    pub fn set_plan_id(&mut self, plan_id: u32) {
        self.plan_id = plan_id;
    }

    #[must_use]
    pub fn task(&self) -> Task {
        self.task
    }

    /// Whether the last step flew a landing descent (PX4's land setpoint).
    #[must_use]
    pub fn landing(&self) -> bool {
        self.landing
    }

    #[must_use]
    pub fn limits(&self) -> NavLimits {
        self.limits
    }

    pub fn set_limits(&mut self, limits: NavLimits) {
        self.limits = limits;
    }

    /// DO_CHANGE_SPEED.
    pub fn set_cruise(&mut self, speed_mps: f64) {
        self.limits.cruise_mps = speed_mps;
    }

    /// The mission's items.
    #[must_use]
    pub fn mission_items(&self) -> &[Item] {
        &self.m.items
    }

    #[must_use]
    pub fn mission_state(&self) -> MissionState {
        self.state
    }

    #[must_use]
    pub fn mission_len(&self) -> usize {
        self.m.items.len()
    }

    #[must_use]
    pub fn current(&self) -> usize {
        self.m.current
    }

    /// Items reached since the last call, in order.
    pub fn take_reached(&mut self) -> Vec<u16> {
        std::mem::take(&mut self.m.reached)
    }

    /// Whether the current item changed since the last call.
    pub fn take_current_changed(&mut self) -> bool {
        std::mem::take(&mut self.m.current_changed)
    }

    /// Replaces the mission (the vehicle keeps doing what it does).
    pub fn set_mission(&mut self, items: Vec<Item>) {
        self.m.jumps_left = items
            .iter()
            .map(|i| match i {
                Item::Jump { repeat, .. } => Some(*repeat),
                _ => None,
            })
            .collect();
        self.m.items = items;
        self.m.skipped_said.clear();
        self.m.current = 0;
        self.m.phase = mission::Phase::Start;
        self.state = if self.m.items.is_empty() {
            MissionState::NoMission
        } else {
            MissionState::NotStarted
        };
        self.m.current_changed = true;
        if self.task == Task::Mission {
            self.task = Task::Idle;
        }
    }

    /// Makes `seq` the current item.
    pub fn set_current(&mut self, seq: usize) -> bool {
        if seq >= self.m.items.len() {
            return false;
        }
        self.m.current = seq;
        self.m.phase = mission::Phase::Start;
        if self.state == MissionState::Complete {
            self.state = MissionState::NotStarted;
        }
        self.m.current_changed = true;
        true
    }

    /// Starts a task from where the vehicle is.
    pub fn start(&mut self, task: Task, here: &Vector3<f64>) {
        self.rtl_climb_xy = None;
        self.rtl_route = None;
        self.rtl_approach = None;
        self.rtl_from_mission = self.task == Task::Mission;
        if task == Task::Mission {
            if self.state == MissionState::Complete {
                self.m.current = 0;
                self.m.current_changed = true;
            }
            self.m.phase = mission::Phase::Start;
            self.state = MissionState::Active;
        } else if self.state == MissionState::Active {
            self.state = MissionState::Paused;
        }
        if self.carrot.is_none() || self.task == Task::Idle {
            self.carrot = Some(*here);
        }
        self.task = task;
        self.hold_speed_mps = None;
    }

    /// The speed to the hold point (DO_REPOSITION's ground speed), until the next task.
    pub fn set_hold_speed(&mut self, speed_mps: Option<f64>) {
        self.hold_speed_mps = speed_mps;
    }

    /// Stops flying (disarmed).
    pub fn idle(&mut self) {
        self.task = Task::Idle;
    }

    /// Forget the carrot (on the ground, disarmed).
    pub fn reset_carrot(&mut self) {
        self.carrot = None;
    }

    /// One step: the setpoint, and what the mission asks of the vehicle.
    pub fn step(&mut self, inp: &NavInput) -> (Setpoint, Vec<NavAction>) {
        let mut actions = Vec::new();
        let here = &inp.here;
        self.fw_accept_m = inp.vtol.fixed_wing.then_some(inp.vtol.accept_m);
        self.landing = false;
        self.wing_path = None;
        let sp = match self.task {
            Task::Idle | Task::Offboard => Setpoint::hold(*here, inp.yaw_rad),
            Task::Hold { target } => {
                let speed = self.hold_speed_mps.unwrap_or(self.limits.cruise_mps);
                self.chase(&target, here, inp.dt_s, inp.yaw_rad, speed)
            }
            Task::Takeoff { target } => {
                self.chase(&target, here, inp.dt_s, inp.yaw_rad, self.limits.cruise_mps)
            }
            Task::Land { xy } => self.descend(xy, here, inp.dt_s, inp.yaw_rad),
            Task::Rtl { alt, phase } => self.rtl_step(alt, phase, inp, &mut actions),
            Task::Mission => self.mission_step(inp, &mut actions),
            Task::RtlMission { reverse } => self.rtl_mission_step(reverse, inp, &mut actions),
            Task::Orbit(o) if inp.vtol.fixed_wing => self.wing_orbit(&o, inp),
            Task::Orbit(o) => {
                let (sp, next) = self.orbit_step(o, inp);
                self.task = Task::Orbit(next);
                sp
            }
            Task::FigureEight(f) => self.figure_eight_step(f, inp),
            Task::Follow(f) => {
                let (sp, next) = self.follow_step(f, inp);
                self.task = Task::Follow(next);
                sp
            }
        };
        (sp, actions)
    }

    /// Moves the carrot towards `target`, to stop there; returns the setpoint.
    fn chase(
        &mut self,
        target: &Vector3<f64>,
        here: &Vector3<f64>,
        dt_s: f64,
        yaw: f64,
        speed: f64,
    ) -> Setpoint {
        self.chase_through(target, here, dt_s, yaw, speed, 0.0)
    }

    /// Moves the carrot towards `target`, arriving there at `pass_mps` horizontally (0: to
    /// stop; a waypoint flown through keeps its corner speed); returns the setpoint.
    fn chase_through(
        &mut self,
        target: &Vector3<f64>,
        here: &Vector3<f64>,
        dt_s: f64,
        yaw: f64,
        speed: f64,
        pass_mps: f64,
    ) -> Setpoint {
        if self.fw_accept_m.is_some() {
            // The wing flies to the target itself: the setpoint is the waypoint.
            self.carrot = Some(*target);
            return Setpoint::hold(*target, yaw);
        }
        let c = self.carrot.get_or_insert(*here);
        let d = target - *c;
        let dxy = Vector3::new(d.x, d.y, 0.0);
        // Brake into the target: no faster than sqrt(2 a d) with d the distance left, so the
        // setpoint stops the way the vehicle can (no overshoot at the end of a leg).
        let brake = |dist: f64, v: f64| v.min((2.0 * BRAKE_MPS2 * dist).sqrt());
        let v_xy = speed.min((pass_mps.powi(2) + 2.0 * BRAKE_MPS2 * dxy.norm()).sqrt());
        let step_xy = v_xy * dt_s;
        let mut vel = Vector3::zeros();
        if dxy.norm() > step_xy && step_xy > 0.0 {
            let u = dxy / dxy.norm();
            *c += u * step_xy;
            vel += u * v_xy;
        } else {
            c.x = target.x;
            c.y = target.y;
        }
        let vz_max = if d.z < 0.0 {
            self.limits.up_mps
        } else {
            self.limits.down_mps
        };
        let vz = brake(d.z.abs(), vz_max);
        if d.z.abs() > vz * dt_s && vz > 0.0 {
            c.z += d.z.signum() * vz * dt_s;
            vel.z = d.z.signum() * vz;
        } else {
            c.z = target.z;
        }
        Setpoint {
            pos_ned_m: *c,
            vel_ned_mps: vel,
            acc_ned_mps2: Vector3::zeros(),
            yaw_rad: yaw,
        }
    }

    /// The carrot is on `target` and the vehicle within `accept` of it (1 m vertically).
    fn at(&self, target: &Vector3<f64>, here: &Vector3<f64>, accept: f64) -> bool {
        let d = target - here;
        if let Some(fw) = self.fw_accept_m {
            // A wing passes its waypoints: within the L1 distance, and 10 m in height.
            return d.xy().norm() < fw.max(accept) && d.z.abs() < self.limits.fw_alt_accept_m;
        }
        let carrot_there = self.carrot.is_some_and(|c| (c - target).norm() < 1e-6);
        carrot_there && d.xy().norm() < accept && d.z.abs() < self.limits.mc_alt_accept_m
    }

    /// The carrot, or `here` if there is none.
    fn carrot_or(&self, here: &Vector3<f64>) -> Vector3<f64> {
        self.carrot.unwrap_or(*here)
    }
}

#[cfg(test)]
mod rtl_mission_tests;
#[cfg(test)]
mod rtl_tests;
#[cfg(test)]
mod tests;
