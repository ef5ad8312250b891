//! `serve`: the playground, a web page and a JSON API in the browser (see `server`).

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use crate::inputs::agentfile;
use crate::server::{self, agents::Agents};
use crate::{CmdResult, Failure, backend};

/// Flags of `serve`.
#[derive(Args, Debug)]
pub struct ServeArgs {
    /// The address to listen on (`0.0.0.0`: every interface, reachable from other machines).
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    pub bind: IpAddr,
    /// The port to listen on (0: any free port; the address is printed on stdout).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// An agent to serve (repeatable; default: every shipped agent).
    #[arg(long = "agent", long_help = format!(
        "{} (repeatable; default: every shipped agent)",
        agentfile::agent_help()
    ))]
    pub agents: Vec<PathBuf>,
    /// The longest one query may take, in seconds (then 503; a world's exact optimum of a spec
    /// is cached, so a second try is faster).
    #[arg(long, default_value_t = 30)]
    pub timeout: u64,
}

/// Runs `serve`: binds the address first (a port in use is exit 2), loads the agents, serves
/// until Ctrl-C.
pub fn run(a: ServeArgs) -> CmdResult {
    if a.timeout == 0 {
        return Err(Failure::input("error: --timeout must be at least 1 second"));
    }
    let listener = server::bind(SocketAddr::new(a.bind, a.port))?;
    let (device, _) = backend::device().map_err(Failure::other)?;
    let agents = Agents::load(&a.agents, &device)?;
    server::run(listener, agents, Duration::from_secs(a.timeout))
}
