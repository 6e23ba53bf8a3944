//! The autopilot task: owns the core, the HIL socket and the ground endpoints, and serves them
//! all from one `select!` loop (one task, so no locks; on a current-thread runtime next to the
//! plant, a HIL round trip costs microseconds).
//!
//! Each `HIL_STATE_QUATERNION` steps the core (sim time = its `time_usec`) and is answered at
//! once with `HIL_ACTUATOR_CONTROLS` carrying the same `time_usec`, to whoever sent it; then
//! events and due telemetry streams go to the ground. Ground messages are handled as they
//! come. A 50 ms wall-clock tick drives the link's own timeouts (mission upload retries,
//! offboard loss).

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use mavlink::dialects::common::{MISSION_ITEM_REACHED_DATA, MavMessage, MavSeverity};
use sitl::geo::Geo;
use sitl::hil::{Incoming, parse_datagram_detailed};
use tokio::net::UdpSocket;
use tokio::sync::watch;

use super::convert::{decode_hil_state, encode_outputs};
use super::gcs::{Endpoint, TelemetryCtx, build};
use super::protocol::{Out, Protocols, Sender};
use super::{COMPID, SYSID};
use crate::autopilot::{Autopilot, Event, Mode};

/// Base port of the ground endpoint's own socket and of its default peer (QGC, MAVProxy).
pub const GCS_LOCAL_BASE: u16 = 18570;
pub const GCS_PEER_BASE: u16 = 14550;
/// Base port of the API endpoint's own socket and of its default peer (MAVSDK).
pub const API_LOCAL_BASE: u16 = 14580;
pub const API_PEER_BASE: u16 = 14540;

/// Where the autopilot's sockets are.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LinkConfig {
    pub hil_bind: SocketAddr,
    pub gcs_bind: SocketAddr,
    pub gcs_peer: SocketAddr,
    pub api_bind: SocketAddr,
    pub api_peer: SocketAddr,
    /// Report MAV_TYPE_VTOL_FIXEDROTOR instead of MAV_TYPE_QUADROTOR.
    pub vtol_type: bool,
}

impl LinkConfig {
    /// The standard ports shifted by `instance`.
    #[must_use]
    pub fn for_instance(instance: u16) -> LinkConfig {
        let lo = |p: u16| SocketAddr::from(([127, 0, 0, 1], p + instance));
        let any = |p: u16| SocketAddr::from(([0, 0, 0, 0], p + instance));
        LinkConfig {
            hil_bind: lo(sitl::hil::AUTOPILOT_HIL_PORT_BASE),
            gcs_bind: any(GCS_LOCAL_BASE),
            gcs_peer: lo(GCS_PEER_BASE),
            api_bind: any(API_LOCAL_BASE),
            api_peer: lo(API_PEER_BASE),
            vtol_type: false,
        }
    }
}

/// Why the task could not start.
#[derive(Debug, thiserror::Error)]
#[error("autopilot socket {addr}: {source}")]
pub struct LinkError {
    pub addr: SocketAddr,
    #[source]
    pub source: std::io::Error,
}

/// What the task saw, for the caller.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LinkSummary {
    pub hil_steps: u64,
    pub last_time_us: u64,
}

fn severity(s: u8) -> MavSeverity {
    use num_traits::FromPrimitive;
    MavSeverity::from_u8(s).unwrap_or(MavSeverity::MAV_SEVERITY_INFO)
}

struct Link {
    ap: Autopilot,
    proto: Protocols,
    endpoints: Vec<Endpoint>,
    ctx: TelemetryCtx,
    hil: UdpSocket,
    hil_seq: u8,
}

impl Link {
    fn apply(&mut self, from: Option<Sender>, outs: Vec<Out>) {
        for o in outs {
            match o {
                Out::Reply(m) => match from {
                    Some(f) => self.endpoints[f.endpoint].send_to(f.addr, &m),
                    None => self.broadcast(&m),
                },
                Out::Broadcast(m) => self.broadcast(&m),
                Out::Interval(id, us) => {
                    if let Some(f) = from {
                        let now = self.ap.time_us;
                        self.endpoints[f.endpoint].set_interval(id, us, now);
                    }
                }
                Out::Send(id) => {
                    if let (Some(m), Some(f)) = (build(id, &self.ap, &self.ctx), from) {
                        self.endpoints[f.endpoint].send_to(f.addr, &m);
                    }
                }
            }
        }
    }

    fn broadcast(&mut self, m: &MavMessage) {
        for e in &mut self.endpoints {
            e.broadcast(m);
        }
    }

    fn drain_events(&mut self) {
        for ev in std::mem::take(&mut self.ap.events) {
            match ev {
                Event::Text(sev, t) => self.broadcast(&sitl::hil::statustext(severity(sev), &t)),
                Event::MissionCurrent => {
                    let m = super::convert::mission_current(&self.ap);
                    self.broadcast(&m);
                }
                Event::ItemReached(seq) => {
                    self.broadcast(&MavMessage::MISSION_ITEM_REACHED(
                        MISSION_ITEM_REACHED_DATA { seq },
                    ));
                }
                // The 1 Hz heartbeat stream shows mode and arming changes (as PX4 does); no extra
                // heartbeats, so a log's heartbeat count is its length in seconds.
                Event::ModeChanged | Event::Armed(_) => {}
            }
        }
    }

    fn on_hil(&mut self, buf: &[u8], from: SocketAddr, offboard_fresh: bool) -> bool {
        let mut stepped = false;
        for inc in parse_datagram_detailed(buf) {
            let Incoming::Msg(_, msg) = inc else { continue };
            match msg {
                MavMessage::HIL_STATE_QUATERNION(s) => {
                    let origin = *self
                        .ap
                        .origin
                        .get_or_insert(Geo::from_int(s.lat, s.lon, s.alt));
                    let vs = decode_hil_state(&s, &origin);
                    if self.ap.mode == Mode::Offboard && !offboard_fresh {
                        self.ap.offboard_lost();
                    }
                    let out = self.ap.step(vs, s.time_usec);
                    let msg = MavMessage::HIL_ACTUATOR_CONTROLS(encode_outputs(
                        &out,
                        self.ctx.speed_max_radps,
                        s.time_usec,
                        self.ap.armed,
                    ));
                    let f = sitl::hil::frame(SYSID, COMPID, self.hil_seq, &msg);
                    self.hil_seq = self.hil_seq.wrapping_add(1);
                    let _ = self.hil.try_send_to(&f, from);
                    self.ctx.rotors_radps = out.rotor_speed_radps;
                    self.drain_events();
                    let now = self.ap.time_us;
                    let mut built = Vec::new();
                    for e in &mut self.endpoints {
                        e.send_due(now, &self.ap, &self.ctx, &mut built);
                    }
                    stepped = true;
                }
                MavMessage::STATUSTEXT(t) => {
                    let text = sitl::hil::text_of(&t.text);
                    self.ap.on_plant_text(&text);
                    self.drain_events();
                }
                _ => {}
            }
        }
        stepped
    }

    fn on_ground(&mut self, endpoint: usize, buf: &[u8], addr: SocketAddr, now: Instant) {
        self.endpoints[endpoint].note_peer(addr);
        for inc in parse_datagram_detailed(buf) {
            match inc {
                Incoming::Msg(h, msg) => {
                    let from = Sender {
                        endpoint,
                        addr,
                        sysid: (h.system_id & 0xFF) as u8,
                        compid: h.component_id,
                    };
                    let outs = self.proto.handle(&mut self.ap, from, &h, &msg, now);
                    self.apply(Some(from), outs);
                    self.drain_events();
                }
                Incoming::UnknownCommand {
                    header,
                    command,
                    target_system,
                    target_component,
                } => {
                    if (target_system == 0 || target_system == SYSID)
                        && (target_component == 0 || target_component == COMPID)
                    {
                        let from = Sender {
                            endpoint,
                            addr,
                            sysid: (header.system_id & 0xFF) as u8,
                            compid: header.component_id,
                        };
                        // A command the dialect does not know: UNSUPPORTED, with its number.
                        let ack = mavlink::dialects::common::COMMAND_ACK_DATA {
                            command: mavlink::dialects::common::MavCmd::MAV_CMD_NAV_WAYPOINT,
                            result: mavlink::dialects::common::MavResult::MAV_RESULT_UNSUPPORTED,
                            progress: 0,
                            result_param2: 0,
                            target_system: from.sysid,
                            target_component: from.compid,
                        };
                        // The typed ACK cannot carry an unknown command id: patch it in the frame.
                        let mut f =
                            sitl::hil::frame(SYSID, COMPID, 0, &MavMessage::COMMAND_ACK(ack));
                        patch_ack_command(&mut f, command);
                        let _ = self.endpoints[endpoint].send_raw(addr, &f);
                    }
                }
            }
        }
    }
}

/// Rewrites the command id of a serialised MAVLink 2 COMMAND_ACK and fixes its CRC.
fn patch_ack_command(frame: &mut Vec<u8>, command: u16) {
    // v2 header is 10 bytes; COMMAND_ACK payload starts with the u16 command. MAVLink 2 may
    // have trimmed trailing zero bytes: rebuild the payload at full length.
    if frame.len() < 12 || frame[0] != 0xFD {
        return;
    }
    let len = usize::from(frame[1]);
    let mut payload = frame[10..10 + len].to_vec();
    payload.resize(10, 0);
    payload[0..2].copy_from_slice(&command.to_le_bytes());
    while payload.len() > 1 && payload.last() == Some(&0) {
        payload.pop();
    }
    let mut out = frame[..10].to_vec();
    out[1] = payload.len() as u8;
    out.extend_from_slice(&payload);
    let crc = mavlink::calculate_crc(&out[1..], 143); // COMMAND_ACK CRC_EXTRA
    out.extend_from_slice(&crc.to_le_bytes());
    *frame = out;
}

/// Serves the autopilot until `shutdown`; `ready` is told once the sockets are bound.
pub async fn serve(
    ap: Autopilot,
    cfg: LinkConfig,
    shutdown: watch::Receiver<bool>,
    ready: Option<tokio::sync::oneshot::Sender<()>>,
) -> Result<LinkSummary, LinkError> {
    let err = |addr| move |source| LinkError { addr, source };
    let hil = UdpSocket::bind(cfg.hil_bind)
        .await
        .map_err(err(cfg.hil_bind))?;
    let gcs = Endpoint::bind("gcs", cfg.gcs_bind, cfg.gcs_peer)
        .await
        .map_err(err(cfg.gcs_bind))?;
    let api = Endpoint::bind("api", cfg.api_bind, cfg.api_peer)
        .await
        .map_err(err(cfg.api_bind))?;
    if let Some(r) = ready {
        let _ = r.send(());
    }
    let speed_max = ap.params.get("ROT_W_MAX").unwrap_or(14.0);
    let hover =
        ap.params.get("VEH_MASS").unwrap_or(36.47) * ap.params.get("VEH_GRAVITY").unwrap_or(9.81);
    let mut link = Link {
        ap,
        proto: Protocols::default(),
        endpoints: vec![gcs, api],
        ctx: TelemetryCtx {
            vtol_type: cfg.vtol_type,
            rotors_radps: [0.0; 4],
            speed_max_radps: speed_max,
            hover_thrust_n: hover,
        },
        hil,
        hil_seq: 0,
    };
    let mut bufs = [vec![0u8; 2048], vec![0u8; 2048], vec![0u8; 2048]];
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut steps = 0u64;
    loop {
        let [b0, b1, b2] = &mut bufs;
        if *shutdown.borrow() {
            break;
        }
        tokio::select! {
            r = link.hil.recv_from(b0) => {
                if let Ok((n, from)) = r {
                    // The wall clock only matters for offboard setpoint loss.
                    let fresh = link.ap.mode != Mode::Offboard || link.proto.offboard_fresh(Instant::now());
                    if link.on_hil(&b0[..n], from, fresh) {
                        steps += 1;
                    }
                }
            }
            r = link.endpoints[0].recv(b1) => {
                if let Ok((n, from)) = r {
                    link.on_ground(0, &b1[..n], from, Instant::now());
                }
            }
            r = link.endpoints[1].recv(b2) => {
                if let Ok((n, from)) = r {
                    link.on_ground(1, &b2[..n], from, Instant::now());
                }
            }
            // The tick also makes the loop see a shutdown within 50 ms.
            _ = tick.tick() => {
                for (to, out) in link.proto.tick(Instant::now()) {
                    link.apply(Some(to), vec![out]);
                }
                // With no HIL traffic (plant gone), still tell the ground we are here.
                if steps == 0 {
                    let hb = super::convert::heartbeat(&link.ap, link.ctx.vtol_type);
                    link.broadcast(&hb);
                }
            }
        }
    }
    Ok(LinkSummary {
        hil_steps: steps,
        last_time_us: link.ap.time_us,
    })
}
