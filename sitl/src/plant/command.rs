//! What the plant is commanded, and where it starts.

use nalgebra::{UnitQuaternion, Vector3};

/// Number of servo outputs a command can drive (MAVLink numbering 1..=16).
pub const SERVO_OUTPUTS: usize = 16;

/// What the autopilot commands.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ActuatorCommand {
    /// Commanded speed of rotors 1-4 (rad/s). Clamped to the limits; NaN means the minimum.
    pub rotor_speed_radps: [f64; 4],
    /// PWM on servo outputs 1-16 (index 0 is output 1); `None` where the output is not driven.
    pub servo_pwm_us: [Option<u16>; SERVO_OUTPUTS],
}

impl ActuatorCommand {
    /// Rotor speeds, no servo driven.
    #[must_use]
    pub fn rotors(rotor_speed_radps: [f64; 4]) -> ActuatorCommand {
        ActuatorCommand {
            rotor_speed_radps,
            servo_pwm_us: [None; SERVO_OUTPUTS],
        }
    }

    /// The same command with servo output `output` (1-based) at `pwm_us`; other outputs as
    /// they were. An output outside 1..=16 is ignored.
    #[must_use]
    pub fn with_servo(mut self, output: u8, pwm_us: u16) -> ActuatorCommand {
        if let Some(slot) = usize::from(output)
            .checked_sub(1)
            .and_then(|i| self.servo_pwm_us.get_mut(i))
        {
            *slot = Some(pwm_us);
        }
        self
    }
}

/// Where the plant starts.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct InitialState {
    /// Reference point, NED, relative to home at ground level.
    pub pos_ned_m: Vector3<f64>,
    /// Reference point velocity, NED.
    pub vel_ned_mps: Vector3<f64>,
    /// Body (FRD) to NED.
    pub attitude: UnitQuaternion<f64>,
    pub rate_frd_rps: Vector3<f64>,
    pub rotor_speed_radps: [f64; 4],
}

impl InitialState {
    /// At rest at `pos_ned_m`, level, heading north, rotors at `rotor_speed_radps`.
    #[must_use]
    pub fn at_rest(pos_ned_m: Vector3<f64>, rotor_speed_radps: [f64; 4]) -> InitialState {
        InitialState {
            pos_ned_m,
            vel_ned_mps: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rate_frd_rps: Vector3::zeros(),
            rotor_speed_radps,
        }
    }
}
