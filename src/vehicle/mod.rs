//! The vehicle core: commander (arming, modes, pre-arm checks, auto-disarm), navigator, flight
//! control and the payload outputs, stepped once per state sample with sim time passed in.
//! Pure: no sockets, no clock, no plant. Its front door:
//!
//! - [`Vehicle::step`]: a state sample at a sim time → rotor and servo outputs;
//! - [`Vehicle::apply`]: a [`VehicleCommand`] → Ok or a [`Refusal`];
//! - [`Vehicle::on_notice`]: what the plant says physically happened ([`PlantNotice`]);
//! - [`Vehicle::snapshot`]: everything telemetry needs, as one `Copy` value;
//! - [`Vehicle::take_events`]: what the ground should hear about.

pub mod command;
pub mod commander;
pub mod config;
pub mod failure;
mod flight;
mod geofence;
pub mod navigator;
pub mod payload;
pub mod sensing;
mod snapshot;
pub mod vtol;

use mission::geo::{DEFAULT_HOME, Geo};
use mission::items::DoCommand;
use nalgebra::Vector3;

pub use command::{OffboardInput, VehicleCommand};
pub use commander::{Mode, Refusal, failsafe};
pub use navigator::MissionState;
pub use navigator::manual;
pub use sensing::{battery, land_detector};
pub use snapshot::Snapshot;

use crate::control::FlightControl;
use crate::time::SimTime;
use commander::{AutoDisarm, Commander, PrearmInput};
use config::{Config, ParamError, Params};
use navigator::offboard::Offboard;
use navigator::{NavAction, Navigator, Task};
use payload::{Payloads, ServoNote};

pub use crate::types::PlantNotice;

/// MAVLink severities the core uses.
pub const SEVERITY_CRITICAL: u8 = 2;
pub const SEVERITY_WARNING: u8 = 4;
pub const SEVERITY_INFO: u8 = 6;

/// Something for the ground to hear about.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// (MAV_SEVERITY, text)
    Text(u8, String),
    /// The plant's news, to pass on.
    Notice(PlantNotice),
    MissionCurrent,
    ItemReached(u16),
    ModeChanged,
    Armed(bool),
    /// A release check of the controller's (said as a text too): for in-process flights'
    /// records.
    ReleaseChecked(crate::control::release::ReleaseVerdict),
}

/// Rotor speeds and servo outputs to send to the plant.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Outputs {
    pub rotor_speed_radps: [f64; 4],
    /// PWM per servo output (index 0 = output 1); `None` = not driven.
    pub servo_pwm_us: [Option<u16>; 16],
}

/// MAVLink's landed state.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum LandedState {
    OnGround,
    Takeoff,
    InAir,
    Landing,
}

/// Home from the origin: PX4 SITL's default home until the first state has set it.
fn home_of(origin: Option<Geo>) -> Geo {
    origin.unwrap_or(DEFAULT_HOME)
}

/// The vehicle core.
pub struct Vehicle {
    /// The parameter table and its typed reading.
    config: Config,
    /// The multicopter controllers, the mixer's load, the outputs last sent.
    flight: flight::Flight,
    nav: Navigator,
    commander: Commander,
    payload: Payloads,
    /// The estimator's feed, the state flown on, the land detector, the battery, sim time.
    sensing: sensing::Sensing,
    offboard: Offboard,
    manual: manual::Manual,
    events: Vec<Event>,
    failures: failure::Failures,
    /// The failsafe triggers and their arbiter.
    failsafe: failsafe::Failsafes,
    /// The uploaded geofence about home, and the distance limits' check.
    geofence: geofence::Geofence,
    vtol: vtol::forward::Forward,
}

mod apply;
mod step;

impl Vehicle {
    pub fn new(params: Params) -> Result<Vehicle, ParamError> {
        let config = Config::new(params)?;
        let (params, cfg) = (config.table(), config.typed());
        let control = FlightControl::from_params(params)?;
        let sensing = sensing::Sensing::new(params, &cfg.battery, cfg.battery_start)?;
        let vtol = vtol::forward::Forward::new(params)?;
        let mut v = Vehicle {
            nav: Navigator::new(cfg.nav),
            payload: Payloads::new(cfg.payload_outputs),
            flight: flight::Flight::new(control),
            config,
            commander: Commander::default(),
            sensing,
            offboard: Offboard::default(),
            manual: manual::Manual::default(),
            events: Vec::new(),
            failures: failure::Failures::default(),
            failsafe: failsafe::Failsafes::default(),
            geofence: geofence::Geofence::default(),
            vtol,
        };
        v.announce_notes();
        Ok(v)
    }

    /// Arm at the first state sample (a flight with no ground station: `run --bench`).
    pub fn arm_when_ready(&mut self) {
        self.commander.arm_when_ready();
    }

    /// The parameter table as it is now.
    #[must_use]
    pub fn params(&self) -> &Params {
        self.config.table()
    }

    /// The geodetic origin of local NED: set by the first state sample's position.
    pub fn set_origin(&mut self, origin: Geo) {
        if self.sensing.set_origin(origin) {
            self.geofence.place(&origin);
            self.nav.set_exclusions(self.geofence.exclusions());
            let _ = self.sensing.params_changed(self.config.table()); // the field at the origin
        }
    }

    /// The geodetic origin of local NED, once set.
    #[must_use]
    pub fn origin(&self) -> Option<Geo> {
        self.sensing.origin()
    }

    /// Whether the mixer could not give all of the controllers' demand at the last step (the
    /// snapshot's `saturated`, without building the snapshot).
    #[must_use]
    pub fn mixer_saturated(&self) -> bool {
        self.flight.mixed().saturated
    }

    /// One `HIL_SENSOR`'s readings.
    pub fn on_sensors(&mut self, s: &crate::estimator::SensorInput) {
        let mut s = *s;
        self.failures.sensors(&mut s);
        self.sensing.on_sensors(&s);
    }

    /// One `HIL_GPS` solution (not heard while a GPS failure is injected).
    pub fn on_gnss(&mut self, g: crate::estimator::GnssSample) {
        self.sensing.on_gnss(g, self.failures.gps_ok());
    }

    /// Whether the controllers fly on the estimator (EST_MODE 1, and sensors arrive).
    #[must_use]
    pub fn on_estimator(&self) -> bool {
        self.sensing.on_estimator()
    }

    /// The estimator's health, when the vehicle flies on it.
    #[must_use]
    pub fn estimator_status(&self) -> Option<crate::estimator::Status> {
        self.sensing.status()
    }

    /// SYS_FAILURE_EN.
    #[must_use]
    pub fn failure_injection_enabled(&self) -> bool {
        self.config.typed().failure.injection_enabled
    }

    /// Whether the ground link is down now (an injected link failure).
    #[must_use]
    pub fn link_down(&self) -> bool {
        self.failures.link_down(self.sensing.now())
    }

    /// Whether `pos` keeps the fence and the distance limits.
    fn fence_allows(&self, pos: &Vector3<f64>) -> bool {
        let home = self.nav.home_ned();
        self.geofence.allows(pos, &home, &self.config.typed().fence)
    }

    /// What happened since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    #[must_use]
    pub fn snapshot(&self) -> Snapshot {
        let task = self.nav.task();
        let taking_off = matches!(task, Task::Takeoff { .. });
        let armed = self.commander.armed();
        let mode = self.commander.mode();
        let landed_state = if self.sensing.landed() && !(armed && taking_off) {
            LandedState::OnGround
        } else if taking_off {
            LandedState::Takeoff
        } else if mode == Mode::Land {
            LandedState::Landing
        } else {
            LandedState::InAir
        };
        Snapshot {
            time: self.sensing.now(),
            mode,
            armed,
            landed: self.sensing.landed(),
            landed_state,
            crashed: self.commander.crashed(),
            state: self.sensing.state(),
            truth: self.sensing.truth(),
            origin: self.sensing.origin(),
            mission_state: self.nav.mission_state(),
            mission_current: self.nav.current(),
            mission_total: self.nav.mission_len(),
            plan_id: self.nav.plan_id(),
            servo_pwm_us: self.servo_outputs(),
            rotor_speed_radps: self.flight.last_sent().rotor_speed_radps,
            thrust_n: self.flight.mixed().thrust_n,
            saturated: self.flight.mixed().saturated,
            hover_thrust_n: self.config.typed().hover_thrust_n,
            rotor_speed_max_radps: self.config.typed().rotor_speed_max_radps,
            released_mask: self.payload.released_mask(),
            battery: self.sensing.battery(),
            failsafe: self.failsafe.active(self.sensing.battery().level),
            fence_enabled: self.config.typed().failsafe.fence.is_some()
                && self.geofence.limits_anything(&self.config.typed().fence),
            fence_breached: self.failsafe.fence_breached(),
            terminated: self.failsafe.terminated(),
            orbit: match task {
                Task::Orbit(o) if mode == Mode::Orbit => Some((o.centre, o.signed_radius_m())),
                _ => None,
            },
            failures: self.failures,
            estimator: self.sensing.status(),
            estimate_ready: self.sensing.estimate_ready(),
            vtol_state: self.vtol.mav_state(),
            vtol_capable: self.vtol.capable(),
            airspeed_failed: self.sensing.airspeed_failed(),
            home_ned_m: self.nav.home_ned(),
        }
    }

    /// The plant's news.
    pub fn on_notice(&mut self, notice: PlantNotice) {
        match &notice {
            PlantNotice::Released {
                station,
                servo_output,
            } => {
                if !self.payload.released(*servo_output, station) {
                    tracing::warn!(
                        station,
                        ?servo_output,
                        "plant released a station no payload output drives"
                    );
                }
            }
            PlantNotice::Crashed { .. } => self.commander.crashed_now(),
        }
        self.events.push(Event::Notice(notice));
        // A crashed vehicle is disarmed at once (rotors off), not at its next step.
        if self.commander.crashed() && self.commander.armed() {
            let _ = self.disarm(true);
        }
    }

    /// The servo outputs now: the payload's, as the failures leave them (a command's change
    /// shows at once, not at the next step: the ground hold waits on it).
    fn servo_outputs(&self) -> [Option<u16>; 16] {
        let mut out = Outputs {
            rotor_speed_radps: [0.0; 4],
            servo_pwm_us: self.payload.outputs_at(self.sensing.now()),
        };
        for (o, pwm) in self.vtol.output_pwms() {
            out.servo_pwm_us[usize::from(o) - 1] = Some(pwm);
        }
        self.failures.outputs(&mut out);
        out.servo_pwm_us
    }

    fn text(&mut self, severity: u8, text: impl Into<String>) {
        self.events.push(Event::Text(severity, text.into()));
    }

    fn announce_notes(&mut self) {
        for n in self.config.typed().notes.clone() {
            tracing::warn!("{n}");
            self.text(SEVERITY_WARNING, n);
        }
    }

    /// Armed and in the air.
    fn flying(&self) -> bool {
        self.commander.armed() && !self.sensing.landed()
    }

    fn here(&self) -> Vector3<f64> {
        self.sensing.here()
    }

    /// Home: the origin, or PX4 SITL's default home before the first state.
    #[must_use]
    pub fn home(&self) -> Geo {
        home_of(self.sensing.origin())
    }

    /// DO_SET_HOME, as PX4's: here (TEMPORARILY_REJECTED without a position), or the point
    /// given (DENIED without both coordinates); no distance check. The next return goes
    /// there, and the fence's distances and relative altitudes count from it.
    fn set_home(
        &mut self,
        current: bool,
        lat_lon_deg: Option<(f64, f64)>,
        alt: Option<(f64, mission::items::AltRef)>,
    ) -> Result<(), Refusal> {
        let at = if current {
            match self.sensing.state() {
                Some(s) if self.failures.gps_ok() => s.pos_ned_m,
                _ => return Err(Refusal::NotNow("no position".into())),
            }
        } else {
            if lat_lon_deg.is_none() || alt.is_none() {
                return Err(Refusal::Denied("DO_SET_HOME needs a position".into()));
            }
            let home_z = self.nav.home_ned().z;
            navigator::point_ned(&self.home(), home_z, &self.here(), lat_lon_deg, alt)
        };
        self.nav.set_home(at);
        Ok(())
    }

    fn set_mode_internal(&mut self, mode: Mode) {
        if self.commander.set_mode(mode) {
            self.events.push(Event::ModeChanged);
        }
    }

    fn prearm_input(&self) -> PrearmInput {
        PrearmInput {
            has_state: self.sensing.state().is_some() && self.sensing.estimate_ready(),
            landed: self.sensing.landed(),
            mission_loaded: self.nav.mission_len() > 0,
            inside_fence: self.config.typed().failsafe.fence.is_none()
                || self.fence_allows(&self.here()),
            battery: self.sensing.battery().level,
            terminated: self.failsafe.terminated(),
        }
    }

    /// Carries out a DO_ command (from a mission item or a ground station).
    fn do_command(&mut self, d: DoCommand) -> Result<(), Refusal> {
        let before = self.payload.servos();
        let notes = match d {
            DoCommand::SetServo { output, pwm_us } => self
                .payload
                .set_servo(output, pwm_us)?
                .into_iter()
                .collect(),
            DoCommand::SetActuator { values } => self.payload.set_actuator(values)?,
            DoCommand::Gripper { instance, release } => self
                .payload
                .gripper(instance, release)?
                .into_iter()
                .collect(),
            DoCommand::VtolTransition { to_fixed_wing } => {
                let flying = self.flying();
                let (state, now) = (self.sensing.state(), self.sensing.now());
                if let Some(said) = self
                    .vtol
                    .request(to_fixed_wing, state.as_ref(), now, flying)?
                {
                    self.text(SEVERITY_INFO, said);
                }
                // GOTO is a multicopter's: on the wing its point is a hold's loiter.
                if self.vtol.wing_flies() && self.commander.mode() == Mode::Goto {
                    self.set_mode_internal(Mode::Hold);
                }
                Vec::new()
            }
            DoCommand::ChangeSpeed { speed_mps } => {
                if let Some(s) = speed_mps {
                    self.nav.set_cruise(s);
                }
                Vec::new()
            }
        };
        for ServoNote::AlreadyReleased(name) in notes {
            self.text(SEVERITY_INFO, format!("payload {name} already released"));
        }
        self.releases_commanded(&before);
        Ok(())
    }

    /// After a servo command (`before`: the commanded PWMs before it): a release through a
    /// held output is said (the hook does not open); the station outputs that now ask for a
    /// release are fed forward. In the air the servo then moves `PLD_FF_LEAD` later, so the
    /// rotors' lagging response to the feed-forward and the payload's going cancel; on the
    /// ground nothing lags behind a moment, and the ground hold, which waits on the outputs,
    /// lets time run only when they change.
    fn releases_commanded(&mut self, before: &[Option<u16>; 16]) {
        let after = self.payload.servos();
        for output in self.failures.held_changed(before, &after) {
            self.text(
                SEVERITY_CRITICAL,
                format!("Servo {output} stuck: payload not released"),
            );
        }
        let cfg = self.config.typed();
        let (lead_s, feed_forward) = (cfg.release_lead_s, cfg.release_ff);
        for output in self.payload.newly_asked(before) {
            // The fixed-wing loops are ours whichever multicopter controller flies: their
            // feed-forward goes with PLD_FF_EN alone.
            if let Some(state) = self.sensing.state()
                && feed_forward
            {
                let mask = self.payload.released_mask();
                let model = &self.config.typed().release;
                self.vtol.release_trim(&state, model, mask, output);
            }
            // The check weighs the multicopter's mass estimate, which learns only while the
            // rotors carry the vehicle: a release in forward flight is fed forward, unchecked.
            let check = !self.vtol.wing_flies();
            if self.flight.release_commanded(output, check)
                && lead_s > 0.0
                && !self.sensing.landed()
            {
                let shown = before[usize::from(output).saturating_sub(1).min(15)];
                let until = self.sensing.now().plus_secs(lead_s);
                self.payload.lead(output, shown, until);
            }
        }
    }

    fn nav_action(&mut self, a: NavAction) {
        match a {
            // A mission's DO item that cannot be done is skipped, as PX4 does.
            NavAction::Do(d) => {
                if let Err(e) = self.do_command(d) {
                    self.text(SEVERITY_WARNING, format!("Mission item skipped: {e}"));
                }
            }
            NavAction::Landed => {
                if self.commander.armed() && self.sensing.landed() {
                    let _ = self.disarm(false);
                }
            }
            NavAction::ReturnToLaunch => self.start_rtl(),
            NavAction::Warn(text) => self.text(SEVERITY_WARNING, text),
            NavAction::Skipped { seq, command, what } => self.text(
                SEVERITY_INFO,
                format!(
                    "Mission item {seq} (command {command}) skipped: {what} not on this vehicle"
                ),
            ),
        }
    }

    fn disarm(&mut self, force: bool) -> Result<(), Refusal> {
        match self.commander.disarm(force, self.sensing.landed()) {
            Ok(true) => {
                self.disarmed();
                Ok(())
            }
            Ok(false) => Ok(()),
            Err(e) => {
                self.text(SEVERITY_CRITICAL, format!("Disarming denied: {e}"));
                Err(e)
            }
        }
    }

    /// What follows a disarm, however it came.
    fn disarmed(&mut self) {
        self.failsafe.disarmed();
        self.nav.idle();
        self.events.push(Event::Armed(false));
        self.text(SEVERITY_INFO, "Disarmed");
    }

    fn auto_disarm(&mut self, now: SimTime) {
        let idle_on_ground = matches!(
            self.nav.task(),
            Task::Idle | Task::Hold { .. } | Task::Land { .. }
        );
        let why = self.commander.auto_disarm(
            now,
            self.sensing.landed(),
            idle_on_ground,
            self.config.typed().disarm_land_s,
            self.config.typed().disarm_preflight_s,
        );
        if let Some(why) = why {
            self.disarmed();
            self.text(
                SEVERITY_INFO,
                match why {
                    AutoDisarm::Landed => "Landing detected",
                    AutoDisarm::NoTakeoff => "Disarmed: no take-off",
                },
            );
        }
    }
}

#[cfg(test)]
mod reposition_tests;
#[cfg(test)]
mod tests;
