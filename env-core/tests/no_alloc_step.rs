//! Guards: `FixedStepper::step` does no heap allocation once built (every scheme, any Newton count),
//! checked with a counting global allocator that only counts on the thread under test.
#![allow(unsafe_code)] // a GlobalAlloc impl is unsafe by definition; it only forwards to System.

use softrod_core::integrate::{FixedStepper, Predictor, Scheme, StepperConfig};
use softrod_core::system::{SecondOrderSystem, SystemError};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwards the caller's layout unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Two coupled nonlinear pendulums (4 dof would do as well; 2 keeps the test small), no allocation inside.
struct Coupled;

impl SecondOrderSystem for Coupled {
    fn dof(&self) -> usize {
        2
    }
    fn acceleration(&mut self, _t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        qdd[0] = -20.0 * q[0].sin() - 5.0 * (q[0] - q[1]) - 0.3 * qd[0];
        qdd[1] = -20.0 * q[1].sin() - 5.0 * (q[1] - q[0]) - 0.3 * qd[1];
        Ok(())
    }
    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        m.copy_from_slice(&[1.0, 0.0, 0.0, 1.0]);
        k.copy_from_slice(&[25.0, -5.0, -5.0, 25.0]);
        d.copy_from_slice(&[0.3, 0.0, 0.0, 0.3]);
    }
}

#[test]
fn step_does_not_allocate() {
    for scheme in [Scheme::TrBdf2, Scheme::Sdirk2, Scheme::RosenbrockEuler] {
        for (newton_iterations, predictor) in [
            (1, Predictor::Explicit),
            (3, Predictor::Explicit),
            (1, Predictor::Linearized),
        ] {
            let mut stepper = FixedStepper::new(
                2,
                StepperConfig {
                    scheme,
                    newton_iterations,
                    predictor,
                },
            )
            .unwrap();
            let mut sys = Coupled;
            let (mut q, mut v) = ([0.5, -0.2], [0.0, 0.0]);
            COUNTING.with(|c| c.set(true));
            for i in 0..200 {
                if i % 7 == 0 {
                    stepper.invalidate();
                }
                stepper
                    .step(&mut sys, i as f64 * 0.005, 0.005, &mut q, &mut v)
                    .unwrap();
            }
            COUNTING.with(|c| c.set(false));
            assert_eq!(
                ALLOCATIONS.load(Ordering::Relaxed),
                0,
                "{scheme:?}, {newton_iterations} iterations"
            );
            assert!(q.iter().chain(&v).all(|x| x.is_finite()));
        }
    }
}
