//! Vehicle files (TOML): schema, loading and validation into a [`Vehicle`].
//!
//! Every value is checked on load; an error names the file, the field and the allowed range.
//! All vectors and tensors in a vehicle file are FRD body axes relative to the airframe
//! reference point, except a `tabulated` table, which is written exactly as the paper's Table 1
//! prints it (see [`crate::paper`]). `sitl/vehicles/paper.toml` documents every field.

use std::collections::BTreeSet;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

use crate::ground::GroundParams;
use crate::mass::{
    InertiaError, MAX_STATIONS, MassModel, MassProperties, RigidBody, StationSet, check_inertia,
};
use crate::paper::{ProductsSign, table_to_tensor_frd};
use crate::rotor::RotorSet;
use crate::wind::WindParams;

/// The default vehicle, built into the binary so `vtol-sitl` works from anywhere.
pub const PAPER_VEHICLE_TOML: &str = include_str!("../vehicles/paper.toml");
/// Its path in the repository.
pub const PAPER_VEHICLE_PATH: &str = "sitl/vehicles/paper.toml";

/// An error loading a vehicle file.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: {field} = {value}: {allowed}")]
    Invalid {
        file: String,
        field: String,
        value: String,
        allowed: String,
    },
}

/// Which rotational equations the plant integrates.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Rotation {
    /// Unit quaternion + `I ω̇ + ω × I ω = τ` (no singularity): the default.
    #[default]
    NewtonEuler,
    /// The paper's Z-Y-X Euler-angle Lagrangian form (singular at pitch ±90°).
    EulerLagrange,
}

/// A payload station as the rest of the system sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct StationInfo {
    pub name: String,
    /// Servo output (1-based, MAVLink numbering) whose PWM releases the station.
    pub servo_output: u8,
}

/// A validated vehicle, ready for the plant.
#[derive(Clone, Debug, PartialEq)]
pub struct Vehicle {
    pub name: String,
    pub description: String,
    /// Where it was loaded from (for messages).
    pub source: String,
    pub rotation: Rotation,
    /// Rotor moments about the current CG (true) or about the reference point (false, the
    /// paper's model: the CG is taken to stay where it was).
    pub cg_shift: bool,
    pub gravity_mps2: f64,
    /// Integration step, µs.
    pub step_us: u64,
    pub rotors: RotorSet,
    pub stations: Vec<StationInfo>,
    pub mass_model: MassModel,
    /// A PWM at or above this on a station's servo output releases it.
    pub release_pwm_us: u16,
    pub ground: GroundParams,
    pub wind: WindParams,
    /// Quadratic body drag `F = −c |v_air| v_air`, kg/m.
    pub drag_kgpm: f64,
    /// Mass properties of every set of attached stations, indexed by its bit mask.
    configurations: Vec<MassProperties>,
}

impl Vehicle {
    /// Loads and validates a vehicle file.
    pub fn load(path: impl AsRef<Path>) -> Result<Vehicle, VehicleError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| VehicleError::Io {
            file: file.clone(),
            source,
        })?;
        Vehicle::from_toml(&text, &file)
    }

    /// The built-in copy of `sitl/vehicles/paper.toml`.
    pub fn paper() -> Vehicle {
        // The built-in file is validated by the test suite; failing here is a build defect.
        Vehicle::from_toml(PAPER_VEHICLE_TOML, PAPER_VEHICLE_PATH)
            .unwrap_or_else(|e| panic!("built-in vehicle is invalid: {e}"))
    }

    /// Parses and validates vehicle TOML; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Vehicle, VehicleError> {
        let raw: VehicleFile = toml::from_str(text).map_err(|e| VehicleError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', "\n  "),
        })?;
        raw.validate(file)
    }

    /// Mass properties with the stations in `attached` on board.
    #[must_use]
    pub fn mass_properties(&self, attached: StationSet) -> &MassProperties {
        let idx = usize::from(attached.bits()) & (self.configurations.len() - 1);
        &self.configurations[idx]
    }

    /// All stations.
    #[must_use]
    pub fn all_stations(&self) -> StationSet {
        StationSet::first(self.stations.len())
    }

    /// The point thrust moments are taken about in a configuration.
    #[must_use]
    pub fn moment_centre_m(&self, props: &MassProperties) -> Vector3<f64> {
        if self.cg_shift {
            props.cg_m
        } else {
            Vector3::zeros()
        }
    }

    /// The inertia the rotational dynamics use in a configuration: about the CG when the CG
    /// shift is modelled, about the reference point when not (as the paper uses Table 1).
    #[must_use]
    pub fn dynamics_inertia_kgm2(&self, props: &MassProperties) -> Matrix3<f64> {
        if self.cg_shift {
            props.inertia_cg_kgm2
        } else {
            props.inertia_ref_kgm2
        }
    }

    /// Index of the station with this name.
    #[must_use]
    pub fn station_index(&self, name: &str) -> Option<usize> {
        self.stations.iter().position(|s| s.name == name)
    }
}

// ---------------------------------------------------------------------------------------------
// File schema. `deny_unknown_fields` everywhere, so a misspelt key is an error, not a default.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VehicleFile {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    dynamics: DynamicsFile,
    rotors: RotorsFile,
    #[serde(default)]
    payload: PayloadFile,
    airframe: Option<AirframeFile>,
    #[serde(default, rename = "station")]
    stations: Vec<StationFile>,
    tabulated: Option<TabulatedFile>,
    #[serde(default)]
    ground: GroundFile,
    #[serde(default)]
    wind: WindFile,
    #[serde(default)]
    drag: DragFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DynamicsFile {
    #[serde(default)]
    rotation: Rotation,
    #[serde(default = "yes")]
    cg_shift: bool,
    #[serde(default = "default_gravity")]
    gravity_mps2: f64,
    #[serde(default = "default_rate")]
    integrator_rate_hz: u32,
}

impl Default for DynamicsFile {
    fn default() -> Self {
        DynamicsFile {
            rotation: Rotation::default(),
            cg_shift: true,
            gravity_mps2: default_gravity(),
            integrator_rate_hz: default_rate(),
        }
    }
}

fn yes() -> bool {
    true
}
fn default_gravity() -> f64 {
    9.81
}
fn default_rate() -> u32 {
    1000
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum Layout {
    X,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RotorsFile {
    layout: Layout,
    arm_length_m: f64,
    #[serde(default)]
    plane_z_m: f64,
    thrust_coefficient: f64,
    drag_coefficient: f64,
    #[serde(default)]
    speed_min_radps: f64,
    speed_max_radps: f64,
    #[serde(default)]
    time_constant_s: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PayloadFile {
    #[serde(default = "default_release_pwm")]
    release_pwm_us: u16,
}

impl Default for PayloadFile {
    fn default() -> Self {
        PayloadFile {
            release_pwm_us: default_release_pwm(),
        }
    }
}

fn default_release_pwm() -> u16 {
    1700
}

type Mat = [[f64; 3]; 3];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AirframeFile {
    mass_kg: f64,
    cg_m: [f64; 3],
    inertia_ref_kgm2: Mat,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StationFile {
    name: String,
    servo_output: i64,
    mass_kg: Option<f64>,
    position_m: Option<[f64; 3]>,
    inertia_own_kgm2: Option<Mat>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TabulatedFile {
    products_sign: ProductsSign,
    #[serde(rename = "configuration")]
    configurations: Vec<TabulatedConfig>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TabulatedConfig {
    released: Vec<String>,
    mass_kg: f64,
    table_kgm2: Mat,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GroundFile {
    #[serde(default)]
    gear_height_m: f64,
    #[serde(default = "default_crash_speed")]
    crash_vertical_speed_mps: f64,
    #[serde(default = "default_crash_tilt")]
    crash_tilt_deg: f64,
}

impl Default for GroundFile {
    fn default() -> Self {
        GroundFile {
            gear_height_m: 0.0,
            crash_vertical_speed_mps: default_crash_speed(),
            crash_tilt_deg: default_crash_tilt(),
        }
    }
}

fn default_crash_speed() -> f64 {
    3.0
}
fn default_crash_tilt() -> f64 {
    60.0
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct WindFile {
    #[serde(default)]
    velocity_ned_mps: [f64; 3],
    #[serde(default)]
    gust_intensity_mps: f64,
    gust_time_constant_s: Option<f64>,
    #[serde(default)]
    seed: u64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct DragFile {
    #[serde(default)]
    coefficient_kgpm: f64,
}

// ---------------------------------------------------------------------------------------------
// Validation.

struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn fail(&self, field: &str, value: impl std::fmt::Display, allowed: &str) -> VehicleError {
        VehicleError::Invalid {
            file: self.file.to_string(),
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    /// `lo <= v <= hi` (with `lo_open`: `lo < v`).
    fn range(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        lo_open: bool,
        hi: f64,
    ) -> Result<f64, VehicleError> {
        let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
        if ok {
            Ok(v)
        } else {
            let allowed = format!(
                "must be a number {} {lo} and <= {hi}",
                if lo_open { ">" } else { ">=" }
            );
            Err(self.fail(field, v, &allowed))
        }
    }

    fn vector(&self, field: &str, v: [f64; 3], limit: f64) -> Result<Vector3<f64>, VehicleError> {
        for (i, c) in v.iter().enumerate() {
            self.range(&format!("{field}[{i}]"), *c, -limit, false, limit)?;
        }
        Ok(Vector3::from(v))
    }

    fn tensor(
        &self,
        field: &str,
        m: &Mat,
        allow_point_mass: bool,
    ) -> Result<Matrix3<f64>, VehicleError> {
        let t = Matrix3::from_fn(|r, c| m[r][c]);
        self.physical(field, &t, allow_point_mass, "")?;
        Ok(t)
    }

    fn physical(
        &self,
        field: &str,
        t: &Matrix3<f64>,
        allow_point_mass: bool,
        context: &str,
    ) -> Result<(), VehicleError> {
        check_inertia(t, allow_point_mass).map_err(|e: InertiaError| {
            let what = if allow_point_mass {
                "must be a symmetric positive semi-definite tensor whose principal moments satisfy the triangle inequalities"
            } else {
                "must be a symmetric positive definite tensor whose principal moments satisfy the triangle inequalities"
            };
            self.fail(
                field,
                format!("{:?}", t.transpose().as_slice().chunks(3).collect::<Vec<_>>()),
                &format!("{what}{context}; it {e}"),
            )
        })?;
        Ok(())
    }
}

impl VehicleFile {
    fn validate(self, file: &str) -> Result<Vehicle, VehicleError> {
        let ck = Checker { file };
        if self.name.trim().is_empty() {
            return Err(ck.fail("name", "\"\"", "must not be empty"));
        }

        // Dynamics.
        let d = &self.dynamics;
        let gravity_mps2 = ck.range("dynamics.gravity_mps2", d.gravity_mps2, 0.0, true, 100.0)?;
        let rate = d.integrator_rate_hz;
        if !(100..=100_000).contains(&rate) || 1_000_000 % rate != 0 {
            return Err(ck.fail(
                "dynamics.integrator_rate_hz",
                rate,
                "must be between 100 and 100000 and divide 1000000 (a whole number of microseconds per step)",
            ));
        }
        let step_us = u64::from(1_000_000 / rate);

        // Rotors.
        let r = &self.rotors;
        let Layout::X = r.layout;
        let arm = ck.range("rotors.arm_length_m", r.arm_length_m, 0.0, true, 50.0)?;
        let plane_z = ck.range("rotors.plane_z_m", r.plane_z_m, -10.0, false, 10.0)?;
        let k = ck.range(
            "rotors.thrust_coefficient",
            r.thrust_coefficient,
            0.0,
            true,
            1e6,
        )?;
        let b = ck.range(
            "rotors.drag_coefficient",
            r.drag_coefficient,
            0.0,
            false,
            1e6,
        )?;
        let smin = ck.range("rotors.speed_min_radps", r.speed_min_radps, 0.0, false, 1e5)?;
        let smax = ck.range("rotors.speed_max_radps", r.speed_max_radps, 0.0, true, 1e5)?;
        if smax <= smin {
            return Err(ck.fail(
                "rotors.speed_max_radps",
                smax,
                &format!("must be greater than rotors.speed_min_radps ({smin})"),
            ));
        }
        let min_tau = 5.0 * step_us as f64 * 1e-6;
        let tau = r.time_constant_s;
        if !(tau.is_finite() && (tau == 0.0 || (min_tau..=10.0).contains(&tau))) {
            return Err(ck.fail(
                "rotors.time_constant_s",
                tau,
                &format!(
                    "must be 0 (ideal rotors) or between {min_tau} (5 integration steps) and 10"
                ),
            ));
        }
        let rotors = RotorSet {
            rotors: RotorSet::x_layout(arm, plane_z),
            thrust_coefficient: k,
            drag_coefficient: b,
            speed_min_radps: smin,
            speed_max_radps: smax,
            time_constant_s: tau,
        };

        // Payload release threshold.
        let release_pwm_us = self.payload.release_pwm_us;
        if !(1000..=2200).contains(&release_pwm_us) {
            return Err(ck.fail(
                "payload.release_pwm_us",
                release_pwm_us,
                "must be between 1000 and 2200 µs",
            ));
        }

        // Stations: names and outputs.
        if self.stations.len() > MAX_STATIONS {
            return Err(ck.fail(
                "station",
                format!("{} stations", self.stations.len()),
                &format!("at most {MAX_STATIONS} stations"),
            ));
        }
        let mut names = BTreeSet::new();
        let mut outputs = BTreeSet::new();
        let mut stations = Vec::new();
        for (i, s) in self.stations.iter().enumerate() {
            let field = format!("station[{i}]");
            let name = s.name.trim();
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                return Err(ck.fail(
                    &format!("{field}.name"),
                    format!("{:?}", s.name),
                    "must be a non-empty name of letters, digits, '-' and '_'",
                ));
            }
            if !names.insert(name.to_string()) {
                return Err(ck.fail(&format!("{field}.name"), name, "must be unique"));
            }
            let Ok(out) = u8::try_from(s.servo_output) else {
                return Err(ck.fail(
                    &format!("{field}.servo_output"),
                    s.servo_output,
                    "must be a servo output from 1 to 16",
                ));
            };
            if !(1..=16).contains(&out) {
                return Err(ck.fail(
                    &format!("{field}.servo_output"),
                    out,
                    "must be a servo output from 1 to 16",
                ));
            }
            if !outputs.insert(out) {
                return Err(ck.fail(
                    &format!("{field}.servo_output"),
                    out,
                    "must differ from every other station's output",
                ));
            }
            stations.push(StationInfo {
                name: name.to_string(),
                servo_output: out,
            });
        }

        // Mass model.
        let mass_model = match (&self.airframe, &self.tabulated) {
            (Some(a), None) => {
                let mass = ck.range("airframe.mass_kg", a.mass_kg, 0.0, true, 1e5)?;
                let cg = ck.vector("airframe.cg_m", a.cg_m, 100.0)?;
                let i_ref = ck.tensor("airframe.inertia_ref_kgm2", &a.inertia_ref_kgm2, false)?;
                let airframe = RigidBody {
                    mass_kg: mass,
                    cg_m: cg,
                    inertia_cg_kgm2: i_ref - crate::mass::parallel_axis(mass, &cg),
                };
                if let Err(e) = check_inertia(&airframe.inertia_cg_kgm2, false) {
                    return Err(ck.fail(
                        "airframe.cg_m",
                        format!("{:?}", a.cg_m),
                        &format!(
                            "must be a CG about which airframe.inertia_ref_kgm2, moved there by the parallel-axis theorem, is still a physical tensor; about this one it {e}"
                        ),
                    ));
                }
                let mut bodies = Vec::new();
                for (i, s) in self.stations.iter().enumerate() {
                    let field = format!("station[{i}]");
                    let need = |what: &str| {
                        ck.fail(
                            &format!("{field}.{what}"),
                            "missing",
                            "is required with an [airframe] (mass model 'stations')",
                        )
                    };
                    let m = s.mass_kg.ok_or_else(|| need("mass_kg"))?;
                    let m = ck.range(&format!("{field}.mass_kg"), m, 0.0, true, 1e5)?;
                    let p = s.position_m.ok_or_else(|| need("position_m"))?;
                    let p = ck.vector(&format!("{field}.position_m"), p, 100.0)?;
                    let own = s.inertia_own_kgm2.ok_or_else(|| need("inertia_own_kgm2"))?;
                    let own = ck.tensor(&format!("{field}.inertia_own_kgm2"), &own, true)?;
                    bodies.push(RigidBody {
                        mass_kg: m,
                        cg_m: p,
                        inertia_cg_kgm2: own,
                    });
                }
                MassModel::Stations {
                    airframe,
                    stations: bodies,
                }
            }
            (None, Some(t)) => {
                for (i, s) in self.stations.iter().enumerate() {
                    if s.mass_kg.is_some() || s.position_m.is_some() || s.inertia_own_kgm2.is_some()
                    {
                        return Err(ck.fail(
                            &format!("station[{i}]"),
                            "mass_kg/position_m/inertia_own_kgm2",
                            "are not used with [tabulated] mass properties: remove them (the tables give mass and inertia)",
                        ));
                    }
                }
                let mut configurations = Vec::new();
                for (i, c) in t.configurations.iter().enumerate() {
                    let field = format!("tabulated.configuration[{i}]");
                    let mut attached = StationSet::first(stations.len());
                    for n in &c.released {
                        let Some(idx) = stations.iter().position(|s| &s.name == n) else {
                            return Err(ck.fail(
                                &format!("{field}.released"),
                                format!("{n:?}"),
                                &format!(
                                    "must name stations of this vehicle ({})",
                                    station_names(&stations)
                                ),
                            ));
                        };
                        attached = attached.without(idx);
                    }
                    if configurations.iter().any(|(s, _, _)| *s == attached) {
                        return Err(ck.fail(
                            &format!("{field}.released"),
                            format!("{:?}", c.released),
                            "must be listed once only",
                        ));
                    }
                    let mass = ck.range(&format!("{field}.mass_kg"), c.mass_kg, 0.0, true, 1e5)?;
                    let table = Matrix3::from_fn(|r, col| c.table_kgm2[r][col]);
                    let tensor = table_to_tensor_frd(&table, t.products_sign);
                    ck.physical(&format!("{field}.table_kgm2"), &tensor, false, "")?;
                    configurations.push((attached, mass, tensor));
                }
                let model = MassModel::Tabulated { configurations };
                // Every set of released stations must be listed: the order of releases is up
                // to the flight, and a missing one must not surface mid-air.
                for bits in 0..(1u16 << stations.len()) {
                    let set = StationSet::from_bits(bits);
                    if model.properties(set).is_none() {
                        let released: Vec<_> = (0..stations.len())
                            .filter(|i| !set.contains(*i))
                            .map(|i| stations[i].name.clone())
                            .collect();
                        return Err(ck.fail(
                            "tabulated.configuration",
                            format!("no entry with released = {released:?}"),
                            "must list every combination of released stations",
                        ));
                    }
                }
                model
            }
            (Some(_), Some(_)) => {
                return Err(ck.fail(
                    "airframe, tabulated",
                    "both given",
                    "give the mass properties one way: [airframe] with [[station]] masses, or [tabulated]",
                ));
            }
            (None, None) => {
                return Err(ck.fail(
                    "airframe",
                    "missing",
                    "mass properties are required: [airframe] with [[station]] masses, or [tabulated]",
                ));
            }
        };

        // Every configuration, computed once and checked.
        let mut configurations = Vec::with_capacity(1 << stations.len());
        for bits in 0..(1u16 << stations.len()) {
            let set = StationSet::from_bits(bits);
            let props = mass_model
                .properties(set)
                .ok_or_else(|| ck.fail("tabulated.configuration", bits, "missing configuration"))?;
            ck.physical(
                "mass",
                &props.inertia_cg_kgm2,
                false,
                &format!(
                    " about the CG with stations {:?} attached",
                    set_names(&stations, set)
                ),
            )?;
            configurations.push(props);
        }

        // Ground, wind, drag.
        let g = &self.ground;
        let ground = GroundParams {
            gear_height_m: ck.range("ground.gear_height_m", g.gear_height_m, 0.0, false, 10.0)?,
            crash_vertical_speed_mps: ck.range(
                "ground.crash_vertical_speed_mps",
                g.crash_vertical_speed_mps,
                0.0,
                true,
                100.0,
            )?,
            crash_tilt_rad: ck
                .range("ground.crash_tilt_deg", g.crash_tilt_deg, 0.0, true, 180.0)?
                .to_radians(),
        };
        let w = &self.wind;
        let wind = WindParams {
            velocity_ned_mps: ck.vector("wind.velocity_ned_mps", w.velocity_ned_mps, 100.0)?,
            gust_intensity_mps: ck.range(
                "wind.gust_intensity_mps",
                w.gust_intensity_mps,
                0.0,
                false,
                50.0,
            )?,
            gust_time_constant_s: ck.range(
                "wind.gust_time_constant_s",
                w.gust_time_constant_s.unwrap_or(2.0),
                0.0,
                true,
                1000.0,
            )?,
            seed: w.seed,
        };
        let drag_kgpm = ck.range(
            "drag.coefficient_kgpm",
            self.drag.coefficient_kgpm,
            0.0,
            false,
            1e4,
        )?;

        Ok(Vehicle {
            name: self.name.trim().to_string(),
            description: self.description,
            source: file.to_string(),
            rotation: self.dynamics.rotation,
            cg_shift: self.dynamics.cg_shift,
            gravity_mps2,
            step_us,
            rotors,
            stations,
            mass_model,
            release_pwm_us,
            ground,
            wind,
            drag_kgpm,
            configurations,
        })
    }
}

fn station_names(stations: &[StationInfo]) -> String {
    stations
        .iter()
        .map(|s| s.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

fn set_names(stations: &[StationInfo], set: StationSet) -> Vec<String> {
    set.iter()
        .filter_map(|i| stations.get(i).map(|s| s.name.clone()))
        .collect()
}
