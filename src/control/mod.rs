//! Flight control: pure, no IO, no clock (`dt` is passed in).
//!
//! state + setpoint → controller (paper or cascade) → thrust, torque and attitude setpoint →
//! mixer → rotor speeds, with the mixer's saturation fed back to the controllers'
//! anti-windup at the next update.
//!
//! - [`pid`]: the scalar PID both controllers use;
//! - [`mixer`]: eq. (20) inverted, saturation in priority order;
//! - [`paper`]: the paper's cascaded PID (eqs. 21-22) with its open choices as parameters;
//! - [`cascade`]: the production controller, PX4's shape.

pub mod attitude;
pub mod cascade;
pub mod cascade_params;
pub mod fixedwing;
pub mod mixer;
pub mod paper;
pub mod pid;
pub mod position;
pub mod pusher_assist;
pub mod rate;
pub mod release;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::params::{ParamError, Params};
use mixer::{Mixer, MixerOutput, MixerParams, MixerSaturation};

pub use crate::types::{Setpoint, Target, VehicleState};

/// What a controller asks of the rotors.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Demand {
    /// Collective thrust along body −z.
    pub thrust_n: f64,
    pub torque_frd_nm: Vector3<f64>,
    pub attitude_sp: UnitQuaternion<f64>,
    /// The pusher's share of its largest thrust (`VT_FWD_THRUST_EN`'s assist; 0 without it).
    pub forward_thrust: f64,
}

/// What the autopilot believes about the airframe (parameters `VEH_*`).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct NominalVehicle {
    pub mass_kg: f64,
    pub inertia_kgm2: Matrix3<f64>,
    pub gravity_mps2: f64,
}

impl NominalVehicle {
    pub fn from_params(p: &Params) -> Result<NominalVehicle, ParamError> {
        let (xy, xz, yz) = (p.get("VEH_IXY")?, p.get("VEH_IXZ")?, p.get("VEH_IYZ")?);
        Ok(NominalVehicle {
            mass_kg: p.get("VEH_MASS")?,
            inertia_kgm2: Matrix3::new(
                p.get("VEH_IXX")?,
                xy,
                xz,
                xy,
                p.get("VEH_IYY")?,
                yz,
                xz,
                yz,
                p.get("VEH_IZZ")?,
            ),
            gravity_mps2: p.get("VEH_GRAVITY")?,
        })
    }
}

/// Which controller flies.
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The production cascade (PX4 shape), the default.
    Cascade,
    /// The paper's cascaded PID (eqs. 21-22).
    Paper,
}

impl ControllerKind {
    /// The `CTL_TYPE` value.
    #[must_use]
    pub fn param_value(self) -> f64 {
        match self {
            ControllerKind::Cascade => 0.0,
            ControllerKind::Paper => 1.0,
        }
    }

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Cascade => "cascade",
            ControllerKind::Paper => "paper",
        }
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "cascade" => Ok(ControllerKind::Cascade),
            "paper" => Ok(ControllerKind::Paper),
            other => Err(format!("unknown controller {other:?}: cascade or paper")),
        }
    }
}

// One of each per vehicle, built once: the size difference does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum Controller {
    Paper(paper::PaperController),
    Cascade(cascade::CascadeController),
}

/// The whole control chain: controller, mixer and the saturation feedback between them.
#[derive(Clone, Debug)]
pub struct FlightControl {
    controller: Controller,
    mixer: Mixer,
    last_saturation: MixerSaturation,
    /// The paper controller has no rate loop: body-rate targets fly as an attitude reference
    /// integrated from them, started at the attitude the vehicle had.
    rate_reference: Option<UnitQuaternion<f64>>,
    /// The releases commanded, fed forward and checked ([`release`]).
    release: release::ReleaseTracker,
    /// How much the multicopter's torque counts (1; less while a VTOL transition hands the
    /// attitude over to the surfaces).
    torque_weight: f64,
}

impl Controller {
    fn belief(&mut self) -> &mut dyn release::MassBelief {
        match self {
            Controller::Paper(c) => c,
            Controller::Cascade(c) => c,
        }
    }
}

/// One update's result.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ControlOutput {
    pub demand: Demand,
    pub mixer: MixerOutput,
}

impl FlightControl {
    /// Builds the controller `CTL_TYPE` selects, from the parameters.
    pub fn from_params(p: &Params) -> Result<FlightControl, ParamError> {
        let mixer = Mixer::new(MixerParams {
            arm_m: p.get("ROT_ARM")?,
            thrust_coefficient: p.get("ROT_K")?,
            drag_coefficient: p.get("ROT_B")?,
            speed_min_radps: p.get("ROT_W_MIN")?,
            speed_max_radps: p.get("ROT_W_MAX")?.max(p.get("ROT_W_MIN")? + 1e-6),
        });
        let nominal = NominalVehicle::from_params(p)?;
        let paper = p.get("CTL_TYPE")? == ControllerKind::Paper.param_value();
        let release = release::ReleaseParams::from_params(p, paper)?;
        let controller = if paper {
            Controller::Paper(paper::PaperController::new(
                paper::PaperParams::from_params(p)?,
                nominal,
                mixer.max_thrust_n(),
            ))
        } else {
            // The CG-offset estimator belongs to the feed-forward: off with it, the cascade
            // is PX4's (the rate integrals alone hold a CG offset).
            let cg_tau_s = if release.enabled {
                release.cg_tau_s
            } else {
                0.0
            };
            Controller::Cascade(
                cascade::CascadeController::new(
                    cascade::CascadeParams::from_params(p)?,
                    nominal,
                    mixer.max_thrust_n(),
                    mixer.max_torque_frd_nm(),
                )
                .with_cg_estimator(cg_tau_s, 0.5 * p.get("ROT_ARM")?),
            )
        };
        Ok(FlightControl {
            controller,
            mixer,
            last_saturation: MixerSaturation::default(),
            rate_reference: None,
            release: release::ReleaseTracker::new(release),
            torque_weight: 1.0,
        })
    }

    #[must_use]
    pub fn kind(&self) -> ControllerKind {
        match self.controller {
            Controller::Paper(_) => ControllerKind::Paper,
            Controller::Cascade(_) => ControllerKind::Cascade,
        }
    }

    /// The largest collective thrust the rotors give, N (offboard thrust 1.0).
    /// Weights the torque the rotors are asked for (0..1; a VTOL transition's hand-over).
    pub fn set_torque_weight(&mut self, w: f64) {
        self.torque_weight = w.clamp(0.0, 1.0);
    }

    /// The pusher assist for the updates that follow (`None`: off; the paper's controller
    /// has none).
    pub fn set_pusher_assist(&mut self, assist: Option<pusher_assist::PusherAssist>) {
        if let Controller::Cascade(c) = &mut self.controller {
            c.set_pusher_assist(assist);
        }
    }

    #[must_use]
    pub fn max_thrust_n(&self) -> f64 {
        self.mixer.max_thrust_n()
    }

    /// The release of the payload on servo output `output` was commanded: feed it forward (if
    /// `PLD_FF_EN` / `PAP_REL_FF` and a station is on that output, once per station); `check`:
    /// verify it on the mass estimate `PLD_FF_CHK_T` later. Returns whether it was fed forward.
    pub fn release_commanded(&mut self, output: u8, check: bool) -> bool {
        self.release
            .commanded(output, self.controller.belief(), check)
    }

    /// The outputs whose release has been fed forward (and not found undone).
    #[must_use]
    pub fn released_outputs(&self) -> Vec<u8> {
        self.release.released_outputs()
    }

    /// The release checks made since the last call.
    pub fn take_release_verdicts(&mut self) -> Vec<release::ReleaseVerdict> {
        self.release.take_verdicts()
    }

    /// One control update over `dt_s` on a trajectory setpoint.
    pub fn update(&mut self, state: &VehicleState, sp: &Setpoint, dt_s: f64) -> ControlOutput {
        self.update_target(state, &Target::Trajectory(*sp), dt_s)
    }

    /// One control update over `dt_s`.
    pub fn update_target(
        &mut self,
        state: &VehicleState,
        target: &Target,
        dt_s: f64,
    ) -> ControlOutput {
        let sat = self.last_saturation;
        if !matches!(target, Target::Rates { .. }) {
            self.rate_reference = None;
        }
        let demand = match (&mut self.controller, target) {
            (Controller::Paper(c), Target::Trajectory(sp)) => c.update(state, sp, dt_s, &sat),
            (Controller::Cascade(c), Target::Trajectory(sp)) => c.update(state, sp, dt_s, &sat),
            (Controller::Paper(c), Target::Attitude { attitude, thrust_n }) => {
                c.attitude_update(state, attitude, *thrust_n, dt_s, &sat)
            }
            (Controller::Cascade(c), Target::Attitude { attitude, thrust_n }) => {
                c.attitude_update(state, attitude, *thrust_n, dt_s, &sat)
            }
            (
                Controller::Cascade(c),
                Target::Rates {
                    rate_frd_rps,
                    thrust_n,
                },
            ) => c.rates_update(state, rate_frd_rps, *thrust_n, dt_s, &sat),
            (
                Controller::Paper(c),
                Target::Rates {
                    rate_frd_rps,
                    thrust_n,
                },
            ) => {
                let q = self.rate_reference.unwrap_or(state.attitude)
                    * UnitQuaternion::from_scaled_axis(rate_frd_rps * dt_s);
                self.rate_reference = Some(q);
                c.attitude_update(state, &q, *thrust_n, dt_s, &sat)
            }
        };
        self.release.update(state.time_us, self.controller.belief());
        let mixer = self.mixer.mix(
            demand.thrust_n,
            &(demand.torque_frd_nm * self.torque_weight),
        );
        self.last_saturation = mixer.saturation;
        ControlOutput { demand, mixer }
    }
}

/// Saturation seen by the translational channel `axis` (0 north, 1 east, 2 down) of a
/// position or velocity loop: the vertical channel pushes the other way from thrust (more
/// downward demand is less thrust), the horizontal ones are saturated both ways while the
/// tilt limit acts.
#[must_use]
pub fn translational_saturation(
    axis: usize,
    sat: &MixerSaturation,
    tilt_limited: bool,
) -> pid::Saturation {
    if axis == 2 {
        pid::Saturation {
            upper: sat.thrust.lower,
            lower: sat.thrust.upper,
        }
    } else {
        pid::Saturation {
            upper: tilt_limited,
            lower: tilt_limited,
        }
    }
}

/// An angle wrapped to (−π, π] (headings, yaw errors).
#[must_use]
pub fn wrap_pi(a: f64) -> f64 {
    let t = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
    t - std::f64::consts::PI
}

/// `v` with its horizontal part shortened to at most `max`.
#[must_use]
pub fn limit_horizontal(mut v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let h = v.xy().norm();
    if h > max {
        let s = max / h;
        v.x *= s;
        v.y *= s;
    }
    v
}

/// Body z axis (NED) that points the thrust against `force_ned_n`, with the tilt limited to
/// `tilt_max_rad` by shortening the horizontal part (the vertical part has priority). Returns
/// the axis and whether the limit acted.
#[must_use]
pub fn thrust_axis(force_ned_n: &Vector3<f64>, tilt_max_rad: f64) -> (Vector3<f64>, bool) {
    let up = (-force_ned_n.z).max(1e-6);
    let horiz = Vector3::new(force_ned_n.x, force_ned_n.y, 0.0);
    let max_h = up * tilt_max_rad.tan();
    let (h, limited) = if horiz.norm() > max_h {
        (horiz * (max_h / horiz.norm()), true)
    } else {
        (horiz, false)
    };
    let f = Vector3::new(h.x, h.y, -up);
    (-f / f.norm(), limited)
}

/// Roll and pitch (Z-Y-X) that put body z along `body_z_ned` at heading `yaw_rad`.
#[must_use]
pub fn roll_pitch_for_axis(body_z_ned: &Vector3<f64>, yaw_rad: f64) -> (f64, f64) {
    let (s, c) = yaw_rad.sin_cos();
    // Rz(−ψ) b = (cφ sθ, −sφ, cφ cθ)
    let bx = c * body_z_ned.x + s * body_z_ned.y;
    let by = -s * body_z_ned.x + c * body_z_ned.y;
    let bz = body_z_ned.z;
    let roll = (-by).clamp(-1.0, 1.0).asin();
    let pitch = bx.atan2(bz);
    (roll, pitch)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thrust_axis_and_attitude_agree() {
        let f = Vector3::new(30.0, -20.0, -350.0);
        let (b, limited) = thrust_axis(&f, 35f64.to_radians());
        assert!(!limited);
        assert!((b + f / f.norm()).norm() < 1e-12);
        for yaw in [0.0, 0.7, -2.5] {
            let (r, p) = roll_pitch_for_axis(&b, yaw);
            let q = UnitQuaternion::from_euler_angles(r, p, yaw);
            assert!((q * Vector3::z() - b).norm() < 1e-12, "yaw {yaw}");
        }
        // Limited: the tilt is the limit, the vertical part kept.
        let (b, limited) = thrust_axis(&Vector3::new(1000.0, 0.0, -100.0), 35f64.to_radians());
        assert!(limited);
        assert!((b.z.acos() - 35f64.to_radians()).abs() < 1e-12);
    }
}
