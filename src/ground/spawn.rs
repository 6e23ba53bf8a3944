//! `fly --spawn`: a `vtol-sitl run` of this same binary on a free instance, for one flight,
//! stopped when the flight is over however it ends.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

use super::{FlyError, free_instance};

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
}

/// The running SITL; dropping it stops it.
pub struct SpawnedSitl {
    child: Child,
    pub instance: u16,
    /// Where its ground endpoint sends (udpin here).
    pub ground: SocketAddr,
}

impl SpawnedSitl {
    /// Starts `vtol-sitl run` on the first free instance.
    pub fn start(o: &SpawnOptions) -> Result<SpawnedSitl, FlyError> {
        let n = free_instance().ok_or_else(|| {
            FlyError::Flight("no free instance (ports 14550+N ... all taken)".into())
        })?;
        let exe = std::env::current_exe().map_err(FlyError::io("starting vtol-sitl run"))?;
        let mut cmd = Command::new(exe);
        cmd.args(["run", "--instance", &n.to_string(), "--speedup", &o.speedup])
            .args(["--duration", &format!("{}", o.duration_s)]);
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
        let child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(FlyError::io("starting vtol-sitl run"))?;
        Ok(SpawnedSitl {
            child,
            instance: n,
            ground: SocketAddr::from(([127, 0, 0, 1], 14550 + n)),
        })
    }
}

impl Drop for SpawnedSitl {
    fn drop(&mut self) {
        if let Err(e) = self.child.kill() {
            tracing::warn!(error = %e, "stopping the spawned SITL");
        }
        if let Err(e) = self.child.wait() {
            tracing::warn!(error = %e, "waiting for the spawned SITL");
        }
    }
}
