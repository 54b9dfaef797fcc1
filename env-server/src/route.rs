//! `--route-only`: the process is a Zenoh router and nothing else (no endpoints, no batches), the hub that
//! servers on workers and clients connect to (docs/protocol.md, "Several servers behind a router").

use std::future::Future;

/// Runs a Zenoh session opened with `config` (a router's) until `shutdown` resolves; then closes it.
/// Fails at once if the session cannot open (e.g. the listen port is taken).
pub async fn route(config: zenoh::Config, shutdown: impl Future<Output = ()>) -> Result<(), String> {
    let session = zenoh::open(config)
        .await
        .map_err(|e| format!("cannot open the Zenoh router session: {e}"))?;
    tracing::info!(zid = %session.zid(), "routing");
    shutdown.await;
    tracing::info!("shutting down");
    session
        .close()
        .await
        .map_err(|e| format!("closing the Zenoh session: {e}"))
}
