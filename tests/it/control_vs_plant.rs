//! The autopilot's control code and the plant's physics are written independently (the core
//! may not import the plant): here they are held against each other. The wrench the plant
//! makes from the mixer's rotor speeds is the one the mixer was asked for (eq. 20), and the
//! paper controller's Euler rates invert the plant's `W`.

use approx::assert_relative_eq;
use nalgebra::{Vector3, Vector4};
use vtol_sitl::control::mixer::{Mixer, MixerParams};

#[test]
fn the_mixer_inverts_the_plant_rotor_model() {
    let m = Mixer::new(MixerParams {
        arm_m: 0.5,
        thrust_coefficient: 1.2,
        drag_coefficient: 0.083,
        speed_min_radps: 0.0,
        speed_max_radps: 14.0,
    });
    let rotors = sitl::rotor::RotorSet {
        rotors: sitl::rotor::RotorSet::x_layout(0.5, 0.0),
        thrust_coefficient: 1.2,
        drag_coefficient: 0.083,
        speed_min_radps: 0.0,
        speed_max_radps: 14.0,
        time_constant_s: 0.0,
        efficiency: None,
    };
    for (thrust, torque) in [
        (300.0, Vector3::new(5.0, -3.0, 2.0)),
        (357.77, Vector3::new(14.0, -4.6, 1.0)),
        (200.0, Vector3::new(-8.0, 6.0, -1.5)),
    ] {
        let out = m.mix(thrust, &torque);
        assert!(!out.saturation.any());
        let sq = Vector4::from(out.rotor_speed_radps.map(|w| w * w));
        let w = rotors.effectiveness(&Vector3::zeros()) * sq;
        assert_relative_eq!(w[0], thrust, epsilon = 1e-9);
        assert_relative_eq!(Vector3::new(w[1], w[2], w[3]), torque, epsilon = 1e-9);
    }
}

#[test]
fn the_paper_controller_s_euler_rates_invert_the_plant_s_w() {
    let (roll, pitch) = (0.3, -0.4);
    let eta_dot = Vector3::new(0.2, -0.5, 0.7);
    let w = sitl::dynamics::euler_rate_matrix(&Vector3::new(roll, pitch, 0.0)).0;
    let back = vtol_sitl::control::paper::euler_rates(roll, pitch, &(w * eta_dot));
    assert!((back - eta_dot).norm() < 1e-12);
}
