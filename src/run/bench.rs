//! `run --bench`: the bench mission flown several times over the UDP lockstep.

use mission::geo::Geo;
use mission::items::RawItem;

use crate::plant_link::Speedup;

use super::{RunError, RunOptions, RunSummary, run};

/// The mission `run --bench` flies: take off to 20 m, a waypoint 30 m north, release right,
/// 10 s, release left, land.
#[must_use]
pub fn bench_mission(home: &Geo) -> Vec<RawItem> {
    let north = home.offset(&nalgebra::Vector3::new(30.0, 0.0, 0.0));
    let (lat, lon, _) = north.to_int();
    let item =
        |seq: u16, command: u16, frame: u8, params: [f32; 4], x: i32, y: i32, z: f32| RawItem {
            seq,
            frame,
            command,
            current: 0,
            autocontinue: 1,
            params,
            x,
            y,
            z,
        };
    vec![
        item(0, 22, 3, [0.0; 4], 0, 0, 20.0),
        item(1, 16, 3, [2.0, 0.0, 0.0, 0.0], lat, lon, 20.0),
        item(2, 183, 2, [9.0, 1900.0, 0.0, 0.0], 0, 0, 0.0),
        item(3, 93, 2, [10.0, 0.0, 0.0, 0.0], 0, 0, 0.0),
        item(4, 183, 2, [10.0, 1900.0, 0.0, 0.0], 0, 0, 0.0),
        item(5, 21, 3, [0.0; 4], 0, 0, 0.0),
    ]
}

/// What `run --bench` measured: several flights of the bench mission over the UDP lockstep
/// (this machine's timing varies run to run), each one and the median.
#[derive(Clone, Debug, PartialEq)]
pub struct RunBench {
    pub hil_rate_hz: u32,
    pub speedup: Speedup,
    pub runs: Vec<RunSummary>,
}

impl RunBench {
    /// Simulated seconds per wall second, median of the runs.
    #[must_use]
    pub fn median_rate(&self) -> f64 {
        let mut r: Vec<f64> = self.runs.iter().map(|s| s.sim_s / s.wall_s).collect();
        r.sort_by(f64::total_cmp);
        r.get(r.len() / 2).copied().unwrap_or(0.0)
    }
}

impl std::fmt::Display for RunBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, s) in self.runs.iter().enumerate() {
            writeln!(
                f,
                "bench {}: {:.1} s of flight (two releases, landed: {}) in {:.3} s wall: {:.0} simulated s per wall s",
                i + 1,
                s.sim_s,
                s.final_state.on_ground && s.final_state.attached.is_empty(),
                s.wall_s,
                s.sim_s / s.wall_s
            )?;
        }
        writeln!(
            f,
            "bench: UDP lockstep at {} Hz HIL, default telemetry streams on, speed-up {}: median {:.0} simulated seconds per wall second",
            self.hil_rate_hz,
            self.speedup,
            self.median_rate()
        )
    }
}

/// Flies the bench mission `runs` times, each on a fresh current-thread runtime.
pub fn bench(opts: &RunOptions, runs: usize) -> Result<RunBench, RunError> {
    let opts = RunOptions {
        bench: true,
        ..opts.clone()
    };
    let mut out = Vec::new();
    for _ in 0..runs.max(1) {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(RunError::Runtime)?;
        out.push(rt.block_on(run(opts.clone()))?);
    }
    Ok(RunBench {
        hil_rate_hz: opts.hil_rate_hz,
        speedup: opts.speedup,
        runs: out,
    })
}
