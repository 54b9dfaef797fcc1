//! What the machine was doing and what it is: the 1-minute load average (before and after a run), the share
//! of CPU time the hypervisor gave to other guests during it (steal) and the share other processes used,
//! probes of the clock the guest gets (one dependent addition) and of the cores' throughput (additions side
//! by side, on one thread and on two), the CPU model, core count and vector extensions, and [`judge`], the
//! verdict on whether a run's figures stand. On a shared virtual machine the load average can read 1 while a
//! third of the cores' time is stolen, or while the host's contention halves the speed with no steal at all:
//! none of these alone calls a figure a figure.

use rustix::time::ClockId;
use serde::Serialize;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Additions in the chain [`dependent_add_ns`] times.
const CHAIN_ADDS: u64 = 20_000_000;
/// Independent accumulators of [`independent_add_ns`]: more than a core's adders can keep in flight.
const ACCUMULATORS: usize = 16;
/// Rounds of [`independent_add_ns`] (each adds to every accumulator once).
const ACCUMULATOR_ROUNDS: u64 = 16_000_000;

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
/// [`CHAIN_ADDS`]: on one CPU model, the clock this guest is getting right now. It does not follow the figures
/// in either direction: they have run 1.5–2.4× slower with this only 10–20 % up (2026-12-21), and it has
/// moved by 16–18 % within runs whose 6-D and planar figures stayed within 3 % (2026-12-22). So it is
/// recorded, and [`judge`] does not judge by it.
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
    ns_per_add(ACCUMULATOR_ROUNDS * ACCUMULATORS as u64, side_by_side_adds)
}

/// [`independent_add_ns`] on two threads at once, each timing its own additions (ns, the slower thread's):
/// about the one-thread figure when the guest's two cores are two physical cores, and up to twice it when
/// the host runs them on the two hardware threads of one core, where a two-thread batch gets about one
/// core's work done, which no one-thread probe sees.
pub fn independent_add_two_threads_ns() -> f64 {
    let adds = ACCUMULATOR_ROUNDS * ACCUMULATORS as u64;
    let barrier = std::sync::Barrier::new(2);
    let timed = || {
        barrier.wait();
        ns_per_add(adds, side_by_side_adds)
    };
    std::thread::scope(|scope| {
        let other = scope.spawn(timed);
        let mine = timed();
        mine.max(other.join().expect("the probe thread does not panic"))
    })
}

/// How long [`wake_both_cores`] keeps both cores busy.
const WAKE_S: f64 = 0.5;

/// Keeps both cores busy for [`WAKE_S`] before a run's first reading: after the second core sat idle, the
/// two-thread probe read 1.5–2× slow for a few hundred milliseconds (seen in every `--quick` run of
/// 2026-12-22 until this was added), which would have judged a quiet run by its first instant.
pub fn wake_both_cores() {
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < WAKE_S {
        black_box(independent_add_two_threads_ns());
    }
}

/// [`ACCUMULATOR_ROUNDS`] rounds of one addition to each of [`ACCUMULATORS`] accumulators.
fn side_by_side_adds() {
    let step = black_box(1e-9);
    let mut acc = black_box([1.0f64; ACCUMULATORS]);
    for _ in 0..ACCUMULATOR_ROUNDS {
        for a in &mut acc {
            *a += step;
        }
    }
    black_box(acc);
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
    /// Time this guest's processes and kernel ran: user, nice, system, irq and softirq.
    pub busy: u64,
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
        busy: counters[0] + counters[1] + counters[2] + counters[5] + counters[6],
        total: counters.iter().sum(),
    })
}

/// The CPU time this process (all its threads) has used so far, user and system, in clock ticks from
/// `/proc/self/stat` (`None` where it is not readable).
pub fn process_cpu_ticks() -> Option<u64> {
    parse_process_ticks(&std::fs::read_to_string("/proc/self/stat").ok()?)
}

/// The CPU time this process's threads have used so far (every thread's, those that have ended too), to the
/// nanosecond: `clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`.
pub fn process_cpu_time() -> Duration {
    clock(ClockId::ProcessCPUTime)
}

/// The reading of one of the kernel's clocks.
fn clock(id: ClockId) -> Duration {
    let t = rustix::time::clock_gettime(id);
    Duration::new(t.tv_sec.unsigned_abs(), t.tv_nsec.unsigned_abs() as u32)
}

/// `utime + stime` of a `/proc/<pid>/stat` line: fields 14 and 15, counted after the command name, which
/// is in parentheses and may itself hold spaces and parentheses.
fn parse_process_ticks(stat: &str) -> Option<u64> {
    let (_, rest) = stat.rsplit_once(')')?;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // `rest` starts at field 3 (the state): fields 14 and 15 are its 12th and 13th.
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// The share of the machine's CPU time that other processes than this one used between two readings of
/// [`cpu_times`] and [`process_cpu_ticks`] (`None` if no time passed): what the load average cannot tell
/// apart from this process's own work. Tick rounding can put this process a tick above the machine's busy
/// time; that reads as zero.
pub fn others_fraction(before: (CpuTimes, u64), after: (CpuTimes, u64)) -> Option<f64> {
    let total = after.0.total.checked_sub(before.0.total)?;
    let busy = after.0.busy.checked_sub(before.0.busy)?;
    let own = after.1.checked_sub(before.1)?;
    (total > 0).then(|| busy.saturating_sub(own) as f64 / total as f64)
}

/// The share of the machine's CPU time stolen between two readings (`None` if no time passed).
pub fn steal_fraction(before: CpuTimes, after: CpuTimes) -> Option<f64> {
    let total = after.total.checked_sub(before.total)?;
    let steal = after.steal.checked_sub(before.steal)?;
    (total > 0).then(|| steal as f64 / total as f64)
}

/// The 1-minute load average above which a figure is not a figure (what the project's benchmarks require).
pub const LOAD_LIMIT: f64 = 1.5;
/// The share of stolen CPU time above which a run was slowed by the hypervisor.
pub const STEAL_LIMIT: f64 = 0.02;
/// The share of the machine's CPU time that other processes may use during a run ([`others_fraction`]):
/// 5 % is a tenth of a core on two cores.
pub const OTHERS_LIMIT: f64 = 0.05;
/// How far (max ÷ min − 1) a probe may move over a run before the run's figures stop being comparable.
pub const PROBE_SPREAD_LIMIT: f64 = 0.10;

/// The addition probes, read once (at the start of a run, of each round, at the end).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Probe {
    /// [`dependent_add_ns`].
    pub dependent_add_ns: f64,
    /// [`independent_add_ns`].
    pub independent_add_ns: f64,
    /// [`independent_add_two_threads_ns`].
    pub independent_add_two_threads_ns: f64,
}

impl Probe {
    /// Reads the three probes now (≈ 70 ms).
    pub fn read() -> Self {
        Probe {
            dependent_add_ns: dependent_add_ns(),
            independent_add_ns: independent_add_ns(),
            independent_add_two_threads_ns: independent_add_two_threads_ns(),
        }
    }
}

/// Whether a run's conditions let its figures stand, and why not.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Steadiness {
    /// No limit was crossed: the load stayed at or below [`LOAD_LIMIT`], the steal at or below
    /// [`STEAL_LIMIT`], other processes used at most [`OTHERS_LIMIT`], and neither throughput probe (one
    /// thread, two threads) moved by more than [`PROBE_SPREAD_LIMIT`] between its readings.
    pub steady: bool,
    /// One sentence per limit crossed (empty when steady).
    pub reasons: Vec<String>,
}

/// Judges a run by its load average before and after, its steal, the CPU share of other processes and its
/// probe readings (in time order; every reading counts, so a slow spell in the middle of a run shows even
/// when the ends agree). A missing load, steal or other-processes reading is a reason: what was not measured
/// does not clear a run. The dependent addition is not judged ([`dependent_add_ns`] says why).
pub fn judge(
    load: [Option<f64>; 2],
    steal: Option<f64>,
    others: Option<f64>,
    probes: &[Probe],
) -> Steadiness {
    let mut reasons = Vec::new();
    for (when, value) in ["before", "after"].iter().zip(load) {
        match value {
            Some(l) if l <= LOAD_LIMIT => {}
            Some(l) => reasons.push(format!("load average {l:.2} {when} the run, above {LOAD_LIMIT}")),
            None => reasons.push(format!("no load average {when} the run")),
        }
    }
    let mut share = |value: Option<f64>, limit: f64, what: &str, missing: &str| match value {
        Some(v) if v <= limit => {}
        Some(v) => reasons.push(format!(
            "{what} {:.1} % of the CPU time, above {:.0} %",
            100.0 * v,
            100.0 * limit
        )),
        None => reasons.push(missing.into()),
    };
    share(steal, STEAL_LIMIT, "the hypervisor stole", "no steal reading");
    share(
        others,
        OTHERS_LIMIT,
        "other processes used",
        "no reading of the other processes' CPU time",
    );
    let readings = [
        (
            "independent_add_ns",
            probes.iter().map(|p| p.independent_add_ns).collect::<Vec<_>>(),
        ),
        (
            "independent_add_two_threads_ns",
            probes.iter().map(|p| p.independent_add_two_threads_ns).collect(),
        ),
    ];
    for (name, values) in readings {
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !values.is_empty() && hi / lo - 1.0 > PROBE_SPREAD_LIMIT {
            reasons.push(format!(
                "{name} moved by {:.0} % over the run ({lo:.3}–{hi:.3} ns), above {:.0} %",
                100.0 * (hi / lo - 1.0),
                100.0 * PROBE_SPREAD_LIMIT
            ));
        }
    }
    Steadiness {
        steady: reasons.is_empty(),
        reasons,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards: the process's CPU time counts a thread that has ended: one that spun until its own CPU clock
    // read 20 ms adds at least that much.
    #[test]
    fn process_cpu_time_counts_every_thread() {
        let before = process_cpu_time();
        std::thread::spawn(|| {
            let mut x = 1.0f64;
            while clock(ClockId::ThreadCPUTime) < Duration::from_millis(20) {
                x = black_box(x * 1.000_000_1);
            }
        })
        .join()
        .unwrap();
        let spent = process_cpu_time() - before;
        assert!(spent >= Duration::from_millis(20), "{spent:?}");
    }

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

    #[test] // The `cpu` line's first eight counters (busy: user, nice, system, irq, softirq; steal the
            // eighth); a line without steal is refused.
    fn parses_proc_stat() {
        let text = "cpu  100 5 20 800 3 0 2 70 9 0\ncpu0 50 2 10 400 1 0 1 35 4 0\nintr 1\n";
        assert_eq!(
            parse_cpu_times(text),
            Some(CpuTimes {
                steal: 70,
                busy: 127,
                total: 1000
            })
        );
        assert_eq!(parse_cpu_times("cpu  1 2 3 4 5 6 7\n"), None);
        assert_eq!(parse_cpu_times("cpu0 1 2 3 4 5 6 7 8\n"), None);
        let (a, b) = (
            CpuTimes {
                steal: 70,
                busy: 127,
                total: 1000,
            },
            CpuTimes {
                steal: 95,
                busy: 177,
                total: 1100,
            },
        );
        assert_eq!(steal_fraction(a, b), Some(0.25));
        assert_eq!(steal_fraction(a, a), None);
        assert_eq!(steal_fraction(b, a), None);
        // 50 busy ticks in 100, 40 of them this process's: the others used 10 %; rounding that puts this
        // process above the machine reads as zero.
        assert_eq!(others_fraction((a, 500), (b, 540)), Some(0.1));
        assert_eq!(others_fraction((a, 500), (b, 551)), Some(0.0));
        assert_eq!(others_fraction((a, 500), (a, 500)), None);
    }

    #[test] // utime and stime are fields 14 and 15, counted after a command name with spaces and parentheses.
    fn parses_process_stat() {
        let line = "4242 (my (odd) cmd) S 1 4242 4242 0 -1 4194304 120 0 0 0 731 58 0 0 20 0 3 0 99 0 0\n";
        assert_eq!(parse_process_ticks(line), Some(731 + 58));
        assert_eq!(parse_process_ticks("4242 (cmd) S 1 2 3"), None);
        assert_eq!(parse_process_ticks("no parenthesis at all"), None);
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
        assert!(times.steal <= times.total && times.busy <= times.total);
        let own = process_cpu_ticks().expect("/proc/self/stat");
        assert!(own <= times.total, "{own} ticks of {}", times.total);
        // Any machine adds in well under 100 ns, and no addition takes no time.
        let add = dependent_add_ns();
        assert!(add > 0.0 && add < 100.0, "{add} ns");
        let side_by_side = independent_add_ns();
        assert!(side_by_side > 0.0 && side_by_side < 100.0, "{side_by_side} ns");
        let two_threads = independent_add_two_threads_ns();
        assert!(two_threads > 0.0 && two_threads < 100.0, "{two_threads} ns");
    }

    // Guards: each limit is judged on its own and named; the probes are judged over every reading (a slow
    // middle counts), at exactly the limit a run is steady, and a missing reading is a reason.
    #[test]
    fn judges_a_run_by_each_limit() {
        let probe = |d: f64, i: f64| Probe {
            dependent_add_ns: d,
            independent_add_ns: i,
            independent_add_two_threads_ns: i,
        };
        let quiet = [probe(1.0, 0.07), probe(1.0, 0.07)];
        let steady = judge([Some(0.2), Some(1.3)], Some(0.01), Some(0.0), &quiet);
        assert_eq!(
            steady,
            Steadiness {
                steady: true,
                reasons: vec![]
            }
        );
        let at_limits = [Some(LOAD_LIMIT), Some(LOAD_LIMIT)];
        assert!(judge(at_limits, Some(STEAL_LIMIT), Some(OTHERS_LIMIT), &quiet).steady);
        let busy = judge([Some(0.2), Some(0.2)], Some(0.0), Some(0.3), &quiet);
        assert_eq!(
            busy.reasons,
            vec!["other processes used 30.0 % of the CPU time, above 5 %"]
        );
        let loaded = judge([Some(0.2), Some(1.8)], Some(0.01), Some(0.0), &quiet);
        assert_eq!(loaded.reasons, vec!["load average 1.80 after the run, above 1.5"]);
        let stolen = judge([Some(0.2), Some(0.2)], Some(0.05), Some(0.0), &quiet);
        assert!(
            !stolen.steady && stolen.reasons[0].contains("stole 5.0 %"),
            "{stolen:?}"
        );
        // The ends agree; the middle reading is 60 % slower.
        let slow_middle = [probe(1.0, 0.07), probe(1.02, 0.112), probe(1.0, 0.07)];
        let moved = judge([Some(0.2), Some(0.2)], Some(0.0), Some(0.0), &slow_middle);
        assert_eq!(moved.reasons.len(), 2, "{moved:?}");
        assert!(
            moved.reasons[0].starts_with("independent_add_ns moved by 60 %"),
            "{moved:?}"
        );
        assert!(moved.reasons[1].starts_with("independent_add_two_threads_ns moved by 60 %"));
        // Only the dependent addition moved (by 18 %, as in runs with steady figures): not judged.
        let clock = [probe(0.94, 0.07), probe(1.11, 0.07)];
        assert!(judge([Some(0.2), Some(0.2)], Some(0.0), Some(0.0), &clock).steady);
        // Only the two-thread probe moved: the guest's cores shared one physical core for a while.
        let shared = [
            probe(1.0, 0.07),
            Probe {
                independent_add_two_threads_ns: 0.14,
                ..probe(1.0, 0.07)
            },
        ];
        let verdict = judge([Some(0.2), Some(0.2)], Some(0.0), Some(0.0), &shared);
        assert_eq!(verdict.reasons.len(), 1, "{verdict:?}");
        assert!(verdict.reasons[0].starts_with("independent_add_two_threads_ns moved by 100 %"));
        let unread = judge([None, Some(0.2)], None, None, &quiet);
        assert_eq!(
            unread.reasons,
            vec![
                "no load average before the run",
                "no steal reading",
                "no reading of the other processes' CPU time"
            ]
        );
    }
}
