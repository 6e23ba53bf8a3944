//! [`Vehicle::step`]: one state sample in, rotor and servo outputs out.

use super::failsafe::{self, Action, Decision, Health};
use super::navigator::rtl::RtlPhase;
use super::navigator::{NavInput, Task};
use super::sensing::{LandContext, Sensed};
use super::vtol::forward::{VtolInput, VtolNote};
use super::{Event, Mode, Outputs, SEVERITY_CRITICAL, SEVERITY_WARNING, Vehicle};
use crate::control::fixedwing::FwOutput;
use crate::control::{Target, VehicleState};
use crate::time::SimTime;

impl Vehicle {
    /// One step on a new state sample at sim time `now`.
    /// `truth` is the plant's state: the vehicle flies on it, or on its estimator's estimate
    /// of it ([`Vehicle::on_sensors`]).
    pub fn step(&mut self, mut truth: VehicleState, now: SimTime) -> Outputs {
        let ctx = LandContext {
            armed: self.commander.armed(),
            took_off: self.commander.took_off(),
            thrust_n: self.flight.mixed().thrust_n,
            hover_thrust_n: self.config.typed().hover_thrust_n,
            fixed_wing: self.vtol.mav_state() == 4,
        };
        // The pitot of the plant's state fails as the HIL_SENSOR one does.
        truth.airspeed_mps = self.failures.airspeed(truth.airspeed_mps, now);
        let sensed = self.sensing.step(truth, now, &ctx);
        let Sensed {
            state, dt_s, first, ..
        } = sensed;
        if sensed.airspeed_failed {
            self.text(SEVERITY_CRITICAL, super::sensing::airspeed::FAILED_TEXT);
        }
        self.commander.note_flight(state.landed, -state.pos_ned_m.z);
        if first {
            self.nav.set_heading(state.attitude.euler_angles().2);
        }
        // Armed as soon as the pre-arm checks pass (the estimator may take a while to align).
        if self.commander.arm_wanted()
            && (self.commander.armed()
                || self
                    .apply(super::VehicleCommand::Arm { force: false })
                    .is_ok())
        {
            self.commander.arm_done();
        }
        self.auto_disarm(now);
        // Every failsafe trigger, one decision, flown (offboard setpoints too old included:
        // before anything flies on them).
        self.failsafes(now, dt_s);
        if self.commander.crashed() && self.commander.armed() {
            let _ = self.disarm(true);
        }
        let sp = self.navigate(&state, now, dt_s);
        let (rotors, fw) = self.vtol_step(&state, &sp, dt_s);
        let mut out = Outputs {
            rotor_speed_radps: rotors,
            servo_pwm_us: self.payload.outputs_at(now),
        };
        for (o, pwm) in fw.iter().flat_map(|f| f.pwm_us()) {
            out.servo_pwm_us[usize::from(o) - 1] = Some(pwm);
        }
        for v in self.flight.release_verdicts(self.config.table()) {
            self.events.push(Event::ReleaseChecked(v));
            let (severity, text) = super::flight::verdict_text(&v);
            self.text(severity, text);
        }
        self.failures.outputs(&mut out);
        // Disarmed, every rotor stops: a stuck one too (its ESC is not powered).
        if !self.commander.armed() {
            out.rotor_speed_radps = [0.0; 4];
        }
        self.flight.sent(out);
        out
    }

    /// Every failsafe trigger at this step, the arbiter's decisions, each said once and flown
    /// (offboard setpoints too old included: before anything flies on them).
    fn failsafes(&mut self, now: SimTime, dt_s: f64) {
        let cfg = self.config.typed();
        let armed = self.commander.armed();
        let flying = self.flying();
        let mode = self.commander.mode();
        // The battery drains by what the rotors are asked for (the outputs last sent, after
        // the injected failures).
        let (speeds, thrust) = if armed {
            let (sent, mixed) = (self.flight.last_sent(), self.flight.mixed());
            (sent.rotor_speed_radps, mixed.thrust_n)
        } else {
            ([0.0; 4], 0.0)
        };
        let power_w = cfg.battery.power_w(&speeds, thrust, cfg.hover_thrust_n);
        let battery = self.sensing.drain(&cfg.battery, power_w, dt_s);
        let sticks = self
            .manual
            .loss(now, mode, &cfg.manual, cfg.failsafe.manual_control);
        let offboard_lost =
            mode == Mode::Offboard && !self.offboard.fresh(now, cfg.offboard_loss_us);
        if offboard_lost {
            self.offboard.clear();
        }
        let blind = self.nav.blind_descent();
        let needs = failsafe::needs_position(mode, self.offboard.input().as_ref());
        let (roll_rad, pitch_rad, _) = self
            .sensing
            .state()
            .map_or((0.0, 0.0, 0.0), |s| s.attitude.euler_angles());
        let health = Health {
            now,
            flying,
            roll_rad,
            pitch_rad,
            // The fence is looked at only where a breach does something (GF_ACTION).
            inside_fence: cfg.failsafe.fence.is_none() || self.fence_allows(&self.here()),
            battery,
            has_position: self.failures.gps_ok(),
            position_loss: failsafe::position_loss_action(
                mode,
                needs,
                blind,
                self.manual.received(),
            ),
            manual_regained: sticks.regained,
            manual_lost: sticks.lost,
            offboard_lost,
            flown: match mode {
                Mode::Rtl => Some(Action::Return),
                Mode::Land if blind => Some(Action::Descend),
                Mode::Land => Some(Action::Land),
                _ => None,
            },
        };
        let limits = failsafe::Limits {
            actions: cfg.failsafe,
            datalink_loss_us: cfg.datalink_loss_us,
            action_delay_us: cfg.action_delay_us,
            failure: cfg.failure,
        };
        let decided = self.failsafe.update(&health, &limits);
        for (severity, text) in decided.texts {
            self.text(severity, text);
        }
        for d in decided.decisions {
            if let Some((severity, text)) = failsafe::said(&d) {
                self.text(severity, text);
            }
            match d {
                Decision::Act { action, .. } => self.fly_failsafe(action),
                Decision::Delayed { .. } => self.fly_failsafe(Action::Hold),
                Decision::Said { .. } => {}
            }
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

    /// The one place a failsafe action changes what the vehicle flies.
    fn fly_failsafe(&mut self, action: Action) {
        // Flying, these mode changes are never refused (set_mode refuses only OFFBOARD,
        // MISSION and TAKEOFF, and position modes without a position: LAND then descends).
        let mode = match action {
            Action::Warn => return,
            Action::Position => Mode::Position,
            Action::Altitude => return self.set_mode_internal(Mode::Altitude),
            Action::Hold => Mode::Hold,
            Action::Return => Mode::Rtl,
            Action::Land => Mode::Land,
            Action::Descend => return self.descend_blind(),
            Action::Terminate => {
                self.failsafe.terminate();
                if self.commander.armed() {
                    let _ = self.disarm(true);
                }
                return;
            }
            Action::Disarm => {
                let _ = self.disarm(true);
                return;
            }
        };
        let _ = self.set_mode(mode);
    }

    /// LAND without a horizontal position: level, down at the land speed.
    pub(super) fn descend_blind(&mut self) {
        self.set_mode_internal(Mode::Land);
        let here = self.here();
        self.nav.start(
            Task::Land {
                xy: (f64::NAN, f64::NAN),
            },
            &here,
        );
    }

    pub(super) fn start_rtl(&mut self) {
        let here = self.here();
        // Return at RTL_RETURN_ALT above home, or higher if already higher: fixed now.
        let alt = (self.config.typed().rtl_return_alt_m - self.nav.home_ned().z).max(-here.z);
        self.set_mode_internal(Mode::Rtl);
        self.nav.start(
            Task::Rtl {
                alt,
                phase: RtlPhase::Climb,
            },
            &here,
        );
    }

    /// The navigator's setpoint (or offboard's), and what the mission asked for.
    fn navigate(&mut self, state: &VehicleState, now: SimTime, dt_s: f64) -> Target {
        let here = state.pos_ned_m;
        let inp = NavInput {
            here,
            vel_ned_mps: state.vel_ned_mps,
            landed: self.sensing.landed(),
            home: self.nav.home_ned(),
            origin: self.home(),
            now,
            dt_s,
            yaw_rad: self.nav.heading(),
            vtol: super::navigator::VtolNav {
                wind_ne_mps: self.sensing.wind_ne_mps(),
                ..self.vtol.nav_info(state)
            },
        };
        let (sp, actions) = self.nav.step(&inp);
        let mut target = Target::Trajectory(sp);
        let mode = self.commander.mode();
        let other = if mode == Mode::Offboard {
            let max_n = self.flight.max_thrust_n();
            self.offboard
                .target(state.attitude.euler_angles().2, dt_s, max_n)
        } else if mode.is_manual() && self.manual.received() {
            let (max_n, p) = (self.flight.max_thrust_n(), &self.config.typed().manual);
            Some(self.manual.target(mode, state, dt_s, p, max_n))
        } else {
            None
        };
        if let Some(o) = other {
            // Offboard or the sticks fly the vehicle: the navigator's carrot follows it, so
            // the next navigator mode (an RTL, a hold) starts from where the vehicle is, not
            // from a setpoint left before. (POSCTL without sticks is the navigator's hold.)
            target = o;
            self.nav.reset_carrot();
        }
        // Items reached first, then what they asked for (a landed LAND item, then the disarm).
        if self.nav.take_current_changed() {
            self.events.push(Event::MissionCurrent);
        }
        for seq in self.nav.take_reached() {
            self.events.push(Event::ItemReached(seq));
        }
        for a in actions {
            self.nav_action(a);
        }
        // Takeoff done: hold there.
        if self.commander.mode() == Mode::Takeoff
            && let Task::Takeoff { target } = self.nav.task()
            && (here - target).norm() < 0.5
        {
            self.set_mode_internal(Mode::Hold);
            self.nav.start(Task::Hold { target }, &here);
        }
        target
    }

    /// The VTOL's step and the multicopter's: rotor speeds, and (when the wing flies) the
    /// pusher and the surfaces.
    fn vtol_step(
        &mut self,
        state: &VehicleState,
        target: &Target,
        dt_s: f64,
    ) -> ([f64; 4], Option<FwOutput>) {
        let landing = self.commander.mode() == Mode::Land
            || matches!(
                self.nav.task(),
                Task::Rtl {
                    phase: RtlPhase::Descend,
                    ..
                }
            );
        let release = &self.config.typed().release;
        let inp_flying = self.flying();
        let inp = VtolInput {
            state,
            target,
            now: self.sensing.now(),
            dt_s,
            flying: inp_flying,
            landing,
            path: self.nav.wing_path(),
            mass_kg: release.after(self.payload.released_mask()).mass_kg,
            nominal_mass_kg: release.nominal.mass_kg,
        };
        let step = self.vtol.step(&inp);
        for note in step.notes {
            match note {
                VtolNote::Said(severity, text) => self.text(severity, text),
                // The failsafe arbiter decides the mode (a hold, unless a more severe action
                // is in force) at the next step, before the navigator flies.
                VtolNote::QuadChute => {
                    self.nav.reset_carrot();
                    self.failsafe.quad_chute();
                }
                VtolNote::BackAt(at) => {
                    self.nav.reset_carrot();
                    match self.nav.task() {
                        Task::Hold { .. } => self.nav.start(Task::Hold { target: at }, &at),
                        Task::Land { .. } => {
                            self.nav.start(Task::Land { xy: (at.x, at.y) }, &at);
                        }
                        _ => {}
                    }
                }
            }
        }
        if let Some(w) = step.torque_weight {
            self.flight.set_torque_weight(w);
        }
        // PX4's pusher assist: the nav's land setpoint (the navigator's, or LAND's blind
        // descent) turns modes 1, 5 and 6 off.
        let assist = self.vtol.pusher_assist(
            -state.pos_ned_m.z,
            landing || self.nav.landing(),
            inp_flying && matches!(target, Target::Trajectory(_)),
        );
        self.flight.set_pusher_assist(assist);
        let rotors = match &step.rotors {
            Some(t) => self.control_step(state, t, dt_s),
            None => {
                self.flight.unloaded();
                [0.0; 4]
            }
        };
        let fw = match (step.fw, assist) {
            (None, Some(_)) if self.commander.armed() => {
                Some(self.vtol.assisted(self.flight.mixed().forward_thrust))
            }
            (fw, _) => fw,
        };
        (rotors, fw)
    }

    /// Rotor speeds: off when disarmed, idle armed on the ground, the controllers in the air.
    pub(super) fn control_step(
        &mut self,
        state: &VehicleState,
        sp: &Target,
        dt_s: f64,
    ) -> [f64; 4] {
        let rotors = if !self.commander.armed() {
            self.nav.reset_carrot();
            [0.0; 4]
        } else if self.sensing.landed() && !self.commander.lifting() && !self.wants_air(sp) {
            // Armed on the ground: idle, and the controllers start afresh at lift-off.
            self.flight.restart();
            self.nav.reset_carrot();
            [self.config.typed().idle_radps; 4]
        } else {
            self.commander.note_lift();
            self.flight.fly(state, sp, dt_s)
        };
        if !self.commander.armed() {
            self.flight.unloaded();
        }
        rotors
    }

    /// Whether the target lifts the vehicle off the ground: a setpoint above it, a climb, an
    /// upward acceleration, or a thrust beyond a tenth of the weight (NaN: not set). A hold
    /// (HOLD, POSCTL, GOTO) set on the ground holds the estimate of that moment, whose noise
    /// is no take-off: for it PX4's trigger (`FlightTask::_checkTakeoff`), a point 0.2 m
    /// above (with 5 cm, a HOLD after a landing spooled up on the noise and a disarm 0.25 s
    /// later was denied "not landed": MAVSDK's offboard_from_csv at 5x). Other targets (a
    /// take-off, a mission, offboard, an in-process trajectory's slow climb) lift off from
    /// 5 cm and 5 cm/s.
    fn wants_air(&self, target: &Target) -> bool {
        let here = self.here();
        if let Task::Hold { target } = self.nav.task() {
            // Its point, not the setpoint's way there (the carrot's climb to a point 15 cm up).
            return target.z < here.z - 0.2;
        }
        match target {
            Target::Trajectory(sp) => {
                sp.pos_ned_m.z < here.z - 0.05
                    || sp.vel_ned_mps.z < -0.05
                    || (!sp.pos_ned_m.z.is_finite()
                        && !sp.vel_ned_mps.z.is_finite()
                        && sp.acc_ned_mps2.z < -0.05)
            }
            Target::Attitude { thrust_n, .. } | Target::Rates { thrust_n, .. } => {
                *thrust_n > 0.1 * self.config.typed().hover_thrust_n
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use crate::control::{Setpoint, VehicleState};
    use crate::time::SimTime;
    use crate::vehicle::tests::{hold_at, vehicle};
    use crate::vehicle::{Mode, Vehicle, VehicleCommand};

    /// A slowly rising offboard setpoint from the ground (an in-process trajectory's climb): idle
    /// until it asks for the air, then flown, and not put back to idle when the vehicle catches up
    /// with it while still low enough to read as landed (it hopped so before).
    #[test]
    fn a_slow_offboard_lift_off_is_not_put_back_to_idle_near_the_ground() {
        let mut v = vehicle();
        let mut t = hold_at(&mut v, 0, 0.1, Vector3::zeros());
        let at = |z: f64| Setpoint::hold(Vector3::new(0.0, 0.0, z), 0.0).into();
        v.apply(VehicleCommand::OffboardSetpoint(at(-0.03)))
            .expect("stored");
        v.apply(VehicleCommand::Arm { force: false }).expect("arms");
        v.apply(VehicleCommand::SetMode(Mode::Offboard))
            .expect("offboard");
        let idle = 2.0; // ROT_W_IDLE
        let mut step = |v: &mut Vehicle, sp_z: f64, z: f64| {
            v.apply(VehicleCommand::OffboardSetpoint(at(sp_z)))
                .expect("stored");
            t += 4000;
            v.step(
                VehicleState::still(t, Vector3::new(0.0, 0.0, z)),
                SimTime::from_us(t),
            )
        };
        // 3 cm up: not yet a reason to leave the ground.
        assert_eq!(step(&mut v, -0.03, 0.0).rotor_speed_radps, [idle; 4]);
        // 6 cm up: lift-off.
        assert!(step(&mut v, -0.06, 0.0).rotor_speed_radps[0] > idle);
        // Caught up at 5 cm, still "landed" by the detector: flown on, not idled.
        for _ in 0..10 {
            let out = step(&mut v, -0.07, -0.05);
            assert!(out.rotor_speed_radps.iter().all(|w| *w > idle), "{out:?}");
        }
        assert!(v.snapshot().landed, "the detector still says landed");
    }

    /// A HOLD set on the ground holds the estimate of that moment: the estimate's noise (here
    /// 15 cm) is no take-off, the rotors stay at idle and a disarm is granted.
    #[test]
    fn a_hold_on_the_ground_idles_through_the_estimate_s_noise() {
        let mut v = vehicle();
        let mut t = hold_at(&mut v, 0, 0.1, Vector3::zeros());
        v.apply(VehicleCommand::Arm { force: false }).expect("arms");
        let idle = 2.0; // ROT_W_IDLE
        let mut step = |v: &mut Vehicle, z: f64| {
            t += 4000;
            v.step(
                VehicleState::still(t, Vector3::new(0.0, 0.0, z)),
                SimTime::from_us(t),
            )
        };
        step(&mut v, 0.0);
        // Set while the estimate reads 15 cm up, then back at the ground.
        step(&mut v, -0.15);
        v.apply(VehicleCommand::SetMode(Mode::Hold)).expect("hold");
        for i in 0..100 {
            let z = if i % 10 < 5 { 0.0 } else { -0.15 };
            assert_eq!(step(&mut v, z).rotor_speed_radps, [idle; 4], "step {i}");
        }
        v.apply(VehicleCommand::Disarm { force: false })
            .expect("landed: disarmed");
    }
}
