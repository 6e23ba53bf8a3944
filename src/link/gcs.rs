//! A ground endpoint: one UDP socket, the peers it talks to, and its telemetry streams.
//!
//! The vehicle sends first (clients listen with `udpin`), to a default peer (127.0.0.1:14550
//! or :14540, plus the instance), and answers whoever writes to it: every source address seen
//! becomes a peer and gets the streams too. Stream rates are in sim time and set per endpoint
//! with SET_MESSAGE_INTERVAL (0 = default, −1 = off).

use std::net::SocketAddr;

use mavlink::dialects::common::MavMessage;
use tokio::net::UdpSocket;

use super::convert;
use super::{COMPID, SYSID};
use crate::autopilot::Autopilot;

/// One telemetry stream.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Stream {
    pub msg_id: u32,
    pub default_us: Option<u64>,
    pub interval_us: Option<u64>,
    next_us: u64,
}

/// The streams every endpoint starts with (MAVLINK.md's table).
#[must_use]
pub fn default_streams() -> Vec<Stream> {
    let hz = |id: u32, rate: f64| Stream {
        msg_id: id,
        default_us: Some((1e6 / rate) as u64),
        interval_us: Some((1e6 / rate) as u64),
        next_us: 0,
    };
    vec![
        hz(0, 1.0),   // HEARTBEAT
        hz(1, 2.0),   // SYS_STATUS
        hz(30, 20.0), // ATTITUDE
        hz(31, 20.0), // ATTITUDE_QUATERNION
        hz(33, 10.0), // GLOBAL_POSITION_INT
        hz(32, 10.0), // LOCAL_POSITION_NED
        hz(24, 5.0),  // GPS_RAW_INT
        hz(245, 1.0), // EXTENDED_SYS_STATE
        hz(242, 0.5), // HOME_POSITION
        hz(147, 1.0), // BATTERY_STATUS
        hz(74, 4.0),  // VFR_HUD
        hz(42, 1.0),  // MISSION_CURRENT
        hz(36, 4.0),  // SERVO_OUTPUT_RAW
    ]
}

/// What telemetry needs besides the core.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TelemetryCtx {
    pub vtol_type: bool,
    pub rotors_radps: [f64; 4],
    pub speed_max_radps: f64,
    pub hover_thrust_n: f64,
}

/// Builds message `id` from the core's state, if it is one we can send.
#[must_use]
pub fn build(id: u32, ap: &Autopilot, ctx: &TelemetryCtx) -> Option<MavMessage> {
    Some(match id {
        0 => convert::heartbeat(ap, ctx.vtol_type),
        1 => convert::sys_status(ap),
        30 => convert::attitude(ap),
        31 => convert::attitude_quaternion(ap),
        33 => convert::global_position_int(ap),
        32 => convert::local_position_ned(ap),
        24 => convert::gps_raw_int(ap),
        245 => convert::extended_sys_state(ap),
        242 => convert::home_position(ap),
        147 => convert::battery_status(),
        74 => convert::vfr_hud(ap, ctx.hover_thrust_n),
        42 => convert::mission_current(ap),
        36 => convert::servo_output_raw(ap, &ctx.rotors_radps, ctx.speed_max_radps),
        148 => convert::autopilot_version(),
        _ => return None,
    })
}

/// A ground endpoint.
pub struct Endpoint {
    pub name: &'static str,
    socket: UdpSocket,
    pub local: SocketAddr,
    peers: Vec<SocketAddr>,
    pub streams: Vec<Stream>,
    seq: u8,
}

impl Endpoint {
    pub async fn bind(
        name: &'static str,
        bind: SocketAddr,
        default_peer: SocketAddr,
    ) -> std::io::Result<Endpoint> {
        let socket = UdpSocket::bind(bind).await?;
        let local = socket.local_addr()?;
        Ok(Endpoint {
            name,
            socket,
            local,
            peers: vec![default_peer],
            streams: default_streams(),
            seq: 0,
        })
    }

    pub async fn recv(&self, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr)> {
        self.socket.recv_from(buf).await
    }

    /// Remembers a sender as a peer.
    pub fn note_peer(&mut self, from: SocketAddr) {
        if !self.peers.contains(&from) && self.peers.len() < 32 {
            self.peers.push(from);
        }
    }

    fn frame(&mut self, msg: &MavMessage) -> Vec<u8> {
        let f = sitl::hil::frame(SYSID, COMPID, self.seq, msg);
        self.seq = self.seq.wrapping_add(1);
        f
    }

    /// Sends to one address (dropped if the socket would block: telemetry is not queued).
    pub fn send_to(&mut self, to: SocketAddr, msg: &MavMessage) {
        let f = self.frame(msg);
        let _ = self.socket.try_send_to(&f, to);
    }

    /// Sends an already serialised frame.
    pub fn send_raw(&self, to: SocketAddr, frame: &[u8]) -> std::io::Result<usize> {
        self.socket.try_send_to(frame, to)
    }

    /// Sends to every peer.
    pub fn broadcast(&mut self, msg: &MavMessage) {
        let f = self.frame(msg);
        for p in &self.peers {
            let _ = self.socket.try_send_to(&f, *p);
        }
    }

    /// SET_MESSAGE_INTERVAL: `interval_us` 0 = default, −1 = off, > 0 = that interval.
    /// Returns false for a message this endpoint cannot stream.
    pub fn set_interval(&mut self, msg_id: u32, interval_us: i64, now_us: u64) -> bool {
        let defaults = default_streams();
        let known_default = defaults
            .iter()
            .find(|s| s.msg_id == msg_id)
            .and_then(|s| s.default_us);
        let streamable = known_default.is_some() || msg_id == 148;
        if !streamable {
            return false;
        }
        let interval = match interval_us {
            -1 => None,
            0 => known_default,
            v if v > 0 => Some((v as u64).max(1000)),
            _ => return false,
        };
        match self.streams.iter_mut().find(|s| s.msg_id == msg_id) {
            Some(s) => {
                s.interval_us = interval;
                s.next_us = now_us;
            }
            None => self.streams.push(Stream {
                msg_id,
                default_us: known_default,
                interval_us: interval,
                next_us: now_us,
            }),
        }
        true
    }

    /// Sends every stream that is due at sim time `now_us`. `built` caches the messages built
    /// this step, so endpoints with the same streams build each one once.
    pub fn send_due(
        &mut self,
        now_us: u64,
        ap: &Autopilot,
        ctx: &TelemetryCtx,
        built: &mut Vec<(u32, MavMessage)>,
    ) {
        for i in 0..self.streams.len() {
            let s = self.streams[i];
            let Some(interval) = s.interval_us else {
                continue;
            };
            if now_us < s.next_us {
                continue;
            }
            // Catch up without bursts after a pause.
            self.streams[i].next_us = (s.next_us + interval).max(now_us);
            let msg = match built.iter().find(|(id, _)| *id == s.msg_id) {
                Some((_, m)) => Some(m.clone()),
                None => build(s.msg_id, ap, ctx).inspect(|m| built.push((s.msg_id, m.clone()))),
            };
            if let Some(msg) = msg {
                self.broadcast(&msg);
            }
        }
    }
}
