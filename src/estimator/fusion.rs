//! The estimator's measurement updates: GNSS (gated by group, reset after a run of
//! rejections), barometric height, the magnetometer's field (a heading reset after a run of
//! rejections).

use nalgebra::Vector3;

use super::eskf::{ATT, Eskf, GNSS_BIAS, Nominal, POS, Row, VEL, unit_row};
use super::{BaroSample, Estimator, GnssSample, INIT_SIGMA, MagSample, RESET_AFTER_S};

/// No baro fused for this long, the GNSS altitude is (PX4's fallback from a failed height
/// reference), us.
const BARO_LOST_US: u64 = 1_000_000;

/// How often the fake position is fused while unaided, µs of horizon time (PX4 fuses it at
/// its filter's update rate; its noise is per fusion, so the rate is part of the tuning).
pub const FAKE_POS_PERIOD_US: u64 = 20_000;

impl Estimator {
    pub(super) fn fuse_gnss(&mut self, g: &GnssSample) {
        let Some(f) = self.filter.as_mut() else {
            return;
        };
        let p = &self.p;
        // With the GNSS's slow error modelled, only its white part is measurement noise; else
        // the receiver's accuracy, at least EKF2_GPS_P_NOISE.
        let (r_pos, r_alt) = if p.gnss_bias_sigma_m > 0.0 {
            (p.gps_pos_noise_m.powi(2), (1.5 * p.gps_pos_noise_m).powi(2))
        } else {
            (
                p.gps_pos_noise_m.max(g.eph_m).powi(2),
                (1.5 * p.gps_pos_noise_m).max(g.epv_m).powi(2),
            )
        };
        let r_vel = p.gps_vel_noise_mps.powi(2);
        let pos = g.pos_ned_m;
        let vel = g.vel_ned_mps;
        let mut rejected = false;
        let mut fused = false;
        if p.gps_ctrl & 1 != 0 {
            let (ok, ratio) =
                fuse_group(f, &[(POS, pos.x), (POS + 1, pos.y)], r_pos, p.gps_pos_gate);
            self.status.pos_horiz_ratio = ratio;
            (rejected, fused) = (rejected | !ok, fused | ok);
        }
        // The GNSS altitude: with EKF2_GPS_CTRL bit 1, as the height reference
        // (EKF2_HGT_REF 1), or, PX4's fallback, while the baro has not been fused for a second.
        let baro_lost = self
            .timing
            .baro_fused_us
            .is_some_and(|t| g.time_us.saturating_sub(t) > BARO_LOST_US);
        if p.gps_ctrl & 2 != 0 || p.hgt_ref == 1 || baro_lost {
            let (ok, ratio) = fuse_group(f, &[(POS + 2, pos.z)], r_alt, p.gps_pos_gate);
            self.status.pos_vert_ratio = ratio;
            (rejected, fused) = (rejected | !ok, fused | ok);
            if ok {
                self.timing.gnss_alt_fused_us = Some(g.time_us);
            }
        }
        if p.gps_ctrl & 4 != 0 {
            let comps = [(VEL, vel.x), (VEL + 1, vel.y), (VEL + 2, vel.z)];
            let (ok, ratio) = fuse_group(f, &comps, r_vel, p.gps_vel_gate);
            self.status.vel_ratio = ratio;
            (rejected, fused) = (rejected | !ok, fused | ok);
        }
        self.status.gps_glitch = rejected;
        if fused {
            self.timing.gnss_fused_us = Some(g.time_us);
        }
        if !rejected {
            self.timing.gnss_rejected_since_us = None;
            return;
        }
        self.status.rejected_gnss += 1;
        let since = *self.timing.gnss_rejected_since_us.get_or_insert(g.time_us);
        if (g.time_us - since) as f64 * 1e-6 >= RESET_AFTER_S {
            let v = if p.gps_ctrl & 4 != 0 {
                vel
            } else {
                f.x.vel_ned_mps
            };
            let z = if p.gps_ctrl & 2 != 0 {
                pos.z
            } else {
                f.x.pos_ned_m.z
            };
            // To the fix less the GNSS error the filter believes in (the reset's variance
            // the receiver's accuracy).
            let b = f.x.gnss_bias_ned_m;
            let var = g.eph_m.max(p.gps_pos_noise_m).powi(2);
            f.reset_pos_vel(Vector3::new(pos.x - b.x, pos.y - b.y, z), v, var, r_vel);
            self.status.resets += 1;
            self.timing.gnss_rejected_since_us = None;
            self.timing.gnss_fused_us = Some(g.time_us);
        }
    }

    /// PX4's fake position: once a filter that had GNSS has gone EKF2_NOAID_TOUT without it,
    /// the position it had then is fused as a measurement with EKF2_NOAID_NOISE, every
    /// [`FAKE_POS_PERIOD_US`] of horizon time, until GNSS is fused again. It keeps the
    /// velocity near zero on average, and so the tilt observable: dead reckoning on the IMU
    /// alone runs away within a minute. The status still says the position is not valid.
    pub(super) fn fuse_fake_position(&mut self) {
        let h = self.horizon_us;
        let Some(gnss_us) = self.timing.gnss_fused_us else {
            return;
        };
        if h.saturating_sub(gnss_us) as f64 * 1e-6 <= self.p.noaid_timeout_s {
            self.timing.fake_pos_ne_m = None;
            return;
        }
        let Some(f) = self.filter.as_mut() else {
            return;
        };
        if self
            .timing
            .fake_fused_us
            .is_some_and(|t| h.saturating_sub(t) < FAKE_POS_PERIOD_US)
        {
            return;
        }
        let (n, e) = *self
            .timing
            .fake_pos_ne_m
            .get_or_insert((f.x.pos_ned_m.x, f.x.pos_ned_m.y));
        let r = self.p.noaid_noise_m.powi(2);
        f.fuse(&unit_row(POS), n - f.x.pos_ned_m.x, r, f64::INFINITY);
        f.fuse(&unit_row(POS + 1), e - f.x.pos_ned_m.y, r, f64::INFINITY);
        self.timing.fake_fused_us = Some(h);
    }

    pub(super) fn fuse_baro(&mut self, b: &BaroSample) {
        let (Some(f), Some(origin)) = (self.filter.as_mut(), self.baro_origin_m) else {
            return;
        };
        let height = b.alt_amsl_m - origin;
        let y = height + f.x.pos_ned_m.z;
        let h = -unit_row(POS + 2);
        let fused = f.fuse(&h, y, self.p.baro_noise_m.powi(2), self.p.baro_gate);
        if fused.accepted {
            self.timing.baro_fused_us = Some(b.time_us);
        } else {
            self.status.rejected_baro += 1;
        }
    }

    /// The field's three axes, `m_b = Rᵀ m_n`, Jacobian `[m̂_b]×` in the attitude error (so a
    /// tilt error and the heading share the vertical field's evidence, as EKF2's 3D fusion).
    pub(super) fn fuse_mag(&mut self, m: &MagSample) {
        let (Some(f), Some(earth)) = (self.filter.as_mut(), self.earth_field_ned) else {
            return;
        };
        let r = self.p.mag_noise_gauss.powi(2);
        let gate = self.p.mag_gate;
        let predicted = f.x.attitude.inverse() * earth;
        let worst = (0..3)
            .map(|i| {
                let h = mag_row(&predicted, i);
                let y = m.field_frd_gauss[i] - predicted[i];
                y * y / (gate * gate * (h.dot(&(f.p * h)) + r))
            })
            .fold(0.0, f64::max);
        self.status.mag_ratio = worst;
        if worst <= 1.0 {
            for i in 0..3 {
                let predicted = f.x.attitude.inverse() * earth;
                let y = m.field_frd_gauss[i] - predicted[i];
                f.fuse(&mag_row(&predicted, i), y, r, f64::INFINITY);
            }
            self.timing.mag_rejected_since_us = None;
            return;
        }
        self.status.rejected_mag += 1;
        let since = *self.timing.mag_rejected_since_us.get_or_insert(m.time_us);
        if (m.time_us - since) as f64 * 1e-6 >= RESET_AFTER_S {
            let att = f.x.attitude;
            let heading = self.mag_heading(&att, &m.field_frd_gauss);
            if let Some(f) = self.filter.as_mut() {
                f.reset_heading(heading, INIT_SIGMA[3]);
            }
            self.status.resets += 1;
            self.timing.mag_rejected_since_us = None;
        }
    }
}

/// Row `i` of the field's Jacobian in the attitude error: `[m̂_b]×`'s row `i`.
fn mag_row(predicted_frd: &Vector3<f64>, i: usize) -> Row {
    let m = predicted_frd;
    let skew = [[0.0, -m.z, m.y], [m.z, 0.0, -m.x], [-m.y, m.x, 0.0]];
    let mut h = Row::zeros();
    for (k, v) in skew[i].iter().enumerate() {
        h[ATT + k] = *v;
    }
    h
}

/// What the GNSS measures of error-state element `i` (position or velocity), as the nominal
/// state predicts it, and its Jacobian: a position is the position plus the GNSS's error.
fn gnss_component(x: &Nominal, i: usize) -> (f64, Row) {
    let mut h = unit_row(i);
    if i < VEL {
        h[GNSS_BIAS + i - POS] = 1.0;
        (x.pos_ned_m[i - POS] + x.gnss_bias_ned_m[i - POS], h)
    } else {
        (x.vel_ned_mps[i - VEL], h)
    }
}

/// Gates a group of GNSS measurements `(error-state index, measured value)` as one (each
/// component's innovation against its own variance), then fuses them one by one, each
/// innovation taken after the previous component's correction. Whether the group was fused,
/// and its largest test ratio.
fn fuse_group(f: &mut Eskf, comps: &[(usize, f64)], r: f64, gate: f64) -> (bool, f64) {
    let worst = comps
        .iter()
        .map(|&(i, z)| {
            let (predicted, h) = gnss_component(&f.x, i);
            let y = z - predicted;
            y * y / (gate * gate * (h.dot(&(f.p * h)) + r))
        })
        .fold(0.0, f64::max);
    // A NaN ratio (a NaN measurement) is rejected too.
    if worst.is_nan() || worst > 1.0 {
        return (false, worst);
    }
    for &(i, z) in comps {
        let (predicted, h) = gnss_component(&f.x, i);
        f.fuse(&h, z - predicted, r, f64::INFINITY);
    }
    (true, worst)
}
