//! The Zenoh side: one callback queryable per endpoint, each admitted request handed to tokio's blocking
//! pool (never run on Zenoh's own threads; beyond `max_pending_requests` the query is answered `busy` at
//! once), replies sent with the blocking `reply(..).wait()`, and a periodic sweep of idle batches. Stops
//! when `shutdown` resolves.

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
    mut config: zenoh::Config,
    reap_period: Duration,
    shutdown: impl Future<Output = ()>,
) -> Result<(), String> {
    cap_message_size(&mut config, handler.limits().max_request_bytes)?;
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
            .callback(move |query| match h.admit() {
                Ok(admission) => {
                    let h = h.clone();
                    rt.spawn_blocking(move || {
                        answer(&h, endpoint, query);
                        drop(admission);
                    });
                }
                // Answered from a tokio worker: the queue of the blocking pool stays bounded.
                Err(busy) => {
                    rt.spawn(async move {
                        if let Err(e) = query.reply_err(error_body(&busy)).await {
                            tracing::warn!(endpoint = endpoint.name(), "sending a busy reply failed: {e}");
                        }
                    });
                }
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

/// Zenoh's own ceiling on a received message (`transport/link/rx/max_message_size`): twice the handler's
/// request limit, so a request up to twice the limit gets a clear `limit_exceeded` reply and a larger one
/// is dropped by Zenoh before it is reassembled in memory (the client then times out).
pub fn cap_message_size(config: &mut zenoh::Config, max_request_bytes: usize) -> Result<(), String> {
    let cap = max_request_bytes.saturating_mul(2).max(1 << 16);
    config
        .insert_json5("transport/link/rx/max_message_size", &cap.to_string())
        .map_err(|e| format!("transport/link/rx/max_message_size: {e}"))
}

fn error_body(e: &ErrorReply) -> Vec<u8> {
    serde_json::to_vec(e).unwrap_or_else(|_| fallback_error())
}

/// Handles one query and sends its reply (or error reply); failures to send are logged, not fatal.
fn answer(handler: &Handler, endpoint: Endpoint, query: zenoh::query::Query) {
    let len = query.payload().map_or(0, |p| p.len());
    let result = handler.check_request_size(len).and_then(|()| {
        let payload = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        handler.handle(endpoint, &payload)
    });
    let sent = match result {
        Ok(bytes) => query.reply(query.key_expr().clone(), bytes).wait(),
        Err(e) => {
            if e.code == ErrorCode::Internal {
                tracing::error!(endpoint = endpoint.name(), "{}", e.message);
            } else {
                tracing::debug!(endpoint = endpoint.name(), code = ?e.code, "{}", e.message);
            }
            query.reply_err(error_body(&e)).wait()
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
