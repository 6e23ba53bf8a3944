//! The failsafe triggers and the one place their decision is carried out. Each trigger looks
//! at one health input in sim time and reports a [`Condition`] with the action its PX4
//! parameter asks for: data-link loss (`COM_DL_LOSS_T`, `NAV_DLL_ACT`, off by default as PX4),
//! offboard loss (`COM_OF_LOSS_T`, `COM_OBL_RC_ACT`), manual-control loss (`COM_RC_LOSS_T`,
//! `NAV_RCL_ACT`, `COM_RCL_EXCEPT`), position loss (an injected GPS failure), the battery
//! (`BAT_*_THR`, `COM_LOW_BAT_ACT`), the geofence (the uploaded fence, `GF_MAX_HOR_DIST`,
//! `GF_MAX_VER_DIST`, `GF_ACTION`), the failure detector (`FD_FAIL_*`, cutting the motors
//! unless `CBRK_FLIGHTTERM` is 121212) and the quad-chute. The arbiter
//! ([`super::commander::arbiter`]) picks one action by severity; [`Vehicle::failsafes`] says
//! each decision once and flies it. [`Vehicle::failsafe_active`] is what HEARTBEAT
//! (MAV_STATE_CRITICAL) and SYS_STATUS show.
//!
//! The link tells the vehicle of each ground station heartbeat
//! ([`super::VehicleCommand::GroundHeartbeat`]); a vehicle that has heard one and then none for
//! the timeout has lost its data link.

pub use super::commander::arbiter::{
    Action, Arbiter, BatteryActions, Condition, Conditions, Decision, FailsafeActions,
};

use super::battery::BatteryLevel;
use super::{Mode, Refusal, SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING, Vehicle};
use crate::time::SimTime;

/// The data link's state.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct DataLink {
    last: Option<SimTime>,
    lost: bool,
}

/// What the data link did at a step.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum LinkChange {
    Lost,
    Regained,
}

impl DataLink {
    /// A heartbeat at `now`.
    pub fn heard(&mut self, now: SimTime) {
        self.last = Some(now);
    }

    /// Whether the link was lost (no heartbeat for `timeout_us` after at least one) or came
    /// back, since the last call.
    pub fn check(&mut self, now: SimTime, timeout_us: u64) -> Option<LinkChange> {
        let silent = self.last.is_some_and(|t| now.us_since(t) > timeout_us);
        match (silent, self.lost) {
            (true, false) => {
                self.lost = true;
                Some(LinkChange::Lost)
            }
            (false, true) => {
                self.lost = false;
                Some(LinkChange::Regained)
            }
            _ => None,
        }
    }

    #[must_use]
    pub fn lost(&self) -> bool {
        self.lost
    }
}

/// The triggers' own state and the arbiter: the vehicle's failsafe subsystem.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Failsafes {
    datalink: DataLink,
    /// Outside the fence (flying, with GF_ACTION set).
    fence_breached: bool,
    /// Since when the attitude is past the failure detector's limits.
    tilted_since: Option<SimTime>,
    /// A quad-chute fired since the last step.
    quad_chute: bool,
    /// Flight termination: motors off until restart.
    terminated: bool,
    arbiter: Arbiter,
}

impl Failsafes {
    /// A ground station's heartbeat at `now`.
    pub fn heard_ground(&mut self, now: SimTime) {
        self.datalink.heard(now);
    }

    /// A quad-chute fired: the arbiter hears of it at the next step.
    pub fn quad_chute(&mut self) {
        self.quad_chute = true;
    }

    #[must_use]
    pub fn fence_breached(&self) -> bool {
        self.fence_breached
    }

    #[must_use]
    pub fn terminated(&self) -> bool {
        self.terminated
    }

    /// The vehicle disarmed: no action is in force any more.
    pub fn disarmed(&mut self) {
        self.arbiter.disarmed();
    }

    /// A user's mode change is about to happen: refused during a termination or a disarm.
    pub fn may_take_over(&self) -> Result<(), Refusal> {
        self.arbiter
            .may_take_over()
            .map_err(|r| Refusal::Denied(format!("{}: {}", r.cause.why(), r.action.what())))
    }

    /// A user's mode change happened: it ends the action in force.
    pub fn taken_over(&mut self) {
        if let Some((cause, action)) = self.arbiter.in_force() {
            tracing::info!(?cause, ?action, "failsafe taken over by a mode change");
        }
        self.arbiter.take_over();
    }
}

impl Vehicle {
    /// Every trigger at this step, the arbiter's decisions, each said once and flown.
    pub(super) fn failsafes(&mut self, now: SimTime, dt_s: f64) {
        let flying = self.commander.armed() && !self.sensing.landed();
        let mut c = Conditions::default();
        self.datalink_trigger(now, &mut c);
        self.manual_trigger(now, &mut c);
        self.battery_trigger(dt_s, &mut c);
        self.fence_trigger(flying, &mut c);
        self.attitude_trigger(now, flying, &mut c);
        if flying && !self.has_position() {
            c.raise(Condition::PositionLost, self.position_loss_action());
        }
        let offboard_lost = self.commander.mode() == Mode::Offboard
            && !self
                .offboard
                .fresh(now, self.config.typed().offboard_loss_us);
        if offboard_lost {
            self.offboard.clear();
            if flying {
                c.raise(
                    Condition::OffboardLost,
                    self.config.typed().failsafe.offboard,
                );
            }
        }
        if std::mem::take(&mut self.failsafe.quad_chute) {
            c.raise(Condition::QuadChute, Action::Hold);
        }
        let flown = match self.commander.mode() {
            Mode::Rtl => Some(Action::Return),
            Mode::Land if self.blind_descent() => Some(Action::Descend),
            Mode::Land => Some(Action::Land),
            _ => None,
        };
        for d in self.failsafe.arbiter.update(&c, flying, flown) {
            self.carry_out(d);
        }
        // Still in OFFBOARD with nothing to fly (on the ground, or a more severe action was
        // already in force): its fallback, as a plain mode change.
        if offboard_lost && self.commander.mode() == Mode::Offboard {
            if flying {
                let _ = self.set_mode(Mode::Position);
            } else {
                self.set_mode_internal(match self.config.typed().failsafe.offboard {
                    Action::Hold => Mode::Hold,
                    _ => Mode::Position,
                });
                self.text(SEVERITY_WARNING, "Offboard setpoints lost");
            }
        }
    }

    /// Says a decision once (STATUSTEXT and the log) and flies it.
    fn carry_out(&mut self, d: Decision) {
        match d {
            Decision::Said { started, in_force } => {
                // The quad-chute's own text was said where it fired.
                if started == Condition::QuadChute {
                    return;
                }
                let why = started.why();
                let text = match in_force {
                    Some(a) => format!("{why}: already {}", a.what()),
                    None => why.to_string(),
                };
                tracing::warn!(?started, ?in_force, "failsafe: {text}");
                // An exempt manual-control loss or an offboard loss on the ground: a warning.
                let severity = if matches!(
                    started,
                    Condition::ManualControlLost | Condition::OffboardLost
                ) && in_force.is_none()
                {
                    SEVERITY_WARNING
                } else {
                    SEVERITY_CRITICAL
                };
                self.text(severity, text);
            }
            Decision::Act {
                started,
                cause,
                action,
            } => {
                let text = format!("{}: {}", started.why(), action.what());
                tracing::warn!(?started, ?cause, ?action, "failsafe: {text}");
                // Said before the action's own texts (a disarm's), so that the reason is first.
                if started != Condition::QuadChute {
                    self.text(SEVERITY_CRITICAL, text);
                }
                self.fly_failsafe(action);
            }
        }
    }

    /// The one place a failsafe action changes what the vehicle flies.
    fn fly_failsafe(&mut self, action: Action) {
        // Flying, these mode changes are never refused (set_mode refuses only OFFBOARD,
        // MISSION and TAKEOFF, and position modes without a position: LAND then descends).
        match action {
            Action::Warn => {}
            Action::Position => {
                let _ = self.set_mode(Mode::Position);
            }
            Action::Altitude => self.set_mode_internal(Mode::Altitude),
            Action::Hold => {
                let _ = self.set_mode(Mode::Hold);
            }
            Action::Return => {
                let _ = self.set_mode(Mode::Rtl);
            }
            Action::Land => {
                let _ = self.set_mode(Mode::Land);
            }
            Action::Descend => self.descend_blind(),
            Action::Terminate => {
                self.failsafe.terminated = true;
                if self.commander.armed() {
                    let _ = self.disarm(true);
                }
            }
            Action::Disarm => {
                let _ = self.disarm(true);
            }
        }
    }

    /// Whether a failsafe is in force (what HEARTBEAT shows as MAV_STATE_CRITICAL).
    pub(super) fn failsafe_active(&self) -> bool {
        self.failsafe.arbiter.critical()
            || self.sensing.battery().level >= BatteryLevel::Critical
            || self.failsafe.terminated
    }

    /// NAV_DLL_ACT while no ground station has been heard for COM_DL_LOSS_T.
    fn datalink_trigger(&mut self, now: SimTime, c: &mut Conditions) {
        let change = self
            .failsafe
            .datalink
            .check(now, self.config.typed().datalink_loss_us);
        if change == Some(LinkChange::Regained) {
            self.text(SEVERITY_INFO, "Data link regained");
        }
        if self.failsafe.datalink.lost() {
            c.raise(
                Condition::DataLinkLost,
                self.config.typed().failsafe.data_link,
            );
        }
    }

    /// Whether `pos` keeps the fence and the distance limits.
    pub(super) fn fence_allows(&self, pos: &nalgebra::Vector3<f64>) -> bool {
        self.geofence.allows(pos, &self.config.typed().fence)
    }

    /// GF_ACTION while flying outside the fence.
    fn fence_trigger(&mut self, flying: bool, c: &mut Conditions) {
        let Some(action) = self.config.typed().failsafe.fence else {
            self.failsafe.fence_breached = false;
            return;
        };
        let breached = flying && !self.fence_allows(&self.here());
        if !breached && self.failsafe.fence_breached {
            self.text(SEVERITY_INFO, "Geofence: inside again");
        }
        self.failsafe.fence_breached = breached;
        if breached {
            c.raise(Condition::GeofenceBreached, action);
        }
    }

    /// The battery drains by what the rotors are asked for (the outputs last sent, after the
    /// injected failures); COM_LOW_BAT_ACT at the level it is at (a fresher pack,
    /// SIM_BAT_CHARGE, starts the levels again).
    fn battery_trigger(&mut self, dt_s: f64, c: &mut Conditions) {
        let (speeds, thrust) = if self.commander.armed() {
            (
                self.flight.last_sent().rotor_speed_radps,
                self.flight.mixed().thrust_n,
            )
        } else {
            ([0.0; 4], 0.0)
        };
        let power_w = self.config.typed().battery.power_w(
            &speeds,
            thrust,
            self.config.typed().hover_thrust_n,
        );
        let level = self
            .sensing
            .drain(&self.config.typed().battery, power_w, dt_s);
        let a = self.config.typed().failsafe.battery;
        match level {
            BatteryLevel::Ok => {}
            BatteryLevel::Low => c.raise(Condition::BatteryLow, Action::Warn),
            BatteryLevel::Critical => c.raise(Condition::BatteryCritical, a.critical),
            BatteryLevel::Emergency => c.raise(Condition::BatteryEmergency, a.emergency),
        }
    }

    /// The failure detector: roll or pitch past FD_FAIL_R / FD_FAIL_P for their time in the
    /// air (the action: terminate, or warn with CBRK_FLIGHTTERM 121212).
    fn attitude_trigger(&mut self, now: SimTime, flying: bool, c: &mut Conditions) {
        let fd = self.config.typed().failure;
        let (roll, pitch, _) = self
            .sensing
            .state()
            .map_or((0.0, 0.0, 0.0), |s| s.attitude.euler_angles());
        let past = |limit: f64, angle: f64| limit > 0.0 && angle.abs() > limit;
        let tilted = flying && (past(fd.roll_rad, roll) || past(fd.pitch_rad, pitch));
        if !tilted {
            self.failsafe.tilted_since = None;
            return;
        }
        let since = *self.failsafe.tilted_since.get_or_insert(now);
        let need = if past(fd.roll_rad, roll) {
            fd.roll_for_us
        } else {
            fd.pitch_for_us
        };
        if now.us_since(since) < need {
            return;
        }
        if !self.failsafe.arbiter.present(Condition::AttitudeFailure) {
            // The angles go to the log: a STATUSTEXT has 50 characters.
            tracing::warn!(
                roll_deg = roll.to_degrees(),
                pitch_deg = pitch.to_degrees(),
                "failure detector: attitude past FD_FAIL_R / FD_FAIL_P"
            );
        }
        c.raise(
            Condition::AttitudeFailure,
            self.config.typed().failsafe.attitude,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lost_after_the_timeout_once_then_regained() {
        let mut d = DataLink::default();
        let t = SimTime::from_us;
        assert_eq!(
            d.check(t(100_000_000), 10_000_000),
            None,
            "never heard: not lost"
        );
        d.heard(t(1_000_000));
        assert_eq!(d.check(t(11_000_000), 10_000_000), None);
        assert_eq!(d.check(t(11_000_001), 10_000_000), Some(LinkChange::Lost));
        assert_eq!(d.check(t(20_000_000), 10_000_000), None, "said once");
        d.heard(t(20_000_000));
        assert_eq!(
            d.check(t(20_000_100), 10_000_000),
            Some(LinkChange::Regained)
        );
        assert!(!d.lost());
    }
}
