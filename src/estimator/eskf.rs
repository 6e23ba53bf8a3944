//! The error-state Kalman filter's core: a nominal state (position, velocity, attitude, gyro and
//! accelerometer biases) propagated with the IMU's delta angle and delta velocity, a 15-state
//! error covariance, and scalar measurement updates injected straight into the nominal state.
//! Pure and allocation-free; the delayed-time bookkeeping is [`super::Estimator`]'s.
//!
//! Error state `δx = [δp δv δθ δb_g δb_a δb_gnss]` (NED m, NED m/s, body rad, rad/s, m/s², NED
//! m), with the true attitude `q = q̂ ⊗ Exp(δθ)`. `b_gnss` is the GNSS position's slowly
//! varying error (a first-order Gauss-Markov process, σ and τ from `EKF2_GPSB_*`): modelled,
//! the position's covariance says how well the filter really knows where it is (a GNSS error
//! treated as white made it overconfident). Its continuous dynamics (Solà, "Quaternion kinematics for the
//! error-state Kalman filter", 2017, §5.3.3, local attitude error):
//!
//! ```text
//! δṗ = δv
//! δv̇ = −R [f − b_a]× δθ − R δb_a − R w_a
//! δθ̇ = −[ω − b_g]× δθ − δb_g − w_g
//! δḃ_g = w_bg,  δḃ_a = w_ba,  δḃ_gnss = −δb_gnss / τ + w_b
//! ```
//!
//! discretised over a prediction of length `dt` as `Φ = I + F dt` (the attitude block exactly
//! `Exp(−δθ_imu)`), with `Q` from the noise densities.

use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

/// Error-state dimension.
pub const N: usize = 18;
pub type Cov = SMatrix<f64, N, N>;
pub type Row = SVector<f64, N>;

/// Offsets of the blocks in the error state.
pub const POS: usize = 0;
pub const VEL: usize = 3;
pub const ATT: usize = 6;
pub const GYRO_BIAS: usize = 9;
pub const ACCEL_BIAS: usize = 12;
pub const GNSS_BIAS: usize = 15;

/// Gravity, NED, m/s².
pub const GRAVITY_NED_MPS2: Vector3<f64> = Vector3::new(0.0, 0.0, 9.806_65);

/// The process noise, as densities (continuous time).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ProcessNoise {
    /// Gyro white noise, rad/s/√Hz.
    pub gyro: f64,
    /// Accelerometer white noise, m/s²/√Hz.
    pub accel: f64,
    /// Gyro bias random walk, rad/s/√s.
    pub gyro_bias: f64,
    /// Accelerometer bias random walk, m/s²/√s.
    pub accel_bias: f64,
    /// The GNSS error's standard deviation (m) and correlation time (s); σ 0: no such error.
    pub gnss_bias_sigma_m: f64,
    pub gnss_bias_tau_s: f64,
}

/// The nominal state.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Nominal {
    pub pos_ned_m: Vector3<f64>,
    pub vel_ned_mps: Vector3<f64>,
    /// Body (FRD) to NED.
    pub attitude: UnitQuaternion<f64>,
    pub gyro_bias_rps: Vector3<f64>,
    pub accel_bias_mps2: Vector3<f64>,
    /// The GNSS position's error, NED m.
    pub gnss_bias_ned_m: Vector3<f64>,
}

/// The filter: nominal state and error covariance.
#[derive(Clone, Debug, PartialEq)]
pub struct Eskf {
    pub x: Nominal,
    pub p: Cov,
}

/// What one scalar update did.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Fused {
    pub innovation: f64,
    pub innovation_var: f64,
    /// `y² / (gate² S)`: above 1, the measurement was rejected.
    pub test_ratio: f64,
    pub accepted: bool,
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

fn block_rows(m: &Cov, at: usize) -> SMatrix<f64, 3, N> {
    m.fixed_rows::<3>(at).into_owned()
}

/// The IMU's increments over one prediction, bias-corrected.
struct Increment {
    rot: Matrix3<f64>,
    /// Exp(−dθ)'s matrix: the attitude error's transition.
    att_transition: Matrix3<f64>,
    dv_skew: Matrix3<f64>,
    dt: f64,
    /// The GNSS error's decay over the step, e^(−dt/τ).
    gnss_decay: f64,
}

/// `Φ M` for the filter's sparse transition, in place (rows of `M` in 3-row blocks).
fn transition_rows(m: &mut Cov, inc: &Increment) {
    let pos = block_rows(m, POS);
    let vel = block_rows(m, VEL);
    let att = block_rows(m, ATT);
    let gb = block_rows(m, GYRO_BIAS);
    let ab = block_rows(m, ACCEL_BIAS);
    m.fixed_rows_mut::<3>(POS).copy_from(&(pos + vel * inc.dt));
    let r_dv = -inc.rot * inc.dv_skew;
    m.fixed_rows_mut::<3>(VEL)
        .copy_from(&(vel + r_dv * att - inc.rot * ab * inc.dt));
    m.fixed_rows_mut::<3>(ATT)
        .copy_from(&(inc.att_transition * att - gb * inc.dt));
    let nb = block_rows(m, GNSS_BIAS) * inc.gnss_decay;
    m.fixed_rows_mut::<3>(GNSS_BIAS).copy_from(&nb);
}

impl Eskf {
    /// A filter at `x` with standard deviations `sigma` per error-state element.
    #[must_use]
    pub fn new(x: Nominal, sigma: &Row) -> Eskf {
        Eskf {
            x,
            p: Cov::from_diagonal(&sigma.component_mul(sigma)),
        }
    }

    /// Propagates over `dt_s` with the IMU's delta angle (rad) and delta velocity (m/s), body.
    pub fn predict(
        &mut self,
        delta_angle_rad: &Vector3<f64>,
        delta_vel_mps: &Vector3<f64>,
        dt_s: f64,
        q: &ProcessNoise,
    ) {
        if dt_s <= 0.0 {
            return;
        }
        let da = delta_angle_rad - self.x.gyro_bias_rps * dt_s;
        let dv = delta_vel_mps - self.x.accel_bias_mps2 * dt_s;
        let rot = self.x.attitude.to_rotation_matrix().into_inner();
        // Velocity and position with the mid-interval rotation (half the delta angle).
        let rot_mid = rot * UnitQuaternion::from_scaled_axis(da * 0.5).to_rotation_matrix();
        let dv_ned = rot_mid * dv + GRAVITY_NED_MPS2 * dt_s;
        self.x.pos_ned_m += (self.x.vel_ned_mps + dv_ned * 0.5) * dt_s;
        self.x.vel_ned_mps += dv_ned;
        let gnss_decay = if q.gnss_bias_tau_s > 0.0 {
            (-dt_s / q.gnss_bias_tau_s).exp()
        } else {
            1.0
        };
        self.x.gnss_bias_ned_m *= gnss_decay;
        let turn = UnitQuaternion::from_scaled_axis(da);
        self.x.attitude = UnitQuaternion::new_normalize(*(self.x.attitude * turn).quaternion());
        let inc = Increment {
            rot,
            att_transition: turn.inverse().to_rotation_matrix().into_inner(),
            dv_skew: skew(&dv),
            dt: dt_s,
            gnss_decay,
        };
        // P' = Φ (Φ P)ᵀ (P symmetric), each Φ applied block-sparse.
        let mut m = self.p;
        transition_rows(&mut m, &inc);
        let mut mt = m.transpose();
        transition_rows(&mut mt, &inc);
        self.p = mt;
        let var = |density: f64| density * density * dt_s;
        for i in 0..3 {
            self.p[(VEL + i, VEL + i)] += var(q.accel);
            self.p[(ATT + i, ATT + i)] += var(q.gyro);
            self.p[(GYRO_BIAS + i, GYRO_BIAS + i)] += var(q.gyro_bias);
            self.p[(ACCEL_BIAS + i, ACCEL_BIAS + i)] += var(q.accel_bias);
            self.p[(GNSS_BIAS + i, GNSS_BIAS + i)] +=
                q.gnss_bias_sigma_m.powi(2) * (1.0 - gnss_decay * gnss_decay);
        }
    }

    /// A scalar measurement with Jacobian `h`, innovation `y` (measured − predicted) and
    /// variance `r`, gated at `gate` standard deviations: fused (and injected) if it passes.
    pub fn fuse(&mut self, h: &Row, y: f64, r: f64, gate: f64) -> Fused {
        let ph = self.p * h;
        let s = h.dot(&ph) + r;
        let test_ratio = if s > 0.0 {
            y * y / (gate * gate * s)
        } else {
            f64::INFINITY
        };
        let accepted = y.is_finite() && s.is_finite() && s > 0.0 && test_ratio <= 1.0;
        if accepted {
            let k = ph / s;
            self.inject(&(k * y));
            self.p -= k * ph.transpose();
            self.p = (self.p + self.p.transpose()) * 0.5;
        }
        Fused {
            innovation: y,
            innovation_var: s,
            test_ratio,
            accepted,
        }
    }

    /// Moves the nominal state by an error-state correction.
    pub fn inject(&mut self, dx: &Row) {
        let v3 = |at: usize| Vector3::new(dx[at], dx[at + 1], dx[at + 2]);
        self.x.pos_ned_m += v3(POS);
        self.x.vel_ned_mps += v3(VEL);
        let turned = self.x.attitude * UnitQuaternion::from_scaled_axis(v3(ATT));
        self.x.attitude = UnitQuaternion::new_normalize(*turned.quaternion());
        self.x.gyro_bias_rps += v3(GYRO_BIAS);
        self.x.accel_bias_mps2 += v3(ACCEL_BIAS);
        self.x.gnss_bias_ned_m += v3(GNSS_BIAS);
    }

    /// The Jacobian of the NED heading (yaw) with respect to the local attitude error: the
    /// world-frame z component of `R δθ`.
    #[must_use]
    pub fn heading_row(&self) -> Row {
        let r = self.x.attitude.to_rotation_matrix();
        let mut h = Row::zeros();
        for i in 0..3 {
            h[ATT + i] = r[(2, i)];
        }
        h
    }

    /// Standard deviation of error-state element `i`.
    #[must_use]
    pub fn sigma(&self, i: usize) -> f64 {
        self.p[(i, i)].max(0.0).sqrt()
    }

    /// Sets the world-frame heading to `yaw_rad` (roll and pitch kept) and its variance to
    /// `sigma_rad²`, decorrelated from the rest: a heading reset.
    pub fn reset_heading(&mut self, yaw_rad: f64, sigma_rad: f64) {
        let (roll, pitch, _) = self.x.attitude.euler_angles();
        self.x.attitude = UnitQuaternion::from_euler_angles(roll, pitch, yaw_rad);
        // The heading direction in the local error (body) frame.
        let h = self.heading_row();
        let axis = Vector3::new(h[ATT], h[ATT + 1], h[ATT + 2]);
        let var = sigma_rad * sigma_rad;
        // Remove the old heading variance, put the new one, no cross terms along that axis.
        let proj = axis * axis.transpose();
        let keep = Matrix3::identity() - proj;
        let mut t = Cov::identity();
        t.fixed_view_mut::<3, 3>(ATT, ATT).copy_from(&keep);
        self.p = t * self.p * t.transpose();
        let mut add = self.p.fixed_view_mut::<3, 3>(ATT, ATT);
        add += proj * var;
    }

    /// Sets position and velocity (a reset to a measurement), their variances to `pos_var` and
    /// `vel_var`, decorrelated from the rest.
    pub fn reset_pos_vel(
        &mut self,
        pos_ned_m: Vector3<f64>,
        vel_ned_mps: Vector3<f64>,
        pos_var: f64,
        vel_var: f64,
    ) {
        self.x.pos_ned_m = pos_ned_m;
        self.x.vel_ned_mps = vel_ned_mps;
        for i in 0..6 {
            for j in 0..N {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
        }
        for i in 0..3 {
            self.p[(POS + i, POS + i)] = pos_var;
            self.p[(VEL + i, VEL + i)] = vel_var;
        }
    }

    /// Whether the covariance is still a covariance (finite, non-negative diagonal).
    #[must_use]
    pub fn healthy(&self) -> bool {
        (0..N).all(|i| self.p[(i, i)].is_finite() && self.p[(i, i)] >= 0.0)
    }
}

/// A row with a one at element `at`: the Jacobian of that error-state element.
#[must_use]
pub fn unit_row(at: usize) -> Row {
    let mut h = Row::zeros();
    h[at] = 1.0;
    h
}

/// The attitude error between two attitudes as a rotation vector in `a`'s body frame:
/// `b = a ⊗ Exp(e)`.
#[must_use]
pub fn attitude_error(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> Vector3<f64> {
    (a.inverse() * b).scaled_axis()
}
