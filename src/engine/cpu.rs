//! The CPU time each stage cost. The process's CPU clock (all threads) is read whenever a
//! stage starts or ends, and the time between two readings is split equally among the
//! stages running then: they share one thread pool, each keeping it busy with its own
//! chain of parallel loops. With one stage at a time (`--jobs 1`) this is the exact
//! process time of the stage; before, every stage running at once was charged the whole
//! process's time, counting it several times over.

use super::sysinfo;
use std::sync::Mutex;

/// Splits the process's CPU time among the running stages.
pub(super) struct Accountant {
    inner: Mutex<Ledger>,
}

struct Ledger {
    /// The process's CPU seconds at the last reading.
    last: f64,
    /// Per slot: whether a stage holds it, and the CPU seconds charged to it so far.
    slots: Vec<Option<f64>>,
}

/// A running stage's place in the ledger.
pub(super) struct Slot(usize);

impl Accountant {
    pub(super) fn new() -> Accountant {
        Accountant {
            inner: Mutex::new(Ledger {
                last: sysinfo::cpu_seconds(),
                slots: Vec::new(),
            }),
        }
    }

    /// A stage starts: the time so far goes to those already running.
    pub(super) fn enter(&self) -> Slot {
        let mut l = self.inner.lock().unwrap();
        l.settle(sysinfo::cpu_seconds());
        match l.slots.iter().position(Option::is_none) {
            Some(i) => {
                l.slots[i] = Some(0.0);
                Slot(i)
            }
            None => {
                l.slots.push(Some(0.0));
                Slot(l.slots.len() - 1)
            }
        }
    }

    /// A stage ends: its CPU seconds.
    pub(super) fn leave(&self, slot: Slot) -> f64 {
        let mut l = self.inner.lock().unwrap();
        l.settle(sysinfo::cpu_seconds());
        l.slots[slot.0].take().expect("a slot is left once")
    }
}

impl Ledger {
    /// Charges the CPU time since the last reading equally to the stages running.
    fn settle(&mut self, now: f64) {
        let spent = (now - self.last).max(0.0);
        self.last = now;
        let running = self.slots.iter().filter(|s| s.is_some()).count();
        if running == 0 {
            return;
        }
        for s in self.slots.iter_mut().flatten() {
            *s += spent / running as f64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_is_split_among_the_stages_running_then() {
        let mut l = Ledger {
            last: 0.0,
            slots: vec![Some(0.0)],
        };
        l.settle(2.0); // one stage alone for 2 s
        l.slots.push(Some(0.0));
        l.settle(6.0); // two stages share 4 s
        assert_eq!(l.slots, vec![Some(4.0), Some(2.0)]);
        l.slots[0] = None;
        l.settle(7.0);
        assert_eq!(l.slots, vec![None, Some(3.0)]);
        l.slots[1] = None;
        l.settle(9.0); // nothing running: charged to nobody
        l.slots[1] = Some(0.0);
        l.settle(10.0);
        assert_eq!(l.slots, vec![None, Some(1.0)]);
    }

    #[test]
    fn a_lone_stage_gets_the_process_time() {
        let a = Accountant::new();
        let slot = a.enter();
        let t0 = sysinfo::cpu_seconds();
        let mut x = 0.0f64;
        while sysinfo::cpu_seconds() - t0 < 0.05 {
            x = (x + 1.0).sqrt();
        }
        let cpu = a.leave(slot);
        assert!(x > 0.0);
        assert!(cpu >= 0.05, "{cpu}");
    }
}
