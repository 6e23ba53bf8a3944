//! The estimator's parameters (`EKF2_*`, PX4's names where PX4 has the parameter). Unlike
//! PX4's, the IMU noises are *densities* (continuous time, as a datasheet gives them), so the
//! filter's process noise does not depend on its prediction rate. The defaults describe the
//! plant's default sensor set (`sitl::sensors::SensorParams::DEFAULT`); `run` and `sim` set
//! them from the vehicle file's `[sensors]`, as a user would set EKF2's from their sensors'
//! datasheets.

use super::eskf::ProcessNoise;
use crate::params::{ParamError, Params};

/// The figures the estimator runs on.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct EstimatorParams {
    pub gyro_noise: f64,
    pub accel_noise: f64,
    pub gyro_bias_noise: f64,
    pub accel_bias_noise: f64,
    pub gnss_bias_sigma_m: f64,
    pub gnss_bias_tau_s: f64,
    pub gps_pos_noise_m: f64,
    pub gps_vel_noise_mps: f64,
    pub baro_noise_m: f64,
    pub mag_noise_gauss: f64,
    pub gps_pos_gate: f64,
    pub gps_vel_gate: f64,
    pub baro_gate: f64,
    pub mag_gate: f64,
    pub gps_delay_s: f64,
    pub baro_delay_s: f64,
    pub mag_delay_s: f64,
    pub mag_decl_rad: f64,
    pub mag_incl_rad: f64,
    pub mag_strength_gauss: f64,
    /// EKF2_DECL_TYPE bit 0: the field at the origin from the geomagnetic model
    /// ([`EstimatorParams::at_origin`]) rather than the three figures above.
    pub field_from_origin: bool,
    /// Bit 0: horizontal position, 1: altitude, 2: velocity.
    pub gps_ctrl: u8,
    /// EKF2_HGT_REF: 0 baro, 1 GNSS (2 range, 3 vision: none here, the baro's).
    pub hgt_ref: u8,
    pub tau_vel_s: f64,
    pub tau_pos_s: f64,
    pub noaid_timeout_s: f64,
    /// EKF2_NOAID_NOISE: the fake position's noise, m.
    pub noaid_noise_m: f64,
    pub predict_period_s: f64,
}

impl EstimatorParams {
    /// With EKF2_DECL_TYPE 1 ([`EstimatorParams::field_from_origin`]): the earth field's
    /// declination, inclination and strength of the geomagnetic model at `origin`, as PX4's
    /// EKF2 looks up the WMM there. Otherwise the parameters' figures, unchanged.
    #[must_use]
    pub fn at_origin(mut self, origin: &mission::geo::Geo) -> EstimatorParams {
        if !self.field_from_origin {
            return self;
        }
        let f = mission::geomag::field_ned_gauss(origin.lat_deg, origin.lon_deg);
        let (d, i, s) = mission::geomag::declination_inclination_strength(&f);
        self.mag_decl_rad = d.to_radians();
        self.mag_incl_rad = i.to_radians();
        self.mag_strength_gauss = s;
        self
    }

    /// The estimator's parameters from the table.
    ///
    /// # Errors
    /// A parameter missing from the table (a bug).
    pub fn from_params(p: &Params) -> Result<EstimatorParams, ParamError> {
        Ok(EstimatorParams {
            gyro_noise: p.get("EKF2_GYR_NOISE")?,
            accel_noise: p.get("EKF2_ACC_NOISE")?,
            gyro_bias_noise: p.get("EKF2_GYR_B_NOISE")?,
            accel_bias_noise: p.get("EKF2_ACC_B_NOISE")?,
            gnss_bias_sigma_m: p.get("EKF2_GPSB_SIG")?,
            gnss_bias_tau_s: p.get("EKF2_GPSB_TAU")?,
            gps_pos_noise_m: p.get("EKF2_GPS_P_NOISE")?,
            gps_vel_noise_mps: p.get("EKF2_GPS_V_NOISE")?,
            baro_noise_m: p.get("EKF2_BARO_NOISE")?,
            mag_noise_gauss: p.get("EKF2_MAG_NOISE")?,
            gps_pos_gate: p.get("EKF2_GPS_P_GATE")?,
            gps_vel_gate: p.get("EKF2_GPS_V_GATE")?,
            baro_gate: p.get("EKF2_BARO_GATE")?,
            mag_gate: p.get("EKF2_MAG_GATE")?,
            gps_delay_s: p.get("EKF2_GPS_DELAY")? * 1e-3,
            baro_delay_s: p.get("EKF2_BARO_DELAY")? * 1e-3,
            mag_delay_s: p.get("EKF2_MAG_DELAY")? * 1e-3,
            mag_decl_rad: p.get("EKF2_MAG_DECL")?.to_radians(),
            mag_incl_rad: p.get("EKF2_MAG_INCL")?.to_radians(),
            mag_strength_gauss: p.get("EKF2_MAG_STR")?,
            field_from_origin: p.get("EKF2_DECL_TYPE")? as u8 & 1 == 1,
            gps_ctrl: p.get("EKF2_GPS_CTRL")? as u8,
            hgt_ref: p.get("EKF2_HGT_REF")? as u8,
            tau_vel_s: p.get("EKF2_TAU_VEL")?,
            tau_pos_s: p.get("EKF2_TAU_POS")?,
            noaid_timeout_s: p.get("EKF2_NOAID_TOUT")? * 1e-6,
            noaid_noise_m: p.get("EKF2_NOAID_NOISE")?,
            predict_period_s: p.get("EKF2_PREDICT_US")? * 1e-6,
        })
    }

    /// The defaults (the parameter table's).
    #[must_use]
    pub fn defaults() -> EstimatorParams {
        Self::from_params(&Params::default()).expect("the table has the EKF2 parameters")
    }

    /// The earth's field, NED, gauss.
    #[must_use]
    pub fn earth_field_ned(&self) -> nalgebra::Vector3<f64> {
        let (d, i) = (self.mag_decl_rad, self.mag_incl_rad);
        nalgebra::Vector3::new(i.cos() * d.cos(), i.cos() * d.sin(), i.sin())
            * self.mag_strength_gauss
    }

    #[must_use]
    pub fn process_noise(&self) -> ProcessNoise {
        ProcessNoise {
            gyro: self.gyro_noise,
            accel: self.accel_noise,
            gyro_bias: self.gyro_bias_noise,
            accel_bias: self.accel_bias_noise,
            gnss_bias_sigma_m: self.gnss_bias_sigma_m,
            gnss_bias_tau_s: self.gnss_bias_tau_s,
        }
    }
}
