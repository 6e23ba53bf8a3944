//! The mission's VTOL items: a transition item, NAV_VTOL_TAKEOFF, and NAV_VTOL_LAND (which
//! NAV_LAND flies as too).

use ::mission::do_command::DoCommand;
use ::mission::items::Target;
use nalgebra::Vector3;

use super::mission::{Phase, TRANSITION_REFUSED_S, target_ned};
use super::{NavAction, NavInput, Navigator};
use crate::control::Setpoint;

impl Navigator {
    /// A transition item: asks for it once, then whether it has finished (or was refused: the
    /// vehicle did not start it, and said why).
    pub(super) fn transition_done(
        &mut self,
        to_fw: bool,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> bool {
        let d = DoCommand::VtolTransition {
            to_fixed_wing: to_fw,
        };
        if !inp.vtol.capable {
            actions.push(NavAction::Do(d));
            return true;
        }
        let there = inp.vtol.fixed_wing == to_fw && !inp.vtol.transitioning;
        match self.m.phase {
            Phase::Transition { asked, .. } => {
                there
                    || (!inp.vtol.transitioning && inp.now.secs_since(asked) > TRANSITION_REFUSED_S)
            }
            _ => {
                if there {
                    return true;
                }
                actions.push(NavAction::Do(d));
                self.m.phase = Phase::Transition {
                    to_fw,
                    asked: inp.now,
                };
                false
            }
        }
    }

    /// NAV_VTOL_TAKEOFF: straight up to the item's height, then the front transition.
    pub(super) fn vtol_takeoff_item(
        &mut self,
        i: usize,
        target: &Target,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Setpoint {
        if matches!(self.m.phase, Phase::Transition { .. }) {
            if self.transition_done(true, inp, actions) {
                self.advance(i);
            }
            return self.hold_here(inp);
        }
        let up = match self.m.phase {
            Phase::Approach { target } => target,
            _ => {
                let c = self.carrot_or(&inp.here);
                let t = target_ned(target, &inp.origin, inp.home.z, &c);
                Vector3::new(c.x, c.y, t.z)
            }
        };
        self.m.phase = Phase::Approach { target: up };
        if self.at(&up, &inp.here, 1.0) {
            if !inp.vtol.capable {
                self.advance(i);
            } else {
                // Climbed: the transition is this item's second half.
                self.m.phase = Phase::Start;
                let _ = self.transition_done(true, inp, actions);
            }
        }
        self.go_to(&up, inp)
    }

    /// NAV_VTOL_LAND (and NAV_LAND): in forward flight, to the point until the back
    /// transition's distance, the back transition, then (as a multicopter) to the point and
    /// down; as a multicopter far from the point, to it at this height, then down.
    pub(super) fn vtol_land_item(
        &mut self,
        i: usize,
        target: &Target,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Setpoint {
        let t = target_ned(target, &inp.origin, inp.home.z, &self.carrot_or(&inp.here));
        let over = Vector3::new(t.x, t.y, inp.here.z.min(self.carrot_or(&inp.here).z));
        match self.m.phase {
            Phase::Transition { .. } => {
                if self.transition_done(false, inp, actions) {
                    self.m.phase = Phase::Approach { target: over };
                }
                self.hold_here(inp)
            }
            Phase::Start | Phase::Approach { .. } if inp.vtol.fixed_wing => {
                self.m.phase = Phase::Approach { target: over };
                if (over - inp.here).xy().norm() < inp.vtol.brake_m {
                    let _ = self.transition_done(false, inp, actions);
                }
                self.go_to(&over, inp)
            }
            Phase::Approach { target } if !inp.vtol.transitioning => {
                if self.at(&target, &inp.here, self.limits.accept_m) {
                    self.m.phase = Phase::Descend {
                        xy: (target.x, target.y),
                    };
                }
                self.go_to(&target, inp)
            }
            Phase::Descend { .. } => self.land_item(i, target, inp, actions),
            _ if inp.vtol.transitioning => self.hold_here(inp),
            // Far from the point (PX4's "move to land", beyond twice the acceptance radius):
            // there at this height first, then down; never a descent on the way.
            Phase::Start if (over - inp.here).xy().norm() > 2.0 * self.limits.accept_m => {
                self.m.phase = Phase::Approach { target: over };
                self.go_to(&over, inp)
            }
            _ => self.land_item(i, target, inp, actions),
        }
    }
}
