//! What the machine was doing and what it is: the 1-minute load average (before and after a run), the share
//! of CPU time the hypervisor gave to other guests during it (steal), probes of the clock the guest gets (one
//! dependent addition) and of the core's throughput (additions side by side), and the CPU model, core count
//! and vector extensions, so that every figure carries the conditions it was taken under. On a shared
//! virtual machine the load average can read 1 while a third of the cores' time is stolen, or while the
//! host's contention halves the speed with no steal at all: none of these alone calls a figure a figure.

use serde::Serialize;
use std::hint::black_box;
use std::time::Instant;

/// Additions in the chain [`dependent_add_ns`] times.
const CHAIN_ADDS: u64 = 20_000_000;
/// Independent accumulators of [`independent_add_ns`]: more than a core's adders can keep in flight.
const ACCUMULATORS: usize = 16;
/// Rounds of [`independent_add_ns`] (each adds to every accumulator once).
const ACCUMULATOR_ROUNDS: u64 = 4_000_000;

/// The CPU the benchmark ran on.
#[derive(Debug, Clone, Serialize)]
pub struct Cpu {
    /// `model name` of the first processor in `/proc/cpuinfo` (`"unknown"` where it is not readable).
    pub model_name: String,
    /// Logical cores available to this process.
    pub cores: usize,
    /// The vector extensions the CPU has, of those that tell its generation apart (a virtual machine may
    /// report only a generic model name such as "AMD EPYC").
    pub simd: Vec<&'static str>,
}

/// The CPU of this machine.
pub fn cpu() -> Cpu {
    let model_name = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| cpu_model_name(&text))
        .unwrap_or_else(|| "unknown".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    Cpu {
        model_name,
        cores,
        simd: simd_extensions(),
    }
}

/// The detected vector extensions among SSE4.2, AVX, AVX2, FMA, AVX-512F and AVX-512VL.
fn simd_extensions() -> Vec<&'static str> {
    #[cfg(target_arch = "x86_64")]
    {
        let detected = [
            ("sse4.2", std::arch::is_x86_feature_detected!("sse4.2")),
            ("avx", std::arch::is_x86_feature_detected!("avx")),
            ("avx2", std::arch::is_x86_feature_detected!("avx2")),
            ("fma", std::arch::is_x86_feature_detected!("fma")),
            ("avx512f", std::arch::is_x86_feature_detected!("avx512f")),
            ("avx512vl", std::arch::is_x86_feature_detected!("avx512vl")),
        ];
        detected
            .iter()
            .filter(|(_, on)| *on)
            .map(|(name, _)| *name)
            .collect()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        Vec::new()
    }
}

/// The first `model name` value of a `/proc/cpuinfo` text.
fn cpu_model_name(cpuinfo: &str) -> Option<String> {
    cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// The 1-minute load average from `/proc/loadavg` (`None` where it is not readable).
pub fn load_average_1min() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|text| text.split_whitespace().next()?.parse().ok())
}

/// The time of one floating-point addition that waits on the one before (ns), from a chain of
/// [`CHAIN_ADDS`]: on one CPU model, the clock this guest is getting right now. It sees a slower clock, not
/// contention for the core's other resources: the rod figures have run 1.5–2.4× slower with this only 10–20 %
/// up. So a changed value condemns a run, and a steady one does not clear it.
pub fn dependent_add_ns() -> f64 {
    // Strict IEEE order: the compiler may neither reassociate nor vectorize the chain.
    let step = black_box(1e-9);
    let mut x = black_box(1.0f64);
    ns_per_add(CHAIN_ADDS, || {
        for _ in 0..CHAIN_ADDS {
            x += step;
        }
        black_box(x);
    })
}

/// The time per floating-point addition when [`ACCUMULATORS`] chains run side by side (ns): bound by how
/// many additions the core completes per cycle, not by their latency, so it slows when another thread on the
/// same physical core (the host's, on a virtual machine) competes for the adders, which
/// [`dependent_add_ns`] barely notices.
pub fn independent_add_ns() -> f64 {
    let step = black_box(1e-9);
    let mut acc = black_box([1.0f64; ACCUMULATORS]);
    ns_per_add(ACCUMULATOR_ROUNDS * ACCUMULATORS as u64, || {
        for _ in 0..ACCUMULATOR_ROUNDS {
            for a in &mut acc {
                *a += step;
            }
        }
        black_box(acc);
    })
}

/// Wall time of `run`, which performs `adds` additions, per addition (ns).
fn ns_per_add(adds: u64, run: impl FnOnce()) -> f64 {
    let start = Instant::now();
    run();
    start.elapsed().as_nanos() as f64 / adds as f64
}

/// The machine's cumulative CPU time from the `cpu` line of `/proc/stat`, in clock ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CpuTimes {
    /// Time the hypervisor ran other guests while this one had work (`steal`).
    pub steal: u64,
    /// All time: user, nice, system, idle, iowait, irq, softirq and steal (guest time is inside user and
    /// nice).
    pub total: u64,
}

/// The machine's CPU time so far (`None` where `/proc/stat` is not readable).
pub fn cpu_times() -> Option<CpuTimes> {
    parse_cpu_times(&std::fs::read_to_string("/proc/stat").ok()?)
}

/// The `cpu` line of a `/proc/stat` text: its first eight counters (older kernels without `steal`: `None`).
fn parse_cpu_times(stat: &str) -> Option<CpuTimes> {
    let line = stat
        .lines()
        .find(|l| l.split_whitespace().next() == Some("cpu"))?;
    let counters: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .take(8)
        .map(str::parse)
        .collect::<Result<_, _>>()
        .ok()?;
    (counters.len() == 8).then(|| CpuTimes {
        steal: counters[7],
        total: counters.iter().sum(),
    })
}

/// The share of the machine's CPU time stolen between two readings (`None` if no time passed).
pub fn steal_fraction(before: CpuTimes, after: CpuTimes) -> Option<f64> {
    let total = after.total.checked_sub(before.total)?;
    let steal = after.steal.checked_sub(before.steal)?;
    (total > 0).then(|| steal as f64 / total as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The model name is the value after the colon of the first `model name` line.
    fn parses_cpuinfo() {
        let text =
            "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) CPU @ 2.20GHz\n\
                    processor\t: 1\nmodel name\t: other\n";
        assert_eq!(
            cpu_model_name(text).as_deref(),
            Some("Intel(R) Xeon(R) CPU @ 2.20GHz")
        );
        assert_eq!(cpu_model_name("processor: 0\n"), None);
    }

    #[test] // The `cpu` line's first eight counters; steal is the eighth; a line without it is refused.
    fn parses_proc_stat() {
        let text = "cpu  100 5 20 800 3 0 2 70 9 0\ncpu0 50 2 10 400 1 0 1 35 4 0\nintr 1\n";
        assert_eq!(
            parse_cpu_times(text),
            Some(CpuTimes {
                steal: 70,
                total: 1000
            })
        );
        assert_eq!(parse_cpu_times("cpu  1 2 3 4 5 6 7\n"), None);
        assert_eq!(parse_cpu_times("cpu0 1 2 3 4 5 6 7 8\n"), None);
        let (a, b) = (
            CpuTimes {
                steal: 70,
                total: 1000,
            },
            CpuTimes {
                steal: 95,
                total: 1100,
            },
        );
        assert_eq!(steal_fraction(a, b), Some(0.25));
        assert_eq!(steal_fraction(a, a), None);
        assert_eq!(steal_fraction(b, a), None);
    }

    #[test] // On Linux all three are readable and sane.
    fn reads_this_machine() {
        let load = load_average_1min().expect("/proc/loadavg");
        assert!(load.is_finite() && load >= 0.0);
        let cpu = cpu();
        assert!(cpu.cores >= 1);
        // What the CPU reports to the kernel agrees: every detected extension is among the flags of
        // /proc/cpuinfo (spelled with an underscore there), and the extensions imply their predecessors.
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").expect("/proc/cpuinfo");
        let flags: Vec<&str> = cpuinfo
            .lines()
            .find(|l| l.starts_with("flags"))
            .map(|l| l.split_whitespace().collect())
            .unwrap_or_default();
        for ext in &cpu.simd {
            assert!(
                flags.contains(&ext.replace('.', "_").as_str()),
                "{ext} not in {flags:?}"
            );
        }
        let has = |e: &str| cpu.simd.contains(&e);
        assert!(!has("avx2") || has("avx"));
        assert!(!has("avx512vl") || has("avx512f"));
        let times = cpu_times().expect("/proc/stat");
        assert!(times.steal <= times.total);
        // Any machine adds in well under 100 ns, and no addition takes no time.
        let add = dependent_add_ns();
        assert!(add > 0.0 && add < 100.0, "{add} ns");
        let side_by_side = independent_add_ns();
        assert!(side_by_side > 0.0 && side_by_side < 100.0, "{side_by_side} ns");
    }
}
