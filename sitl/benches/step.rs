//! One RK4 plant step (1 ms) of the paper's vehicle in hover, each rotational formulation.
//! Target (issue 2): <= 0.5 µs per step on one core.
//!
//! The command is the exact hover, so the vehicle stays airborne however many iterations
//! criterion runs (a tumbling vehicle would crash, and a crashed plant does no work); the
//! arithmetic per step does not depend on the values. The run fails if the plant ever stopped
//! integrating.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use sitl::{ActuatorCommand, InitialState, Plant, Rotation, Vehicle};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for rotation in [Rotation::NewtonEuler, Rotation::EulerLagrange] {
        let mut vehicle = Vehicle::paper();
        vehicle.rotation = rotation;
        let hover = Plant::new(vehicle.clone())
            .hover_rotor_speeds()
            .expect("hover");
        let init = InitialState::at_rest(Vector3::new(0.0, 0.0, -50.0), hover);
        let mut plant = Plant::with_initial(vehicle, init);
        let cmd = ActuatorCommand::rotors(hover);
        c.bench_function(&format!("plant_step_1ms_{rotation:?}"), |b| {
            b.iter(|| black_box(plant.step(black_box(&cmd), 1000)))
        });
        let s = plant.state();
        assert!(
            !s.on_ground && s.crash.is_none() && s.fault.is_none(),
            "the plant stopped flying during the benchmark"
        );
        assert!(
            (s.pos_ned_m.z + 50.0).abs() < 1e-3,
            "hover drifted: {}",
            s.pos_ned_m
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
