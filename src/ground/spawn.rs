//! `fly --spawn`: a `vtol-sitl run` of this same binary for one flight, stopped when the flight
//! is over however it ends.
//!
//! The tool binds its own ground socket first (a free port) and starts the SITL with
//! `--ports auto --ground-peer` that socket: every port of the SITL is a free one too, so any
//! number of flights can run at once. The SITL holds its clock on the ground (`--hold`), so
//! the flight does not depend on how long the set-up took. If the SITL cannot start (a bad
//! vehicle file), its own error is the flight's.

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::FlyError;

/// What to start.
#[derive(Clone, Debug, PartialEq)]
pub struct SpawnOptions {
    /// `--speedup` as the user wrote it (a factor or max).
    pub speedup: String,
    /// Sim seconds the SITL runs at most.
    pub duration_s: f64,
    pub vehicle: Option<PathBuf>,
    pub controller: Option<String>,
    /// The MAVLink 2 signing key the SITL is started with.
    pub signing_key: Option<[u8; 32]>,
    /// More `run` arguments (`--home`, `--hil-rate`).
    pub extra_args: Vec<String>,
}

/// The running SITL; dropping it stops it.
pub struct SpawnedSitl {
    child: Child,
    /// The tool's ground socket, where the SITL sends.
    pub socket: Arc<UdpSocket>,
    /// The SITL's ports line (JSON), as it printed it.
    pub ports: String,
    stderr: Arc<Mutex<Vec<String>>>,
}

impl SpawnedSitl {
    /// Binds a ground socket and starts `vtol-sitl run` sending to it; waits (up to `wait_s`
    /// wall seconds) for the SITL's ports line.
    pub fn start(o: &SpawnOptions, wait_s: f64) -> Result<SpawnedSitl, FlyError> {
        let socket = super::listen(std::net::SocketAddr::from(([127, 0, 0, 1], 0)))?;
        let at = socket
            .local_addr()
            .map_err(FlyError::io("the ground socket"))?;
        let exe = std::env::current_exe().map_err(FlyError::io("starting vtol-sitl run"))?;
        let mut cmd = Command::new(exe);
        cmd.args([
            "run",
            "--ports",
            "auto",
            "--ground-peer",
            &at.to_string(),
            "--hold",
        ])
        .args([
            "--speedup",
            &o.speedup,
            "--duration",
            &format!("{}", o.duration_s),
        ]);
        if let Some(v) = &o.vehicle {
            cmd.arg("--vehicle").arg(v);
        }
        if let Some(c) = &o.controller {
            cmd.args(["--controller", c]);
        }
        if let Some(k) = &o.signing_key {
            let hex: String = k.iter().map(|b| format!("{b:02x}")).collect();
            cmd.args(["--signing-key", &hex]);
        }
        cmd.args(&o.extra_args);
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(FlyError::io("starting vtol-sitl run"))?;
        let stderr = Arc::new(Mutex::new(Vec::new()));
        if let Some(e) = child.stderr.take() {
            let lines = Arc::clone(&stderr);
            std::thread::spawn(move || {
                for l in BufReader::new(e).lines().map_while(Result::ok) {
                    if let Ok(mut v) = lines.lock() {
                        v.push(l);
                        let n = v.len();
                        if n > 50 {
                            v.drain(..n - 50);
                        }
                    }
                }
            });
        }
        let (tx, rx) = std::sync::mpsc::channel();
        if let Some(out) = child.stdout.take() {
            std::thread::spawn(move || {
                let mut r = BufReader::new(out);
                let mut line = String::new();
                let _ = tx.send(r.read_line(&mut line).map(|_| line));
                // Keep reading so the SITL never blocks on a full pipe.
                let mut sink = String::new();
                while r.read_line(&mut sink).is_ok_and(|n| n > 0) {
                    sink.clear();
                }
            });
        }
        let ports = rx
            .recv_timeout(Duration::from_secs_f64(wait_s.max(1.0)))
            .ok()
            .and_then(Result::ok)
            .filter(|l| !l.trim().is_empty());
        let mut sitl = SpawnedSitl {
            child,
            socket: Arc::new(socket),
            ports: ports.clone().unwrap_or_default().trim().to_string(),
            stderr,
        };
        if ports.is_none() {
            // Give its stderr a moment to arrive.
            wait_exit(&mut sitl.child, 2000);
            let why = sitl
                .failure()
                .unwrap_or_else(|| format!("no ports line within {wait_s} s"));
            return Err(FlyError::Flight(format!(
                "vtol-sitl run did not start: {why}"
            )));
        }
        Ok(sitl)
    }

    /// A flight's error, with the SITL's own words if it has stopped (the likely reason).
    pub fn explain(&mut self, e: &FlyError) -> String {
        match self.failure() {
            Some(f) => format!("{e} (vtol-sitl run stopped: {f})"),
            None => e.to_string(),
        }
    }

    /// If the SITL has stopped: its own last words (its error line), else its exit status.
    pub fn failure(&mut self) -> Option<String> {
        let status = self.child.try_wait().ok().flatten()?;
        let said = self.stderr.lock().ok().and_then(|v| {
            v.iter()
                .rev()
                .find(|l| l.starts_with("Error") || l.contains("error"))
                .or_else(|| v.last())
                .cloned()
        });
        Some(said.unwrap_or_else(|| format!("it exited ({status})")))
    }
}

/// Waits up to `ms` for `child` to exit (then a moment more for its stderr to be read).
fn wait_exit(child: &mut Child, ms: u64) {
    for _ in 0..ms / 20 {
        if let Ok(Some(_)) = child.try_wait() {
            std::thread::sleep(Duration::from_millis(50));
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

impl Drop for SpawnedSitl {
    fn drop(&mut self) {
        if let Ok(Some(_)) = self.child.try_wait() {
            return;
        }
        if let Err(e) = self.child.kill() {
            tracing::warn!(error = %e, "stopping the spawned SITL");
        }
        if let Err(e) = self.child.wait() {
            tracing::warn!(error = %e, "waiting for the spawned SITL");
        }
    }
}
