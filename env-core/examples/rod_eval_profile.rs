//! Profiling driver: repeats one dynamics evaluation of the thesis rod (for `valgrind --tool=callgrind` or
//! `perf record`). `rod_eval_profile [6d|planar|pair] [calls]`
//! (`pair`: two planar evaluations in the lanes of one pass, the rod with and without gravity).

use softrod_core::math::Vec3;
use softrod_core::preset::Preset;
use softrod_core::rod::{Rod, RodTerms};
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let pass = args.get(1).map(String::as_str).unwrap_or("6d");
    let calls: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let rod = Preset::thesis().build_rod().expect("thesis rod");
    let n = rod.dof();
    let gravity = Vec3::new(0.0, 0.0, -9.81);
    let q: Vec<f64> = (0..n).map(|i| 0.5 / (i + 1) as f64).collect();
    let qd: Vec<f64> = (0..n).map(|i| 0.2 / (i + 1) as f64).collect();
    let mut terms = RodTerms::default();
    let mut other = RodTerms::default();
    let start = std::time::Instant::now();
    for _ in 0..calls {
        if pass == "planar" {
            rod.evaluate(black_box(&q), black_box(&qd), &gravity, &mut terms);
        } else if pass == "pair" {
            let (q, qd) = (black_box(&q[..]), black_box(&qd[..]));
            let outs = [&mut terms, &mut other];
            Rod::evaluate_planar_pair([&rod, &rod], [q, q], [qd, qd], [&gravity, &Vec3::zeros()], outs);
        } else {
            rod.evaluate_6d(black_box(&q), black_box(&qd), &gravity, &mut terms);
        }
        black_box(&terms);
    }
    let ns = start.elapsed().as_nanos() as f64 / calls as f64;
    println!(
        "{pass}: {ns:.0} ns per evaluation; M00 = {:e}",
        terms.mass[(0, 0)]
    );
}
