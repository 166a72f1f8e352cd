//! Progress display of a run: one bar per running stage on a terminal, or log lines when
//! output goes to a file.

use super::task::Task;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::Write;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Progress display: one bar per running stage on a terminal, or log lines (a start line,
/// one every 30 s, and an end line) when output goes to a file.
pub struct Bars {
    multi: Option<MultiProgress>,
}

/// Seconds between progress lines in log mode.
const LOG_EVERY: Duration = Duration::from_secs(30);

pub struct Bar<'a> {
    bars: &'a Bars,
    bar: Option<ProgressBar>,
    label: String,
    /// Whether the stage's length is known (a relaxation's is estimated as it goes).
    known: bool,
    last_log: Mutex<Instant>,
    started: Instant,
}

impl Bars {
    pub fn new(bars: bool) -> Bars {
        Bars {
            multi: bars.then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr())),
        }
    }

    pub fn log(&self, line: &str) {
        match &self.multi {
            Some(m) => {
                let _ = m.println(line);
            }
            // A closed stdout (`| head`) must not stop a run: the line is dropped.
            None => {
                let _ = writeln!(std::io::stdout(), "{line}");
            }
        }
    }

    pub fn start(&self, stage: &dyn Task) -> Bar<'_> {
        let (steps, known) = stage.planned_steps();
        let bar = self.multi.as_ref().map(|m| {
            let b = m.add(ProgressBar::new(steps.max(1)));
            b.set_style(
                ProgressStyle::with_template("{bar:30} {percent:>3}% {msg} ({eta} left)").expect("a valid template"),
            );
            b.set_message(stage.label().to_string());
            b
        });
        if bar.is_none() {
            self.log(&format!(
                "start {} [{}], {steps} steps",
                stage.label(),
                stage.key().short()
            ));
        }
        Bar {
            bars: self,
            bar,
            label: stage.label().to_string(),
            known,
            last_log: Mutex::new(Instant::now()),
            started: Instant::now(),
        }
    }
}

impl Bar<'_> {
    pub fn set(&self, done: u64, total: u64) {
        match &self.bar {
            Some(b) => {
                b.set_length(total.max(1));
                b.set_position(done);
            }
            None => {
                let mut last = self.last_log.lock().unwrap();
                if last.elapsed() >= LOG_EVERY && done < total {
                    *last = Instant::now();
                    let frac = done as f64 / total as f64;
                    let elapsed = self.started.elapsed().as_secs_f64();
                    let eta = if frac > 0.0 {
                        elapsed * (1.0 - frac) / frac
                    } else {
                        f64::NAN
                    };
                    self.bars.log(&format!(
                        "  {} {:.1}% ({done} of {}{total} steps), about {eta:.0} s left",
                        self.label,
                        100.0 * frac,
                        if self.known { "" } else { "about " }
                    ));
                }
            }
        }
    }

    pub fn finish(&self, line: &str) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        self.bars.log(line);
    }
}
