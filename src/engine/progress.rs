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
    /// The study's line above the stages' bars (bar mode).
    study: Option<ProgressBar>,
    /// Nothing but failures and warnings (--quiet).
    quiet: bool,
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
    /// The step count at the first report (a resumed stage's checkpoint).
    first_done: std::sync::OnceLock<u64>,
}

impl Bars {
    pub fn new(bars: bool, quiet: bool) -> Bars {
        let multi = (bars && !quiet).then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()));
        let study = multi.as_ref().map(|m| {
            let b = m.add(ProgressBar::no_length());
            // wide_msg: cut to the terminal's width, so that a redraw leaves no fragments.
            b.set_style(ProgressStyle::with_template("{wide_msg}").expect("a valid template"));
            b
        });
        Bars { multi, study, quiet }
    }

    /// A line of the run's log (dropped with --quiet).
    pub fn log(&self, line: &str) {
        if !self.quiet {
            self.say(line);
        }
    }

    /// A line said even with --quiet (a failure).
    pub fn say(&self, line: &str) {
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

    /// Where the study stands: the line above the bars, or a log line.
    pub fn study(&self, tally: &Tally) {
        match &self.study {
            Some(b) => b.set_message(tally.line()),
            None => self.log(&tally.line()),
        }
    }

    pub fn start(&self, stage: &dyn Task) -> Bar<'_> {
        let (steps, known) = stage.planned_steps();
        let bar = self.multi.as_ref().map(|m| {
            let b = m.add(ProgressBar::new(steps.max(1)));
            b.set_style(
                ProgressStyle::with_template("{bar:20} {percent:>3}% {left}{wide_msg}")
                    .expect("a valid template")
                    .with_key("left", left),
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
            first_done: std::sync::OnceLock::new(),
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
                // The first count seen is where the stage resumed: the rate is this run's.
                let first = *self.first_done.get_or_init(|| done);
                if last.elapsed() >= LOG_EVERY && done < total {
                    *last = Instant::now();
                    let rate = (done - first.min(done)) as f64 / self.started.elapsed().as_secs_f64();
                    let left = if rate > 0.0 {
                        format!(", about {} left", duration((total - done) as f64 / rate))
                    } else {
                        String::new()
                    };
                    self.bars.log(&format!(
                        "  {} {:.1}% ({done} of {}{total} steps, {rate:.0} steps/s){left}",
                        self.label,
                        100.0 * done as f64 / total as f64,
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

    /// As [`Bar::finish`], for a line said even with --quiet.
    pub fn fail(&self, line: &str) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        self.bars.say(line);
    }
}

/// The study's count: stages and planned work (particle-steps, guessed for
/// relaxations) this run has to do and has done, for its overall ETA.
#[derive(Debug)]
pub struct Tally {
    stages: usize,
    done: usize,
    work: f64,
    work_done: f64,
    started: Instant,
}

impl Tally {
    pub fn new(stages: usize, work: f64) -> Tally {
        Tally {
            stages,
            done: 0,
            work,
            work_done: 0.0,
            started: Instant::now(),
        }
    }

    /// A stage of `work` is over (done, failed or done by another process).
    pub fn finished(&mut self, work: f64) {
        self.done += 1;
        self.work_done += work;
    }

    /// A stage of `work` will not run (below a failure).
    pub fn dropped(&mut self, work: f64) {
        self.stages = self.stages.saturating_sub(1);
        self.work -= work;
    }

    /// "study: 3 of 12 stages (25 % of the work), about 4 min left".
    pub fn line(&self) -> String {
        self.line_at(self.started.elapsed().as_secs_f64())
    }

    /// The line after `elapsed` seconds.
    fn line_at(&self, elapsed: f64) -> String {
        let frac = if self.work > 0.0 {
            (self.work_done / self.work).min(1.0)
        } else {
            1.0
        };
        let left = match frac {
            f if f >= 1.0 || self.done >= self.stages => String::new(),
            // Said once the rate means something: a twentieth of the work and 5 s done.
            f if f >= 0.05 && elapsed >= 5.0 => format!(", about {} left", duration(elapsed * (1.0 - f) / f)),
            _ => String::new(),
        };
        // Stages finished by other processes can outnumber what this one planned.
        format!(
            "study: {} of {} stages ({:.0} % of the work){left}",
            self.done.min(self.stages),
            self.stages,
            100.0 * frac.min(1.0)
        )
    }
}

/// "3 min left " once a stage has a rate to tell (some steps done, 2 s spent), else
/// nothing: an estimate from no progress is a guess.
fn left(state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write) {
    if state.pos() > 0 && state.elapsed().as_secs_f64() >= 2.0 {
        let _ = write!(w, "{} left ", duration(state.eta().as_secs_f64()));
    }
}

/// 42 s, 7 min, 3.2 h.
fn duration(seconds: f64) -> String {
    match seconds {
        s if s < 90.0 => format!("{s:.0} s"),
        s if s < 5400.0 => format!("{:.0} min", s / 60.0),
        s => format!("{:.1} h", s / 3600.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_study_line_counts_stages_and_work() {
        let mut t = Tally::new(4, 100.0);
        assert_eq!(t.line(), "study: 0 of 4 stages (0 % of the work)");
        t.finished(25.0);
        // No estimate until the rate means something (5 s), then one.
        assert_eq!(t.line_at(1.0), "study: 1 of 4 stages (25 % of the work)");
        assert_eq!(
            t.line_at(10.0),
            "study: 1 of 4 stages (25 % of the work), about 30 s left"
        );
        t.dropped(50.0);
        t.finished(25.0);
        assert_eq!(t.line(), "study: 2 of 3 stages (100 % of the work)");
        // Finished by other processes beyond this one's plan: never past the total.
        for _ in 0..3 {
            t.finished(25.0);
        }
        assert_eq!(t.line(), "study: 3 of 3 stages (100 % of the work)");
        assert_eq!(duration(42.0), "42 s");
        assert_eq!(duration(600.0), "10 min");
        assert_eq!(duration(3.0 * 3600.0), "3.0 h");
    }
}
