//! `cargo bench --bench estimator`: the onboard estimator's cost per 250 Hz step (one IMU
//! sample, the magnetometer and barometer at 50 Hz, the GNSS at 10 Hz: the plant's default
//! rates), on the samples of a vehicle hovering and turning. The goal is at most 2 µs a step.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use vtol_sitl::estimator::eskf::GRAVITY_NED_MPS2;
use vtol_sitl::estimator::{
    BaroSample, Estimator, EstimatorParams, GnssSample, ImuSample, MagSample,
};

fn main() {
    const STEPS: u64 = 250 * 600;
    let field = Vector3::new(0.216, 0.017, 0.424);
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut e = Estimator::new(EstimatorParams::defaults());
        let start = Instant::now();
        for k in 1..=STEPS {
            let t = k * 4000;
            let yaw = (k as f64 * 1e-4).sin();
            let att = UnitQuaternion::from_euler_angles(0.01, -0.02, yaw);
            e.imu(ImuSample {
                time_us: t,
                dt_s: 0.004,
                gyro_frd_rps: Vector3::new(1e-3, -2e-3, 1e-4 * (k as f64 * 1e-4).cos() * 250.0),
                accel_frd_mps2: att.inverse() * -GRAVITY_NED_MPS2,
            });
            if k % 5 == 0 {
                e.mag(MagSample {
                    time_us: t,
                    field_frd_gauss: att.inverse() * field,
                });
                e.baro(BaroSample {
                    time_us: t,
                    alt_amsl_m: 500.0,
                });
            }
            if k % 25 == 0 {
                e.gnss(GnssSample {
                    time_us: t,
                    pos_ned_m: Vector3::zeros(),
                    vel_ned_mps: Vector3::zeros(),
                    eph_m: 1.1,
                    epv_m: 1.2,
                    fix_type: 3,
                    satellites: 12,
                });
            }
            black_box(e.estimate());
        }
        best = best.min(start.elapsed().as_secs_f64() / STEPS as f64 * 1e6);
    }
    println!("estimator: {best:.2} µs per 250 Hz step (best of 5 runs of {STEPS} steps)");
}
