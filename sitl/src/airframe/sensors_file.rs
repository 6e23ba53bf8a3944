//! The vehicle file's `[sensors]`: which sensor set the plant models (`model = "default"`, a
//! small UAV's as PX4 simulates it, or `"ideal"`, the truth exactly), its seed, and any of its
//! figures overridden, and `estimator = false` for an autopilot that flies on the true state
//! rather than on them through its estimator (the default, `true`). The plant's models are [`crate::sensors`]; the
//! plant sends their readings as HIL_SENSOR and HIL_GPS.

use serde::Deserialize;

use super::VehicleError;
use super::validate::Checker;
use crate::sensors::SensorParams;

#[derive(Deserialize, Default, Clone, Copy, PartialEq, Eq, Debug)]
#[serde(rename_all = "lowercase")]
pub(super) enum SensorModel {
    #[default]
    Default,
    Ideal,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct SensorsFile {
    #[serde(default)]
    pub(super) model: SensorModel,
    pub(super) seed: Option<u64>,
    pub(super) estimator: Option<bool>,
    pub(super) gyro_noise_density: Option<f64>,
    pub(super) gyro_bias_walk: Option<f64>,
    pub(super) accel_noise_density: Option<f64>,
    pub(super) accel_bias_walk: Option<f64>,
    pub(super) vibration_mps2: Option<f64>,
    pub(super) baro_noise_m: Option<f64>,
    pub(super) baro_drift_m_per_sqrt_s: Option<f64>,
    pub(super) baro_temperature_offset_c: Option<f64>,
    pub(super) mag_field_ned_gauss: Option<[f64; 3]>,
    pub(super) mag_offset_frd_gauss: Option<[f64; 3]>,
    pub(super) mag_noise_gauss: Option<f64>,
    pub(super) gnss_rate_hz: Option<f64>,
    pub(super) gnss_position_sigma_m: Option<[f64; 3]>,
    pub(super) gnss_position_tau_s: Option<f64>,
    pub(super) gnss_velocity_noise_mps: Option<f64>,
    pub(super) gnss_latency_s: Option<f64>,
    pub(super) gnss_satellites: Option<f64>,
}

impl Checker<'_> {
    /// The sensor set: the model's figures, each overridden where the file says, in range.
    pub(super) fn sensors(
        &self,
        f: &SensorsFile,
        rotor_speed_max_radps: f64,
    ) -> Result<SensorParams, VehicleError> {
        let mut p = match f.model {
            SensorModel::Default => SensorParams::DEFAULT,
            SensorModel::Ideal => SensorParams::IDEAL,
        };
        p.seed = f.seed.unwrap_or(p.seed);
        // An autopilot flies on its sensors unless the file says otherwise; on ideal ones
        // too (the estimator then tracks the truth to its floors).
        p.estimator = f.estimator.unwrap_or(true);
        let i = &mut p.imu;
        i.gyro_noise_density = self.opt(
            "gyro_noise_density",
            f.gyro_noise_density,
            i.gyro_noise_density,
            1.0,
        )?;
        i.gyro_bias_walk = self.opt("gyro_bias_walk", f.gyro_bias_walk, i.gyro_bias_walk, 1.0)?;
        i.accel_noise_density = self.opt(
            "accel_noise_density",
            f.accel_noise_density,
            i.accel_noise_density,
            10.0,
        )?;
        i.accel_bias_walk = self.opt(
            "accel_bias_walk",
            f.accel_bias_walk,
            i.accel_bias_walk,
            10.0,
        )?;
        i.vibration_mps2 = self.opt("vibration_mps2", f.vibration_mps2, i.vibration_mps2, 100.0)?;
        i.rotor_speed_max_radps = rotor_speed_max_radps;
        let b = &mut p.baro;
        b.noise_m = self.opt("baro_noise_m", f.baro_noise_m, b.noise_m, 100.0)?;
        b.drift_m_per_sqrt_s = self.opt(
            "baro_drift_m_per_sqrt_s",
            f.baro_drift_m_per_sqrt_s,
            b.drift_m_per_sqrt_s,
            10.0,
        )?;
        let t = f
            .baro_temperature_offset_c
            .unwrap_or(b.temperature_offset_c);
        b.temperature_offset_c =
            self.range("sensors.baro_temperature_offset_c", t, -50.0, false, 50.0)?;
        let m = &mut p.mag;
        // A field of the file's own, or the geomagnetic model's at home.
        m.field_from_home = f.mag_field_ned_gauss.is_none();
        m.field_ned_gauss = self.opt3(
            "mag_field_ned_gauss",
            f.mag_field_ned_gauss,
            m.field_ned_gauss,
            1.0,
        )?;
        m.offset_frd_gauss = self.opt3(
            "mag_offset_frd_gauss",
            f.mag_offset_frd_gauss,
            m.offset_frd_gauss,
            10.0,
        )?;
        m.noise_gauss = self.opt("mag_noise_gauss", f.mag_noise_gauss, m.noise_gauss, 1.0)?;
        self.gnss(f, &mut p.gnss)?;
        Ok(p)
    }

    fn gnss(
        &self,
        f: &SensorsFile,
        g: &mut crate::sensors::GnssParams,
    ) -> Result<(), VehicleError> {
        let rate = f.gnss_rate_hz.unwrap_or(g.rate_hz);
        g.rate_hz = self.range("sensors.gnss_rate_hz", rate, 1.0, false, 50.0)?;
        let sigma = f.gnss_position_sigma_m.unwrap_or(g.position_sigma_m);
        if let Some(i) = sigma.iter().position(|s| !(0.0..=100.0).contains(s)) {
            return Err(self.fail(
                &format!("sensors.gnss_position_sigma_m[{i}]"),
                sigma[i],
                "must be a number >= 0 and <= 100",
            ));
        }
        g.position_sigma_m = sigma;
        let tau = f.gnss_position_tau_s.unwrap_or(g.position_tau_s);
        g.position_tau_s = self.range("sensors.gnss_position_tau_s", tau, 0.0, true, 1e5)?;
        g.velocity_noise_mps = self.opt(
            "gnss_velocity_noise_mps",
            f.gnss_velocity_noise_mps,
            g.velocity_noise_mps,
            10.0,
        )?;
        g.latency_s = self.opt("gnss_latency_s", f.gnss_latency_s, g.latency_s, 1.0)?;
        let sats = self.opt(
            "gnss_satellites",
            f.gnss_satellites,
            f64::from(g.satellites),
            64.0,
        )?;
        if sats.fract() != 0.0 {
            return Err(self.fail("sensors.gnss_satellites", sats, "must be a whole number"));
        }
        g.satellites = sats as u8;
        Ok(())
    }

    /// `sensors.NAME`: the file's value or `default`, in 0..=`hi`.
    fn opt(&self, name: &str, v: Option<f64>, default: f64, hi: f64) -> Result<f64, VehicleError> {
        self.range(
            &format!("sensors.{name}"),
            v.unwrap_or(default),
            0.0,
            false,
            hi,
        )
    }

    /// `sensors.NAME`: a vector, each component in −`limit`..=`limit`.
    fn opt3(
        &self,
        name: &str,
        v: Option<[f64; 3]>,
        default: [f64; 3],
        limit: f64,
    ) -> Result<[f64; 3], VehicleError> {
        let v = v.unwrap_or(default);
        self.vector(&format!("sensors.{name}"), v, limit).map(|_| v)
    }
}
