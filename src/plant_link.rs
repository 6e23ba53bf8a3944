//! The plant's HIL endpoint: UDP on loopback, lockstep, pacing. The one place where IO meets
//! the plant crate; the messages themselves are [`crate::link::hil`]'s.
//!
//! The plant owns time. It sends `HIL_STATE_QUATERNION` (with `time_usec`) to the autopilot
//! and steps when the `HIL_ACTUATOR_CONTROLS` answering that state has arrived (same
//! `time_usec`): lockstep. Until the first actuator message it runs free, paced at the wall
//! clock, as PX4's simulators do. Pacing once locked: `Speedup::Factor(n)` keeps sim time at n
//! times the wall clock, `Speedup::Max` steps as soon as each answer arrives. What physically
//! happened (a station released, a crash) goes to the autopilot as a [`PlantNotice`].

use std::net::SocketAddr;
use std::time::Duration;

use mavlink::dialects::common::MavMessage;
use mission::geo::Geo;
use sitl::sensors::{Readings, Sensors};
use sitl::{ActuatorCommand, Plant, State, Vehicle};
use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::time::Instant;
use tracing::{debug, warn};

use crate::link::frame::{frame, parse_datagram};
use crate::link::hil::{HilActuators, HilState, decode_actuators, encode_notice, encode_state};
use crate::link::hil_sensor::{HilBaro, HilGnss, HilSensors, encode_gps, encode_sensors};
use crate::vehicle::PlantNotice;

pub mod px4;

/// Base UDP port the plant listens on (plus the instance number).
pub const PLANT_PORT_BASE: u16 = 4560;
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

/// As the option is written: `10` (times real time) or `max`.
impl std::fmt::Display for Speedup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Speedup::Factor(v) => write!(f, "{v}x"),
            Speedup::Max => f.write_str("max"),
        }
    }
}

/// The HIL endpoint's configuration.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilConfig {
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

impl HilConfig {
    /// The plant's step at this rate, µs.
    ///
    /// # Errors
    /// A rate the plant cannot step at (10-10000 Hz, dividing a second in whole µs).
    pub fn step_us(&self) -> Result<u64, HilError> {
        if !(10..=10_000).contains(&self.rate_hz) || 1_000_000 % self.rate_hz != 0 {
            return Err(HilError::Rate(self.rate_hz));
        }
        Ok(u64::from(1_000_000 / self.rate_hz))
    }
}

/// Keeps sim time at a speed-up of the wall clock, from the first step it sees
/// (`Speedup::Max`: no waiting). Fallen more than [`PACER_MAX_LAG`] behind (sim time held on
/// the ground, a stall, a machine slower than the speed-up), it takes the present as its new
/// origin: sim time goes on at the speed-up from there, never in a burst to catch up the wall
/// time it spent waiting (PX4's lockstep has no catch-up either). A lag under it (a late
/// wake-up) is made up, so the speed-up holds on average.
pub(crate) struct Pacer {
    speedup: Speedup,
    origin: Option<(Instant, u64)>,
}

/// The most the pacer makes up, wall time.
pub(crate) const PACER_MAX_LAG: Duration = Duration::from_millis(20);

impl Pacer {
    pub(crate) fn new(speedup: Speedup) -> Pacer {
        Pacer {
            speedup,
            origin: None,
        }
    }

    /// When the step to sim time `time_us`, taken at wall time `now`, is due (`None`: now).
    pub(crate) fn due(&mut self, time_us: u64, now: Instant) -> Option<Instant> {
        let Speedup::Factor(f) = self.speedup else {
            return None;
        };
        let (origin, t0) = *self.origin.get_or_insert((now, time_us));
        let sim_s = time_us.saturating_sub(t0) as f64 * 1e-6;
        let due = origin + Duration::from_secs_f64(sim_s / f);
        if now > due + PACER_MAX_LAG {
            self.origin = Some((now, time_us));
            return None;
        }
        (due > now).then_some(due)
    }

    /// Waits until the wall clock has caught up with sim time `time_us`.
    pub(crate) async fn after_step(&mut self, time_us: u64) {
        if let Some(due) = self.due(time_us, Instant::now()) {
            tokio::time::sleep_until(due).await;
        }
    }
}

/// Why the endpoint could not run.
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
    #[error("--px4: {0}")]
    Px4(String),
}

/// What the endpoint did.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HilSummary {
    pub final_state: State,
    pub steps: u64,
    pub wall_s: f64,
}

/// The plant's state as the HIL link carries it (position geodetic from `home`).
#[must_use]
pub fn hil_state(state: &State, home: &Geo) -> HilState {
    HilState {
        time_us: state.time_us,
        position: home.offset(&state.pos_ned_m),
        vel_ned_mps: state.vel_ned_mps,
        attitude: state.attitude,
        rate_frd_rps: state.rate_frd_rps,
        specific_force_frd_mps2: state.specific_force_frd_mps2,
        airspeed_mps: state.air_frd_mps.norm(),
    }
}

/// The plant's state as the autopilot's controllers take it: the truth, landed when the plant
/// rests on the ground.
#[must_use]
pub fn true_vehicle_state(state: &State) -> crate::control::VehicleState {
    crate::control::VehicleState {
        time_us: state.time_us,
        pos_ned_m: state.pos_ned_m,
        vel_ned_mps: state.vel_ned_mps,
        attitude: state.attitude,
        rate_frd_rps: state.rate_frd_rps,
        specific_force_frd_mps2: state.specific_force_frd_mps2,
        landed: state.on_ground,
        airspeed_mps: Some(state.air_frd_mps.norm()),
    }
}

/// One step of the vehicle core against `plant` by direct calls, no link: the plant's truth
/// in ([`true_vehicle_state`]), the outputs to the plant for `dt_us`, the plant's notices back
/// to the core. Returns the outputs (for tests and tools that fly the core without HIL).
pub fn step_direct(
    core: &mut crate::vehicle::Vehicle,
    plant: &mut Plant,
    dt_us: u64,
) -> crate::vehicle::Outputs {
    let before = plant.state();
    let out = core.step(
        true_vehicle_state(&before),
        crate::time::SimTime::from_us(before.time_us),
    );
    let mut cmd = ActuatorCommand::rotors(out.rotor_speed_radps);
    cmd.servo_pwm_us = out.servo_pwm_us;
    let after = plant.step(&cmd, dt_us);
    for n in notices(&before, &after, plant.vehicle()) {
        core.on_notice(n);
    }
    out
}

/// Magnetometer and barometer rate, Hz (PX4's simulators send them at 50-100 Hz; the IMU comes
/// every step).
pub const MAG_BARO_RATE_HZ: u32 = 50;

/// The plant's sensors on the HIL link: each state's `HIL_SENSOR` (the magnetometer and the
/// barometer every [`MAG_BARO_RATE_HZ`]), and `HIL_GPS` when a solution arrives.
#[derive(Clone, Debug)]
pub struct SensorLink {
    sensors: Sensors,
    home: Geo,
    every: u64,
    n: u64,
}

impl SensorLink {
    /// The vehicle's sensor set at `home` (the barometer reads home's altitude there), for a
    /// HIL link at `rate_hz`.
    #[must_use]
    pub fn new(vehicle: &Vehicle, home: &Geo, rate_hz: u32) -> SensorLink {
        let mut p = vehicle.sensors;
        p.baro.home_amsl_m = home.alt_m;
        p.imu.rotor_speed_max_radps = vehicle.rotors.speed_max_radps;
        p.imu.gravity_mps2 = vehicle.gravity_mps2;
        if p.mag.field_from_home {
            p.mag.field_ned_gauss = mission::geomag::field_ned_gauss(home.lat_deg, home.lon_deg);
        }
        SensorLink {
            sensors: Sensors::new(p),
            home: *home,
            every: u64::from((rate_hz / MAG_BARO_RATE_HZ).max(1)),
            n: 0,
        }
    }

    /// The messages for the state `s` (call once per state; the sensors move on).
    pub fn messages(&mut self, s: &State) -> Vec<MavMessage> {
        let r = self.sensors.sample(s);
        let slow = self.n.is_multiple_of(self.every);
        self.n += 1;
        let (sensors, gnss) = hil_sensors(&r, &self.home, slow);
        let mut out = vec![MavMessage::HIL_SENSOR(encode_sensors(&sensors))];
        out.extend(gnss.map(|g| MavMessage::HIL_GPS(encode_gps(&g))));
        out
    }
}

/// The readings as the HIL codec carries them (magnetometer and barometer if `slow`).
#[must_use]
pub fn hil_sensors(r: &Readings, home: &Geo, slow: bool) -> (HilSensors, Option<HilGnss>) {
    let sensors = HilSensors {
        time_us: r.time_us,
        accel_frd_mps2: r.imu.accel_frd_mps2,
        gyro_frd_rps: r.imu.gyro_frd_rps,
        mag_frd_gauss: slow.then_some(r.mag_frd_gauss),
        baro: slow.then_some(HilBaro {
            pressure_pa: r.baro.pressure_pa,
            pressure_alt_m: r.baro.pressure_alt_m,
            temperature_c: r.baro.temperature_c,
            diff_pressure_pa: r.baro.diff_pressure_pa,
        }),
    };
    let gnss = r.gnss.map(|g| HilGnss {
        time_us: r.time_us,
        position: home.offset(&g.pos_ned_m),
        vel_ned_mps: g.vel_ned_mps,
        eph_m: g.eph_m,
        epv_m: g.epv_m,
        satellites: g.satellites,
    });
    (sensors, gnss)
}

/// What the autopilot asked for, as a plant command: rotor fractions of the vehicle's maximum
/// speed, undriven rotors at its minimum.
#[must_use]
pub fn actuator_command(a: &HilActuators, vehicle: &Vehicle) -> ActuatorCommand {
    let rotors = &vehicle.rotors;
    let mut cmd = ActuatorCommand::rotors([0.0; 4]);
    for (w, f) in cmd.rotor_speed_radps.iter_mut().zip(a.rotor_fraction) {
        *w = f.map_or(rotors.speed_min_radps, |f| f * rotors.speed_max_radps);
    }
    for (c, p) in cmd.servo_pwm_us.iter_mut().zip(a.servo_pwm_us).skip(4) {
        *c = p;
    }
    cmd
}

/// What happened in the step from `before` to `after`: stations released (in station order),
/// then a crash if this step crashed.
#[must_use]
pub fn notices(before: &State, after: &State, vehicle: &Vehicle) -> Vec<PlantNotice> {
    let mut out = Vec::new();
    for (i, s) in vehicle.stations.iter().enumerate() {
        if before.attached.contains(i) && !after.attached.contains(i) {
            out.push(PlantNotice::Released {
                station: s.name.clone(),
                servo_output: Some(s.servo_output),
            });
        }
    }
    if let (Some(c), None) = (after.crash, before.crash) {
        out.push(PlantNotice::Crashed {
            vertical_speed_mps: c.vertical_speed_mps,
            tilt_deg: c.tilt_rad.to_degrees(),
        });
    }
    out
}

struct Sender {
    socket: UdpSocket,
    to: SocketAddr,
    seq: u8,
}

impl Sender {
    async fn send(&mut self, msg: &MavMessage) {
        self.send_all(std::slice::from_ref(msg)).await;
    }

    /// The messages in one datagram (one frame each).
    async fn send_all(&mut self, msgs: &[MavMessage]) {
        let mut bytes = Vec::with_capacity(msgs.len() * 64);
        for m in msgs {
            bytes.extend(frame(PLANT_SYSID, PLANT_COMPID, self.seq, m));
            self.seq = self.seq.wrapping_add(1);
        }
        // Nobody listening yet is not fatal: lockstep sends the state again.
        if let Err(e) = self.socket.send_to(&bytes, self.to).await {
            warn!(to = %self.to, error = %e, "plant: HIL send failed");
        }
    }

    /// Waits for the actuator message answering `state_time_us` (any, before lock), until
    /// `timer`. `None`: the timer ran out.
    async fn answer(
        &mut self,
        buf: &mut [u8],
        locked: bool,
        state_time_us: u64,
        timer: &mut std::pin::Pin<Box<tokio::time::Sleep>>,
    ) -> Option<HilActuators> {
        // Let the autopilot (the other task on this thread) read the state and answer before
        // the first receive: then the answer is usually there already, and the receive that
        // would find nothing and the readiness wait after it are saved (two of the round
        // trip's eight system calls).
        tokio::task::yield_now().await;
        loop {
            tokio::select! {
                r = crate::link::recv_from(&self.socket, buf) => {
                    let n = match r {
                        // Only the autopilot may command the plant.
                        Ok((n, from)) if from == self.to => n,
                        Ok((_, from)) => { debug!(%from, "plant: a datagram not from the autopilot, ignored"); continue }
                        Err(e) => { warn!(error = %e, "plant: HIL receive failed"); continue }
                    };
                    for (_, msg) in parse_datagram(&buf[..n]) {
                        // Before lock any answer starts the lockstep; after, only the answer
                        // to this state counts (late duplicates are dropped).
                        if let MavMessage::HIL_ACTUATOR_CONTROLS(a) = msg
                            && (!locked || a.time_usec == state_time_us)
                        {
                            return Some(decode_actuators(&a));
                        }
                    }
                }
                () = timer.as_mut() => return None,
            }
        }
    }
}

/// Runs the plant behind its bound HIL `socket` until `duration_s` or `shutdown`. `on_step`
/// sees every state (for logs).
pub async fn serve(
    mut plant: Plant,
    socket: UdpSocket,
    cfg: HilConfig,
    shutdown: watch::Receiver<bool>,
    mut on_step: impl FnMut(&State),
) -> Result<HilSummary, HilError> {
    let mut tx = Sender {
        socket,
        to: cfg.autopilot,
        seq: 0,
    };
    let dt_us = cfg.step_us()?;
    let end_us = cfg.duration_s.map(|d| (d * 1e6) as u64);
    let mut state = plant.state();
    let mut locked = cfg.lockstep_from_start;
    let mut steps = 0u64;
    let wall_start = std::time::Instant::now();
    let mut pacer = Pacer::new(cfg.speedup);
    let mut buf = vec![0u8; 2048];
    let resend = Duration::from_millis(200);
    let free_period = Duration::from_micros(dt_us);
    // One timer, reset for each exchange (no new timer per step); shutdown is seen at the top
    // of the loop, at the latest one resend period later.
    let mut timer = Box::pin(tokio::time::sleep(Duration::ZERO));
    let mut sensors = SensorLink::new(plant.vehicle(), &cfg.home, cfg.rate_hz);
    // Each state's datagram: the raw sensors, then the state (the lockstep's key), sent again
    // as it is when the answer is late.
    let mut msgs = state_messages(&mut sensors, &state, &cfg.home);
    loop {
        if *shutdown.borrow() || end_us.is_some_and(|e| state.time_us >= e) {
            break;
        }
        tx.send_all(&msgs).await;
        timer
            .as_mut()
            .reset(Instant::now() + if locked { resend } else { free_period });
        let cmd = match tx.answer(&mut buf, locked, state.time_us, &mut timer).await {
            Some(a) => {
                locked = true;
                actuator_command(&a, plant.vehicle())
            }
            // Lost datagram or slow autopilot: send the state again.
            None if locked => continue,
            // Free-running: step with nothing commanded.
            None => ActuatorCommand::rotors([0.0; 4]),
        };
        let before = state;
        state = plant.step(&cmd, dt_us);
        msgs = state_messages(&mut sensors, &state, &cfg.home);
        steps += 1;
        on_step(&state);
        for n in notices(&before, &state, plant.vehicle()) {
            tx.send(&encode_notice(&n)).await;
        }
        pacer.after_step(state.time_us).await;
    }
    Ok(HilSummary {
        final_state: state,
        steps,
        wall_s: wall_start.elapsed().as_secs_f64(),
    })
}

/// The datagram for one state: `HIL_SENSOR`, `HIL_GPS` when a fix arrives, then
/// `HIL_STATE_QUATERNION`.
pub fn state_messages(sensors: &mut SensorLink, state: &State, home: &Geo) -> Vec<MavMessage> {
    let mut msgs = sensors.messages(state);
    msgs.push(MavMessage::HIL_STATE_QUATERNION(encode_state(&hil_state(
        state, home,
    ))));
    msgs
}

/// Binds the plant's HIL socket.
pub async fn bind(addr: SocketAddr) -> Result<UdpSocket, HilError> {
    UdpSocket::bind(addr)
        .await
        .map_err(|source| HilError::Io { addr, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::hil::decode_state;

    /// After a hold (sim time still while 30 s of wall time pass) the pacer goes on at its
    /// speed-up from the moment the hold ends: the first step after it waits a whole period,
    /// where it used to be due 30 s in the past (a burst of 300 simulated seconds at 10x). A
    /// late wake-up under the limit is made up.
    #[test]
    fn the_pacer_re_anchors_after_a_hold_and_makes_up_a_small_lag() {
        let mut p = Pacer::new(Speedup::Factor(10.0));
        let t0 = Instant::now();
        let period = Duration::from_micros(400);
        assert_eq!(p.due(0, t0), None, "the first step sets the origin");
        assert_eq!(p.due(4_000, t0), Some(t0 + period));
        // Held: the next step comes 30 s of wall time later.
        let after_hold = t0 + Duration::from_secs(30);
        assert_eq!(
            p.due(8_000, after_hold),
            None,
            "late: the present is the new origin"
        );
        assert_eq!(
            p.due(12_000, after_hold),
            Some(after_hold + period),
            "a whole period"
        );
        // Woken 5 ms late: that is made up, not a new origin.
        let late = after_hold + period + Duration::from_millis(5);
        assert_eq!(p.due(16_000, late), None);
        assert_eq!(p.due(20_000, late), None, "still catching up");
        let caught_up = after_hold + 3 * period;
        assert_eq!(p.due(20_000, caught_up - period), Some(caught_up));
        // At the maximal speed-up nothing waits.
        assert_eq!(Pacer::new(Speedup::Max).due(4_000, t0), None);
    }

    #[test]
    fn undriven_rotors_run_at_the_minimum_and_servos_pass_through() {
        let v = Vehicle::paper();
        let mut servos = [None; 16];
        servos[8] = Some(1900);
        let a = HilActuators {
            time_us: 0,
            rotor_fraction: [Some(0.5), Some(1.0), Some(0.0), None],
            servo_pwm_us: servos,
        };
        let cmd = actuator_command(&a, &v);
        assert_eq!(
            cmd.rotor_speed_radps,
            [
                0.5 * v.rotors.speed_max_radps,
                v.rotors.speed_max_radps,
                0.0,
                v.rotors.speed_min_radps
            ]
        );
        assert_eq!(cmd.servo_pwm_us[8], Some(1900));
        assert_eq!(cmd.servo_pwm_us[9], None);
    }

    #[test]
    fn resting_state_on_the_wire() {
        let mut plant = Plant::new(Vehicle::paper());
        let s = plant.step(&ActuatorCommand::rotors([0.0; 4]), 1000);
        let m = encode_state(&hil_state(&s, &mission::geo::DEFAULT_HOME));
        assert_eq!(m.time_usec, 1000);
        assert_eq!(m.alt, 488_000);
        assert_eq!(m.zacc, -1000, "1 g up on the ground");
        let v = decode_state(&m, &mission::geo::DEFAULT_HOME);
        assert!(v.pos_ned_m.norm() < 0.01);
    }

    #[test]
    fn a_release_and_a_crash_are_notices() {
        let v = Vehicle::paper();
        let mut plant = Plant::new(v.clone());
        let before = plant.state();
        let mut cmd = ActuatorCommand::rotors([0.0; 4]);
        cmd.servo_pwm_us[8] = Some(1900);
        let after = plant.step(&cmd, 1000);
        let n = notices(&before, &after, &v);
        assert_eq!(
            n,
            vec![PlantNotice::Released {
                station: v.stations[0].name.clone(),
                servo_output: Some(9)
            }]
        );
        assert!(notices(&after, &after, &v).is_empty(), "news once");
    }
}
