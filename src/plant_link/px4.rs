//! PX4's simulator protocol (`vtol-sitl plant --px4`): the plant behind a TCP listener on
//! 4560 + instance, where PX4 SITL's `simulator_mavlink` connects as a client, as it does to
//! Gazebo-classic's and jMAVSim's bridges.
//!
//! - Out, each step, one write: `HIL_SENSOR` (IMU each step, magnetometer and barometer at 50
//!   Hz, `fields_updated`), `HIL_GPS` when a fix arrives, `HIL_STATE_QUATERNION` (ground truth);
//!   and the plant's notices (a release, a crash) as `STATUSTEXT`.
//! - In: `HIL_ACTUATOR_CONTROLS`. `controls[0..4]` are PX4's motors 1-4 of its quadrotor X
//!   (airframe 4001's geometry: 1 front right CCW, 2 rear left CCW, 3 front left CW, 4 rear
//!   right CW), each 0..1 of the rotors' largest speed (as Gazebo-classic's motor model reads
//!   them); `controls[i]` for `i >= 4` drives servo output `i + 1` as `(pwm − 1500) / 500`
//!   (−1..1), so PX4's output 9 (a servo or gripper function, or a PWM channel) releases the
//!   right payload and 10 the left, at 1700 µs or more (0.4).
//! - Lockstep, as those bridges: until PX4's first actuator message the plant runs free at the
//!   wall clock; after it, each step waits for PX4's answer to the state just sent.

use std::time::Duration;

use mavlink::dialects::common::{HIL_ACTUATOR_CONTROLS_DATA, MavMessage};
use sitl::rotor::Spin;
use sitl::{ActuatorCommand, Plant, Vehicle};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::time::Instant;
use tracing::{debug, info};

use super::{
    HilConfig, HilError, HilSummary, SensorLink, Speedup, actuator_command, notices, state_messages,
};
use crate::link::frame::{frame, parse_datagram};
use crate::link::hil::{HilActuators, decode_actuators, encode_notice};

/// PX4's simulator TCP port (plus the instance number).
pub const PX4_TCP_PORT_BASE: u16 = 4560;

/// PX4's quadrotor X motors 1-4: (front, right, spin) of each.
const PX4_QUAD_X: [(bool, bool, Spin); 4] = [
    (true, true, Spin::Ccw),
    (false, false, Spin::Ccw),
    (true, false, Spin::Cw),
    (false, true, Spin::Cw),
];

/// For PX4's motor `i`, the vehicle's rotor at its place with its spin.
///
/// # Errors
/// The vehicle's rotors are not an X whose spins match PX4's quadrotor X.
pub fn px4_motor_order(v: &Vehicle) -> Result<[usize; 4], String> {
    let mut order = [0; 4];
    for (i, (front, right, spin)) in PX4_QUAD_X.iter().enumerate() {
        let at = v.rotors.rotors.iter().position(|r| {
            (r.position_m.x > 0.0) == *front && (r.position_m.y > 0.0) == *right && r.spin == *spin
        });
        order[i] = at.ok_or_else(|| {
            format!(
                "PX4's motor {} ({} {}, {:?}) has no rotor of this vehicle at its place with its spin",
                i + 1,
                if *front { "front" } else { "rear" },
                if *right { "right" } else { "left" },
                spin
            )
        })?;
    }
    Ok(order)
}

/// PX4's actuator message as this plant's (its motors in the vehicle's rotor order).
#[must_use]
pub fn from_px4(a: &HIL_ACTUATOR_CONTROLS_DATA, order: &[usize; 4]) -> HilActuators {
    let mut ours = decode_actuators(a);
    let px4 = ours.rotor_fraction;
    for (i, r) in order.iter().enumerate() {
        ours.rotor_fraction[*r] = px4[i];
    }
    ours
}

/// The complete MAVLink frames at the front of a TCP byte stream, taken out of `buf` (a frame
/// not yet whole stays; bytes before a start marker are dropped).
pub fn take_frames(buf: &mut Vec<u8>) -> Vec<MavMessage> {
    let mut out = Vec::new();
    loop {
        let Some(start) = buf.iter().position(|b| *b == 0xFD || *b == 0xFE) else {
            buf.clear();
            return out;
        };
        buf.drain(..start);
        let need = match (buf.first(), buf.get(1), buf.get(2)) {
            (Some(0xFE), Some(len), _) => 8 + usize::from(*len),
            (Some(0xFD), Some(len), Some(flags)) => {
                12 + usize::from(*len) + if flags & 1 != 0 { 13 } else { 0 }
            }
            _ => return out,
        };
        if buf.len() < need {
            return out;
        }
        let frame: Vec<u8> = buf.drain(..need).collect();
        let parsed = parse_datagram(&frame);
        if parsed.is_empty() {
            // Not a frame after all (a stray marker): skip the marker byte, not the rest.
            let mut rest = frame[1..].to_vec();
            rest.extend_from_slice(buf);
            *buf = rest;
            continue;
        }
        out.extend(parsed.into_iter().map(|(_, m)| m));
    }
}

/// The PX4 side of one exchange: the plant's messages framed into one write.
struct Px4Peer {
    stream: TcpStream,
    seq: u8,
    inbox: Vec<u8>,
}

impl Px4Peer {
    async fn send(&mut self, msgs: &[MavMessage]) -> std::io::Result<()> {
        let mut bytes = Vec::with_capacity(msgs.len() * 64);
        for m in msgs {
            bytes.extend(frame(super::PLANT_SYSID, super::PLANT_COMPID, self.seq, m));
            self.seq = self.seq.wrapping_add(1);
        }
        self.stream.write_all(&bytes).await
    }

    /// PX4's next HIL_ACTUATOR_CONTROLS, until `deadline`. `Ok(None)`: none by then.
    async fn actuators(
        &mut self,
        deadline: Instant,
    ) -> std::io::Result<Option<HIL_ACTUATOR_CONTROLS_DATA>> {
        let mut chunk = [0u8; 4096];
        loop {
            for m in take_frames(&mut self.inbox) {
                if let MavMessage::HIL_ACTUATOR_CONTROLS(a) = m {
                    return Ok(Some(a));
                }
            }
            match tokio::time::timeout_at(deadline, self.stream.read(&mut chunk)).await {
                Err(_) => return Ok(None),
                Ok(Ok(0)) => {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::ConnectionAborted,
                        "PX4 closed the connection",
                    ));
                }
                Ok(Ok(n)) => self.inbox.extend_from_slice(&chunk[..n]),
                Ok(Err(e)) => return Err(e),
            }
        }
    }
}

/// PX4's connection, or `None` if told to stop first.
async fn accept(
    listener: &TcpListener,
    addr: std::net::SocketAddr,
    shutdown: &mut watch::Receiver<bool>,
) -> Result<Option<Px4Peer>, HilError> {
    info!(%addr, "plant: waiting for PX4 (simulator_mavlink) on TCP");
    let (stream, from) = tokio::select! {
        r = listener.accept() => r.map_err(|source| HilError::Io { addr, source })?,
        _ = shutdown.changed() => return Ok(None),
    };
    let _ = stream.set_nodelay(true);
    info!(%from, "plant: PX4 connected");
    Ok(Some(Px4Peer {
        stream,
        seq: 0,
        inbox: Vec::new(),
    }))
}

/// Waits for PX4 on `listener`, then runs the plant in lockstep with it until `duration_s`,
/// `shutdown`, or PX4 leaving (its last state then the summary's).
///
/// # Errors
/// The rate is not one the plant steps at, the vehicle is not PX4's quadrotor X, or the
/// listener fails.
pub async fn serve_px4(
    mut plant: Plant,
    listener: TcpListener,
    cfg: HilConfig,
    mut shutdown: watch::Receiver<bool>,
) -> Result<HilSummary, HilError> {
    let addr = listener.local_addr().map_err(|source| HilError::Io {
        addr: cfg.autopilot,
        source,
    })?;
    let dt_us = cfg.step_us()?;
    let order = px4_motor_order(plant.vehicle()).map_err(HilError::Px4)?;
    let Some(mut peer) = accept(&listener, addr, &mut shutdown).await? else {
        let final_state = plant.state();
        return Ok(HilSummary {
            final_state,
            steps: 0,
            wall_s: 0.0,
        });
    };
    let end_us = cfg.duration_s.map(|d| (d * 1e6) as u64);
    let mut sensors = SensorLink::new(plant.vehicle(), &cfg.home, cfg.rate_hz);
    let mut state = plant.state();
    let (mut locked, mut steps) = (false, 0u64);
    let wall_start = std::time::Instant::now();
    let mut pacer = super::Pacer::new(cfg.speedup);
    let mut sent_for: Option<u64> = None;
    while !*shutdown.borrow() && end_us.is_none_or(|e| state.time_us < e) {
        // Each state once (TCP loses nothing; PX4 keys its clock on HIL_SENSOR's time).
        if sent_for != Some(state.time_us) {
            let msgs = state_messages(&mut sensors, &state, &cfg.home);
            if peer.send(&msgs).await.is_err() {
                break;
            }
            sent_for = Some(state.time_us);
        }
        // Locked: PX4's answer (it may think for a while: checked again every second, for
        // the shutdown); before the first, a step's worth of wall time.
        let wait = if locked {
            Duration::from_secs(1)
        } else {
            Duration::from_micros(dt_us)
        };
        let cmd = match peer.actuators(Instant::now() + wait).await {
            Ok(Some(a)) => {
                locked = true;
                actuator_command(&from_px4(&a, &order), plant.vehicle())
            }
            Ok(None) if locked => {
                debug!("plant: PX4 silent for a second; waiting on");
                continue;
            }
            Ok(None) => ActuatorCommand::rotors([0.0; 4]),
            Err(e) => {
                info!(error = %e, "plant: PX4 gone");
                break;
            }
        };
        let before = state;
        state = plant.step(&cmd, dt_us);
        steps += 1;
        let news: Vec<MavMessage> = notices(&before, &state, plant.vehicle())
            .iter()
            .map(encode_notice)
            .collect();
        if !news.is_empty() && peer.send(&news).await.is_err() {
            break;
        }
        pacer.after_step(state.time_us).await;
    }
    Ok(HilSummary {
        final_state: state,
        steps,
        wall_s: wall_start.elapsed().as_secs_f64(),
    })
}

/// `vtol-sitl plant --px4`: the plant alone, for a PX4 SITL build (TCP 4560 + instance).
///
/// # Errors
/// The port is taken, or the vehicle is not PX4's quadrotor X.
pub async fn run_px4(
    vehicle: Vehicle,
    instance: u16,
    speedup: Speedup,
    home: mission::geo::Geo,
    rate_hz: u32,
    duration_s: Option<f64>,
    on_listening: impl FnOnce(std::net::SocketAddr),
) -> Result<sitl::State, HilError> {
    let (tx, rx) = watch::channel(false);
    let at = std::net::SocketAddr::from(([127, 0, 0, 1], PX4_TCP_PORT_BASE + instance));
    let listener = listen(at).await?;
    on_listening(listener.local_addr().unwrap_or(at));
    let hil = HilConfig {
        autopilot: at,
        rate_hz,
        speedup,
        home,
        duration_s,
        lockstep_from_start: false,
    };
    let task = serve_px4(Plant::new(vehicle), listener, hil, rx);
    tokio::pin!(task);
    tokio::select! {
        r = &mut task => Ok(r?.final_state),
        _ = tokio::signal::ctrl_c() => {
            let _ = tx.send(true);
            Ok(task.await?.final_state)
        }
    }
}

/// Binds PX4's simulator listener.
///
/// # Errors
/// The address is taken.
pub async fn listen(addr: std::net::SocketAddr) -> Result<TcpListener, HilError> {
    TcpListener::bind(addr)
        .await
        .map_err(|source| HilError::Io { addr, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn px4s_motors_map_to_the_paper_rotors_by_place_and_spin() {
        // Paper: 1 front-left CW, 2 front-right CCW, 3 rear-right CW, 4 rear-left CCW.
        assert_eq!(px4_motor_order(&Vehicle::paper()), Ok([1, 3, 0, 2]));
    }

    #[test]
    fn frames_are_taken_whole_across_reads() {
        let m = MavMessage::HEARTBEAT(mavlink::dialects::common::HEARTBEAT_DATA::DEFAULT);
        let mut bytes = frame(1, 1, 0, &m);
        bytes.extend(frame(1, 1, 1, &m));
        let mut buf = vec![0x00, 0x42];
        buf.extend_from_slice(&bytes[..5]);
        assert!(take_frames(&mut buf).is_empty(), "half a frame");
        buf.extend_from_slice(&bytes[5..]);
        assert_eq!(take_frames(&mut buf).len(), 2);
        assert!(buf.is_empty());
    }

    proptest! {
        #[test]
        fn any_bytes_never_panic_and_never_grow_the_buffer(chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..300), 0..20)) {
            let mut buf = Vec::new();
            for c in chunks {
                buf.extend_from_slice(&c);
                let _ = take_frames(&mut buf);
                prop_assert!(buf.len() < 300 + 280);
            }
        }
    }
}
