//! The soak benchmark: two hours of sim time (`VTOL_SOAK_S`, default 7200) of a `vtol-sitl run
//! --speedup max` with a ground station attached, flying `mission/plans/paper-staggered.plan`
//! again and again (`vtol-sitl fly`, a fresh pack before each flight by SIM_BAT_CHARGE = 1;
//! the payloads, once released, stay released: later flights' releases are "already
//! released").
//! Prints the SITL's resident memory after the first flight and at the end, and checks every
//! flight's tlog is whole: it decodes end to end and its positions span the flight.
//!
//! `cargo bench --bench soak` (about a minute per sim hour on one core at ~190x).

use std::net::UdpSocket;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "../tests/it/common/mod.rs"]
mod common;

use common::Proc;
use mavlink::dialects::common::*;
use vtol_sitl::link::frame::{frame, parse_datagram};

const INSTANCE: u16 = 97;

fn rss_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

/// A fresh pack: SIM_BAT_CHARGE = 1 through the API port, until echoed.
fn recharge(sock: &UdpSocket) {
    let set = MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 1.0,
        target_system: 1,
        target_component: 1,
        param_id: "SIM_BAT_CHARGE".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    });
    let mut buf = [0u8; 2048];
    for _ in 0..20 {
        let _ = sock.send_to(&frame(254, 190, 0, &set), ("127.0.0.1", 14580 + INSTANCE));
        let end = Instant::now() + Duration::from_millis(500);
        while Instant::now() < end {
            let Ok(n) = sock.recv(&mut buf) else { continue };
            if parse_datagram(&buf[..n]).iter().any(|(_, m)| {
                matches!(m, MavMessage::PARAM_VALUE(v)
                    if vtol_sitl::link::frame::text_of(&v.param_id) == "SIM_BAT_CHARGE")
            }) {
                return;
            }
        }
    }
    panic!("SIM_BAT_CHARGE not echoed");
}

/// The tlog decodes whole (8-byte time, then a datagram of whole frames); the span of its
/// GLOBAL_POSITION_INT times, s, the last of them (vehicle time, s), and the number of frames.
fn tlog_span(path: &Path) -> (f64, f64, usize) {
    let bytes = std::fs::read(path).expect("tlog");
    let mut i = 0;
    let mut frames = 0;
    let (mut first, mut last) = (None, 0u32);
    while i < bytes.len() {
        assert!(i + 8 + 12 <= bytes.len(), "tlog cut at byte {i}");
        let start = i + 8;
        let len = match bytes[start] {
            0xFD => {
                12 + usize::from(bytes[start + 1]) + if bytes[start + 2] & 1 != 0 { 13 } else { 0 }
            }
            0xFE => 8 + usize::from(bytes[start + 1]),
            b => panic!("tlog: not a frame at byte {start} ({b:#x})"),
        };
        let found = parse_datagram(&bytes[start..start + len]);
        assert_eq!(found.len(), 1, "tlog: a bad frame at byte {start}");
        if let MavMessage::GLOBAL_POSITION_INT(p) = &found[0].1 {
            first.get_or_insert(p.time_boot_ms);
            last = p.time_boot_ms;
        }
        frames += 1;
        i = start + len;
    }
    let span = f64::from(last - first.unwrap_or(last)) * 1e-3;
    (span, f64::from(last) * 1e-3, frames)
}

fn main() {
    let soak_s: f64 = std::env::var("VTOL_SOAK_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(7200.0);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = env!("CARGO_BIN_EXE_vtol-sitl");
    let sitl = Proc(
        Command::new(exe)
            .args([
                "run",
                "--instance",
                &INSTANCE.to_string(),
                "--speedup",
                "max",
            ])
            // Vehicle time also runs between flights (fast, at max): room for it.
            .args(["--duration", &format!("{}", soak_s * 4.0 + 600.0)])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("vtol-sitl run"),
    );
    let pid = sitl.0.id();
    let api = UdpSocket::bind("127.0.0.1:0").expect("bind");
    api.set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let out = std::env::temp_dir().join(format!("vtol-sitl-soak-{}", std::process::id()));
    let t0 = Instant::now();
    // sim_s: the vehicle's clock (flights and the gaps between them); flown_s: flights only.
    let (mut sim_s, mut flown_s, mut flights, mut rss_first, mut frames) = (0.0, 0.0, 0, 0, 0);
    while sim_s < soak_s {
        recharge(&api);
        let dir = out.join(format!("flight-{flights}"));
        let o = Command::new(exe)
            .args([
                "fly",
                "mission/plans/paper-staggered.plan",
                "--quiet",
                "--wait",
                "30",
            ])
            .arg("--connect")
            .arg(format!("udpin:127.0.0.1:{}", 14550 + INSTANCE))
            .arg("--out")
            .arg(&dir)
            .current_dir(root)
            .output()
            .expect("vtol-sitl fly");
        assert!(
            o.status.success(),
            "flight {flights}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("summary.json")).expect("summary"),
        )
        .expect("json");
        let flight_s = s["sim_time_s"].as_f64().expect("sim time");
        let (span, last_s, n) = tlog_span(&dir.join("flight.tlog"));
        assert!(
            span > flight_s - 5.0,
            "flight {flights}: tlog spans {span:.0} s of {flight_s:.0} s"
        );
        frames += n;
        sim_s = last_s;
        flown_s += flight_s;
        flights += 1;
        if flights == 1 {
            rss_first = rss_kb(pid);
        }
        std::fs::remove_dir_all(&dir).ok();
    }
    let rss_end = rss_kb(pid);
    println!(
        "soak: {sim_s:.0} s of vehicle time ({flights} flights, {flown_s:.0} s flown) in {:.0} s \
         wall; {frames} tlog frames, all whole; SITL RSS {rss_first} kB after the first flight, \
         {rss_end} kB at the end",
        t0.elapsed().as_secs_f64()
    );
    std::fs::remove_dir_all(&out).ok();
}
