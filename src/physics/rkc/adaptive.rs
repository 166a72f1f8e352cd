//! RKC steps whose length follows the local error (Sommeijer, Shampine & Verwer 1997,
//! section 3), for slow shear: between plastic events the disks move smoothly and a step
//! can be hundreds of dt long; during one the error estimate shortens it.
//!
//! The local error of a step y_n -> y_{n+1} of length h is estimated, with no extra force
//! evaluation, from both ends and their rates:
//!   est = (4/5) (y_n - y_{n+1}) + (2/5) h (F(y_n) + F(y_{n+1})),
//! and F(y_{n+1}) is the next step's F(y_n) (first same as last). Its size is the largest
//! over the disks, against the tolerance times the state's overlap scale:
//! err = max_i |est_i| / (tolerance * sqrt(2E/N_c)), the RMS overlap of the contacts at
//! the step's start (see [`super::control::overlap_scale`]). The largest disk, not the RMS over the
//! 2N coordinates, so that a plastic event of a few dozen disks is held to the same
//! accuracy at every N (an RMS dilutes it by sqrt(N_event / N)); relative to the overlaps,
//! which set p and sigma, so that the tolerance tightens as they shrink with gdot. A
//! relaxation ([`Norm::Step`]) measures it against the step's own largest displacement
//! instead: err = max_i |est_i| / (tolerance * max_i |d_i|), so that the step grows as the
//! decay slows (the late exponential near phi_J) and shrinks where contacts change. A step
//! with err > 1 is rejected and made again shorter, and an accepted one sets the next
//! length, both by h * 0.8 err^(-1/3) within a factor 0.1 to 10 (the elementary
//! controller; the paper's predictive one, with (h / h_prev) err_prev^(1/3) / err^(2/3),
//! took 1.2 to 1.4 times the force evaluations here: sheared N = 1024, phi = 0.83, gdot =
//! 1e-5, tolerance 1e-5 and 1e-6, with 17 % and 30 % of the steps rejected against 5 %
//! and 14 %, since the error of these steps jumps with the network, not smoothly with h).
//!
//! Steps are whole multiples of a unit dt, so that they land exactly on every sample,
//! snapshot and segment boundary (the caller's `left`), and a step of one unit is always
//! accepted: it is the fixed-step protocol's own step. The stiffest rate, which sets the
//! stage count, is estimated (Lanczos) on a run's first step, after every rejection (a
//! network stiffer than the estimate makes the stiffest mode grow until the error
//! estimate sees it), and otherwise after [`RATE_CHECK_EVERY`] accepted steps and
//! [`RATE_CHECK_TIME`] tau_0; the stages cover [`super::RATE_MARGIN`] times it.

use super::super::force::{CHUNK, Observables, Sums, chunk_forces};
use super::super::integrator::{Largest, MAX_STEP_DISPLACEMENT};
use super::coefficients::Coefficients;
pub use super::control::{
    Control, MAX_GROWTH, MIN_SHRINK, Memory, Norm, SAFETY, SCALE_FLOOR, STEP_FLOOR, SUSPECT_ERROR,
};
use super::{K_D, Pair, Pass, RATE_CHECK_EVERY, RATE_CHECK_TIME, Rkc};
use crate::Result;
use rayon::prelude::*;

/// An accepted step: its length in units, and the observables of the state it reached
/// when they were asked for.
pub struct Taken {
    pub units: u64,
    pub observables: Option<Observables>,
}

/// The end of an attempt: the rates there, the largest error estimate of a disk and how
/// far the disks are from the list's reference positions.
#[derive(Clone, Copy, Default)]
struct End {
    sums: Sums,
    /// Largest |est_i|^2 over the disks.
    error_sq: Largest,
    /// Largest squared displacement of the step apart from the affine flow (see
    /// [`Rkc::nonaffine_step`]).
    step_sq: Largest,
    moved_sq: Largest,
}

impl Rkc {
    /// The memory of a controlled run, to carry into the next segment.
    pub fn memory(&self) -> Memory {
        Memory {
            rate: self.rate,
            since_estimate: self.since_estimate,
            ..self.control
        }
    }

    /// Continues a controlled run from `m` (a segment's start).
    pub fn resume(&mut self, m: Memory) {
        self.control = m;
        self.rate = m.rate;
        // Controlled runs are not guarded: their rate is the estimate with its margin
        // (kept for the error messages).
        self.estimate = m.rate / super::RATE_MARGIN;
        self.since_estimate = m.since_estimate;
    }

    /// The rates F(y) at the current state into `f0` (one force evaluation) and its
    /// overlap scale; with `record`, the observables there.
    ///
    /// Errors: a non-finite position.
    pub fn prime(&mut self, record: bool) -> Result<Option<Observables>> {
        if self.core.rebuild_due {
            self.rebuild(true, self.skin.max(3.0 * self.core.last_step_displacement))?;
        }
        self.core.evaluations += 1;
        let s = &self.core.state;
        let (g, p, nl, gdot) = (s.geometry(), s.particles(), &self.core.nl, self.gdot);
        let parts: Vec<Sums> = (self.f0.x.par_chunks_mut(CHUNK))
            .zip(self.f0.y.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (f0x, f0y))| {
                // The energy always: it sets the error scale of the next step.
                let sums = chunk_forces::<true>(c, &g, &p, nl, f0x, f0y);
                for k in 0..f0x.len() {
                    f0x[k] = f0x[k] / K_D + gdot * p.y[c * CHUNK + k];
                    f0y[k] /= K_D;
                }
                sums
            })
            .collect();
        self.f0_current = true;
        let sums = parts.into_iter().fold(Sums::default(), Sums::plus);
        self.overlap_scale = super::control::overlap_scale(sums.energy(), sums.contacts());
        Ok(record.then(|| sums.observables(s.l)))
    }

    /// One accepted step of at most `left` units (rejected attempts are made again
    /// shorter); `observe_end(units)` says whether the observables of the state it
    /// reaches are wanted.
    ///
    /// Errors: unstable dynamics (non-finite positions, a disk moving more than
    /// [`MAX_STEP_DISPLACEMENT`] in one step).
    pub fn controlled_step(&mut self, c: &Control, left: u64, observe_end: impl Fn(u64) -> bool) -> Result<Taken> {
        if self.f1.x.len() != self.core.state.n() {
            self.f1 = Pair::zeros(self.core.state.n());
        }
        let mut proposal = self.control.proposal;
        loop {
            if self.core.rebuild_due || !self.f0_current {
                self.prime(false)?;
            }
            let due = self
                .since_estimate
                .is_none_or(|(steps, time)| steps >= RATE_CHECK_EVERY && time >= RATE_CHECK_TIME);
            if due {
                self.estimate_rate();
                self.since_estimate = Some((0, 0.0));
            }
            let wanted = c.units(proposal, self.rate, u64::MAX);
            let units = wanted.min(left.max(1));
            let h = units as f64 * c.dt;
            let (co, below) = self.coefficients_for(h)?;
            self.last_stages = co.stages;
            let end = self.attempt(h, &co)?;
            self.coefficients = Some((co, below));
            let step = end.step_sq.value().sqrt();
            let scale = match c.norm {
                Norm::Overlap => self.overlap_scale,
                Norm::Step => step.max(STEP_FLOOR),
            };
            let err = end.error_sq.value().sqrt() / (c.tolerance * scale);
            if !(err <= 1.0) && units > 1 {
                self.control.rejected += 1;
                // A stage count too small for the network makes the stiffest mode grow
                // by a factor each step, soon far past the tolerance: then the estimate is
                // made again (a rejection near the tolerance is the accuracy's).
                if !(err <= SUSPECT_ERROR) {
                    self.since_estimate = None;
                }
                proposal = Control::after_reject(h, if err.is_finite() { err } else { 1e30 });
                continue;
            }
            if !(step <= MAX_STEP_DISPLACEMENT) {
                return Err(self.unstable(&format!("a particle moved {step:.3} small diameters in one step")));
            }
            let next = c.after_accept(proposal, h, err, units < wanted);
            self.accept(&end, step, h);
            self.overlap_scale = super::control::overlap_scale(end.sums.energy(), end.sums.contacts());
            self.control = Memory {
                proposal: next,
                accepted: self.control.accepted + 1,
                ..self.control
            };
            return Ok(Taken {
                units,
                observables: observe_end(units).then(|| end.sums.observables(self.core.state.l)),
            });
        }
    }

    /// The stages of a step of h from the rates in `f0`, and the rates at its end into
    /// `f1` with the error estimate; the final displacement is left in `now`.
    fn attempt(&mut self, h: f64, c: &Coefficients) -> Result<End> {
        let step = match self.try_attempt(h, c) {
            Ok(end) => return Ok(end),
            Err(super::LeftList { step }) => step,
        };
        // Rebuilt at the start positions without reordering, so f0 stays aligned.
        self.rebuild(false, self.skin.max(3.0 * step + 10.0 * h * self.gdot))?;
        self.try_attempt(h, c)
            .map_err(|_| self.unstable("a stage left the neighbour list's range right after a build"))
    }

    fn try_attempt(&mut self, h: f64, c: &Coefficients) -> std::result::Result<End, super::LeftList> {
        let first = self.first_from_rates(h * c.mu_tilde[1]);
        self.within_list(&first, c.c[1] * h)?;
        for j in 2..=c.stages {
            self.core.evaluations += 1;
            let k = [c.mu[j], c.nu[j], h * c.mu_tilde[j], h * c.gamma_tilde[j]];
            let pass = self.stage::<false>(k, c.c[j - 1] * h, c.c[j] * h);
            std::mem::swap(&mut self.now, &mut self.before);
            self.within_list(&pass, c.c[j] * h)?;
        }
        self.core.evaluations += 1;
        let end = self.end_rates(h);
        if self
            .core
            .nl
            .is_valid(end.moved_sq.value(), self.core.state.gamma_total + self.gdot * h)
        {
            Ok(end)
        } else {
            Err(super::LeftList {
                step: self.nonaffine_step(h),
            })
        }
    }

    /// Whether the stage in `now`, `elapsed` into the step, lies in the list's range: by a
    /// bound first (the start's distance from the list's reference, plus the stage's
    /// displacement, plus the affine shift of the farthest disk: its reference lies within
    /// a skin of the box), else disk by disk.
    fn within_list(&self, pass: &Pass, elapsed: f64) -> std::result::Result<(), super::LeftList> {
        let s = &self.core.state;
        let (nl, shift) = (&self.core.nl, self.gdot * elapsed);
        let gamma_total = s.gamma_total + shift;
        let bound = self.moved_sq.sqrt() + pass.step_sq.value().sqrt() + shift * (s.l + 1.0);
        if nl.is_valid(bound * bound, gamma_total) {
            return Ok(());
        }
        let d = &self.now.d;
        let exact = (0..s.n())
            .into_par_iter()
            .with_min_len(CHUNK)
            .fold(Largest::default, |mut m, i| {
                m.see(nl.displacement_sq(i, s.x[i] + d.x[i], s.y[i] + d.y[i], gamma_total));
                m
            })
            .reduce(Largest::default, Largest::merge);
        match nl.is_valid(exact.value(), gamma_total) {
            true => Ok(()),
            false => Err(super::LeftList {
                step: pass.step_sq.value().sqrt(),
            }),
        }
    }

    /// Stage 1 from the rates at the start: D_1 = (h mu~_1) F0 into `now`, D_0 = 0 into
    /// `before` (no force evaluation).
    fn first_from_rates(&mut self, h_mu: f64) -> Pass {
        let s = &self.core.state;
        let (p, fine) = (s.particles(), self.fine);
        let f0 = &self.f0;
        let now = &mut self.now;
        let rows = (now.d.x.par_chunks_mut(CHUNK))
            .zip(now.d.y.par_chunks_mut(CHUNK))
            .zip(now.at.x.par_chunks_mut(CHUNK).zip(now.at.y.par_chunks_mut(CHUNK)))
            .enumerate();
        let pass = rows
            .map(|(c, ((dx, dy), (ax, ay)))| {
                let r = c * CHUNK..c * CHUNK + dx.len();
                let (f0x, f0y) = (&f0.x[r.clone()], &f0.y[r.clone()]);
                let (base_x, base_y) = match fine {
                    true => (&p.lo_x[r.clone()], &p.lo_y[r.clone()]),
                    false => (&p.x[r.clone()], &p.y[r.clone()]),
                };
                let mut out = Pass::default();
                for k in 0..dx.len() {
                    dx[k] = h_mu * f0x[k];
                    dy[k] = h_mu * f0y[k];
                }
                for k in 0..dx.len() {
                    ax[k] = base_x[k] + dx[k];
                    ay[k] = base_y[k] + dy[k];
                }
                for k in 0..dx.len() {
                    out.step_sq.see(dx[k] * dx[k] + dy[k] * dy[k]);
                }
                out
            })
            .reduce(Pass::default, Pass::merge);
        self.before.d.x.fill(0.0);
        self.before.d.y.fill(0.0);
        pass
    }

    /// The rates at the step's end Y_s (in `now`) into `f1`, with the largest squared
    /// error estimate of a disk and the energy there (the next step's error scale).
    fn end_rates(&mut self, h: f64) -> End {
        let s = &self.core.state;
        let (nl, gdot) = (&self.core.nl, self.gdot);
        let g = super::super::geometry::LeesEdwards::new(s.l, s.gamma + gdot * h);
        let gt = s.gamma_total + gdot * h;
        let start = s.particles();
        let seen = self.now.at.seen_over(&start, self.fine);
        let (f0, d) = (&self.f0, &self.now.d);
        let parts: Vec<End> = (self.f1.x.par_chunks_mut(CHUNK))
            .zip(self.f1.y.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (f1x, f1y))| {
                let mut out = End {
                    sums: chunk_forces::<true>(c, &g, &seen, nl, f1x, f1y),
                    ..Default::default()
                };
                // The chunk's slices, and a loop per quantity, as in the stage passes.
                let r = c * CHUNK..c * CHUNK + f1x.len();
                let (x0, y0, f0x, f0y, dx, dy) = (
                    &start.x[r.clone()],
                    &start.y[r.clone()],
                    &f0.x[r.clone()],
                    &f0.y[r.clone()],
                    &d.x[r.clone()],
                    &d.y[r.clone()],
                );
                for k in 0..f1x.len() {
                    f1x[k] = f1x[k] / K_D + gdot * (y0[k] + dy[k]);
                    f1y[k] /= K_D;
                }
                for k in 0..f1x.len() {
                    let ex = 0.4 * h * (f0x[k] + f1x[k]) - 0.8 * dx[k];
                    let ey = 0.4 * h * (f0y[k] + f1y[k]) - 0.8 * dy[k];
                    out.error_sq.see(ex * ex + ey * ey);
                }
                let shift = gdot * h;
                for k in 0..f1x.len() {
                    let ux = dx[k] - shift * (y0[k] + 0.5 * dy[k]);
                    out.step_sq.see(ux * ux + dy[k] * dy[k]);
                }
                for k in 0..f1x.len() {
                    out.moved_sq
                        .see(nl.displacement_sq(r.start + k, x0[k] + dx[k], y0[k] + dy[k], gt));
                }
                out
            })
            .collect();
        parts.into_iter().fold(End::default(), |a, b| End {
            sums: a.sums.plus(b.sums),
            error_sq: a.error_sq.merge(b.error_sq),
            step_sq: a.step_sq.merge(b.step_sq),
            moved_sq: a.moved_sq.merge(b.moved_sq),
        })
    }

    /// The largest displacement in the last attempt of length h apart from the affine
    /// flow (which moves far disks far in a long step at no cost to accuracy).
    fn nonaffine_step(&self, h: f64) -> f64 {
        let (y, d, shift) = (&self.core.state.y, &self.now.d, self.gdot * h);
        (y.par_chunks(CHUNK).enumerate())
            .map(|(c, y)| {
                let mut m = Largest::default();
                for (k, &y) in y.iter().enumerate() {
                    let i = c * CHUNK + k;
                    let ux = d.x[i] - shift * (y + 0.5 * d.y[i]);
                    m.see(ux * ux + d.y[i] * d.y[i]);
                }
                m
            })
            .reduce(Largest::default, Largest::merge)
            .value()
            .sqrt()
    }

    /// Takes the attempt: the disks move to its end, whose rates become the next start's.
    fn accept(&mut self, end: &End, step: f64, h: f64) {
        self.move_to_last_stage();
        std::mem::swap(&mut self.f0, &mut self.f1);
        self.f0_current = true;
        self.core.last_step_displacement = step;
        self.moved_sq = end.moved_sq.value();
        let strain = self.gdot * h;
        let (gamma, gamma_total) = (self.core.state.gamma + strain, self.core.state.gamma_total + strain);
        self.core.finish_step(gamma, gamma_total);
        let ahead = end.moved_sq.value().sqrt() + 2.0 * step;
        self.core.rebuild_due = !self.core.nl.is_valid(ahead * ahead, gamma_total + 2.0 * strain);
        if let Some((steps, time)) = &mut self.since_estimate {
            *steps += 1;
            *time += h;
        }
    }
}
