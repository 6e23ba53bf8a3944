//! The plant: one vehicle, stepped in fixed RK4 steps. Pure and deterministic: the same vehicle
//! and the same commands give the same states, to the last bit. No clock, no IO.
//!
//! The integrated state is the CG's position and velocity (NED), the attitude (quaternion or
//! Euler angles, per [`Rotation`]), the body rates or Euler rates, and the rotor speeds (with a
//! motor lag). What the outside sees ([`State`]) is the *reference point*, a fixed point of the
//! airframe, so that a release moves the CG inside the vehicle but not the vehicle.
//!
//! A release happens at the start of a [`Plant::step`], which is an integration step boundary:
//! the remaining body keeps its velocity field (no impulse: `ω` and the reference point's
//! velocity are unchanged), its mass properties change as one value, and the CG state jumps to
//! the new CG.

use nalgebra::{Matrix3, Matrix4, UnitQuaternion, Vector3, Vector4};

use crate::aero::{AeroActuators, AeroBody, AeroTargets, PayloadDrag};
use crate::airframe::{Rotation, Vehicle};
use crate::dynamics::{
    euler_matrix, euler_of, euler_rate_matrix, quaternion_matrix, quaternion_of_euler,
    translational_accel, unit_of_wxyz, wxyz,
};
use crate::integrator::rk4;
use crate::mass::{MassProperties, StationSet};
use crate::rigid::{AirWrench, BodyParams, aero_force_moment, rotor_rate};
use crate::rotor::HoverError;
use crate::wind::Wind;

pub use crate::ground::Touchdown;
pub use command::{ActuatorCommand, InitialState, SERVO_OUTPUTS};

mod command;
mod substep;

/// A condition that stopped the integration (the plant then holds its last state).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Fault {
    /// The Euler-Lagrange formulation reached pitch ±90°, where it is singular.
    GimbalLock { time_us: u64 },
}

/// What the plant reports after each step.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct State {
    pub time_us: u64,
    /// Reference point, NED, relative to home at ground level.
    pub pos_ned_m: Vector3<f64>,
    /// Reference point velocity, NED.
    pub vel_ned_mps: Vector3<f64>,
    /// The CG, NED.
    pub cg_ned_m: Vector3<f64>,
    /// Body (FRD) to NED.
    pub attitude: UnitQuaternion<f64>,
    pub rate_frd_rps: Vector3<f64>,
    /// Non-gravitational acceleration of the CG in body axes (what an accelerometer there reads).
    pub specific_force_frd_mps2: Vector3<f64>,
    pub rotor_speed_radps: [f64; 4],
    /// Total rotor thrust (along body −z).
    pub thrust_n: f64,
    /// Rotor torque about the moment centre (the CG, or the reference point without CG shift).
    pub torque_frd_nm: Vector3<f64>,
    pub mass_kg: f64,
    /// CG, FRD, relative to the reference point.
    pub cg_m: Vector3<f64>,
    pub attached: StationSet,
    /// Stations released at the start of this step.
    pub released_this_step: StationSet,
    pub on_ground: bool,
    pub last_touchdown: Option<Touchdown>,
    /// The touchdown that crashed the vehicle; once set the plant no longer moves.
    pub crash: Option<Touchdown>,
    pub fault: Option<Fault>,
    pub wind_ned_mps: Vector3<f64>,
    /// The reference point's velocity relative to the air, body axes (its norm: the true
    /// airspeed).
    pub air_frd_mps: Vector3<f64>,
    /// Surface deflections and pusher speed (zero without `[aero]`).
    pub aero: AeroActuators,
    /// The air's force on the vehicle (wing, pusher, rotor and payload drag), body axes.
    pub aero_force_frd_n: Vector3<f64>,
}

/// The rotational part of the integrated state.
#[derive(Copy, Clone, Debug, PartialEq)]
enum Rot {
    /// Quaternion (w, x, y, z) and body rates.
    Quat { q: Vector4<f64>, rate: Vector3<f64> },
    /// Z-Y-X Euler angles and their rates.
    Euler {
        eta: Vector3<f64>,
        eta_dot: Vector3<f64>,
    },
}

/// Values that change only with the set of attached stations.
#[derive(Copy, Clone, Debug)]
struct Config {
    props: MassProperties,
    /// The point rotor moments are taken about and the CG state refers to (body, rel. ref).
    centre_m: Vector3<f64>,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    effectiveness: Matrix4<f64>,
    payload_drag: PayloadDrag,
}

/// The simulated vehicle.
#[derive(Clone, Debug)]
pub struct Plant {
    vehicle: Vehicle,
    time_us: u64,
    attached: StationSet,
    released_this_step: StationSet,
    config: Config,
    pos_cg_ned_m: Vector3<f64>,
    vel_cg_ned_mps: Vector3<f64>,
    rot: Rot,
    rotor_speed_radps: Vector4<f64>,
    on_ground: bool,
    last_touchdown: Option<Touchdown>,
    crash: Option<Touchdown>,
    fault: Option<Fault>,
    wind: Wind,
    aero: AeroActuators,
    aero_targets: AeroTargets,
    /// The air's wrench at every RK4 stage instead of once per step (the reference the held
    /// wrench is tested against).
    air_per_stage: bool,
    /// [`body_of`] the configuration, built again on a release, its surfaces and pusher set
    /// at each step (not built at each step: its aerodynamics is a few hundred bytes).
    body: BodyParams,
    /// The air's wrench at the start of the last step, and that step's length (s); `None`
    /// after anything that breaks the wrench's continuity (a release, the ground, a preset).
    air_before: Option<(AirWrench, f64)>,
}

impl Plant {
    /// The vehicle resting on the ground at home, level, heading north, rotors stopped, every
    /// station attached.
    #[must_use]
    pub fn new(vehicle: Vehicle) -> Plant {
        let z = -vehicle.ground.gear_height_m;
        let mut p = Plant::with_initial(
            vehicle,
            InitialState::at_rest(Vector3::new(0.0, 0.0, z), [0.0; 4]),
        );
        p.on_ground = true;
        p
    }

    /// The vehicle in the air in the given state, every station attached.
    #[must_use]
    pub fn with_initial(vehicle: Vehicle, init: InitialState) -> Plant {
        let attached = vehicle.all_stations();
        let config = Self::configure(&vehicle, attached);
        let r = *init.attitude.to_rotation_matrix().matrix();
        let c = config.centre_m;
        let rot = match vehicle.rotation {
            Rotation::NewtonEuler => Rot::Quat {
                q: wxyz(&init.attitude),
                rate: init.rate_frd_rps,
            },
            Rotation::EulerLagrange => {
                let eta = euler_of(&init.attitude);
                let (w, _, _) = euler_rate_matrix(&eta);
                // ω = W η̇; W is invertible away from gimbal lock (checked by the first step).
                let eta_dot = w
                    .try_inverse()
                    .map_or(Vector3::zeros(), |wi| wi * init.rate_frd_rps);
                Rot::Euler { eta, eta_dot }
            }
        };
        let speeds = init
            .rotor_speed_radps
            .map(|s| vehicle.rotors.clamp_speed(s));
        Plant {
            time_us: 0,
            attached,
            released_this_step: StationSet::EMPTY,
            config,
            pos_cg_ned_m: init.pos_ned_m + r * c,
            vel_cg_ned_mps: init.vel_ned_mps + r * init.rate_frd_rps.cross(&c),
            rot,
            rotor_speed_radps: Vector4::from(speeds),
            on_ground: false,
            last_touchdown: None,
            crash: None,
            fault: None,
            wind: Wind::new(vehicle.wind),
            aero: AeroActuators::default(),
            aero_targets: AeroTargets::default(),
            air_per_stage: false,
            air_before: None,
            body: body_of(&vehicle, &config, AeroActuators::default()),
            vehicle,
        }
    }

    /// The air's wrench at every RK4 stage of a step, not once per step: the reference
    /// formulation the held wrench is checked against (four times the aerodynamics' cost).
    pub fn air_at_every_stage(&mut self) {
        self.air_per_stage = true;
    }

    /// Sets the surfaces and the pusher where they are (to start a flight with them at trim);
    /// a vehicle without `[aero]` ignores it.
    pub fn preset_aero(&mut self, actuators: AeroActuators) {
        if self.vehicle.aero.is_some() {
            self.air_before = None;
            self.aero = actuators;
            self.aero_targets = AeroTargets {
                surfaces_rad: actuators.surfaces_rad,
                pusher_speed_radps: actuators.pusher_speed_radps,
            };
        }
    }

    fn configure(vehicle: &Vehicle, attached: StationSet) -> Config {
        let props = *vehicle.mass_properties(attached);
        let centre_m = vehicle.moment_centre_m(&props);
        let inertia = vehicle.dynamics_inertia_kgm2(&props);
        // Validated positive definite at load, so the inverse exists.
        let inertia_inv = inertia.try_inverse().unwrap_or_else(Matrix3::zeros);
        Config {
            props,
            centre_m,
            inertia,
            inertia_inv,
            effectiveness: vehicle.rotors.effectiveness(&centre_m),
            payload_drag: vehicle.payload_drag(attached),
        }
    }

    #[must_use]
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// Rotor speeds that hold the current configuration in hover (thrust = weight, no torque
    /// about the moment centre).
    pub fn hover_rotor_speeds(&self) -> Result<[f64; 4], HoverError> {
        self.vehicle.rotors.hover_speeds(
            self.config.props.mass_kg * self.vehicle.gravity_mps2,
            &self.config.centre_m,
        )
    }

    fn body_to_ned(&self) -> Matrix3<f64> {
        match self.rot {
            Rot::Quat { q, .. } => quaternion_matrix(&q),
            Rot::Euler { eta, .. } => euler_matrix(&eta),
        }
    }

    fn rate_frd_rps(&self) -> Vector3<f64> {
        match self.rot {
            Rot::Quat { rate, .. } => rate,
            Rot::Euler { eta, eta_dot } => euler_rate_matrix(&eta).0 * eta_dot,
        }
    }

    /// Advances the plant by `dt_us` microseconds under `cmd`, in integration steps of the
    /// vehicle's step (the last one shorter if `dt_us` is not a multiple), and reports the
    /// state at the end.
    pub fn step(&mut self, cmd: &ActuatorCommand, dt_us: u64) -> State {
        self.released_this_step = StationSet::EMPTY;
        self.apply_releases(cmd);
        if let Some(a) = &self.vehicle.aero {
            self.aero_targets = a.targets(&cmd.servo_pwm_us);
        }
        let target = Vector4::from(
            cmd.rotor_speed_radps
                .map(|s| self.vehicle.rotors.clamp_speed(s)),
        );
        let frozen = self.crash.is_some() || self.fault.is_some();
        let end_us = self.time_us.saturating_add(dt_us);
        while self.time_us < end_us {
            let h_us = self.vehicle.step_us.min(end_us - self.time_us);
            if !frozen {
                self.substep(&target, h_us as f64 * 1e-6);
            }
            self.time_us += h_us;
            if self.fault.is_some() {
                // Hold the last good state; time still runs (the plant owns it).
                self.time_us = end_us;
            }
        }
        self.state()
    }

    fn apply_releases(&mut self, cmd: &ActuatorCommand) {
        let mut attached = self.attached;
        for (i, s) in self.vehicle.stations.iter().enumerate() {
            let pwm = cmd.servo_pwm_us[usize::from(s.servo_output) - 1];
            if attached.contains(i)
                && !s.release_fails
                && pwm.is_some_and(|p| p >= self.vehicle.release_pwm_us)
            {
                attached = attached.without(i);
            }
        }
        if attached == self.attached {
            return;
        }
        let old_centre = self.config.centre_m;
        let r = self.body_to_ned();
        let rate = self.rate_frd_rps();
        self.released_this_step = StationSet::from_bits(self.attached.bits() & !attached.bits());
        self.attached = attached;
        self.air_before = None;
        self.config = Self::configure(&self.vehicle, attached);
        self.body = body_of(&self.vehicle, &self.config, self.aero);
        // The airframe does not move: same reference point, same velocity field.
        let shift = self.config.centre_m - old_centre;
        self.pos_cg_ned_m += r * shift;
        self.vel_cg_ned_mps += r * rate.cross(&shift);
    }

    /// One integration step of `h` seconds.
    fn substep(&mut self, target: &Vector4<f64>, h: f64) {
        let alt_m = -self.pos_cg_ned_m.z;
        let airspeed = (self.vel_cg_ned_mps - self.wind.velocity_ned_mps()).norm();
        self.wind.advance(h, alt_m, airspeed);
        let wind = self.wind.velocity_ned_mps();
        if let Some(a) = &self.vehicle.aero {
            self.aero = a.advance(&self.aero, &self.aero_targets, h);
            if let Some(b) = self.body.aero.as_mut() {
                b.actuators = self.aero;
            }
        }
        if self.on_ground && !self.lifts_off(&wind) {
            self.air_before = None;
            self.integrate_rotors_only(target, h);
            return;
        }
        self.on_ground = false;
        match self.rot {
            Rot::Quat { q, rate } => self.substep_newton_euler(q, rate, target, &wind, h),
            Rot::Euler { eta, eta_dot } => self.substep_lagrange(eta, eta_dot, target, &wind, h),
        }
        self.check_ground();
    }

    fn lifts_off(&self, wind: &Vector3<f64>) -> bool {
        let sq = self
            .rotor_speed_radps
            .component_mul(&self.rotor_speed_radps);
        let thrust = (self.config.effectiveness * sq)[0];
        let a = translational_accel(
            &self.body_to_ned(),
            thrust,
            &Vector3::zeros(),
            wind,
            self.vehicle.drag_kgpm,
            self.config.props.mass_kg,
            self.vehicle.gravity_mps2,
        );
        a.z < 0.0
    }

    fn start_rotors(&mut self, target: &Vector4<f64>) {
        // Ideal rotors follow the command at once; lagged ones are integrated.
        if self.vehicle.rotors.time_constant_s == 0.0 {
            self.rotor_speed_radps = *target;
        }
    }

    fn integrate_rotors_only(&mut self, target: &Vector4<f64>, h: f64) {
        self.start_rotors(target);
        let x = self.rotor_speed_radps;
        let tau = self.vehicle.rotors.time_constant_s;
        self.rotor_speed_radps = rk4(&x, h, |s| rotor_rate(s, target, tau));
    }

    /// What the derivatives need of the body now (a copy of [`Plant::body`] kept current).
    fn body_params(&self) -> BodyParams {
        body_of(&self.vehicle, &self.config, self.aero)
    }

    /// Ground contact after an airborne step: the reference point may not go below the
    /// ground (at gear height). On contact the touchdown is recorded and judged, and the vehicle
    /// comes to rest (level, same heading) unless it crashed.
    fn check_ground(&mut self) {
        let r = self.body_to_ned();
        let c = self.config.centre_m;
        let ref_pos = self.pos_cg_ned_m - r * c;
        let ground = &self.vehicle.ground;
        let rest_z = ground.rest_z_m();
        if ref_pos.z <= rest_z {
            return;
        }
        let rate = self.rate_frd_rps();
        let ref_vel = self.vel_cg_ned_mps - r * rate.cross(&c);
        let touchdown = ground.touchdown(self.time_us, &ref_vel, &r);
        let crash = touchdown.crash;
        self.last_touchdown = Some(touchdown);
        self.on_ground = true;
        self.air_before = None;
        if crash {
            self.crash = Some(touchdown);
        } else {
            // Settles on its gear: level, same heading.
            let level = Vector3::new(0.0, 0.0, r[(1, 0)].atan2(r[(0, 0)]));
            match &mut self.rot {
                Rot::Quat { q, .. } => *q = wxyz(&quaternion_of_euler(&level)),
                Rot::Euler { eta, .. } => *eta = level,
            }
        }
        // At rest on the ground, the reference point at gear height.
        match &mut self.rot {
            Rot::Quat { rate, .. } => *rate = Vector3::zeros(),
            Rot::Euler { eta_dot, .. } => *eta_dot = Vector3::zeros(),
        }
        let rest = Vector3::new(ref_pos.x, ref_pos.y, rest_z);
        self.pos_cg_ned_m = rest + self.body_to_ned() * c;
        self.vel_cg_ned_mps = Vector3::zeros();
    }

    /// The current state.
    #[must_use]
    pub fn state(&self) -> State {
        let r = self.body_to_ned();
        let rate = self.rate_frd_rps();
        let c = self.config.centre_m;
        let sq = self
            .rotor_speed_radps
            .component_mul(&self.rotor_speed_radps);
        let wrench = self.config.effectiveness * sq;
        let wind = self.wind.velocity_ned_mps();
        let m = self.config.props.mass_kg;
        let (aero_force_frd_n, _) = aero_force_moment(
            &self.body_params(),
            &r,
            &self.vel_cg_ned_mps,
            &rate,
            &self.rotor_speed_radps,
            &wind,
        );
        let specific_force_frd_mps2 = if self.on_ground {
            r.transpose() * Vector3::new(0.0, 0.0, -self.vehicle.gravity_mps2)
        } else {
            let air = self.vel_cg_ned_mps - wind;
            let drag = air * (-self.vehicle.drag_kgpm * air.norm());
            Vector3::new(0.0, 0.0, -wrench[0] / m) + (r.transpose() * drag + aero_force_frd_n) / m
        };
        let vel_ned_mps = self.vel_cg_ned_mps - r * rate.cross(&c);
        let attitude = match self.rot {
            Rot::Quat { q, .. } => unit_of_wxyz(&q),
            Rot::Euler { eta, .. } => quaternion_of_euler(&eta),
        };
        State {
            time_us: self.time_us,
            pos_ned_m: self.pos_cg_ned_m - r * c,
            vel_ned_mps,
            cg_ned_m: self.pos_cg_ned_m + r * (self.config.props.cg_m - c),
            attitude,
            rate_frd_rps: rate,
            specific_force_frd_mps2,
            rotor_speed_radps: self.rotor_speed_radps.into(),
            thrust_n: wrench[0],
            torque_frd_nm: Vector3::new(wrench[1], wrench[2], wrench[3]),
            mass_kg: m,
            cg_m: self.config.props.cg_m,
            attached: self.attached,
            released_this_step: self.released_this_step,
            on_ground: self.on_ground,
            last_touchdown: self.last_touchdown,
            crash: self.crash,
            fault: self.fault,
            wind_ned_mps: wind,
            air_frd_mps: r.transpose() * (vel_ned_mps - wind),
            aero: self.aero,
            aero_force_frd_n,
        }
    }
}

/// What the derivatives need of `vehicle` in `config` with its surfaces and pusher at `aero`.
fn body_of(vehicle: &Vehicle, config: &Config, aero: AeroActuators) -> BodyParams {
    BodyParams {
        effectiveness: config.effectiveness,
        inertia_kgm2: config.inertia,
        inertia_inv: config.inertia_inv,
        mass_kg: config.props.mass_kg,
        gravity_mps2: vehicle.gravity_mps2,
        drag_kgpm: vehicle.drag_kgpm,
        rotor_tau_s: vehicle.rotors.time_constant_s,
        aero: vehicle.aero.map(|params| AeroBody {
            params,
            actuators: aero,
            payload: config.payload_drag,
            centre_m: config.centre_m,
            rotor_hubs_m: vehicle.rotors.rotors.map(|r| r.position_m),
        }),
    }
}
