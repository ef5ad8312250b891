//! The playground (`experiments serve`): a web server, axum on tokio, serving one page and a
//! JSON API from the binary itself; type a spec, see the agent's policy beside the optimal one,
//! with the exact numbers of `query --json`.

pub mod agents;
pub mod api;
pub mod page;
pub mod view;

use std::net::TcpListener;
use std::time::Duration;

use crate::{CmdResult, Failure};

/// Binds `addr`; a port in use (or any other refusal) is bad input naming the address.
pub fn bind(addr: std::net::SocketAddr) -> Result<TcpListener, Failure> {
    let refused = |e: std::io::Error| {
        Failure::input(format!(
            "error: cannot listen on {addr} (port {}): {e}; pick another with --port (0: any \
             free port)",
            addr.port()
        ))
    };
    let listener = TcpListener::bind(addr).map_err(refused)?;
    listener.set_nonblocking(true).map_err(refused)?;
    Ok(listener)
}

/// An I/O error of the server as a failure saying `what` failed.
fn io(what: &'static str) -> impl Fn(std::io::Error) -> Failure {
    move |e| Failure::other(format!("{what}: {e}"))
}

/// Serves `agents` on `listener` (each query within `limit`) until Ctrl-C, after printing
/// `listening on http://ADDRESS` on stdout.
pub fn run(listener: TcpListener, agents: agents::Agents, limit: Duration) -> CmdResult {
    let addr = listener.local_addr().map_err(io("the bound address"))?;
    let app = api::router(agents, limit);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(io("cannot start the server's runtime"))?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener).map_err(io("the socket"))?;
        println!("listening on http://{addr}");
        let shutdown = async {
            // Without a Ctrl-C handler the server runs until it is killed.
            if tokio::signal::ctrl_c().await.is_err() {
                std::future::pending::<()>().await;
            }
        };
        axum::serve(listener, app)
            .with_graceful_shutdown(shutdown)
            .await
            .map_err(io("the server stopped"))
    })?;
    eprintln!("stopped (Ctrl-C)");
    Ok(())
}
