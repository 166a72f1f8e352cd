//! The two stage passes of an RKC step, each one sweep over the disks in fixed chunks:
//! the forces at a stage and, fused behind them while they are in cache, the recurrence
//! that makes the next stage.

use super::super::force::{CHUNK, chunk_forces};
use super::{K_D, Pass, Rkc, place};
use rayon::prelude::*;

impl Rkc {
    /// Stage 1: F0 = f(y) / k_d + gdot y xhat into `f0`, D_1 = (h mu~_1) F0 into `now`
    /// (Y_1 at `t1` into the step), D_0 = 0 into `before`.
    pub(super) fn first<const OBS: bool>(&mut self, h_mu: f64, t1: f64) -> Pass {
        let s = &self.core.state;
        let (g, p, nl, gdot) = (s.geometry(), s.particles(), &self.core.nl, self.gdot);
        let gt = s.gamma_total + gdot * t1;
        let rows = self
            .f0
            .x
            .par_chunks_mut(CHUNK)
            .zip(self.f0.y.par_chunks_mut(CHUNK))
            .zip(
                self.now
                    .d
                    .x
                    .par_chunks_mut(CHUNK)
                    .zip(self.now.d.y.par_chunks_mut(CHUNK)),
            )
            .zip(
                self.now
                    .at
                    .x
                    .par_chunks_mut(CHUNK)
                    .zip(self.now.at.y.par_chunks_mut(CHUNK)),
            )
            .enumerate();
        let fine = self.fine;
        // Collected and folded in chunk order, so the observables' sum does not depend on
        // the thread count.
        let parts: Vec<Pass> = rows
            .map(|(c, (((f0x, f0y), (dx, dy)), (lx, ly)))| {
                let len = f0x.len();
                let (mut fx, mut fy) = ([0.0; CHUNK], [0.0; CHUNK]);
                let sums = chunk_forces::<OBS>(c, &g, &p, nl, &mut fx[..len], &mut fy[..len]);
                let mut out = Pass {
                    sums,
                    ..Default::default()
                };
                for k in 0..len {
                    let i = c * CHUNK + k;
                    f0x[k] = fx[k] / K_D + gdot * p.y[i];
                    f0y[k] = fy[k] / K_D;
                    dx[k] = h_mu * f0x[k];
                    dy[k] = h_mu * f0y[k];
                    (lx[k], ly[k]) = place(fine, &p, i, dx[k], dy[k]);
                    out.step_sq.see(dx[k] * dx[k] + dy[k] * dy[k]);
                    out.moved_sq
                        .see(nl.displacement_sq(i, p.x[i] + dx[k], p.y[i] + dy[k], gt));
                }
                out
            })
            .collect();
        self.before.d.x.fill(0.0);
        self.before.d.y.fill(0.0);
        parts.into_iter().fold(Pass::default(), Pass::merge)
    }

    /// Stage j >= 2: the rate at Y_{j-1} (`now`, `t_prev` into the step), and
    /// D_j = mu D_{j-1} + nu D_{j-2} + (h mu~) F(Y_{j-1}) + (h gamma~) F0 into `before`
    /// (Y_j at `t_new` into the step).
    pub(super) fn stage<const EXACT: bool>(
        &mut self,
        [mu, nu, h_mu, h_gamma]: [f64; 4],
        t_prev: f64,
        t_new: f64,
    ) -> Pass {
        let s = &self.core.state;
        let (nl, gdot, fine) = (&self.core.nl, self.gdot, self.fine);
        let g = super::super::geometry::LeesEdwards::new(s.l, s.gamma + gdot * t_prev);
        let gt = s.gamma_total + gdot * t_new;
        let start = s.particles();
        let seen = self.now.at.seen_over(&start, fine);
        let (f0, now) = (&self.f0, &self.now.d);
        let rows = self
            .before
            .d
            .x
            .par_chunks_mut(CHUNK)
            .zip(self.before.d.y.par_chunks_mut(CHUNK))
            .zip(
                self.before
                    .at
                    .x
                    .par_chunks_mut(CHUNK)
                    .zip(self.before.at.y.par_chunks_mut(CHUNK)),
            )
            .enumerate();
        rows.map(|(c, ((dx, dy), (lx, ly)))| {
            let len = dx.len();
            let (mut fx, mut fy) = ([0.0; CHUNK], [0.0; CHUNK]);
            chunk_forces::<false>(c, &g, &seen, nl, &mut fx[..len], &mut fy[..len]);
            // The chunk's slices of every array, and one simple loop per array written, so
            // that each compiles bounds-check free and vectorised.
            let r = c * CHUNK..c * CHUNK + len;
            let (nx, ny, f0x, f0y, y0) = (
                &now.x[r.clone()],
                &now.y[r.clone()],
                &f0.x[r.clone()],
                &f0.y[r.clone()],
                &start.y[r.clone()],
            );
            for k in 0..len {
                let rate_x = fx[k] / K_D + gdot * (y0[k] + ny[k]);
                dx[k] = mu * nx[k] + nu * dx[k] + h_mu * rate_x + h_gamma * f0x[k];
            }
            for k in 0..len {
                dy[k] = mu * ny[k] + nu * dy[k] + h_mu * (fy[k] / K_D) + h_gamma * f0y[k];
            }
            let (base_x, base_y) = match fine {
                true => (&start.lo_x[r.clone()], &start.lo_y[r.clone()]),
                false => (&start.x[r.clone()], &start.y[r.clone()]),
            };
            for k in 0..len {
                lx[k] = base_x[k] + dx[k];
                ly[k] = base_y[k] + dy[k];
            }
            let mut out = Pass::default();
            for k in 0..len {
                out.step_sq.see(dx[k] * dx[k] + dy[k] * dy[k]);
            }
            if EXACT {
                for k in 0..len {
                    let i = r.start + k;
                    out.moved_sq
                        .see(nl.displacement_sq(i, start.x[i] + dx[k], start.y[i] + dy[k], gt));
                }
            }
            out
        })
        .reduce(Pass::default, Pass::merge)
    }
}
