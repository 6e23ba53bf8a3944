//! HIL messages ↔ the core's types, and the telemetry messages built from the core's state.
//! The only place where f64 SI values become MAVLink's f32 and integer units.

use mavlink::dialects::common::*;
use nalgebra::{UnitQuaternion, Vector3};
use sitl::geo::Geo;

use crate::autopilot::{Autopilot, Mode, Outputs};
use crate::control::VehicleState;
use crate::navigator::{MissionState as NavMission, Task};

/// `HIL_STATE_QUATERNION` → the core's state, positions local to `origin`.
#[must_use]
pub fn decode_hil_state(m: &HIL_STATE_QUATERNION_DATA, origin: &Geo) -> VehicleState {
    let q = m.attitude_quaternion.map(f64::from);
    let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let attitude = if norm.is_finite() && norm > 0.5 {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
    } else {
        UnitQuaternion::identity()
    };
    let finite = |v: f32| if v.is_finite() { f64::from(v) } else { 0.0 };
    let g = 9.80665e-3;
    VehicleState {
        time_us: m.time_usec,
        pos_ned_m: origin.ned_to(&Geo::from_int(m.lat, m.lon, m.alt)),
        vel_ned_mps: Vector3::new(f64::from(m.vx), f64::from(m.vy), f64::from(m.vz)) * 0.01,
        attitude,
        rate_frd_rps: Vector3::new(
            finite(m.rollspeed),
            finite(m.pitchspeed),
            finite(m.yawspeed),
        ),
        specific_force_frd_mps2: Vector3::new(
            f64::from(m.xacc),
            f64::from(m.yacc),
            f64::from(m.zacc),
        ) * g,
        landed: false,
    }
}

/// The core's outputs → `HIL_ACTUATOR_CONTROLS` answering the state of `time_usec` (see
/// `sitl::hil` for the encoding).
#[must_use]
pub fn encode_outputs(
    out: &Outputs,
    speed_max_radps: f64,
    time_usec: u64,
    armed: bool,
) -> HIL_ACTUATOR_CONTROLS_DATA {
    let mut controls = [f32::NAN; 16];
    for (c, w) in controls.iter_mut().zip(out.rotor_speed_radps) {
        *c = (w / speed_max_radps).clamp(0.0, 1.0) as f32;
    }
    for (i, pwm) in out.servo_pwm_us.iter().enumerate().skip(4) {
        if let Some(p) = pwm {
            controls[i] = ((f64::from(*p) - 1500.0) / 500.0).clamp(-1.0, 1.0) as f32;
        }
    }
    HIL_ACTUATOR_CONTROLS_DATA {
        time_usec,
        flags: HilActuatorControlsFlags::empty(),
        controls,
        mode: if armed {
            MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        } else {
            MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        },
    }
}

fn ms(ap: &Autopilot) -> u32 {
    (ap.time_us / 1000) as u32
}

fn geo_now(ap: &Autopilot) -> Geo {
    let origin = ap.origin.unwrap_or(sitl::geo::DEFAULT_HOME);
    ap.state.map_or(origin, |s| origin.offset(&s.pos_ned_m))
}

/// HEARTBEAT (PX4 flavour).
#[must_use]
pub fn heartbeat(ap: &Autopilot, vtol_type: bool) -> MavMessage {
    // PX4 also sets the generic flags, and pymavlink (interpret_px4_mode) names a mode only
    // when they are there: AUTO|GUIDED|STABILIZE for the auto modes and offboard,
    // MANUAL_INPUT|GUIDED|STABILIZE for position control.
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
    base |= if ap.mode == Mode::Position {
        MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    } else {
        MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
    };
    if ap.armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    let status = if ap.crashed {
        MavState::MAV_STATE_EMERGENCY
    } else if ap.armed {
        MavState::MAV_STATE_ACTIVE
    } else {
        MavState::MAV_STATE_STANDBY
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: ap.mode.custom_mode(),
        mavtype: if vtol_type {
            MavType::MAV_TYPE_VTOL_FIXEDROTOR
        } else {
            MavType::MAV_TYPE_QUADROTOR
        },
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: base,
        system_status: status,
        mavlink_version: 3,
    })
}

/// SYS_STATUS: sensors present and healthy, the pre-arm bit while arming is possible.
#[must_use]
pub fn sys_status(ap: &Autopilot) -> MavMessage {
    let present = MavSysStatusSensor::from_bits_truncate(0x2F);
    let mut health = 0x2F | 0x10_0000;
    if !ap.crashed && ap.state.is_some() {
        health |= 0x1000_0000;
    }
    if ap.crashed {
        health = 0;
    }
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: present,
        onboard_control_sensors_health: MavSysStatusSensor::from_bits_truncate(health),
        load: 100,
        voltage_battery: 16_800,
        current_battery: -1,
        drop_rate_comm: 0,
        errors_comm: 0,
        errors_count1: 0,
        errors_count2: 0,
        errors_count3: 0,
        errors_count4: 0,
        battery_remaining: 100,
        onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
    })
}

#[must_use]
pub fn attitude(ap: &Autopilot) -> MavMessage {
    let (r, p, y) = ap.attitude().euler_angles();
    let w = ap.state.map_or(Vector3::zeros(), |s| s.rate_frd_rps);
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: ms(ap),
        roll: r as f32,
        pitch: p as f32,
        yaw: y as f32,
        rollspeed: w.x as f32,
        pitchspeed: w.y as f32,
        yawspeed: w.z as f32,
    })
}

#[must_use]
pub fn attitude_quaternion(ap: &Autopilot) -> MavMessage {
    let q = ap.attitude();
    let w = ap.state.map_or(Vector3::zeros(), |s| s.rate_frd_rps);
    MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
        time_boot_ms: ms(ap),
        q1: q.w as f32,
        q2: q.i as f32,
        q3: q.j as f32,
        q4: q.k as f32,
        rollspeed: w.x as f32,
        pitchspeed: w.y as f32,
        yawspeed: w.z as f32,
        repr_offset_q: [0.0; 4],
    })
}

fn cm(v: f64) -> i16 {
    (v * 100.0).round().clamp(-32767.0, 32767.0) as i16
}

#[must_use]
pub fn global_position_int(ap: &Autopilot) -> MavMessage {
    let g = geo_now(ap);
    let (lat, lon, alt) = g.to_int();
    let s = ap.state;
    let v = s.map_or(Vector3::zeros(), |s| s.vel_ned_mps);
    let rel = s.map_or(0.0, |s| -s.pos_ned_m.z);
    let yaw = ap
        .attitude()
        .euler_angles()
        .2
        .to_degrees()
        .rem_euclid(360.0);
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: ms(ap),
        lat,
        lon,
        alt,
        relative_alt: (rel * 1000.0).round() as i32,
        vx: cm(v.x),
        vy: cm(v.y),
        vz: cm(v.z),
        hdg: (yaw * 100.0).round() as u16 % 36000,
    })
}

#[must_use]
pub fn local_position_ned(ap: &Autopilot) -> MavMessage {
    let s = ap.state;
    let p = s.map_or(Vector3::zeros(), |s| s.pos_ned_m);
    let v = s.map_or(Vector3::zeros(), |s| s.vel_ned_mps);
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: ms(ap),
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        vx: v.x as f32,
        vy: v.y as f32,
        vz: v.z as f32,
    })
}

#[must_use]
pub fn gps_raw_int(ap: &Autopilot) -> MavMessage {
    let (lat, lon, alt) = geo_now(ap).to_int();
    let v = ap.state.map_or(Vector3::zeros(), |s| s.vel_ned_mps);
    let cog = v.y.atan2(v.x).to_degrees().rem_euclid(360.0);
    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: ap.time_us,
        lat,
        lon,
        alt,
        eph: 80,
        epv: 100,
        vel: (v.xy().norm() * 100.0).round().min(65534.0) as u16,
        cog: (cog * 100.0).round() as u16 % 36000,
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
        satellites_visible: 12,
        alt_ellipsoid: alt,
        h_acc: 500,
        v_acc: 800,
        vel_acc: 200,
        hdg_acc: 0,
        yaw: 0,
    })
}

#[must_use]
pub fn extended_sys_state(ap: &Autopilot) -> MavMessage {
    let landed = if ap.landed && !(ap.armed && matches!(ap.nav.task, Task::Takeoff { .. })) {
        MavLandedState::MAV_LANDED_STATE_ON_GROUND
    } else if matches!(ap.nav.task, Task::Takeoff { .. }) {
        MavLandedState::MAV_LANDED_STATE_TAKEOFF
    } else if matches!(ap.mode, Mode::Land) {
        MavLandedState::MAV_LANDED_STATE_LANDING
    } else {
        MavLandedState::MAV_LANDED_STATE_IN_AIR
    };
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_MC,
        landed_state: landed,
    })
}

#[must_use]
pub fn home_position(ap: &Autopilot) -> MavMessage {
    let (lat, lon, alt) = ap.origin.unwrap_or(sitl::geo::DEFAULT_HOME).to_int();
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: lat,
        longitude: lon,
        altitude: alt,
        x: 0.0,
        y: 0.0,
        z: 0.0,
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: ap.time_us,
    })
}

#[must_use]
pub fn battery_status() -> MavMessage {
    let mut voltages = [u16::MAX; 10];
    voltages[..4].copy_from_slice(&[4200; 4]);
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: -1,
        energy_consumed: -1,
        temperature: i16::MAX,
        voltages,
        current_battery: -1,
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        battery_remaining: 100,
        time_remaining: 0,
        charge_state: MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
        voltages_ext: [0; 4],
        mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
        fault_bitmask: MavBatteryFault::empty(),
    })
}

#[must_use]
pub fn vfr_hud(ap: &Autopilot, hover_thrust_n: f64) -> MavMessage {
    let s = ap.state;
    let v = s.map_or(Vector3::zeros(), |s| s.vel_ned_mps);
    let yaw = ap
        .attitude()
        .euler_angles()
        .2
        .to_degrees()
        .rem_euclid(360.0);
    MavMessage::VFR_HUD(VFR_HUD_DATA {
        airspeed: v.norm() as f32,
        groundspeed: v.xy().norm() as f32,
        alt: geo_now(ap).alt_m as f32,
        climb: (-v.z) as f32,
        heading: yaw.round() as i16 % 360,
        throttle: (50.0 * ap.thrust_n() / hover_thrust_n.max(1.0))
            .round()
            .clamp(0.0, 100.0) as u16,
    })
}

#[must_use]
pub fn mission_current(ap: &Autopilot) -> MavMessage {
    let total = ap.nav.items.len() as u16;
    let state = match ap.mission_state() {
        NavMission::NoMission => MissionState::MISSION_STATE_NO_MISSION,
        NavMission::NotStarted => MissionState::MISSION_STATE_NOT_STARTED,
        NavMission::Active => MissionState::MISSION_STATE_ACTIVE,
        NavMission::Paused => MissionState::MISSION_STATE_PAUSED,
        NavMission::Complete => MissionState::MISSION_STATE_COMPLETE,
    };
    // MAVSDK reads "finished" as seq == total, or the COMPLETE state.
    let seq = if ap.mission_state() == NavMission::Complete {
        total
    } else {
        ap.nav.current.min(usize::from(total)) as u16
    };
    MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
        seq,
        total,
        mission_state: state,
        mission_mode: u8::from(ap.mode == Mode::Mission),
        mission_id: 0,
        fence_id: 0,
        rally_points_id: 0,
    })
}

/// SERVO_OUTPUT_RAW: rotors as 1000-2000 µs, servo outputs as commanded (0 = not driven).
#[must_use]
pub fn servo_output_raw(
    ap: &Autopilot,
    rotors_radps: &[f64; 4],
    speed_max_radps: f64,
) -> MavMessage {
    let mut pwm = [0u16; 16];
    for (i, w) in rotors_radps.iter().enumerate() {
        pwm[i] = if ap.armed {
            (1000.0 + 1000.0 * (w / speed_max_radps).clamp(0.0, 1.0)).round() as u16
        } else {
            900
        };
    }
    for (i, s) in ap.servos().iter().enumerate().skip(4) {
        pwm[i] = s.unwrap_or(0);
    }
    MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
        time_usec: (ap.time_us & 0xFFFF_FFFF) as u32,
        servo1_raw: pwm[0],
        servo2_raw: pwm[1],
        servo3_raw: pwm[2],
        servo4_raw: pwm[3],
        servo5_raw: pwm[4],
        servo6_raw: pwm[5],
        servo7_raw: pwm[6],
        servo8_raw: pwm[7],
        port: 0,
        servo9_raw: pwm[8],
        servo10_raw: pwm[9],
        servo11_raw: pwm[10],
        servo12_raw: pwm[11],
        servo13_raw: pwm[12],
        servo14_raw: pwm[13],
        servo15_raw: pwm[14],
        servo16_raw: pwm[15],
    })
}

/// AUTOPILOT_VERSION (what MAVSDK needs to upload missions and set parameters).
#[must_use]
pub fn autopilot_version() -> MavMessage {
    let caps = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT;
    let (major, minor, patch) = (0u32, 1u32, 0u32);
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: caps,
        uid: 0x5654_4f4c_5349_544c,
        flight_sw_version: (major << 24) | (minor << 16) | (patch << 8) | 255,
        middleware_sw_version: 0,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0,
        product_id: 0,
        flight_custom_version: [0; 8],
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
        uid2: [0; 18],
    })
}

/// A mission item as MISSION_ITEM_INT, addressed to (`target_system`, `target_component`).
#[must_use]
pub fn mission_item_int(
    r: &mission::items::RawItem,
    mission_type: MavMissionType,
    to: (u8, u8),
    current: bool,
) -> MavMessage {
    use num_traits::FromPrimitive;
    MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
        param1: r.params[0],
        param2: r.params[1],
        param3: r.params[2],
        param4: r.params[3],
        x: r.x,
        y: r.y,
        z: r.z,
        seq: r.seq,
        command: MavCmd::from_u16(r.command).unwrap_or(MavCmd::MAV_CMD_NAV_WAYPOINT),
        target_system: to.0,
        target_component: to.1,
        frame: MavFrame::from_u8(r.frame).unwrap_or(MavFrame::MAV_FRAME_MISSION),
        current: u8::from(current),
        autocontinue: r.autocontinue,
        mission_type,
    })
}
