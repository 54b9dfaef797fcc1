//! The Zenoh side: one queryable per endpoint, each request handled on tokio's blocking pool (never
//! on Zenoh's own threads), replies sent with the blocking `reply(..).wait()`, and a periodic sweep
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
    let mut tasks = Vec::new();
    for endpoint in Endpoint::ALL {
        let key = endpoint.key(handler.name());
        let q = session
            .declare_queryable(key.clone())
            .complete(true)
            .await
            .map_err(|e| format!("cannot declare the queryable {key}: {e}"))?;
        tracing::info!(%key, "serving");
        let h = handler.clone();
        // The task owns the queryable; aborting the task drops (undeclares) it.
        tasks.push(tokio::spawn(async move {
            while let Ok(query) = q.recv_async().await {
                let h = h.clone();
                // The handler may step a large batch: keep it off the async and Zenoh threads.
                tokio::task::spawn_blocking(move || answer(&h, endpoint, query));
            }
        }));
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
    for t in &tasks {
        t.abort();
    }
    for t in tasks {
        let _ = t.await; // wait until each queryable is dropped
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
