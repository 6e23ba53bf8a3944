//! The parameter table: every gain, limit and choice of the autopilot, one line each, with its
//! unit, range and meaning. Names are at most 16 characters (MAVLink's PARAM_VALUE limit) and
//! follow PX4's where PX4 has the same parameter.
//!
//! Vehicle parameters (`VEH_*`, `ROT_*`) are what the autopilot believes about the airframe:
//! `vtol-sitl sim` sets them from the vehicle file's take-off configuration. The autopilot is
//! never told when the mass changes.

use std::fmt;

use super::navigator::NavLimits;

/// Whether a parameter is a float or an integer (an integer travels byte-wise on MAVLink).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ParamKind {
    Float,
    Int,
}

/// One parameter's definition.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ParamDef {
    pub name: &'static str,
    pub kind: ParamKind,
    pub default: f64,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
    pub doc: &'static str,
}

const fn f(
    name: &'static str,
    default: f64,
    min: f64,
    max: f64,
    unit: &'static str,
    doc: &'static str,
) -> ParamDef {
    ParamDef {
        name,
        kind: ParamKind::Float,
        default,
        min,
        max,
        unit,
        doc,
    }
}

const fn i(name: &'static str, default: f64, min: f64, max: f64, doc: &'static str) -> ParamDef {
    ParamDef {
        name,
        kind: ParamKind::Int,
        default,
        min,
        max,
        unit: "",
        doc,
    }
}

/// Every parameter.
#[rustfmt::skip]
pub const PARAMS: &[ParamDef] = &[
    // What the autopilot believes about the vehicle (take-off configuration).
    f("VEH_MASS", 36.47, 0.1, 10000.0, "kg", "nominal (take-off) mass"),
    f("VEH_IXX", 10.4292, 1e-4, 1e5, "kg m^2", "nominal inertia tensor about the CG, FRD: xx"),
    f("VEH_IYY", 1.434, 1e-4, 1e5, "kg m^2", "nominal inertia tensor: yy"),
    f("VEH_IZZ", 11.8074, 1e-4, 1e5, "kg m^2", "nominal inertia tensor: zz"),
    f("VEH_IXY", 0.0, -1e5, 1e5, "kg m^2", "nominal inertia tensor element xy (= -product of inertia)"),
    f("VEH_IXZ", 0.057, -1e5, 1e5, "kg m^2", "nominal inertia tensor element xz"),
    f("VEH_IYZ", 0.0, -1e5, 1e5, "kg m^2", "nominal inertia tensor element yz"),
    f("VEH_GRAVITY", 9.81, 1.0, 30.0, "m/s^2", "gravity the controllers compensate"),
    f("ROT_ARM", 0.5, 0.01, 50.0, "m", "rotor arm length (X layout, eq. 20)"),
    f("ROT_K", 1.2, 1e-9, 1e6, "N/(rad/s)^2", "rotor thrust coefficient k"),
    f("ROT_B", 0.083, 1e-9, 1e6, "N m/(rad/s)^2", "rotor reaction torque coefficient b"),
    f("ROT_W_MIN", 0.0, 0.0, 1e5, "rad/s", "lowest rotor speed the mixer commands"),
    f("ROT_W_MAX", 14.0, 0.1, 1e5, "rad/s", "highest rotor speed the mixer commands"),
    // Navigation, commander, payload.
    f("MIS_TAKEOFF_ALT", 2.5, 0.5, 1000.0, "m", "take-off altitude above home (NAV_TAKEOFF without altitude)"),
    f("RTL_RETURN_ALT", 30.0, 2.0, 1000.0, "m", "altitude RTL climbs to before returning"),
    f("MPC_XY_CRUISE", 3.0, 0.5, 20.0, "m/s", "horizontal speed in missions and position modes"),
    f("MPC_LAND_SPEED", 0.7, 0.2, 3.0, "m/s", "descent speed when landing"),
    f("NAV_ACC_RAD", 2.0, 0.1, 100.0, "m", "waypoint acceptance radius (items that give none)"),
    f("MIS_DIST_1WP", 900.0, 0.0, 1e5, "m", "a mission whose first waypoint is farther than this from the vehicle is refused (0 = no check)"),
    f("COM_DISARM_LAND", 2.0, 0.0, 30.0, "s", "disarm this long after landing"),
    f("COM_DISARM_PRFLT", 10.0, 0.0, 300.0, "s", "disarm this long after arming if it does not take off"),
    f("COM_DL_LOSS_T", 10.0, 5.0, 300.0, "s", "no ground station heartbeat for this long (sim time) is a data-link loss"),
    i("NAV_DLL_ACT", 0.0, 0.0, 3.0, "data-link loss failsafe: 0 = off (PX4's default), 1 = hold, 2 = return to launch, 3 = land"),
    f("COM_OF_LOSS_T", 1.0, 0.05, 60.0, "s", "offboard setpoints older than this (sim time) are lost: OFFBOARD falls back to HOLD"),
    i("COM_OBL_RC_ACT", 0.0, 0.0, 7.0, "offboard loss failsafe: 0 = position (PX4's default), 1 = altitude, 2 = manual (both: position here, no sticks), 3 = return, 4 = land, 5 = hold, 6 = terminate, 7 = disarm"),
    // Manual flight (vehicle::manual), PX4's names and defaults.
    f("MPC_VEL_MANUAL", 10.0, 0.5, 50.0, "m/s", "POSCTL: horizontal speed at full stick"),
    f("MPC_MAN_TILT_MAX", 35.0, 1.0, 85.0, "deg", "ALTCTL, STABILIZED: tilt at full stick"),
    f("MPC_MAN_Y_MAX", 150.0, 1.0, 400.0, "deg/s", "manual modes: yaw rate at full stick"),
    f("MAN_DEADZONE", 0.1, 0.0, 1.0, "-", "stick dead zone (pitch, roll, throttle, yaw)"),
    f("MPC_XY_MAN_EXPO", 0.6, 0.0, 1.0, "-", "pitch/roll stick expo"),
    f("MPC_Z_MAN_EXPO", 0.6, 0.0, 1.0, "-", "throttle stick expo (POSCTL, ALTCTL)"),
    f("MPC_YAW_EXPO", 0.6, 0.0, 1.0, "-", "yaw stick expo"),
    f("MPC_MANTHR_MIN", 0.08, 0.0, 1.0, "-", "STABILIZED: thrust at the bottom of the throttle stick (of the rotors' largest)"),
    f("MPC_THR_MAX", 1.0, 0.0, 1.0, "-", "STABILIZED: thrust at the top of the throttle stick"),
    f("COM_RC_LOSS_T", 0.5, 0.0, 35.0, "s", "sticks (MANUAL_CONTROL, RC_CHANNELS_OVERRIDE) silent this long (sim time) are lost"),
    i("NAV_RCL_ACT", 2.0, 0.0, 6.0, "manual control loss failsafe: 0 = off, 1 = hold, 2 = return (PX4's default), 3 = land, 5 = terminate, 6 = disarm"),
    i("COM_RCL_EXCEPT", 0.0, 0.0, 7.0, "modes where manual control loss is only a warning: bit 0 mission, 1 hold, 2 offboard"),
    // Follow-target (navigator::follow), PX4's names and defaults.
    f("FLW_TGT_HT", 8.0, 1.0, 1000.0, "m", "follow-target: height above home (or above the target, FLW_TGT_ALT_M 2)"),
    f("FLW_TGT_DST", 8.0, 1.0, 100.0, "m", "follow-target: horizontal distance from the target"),
    f("FLW_TGT_FA", 180.0, -180.0, 180.0, "deg", "follow-target: angle from the target's course (0 front, 90 right, 180 behind)"),
    i("FLW_TGT_ALT_M", 0.0, 0.0, 2.0, "follow-target altitude: 0 = above home, 1 = terrain (no terrain here: as 0), 2 = above the target"),
    f("FLW_TGT_MAX_VEL", 5.0, 0.0, 20.0, "m/s", "follow-target: largest speed round the target when its course changes (0 = no limit)"),
    f("FLW_TGT_RS", 0.1, 0.0, 1.0, "-", "follow-target: smoothing of the target's reports (0 = none, 1 = most)"),
    // Geofence (the uploaded fence and the distance limits), as PX4's.
    i("GF_ACTION", 2.0, 0.0, 5.0, "geofence breach failsafe: 0 = none, 1 = warning, 2 = hold (PX4's default), 3 = return, 4 = terminate, 5 = land"),
    f("GF_MAX_HOR_DIST", 0.0, 0.0, 1e6, "m", "largest horizontal distance from home (0 = no limit)"),
    f("GF_MAX_VER_DIST", 0.0, 0.0, 1e5, "m", "largest altitude above home (0 = no limit)"),
    // The simulated battery (see vehicle::battery) and its failsafe, as PX4's.
    i("BAT1_N_CELLS", 12.0, 1.0, 14.0, "cells in series"),
    f("BAT1_V_EMPTY", 3.5, 2.5, 4.5, "V", "cell voltage when empty"),
    f("BAT1_V_CHARGED", 4.2, 3.0, 5.0, "V", "cell voltage when full"),
    f("BAT1_CAPACITY", 44000.0, 1.0, 1e6, "mAh", "pack capacity"),
    f("SIM_BAT_HOVER_W", 5000.0, 0.0, 1e6, "W", "electrical power at hover thrust (scales as thrust^1.5); 0 = no drain"),
    f("SIM_BAT_CHARGE", 1.0, 0.0, 1.0, "-", "charge of the pack at start (0-1); setting it puts in a pack charged so"),
    f("BAT_LOW_THR", 0.15, 0.12, 0.5, "-", "low battery: warn"),
    f("BAT_CRIT_THR", 0.07, 0.05, 0.5, "-", "critical battery: COM_LOW_BAT_ACT, and arming is refused"),
    f("BAT_EMERGEN_THR", 0.05, 0.03, 0.5, "-", "emergency battery: land (COM_LOW_BAT_ACT 3)"),
    i("COM_LOW_BAT_ACT", 0.0, 0.0, 3.0, "battery failsafe: 0 = warning (PX4's default), 1 = return, 2 = land at critical, 3 = return at critical, land at emergency"),
    // The failure detector: an attitude past these limits for this long cuts the motors.
    f("FD_FAIL_R", 60.0, 0.0, 180.0, "deg", "roll beyond which the vehicle is failing (0 = off)"),
    f("FD_FAIL_P", 60.0, 0.0, 180.0, "deg", "pitch beyond which the vehicle is failing (0 = off)"),
    f("FD_FAIL_R_TTRI", 0.3, 0.02, 5.0, "s", "roll failure this long triggers"),
    f("FD_FAIL_P_TTRI", 0.3, 0.02, 5.0, "s", "pitch failure this long triggers"),
    i("SYS_FAILURE_EN", 0.0, 0.0, 1.0, "1 = MAV_CMD_INJECT_FAILURE is carried out (PX4's default 0: denied); see vehicle::failure"),
    i("CBRK_FLIGHTTERM", 0.0, 0.0, 121212.0, "121212 = failure detector only warns; else it terminates the flight (motors off; PX4 ships 121212)"),
    f("MPC_Z_V_AUTO_UP", 2.0, 0.1, 50.0, "m/s", "climb rate in auto modes (at most MPC_Z_VEL_MAX_UP)"),
    f("MPC_Z_V_AUTO_DN", 1.5, 0.1, 50.0, "m/s", "descent rate in auto modes (at most MPC_Z_VEL_MAX_DN)"),
    f("NAV_LOITER_SPD", 3.0, 0.1, 20.0, "m/s", "largest speed on a loiter circle (at most MPC_XY_CRUISE)"),
    f("ROT_W_IDLE", 2.0, 0.0, 1e5, "rad/s", "rotor speed when armed on the ground"),
    i("PLD_RIGHT_OUT", 9.0, 1.0, 16.0, "servo output that releases the right payload"),
    i("PLD_LEFT_OUT", 10.0, 1.0, 16.0, "servo output that releases the left payload"),
    // The onboard estimator (crate::estimator): PX4's EKF2 names; the IMU noises are densities.
    // Defaults: the plant's default sensor set; run and sim set them from the vehicle file.
    i("EST_MODE", 0.0, 0.0, 1.0, "what the controllers fly on: 0 = the plant's true state (HIL_STATE_QUATERNION; the paper's comparisons; run and fly --spawn set 1 from the vehicle file's [sensors] estimator), 1 = the estimator (HIL_SENSOR, HIL_GPS; the true state while no HIL_SENSOR arrives)"),
    f("EKF2_GYR_NOISE", 1.87e-4, 1e-6, 1.0, "rad/s/rtHz", "gyro white noise density"),
    f("EKF2_ACC_NOISE", 1.86e-3, 1e-5, 10.0, "m/s^2/rtHz", "accelerometer white noise density"),
    f("EKF2_GYR_B_NOISE", 3.88e-5, 1e-7, 1.0, "rad/s/rts", "gyro bias random walk"),
    f("EKF2_ACC_B_NOISE", 6.0e-3, 1e-6, 1.0, "m/s^2/rts", "accelerometer bias random walk"),
    f("EKF2_GPS_P_NOISE", 0.5, 0.01, 10.0, "m", "GNSS position white noise, at least (the receiver's eph and epv when larger, unless EKF2_GPSB_SIG models the error)"),
    f("EKF2_GPSB_SIG", 0.8, 0.0, 10.0, "m", "GNSS position error that varies slowly (Gauss-Markov), 1 sigma per axis; 0 = treat the GNSS error as white"),
    f("EKF2_GPSB_TAU", 2.44, 1.0, 3600.0, "s", "correlation time of that error"),
    f("EKF2_GPS_V_NOISE", 0.05, 0.01, 5.0, "m/s", "GNSS velocity noise"),
    f("EKF2_BARO_NOISE", 0.1, 0.01, 15.0, "m", "barometric height noise"),
    f("EKF2_MAG_NOISE", 0.005, 1e-4, 1.0, "gauss", "magnetometer noise (each axis)"),
    f("EKF2_GPS_P_GATE", 5.0, 1.0, 100.0, "SD", "GNSS position innovation gate"),
    f("EKF2_GPS_V_GATE", 5.0, 1.0, 100.0, "SD", "GNSS velocity innovation gate"),
    f("EKF2_BARO_GATE", 5.0, 1.0, 100.0, "SD", "barometric height innovation gate"),
    f("EKF2_MAG_GATE", 3.0, 1.0, 100.0, "SD", "magnetometer innovation gate"),
    f("EKF2_GPS_DELAY", 150.0, 0.0, 300.0, "ms", "GNSS measurement delay (the receiver's latency)"),
    f("EKF2_BARO_DELAY", 0.0, 0.0, 300.0, "ms", "barometer measurement delay"),
    f("EKF2_MAG_DELAY", 0.0, 0.0, 300.0, "ms", "magnetometer measurement delay"),
    i("EKF2_DECL_TYPE", 1.0, 0.0, 1.0, "1: the earth field at the origin from the geomagnetic model (IGRF degree 6; as PX4's bit 0 looks up the WMM); 0: EKF2_MAG_DECL, EKF2_MAG_INCL, EKF2_MAG_STR"),
    f("EKF2_MAG_DECL", 4.5, -180.0, 180.0, "deg", "magnetic declination (east positive)"),
    f("EKF2_MAG_INCL", 62.9, -90.0, 90.0, "deg", "magnetic inclination (down positive; PX4 takes it from its field tables)"),
    f("EKF2_MAG_STR", 0.476, 0.1, 1.0, "gauss", "earth field strength (PX4 takes it from its field tables)"),
    i("EKF2_GPS_CTRL", 5.0, 0.0, 7.0, "GNSS fusion: bit 0 horizontal position, bit 1 altitude, bit 2 velocity (baro is the height reference)"),
    f("EKF2_TAU_VEL", 0.25, 0.1, 1.0, "s", "output predictor: attitude and velocity tracking time constant"),
    f("EKF2_TAU_POS", 0.25, 0.1, 1.0, "s", "output predictor: position tracking time constant"),
    i("EKF2_NOAID_TOUT", 5_000_000.0, 500_000.0, 50_000_000.0, "us without GNSS fusion after which horizontal position and velocity are invalid"),
    i("EKF2_PREDICT_US", 10_000.0, 1_000.0, 20_000.0, "us between covariance predictions (IMU samples accumulated)"),
    // Which controller flies.
    i("CTL_TYPE", 0.0, 0.0, 1.0, "flight controller: 0 = cascade (PX4 shape), 1 = paper (eqs. 21-22)"),
    // The paper's cascade (eqs. 21-22) and the choices the paper leaves open.
    f("PAP_POS_P", 25.0, 0.0, 1e5, "N/m", "paper translational PID: Kp,t (force per metre of position error)"),
    f("PAP_POS_I", 8.0, 0.0, 1e5, "N/(m s)", "paper translational PID: Ki,t"),
    f("PAP_POS_D", 110.0, 0.0, 1e5, "N s/m", "paper translational PID: Kd,t"),
    f("PAP_POS_I_LIM", 200.0, 0.0, 1e5, "N", "paper translational PID: limit of the integral term"),
    f("PAP_ATT_P", 2.0, 0.0, 1e4, "1/s^2", "paper attitude PID: Kp,r (angular acceleration per radian)"),
    f("PAP_ATT_I", 0.1, 0.0, 1e4, "1/s^3", "paper attitude PID: Ki,r"),
    f("PAP_ATT_D", 5.0, 0.0, 1e4, "1/s", "paper attitude PID: Kd,r"),
    f("PAP_ATT_I_LIM", 2.0, 0.0, 1e4, "rad/s^2", "paper attitude PID: limit of the integral term"),
    i("PAP_D_ON_MEAS", 0.0, 0.0, 1.0, "paper attitude derivative: 0 = on the error (filtered), 1 = on the measured Euler rates"),
    f("PAP_D_FILT", 100.0, 0.0, 1e4, "rad/s", "paper attitude derivative filter N (Simulink's default 100); 0 = unfiltered"),
    i("PAP_TAU_SCALE", 1.0, 0.0, 1.0, "paper attitude output: 1 = angular acceleration times nominal inertia, 0 = torque in N m"),
    f("PAP_TILT_MAX", 35.0, 1.0, 80.0, "deg", "paper: largest tilt the translational loop may ask for"),
    // The production cascade (PX4's shape and names).
    f("MPC_XY_P", 1.0, 0.0, 100.0, "1/s", "horizontal position gain"),
    f("MPC_Z_P", 1.0, 0.0, 100.0, "1/s", "vertical position gain"),
    f("MPC_XY_VEL_P", 2.0, 0.0, 100.0, "1/s", "horizontal velocity gain (acceleration per m/s)"),
    f("MPC_XY_VEL_I", 0.4, 0.0, 100.0, "1/s^2", "horizontal velocity integral gain"),
    f("MPC_XY_VEL_D", 0.0, 0.0, 10.0, "s", "horizontal velocity derivative gain (on the measured acceleration)"),
    f("MPC_Z_VEL_P", 4.0, 0.0, 100.0, "1/s", "vertical velocity gain"),
    f("MPC_Z_VEL_I", 2.0, 0.0, 100.0, "1/s^2", "vertical velocity integral gain"),
    f("MPC_Z_VEL_D", 0.0, 0.0, 10.0, "s", "vertical velocity derivative gain (on the measured acceleration)"),
    f("MPC_VEL_I_LIM", 3.0, 0.0, 50.0, "m/s^2", "limit of the velocity integral (acceleration)"),
    f("MPC_XY_VEL_MAX", 5.0, 0.1, 50.0, "m/s", "largest horizontal velocity setpoint"),
    f("MPC_Z_VEL_MAX_UP", 3.0, 0.1, 50.0, "m/s", "largest climb rate setpoint"),
    f("MPC_Z_VEL_MAX_DN", 1.5, 0.1, 50.0, "m/s", "largest descent rate setpoint"),
    f("MPC_ACC_HOR_MAX", 3.0, 0.1, 50.0, "m/s^2", "largest horizontal acceleration setpoint"),
    f("MPC_ACC_UP_MAX", 4.0, 0.1, 50.0, "m/s^2", "largest upward acceleration setpoint"),
    f("MPC_ACC_DOWN_MAX", 3.0, 0.1, 9.0, "m/s^2", "largest downward acceleration setpoint"),
    f("MPC_TILTMAX_AIR", 35.0, 1.0, 80.0, "deg", "largest tilt"),
    i("MPC_USE_HTE", 1.0, 0.0, 1.0, "hover thrust estimation: 1 = on (absorbs mass changes), 0 = off"),
    f("MPC_HTE_TAU", 0.5, 0.01, 100.0, "s", "hover thrust estimator time constant"),
    f("MC_ROLL_P", 4.0, 0.0, 100.0, "1/s", "roll attitude gain (rate per radian)"),
    f("MC_PITCH_P", 4.0, 0.0, 100.0, "1/s", "pitch attitude gain"),
    f("MC_YAW_P", 2.0, 0.0, 100.0, "1/s", "yaw attitude gain"),
    f("MC_ROLLRATE_P", 10.0, 0.0, 1000.0, "1/s", "roll rate gain (angular acceleration per rad/s)"),
    f("MC_ROLLRATE_I", 5.0, 0.0, 1000.0, "1/s^2", "roll rate integral gain"),
    f("MC_ROLLRATE_D", 0.0, 0.0, 100.0, "-", "roll rate derivative gain"),
    f("MC_PITCHRATE_P", 10.0, 0.0, 1000.0, "1/s", "pitch rate gain"),
    f("MC_PITCHRATE_I", 5.0, 0.0, 1000.0, "1/s^2", "pitch rate integral gain"),
    f("MC_PITCHRATE_D", 0.0, 0.0, 100.0, "-", "pitch rate derivative gain"),
    f("MC_YAWRATE_P", 4.0, 0.0, 1000.0, "1/s", "yaw rate gain"),
    f("MC_YAWRATE_I", 1.0, 0.0, 1000.0, "1/s^2", "yaw rate integral gain"),
    f("MC_YAWRATE_D", 0.0, 0.0, 100.0, "-", "yaw rate derivative gain"),
    f("MC_RATE_I_LIM", 3.0, 0.0, 100.0, "rad/s^2", "limit of the rate integrals (angular acceleration)"),
    f("MC_RP_RATE_MAX", 120.0, 1.0, 2000.0, "deg/s", "largest roll and pitch rate setpoint"),
    f("MC_Y_RATE_MAX", 60.0, 1.0, 2000.0, "deg/s", "largest yaw rate setpoint"),
    f("MC_RATE_D_FILT", 30.0, 0.0, 1e4, "rad/s", "rate derivative filter cut-off; 0 = unfiltered"),
];

/// Why a parameter cannot be read or set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("no parameter named {0:?}")]
    Unknown(String),
    #[error("{name} = {value}: must be between {min} and {max}{unit}")]
    OutOfRange {
        name: String,
        value: f64,
        min: f64,
        max: f64,
        unit: String,
    },
    #[error("{name} = {value}: must be a whole number")]
    NotInteger { name: String, value: f64 },
}

/// Current values of every parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    values: Vec<f64>,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            values: PARAMS.iter().map(|p| p.default).collect(),
        }
    }
}

impl Params {
    /// Index of a parameter by name.
    #[must_use]
    pub fn index(name: &str) -> Option<usize> {
        PARAMS.iter().position(|p| p.name == name)
    }

    /// A parameter's value.
    pub fn get(&self, name: &str) -> Result<f64, ParamError> {
        Params::index(name)
            .map(|i| self.values[i])
            .ok_or_else(|| ParamError::Unknown(name.to_string()))
    }

    /// Sets a parameter, checking its range and kind; on error nothing changes.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let i = Params::index(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        let def = &PARAMS[i];
        if !(value.is_finite() && value >= def.min && value <= def.max) {
            return Err(ParamError::OutOfRange {
                name: def.name.to_string(),
                value,
                min: def.min,
                max: def.max,
                unit: if def.unit.is_empty() {
                    String::new()
                } else {
                    format!(" {}", def.unit)
                },
            });
        }
        if def.kind == ParamKind::Int && value.fract() != 0.0 {
            return Err(ParamError::NotInteger {
                name: def.name.to_string(),
                value,
            });
        }
        self.values[i] = value;
        Ok(())
    }

    /// (definition, value) of every parameter, in table order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static ParamDef, f64)> + '_ {
        PARAMS.iter().zip(self.values.iter().copied())
    }
}

impl fmt::Display for Params {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (d, v) in self.iter() {
            writeln!(f, "{:<16} {:>12} {:<14} {}", d.name, v, d.unit, d.doc)?;
        }
        Ok(())
    }
}

/// The geofence's limits and action.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FenceParams {
    /// GF_ACTION: 0 none, 1 warning, 2 hold, 3 return, 4 terminate, 5 land.
    pub action: u8,
    /// 0: no limit.
    pub max_hor_m: f64,
    pub max_ver_m: f64,
}

/// The failure detector's limits (0 rad: that axis off).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FailureParams {
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub roll_for_us: u64,
    pub pitch_for_us: u64,
    /// CBRK_FLIGHTTERM is not 121212: a failure cuts the motors.
    pub terminate: bool,
    /// SYS_FAILURE_EN: failures may be injected.
    pub injection_enabled: bool,
}

/// The parameters the vehicle core reads while it flies, looked up once from the table and
/// again only when a parameter changes. Where one parameter limits another, the limit is
/// applied here and said in [`VehicleParams::notes`], never silently.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleParams {
    /// Weight the controllers compensate: VEH_MASS × VEH_GRAVITY.
    pub hover_thrust_n: f64,
    /// That weight as a fraction (0-1) of the rotors' largest collective thrust,
    /// 4 · ROT_K · ROT_W_MAX²: what a normalised thrust holds the nominal vehicle up with.
    pub hover_fraction: f64,
    pub rotor_speed_max_radps: f64,
    pub idle_radps: f64,
    pub disarm_land_s: f64,
    pub disarm_preflight_s: f64,
    pub offboard_loss_us: u64,
    /// Data-link loss: the timeout, and the action (0 off, 1 hold, 2 RTL, 3 land).
    pub datalink_loss_us: u64,
    pub datalink_action: u8,
    pub takeoff_alt_m: f64,
    pub rtl_return_alt_m: f64,
    /// Offboard loss: COM_OBL_RC_ACT.
    pub offboard_loss_action: u8,
    pub fence: FenceParams,
    pub battery: super::battery::BatteryParams,
    pub manual: super::manual::ManualParams,
    /// SIM_BAT_CHARGE: the pack's charge at start.
    pub battery_start: f64,
    /// COM_LOW_BAT_ACT.
    pub battery_action: u8,
    pub failure: FailureParams,
    /// Farthest first waypoint from the vehicle a mission may have, m (0: no check).
    pub mission_first_wp_max_m: f64,
    pub nav: NavLimits,
    /// Servo outputs of payload stations 1 and 2 (DO_GRIPPER instances 1 and 2).
    pub payload_outputs: [u8; 2],
    /// What was limited by another parameter, one sentence each.
    pub notes: Vec<String>,
}

/// `name`, at least `limit` (said in `notes` when it is limited).
fn at_least(
    p: &Params,
    name: &str,
    limit: &str,
    notes: &mut Vec<String>,
) -> Result<f64, ParamError> {
    let (v, min) = (p.get(name)?, p.get(limit)?);
    if v < min {
        notes.push(format!("{name} {v} raised to {limit} {min}"));
    }
    Ok(v.max(min))
}

impl VehicleParams {
    /// From the table (every name is in it: an error here is a bug in the table).
    pub fn from_params(p: &Params) -> Result<VehicleParams, ParamError> {
        let mut notes = Vec::new();
        let mut at_most = |name: &str, limit: &str| -> Result<f64, ParamError> {
            let (v, max) = (p.get(name)?, p.get(limit)?);
            if v > max {
                notes.push(format!("{name} {v} limited to {limit} {max}"));
            }
            Ok(v.min(max))
        };
        let nav = NavLimits {
            cruise_mps: p.get("MPC_XY_CRUISE")?,
            up_mps: at_most("MPC_Z_V_AUTO_UP", "MPC_Z_VEL_MAX_UP")?,
            down_mps: at_most("MPC_Z_V_AUTO_DN", "MPC_Z_VEL_MAX_DN")?,
            land_mps: p.get("MPC_LAND_SPEED")?,
            accept_m: p.get("NAV_ACC_RAD")?,
            loiter_mps: p.get("NAV_LOITER_SPD")?,
            follow: super::navigator::follow::FollowParams {
                height_m: p.get("FLW_TGT_HT")?,
                distance_m: p.get("FLW_TGT_DST")?,
                angle_rad: p.get("FLW_TGT_FA")?.to_radians(),
                above_target: p.get("FLW_TGT_ALT_M")? == 2.0,
                max_tangential_mps: p.get("FLW_TGT_MAX_VEL")?,
                responsiveness: p.get("FLW_TGT_RS")?,
            },
        };
        let crit = at_most("BAT_CRIT_THR", "BAT_LOW_THR")?;
        let emergency = p.get("BAT_EMERGEN_THR")?;
        if emergency > crit {
            notes.push(format!(
                "BAT_EMERGEN_THR {emergency} limited to BAT_CRIT_THR {crit}"
            ));
        }
        let battery = super::battery::BatteryParams {
            cells: p.get("BAT1_N_CELLS")? as u8,
            v_empty: p.get("BAT1_V_EMPTY")?,
            v_charged: at_least(p, "BAT1_V_CHARGED", "BAT1_V_EMPTY", &mut notes)?,
            capacity_mah: p.get("BAT1_CAPACITY")?,
            hover_w: p.get("SIM_BAT_HOVER_W")?,
            low: p.get("BAT_LOW_THR")?,
            critical: crit,
            emergency: emergency.min(crit),
        };
        let failure = FailureParams {
            roll_rad: p.get("FD_FAIL_R")?.to_radians(),
            pitch_rad: p.get("FD_FAIL_P")?.to_radians(),
            roll_for_us: (p.get("FD_FAIL_R_TTRI")? * 1e6) as u64,
            pitch_for_us: (p.get("FD_FAIL_P_TTRI")? * 1e6) as u64,
            terminate: p.get("CBRK_FLIGHTTERM")? != 121_212.0,
            injection_enabled: p.get("SYS_FAILURE_EN")? == 1.0,
        };
        // Integer parameters are whole numbers in range (Params::set checks): 1-16.
        let output = |name: &str| p.get(name).map(|v| v as u8);
        let hover_thrust_n = p.get("VEH_MASS")? * p.get("VEH_GRAVITY")?;
        let max_thrust_n = 4.0 * p.get("ROT_K")? * p.get("ROT_W_MAX")?.powi(2);
        let hover_fraction = (hover_thrust_n / max_thrust_n).clamp(0.0, 1.0);
        Ok(VehicleParams {
            hover_thrust_n,
            hover_fraction,
            rotor_speed_max_radps: p.get("ROT_W_MAX")?,
            idle_radps: p.get("ROT_W_IDLE")?,
            disarm_land_s: p.get("COM_DISARM_LAND")?,
            disarm_preflight_s: p.get("COM_DISARM_PRFLT")?,
            offboard_loss_us: (p.get("COM_OF_LOSS_T")? * 1e6) as u64,
            datalink_loss_us: (p.get("COM_DL_LOSS_T")? * 1e6) as u64,
            datalink_action: p.get("NAV_DLL_ACT")? as u8,
            takeoff_alt_m: p.get("MIS_TAKEOFF_ALT")?,
            rtl_return_alt_m: p.get("RTL_RETURN_ALT")?,
            mission_first_wp_max_m: p.get("MIS_DIST_1WP")?,
            offboard_loss_action: p.get("COM_OBL_RC_ACT")? as u8,
            fence: FenceParams {
                action: p.get("GF_ACTION")? as u8,
                max_hor_m: p.get("GF_MAX_HOR_DIST")?,
                max_ver_m: p.get("GF_MAX_VER_DIST")?,
            },
            battery,
            manual: super::manual::ManualParams::from_params(p, hover_fraction)?,
            battery_start: p.get("SIM_BAT_CHARGE")?,
            battery_action: p.get("COM_LOW_BAT_ACT")? as u8,
            failure,
            nav,
            payload_outputs: [output("PLD_RIGHT_OUT")?, output("PLD_LEFT_OUT")?],
            notes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_well_formed() {
        let mut names = std::collections::BTreeSet::new();
        for p in PARAMS {
            assert!(p.name.len() <= 16, "{} is longer than 16", p.name);
            assert!(names.insert(p.name), "{} twice", p.name);
            assert!(
                p.min <= p.default && p.default <= p.max,
                "{} default out of range",
                p.name
            );
            assert!(!p.doc.is_empty());
            if p.kind == ParamKind::Int {
                assert_eq!(p.default.fract(), 0.0);
            }
        }
    }

    #[test]
    fn set_checks_range_and_kind() {
        let mut p = Params::default();
        assert_eq!(p.get("PAP_POS_P"), Ok(25.0));
        p.set("PAP_POS_P", 30.0).expect("in range");
        assert_eq!(p.get("PAP_POS_P"), Ok(30.0));
        assert!(matches!(
            p.set("PAP_POS_P", -1.0),
            Err(ParamError::OutOfRange { .. })
        ));
        assert!(matches!(
            p.set("PAP_POS_P", f64::NAN),
            Err(ParamError::OutOfRange { .. })
        ));
        assert!(matches!(
            p.set("CTL_TYPE", 0.5),
            Err(ParamError::NotInteger { .. })
        ));
        assert!(matches!(p.set("NOPE", 1.0), Err(ParamError::Unknown(_))));
        assert_eq!(p.get("PAP_POS_P"), Ok(30.0));
    }

    #[test]
    fn typed_parameters_say_what_limits_them() {
        let mut p = Params::default();
        let v = VehicleParams::from_params(&p).expect("defaults");
        assert!(v.notes.is_empty(), "{:?}", v.notes);
        assert_eq!((v.nav.up_mps, v.nav.down_mps), (2.0, 1.5));
        assert!((v.hover_thrust_n - 36.47 * 9.81).abs() < 1e-12);
        p.set("MPC_Z_V_AUTO_UP", 5.0).expect("in range");
        let v = VehicleParams::from_params(&p).expect("valid");
        assert_eq!(v.nav.up_mps, 3.0);
        assert_eq!(
            v.notes,
            vec!["MPC_Z_V_AUTO_UP 5 limited to MPC_Z_VEL_MAX_UP 3".to_string()]
        );
    }
}
