//! Mission items in order. DO_ items and jumps run at once (a bounded number per step) and
//! hand back a [`NavAction`]; navigation items complete when their condition holds (position
//! reached and held, time elapsed, turns flown, landed). Every index is checked: a mission the
//! vehicle accepted flies, or ends, and never panics.

use std::f64::consts::TAU;

use ::mission::do_command::DoCommand;
use ::mission::geo::Geo;
use ::mission::items::{AltRef, Item, Target};
use nalgebra::Vector3;

use super::{MissionState, NavAction, NavInput, Navigator};
use crate::control::Setpoint;
use crate::time::SimTime;

/// Progress within the current mission item.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub(crate) enum Phase {
    #[default]
    Start,
    Approach {
        target: Vector3<f64>,
    },
    Wait {
        until: SimTime,
        target: Vector3<f64>,
    },
    /// On the way to a loiter circle's entry; the centre is fixed when the item starts (a
    /// circle "here" is centred where the vehicle was then, not where it has got to).
    ToCircle {
        centre: Vector3<f64>,
        entry: Vector3<f64>,
    },
    Circle(Circle),
    Descend {
        xy: (f64, f64),
    },
    /// A VTOL transition asked at `asked`: the item waits for it to finish.
    Transition {
        to_fw: bool,
        asked: SimTime,
    },
}

/// How long a transition the vehicle did not start is waited for (it refused it), s.
pub(super) const TRANSITION_REFUSED_S: f64 = 0.5;

/// A loiter circle in progress.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct Circle {
    centre: Vector3<f64>,
    angle: f64,
    /// Angle still to fly, rad.
    left: f64,
    radius: f64,
    /// +1 clockwise (seen from above, NED), −1 counter-clockwise.
    dir: f64,
}

/// The speed a waypoint is flown through at, from `from` to `at` and on to `next`: the
/// cruise speed on a straight line, less the more the path turns, `(1 + cos turn) / 2` of it
/// (half at a right angle, none turning back).
#[must_use]
pub fn corner_speed(
    from: &Vector3<f64>,
    at: &Vector3<f64>,
    next: &Vector3<f64>,
    cruise_mps: f64,
) -> f64 {
    let (a, b) = ((at - from).xy(), (next - at).xy());
    if a.norm() < 1e-6 || b.norm() < 1e-6 {
        return 0.0;
    }
    let cos_turn = (a.dot(&b) / (a.norm() * b.norm())).clamp(-1.0, 1.0);
    cruise_mps * 0.5 * (1.0 + cos_turn)
}

/// A target in local NED; no latitude/longitude means `here`'s.
#[must_use]
pub fn target_ned(t: &Target, origin: &Geo, home_z: f64, here: &Vector3<f64>) -> Vector3<f64> {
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
        AltRef::Home => home_z - t.alt_m,
        AltRef::Amsl => origin.alt_m - t.alt_m,
    };
    Vector3::new(xy.0, xy.1, z)
}

impl Navigator {
    pub(super) fn advance(&mut self, from: usize) {
        self.m.reached.push(from as u16);
        self.m.current = from + 1;
        self.m.phase = Phase::Start;
        self.m.current_changed = true;
        if self.m.current >= self.m.items.len() {
            self.state = MissionState::Complete;
        }
    }

    /// Hold where the carrot is: the mission is over (or has nothing to fly).
    fn hold_end(&mut self, inp: &NavInput) -> Setpoint {
        self.state = MissionState::Complete;
        self.hold_here(inp)
    }

    /// Runs the DO_ items and jumps at the current position in the mission, a bounded number
    /// (a mission of only DO items and endless jumps cannot hang the step).
    fn run_immediate_items(&mut self, inp: &NavInput, actions: &mut Vec<NavAction>) {
        for _ in 0..self.m.items.len().max(1) * 2 {
            let i = self.m.current;
            match self.m.items.get(i) {
                Some(Item::Do(DoCommand::VtolTransition { to_fixed_wing })) => {
                    if !self.transition_done(*to_fixed_wing, inp, actions) {
                        return;
                    }
                    self.advance(i);
                }
                Some(Item::Do(d)) => {
                    actions.push(NavAction::Do(*d));
                    self.advance(i);
                }
                Some(Item::Skipped { command, what }) => {
                    if let Some(what) = what
                        && !self.m.skipped_said.contains(what)
                    {
                        self.m.skipped_said.push(what);
                        actions.push(NavAction::Skipped {
                            seq: i as u16,
                            command: *command,
                            what,
                        });
                    }
                    self.advance(i);
                }
                Some(Item::Jump { target_seq, .. }) => {
                    let target = usize::from(*target_seq);
                    match self.m.jumps_left.get_mut(i) {
                        Some(Some(left)) if *left != 0 && target < self.m.items.len() => {
                            if *left > 0 {
                                *left -= 1;
                            }
                            self.m.reached.push(i as u16);
                            self.m.current = target;
                            self.m.phase = Phase::Start;
                            self.m.current_changed = true;
                        }
                        _ => self.advance(i),
                    }
                }
                _ => return,
            }
        }
    }

    pub(super) fn mission_step(
        &mut self,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Setpoint {
        self.run_immediate_items(inp, actions);
        let i = self.m.current;
        // Past the end, or still on a DO item / jump after the budget: hold this step.
        let item = match self.m.items.get(i) {
            Some(Item::Do(_) | Item::Jump { .. } | Item::Skipped { .. }) => {
                return self.hold_here(inp);
            }
            Some(item) => item.clone(),
            None => return self.hold_end(inp),
        };
        match (&item, self.m.phase) {
            (Item::Takeoff { target }, _) => self.takeoff_item(i, target, inp),
            (
                Item::Waypoint {
                    target,
                    hold_s: wait,
                    ..
                }
                | Item::LoiterTime {
                    target,
                    time_s: wait,
                },
                Phase::Start | Phase::Approach { .. },
            ) => {
                let accept = match &item {
                    Item::Waypoint {
                        accept_m: Some(a), ..
                    } => *a,
                    _ => self.limits.accept_m,
                };
                self.approach_then_wait(i, target, *wait, accept, inp)
            }
            (Item::Delay { seconds } | Item::ConditionDelay { seconds }, Phase::Start) => {
                self.start_wait(*seconds, inp)
            }
            (_, Phase::Wait { until, target }) => {
                if inp.now >= until {
                    self.advance(i);
                }
                self.go_to(&target, inp)
            }
            (Item::LoiterUnlim { target }, _) => self.loiter_unlimited(target, inp),
            (
                Item::LoiterTurns {
                    target,
                    turns,
                    radius_m,
                    clockwise,
                },
                Phase::Start | Phase::ToCircle { .. },
            ) => self.circle_entry(target, *turns, *radius_m, *clockwise, inp),
            (_, Phase::Circle(c)) => self.circle_step(i, c, inp),
            // A plain NAV_LAND flies as NAV_VTOL_LAND (PX4's): reached in forward flight, the
            // back transition comes first; as a multicopter the two are the same.
            (Item::Land { target } | Item::VtolLand { target }, _) => {
                self.vtol_land_item(i, target, inp, actions)
            }
            (Item::VtolTakeoff { target }, _) => self.vtol_takeoff_item(i, target, inp, actions),
            (Item::ReturnToLaunch, _) => {
                // The commander turns this into RTL.
                actions.push(NavAction::ReturnToLaunch);
                self.advance(i);
                Setpoint::hold(self.carrot_or(&inp.here), inp.yaw_rad)
            }
            _ => {
                self.advance(i);
                Setpoint::hold(self.carrot_or(&inp.here), inp.yaw_rad)
            }
        }
    }

    /// NAV_DELAY, CONDITION_DELAY: hold where the carrot is for `seconds` of sim time.
    fn start_wait(&mut self, seconds: f64, inp: &NavInput) -> Setpoint {
        let target = self.carrot_or(&inp.here);
        self.m.phase = Phase::Wait {
            until: inp.now.plus_secs(seconds),
            target,
        };
        self.go_to(&target, inp)
    }

    /// NAV_LOITER_UNLIM: fly there and stay (the mission goes on only by a new current item).
    fn loiter_unlimited(&mut self, target: &Target, inp: &NavInput) -> Setpoint {
        let t = match self.m.phase {
            Phase::Approach { target } => target,
            _ => target_ned(target, &inp.origin, inp.home.z, &self.carrot_or(&inp.here)),
        };
        self.m.phase = Phase::Approach { target: t };
        self.go_to(&t, inp)
    }

    /// The carrot towards `target` at the cruise speed.
    pub(super) fn go_to(&mut self, target: &Vector3<f64>, inp: &NavInput) -> Setpoint {
        self.chase(
            target,
            &inp.here,
            inp.dt_s,
            inp.yaw_rad,
            self.limits.cruise_mps,
        )
    }

    pub(super) fn hold_here(&mut self, inp: &NavInput) -> Setpoint {
        let hold = self.carrot_or(&inp.here);
        self.go_to(&hold, inp)
    }

    fn takeoff_item(&mut self, i: usize, target: &Target, inp: &NavInput) -> Setpoint {
        let mut t = target_ned(target, &inp.origin, inp.home.z, &inp.here);
        if target.lat_lon_deg.is_none() {
            let c = self.carrot_or(&inp.here);
            t.x = c.x;
            t.y = c.y;
        }
        let target = match self.m.phase {
            Phase::Approach { target } => target,
            _ => t,
        };
        self.m.phase = Phase::Approach { target };
        if self.at(&target, &inp.here, 1.0) {
            self.advance(i);
        }
        self.go_to(&target, inp)
    }

    /// Fly to `target`; once there (within `accept`), wait `wait_s`.
    /// A waypoint or a timed loiter: to the point, then the wait there. A waypoint with no
    /// wait and a position item after it is flown through, as PX4 flies it: the carrot keeps
    /// its corner speed through the point ([`corner_speed`]) and the next item starts there.
    pub(super) fn approach_then_wait(
        &mut self,
        i: usize,
        target: &Target,
        wait_s: f64,
        accept: f64,
        inp: &NavInput,
    ) -> Setpoint {
        let from = self.carrot_or(&inp.here);
        let t = target_ned(target, &inp.origin, inp.home.z, &from);
        let target = match self.m.phase {
            Phase::Approach { target } => target,
            _ => t,
        };
        self.m.phase = Phase::Approach { target };
        let next = (wait_s <= 0.0 && !inp.vtol.fixed_wing)
            .then(|| self.next_position(i, inp, &target))
            .flatten();
        let cruise = self.limits.cruise_mps;
        let pass = next.map_or(0.0, |n| corner_speed(&from, &target, &n, cruise));
        if self.at(&target, &inp.here, accept) {
            if next.is_some() {
                self.advance(i);
            } else {
                self.m.phase = Phase::Wait {
                    until: inp.now.plus_secs(wait_s),
                    target,
                };
            }
        }
        self.chase_through(&target, &inp.here, inp.dt_s, inp.yaw_rad, cruise, pass)
    }

    /// The point of the next position item after item `i` (DO items skipped), in local NED.
    fn next_position(
        &self,
        i: usize,
        inp: &NavInput,
        after: &Vector3<f64>,
    ) -> Option<Vector3<f64>> {
        self.m
            .items
            .iter()
            .skip(i + 1)
            .find_map(|item| match item {
                Item::Do(_) | Item::Skipped { .. } | Item::Jump { .. } => None,
                Item::Waypoint { target, .. }
                | Item::LoiterTime { target, .. }
                | Item::LoiterTurns { target, .. }
                | Item::LoiterUnlim { target }
                | Item::Land { target }
                | Item::VtolLand { target } => {
                    Some(Some(target_ned(target, &inp.origin, inp.home.z, after)))
                }
                // Anything else (a delay, a take-off, a transition) stops the vehicle first.
                _ => Some(None),
            })?
    }

    /// Fly to the circle's nearest point (entry); once there, start the turns.
    fn circle_entry(
        &mut self,
        target: &Target,
        turns: f64,
        radius_m: f64,
        clockwise: bool,
        inp: &NavInput,
    ) -> Setpoint {
        let here = inp.here;
        let centre = match self.m.phase {
            Phase::ToCircle { centre, .. } => centre,
            _ => target_ned(target, &inp.origin, inp.home.z, &self.carrot_or(&here)),
        };
        let from = here - centre;
        let angle = if from.xy().norm() > 1e-3 {
            from.y.atan2(from.x)
        } else {
            std::f64::consts::PI
        };
        let entry = centre + Vector3::new(radius_m * angle.cos(), radius_m * angle.sin(), 0.0);
        let entry_target = match self.m.phase {
            Phase::ToCircle { entry, .. } => entry,
            _ => entry,
        };
        self.m.phase = Phase::ToCircle {
            centre,
            entry: entry_target,
        };
        if self.at(&entry_target, &here, self.limits.accept_m) {
            self.m.phase = Phase::Circle(Circle {
                centre,
                angle,
                left: turns * TAU,
                radius: radius_m,
                dir: if clockwise { 1.0 } else { -1.0 },
            });
        }
        self.go_to(&entry_target, inp)
    }

    fn circle_step(&mut self, i: usize, c: Circle, inp: &NavInput) -> Setpoint {
        let speed = self.limits.cruise_mps.min(self.limits.loiter_mps);
        let w = speed / c.radius;
        let step = (w * inp.dt_s).min(c.left);
        let angle = c.angle + c.dir * step;
        let left = c.left - step;
        let (s, co) = angle.sin_cos();
        let pos = c.centre + Vector3::new(c.radius * co, c.radius * s, 0.0);
        self.carrot = Some(pos);
        self.m.phase = Phase::Circle(Circle { angle, left, ..c });
        if left <= 0.0 {
            self.advance(i);
        }
        Setpoint {
            pos_ned_m: pos,
            vel_ned_mps: Vector3::new(-s, co, 0.0) * (c.dir * speed),
            acc_ned_mps2: -Vector3::new(co, s, 0.0) * (speed * w),
            yaw_rad: inp.yaw_rad,
        }
    }

    pub(super) fn land_item(
        &mut self,
        i: usize,
        target: &Target,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Setpoint {
        let xy = match self.m.phase {
            Phase::Descend { xy } => xy,
            _ => {
                let t = target_ned(target, &inp.origin, inp.home.z, &self.carrot_or(&inp.here));
                (t.x, t.y)
            }
        };
        self.m.phase = Phase::Descend { xy };
        if inp.landed {
            actions.push(NavAction::Landed);
            self.advance(i);
        }
        self.descend(xy, &inp.here, inp.dt_s, inp.yaw_rad)
    }
}
