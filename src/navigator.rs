//! The navigator: turns the flight mode and the mission into a setpoint each step. Pure: sim
//! time is passed in.
//!
//! Targets are local NED (origin: home on the ground). The setpoint is a "carrot" that moves
//! towards the target no faster than the speed limits, with the matching velocity as
//! feed-forward, so the controllers see smooth setpoints.
//!
//! Mission items are executed in order ([`mission::items::Item`]); DO_ items act at once and
//! hand back an [`Action`] for the commander (servo outputs, speed); navigation items complete
//! when their condition holds (position reached and held, time elapsed, turns flown, landed).

use mission::items::{AltRef, Item, Target};
use nalgebra::Vector3;
use sitl::geo::Geo;
use std::f64::consts::TAU;

use crate::control::Setpoint;

/// Deceleration of the setpoint into a target, m/s².
pub const BRAKE_MPS2: f64 = 1.0;

/// What a mission item asks of the rest of the vehicle.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    SetServo {
        output: u8,
        pwm_us: u16,
    },
    SetActuator {
        values: [Option<f64>; 4],
    },
    Gripper {
        instance: u8,
        release: bool,
    },
    ChangeSpeed {
        speed_mps: Option<f64>,
    },
    /// The mission has landed: disarm.
    Land,
    /// The mission asks for a return to launch.
    ReturnToLaunch,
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
}

/// What the vehicle is doing.
#[derive(Clone, Debug, PartialEq)]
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
    Rtl { alt: f64, phase: u8 },
    /// Fly the mission.
    Mission,
    /// Follow external setpoints.
    Offboard,
}

/// Progress within the current mission item.
#[derive(Clone, Debug, PartialEq)]
enum Phase {
    Start,
    Approach {
        target: Vector3<f64>,
    },
    Wait {
        until_us: u64,
        target: Vector3<f64>,
    },
    Circle {
        centre: Vector3<f64>,
        angle: f64,
        left: f64,
        radius: f64,
        dir: f64,
    },
    Descend {
        xy: (f64, f64),
    },
}

/// The navigator.
#[derive(Clone, Debug)]
pub struct Navigator {
    pub limits: NavLimits,
    pub task: Task,
    pub items: Vec<Item>,
    pub current: usize,
    pub state: MissionState,
    phase: Phase,
    jumps_left: Vec<Option<i32>>,
    carrot: Option<Vector3<f64>>,
    /// Events for the link: item `seq` reached.
    pub reached: Vec<u16>,
    pub current_changed: bool,
}

/// A target in local NED.
#[must_use]
pub fn target_ned(t: &Target, origin: &Geo, here: &Vector3<f64>) -> Vector3<f64> {
    let xy = match t.lat_lon_deg {
        Some((lat, lon)) => {
            let v = origin.ned_to(&Geo {
                lat_deg: lat,
                lon_deg: lon,
                alt_m: origin.alt_m,
            });
            (v.x, v.y)
        }
        None => (here.x, here.y),
    };
    let z = match t.alt_ref {
        AltRef::Home => -t.alt_m,
        AltRef::Amsl => origin.alt_m - t.alt_m,
    };
    Vector3::new(xy.0, xy.1, z)
}

impl Navigator {
    #[must_use]
    pub fn new(limits: NavLimits) -> Navigator {
        Navigator {
            limits,
            task: Task::Idle,
            items: Vec::new(),
            current: 0,
            state: MissionState::NoMission,
            phase: Phase::Start,
            jumps_left: Vec::new(),
            carrot: None,
            reached: Vec::new(),
            current_changed: false,
        }
    }

    /// Replaces the mission (the vehicle keeps doing what it does).
    pub fn set_mission(&mut self, items: Vec<Item>) {
        self.jumps_left = items
            .iter()
            .map(|i| match i {
                Item::Jump { repeat, .. } => Some(*repeat),
                _ => None,
            })
            .collect();
        self.items = items;
        self.current = 0;
        self.phase = Phase::Start;
        self.state = if self.items.is_empty() {
            MissionState::NoMission
        } else {
            MissionState::NotStarted
        };
        self.current_changed = true;
        if self.task == Task::Mission {
            self.task = Task::Idle;
        }
    }

    /// Makes `seq` the current item.
    pub fn set_current(&mut self, seq: usize) -> bool {
        if seq >= self.items.len() {
            return false;
        }
        self.current = seq;
        self.phase = Phase::Start;
        if self.state == MissionState::Complete {
            self.state = MissionState::NotStarted;
        }
        self.current_changed = true;
        true
    }

    /// Starts a task from where the vehicle is.
    pub fn start(&mut self, task: Task, here: &Vector3<f64>) {
        if task == Task::Mission {
            if self.state == MissionState::Complete {
                self.current = 0;
                self.current_changed = true;
            }
            self.phase = Phase::Start;
            self.state = MissionState::Active;
        } else if self.state == MissionState::Active {
            self.state = MissionState::Paused;
        }
        if self.carrot.is_none() || self.task == Task::Idle {
            self.carrot = Some(*here);
        }
        self.task = task;
    }

    /// Moves the carrot towards `target`; returns the setpoint.
    fn chase(
        &mut self,
        target: &Vector3<f64>,
        here: &Vector3<f64>,
        dt_s: f64,
        yaw: f64,
        speed: f64,
    ) -> Setpoint {
        let c = self.carrot.get_or_insert(*here);
        let d = target - *c;
        let dxy = Vector3::new(d.x, d.y, 0.0);
        // Brake into the target: no faster than sqrt(2 a d) with d the distance left, so the
        // setpoint stops the way the vehicle can (no overshoot at the end of a leg).
        let brake = |dist: f64, v: f64| v.min((2.0 * BRAKE_MPS2 * dist).sqrt());
        let v_xy = brake(dxy.norm(), speed);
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

    fn at(&self, target: &Vector3<f64>, here: &Vector3<f64>, accept: f64) -> bool {
        let d = target - here;
        let carrot_there = self.carrot.is_some_and(|c| (c - target).norm() < 1e-6);
        carrot_there && d.xy().norm() < accept && d.z.abs() < 1.0
    }

    fn advance(&mut self, from: usize) {
        self.reached.push(from as u16);
        self.current = from + 1;
        self.phase = Phase::Start;
        self.current_changed = true;
        if self.current >= self.items.len() {
            self.state = MissionState::Complete;
        }
    }

    /// One step: the setpoint, and what the mission asks of the vehicle.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        here: &Vector3<f64>,
        landed: bool,
        home: &Vector3<f64>,
        origin: &Geo,
        t_us: u64,
        dt_s: f64,
        yaw: f64,
    ) -> (Setpoint, Vec<Action>) {
        let lim = self.limits;
        let mut actions = Vec::new();
        let sp = match self.task.clone() {
            Task::Idle | Task::Offboard => Setpoint::hold(*here, yaw),
            Task::Hold { target } | Task::Takeoff { target } => {
                self.chase(&target, here, dt_s, yaw, lim.cruise_mps)
            }
            Task::Land { xy } => self.descend(xy, here, dt_s, yaw),
            Task::Rtl { alt, phase } => {
                // `alt` is fixed when RTL starts (the higher of RTL_RETURN_ALT and where it was).
                let up = Vector3::new(here.x, here.y, -alt);
                let over_home = Vector3::new(home.x, home.y, up.z);
                match phase {
                    0 => {
                        if self.at(&up, here, lim.accept_m) {
                            self.task = Task::Rtl { alt, phase: 1 };
                        }
                        self.chase(&up, here, dt_s, yaw, lim.cruise_mps)
                    }
                    1 => {
                        if self.at(&over_home, here, lim.accept_m) {
                            self.task = Task::Rtl { alt, phase: 2 };
                        }
                        self.chase(&over_home, here, dt_s, yaw, lim.cruise_mps)
                    }
                    _ => {
                        if landed {
                            actions.push(Action::Land);
                        }
                        self.descend((home.x, home.y), here, dt_s, yaw)
                    }
                }
            }
            Task::Mission => self.mission_step(here, landed, origin, t_us, dt_s, yaw, &mut actions),
        };
        (sp, actions)
    }

    fn descend(&mut self, xy: (f64, f64), here: &Vector3<f64>, dt_s: f64, yaw: f64) -> Setpoint {
        let c = self.carrot.get_or_insert(*here);
        c.x = xy.0;
        c.y = xy.1;
        // Keep the carrot just below the vehicle so it descends at the land speed.
        c.z = (c.z + self.limits.land_mps * dt_s).min(here.z + 1.0);
        Setpoint {
            pos_ned_m: *c,
            vel_ned_mps: Vector3::new(0.0, 0.0, self.limits.land_mps),
            acc_ned_mps2: Vector3::zeros(),
            yaw_rad: yaw,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn mission_step(
        &mut self,
        here: &Vector3<f64>,
        landed: bool,
        origin: &Geo,
        t_us: u64,
        dt_s: f64,
        yaw: f64,
        actions: &mut Vec<Action>,
    ) -> Setpoint {
        let lim = self.limits;
        // DO_ items and jumps run at once, a bounded number per step.
        for _ in 0..self.items.len().max(1) * 2 {
            if self.current >= self.items.len() {
                self.state = MissionState::Complete;
                let hold = self.carrot.unwrap_or(*here);
                return self.chase(&hold, here, dt_s, yaw, lim.cruise_mps);
            }
            let i = self.current;
            let item = self.items[i].clone();
            let act = match item {
                Item::SetServo { output, pwm_us } => Some(Action::SetServo { output, pwm_us }),
                Item::SetActuator { values } => Some(Action::SetActuator { values }),
                Item::Gripper { instance, release } => Some(Action::Gripper { instance, release }),
                Item::ChangeSpeed { speed_mps } => Some(Action::ChangeSpeed { speed_mps }),
                Item::Jump { target_seq, .. } => {
                    let left = self.jumps_left.get(i).copied().flatten().unwrap_or(0);
                    if left != 0 {
                        if let Some(Some(l)) = self.jumps_left.get_mut(i)
                            && *l > 0
                        {
                            *l -= 1;
                        }
                        self.reached.push(i as u16);
                        self.current = usize::from(target_seq);
                        self.phase = Phase::Start;
                        self.current_changed = true;
                    } else {
                        self.advance(i);
                    }
                    continue;
                }
                _ => None,
            };
            if let Some(a) = act {
                actions.push(a);
                self.advance(i);
                continue;
            }
            break;
        }
        let i = self.current;
        let item = self.items[i].clone();
        let accept = |a: Option<f64>| a.unwrap_or(lim.accept_m);
        match (&item, self.phase.clone()) {
            (Item::Takeoff { target }, _) => {
                let mut t = target_ned(target, origin, here);
                if target.lat_lon_deg.is_none() {
                    let c = self.carrot.unwrap_or(*here);
                    t.x = c.x;
                    t.y = c.y;
                }
                let target = match self.phase {
                    Phase::Approach { target } => target,
                    _ => t,
                };
                self.phase = Phase::Approach { target };
                if self.at(&target, here, 1.0) {
                    self.advance(i);
                }
                self.chase(&target, here, dt_s, yaw, lim.cruise_mps)
            }
            (
                Item::Waypoint {
                    target,
                    hold_s: wait,
                    accept_m: _,
                }
                | Item::LoiterTime {
                    target,
                    time_s: wait,
                },
                Phase::Start | Phase::Approach { .. },
            ) => {
                let t = target_ned(target, origin, &self.carrot.unwrap_or(*here));
                let target = match self.phase {
                    Phase::Approach { target } => target,
                    _ => t,
                };
                self.phase = Phase::Approach { target };
                let acc = match &item {
                    Item::Waypoint { accept_m, .. } => accept(*accept_m),
                    _ => lim.accept_m,
                };
                if self.at(&target, here, acc) {
                    self.phase = Phase::Wait {
                        until_us: t_us + (*wait * 1e6) as u64,
                        target,
                    };
                }
                self.chase(&target, here, dt_s, yaw, lim.cruise_mps)
            }
            (Item::Delay { seconds } | Item::ConditionDelay { seconds }, Phase::Start) => {
                let target = self.carrot.unwrap_or(*here);
                self.phase = Phase::Wait {
                    until_us: t_us + (*seconds * 1e6) as u64,
                    target,
                };
                self.chase(&target, here, dt_s, yaw, lim.cruise_mps)
            }
            (_, Phase::Wait { until_us, target }) => {
                if t_us >= until_us {
                    self.advance(i);
                }
                self.chase(&target, here, dt_s, yaw, lim.cruise_mps)
            }
            (Item::LoiterUnlim { target }, _) => {
                let t = match self.phase {
                    Phase::Approach { target } => target,
                    _ => target_ned(target, origin, &self.carrot.unwrap_or(*here)),
                };
                self.phase = Phase::Approach { target: t };
                self.chase(&t, here, dt_s, yaw, lim.cruise_mps)
            }
            (
                Item::LoiterTurns {
                    target,
                    turns,
                    radius_m,
                    clockwise,
                },
                Phase::Start | Phase::Approach { .. },
            ) => {
                let centre = target_ned(target, origin, &self.carrot.unwrap_or(*here));
                let from = here - centre;
                let angle = if from.xy().norm() > 1e-3 {
                    from.y.atan2(from.x)
                } else {
                    std::f64::consts::PI
                };
                let entry =
                    centre + Vector3::new(radius_m * angle.cos(), radius_m * angle.sin(), 0.0);
                let entry_target = match self.phase {
                    Phase::Approach { target } => target,
                    _ => entry,
                };
                self.phase = Phase::Approach {
                    target: entry_target,
                };
                if self.at(&entry_target, here, lim.accept_m) {
                    self.phase = Phase::Circle {
                        centre,
                        angle,
                        left: turns * TAU,
                        radius: *radius_m,
                        dir: if *clockwise { 1.0 } else { -1.0 },
                    };
                }
                self.chase(&entry_target, here, dt_s, yaw, lim.cruise_mps)
            }
            (
                _,
                Phase::Circle {
                    centre,
                    angle,
                    left,
                    radius,
                    dir,
                },
            ) => {
                let speed = lim.cruise_mps.min(3.0);
                let w = speed / radius;
                let step = (w * dt_s).min(left);
                let angle = angle + dir * step;
                let left = left - step;
                let (s, c) = angle.sin_cos();
                let pos = centre + Vector3::new(radius * c, radius * s, 0.0);
                self.carrot = Some(pos);
                self.phase = Phase::Circle {
                    centre,
                    angle,
                    left,
                    radius,
                    dir,
                };
                if left <= 0.0 {
                    self.advance(i);
                }
                Setpoint {
                    pos_ned_m: pos,
                    vel_ned_mps: Vector3::new(-s, c, 0.0) * (dir * speed),
                    acc_ned_mps2: -Vector3::new(c, s, 0.0) * (speed * w),
                    yaw_rad: yaw,
                }
            }
            (Item::Land { target }, _) => {
                let xy = match self.phase {
                    Phase::Descend { xy } => xy,
                    _ => {
                        let t = target_ned(target, origin, &self.carrot.unwrap_or(*here));
                        (t.x, t.y)
                    }
                };
                self.phase = Phase::Descend { xy };
                if landed {
                    actions.push(Action::Land);
                    self.advance(i);
                }
                self.descend(xy, here, dt_s, yaw)
            }
            (Item::ReturnToLaunch, _) => {
                // The commander turns this into RTL.
                actions.push(Action::ReturnToLaunch);
                self.advance(i);
                Setpoint::hold(self.carrot.unwrap_or(*here), yaw)
            }
            _ => {
                self.advance(i);
                Setpoint::hold(self.carrot.unwrap_or(*here), yaw)
            }
        }
    }

    /// Forget the carrot (on the ground, disarmed).
    pub fn reset_carrot(&mut self) {
        self.carrot = None;
    }
}
