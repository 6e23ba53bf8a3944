//! [`Status`]: the estimator's health as ESTIMATOR_STATUS reports it.

/// The estimator's health and innovation figures (ESTIMATOR_STATUS).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Status {
    pub aligned: bool,
    pub attitude_valid: bool,
    pub velocity_horiz_valid: bool,
    pub velocity_vert_valid: bool,
    pub pos_horiz_valid: bool,
    pub pos_vert_valid: bool,
    /// The last GNSS measurement was rejected.
    pub gps_glitch: bool,
    /// Largest test ratios of the last fusion of each kind (above 1: rejected).
    pub vel_ratio: f64,
    pub pos_horiz_ratio: f64,
    pub pos_vert_ratio: f64,
    pub mag_ratio: f64,
    /// 1 σ, m.
    pub pos_horiz_accuracy_m: f64,
    pub pos_vert_accuracy_m: f64,
    /// Rejected measurement groups, since the start.
    pub rejected_gnss: u32,
    pub rejected_baro: u32,
    pub rejected_mag: u32,
    /// Resets to a sensor (position or heading), since the start.
    pub resets: u32,
}

impl Status {
    /// Good enough to fly on: attitude, horizontal velocity and position, height.
    #[must_use]
    pub fn ready(&self) -> bool {
        self.attitude_valid
            && self.velocity_horiz_valid
            && self.pos_horiz_valid
            && self.pos_vert_valid
    }
}
