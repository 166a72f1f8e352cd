//! Same seeds, same bits: across thread counts and through configuration files.

mod common;

use common::{on_threads, sheared_state};
use jampipe::io::xyz;
use jampipe::physics::State;
use jampipe::physics::rd::{Rd, RdParams};

/// A run of several force chunks with a recorded trace, on `threads` threads.
fn run(threads: usize) -> (State, Vec<[u64; 3]>) {
    on_threads(threads, || {
        let mut sim = Rd::new(
            State::random(3000, 0.84, 21).unwrap(),
            RdParams {
                gdot: 1e-3,
                ..Default::default()
            },
        )
        .unwrap();
        let mut trace = Vec::new();
        for k in 0..400 {
            if let Some(o) = sim.step(k % 50 == 0).unwrap() {
                trace.push([o.energy.to_bits(), o.pressure.to_bits(), o.shear_stress.to_bits()]);
            }
        }
        let o = sim.observe().unwrap();
        trace.push([o.energy.to_bits(), o.pressure.to_bits(), o.shear_stress.to_bits()]);
        assert!(sim.list_builds() > 1, "the run must rebuild (and reorder) its list");
        (sim.into_state(), trace)
    })
}

#[test]
fn bit_identical_for_1_2_and_4_threads() {
    let (s1, t1) = run(1);
    for threads in [2, 4] {
        let (s, t) = run(threads);
        assert_eq!(t, t1, "trace differs on {threads} threads");
        assert_eq!(s, s1, "final state differs on {threads} threads");
    }
}

#[test]
fn xyz_round_trip_is_bit_exact() {
    let s = sheared_state(200, 0.85, 1e-2, 700, 22);
    assert!(s.gamma != 0.0 && s.gamma_total > 1.0, "exercise a remapped strain");
    let text = xyz::to_string(&s);
    let back = xyz::parse(&text, "round-trip").unwrap();
    let mut want = s.in_id_order();
    want.wrap_positions();
    assert_eq!(back, want);
    assert_eq!(xyz::to_string(&back), text);
}

#[test]
fn rerun_from_a_written_file_continues_identically() {
    // Writing and reading a configuration loses nothing: continuing from the file gives
    // the same bits as continuing from the in-memory (wrapped, id-ordered) state.
    let s = sheared_state(100, 0.85, 1e-3, 300, 23);
    let mut mem = s.in_id_order();
    mem.wrap_positions();
    let file = xyz::parse(&xyz::to_string(&s), "f").unwrap();
    let go = |st: State| {
        let mut sim = Rd::new(
            st,
            RdParams {
                gdot: 1e-3,
                ..Default::default()
            },
        )
        .unwrap();
        for _ in 0..200 {
            sim.step(false).unwrap();
        }
        sim.into_state()
    };
    assert_eq!(go(mem), go(file));
}
