//! When a server stops: SIGINT/SIGTERM, or (for a client's embedded server) the end of standard input,
//! which comes when the parent process exits in any way, SIGKILL included, since the kernel closes its end
//! of the pipe. After the stop, [`SHUTDOWN_GRACE`] bounds the wait for requests still running.

use std::io::Read;
use std::time::Duration;

/// How long a stopping server waits for the requests still running (a long step) before it exits anyway.
pub const SHUTDOWN_GRACE: Duration = Duration::from_secs(1);

/// Resolves when standard input reaches end of file (or fails); the bytes read are discarded.
pub async fn stdin_closed() {
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    std::thread::Builder::new()
        .name("softrod-stdin".into())
        .spawn(move || {
            let mut stdin = std::io::stdin().lock();
            let mut buf = [0u8; 256];
            while matches!(stdin.read(&mut buf), Ok(n) if n > 0) {}
            let _ = tx.send(());
        })
        .map(|_| ())
        .unwrap_or_else(|e| tracing::warn!("cannot watch stdin ({e}); stopping on signals only"));
    // A dropped sender (no watcher thread) must not stop the server: wait forever then.
    if rx.await.is_err() {
        std::future::pending::<()>().await;
    }
}

/// Resolves on SIGINT or SIGTERM, or also at the end of standard input when `watch_stdin`.
pub async fn stop_requested(watch_stdin: bool) {
    let stdin = async {
        if watch_stdin {
            stdin_closed().await;
            tracing::info!("standard input closed (the parent exited)");
        } else {
            std::future::pending::<()>().await;
        }
    };
    let ctrl_c = tokio::signal::ctrl_c();
    match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
        Ok(mut term) => {
            tokio::select! {
                _ = ctrl_c => {},
                _ = term.recv() => {},
                _ = stdin => {},
            }
        }
        Err(e) => {
            tracing::warn!("no SIGTERM handler ({e}); stopping on SIGINT only");
            tokio::select! {
                _ = ctrl_c => {},
                _ = stdin => {},
            }
        }
    }
}
