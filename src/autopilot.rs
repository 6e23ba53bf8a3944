//! The vehicle core: commander (arming, modes, pre-arm checks, auto-disarm), navigator, flight
//! control and the payload outputs, stepped once per sensor sample with sim time passed in.
//! Pure: no sockets, no clock. The link layer turns MAVLink into calls on [`Autopilot`] and its
//! [`Event`]s back into MAVLink.

use mission::items::Item;
use nalgebra::{UnitQuaternion, Vector3};
use sitl::geo::Geo;

use crate::control::{FlightControl, Setpoint, VehicleState};
use crate::navigator::{Action, MissionState, NavLimits, Navigator, Task};
use crate::params::{ParamError, Params};

/// Flight modes, with PX4's numbering (`custom_mode = main << 16 | sub << 24`).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Mode {
    /// POSCTL: we hold position (there are no sticks).
    Position,
    Hold,
    Takeoff,
    Mission,
    Rtl,
    Land,
    Offboard,
}

const MAIN_POSCTL: u8 = 3;
const MAIN_AUTO: u8 = 4;
const MAIN_OFFBOARD: u8 = 6;
const SUB_TAKEOFF: u8 = 2;
const SUB_LOITER: u8 = 3;
const SUB_MISSION: u8 = 4;
const SUB_RTL: u8 = 5;
const SUB_LAND: u8 = 6;

impl Mode {
    /// PX4 (main, sub) mode numbers.
    #[must_use]
    pub fn px4(self) -> (u8, u8) {
        match self {
            Mode::Position => (MAIN_POSCTL, 0),
            Mode::Hold => (MAIN_AUTO, SUB_LOITER),
            Mode::Takeoff => (MAIN_AUTO, SUB_TAKEOFF),
            Mode::Mission => (MAIN_AUTO, SUB_MISSION),
            Mode::Rtl => (MAIN_AUTO, SUB_RTL),
            Mode::Land => (MAIN_AUTO, SUB_LAND),
            Mode::Offboard => (MAIN_OFFBOARD, 0),
        }
    }

    /// HEARTBEAT.custom_mode.
    #[must_use]
    pub fn custom_mode(self) -> u32 {
        let (main, sub) = self.px4();
        (u32::from(main) << 16) | (u32::from(sub) << 24)
    }

    /// From PX4 (main, sub) numbers; `None` for modes this vehicle does not have.
    #[must_use]
    pub fn from_px4(main: u8, sub: u8) -> Option<Mode> {
        match (main, sub) {
            (MAIN_POSCTL, _) => Some(Mode::Position),
            (MAIN_AUTO, SUB_LOITER) => Some(Mode::Hold),
            (MAIN_AUTO, SUB_TAKEOFF) => Some(Mode::Takeoff),
            (MAIN_AUTO, SUB_MISSION) => Some(Mode::Mission),
            (MAIN_AUTO, SUB_RTL) => Some(Mode::Rtl),
            (MAIN_AUTO, SUB_LAND) => Some(Mode::Land),
            (MAIN_OFFBOARD, _) => Some(Mode::Offboard),
            _ => None,
        }
    }

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Mode::Position => "POSCTL",
            Mode::Hold => "HOLD",
            Mode::Takeoff => "TAKEOFF",
            Mode::Mission => "MISSION",
            Mode::Rtl => "RTL",
            Mode::Land => "LAND",
            Mode::Offboard => "OFFBOARD",
        }
    }
}

/// Why a request was refused (it maps to a MAVLink result).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// Not now, maybe later (TEMPORARILY_REJECTED).
    #[error("{0}")]
    NotNow(String),
    /// Not in this state (DENIED).
    #[error("{0}")]
    Denied(String),
}

/// Something for the ground to hear about.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// (MAV_SEVERITY, text)
    Text(u8, String),
    MissionCurrent,
    ItemReached(u16),
    ModeChanged,
    Armed(bool),
}

pub const SEVERITY_CRITICAL: u8 = 2;
pub const SEVERITY_WARNING: u8 = 4;
pub const SEVERITY_INFO: u8 = 6;

/// Rotor speeds and servo outputs to send to the plant.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Outputs {
    pub rotor_speed_radps: [f64; 4],
    /// PWM per servo output (index 0 = output 1); `None` = not driven.
    pub servo_pwm_us: [Option<u16>; 16],
}

/// A station as the autopilot knows it.
#[derive(Clone, Debug, PartialEq)]
pub struct Payload {
    pub name: String,
    pub output: u8,
    /// The plant said it is gone.
    pub released: bool,
}

/// The vehicle core.
pub struct Autopilot {
    pub params: Params,
    control: FlightControl,
    pub nav: Navigator,
    pub mode: Mode,
    pub armed: bool,
    pub landed: bool,
    pub crashed: bool,
    pub payloads: Vec<Payload>,
    servos: [Option<u16>; 16],
    pub state: Option<VehicleState>,
    /// Home = the local origin, on the ground where the vehicle started.
    pub origin: Option<Geo>,
    pub time_us: u64,
    armed_at_us: u64,
    landed_since_us: Option<u64>,
    took_off: bool,
    yaw_sp: f64,
    offboard: Option<Setpoint>,
    pub events: Vec<Event>,
    last_thrust_n: f64,
    /// Arm as soon as a state estimate exists (`run --bench`).
    pub arm_when_ready: bool,
    cached: Cached,
}

/// Parameters read every step, looked up once (and again when a parameter is set).
#[derive(Copy, Clone, Debug, PartialEq)]
struct Cached {
    hover_n: f64,
    disarm_land_s: f64,
    disarm_preflight_s: f64,
    idle_radps: f64,
}

impl Cached {
    fn of(p: &Params) -> Cached {
        Cached {
            hover_n: p.get("VEH_MASS").unwrap_or(36.47) * p.get("VEH_GRAVITY").unwrap_or(9.81),
            disarm_land_s: p.get("COM_DISARM_LAND").unwrap_or(2.0),
            disarm_preflight_s: p.get("COM_DISARM_PRFLT").unwrap_or(10.0),
            idle_radps: p.get("ROT_W_IDLE").unwrap_or(2.0),
        }
    }
}

impl Autopilot {
    pub fn new(params: Params) -> Result<Autopilot, ParamError> {
        let control = FlightControl::from_params(&params)?;
        let nav = Navigator::new(Self::limits(&params)?);
        let payloads = vec![
            Payload {
                name: "right".into(),
                output: params.get("PLD_RIGHT_OUT")? as u8,
                released: false,
            },
            Payload {
                name: "left".into(),
                output: params.get("PLD_LEFT_OUT")? as u8,
                released: false,
            },
        ];
        let cached = Cached::of(&params);
        Ok(Autopilot {
            cached,
            params,
            control,
            nav,
            mode: Mode::Hold,
            armed: false,
            landed: true,
            crashed: false,
            payloads,
            servos: [None; 16],
            state: None,
            origin: None,
            time_us: 0,
            armed_at_us: 0,
            landed_since_us: None,
            took_off: false,
            yaw_sp: 0.0,
            offboard: None,
            events: Vec::new(),
            last_thrust_n: 0.0,
            arm_when_ready: false,
        })
    }

    fn limits(p: &Params) -> Result<NavLimits, ParamError> {
        Ok(NavLimits {
            cruise_mps: p.get("MPC_XY_CRUISE")?,
            up_mps: p.get("MPC_Z_VEL_MAX_UP")?.min(2.0),
            down_mps: p.get("MPC_Z_VEL_MAX_DN")?.min(1.5),
            land_mps: p.get("MPC_LAND_SPEED")?,
            accept_m: p.get("NAV_ACC_RAD")?,
        })
    }

    /// Sets a parameter; the controllers pick it up at once.
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let mut p = self.params.clone();
        p.set(name, value)?;
        let control = FlightControl::from_params(&p)?;
        self.nav.limits = Self::limits(&p)?;
        for (pl, key) in self
            .payloads
            .iter_mut()
            .zip(["PLD_RIGHT_OUT", "PLD_LEFT_OUT"])
        {
            pl.output = p.get(key)? as u8;
        }
        self.params = p;
        self.cached = Cached::of(&self.params);
        // Swapping the controller in flight would drop its integrators: only on the ground.
        if self.landed || !self.armed {
            self.control = control;
        }
        Ok(())
    }

    fn text(&mut self, severity: u8, text: impl Into<String>) {
        self.events.push(Event::Text(severity, text.into()));
    }

    fn here(&self) -> Vector3<f64> {
        self.state.map_or(Vector3::zeros(), |s| s.pos_ned_m)
    }

    fn set_mode_internal(&mut self, mode: Mode) {
        if self.mode != mode {
            self.mode = mode;
            self.events.push(Event::ModeChanged);
        }
    }

    /// Which pre-arm check fails, if any.
    fn prearm(&self, mode: Mode) -> Option<String> {
        if self.state.is_none() {
            return Some("no state estimate yet".into());
        }
        if self.crashed {
            return Some("vehicle crashed".into());
        }
        if !self.landed {
            return Some("not landed".into());
        }
        if mode == Mode::Mission && self.nav.items.is_empty() {
            return Some("no mission".into());
        }
        None
    }

    /// Arms (pre-arm checks unless `force`).
    pub fn arm(&mut self, force: bool) -> Result<(), Refusal> {
        if self.armed {
            return Ok(());
        }
        if !force && let Some(why) = self.prearm(self.mode) {
            self.text(SEVERITY_CRITICAL, format!("Arming denied: {why}"));
            return Err(Refusal::Denied(why));
        }
        self.armed = true;
        self.armed_at_us = self.time_us;
        self.took_off = false;
        self.landed_since_us = None;
        self.control =
            FlightControl::from_params(&self.params).map_err(|e| Refusal::Denied(e.to_string()))?;
        self.nav.reset_carrot();
        self.events.push(Event::Armed(true));
        self.text(SEVERITY_INFO, "Armed");
        // Arming into a mission starts it.
        if self.mode == Mode::Mission {
            let here = self.here();
            self.nav.start(Task::Mission, &here);
        }
        Ok(())
    }

    /// Disarms (only on the ground unless `force`).
    pub fn disarm(&mut self, force: bool) -> Result<(), Refusal> {
        if !self.armed {
            return Ok(());
        }
        if !force && !self.landed {
            self.text(SEVERITY_CRITICAL, "Disarming denied: not landed");
            return Err(Refusal::Denied("not landed".into()));
        }
        self.armed = false;
        self.nav.task = Task::Idle;
        self.events.push(Event::Armed(false));
        self.text(SEVERITY_INFO, "Disarmed");
        Ok(())
    }

    /// Switches mode. `offboard_ready`: a setpoint arrived recently (the link knows).
    pub fn set_mode(&mut self, mode: Mode, offboard_ready: bool) -> Result<(), Refusal> {
        let here = self.here();
        match mode {
            Mode::Offboard if !offboard_ready => {
                return Err(Refusal::NotNow("no offboard setpoints".into()));
            }
            Mode::Mission if self.nav.items.is_empty() => {
                self.text(SEVERITY_WARNING, "Mission rejected: no mission");
                return Err(Refusal::Denied("no mission".into()));
            }
            Mode::Takeoff if !self.armed => {
                return Err(Refusal::Denied("not armed".into()));
            }
            _ => {}
        }
        self.set_mode_internal(mode);
        if !self.armed {
            return Ok(());
        }
        match mode {
            Mode::Position | Mode::Hold => self.nav.start(
                Task::Hold {
                    target: self.hold_point(),
                },
                &here,
            ),
            Mode::Takeoff => {
                let alt = self.params.get("MIS_TAKEOFF_ALT").unwrap_or(2.5);
                self.start_takeoff(alt);
            }
            Mode::Mission => self.nav.start(Task::Mission, &here),
            Mode::Rtl => self.start_rtl(),
            Mode::Land => self.nav.start(
                Task::Land {
                    xy: (here.x, here.y),
                },
                &here,
            ),
            Mode::Offboard => self.nav.start(Task::Offboard, &here),
        }
        Ok(())
    }

    fn hold_point(&self) -> Vector3<f64> {
        let h = self.here();
        if self.landed {
            h
        } else {
            Vector3::new(h.x, h.y, h.z)
        }
    }

    fn start_takeoff(&mut self, alt_m: f64) {
        let here = self.here();
        self.set_mode_internal(Mode::Takeoff);
        self.nav.start(
            Task::Takeoff {
                target: Vector3::new(here.x, here.y, -alt_m),
            },
            &here,
        );
    }

    fn start_rtl(&mut self) {
        let here = self.here();
        // Return at RTL_RETURN_ALT, or higher if already higher: fixed now, not re-evaluated.
        let alt = self
            .params
            .get("RTL_RETURN_ALT")
            .unwrap_or(30.0)
            .max(-here.z);
        self.set_mode_internal(Mode::Rtl);
        self.nav.start(Task::Rtl { alt, phase: 0 }, &here);
    }

    /// NAV_TAKEOFF: to `alt_m` above home (None: MIS_TAKEOFF_ALT).
    pub fn takeoff(&mut self, alt_m: Option<f64>) -> Result<(), Refusal> {
        if !self.armed {
            return Err(Refusal::Denied("not armed".into()));
        }
        let alt = alt_m.unwrap_or_else(|| self.params.get("MIS_TAKEOFF_ALT").unwrap_or(2.5));
        if !(0.5..=1000.0).contains(&alt) {
            return Err(Refusal::Denied(format!(
                "take-off altitude {alt} m out of range"
            )));
        }
        self.start_takeoff(alt);
        Ok(())
    }

    pub fn land(&mut self) -> Result<(), Refusal> {
        self.set_mode(Mode::Land, false)
    }

    pub fn rtl(&mut self) -> Result<(), Refusal> {
        if !self.armed {
            return Err(Refusal::Denied("not armed".into()));
        }
        self.start_rtl();
        Ok(())
    }

    /// MISSION_START from `first`.
    pub fn start_mission(&mut self, first: Option<usize>) -> Result<(), Refusal> {
        if let Some(f) = first
            && !self.nav.set_current(f)
        {
            return Err(Refusal::Denied(format!("no item {f}")));
        }
        self.set_mode(Mode::Mission, false)
    }

    /// DO_REPOSITION: hold at a local NED point (None keeps that coordinate).
    pub fn reposition(&mut self, target: Vector3<f64>) -> Result<(), Refusal> {
        if !self.armed || self.landed {
            return Err(Refusal::Denied("not flying".into()));
        }
        let here = self.here();
        self.set_mode_internal(Mode::Hold);
        self.nav.start(Task::Hold { target }, &here);
        Ok(())
    }

    /// The mission changed (upload or clear).
    pub fn set_mission(&mut self, items: Vec<Item>) {
        let was_mission = self.mode == Mode::Mission && self.armed && !self.landed;
        self.nav.set_mission(items);
        if was_mission {
            self.set_mode_internal(Mode::Hold);
            let here = self.here();
            self.nav.start(Task::Hold { target: here }, &here);
        }
        self.events.push(Event::MissionCurrent);
    }

    pub fn set_current(&mut self, seq: usize) -> bool {
        let ok = self.nav.set_current(seq);
        if ok {
            self.events.push(Event::MissionCurrent);
        }
        ok
    }

    /// An offboard setpoint (local NED).
    pub fn offboard_setpoint(&mut self, sp: Setpoint) {
        self.offboard = Some(sp);
    }

    /// Setpoints stopped: leave OFFBOARD for HOLD.
    pub fn offboard_lost(&mut self) {
        if self.mode == Mode::Offboard {
            self.text(SEVERITY_WARNING, "Offboard setpoints lost: holding");
            self.offboard = None;
            let here = self.here();
            self.set_mode_internal(Mode::Hold);
            if self.armed {
                self.nav.start(Task::Hold { target: here }, &here);
            }
        }
    }

    /// Servo output `output` (1-16) to `pwm_us`; reports payload releases.
    pub fn set_servo(&mut self, output: u8, pwm_us: u16) -> Result<(), Refusal> {
        if !(1..=16).contains(&output) {
            return Err(Refusal::Denied(format!("no servo output {output}")));
        }
        if let Some(p) = self.payloads.iter().find(|p| p.output == output)
            && pwm_us >= 1700
            && p.released
        {
            let t = format!("payload {} already released", p.name);
            self.text(SEVERITY_INFO, t);
        }
        self.servos[usize::from(output) - 1] = Some(pwm_us);
        Ok(())
    }

    /// DO_GRIPPER: instance 1 = right, 2 = left; release or grab.
    pub fn gripper(&mut self, instance: u8, release: bool) -> Result<(), Refusal> {
        let Some(p) = self.payloads.get(usize::from(instance).wrapping_sub(1)) else {
            return Err(Refusal::Denied(format!("no gripper {instance}")));
        };
        let out = p.output;
        self.set_servo(out, if release { 1900 } else { 1100 })
    }

    /// DO_SET_ACTUATOR: value N (−1..1) on output 8 + N.
    pub fn set_actuator(&mut self, values: [Option<f64>; 4]) -> Result<(), Refusal> {
        for (i, v) in values.iter().enumerate() {
            if let Some(v) = v {
                let pwm = (1500.0 + 500.0 * v.clamp(-1.0, 1.0)).round() as u16;
                self.set_servo(9 + i as u8, pwm)?;
            }
        }
        Ok(())
    }

    /// A STATUSTEXT from the plant: releases and crashes.
    pub fn on_plant_text(&mut self, text: &str) {
        if let Some(name) = text
            .strip_prefix("payload ")
            .and_then(|t| t.strip_suffix(" released"))
        {
            if let Some(p) = self.payloads.iter_mut().find(|p| p.name == name) {
                p.released = true;
            }
            self.text(SEVERITY_INFO, text.to_string());
        } else if text.starts_with("crash") {
            self.crashed = true;
            self.text(SEVERITY_CRITICAL, text.to_string());
        }
    }

    /// Current servo outputs.
    #[must_use]
    pub fn servos(&self) -> [Option<u16>; 16] {
        self.servos
    }

    /// Last commanded collective thrust.
    #[must_use]
    pub fn thrust_n(&self) -> f64 {
        self.last_thrust_n
    }

    /// One step on a new state estimate, sim time `time_us`.
    pub fn step(&mut self, mut state: VehicleState, time_us: u64) -> Outputs {
        let dt_s = match self.state {
            Some(prev) if time_us > prev.time_us => {
                ((time_us - prev.time_us) as f64 * 1e-6).min(0.1)
            }
            _ => 0.004,
        };
        self.time_us = time_us;
        // Land detector: on the ground at home height, (nearly) still.
        let alt = -state.pos_ned_m.z;
        let hover_n = self.cached.hover_n;
        self.landed = alt < 0.3
            && state.vel_ned_mps.norm() < 0.5
            && (!self.armed || self.last_thrust_n < 1.05 * hover_n || !self.took_off);
        state.landed = self.landed;
        if !self.landed && self.armed && alt > 1.0 {
            self.took_off = true;
        }
        if self.state.is_none() {
            self.yaw_sp = state.attitude.euler_angles().2;
        }
        self.state = Some(state);
        let origin = self.origin.unwrap_or(sitl::geo::DEFAULT_HOME);
        if self.arm_when_ready && !self.armed {
            self.arm_when_ready = false;
            let _ = self.arm(false);
        }

        // Auto-disarm.
        if self.armed {
            if self.landed && self.took_off {
                let since = *self.landed_since_us.get_or_insert(time_us);
                if (time_us - since) as f64 * 1e-6 >= self.cached.disarm_land_s {
                    let _ = self.disarm(false);
                    self.text(SEVERITY_INFO, "Landing detected");
                }
            } else {
                self.landed_since_us = None;
            }
            let prflt = self.cached.disarm_preflight_s;
            let idle_on_ground = !self.took_off
                && matches!(
                    self.nav.task,
                    Task::Idle | Task::Hold { .. } | Task::Land { .. }
                );
            if self.armed
                && idle_on_ground
                && self.landed
                && prflt > 0.0
                && (time_us - self.armed_at_us) as f64 * 1e-6 > prflt
            {
                let _ = self.disarm(false);
                self.text(SEVERITY_INFO, "Disarmed: no take-off");
            }
        }
        if self.crashed && self.armed {
            let _ = self.disarm(true);
        }

        let home = Vector3::zeros();
        let yaw = self.yaw_sp;
        let here = state.pos_ned_m;
        let (mut sp, actions) =
            self.nav
                .step(&here, self.landed, &home, &origin, time_us, dt_s, yaw);
        if self.mode == Mode::Offboard
            && let Some(o) = self.offboard
        {
            sp = o;
        }
        // Items reached first, then what they asked for (a landed LAND item, then the disarm).
        if self.nav.current_changed {
            self.nav.current_changed = false;
            self.events.push(Event::MissionCurrent);
        }
        for seq in std::mem::take(&mut self.nav.reached) {
            self.events.push(Event::ItemReached(seq));
        }
        for a in actions {
            match a {
                Action::SetServo { output, pwm_us } => {
                    let _ = self.set_servo(output, pwm_us);
                }
                Action::SetActuator { values } => {
                    let _ = self.set_actuator(values);
                }
                Action::Gripper { instance, release } => {
                    let _ = self.gripper(instance, release);
                }
                Action::ChangeSpeed { speed_mps } => {
                    if let Some(s) = speed_mps {
                        self.nav.limits.cruise_mps = s;
                    }
                }
                Action::Land => {
                    if self.armed && self.landed {
                        let _ = self.disarm(false);
                    }
                }
                Action::ReturnToLaunch => self.start_rtl(),
            }
        }
        // Takeoff done: hold there.
        if self.mode == Mode::Takeoff
            && let Task::Takeoff { target } = self.nav.task
            && (here - target).norm() < 0.5
        {
            self.set_mode_internal(Mode::Hold);
            self.nav.start(Task::Hold { target }, &here);
        }

        let outputs = if !self.armed {
            self.nav.reset_carrot();
            [0.0; 4]
        } else if self.landed && !self.wants_air(&sp) {
            // Armed on the ground: idle, and the controllers start afresh at lift-off.
            if let Ok(c) = FlightControl::from_params(&self.params) {
                self.control = c;
            }
            self.nav.reset_carrot();
            [self.cached.idle_radps; 4]
        } else {
            let out = self.control.update(&state, &sp, dt_s);
            self.last_thrust_n = out.mixer.thrust_n;
            out.mixer.rotor_speed_radps
        };
        if !self.armed {
            self.last_thrust_n = 0.0;
        }
        Outputs {
            rotor_speed_radps: outputs,
            servo_pwm_us: self.servos,
        }
    }

    fn wants_air(&self, sp: &Setpoint) -> bool {
        let here = self.here();
        sp.pos_ned_m.z < here.z - 0.05 || sp.vel_ned_mps.z < -0.05
    }

    /// MISSION_CURRENT's state.
    #[must_use]
    pub fn mission_state(&self) -> MissionState {
        self.nav.state
    }

    /// Attitude now (identity before the first state).
    #[must_use]
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        self.state
            .map_or(UnitQuaternion::identity(), |s| s.attitude)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_mode_numbers() {
        assert_eq!(Mode::Mission.custom_mode(), (4 << 16) | (4 << 24));
        assert_eq!(Mode::Offboard.custom_mode(), 6 << 16);
        for m in [
            Mode::Position,
            Mode::Hold,
            Mode::Takeoff,
            Mode::Mission,
            Mode::Rtl,
            Mode::Land,
            Mode::Offboard,
        ] {
            let (a, b) = m.px4();
            assert_eq!(Mode::from_px4(a, b), Some(m));
        }
        assert_eq!(Mode::from_px4(1, 0), None);
    }
}
