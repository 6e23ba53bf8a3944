//! The failsafe triggers and the one place their decision is carried out. Each trigger looks
//! at one health input in sim time and reports a [`Condition`] with the action its PX4
//! parameter asks for: data-link loss (`COM_DL_LOSS_T`, `NAV_DLL_ACT`, off by default as PX4),
//! offboard loss (`COM_OF_LOSS_T`, `COM_OBL_RC_ACT`), manual-control loss (`COM_RC_LOSS_T`,
//! `NAV_RCL_ACT`, `COM_RCL_EXCEPT`), position loss (an injected GPS failure), the battery
//! (`BAT_*_THR`, `COM_LOW_BAT_ACT`), the geofence (the uploaded fence, `GF_MAX_HOR_DIST`,
//! `GF_MAX_VER_DIST`, `GF_ACTION`), the failure detector (`FD_FAIL_*`, cutting the motors
//! unless `CBRK_FLIGHTTERM` is 121212) and the quad-chute. The arbiter
//! ([`super::arbiter`]) picks one action by severity; [`Failsafes::update`] takes one
//! step's [`Health`] and gives the decisions, which the vehicle's step says ([`said`]) and
//! flies in one place. [`Failsafes::active`] is what HEARTBEAT (MAV_STATE_CRITICAL) and
//! SYS_STATUS show.
//!
//! The link tells the vehicle of each ground station heartbeat
//! ([`super::VehicleCommand::GroundHeartbeat`]); a vehicle that has heard one and then none for
//! the timeout has lost its data link.

pub use super::arbiter::{
    Action, Arbiter, BatteryActions, Condition, Conditions, Decision, FailsafeActions,
};

use crate::time::SimTime;
use crate::vehicle::battery::BatteryLevel;
use crate::vehicle::command::OffboardInput;
use crate::vehicle::config::FailureParams;
use crate::vehicle::{Mode, Refusal, SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING};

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

    /// Whether a failsafe action is in force (a hold it flies is not the user's to move).
    #[must_use]
    pub fn acting(&self) -> bool {
        self.arbiter.in_force().is_some()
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

/// One step's health inputs, as the rest of the vehicle sees them.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Health {
    pub now: SimTime,
    /// Armed and in the air.
    pub flying: bool,
    /// Roll and pitch of the state flown on, rad.
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// Where the vehicle is keeps the fence and the distance limits.
    pub inside_fence: bool,
    pub battery: BatteryLevel,
    /// The horizontal position is known (no GPS failure).
    pub has_position: bool,
    /// What a position loss asks for in the mode flown now ([`position_loss_action`]).
    pub position_loss: Action,
    /// The sticks came back since the last step.
    pub manual_regained: bool,
    /// The sticks are lost: what that asks for in the mode flown (NAV_RCL_ACT, or a warning
    /// in an exempt mode).
    pub manual_lost: Option<Action>,
    /// In OFFBOARD, the setpoints stopped for COM_OF_LOSS_T.
    pub offboard_lost: bool,
    /// The action the mode flown now already is (a return, a landing, a blind descent).
    pub flown: Option<Action>,
}

/// The limits and the actions the triggers read (decoded once: [`super::config`]).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Limits {
    pub actions: FailsafeActions,
    /// COM_DL_LOSS_T, µs.
    pub datalink_loss_us: u64,
    /// COM_FAIL_ACT_T, µs: a return or a landing is held this long first.
    pub action_delay_us: u64,
    pub failure: FailureParams,
}

/// What the failsafe subsystem decided at a step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Decided {
    /// The arbiter's decisions, to say ([`said`]) and fly.
    pub decisions: Vec<Decision>,
    /// The triggers' own news (a link regained, inside the fence again).
    pub texts: Vec<(u8, String)>,
}

impl Failsafes {
    /// Every trigger at this step, and the arbiter's decisions.
    pub fn update(&mut self, h: &Health, lim: &Limits) -> Decided {
        let mut out = Decided::default();
        let mut c = Conditions::default();
        // NAV_DLL_ACT while no ground station has been heard for COM_DL_LOSS_T.
        if self.datalink.check(h.now, lim.datalink_loss_us) == Some(LinkChange::Regained) {
            out.texts.push((SEVERITY_INFO, "Data link regained".into()));
        }
        if self.datalink.lost() {
            c.raise(Condition::DataLinkLost, lim.actions.data_link);
        }
        if h.manual_regained {
            out.texts
                .push((SEVERITY_INFO, "Manual control regained".into()));
        }
        if let Some(a) = h.manual_lost {
            c.raise(Condition::ManualControlLost, a);
        }
        // COM_LOW_BAT_ACT at the level the pack is at.
        let b = lim.actions.battery;
        match h.battery {
            BatteryLevel::Ok => {}
            BatteryLevel::Low => c.raise(Condition::BatteryLow, Action::Warn),
            BatteryLevel::Critical => c.raise(Condition::BatteryCritical, b.critical),
            BatteryLevel::Emergency => c.raise(Condition::BatteryEmergency, b.emergency),
        }
        self.fence_trigger(h, lim, &mut c, &mut out);
        self.attitude_trigger(h, lim, &mut c);
        if h.flying && !h.has_position {
            c.raise(Condition::PositionLost, h.position_loss);
        }
        if h.offboard_lost && h.flying {
            c.raise(Condition::OffboardLost, lim.actions.offboard);
        }
        if std::mem::take(&mut self.quad_chute) {
            c.raise(Condition::QuadChute, Action::Hold);
        }
        self.arbiter.set_delay_us(lim.action_delay_us);
        out.decisions = self.arbiter.update(h.now.as_us(), &c, h.flying, h.flown);
        out
    }

    /// A failsafe action decided now: flight termination is the subsystem's own state.
    pub fn terminate(&mut self) {
        self.terminated = true;
    }

    /// Whether a failsafe is in force (what HEARTBEAT shows as MAV_STATE_CRITICAL) with the
    /// pack at `battery`.
    #[must_use]
    pub fn active(&self, battery: BatteryLevel) -> bool {
        self.arbiter.critical() || battery >= BatteryLevel::Critical || self.terminated
    }

    /// GF_ACTION while flying outside the fence.
    fn fence_trigger(&mut self, h: &Health, lim: &Limits, c: &mut Conditions, out: &mut Decided) {
        let Some(action) = lim.actions.fence else {
            self.fence_breached = false;
            return;
        };
        let breached = h.flying && !h.inside_fence;
        if !breached && self.fence_breached {
            out.texts
                .push((SEVERITY_INFO, "Geofence: inside again".into()));
        }
        self.fence_breached = breached;
        if breached {
            c.raise(Condition::GeofenceBreached, action);
        }
    }

    /// The failure detector: roll or pitch past FD_FAIL_R / FD_FAIL_P for their time in the
    /// air (the action: terminate, or warn with CBRK_FLIGHTTERM 121212).
    fn attitude_trigger(&mut self, h: &Health, lim: &Limits, c: &mut Conditions) {
        let fd = lim.failure;
        let (roll, pitch) = (h.roll_rad, h.pitch_rad);
        let past = |limit: f64, angle: f64| limit > 0.0 && angle.abs() > limit;
        let tilted = h.flying && (past(fd.roll_rad, roll) || past(fd.pitch_rad, pitch));
        if !tilted {
            self.tilted_since = None;
            return;
        }
        let since = *self.tilted_since.get_or_insert(h.now);
        let need = if past(fd.roll_rad, roll) {
            fd.roll_for_us
        } else {
            fd.pitch_for_us
        };
        if h.now.us_since(since) < need {
            return;
        }
        if !self.arbiter.present(Condition::AttitudeFailure) {
            // The angles go to the log: a STATUSTEXT has 50 characters.
            tracing::warn!(
                roll_deg = roll.to_degrees(),
                pitch_deg = pitch.to_degrees(),
                "failure detector: attitude past FD_FAIL_R / FD_FAIL_P"
            );
        }
        c.raise(Condition::AttitudeFailure, lim.actions.attitude);
    }
}

/// What a decision says, once (STATUSTEXT and the log), if anything: the reason first, before
/// the action's own texts (a disarm's). The quad-chute's own text was said where it fired.
#[must_use]
pub fn said(d: &Decision) -> Option<(u8, String)> {
    match *d {
        Decision::Said { started, .. }
        | Decision::Act { started, .. }
        | Decision::Delayed { started, .. }
            if started == Condition::QuadChute =>
        {
            None
        }
        Decision::Said { started, in_force } => {
            let why = started.why();
            let text = match in_force {
                Some(a) => format!("{why}: already {}", a.what()),
                None => why.to_string(),
            };
            tracing::warn!(?started, ?in_force, "failsafe: {text}");
            // An exempt manual-control loss or an offboard loss on the ground: a warning.
            let warning = matches!(
                started,
                Condition::ManualControlLost | Condition::OffboardLost
            ) && in_force.is_none();
            let severity = if warning {
                SEVERITY_WARNING
            } else {
                SEVERITY_CRITICAL
            };
            Some((severity, text))
        }
        Decision::Delayed {
            started,
            cause,
            action,
            delay_us,
        } => {
            // PX4 says "Failsafe activated: entering Hold for 5 seconds"; the mode (HOLD) shows
            // the hold. Short: one STATUSTEXT (50 characters) for the usual causes.
            let secs = (delay_us + 500_000) / 1_000_000;
            let text = format!("{}: {} in {secs} s", started.why(), action.what());
            tracing::warn!(?started, ?cause, ?action, "failsafe: {text}");
            Some((SEVERITY_CRITICAL, text))
        }
        Decision::Act {
            started,
            cause,
            action,
        } => {
            let text = format!("{}: {}", started.why(), action.what());
            tracing::warn!(?started, ?cause, ?action, "failsafe: {text}");
            Some((SEVERITY_CRITICAL, text))
        }
    }
}

/// Whether `mode` needs a horizontal position: not the stick modes (POSCTL has its ALTCTL
/// fallback), not LAND (it descends level without one), not OFFBOARD on attitude or rates
/// (`offboard`: its last setpoint).
#[must_use]
pub fn needs_position(mode: Mode, offboard: Option<&OffboardInput>) -> bool {
    match mode {
        Mode::Altitude | Mode::Stabilized | Mode::Land => false,
        Mode::Offboard => !matches!(
            offboard,
            Some(OffboardInput::Attitude { .. } | OffboardInput::Rates { .. })
        ),
        _ => true,
    }
}

/// What a position loss in the air asks for in `mode` (`needs`: [`needs_position`] of it,
/// `blind`: already descending without a position, `sticks`: manual control present): ALTCTL
/// from POSCTL with sticks, descend level (PX4's DESCEND, shown as LAND) in a mode that needs
/// a position (LAND to a point too), else a warning.
#[must_use]
pub fn position_loss_action(mode: Mode, needs: bool, blind: bool, sticks: bool) -> Action {
    if blind || !(needs || mode == Mode::Land) {
        Action::Warn
    } else if mode == Mode::Position && sticks {
        Action::Altitude
    } else {
        Action::Descend
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::vehicle::config::VehicleParams;

    /// The limits with `set` changed; the delay off (COM_FAIL_ACT_T 0: these are the
    /// triggers' tests, the arbiter's hold the delay).
    fn limits(set: &[(&str, f64)]) -> Limits {
        let mut p = Params::default();
        p.set("COM_FAIL_ACT_T", 0.0).expect("in range");
        for (k, v) in set {
            p.set(k, *v).expect("in range");
        }
        let cfg = VehicleParams::from_params(&p).expect("decodes");
        Limits {
            actions: cfg.failsafe,
            datalink_loss_us: cfg.datalink_loss_us,
            action_delay_us: cfg.action_delay_us,
            failure: cfg.failure,
        }
    }

    /// A healthy step in the air at `t_s`.
    fn flying(t_s: f64) -> Health {
        Health {
            now: SimTime::from_us((t_s * 1e6) as u64),
            flying: true,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            inside_fence: true,
            battery: BatteryLevel::Ok,
            has_position: true,
            position_loss: Action::Descend,
            manual_regained: false,
            manual_lost: None,
            offboard_lost: false,
            flown: None,
        }
    }

    fn acted(d: &Decided) -> Vec<(Condition, Action)> {
        d.decisions
            .iter()
            .filter_map(|d| match *d {
                Decision::Act {
                    started, action, ..
                } => Some((started, action)),
                Decision::Said { .. } | Decision::Delayed { .. } => None,
            })
            .collect()
    }

    #[test]
    fn a_healthy_step_decides_nothing() {
        let mut f = Failsafes::default();
        let d = f.update(&flying(1.0), &limits(&[]));
        assert_eq!(d, Decided::default());
        assert!(!f.active(BatteryLevel::Ok));
    }

    #[test]
    fn out_of_the_fence_flies_gf_action_and_inside_again_is_said() {
        let lim = limits(&[("GF_ACTION", 3.0)]);
        let mut f = Failsafes::default();
        let out = Health {
            inside_fence: false,
            ..flying(1.0)
        };
        let d = f.update(&out, &lim);
        assert_eq!(acted(&d), [(Condition::GeofenceBreached, Action::Return)]);
        assert!(f.fence_breached());
        let d = f.update(&flying(2.0), &lim);
        assert_eq!(
            d.texts,
            [(SEVERITY_INFO, "Geofence: inside again".to_string())]
        );
        assert!(!f.fence_breached());
        // GF_ACTION 0: no fence, no breach.
        let mut f = Failsafes::default();
        assert_eq!(
            f.update(&out, &limits(&[("GF_ACTION", 0.0)])),
            Decided::default()
        );
    }

    #[test]
    fn a_tilt_past_fd_fail_r_for_its_time_is_an_attitude_failure() {
        let lim = limits(&[("FD_FAIL_R", 60.0), ("FD_FAIL_R_TTRI", 0.3)]);
        let mut f = Failsafes::default();
        let tilted = |t: f64| Health {
            roll_rad: 70f64.to_radians(),
            ..flying(t)
        };
        assert!(f.update(&tilted(1.0), &lim).decisions.is_empty());
        assert!(f.update(&tilted(1.2), &lim).decisions.is_empty(), "0.2 s");
        let d = f.update(&tilted(1.31), &lim);
        assert_eq!(acted(&d), [(Condition::AttitudeFailure, Action::Terminate)]);
        // On the ground the detector does not look.
        let mut f = Failsafes::default();
        for t in [1.0, 2.0, 3.0] {
            let h = Health {
                flying: false,
                ..tilted(t)
            };
            assert!(f.update(&h, &lim).decisions.is_empty());
        }
    }

    #[test]
    fn a_silent_ground_station_is_a_data_link_loss_and_its_return_is_said() {
        let lim = limits(&[("NAV_DLL_ACT", 2.0), ("COM_DL_LOSS_T", 5.0)]);
        let mut f = Failsafes::default();
        f.heard_ground(SimTime::from_us(1_000_000));
        assert!(f.update(&flying(5.9), &lim).decisions.is_empty());
        let d = f.update(&flying(6.1), &lim);
        assert_eq!(acted(&d), [(Condition::DataLinkLost, Action::Return)]);
        assert!(f.active(BatteryLevel::Ok));
        f.heard_ground(SimTime::from_us(7_000_000));
        let d = f.update(&flying(7.1), &lim);
        assert_eq!(d.texts, [(SEVERITY_INFO, "Data link regained".to_string())]);
    }

    #[test]
    fn the_battery_the_sticks_the_position_and_the_quad_chute_each_report() {
        let lim = limits(&[("COM_LOW_BAT_ACT", 2.0), ("NAV_RCL_ACT", 2.0)]);
        let step = |h: Health| {
            let mut f = Failsafes::default();
            acted(&f.update(&h, &lim))
        };
        let critical = Health {
            battery: BatteryLevel::Critical,
            ..flying(1.0)
        };
        assert_eq!(step(critical)[0].0, Condition::BatteryCritical);
        let sticks = Health {
            manual_lost: Some(Action::Return),
            ..flying(1.0)
        };
        assert_eq!(
            step(sticks),
            [(Condition::ManualControlLost, Action::Return)]
        );
        let blind = Health {
            has_position: false,
            ..flying(1.0)
        };
        assert_eq!(step(blind), [(Condition::PositionLost, Action::Descend)]);
        let mut f = Failsafes::default();
        f.quad_chute();
        let d = f.update(&flying(1.0), &lim);
        assert_eq!(acted(&d), [(Condition::QuadChute, Action::Hold)]);
        assert!(
            d.decisions.iter().all(|d| said(d).is_none()),
            "said where it fired"
        );
        assert!(
            f.update(&flying(1.1), &lim).decisions.is_empty(),
            "reported once"
        );
    }

    #[test]
    fn position_needs_and_losses_follow_the_mode() {
        assert!(!needs_position(Mode::Altitude, None));
        assert!(needs_position(Mode::Offboard, None));
        let att = OffboardInput::Attitude {
            attitude: nalgebra::UnitQuaternion::identity(),
            thrust: 0.5,
        };
        assert!(!needs_position(Mode::Offboard, Some(&att)));
        assert_eq!(
            position_loss_action(Mode::Position, true, false, true),
            Action::Altitude
        );
        assert_eq!(
            position_loss_action(Mode::Mission, true, false, false),
            Action::Descend
        );
        assert_eq!(
            position_loss_action(Mode::Land, false, true, false),
            Action::Warn
        );
        assert_eq!(
            position_loss_action(Mode::Stabilized, false, false, true),
            Action::Warn
        );
    }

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
