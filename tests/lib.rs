//! End-to-end tests of softrod live in `tests/rust/*.rs` (Rust, across crates) and `tests/python/` (pytest).
