//! Sensor models of the plant's true state (issue 12, part 1): what an IMU, a barometer, a
//! magnetometer and a GNSS receiver on the vehicle would read. Pure and seeded: the same
//! parameters, seed and states give the same readings to the bit. `SensorParams::IDEAL` reads
//! the truth exactly (today's data).
//!
//! - **IMU** (each state sample): accelerometer = specific force at the CG + bias + white noise
//!   (+ vibration); gyro = body rates + bias + white noise. White noise is given as a density
//!   `N` (unit/√Hz; per sample `N/√dt`), the biases as random walks of density `K`
//!   (unit·s⁻¹/√Hz; per sample `K·√dt`): the two slopes (−½, +½) of the Allan deviation.
//!   Vibration: each rotor shakes the body at its own rotation frequency, with an amplitude
//!   that grows as the square of its speed (`vibration_mps2` at full speed, 0 = none).
//! - **Barometer**: the ISA pressure at the true altitude above mean sea level (home AMSL plus
//!   the height) plus a drifting altitude bias (random walk) and white noise, in altitude
//!   terms; temperature from the ISA lapse plus an offset.
//! - **Magnetometer**: the earth field at home (NED, gauss: a parameter; the plant has no
//!   geodesy) turned into the body, plus fixed offsets (hard iron) and white noise.
//! - **GNSS** (at `rate_hz`): position with a first-order Gauss-Markov error per axis
//!   (`position_sigma_m`, correlation time `position_tau_s`), velocity with white noise,
//!   reported `latency_s` after the instant it describes (as a receiver's solution arrives),
//!   with a fix type and satellites.

use std::collections::VecDeque;

use nalgebra::Vector3;

use crate::noise::{Gaussian, gauss_markov_step};
use crate::plant::State;

/// IMU error model.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ImuParams {
    pub gyro_noise_density: f64,
    pub gyro_bias_walk: f64,
    pub accel_noise_density: f64,
    pub accel_bias_walk: f64,
    /// Vibration amplitude with every rotor at `rotor_speed_max_radps`, m/s².
    pub vibration_mps2: f64,
    pub rotor_speed_max_radps: f64,
    /// The plant's gravity, m/s² (set from the vehicle, as the rotor speed is): what the
    /// accelerometer's interval check needs.
    pub gravity_mps2: f64,
}

/// Barometer error model.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BaroParams {
    /// Home altitude above mean sea level, m.
    pub home_amsl_m: f64,
    /// White noise, m (standard deviation per sample).
    pub noise_m: f64,
    /// Random-walk drift of the altitude bias, m/√s.
    pub drift_m_per_sqrt_s: f64,
    pub temperature_offset_c: f64,
}

/// Magnetometer error model.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MagParams {
    /// The earth's field, NED: `field_ned_gauss` as given, or (when `field_from_home`, the
    /// default) the geomagnetic model's at the run's home (`mission::geomag`), which the
    /// plant's sensor link sets.
    pub field_ned_gauss: [f64; 3],
    pub field_from_home: bool,
    pub offset_frd_gauss: [f64; 3],
    pub noise_gauss: f64,
}

/// GNSS error model.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct GnssParams {
    pub rate_hz: f64,
    pub position_sigma_m: [f64; 3],
    pub position_tau_s: f64,
    pub velocity_noise_mps: f64,
    pub latency_s: f64,
    pub satellites: u8,
}

/// Every sensor's model, and the seed of their noise.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SensorParams {
    pub seed: u64,
    /// The autopilot flies on these sensors through its estimator (`EST_MODE` 1), not on the
    /// true state: the vehicle file's `estimator` (true unless it says false; the built-in
    /// sets `IDEAL` and `DEFAULT` say false, for code that builds a vehicle itself).
    pub estimator: bool,
    pub imu: ImuParams,
    pub baro: BaroParams,
    pub mag: MagParams,
    pub gnss: GnssParams,
}

/// The earth field at PX4's default home (Zurich), NED, gauss (WMM, 2025: 21.6 µT north,
/// 1.7 µT east, 42.4 µT down).
pub const ZURICH_FIELD_NED_GAUSS: [f64; 3] = [0.216, 0.017, 0.424];

impl SensorParams {
    /// Exact readings: the truth, no latency (GNSS still at its rate).
    pub const IDEAL: SensorParams = SensorParams {
        seed: 1,
        estimator: false,
        imu: ImuParams {
            gyro_noise_density: 0.0,
            gyro_bias_walk: 0.0,
            accel_noise_density: 0.0,
            accel_bias_walk: 0.0,
            vibration_mps2: 0.0,
            rotor_speed_max_radps: 1.0,
            gravity_mps2: 9.81,
        },
        baro: BaroParams {
            home_amsl_m: 488.0,
            noise_m: 0.0,
            drift_m_per_sqrt_s: 0.0,
            temperature_offset_c: 0.0,
        },
        mag: MagParams {
            field_ned_gauss: ZURICH_FIELD_NED_GAUSS,
            field_from_home: true,
            offset_frd_gauss: [0.0; 3],
            noise_gauss: 0.0,
        },
        gnss: GnssParams {
            rate_hz: 10.0,
            position_sigma_m: [0.0; 3],
            position_tau_s: 30.0,
            velocity_noise_mps: 0.0,
            latency_s: 0.0,
            satellites: 12,
        },
    };

    /// Defaults of a small-UAV sensor set, as PX4's simulated sensors: the IMU densities of
    /// Gazebo's ADIS16448-like model, a 0.1 m barometer, a GNSS of about 0.8 m and 0.05 m/s
    /// reported 0.15 s late at 10 Hz. The GNSS error's correlation time is PX4's simulated
    /// receiver's (gz_bridge and sensor_gps_sim: a Gauss-Markov coefficient of 0.95 per 8 Hz
    /// fix, 0.125 s / −ln 0.95 = 2.44 s); its σ is the 0.8 m PX4 names as the amplitude
    /// (PX4's own σ is a few centimetres: the amplitude times 0.01 / √(1 − 0.95²)). A
    /// receiver with a slower error (tens of seconds, as real ones wander) is one line of the
    /// vehicle file: `gnss_position_tau_s`.
    pub const DEFAULT: SensorParams = SensorParams {
        seed: 1,
        estimator: false,
        imu: ImuParams {
            gyro_noise_density: 1.8665e-4,
            gyro_bias_walk: 3.8785e-5,
            accel_noise_density: 1.86e-3,
            accel_bias_walk: 6.0e-3,
            vibration_mps2: 0.0,
            rotor_speed_max_radps: 1.0,
            gravity_mps2: 9.81,
        },
        baro: BaroParams {
            home_amsl_m: 488.0,
            noise_m: 0.1,
            drift_m_per_sqrt_s: 0.002,
            temperature_offset_c: 0.0,
        },
        mag: MagParams {
            field_ned_gauss: ZURICH_FIELD_NED_GAUSS,
            field_from_home: true,
            offset_frd_gauss: [0.0; 3],
            noise_gauss: 0.005,
        },
        gnss: GnssParams {
            rate_hz: 10.0,
            position_sigma_m: [0.8, 0.8, 1.2],
            position_tau_s: 2.44,
            velocity_noise_mps: 0.05,
            latency_s: 0.15,
            satellites: 12,
        },
    };
}

/// One IMU reading.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ImuReading {
    pub accel_frd_mps2: Vector3<f64>,
    pub gyro_frd_rps: Vector3<f64>,
}

/// One barometer reading.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BaroReading {
    pub pressure_pa: f64,
    /// The pressure altitude (ISA), m AMSL.
    pub pressure_alt_m: f64,
    pub temperature_c: f64,
    /// The pitot's differential pressure, Pa: `½ ρ u²` of the air along the body x axis (no
    /// reverse flow), ISA density at the altitude, with the barometer's relative noise.
    pub diff_pressure_pa: f64,
}

/// One GNSS solution.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct GnssReading {
    /// The instant it describes (it arrives `latency_s` later), µs.
    pub time_us: u64,
    pub pos_ned_m: Vector3<f64>,
    pub vel_ned_mps: Vector3<f64>,
    pub satellites: u8,
    /// Horizontal and vertical accuracy (1 σ), m.
    pub eph_m: f64,
    pub epv_m: f64,
}

/// What the sensors read at one state sample (GNSS only when a solution arrives).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Readings {
    pub time_us: u64,
    pub imu: ImuReading,
    pub baro: BaroReading,
    pub mag_frd_gauss: Vector3<f64>,
    pub gnss: Option<GnssReading>,
}

/// The sensors' state: biases, errors, the GNSS solutions on their way.
#[derive(Clone, Debug)]
pub struct Sensors {
    p: SensorParams,
    noise: Gaussian,
    /// The pitot's own generator (so that adding it left every other sensor's sequence as it
    /// was).
    pitot_noise: Gaussian,
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
    baro_bias_m: f64,
    gnss_error_m: Vector3<f64>,
    rotor_phase_rad: [f64; 4],
    next_fix_us: u64,
    in_flight: VecDeque<(u64, GnssReading)>,
    /// The GNSS error has started (from its stationary distribution).
    gnss_started: bool,
    /// The last state sampled: the sample interval, and the IMU's interval check (which sets it).
    last_state: Option<State>,
}

/// The pitot's noise, Pa (1 σ per sample; none when the barometer is ideal).
pub const PITOT_NOISE_PA: f64 = 1.0;

/// ISA pressure at `alt_m` AMSL, Pa (troposphere).
#[must_use]
pub fn isa_pressure_pa(alt_m: f64) -> f64 {
    101_325.0 * (1.0 - 2.255_77e-5 * alt_m).powf(5.255_88)
}

/// The ISA altitude of a pressure, m AMSL (the inverse of [`isa_pressure_pa`]).
#[must_use]
pub fn isa_altitude_m(pressure_pa: f64) -> f64 {
    (1.0 - (pressure_pa / 101_325.0).powf(1.0 / 5.255_88)) / 2.255_77e-5
}

impl Sensors {
    #[must_use]
    pub fn new(p: SensorParams) -> Sensors {
        Sensors {
            p,
            noise: Gaussian::new(p.seed),
            pitot_noise: Gaussian::new(p.seed ^ 0x5049_544f_5400),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
            baro_bias_m: 0.0,
            gnss_error_m: Vector3::zeros(),
            rotor_phase_rad: [0.0, 1.3, 2.6, 3.9],
            next_fix_us: 0,
            in_flight: VecDeque::new(),
            gnss_started: false,
            last_state: None,
        }
    }

    /// The readings of the state `s` (each call one sample; time must not go back).
    pub fn sample(&mut self, s: &State) -> Readings {
        let dt = self
            .last_state
            .map_or(0.0, |l| s.time_us.saturating_sub(l.time_us) as f64 * 1e-6);
        let imu = self.imu(s, dt);
        let baro = self.baro(s, dt);
        let m = &self.p.mag;
        let field = Vector3::from(m.field_ned_gauss);
        let mag_frd_gauss = s.attitude.inverse_transform_vector(&field)
            + Vector3::from(m.offset_frd_gauss)
            + self.noise.normal3() * m.noise_gauss;
        self.gnss_step(s, dt);
        let gnss = match self.in_flight.front() {
            Some((due, _)) if *due <= s.time_us => self.in_flight.pop_front().map(|(_, g)| g),
            _ => None,
        };
        Readings {
            time_us: s.time_us,
            imu,
            baro,
            mag_frd_gauss,
            gnss,
        }
    }

    fn imu(&mut self, s: &State, dt: f64) -> ImuReading {
        let p = self.p.imu;
        let root = dt.sqrt();
        self.gyro_bias += self.noise.normal3() * (p.gyro_bias_walk * root);
        self.accel_bias += self.noise.normal3() * (p.accel_bias_walk * root);
        // White noise of density N sampled every dt: σ = N / √dt (none on the first sample).
        let white = |density: f64| if dt > 0.0 { density / root } else { 0.0 };
        let gyro_sigma = white(p.gyro_noise_density);
        let accel_sigma = white(p.accel_noise_density);
        let mut vib = Vector3::zeros();
        if p.vibration_mps2 > 0.0 {
            for (i, w) in s.rotor_speed_radps.iter().enumerate() {
                self.rotor_phase_rad[i] =
                    (self.rotor_phase_rad[i] + w * dt) % std::f64::consts::TAU;
                let a = p.vibration_mps2 * (w / p.rotor_speed_max_radps).powi(2) / 4.0;
                let ph = self.rotor_phase_rad[i];
                vib += Vector3::new(0.3 * a * ph.cos(), 0.3 * a * ph.sin(), a * ph.sin());
            }
        }
        let (jump_accel, jump_rate) = self.interval_jump(s, dt);
        ImuReading {
            accel_frd_mps2: s.specific_force_frd_mps2
                + jump_accel
                + self.accel_bias
                + vib
                + self.noise.normal3() * accel_sigma,
            gyro_frd_rps: s.rate_frd_rps
                + jump_rate
                + self.gyro_bias
                + self.noise.normal3() * gyro_sigma,
        }
    }

    /// What the plant did between the last sample and `s` that its rates and specific forces
    /// do not account for, as the mean rate and specific force an IMU integrating over the
    /// interval would see: the ground's impulse at a touchdown (the velocity stopped, the
    /// body set level in one step). In smooth motion it is the trapezoid's second-order error,
    /// below 0.01 m/s² and 5e-4 rad/s at 250 Hz (a sixth of the default noise); without it an
    /// estimator integrating the IMU would never see the touchdown and drift off the truth.
    fn interval_jump(&mut self, s: &State, dt: f64) -> (Vector3<f64>, Vector3<f64>) {
        let now = s;
        let Some(last) = self.last_state.replace(*s) else {
            return (Vector3::zeros(), Vector3::zeros());
        };
        if dt <= 0.0 {
            return (Vector3::zeros(), Vector3::zeros());
        }
        // Attitude: the trapezoid of the two rates against where the body went.
        let mean_rate = (last.rate_frd_rps + now.rate_frd_rps) * 0.5;
        let predicted = last.attitude * nalgebra::UnitQuaternion::from_scaled_axis(mean_rate * dt);
        let rate_jump = (predicted.inverse() * now.attitude).scaled_axis() / dt;
        // Velocity: the trapezoid of the two accelerations (specific force + gravity).
        let g = Vector3::new(0.0, 0.0, self.p.imu.gravity_mps2);
        let accel = |k: &State| k.attitude * k.specific_force_frd_mps2 + g;
        let predicted_vel = last.vel_ned_mps + (accel(&last) + accel(now)) * (0.5 * dt);
        let accel_jump = s
            .attitude
            .inverse_transform_vector(&((now.vel_ned_mps - predicted_vel) / dt));
        (accel_jump, rate_jump)
    }

    fn baro(&mut self, s: &State, dt: f64) -> BaroReading {
        let p = self.p.baro;
        self.baro_bias_m += self.noise.normal() * p.drift_m_per_sqrt_s * dt.sqrt();
        let alt =
            p.home_amsl_m - s.pos_ned_m.z + self.baro_bias_m + self.noise.normal() * p.noise_m;
        let temperature_c = 15.0 - 0.0065 * alt + p.temperature_offset_c;
        let rho = isa_pressure_pa(alt) / (287.05 * (temperature_c + 273.15));
        let u = s.air_frd_mps.x.max(0.0);
        // A pitot of about 1 Pa noise (a small UAV's MS4525-class sensor).
        let diff = (0.5 * rho * u * u
            + self.pitot_noise.normal() * PITOT_NOISE_PA * f64::from(u8::from(p.noise_m > 0.0)))
        .max(0.0);
        BaroReading {
            pressure_pa: isa_pressure_pa(alt),
            pressure_alt_m: alt,
            temperature_c,
            diff_pressure_pa: diff,
        }
    }

    /// The position error moves on; at each fix time a solution starts on its way.
    fn gnss_step(&mut self, s: &State, dt: f64) {
        let g = self.p.gnss;
        for i in 0..3 {
            let n = self.noise.normal();
            let sigma = g.position_sigma_m[i];
            self.gnss_error_m[i] = if self.gnss_started {
                gauss_markov_step(self.gnss_error_m[i], sigma, g.position_tau_s, dt, n)
            } else {
                sigma * n
            };
        }
        self.gnss_started = true;
        if s.time_us < self.next_fix_us {
            return;
        }
        let period_us = (1e6 / g.rate_hz).round() as u64;
        self.next_fix_us = s.time_us + period_us;
        let fix = GnssReading {
            time_us: s.time_us,
            pos_ned_m: s.pos_ned_m + self.gnss_error_m,
            vel_ned_mps: s.vel_ned_mps + self.noise.normal3() * g.velocity_noise_mps,
            satellites: g.satellites,
            eph_m: g.position_sigma_m[0].hypot(g.position_sigma_m[1]).max(0.01),
            epv_m: g.position_sigma_m[2].max(0.01),
        };
        let due = s.time_us + (g.latency_s * 1e6).round() as u64;
        self.in_flight.push_back((due, fix));
    }
}
