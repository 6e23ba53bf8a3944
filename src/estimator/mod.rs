//! The onboard estimator: what the autopilot flies on when it flies on its sensors
//! (`EST_MODE = 1`). Pure and deterministic: samples in (with their sim times), an estimate out.
//!
//! As PX4's EKF2 does, the filter ([`eskf`]) runs on a *delayed time horizon*: IMU samples wait
//! in a buffer until they are as old as the most delayed sensor (the GNSS, `EKF2_GPS_DELAY`),
//! so each measurement is fused at the instant it describes, never after it. An *output
//! predictor* integrates each new IMU sample at the current time and is pulled towards the
//! filter's delayed state (time constants `EKF2_TAU_VEL`, `EKF2_TAU_POS`): the controllers see
//! the present, the filter sees every measurement at its own time.
//!
//! - Fusion: GNSS position (north, east; down if `EKF2_GPS_CTRL` bit 1, or with `EKF2_HGT_REF`
//!   1, PX4's default, or while the baro has not been fused for a second: PX4's fallback) and
//!   velocity (bit 2), barometric height (the start is height 0), the magnetometer's three
//!   axes against the earth's field (`EKF2_MAG_DECL`, `EKF2_MAG_INCL`, `EKF2_MAG_STR`).
//! - Gating: each group (GNSS horizontal position, vertical position, velocity, baro, field)
//!   is rejected whole when one component's innovation exceeds its gate (`EKF2_*_GATE`
//!   standard deviations); the test ratios and rejections are counted.
//! - Resets: a GNSS rejected for [`RESET_AFTER_S`] while it keeps arriving resets position and
//!   velocity to it; a heading rejected that long resets to the magnetometer's.
//! - Health: attitude valid once aligned; horizontal position and velocity valid while a GNSS
//!   measurement was fused within `EKF2_NOAID_TOUT`; vertical position while the baro or the
//!   GNSS altitude is.

pub mod eskf;
mod fusion;
pub mod params;
pub mod sample;
mod status;

pub use status::Status;

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};

use eskf::{ACCEL_BIAS, ATT, Eskf, GNSS_BIAS, GRAVITY_NED_MPS2, GYRO_BIAS, Nominal, POS, Row, VEL};
pub use params::EstimatorParams;
pub use sample::{BaroSample, Feed, GnssSample, ImuSample, MagSample, SensorInput};

use crate::control::{VehicleState, wrap_pi};

/// How long a sensor may be rejected in a row, while it keeps arriving, before the filter
/// resets to it, s (sim time).
pub const RESET_AFTER_S: f64 = 5.0;
/// Barometer readings averaged into height 0 before the first alignment (half a second at
/// 50 Hz).
const BARO_READINGS_TO_ALIGN: u32 = 25;
/// Initial standard deviations: position (m), velocity (m/s), tilt and heading (rad), gyro
/// bias (rad/s), accelerometer bias (m/s²).
const INIT_SIGMA: [f64; 6] = [1.0, 0.5, 0.05, 0.3, 0.01, 0.2];

/// The present state, as the output predictor has it.
#[derive(Copy, Clone, Debug, PartialEq)]
struct Output {
    time_us: u64,
    pos_ned_m: Vector3<f64>,
    vel_ned_mps: Vector3<f64>,
    attitude: UnitQuaternion<f64>,
}

/// IMU increments waiting for a prediction.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
struct Accum {
    delta_angle_rad: Vector3<f64>,
    delta_vel_mps: Vector3<f64>,
    dt_s: f64,
}

/// Last fusion times and runs of rejections, µs.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
struct Timing {
    gnss_fused_us: Option<u64>,
    /// The GNSS altitude's own (a height reference, an aid, or the baro's fallback).
    gnss_alt_fused_us: Option<u64>,
    baro_fused_us: Option<u64>,
    gnss_rejected_since_us: Option<u64>,
    mag_rejected_since_us: Option<u64>,
    /// The fake position (north, east) fused while unaided, and when it was last fused.
    fake_pos_ne_m: Option<(f64, f64)>,
    fake_fused_us: Option<u64>,
}

/// The estimator.
#[derive(Clone, Debug)]
pub struct Estimator {
    p: EstimatorParams,
    filter: Option<Eskf>,
    /// IMU samples newer than the filter's horizon.
    imu_queue: VecDeque<ImuSample>,
    accum: Accum,
    horizon_us: u64,
    /// The time the filter's state describes (the last sample predicted with).
    filter_us: u64,
    gnss_queue: VecDeque<GnssSample>,
    baro_queue: VecDeque<BaroSample>,
    mag_queue: VecDeque<MagSample>,
    last_mag: Option<MagSample>,
    /// The earth's field, NED, gauss (the parameters').
    earth_field_ned: Option<Vector3<f64>>,
    output: Option<Output>,
    /// The output predictor's states since the horizon (the horizon's first).
    out_buf: VecDeque<Output>,
    latest_imu: Option<ImuSample>,
    /// The pitot's last airspeed and its time (passed through: the filter does not fuse it).
    airspeed: Option<(f64, u64)>,
    /// Baro altitude at height 0, m AMSL.
    baro_origin_m: Option<f64>,
    /// The baro readings before alignment: their sum and count (height 0 is their mean).
    baro_before: (f64, u32),
    /// The height the vehicle starts at, m (0: on the ground at the origin).
    start_height_m: f64,
    timing: Timing,
    status: Status,
}

/// A pitot reading older than this is none, us.
const AIRSPEED_STALE_US: u64 = 500_000;

impl Estimator {
    #[must_use]
    pub fn new(p: EstimatorParams) -> Estimator {
        Estimator {
            p,
            filter: None,
            imu_queue: VecDeque::new(),
            accum: Accum::default(),
            horizon_us: 0,
            filter_us: 0,
            gnss_queue: VecDeque::new(),
            baro_queue: VecDeque::new(),
            mag_queue: VecDeque::new(),
            last_mag: None,
            earth_field_ned: None,
            output: None,
            out_buf: VecDeque::new(),
            latest_imu: None,
            airspeed: None,
            baro_origin_m: None,
            baro_before: (0.0, 0),
            start_height_m: 0.0,
            timing: Timing::default(),
            status: Status::default(),
        }
    }

    #[must_use]
    pub fn params(&self) -> &EstimatorParams {
        &self.p
    }

    /// The vehicle starts `height_m` above the origin (a flight that starts in the air, as
    /// `sim`'s scenarios do); a vehicle on the ground starts at 0, the default.
    pub fn start_at_height(&mut self, height_m: f64) {
        if self.earth_field_ned.is_none() && height_m.is_finite() {
            self.start_height_m = height_m;
        }
    }

    /// New figures; the state and the queued samples are kept.
    pub fn set_params(&mut self, p: EstimatorParams) {
        self.p = p;
        if self.earth_field_ned.is_some() {
            self.earth_field_ned = Some(p.earth_field_ned());
        }
    }

    /// How far behind the present the filter runs, µs.
    fn horizon_delay_us(&self) -> u64 {
        let d = self
            .p
            .gps_delay_s
            .max(self.p.baro_delay_s)
            .max(self.p.mag_delay_s);
        (d * 1e6).round() as u64
    }

    /// A GNSS solution, received at `g.time_us` (it describes `EKF2_GPS_DELAY` earlier).
    pub fn gnss(&mut self, mut g: GnssSample) {
        if !g.usable() {
            return;
        }
        g.time_us = g
            .time_us
            .saturating_sub((self.p.gps_delay_s * 1e6).round() as u64);
        self.gnss_queue.push_back(g);
    }

    /// A pitot airspeed at `time_us` (finite, non-negative; others ignored).
    pub fn airspeed(&mut self, airspeed_mps: f64, time_us: u64) {
        if airspeed_mps.is_finite() && airspeed_mps >= 0.0 {
            self.airspeed = Some((airspeed_mps, time_us));
        }
    }

    pub fn baro(&mut self, mut b: BaroSample) {
        if !(-1_000.0..=20_000.0).contains(&b.alt_amsl_m) {
            return;
        }
        b.time_us = b
            .time_us
            .saturating_sub((self.p.baro_delay_s * 1e6).round() as u64);
        self.baro_queue.push_back(b);
    }

    pub fn mag(&mut self, mut m: MagSample) {
        // Earth's field is under 0.7 G; beyond a few gauss it is no compass reading.
        if !(m.field_frd_gauss.iter().all(|v| v.is_finite()) && m.field_frd_gauss.norm() < 4.0) {
            return;
        }
        m.time_us = m
            .time_us
            .saturating_sub((self.p.mag_delay_s * 1e6).round() as u64);
        self.mag_queue.push_back(m);
    }

    /// An IMU sample: the output predictor moves to its time, the filter to its horizon.
    pub fn imu(&mut self, s: ImuSample) {
        if !s.finite() || self.latest_imu.is_some_and(|l| s.time_us <= l.time_us) {
            return;
        }
        let raw = s.saturated();
        // A sample reads the rates at its instant; over the interval before it the filter
        // integrates the mean of it and the one before (trapezoidal: no half-step lag in a
        // manoeuvre).
        let s = match self.latest_imu {
            Some(prev) => ImuSample {
                gyro_frd_rps: (prev.gyro_frd_rps + raw.gyro_frd_rps) * 0.5,
                accel_frd_mps2: (prev.accel_frd_mps2 + raw.accel_frd_mps2) * 0.5,
                ..raw
            },
            None => raw,
        };
        self.latest_imu = Some(raw);
        self.imu_queue.push_back(s);
        self.predict_output(&s);
        let delay = self.horizon_delay_us();
        while let Some(front) = self.imu_queue.front().copied() {
            if front.time_us + delay > s.time_us {
                break;
            }
            self.imu_queue.pop_front();
            self.advance_horizon(&front);
        }
        // Bound every queue (a sensor that only ever arrives, say, without an IMU horizon).
        self.gnss_queue.truncate(64);
        self.baro_queue.truncate(256);
        self.mag_queue.truncate(256);
    }

    /// The filter takes one IMU sample at its horizon, predicts when enough has accumulated,
    /// and fuses what has come due.
    fn advance_horizon(&mut self, s: &ImuSample) {
        self.horizon_us = s.time_us;
        if self.filter.is_none() {
            self.try_align(s);
            return;
        }
        self.accum.delta_angle_rad += s.gyro_frd_rps * s.dt_s;
        self.accum.delta_vel_mps += s.accel_frd_mps2 * s.dt_s;
        self.accum.dt_s += s.dt_s;
        // Predict every EKF2_PREDICT_US, and at any sample a measurement is due at: it is then
        // fused against the state of its own instant, not one up to a predict period later
        // (in a manoeuvre that lag is a velocity error the covariance does not hold).
        let h = self.horizon_us;
        let measured = any_due(&self.gnss_queue, h)
            || any_due(&self.baro_queue, h)
            || any_due(&self.mag_queue, h);
        if self.accum.dt_s + 0.5 * s.dt_s < self.p.predict_period_s && !measured {
            return;
        }
        let a = std::mem::take(&mut self.accum);
        let noise = self.p.process_noise();
        if let Some(f) = self.filter.as_mut() {
            f.predict(&a.delta_angle_rad, &a.delta_vel_mps, a.dt_s, &noise);
        }
        self.filter_us = s.time_us;
        // A filter gone numerically wrong aligns again rather than fly on nonsense.
        if !self.filter.as_ref().is_some_and(Eskf::healthy) || !self.output_finite() {
            self.realign();
            return;
        }
        self.fuse_due();
        self.correct_output(a.dt_s);
        self.update_status();
    }

    /// Aligns at the horizon once a GNSS fix, a magnetometer reading and a baro reading have
    /// come due: tilt from the accelerometer, heading from the magnetometer, position and
    /// velocity from the GNSS, height 0 at the baro's reading.
    fn try_align(&mut self, s: &ImuSample) {
        let h = self.horizon_us;
        let due = |t: u64| t <= h;
        let gnss = take_due(&mut self.gnss_queue, h).last().copied();
        let mags = take_due(&mut self.mag_queue, h);
        if let Some(m) = mags.last() {
            self.last_mag = Some(*m);
        }
        // Height 0: the mean of the readings before the first alignment (a realignment in
        // flight keeps it).
        let first = self.earth_field_ned.is_none();
        for b in take_due(&mut self.baro_queue, h) {
            if first {
                self.baro_before.0 += b.alt_amsl_m;
                self.baro_before.1 += 1;
            }
        }
        let (sum, n) = self.baro_before;
        if first && n < BARO_READINGS_TO_ALIGN {
            return;
        }
        if first {
            self.baro_origin_m = Some(sum / f64::from(n) - self.start_height_m);
        }
        let (Some(g), Some(m), Some(_)) = (gnss, self.last_mag, self.baro_origin_m) else {
            return;
        };
        debug_assert!(due(g.time_us));
        let f = -s.accel_frd_mps2;
        let roll = f.y.atan2(f.z);
        let pitch = (-f.x).atan2(f.y.hypot(f.z));
        let tilt = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
        let yaw = self.mag_heading(&tilt, &m.field_frd_gauss);
        let x = Nominal {
            pos_ned_m: Vector3::new(g.pos_ned_m.x, g.pos_ned_m.y, -self.start_height_m),
            vel_ned_mps: g.vel_ned_mps,
            attitude: UnitQuaternion::from_euler_angles(roll, pitch, yaw),
            gyro_bias_rps: Vector3::zeros(),
            accel_bias_mps2: Vector3::zeros(),
            gnss_bias_ned_m: Vector3::zeros(),
        };
        let [sp, sv, st, sh, sg, sa] = INIT_SIGMA;
        let mut sigma = Row::zeros();
        for i in 0..3 {
            sigma[POS + i] = sp;
            sigma[VEL + i] = sv;
            sigma[ATT + i] = if i == 2 { sh } else { st };
            sigma[GYRO_BIAS + i] = sg;
            sigma[ACCEL_BIAS + i] = sa;
            sigma[GNSS_BIAS + i] = self.p.gnss_bias_sigma_m;
        }
        // Height 0 is the mean of the readings so far: that is how well it is known.
        sigma[POS + 2] = self.p.baro_noise_m / f64::from(self.baro_before.1.max(1)).sqrt();
        self.filter = Some(Eskf::new(x, &sigma));
        self.earth_field_ned = Some(self.p.earth_field_ned());
        self.filter_us = h;
        self.status.aligned = true;
        // The output predictor starts at the horizon and catches up through the queue.
        self.output = Some(Output {
            time_us: h,
            pos_ned_m: x.pos_ned_m,
            vel_ned_mps: x.vel_ned_mps,
            attitude: x.attitude,
        });
        self.out_buf.clear();
        self.out_buf.extend(self.output);
        let queued: Vec<ImuSample> = self.imu_queue.iter().copied().collect();
        for q in &queued {
            self.predict_output(q);
        }
        self.update_status();
    }

    fn output_finite(&self) -> bool {
        self.output.is_some_and(|o| {
            o.pos_ned_m
                .iter()
                .chain(o.vel_ned_mps.iter())
                .all(|v| v.is_finite())
                && o.attitude.coords.iter().all(|v| v.is_finite())
        })
    }

    /// Back to before alignment (the counters kept).
    fn realign(&mut self) {
        self.filter = None;
        self.output = None;
        self.out_buf.clear();
        self.accum = Accum::default();
        let s = &mut self.status;
        s.aligned = false;
        s.attitude_valid = false;
        s.velocity_horiz_valid = false;
        s.velocity_vert_valid = false;
        s.pos_horiz_valid = false;
        s.pos_vert_valid = false;
        s.resets += 1;
    }

    /// The heading the magnetometer gives at attitude `att`'s tilt (yaw taken as 0 in `att`'s
    /// frame first).
    fn mag_heading(&self, att: &UnitQuaternion<f64>, field_frd: &Vector3<f64>) -> f64 {
        let m = att * field_frd;
        let (_, _, yaw) = att.euler_angles();
        wrap_pi(yaw + self.p.mag_decl_rad - m.y.atan2(m.x))
    }

    /// The output predictor integrates one sample with the filter's biases.
    fn predict_output(&mut self, s: &ImuSample) {
        let (Some(o), Some(f)) = (self.output.as_mut(), self.filter.as_ref()) else {
            return;
        };
        let da = (s.gyro_frd_rps - f.x.gyro_bias_rps) * s.dt_s;
        let dv = (s.accel_frd_mps2 - f.x.accel_bias_mps2) * s.dt_s;
        let mid = o.attitude * UnitQuaternion::from_scaled_axis(da * 0.5);
        let dv_ned = mid * dv + GRAVITY_NED_MPS2 * s.dt_s;
        o.pos_ned_m += (o.vel_ned_mps + dv_ned * 0.5) * s.dt_s;
        o.vel_ned_mps += dv_ned;
        let turned = o.attitude * UnitQuaternion::from_scaled_axis(da);
        o.attitude = UnitQuaternion::new_normalize(*turned.quaternion());
        o.time_us = s.time_us;
        self.out_buf.push_back(*o);
    }

    /// Pulls the output predictor towards the filter: the error at the horizon, a fraction
    /// of it per update, applied to the present and every buffered state alike.
    fn correct_output(&mut self, dt_s: f64) {
        let Some(f) = self.filter.as_ref() else {
            return;
        };
        while self
            .out_buf
            .get(1)
            .is_some_and(|o| o.time_us <= self.horizon_us)
        {
            self.out_buf.pop_front();
        }
        let Some(at) = self.out_buf.front().copied() else {
            return;
        };
        let k_att = (dt_s / self.p.tau_vel_s).min(1.0);
        let k_vel = (dt_s / self.p.tau_vel_s).min(1.0);
        let k_pos = (dt_s / self.p.tau_pos_s).min(1.0);
        // World-frame rotation from the output's attitude to the filter's.
        let turn = UnitQuaternion::from_scaled_axis(
            (f.x.attitude * at.attitude.inverse()).scaled_axis() * k_att,
        );
        let dv = (f.x.vel_ned_mps - at.vel_ned_mps) * k_vel;
        let dp = (f.x.pos_ned_m - at.pos_ned_m) * k_pos;
        for o in self.out_buf.iter_mut().chain(self.output.iter_mut()) {
            o.attitude = UnitQuaternion::new_normalize(*(turn * o.attitude).quaternion());
            o.vel_ned_mps += dv;
            o.pos_ned_m += dp;
        }
    }

    /// The present estimate, once aligned: the output predictor's state with the latest
    /// bias-corrected rates and specific force.
    #[must_use]
    pub fn estimate(&self) -> Option<VehicleState> {
        let (o, f, s) = (self.output?, self.filter.as_ref()?, self.latest_imu?);
        Some(VehicleState {
            time_us: s.time_us,
            pos_ned_m: o.pos_ned_m,
            vel_ned_mps: o.vel_ned_mps,
            attitude: o.attitude,
            rate_frd_rps: s.gyro_frd_rps - f.x.gyro_bias_rps,
            specific_force_frd_mps2: s.accel_frd_mps2 - f.x.accel_bias_mps2,
            landed: false,
            // A pitot silent for over half a second reads nothing.
            airspeed_mps: self
                .airspeed
                .filter(|(_, t)| s.time_us.saturating_sub(*t) <= AIRSPEED_STALE_US)
                .map(|(a, _)| a),
        })
    }

    /// The filter's own (delayed) state and covariance, for checks against the truth.
    #[must_use]
    pub fn filter(&self) -> Option<(&Eskf, u64)> {
        self.filter.as_ref().map(|f| (f, self.filter_us))
    }

    #[must_use]
    pub fn status(&self) -> Status {
        self.status
    }

    /// Turns the heading by `delta_rad` (the covariance kept): a heading error to recover
    /// from, as after a magnetic disturbance at alignment.
    pub fn perturb_heading(&mut self, delta_rad: f64) {
        let turn = UnitQuaternion::from_euler_angles(0.0, 0.0, delta_rad);
        if let Some(f) = self.filter.as_mut() {
            f.x.attitude = turn * f.x.attitude;
        }
        for o in self.out_buf.iter_mut().chain(self.output.iter_mut()) {
            o.attitude = turn * o.attitude;
        }
    }

    /// Fuses every measurement the horizon has reached, oldest sensor queue first.
    fn fuse_due(&mut self) {
        let h = self.horizon_us;
        for g in take_due(&mut self.gnss_queue, h) {
            self.fuse_gnss(&g);
        }
        for b in take_due(&mut self.baro_queue, h) {
            self.fuse_baro(&b);
        }
        for m in take_due(&mut self.mag_queue, h) {
            self.last_mag = Some(m);
            self.fuse_mag(&m);
        }
        self.fuse_fake_position();
    }

    fn update_status(&mut self) {
        let Some(f) = self.filter.as_ref() else {
            return;
        };
        let h = self.horizon_us;
        let recent = |t: Option<u64>| {
            t.is_some_and(|t| (h.saturating_sub(t)) as f64 * 1e-6 <= self.p.noaid_timeout_s)
        };
        let s = &mut self.status;
        let tilt_sigma = f.sigma(ATT).hypot(f.sigma(ATT + 1));
        s.attitude_valid = f.healthy() && tilt_sigma < 0.1;
        let gnss = recent(self.timing.gnss_fused_us);
        s.pos_horiz_valid = s.attitude_valid && gnss && self.p.gps_ctrl & 1 != 0;
        s.velocity_horiz_valid = s.attitude_valid && gnss;
        s.velocity_vert_valid = s.attitude_valid && (gnss || recent(self.timing.baro_fused_us));
        // PX4's: the height is valid on its reference, or on the GNSS it falls back to.
        s.pos_vert_valid = s.attitude_valid
            && (recent(self.timing.baro_fused_us) || recent(self.timing.gnss_alt_fused_us));
        s.pos_horiz_accuracy_m = f.sigma(POS).hypot(f.sigma(POS + 1));
        s.pos_vert_accuracy_m = f.sigma(POS + 2);
    }
}

/// Takes from `q` the samples whose time the horizon `h` has reached (the queues are in time
/// order).
/// Whether the oldest of `q` is due at the horizon `h`.
fn any_due<T: sample::Timed>(q: &VecDeque<T>, h: u64) -> bool {
    q.front().is_some_and(|s| s.time_us() <= h)
}

fn take_due<T: sample::Timed + Copy>(q: &mut VecDeque<T>, h: u64) -> Vec<T> {
    let mut out = Vec::new();
    while any_due(q, h) {
        out.extend(q.pop_front());
    }
    out
}

#[cfg(test)]
mod tests;
