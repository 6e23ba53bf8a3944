//! The vehicle's forward flight: DO_VTOL_TRANSITION, the transitions and the fixed-wing
//! flight of the navigator's setpoints ([`super`] decides, [`crate::control::fixedwing`]
//! flies). In forward flight the navigator's setpoint position is the waypoint: the wing
//! flies the line from the last one to it (L1), and loiters about it at `NAV_LOITER_RAD` once
//! there; the setpoint's height is TECS's, the airspeed `FW_AIRSPD_TRIM`.

use nalgebra::{Vector2, Vector3};

use super::{QuadChute, VtolEvent, VtolParams, VtolState, weight_scale};
use crate::control::fixedwing::guidance::Path;
use crate::control::fixedwing::{FixedWingControl, FwGoal, FwOutput, FwParams};
use crate::control::pusher_assist::PusherAssist;
use crate::control::release::ReleaseModel;
use crate::control::{Setpoint, Target, VehicleState};
use crate::params::{ParamError, Params};
use crate::time::SimTime;
use crate::vehicle::{Refusal, SEVERITY_CRITICAL, SEVERITY_INFO};

/// Pitch held by the surfaces in a back transition (nose a little up: it brakes), and how it
/// moves with the height error (rad/m) and the climb rate (rad per m/s): the wing, still
/// lifting, must not balloon while the rotors' thrust sits at its floor.
const BACK_PITCH_RAD: f64 = 0.05;
const BACK_PITCH_PER_M: f64 = 0.03;
const BACK_PITCH_PER_MPS: f64 = 0.06;

/// Forward flight's state in the vehicle.
#[derive(Clone, Debug)]
pub(in crate::vehicle) struct Forward {
    params: VtolParams,
    state: VtolState,
    fw: FixedWingControl,
    loiter_radius_m: f64,
    /// The leg flown: from, to (north, east).
    leg: Option<(Vector2<f64>, Vector2<f64>)>,
    loitering: bool,
    /// The last outputs of the pusher and the surfaces (while they fly).
    last: Option<FwOutput>,
    /// The uncommanded-descent check's reference height, m (see
    /// [`VtolParams::fw_height_check`]).
    qc_reference_m: Option<f64>,
}

impl Forward {
    /// MAV_VTOL_STATE now.
    #[must_use]
    pub(in crate::vehicle) fn mav_state(&self) -> u8 {
        self.state.mav_state()
    }

    /// Whether the vehicle can fly on the wing (VT_TYPE).
    #[must_use]
    pub(in crate::vehicle) fn capable(&self) -> bool {
        self.params.capable
    }

    /// The pusher's and the surfaces' outputs (1-based) and PWMs, while they fly.
    pub(in crate::vehicle) fn output_pwms(&self) -> impl Iterator<Item = (u8, u16)> + '_ {
        self.last.iter().flat_map(|f| f.pwm_us())
    }

    pub(in crate::vehicle) fn new(p: &Params) -> Result<Forward, ParamError> {
        Ok(Forward {
            params: VtolParams::from_params(p)?,
            state: VtolState::Mc,
            fw: FixedWingControl::new(FwParams::from_params(p)?),
            loiter_radius_m: p.get("NAV_LOITER_RAD")?,
            leg: None,
            loitering: false,
            last: None,
            qc_reference_m: None,
        })
    }

    /// The parameters changed: the same state, new gains.
    pub(in crate::vehicle) fn refreshed(&self, p: &Params) -> Result<Forward, ParamError> {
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

/// What the rest of the vehicle tells the VTOL at a step.
#[derive(Copy, Clone, Debug)]
pub(in crate::vehicle) struct VtolInput<'a> {
    pub state: &'a VehicleState,
    /// The navigator's (or offboard's) target.
    pub target: &'a Target,
    pub now: SimTime,
    pub dt_s: f64,
    /// Armed and in the air.
    pub flying: bool,
    /// Landing (LAND, or a return's descent): in forward flight, back to the multicopter.
    pub landing: bool,
    /// On the wing, the path the navigator asks for instead of its point (an orbit, a figure
    /// eight).
    pub path: Option<Path>,
    /// The mass carried now and at take-off, kg (a lighter vehicle transitions sooner).
    pub mass_kg: f64,
    pub nominal_mass_kg: f64,
}

/// What the VTOL did at a step, for the rest of the vehicle to carry out.
#[derive(Clone, Debug, PartialEq)]
pub(in crate::vehicle) enum VtolNote {
    /// To say (MAV_SEVERITY, text).
    Said(u8, String),
    /// A quad-chute fired (its text is in `Said`): the failsafe arbiter decides the mode.
    QuadChute,
    /// The vehicle flies as a multicopter again where it is: the navigator's carrot starts
    /// afresh, and a hold or a landing moves to `at` (PX4's: a mission or a return goes on to
    /// its point).
    BackAt(Vector3<f64>),
}

/// The VTOL's outputs at a step.
#[derive(Clone, Debug, PartialEq)]
pub(in crate::vehicle) struct VtolStep {
    /// What the multicopter controllers fly (`None`: the rotors are off, the wing flies).
    pub rotors: Option<Target>,
    /// The share of the attitude torque the rotors give, when it changes.
    pub torque_weight: Option<f64>,
    /// The pusher and the surfaces.
    pub fw: Option<FwOutput>,
    pub notes: Vec<VtolNote>,
}

impl Forward {
    /// What the navigator needs to know of the VTOL at this state.
    pub(in crate::vehicle) fn nav_info(
        &self,
        state: &VehicleState,
    ) -> crate::vehicle::navigator::VtolNav {
        let v = xy(&state.vel_ned_mps).norm();
        let l1_m = self.fw.params().l1.distance_m(v);
        crate::vehicle::navigator::VtolNav {
            capable: self.params.capable,
            fixed_wing: self.state.fixed_wing(),
            transitioning: self.state.transitioning(),
            accept_m: l1_m,
            // The braking distance and half the L1 distance of margin.
            brake_m: self.params.back_distance_m(v) + 0.5 * l1_m,
            wind_ne_mps: Vector2::zeros(),
        }
    }

    /// The fixed-wing loops' release feed-forward: the payload on `output` goes, the ones in
    /// `released_mask` went before. With the payloads gone, the release model's CG `c` (from
    /// the reference point, where the lift still acts: the aerodynamic reference point) and
    /// mass `M'` give the lift's moment about the CG, `(−c) × (0, 0, −M' g)`. The change of
    /// that moment this release makes is trimmed out at once (in forward flight only).
    pub(in crate::vehicle) fn release_trim(
        &mut self,
        state: &VehicleState,
        model: &ReleaseModel,
        released_mask: u16,
        output: u8,
    ) {
        if !self.state.fixed_wing() {
            return;
        }
        let Some(n) = model.station_on(output) else {
            return;
        };
        let lift_moment = |gone: u16| {
            let m = model.after(gone);
            (-m.cg_frd_m).cross(&Vector3::new(0.0, 0.0, -m.mass_kg * model.gravity_mps2))
        };
        let others = released_mask & !(1 << n);
        let trim = lift_moment(others | (1 << n)) - lift_moment(others);
        self.fw.release_trim(state, &trim);
    }

    /// The pusher assist at this step (`VT_FWD_THRUST_EN`): as a multicopter only, under
    /// position control (`positional`), at `height_m`, `landing` or not.
    pub(in crate::vehicle) fn pusher_assist(
        &self,
        height_m: f64,
        landing: bool,
        positional: bool,
    ) -> Option<PusherAssist> {
        if !self.params.capable || self.state != VtolState::Mc || !positional {
            return None;
        }
        self.params.assist.at(height_m, landing)
    }

    /// The pusher's output for the assist's `share` of its largest thrust (its speed, so the
    /// throttle, goes as the square root of the thrust), the surfaces centred.
    pub(in crate::vehicle) fn assisted(&mut self, share: f64) -> FwOutput {
        let fw = FwOutput {
            throttle: share.clamp(0.0, 1.0).sqrt(),
            surfaces: Vector3::zeros(),
            roll_sp_rad: 0.0,
            pitch_sp_rad: 0.0,
        };
        self.last = Some(fw);
        fw
    }

    /// The wing carries the vehicle (forward flight or a transition).
    pub(in crate::vehicle) fn wing_flies(&self) -> bool {
        self.state != VtolState::Mc
    }

    /// DO_VTOL_TRANSITION: to forward flight (`to_fw`) or back, from `state` at `now`
    /// (`flying`: armed and in the air). What to say when one starts.
    pub(in crate::vehicle) fn request(
        &mut self,
        to_fw: bool,
        state: Option<&VehicleState>,
        now: SimTime,
        flying: bool,
    ) -> Result<Option<String>, Refusal> {
        if !self.params.capable {
            return Err(Refusal::Denied(
                "VT_TYPE 0, this vehicle has no forward flight".into(),
            ));
        }
        let Some(s) = state else {
            return Err(Refusal::NotNow("no state yet".into()));
        };
        if !flying {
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
        let next = match (self.state, to_fw) {
            (VtolState::Mc | VtolState::TransitionToMc { .. }, true) => {
                self.fw.reset();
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
            _ => return Ok(None),
        };
        self.state = next;
        let what = if to_fw { "fixed-wing" } else { "multicopter" };
        Ok(Some(format!("Transition to {what} started")))
    }

    /// One step: the multicopter's target, the pusher and the surfaces, and what happened.
    pub(in crate::vehicle) fn step(&mut self, inp: &VtolInput) -> VtolStep {
        let mut out = VtolStep {
            rotors: Some(*inp.target),
            torque_weight: None,
            fw: None,
            notes: Vec::new(),
        };
        if !inp.flying {
            self.state = VtolState::Mc;
            out.torque_weight = Some(1.0);
        }
        match self.state {
            VtolState::Mc => {}
            VtolState::Fw => self.fw_step(inp, &mut out),
            VtolState::TransitionToFw {
                since,
                alt_m,
                course_rad,
            } => self.front_step(inp, (since, alt_m, course_rad), &mut out),
            VtolState::TransitionToMc {
                since,
                alt_m,
                course_rad,
                speed_mps,
            } => self.back_step(inp, (since, alt_m, course_rad, speed_mps), &mut out),
        }
        self.last = out.fw;
        out
    }

    /// A quad-chute: a multicopter at once.
    fn quad_chute(&mut self, q: QuadChute, out: &mut VtolStep) {
        self.state = VtolState::Mc;
        self.last = None;
        out.torque_weight = Some(1.0);
        out.fw = None;
        out.notes.push(VtolNote::Said(SEVERITY_CRITICAL, q.text()));
        out.notes.push(VtolNote::QuadChute);
    }

    /// A front transition's step, `since` it started, holding `alt_m` along `course_rad`.
    fn front_step(
        &mut self,
        inp: &VtolInput,
        (since, alt_m, course_rad): (SimTime, f64, f64),
        out: &mut VtolStep,
    ) {
        let (state, dt_s) = (inp.state, inp.dt_s);
        let p = self.params;
        let elapsed = inp.now.secs_since(since);
        let airspeed = FixedWingControl::airspeed_of(state);
        let scale = weight_scale(inp.mass_kg, inp.nominal_mass_kg);
        let event = match p.transition_height_check(-state.pos_ned_m.z, alt_m) {
            Some(q) => VtolEvent::QuadChute(q),
            None => p.front_progress(elapsed, airspeed, scale),
        };
        out.rotors = Some(hold_height(state, alt_m, course_rad));
        match event {
            VtolEvent::QuadChute(q) => return self.quad_chute(q, out),
            VtolEvent::FrontDone => {
                self.state = VtolState::Fw;
                self.leg = None;
                self.qc_reference_m = None;
                out.notes.push(VtolNote::Said(
                    SEVERITY_INFO,
                    "Transition to fixed-wing complete".into(),
                ));
            }
            _ => {}
        }
        let b = p.blend(self.state, elapsed, airspeed, scale);
        out.torque_weight = Some(b.mc_weight);
        let trim = self.fw.params().airspeed_trim_mps;
        let (_, pitch) = self.fw.energy(state, alt_m, trim, dt_s);
        let surfaces = self.fw.attitude(state, 0.0, pitch, dt_s);
        out.fw = Some(FwOutput {
            throttle: b.pusher.unwrap_or(p.front_throttle),
            surfaces,
            roll_sp_rad: 0.0,
            pitch_sp_rad: pitch,
        });
    }

    /// A back transition's step, `since` it started from `speed_mps`, at `alt_m` along
    /// `course_rad`.
    fn back_step(
        &mut self,
        inp: &VtolInput,
        (since, alt_m, course_rad, speed_mps): (SimTime, f64, f64, f64),
        out: &mut VtolStep,
    ) {
        let (state, dt_s) = (inp.state, inp.dt_s);
        let p = self.params;
        let elapsed = inp.now.secs_since(since);
        let ground = xy(&state.vel_ned_mps).norm();
        let here = state.pos_ned_m;
        if p.back_done(elapsed, ground) {
            self.state = VtolState::Mc;
            out.torque_weight = Some(1.0);
            out.notes.push(VtolNote::Said(
                SEVERITY_INFO,
                "Transition to multicopter complete".into(),
            ));
            out.notes
                .push(VtolNote::BackAt(Vector3::new(here.x, here.y, -alt_m)));
            let sp = Setpoint::hold(Vector3::new(here.x, here.y, -alt_m), course_rad);
            out.rotors = Some(Target::Trajectory(sp));
            return;
        }
        let b = p.blend(self.state, elapsed, 0.0, 1.0);
        out.torque_weight = Some(b.mc_weight);
        let v_sp = p.back_speed(speed_mps, elapsed);
        let (s, c) = course_rad.sin_cos();
        let dir = Vector3::new(c, s, 0.0);
        // Horizontal position follows the vehicle: only the braking is asked.
        let sp = Setpoint {
            pos_ned_m: Vector3::new(f64::NAN, f64::NAN, -alt_m),
            vel_ned_mps: dir * v_sp,
            acc_ned_mps2: if v_sp > 0.0 {
                -dir * p.back_decel_mps2
            } else {
                Vector3::zeros()
            },
            yaw_rad: course_rad,
        };
        out.rotors = Some(Target::Trajectory(sp));
        let pitch = (BACK_PITCH_RAD
            + BACK_PITCH_PER_M * (alt_m + here.z)
            + BACK_PITCH_PER_MPS * state.vel_ned_mps.z)
            .clamp(-0.2, 0.25);
        let surfaces = self.fw.attitude(state, 0.0, pitch, dt_s);
        out.fw = Some(FwOutput {
            throttle: 0.0,
            surfaces,
            roll_sp_rad: 0.0,
            pitch_sp_rad: pitch,
        });
    }

    /// Forward flight's step: the wing flies the navigator's point (the rotors are off).
    fn fw_step(&mut self, inp: &VtolInput, out: &mut VtolStep) {
        let state = inp.state;
        let here = xy(&state.pos_ned_m);
        let (to, alt_sp) = match inp.target {
            Target::Trajectory(sp) if sp.pos_ned_m.iter().all(|v| v.is_finite()) => {
                (xy(&sp.pos_ned_m), -sp.pos_ned_m.z)
            }
            _ => (self.leg.map_or(here, |l| l.1), -state.pos_ned_m.z),
        };
        let alt_m = -state.pos_ned_m.z;
        if let Some(q) = self
            .params
            .fw_height_check(alt_m, alt_sp, &mut self.qc_reference_m)
        {
            return self.quad_chute(q, out);
        }
        // Landing in forward flight: back to the multicopter first.
        if inp.landing
            && let Ok(Some(said)) = self.request(false, Some(state), inp.now, inp.flying)
        {
            out.notes.push(VtolNote::Said(SEVERITY_INFO, said));
        }
        let path = match inp.path {
            Some(p) => {
                // The leg to the point starts afresh when the navigator's path ends.
                self.leg = None;
                p
            }
            None => self.path_to(here, to),
        };
        let goal = FwGoal {
            path,
            alt_sp_m: alt_sp,
            airspeed_sp_mps: self.fw.params().airspeed_trim_mps,
        };
        out.rotors = None;
        out.fw = Some(self.fw.update(state, &goal, inp.dt_s));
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

#[cfg(test)]
#[path = "forward_tests.rs"]
mod tests;
