//! Request handling, independent of Zenoh: a request's bytes in, a reply's bytes or an
//! [`ErrorReply`] out. Owns the live batches, the limits and the statistics.
//!
//! Concurrency: the batch table is behind one short-held mutex; each batch is behind its own mutex, so
//! steps of different batches run at the same time and a slow batch blocks only its own client.

use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use rand::Rng;
use rayon::ThreadPool;
use softrod_core::env::{AutoresetMode, EnvError, Seeds, StepBuffers, VecEnv};

use crate::factory::EnvFactory;
use crate::frame::{self, FrameError, FrameKind};
use crate::keys::Endpoint;
use crate::messages::{
    handle_from_hex, handle_to_hex, CloseReply, CloseRequest, ErrorCode, ErrorReply, InfoReply, Limits,
    MakeReply, MakeRequest, TasksReply, PROTOCOL_VERSION,
};

/// Resource limits of a server (defaults and their reasons: `crate::config`).
#[derive(Debug, Clone, PartialEq)]
pub struct ServerLimits {
    /// Largest `num_envs` of one batch.
    pub max_envs_per_batch: usize,
    /// Largest number of live batches.
    pub max_batches: usize,
    /// Largest number of environments in all live batches together.
    pub max_envs_total: usize,
    /// Largest work of one step of a batch: envs × substeps × Newton iterations ([`VecEnv::work_per_step`]).
    pub max_step_work: u64,
    /// Largest request payload in bytes.
    pub max_request_bytes: usize,
    /// Most requests admitted at once (running or queued for the blocking pool); more get `busy`.
    pub max_pending_requests: usize,
    /// A batch with no request for this long is freed.
    pub idle_timeout: Duration,
}

impl Default for ServerLimits {
    fn default() -> Self {
        use crate::config as c;
        Self {
            max_envs_per_batch: c::DEFAULT_MAX_ENVS_PER_BATCH,
            max_batches: c::DEFAULT_MAX_BATCHES,
            max_envs_total: c::DEFAULT_MAX_ENVS_TOTAL,
            max_step_work: c::DEFAULT_MAX_STEP_WORK,
            max_request_bytes: c::DEFAULT_MAX_REQUEST_BYTES,
            max_pending_requests: c::DEFAULT_MAX_PENDING_REQUESTS,
            idle_timeout: Duration::from_secs_f64(c::DEFAULT_IDLE_TIMEOUT_S),
        }
    }
}

/// A request admitted by [`Handler::admit`]; dropping it frees its place.
pub struct Admission(Arc<AtomicUsize>);

impl Drop for Admission {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// How long [`Handler::close_all`] waits for batches that are busy stepping before giving up on them.
pub const CLOSE_ALL_WAIT: Duration = Duration::from_secs(2);

/// A batch and its reusable buffers.
struct BatchState {
    env: Box<dyn VecEnv>,
    buf: StepBuffers,
    /// The make request's seed, used by the first reset that names no seed.
    pending_seed: Option<u64>,
    obs_size: usize,
    info_size: usize,
    action_size: usize,
    same_step: bool,
}

/// A live batch.
struct Batch {
    state: Mutex<BatchState>,
    num_envs: usize,
    /// Milliseconds since the handler started, at the last request.
    last_used_ms: AtomicU64,
}

/// Counters reported by `info`.
#[derive(Default)]
struct Stats {
    env_steps: AtomicU64,
    step_requests: AtomicU64,
    batches_made: AtomicU64,
    batches_reaped: AtomicU64,
}

/// Handles requests for one server name.
pub struct Handler {
    name: String,
    factory: Box<dyn EnvFactory>,
    pool: Arc<ThreadPool>,
    limits: ServerLimits,
    batches: Mutex<HashMap<u64, Arc<Batch>>>,
    /// Environments of the live batches plus those of makes in progress.
    envs_committed: AtomicUsize,
    /// Requests admitted and not finished.
    pending: Arc<AtomicUsize>,
    stats: Stats,
    started: Instant,
}

fn err(code: ErrorCode, message: impl Into<String>) -> ErrorReply {
    ErrorReply {
        code,
        message: message.into(),
    }
}

fn env_err(e: EnvError) -> ErrorReply {
    let code = match &e {
        EnvError::InvalidRequest(_) => ErrorCode::InvalidRequest,
        EnvError::InvalidConfig(_) => ErrorCode::InvalidConfig,
        EnvError::Closed => ErrorCode::Closed,
        EnvError::Backend(_) => ErrorCode::Backend,
    };
    err(code, e.to_string())
}

/// A space bound that is not finite in float32 cannot reach a client (JSON has no infinity): the config
/// that produced it is refused.
fn check_finite_spaces(spec: &softrod_core::env::EnvSpec) -> Result<(), ErrorReply> {
    for (name, space) in [
        ("observation_space", &spec.observation_space),
        ("action_space", &spec.action_space),
    ] {
        if let Some(v) = space.low.iter().chain(&space.high).find(|v| !v.is_finite()) {
            return Err(err(
                ErrorCode::InvalidConfig,
                format!("the config gives {name} a bound of {v}; bounds must be finite"),
            ));
        }
    }
    Ok(())
}

fn frame_err(e: FrameError) -> ErrorReply {
    err(ErrorCode::BadFrame, e.to_string())
}

fn to_json<T: serde::Serialize>(v: &T) -> Result<Vec<u8>, ErrorReply> {
    serde_json::to_vec(v).map_err(|e| err(ErrorCode::Internal, format!("serializing the reply: {e}")))
}

fn from_json<'a, T: serde::Deserialize<'a>>(payload: &'a [u8], what: &str) -> Result<T, ErrorReply> {
    serde_json::from_slice(payload).map_err(|e| err(ErrorCode::BadRequest, format!("{what} request: {e}")))
}

impl Handler {
    /// A handler serving `factory`'s tasks under server name `name`, stepping batches on `pool`.
    pub fn new(
        name: &str,
        factory: Box<dyn EnvFactory>,
        pool: Arc<ThreadPool>,
        limits: ServerLimits,
    ) -> Self {
        Self {
            name: name.to_string(),
            factory,
            pool,
            limits,
            batches: Mutex::new(HashMap::new()),
            envs_committed: AtomicUsize::new(0),
            pending: Arc::new(AtomicUsize::new(0)),
            stats: Stats::default(),
            started: Instant::now(),
        }
    }

    /// The server name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The limits.
    pub fn limits(&self) -> &ServerLimits {
        &self.limits
    }

    /// Admits one more request if fewer than `max_pending_requests` are in flight, else `busy`.
    pub fn admit(&self) -> Result<Admission, ErrorReply> {
        let max = self.limits.max_pending_requests;
        self.pending
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < max).then_some(n + 1)
            })
            .map(|_| Admission(self.pending.clone()))
            .map_err(|_| {
                err(
                    ErrorCode::Busy,
                    format!(
                        "the server is handling {max} requests (its --max-pending-requests); retry later"
                    ),
                )
            })
    }

    /// Refuses a request payload of `len` bytes above `max_request_bytes` (checked before it is copied).
    pub fn check_request_size(&self, len: usize) -> Result<(), ErrorReply> {
        let max = self.limits.max_request_bytes;
        if len > max {
            return Err(err(
                ErrorCode::LimitExceeded,
                format!("request of {len} bytes is larger than {max} (the server's --max-request-bytes)"),
            ));
        }
        Ok(())
    }

    /// Handles one request on `endpoint`; never panics (a panicking batch is dropped and reported).
    pub fn handle(&self, endpoint: Endpoint, payload: &[u8]) -> Result<Vec<u8>, ErrorReply> {
        self.check_request_size(payload.len())?;
        match endpoint {
            Endpoint::Tasks => self.tasks(),
            Endpoint::Make => self.make(payload),
            Endpoint::Reset => self.reset(payload),
            Endpoint::Step => self.step(payload),
            Endpoint::Close => self.close(payload),
            Endpoint::Info => self.info(),
        }
    }

    fn table(&self) -> MutexGuard<'_, HashMap<u64, Arc<Batch>>> {
        // The table holds only Arcs; a panic elsewhere cannot leave it half-updated, so poison is harmless.
        self.batches.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn now_ms(&self) -> u64 {
        self.started.elapsed().as_millis() as u64
    }

    fn tasks(&self) -> Result<Vec<u8>, ErrorReply> {
        to_json(&TasksReply {
            protocol: PROTOCOL_VERSION,
            server: self.name.clone(),
            tasks: self.factory.list_tasks(),
        })
    }

    fn make(&self, payload: &[u8]) -> Result<Vec<u8>, ErrorReply> {
        let req: MakeRequest = from_json(payload, "make")?;
        if !self.factory.list_tasks().iter().any(|t| t.id == req.task_id) {
            let ids: Vec<String> = self.factory.list_tasks().into_iter().map(|t| t.id).collect();
            return Err(err(
                ErrorCode::UnknownTask,
                format!("unknown task id {:?} (served: {})", req.task_id, ids.join(", ")),
            ));
        }
        if req.num_envs == 0 || req.num_envs > self.limits.max_envs_per_batch {
            return Err(err(
                ErrorCode::LimitExceeded,
                format!(
                    "num_envs = {} must be in 1..={} (the server's --max-envs-per-batch)",
                    req.num_envs, self.limits.max_envs_per_batch
                ),
            ));
        }
        let full = || {
            err(
                ErrorCode::LimitExceeded,
                format!(
                    "the server already has {} batches (its --max-batches)",
                    self.limits.max_batches
                ),
            )
        };
        if self.table().len() >= self.limits.max_batches {
            return Err(full());
        }
        let reservation = self.reserve_envs(req.num_envs)?;
        let made = catch_unwind(AssertUnwindSafe(|| {
            self.factory.make(
                &req.task_id,
                req.num_envs,
                &req.config,
                req.autoreset,
                self.pool.clone(),
            )
        }))
        .map_err(|_| err(ErrorCode::Internal, format!("making {} panicked", req.task_id)))?;
        let env = made.map_err(env_err)?;
        let work = env.work_per_step();
        if work > self.limits.max_step_work {
            return Err(err(
                ErrorCode::LimitExceeded,
                format!(
                    "one step of this batch is {work} units of work (envs × substeps × newton_iterations), \
                     more than {} (the server's --max-step-work); use fewer envs or substeps",
                    self.limits.max_step_work
                ),
            ));
        }
        let spec = env.spec().clone();
        check_finite_spaces(&spec)?;
        if spec.num_envs != req.num_envs {
            return Err(err(
                ErrorCode::Internal,
                format!("task made {} envs, {} requested", spec.num_envs, req.num_envs),
            ));
        }
        let state = BatchState {
            buf: StepBuffers::for_spec(&spec),
            env,
            pending_seed: req.seed,
            obs_size: spec.observation_space.size(),
            info_size: spec.info_size,
            action_size: spec.action_space.size(),
            same_step: spec.autoreset_mode == AutoresetMode::SameStep,
        };
        let batch = Arc::new(Batch {
            state: Mutex::new(state),
            num_envs: req.num_envs,
            last_used_ms: self.now_ms().into(),
        });
        let handle = {
            let mut table = self.table();
            // Checked again under the lock: makes of other clients may have filled the table meanwhile.
            if table.len() >= self.limits.max_batches {
                return Err(full());
            }
            let mut rng = rand::rng();
            let mut h: u64 = rng.random();
            while h == 0 || table.contains_key(&h) {
                h = rng.random();
            }
            table.insert(h, batch);
            reservation.keep();
            h
        };
        self.stats.batches_made.fetch_add(1, Ordering::Relaxed);
        tracing::info!(handle = %handle_to_hex(handle), task = %req.task_id, num_envs = req.num_envs, "made batch");
        to_json(&MakeReply {
            handle: handle_to_hex(handle),
            spec,
        })
    }

    /// The batch with `handle`, touched as used now.
    fn batch(&self, handle: u64) -> Result<Arc<Batch>, ErrorReply> {
        let b = self.table().get(&handle).cloned().ok_or_else(|| {
            err(
                ErrorCode::UnknownHandle,
                format!(
                    "no batch with handle {} (never made, closed, or freed after {} s idle)",
                    handle_to_hex(handle),
                    self.limits.idle_timeout.as_secs_f64()
                ),
            )
        })?;
        b.last_used_ms.store(self.now_ms(), Ordering::Relaxed);
        Ok(b)
    }

    /// Reserves `n` environments of the `max_envs_total` budget; released on drop unless kept.
    fn reserve_envs(&self, n: usize) -> Result<EnvReservation<'_>, ErrorReply> {
        let max = self.limits.max_envs_total;
        self.envs_committed
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |c| {
                c.checked_add(n).filter(|&t| t <= max)
            })
            .map(|_| EnvReservation {
                counter: &self.envs_committed,
                n,
                kept: false,
            })
            .map_err(|before| {
                err(
                    ErrorCode::LimitExceeded,
                    format!(
                        "{n} more envs would make {} on this server, more than {max} (its --max-envs-total)",
                        before.saturating_add(n)
                    ),
                )
            })
    }

    /// Removes the batch `handle` from the table, returning its envs to the budget.
    fn remove(&self, handle: u64) -> Option<Arc<Batch>> {
        let b = self.table().remove(&handle)?;
        self.envs_committed.fetch_sub(b.num_envs, Ordering::AcqRel);
        Some(b)
    }

    /// Runs `f` on the locked batch `handle` (looked up from the frame's header before its body is
    /// decoded); a panic inside drops the batch and becomes an error reply.
    fn with_batch<T>(
        &self,
        payload: &[u8],
        f: impl FnOnce(&mut BatchState) -> Result<T, ErrorReply>,
    ) -> Result<T, ErrorReply> {
        let handle = frame::peek_handle(payload).map_err(frame_err)?;
        let batch = self.batch(handle)?;
        let mut state = batch
            .state
            .lock()
            .map_err(|_| err(ErrorCode::Internal, "batch lock poisoned"))?;
        let out = catch_unwind(AssertUnwindSafe(|| f(&mut state)));
        drop(state);
        batch.last_used_ms.store(self.now_ms(), Ordering::Relaxed);
        out.unwrap_or_else(|_| {
            self.remove(handle);
            tracing::error!(handle = %handle_to_hex(handle), "batch panicked; dropped");
            Err(err(
                ErrorCode::Internal,
                format!("batch {} panicked and was dropped", handle_to_hex(handle)),
            ))
        })
    }

    fn check_num_envs(batch_envs: usize, got: usize) -> Result<(), ErrorReply> {
        if batch_envs != got {
            return Err(err(
                ErrorCode::InvalidRequest,
                format!("frame is for {got} envs, the batch has {batch_envs}"),
            ));
        }
        Ok(())
    }

    fn reset(&self, payload: &[u8]) -> Result<Vec<u8>, ErrorReply> {
        self.with_batch(payload, |s| {
            let req = frame::decode_reset_request(payload).map_err(frame_err)?;
            Self::check_num_envs(s.env.spec().num_envs, req.num_envs)?;
            let seeds = match (&req.seeds, s.pending_seed) {
                (Seeds::None, Some(base)) => Seeds::Base(base),
                (seeds, _) => seeds.clone(),
            };
            s.env
                .reset(&seeds, req.options.as_ref(), &mut s.buf)
                .map_err(env_err)?;
            s.pending_seed = None;
            Self::reply(s, FrameKind::ResetReply, req.handle, false)
        })
    }

    /// The reply frame of the batch's buffers, with its notes.
    fn reply(s: &BatchState, kind: FrameKind, handle: u64, with_final: bool) -> Result<Vec<u8>, ErrorReply> {
        let internal = |e: FrameError| err(ErrorCode::Internal, e.to_string());
        let mut out = frame::encode_reply(kind, handle, s.obs_size, s.info_size, with_final, &s.buf)
            .map_err(internal)?;
        frame::append_notes(&mut out, s.env.notes()).map_err(internal)?;
        Ok(out)
    }

    fn step(&self, payload: &[u8]) -> Result<Vec<u8>, ErrorReply> {
        let (reply, num_envs) = self.with_batch(payload, |s| {
            let req = frame::decode_step_request(payload).map_err(frame_err)?;
            Self::check_num_envs(s.env.spec().num_envs, req.num_envs)?;
            if req.action_size != s.action_size {
                return Err(err(
                    ErrorCode::InvalidRequest,
                    format!(
                        "action size {} in the frame, the task's is {}",
                        req.action_size, s.action_size
                    ),
                ));
            }
            if let Some(k) = req.actions.iter().position(|a| !a.is_finite()) {
                return Err(err(
                    ErrorCode::InvalidRequest,
                    format!(
                        "action {} of env {} is {}; actions must be finite",
                        k % s.action_size,
                        k / s.action_size,
                        req.actions[k]
                    ),
                ));
            }
            s.env.step(&req.actions, &mut s.buf).map_err(env_err)?;
            Ok((
                Self::reply(s, FrameKind::StepReply, req.handle, s.same_step)?,
                req.num_envs,
            ))
        })?;
        self.stats.step_requests.fetch_add(1, Ordering::Relaxed);
        self.stats.env_steps.fetch_add(num_envs as u64, Ordering::Relaxed);
        Ok(reply)
    }

    fn close(&self, payload: &[u8]) -> Result<Vec<u8>, ErrorReply> {
        let req: CloseRequest = from_json(payload, "close")?;
        let handle = handle_from_hex(&req.handle).ok_or_else(|| {
            err(
                ErrorCode::BadRequest,
                format!("handle {:?} is not 1–16 hex digits", req.handle),
            )
        })?;
        let batch = self.remove(handle).ok_or_else(|| {
            err(
                ErrorCode::UnknownHandle,
                format!("no batch with handle {}", handle_to_hex(handle)),
            )
        })?;
        Self::close_batch(&batch);
        tracing::info!(handle = %handle_to_hex(handle), "closed batch");
        to_json(&CloseReply { closed: true })
    }

    fn close_batch(batch: &Batch) {
        if let Ok(mut s) = batch.state.lock() {
            let _ = catch_unwind(AssertUnwindSafe(|| s.env.close()));
        }
    }

    fn info(&self) -> Result<Vec<u8>, ErrorReply> {
        let (batches, envs) = {
            let t = self.table();
            (t.len(), t.values().map(|b| b.num_envs).sum())
        };
        to_json(&InfoReply {
            protocol: PROTOCOL_VERSION,
            server: self.name.clone(),
            version: env!("CARGO_PKG_VERSION").into(),
            uptime_s: self.started.elapsed().as_secs_f64(),
            batches,
            envs,
            env_steps_served: self.stats.env_steps.load(Ordering::Relaxed),
            step_requests_served: self.stats.step_requests.load(Ordering::Relaxed),
            batches_made: self.stats.batches_made.load(Ordering::Relaxed),
            batches_reaped: self.stats.batches_reaped.load(Ordering::Relaxed),
            threads: self.pool.current_num_threads(),
            limits: Limits {
                max_envs_per_batch: self.limits.max_envs_per_batch,
                max_batches: self.limits.max_batches,
                max_envs_total: self.limits.max_envs_total,
                max_step_work: self.limits.max_step_work,
                max_request_bytes: self.limits.max_request_bytes,
                max_pending_requests: self.limits.max_pending_requests,
                idle_timeout_s: self.limits.idle_timeout.as_secs_f64(),
            },
        })
    }

    /// Frees batches with no request for longer than the idle timeout; returns how many.
    pub fn reap_idle(&self) -> usize {
        let now = self.now_ms();
        let timeout_ms = self.limits.idle_timeout.as_millis() as u64;
        let idle: Vec<(u64, Arc<Batch>)> = {
            let mut t = self.table();
            let ids: Vec<u64> = t
                .iter()
                .filter(|(_, b)| now.saturating_sub(b.last_used_ms.load(Ordering::Relaxed)) > timeout_ms)
                // A batch being stepped right now is not idle.
                .filter(|(_, b)| b.state.try_lock().is_ok())
                .map(|(h, _)| *h)
                .collect();
            let idle: Vec<(u64, Arc<Batch>)> = ids
                .into_iter()
                .filter_map(|h| t.remove(&h).map(|b| (h, b)))
                .collect();
            let freed: usize = idle.iter().map(|(_, b)| b.num_envs).sum();
            self.envs_committed.fetch_sub(freed, Ordering::AcqRel);
            idle
        };
        for (h, b) in &idle {
            Self::close_batch(b);
            tracing::info!(handle = %handle_to_hex(*h), "freed idle batch");
        }
        self.stats
            .batches_reaped
            .fetch_add(idle.len() as u64, Ordering::Relaxed);
        idle.len()
    }

    /// Closes every batch (at shutdown), waiting at most [`CLOSE_ALL_WAIT`] for batches busy in a request;
    /// those are left to the process exit (and logged). Returns how many were closed.
    pub fn close_all(&self) -> usize {
        let all: Vec<(u64, Arc<Batch>)> = self.table().drain().collect();
        let deadline = Instant::now() + CLOSE_ALL_WAIT;
        let mut closed = 0;
        for (h, b) in &all {
            self.envs_committed.fetch_sub(b.num_envs, Ordering::AcqRel);
            loop {
                if let Ok(mut s) = b.state.try_lock() {
                    let _ = catch_unwind(AssertUnwindSafe(|| s.env.close()));
                    closed += 1;
                    break;
                }
                if Instant::now() >= deadline {
                    tracing::warn!(handle = %handle_to_hex(*h), "batch still busy at shutdown; not closed");
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        closed
    }
}

/// Environments reserved in [`Handler::envs_committed`] by a make in progress.
struct EnvReservation<'a> {
    counter: &'a AtomicUsize,
    n: usize,
    kept: bool,
}

impl EnvReservation<'_> {
    /// The batch went live: its envs stay counted until it is removed.
    fn keep(mut self) {
        self.kept = true;
    }
}

impl Drop for EnvReservation<'_> {
    fn drop(&mut self) {
        if !self.kept {
            self.counter.fetch_sub(self.n, Ordering::AcqRel);
        }
    }
}

#[cfg(all(test, feature = "test-task"))]
mod tests {
    use super::*;
    use crate::linear_env::{LinearFactory, LINEAR_TASK_ID};
    use crate::messages::InfoReply;
    use serde_json::json;

    fn handler(limits: ServerLimits) -> Handler {
        let pool = Arc::new(rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap());
        Handler::new("t", Box::new(LinearFactory), pool, limits)
    }

    fn make(h: &Handler, n: usize, extra: serde_json::Value) -> Result<MakeReply, ErrorReply> {
        let mut req = json!({"task_id": LINEAR_TASK_ID, "num_envs": n});
        req.as_object_mut()
            .unwrap()
            .extend(extra.as_object().unwrap().clone());
        h.handle(Endpoint::Make, req.to_string().as_bytes())
            .map(|b| serde_json::from_slice(&b).unwrap())
    }

    fn code(r: Result<Vec<u8>, ErrorReply>) -> ErrorCode {
        r.unwrap_err().code
    }

    #[test]
    fn make_reset_step_close_cycle() {
        let h = handler(ServerLimits::default());
        let m = make(&h, 3, json!({"seed": 4, "autoreset": "same_step"})).unwrap();
        let handle = handle_from_hex(&m.handle).unwrap();
        assert_eq!(m.spec.num_envs, 3);
        let reply = h
            .handle(
                Endpoint::Reset,
                &frame::encode_reset_request(handle, 3, &Seeds::None, None).unwrap(),
            )
            .unwrap();
        let r = frame::decode_reply(&reply).unwrap();
        assert_eq!(
            (r.kind, r.num_envs, r.obs_size, r.info_size),
            (FrameKind::ResetReply, 3, 4, 3)
        );
        let step = frame::encode_step_request(handle, 3, 2, &[0.1; 6]).unwrap();
        let s = frame::decode_reply(&h.handle(Endpoint::Step, &step).unwrap()).unwrap();
        assert_eq!(
            s.buffers.has_final.len(),
            3,
            "same-step replies carry the final section"
        );
        let info: InfoReply = serde_json::from_slice(&h.handle(Endpoint::Info, b"").unwrap()).unwrap();
        assert_eq!(
            (
                info.batches,
                info.envs,
                info.env_steps_served,
                info.step_requests_served
            ),
            (1, 3, 3, 1)
        );
        let close = json!({"handle": m.handle}).to_string();
        h.handle(Endpoint::Close, close.as_bytes()).unwrap();
        assert_eq!(
            code(h.handle(Endpoint::Close, close.as_bytes())),
            ErrorCode::UnknownHandle
        );
        assert_eq!(code(h.handle(Endpoint::Step, &step)), ErrorCode::UnknownHandle);
    }

    #[test] // The make seed applies to the first unseeded reset: equal to an explicit Base(seed).
    fn make_seed_equals_explicit_reset_seed() {
        let h = handler(ServerLimits::default());
        let obs = |make_seed: serde_json::Value, seeds: Seeds| {
            let m = make(&h, 2, make_seed).unwrap();
            let hd = handle_from_hex(&m.handle).unwrap();
            let b = h
                .handle(
                    Endpoint::Reset,
                    &frame::encode_reset_request(hd, 2, &seeds, None).unwrap(),
                )
                .unwrap();
            frame::decode_reply(&b).unwrap().buffers.obs
        };
        assert_eq!(
            obs(json!({"seed": 9}), Seeds::None),
            obs(json!({}), Seeds::Base(9))
        );
    }

    #[test]
    fn errors_have_the_right_codes() {
        let h = handler(ServerLimits {
            max_envs_per_batch: 8,
            max_batches: 2,
            ..Default::default()
        });
        assert_eq!(
            code(h.handle(Endpoint::Make, b"{not json")),
            ErrorCode::BadRequest
        );
        let unknown = json!({"task_id": "softrod/Nope-v0", "num_envs": 1}).to_string();
        assert_eq!(
            code(h.handle(Endpoint::Make, unknown.as_bytes())),
            ErrorCode::UnknownTask
        );
        assert_eq!(make(&h, 9, json!({})).unwrap_err().code, ErrorCode::LimitExceeded);
        assert_eq!(make(&h, 0, json!({})).unwrap_err().code, ErrorCode::LimitExceeded);
        assert_eq!(
            make(&h, 1, json!({"config": {"dim": 0}})).unwrap_err().code,
            ErrorCode::InvalidConfig
        );
        // Found by the fuzzer: a gain of 1e300 made the observation bounds infinite (JSON null in the spec).
        let e = make(&h, 1, json!({"config": {"gain": 1e300}})).unwrap_err();
        assert_eq!(e.code, ErrorCode::InvalidConfig);
        assert!(e.message.contains("gain"), "{}", e.message);
        let spec = LinearFactory
            .make(
                LINEAR_TASK_ID,
                1,
                &json!({}),
                AutoresetMode::NextStep,
                h.pool.clone(),
            )
            .unwrap()
            .spec()
            .clone();
        let mut inf = spec.clone();
        inf.observation_space.high[0] = f32::INFINITY;
        assert_eq!(
            check_finite_spaces(&inf).unwrap_err().code,
            ErrorCode::InvalidConfig
        );
        assert!(check_finite_spaces(&spec).is_ok());
        let a = make(&h, 2, json!({})).unwrap();
        make(&h, 2, json!({})).unwrap();
        let e = make(&h, 2, json!({})).unwrap_err();
        assert_eq!(e.code, ErrorCode::LimitExceeded);
        assert!(e.message.contains("--max-batches"), "{}", e.message);
        let hd = handle_from_hex(&a.handle).unwrap();
        let nan = frame::encode_step_request(hd, 2, 2, &[0.0, 0.0, f32::NAN, 0.0]).unwrap();
        let e = h.handle(Endpoint::Step, &nan).unwrap_err();
        assert_eq!(e.code, ErrorCode::InvalidRequest);
        assert!(e.message.contains("env 1"), "{}", e.message);
        let wrong_size = frame::encode_step_request(hd, 2, 3, &[0.0; 6]).unwrap();
        assert_eq!(
            code(h.handle(Endpoint::Step, &wrong_size)),
            ErrorCode::InvalidRequest
        );
        let wrong_n = frame::encode_step_request(hd, 1, 2, &[0.0; 2]).unwrap();
        assert_eq!(
            code(h.handle(Endpoint::Step, &wrong_n)),
            ErrorCode::InvalidRequest
        );
        assert_eq!(code(h.handle(Endpoint::Step, b"garbage")), ErrorCode::BadFrame);
        assert_eq!(
            code(h.handle(Endpoint::Close, br#"{"handle": "zz"}"#)),
            ErrorCode::BadRequest
        );
        // After all those errors the batch still steps.
        let ok = frame::encode_step_request(hd, 2, 2, &[0.0; 4]).unwrap();
        assert!(h.handle(Endpoint::Step, &ok).is_ok());
    }

    #[test] // Idle timeout 0 s: after a 20 ms pause every untouched batch is past it.
    fn idle_batches_are_reaped() {
        let h = handler(ServerLimits {
            idle_timeout: Duration::ZERO,
            ..Default::default()
        });
        let m = make(&h, 1, json!({})).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(h.reap_idle(), 1);
        let hd = handle_from_hex(&m.handle).unwrap();
        let step = frame::encode_step_request(hd, 1, 2, &[0.0; 2]).unwrap();
        assert_eq!(code(h.handle(Endpoint::Step, &step)), ErrorCode::UnknownHandle);
        let info: InfoReply = serde_json::from_slice(&h.handle(Endpoint::Info, b"").unwrap()).unwrap();
        assert_eq!((info.batches, info.batches_reaped), (0, 1));
    }

    /// A batch whose step waits (up to 10 s) for a signal, to prove that batches do not share a lock.
    struct GateEnv {
        inner: Box<dyn VecEnv>,
        gate: Option<std::sync::mpsc::Receiver<()>>,
    }

    impl VecEnv for GateEnv {
        fn spec(&self) -> &softrod_core::env::EnvSpec {
            self.inner.spec()
        }
        fn reset(
            &mut self,
            s: &Seeds,
            o: Option<&serde_json::Value>,
            b: &mut StepBuffers,
        ) -> Result<(), EnvError> {
            self.inner.reset(s, o, b)
        }
        fn step(&mut self, a: &[f32], b: &mut StepBuffers) -> Result<(), EnvError> {
            if let Some(g) = &self.gate {
                g.recv_timeout(Duration::from_secs(10))
                    .map_err(|_| EnvError::Backend("gate never opened: steps were serialized".into()))?;
            }
            self.inner.step(a, b)
        }
        fn close(&mut self) {}
    }

    struct GateFactory(Mutex<Option<std::sync::mpsc::Receiver<()>>>);

    impl EnvFactory for GateFactory {
        fn list_tasks(&self) -> Vec<crate::messages::TaskInfo> {
            LinearFactory.list_tasks()
        }
        fn make(
            &self,
            t: &str,
            n: usize,
            c: &serde_json::Value,
            a: AutoresetMode,
            p: Arc<ThreadPool>,
        ) -> Result<Box<dyn VecEnv>, EnvError> {
            let gate = self.0.lock().unwrap().take(); // the first batch made gets the gate
            Ok(Box::new(GateEnv {
                inner: LinearFactory.make(t, n, c, a, p)?,
                gate,
            }))
        }
    }

    #[test] // Batch A's step blocks until batch B has stepped: passes only if they hold different locks.
    fn batches_step_concurrently() {
        let (open, gate) = std::sync::mpsc::channel();
        let pool = Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap());
        let h = Arc::new(Handler::new(
            "t",
            Box::new(GateFactory(Mutex::new(Some(gate)))),
            pool,
            ServerLimits::default(),
        ));
        let a = handle_from_hex(&make(&h, 1, json!({})).unwrap().handle).unwrap();
        let b = handle_from_hex(&make(&h, 1, json!({})).unwrap().handle).unwrap();
        let step = |hd| frame::encode_step_request(hd, 1, 2, &[0.0; 2]).unwrap();
        let (h2, sa) = (h.clone(), step(a));
        let blocked = std::thread::spawn(move || h2.handle(Endpoint::Step, &sa));
        std::thread::sleep(Duration::from_millis(50)); // let A take its lock
        assert!(
            h.handle(Endpoint::Step, &step(b)).is_ok(),
            "B stepped while A was stepping"
        );
        open.send(()).unwrap();
        assert!(blocked.join().unwrap().is_ok());
    }

    #[test] // A payload above --max-request-bytes is refused before anything decodes it.
    fn oversized_requests_are_refused() {
        let h = handler(ServerLimits {
            max_request_bytes: 1000,
            ..Default::default()
        });
        let m = make(&h, 1, json!({})).unwrap();
        let hd = handle_from_hex(&m.handle).unwrap();
        let big = json!({"junk": "A".repeat(2000)});
        let reset = frame::encode_reset_request(hd, 1, &Seeds::None, Some(&big)).unwrap();
        let e = h.handle(Endpoint::Reset, &reset).unwrap_err();
        assert_eq!(e.code, ErrorCode::LimitExceeded);
        assert!(e.message.contains("--max-request-bytes"), "{}", e.message);
        let make_big = json!({"task_id": LINEAR_TASK_ID, "num_envs": 1, "config": big}).to_string();
        assert_eq!(
            code(h.handle(Endpoint::Make, make_big.as_bytes())),
            ErrorCode::LimitExceeded
        );
    }

    #[test] // The handle is looked up before the body is decoded: an unknown handle with a large, broken body
            // is `unknown_handle`, not a decode of that body.
    fn handle_is_looked_up_before_decoding() {
        let h = handler(ServerLimits::default());
        let mut reset = frame::encode_reset_request(42, 1, &Seeds::None, Some(&json!({"a": "b"}))).unwrap();
        let last = reset.len() - 1;
        reset[last] = b'!';
        assert_eq!(code(h.handle(Endpoint::Reset, &reset)), ErrorCode::UnknownHandle);
        let mut step = frame::encode_step_request(42, 2, 2, &[0.0; 4]).unwrap();
        step.truncate(step.len() - 3);
        assert_eq!(code(h.handle(Endpoint::Step, &step)), ErrorCode::UnknownHandle);
        assert_eq!(code(h.handle(Endpoint::Step, b"short")), ErrorCode::BadFrame);
    }

    #[test] // --max-envs-total bounds the envs of all batches together; closing a batch returns its envs.
    fn total_env_limit() {
        let h = handler(ServerLimits {
            max_envs_total: 10,
            ..Default::default()
        });
        let a = make(&h, 6, json!({})).unwrap();
        let e = make(&h, 5, json!({})).unwrap_err();
        assert_eq!(e.code, ErrorCode::LimitExceeded);
        assert!(e.message.contains("--max-envs-total"), "{}", e.message);
        make(&h, 4, json!({})).unwrap();
        assert_eq!(make(&h, 1, json!({})).unwrap_err().code, ErrorCode::LimitExceeded);
        h.handle(
            Endpoint::Close,
            json!({"handle": a.handle}).to_string().as_bytes(),
        )
        .unwrap();
        // A make refused for its config returns its reservation: 4 + 6 still fit afterwards.
        assert_eq!(
            make(&h, 6, json!({"config": {"dim": 0}})).unwrap_err().code,
            ErrorCode::InvalidConfig
        );
        make(&h, 6, json!({})).unwrap();
    }

    #[test] // --max-step-work bounds envs × substeps × iterations (the test task counts one unit per env).
    fn step_work_limit() {
        let h = handler(ServerLimits {
            max_step_work: 4,
            ..Default::default()
        });
        make(&h, 4, json!({})).unwrap();
        let e = make(&h, 5, json!({})).unwrap_err();
        assert_eq!(e.code, ErrorCode::LimitExceeded);
        assert!(e.message.contains("--max-step-work"), "{}", e.message);
        let info: InfoReply = serde_json::from_slice(&h.handle(Endpoint::Info, b"").unwrap()).unwrap();
        assert_eq!(info.envs, 4, "the refused batch is not kept");
    }

    #[test] // Beyond --max-pending-requests a request is `busy`; a finished one frees its place.
    fn pending_requests_are_bounded() {
        let h = handler(ServerLimits {
            max_pending_requests: 2,
            ..Default::default()
        });
        let a = h.admit().unwrap();
        let _b = h.admit().unwrap();
        let busy = h.admit().err().unwrap();
        assert_eq!(busy.code, ErrorCode::Busy);
        assert!(
            busy.message.contains("--max-pending-requests"),
            "{}",
            busy.message
        );
        drop(a);
        assert!(h.admit().is_ok());
    }

    #[test] // Shutdown does not wait for a batch stuck in a step: close_all gives up after CLOSE_ALL_WAIT.
    fn close_all_does_not_wait_for_a_stuck_batch() {
        let (open, gate) = std::sync::mpsc::channel();
        let pool = Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap());
        let h = Arc::new(Handler::new(
            "t",
            Box::new(GateFactory(Mutex::new(Some(gate)))),
            pool,
            ServerLimits::default(),
        ));
        let stuck = handle_from_hex(&make(&h, 1, json!({})).unwrap().handle).unwrap();
        make(&h, 1, json!({})).unwrap();
        let (h2, step) = (
            h.clone(),
            frame::encode_step_request(stuck, 1, 2, &[0.0; 2]).unwrap(),
        );
        let stepping = std::thread::spawn(move || h2.handle(Endpoint::Step, &step));
        std::thread::sleep(Duration::from_millis(50));
        let t0 = Instant::now();
        assert_eq!(
            h.close_all(),
            1,
            "the idle batch is closed, the stuck one skipped"
        );
        let waited = t0.elapsed();
        assert!(waited < CLOSE_ALL_WAIT + Duration::from_secs(1), "{waited:?}");
        open.send(()).unwrap();
        stepping.join().unwrap().ok();
    }

    #[test] // Handles of 100 batches are distinct and not small counters.
    fn handles_are_random() {
        let h = handler(ServerLimits {
            max_batches: 100,
            ..Default::default()
        });
        let hs: std::collections::HashSet<u64> = (0..100)
            .map(|_| handle_from_hex(&make(&h, 1, json!({})).unwrap().handle).unwrap())
            .collect();
        assert_eq!(hs.len(), 100);
        assert!(hs.iter().filter(|&&x| x < 1 << 32).count() < 5);
    }
}
