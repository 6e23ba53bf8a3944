//! One RK4 plant step (1 ms) of the paper's vehicle in hover, each rotational formulation.
//! Target (issue 2): <= 0.5 µs per step on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use sitl::{ActuatorCommand, InitialState, Plant, Rotation, Vehicle};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for rotation in [Rotation::NewtonEuler, Rotation::EulerLagrange] {
        let mut vehicle = Vehicle::paper();
        vehicle.rotation = rotation;
        let probe = Plant::new(vehicle.clone());
        let hover = probe.hover_rotor_speeds().expect("hover");
        let init = InitialState::at_rest(Vector3::new(0.0, 0.0, -50.0), hover);
        let mut plant = Plant::with_initial(vehicle, init);
        // Slightly asymmetric so the rotation equations do real work.
        let cmd = ActuatorCommand::rotors([hover[0] * 1.001, hover[1], hover[2], hover[3]]);
        c.bench_function(&format!("plant_step_1ms_{rotation:?}"), |b| {
            b.iter(|| black_box(plant.step(black_box(&cmd), 1000)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
