//! `cargo bench --bench fleet`: N vehicles at once (N = 1, 10, 50), each flying
//! mission/plans/hop.waypoints through its own spawned SITL on free ports (`vtol-sitl fleet`);
//! prints the aggregate simulated seconds per wall second for each N.

use std::process::Command;

fn main() {
    let exe = env!("CARGO_BIN_EXE_vtol-sitl");
    let hop = concat!(env!("CARGO_MANIFEST_DIR"), "/mission/plans/hop.waypoints");
    let out = std::env::temp_dir().join(format!("vtol-bench-fleet-{}", std::process::id()));
    for n in [1usize, 10, 50] {
        let o = Command::new(exe)
            .arg("fleet")
            .args(std::iter::repeat_n(hop, n))
            .args(["--jobs", &n.to_string(), "--out"])
            .arg(out.join(n.to_string()))
            .output()
            .expect("vtol-sitl fleet");
        let text = String::from_utf8_lossy(&o.stdout);
        let last = text.lines().last().unwrap_or_default().to_string();
        println!("fleet of {n:>2}: {last}");
        assert!(o.status.success(), "{text}");
    }
    let _ = std::fs::remove_dir_all(&out);
}
