//! Wall-clock timing: the median over repetitions of a batch of calls, in nanoseconds per call.

use std::time::Instant;

/// Median time per call (ns) of `f`, over `reps` repetitions of `calls` back-to-back calls each
/// (one warm-up repetition first, not counted). The median resists the other processes on a shared machine.
pub fn median_ns_per_call(reps: usize, calls: usize, mut f: impl FnMut()) -> f64 {
    let calls = calls.max(1);
    for _ in 0..calls {
        f();
    }
    let mut samples: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let start = Instant::now();
            for _ in 0..calls {
                f();
            }
            start.elapsed().as_nanos() as f64 / calls as f64
        })
        .collect();
    median(&mut samples)
}

/// The median of `v` (the mean of the two middle values for an even count); `NaN` for an empty slice.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards: the median of odd and even counts (exact for these small integers).
    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }

    // Guards: a call that sleeps 1 ms is timed at ≥ 1 ms (sleep never returns early) and the count of calls
    // is 1 warm-up batch + reps × calls.
    #[test]
    fn timer_counts_calls_and_measures_a_sleep() {
        let mut n = 0;
        let t = median_ns_per_call(3, 2, || {
            n += 1;
            std::thread::sleep(std::time::Duration::from_millis(1));
        });
        assert_eq!(n, 2 + 3 * 2);
        assert!(t >= 1e6, "{t} ns");
    }
}
