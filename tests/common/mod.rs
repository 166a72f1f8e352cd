//! Helpers shared by the integration tests.
#![allow(dead_code)]

use jampipe::physics::State;
use jampipe::physics::rd::{Rd, RdParams};

/// A sheared dense state: random start relaxed and sheared by RD.
pub fn sheared_state(n: usize, phi: f64, gdot: f64, steps: u64, seed: u64) -> State {
    let mut sim = Rd::new(
        State::random(n, phi, seed).unwrap(),
        RdParams {
            gdot,
            ..Default::default()
        },
    )
    .unwrap();
    for _ in 0..steps {
        sim.step(false).unwrap();
    }
    sim.into_state()
}

/// Runs `f` on a rayon pool with `threads` threads.
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
