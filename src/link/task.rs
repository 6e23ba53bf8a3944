//! The autopilot task: owns the vehicle, the HIL socket and the ground endpoints, and serves
//! them all from one `select!` loop (one task, so no locks; on a current-thread runtime next to
//! the plant, a HIL round trip costs microseconds).
//!
//! Each `HIL_STATE_QUATERNION` steps the vehicle (sim time = its `time_usec`) and is answered
//! at once with `HIL_ACTUATOR_CONTROLS` carrying the same `time_usec`, to whoever sent it; then
//! events and due telemetry streams go to the ground. A plant notice (a STATUSTEXT on the HIL
//! link) goes to the vehicle as a [`crate::vehicle::PlantNotice`]. Ground messages are handled
//! as they come. A 50 ms wall-clock tick drives the link's own timers (mission upload retries)
//! and lets the loop see a shutdown.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use mavlink::dialects::common::{
    MESSAGE_INTERVAL_DATA, MISSION_ITEM_REACHED_DATA, MavMessage, MavSeverity, SETUP_SIGNING_DATA,
};
use mission::geo::Geo;
use tokio::net::UdpSocket;
use tokio::sync::watch;
use tracing::{debug, info, warn};

use super::endpoint::{Endpoint, Stream};
use super::frame::{
    Incoming, TextNumbers, frame, parse_datagram_detailed, parse_datagram_with, severity, text_of,
};
use super::hil::{
    HilGate, HilVerdict, decode_notice, decode_state, encode_outputs, notice_severity, notice_text,
};
use super::hold::GroundHold;
use super::protocol::command::unsupported_ack_frame;
use super::protocol::{Out, Protocols, Sender, is_for_us};
use super::signing::{Signing, Trust};
use super::{COMPID, SYSID, telemetry};
use crate::time::SimTime;
use crate::vehicle::{Event, Snapshot, Vehicle};

pub use super::config::{
    API_LOCAL_BASE, API_PEER_BASE, GCS_LOCAL_BASE, GCS_PEER_BASE, LinkConfig, LinkError,
    LinkSockets,
};

/// What the task saw, for the caller.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LinkSummary {
    pub hil_steps: u64,
    /// The vehicle as it was when the task stopped.
    pub vehicle: Snapshot,
}

struct Link {
    v: Vehicle,
    proto: Protocols,
    endpoints: Vec<Endpoint>,
    vtol_type: bool,
    hil: UdpSocket,
    hil_seq: u8,
    /// The HIL step (sim time between the last two plant states), us: the shortest interval
    /// a stream is sent at.
    hil_step_us: u64,
    last_state_us: Option<u64>,
    gate: HilGate,
    /// The last HIL_ACTUATOR_CONTROLS frame, for a resent state.
    last_answer: Vec<u8>,
    signing: Signing,
    hold: GroundHold,
    /// The streams' schedules at the hold, per endpoint.
    held_schedules: Vec<Vec<Stream>>,
    /// Numbers the long (chunked) status texts.
    texts: TextNumbers,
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
                Out::Text(severity, t) => self.say(severity, &t),
                Out::Interval(id, us) => {
                    if let Some(f) = from {
                        let now = self.v.snapshot().time.as_us();
                        self.endpoints[f.endpoint].set_interval(id, us, now);
                    }
                }
                Out::ReportInterval(id) => {
                    if let Some(f) = from {
                        let e = &mut self.endpoints[f.endpoint];
                        let m = MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                            interval_us: e.interval_sent_us(id, self.hil_step_us),
                            message_id: u16::try_from(id).unwrap_or(u16::MAX),
                        });
                        e.send_to(f.addr, &m);
                    }
                }
                Out::Send(id) => {
                    let snap = self.v.snapshot();
                    if let (Some(m), Some(f)) = (telemetry::build(id, &snap, self.vtol_type), from)
                    {
                        self.endpoints[f.endpoint].send_to(f.addr, &m);
                    }
                }
            }
        }
    }

    /// A status text to every peer, chunked if long (each long text its own id).
    fn say(&mut self, severity: MavSeverity, text: &str) {
        for m in self.texts.messages(severity, text) {
            self.broadcast(&m);
        }
    }

    fn broadcast(&mut self, m: &MavMessage) {
        for e in &mut self.endpoints {
            e.broadcast(m);
        }
    }

    fn drain_events(&mut self) {
        for ev in self.v.take_events() {
            match ev {
                Event::Text(sev, t) => self.say(severity(sev), &t),
                // The plant's news, in the words the ground reads (one place: hil::notice_text).
                Event::Notice(n) => {
                    self.say(notice_severity(&n), &notice_text(&n));
                }
                Event::MissionCurrent => {
                    let m = telemetry::mission_current(&self.v.snapshot());
                    self.broadcast(&m);
                }
                Event::ItemReached(seq) => {
                    self.broadcast(&MavMessage::MISSION_ITEM_REACHED(
                        MISSION_ITEM_REACHED_DATA { seq },
                    ));
                }
                // The 1 Hz heartbeat stream shows mode and arming changes (as PX4 does); no extra
                // heartbeats, so a log's heartbeat count is its length in seconds. A release
                // check was said as its text.
                Event::ModeChanged | Event::Armed(_) | Event::ReleaseChecked(_) => {}
            }
        }
    }

    /// Steps the vehicle on a plant state and answers it (or holds the answer), then the
    /// events and the streams due.
    fn step_hil(
        &mut self,
        s: &mavlink::dialects::common::HIL_STATE_QUATERNION_DATA,
        from: SocketAddr,
    ) {
        self.v.set_origin(Geo::from_int(s.lat, s.lon, s.alt));
        if let Some(last) = self.last_state_us
            && s.time_usec > last
        {
            self.hil_step_us = s.time_usec - last;
        }
        self.last_state_us = Some(s.time_usec);
        let origin = self.v.home();
        let out = self
            .v
            .step(decode_state(s, &origin), SimTime::from_us(s.time_usec));
        // One snapshot per step: the answer and the streams (draining the events
        // changes nothing in the vehicle).
        let snap = self.v.snapshot();
        // An injected link failure: the ground hears nothing (and is not heard) while it lasts.
        let down = self.v.link_down();
        self.endpoints.iter_mut().for_each(|e| e.set_muted(down));
        let answer = encode_outputs(&out, snap.rotor_speed_max_radps, s.time_usec, snap.armed);
        // A new state while an answer is held: the plant does not wait for answers
        // (not lockstep), so there is nothing to hold; the streams go on as before.
        if let Some(h) = self.hold.release() {
            self.restore_schedules(h.time_us);
        }
        let hold = self.hold.after_step(
            super::hold::waiting(&snap),
            &answer.controls,
            snap.servo_pwm_us,
            from,
            s.time_usec,
            Instant::now(),
        );
        let msg = MavMessage::HIL_ACTUATOR_CONTROLS(answer);
        self.last_answer = frame(self.proto.sysid, COMPID, self.hil_seq, &msg);
        self.hil_seq = self.hil_seq.wrapping_add(1);
        if !hold {
            self.answer_hil(from);
        }
        self.drain_events();
        let mut built = Vec::new();
        for e in &mut self.endpoints {
            e.send_due(snap.time.as_us(), &snap, self.vtol_type, &mut built);
        }
        if hold {
            debug!(
                time_us = s.time_usec,
                "autopilot: ground hold: sim time waits"
            );
            // The ground learns at once that the vehicle waits (a disarm at the
            // end of a flight), not a wall-clock second later.
            let hb = telemetry::heartbeat(&snap, self.vtol_type);
            self.broadcast(&hb);
            self.held_schedules = self.endpoints.iter().map(Endpoint::schedule).collect();
        }
    }

    fn on_hil(&mut self, buf: &[u8], from: SocketAddr) -> bool {
        let mut stepped = false;
        for inc in parse_datagram_detailed(buf) {
            let Incoming::Msg(_, msg) = inc else { continue };
            match msg {
                MavMessage::HIL_STATE_QUATERNION(s) => {
                    match self.gate.state(from, s.time_usec) {
                        HilVerdict::Step => {}
                        // A held answer stays held, however often the plant asks.
                        HilVerdict::Resend if self.hold.held().is_some() => continue,
                        HilVerdict::Resend => {
                            self.answer_hil(from);
                            continue;
                        }
                        // A stranger's flood is not worth a warning each; a plant whose time
                        // goes wrong is.
                        HilVerdict::Reject(why) if !self.gate.notice_from(from) => {
                            debug!(%from, "autopilot: HIL state ignored: {why}");
                            continue;
                        }
                        HilVerdict::Reject(why) => {
                            warn!(%from, time_usec = s.time_usec, "autopilot: HIL state ignored: {why}");
                            continue;
                        }
                    }
                    self.step_hil(&s, from);
                    stepped = true;
                }
                MavMessage::STATUSTEXT(_) if !self.gate.notice_from(from) => {
                    debug!(%from, "autopilot: a notice not from the plant, ignored");
                }
                MavMessage::STATUSTEXT(t) => match decode_notice(&text_of(&t.text)) {
                    Some(n) => {
                        self.v.on_notice(n);
                        self.drain_events();
                    }
                    None => {
                        debug!(text = %text_of(&t.text), "autopilot: a HIL text that is no notice")
                    }
                },
                // Raw sensors (HIL_SENSOR, HIL_GPS): only the plant's.
                _ if self.gate.notice_from(from) => super::hil_sensor::feed(&mut self.v, &msg),
                _ => {}
            }
        }
        stepped
    }

    /// Sends the answer to the last state (again, for a resent state).
    fn answer_hil(&self, to: SocketAddr) {
        if let Err(e) = self.hil.try_send_to(&self.last_answer, to) {
            warn!(%to, error = %e, "autopilot: HIL send failed");
        }
    }

    fn on_ground(&mut self, endpoint: usize, buf: &[u8], addr: SocketAddr, now: Instant) {
        if self.v.link_down() {
            return;
        }
        let signing = &self.signing;
        let incoming: Vec<_> = parse_datagram_with(buf, |raw| signing.check(raw))
            .into_iter()
            .filter(|(inc, trust)| {
                let msg = match inc {
                    Incoming::Msg(_, m) => Some(m),
                    Incoming::UnknownCommand { .. } => None,
                };
                let ok = signing.admits(*trust, msg);
                if !ok {
                    debug!(%addr, ?trust, "ground: a frame refused by signing");
                }
                ok
            })
            .collect();
        // Only a sender of a valid (and, with signing, admitted) frame becomes a peer.
        if !incoming.is_empty() {
            self.endpoints[endpoint].note_peer(addr, now);
        }
        for (inc, trust) in incoming {
            match inc {
                Incoming::Msg(h, msg) => {
                    let from = Sender {
                        endpoint,
                        addr,
                        sysid: (h.system_id & 0xFF) as u8,
                        compid: h.component_id,
                    };
                    if let MavMessage::SETUP_SIGNING(m) = &msg {
                        if is_for_us(self.proto.sysid, m.target_system, m.target_component) {
                            self.setup_signing(m, trust);
                        }
                        continue;
                    }
                    let outs = self.proto.handle(&mut self.v, from, &msg, now);
                    // Time runs again before the answer goes: the answer that armed the
                    // vehicle is the first message of the flight's record.
                    self.release_hold_if_due();
                    self.apply(Some(from), outs);
                    self.drain_events();
                }
                Incoming::UnknownCommand {
                    header,
                    command,
                    target_system,
                    target_component,
                } if is_for_us(self.proto.sysid, target_system, target_component) => {
                    let from = Sender {
                        endpoint,
                        addr,
                        sysid: (header.system_id & 0xFF) as u8,
                        compid: header.component_id,
                    };
                    // A command the dialect does not know: UNSUPPORTED, with its number.
                    let f = unsupported_ack_frame(
                        self.proto.sysid,
                        command,
                        &from,
                        self.signing.signer().as_deref(),
                    );
                    self.endpoints[endpoint].send_raw(addr, &f);
                }
                Incoming::UnknownCommand { .. } => {}
            }
        }
    }

    /// Lets a held answer go if the vehicle no longer waits or an output changed: the streams'
    /// schedules as they were at the hold, the sequence numbers from 0.
    fn release_hold_if_due(&mut self) {
        let snap = self.v.snapshot();
        if let Some(h) = self
            .hold
            .release_if(super::hold::waiting(&snap), snap.servo_pwm_us)
        {
            self.resume(h.to, h.time_us);
        }
    }

    fn resume(&mut self, to: SocketAddr, time_us: u64) {
        debug!(time_us, "autopilot: ground hold over: sim time runs");
        self.restore_schedules(time_us);
        for e in &mut self.endpoints {
            e.restart_sequence();
        }
        self.answer_hil(to);
    }

    /// The streams' schedules back as they were at the hold (`time_us`: the held time).
    fn restore_schedules(&mut self, time_us: u64) {
        let saved = std::mem::take(&mut self.held_schedules);
        for (e, s) in self.endpoints.iter_mut().zip(saved) {
            e.restore_schedule(&s, time_us);
        }
    }

    /// While held: the streams, paced by the wall clock from the held time.
    fn send_held_streams(&mut self, now: Instant) {
        let Some(h) = self.hold.held() else { return };
        let wall_us = now.duration_since(h.since).as_micros() as u64;
        let snap = self.v.snapshot();
        let mut built = Vec::new();
        for e in &mut self.endpoints {
            e.send_due(h.time_us + wall_us, &snap, self.vtol_type, &mut built);
        }
    }

    /// SETUP_SIGNING: a new key or signing off (said to every peer, in the old signing).
    fn setup_signing(&mut self, m: &SETUP_SIGNING_DATA, trust: Trust) {
        match self.signing.setup(m, trust) {
            Ok(said) => {
                info!("{said}");
                self.say(MavSeverity::MAV_SEVERITY_NOTICE, said);
                let signer = self.signing.signer();
                for e in &mut self.endpoints {
                    e.set_signer(signer.clone());
                }
            }
            Err(why) => {
                warn!("{why}");
                self.say(MavSeverity::MAV_SEVERITY_WARNING, why);
            }
        }
    }
}

/// Serves the vehicle on bound `sockets` until `shutdown`. Tests bind port 0 and read the
/// sockets' `local_addr()`.
pub async fn serve(
    v: Vehicle,
    sockets: LinkSockets,
    cfg: LinkConfig,
    mut shutdown: watch::Receiver<bool>,
) -> Result<LinkSummary, LinkError> {
    let signing = Signing::new(cfg.signing_key);
    // MAV_SYS_ID as the link starts (PX4 applies it at boot).
    let sysid = v
        .params()
        .get("MAV_SYS_ID")
        .map_or(SYSID, |id| id.clamp(1.0, 250.0) as u8);
    let [gcs, api] = super::config::endpoints(sockets.gcs, sockets.api, &cfg, &signing, sysid)?;
    let mut link = Link {
        v,
        proto: Protocols::for_system(sysid),
        endpoints: vec![gcs, api],
        vtol_type: cfg.vtol_type,
        hil: sockets.hil,
        hil_seq: 0,
        hil_step_us: super::endpoint::DEFAULT_STEP_US,
        last_state_us: None,
        gate: HilGate::new(cfg.plant),
        last_answer: Vec::new(),
        signing,
        hold: GroundHold::new(cfg.hold_on_ground),
        held_schedules: Vec::new(),
        texts: TextNumbers::default(),
    };
    // Anything the vehicle said while it was set up (parameter notes) goes out first.
    link.drain_events();
    let mut bufs = [vec![0u8; 2048], vec![0u8; 2048], vec![0u8; 2048]];
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut steps = 0u64;
    loop {
        let [b0, b1, b2] = &mut bufs;
        if *shutdown.borrow() {
            // What the plant sent before it stopped is read first (its last notice: a crash).
            // The yield lets the runtime poll the sockets, so `try_recv_from` knows of it.
            tokio::task::yield_now().await;
            while let Ok((n, from)) = link.hil.try_recv_from(b0) {
                link.on_hil(&b0[..n], from);
            }
            break;
        }
        tokio::select! {
            r = super::recv_from(&link.hil, b0) => match r {
                Ok((n, from)) => {
                    if link.on_hil(&b0[..n], from) {
                        steps += 1;
                    }
                }
                Err(e) => warn!(error = %e, "autopilot: HIL receive failed"),
            },
            r = link.endpoints[0].recv(b1) => match r {
                Ok((n, from)) => link.on_ground(0, &b1[..n], from, Instant::now()),
                Err(e) => warn!(error = %e, "autopilot: ground receive failed"),
            },
            r = link.endpoints[1].recv(b2) => match r {
                Ok((n, from)) => link.on_ground(1, &b2[..n], from, Instant::now()),
                Err(e) => warn!(error = %e, "autopilot: API receive failed"),
            },
            // Stop at once when told (at the top of the loop), not at the next tick: `run
            // --bench` times the flight to its end, and a stopped plant sends nothing more.
            _ = shutdown.changed() => {}
            _ = tick.tick() => {
                let now = Instant::now();
                for (to, out) in link.proto.tick(now) {
                    link.apply(Some(to), vec![out]);
                }
                for e in &mut link.endpoints {
                    e.expire_peers(now);
                }
                link.send_held_streams(now);
                // With no HIL traffic (plant gone), still tell the ground we are here.
                if steps == 0 {
                    let hb = telemetry::heartbeat(&link.v.snapshot(), link.vtol_type);
                    link.broadcast(&hb);
                }
            }
        }
    }
    Ok(LinkSummary {
        hil_steps: steps,
        vehicle: link.v.snapshot(),
    })
}
