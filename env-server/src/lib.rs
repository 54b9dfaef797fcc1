//! softrod-server: batches of softrod environments served over Zenoh (byte-level spec in
//! `docs/protocol.md`).
//!
//! Layers, each testable alone: [`frame`] (pure binary encode/decode) and [`messages`] (JSON control
//! messages); [`handler`] (requests to replies, batches, limits, stats; no networking); [`serve`]
//! (the Zenoh queryables); [`config`] (flags and the Zenoh config); [`lifetime`] (when to stop); [`route`] (a router only, `--route-only`). [`factory`] is what the handler
//! makes batches from: the core registry ([`core_tasks`]) and/or the protocol test task
//! (`linear_env`, compiled only with the `test-task` feature, which the crate's own tests enable).

pub mod config;
pub mod core_tasks;
pub mod factory;
pub mod frame;
pub mod handler;
pub mod keys;
pub mod lifetime;
#[cfg(feature = "test-task")]
pub mod linear_env;
pub mod messages;
pub mod route;
pub mod serve;
