//! What the machine was doing and what it is: the 1-minute load average (before and after a run) and the
//! CPU model and core count, so that every figure carries the conditions it was taken under.

use serde::Serialize;

/// The CPU the benchmark ran on.
#[derive(Debug, Clone, Serialize)]
pub struct Cpu {
    /// `model name` of the first processor in `/proc/cpuinfo` (`"unknown"` where it is not readable).
    pub model_name: String,
    /// Logical cores available to this process.
    pub cores: usize,
}

/// The CPU of this machine.
pub fn cpu() -> Cpu {
    let model_name = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| cpu_model_name(&text))
        .unwrap_or_else(|| "unknown".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    Cpu { model_name, cores }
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

    #[test] // On Linux both are readable and sane.
    fn reads_this_machine() {
        let load = load_average_1min().expect("/proc/loadavg");
        assert!(load.is_finite() && load >= 0.0);
        assert!(cpu().cores >= 1);
    }
}
