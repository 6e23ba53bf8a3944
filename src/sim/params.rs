//! The autopilot's parameters for a vehicle file: what `run` and `sim` tell the autopilot
//! about the airframe, its battery and its sensors (as a PX4 airframe file and a user's EKF2
//! settings would).

use sitl::Vehicle;

use crate::control::ControllerKind;
use crate::params::{ParamError, Params};

/// The autopilot's parameters for a vehicle: defaults, the vehicle's take-off configuration
/// as the nominal vehicle (the autopilot is told the vehicle it takes off with, as a PX4
/// airframe file would), its stations and release threshold, and the controller.
pub fn params_for_vehicle(
    vehicle: &Vehicle,
    controller: ControllerKind,
) -> Result<Params, ParamError> {
    let mut p = Params::default();
    let nominal = vehicle.mass_properties(vehicle.all_stations());
    let inertia = vehicle.dynamics_inertia_kgm2(nominal);
    let r = &vehicle.rotors;
    let arm = r.rotors[0].position_m.xy().norm();
    let values = [
        ("VEH_MASS", nominal.mass_kg),
        ("VEH_IXX", inertia[(0, 0)]),
        ("VEH_IYY", inertia[(1, 1)]),
        ("VEH_IZZ", inertia[(2, 2)]),
        ("VEH_IXY", inertia[(0, 1)]),
        ("VEH_IXZ", inertia[(0, 2)]),
        ("VEH_IYZ", inertia[(1, 2)]),
        ("VEH_GRAVITY", vehicle.gravity_mps2),
        ("ROT_ARM", arm),
        ("ROT_K", r.thrust_coefficient),
        ("ROT_B", r.drag_coefficient.max(1e-9)),
        ("ROT_W_MIN", r.speed_min_radps),
        ("ROT_W_MAX", r.speed_max_radps),
        // The release servo waits the rotors' lag out (control::release).
        ("PLD_FF_LEAD", r.time_constant_s.clamp(0.0, 1.0)),
        // The PWM the plant releases at is the one the autopilot believes releases.
        ("PLD_REL_PWM", f64::from(vehicle.release_pwm_us)),
        ("CTL_TYPE", controller.param_value()),
        ("BAT1_N_CELLS", f64::from(vehicle.battery.cells)),
        ("BAT1_CAPACITY", vehicle.battery.capacity_mah),
        ("BAT1_V_CHARGED", vehicle.battery.cell_full_v),
        ("BAT1_V_EMPTY", vehicle.battery.cell_empty_v),
        // The pack feeds the rotors' power model when they have one (rotors.efficiency),
        // else the thrust^1.5 law from battery.hover_power_w.
        ("SIM_BAT_MOT_EFF", r.efficiency.unwrap_or(0.0)),
    ];
    for (name, v) in values.into_iter().chain(estimator_values(&vehicle.sensors)) {
        p.set(name, v)?;
    }
    if let Some(w) = vehicle.battery.hover_power_w {
        p.set("SIM_BAT_HOVER_W", w)?;
    }
    forward_values(vehicle, &mut p)?;
    for (i, key) in ["PLD_RIGHT_OUT", "PLD_LEFT_OUT"].iter().enumerate() {
        if let Some(s) = vehicle.stations.get(i) {
            p.set(key, f64::from(s.servo_output))?;
            let (mass_kg, pos) = station_as_point(vehicle, i);
            let n = i + 1;
            p.set(&format!("PLD_{n}_MASS"), mass_kg)?;
            for (axis, x) in ["X", "Y", "Z"].iter().zip(pos.iter()) {
                p.set(&format!("PLD_{n}_POS_{axis}"), *x)?;
            }
        }
    }
    Ok(p)
}

/// Forward flight: a vehicle without `[aero]` is a multicopter only (VT_TYPE 0); one with a
/// wing has its stall speed told (as a PX4 airframe's FW_AIRSPD_STALL is set). The vehicle's
/// pusher and surfaces must be on the outputs the autopilot drives.
fn forward_values(vehicle: &Vehicle, p: &mut Params) -> Result<(), ParamError> {
    use crate::control::fixedwing::{PUSHER_OUTPUT, SURFACE_OUTPUTS};
    let Some(a) = &vehicle.aero else {
        return p.set("VT_TYPE", 0.0);
    };
    let wired = a.pusher.output == PUSHER_OUTPUT && a.surfaces.outputs == SURFACE_OUTPUTS;
    if !wired {
        tracing::warn!(
            "{}: the pusher and surfaces are not on outputs 5-8, where the autopilot drives them: forward flight is off (VT_TYPE 0)",
            vehicle.source
        );
        return p.set("VT_TYPE", 0.0);
    }
    p.set("VT_TYPE", 2.0)?;
    let m = vehicle.mass_properties(vehicle.all_stations()).mass_kg;
    p.set("FW_AIRSPD_STALL", a.stall_speed_at(m, vehicle.gravity_mps2))?;
    // The surfaces' full moments at the autopilot's trim airspeed: q̄ S (b or c) C_δ δ_max.
    let v = p.get("FW_AIRSPD_TRIM")?;
    let qs = 0.5 * a.air_density_kgpm3 * v * v * a.wing.area_m2 * a.surfaces.max_rad;
    p.set(
        "FW_AIL_EFF",
        qs * a.wing.span_m * a.surfaces.c_roll_aileron_per_rad,
    )?;
    p.set(
        "FW_ELEV_EFF",
        qs * a.wing.chord_m * a.surfaces.c_pitch_elevator_per_rad,
    )
}

/// Station `i` as the release feed-forward sees it: the mass that leaves and the point whose
/// loss moves the moment centre of the plant (the CG, or the reference point when the
/// vehicle's dynamics keep the CG fixed, `cg_shift = false`) where the plant moves it, from
/// the take-off configuration and the one without the station: `m = M − M'`,
/// `r = (M c − M' c') / m`. For a vehicle file with stations given by mass and position this
/// is that position; for a tabulated one (Table 1) it is what its tables imply.
fn station_as_point(vehicle: &Vehicle, i: usize) -> (f64, nalgebra::Vector3<f64>) {
    let all = vehicle.all_stations();
    let with = vehicle.mass_properties(all);
    let without = vehicle.mass_properties(all.without(i));
    let m = with.mass_kg - without.mass_kg;
    if m <= 0.0 {
        return (0.0, nalgebra::Vector3::zeros());
    }
    let (c, c_) = (
        vehicle.moment_centre_m(with),
        vehicle.moment_centre_m(without),
    );
    (m, (c * with.mass_kg - c_ * without.mass_kg) / m)
}

/// The estimator's parameters for the vehicle file's sensors, as a user sets EKF2's from the
/// datasheets: the noise densities and random walks, the GNSS velocity noise, latency and slow
/// error, the
/// baro noise, the magnetometer's noise, the home field's declination,
/// inclination and strength.
/// An ideal sensor set gets the parameters' floors (the filter needs some noise). EST_MODE
/// is 1 unless the file says `estimator = false`.
fn estimator_values(s: &sitl::sensors::SensorParams) -> [(&'static str, f64); 15] {
    let [n, e, d] = s.mag.field_ned_gauss;
    [
        // The field from home: the autopilot looks it up at its origin, as PX4's EKF2 does.
        (
            "EKF2_DECL_TYPE",
            if s.mag.field_from_home { 1.0 } else { 0.0 },
        ),
        ("EST_MODE", if s.estimator { 1.0 } else { 0.0 }),
        ("EKF2_GYR_NOISE", s.imu.gyro_noise_density.max(1e-5)),
        ("EKF2_ACC_NOISE", s.imu.accel_noise_density.max(1e-4)),
        ("EKF2_GYR_B_NOISE", s.imu.gyro_bias_walk.max(1e-6)),
        ("EKF2_ACC_B_NOISE", s.imu.accel_bias_walk.max(1e-5)),
        (
            "EKF2_GPS_V_NOISE",
            s.gnss.velocity_noise_mps.clamp(0.01, 5.0),
        ),
        ("EKF2_BARO_NOISE", s.baro.noise_m.clamp(0.01, 15.0)),
        ("EKF2_MAG_NOISE", s.mag.noise_gauss.clamp(1e-4, 1.0)),
        ("EKF2_GPS_DELAY", (s.gnss.latency_s * 1e3).clamp(0.0, 300.0)),
        (
            "EKF2_GPSB_SIG",
            s.gnss.position_sigma_m[0]
                .max(s.gnss.position_sigma_m[1])
                .clamp(0.0, 10.0),
        ),
        ("EKF2_GPSB_TAU", s.gnss.position_tau_s.clamp(1.0, 3600.0)),
        ("EKF2_MAG_DECL", e.atan2(n).to_degrees()),
        ("EKF2_MAG_INCL", d.atan2(n.hypot(e)).to_degrees()),
        (
            "EKF2_MAG_STR",
            (n * n + e * e + d * d).sqrt().clamp(0.1, 1.0),
        ),
    ]
}
