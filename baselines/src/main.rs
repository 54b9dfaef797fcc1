//! softrod-baselines: baseline policies, the thesis experiments and benchmarks.
fn main() {}
