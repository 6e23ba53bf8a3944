//! PX4's mission returns (RTL_TYPE 2 and 3): the return flies the mission's own landing.
//!
//! - RTL_TYPE 2: a mission that lands (a DO_LAND_START marker, or a landing item) is flown on
//!   to its landing ("fast-forward": from the item being flown if the return came from the
//!   mission, else from the closest position item); one that does not land is flown back
//!   ("fast-reverse") to its first position item, then home at that height and down. No
//!   mission: straight home.
//! - RTL_TYPE 3: the closest of home, the rally points and the mission's landing start; the
//!   landing start is reached at the return altitude, then its landing flown.
//!
//! Flown as PX4's RTL mission types fly: position items only, each passed through with no
//! hold time; DO items (payload releases included), delays and jumps are passed over; a
//! take-off is not flown again (in reverse, it ends the mission leg).

use ::mission::items::{Item, Target};
use nalgebra::Vector3;

use super::mission::{Phase, target_ned};
use super::rtl::{Route, RtlPhase};
use super::{NavAction, NavInput, Navigator, Task};
use crate::control::Setpoint;

/// The position an item flies to, if it is one (a take-off is one, but not flown again).
fn position_of(item: &Item) -> Option<&Target> {
    match item {
        Item::Waypoint { target, .. }
        | Item::LoiterTime { target, .. }
        | Item::LoiterTurns { target, .. }
        | Item::LoiterUnlim { target }
        | Item::Land { target }
        | Item::VtolLand { target }
        | Item::Takeoff { target }
        | Item::VtolTakeoff { target } => Some(target),
        _ => None,
    }
}

fn is_takeoff(item: &Item) -> bool {
    matches!(item, Item::Takeoff { .. } | Item::VtolTakeoff { .. })
}

fn is_landing(item: &Item) -> bool {
    matches!(item, Item::Land { .. } | Item::VtolLand { .. })
}

impl Navigator {
    /// The mission's landing start (PX4's): its DO_LAND_START marker, or its first landing
    /// item; none if the mission does not land.
    pub(super) fn landing_start(&self) -> Option<usize> {
        let items = &self.m.items;
        let landing = items.iter().position(is_landing)?;
        let marker = items.iter().position(|i| {
            matches!(i, Item::Skipped { command, .. } if *command == ::mission::items::CMD_DO_LAND_START)
        });
        Some(marker.filter(|&m| m < landing).unwrap_or(landing))
    }

    /// The first position item at or after `seq`, and its point.
    pub(super) fn position_from(
        &self,
        seq: usize,
        inp: &NavInput,
    ) -> Option<(usize, Vector3<f64>)> {
        let from = self.carrot_or(&inp.here);
        self.m
            .items
            .iter()
            .enumerate()
            .skip(seq)
            .find_map(|(k, item)| {
                position_of(item).map(|t| (k, target_ned(t, &inp.origin, inp.home.z, &from)))
            })
    }

    /// The position item closest to the vehicle (not a take-off).
    fn closest_position(&self, inp: &NavInput) -> Option<usize> {
        let from = self.carrot_or(&inp.here);
        let here = inp.here.xy();
        self.m
            .items
            .iter()
            .enumerate()
            .filter(|(_, item)| !is_takeoff(item))
            .filter_map(|(k, item)| {
                position_of(item).map(|t| {
                    (
                        k,
                        (target_ned(t, &inp.origin, inp.home.z, &from).xy() - here).norm(),
                    )
                })
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k)
    }

    /// RTL_TYPE 2 at the return's start: the mission flown on to its landing, or back, from
    /// the item being flown (a return from the mission) or the closest one. `None`: no
    /// mission to fly (the return goes straight home).
    pub(super) fn mission_return(&mut self, inp: &NavInput) -> Option<Task> {
        let from = if self.rtl_from_mission && self.m.current < self.m.items.len() {
            Some(self.m.current)
        } else {
            self.closest_position(inp)
        }?;
        let reverse = self.landing_start().is_none();
        self.start_leg(from);
        Some(Task::RtlMission { reverse })
    }

    /// The mission leg of a return starts at item `seq`.
    pub(super) fn start_leg(&mut self, seq: usize) {
        self.m.current = seq;
        self.m.phase = Phase::Start;
        self.m.current_changed = true;
    }

    /// One step of the return along the mission.
    pub(super) fn rtl_mission_step(
        &mut self,
        reverse: bool,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Setpoint {
        let i = self.m.current;
        let Some(item) = self.m.items.get(i).cloned() else {
            return self.home_from_here(inp, actions);
        };
        if reverse {
            return self.reverse_step(i, &item, inp, actions);
        }
        match (position_of(&item), self.m.phase) {
            (Some(t), _) if is_landing(&item) => self.vtol_land_item(i, t, inp, actions),
            (Some(t), Phase::Start | Phase::Approach { .. }) if !is_takeoff(&item) => {
                let accept = self.limits.accept_m;
                self.approach_then_wait(i, t, 0.0, accept, inp)
            }
            // Reached with nothing after it to fly through; DO items, delays, jumps and
            // take-offs are passed over.
            _ => {
                self.advance(i);
                self.hold_here(inp)
            }
        }
    }

    /// Backwards along the mission: to each position item in turn, down to the first (or a
    /// take-off), then home at that height.
    fn reverse_step(
        &mut self,
        i: usize,
        item: &Item,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Setpoint {
        let target = match (position_of(item), self.m.phase) {
            (Some(_), _) if is_takeoff(item) => return self.home_from_here(inp, actions),
            (Some(_), Phase::Approach { target }) => target,
            (Some(t), _) => target_ned(t, &inp.origin, inp.home.z, &self.carrot_or(&inp.here)),
            (None, _) => {
                return match i.checked_sub(1) {
                    Some(k) => {
                        self.start_leg(k);
                        self.hold_here(inp)
                    }
                    None => self.home_from_here(inp, actions),
                };
            }
        };
        self.m.phase = Phase::Approach { target };
        if self.at(&target, &inp.here, self.limits.accept_m) {
            self.m.reached.push(i as u16);
            match i.checked_sub(1) {
                Some(k) => self.start_leg(k),
                None => return self.home_from_here(inp, actions),
            }
        }
        self.go_to(&target, inp)
    }

    /// The mission leg is over without a landing: home at this height, and down there.
    fn home_from_here(&mut self, inp: &NavInput, actions: &mut Vec<NavAction>) -> Setpoint {
        self.rtl_route = Some(Route::Direct(inp.home));
        self.rtl_climb_xy = Some((inp.here.x, inp.here.y));
        self.task = Task::Rtl {
            alt: -inp.here.z,
            phase: RtlPhase::Return,
        };
        self.rtl_step(-inp.here.z, RtlPhase::Return, inp, actions)
    }
}
