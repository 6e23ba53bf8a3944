//! Telemetry: each message a ground station streams, built from one [`Snapshot`]. The only
//! place (with [`super::hil`]) where f64 SI values become MAVLink's f32 and integer units.

use mavlink::MessageData;
use mavlink::dialects::common::*;

use crate::vehicle::battery::BatteryLevel;
use crate::vehicle::{LandedState, MissionState as NavMission, Mode, Snapshot};

fn ms(ap: &Snapshot) -> u32 {
    ap.time.boot_ms()
}

fn geo_now(ap: &Snapshot) -> mission::geo::Geo {
    ap.position()
}

/// HEARTBEAT (PX4 flavour).
#[must_use]
pub fn heartbeat(ap: &Snapshot, vtol_type: bool) -> MavMessage {
    // PX4 also sets the generic flags, and pymavlink (interpret_px4_mode) names a mode only
    // when they are there: AUTO|GUIDED|STABILIZE for the auto modes and offboard,
    // MANUAL_INPUT|GUIDED|STABILIZE for position control.
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
    base |= if ap.mode.is_manual() {
        MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    } else {
        MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
    };
    if ap.armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    // As PX4: a flight termination, a crash, a failsafe in force, then armed or not.
    let status = if ap.terminated {
        MavState::MAV_STATE_FLIGHT_TERMINATION
    } else if ap.crashed {
        MavState::MAV_STATE_EMERGENCY
    } else if ap.failsafe {
        MavState::MAV_STATE_CRITICAL
    } else if ap.armed {
        MavState::MAV_STATE_ACTIVE
    } else {
        MavState::MAV_STATE_STANDBY
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: ap.mode.custom_mode(),
        mavtype: if vtol_type || ap.vtol_capable {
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

/// SYS_STATUS: sensors present and healthy, the pre-arm bit while arming is possible, the
/// geofence (present when enforced, unhealthy when breached) and the battery (unhealthy at
/// the critical level), as PX4 shows them.
#[must_use]
pub fn sys_status(ap: &Snapshot) -> MavMessage {
    const GEOFENCE: u32 = 0x10_0000;
    const BATTERY: u32 = 0x200_0000;
    const PREARM: u32 = 0x1000_0000;
    const GPS: u32 = 0x20;
    const MOTOR_OUTPUTS: u32 = 0x8000;
    const AHRS: u32 = 0x20_0000;
    let mut present = 0x2F | BATTERY | MOTOR_OUTPUTS | AHRS;
    if ap.fence_enabled {
        present |= GEOFENCE;
    }
    let mut health = 0x2F | GEOFENCE | MOTOR_OUTPUTS;
    // The estimator (AHRS) is healthy with a valid attitude and position, as PX4 reports it;
    // flying on the true state, always.
    if ap
        .estimator
        .is_none_or(|e| e.attitude_valid && e.pos_horiz_valid && e.pos_vert_valid)
    {
        health |= AHRS;
    }
    // Injected failures show as PX4 shows the broken part.
    if !ap.failures.gps_ok() || ap.estimator.is_some_and(|e| !e.pos_horiz_valid) {
        health &= !GPS;
    }
    if !ap.failures.motors_ok() {
        health &= !MOTOR_OUTPUTS;
    }
    if ap.healthy() {
        health |= PREARM;
    }
    if ap.fence_breached {
        health &= !GEOFENCE;
    }
    if ap.battery.level < BatteryLevel::Critical {
        health |= BATTERY;
    }
    if ap.crashed {
        health = 0;
    }
    let b = &ap.battery;
    let present = MavSysStatusSensor::from_bits_truncate(present);
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: present,
        onboard_control_sensors_health: MavSysStatusSensor::from_bits_truncate(health),
        load: 100,
        voltage_battery: (b.voltage_v * 1000.0).round().clamp(0.0, 65_534.0) as u16,
        current_battery: centiamps(b),
        drop_rate_comm: 0,
        errors_comm: 0,
        errors_count1: 0,
        errors_count2: 0,
        errors_count3: 0,
        errors_count4: 0,
        battery_remaining: percent(b.remaining),
        onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
    })
}

fn percent(fraction: f64) -> i8 {
    (fraction * 100.0).round().clamp(0.0, 100.0) as i8
}

/// The pack's current in MAVLink's cA.
fn centiamps(b: &crate::vehicle::battery::Battery) -> i16 {
    (b.current_a * 100.0).round().clamp(0.0, 32_767.0) as i16
}

#[must_use]
pub fn attitude(ap: &Snapshot) -> MavMessage {
    let (r, p, y) = ap.attitude().euler_angles();
    let w = ap.rate_frd_rps();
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
pub fn attitude_quaternion(ap: &Snapshot) -> MavMessage {
    let q = ap.attitude();
    let w = ap.rate_frd_rps();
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
pub fn global_position_int(ap: &Snapshot) -> MavMessage {
    let g = geo_now(ap);
    let (lat, lon, alt) = g.to_int();
    let v = ap.vel_ned_mps();
    let rel = ap.home_ned_m.z - ap.pos_ned_m().z;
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
pub fn local_position_ned(ap: &Snapshot) -> MavMessage {
    let p = ap.pos_ned_m();
    let v = ap.vel_ned_mps();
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
pub fn gps_raw_int(ap: &Snapshot) -> MavMessage {
    let gps = ap.failures.gps_ok();
    let (lat, lon, alt) = if gps { geo_now(ap).to_int() } else { (0, 0, 0) };
    let v = ap.vel_ned_mps();
    let cog = v.y.atan2(v.x).to_degrees().rem_euclid(360.0);
    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: ap.time.as_us(),
        lat,
        lon,
        alt,
        eph: 80,
        epv: 100,
        vel: (v.xy().norm() * 100.0).round().min(65534.0) as u16,
        cog: (cog * 100.0).round() as u16 % 36000,
        // An injected GPS failure: the receiver reports nothing.
        fix_type: if gps {
            GpsFixType::GPS_FIX_TYPE_3D_FIX
        } else {
            GpsFixType::GPS_FIX_TYPE_NO_GPS
        },
        satellites_visible: if gps { 12 } else { 0 },
        alt_ellipsoid: alt,
        h_acc: 500,
        v_acc: 800,
        vel_acc: 200,
        hdg_acc: 0,
        yaw: 0,
    })
}

#[must_use]
pub fn extended_sys_state(ap: &Snapshot) -> MavMessage {
    let landed = match ap.landed_state {
        LandedState::OnGround => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
        LandedState::Takeoff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
        LandedState::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
        LandedState::InAir => MavLandedState::MAV_LANDED_STATE_IN_AIR,
    };
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: match ap.vtol_state {
            1 => MavVtolState::MAV_VTOL_STATE_TRANSITION_TO_FW,
            2 => MavVtolState::MAV_VTOL_STATE_TRANSITION_TO_MC,
            4 => MavVtolState::MAV_VTOL_STATE_FW,
            _ if ap.vtol_capable => MavVtolState::MAV_VTOL_STATE_MC,
            _ => MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        },
        landed_state: landed,
    })
}

#[must_use]
pub fn home_position(ap: &Snapshot) -> MavMessage {
    let (lat, lon, alt) = ap.home_position().to_int();
    let h = ap.home_ned_m;
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: lat,
        longitude: lon,
        altitude: alt,
        x: h.x as f32,
        y: h.y as f32,
        z: h.z as f32,
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: ap.time.as_us(),
    })
}

/// BATTERY_STATUS of the simulated pack: cell voltages (cells 11-14 in the extension),
/// current, consumption and the charge state of its level.
#[must_use]
pub fn battery_status(ap: &Snapshot) -> MavMessage {
    let b = &ap.battery;
    let cells = usize::from(b.cells).clamp(1, 14);
    let cell_mv = (b.voltage_v / cells as f64 * 1000.0)
        .round()
        .clamp(0.0, 65_534.0) as u16;
    let mut voltages = [u16::MAX; 10];
    let mut voltages_ext = [0u16; 4];
    for v in voltages.iter_mut().take(cells) {
        *v = cell_mv;
    }
    for v in voltages_ext.iter_mut().take(cells.saturating_sub(10)) {
        *v = cell_mv;
    }
    use MavBatteryChargeState as C;
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: b.consumed_mah.round().clamp(0.0, f64::from(i32::MAX)) as i32,
        energy_consumed: (b.consumed_j / 100.0)
            .round()
            .clamp(0.0, f64::from(i32::MAX)) as i32,
        temperature: i16::MAX,
        voltages,
        current_battery: centiamps(b),
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        battery_remaining: percent(b.remaining),
        time_remaining: 0,
        charge_state: match b.level {
            BatteryLevel::Ok => C::MAV_BATTERY_CHARGE_STATE_OK,
            BatteryLevel::Low => C::MAV_BATTERY_CHARGE_STATE_LOW,
            BatteryLevel::Critical => C::MAV_BATTERY_CHARGE_STATE_CRITICAL,
            BatteryLevel::Emergency => C::MAV_BATTERY_CHARGE_STATE_EMERGENCY,
        },
        voltages_ext,
        mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
        fault_bitmask: MavBatteryFault::empty(),
    })
}

#[must_use]
pub fn vfr_hud(ap: &Snapshot) -> MavMessage {
    let v = ap.vel_ned_mps();
    let yaw = ap
        .attitude()
        .euler_angles()
        .2
        .to_degrees()
        .rem_euclid(360.0);
    MavMessage::VFR_HUD(VFR_HUD_DATA {
        // PX4's: the validated airspeed, NaN once the validator has dropped the pitot.
        airspeed: if ap.airspeed_failed {
            f32::NAN
        } else {
            ap.state
                .and_then(|s| s.airspeed_mps)
                .unwrap_or_else(|| v.norm()) as f32
        },
        groundspeed: v.xy().norm() as f32,
        alt: geo_now(ap).alt_m as f32,
        climb: (-v.z) as f32,
        heading: yaw.round() as i16 % 360,
        throttle: (50.0 * ap.thrust_n / ap.hover_thrust_n.max(1.0))
            .round()
            .clamp(0.0, 100.0) as u16,
    })
}

#[must_use]
pub fn mission_current(ap: &Snapshot) -> MavMessage {
    let total = ap.mission_total as u16;
    let state = match ap.mission_state {
        NavMission::NoMission => MissionState::MISSION_STATE_NO_MISSION,
        NavMission::NotStarted => MissionState::MISSION_STATE_NOT_STARTED,
        NavMission::Active => MissionState::MISSION_STATE_ACTIVE,
        NavMission::Paused => MissionState::MISSION_STATE_PAUSED,
        NavMission::Complete => MissionState::MISSION_STATE_COMPLETE,
    };
    // MAVSDK reads "finished" as seq == total, or the COMPLETE state.
    let seq = if ap.mission_state == NavMission::Complete {
        total
    } else {
        ap.mission_current.min(usize::from(total)) as u16
    };
    MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
        seq,
        total,
        mission_state: state,
        mission_mode: u8::from(ap.mode == Mode::Mission),
        mission_id: ap.plan_id,
        fence_id: 0,
        rally_points_id: 0,
    })
}

/// SERVO_OUTPUT_RAW: rotors as 1000-2000 µs, servo outputs as commanded (0 = not driven).
#[must_use]
pub fn servo_output_raw(ap: &Snapshot) -> MavMessage {
    let (rotors_radps, speed_max_radps) = (ap.rotor_speed_radps, ap.rotor_speed_max_radps);
    let mut pwm = [0u16; 16];
    for (i, w) in rotors_radps.iter().enumerate() {
        pwm[i] = if ap.armed {
            (1000.0 + 1000.0 * (w / speed_max_radps).clamp(0.0, 1.0)).round() as u16
        } else {
            900
        };
    }
    for (i, s) in ap.servo_pwm_us.iter().enumerate().skip(4) {
        pwm[i] = s.unwrap_or(0);
    }
    MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
        time_usec: (ap.time.as_us() & 0xFFFF_FFFF) as u32,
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
/// One telemetry stream's message and its default rate.
const STREAMS: &[(u32, f64)] = &[
    (HEARTBEAT_DATA::ID, 1.0),
    (SYS_STATUS_DATA::ID, 2.0),
    (ATTITUDE_DATA::ID, 20.0),
    (ATTITUDE_QUATERNION_DATA::ID, 20.0),
    (GLOBAL_POSITION_INT_DATA::ID, 10.0),
    (LOCAL_POSITION_NED_DATA::ID, 10.0),
    (GPS_RAW_INT_DATA::ID, 5.0),
    (EXTENDED_SYS_STATE_DATA::ID, 1.0),
    (HOME_POSITION_DATA::ID, 0.5),
    (BATTERY_STATUS_DATA::ID, 1.0),
    (VFR_HUD_DATA::ID, 4.0),
    (MISSION_CURRENT_DATA::ID, 1.0),
    (SERVO_OUTPUT_RAW_DATA::ID, 4.0),
    (ESTIMATOR_STATUS_DATA::ID, 1.0),
    // Only while orbiting.
    (ORBIT_EXECUTION_STATUS_DATA::ID, 2.0),
];

/// The streams every endpoint starts with (MAVLINK.md's table): (message id, rate in Hz).
#[must_use]
pub fn default_streams() -> &'static [(u32, f64)] {
    STREAMS
}

/// Builds message `id` from the snapshot, if it is one we can send. `vtol_type`: report
/// MAV_TYPE_VTOL_FIXEDROTOR.
#[must_use]
pub fn build(id: u32, ap: &Snapshot, vtol_type: bool) -> Option<MavMessage> {
    Some(match id {
        HEARTBEAT_DATA::ID => heartbeat(ap, vtol_type),
        SYS_STATUS_DATA::ID => sys_status(ap),
        ATTITUDE_DATA::ID => attitude(ap),
        ATTITUDE_QUATERNION_DATA::ID => attitude_quaternion(ap),
        GLOBAL_POSITION_INT_DATA::ID => global_position_int(ap),
        LOCAL_POSITION_NED_DATA::ID => local_position_ned(ap),
        GPS_RAW_INT_DATA::ID => gps_raw_int(ap),
        EXTENDED_SYS_STATE_DATA::ID => extended_sys_state(ap),
        HOME_POSITION_DATA::ID => home_position(ap),
        BATTERY_STATUS_DATA::ID => battery_status(ap),
        VFR_HUD_DATA::ID => vfr_hud(ap),
        MISSION_CURRENT_DATA::ID => mission_current(ap),
        SERVO_OUTPUT_RAW_DATA::ID => servo_output_raw(ap),
        AUTOPILOT_VERSION_DATA::ID => super::version::autopilot_version(),
        ORBIT_EXECUTION_STATUS_DATA::ID => super::on_request::orbit_execution_status(ap)?,
        _ => return super::on_request::build(id, ap),
    })
}

/// Whether [`build`] can make message `id` (REQUEST_MESSAGE, SET_MESSAGE_INTERVAL).
#[must_use]
pub fn can_build(id: u32) -> bool {
    STREAMS.iter().any(|(s, _)| *s == id)
        || id == AUTOPILOT_VERSION_DATA::ID
        || super::on_request::BUILDERS.iter().any(|(i, _)| *i == id)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::vehicle::Vehicle;

    fn snapshot() -> Snapshot {
        Vehicle::new(Params::default())
            .expect("defaults")
            .snapshot()
    }

    #[test]
    fn every_stream_builds_from_a_fresh_snapshot() {
        let mut s = snapshot();
        for (id, _) in default_streams() {
            if *id == ORBIT_EXECUTION_STATUS_DATA::ID {
                // Only while orbiting.
                assert!(build(*id, &s, false).is_none());
                s.orbit = Some((nalgebra::Vector3::new(10.0, 0.0, -5.0), -20.0));
            }
            let m = build(*id, &s, false).expect("streamable");
            assert_eq!(mavlink::Message::message_id(&m), *id);
        }
        assert!(build(AUTOPILOT_VERSION_DATA::ID, &s, false).is_some());
        for (id, _) in crate::link::on_request::BUILDERS {
            let m = build(*id, &s, false).expect("on request");
            assert!(can_build(*id) && mavlink::Message::message_id(&m) == *id);
        }
        assert!(build(9999, &s, false).is_none() && !can_build(9999));
    }

    #[test]
    fn heartbeat_says_px4_mode_and_arming() {
        let mut s = snapshot();
        s.mode = Mode::Mission;
        s.armed = true;
        let MavMessage::HEARTBEAT(h) = heartbeat(&s, true) else {
            panic!()
        };
        assert_eq!(h.custom_mode, Mode::Mission.custom_mode());
        assert_eq!(h.mavtype, MavType::MAV_TYPE_VTOL_FIXEDROTOR);
        assert!(h.base_mode.contains(
            MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
        ));
        s.crashed = true;
        let MavMessage::HEARTBEAT(h) = heartbeat(&s, false) else {
            panic!()
        };
        assert_eq!(h.system_status, MavState::MAV_STATE_EMERGENCY);
    }

    #[test]
    fn mission_current_says_finished_as_seq_equals_total() {
        let mut s = snapshot();
        s.mission_total = 4;
        s.mission_current = 2;
        s.mission_state = NavMission::Active;
        let MavMessage::MISSION_CURRENT(m) = mission_current(&s) else {
            panic!()
        };
        assert_eq!((m.seq, m.total), (2, 4));
        s.mission_state = NavMission::Complete;
        let MavMessage::MISSION_CURRENT(m) = mission_current(&s) else {
            panic!()
        };
        assert_eq!(m.seq, 4);
        assert_eq!(m.mission_state, MissionState::MISSION_STATE_COMPLETE);
    }

    #[test]
    fn servo_outputs_show_rotors_and_release_servos() {
        let mut s = snapshot();
        s.armed = true;
        // Half the rotors' largest speed: PWM half way.
        s.rotor_speed_radps = [s.rotor_speed_max_radps / 2.0; 4];
        s.servo_pwm_us[8] = Some(1900);
        let MavMessage::SERVO_OUTPUT_RAW(m) = servo_output_raw(&s) else {
            panic!()
        };
        assert_eq!((m.servo1_raw, m.servo9_raw, m.servo10_raw), (1500, 1900, 0));
    }
}
