//! The client side of the link: listens where the vehicle sends (udpin), learns the vehicle
//! from its first heartbeat, sends commands and waits for their ACKs, keeps the status texts
//! and the plant's news (decoded once, with the vehicle's codec), and records both directions.
//!
//! Records: `setup.tlog` holds the connection, upload and read-back; `flight.tlog` the flight,
//! from the arm command on (what the tool sent and what the vehicle sent). Each frame is
//! prefixed by a 64-bit big-endian microsecond timestamp (the telemetry-log format pymavlink,
//! MAVExplorer and QGroundControl read): the vehicle's clock, [`TLOG_EPOCH_US`] plus its time
//! since boot, so tools see the flight's real length at any speed-up and the same flight gives
//! the same bytes; `--tlog-wall-clock` stamps with the wall clock instead. With the vehicle's
//! ground hold ([`crate::link::hold`]), everything in `flight.tlog` is the same every run.

use std::io::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mavlink::dialects::common::*;
use tracing::warn;

use super::{FlyError, FlyOptions, Progress, fail};
use crate::link::frame::{frame_signed, parse_frames, text_of};
use crate::link::hil::{decode_notice, notice_text};
use crate::vehicle::PlantNotice;

/// The vehicle clock's epoch in the tlogs (the vehicle's own, [`crate::time::BOOT_UNIX_US`]).
pub const TLOG_EPOCH_US: u64 = crate::time::BOOT_UNIX_US;

type Log = std::io::BufWriter<std::fs::File>;

/// The two tlogs and where datagrams go.
struct Recorder {
    setup: Log,
    /// Open from the arm command on.
    flight: Option<Log>,
    /// The vehicle's answer to the arm command has come: what it sends goes to the flight's
    /// log (before it, it was sent while the vehicle's clock was held, paced by the wall clock).
    flight_rx: bool,
    wall_clock: bool,
    /// A write failed (said once).
    failed: bool,
}

impl Recorder {
    fn write(&mut self, sent: bool, us: u64, datagram: &[u8]) {
        let to = match &mut self.flight {
            Some(f) if sent || self.flight_rx => f,
            _ => &mut self.setup,
        };
        let r = to
            .write_all(&us.to_be_bytes())
            .and_then(|()| to.write_all(datagram));
        if let Err(e) = r
            && !std::mem::replace(&mut self.failed, true)
        {
            warn!(error = %e, "tlog: write failed; the log is incomplete");
        }
    }
}

pub(super) struct Link {
    sock: UdpSocket,
    vehicle: Option<SocketAddr>,
    seq: u8,
    rec: Recorder,
    /// Long status texts being put together from their chunks.
    texts_in: crate::link::frame::TextJoiner,
    /// Frames received and not yet handled (the rest of a datagram), with their sender.
    pending: std::collections::VecDeque<(SocketAddr, mavlink::MavHeader, MavMessage, Vec<u8>)>,
    out: std::path::PathBuf,
    pub(super) sysid: u8,
    /// Vehicle time, s.
    pub(super) t_s: f64,
    pub(super) texts: Vec<(f64, String)>,
    /// The plant's news as the vehicle passed it on (releases, crash), at vehicle time.
    pub(super) notices: Vec<(f64, PlantNotice)>,
    pub(super) progress: Option<fn(Progress<'_>)>,
    /// Vehicle time of the arm (0 before): texts are told in time since arming.
    t0_s: f64,
    /// Largest tilt seen in the flight's record (ATTITUDE), degrees.
    pub(super) max_tilt_deg: f64,
    last_heartbeat: Instant,
    /// Vehicle time of the last heartbeat sent, s.
    last_heartbeat_t_s: f64,
    /// Signs what the tool sends (the vehicle's MAVLink 2 signing key).
    signer: Option<std::sync::Arc<mavlink::SigningData>>,
    /// The payload outputs watched in SERVO_OUTPUT_RAW (none until [`Link::watch_releases`]).
    servo_watch: super::releases::ServoWatch,
}

impl Link {
    /// A ground station's HEARTBEAT (the vehicle's data-link failsafe listens for it) each
    /// second of vehicle time: a lockstep vehicle at a high speed-up counts its data-link
    /// timeout in sim time, and a wall-clock 1 Hz would be many sim seconds apart there. Before
    /// the flight (the vehicle's clock may be held) and whenever the vehicle's clock crawls,
    /// also each second (before) or five (in flight) of wall time. In flight, paced by the
    /// vehicle's clock alone, the heartbeats fall at the same place in the record every run.
    fn heartbeat(&mut self) {
        let sim_due = self.t_s - self.last_heartbeat_t_s >= 1.0;
        let wall_every = Duration::from_secs(if self.rec.flight.is_some() { 5 } else { 1 });
        if self.vehicle.is_none() || (self.last_heartbeat.elapsed() < wall_every && !sim_due) {
            return;
        }
        self.last_heartbeat = Instant::now();
        self.last_heartbeat_t_s = self.t_s;
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        if let Err(e) = self.send(&hb) {
            warn!(error = %e, "ground heartbeat not sent");
        }
    }

    /// The timestamp of a datagram now: the vehicle's clock, or the wall clock.
    fn stamp(&self) -> u64 {
        if self.rec.wall_clock {
            return SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_micros() as u64);
        }
        TLOG_EPOCH_US + (self.t_s * 1e6).round() as u64
    }

    /// Flushes the tlogs.
    pub(super) fn flush(&mut self) {
        for f in std::iter::once(&mut self.rec.setup).chain(self.rec.flight.as_mut()) {
            if let Err(e) = f.flush() {
                warn!(error = %e, "tlog: flush failed");
            }
        }
    }

    /// The flight's record starts: `flight.tlog` opens, and the tool's sequence numbers
    /// restart (as the vehicle's do when its held clock starts), so the record is the same
    /// every run. Called just before the command that starts the flight (the arm).
    pub(super) fn start_flight_record(&mut self) -> Result<(), FlyError> {
        let path = self.out.join("flight.tlog");
        let f = std::fs::File::create(&path).map_err(FlyError::io(path.display().to_string()))?;
        self.rec.flight = Some(std::io::BufWriter::with_capacity(1 << 16, f));
        self.rec.flight_rx = false;
        self.seq = 0;
        self.t0_s = self.t_s;
        Ok(())
    }

    pub(super) fn send(&mut self, msg: &MavMessage) -> Result<(), FlyError> {
        let Some(to) = self.vehicle else {
            return fail("no vehicle address yet");
        };
        let f = frame_signed(255, 190, self.seq, msg, self.signer.as_deref());
        self.seq = self.seq.wrapping_add(1);
        let us = self.stamp();
        self.rec.write(true, us, &f);
        self.sock
            .send_to(&f, to)
            .map_err(FlyError::io(format!("sending to {to}")))?;
        Ok(())
    }

    /// Receives for up to `secs` wall seconds; `pick` sees every message from the vehicle, one
    /// at a time: the rest of a datagram waits in `pending` for the next call.
    pub(super) fn wait<T>(
        &mut self,
        secs: f64,
        mut pick: impl FnMut(&mut Link, &MavMessage) -> Option<T>,
    ) -> Option<T> {
        let end = Instant::now() + Duration::from_secs_f64(secs);
        let mut buf = [0u8; 2048];
        while Instant::now() < end {
            self.heartbeat();
            let Some((from, h, m, bytes)) = self.pending.pop_front() else {
                if let Ok((n, from)) = self.sock.recv_from(&mut buf) {
                    let frames = parse_frames(&buf[..n]).into_iter();
                    self.pending
                        .extend(frames.map(|(h, m, bytes)| (from, h, m, bytes)));
                }
                continue;
            };
            if self.rec.flight.is_some() && !self.rec.flight_rx && Some(from) == self.vehicle {
                self.rec.flight_rx = matches!(&m, MavMessage::COMMAND_ACK(a)
                    if a.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
            }
            // Stamped with the vehicle's time as it was before this frame.
            let us = self.stamp();
            self.rec.write(false, us, &bytes);
            if let MavMessage::HEARTBEAT(hb) = &m
                && self.vehicle.is_none()
                && hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
            {
                self.vehicle = Some(from);
                self.sysid = (h.system_id & 0xFF) as u8;
            }
            if self.vehicle != Some(from) {
                continue;
            }
            self.note(&m);
            if let Some(v) = pick(self, &m) {
                return Some(v);
            }
        }
        None
    }

    /// What the link itself keeps of a message from the vehicle: its clock, the tilt, the
    /// status texts and the plant's news.
    fn note(&mut self, m: &MavMessage) {
        match m {
            MavMessage::GLOBAL_POSITION_INT(p) => self.t_s = f64::from(p.time_boot_ms) * 1e-3,
            MavMessage::ATTITUDE(a) if self.rec.flight_rx => {
                let tilt = super::tilt_deg(f64::from(a.roll), f64::from(a.pitch));
                self.max_tilt_deg = self.max_tilt_deg.max(tilt);
            }
            MavMessage::SERVO_OUTPUT_RAW(s) => {
                let pwm = [
                    s.servo1_raw,
                    s.servo2_raw,
                    s.servo3_raw,
                    s.servo4_raw,
                    s.servo5_raw,
                    s.servo6_raw,
                    s.servo7_raw,
                    s.servo8_raw,
                    s.servo9_raw,
                    s.servo10_raw,
                    s.servo11_raw,
                    s.servo12_raw,
                    s.servo13_raw,
                    s.servo14_raw,
                    s.servo15_raw,
                    s.servo16_raw,
                ];
                self.servo_watch.saw(self.t_s, &pwm);
            }
            MavMessage::STATUSTEXT(t) => {
                let Some(text) = self.texts_in.join(t) else {
                    return;
                };
                if let Some(p) = self.progress {
                    p(Progress::Text {
                        t_s: self.t_s - self.t0_s,
                        text: &text,
                    });
                }
                if let Some(n) = decode_notice(&text) {
                    self.notices.push((self.t_s, n));
                }
                self.texts.push((self.t_s, text));
            }
            _ => {}
        }
    }

    /// Sends `msg` until `pick` accepts an answer: `waits_s` holds how long to wait after
    /// each send (one send per entry). `None` when none came.
    pub(super) fn ask<T>(
        &mut self,
        msg: &MavMessage,
        waits_s: &[f64],
        mut pick: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Result<Option<T>, FlyError> {
        for &wait_s in waits_s {
            self.send(msg)?;
            if let Some(v) = self.wait(wait_s, |_, m| pick(m)) {
                return Ok(Some(v));
            }
        }
        Ok(None)
    }

    /// Asks the vehicle to stream message `id` every `interval_us` (SET_MESSAGE_INTERVAL).
    pub(super) fn set_message_interval(
        &mut self,
        id: u32,
        interval_us: f32,
    ) -> Result<MavResult, FlyError> {
        let p = [id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0];
        self.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, p)
    }

    pub(super) fn command(&mut self, command: MavCmd, p: [f32; 7]) -> Result<MavResult, FlyError> {
        let id = command as u16;
        let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: self.sysid,
            target_component: 1,
            confirmation: 0,
        });
        let ack = self.ask(&msg, &[1.0; 3], |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command as u16 == id => Some(a.result),
            _ => None,
        })?;
        match ack {
            Some(r) => Ok(r),
            None => fail(format!("no answer to {command:?}")),
        }
    }

    /// The stations released, in order, with their vehicle times: the plant's news, and a
    /// payload output seen reaching the release threshold whose text was lost.
    pub(super) fn releases(&self) -> Vec<(f64, String)> {
        let said: Vec<(f64, &str, Option<u8>)> = self
            .notices
            .iter()
            .filter_map(|(t, n)| match n {
                PlantNotice::Released {
                    station,
                    servo_output,
                } => Some((*t, station.as_str(), *servo_output)),
                PlantNotice::Crashed { .. } => None,
            })
            .collect();
        self.servo_watch.releases(&said)
    }

    /// Watches the vehicle's payload outputs (its PLD_RIGHT_OUT, PLD_LEFT_OUT; 9 and 10 by
    /// default) in SERVO_OUTPUT_RAW against its threshold (PLD_REL_PWM; 1700 by default), so
    /// that a release whose text is lost is not lost; returns the outputs.
    pub(super) fn watch_releases(&mut self) -> Vec<(String, u8)> {
        let stations: Vec<(String, u8)> = [
            ("right", "PLD_RIGHT_OUT", 9u8),
            ("left", "PLD_LEFT_OUT", 10u8),
        ]
        .iter()
        .map(|(n, p, d)| {
            let out = read_int_param(self, p).and_then(|v| u8::try_from(v).ok());
            (n.to_string(), out.unwrap_or(*d))
        })
        .collect();
        let threshold = read_int_param(self, "PLD_REL_PWM")
            .and_then(|v| u16::try_from(v).ok())
            .unwrap_or(crate::control::release::ReleaseThreshold::DEFAULT.pwm_us);
        self.servo_watch = super::releases::ServoWatch::new(&stations, threshold);
        stations
    }

    /// Whether the plant reported a crash.
    pub(super) fn crashed(&self) -> bool {
        self.crash_since(0).is_some()
    }

    /// The crash among the notices from index `from` on, in the vehicle's words.
    pub(super) fn crash_since(&self, from: usize) -> Option<String> {
        self.notices
            .get(from..)?
            .iter()
            .find_map(|(_, n)| matches!(n, PlantNotice::Crashed { .. }).then(|| notice_text(n)))
    }

    /// The vehicle's failsafe text that disarmed it in the air, if it said one (a flight
    /// termination, a failsafe disarm).
    pub(super) fn disarm_reason(&self) -> Option<String> {
        self.last_text_like(&[": flight terminated", ": disarmed"])
    }

    pub(super) fn last_text_like(&self, words: &[&str]) -> Option<String> {
        self.texts
            .iter()
            .rev()
            .find(|(_, t)| words.iter().any(|w| t.contains(w)))
            .map(|(_, t)| t.clone())
    }
}

impl Link {
    /// Listens on `opts.listen`, opens `flight.tlog`, waits for a vehicle's heartbeat and for
    /// it to report healthy.
    pub(super) fn open(opts: &FlyOptions) -> Result<Link, FlyError> {
        std::fs::create_dir_all(&opts.out).map_err(FlyError::io(opts.out.display().to_string()))?;
        let sock = match &opts.socket {
            Some(s) => s.try_clone().map_err(FlyError::io("the ground socket"))?,
            None => listen(opts.listen)?,
        };
        sock.set_read_timeout(Some(Duration::from_millis(50)))
            .map_err(FlyError::io("socket read timeout"))?;
        let setup = std::fs::File::create(opts.out.join("setup.tlog"))
            .map_err(FlyError::io("setup.tlog"))?;
        let mut link = Link {
            sock,
            vehicle: None,
            seq: 0,
            rec: Recorder {
                setup: std::io::BufWriter::new(setup),
                flight: None,
                flight_rx: false,
                wall_clock: opts.tlog_wall_clock,
                failed: false,
            },
            pending: std::collections::VecDeque::new(),
            texts_in: crate::link::frame::TextJoiner::default(),
            out: opts.out.clone(),
            sysid: 1,
            t_s: 0.0,
            texts: Vec::new(),
            notices: Vec::new(),
            progress: opts.progress,
            max_tilt_deg: 0.0,
            t0_s: 0.0,
            last_heartbeat_t_s: 0.0,
            signer: crate::link::signing::Signing::new(opts.signing_key).signer(),
            servo_watch: super::releases::ServoWatch::default(),
            last_heartbeat: Instant::now()
                .checked_sub(Duration::from_secs(2))
                .unwrap_or_else(Instant::now),
        };
        if link
            .wait(opts.wait_s, |l, m| {
                (matches!(m, MavMessage::HEARTBEAT(_)) && l.vehicle.is_some()).then_some(())
            })
            .is_none()
        {
            return fail(format!(
                "no heartbeat from a vehicle on {} within {} s",
                opts.listen, opts.wait_s
            ));
        }
        let healthy = link.wait(20.0, |_, m| match m {
            MavMessage::SYS_STATUS(s)
                if s.onboard_control_sensors_health.bits() & 0x1000_0000 != 0 =>
            {
                Some(())
            }
            _ => None,
        });
        if healthy.is_none() {
            return fail("the vehicle did not report healthy (pre-arm checks) within 20 s");
        }
        Ok(link)
    }

    /// Arms, or fails with the vehicle's reason.
    pub(super) fn arm(&mut self) -> Result<(), FlyError> {
        self.wait_for_still_clock(1.0);
        self.start_flight_record()?;
        match self.command(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )? {
            MavResult::MAV_RESULT_ACCEPTED => Ok(()),
            r => {
                let why = self
                    .last_text_like(&["denied", "Arming"])
                    .unwrap_or_else(|| format!("{r:?}"));
                fail(format!("arming refused: {why}"))
            }
        }
    }
}

impl Link {
    /// Waits (at most `secs` of wall time) until the vehicle's clock stands still: two
    /// positions in a row stamped with one time (its ground hold). The flight's record then
    /// starts at the held time, whatever the wall clock did meanwhile; without this, under load
    /// the last position seen before the arm could be one from before the hold, a step
    /// earlier, and every sample of the record would move by that step. A vehicle without a
    /// hold only starts `secs` later.
    fn wait_for_still_clock(&mut self, secs: f64) {
        let mut last: Option<u32> = None;
        let _ = self.wait(secs, |_, m| match m {
            MavMessage::GLOBAL_POSITION_INT(p) => {
                let still = last == Some(p.time_boot_ms);
                last = Some(p.time_boot_ms);
                still.then_some(())
            }
            _ => None,
        });
    }
}

/// A UDP socket listening on `addr`, with a receive buffer large enough for a vehicle at
/// `--speedup max` (the kernel may cap it): a datagram dropped here would change the record.
pub fn listen(addr: SocketAddr) -> Result<UdpSocket, FlyError> {
    use socket2::{Domain, Socket, Type};
    let what = || format!("cannot listen on {addr}");
    let s =
        Socket::new(Domain::for_address(addr), Type::DGRAM, None).map_err(FlyError::io(what()))?;
    if let Err(e) = s.set_recv_buffer_size(8 << 20) {
        warn!(error = %e, "ground socket: receive buffer not enlarged");
    }
    s.bind(&addr.into()).map_err(FlyError::io(what()))?;
    Ok(s.into())
}

pub(super) fn read_int_param(link: &mut Link, name: &str) -> Option<i32> {
    let sysid = link.sysid;
    link.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: sysid,
        target_component: 1,
        param_id: name.into(),
    }))
    .ok()?;
    let want = name.to_string();
    link.wait(2.0, move |_, m| match m {
        MavMessage::PARAM_VALUE(v) if text_of(&v.param_id) == want => {
            Some(v.param_value.to_bits() as i32)
        }
        _ => None,
    })
}
