use super::*;
use proptest::prelude::*;

const DT_US: u64 = 4000;
const FIELD_NED: [f64; 3] = [0.216, 0.017, 0.424];

/// Samples of a vehicle at rest at `pos`, heading `yaw`, the sensors exact but for a gyro bias.
struct Still {
    yaw_rad: f64,
    pos_ned_m: Vector3<f64>,
    gyro_bias: Vector3<f64>,
}

impl Still {
    fn feed(&self, e: &mut Estimator, from_us: u64, to_us: u64) {
        let att = UnitQuaternion::from_euler_angles(0.0, 0.0, self.yaw_rad);
        let decl = e.params().mag_decl_rad;
        // A field whose horizontal part points `decl` east of north.
        let h = FIELD_NED[0].hypot(FIELD_NED[1]);
        let field = Vector3::new(h * decl.cos(), h * decl.sin(), FIELD_NED[2]);
        let mut t = from_us;
        while t < to_us {
            t += DT_US;
            e.imu(ImuSample {
                time_us: t,
                dt_s: DT_US as f64 * 1e-6,
                gyro_frd_rps: self.gyro_bias,
                accel_frd_mps2: att.inverse() * -GRAVITY_NED_MPS2,
            });
            if t.is_multiple_of(20_000) {
                e.baro(BaroSample {
                    time_us: t,
                    alt_amsl_m: 500.0 - self.pos_ned_m.z,
                });
                e.mag(MagSample {
                    time_us: t,
                    field_frd_gauss: att.inverse() * field,
                });
            }
            if t.is_multiple_of(100_000) {
                e.gnss(GnssSample {
                    time_us: t,
                    pos_ned_m: self.pos_ned_m,
                    vel_ned_mps: Vector3::zeros(),
                    eph_m: 0.8,
                    epv_m: 1.2,
                    fix_type: 3,
                    satellites: 12,
                });
            }
        }
    }
}

fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    q.euler_angles().2
}

#[test]
fn at_rest_it_aligns_and_holds_the_truth() {
    let mut e = Estimator::new(EstimatorParams::defaults());
    assert!(e.estimate().is_none(), "nothing before alignment");
    let still = Still {
        yaw_rad: 1.0,
        pos_ned_m: Vector3::new(3.0, -2.0, 0.0),
        gyro_bias: Vector3::zeros(),
    };
    still.feed(&mut e, 0, 20_000_000);
    let est = e.estimate().expect("aligned");
    assert!(
        (est.pos_ned_m - still.pos_ned_m).norm() < 0.05,
        "{:?}",
        est.pos_ned_m
    );
    assert!(est.vel_ned_mps.norm() < 0.01);
    assert!(
        wrap_pi(yaw_of(&est.attitude) - 1.0).abs() < 0.01,
        "{}",
        yaw_of(&est.attitude)
    );
    let s = e.status();
    assert!(s.attitude_valid && s.pos_horiz_valid && s.pos_vert_valid && s.velocity_horiz_valid);
    assert_eq!(
        (s.rejected_gnss, s.rejected_baro, s.rejected_mag, s.resets),
        (0, 0, 0, 0)
    );
}

#[test]
fn a_gyro_bias_is_learnt() {
    let mut e = Estimator::new(EstimatorParams::defaults());
    let bias = Vector3::new(0.01, -0.005, 0.003);
    let still = Still {
        yaw_rad: 0.0,
        pos_ned_m: Vector3::zeros(),
        gyro_bias: bias,
    };
    still.feed(&mut e, 0, 60_000_000);
    let (f, _) = e.filter().expect("aligned");
    assert!(
        (f.x.gyro_bias_rps - bias).norm() < 1e-3,
        "{:?}",
        f.x.gyro_bias_rps
    );
    let est = e.estimate().expect("aligned");
    assert!(est.rate_frd_rps.norm() < 1e-3);
    let (roll, pitch, yaw) = est.attitude.euler_angles();
    assert!(
        roll.abs() < 0.005 && pitch.abs() < 0.005 && yaw.abs() < 0.02,
        "{roll} {pitch} {yaw}"
    );
}

#[test]
fn a_gnss_jump_is_rejected_then_reset_to() {
    let mut e = Estimator::new(EstimatorParams::defaults());
    let mut still = Still {
        yaw_rad: 0.0,
        pos_ned_m: Vector3::zeros(),
        gyro_bias: Vector3::zeros(),
    };
    still.feed(&mut e, 0, 10_000_000);
    still.pos_ned_m = Vector3::new(50.0, 0.0, 0.0);
    still.feed(&mut e, 10_000_000, 12_000_000);
    let s = e.status();
    assert!(
        s.gps_glitch && s.rejected_gnss > 10 && s.pos_horiz_ratio > 1.0,
        "{s:?}"
    );
    assert!(
        e.estimate().expect("aligned").pos_ned_m.norm() < 0.5,
        "the jump is not believed"
    );
    still.feed(&mut e, 12_000_000, 20_000_000);
    let s = e.status();
    assert_eq!(s.resets, 1, "{s:?}");
    assert!((e.estimate().expect("aligned").pos_ned_m - still.pos_ned_m).norm() < 0.5);
}

#[test]
fn a_heading_90_degrees_off_recovers() {
    let mut e = Estimator::new(EstimatorParams::defaults());
    let still = Still {
        yaw_rad: 0.5,
        pos_ned_m: Vector3::zeros(),
        gyro_bias: Vector3::zeros(),
    };
    still.feed(&mut e, 0, 5_000_000);
    e.perturb_heading(std::f64::consts::FRAC_PI_2);
    still.feed(&mut e, 5_000_000, 20_000_000);
    let yaw = yaw_of(&e.estimate().expect("aligned").attitude);
    assert!(wrap_pi(yaw - 0.5).abs() < 0.02, "{yaw}");
}

#[test]
fn without_gnss_the_horizontal_position_goes_invalid() {
    let mut p = EstimatorParams::defaults();
    p.gps_ctrl = 5;
    let mut e = Estimator::new(p);
    let still = Still {
        yaw_rad: 0.0,
        pos_ned_m: Vector3::zeros(),
        gyro_bias: Vector3::zeros(),
    };
    still.feed(&mut e, 0, 5_000_000);
    assert!(e.status().pos_horiz_valid);
    // IMU, baro and mag only.
    let mut t = 5_000_000;
    while t < 12_000_000 {
        t += DT_US;
        e.imu(ImuSample {
            time_us: t,
            dt_s: 0.004,
            gyro_frd_rps: Vector3::zeros(),
            accel_frd_mps2: -GRAVITY_NED_MPS2,
        });
    }
    let s = e.status();
    assert!(
        !s.pos_horiz_valid && !s.velocity_horiz_valid && s.attitude_valid,
        "{s:?}"
    );
}

fn vec3() -> impl Strategy<Value = Vector3<f64>> {
    proptest::array::uniform3(prop_oneof![any::<f64>(), -100.0..100.0f64]).prop_map(Vector3::from)
}

proptest! {
    #[test]
    fn any_samples_leave_it_standing(
        samples in proptest::collection::vec((0u8..4, 0u64..200_000, vec3(), vec3(), any::<f64>()), 1..300)
    ) {
        let mut e = Estimator::new(EstimatorParams::defaults());
        let still = Still { yaw_rad: 0.0, pos_ned_m: Vector3::zeros(), gyro_bias: Vector3::zeros() };
        still.feed(&mut e, 0, 3_000_000);
        let mut t = 3_000_000;
        for (kind, dt, a, b, x) in samples {
            t += dt;
            match kind {
                0 => e.imu(ImuSample { time_us: t, dt_s: dt as f64 * 1e-6, gyro_frd_rps: a, accel_frd_mps2: b }),
                1 => e.gnss(GnssSample { time_us: t, pos_ned_m: a, vel_ned_mps: b, eph_m: x, epv_m: x, fix_type: 3, satellites: 10 }),
                2 => e.baro(BaroSample { time_us: t, alt_amsl_m: x }),
                _ => e.mag(MagSample { time_us: t, field_frd_gauss: a }),
            }
        }
        if let Some(est) = e.estimate() {
            prop_assert!(est.attitude.coords.iter().all(|v| v.is_finite()));
        }
    }
}
