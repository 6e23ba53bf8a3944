//! Where the autopilot's sockets are ([`LinkConfig`]), binding them, and the two ground
//! endpoints made from them.

use std::net::SocketAddr;

use tokio::net::UdpSocket;

use super::endpoint::Endpoint;
use super::hil::AUTOPILOT_HIL_PORT_BASE;
use super::signing::Signing;

/// Base port of the ground endpoint's own socket and of its default peer (QGC, MAVProxy).
pub const GCS_LOCAL_BASE: u16 = 18570;
pub const GCS_PEER_BASE: u16 = 14550;
/// Base port of the API endpoint's own socket and of its default peer (MAVSDK).
pub const API_LOCAL_BASE: u16 = 14580;
pub const API_PEER_BASE: u16 = 14540;

/// Where the autopilot's sockets are.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LinkConfig {
    pub hil_bind: SocketAddr,
    pub gcs_bind: SocketAddr,
    /// Where the ground endpoint sends first (`None`: only to whoever writes to it).
    pub gcs_peer: Option<SocketAddr>,
    pub api_bind: SocketAddr,
    pub api_peer: Option<SocketAddr>,
    /// Report MAV_TYPE_VTOL_FIXEDROTOR instead of MAV_TYPE_QUADROTOR.
    pub vtol_type: bool,
    /// The plant's HIL address, if known (`run`); `None`: the first sender of a HIL state.
    pub plant: Option<SocketAddr>,
    /// MAVLink 2 signing key of the ground links (`None`: signing off).
    pub signing_key: Option<[u8; 32]>,
    /// The ground hold ([`super::hold`]): sim time waits while the vehicle is disarmed on the
    /// ground. Off here; the CLI turns it on.
    pub hold_on_ground: bool,
}

impl LinkConfig {
    /// The standard ports shifted by `instance`.
    #[must_use]
    pub fn for_instance(instance: u16) -> LinkConfig {
        let lo = |p: u16| SocketAddr::from(([127, 0, 0, 1], p + instance));
        let any = |p: u16| SocketAddr::from(([0, 0, 0, 0], p + instance));
        LinkConfig {
            hil_bind: lo(AUTOPILOT_HIL_PORT_BASE),
            gcs_bind: any(GCS_LOCAL_BASE),
            // Every instance's ground link to 14550, as PX4's multi-vehicle SITL: one QGC (or
            // one `udpin:0.0.0.0:14550`) sees the fleet, told apart by MAV_SYS_ID. The API
            // link stays one per instance (14540 + N), as MAVSDK expects.
            gcs_peer: Some(SocketAddr::from(([127, 0, 0, 1], GCS_PEER_BASE))),
            api_bind: any(API_LOCAL_BASE),
            api_peer: Some(lo(API_PEER_BASE)),
            vtol_type: false,
            plant: None,
            signing_key: None,
            hold_on_ground: false,
        }
    }

    /// The same sockets, the ground endpoints sending first to `gcs_peer` / `api_peer` where
    /// given instead of the standard peers.
    #[must_use]
    pub fn with_peers(self, gcs_peer: Option<SocketAddr>, api_peer: Option<SocketAddr>) -> Self {
        LinkConfig {
            gcs_peer: gcs_peer.or(self.gcs_peer),
            api_peer: api_peer.or(self.api_peer),
            ..self
        }
    }

    /// Every socket on a free port (port 0), sending first to `gcs_peer` / `api_peer` if
    /// given: `--ports auto`, for any number of vehicles on one machine.
    #[must_use]
    pub fn auto(gcs_peer: Option<SocketAddr>, api_peer: Option<SocketAddr>) -> LinkConfig {
        let lo = SocketAddr::from(([127, 0, 0, 1], 0));
        let any = SocketAddr::from(([0, 0, 0, 0], 0));
        LinkConfig {
            hil_bind: lo,
            gcs_bind: any,
            gcs_peer,
            api_bind: any,
            api_peer,
            ..LinkConfig::for_instance(0)
        }
    }
}

/// Why the task could not start.
#[derive(Debug, thiserror::Error)]
#[error("autopilot socket {addr}: {source}")]
pub struct LinkError {
    pub addr: SocketAddr,
    #[source]
    pub source: std::io::Error,
}

/// The autopilot's bound sockets: HIL, ground (GCS) and API.
pub struct LinkSockets {
    pub hil: UdpSocket,
    pub gcs: UdpSocket,
    pub api: UdpSocket,
}

impl LinkSockets {
    /// Binds the sockets `cfg` names.
    pub async fn bind(cfg: &LinkConfig) -> Result<LinkSockets, LinkError> {
        async fn one(addr: SocketAddr) -> Result<UdpSocket, LinkError> {
            UdpSocket::bind(addr)
                .await
                .map_err(|source| LinkError { addr, source })
        }
        Ok(LinkSockets {
            hil: one(cfg.hil_bind).await?,
            gcs: one(cfg.gcs_bind).await?,
            api: one(cfg.api_bind).await?,
        })
    }
}

/// The ground (GCS) and API endpoints on their bound sockets, signing with `signing`, as
/// system `sysid`.
pub(super) fn endpoints(
    gcs_socket: UdpSocket,
    api_socket: UdpSocket,
    cfg: &LinkConfig,
    signing: &Signing,
    sysid: u8,
) -> Result<[Endpoint; 2], LinkError> {
    let local = |s: &UdpSocket, fallback| s.local_addr().unwrap_or(fallback);
    let gcs_addr = local(&gcs_socket, cfg.gcs_bind);
    let api_addr = local(&api_socket, cfg.api_bind);
    let err = |addr| move |source| LinkError { addr, source };
    let mut gcs = Endpoint::new("gcs", gcs_socket, cfg.gcs_peer).map_err(err(gcs_addr))?;
    let mut api = Endpoint::new("api", api_socket, cfg.api_peer).map_err(err(api_addr))?;
    for e in [&mut gcs, &mut api] {
        e.set_signer(signing.signer());
        e.set_sysid(sysid);
    }
    Ok([gcs, api])
}
