//! `plant --px4` against a scripted PX4-like peer, built from the protocol as PX4's
//! `simulator_mavlink` speaks it (we cannot run PX4 here): the peer connects over TCP, takes
//! HIL_SENSOR / HIL_GPS / HIL_STATE_QUATERNION, and answers each state with
//! HIL_ACTUATOR_CONTROLS in PX4's quadrotor-X motor order (0..1) and a servo channel for the
//! release. It flies a lockstep hover on the ground truth with this project's cascade, releases
//! the right payload through PX4's output 9, and holds on.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use mavlink::dialects::common::{
    HIL_ACTUATOR_CONTROLS_DATA, HilActuatorControlsFlags, MavMessage, MavModeFlag,
};
use nalgebra::Vector3;
use vtol_sitl::control::{ControllerKind, FlightControl, Setpoint};
use vtol_sitl::link::frame::{frame, text_of};
use vtol_sitl::link::hil::decode_state;
use vtol_sitl::plant_link::px4::{px4_motor_order, take_frames};

#[test]
fn a_px4_like_peer_flies_a_lockstep_hover_and_a_release_over_tcp() {
    let vehicle = sitl::Vehicle::paper();
    let order = px4_motor_order(&vehicle).expect("a quad X");
    let w_max = vehicle.rotors.speed_max_radps;
    let params =
        vtol_sitl::sim::params_for_vehicle(&vehicle, ControllerKind::Cascade).expect("params");
    let mut control = FlightControl::from_params(&params).expect("control");
    // The plant, in this process, on a free port.
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let v = vehicle.clone();
    let server = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        rt.block_on(async move {
            let l = vtol_sitl::plant_link::px4::listen("127.0.0.1:0".parse().expect("addr"))
                .await
                .expect("listen");
            addr_tx.send(l.local_addr().expect("addr")).expect("send");
            let cfg = vtol_sitl::plant_link::HilConfig {
                autopilot: "127.0.0.1:1".parse().expect("addr"),
                rate_hz: 250,
                speedup: vtol_sitl::plant_link::Speedup::Max,
                home: mission::geo::DEFAULT_HOME,
                duration_s: Some(60.0),
                lockstep_from_start: false,
            };
            vtol_sitl::plant_link::px4::serve_px4(sitl::Plant::new(v), l, cfg, stop_rx).await
        })
    });
    let addr = addr_rx
        .recv_timeout(Duration::from_secs(10))
        .expect("listening");
    let mut tcp = TcpStream::connect(addr).expect("connect as PX4 does");
    tcp.set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    let home = mission::geo::DEFAULT_HOME;
    let (mut buf, mut chunk) = (Vec::new(), [0u8; 8192]);
    let (mut sensors, mut gps, mut seq) = (0u32, 0u32, 0u8);
    let mut last_sensor_us = None;
    let mut released_text = None;
    let mut alt_at_release = None;
    let mut worst_after = 0.0f64;
    let last_alt = 'flight: loop {
        let n = tcp.read(&mut chunk).expect("the plant's stream");
        assert!(n > 0, "the plant closed the stream early");
        buf.extend_from_slice(&chunk[..n]);
        for m in take_frames(&mut buf) {
            match m {
                MavMessage::HIL_SENSOR(s) => {
                    assert_eq!(s.fields_updated.bits() & 0x3F, 0x3F, "the IMU every step");
                    assert!(
                        last_sensor_us.is_none_or(|t| s.time_usec == t + 4000),
                        "one state at a time, in lockstep"
                    );
                    last_sensor_us = Some(s.time_usec);
                    sensors += 1;
                }
                MavMessage::HIL_GPS(_) => gps += 1,
                MavMessage::STATUSTEXT(t) => released_text = Some(text_of(&t.text)),
                MavMessage::HIL_STATE_QUATERNION(s) => {
                    let st = decode_state(&s, &home);
                    let t = s.time_usec as f64 * 1e-6;
                    let last_alt = -st.pos_ned_m.z;
                    let sp = Setpoint::hold(Vector3::new(0.0, 0.0, -5.0), 0.0);
                    let out = control.update(&st, &sp, 0.004);
                    let mut controls = [0.0f32; 16];
                    for (i, r) in order.iter().enumerate() {
                        controls[i] = (out.mixer.rotor_speed_radps[*r] / w_max) as f32;
                    }
                    // PX4's output 9 (controls[8]): a servo at 1900 µs from 20 s.
                    if t >= 20.0 {
                        controls[8] = 0.8;
                        alt_at_release.get_or_insert(last_alt);
                    }
                    if t > 22.0 {
                        worst_after = worst_after.max((last_alt - 5.0f64).abs());
                    }
                    let a = MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
                        time_usec: s.time_usec,
                        controls,
                        mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
                        flags: HilActuatorControlsFlags::from_bits_truncate(1),
                    });
                    tcp.write_all(&frame(1, 1, seq, &a)).expect("answer");
                    seq = seq.wrapping_add(1);
                    if t >= 35.0 {
                        break 'flight last_alt;
                    }
                }
                _ => {}
            }
        }
    };
    drop(tcp);
    let _ = stop_tx.send(true);
    let summary = server.join().expect("server thread").expect("served");
    println!(
        "{sensors} HIL_SENSOR, {gps} HIL_GPS; altitude {last_alt:.2} m; after the release within {worst_after:.3} m of 5 m"
    );
    assert!(sensors >= 35 * 250 - 5, "a HIL_SENSOR per step: {sensors}");
    assert!((340..=360).contains(&gps), "GNSS at 10 Hz: {gps}");
    assert!((last_alt - 5.0).abs() < 0.2, "hovers at 5 m: {last_alt}");
    assert!(
        alt_at_release.is_some_and(|a: f64| (a - 5.0).abs() < 0.2),
        "steady before the release"
    );
    assert_eq!(
        released_text.as_deref(),
        Some("payload right released (output 9)")
    );
    assert!(worst_after < 0.5, "holds after the release: {worst_after}");
    assert!(
        summary.final_state.attached.len() < 2,
        "the plant lost a payload"
    );
}
