//! The vocabulary the controllers, the vehicle core and the edges share: what the autopilot
//! knows of the vehicle's motion, what it is asked to follow, and what the plant says happened.
//! It sits below `control` and `vehicle` (both re-export it), so neither imports the other for
//! it.

use nalgebra::{UnitQuaternion, Vector3};

/// What the autopilot knows of the vehicle's motion (its estimate; in `sim`, the plant's
/// state, the reference point's).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct VehicleState {
    pub time_us: u64,
    pub pos_ned_m: Vector3<f64>,
    pub vel_ned_mps: Vector3<f64>,
    /// Body (FRD) to NED.
    pub attitude: UnitQuaternion<f64>,
    pub rate_frd_rps: Vector3<f64>,
    /// Accelerometer: non-gravitational acceleration, body axes.
    pub specific_force_frd_mps2: Vector3<f64>,
    /// The vehicle is on the ground (land detector).
    pub landed: bool,
    /// True airspeed, when the vehicle has an airspeed sensor (forward flight needs it).
    pub airspeed_mps: Option<f64>,
}

impl VehicleState {
    /// Level and still at `pos_ned_m`, heading north, the accelerometer reading 1 g (9.81 m/s²)
    /// up: hovering, or resting on the ground.
    #[must_use]
    pub fn still(time_us: u64, pos_ned_m: Vector3<f64>) -> VehicleState {
        VehicleState {
            time_us,
            pos_ned_m,
            vel_ned_mps: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rate_frd_rps: Vector3::zeros(),
            specific_force_frd_mps2: Vector3::new(0.0, 0.0, -9.81),
            landed: false,
            airspeed_mps: None,
        }
    }
}

/// A trajectory setpoint: position with velocity and acceleration feed-forward.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Setpoint {
    pub pos_ned_m: Vector3<f64>,
    pub vel_ned_mps: Vector3<f64>,
    pub acc_ned_mps2: Vector3<f64>,
    pub yaw_rad: f64,
}

impl Setpoint {
    /// Hold a position.
    #[must_use]
    pub fn hold(pos_ned_m: Vector3<f64>, yaw_rad: f64) -> Setpoint {
        Setpoint {
            pos_ned_m,
            vel_ned_mps: Vector3::zeros(),
            acc_ned_mps2: Vector3::zeros(),
            yaw_rad,
        }
    }
}

/// What the controllers follow: a trajectory (the navigator, offboard position, velocity and
/// acceleration, POSCTL and ALTCTL), an attitude (offboard attitude, STABILIZED) or body
/// rates (offboard rates), the last two with a collective thrust.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Target {
    Trajectory(Setpoint),
    Attitude {
        attitude: UnitQuaternion<f64>,
        thrust_n: f64,
    },
    Rates {
        rate_frd_rps: Vector3<f64>,
        thrust_n: f64,
    },
}

/// What the plant says physically happened (the vehicle cannot see it otherwise).
#[derive(Clone, Debug, PartialEq)]
pub enum PlantNotice {
    /// A payload station left the vehicle; `servo_output` is the output that released it,
    /// when the plant says.
    Released {
        station: String,
        servo_output: Option<u8>,
    },
    /// A touchdown beyond the crash limits.
    Crashed {
        vertical_speed_mps: f64,
        tilt_deg: f64,
    },
}
