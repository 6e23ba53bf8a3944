//! The vehicle's forward flight: DO_VTOL_TRANSITION, the transitions and the fixed-wing
//! flight of the navigator's setpoints ([`super::vtol`] decides, [`crate::control::fixedwing`]
//! flies). In forward flight the navigator's setpoint position is the waypoint: the wing
//! flies the line from the last one to it (L1), and loiters about it at `NAV_LOITER_RAD` once
//! there; the setpoint's height is TECS's, the airspeed `FW_AIRSPD_TRIM`.

use nalgebra::{Vector2, Vector3};

use super::vtol::{QuadChute, VtolEvent, VtolParams, VtolState, weight_scale};
use super::{Mode, Refusal, SEVERITY_CRITICAL, SEVERITY_INFO, Vehicle};
use crate::control::fixedwing::guidance::Path;
use crate::control::fixedwing::{FixedWingControl, FwGoal, FwOutput, FwParams};
use crate::control::{Setpoint, Target, VehicleState};
use crate::params::{ParamError, Params};
use crate::time::SimTime;

/// Pitch held by the surfaces in a back transition (nose a little up: it brakes), and how it
/// moves with the height error (rad/m) and the climb rate (rad per m/s): the wing, still
/// lifting, must not balloon while the rotors' thrust sits at its floor.
const BACK_PITCH_RAD: f64 = 0.05;
const BACK_PITCH_PER_M: f64 = 0.03;
const BACK_PITCH_PER_MPS: f64 = 0.06;

/// Forward flight's state in the vehicle.
#[derive(Clone, Debug)]
pub(super) struct Forward {
    params: VtolParams,
    state: VtolState,
    fw: FixedWingControl,
    loiter_radius_m: f64,
    /// The leg flown: from, to (north, east).
    leg: Option<(Vector2<f64>, Vector2<f64>)>,
    loitering: bool,
    /// The last outputs of the pusher and the surfaces (while they fly).
    last: Option<FwOutput>,
}

impl Forward {
    /// MAV_VTOL_STATE now.
    #[must_use]
    pub(super) fn mav_state(&self) -> u8 {
        self.state.mav_state()
    }

    /// Whether the vehicle can fly on the wing (VT_TYPE).
    #[must_use]
    pub(super) fn capable(&self) -> bool {
        self.params.capable
    }

    /// The pusher's and the surfaces' outputs (1-based) and PWMs, while they fly.
    pub(super) fn output_pwms(&self) -> impl Iterator<Item = (u8, u16)> + '_ {
        self.last.iter().flat_map(|f| f.pwm_us())
    }

    pub(super) fn new(p: &Params) -> Result<Forward, ParamError> {
        Ok(Forward {
            params: VtolParams::from_params(p)?,
            state: VtolState::Mc,
            fw: FixedWingControl::new(FwParams::from_params(p)?),
            loiter_radius_m: p.get("NAV_LOITER_RAD")?,
            leg: None,
            loitering: false,
            last: None,
        })
    }

    /// The parameters changed: the same state, new gains.
    pub(super) fn refreshed(&self, p: &Params) -> Result<Forward, ParamError> {
        let mut f = Forward::new(p)?;
        f.state = self.state;
        f.leg = self.leg;
        f.loitering = self.loitering;
        Ok(f)
    }

    fn path_to(&mut self, here: Vector2<f64>, to: Vector2<f64>) -> Path {
        match self.leg {
            Some((_, old)) if (old - to).norm() < 1.0 => {}
            Some((_, old)) => {
                self.leg = Some((old, to));
                self.loitering = false;
            }
            None => {
                self.leg = Some((here, to));
                self.loitering = false;
            }
        }
        if (here - to).norm() < self.loiter_radius_m {
            self.loitering = true;
        }
        match self.leg {
            Some((from, to)) if !self.loitering => Path::Line { from, to },
            _ => Path::Loiter {
                centre: to,
                radius_m: self.loiter_radius_m,
                clockwise: true,
            },
        }
    }
}

fn xy(v: &Vector3<f64>) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

impl Vehicle {
    /// What the navigator needs to know of the VTOL at this state.
    pub(super) fn vtol_nav(&self, state: &VehicleState) -> super::navigator::VtolNav {
        let f = &self.forward;
        let v = xy(&state.vel_ned_mps).norm();
        super::navigator::VtolNav {
            capable: f.params.capable,
            fixed_wing: f.state.fixed_wing(),
            transitioning: f.state.transitioning(),
            accept_m: f.fw.params().l1.distance_m(v),
            // The braking distance and half the L1 distance of margin.
            brake_m: f.params.back_distance_m(v) + 0.5 * f.fw.params().l1.distance_m(v),
        }
    }

    /// The fixed-wing loops' release feed-forward (with PLD_FF_EN): the payload on `output`
    /// goes. With the payloads gone, the release model's CG `c` (from the reference point,
    /// where the lift still acts: the aerodynamic reference point) and mass `M'` give the
    /// lift's moment about the CG, `(−c) × (0, 0, −M' g)`. The change of that moment this
    /// release makes is trimmed out at once.
    pub(super) fn forward_release_trim(&mut self, output: u8) {
        let Some(state) = self.sensing.state() else {
            return;
        };
        if !self.config.typed().release_ff || !self.forward.state.fixed_wing() {
            return;
        }
        let model = &self.config.typed().release;
        let Some(n) = model.station_on(output) else {
            return;
        };
        let lift_moment = |gone: u16| {
            let m = model.after(gone);
            (-m.cg_frd_m).cross(&Vector3::new(0.0, 0.0, -m.mass_kg * model.gravity_mps2))
        };
        let others = self.payload.released_mask() & !(1 << n);
        let trim = lift_moment(others | (1 << n)) - lift_moment(others);
        self.forward.fw.release_trim(&state, &trim);
    }

    /// The wing carries the vehicle (forward flight or a transition).
    pub(super) fn forward_flight(&self) -> bool {
        self.forward.state != VtolState::Mc
    }

    /// DO_VTOL_TRANSITION: to forward flight (`to_fw`) or back.
    pub(super) fn request_transition(&mut self, to_fw: bool) -> Result<(), Refusal> {
        if !self.forward.params.capable {
            return Err(Refusal::Denied(
                "VT_TYPE 0, this vehicle has no forward flight".into(),
            ));
        }
        let Some(s) = self.sensing.state() else {
            return Err(Refusal::NotNow("no state yet".into()));
        };
        if !self.commander.armed() || self.sensing.landed() {
            return Err(Refusal::Denied(
                "not in the air: take off as a multicopter first".into(),
            ));
        }
        let alt_m = -s.pos_ned_m.z;
        let v = xy(&s.vel_ned_mps);
        let course_rad = if v.norm() > 2.0 {
            v.y.atan2(v.x)
        } else {
            s.attitude.euler_angles().2
        };
        let now = self.sensing.now();
        let next = match (self.forward.state, to_fw) {
            (VtolState::Mc | VtolState::TransitionToMc { .. }, true) => {
                self.forward.fw.reset();
                VtolState::TransitionToFw {
                    since: now,
                    alt_m,
                    course_rad,
                }
            }
            (VtolState::Fw | VtolState::TransitionToFw { .. }, false) => {
                VtolState::TransitionToMc {
                    since: now,
                    alt_m,
                    course_rad,
                    speed_mps: v.norm(),
                }
            }
            // Already there or on the way: nothing to do.
            _ => return Ok(()),
        };
        self.forward.state = next;
        let what = if to_fw { "fixed-wing" } else { "multicopter" };
        self.text(SEVERITY_INFO, format!("Transition to {what} started"));
        Ok(())
    }

    /// The mass the vehicle now carries: the release model's after the payloads released.
    fn mass_now_kg(&self) -> f64 {
        self.config
            .typed()
            .release
            .after(self.payload.released_mask())
            .mass_kg
    }

    fn quad_chute(&mut self, q: QuadChute) {
        self.forward.state = VtolState::Mc;
        self.forward.last = None;
        self.flight.set_torque_weight(1.0);
        self.text(SEVERITY_CRITICAL, q.text());
        self.nav.reset_carrot();
        // The failsafe arbiter decides the mode (a hold, unless a more severe action is in
        // force) at the next step, before the navigator flies.
        self.failsafe.quad_chute();
    }

    /// Rotor speeds and (when the wing flies) the pusher and surfaces at a step.
    pub(super) fn flight_outputs(
        &mut self,
        state: &VehicleState,
        target: &Target,
        dt_s: f64,
    ) -> ([f64; 4], Option<FwOutput>) {
        if !self.commander.armed() || self.sensing.landed() {
            self.forward.state = VtolState::Mc;
            self.flight.set_torque_weight(1.0);
        }
        let out = match self.forward.state {
            VtolState::Mc => (self.control_step(state, target, dt_s), None),
            VtolState::Fw => self.fw_step(state, target, dt_s),
            VtolState::TransitionToFw {
                since,
                alt_m,
                course_rad,
            } => self.front_step(state, (since, alt_m, course_rad), dt_s),
            VtolState::TransitionToMc {
                since,
                alt_m,
                course_rad,
                speed_mps,
            } => self.back_step(state, (since, alt_m, course_rad, speed_mps), dt_s),
        };
        self.forward.last = out.1;
        out
    }

    /// A front transition's step, `since` it started, holding `alt_m` along `course_rad`.
    fn front_step(
        &mut self,
        state: &VehicleState,
        (since, alt_m, course_rad): (SimTime, f64, f64),
        dt_s: f64,
    ) -> ([f64; 4], Option<FwOutput>) {
        let p = self.forward.params;
        let elapsed = self.sensing.now().secs_since(since);
        let airspeed = FixedWingControl::airspeed_of(state);
        let scale = weight_scale(
            self.mass_now_kg(),
            self.config.typed().release.nominal.mass_kg,
        );
        let event = match p.height_check(-state.pos_ned_m.z, alt_m) {
            Some(q) => VtolEvent::QuadChute(q),
            None => p.front_progress(elapsed, airspeed, scale),
        };
        match event {
            VtolEvent::QuadChute(q) => {
                self.quad_chute(q);
                return (
                    self.control_step(state, &hold_height(state, alt_m, course_rad), dt_s),
                    None,
                );
            }
            VtolEvent::FrontDone => {
                self.forward.state = VtolState::Fw;
                self.forward.leg = None;
                self.text(SEVERITY_INFO, "Transition to fixed-wing complete");
            }
            _ => {}
        }
        let b = p.blend(self.forward.state, elapsed, airspeed, scale);
        self.flight.set_torque_weight(b.mc_weight);
        let rotors = self.control_step(state, &hold_height(state, alt_m, course_rad), dt_s);
        let trim = self.forward.fw.params().airspeed_trim_mps;
        let (_, pitch) = self.forward.fw.energy(state, alt_m, trim, dt_s);
        let surfaces = self.forward.fw.attitude(state, 0.0, pitch, dt_s);
        let fw = FwOutput {
            throttle: b.pusher.unwrap_or(p.front_throttle),
            surfaces,
            roll_sp_rad: 0.0,
            pitch_sp_rad: pitch,
        };
        (rotors, Some(fw))
    }

    /// A back transition's step, `since` it started from `speed_mps`, at `alt_m` along
    /// `course_rad`.
    fn back_step(
        &mut self,
        state: &VehicleState,
        (since, alt_m, course_rad, speed_mps): (SimTime, f64, f64, f64),
        dt_s: f64,
    ) -> ([f64; 4], Option<FwOutput>) {
        let p = self.forward.params;
        let elapsed = self.sensing.now().secs_since(since);
        let ground = xy(&state.vel_ned_mps).norm();
        if p.back_done(elapsed, ground) {
            self.forward.state = VtolState::Mc;
            self.flight.set_torque_weight(1.0);
            self.nav.reset_carrot();
            self.text(SEVERITY_INFO, "Transition to multicopter complete");
            let here = state.pos_ned_m;
            // Holding or landing, the multicopter does it where the transition ended (PX4's);
            // a mission or a return goes on to its point.
            let at = Vector3::new(here.x, here.y, -alt_m);
            match self.nav.task() {
                super::Task::Hold { .. } => self.nav.start(super::Task::Hold { target: at }, &at),
                super::Task::Land { .. } => {
                    self.nav.start(
                        super::Task::Land {
                            xy: (here.x, here.y),
                        },
                        &at,
                    );
                }
                _ => {}
            }
            let sp = Setpoint::hold(Vector3::new(here.x, here.y, -alt_m), course_rad);
            return (
                self.control_step(state, &Target::Trajectory(sp), dt_s),
                None,
            );
        }
        let b = p.blend(self.forward.state, elapsed, 0.0, 1.0);
        self.flight.set_torque_weight(b.mc_weight);
        let v_sp = p.back_speed(speed_mps, elapsed);
        let (s, c) = course_rad.sin_cos();
        let dir = Vector3::new(c, s, 0.0);
        let here = state.pos_ned_m;
        let sp = Setpoint {
            pos_ned_m: Vector3::new(here.x, here.y, -alt_m),
            vel_ned_mps: dir * v_sp,
            acc_ned_mps2: if v_sp > 0.0 {
                -dir * p.back_decel_mps2
            } else {
                Vector3::zeros()
            },
            yaw_rad: course_rad,
        };
        let mut sp = sp;
        // Horizontal position follows the vehicle: only the braking is asked.
        sp.pos_ned_m.x = f64::NAN;
        sp.pos_ned_m.y = f64::NAN;
        let rotors = self.control_step(state, &Target::Trajectory(sp), dt_s);
        let pitch = (BACK_PITCH_RAD
            + BACK_PITCH_PER_M * (alt_m + here.z)
            + BACK_PITCH_PER_MPS * state.vel_ned_mps.z)
            .clamp(-0.2, 0.25);
        let surfaces = self.forward.fw.attitude(state, 0.0, pitch, dt_s);
        let fw = FwOutput {
            throttle: 0.0,
            surfaces,
            roll_sp_rad: 0.0,
            pitch_sp_rad: pitch,
        };
        (rotors, Some(fw))
    }

    fn fw_step(
        &mut self,
        state: &VehicleState,
        target: &Target,
        dt_s: f64,
    ) -> ([f64; 4], Option<FwOutput>) {
        let here = xy(&state.pos_ned_m);
        let (to, alt_sp) = match target {
            Target::Trajectory(sp) if sp.pos_ned_m.iter().all(|v| v.is_finite()) => {
                (xy(&sp.pos_ned_m), -sp.pos_ned_m.z)
            }
            _ => (self.forward.leg.map_or(here, |l| l.1), -state.pos_ned_m.z),
        };
        if let Some(q) = self.forward.params.height_check(-state.pos_ned_m.z, alt_sp) {
            self.quad_chute(q);
            return (self.control_step(state, target, dt_s), None);
        }
        // Land (the mode, or RTL's descent) in forward flight: back to the multicopter first.
        let landing = self.commander.mode() == Mode::Land
            || matches!(
                self.nav.task(),
                super::Task::Rtl {
                    phase: super::navigator::rtl::RtlPhase::Descend,
                    ..
                }
            );
        if landing {
            let _ = self.request_transition(false);
        }
        let path = self.forward.path_to(here, to);
        let goal = FwGoal {
            path,
            alt_sp_m: alt_sp,
            airspeed_sp_mps: self.forward.fw.params().airspeed_trim_mps,
        };
        let out = self.forward.fw.update(state, &goal, dt_s);
        self.flight.unloaded();
        ([0.0; 4], Some(out))
    }
}

/// The multicopter's target in a front transition: hold the height, let the vehicle run
/// (no horizontal position or velocity asked, no horizontal acceleration: level), heading the
/// course.
fn hold_height(_state: &VehicleState, alt_m: f64, course_rad: f64) -> Target {
    Target::Trajectory(Setpoint {
        pos_ned_m: Vector3::new(f64::NAN, f64::NAN, -alt_m),
        vel_ned_mps: Vector3::new(f64::NAN, f64::NAN, 0.0),
        acc_ned_mps2: Vector3::zeros(),
        yaw_rad: course_rad,
    })
}
