//! The messages a client may ask for (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE) that are not in
//! the default streams: the IMU (HIGHRES_IMU, SCALED_IMU), ODOMETRY, SYSTEM_TIME,
//! ESTIMATOR_STATUS and ALTITUDE, as PX4 fills them, and the plant's ground truth as
//! HIL_STATE_QUATERNION.
//!
//! They describe the state the vehicle flies on: the onboard estimator's (bias-corrected
//! rates and specific force, its position and velocity) by default, the plant's truth with
//! EST_MODE 0. The magnetometer reads a fixed earth field (Zurich's, PX4 SITL's default home)
//! turned into the body axes, the barometer the ISA standard atmosphere at the vehicle's
//! altitude. ESTIMATOR_STATUS carries the estimator's flags, test ratios and accuracies (on
//! the truth: every solution good, ratios zero).

use mavlink::dialects::common::*;
use nalgebra::Vector3;

use crate::vehicle::Snapshot;

/// The earth's magnetic field at PX4 SITL's default home (Zurich), NED, gauss: 0.48 G total,
/// inclination 63°, declination 3° east (World Magnetic Model, rounded).
pub const EARTH_FIELD_NED_GAUSS: [f64; 3] = [0.2176, 0.0114, 0.4277];

/// Unix time of boot in SYSTEM_TIME: the tlogs' epoch, so a flight's messages are the same
/// every run.
pub use crate::time::BOOT_UNIX_US;

/// ISA static pressure at `alt_amsl_m`, Pa (troposphere).
#[must_use]
pub fn isa_pressure_pa(alt_amsl_m: f64) -> f64 {
    101_325.0 * (1.0 - 2.255_77e-5 * alt_amsl_m).powf(5.255_88)
}

/// ISA temperature at `alt_amsl_m`, °C.
#[must_use]
pub fn isa_temperature_c(alt_amsl_m: f64) -> f64 {
    15.0 - 0.0065 * alt_amsl_m
}

fn specific_force_frd(ap: &Snapshot) -> Vector3<f64> {
    // On the ground before the first state: at rest, 1 g up.
    ap.state
        .map_or(Vector3::new(0.0, 0.0, -9.81), |s| s.specific_force_frd_mps2)
}

fn field_frd_gauss(ap: &Snapshot) -> Vector3<f64> {
    let [n, e, d] = EARTH_FIELD_NED_GAUSS;
    ap.attitude()
        .inverse_transform_vector(&Vector3::new(n, e, d))
}

fn amsl_m(ap: &Snapshot) -> f64 {
    ap.position().alt_m
}

/// HIGHRES_IMU: SI units, every field updated.
#[must_use]
pub fn highres_imu(ap: &Snapshot) -> MavMessage {
    let a = specific_force_frd(ap);
    let w = ap.rate_frd_rps();
    let m = field_frd_gauss(ap);
    let alt = amsl_m(ap);
    MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
        time_usec: ap.time.as_us(),
        xacc: a.x as f32,
        yacc: a.y as f32,
        zacc: a.z as f32,
        xgyro: w.x as f32,
        ygyro: w.y as f32,
        zgyro: w.z as f32,
        xmag: m.x as f32,
        ymag: m.y as f32,
        zmag: m.z as f32,
        abs_pressure: (isa_pressure_pa(alt) / 100.0) as f32,
        diff_pressure: 0.0,
        pressure_alt: alt as f32,
        temperature: isa_temperature_c(alt) as f32,
        fields_updated: HighresImuUpdatedFlags::all(),
        id: 0,
    })
}

fn i16_of(v: f64) -> i16 {
    v.round().clamp(-32768.0, 32767.0) as i16
}

/// SCALED_IMU: mG, mrad/s, mgauss, c°C.
#[must_use]
pub fn scaled_imu(ap: &Snapshot) -> MavMessage {
    let mg = specific_force_frd(ap) / 9.806_65 * 1000.0;
    let w = ap.rate_frd_rps() * 1000.0;
    let m = field_frd_gauss(ap) * 1000.0;
    MavMessage::SCALED_IMU(SCALED_IMU_DATA {
        time_boot_ms: ap.time.boot_ms(),
        xacc: i16_of(mg.x),
        yacc: i16_of(mg.y),
        zacc: i16_of(mg.z),
        xgyro: i16_of(w.x),
        ygyro: i16_of(w.y),
        zgyro: i16_of(w.z),
        xmag: i16_of(m.x),
        ymag: i16_of(m.y),
        zmag: i16_of(m.z),
        temperature: i16_of(isa_temperature_c(amsl_m(ap)) * 100.0),
    })
}

/// ODOMETRY as PX4 sends it: position in local NED, velocity in the body frame (FRD), the
/// covariances unknown (NaN in their first element).
#[must_use]
pub fn odometry(ap: &Snapshot) -> MavMessage {
    let p = ap.pos_ned_m();
    let q = ap.attitude();
    let v_body = q.inverse_transform_vector(&ap.vel_ned_mps());
    let w = ap.rate_frd_rps();
    let mut unknown = [0.0f32; 21];
    unknown[0] = f32::NAN;
    MavMessage::ODOMETRY(ODOMETRY_DATA {
        time_usec: ap.time.as_us(),
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        vx: v_body.x as f32,
        vy: v_body.y as f32,
        vz: v_body.z as f32,
        rollspeed: w.x as f32,
        pitchspeed: w.y as f32,
        yawspeed: w.z as f32,
        pose_covariance: unknown,
        velocity_covariance: unknown,
        frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
        child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
        reset_counter: 0,
        estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_AUTOPILOT,
        quality: 100,
    })
}

/// SYSTEM_TIME: the boot epoch plus the vehicle's time (sim time: the same every run).
#[must_use]
pub fn system_time(ap: &Snapshot) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_unix_usec: BOOT_UNIX_US + ap.time.as_us(),
        time_boot_ms: ap.time.boot_ms(),
    })
}

/// ALTITUDE: AMSL, local (up), above home; the ground is flat at home's altitude, so the
/// terrain altitude is home's and the clearance the height above home.
#[must_use]
pub fn altitude(ap: &Snapshot) -> MavMessage {
    let amsl = amsl_m(ap) as f32;
    let up = (-ap.pos_ned_m().z) as f32;
    MavMessage::ALTITUDE(ALTITUDE_DATA {
        time_usec: ap.time.as_us(),
        altitude_monotonic: amsl,
        altitude_amsl: amsl,
        altitude_local: up,
        altitude_relative: up,
        altitude_terrain: ap.home().alt_m as f32,
        bottom_clearance: up,
    })
}

/// ESTIMATOR_STATUS: the onboard estimator's health flags, innovation test ratios and
/// accuracies. Flying on the true state (EST_MODE 0, or no raw sensors), every solution is
/// valid and exact: ratios and accuracies 0.
#[must_use]
pub fn estimator_status(ap: &Snapshot) -> MavMessage {
    let Some(s) = ap.estimator else {
        let valid = if ap.state.is_some() {
            EstimatorStatusFlags::ESTIMATOR_ATTITUDE
                | EstimatorStatusFlags::ESTIMATOR_VELOCITY_HORIZ
                | EstimatorStatusFlags::ESTIMATOR_VELOCITY_VERT
                | EstimatorStatusFlags::ESTIMATOR_POS_HORIZ_REL
                | EstimatorStatusFlags::ESTIMATOR_POS_HORIZ_ABS
                | EstimatorStatusFlags::ESTIMATOR_POS_VERT_ABS
                | EstimatorStatusFlags::ESTIMATOR_POS_VERT_AGL
                | EstimatorStatusFlags::ESTIMATOR_PRED_POS_HORIZ_REL
                | EstimatorStatusFlags::ESTIMATOR_PRED_POS_HORIZ_ABS
        } else {
            EstimatorStatusFlags::empty()
        };
        return MavMessage::ESTIMATOR_STATUS(ESTIMATOR_STATUS_DATA {
            time_usec: ap.time.as_us(),
            flags: valid,
            ..ESTIMATOR_STATUS_DATA::DEFAULT
        });
    };
    let mut flags = EstimatorStatusFlags::empty();
    for (on, f) in [
        (s.attitude_valid, EstimatorStatusFlags::ESTIMATOR_ATTITUDE),
        (
            s.velocity_horiz_valid,
            EstimatorStatusFlags::ESTIMATOR_VELOCITY_HORIZ,
        ),
        (
            s.velocity_vert_valid,
            EstimatorStatusFlags::ESTIMATOR_VELOCITY_VERT,
        ),
        (
            s.pos_horiz_valid,
            EstimatorStatusFlags::ESTIMATOR_POS_HORIZ_REL,
        ),
        (
            s.pos_horiz_valid,
            EstimatorStatusFlags::ESTIMATOR_POS_HORIZ_ABS,
        ),
        (
            s.pos_vert_valid,
            EstimatorStatusFlags::ESTIMATOR_POS_VERT_ABS,
        ),
        (s.gps_glitch, EstimatorStatusFlags::ESTIMATOR_GPS_GLITCH),
    ] {
        if on {
            flags |= f;
        }
    }
    let r = |v: f64| if v.is_finite() { v as f32 } else { f32::MAX };
    MavMessage::ESTIMATOR_STATUS(ESTIMATOR_STATUS_DATA {
        time_usec: ap.time.as_us(),
        vel_ratio: r(s.vel_ratio),
        pos_horiz_ratio: r(s.pos_horiz_ratio),
        pos_vert_ratio: r(s.pos_vert_ratio),
        mag_ratio: r(s.mag_ratio),
        hagl_ratio: 0.0,
        tas_ratio: 0.0,
        pos_horiz_accuracy: r(s.pos_horiz_accuracy_m),
        pos_vert_accuracy: r(s.pos_vert_accuracy_m),
        flags,
    })
}

/// ORBIT_EXECUTION_STATUS while the vehicle orbits (as PX4: nothing otherwise): the
/// signed radius, the centre (degE7, AMSL).
#[must_use]
pub fn orbit_execution_status(ap: &Snapshot) -> Option<MavMessage> {
    let (centre, radius) = ap.orbit?;
    let (lat, lon, _) = ap.home().offset(&centre).to_int();
    Some(MavMessage::ORBIT_EXECUTION_STATUS(
        ORBIT_EXECUTION_STATUS_DATA {
            time_usec: ap.time.as_us(),
            radius: radius as f32,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            x: lat,
            y: lon,
            z: ap.home().offset(&centre).alt_m as f32,
        },
    ))
}

/// HIL_STATE_QUATERNION to a ground station: the plant's ground truth (PX4 SITL streams it
/// for logs), next to the estimate the other messages carry; so a client can compare them
/// (`fly` reports each release's excursion on both). The autopilot's copy has no airspeed: 0.
#[must_use]
pub fn ground_truth(ap: &Snapshot) -> MavMessage {
    let s = ap
        .truth
        .or(ap.state)
        .unwrap_or_else(|| crate::control::VehicleState::still(0, nalgebra::Vector3::zeros()));
    MavMessage::HIL_STATE_QUATERNION(crate::link::hil::encode_state(
        &crate::link::hil::HilState {
            time_us: ap.time.as_us(),
            position: ap.home().offset(&s.pos_ned_m),
            vel_ned_mps: s.vel_ned_mps,
            attitude: s.attitude,
            rate_frd_rps: s.rate_frd_rps,
            specific_force_frd_mps2: s.specific_force_frd_mps2,
            airspeed_mps: 0.0,
        },
    ))
}

/// A message built from a snapshot.
pub type Builder = fn(&Snapshot) -> MavMessage;

/// Each message of this module and its builder: the one list `build` and the streams'
/// `can_build` read.
pub const BUILDERS: &[(u32, Builder)] = {
    use mavlink::MessageData as _;
    &[
        (HIGHRES_IMU_DATA::ID, highres_imu),
        (SCALED_IMU_DATA::ID, scaled_imu),
        (ODOMETRY_DATA::ID, odometry),
        (SYSTEM_TIME_DATA::ID, system_time),
        (ESTIMATOR_STATUS_DATA::ID, estimator_status),
        (ALTITUDE_DATA::ID, altitude),
        (HIL_STATE_QUATERNION_DATA::ID, ground_truth),
    ]
};

/// Builds message `id`, if it is one of these.
#[must_use]
pub fn build(id: u32, ap: &Snapshot) -> Option<MavMessage> {
    BUILDERS.iter().find(|(i, _)| *i == id).map(|(_, b)| b(ap))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::VehicleState;
    use crate::params::Params;
    use crate::vehicle::Vehicle;
    use nalgebra::UnitQuaternion;

    fn snapshot_with(state: VehicleState) -> Snapshot {
        let mut s = Vehicle::new(Params::default())
            .expect("defaults")
            .snapshot();
        s.state = Some(state);
        s.origin = Some(mission::geo::DEFAULT_HOME);
        s
    }

    #[test]
    fn the_ground_truth_is_the_plants_state_not_the_estimate() {
        use mavlink::MessageData as _;
        let estimate = VehicleState::still(0, Vector3::new(1.0, 0.0, -20.0));
        let mut truth = VehicleState::still(0, Vector3::new(0.0, 2.0, -19.5));
        truth.vel_ned_mps = Vector3::new(0.0, 0.0, 0.4);
        let mut s = snapshot_with(estimate);
        s.truth = Some(truth);
        let Some(MavMessage::HIL_STATE_QUATERNION(m)) = build(HIL_STATE_QUATERNION_DATA::ID, &s)
        else {
            panic!("built")
        };
        let back = crate::link::hil::decode_state(&m, &mission::geo::DEFAULT_HOME);
        assert!(
            (back.pos_ned_m - truth.pos_ned_m).norm() < 0.02,
            "{:?}",
            back.pos_ned_m
        );
        assert!((back.vel_ned_mps - truth.vel_ned_mps).norm() < 0.01);
        // No truth received yet (a vehicle on the truth has state = truth): the state.
        s.truth = None;
        let Some(MavMessage::HIL_STATE_QUATERNION(m)) = build(HIL_STATE_QUATERNION_DATA::ID, &s)
        else {
            panic!("built")
        };
        let back = crate::link::hil::decode_state(&m, &mission::geo::DEFAULT_HOME);
        assert!((back.pos_ned_m - estimate.pos_ned_m).norm() < 0.02);
    }

    #[test]
    fn the_atmosphere_is_the_standard_one() {
        // ISA tables: 1013.25 hPa at sea level, 954.6 hPa at 500 m, 898.8 hPa at 1000 m.
        assert!((isa_pressure_pa(0.0) - 101_325.0).abs() < 0.01);
        assert!((isa_pressure_pa(500.0) / 100.0 - 954.6).abs() < 0.2);
        assert!((isa_pressure_pa(1000.0) / 100.0 - 898.8).abs() < 0.2);
        assert!((isa_temperature_c(1000.0) - 8.5).abs() < 1e-9);
    }

    #[test]
    fn a_yawed_vehicle_sees_the_field_and_its_velocity_turned() {
        // Heading east (yaw 90°), flying north at 2 m/s: north is the body's left (-y).
        let mut st = VehicleState::still(0, Vector3::new(0.0, 0.0, -10.0));
        st.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        st.vel_ned_mps = Vector3::new(2.0, 0.0, 0.0);
        let s = snapshot_with(st);
        let MavMessage::HIGHRES_IMU(imu) = highres_imu(&s) else {
            panic!()
        };
        assert!((f64::from(imu.xmag) - EARTH_FIELD_NED_GAUSS[1]).abs() < 1e-6);
        assert!((f64::from(imu.ymag) + EARTH_FIELD_NED_GAUSS[0]).abs() < 1e-6);
        assert!((f64::from(imu.zmag) - EARTH_FIELD_NED_GAUSS[2]).abs() < 1e-6);
        assert!((f64::from(imu.pressure_alt) - 498.0).abs() < 1e-3);
        let MavMessage::ODOMETRY(o) = odometry(&s) else {
            panic!()
        };
        assert!(o.vx.abs() < 1e-6 && (o.vy + 2.0).abs() < 1e-6, "{o:?}");
        assert_eq!(o.child_frame_id, MavFrame::MAV_FRAME_BODY_FRD);
        let MavMessage::ALTITUDE(a) = altitude(&s) else {
            panic!()
        };
        assert!(
            (a.altitude_relative - 10.0).abs() < 1e-4 && (a.altitude_amsl - 498.0).abs() < 1e-3
        );
    }

    #[test]
    fn still_the_imu_reads_one_g_up_in_milli_g() {
        let s = snapshot_with(VehicleState::still(0, Vector3::zeros()));
        let MavMessage::SCALED_IMU(m) = scaled_imu(&s) else {
            panic!()
        };
        assert_eq!((m.xacc, m.yacc), (0, 0));
        assert!((i32::from(m.zacc) + 1000).abs() <= 1, "{}", m.zacc);
        let MavMessage::ESTIMATOR_STATUS(e) = estimator_status(&s) else {
            panic!()
        };
        assert!(
            e.flags
                .contains(EstimatorStatusFlags::ESTIMATOR_POS_HORIZ_ABS)
        );
    }
}
