//! What the estimator takes in: one type per sensor, each stamped with the sim time it was
//! received at (the estimator subtracts the sensor's delay).

use nalgebra::Vector3;

/// A sample with a time.
pub trait Timed {
    fn time_us(&self) -> u64;
}

/// One IMU sample: rates and specific force over the `dt_s` before `time_us`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ImuSample {
    pub time_us: u64,
    pub dt_s: f64,
    pub gyro_frd_rps: Vector3<f64>,
    pub accel_frd_mps2: Vector3<f64>,
}

impl ImuSample {
    /// Every figure finite, and a step that is one (0 < dt ≤ 0.1 s).
    #[must_use]
    pub fn finite(&self) -> bool {
        self.dt_s > 0.0
            && self.dt_s <= 0.1
            && self.gyro_frd_rps.iter().all(|v| v.is_finite())
            && self.accel_frd_mps2.iter().all(|v| v.is_finite())
    }
}

/// The IMU's measuring ranges (an MPU-6000-class part: ±2000 deg/s, ±16 g): a reading beyond
/// them is the range's end, as a saturated sensor reads.
pub const GYRO_RANGE_RPS: f64 = 34.9;
pub const ACCEL_RANGE_MPS2: f64 = 156.9;

impl ImuSample {
    /// The sample as a sensor with [`GYRO_RANGE_RPS`] and [`ACCEL_RANGE_MPS2`] reads it.
    #[must_use]
    pub fn saturated(mut self) -> ImuSample {
        self.gyro_frd_rps = self
            .gyro_frd_rps
            .map(|v| v.clamp(-GYRO_RANGE_RPS, GYRO_RANGE_RPS));
        self.accel_frd_mps2 = self
            .accel_frd_mps2
            .map(|v| v.clamp(-ACCEL_RANGE_MPS2, ACCEL_RANGE_MPS2));
        self
    }
}

/// What one `HIL_SENSOR` tells the estimator: the IMU's rates and specific force (if both
/// came), a magnetometer and a barometer reading (if they came).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SensorInput {
    pub time_us: u64,
    pub imu: Option<(Vector3<f64>, Vector3<f64>)>,
    pub mag: Option<MagSample>,
    pub baro: Option<BaroSample>,
    /// Indicated airspeed from the pitot, m/s.
    pub airspeed_mps: Option<f64>,
}

/// Turns the sensor messages of successive steps into estimator samples (each IMU sample's
/// interval from the one before; a sample not later than the last, a resend, ignored).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Feed {
    last_imu_us: Option<u64>,
}

/// The IMU interval assumed for the first sample (the HIL rate's period, 250 Hz).
const FIRST_IMU_DT_S: f64 = 0.004;

impl Feed {
    /// Gives `est` what `s` carries. Whether the IMU sample was new.
    pub fn sensors(&mut self, est: &mut super::Estimator, s: &SensorInput) -> bool {
        if self.last_imu_us.is_some_and(|t| s.time_us <= t) {
            return false;
        }
        if let Some(m) = s.mag {
            est.mag(m);
        }
        if let Some(b) = s.baro {
            est.baro(b);
        }
        if let Some(a) = s.airspeed_mps {
            est.airspeed(a, s.time_us);
        }
        let Some((gyro, accel)) = s.imu else {
            return false;
        };
        let dt_s = self
            .last_imu_us
            .map_or(FIRST_IMU_DT_S, |t| ((s.time_us - t) as f64 * 1e-6).min(0.1));
        self.last_imu_us = Some(s.time_us);
        est.imu(ImuSample {
            time_us: s.time_us,
            dt_s,
            gyro_frd_rps: gyro,
            accel_frd_mps2: accel,
        });
        true
    }
}

/// A barometric altitude (ISA pressure altitude), m AMSL.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BaroSample {
    pub time_us: u64,
    pub alt_amsl_m: f64,
}

/// A magnetometer reading, body axes, gauss.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MagSample {
    pub time_us: u64,
    pub field_frd_gauss: Vector3<f64>,
}

/// A GNSS solution, local NED from the vehicle's origin.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct GnssSample {
    pub time_us: u64,
    pub pos_ned_m: Vector3<f64>,
    pub vel_ned_mps: Vector3<f64>,
    /// Horizontal and vertical accuracy, m (1 σ).
    pub eph_m: f64,
    pub epv_m: f64,
    /// MAVLink fix type (3 = 3D).
    pub fix_type: u8,
    pub satellites: u8,
}

/// Fewest satellites the estimator uses a fix with (PX4's EKF2_REQ_NSATS default).
pub const MIN_SATELLITES: u8 = 6;

impl GnssSample {
    /// A 3D fix with enough satellites and finite figures.
    #[must_use]
    pub fn usable(&self) -> bool {
        self.fix_type >= 3
            && self.satellites >= MIN_SATELLITES
            && self.pos_ned_m.iter().all(|v| v.abs() < 1e7)
            && self.vel_ned_mps.iter().all(|v| v.abs() < 1e3)
            && (0.0..1e4).contains(&self.eph_m)
            && (0.0..1e4).contains(&self.epv_m)
    }
}

macro_rules! timed {
    ($($t:ty),*) => {$(
        impl Timed for $t {
            fn time_us(&self) -> u64 {
                self.time_us
            }
        }
    )*};
}
timed!(ImuSample, BaroSample, MagSample, GnssSample);
