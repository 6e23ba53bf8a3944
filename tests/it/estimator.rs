//! The onboard estimator against the plant's truth (independent of the estimator: the plant's
//! state is what the sensors measured). Two harnesses:
//!
//! - open loop: the controller flies on the truth, the plant's default sensors go through the
//!   HIL codec into an [`Estimator`], and the filter's delayed state and covariance are
//!   compared with the truth at the filter's horizon (errors, NEES over seeded runs, a heading
//!   error, a GNSS outage, an outlier);
//! - closed loop: `fly_direct` (the same bits as `run`) flies the bench mission on the
//!   estimate, which is compared with the truth it estimated.

use std::collections::VecDeque;

use mavlink::dialects::common::MavMessage;
use nalgebra::{UnitQuaternion, Vector3};
use vtol_sitl::control::{ControllerKind, FlightControl, Setpoint};
use vtol_sitl::estimator::eskf::{ATT, VEL, attitude_error};
use vtol_sitl::estimator::{Estimator, EstimatorParams, Feed};
use vtol_sitl::link::hil_sensor::{decode_gps, decode_sensors};
use vtol_sitl::plant_link::{SensorLink, true_vehicle_state};
use vtol_sitl::run::{DirectFlight, RunOptions, fly_direct_with};

const HOME: mission::geo::Geo = mission::geo::DEFAULT_HOME;
const RATE_HZ: u32 = 250;
const DT_US: u64 = 4000;

fn vehicle(seed: u64) -> sitl::Vehicle {
    let mut v = sitl::Vehicle::paper();
    v.sensors = sitl::sensors::SensorParams::DEFAULT;
    v.sensors.seed = seed;
    v
}

/// The estimator's parameters `run` gives it for `v`.
fn estimator_params(v: &sitl::Vehicle) -> EstimatorParams {
    let p = vtol_sitl::sim::params_for_vehicle(v, ControllerKind::Cascade).expect("params");
    // EKF2_DECL_TYPE 1: the field at the origin, as the vehicle looks it up.
    EstimatorParams::from_params(&p)
        .expect("estimator params")
        .at_origin(&HOME)
}

/// Where the open-loop flight goes at `t_s`: up to 10 m, then 20 m north and back, turning.
fn setpoint(t_s: f64) -> Setpoint {
    let north = if t_s < 12.0 {
        0.0
    } else if t_s < 30.0 {
        20.0
    } else {
        0.0
    };
    let mut sp = Setpoint::hold(Vector3::new(north, 0.0, -10.0), 0.0);
    sp.yaw_rad = if t_s > 20.0 { 1.0 } else { 0.0 };
    sp
}

/// One open-loop flight with its estimator.
struct OpenLoop {
    plant: sitl::Plant,
    sensors: SensorLink,
    est: Estimator,
    control: FlightControl,
    state: sitl::State,
    history: VecDeque<sitl::State>,
    feed: Feed,
    gnss_on: bool,
    baro_on: bool,
}

impl OpenLoop {
    fn new(seed: u64) -> OpenLoop {
        let v = vehicle(seed);
        let mut p =
            vtol_sitl::sim::params_for_vehicle(&v, ControllerKind::Cascade).expect("params");
        // The flight these figures were set on: velocity setpoints up to 5 m/s (PX4's
        // MPC_XY_VEL_MAX, 12, flies its 20 m steps harder).
        p.set("MPC_XY_VEL_MAX", 5.0).expect("MPC_XY_VEL_MAX");
        let plant = sitl::Plant::new(v.clone());
        OpenLoop {
            state: plant.state(),
            sensors: SensorLink::new(&v, &HOME, RATE_HZ),
            est: Estimator::new(estimator_params(&v)),
            control: FlightControl::from_params(&p).expect("control"),
            plant,
            history: VecDeque::new(),
            feed: Feed::default(),
            gnss_on: true,
            baro_on: true,
        }
    }

    /// One step: the sensors of the state into the estimator, the controller on the truth.
    fn step(&mut self) {
        for m in self.sensors.messages(&self.state) {
            match m {
                MavMessage::HIL_SENSOR(s) => {
                    let mut input = decode_sensors(&s);
                    if !self.baro_on {
                        input.baro = None;
                    }
                    self.feed.sensors(&mut self.est, &input);
                }
                MavMessage::HIL_GPS(g) if self.gnss_on => self.est.gnss(decode_gps(&g, &HOME)),
                _ => {}
            }
        }
        self.history.push_back(self.state);
        while self.history.len() > 200 {
            self.history.pop_front();
        }
        let t_s = self.state.time_us as f64 * 1e-6;
        // On the ground for the first 2 s (as a vehicle waits to arm), then the flight.
        let rotors = if t_s < 2.0 {
            [0.0; 4]
        } else {
            let sp = setpoint(t_s);
            let out =
                self.control
                    .update(&true_vehicle_state(&self.state), &sp, DT_US as f64 * 1e-6);
            out.mixer.rotor_speed_radps
        };
        self.state = self
            .plant
            .step(&sitl::ActuatorCommand::rotors(rotors), DT_US);
    }

    fn run_until(&mut self, t_s: f64) {
        while (self.state.time_us as f64) < t_s * 1e6 {
            self.step();
        }
    }

    /// The truth at the filter's horizon.
    fn truth_at_horizon(&self) -> sitl::State {
        let (_, h) = self.est.filter().expect("aligned");
        *self
            .history
            .iter()
            .find(|s| s.time_us == h)
            .expect("horizon in the history")
    }

    /// NEES of the filter's velocity and attitude at its horizon.
    fn nees_vel_att(&self) -> f64 {
        let (f, _) = self.est.filter().expect("aligned");
        let t = self.truth_at_horizon();
        let dv = t.vel_ned_mps - f.x.vel_ned_mps;
        let da = attitude_error(&f.x.attitude, &t.attitude);
        let e = nalgebra::SVector::<f64, 6>::new(dv.x, dv.y, dv.z, da.x, da.y, da.z);
        let mut p = nalgebra::SMatrix::<f64, 6, 6>::zeros();
        for i in 0..6 {
            for j in 0..6 {
                let (a, b) = (
                    if i < 3 { VEL + i } else { ATT + i - 3 },
                    if j < 3 { VEL + j } else { ATT + j - 3 },
                );
                p[(i, j)] = f.p[(a, b)];
            }
        }
        (e.transpose() * p.try_inverse().expect("covariance invertible") * e)[(0, 0)]
    }

    /// NEES of the filter's horizontal position at its horizon.
    fn nees_horizontal_position(&self) -> f64 {
        let (f, _) = self.est.filter().expect("aligned");
        let d = (self.truth_at_horizon().pos_ned_m - f.x.pos_ned_m).xy();
        let p = f.p.fixed_view::<2, 2>(0, 0).into_owned();
        (d.transpose() * p.try_inverse().expect("covariance invertible") * d)[(0, 0)]
    }

    /// The present estimate's errors against the present truth: position (m), attitude (deg).
    fn errors(&self) -> (Vector3<f64>, f64) {
        let e = self.est.estimate().expect("aligned");
        let t = self.history.back().expect("a step");
        assert_eq!(e.time_us, t.time_us);
        let att = (e.attitude.inverse() * t.attitude).angle().to_degrees();
        (e.pos_ned_m - t.pos_ned_m, att)
    }
}

#[test]
fn the_open_loop_estimate_tracks_the_truth() {
    let mut r = OpenLoop::new(1);
    r.run_until(5.0);
    let (mut att_sq, mut vert_sq, mut horiz_sq, mut n) = (0.0, 0.0, 0.0, 0.0);
    while r.state.time_us < 40_000_000 {
        r.step();
        let (dp, att) = r.errors();
        att_sq += att * att;
        vert_sq += dp.z * dp.z;
        horiz_sq += dp.x * dp.x + dp.y * dp.y;
        n += 1.0;
    }
    let (att, vert, horiz) = (
        (att_sq / n).sqrt(),
        (vert_sq / n).sqrt(),
        (horiz_sq / n).sqrt(),
    );
    println!("RMS: attitude {att:.3} deg, vertical {vert:.3} m, horizontal {horiz:.3} m");
    assert!(att < 1.0, "attitude RMS {att} deg");
    assert!(vert < 0.3, "vertical RMS {vert} m");
    // The GNSS's error (Gauss-Markov, 0.8 m per axis, 2.44 s as PX4's simulated receiver)
    // averages out over the filter's memory: measured 0.24 m.
    assert!(horiz < 0.5, "horizontal RMS {horiz} m");
    let s = r.est.status();
    assert!(s.ready() && s.resets == 0, "{s:?}");
}

#[test]
fn nees_over_fifty_seeded_runs_is_inside_its_band() {
    const RUNS: usize = 50;
    let checks: Vec<f64> = (0..12).map(|k| 10.0 + 2.5 * k as f64).collect();
    let mut sums = vec![0.0; checks.len()];
    let mut horiz = vec![0.0; checks.len()];
    for seed in 0..RUNS as u64 {
        let mut r = OpenLoop::new(seed + 1);
        for (k, t) in checks.iter().enumerate() {
            r.run_until(*t);
            sums[k] += r.nees_vel_att();
            horiz[k] += r.nees_horizontal_position();
        }
    }
    // The mean of 50 NEES of 6 degrees of freedom (velocity, attitude): 95 % of it within
    // [χ²(300)₀.₀₂₅, χ²(300)₀.₉₇₅] / 50 = [5.08, 7.00] for a consistent filter; of 2
    // (horizontal position, its GNSS error modelled): [χ²(100)₀.₀₂₅, χ²(100)₀.₉₇₅] / 50 =
    // [1.48, 2.59]. Measured (seeds 1-50): velocity and attitude 5.94-7.94, their mean 6.5,
    // 11 of 12 checks inside, the one outside (7.94) in the return's deceleration (slightly
    // overconfident there: velocity 4.3 against 3); horizontal position 2.03-2.46, every
    // check inside.
    let means: Vec<f64> = sums.iter().map(|s| s / RUNS as f64).collect();
    let pos: Vec<f64> = horiz.iter().map(|s| s / RUNS as f64).collect();
    println!("mean NEES, velocity and attitude: {means:.3?}\nhorizontal position: {pos:.2?}");
    let inside = means.iter().filter(|m| (5.08..=7.0).contains(*m)).count();
    let overall = means.iter().sum::<f64>() / means.len() as f64;
    assert!((5.08..=7.0).contains(&overall), "mean {overall}: {means:?}");
    assert!(
        inside >= 11 && means.iter().all(|m| *m < 9.0),
        "{inside} inside: {means:?}"
    );
    assert!(
        pos.iter().all(|m| (1.48..=2.59).contains(m)),
        "position: {pos:?}"
    );
}

#[test]
fn a_heading_ninety_degrees_off_in_flight_recovers() {
    let mut r = OpenLoop::new(3);
    r.run_until(15.0);
    r.est.perturb_heading(std::f64::consts::FRAC_PI_2);
    r.run_until(16.0);
    assert!(r.errors().1 > 80.0, "the error took");
    r.run_until(30.0);
    let (_, att) = r.errors();
    assert!(att < 1.0, "attitude error {att} deg after 14 s");
    assert!(r.est.status().resets >= 1, "recovered by a heading reset");
}

#[test]
fn a_ten_second_gnss_outage_drifts_less_than_two_metres() {
    let mut r = OpenLoop::new(4);
    r.run_until(13.0);
    let (before, _) = r.errors();
    r.gnss_on = false;
    r.run_until(23.0);
    let (after, _) = r.errors();
    let drift = (after - before).xy().norm();
    println!("drift over a 10 s outage: {drift:.2} m");
    assert!(drift < 2.0, "drift {drift} m");
    let s = r.est.status();
    assert!(
        !s.pos_horiz_valid && s.attitude_valid && s.pos_vert_valid,
        "dead reckoning shows: {s:?}"
    );
    r.gnss_on = true;
    r.run_until(28.0);
    assert!(r.est.status().ready());
}

#[test]
fn a_gnss_outlier_is_rejected_and_shows_in_the_status() {
    let mut r = OpenLoop::new(5);
    r.run_until(10.0);
    let before = r.est.status().rejected_gnss;
    let e0 = r.est.estimate().expect("aligned").pos_ned_m;
    let mut g = vtol_sitl::estimator::GnssSample {
        time_us: r.state.time_us + 1,
        pos_ned_m: e0 + Vector3::new(30.0, 0.0, 0.0),
        vel_ned_mps: Vector3::zeros(),
        eph_m: 1.0,
        epv_m: 1.0,
        fix_type: 3,
        satellites: 12,
    };
    r.est.gnss(g);
    r.run_until(10.5);
    let s = r.est.status();
    assert_eq!(s.rejected_gnss, before + 1, "{s:?}");
    let moved = (r.est.estimate().expect("aligned").pos_ned_m - e0).norm();
    assert!(moved < 0.5, "moved {moved} m");
    // An outlier is no fix to fly on: NaN never gets in either.
    g.pos_ned_m.x = f64::NAN;
    r.est.gnss(g);
    r.run_until(11.0);
    assert!(
        r.est
            .estimate()
            .expect("aligned")
            .pos_ned_m
            .iter()
            .all(|v| v.is_finite())
    );
    let _ = UnitQuaternion::<f64>::identity();
}

fn bench(vehicle: sitl::Vehicle, duration_s: f64) -> DirectFlight {
    bench_at(vehicle, duration_s, HOME)
}

fn bench_at(vehicle: sitl::Vehicle, duration_s: f64, home: mission::geo::Geo) -> DirectFlight {
    let opts = RunOptions {
        vehicle,
        controller: ControllerKind::Cascade,
        speedup: vtol_sitl::plant_link::Speedup::Max,
        ports: vtol_sitl::run::Ports::Instance(0),
        home,
        hil_rate_hz: RATE_HZ,
        duration_s: Some(duration_s),
        log: None,
        vtol_type: false,
        bench: true,
        signing_key: None,
        hold_on_ground: false,
        on_bound: None,
    };
    fly_direct_with(&opts, &[("EST_MODE", 1.0)]).expect("direct flight")
}

#[test]
fn the_bench_mission_flies_on_the_estimate() {
    let f = bench(vehicle(1), 150.0);
    let end = f.states.last().expect("states");
    assert!(
        end.on_ground && end.attached.is_empty() && end.crash.is_none(),
        "mission flown"
    );
    let start = sitl::Plant::new(vehicle(1)).state();
    let (mut att_sq, mut vert_sq, mut horiz_sq, mut n) = (0.0, 0.0, 0.0, 0.0);
    for (k, e) in f.flown.iter().enumerate() {
        let t = if k == 0 { &start } else { &f.states[k - 1] };
        if t.on_ground {
            continue;
        }
        let att = (e.attitude.inverse() * t.attitude).angle().to_degrees();
        att_sq += att * att;
        vert_sq += (e.pos_ned_m.z - t.pos_ned_m.z).powi(2);
        horiz_sq += (e.pos_ned_m - t.pos_ned_m).xy().norm_squared();
        n += 1.0;
    }
    let (att, vert, horiz) = (
        (att_sq / n).sqrt(),
        (vert_sq / n).sqrt(),
        (horiz_sq / n).sqrt(),
    );
    println!(
        "closed loop RMS in the air: attitude {att:.3} deg, vertical {vert:.3} m, \
         horizontal {horiz:.3} m"
    );
    // The figures: position < 0.5 m, attitude < 1 deg RMS against the truth.
    assert!(
        att < 1.0 && vert < 0.3 && horiz < 0.5,
        "attitude {att} deg, vertical {vert} m, horizontal {horiz} m"
    );
    assert!(
        f.vehicle.estimator.is_some_and(|s| s.attitude_valid),
        "flew on the estimator"
    );
}

#[test]
fn far_from_zurich_the_field_is_homes_and_the_estimate_holds_its_heading() {
    // Sydney: declination +12.7°, inclination −64.6° (the field points up), against Zurich's
    // +2.7°, 64.3°: the plant's magnetometer and the autopilot's reference both come from the
    // geomagnetic model at home, so the heading is right there too.
    let sydney = mission::geo::Geo {
        lat_deg: -33.9,
        lon_deg: 151.2,
        alt_m: 20.0,
    };
    let v = vehicle(2);
    let mut link = SensorLink::new(&v, &sydney, RATE_HZ);
    let still = sitl::Plant::new(v.clone()).state();
    let mag = link
        .messages(&still)
        .into_iter()
        .find_map(|m| match m {
            MavMessage::HIL_SENSOR(s) => decode_sensors(&s).mag.map(|m| m.field_frd_gauss),
            _ => None,
        })
        .expect("a magnetometer sample");
    let want = Vector3::from(mission::geomag::field_ned_gauss(-33.9, 151.2));
    assert!((mag - want).norm() < 0.03, "{mag:?} vs {want:?}");
    assert!(
        mag.z < 0.0,
        "south of the magnetic equator the field points up"
    );
    let f = bench_at(v.clone(), 60.0, sydney);
    let start = sitl::Plant::new(v).state();
    let mut worst: f64 = 0.0;
    for (k, e) in f.flown.iter().enumerate().skip(2500) {
        let t = if k == 0 { &start } else { &f.states[k - 1] };
        worst = worst.max((e.attitude.inverse() * t.attitude).angle().to_degrees());
    }
    assert!(worst < 3.0, "attitude error up to {worst} deg at Sydney");
}

/// `sim` of the paper's staggered releases with the cascade on the physical vehicle, on the
/// truth and on the estimator: the altitude excursions (the true state's either way).
fn staggered(estimator: bool) -> vtol_sitl::sim::Summary {
    let root = env!("CARGO_MANIFEST_DIR");
    let scenario = mission::Scenario::load(std::path::Path::new(&format!(
        "{root}/mission/scenarios/paper-staggered.toml"
    )))
    .expect("scenario");
    let vehicle = sitl::Vehicle::load(std::path::Path::new(&format!(
        "{root}/sitl/vehicles/paper.toml"
    )))
    .expect("vehicle");
    let mut opts = vtol_sitl::sim::SimOptions::for_scenario(&scenario);
    opts.controller = ControllerKind::Cascade;
    opts.record_rate_hz = 0;
    if estimator {
        opts.params.insert("EST_MODE".into(), 1.0);
    }
    vtol_sitl::sim::fly(&scenario, &vehicle, &opts)
        .expect("flight")
        .summary
}

#[test]
fn sim_flies_the_releases_on_the_estimator_and_reports_them_next_to_truth() {
    let truth = staggered(false);
    let est = staggered(true);
    assert!(
        !truth.estimator && est.estimator,
        "each flew on what it says"
    );
    assert!(!truth.crashed && !est.crashed);
    for (t, e) in truth.events.iter().zip(&est.events) {
        println!(
            "release at {} s: altitude excursion {:.3} m on the truth, {:.3} m on the estimator",
            t.time_s, t.max_altitude_error_m, e.max_altitude_error_m
        );
        // The same release: on the estimator the excursion is still a few centimetres (the
        // estimate's height lags the step in specific force a little), not the paper
        // controller's 0.4 m.
        assert!(e.max_altitude_error_m < 0.1, "{e:?}");
        assert!(
            e.max_altitude_error_m > 0.5 * t.max_altitude_error_m,
            "{e:?} vs {t:?}"
        );
    }
}

/// A long GNSS outage in a hover, as PX4's EKF2 rides one out: after EKF2_NOAID_TOUT it fuses
/// the last position as a fake one (EKF2_NOAID_NOISE), so the velocity estimate stays near
/// the truth's (still) and the tilt estimate does not wander: what a blind descent flies on.
#[test]
fn a_minute_without_gnss_in_a_hover_keeps_the_velocity_and_the_tilt() {
    let mut r = OpenLoop::new(5);
    r.run_until(35.0);
    r.gnss_on = false;
    let mut worst_vel = 0.0f64;
    let mut worst_att = 0.0f64;
    while (r.state.time_us as f64) < 95e6 {
        r.run_until(r.state.time_us as f64 * 1e-6 + 1.0);
        let e = r.est.estimate().expect("aligned");
        let t = r.history.back().expect("a step");
        worst_vel = worst_vel.max((e.vel_ned_mps - t.vel_ned_mps).xy().norm());
        worst_att = worst_att.max(r.errors().1);
    }
    println!("over a 60 s outage: velocity error {worst_vel:.2} m/s, attitude {worst_att:.2} deg");
    assert!(worst_vel < 1.0, "velocity error {worst_vel:.2} m/s");
    assert!(worst_att < 1.0, "attitude error {worst_att:.2} deg");
    assert!(
        !r.est.status().pos_horiz_valid,
        "a fake position is no position"
    );
}

/// A barometer that goes silent in flight, as PX4's EKF2 takes it whatever EKF2_HGT_REF says:
/// the height falls back to the GNSS altitude, stays valid and near the truth.
#[test]
fn a_lost_barometer_falls_back_to_the_gnss_altitude() {
    for hgt_ref in [0.0, 1.0] {
        let mut r = OpenLoop::new(6);
        let v = vehicle(6);
        let mut p =
            vtol_sitl::sim::params_for_vehicle(&v, ControllerKind::Cascade).expect("params");
        p.set("EKF2_HGT_REF", hgt_ref).expect("EKF2_HGT_REF");
        r.est = Estimator::new(
            EstimatorParams::from_params(&p)
                .expect("params")
                .at_origin(&HOME),
        );
        r.run_until(20.0);
        r.baro_on = false;
        let mut worst = 0.0f64;
        while (r.state.time_us as f64) < 80e6 {
            r.run_until(r.state.time_us as f64 * 1e-6 + 0.5);
            let e = r.est.estimate().expect("aligned");
            let t = r.history.back().expect("a step");
            worst = worst.max((e.pos_ned_m.z - t.pos_ned_m.z).abs());
            assert!(
                r.est.status().pos_vert_valid,
                "EKF2_HGT_REF {hgt_ref}: height lost"
            );
        }
        println!("EKF2_HGT_REF {hgt_ref}: a minute without the baro, height error {worst:.2} m");
        assert!(
            worst < 2.0,
            "EKF2_HGT_REF {hgt_ref}: height error {worst:.2} m"
        );
    }
}
