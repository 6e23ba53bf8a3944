//! A ground endpoint: one UDP socket, the peers it talks to, and its telemetry streams.
//!
//! The vehicle sends first (clients listen with `udpin`), to a default peer (127.0.0.1:14550
//! or :14540, plus the instance), and answers whoever writes to it: every source address seen
//! becomes a peer and gets the streams too. Stream rates are in sim time and set per endpoint
//! with SET_MESSAGE_INTERVAL (0 = default, −1 = off). Messages come from
//! [`super::telemetry`], built once per step from the vehicle's snapshot.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use mavlink::dialects::common::MavMessage;
use tokio::net::UdpSocket;

use tracing::{debug, warn};

use super::frame::frame_signed;
use super::telemetry;
use super::{COMPID, SYSID};
use crate::vehicle::Snapshot;

/// At most this many peers besides the default one.
pub const MAX_PEERS: usize = 32;
/// A peer silent this long (wall time) is forgotten.
pub const PEER_TIMEOUT: Duration = Duration::from_secs(10);
/// The HIL step before the first state is seen, us (`run`'s default 250 Hz).
pub const DEFAULT_STEP_US: u64 = 4_000;

/// One telemetry stream.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Stream {
    pub msg_id: u32,
    pub default_us: Option<u64>,
    pub interval_us: Option<u64>,
    next_us: u64,
}

/// The largest datagram the streams are batched into: an Ethernet MTU less the IP and UDP
/// headers, so nothing is fragmented on a real network.
const MAX_DATAGRAM_BYTES: usize = 1472;

/// The streams every endpoint starts with.
#[must_use]
pub fn default_streams() -> Vec<Stream> {
    telemetry::default_streams()
        .iter()
        .map(|&(msg_id, rate_hz)| Stream {
            msg_id,
            default_us: Some((1e6 / rate_hz) as u64),
            interval_us: Some((1e6 / rate_hz) as u64),
            next_us: 0,
        })
        .collect()
}

/// A ground endpoint.
pub struct Endpoint {
    pub name: &'static str,
    socket: UdpSocket,
    pub local: SocketAddr,
    /// Where the vehicle sends first (`None`: only to whoever writes to it, `--ports auto`
    /// with no peer given).
    default_peer: Option<SocketAddr>,
    /// Who wrote to us (a valid MAVLink frame) and when, wall clock.
    peers: Vec<(SocketAddr, Instant)>,
    pub streams: Vec<Stream>,
    seq: u8,
    /// Signs what this endpoint sends (MAVLink 2 signing on).
    signer: Option<std::sync::Arc<mavlink::SigningData>>,
    /// Sends nothing (an injected link failure).
    muted: bool,
    sysid: u8,
}

impl Endpoint {
    /// An endpoint on a bound `socket`, sending first to `default_peer` (if any).
    pub fn new(
        name: &'static str,
        socket: UdpSocket,
        default_peer: Option<SocketAddr>,
    ) -> std::io::Result<Endpoint> {
        let local = socket.local_addr()?;
        Ok(Endpoint {
            name,
            socket,
            local,
            default_peer,
            peers: Vec::new(),
            streams: default_streams(),
            seq: 0,
            signer: None,
            muted: false,
            sysid: SYSID,
        })
    }

    pub async fn recv(&self, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr)> {
        super::recv_from(&self.socket, buf).await
    }

    /// Remembers a sender of a valid frame as a peer, at wall time `now`. The table is
    /// bounded: a new peer takes the place of the one heard from longest ago, so silent or
    /// hostile senders cannot starve a new ground station.
    pub fn note_peer(&mut self, from: SocketAddr, now: Instant) {
        if Some(from) == self.default_peer {
            return;
        }
        if let Some(p) = self.peers.iter_mut().find(|p| p.0 == from) {
            p.1 = now;
            return;
        }
        if self.peers.len() >= MAX_PEERS
            && let Some(oldest) = (0..self.peers.len()).min_by_key(|&i| self.peers[i].1)
        {
            self.peers.remove(oldest);
        }
        self.peers.push((from, now));
    }

    /// Forgets peers silent for longer than [`PEER_TIMEOUT`] (ground stations send heartbeats
    /// at 1 Hz; the default peer stays).
    pub fn expire_peers(&mut self, now: Instant) {
        self.peers
            .retain(|p| now.duration_since(p.1) < PEER_TIMEOUT);
    }

    /// Everyone this endpoint sends to: the default peer, then the others.
    fn destinations(&self) -> impl Iterator<Item = SocketAddr> + '_ {
        self.default_peer
            .into_iter()
            .chain(self.peers.iter().map(|p| p.0))
    }

    /// Restarts the MAVLink sequence numbers (the ground hold's release: what follows is the
    /// same every run).
    pub fn restart_sequence(&mut self) {
        self.seq = 0;
    }

    /// The streams' schedule, to restore after the ground hold.
    #[must_use]
    pub fn schedule(&self) -> Vec<Stream> {
        self.streams.clone()
    }

    /// Back to `saved` (the schedule at the hold): a stream with the interval it had keeps its
    /// next time; a stream set up or changed since is due at `now_us`.
    pub fn restore_schedule(&mut self, saved: &[Stream], now_us: u64) {
        for s in &mut self.streams {
            s.next_us = saved
                .iter()
                .find(|o| o.msg_id == s.msg_id && o.interval_us == s.interval_us)
                .map_or(now_us, |o| o.next_us);
        }
    }

    /// The system id of what goes out from now on (MAV_SYS_ID).
    pub fn set_sysid(&mut self, sysid: u8) {
        self.sysid = sysid;
    }

    /// Sign what goes out from now on (`None`: unsigned).
    pub fn set_signer(&mut self, signer: Option<std::sync::Arc<mavlink::SigningData>>) {
        self.signer = signer;
    }

    fn frame(&mut self, msg: &MavMessage) -> Vec<u8> {
        let f = frame_signed(self.sysid, COMPID, self.seq, msg, self.signer.as_deref());
        self.seq = self.seq.wrapping_add(1);
        f
    }

    /// Sends to one address (dropped if the socket would block: telemetry is not queued).
    pub fn send_to(&mut self, to: SocketAddr, msg: &MavMessage) {
        let f = self.frame(msg);
        self.send_raw(to, &f);
    }

    /// Sends an already serialised frame; a failure is logged, never fatal (UDP, no peer).
    pub fn send_raw(&self, to: SocketAddr, frame: &[u8]) {
        if self.muted {
            return;
        }
        match self.socket.try_send_to(frame, to) {
            Ok(_) => {}
            // A full socket buffer drops telemetry, by design (it is not queued).
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                debug!(endpoint = self.name, %to, "ground send dropped: socket full");
            }
            Err(e) => warn!(endpoint = self.name, %to, error = %e, "ground send failed"),
        }
    }

    /// Mutes (or unmutes) everything this endpoint sends.
    pub fn set_muted(&mut self, muted: bool) {
        self.muted = muted;
    }

    /// Sends to every peer.
    pub fn broadcast(&mut self, msg: &MavMessage) {
        let f = self.frame(msg);
        self.send_to_all(&f);
    }

    /// SET_MESSAGE_INTERVAL: `interval_us` 0 = default, −1 = off, > 0 = that interval.
    /// Returns false for a message this endpoint cannot stream.
    pub fn set_interval(&mut self, msg_id: u32, interval_us: i64, now_us: u64) -> bool {
        let defaults = default_streams();
        let known_default = defaults
            .iter()
            .find(|s| s.msg_id == msg_id)
            .and_then(|s| s.default_us);
        let streamable = telemetry::can_build(msg_id);
        if !streamable {
            return false;
        }
        let interval = match interval_us {
            -1 => None,
            0 => known_default,
            // Kept as asked: the streams go out once per step at most, so an interval under
            // the HIL step is sent at the step rate ([`Endpoint::interval_sent_us`] says so).
            v if v > 0 => Some(v as u64),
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

    /// The interval message `msg_id` is sent at, us, as MESSAGE_INTERVAL reports it: the one
    /// asked for, or the HIL step `step_us` if that is longer (a stream goes out at most once
    /// per step); −1 for a stream turned off, 0 for a message this endpoint never sends.
    #[must_use]
    pub fn interval_sent_us(&self, msg_id: u32, step_us: u64) -> i32 {
        match self.streams.iter().find(|s| s.msg_id == msg_id) {
            Some(Stream {
                interval_us: Some(us),
                ..
            }) => i32::try_from((*us).max(step_us)).unwrap_or(i32::MAX),
            Some(_) => -1,
            None if telemetry::can_build(msg_id) => -1,
            None => 0,
        }
    }

    /// Sends every stream that is due at sim time `now_us`. `built` caches the messages built
    /// this step, so endpoints with the same streams build each one once.
    pub fn send_due(
        &mut self,
        now_us: u64,
        snap: &Snapshot,
        vtol_type: bool,
        built: &mut Vec<(u32, MavMessage)>,
    ) {
        // What is due at the same step goes out in one datagram per peer, as PX4's mavlink
        // module sends its buffer: every client parses all the frames of a datagram, and one
        // send instead of four is a good part of the lockstep's cost at `--speedup max`.
        let mut batch = Vec::new();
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
                None => telemetry::build(s.msg_id, snap, vtol_type)
                    .inspect(|m| built.push((s.msg_id, m.clone()))),
            };
            if let Some(msg) = msg {
                let f = self.frame(&msg);
                if batch.len() + f.len() > MAX_DATAGRAM_BYTES {
                    self.send_to_all(&batch);
                    batch.clear();
                }
                batch.extend_from_slice(&f);
            }
        }
        self.send_to_all(&batch);
    }

    /// Sends serialised frames (one or a batch) to every peer; nothing for none.
    fn send_to_all(&self, frames: &[u8]) {
        if !frames.is_empty() {
            for p in self.destinations() {
                self.send_raw(p, frames);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::parse_datagram;
    use crate::params::Params;
    use crate::vehicle::Vehicle;
    use mavlink::MessageData;
    use mavlink::dialects::common::{ATTITUDE_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA};

    /// An endpoint whose default peer is a std socket the test reads.
    fn endpoint() -> (Endpoint, std::net::UdpSocket, tokio::runtime::Runtime) {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        let peer = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
        peer.set_read_timeout(Some(std::time::Duration::from_millis(200)))
            .expect("timeout");
        let e = rt.block_on(async {
            let s = UdpSocket::bind("127.0.0.1:0").await.expect("bind");
            Endpoint::new("test", s, Some(peer.local_addr().expect("addr"))).expect("endpoint")
        });
        (e, peer, rt)
    }

    fn interval(e: &Endpoint, id: u32) -> Option<u64> {
        e.streams
            .iter()
            .find(|s| s.msg_id == id)
            .and_then(|s| s.interval_us)
    }

    #[test]
    fn set_message_interval_changes_resets_and_stops_a_stream() {
        let (mut e, _peer, _rt) = endpoint();
        let id = LOCAL_POSITION_NED_DATA::ID;
        assert_eq!(interval(&e, id), Some(100_000), "10 Hz by default");
        assert!(e.set_interval(id, 20_000, 0));
        assert_eq!(interval(&e, id), Some(20_000));
        assert_eq!(e.interval_sent_us(id, 4_000), 20_000);
        assert!(e.set_interval(id, 1, 0));
        assert_eq!(interval(&e, id), Some(1), "kept as asked");
        assert_eq!(
            e.interval_sent_us(id, 4_000),
            4_000,
            "sent once per HIL step"
        );
        assert!(e.set_interval(id, 0, 0));
        assert_eq!(interval(&e, id), Some(100_000), "0 = the default again");
        assert!(e.set_interval(id, -1, 0));
        assert_eq!(interval(&e, id), None, "-1 = off");
        assert_eq!(e.interval_sent_us(id, 4_000), -1);
        assert_eq!(e.interval_sent_us(9999, 4_000), 0, "never sent");
        assert!(
            !e.set_interval(9999, 1000, 0),
            "not a message this vehicle streams"
        );
        assert!(!e.set_interval(id, -7, 0));
    }

    #[test]
    fn the_peer_table_is_bounded_and_forgets_the_silent() {
        let (mut e, _peer, _rt) = endpoint();
        let t0 = Instant::now();
        let addr = |p: u16| SocketAddr::from(([127, 0, 0, 1], 20_000 + p));
        for p in 0..40u16 {
            e.note_peer(addr(p), t0 + Duration::from_millis(u64::from(p)));
        }
        assert_eq!(e.peers.len(), MAX_PEERS, "bounded");
        assert!(
            !e.peers.iter().any(|p| p.0 == addr(0)),
            "the longest silent went first"
        );
        // A new ground station always gets in.
        e.note_peer(addr(99), t0 + Duration::from_millis(100));
        assert!(e.peers.iter().any(|p| p.0 == addr(99)));
        // Ten seconds of silence and they are gone; the default peer stays.
        e.note_peer(addr(99), t0 + Duration::from_secs(9));
        e.expire_peers(t0 + Duration::from_secs(11));
        assert_eq!(
            e.peers.iter().map(|p| p.0).collect::<Vec<_>>(),
            vec![addr(99)]
        );
        assert_eq!(e.destinations().count(), 2);
    }

    #[test]
    fn streams_go_out_at_their_sim_time_rates() {
        let (mut e, peer, rt) = endpoint();
        let snap = Vehicle::new(Params::default()).expect("vehicle").snapshot();
        let mut seen = Vec::new();
        // One second of sim time in 10 ms steps: 1 heartbeat, 20 ATTITUDE.
        rt.block_on(async {
            for k in 0..100u64 {
                // As in the task's loop, the socket's readiness comes from the runtime.
                e.socket.writable().await.expect("writable");
                let mut built = Vec::new();
                e.send_due(k * 10_000, &snap, false, &mut built);
            }
        });
        let mut buf = [0u8; 2048];
        while let Ok((n, _)) = peer.recv_from(&mut buf) {
            seen.extend(parse_datagram(&buf[..n]).into_iter().map(|(_, m)| m));
        }
        let count = |id| {
            seen.iter()
                .filter(|m| mavlink::Message::message_id(*m) == id)
                .count()
        };
        assert_eq!(count(HEARTBEAT_DATA::ID), 1);
        assert_eq!(count(ATTITUDE_DATA::ID), 20);
    }
}
