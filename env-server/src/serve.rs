//! The Zenoh side: one callback queryable per endpoint, each request handed to tokio's blocking pool
//! (never run on Zenoh's own threads), replies sent with the blocking `reply(..).wait()`, and a periodic sweep
//! of idle batches. Stops when `shutdown` resolves.

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use zenoh::Wait;

use crate::handler::Handler;
use crate::keys::Endpoint;
use crate::messages::{ErrorCode, ErrorReply};

/// Serves `handler` on a Zenoh session opened with `config` until `shutdown` resolves; then closes
/// every batch and the session. Fails (before serving anything) if the session cannot open.
pub async fn serve(
    handler: Arc<Handler>,
    config: zenoh::Config,
    reap_period: Duration,
    shutdown: impl Future<Output = ()>,
) -> Result<(), String> {
    let session = zenoh::open(config)
        .await
        .map_err(|e| format!("cannot open the Zenoh session: {e}"))?;
    let runtime = tokio::runtime::Handle::current();
    let mut queryables = Vec::new();
    for endpoint in Endpoint::ALL {
        let key = endpoint.key(handler.name());
        let h = handler.clone();
        let rt = runtime.clone();
        // The callback only hands the query to tokio's blocking pool (one thread hop), so a large
        // batch never runs on Zenoh's threads and batches of different clients run in parallel.
        let q = session
            .declare_queryable(key.clone())
            .complete(true)
            .callback(move |query| {
                let h = h.clone();
                rt.spawn_blocking(move || answer(&h, endpoint, query));
            })
            .await
            .map_err(|e| format!("cannot declare the queryable {key}: {e}"))?;
        tracing::info!(%key, "serving");
        queryables.push(q);
    }
    let reaper = {
        let h = handler.clone();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(reap_period);
            loop {
                tick.tick().await;
                let h = h.clone();
                let _ = tokio::task::spawn_blocking(move || h.reap_idle()).await;
            }
        })
    };
    shutdown.await;
    tracing::info!("shutting down");
    reaper.abort();
    for q in queryables {
        if let Err(e) = q.undeclare().await {
            tracing::warn!("undeclaring a queryable: {e}");
        }
    }
    handler.close_all();
    session
        .close()
        .await
        .map_err(|e| format!("closing the Zenoh session: {e}"))?;
    Ok(())
}

/// Handles one query and sends its reply (or error reply); failures to send are logged, not fatal.
fn answer(handler: &Handler, endpoint: Endpoint, query: zenoh::query::Query) {
    let payload = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let result = handler.handle(endpoint, &payload);
    let sent = match result {
        Ok(bytes) => query.reply(query.key_expr().clone(), bytes).wait(),
        Err(e) => {
            if e.code == ErrorCode::Internal {
                tracing::error!(endpoint = endpoint.name(), "{}", e.message);
            } else {
                tracing::debug!(endpoint = endpoint.name(), code = ?e.code, "{}", e.message);
            }
            let body = serde_json::to_vec(&e).unwrap_or_else(|_| fallback_error());
            query.reply_err(body).wait()
        }
    };
    if let Err(e) = sent {
        tracing::warn!(endpoint = endpoint.name(), "sending a reply failed: {e}");
    }
}

fn fallback_error() -> Vec<u8> {
    let e = ErrorReply {
        code: ErrorCode::Internal,
        message: "error reply could not be serialized".into(),
    };
    format!(r#"{{"code":"internal","message":"{}"}}"#, e.message).into_bytes()
}
