//! The sensor models against their own parameters, by statistics over long seeded runs: white
//! noise densities, the bias random walk's Allan-deviation slope, the GNSS error's standard
//! deviation and correlation time, the latency, the barometer; and the ideal set reads the truth.

use nalgebra::{UnitQuaternion, Vector3};
use sitl::sensors::{SensorParams, Sensors, isa_altitude_m, isa_pressure_pa};
use sitl::{Plant, State, Vehicle};

const DT_US: u64 = 4000;

fn still() -> State {
    Plant::new(Vehicle::paper()).state()
}

fn at(mut s: State, time_us: u64) -> State {
    s.time_us = time_us;
    s
}

fn std_dev(x: &[f64]) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

/// Only the named model's errors on.
fn only(f: impl Fn(&mut SensorParams)) -> SensorParams {
    let mut p = SensorParams::IDEAL;
    f(&mut p);
    p
}

#[test]
fn the_ideal_set_reads_the_truth() {
    let mut s = still();
    s.attitude = UnitQuaternion::from_euler_angles(0.1, -0.2, 1.0);
    s.rate_frd_rps = Vector3::new(0.01, 0.02, -0.03);
    s.pos_ned_m = Vector3::new(3.0, 4.0, -10.0);
    let mut sensors = Sensors::new(SensorParams::IDEAL);
    let r = sensors.sample(&at(s, 0));
    assert_eq!(r.imu.accel_frd_mps2, s.specific_force_frd_mps2);
    assert_eq!(r.imu.gyro_frd_rps, s.rate_frd_rps);
    assert!((r.baro.pressure_alt_m - 498.0).abs() < 1e-9);
    let field = s
        .attitude
        .inverse_transform_vector(&Vector3::from(sitl::sensors::ZURICH_FIELD_NED_GAUSS));
    assert!((r.mag_frd_gauss - field).norm() < 1e-12);
    let g = r.gnss.expect("a fix at once (no latency)");
    assert_eq!(g.pos_ned_m, s.pos_ned_m);
    // 10 Hz: the next fix 0.1 s later.
    let fixes = (1..=250u64)
        .filter(|k| sensors.sample(&at(s, k * DT_US)).gnss.is_some())
        .count();
    assert_eq!(fixes, 10);
}

#[test]
fn the_same_seed_gives_the_same_bits_another_seed_other_ones() {
    let base = still();
    let run = |seed: u64| {
        let mut s = Sensors::new(SensorParams {
            seed,
            ..SensorParams::DEFAULT
        });
        (0..2000u64)
            .map(|k| {
                let r = s.sample(&at(base, k * DT_US));
                (r.imu.gyro_frd_rps.x.to_bits(), r.baro.pressure_pa.to_bits())
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

#[test]
fn white_noise_has_its_density() {
    let p = only(|p| {
        p.imu.gyro_noise_density = 2e-4;
        p.imu.accel_noise_density = 2e-3;
        p.baro.noise_m = 0.1;
        p.mag.noise_gauss = 0.005;
    });
    let mut s = Sensors::new(p);
    let base = still();
    let (mut g, mut a, mut b, mut m) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in 1..=100_000u64 {
        let r = s.sample(&at(base, k * DT_US));
        g.push(r.imu.gyro_frd_rps.x);
        a.push(r.imu.accel_frd_mps2.y);
        b.push(r.baro.pressure_alt_m);
        m.push(r.mag_frd_gauss.z);
    }
    // σ = N / √dt at 250 Hz.
    let near = |got: f64, want: f64| (got / want - 1.0).abs() < 0.02;
    assert!(
        near(std_dev(&g), 2e-4 / 0.004f64.sqrt()),
        "gyro {}",
        std_dev(&g)
    );
    assert!(
        near(std_dev(&a), 2e-3 / 0.004f64.sqrt()),
        "accel {}",
        std_dev(&a)
    );
    assert!(near(std_dev(&b), 0.1), "baro {}", std_dev(&b));
    assert!(near(std_dev(&m), 0.005), "mag {}", std_dev(&m));
}

/// Allan deviation of `x` sampled every `dt_s`, at cluster time `m` samples.
fn allan(x: &[f64], m: usize) -> f64 {
    let means: Vec<f64> = x
        .chunks_exact(m)
        .map(|c| c.iter().sum::<f64>() / m as f64)
        .collect();
    let d: f64 = means.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum();
    (d / (2.0 * (means.len() - 1) as f64)).sqrt()
}

#[test]
fn the_gyro_bias_walk_has_the_allan_slopes_of_its_model() {
    // White noise and a bias random walk: the Allan deviation falls as τ^−½ at short cluster
    // times and rises as τ^+½ at long ones, and at τ = 3 s the walk's line is K √(τ/3).
    let (n, k) = (2e-4, 2e-4);
    let p = only(|p| {
        p.imu.gyro_noise_density = n;
        p.imu.gyro_bias_walk = k;
    });
    let mut s = Sensors::new(p);
    let base = still();
    let x: Vec<f64> = (1..=2_500_000u64)
        .map(|i| s.sample(&at(base, i * DT_US)).imu.gyro_frd_rps.z)
        .collect();
    let per_s = 250;
    let slope = |t1: f64, t2: f64| {
        let (a1, a2) = (
            allan(&x, (t1 * per_s as f64) as usize),
            allan(&x, (t2 * per_s as f64) as usize),
        );
        (a2 / a1).ln() / (t2 / t1).ln()
    };
    let short = slope(0.02, 0.2);
    let long = slope(50.0, 500.0);
    assert!((-0.6..-0.4).contains(&short), "white-noise slope {short}");
    assert!((0.3..0.7).contains(&long), "random-walk slope {long}");
    // At short τ the white noise's line: N / √τ.
    let a = allan(&x, 25);
    assert!(
        (a / (n / 0.1f64.sqrt()) - 1.0).abs() < 0.1,
        "N at 0.1 s: {a}"
    );
}

#[test]
fn the_gnss_error_has_its_sigma_and_correlation_time_and_arrives_late() {
    let p = only(|p| {
        p.gnss.position_sigma_m = [0.8, 0.8, 1.2];
        p.gnss.position_tau_s = 20.0;
        p.gnss.latency_s = 0.15;
    });
    let mut s = Sensors::new(p);
    let base = still();
    let mut err = Vec::new();
    for i in 1..=(40_000.0 / 0.004) as u64 {
        if let Some(g) = s.sample(&at(base, i * DT_US)).gnss {
            // The solution describes the state 0.15 s before it arrived (at the first sample
            // at or after its due time).
            let late = i * DT_US - g.time_us;
            assert!((150_000..150_000 + DT_US).contains(&late), "{late}");
            err.push(g.pos_ned_m.x - base.pos_ned_m.x);
        }
    }
    let sigma = std_dev(&err);
    assert!((sigma / 0.8 - 1.0).abs() < 0.1, "σ {sigma}");
    // Autocorrelation at one correlation time (200 fixes at 10 Hz): e⁻¹.
    let lag = 200;
    let m = err.iter().sum::<f64>() / err.len() as f64;
    let c0: f64 = err.iter().map(|e| (e - m).powi(2)).sum();
    let c1: f64 = err
        .windows(lag + 1)
        .map(|w| (w[0] - m) * (w[lag] - m))
        .sum();
    let rho = c1 / c0;
    assert!((rho - (-1.0f64).exp()).abs() < 0.08, "ρ(τ) {rho}");
}

#[test]
fn the_barometer_is_the_isa_and_its_altitude_is_its_inverse() {
    assert!((isa_pressure_pa(0.0) - 101_325.0).abs() < 1e-6);
    // ISA at 1000 m: 89 875 Pa.
    assert!((isa_pressure_pa(1000.0) - 89_875.0).abs() < 5.0);
    for h in [-200.0, 0.0, 488.0, 3000.0] {
        assert!((isa_altitude_m(isa_pressure_pa(h)) - h).abs() < 1e-6);
    }
}

#[test]
fn the_imu_sees_what_the_plant_did_between_samples() {
    // Smooth flight: the ideal IMU reads the state's rates and specific force, but for the
    // trapezoid's second-order error over a sample (a sixth of the default white noise).
    let mut plant = Plant::new(Vehicle::paper());
    let mut s = Sensors::new(SensorParams::IDEAL);
    let hover = plant.hover_rotor_speeds().expect("hover")[0];
    // A little above hover, unevenly: it climbs, rolls and yaws.
    let lift = sitl::ActuatorCommand::rotors([1.0656, 0.9961, 1.0425, 1.0193].map(|f| f * hover));
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..500 {
        let st = plant.step(&lift, DT_US);
        let r = s.sample(&st);
        worst.0 = worst
            .0
            .max((r.imu.accel_frd_mps2 - st.specific_force_frd_mps2).norm());
        worst.1 = worst.1.max((r.imu.gyro_frd_rps - st.rate_frd_rps).norm());
    }
    assert!(!plant.state().on_ground, "flew");
    assert!(worst.0 < 1e-2 && worst.1 < 5e-4, "smooth flight: {worst:?}");

    // A touchdown: the plant stops the vehicle and sets it level in one step. The IMU sees
    // the impulse (the mean over the interval), as an integrating IMU does; an estimator
    // integrating it ends where the plant is.
    let mut s = Sensors::new(SensorParams::IDEAL);
    let mut falling = still();
    falling.vel_ned_mps = Vector3::new(0.2, 0.0, 1.0);
    falling.attitude = UnitQuaternion::from_euler_angles(0.05, 0.0, 0.3);
    falling.specific_force_frd_mps2 = Vector3::zeros(); // free fall
    let _ = s.sample(&at(falling, 0));
    let mut landed = still();
    landed.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3);
    let r = s.sample(&at(landed, DT_US));
    let dt = DT_US as f64 * 1e-6;
    // Body rate: the snap to level (−0.05 rad of roll) over one sample.
    let rate = r.imu.gyro_frd_rps * dt;
    assert!((rate.x + 0.05).abs() < 2e-3, "{rate:?}");
    // Velocity: integrating the readings (gravity added) by the trapezoid, as the estimator
    // does, over this interval and the next (the vehicle at rest) gives the stop.
    let r2 = s.sample(&at(landed, 2 * DT_US));
    let g = Vector3::new(0.0, 0.0, 9.81);
    let a = [
        falling.attitude * Vector3::zeros() + g,
        landed.attitude * r.imu.accel_frd_mps2 + g,
        landed.attitude * r2.imu.accel_frd_mps2 + g,
    ];
    let v = falling.vel_ned_mps + (a[0] + a[1] * 2.0 + a[2]) * (0.5 * dt);
    assert!(v.norm() < 1e-9, "velocity after the touchdown {v:?}");
}

#[test]
fn the_default_gnss_is_px4s_simulated_receiver() {
    // PX4's simulated GNSS (gz_bridge, sensor_gps_sim): a Gauss-Markov error with coefficient
    // 0.95 per 8 Hz fix, i.e. a correlation time of 0.125 s / −ln 0.95 = 2.44 s; this model
    // takes the 0.8 m as its σ.
    let g = SensorParams::DEFAULT.gnss;
    assert!((g.position_tau_s - 0.125 / -(0.95f64.ln())).abs() < 0.01);
    assert_eq!(g.position_sigma_m[0], 0.8);
}
