//! The plant's MAVLink HIL endpoint: UDP on loopback, lockstep, pacing.
//!
//! The plant owns time. It sends `HIL_STATE_QUATERNION` (with `time_usec`) to the autopilot
//! and steps when the `HIL_ACTUATOR_CONTROLS` answering that state has arrived (same
//! `time_usec`): lockstep. Until the first actuator message it runs free, paced at the wall
//! clock, as PX4's simulators do. Pacing once locked: `Speedup::Factor(n)` keeps sim time at n
//! times the wall clock, `Speedup::Max` steps as soon as each answer arrives.
//!
//! Actuator encoding (`HIL_ACTUATOR_CONTROLS.controls`): `controls[0..4]` are rotors 1-4 as a
//! fraction of the plant's maximum rotor speed (0..1); `controls[i]` for `i >= 4` is servo
//! output `i + 1` as `(pwm − 1500) / 500` (−1..1); NaN means "not driven".
//!
//! The plant tells the autopilot what physically happened with `STATUSTEXT`s:
//! "payload NAME released" when a station leaves, "crash: …" on a crash.
//!
//! `HIL_SENSOR` / `HIL_GPS` (raw sensors for an autopilot with its own estimator) are not sent
//! yet; [`encode_state`] is the one place that turns a [`State`] into what goes on the wire.

use std::net::SocketAddr;
use std::time::Duration;

use mavlink::dialects::common::{
    HIL_ACTUATOR_CONTROLS_DATA, HIL_STATE_QUATERNION_DATA, MavMessage, MavSeverity, STATUSTEXT_DATA,
};
use mavlink::{MavHeader, MavlinkReader};
use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::time::Instant;

use crate::geo::Geo;
use crate::plant::{ActuatorCommand, Plant, SERVO_OUTPUTS, State};
use crate::rotor::RotorSet;

/// Base UDP port the plant listens on (plus the instance number).
pub const PLANT_PORT_BASE: u16 = 4560;
/// Base UDP port of the autopilot's HIL socket (plus the instance number).
pub const AUTOPILOT_HIL_PORT_BASE: u16 = 4580;
/// The plant's MAVLink identity on the HIL link (system 1, a simulator component).
pub const PLANT_SYSID: u8 = 1;
pub const PLANT_COMPID: u8 = 200;

/// How fast sim time runs against the wall clock.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Speedup {
    Factor(f64),
    Max,
}

impl std::str::FromStr for Speedup {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "max" {
            return Ok(Speedup::Max);
        }
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 && v <= 1e6 => Ok(Speedup::Factor(v)),
            _ => Err(format!(
                "{s:?}: a speed-up factor > 0 (1 = real time) or \"max\""
            )),
        }
    }
}

/// The HIL endpoint's configuration.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilConfig {
    pub bind: SocketAddr,
    pub autopilot: SocketAddr,
    /// State / actuator exchange rate.
    pub rate_hz: u32,
    pub speedup: Speedup,
    pub home: Geo,
    /// Stop after this much sim time.
    pub duration_s: Option<f64>,
    /// Wait for the autopilot's answer to every state, the first included (no free-running):
    /// for `run`, where the autopilot is known to be there, so start-up timing cannot change
    /// the flight.
    pub lockstep_from_start: bool,
}

/// Why the endpoint stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum HilError {
    #[error("HIL socket {addr}: {source}")]
    Io {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("HIL rate {0} Hz: must divide 1000000 and be between 10 and 10000")]
    Rate(u32),
}

/// What the endpoint did.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilSummary {
    pub final_state: State,
    pub steps: u64,
    pub wall_s: f64,
}

/// `state` as `HIL_STATE_QUATERNION` (position as geodetic from `home`).
#[must_use]
pub fn encode_state(state: &State, home: &Geo) -> HIL_STATE_QUATERNION_DATA {
    let (lat, lon, alt) = home.offset(&state.pos_ned_m).to_int();
    let q = state.attitude;
    let cm = |v: f64| (v * 100.0).round().clamp(-32767.0, 32767.0) as i16;
    let mg = |v: f64| (v / 9.80665 * 1000.0).round().clamp(-32767.0, 32767.0) as i16;
    let air = (state.vel_ned_mps - state.wind_ned_mps).norm();
    let air_cm = (air * 100.0).round().clamp(0.0, 65535.0) as u16;
    HIL_STATE_QUATERNION_DATA {
        time_usec: state.time_us,
        attitude_quaternion: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        rollspeed: state.rate_frd_rps.x as f32,
        pitchspeed: state.rate_frd_rps.y as f32,
        yawspeed: state.rate_frd_rps.z as f32,
        lat,
        lon,
        alt,
        vx: cm(state.vel_ned_mps.x),
        vy: cm(state.vel_ned_mps.y),
        vz: cm(state.vel_ned_mps.z),
        ind_airspeed: air_cm,
        true_airspeed: air_cm,
        xacc: mg(state.specific_force_frd_mps2.x),
        yacc: mg(state.specific_force_frd_mps2.y),
        zacc: mg(state.specific_force_frd_mps2.z),
    }
}

/// `HIL_ACTUATOR_CONTROLS` as a plant command (see the module doc for the encoding).
#[must_use]
pub fn decode_actuators(msg: &HIL_ACTUATOR_CONTROLS_DATA, rotors: &RotorSet) -> ActuatorCommand {
    let mut cmd = ActuatorCommand::rotors([0.0; 4]);
    for i in 0..4 {
        let c = f64::from(msg.controls[i]);
        cmd.rotor_speed_radps[i] = if c.is_finite() {
            c.clamp(0.0, 1.0) * rotors.speed_max_radps
        } else {
            rotors.speed_min_radps
        };
    }
    for i in 4..SERVO_OUTPUTS {
        let c = f64::from(msg.controls[i]);
        if c.is_finite() {
            cmd.servo_pwm_us[i] = Some((1500.0 + 500.0 * c.clamp(-1.0, 1.0)).round() as u16);
        }
    }
    cmd
}

/// One thing found in a datagram (short-lived: the size difference does not matter).
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Incoming {
    Msg(MavHeader, MavMessage),
    /// A COMMAND_LONG / COMMAND_INT whose command the dialect does not know (so it cannot be
    /// decoded), kept so the autopilot can answer UNSUPPORTED.
    UnknownCommand {
        header: MavHeader,
        command: u16,
        target_system: u8,
        target_component: u8,
    },
}

/// Parses every MAVLink frame in a datagram (v1 or v2, CRC-checked). Garbage and frames that
/// do not decode are skipped, never an error.
#[must_use]
pub fn parse_datagram_detailed(buf: &[u8]) -> Vec<Incoming> {
    use mavlink::Message as _;
    let mut reader = MavlinkReader::new(buf);
    let mut out = Vec::new();
    // Each read consumes at least one byte or fails at the end of the buffer.
    for _ in 0..buf.len() {
        match reader.read_any_raw_message::<MavMessage>() {
            Ok(raw) => {
                let header = MavHeader {
                    system_id: raw.system_id(),
                    component_id: raw.component_id(),
                    sequence: raw.sequence(),
                };
                match MavMessage::parse(raw.version(), raw.message_id(), raw.payload()) {
                    Ok(msg) => out.push(Incoming::Msg(header, msg)),
                    // COMMAND_INT (75) and COMMAND_LONG (76) put the command at byte 28 and the
                    // targets after it (MAVLink 2 trims trailing zeros: pad them back).
                    Err(_) if matches!(raw.message_id(), 75 | 76) => {
                        let mut p = [0u8; 32];
                        let n = raw.payload().len().min(32);
                        p[..n].copy_from_slice(&raw.payload()[..n]);
                        out.push(Incoming::UnknownCommand {
                            header,
                            command: u16::from_le_bytes([p[28], p[29]]),
                            target_system: p[30],
                            target_component: p[31],
                        });
                    }
                    Err(_) => {}
                }
            }
            Err(mavlink::error::MessageReadError::Io(_)) => break,
            Err(_) => {}
        }
    }
    out
}

/// The decodable messages of a datagram.
#[must_use]
pub fn parse_datagram(buf: &[u8]) -> Vec<(MavHeader, MavMessage)> {
    parse_datagram_detailed(buf)
        .into_iter()
        .filter_map(|i| match i {
            Incoming::Msg(h, m) => Some((h, m)),
            Incoming::UnknownCommand { .. } => None,
        })
        .collect()
}

/// Serialises one message (MAVLink 2).
#[must_use]
pub fn frame(sysid: u8, compid: u8, seq: u8, msg: &MavMessage) -> Vec<u8> {
    let mut buf = Vec::with_capacity(64);
    let header = MavHeader {
        system_id: u32::from(sysid),
        component_id: compid,
        sequence: seq,
    };
    // Writing to a Vec cannot fail.
    let _ = mavlink::write_v2_msg(&mut buf, header, msg);
    buf
}

/// The text of a MAVLink char array (a name or a status text): up to the first NUL;
/// invalid UTF-8 reads as empty.
#[must_use]
pub fn text_of<const N: usize>(a: &mavlink::types::CharArray<N>) -> String {
    a.to_str().unwrap_or("").trim_end_matches('\0').to_string()
}

/// A `STATUSTEXT` with `text` (cut to 50 bytes).
#[must_use]
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut bytes = [0u8; 50];
    let t = text.as_bytes();
    let n = t.len().min(50);
    bytes[..n].copy_from_slice(&t[..n]);
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: bytes.into(),
        id: 0,
        chunk_seq: 0,
    })
}

struct Sender {
    socket: UdpSocket,
    to: SocketAddr,
    seq: u8,
}

impl Sender {
    async fn send(&mut self, msg: &MavMessage) {
        let bytes = frame(PLANT_SYSID, PLANT_COMPID, self.seq, msg);
        self.seq = self.seq.wrapping_add(1);
        // A send error (nobody listening yet) is not fatal: lockstep resends.
        let _ = self.socket.send_to(&bytes, self.to).await;
    }
}

/// Runs the plant behind its HIL socket until `duration_s` or `shutdown`. `on_step` sees every
/// state (for logs).
pub async fn serve(
    mut plant: Plant,
    cfg: HilConfig,
    shutdown: watch::Receiver<bool>,
    mut on_step: impl FnMut(&State),
) -> Result<HilSummary, HilError> {
    if !(10..=10_000).contains(&cfg.rate_hz) || 1_000_000 % cfg.rate_hz != 0 {
        return Err(HilError::Rate(cfg.rate_hz));
    }
    let socket = UdpSocket::bind(cfg.bind)
        .await
        .map_err(|source| HilError::Io {
            addr: cfg.bind,
            source,
        })?;
    let mut tx = Sender {
        socket,
        to: cfg.autopilot,
        seq: 0,
    };
    let dt_us = u64::from(1_000_000 / cfg.rate_hz);
    let end_us = cfg.duration_s.map(|d| (d * 1e6) as u64);
    let mut state = plant.state();
    let mut locked = cfg.lockstep_from_start;
    let mut steps = 0u64;
    let wall_start = std::time::Instant::now();
    let mut pace_origin: Option<(Instant, u64)> = None;
    let mut buf = vec![0u8; 2048];
    let mut crash_reported = false;
    let resend = Duration::from_millis(200);
    let free_period = Duration::from_micros(dt_us);
    let mut timer = Box::pin(tokio::time::sleep(Duration::ZERO));
    loop {
        if *shutdown.borrow() || end_us.is_some_and(|e| state.time_us >= e) {
            break;
        }
        let state_msg = MavMessage::HIL_STATE_QUATERNION(encode_state(&state, &cfg.home));
        tx.send(&state_msg).await;
        // Wait for the answer to this state (lockstep) or, before the first, one period. One
        // timer, reset each time (no new timer per exchange); shutdown is seen at the top of
        // the loop, at the latest one resend period later.
        timer
            .as_mut()
            .reset(Instant::now() + if locked { resend } else { free_period });
        let mut cmd: Option<ActuatorCommand> = None;
        while cmd.is_none() {
            tokio::select! {
                r = tx.socket.recv_from(&mut buf) => {
                    let Ok((n, _from)) = r else { continue };
                    for (_, msg) in parse_datagram(&buf[..n]) {
                        if let MavMessage::HIL_ACTUATOR_CONTROLS(a) = msg {
                            // Before lock any answer starts the lockstep; after, only the
                            // answer to this state counts (late duplicates are dropped).
                            if !locked || a.time_usec == state.time_us {
                                locked = true;
                                cmd = Some(decode_actuators(&a, &plant.vehicle().rotors));
                            }
                        }
                    }
                }
                () = &mut timer => {
                    if locked {
                        // Lost datagram or slow autopilot: the loop sends the state again.
                        break;
                    }
                    // Free-running: step with nothing commanded.
                    cmd = Some(ActuatorCommand::rotors([0.0; 4]));
                }
            }
        }
        let Some(cmd) = cmd else { continue };
        let before = state.attached;
        state = plant.step(&cmd, dt_us);
        steps += 1;
        on_step(&state);
        for (i, s) in plant.vehicle().stations.iter().enumerate() {
            if before.contains(i) && !state.attached.contains(i) {
                tx.send(&statustext(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("payload {} released", s.name),
                ))
                .await;
            }
        }
        if let (Some(c), false) = (state.crash, crash_reported) {
            crash_reported = true;
            let text = format!(
                "crash: touchdown at {:.1} m/s, tilt {:.0} deg",
                c.vertical_speed_mps,
                c.tilt_rad.to_degrees()
            );
            tx.send(&statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &text))
                .await;
        }
        if let Speedup::Factor(f) = cfg.speedup {
            let (origin, t0) = *pace_origin.get_or_insert((Instant::now(), state.time_us));
            let due = origin + Duration::from_secs_f64((state.time_us - t0) as f64 * 1e-6 / f);
            if due > Instant::now() {
                tokio::time::sleep_until(due).await;
            }
        }
    }
    Ok(HilSummary {
        final_state: state,
        steps,
        wall_s: wall_start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::airframe::Vehicle;

    #[test]
    fn actuator_encoding_round_trip() {
        let v = Vehicle::paper();
        let mut msg = HIL_ACTUATOR_CONTROLS_DATA {
            time_usec: 0,
            flags: mavlink::dialects::common::HilActuatorControlsFlags::empty(),
            controls: [f32::NAN; 16],
            mode: mavlink::dialects::common::MavModeFlag::empty(),
        };
        msg.controls[..4].copy_from_slice(&[0.5, 1.5, -1.0, f32::NAN]);
        msg.controls[8] = 0.8;
        let cmd = decode_actuators(&msg, &v.rotors);
        assert_eq!(cmd.rotor_speed_radps, [7.0, 14.0, 0.0, 0.0]);
        assert_eq!(cmd.servo_pwm_us[8], Some(1900));
        assert_eq!(cmd.servo_pwm_us[9], None);
    }

    #[test]
    fn garbage_datagrams_parse_to_nothing() {
        assert!(parse_datagram(&[]).is_empty());
        assert!(parse_datagram(&[0xFD; 300]).is_empty());
        assert!(parse_datagram(b"hello, world").is_empty());
        // A valid frame after garbage is still found, and a truncated one is not.
        let good = frame(1, 1, 0, &statustext(MavSeverity::MAV_SEVERITY_INFO, "hi"));
        let mut buf = b"junk".to_vec();
        buf.extend_from_slice(&good);
        assert_eq!(parse_datagram(&buf).len(), 1);
        assert!(parse_datagram(&good[..good.len() - 3]).is_empty());
    }

    #[test]
    fn state_encoding_units() {
        let mut plant = Plant::new(Vehicle::paper());
        let s = plant.step(&ActuatorCommand::rotors([0.0; 4]), 1000);
        let m = encode_state(&s, &crate::geo::DEFAULT_HOME);
        assert_eq!(m.time_usec, 1000);
        assert_eq!(m.alt, 488_000);
        assert_eq!(m.zacc, -1000, "1 g up on the ground");
        assert_eq!(m.attitude_quaternion, [1.0, 0.0, 0.0, 0.0]);
    }
}
