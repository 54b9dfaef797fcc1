//! softrod-server: softrod batches served over Zenoh (see `docs/protocol.md`).
