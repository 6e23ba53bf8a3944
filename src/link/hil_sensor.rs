//! The raw-sensor half of the HIL codec: `HIL_SENSOR` and `HIL_GPS`, both directions, as PX4's
//! `simulator_mavlink` reads them (so a PX4 build can fly on our plant's sensors too).
//!
//! - `HIL_SENSOR`: accelerometer (m/s², FRD), gyro (rad/s, FRD), magnetometer (gauss, FRD),
//!   absolute pressure (hPa), pressure altitude (m), temperature (°C), and `fields_updated`
//!   saying which of them this message carries (the IMU every step, magnetometer and barometer
//!   at their own rates).
//! - `HIL_GPS`: lat/lon (degE7), altitude (mm AMSL), `eph`/`epv` as accuracies in cm (PX4
//!   reads them so), velocity (cm/s NED, ground speed, course in cdeg), fix type, satellites;
//!   `time_usec` is when the solution arrives (the estimator subtracts `EKF2_GPS_DELAY`).

use mavlink::dialects::common::{
    GpsFixType, HIL_GPS_DATA, HIL_SENSOR_DATA, HilSensorUpdatedFlags, MavMessage,
};
use mission::geo::Geo;
use nalgebra::Vector3;

use crate::estimator::{BaroSample, GnssSample, MagSample, SensorInput};

/// The IMU's bits of `fields_updated`.
const IMU_FIELDS: u32 = 0b11_1111;
/// The magnetometer's bits.
const MAG_FIELDS: u32 = 0b1_1100_0000;
/// Absolute pressure, pressure altitude and temperature.
const BARO_FIELDS: u32 = 0b1_1010_0000_0000;
const ABS_PRESSURE: u32 = 1 << 9;
const PRESSURE_ALT: u32 = 1 << 11;
const DIFF_PRESSURE: u32 = 1 << 10;
/// Sea-level air density the autopilot turns the pitot's pressure into airspeed with (an
/// indicated airspeed, as PX4's `airspeed_selector` starts from).
const RHO_SEA_LEVEL: f64 = 1.225;

/// A barometer reading as the plant gives it.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilBaro {
    pub pressure_pa: f64,
    pub pressure_alt_m: f64,
    pub temperature_c: f64,
    /// The pitot's differential pressure, Pa.
    pub diff_pressure_pa: f64,
}

/// What the plant's sensors read at one step, SI units; `None`: not in this message.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilSensors {
    pub time_us: u64,
    pub accel_frd_mps2: Vector3<f64>,
    pub gyro_frd_rps: Vector3<f64>,
    pub mag_frd_gauss: Option<Vector3<f64>>,
    pub baro: Option<HilBaro>,
}

/// [`HilSensors`] as `HIL_SENSOR`.
#[must_use]
pub fn encode_sensors(s: &HilSensors) -> HIL_SENSOR_DATA {
    let mut fields = IMU_FIELDS;
    let mag = s.mag_frd_gauss.unwrap_or_else(Vector3::zeros);
    if s.mag_frd_gauss.is_some() {
        fields |= MAG_FIELDS;
    }
    let (pressure_hpa, alt, temperature, diff_hpa) = match s.baro {
        Some(b) => {
            fields |= BARO_FIELDS | DIFF_PRESSURE;
            (
                b.pressure_pa * 0.01,
                b.pressure_alt_m,
                b.temperature_c,
                b.diff_pressure_pa * 0.01,
            )
        }
        None => (0.0, 0.0, 0.0, 0.0),
    };
    HIL_SENSOR_DATA {
        time_usec: s.time_us,
        xacc: s.accel_frd_mps2.x as f32,
        yacc: s.accel_frd_mps2.y as f32,
        zacc: s.accel_frd_mps2.z as f32,
        xgyro: s.gyro_frd_rps.x as f32,
        ygyro: s.gyro_frd_rps.y as f32,
        zgyro: s.gyro_frd_rps.z as f32,
        xmag: mag.x as f32,
        ymag: mag.y as f32,
        zmag: mag.z as f32,
        abs_pressure: pressure_hpa as f32,
        diff_pressure: diff_hpa as f32,
        pressure_alt: alt as f32,
        temperature: temperature as f32,
        fields_updated: HilSensorUpdatedFlags::from_bits_truncate(fields),
        id: 0,
    }
}

/// The ISA pressure altitude of `pressure_pa`, m AMSL (the autopilot's own conversion, as
/// PX4's: troposphere, 1013.25 hPa at sea level).
#[must_use]
pub fn pressure_altitude_m(pressure_pa: f64) -> f64 {
    (1.0 - (pressure_pa / 101_325.0).powf(1.0 / 5.255_88)) / 2.255_77e-5
}

/// `HIL_SENSOR` → what the estimator takes. The barometer's altitude comes from the absolute
/// pressure (as PX4 computes it) when that field is updated, else from the pressure altitude.
#[must_use]
pub fn decode_sensors(m: &HIL_SENSOR_DATA) -> SensorInput {
    let f = m.fields_updated.bits();
    let v = |x: f32, y: f32, z: f32| Vector3::new(f64::from(x), f64::from(y), f64::from(z));
    let imu = (f & IMU_FIELDS == IMU_FIELDS)
        .then(|| (v(m.xgyro, m.ygyro, m.zgyro), v(m.xacc, m.yacc, m.zacc)));
    let mag = (f & MAG_FIELDS == MAG_FIELDS).then(|| MagSample {
        time_us: m.time_usec,
        field_frd_gauss: v(m.xmag, m.ymag, m.zmag),
    });
    let alt = if f & ABS_PRESSURE != 0 && m.abs_pressure > 0.0 {
        Some(pressure_altitude_m(f64::from(m.abs_pressure) * 100.0))
    } else if f & PRESSURE_ALT != 0 {
        Some(f64::from(m.pressure_alt))
    } else {
        None
    };
    let airspeed_mps = (f & DIFF_PRESSURE != 0 && m.diff_pressure.is_finite())
        .then(|| (2.0 * f64::from(m.diff_pressure).max(0.0) * 100.0 / RHO_SEA_LEVEL).sqrt());
    SensorInput {
        time_us: m.time_usec,
        imu,
        mag,
        airspeed_mps,
        baro: alt.map(|alt_amsl_m| BaroSample {
            time_us: m.time_usec,
            alt_amsl_m,
        }),
    }
}

/// A GNSS solution as the plant gives it.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilGnss {
    /// When it arrives.
    pub time_us: u64,
    pub position: Geo,
    pub vel_ned_mps: Vector3<f64>,
    pub eph_m: f64,
    pub epv_m: f64,
    pub satellites: u8,
}

/// [`HilGnss`] as `HIL_GPS` (a 3D fix).
#[must_use]
pub fn encode_gps(g: &HilGnss) -> HIL_GPS_DATA {
    let (lat, lon, alt) = g.position.to_int();
    let cm = |v: f64| (v * 100.0).round().clamp(-32767.0, 32767.0) as i16;
    let ucm = |v: f64| (v * 100.0).round().clamp(0.0, 65534.0) as u16;
    let v = g.vel_ned_mps;
    let ground = v.x.hypot(v.y);
    let cog = if ground > 0.1 {
        (v.y.atan2(v.x).to_degrees().rem_euclid(360.0) * 100.0).round() as u16 % 36000
    } else {
        u16::MAX
    };
    HIL_GPS_DATA {
        time_usec: g.time_us,
        lat,
        lon,
        alt,
        eph: ucm(g.eph_m),
        epv: ucm(g.epv_m),
        vel: ucm(ground),
        vn: cm(v.x),
        ve: cm(v.y),
        vd: cm(v.z),
        cog,
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX as u8,
        satellites_visible: g.satellites,
        id: 0,
        yaw: 0,
    }
}

/// `HIL_GPS` → a GNSS sample local to `origin`. Unknown accuracies (`u16::MAX`) read as
/// 10 m; the estimator refuses fixes below 3D and with few satellites.
#[must_use]
pub fn decode_gps(m: &HIL_GPS_DATA, origin: &Geo) -> GnssSample {
    let acc = |v: u16| {
        if v == u16::MAX {
            10.0
        } else {
            f64::from(v) * 0.01
        }
    };
    GnssSample {
        time_us: m.time_usec,
        pos_ned_m: origin.ned_to(&Geo::from_int(m.lat, m.lon, m.alt)),
        vel_ned_mps: Vector3::new(f64::from(m.vn), f64::from(m.ve), f64::from(m.vd)) * 0.01,
        eph_m: acc(m.eph),
        epv_m: acc(m.epv),
        fix_type: m.fix_type,
        satellites: m.satellites_visible,
    }
}

/// Gives the vehicle a raw-sensor message from its plant: `HIL_SENSOR` at once, `HIL_GPS`
/// once the origin is known (the first state sets it). Anything else is not for here.
pub fn feed(v: &mut crate::vehicle::Vehicle, msg: &MavMessage) {
    match msg {
        MavMessage::HIL_SENSOR(s) => v.on_sensors(&decode_sensors(s)),
        MavMessage::HIL_GPS(g) => {
            if let Some(origin) = v.origin() {
                v.on_gnss(decode_gps(g, &origin));
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn sensors_round_trip_with_their_fields() {
        let s = HilSensors {
            time_us: 4000,
            accel_frd_mps2: Vector3::new(0.1, -0.2, -9.8),
            gyro_frd_rps: Vector3::new(0.01, 0.02, -0.03),
            mag_frd_gauss: Some(Vector3::new(0.21, 0.02, 0.42)),
            baro: Some(HilBaro {
                pressure_pa: 95_461.0,
                pressure_alt_m: 500.0,
                temperature_c: 11.75,
                // ½ ρ₀ V² at 20 m/s.
                diff_pressure_pa: 0.5 * 1.225 * 400.0,
            }),
        };
        let m = encode_sensors(&s);
        assert_eq!(
            m.fields_updated.bits(),
            0b1_1111_1111_1111,
            "with the pitot's differential pressure"
        );
        let air = decode_sensors(&m).airspeed_mps.expect("airspeed");
        assert!((air - 20.0).abs() < 1e-3, "{air}");
        assert!((m.abs_pressure - 954.61).abs() < 1e-3, "hPa");
        let d = decode_sensors(&m);
        let (gyro, accel) = d.imu.expect("imu");
        assert!((gyro - s.gyro_frd_rps).norm() < 1e-6 && (accel - s.accel_frd_mps2).norm() < 1e-5);
        assert!(
            (d.mag.expect("mag").field_frd_gauss - Vector3::new(0.21, 0.02, 0.42)).norm() < 1e-6
        );
        // 95 461 Pa is 500 m in the ISA (to the float's precision).
        assert!((d.baro.expect("baro").alt_amsl_m - 500.0).abs() < 0.2);
        let imu_only = encode_sensors(&HilSensors {
            mag_frd_gauss: None,
            baro: None,
            ..s
        });
        assert_eq!(imu_only.fields_updated.bits(), 0b11_1111);
        let d = decode_sensors(&imu_only);
        assert!(d.imu.is_some() && d.mag.is_none() && d.baro.is_none());
    }

    #[test]
    fn gps_round_trip_and_units() {
        let home = mission::geo::DEFAULT_HOME;
        let g = HilGnss {
            time_us: 100_000,
            position: home.offset(&Vector3::new(10.0, -5.0, -20.0)),
            vel_ned_mps: Vector3::new(0.0, 2.0, -0.5),
            eph_m: 1.13,
            epv_m: 1.2,
            satellites: 12,
        };
        let m = encode_gps(&g);
        assert_eq!(
            (m.eph, m.epv, m.vel, m.cog, m.fix_type),
            (113, 120, 200, 9000, 3)
        );
        let s = decode_gps(&m, &home);
        assert!((s.pos_ned_m - Vector3::new(10.0, -5.0, -20.0)).norm() < 0.02);
        assert!((s.vel_ned_mps - g.vel_ned_mps).norm() < 1e-9);
        assert!(s.usable());
    }

    proptest! {
        #[test]
        fn any_hil_sensor_decodes(f in any::<u32>(), vals in proptest::array::uniform12(any::<f32>())) {
            let m = HIL_SENSOR_DATA {
                time_usec: 1,
                xacc: vals[0], yacc: vals[1], zacc: vals[2],
                xgyro: vals[3], ygyro: vals[4], zgyro: vals[5],
                xmag: vals[6], ymag: vals[7], zmag: vals[8],
                abs_pressure: vals[9], diff_pressure: 0.0, pressure_alt: vals[10], temperature: vals[11],
                fields_updated: HilSensorUpdatedFlags::from_bits_truncate(f),
                id: 0,
            };
            let _ = decode_sensors(&m);
        }

        #[test]
        fn any_hil_gps_decodes(lat in any::<i32>(), lon in any::<i32>(), alt in any::<i32>(), eph in any::<u16>(), fix in any::<u8>()) {
            let m = HIL_GPS_DATA { time_usec: 1, lat, lon, alt, eph, epv: eph, vel: 0, vn: 0, ve: 0, vd: 0, cog: 0, fix_type: fix, satellites_visible: 10, id: 0, yaw: 0 };
            let _ = decode_gps(&m, &mission::geo::DEFAULT_HOME).usable();
        }
    }
}
