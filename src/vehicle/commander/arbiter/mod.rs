//! The failsafe arbiter, in the shape of PX4's failsafe framework
//! (`src/modules/commander/failsafe/`): every trigger reports a [`Condition`] with the
//! [`Action`] its parameter asks for; one place picks the action to fly by severity
//! (terminate > disarm > descend > land > return > hold > fallback modes > warn).
//!
//! The rules, each held by the tests below:
//!
//! - **Most severe wins.** When a condition starts, the action flown becomes the most severe
//!   of every condition whose cause persists, if that is more severe than the action already
//!   in force; otherwise the new condition is only said ("Data link lost: already landing").
//! - **No de-escalation.** An action in force is never replaced by a less severe one; it stays
//!   when its cause clears (a data link regained does not undo the return, as in PX4, whose
//!   actions clear on a mode change or a disarm), until the user takes over or the vehicle
//!   disarms.
//! - **Said once.** Each start of a condition gives one [`Decision`], said once by the vehicle
//!   (STATUSTEXT and `warn!`); a cause that persists is not said again, unless the action it
//!   asks for grows (a position loss in a mode that did not need a position, then in one that
//!   does): then it is decided again.
//! - **Already doing it** (PX4's rule): a return asked for while the vehicle already returns or
//!   lands changes nothing; it is said, and held in force (no de-escalation from it either).
//! - **User takeover** (PX4's rule for a mode switch, `UserTakeoverAllowed::Auto` with no
//!   `COM_FAIL_ACT_T` delay): a user's mode change ends the action in force when that is a
//!   fallback mode, hold, return, land or descend; a flight termination or a disarm cannot be
//!   taken over. The causes stay known: a condition that persists after a takeover does not
//!   fire again until it has cleared and started anew; a new condition is decided against
//!   every persisting cause (PX4 picks the most severe of all its entries when one is added),
//!   so a takeover never buys a less severe action than a persisting cause warrants.
//! - **On the ground** a condition is only said (nothing to fly), except a termination; one
//!   that persists is decided again when the vehicle takes off (a stick loss that started
//!   between the arming and the lift-off returned nothing before).
//! - **The delay** (PX4's `COM_FAIL_ACT_T`, 5 s by default): a return or a landing asked for by
//!   a condition PX4 lets the user take over automatically (the links, the battery, the fence,
//!   the quad-chute) is flown as a hold first, for the delay, so the user can see it and
//!   change the mode ([`Decision::Delayed`]); then the action ([`Decision::Act`]), even if its
//!   cause has cleared meanwhile (PX4 clears these on a mode change or a disarm only). A mode
//!   change during the delay is a takeover: nothing follows. Fallback modes (offboard loss),
//!   the position loss's fallbacks, a termination and a disarm act at once, as in PX4.
//!
//! Where this is simpler than PX4: an action stays in force when its cause clears for every
//! condition (PX4 reverts a battery or a position-loss action when its cause clears, which in
//! a flight means a recharged pack or a GNSS back; it keeps the link-loss and fence actions as
//! here); stick movement does not take over (this vehicle's sticks come only over MAVLink); the
//! delay is the whole `COM_FAIL_ACT_T` each time (PX4 shortens it for a cause that toggles).
//!
//! Pure: the vehicle tells it what each trigger sees at a step and carries out what it decides.

mod actions;
pub use actions::{Action, BatteryActions, FailsafeActions};

/// What a trigger reports.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Condition {
    DataLinkLost,
    OffboardLost,
    ManualControlLost,
    PositionLost,
    BatteryLow,
    BatteryCritical,
    BatteryEmergency,
    GeofenceBreached,
    AttitudeFailure,
    QuadChute,
}

impl Condition {
    pub const ALL: [Condition; 10] = [
        Condition::DataLinkLost,
        Condition::OffboardLost,
        Condition::ManualControlLost,
        Condition::PositionLost,
        Condition::BatteryLow,
        Condition::BatteryCritical,
        Condition::BatteryEmergency,
        Condition::GeofenceBreached,
        Condition::AttitudeFailure,
        Condition::QuadChute,
    ];

    /// What the vehicle says of it (before ": " and the action).
    #[must_use]
    pub fn why(self) -> &'static str {
        match self {
            Condition::DataLinkLost => "Data link lost",
            Condition::OffboardLost => "Offboard setpoints lost",
            Condition::ManualControlLost => "Manual control lost",
            Condition::PositionLost => "No position estimate",
            Condition::BatteryLow => "Low battery level",
            Condition::BatteryCritical => "Critical battery level",
            Condition::BatteryEmergency => "Emergency battery level",
            Condition::GeofenceBreached => "Geofence breached",
            Condition::AttitudeFailure => "Attitude failure",
            Condition::QuadChute => "Quad-chute",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// What every trigger sees at one step: per condition, `Some(action)` while its cause is
/// present (the action its parameter asks for), `None` while it is not.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Conditions([Option<Action>; Condition::ALL.len()]);

impl Conditions {
    /// `c` is present, asking for `action`.
    pub fn raise(&mut self, c: Condition, action: Action) {
        self.0[c.index()] = Some(action);
    }

    #[must_use]
    pub fn get(&self, c: Condition) -> Option<Action> {
        self.0[c.index()]
    }

    fn present(&self) -> impl Iterator<Item = (Condition, Action)> + '_ {
        Condition::ALL
            .iter()
            .filter_map(|&c| self.get(c).map(|a| (c, a)))
    }
}

/// One decision, to say once and carry out.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Decision {
    /// Fly `action` for `cause` (which started now, or persists and is the most severe).
    Act {
        /// The condition that started now.
        started: Condition,
        /// The condition whose action is flown (the most severe persisting).
        cause: Condition,
        action: Action,
    },
    /// `started` started, and its action is a warning, or no more severe than the action in
    /// force (`in_force`), or the vehicle is on the ground (`None`).
    Said {
        started: Condition,
        in_force: Option<Action>,
    },
    /// Hold now, and fly `action` for `cause` after `delay_us` (PX4's COM_FAIL_ACT_T), unless
    /// the user changes the mode first.
    Delayed {
        started: Condition,
        cause: Condition,
        action: Action,
        delay_us: u64,
    },
}

/// An action waiting for its delay.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
struct Pending {
    started: Condition,
    cause: Condition,
    action: Action,
    /// Sim time it is flown at, µs.
    at_us: u64,
}

/// Why a user's mode change was refused.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct TakeoverRefused {
    pub cause: Condition,
    pub action: Action,
}

/// The arbiter's state: what was present at the last step, and the action in force.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Arbiter {
    present: Conditions,
    /// The action flown (during a delay: the hold).
    in_force: Option<(Condition, Action)>,
    /// Present when the user took over: not decided again until it has cleared.
    taken_over: [bool; Condition::ALL.len()],
    /// COM_FAIL_ACT_T, µs (0: no delay).
    delay_us: u64,
    pending: Option<Pending>,
    /// Flying at the last step.
    was_flying: bool,
}

impl Arbiter {
    /// Returns and landings wait `delay_us` in a hold from now on (COM_FAIL_ACT_T; a delay
    /// running keeps its end).
    pub fn set_delay_us(&mut self, delay_us: u64) {
        self.delay_us = delay_us;
    }

    /// Whether `action` for `c` waits for the delay (PX4: the conditions whose takeover is
    /// `Auto`, and only for a return or a landing; a hold is the same flown now).
    fn delays(&self, c: Condition, action: Action) -> bool {
        self.delay_us > 0
            && matches!(action, Action::Return | Action::Land)
            && matches!(
                c,
                Condition::DataLinkLost
                    | Condition::ManualControlLost
                    | Condition::BatteryCritical
                    | Condition::BatteryEmergency
                    | Condition::GeofenceBreached
                    | Condition::QuadChute
            )
    }

    /// The action the arbiter stands for now: the pending one during a delay.
    fn standing(&self) -> Option<Action> {
        self.pending
            .map(|p| p.action)
            .or(self.in_force.map(|f| f.1))
    }

    /// One step at sim time `now_us`: what every trigger sees now, whether the vehicle is flying, and what its mode
    /// already flies (`flown`: [`Action::Return`] in RTL, [`Action::Land`] in LAND, ...).
    /// Conditions that start now are decided most severe first, so that only the most severe
    /// acts.
    pub fn update(
        &mut self,
        now_us: u64,
        now: &Conditions,
        flying: bool,
        flown: Option<Action>,
    ) -> Vec<Decision> {
        let mut out = Vec::new();
        if let Some(p) = self.pending.filter(|p| now_us >= p.at_us) {
            // The delay is over: the action, whether its cause persists or not.
            self.pending = None;
            self.in_force = Some((p.cause, p.action));
            out.push(Decision::Act {
                started: p.started,
                cause: p.cause,
                action: p.action,
            });
        }
        self.decide(now, flying, flown, now_us, &mut out);
        out
    }

    /// The conditions that start now, decided (into `out`).
    fn decide(
        &mut self,
        now: &Conditions,
        flying: bool,
        flown: Option<Action>,
        now_us: u64,
        out: &mut Vec<Decision>,
    ) {
        // Started now, or asking for more than it did (a position loss whose mode changed),
        // and not taken over by the user while it persists.
        for c in Condition::ALL {
            if now.get(c).is_none() {
                self.taken_over[c.index()] = false;
            }
        }
        // Taking off, every cause present is decided anew (on the ground it was only said).
        let was_flying = std::mem::replace(&mut self.was_flying, flying);
        let took_off = flying && !was_flying;
        // (c, its action, whether it is only renewed by the take-off.)
        let mut started: Vec<(Condition, Action, bool)> = now
            .present()
            .filter(|(c, _)| !self.taken_over[c.index()])
            .filter_map(|(c, a)| {
                let new = self.present.get(c).is_none_or(|before| a > before);
                (new || took_off).then_some((c, a, !new))
            })
            .collect();
        self.present = *now;
        started.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        for (c, a, renewed) in started {
            // On the ground there is nothing to fly, except that a termination latches.
            if !flying && a != Action::Terminate {
                out.push(Decision::Said {
                    started: c,
                    in_force: None,
                });
                continue;
            }
            // The most severe persisting cause (the one starting now among them).
            let (cause, action) = self
                .present
                .present()
                .filter(|(pc, pa)| flying || (*pc == c && *pa == a))
                .max_by(|x, y| x.1.cmp(&y.1).then(y.0.cmp(&x.0)))
                .unwrap_or((c, a));
            let in_force = self.standing();
            let more_severe = action > Action::Warn && in_force.is_none_or(|f| action > f);
            // PX4's "already doing it": a return while returning or landing, and a data link
            // lost while landing (PX4 ignores that loss in LAND).
            let landing = matches!(flown, Some(Action::Land | Action::Descend));
            let already = (action == Action::Return && (landing || flown == Some(Action::Return)))
                || (landing && c == Condition::DataLinkLost && action < Action::Land);
            if renewed && (already || !more_severe) {
                // Decided before (a hold at take-off that touched down again): said already.
                continue;
            }
            out.push(self.decide_one(c, a, (cause, action), more_severe && already, now_us));
        }
    }

    /// `c`, asking for `a`, started: the decision for the most severe persisting cause
    /// (`worst`); `already` when the mode flown already is it (PX4's "already doing it").
    fn decide_one(
        &mut self,
        c: Condition,
        a: Action,
        worst: (Condition, Action),
        already: bool,
        now_us: u64,
    ) -> Decision {
        let (cause, action) = worst;
        let in_force = self.standing();
        let more_severe = action > Action::Warn && in_force.is_none_or(|f| action > f);
        if already {
            self.pending = None;
            self.in_force = Some(worst);
            Decision::Said {
                started: c,
                in_force: Some(action),
            }
        } else if more_severe
            && self.delays(cause, action)
            && self.in_force.is_none_or(|f| f.1 <= Action::Hold)
        {
            // (Already flying a return or a landing: a worse one at once, as PX4 clears its
            // delay when in a failsafe.) A delay already running goes on (a worse action
            // takes its end).
            let at_us = self.pending.map_or(now_us + self.delay_us, |p| p.at_us);
            self.pending = Some(Pending {
                started: c,
                cause,
                action,
                at_us,
            });
            self.in_force = Some((cause, Action::Hold));
            Decision::Delayed {
                started: c,
                cause,
                action,
                delay_us: at_us.saturating_sub(now_us),
            }
        } else if more_severe {
            self.pending = None;
            self.in_force = Some(worst);
            Decision::Act {
                started: c,
                cause,
                action,
            }
        } else {
            Decision::Said {
                started: c,
                in_force: in_force.filter(|_| a > Action::Warn),
            }
        }
    }

    /// The action in force and its cause, if any.
    #[must_use]
    pub fn in_force(&self) -> Option<(Condition, Action)> {
        self.in_force
    }

    /// Whether `c` is present now.
    #[must_use]
    pub fn present(&self, c: Condition) -> bool {
        self.present.get(c).is_some()
    }

    /// Whether any present cause asks for more than a warning or a fallback mode (what
    /// HEARTBEAT shows as MAV_STATE_CRITICAL), or an action is in force.
    #[must_use]
    pub fn critical(&self) -> bool {
        self.in_force.is_some_and(|f| f.1 >= Action::Hold)
            || self.present.present().any(|(_, a)| a >= Action::Hold)
    }

    /// Whether a user may change the mode now (no action in force, or one that may be taken
    /// over: not a termination, not a disarm).
    pub fn may_take_over(&self) -> Result<(), TakeoverRefused> {
        match self.in_force {
            Some((cause, action)) if matches!(action, Action::Terminate | Action::Disarm) => {
                Err(TakeoverRefused { cause, action })
            }
            _ => Ok(()),
        }
    }

    /// The user changed the mode (after [`Arbiter::may_take_over`]): the action in force ends,
    /// and the causes present now are not decided again while they persist.
    pub fn take_over(&mut self) {
        self.pending = None;
        if self.in_force.take().is_some() {
            for c in Condition::ALL {
                self.taken_over[c.index()] = self.present.get(c).is_some();
            }
        }
    }

    /// [`Arbiter::may_take_over`], then [`Arbiter::take_over`].
    pub fn user_takeover(&mut self) -> Result<(), TakeoverRefused> {
        self.may_take_over()?;
        self.take_over();
        Ok(())
    }

    /// The vehicle disarmed (or was reset): no action is in force; the causes stay known.
    pub fn disarmed(&mut self) {
        self.in_force = None;
        self.pending = None;
    }
}

#[cfg(test)]
mod tests;
