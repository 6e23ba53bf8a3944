//! The DO_ commands a mission item or a command can carry, with their one validation.

use crate::items::{
    CMD_DO_CHANGE_SPEED, CMD_DO_GRIPPER, CMD_DO_SET_ACTUATOR, CMD_DO_SET_SERVO,
    CMD_DO_VTOL_TRANSITION, ItemError,
};

/// The DO_ commands a mission item or a COMMAND_LONG / COMMAND_INT can carry: one type, one
/// validation ([`DoCommand::decode`]) for both.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum DoCommand {
    /// DO_CHANGE_SPEED: horizontal speed; `None` = unchanged (param 2 NaN, 0, -1 or -2).
    ChangeSpeed { speed_mps: Option<f64> },
    /// DO_SET_SERVO: output 1-16 to a PWM of 500-2500 µs.
    SetServo { output: u8, pwm_us: u16 },
    /// DO_SET_ACTUATOR: values for outputs 9.. (param N → output 8 + N), NaN = unchanged.
    SetActuator { values: [Option<f64>; 4] },
    /// DO_GRIPPER: instance 1-8, release (action 0) or grab (action 1).
    Gripper { instance: u8, release: bool },
    /// DO_VTOL_TRANSITION: param 1 MAV_VTOL_STATE 4 (forward flight) or 3 (multicopter).
    VtolTransition { to_fixed_wing: bool },
}

impl DoCommand {
    /// Whether `command` is one of these.
    #[must_use]
    pub fn handles(command: u16) -> bool {
        matches!(
            command,
            CMD_DO_CHANGE_SPEED
                | CMD_DO_SET_SERVO
                | CMD_DO_SET_ACTUATOR
                | CMD_DO_GRIPPER
                | CMD_DO_VTOL_TRANSITION
        )
    }

    /// The DO_ command `command` with parameters 1-4 (`None` = NaN), or why not: `Ok(None)` for
    /// a command that is not a DO_ command of this set.
    pub fn decode(command: u16, params: [Option<f64>; 4]) -> Result<Option<DoCommand>, ItemError> {
        let [p1, p2, _, _] = params;
        Ok(Some(match command {
            CMD_DO_CHANGE_SPEED => DoCommand::ChangeSpeed {
                // -1 (and -2, "default", 0 and NaN) leave the speed as it is.
                speed_mps: match p2 {
                    Some(s) if s > 0.0 && s <= 50.0 => Some(s),
                    None => None,
                    Some(s) if s == 0.0 || s == -1.0 || s == -2.0 => None,
                    Some(_) => return Err(ItemError::InvalidParam(2)),
                },
            },
            CMD_DO_SET_SERVO => {
                let out = p1.filter(|o| (1.0..=16.0).contains(o) && o.fract() == 0.0);
                let pwm = p2.filter(|v| (500.0..=2500.0).contains(v));
                DoCommand::SetServo {
                    output: out.ok_or(ItemError::InvalidParam(1))? as u8,
                    pwm_us: pwm.ok_or(ItemError::InvalidParam(2))?.round() as u16,
                }
            }
            CMD_DO_SET_ACTUATOR => {
                let mut values = [None; 4];
                for (i, v) in params.iter().enumerate() {
                    values[i] = match *v {
                        None => None,
                        Some(x) if (-1.0..=1.0).contains(&x) => Some(x),
                        Some(_) => return Err(ItemError::InvalidParam(i as u8 + 1)),
                    };
                }
                DoCommand::SetActuator { values }
            }
            CMD_DO_GRIPPER => {
                let inst = p1.filter(|i| (1.0..=8.0).contains(i) && i.fract() == 0.0);
                let action = p2.filter(|a| *a == 0.0 || *a == 1.0);
                DoCommand::Gripper {
                    instance: inst.ok_or(ItemError::InvalidParam(1))? as u8,
                    release: action.ok_or(ItemError::InvalidParam(2))? == 0.0,
                }
            }
            CMD_DO_VTOL_TRANSITION => DoCommand::VtolTransition {
                to_fixed_wing: match p1 {
                    Some(4.0) => true,
                    Some(3.0) => false,
                    _ => return Err(ItemError::InvalidParam(1)),
                },
            },
            _ => return Ok(None),
        }))
    }
}
