//! [`Vehicle::apply`]: each [`VehicleCommand`] in its own small function.

use mission::geo::Geo;
use mission::items::{AltRef, Item};
use nalgebra::Vector3;

use super::failsafe;
use super::navigator::{self, Task};
use super::{
    Event, Mode, Refusal, SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING, Vehicle,
    VehicleCommand,
};
use crate::control::FlightControl;

/// Take-off altitudes above home the vehicle accepts, m.
const TAKEOFF_ALT_RANGE_M: std::ops::RangeInclusive<f64> = 0.5..=1000.0;

impl Vehicle {
    /// Carries out a command, or says why not. A command that changes the mode is the user's
    /// takeover of a failsafe in force (PX4's rule: refused only during a flight termination
    /// or a failsafe disarm; see [`super::commander::arbiter`]).
    pub fn apply(&mut self, cmd: VehicleCommand) -> Result<(), Refusal> {
        let takes_over = cmd.changes_mode();
        if takes_over {
            self.failsafe.may_take_over()?;
        }
        let done = self.apply_command(cmd);
        if takes_over && done.is_ok() {
            self.failsafe.taken_over();
        }
        done
    }

    fn apply_command(&mut self, cmd: VehicleCommand) -> Result<(), Refusal> {
        match cmd {
            VehicleCommand::Arm { force } => self.arm(force),
            VehicleCommand::Disarm { force } => self.disarm(force),
            VehicleCommand::SetMode(m) => self.set_mode(m).map(|()| self.brake_into(m)),
            VehicleCommand::Takeoff { alt_amsl_m } => self.takeoff(alt_amsl_m),
            VehicleCommand::Land => self.set_mode(Mode::Land),
            VehicleCommand::ReturnToLaunch => self.rtl(),
            VehicleCommand::StartMission { first } => self.start_mission(first),
            VehicleCommand::SetCurrentItem(seq) => self.set_current(seq),
            VehicleCommand::Reposition {
                lat_lon_deg,
                alt,
                speed_mps,
                yaw_rad,
            } => self.reposition_command(lat_lon_deg, alt, speed_mps, yaw_rad, true),
            VehicleCommand::MoveHold {
                lat_lon_deg,
                alt,
                speed_mps,
                yaw_rad,
            } => {
                if !self.commander.mode().holds() || !self.flying() || self.failsafe.acting() {
                    return Ok(());
                }
                self.reposition_command(lat_lon_deg, alt, speed_mps, yaw_rad, false)
            }
            VehicleCommand::Do(d) => self.do_command(d),
            VehicleCommand::Orbit { .. } | VehicleCommand::FigureEight { .. } => self.pattern(cmd),
            VehicleCommand::SetHome {
                current,
                lat_lon_deg,
                alt,
            } => self.set_home(current, lat_lon_deg, alt),
            VehicleCommand::SetMission { items, plan_id } => {
                self.check_mission(&items)?;
                self.set_mission(items);
                self.nav.set_plan_id(plan_id);
                Ok(())
            }
            VehicleCommand::LandStart => self.land_start(),
            VehicleCommand::Reboot => self.reboot(),
            VehicleCommand::InjectFailure(inj) => self.inject_failure(&inj),
            VehicleCommand::OffboardSetpoint(sp) => {
                self.offboard.set(sp, self.sensing.now());
                Ok(())
            }
            VehicleCommand::FollowTarget {
                lat_deg,
                lon_deg,
                alt_amsl_m,
                vel_ned_mps,
            } => {
                let at = Geo {
                    lat_deg,
                    lon_deg,
                    alt_m: alt_amsl_m,
                };
                let now = self.sensing.now();
                self.nav
                    .follow_report_at(&self.home(), &at, vel_ned_mps, now);
                Ok(())
            }
            // An injected RC failure: the sticks are not heard.
            VehicleCommand::ManualInput(s) => {
                if self.failures.rc_ok() {
                    self.manual.input(s, self.sensing.now());
                }
                Ok(())
            }
            VehicleCommand::SetRally(points) => {
                self.nav.set_rally(points);
                Ok(())
            }
            VehicleCommand::SetFence(fence) => {
                let home = self.home();
                self.geofence.set(fence, &home);
                self.nav.set_exclusions(self.geofence.exclusions());
                Ok(())
            }
            VehicleCommand::GroundHeartbeat => {
                self.failsafe.heard_ground(self.sensing.now());
                Ok(())
            }
            VehicleCommand::SetParam { name, value } => self
                .set_param(&name, value)
                .map_err(|e| Refusal::Denied(e.to_string())),
        }
    }

    /// DO_REPOSITION: HOLD at the point (`None` keeps that coordinate), at `speed_mps` if
    /// given, heading `yaw_rad` if given.
    fn reposition_command(
        &mut self,
        lat_lon_deg: Option<(f64, f64)>,
        alt: Option<(f64, AltRef)>,
        speed_mps: Option<f64>,
        yaw_rad: Option<f64>,
        change_mode: bool,
    ) -> Result<(), Refusal> {
        let t = navigator::point_ned(
            &self.home(),
            self.nav.home_ned().z,
            &self.here(),
            lat_lon_deg,
            alt,
        );
        if t.z > 0.0 {
            return Err(Refusal::Denied(format!("{:.1} m below home", t.z)));
        }
        self.reposition(t, lat_lon_deg.is_some() && change_mode, change_mode)?;
        self.nav.set_hold_speed(speed_mps);
        if let Some(y) = yaw_rad {
            self.nav.set_heading(y);
        }
        Ok(())
    }

    /// MAV_CMD_INJECT_FAILURE: DENIED while SYS_FAILURE_EN is 0, as PX4.
    fn inject_failure(&mut self, inj: &super::failure::Injection) -> Result<(), Refusal> {
        if !self.failure_injection_enabled() {
            return Err(Refusal::Denied(super::failure::DISABLED.into()));
        }
        let (out, now) = (self.flight.last_sent(), self.sensing.now());
        for (severity, text) in self.failures.injected(inj, &out, now) {
            self.text(severity, text);
        }
        Ok(())
    }

    fn arm(&mut self, force: bool) -> Result<(), Refusal> {
        if let Some(no) = self.position_refusal(self.commander.mode())
            && !force
        {
            self.text(SEVERITY_CRITICAL, format!("Arming denied: {no}"));
            return Err(no);
        }
        let inp = self.prearm_input();
        match self.commander.arm(force, &inp, self.sensing.now()) {
            Ok(false) => return Ok(()),
            Ok(true) => {}
            Err(e) => {
                self.text(SEVERITY_CRITICAL, format!("Arming denied: {e}"));
                return Err(e);
            }
        }
        self.flight.restart();
        self.nav.reset_carrot();
        self.manual.armed();
        self.events.push(Event::Armed(true));
        self.text(SEVERITY_INFO, "Armed");
        // Arming into a mission starts it.
        if self.commander.mode() == Mode::Mission {
            self.nav.start(Task::Mission, &self.here());
        }
        Ok(())
    }

    /// A hold a client asked for, entered at speed, is where the vehicle stops (PX4's
    /// loiter: its braking stop point), not a swing back to where the last setpoint was; so is
    /// a LAND's point. A failsafe's hold stays where it was decided (the fence's hold must not
    /// brake on into the zone: there is no breach prediction here), as does the wing's loiter.
    fn brake_into(&mut self, mode: Mode) {
        if let (Mode::Position | Mode::Hold | Mode::Goto, Some(s)) = (mode, self.braking()) {
            self.nav.hold_braking(&s.pos_ned_m, &s.vel_ned_mps);
        }
    }

    /// The state of a multicopter in flight, to brake from (None on the ground, on the wing).
    fn braking(&self) -> Option<crate::types::VehicleState> {
        (self.sensing.state()).filter(|_| self.flying() && !self.vtol.wing_flies())
    }

    pub(super) fn set_mode(&mut self, mode: Mode) -> Result<(), Refusal> {
        let here = self.here();
        if let Some(no) = self.position_refusal(mode) {
            return Err(no);
        }
        match mode {
            Mode::Offboard
                if !self
                    .offboard
                    .fresh(self.sensing.now(), self.config.typed().offboard_loss_us) =>
            {
                return Err(Refusal::NotNow("no offboard setpoints".into()));
            }
            Mode::Mission if self.nav.mission_len() == 0 => {
                self.text(SEVERITY_WARNING, "Mission rejected: no mission");
                return Err(Refusal::Denied("no mission".into()));
            }
            Mode::Takeoff if !self.commander.armed() => {
                return Err(Refusal::Denied("not armed".into()));
            }
            Mode::Follow if !self.flying() => {
                return Err(Refusal::Denied("not flying".into()));
            }
            // Entered by DO_ORBIT, which says where.
            Mode::Orbit if self.commander.mode() != Mode::Orbit => {
                return Err(Refusal::Denied("orbit needs DO_ORBIT".into()));
            }
            Mode::Altitude | Mode::Stabilized if !self.manual.present() => {
                return Err(Refusal::Denied("no manual control input".into()));
            }
            _ => {}
        }
        if mode.is_manual() {
            self.manual.enter();
        }
        self.set_mode_internal(mode);
        if !self.commander.armed() {
            return Ok(());
        }
        match mode {
            // GOTO set without a target holds where it is (PX4's: no flying back).
            Mode::Position | Mode::Altitude | Mode::Stabilized | Mode::Hold | Mode::Goto => {
                self.nav.start(Task::Hold { target: here }, &here);
            }
            Mode::Takeoff => self.start_takeoff(self.config.typed().takeoff_alt_m),
            Mode::Mission => self.nav.start(Task::Mission, &here),
            Mode::Rtl => self.start_rtl(),
            Mode::Land if !self.failures.gps_ok() => self.descend_blind(),
            Mode::Land => {
                let at = self.braking().map_or(here, |s| {
                    navigator::hold::stop_point(&s.pos_ned_m, &s.vel_ned_mps)
                });
                self.nav.start(Task::Land { xy: (at.x, at.y) }, &here);
            }
            Mode::Offboard => self.nav.start(Task::Offboard, &here),
            Mode::Follow => self
                .nav
                .start(Task::Follow(navigator::follow::Follow::NEW), &here),
            // Already orbiting (set_mode refuses ORBIT otherwise): go on.
            Mode::Orbit => {}
        }
        Ok(())
    }

    /// NAV_TAKEOFF: to `alt_amsl_m` (None: MIS_TAKEOFF_ALT above home).
    fn takeoff(&mut self, alt_amsl_m: Option<f64>) -> Result<(), Refusal> {
        if !self.commander.armed() {
            return Err(Refusal::Denied("not armed".into()));
        }
        if let Some(no) = self.position_refusal(Mode::Takeoff) {
            return Err(no);
        }
        let min = self.config.typed().takeoff_alt_m;
        let alt = match alt_amsl_m {
            Some(a) => a - self.home().alt_m,
            None => min,
        };
        // PX4 reads param 7 as AMSL and raises an altitude below home + MIS_TAKEOFF_ALT to that
        // minimum, saying so (a client that sends a relative 15 m gets a take-off, not a
        // refusal).
        let alt = if alt < min {
            self.text(
                SEVERITY_CRITICAL,
                format!("Using minimum takeoff altitude: {min:.2} m"),
            );
            min
        } else {
            alt
        };
        if !TAKEOFF_ALT_RANGE_M.contains(&alt) {
            return Err(Refusal::Denied(format!(
                "take-off altitude {alt} m out of range"
            )));
        }
        self.start_takeoff(alt);
        Ok(())
    }

    fn rtl(&mut self) -> Result<(), Refusal> {
        if !self.commander.armed() {
            return Err(Refusal::Denied("not armed".into()));
        }
        if let Some(no) = self.position_refusal(Mode::Rtl) {
            return Err(no);
        }
        self.start_rtl();
        Ok(())
    }

    fn start_mission(&mut self, first: Option<usize>) -> Result<(), Refusal> {
        if let Some(f) = first
            && !self.nav.set_current(f)
        {
            return Err(Refusal::Denied(format!("no item {f}")));
        }
        self.set_mode(Mode::Mission)
    }

    /// DO_LAND_START: the mission's landing (from its DO_LAND_START marker), as PX4 flies it;
    /// without one, land here: what MAVProxy's `land` asks of a multicopter.
    fn land_start(&mut self) -> Result<(), Refusal> {
        let marker = self.nav.mission_items().iter().position(|i| {
            matches!(i, Item::Skipped { command, .. } if *command == mission::items::CMD_DO_LAND_START)
        });
        match marker {
            Some(k) => self.start_mission(Some(k)),
            None => self.set_mode(Mode::Land),
        }
    }

    /// A reboot: a fresh vehicle from the parameters, which keeps what PX4 keeps across one
    /// (parameters, mission, fence) and the last state sample and its time (the plant goes on).
    fn reboot(&mut self) -> Result<(), Refusal> {
        if self.commander.armed() {
            return Err(Refusal::Denied("disarm first".into()));
        }
        let mut fresh = Vehicle::new(self.config.table().clone())
            .map_err(|e| Refusal::Denied(format!("parameters: {e}")))?;
        fresh.nav.set_mission(self.nav.mission_items().to_vec());
        fresh.nav.set_plan_id(self.nav.plan_id());
        fresh.nav.set_rally(self.nav.rally().to_vec());
        fresh.geofence = self.geofence.clone();
        if let Some(o) = self.sensing.origin() {
            fresh.set_origin(o);
        }
        fresh.sensing.rebooted_from(&self.sensing);
        fresh.nav.set_heading(self.nav.heading());
        fresh.events = std::mem::take(&mut self.events);
        *self = fresh;
        self.text(SEVERITY_INFO, "Rebooted");
        self.announce_mission_current();
        Ok(())
    }

    fn set_current(&mut self, seq: usize) -> Result<(), Refusal> {
        if !self.nav.set_current(seq) {
            return Err(Refusal::Denied(format!(
                "mission item {seq} does not exist"
            )));
        }
        self.events.push(Event::MissionCurrent);
        Ok(())
    }

    /// DO_ORBIT, or DO_FIGURE_EIGHT (a fixed wing's, as PX4 answers it: a vehicle with no
    /// wing UNSUPPORTED, a VTOL not in forward flight TEMPORARILY_REJECTED; on the wing, HOLD,
    /// PX4's loiter, flying the pattern), about a centre (`None`: here).
    fn pattern(&mut self, cmd: VehicleCommand) -> Result<(), Refusal> {
        let Some((lat_lon_deg, alt)) = cmd.pattern_centre() else {
            return Ok(());
        };
        let centre = navigator::point_ned(
            &self.home(),
            self.nav.home_ned().z,
            &self.here(),
            lat_lon_deg,
            alt,
        );
        let eight = matches!(cmd, VehicleCommand::FigureEight { .. });
        if eight && !self.vtol.capable() {
            return Err(Refusal::Unsupported("a fixed wing's pattern".into()));
        }
        // mav_state 4: MAV_VTOL_STATE_FW (not in a transition).
        if eight && self.vtol.mav_state() != 4 {
            return Err(Refusal::NotNow("not in forward flight".into()));
        }
        if centre.z > 0.0 {
            return Err(Refusal::Denied(format!("{:.1} m below home", centre.z)));
        }
        if !self.flying() {
            return Err(Refusal::Denied("not flying".into()));
        }
        let mode = if eight { Mode::Hold } else { Mode::Orbit };
        if let Some(no) = self.position_refusal(mode) {
            return Err(no);
        }
        let task = match cmd {
            VehicleCommand::Orbit {
                radius_m,
                speed_mps,
                yaw_behaviour,
                ..
            } => {
                let current = (self.commander.mode() == Mode::Orbit)
                    .then(|| self.nav.orbit())
                    .flatten();
                let yaw_now = self.snapshot().attitude().euler_angles().2;
                let asked = (radius_m, speed_mps, yaw_behaviour);
                Task::Orbit(
                    navigator::orbit::Orbit::commanded(centre, asked, current, yaw_now)
                        .map_err(Refusal::Denied)?,
                )
            }
            VehicleCommand::FigureEight {
                major_m,
                minor_m,
                orientation_rad,
                ..
            } => {
                let (asked, r) = (
                    (major_m, minor_m, orientation_rad),
                    self.nav.loiter_radius_m(),
                );
                Task::FigureEight(navigator::figure_eight::FigureEight::new(centre, asked, r))
            }
            _ => return Ok(()),
        };
        let here = self.here();
        self.set_mode_internal(mode);
        self.nav.start(task, &here);
        Ok(())
    }

    /// DO_REPOSITION to `target` (`to_point`: it gave a position). As PX4's commander, with
    /// the change-mode flag: a multicopter given a point flies it in GOTO; the wing (loitering
    /// there), a hold here or a height alone is HOLD. Without it the mode stays.
    fn reposition(
        &mut self,
        target: Vector3<f64>,
        to_point: bool,
        change_mode: bool,
    ) -> Result<(), Refusal> {
        if !self.flying() {
            return Err(Refusal::Denied("not flying".into()));
        }
        if let Some(no) = self.position_refusal(Mode::Hold) {
            return Err(no);
        }
        let here = self.here();
        let wing = self.vtol.wing_flies();
        let mode = if !change_mode {
            self.commander.mode()
        } else if to_point && !wing {
            Mode::Goto
        } else {
            Mode::Hold
        };
        self.set_mode_internal(mode);
        self.nav.start(Task::Hold { target }, &here);
        Ok(())
    }

    /// What PX4's mission feasibility checks refuse ([`navigator::feasibility::feasible`]).
    fn check_mission(&self, items: &[Item]) -> Result<(), Refusal> {
        let cfg = self.config.typed();
        let fenced = cfg.failsafe.fence.is_some();
        let inside = |t: &Vector3<f64>| !fenced || self.fence_allows(t);
        let (home, here) = (self.home(), self.here());
        navigator::feasibility::feasible(items, &home, &here, &inside, cfg.mission_first_wp_max_m)
            .and_then(|()| {
                let req = cfg.mission_takeoff_land_req;
                navigator::feasibility::takeoff_land_required(items, req, !self.flying())
            })
            .map_err(Refusal::Denied)
    }

    /// The mission changed (upload or clear); one flying it holds where it is.
    fn set_mission(&mut self, items: Vec<Item>) {
        let mode = self.commander.mode();
        let was_mission = mode == Mode::Mission && self.flying();
        self.nav.set_mission(items);
        if was_mission {
            self.set_mode_internal(Mode::Hold);
            let here = self.here();
            self.nav.start(Task::Hold { target: here }, &here);
        }
        self.announce_mission_current();
    }

    /// MISSION_CURRENT now, for a change a command made: the navigator's own note of it is
    /// taken, so the next step does not say it again. (Said at the step instead, it would
    /// fall in the flight's record or before it depending on whether the vehicle had stepped
    /// since the upload: a ground station that uploads before the plant's first state.)
    fn announce_mission_current(&mut self) {
        let _ = self.nav.take_current_changed();
        self.events.push(Event::MissionCurrent);
    }

    /// Sets a parameter; the vehicle picks it up at once (the controller on the ground only:
    /// swapping it in flight would drop its integrators).
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), super::config::ParamError> {
        let config = self.config.with(name, value)?;
        let (p, cfg) = (config.table(), config.typed());
        let control = FlightControl::from_params(p)?;
        let forward = self.vtol.refreshed(p)?;
        self.nav.set_limits(cfg.nav);
        self.vtol = forward;
        let charge = (name == "SIM_BAT_CHARGE").then_some(cfg.battery_start);
        self.sensing.recharge(&cfg.battery, charge);
        self.payload.set_outputs(cfg.payload_outputs);
        self.config = config;
        self.sensing.params_changed(self.config.table())?;
        self.announce_notes();
        let swap = self.sensing.landed() || !self.commander.armed();
        self.flight.params_changed(control, swap);
        Ok(())
    }

    /// The hover thrust as a fraction of the rotors' largest collective thrust (what a
    /// normalised thrust of an attitude setpoint holds the nominal vehicle up with).
    #[must_use]
    pub fn hover_thrust_fraction(&self) -> f64 {
        self.config.typed().hover_fraction
    }

    /// A refusal for `mode` without a position, if it needs one (POSCTL is let in: it flies
    /// as ALTCTL).
    fn position_refusal(&self, mode: Mode) -> Option<Refusal> {
        let needs = failsafe::needs_position(mode, self.offboard.input().as_ref());
        (!self.failures.gps_ok() && needs && mode != Mode::Position)
            .then(|| Refusal::Denied("no position estimate (GPS)".into()))
    }

    pub(super) fn start_takeoff(&mut self, alt_m: f64) {
        let here = self.here();
        self.set_mode_internal(Mode::Takeoff);
        self.nav.start(
            Task::Takeoff {
                target: Vector3::new(here.x, here.y, -alt_m),
            },
            &here,
        );
    }
}
