//! The damped second-order Runge-Kutta-Chebyshev method (Sommeijer, Shampine & Verwer
//! 1997, "RKC: an explicit solver for parabolic PDEs"; van der Houwen & Sommeijer 1980).
//!
//! With s stages and damping eps, one step of y' = F(y) is
//!   Y_0 = y, Y_1 = y + mu~_1 h F(Y_0),
//!   Y_j = (1 - mu_j - nu_j) y + mu_j Y_{j-1} + nu_j Y_{j-2} + mu~_j h F(Y_{j-1}) + gamma~_j h F(Y_0),
//!   y_next = Y_s,
//! whose linear amplification R_s(z) = a_s + b_s T_s(w0 + w1 z) (T_s the Chebyshev
//! polynomial) is second-order accurate at z -> 0 and bounded by 1 - O(eps) in modulus
//! wherever w0 + w1 z stays in [-1, 1]: on the real interval [-beta(s), 0] with
//! beta(s) = (1 + w0) / w1, about 0.65 s^2 (0.49 s^2 at s = 2). One step of s force evaluations thus
//! covers h lambda_max up to 0.65 s^2, where Heun covers 2 per two evaluations.

/// Damping of the Chebyshev polynomial (the standard choice): a stiff mode is reduced by
/// a factor of about 1 - eps / 3 per step (0.95), at the cost of 2 eps / 15 of the
/// interval.
pub const DAMPING: f64 = 2.0 / 13.0;

/// Fewest stages (two stages is the smallest second-order member).
pub const MIN_STAGES: usize = 2;
/// Most stages: beyond this the round-off of the recurrence grows (Verwer 1996) and a
/// step this long is never needed at the relaxations' h lambda_max.
pub const MAX_STAGES: usize = 250;

/// The coefficients of one s-stage step; index j = 1..=s (index 0 unused).
#[derive(Clone, Debug)]
pub struct Coefficients {
    pub stages: usize,
    pub mu: Vec<f64>,
    pub nu: Vec<f64>,
    pub mu_tilde: Vec<f64>,
    pub gamma_tilde: Vec<f64>,
    /// Stage times: Y_j approximates y(t + c_j h) (c_0 = 0, c_s = 1); a time-dependent
    /// rate (the strain of a shear) is evaluated there.
    pub c: Vec<f64>,
    /// The real stability interval is [-beta, 0].
    pub beta: f64,
}

/// T_j, T_j', T_j'' at w for j = 0..=s (Chebyshev polynomials of the first kind).
fn chebyshev(s: usize, w: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut t, mut d1, mut d2) = (vec![1.0, w], vec![0.0, 1.0], vec![0.0, 0.0]);
    for j in 2..=s {
        t.push(2.0 * w * t[j - 1] - t[j - 2]);
        d1.push(2.0 * t[j - 1] + 2.0 * w * d1[j - 1] - d1[j - 2]);
        d2.push(4.0 * d1[j - 1] + 2.0 * w * d2[j - 1] - d2[j - 2]);
    }
    (t, d1, d2)
}

impl Coefficients {
    /// The s-stage step (s in [`MIN_STAGES`]..=[`MAX_STAGES`]).
    pub fn new(s: usize) -> Coefficients {
        assert!((MIN_STAGES..=MAX_STAGES).contains(&s), "RKC with {s} stages");
        let w0 = 1.0 + DAMPING / (s * s) as f64;
        let (t, d1, d2) = chebyshev(s, w0);
        let w1 = d1[s] / d2[s];
        // b_j = T_j'' / T_j'^2 for j >= 2; b_0 = b_1 = b_2 keeps the first stages consistent.
        let b: Vec<f64> = (0..=s).map(|j| j.max(2)).map(|j| d2[j] / (d1[j] * d1[j])).collect();
        let a = |j: usize| 1.0 - b[j] * t[j];
        let (mut mu, mut nu, mut mu_tilde, mut gamma_tilde) =
            (vec![0.0; s + 1], vec![0.0; s + 1], vec![0.0; s + 1], vec![0.0; s + 1]);
        mu_tilde[1] = b[1] * w1;
        for j in 2..=s {
            mu[j] = 2.0 * b[j] * w0 / b[j - 1];
            nu[j] = -b[j] / b[j - 2];
            mu_tilde[j] = 2.0 * b[j] * w1 / b[j - 1];
            gamma_tilde[j] = -a(j - 1) * mu_tilde[j];
        }
        let mut c: Vec<f64> = (0..=s).map(|j| if j >= 2 { w1 * d2[j] / d1[j] } else { 0.0 }).collect();
        c[1] = c[2] / d1[2];
        Coefficients {
            stages: s,
            mu,
            nu,
            mu_tilde,
            gamma_tilde,
            c,
            beta: (1.0 + w0) / w1,
        }
    }

    /// The longest real interval a step may cover: beta at [`MAX_STAGES`].
    pub fn largest_interval() -> f64 {
        static BETA: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
        *BETA.get_or_init(|| Coefficients::new(MAX_STAGES).beta)
    }

    /// The fewest stages whose interval covers h lambda = `z_max` (None: more than
    /// [`MAX_STAGES`] would be needed).
    pub fn covering(z_max: f64) -> Option<Coefficients> {
        // beta(s) is close to 0.653 s^2: start just below the estimate and step up.
        let guess = ((z_max / 0.66).sqrt().floor() as usize).clamp(MIN_STAGES, MAX_STAGES);
        (guess..=MAX_STAGES).map(Coefficients::new).find(|c| c.beta >= z_max)
    }

    /// The step's amplification of a linear mode y' = lambda y at z = h lambda, by running
    /// the recurrence on it (what the step does, not the closed form).
    pub fn amplification(&self, z: f64) -> f64 {
        let (mut older, mut old) = (1.0, 1.0 + self.mu_tilde[1] * z);
        for j in 2..=self.stages {
            let new = (1.0 - self.mu[j] - self.nu[j])
                + self.mu[j] * old
                + self.nu[j] * older
                + self.mu_tilde[j] * z * old
                + self.gamma_tilde[j] * z;
            (older, old) = (old, new);
        }
        old
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interval_grows_as_two_thirds_s_squared() {
        let ratio = |s: usize| Coefficients::new(s).beta / (s * s) as f64;
        // Measured: 0.491 at s = 2, 0.613 at 4, 0.647 at 10, towards 2/3 (1 - 2 eps / 15).
        assert!((ratio(2) - 0.4907).abs() < 1e-3, "{}", ratio(2));
        for s in 2..60 {
            assert!(ratio(s + 1) > ratio(s), "s = {s}");
        }
        assert!(
            (ratio(200) - 2.0 / 3.0 * (1.0 - 2.0 * DAMPING / 15.0)).abs() < 2e-3,
            "{}",
            ratio(200)
        );
    }

    #[test]
    fn the_step_is_stable_and_damped_on_its_interval_and_not_beyond() {
        for s in [2, 4, 9, 30, 100] {
            let c = Coefficients::new(s);
            let worst = (0..=4000)
                .map(|k| c.amplification(-c.beta * k as f64 / 4000.0).abs())
                .fold(0.0, f64::max);
            assert!(worst <= 1.0 + 1e-12, "s = {s}: |R| reaches {worst}");
            // The stiff half is damped, by about 1 - eps / 3 per step (measured 0.964 at
            // s = 2 to 0.951 for many stages).
            let stiff = (2000..=4000)
                .map(|k| c.amplification(-c.beta * k as f64 / 4000.0).abs())
                .fold(0.0, f64::max);
            assert!(stiff < 0.965, "s = {s}: stiff |R| reaches {stiff}");
            assert!(
                c.amplification(-1.05 * c.beta).abs() > 1.0,
                "s = {s}: stable beyond beta"
            );
        }
    }

    #[test]
    fn the_step_is_second_order_accurate() {
        for s in [2, 5, 20] {
            let c = Coefficients::new(s);
            // Local error of a second-order method: C z^3, so halving z divides it by 8.
            let err = |z: f64| (c.amplification(z) - z.exp()).abs();
            let ratio = err(-0.02) / err(-0.01);
            assert!((7.0..9.0).contains(&ratio), "s = {s}: error ratio {ratio}");
        }
    }

    /// The recurrence on y' = g(t), with g taken at the stage times: D_j / h for g = 1 is
    /// c_j itself, and y' = t (a second-order method integrates it exactly) ends at h^2/2.
    #[test]
    fn the_stage_times_are_those_the_recurrence_reaches() {
        for s in [2, 3, 7, 40] {
            let c = Coefficients::new(s);
            let run = |g: &dyn Fn(f64) -> f64, h: f64| {
                let mut d = vec![0.0, c.mu_tilde[1] * h * g(0.0)];
                for j in 2..=s {
                    let next = c.mu[j] * d[j - 1]
                        + c.nu[j] * d[j - 2]
                        + c.mu_tilde[j] * h * g(c.c[j - 1] * h)
                        + c.gamma_tilde[j] * h * g(0.0);
                    d.push(next);
                }
                d
            };
            let d = run(&|_| 1.0, 2.0);
            for (j, (d, c)) in d.iter().zip(&c.c).enumerate().skip(1) {
                assert!((d / 2.0 - c).abs() < 1e-12, "s = {s}, j = {j}");
            }
            assert!((c.c[s] - 1.0).abs() < 1e-12);
            let d = run(&|t| t, 3.0);
            assert!((d[s] - 4.5).abs() < 1e-12, "s = {s}: {}", d[s]);
        }
    }

    #[test]
    fn the_fewest_covering_stages_are_found() {
        let c = Coefficients::covering(100.0).unwrap();
        assert!(c.beta >= 100.0 && Coefficients::new(c.stages - 1).beta < 100.0);
        assert_eq!(Coefficients::covering(0.1).unwrap().stages, MIN_STAGES);
        assert!(Coefficients::covering(1e9).is_none());
    }
}
