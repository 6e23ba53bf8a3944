//! [`Snapshot`]: everything telemetry needs, as one `Copy` value.

use mission::geo::Geo;
use nalgebra::{UnitQuaternion, Vector3};

use super::{LandedState, MissionState, Mode, battery, failure, home_of};
use crate::control::VehicleState;
use crate::time::SimTime;

/// Everything telemetry needs, at one instant.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub time: SimTime,
    pub mode: Mode,
    pub armed: bool,
    pub landed: bool,
    pub landed_state: LandedState,
    pub crashed: bool,
    /// The last state sample, if any.
    pub state: Option<VehicleState>,
    /// The plant's true state as last received (the ground truth; `state` on the truth).
    pub truth: Option<VehicleState>,
    /// The geodetic origin of local NED (home), once known.
    pub origin: Option<Geo>,
    pub mission_state: MissionState,
    pub mission_current: usize,
    pub mission_total: usize,
    /// The mission's plan id (0: none).
    pub plan_id: u32,
    pub servo_pwm_us: [Option<u16>; 16],
    pub rotor_speed_radps: [f64; 4],
    pub thrust_n: f64,
    /// The mixer could not give all of the controllers' demand at the last step.
    pub saturated: bool,
    pub hover_thrust_n: f64,
    pub rotor_speed_max_radps: f64,
    /// Bit i: payload station i (DO_GRIPPER instance i + 1) released.
    pub released_mask: u16,
    pub battery: battery::Battery,
    /// A failsafe is in force (MAV_STATE_CRITICAL).
    pub failsafe: bool,
    /// A fence or a distance limit is set, and GF_ACTION is not none.
    pub fence_enabled: bool,
    pub fence_breached: bool,
    /// Flight termination (MAV_STATE_FLIGHT_TERMINATION).
    pub terminated: bool,
    /// In ORBIT: the circle's centre (local NED) and signed radius (positive clockwise).
    pub orbit: Option<(Vector3<f64>, f64)>,
    /// Injected failures ([`failure`]).
    pub failures: failure::Failures,
    /// The estimator's health, when the vehicle flies on it ([`crate::estimator`]).
    pub estimator: Option<crate::estimator::Status>,
    /// The state is good enough to arm on (a valid estimate, or the truth).
    pub estimate_ready: bool,
    /// MAV_VTOL_STATE (3 MC, 4 FW, 1 and 2 the transitions).
    pub vtol_state: u8,
    /// The vehicle can fly forward (VT_TYPE 2): a VTOL's heartbeat.
    pub vtol_capable: bool,
    /// The airspeed validator dropped the pitot: no airspeed is known (VFR_HUD's is NaN).
    pub airspeed_failed: bool,
    /// Home in local NED (zero, the origin's ground point, until DO_SET_HOME moves it).
    pub home_ned_m: Vector3<f64>,
}

impl Snapshot {
    /// Home: the origin, or PX4 SITL's default home before the first state.
    #[must_use]
    pub fn home(&self) -> Geo {
        home_of(self.origin)
    }

    /// Home, geodetic: where a return goes (HOME_POSITION). [`Snapshot::home`] is the origin
    /// of local NED, which DO_SET_HOME does not move.
    #[must_use]
    pub fn home_position(&self) -> Geo {
        self.home().offset(&self.home_ned_m)
    }

    /// Where the vehicle is, geodetic (home before the first state).
    #[must_use]
    pub fn position(&self) -> Geo {
        let home = self.home();
        self.state.map_or(home, |s| home.offset(&s.pos_ned_m))
    }

    #[must_use]
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        self.state
            .map_or(UnitQuaternion::identity(), |s| s.attitude)
    }

    #[must_use]
    pub fn pos_ned_m(&self) -> Vector3<f64> {
        self.state.map_or(Vector3::zeros(), |s| s.pos_ned_m)
    }

    #[must_use]
    pub fn vel_ned_mps(&self) -> Vector3<f64> {
        self.state.map_or(Vector3::zeros(), |s| s.vel_ned_mps)
    }

    #[must_use]
    pub fn rate_frd_rps(&self) -> Vector3<f64> {
        self.state.map_or(Vector3::zeros(), |s| s.rate_frd_rps)
    }

    /// Whether arming could pass the state checks: a state (on the estimator, a valid
    /// estimate), no crash.
    #[must_use]
    pub fn healthy(&self) -> bool {
        self.state.is_some() && !self.crashed && self.estimate_ready
    }
}
