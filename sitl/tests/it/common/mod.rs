//! Shared helpers for the plant's integration tests.
#![allow(dead_code)]

use nalgebra::{Matrix3, Vector3};
use sitl::{ActuatorCommand, InitialState, Plant, Vehicle};

/// A small deterministic generator for test cases (64-bit LCG, high bits).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [-a, a].
    pub fn sym(&mut self, a: f64) -> f64 {
        (2.0 * self.unit() - 1.0) * a
    }
    pub fn vec(&mut self, a: f64) -> Vector3<f64> {
        Vector3::new(self.sym(a), self.sym(a), self.sym(a))
    }
}

/// `paper.toml`'s rigid body without its wing (`[aero]` dropped): the closed forms these tests
/// check (free fall, hover, conservation laws) are those of the rigid body and its rotors.
pub fn paper() -> Vehicle {
    let mut v = paper_with_wing();
    v.aero = None;
    v
}

/// `paper.toml` as it is, forward-flight aerodynamics included.
pub fn paper_with_wing() -> Vehicle {
    Vehicle::load(concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles/paper.toml")).expect("paper.toml")
}

pub fn paper_faithful() -> Vehicle {
    Vehicle::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/vehicles/paper-faithful.toml"
    ))
    .expect("paper-faithful.toml")
}

/// The paper vehicle hovering at 50 m with its exact hover rotor speeds.
pub fn hovering(vehicle: Vehicle) -> (Plant, ActuatorCommand) {
    let probe = Plant::new(vehicle.clone());
    let hover = probe.hover_rotor_speeds().expect("hover");
    let plant = Plant::with_initial(
        vehicle,
        InitialState::at_rest(Vector3::new(0.0, 0.0, -50.0), hover),
    );
    (plant, ActuatorCommand::rotors(hover))
}

/// Table 1 of the paper, as printed (paper body axes, products of inertia off the diagonal).
pub fn table1() -> [(&'static str, f64, Matrix3<f64>); 3] {
    [
        (
            "all attached",
            36.47,
            Matrix3::new(10.4292, 0.0, 0.0570, 0.0, 1.4340, 0.0, 0.0570, 0.0, 11.8074),
        ),
        (
            "right released",
            34.47,
            Matrix3::new(
                9.3780, 0.1684, 0.0429, 0.1684, 1.3254, 0.0872, 0.0429, 0.0872, 10.6626,
            ),
        ),
        (
            "both released",
            32.47,
            Matrix3::new(8.3268, 0.0, 0.0288, 0.0, 1.2168, 0.0, 0.0288, 0.0, 9.5178),
        ),
    ]
}
