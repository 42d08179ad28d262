//! The fast solver: semismooth Newton on the dual of the quadratic static problem.
//!
//! For min sum_i w_i (F_i/Fmax_i)^2 + c sum_j r_j^2 s.t. R F + r = tau, lower <= F <= upper, the
//! Lagrangian's minimiser for given multipliers lambda is explicit:
//! F_i(lambda) = clip(k_i (R^T lambda)_i, lower_i, upper_i) with k_i = Fmax_i^2 / (2 w_i), and
//! r(lambda) = lambda / (2 c). The dual q(lambda) is concave and piecewise quadratic with
//! gradient tau - R F(lambda) - r(lambda); its generalised Hessian is -J with
//! J = sum over muscles strictly inside their bounds of k_i R_i R_i^T (+ I / (2c)). Each Newton
//! step solves J d = -(R F + r - tau) by Cholesky (n_dof x n_dof), and an exact line search
//! (q along d is concave piecewise quadratic: its maximiser is found among the breakpoints where
//! muscles reach bounds) keeps the ascent monotone, with Armijo backtracking as a safeguard when
//! rounding hides the rise; so the method converges from any start and, once the active set is
//! right, in one step. Warm starts reuse the previous frame's multipliers. (The exact search
//! cut the warm-started iterations on hand38's open-close from 16 to 6 per frame.)
//!
//! Everything per frame lives in buffers made by [`DualSolver::new`]: no allocation.

use nalgebra::{DMatrix, DVector};

use crate::{reserve_status, StaticProblem, StaticSolution, Status};

/// Newton iterations allowed per solve.
pub const MAX_NEWTON: usize = 60;
/// Newton iterations a warm start gets before the solve starts cold.
pub const WARM_ITERATIONS: usize = 12;
/// Torque residual accepted, relative to max(1, |tau|_inf) [N m / N m].
pub const TORQUE_TOLERANCE: f64 = 1e-10;
/// Cost of the internal reserves that measure how infeasible a frame without reserves is (dear,
/// so that the forces are as close to meeting the torques as the bounds allow).
const PENALTY_RESERVE_COST: f64 = 1e6;

/// Fast solver for problems of one size (n_dof x n_muscles).
#[derive(Debug, Clone)]
pub struct DualSolver {
    n_dof: usize,
    n_muscles: usize,
    // per frame
    lambda: DVector<f64>,
    trial: DVector<f64>,
    step: DVector<f64>,
    residual: DVector<f64>,
    rt_lambda: DVector<f64>,
    /// R^T step, per muscle (line search).
    rt_step: DVector<f64>,
    /// Breakpoints of the line search, at most two per muscle.
    breaks: Vec<f64>,
    force: DVector<f64>,
    jac: DMatrix<f64>,
    work: DMatrix<f64>,
    /// Nonzero rows of each column of R: (row, value), at most n_dof per column.
    col_rows: Vec<usize>,
    col_vals: Vec<f64>,
    col_len: Vec<usize>,
    warm: bool,
    /// The multipliers of the frame before the last, for a linear prediction of this frame's.
    lambda_prev: DVector<f64>,
    have_prev: bool,
}

impl DualSolver {
    pub fn new(n_dof: usize, n_muscles: usize) -> Self {
        DualSolver {
            n_dof,
            n_muscles,
            lambda: DVector::zeros(n_dof),
            trial: DVector::zeros(n_dof),
            step: DVector::zeros(n_dof),
            residual: DVector::zeros(n_dof),
            rt_lambda: DVector::zeros(n_muscles),
            rt_step: DVector::zeros(n_muscles),
            breaks: Vec::with_capacity(2 * n_muscles),
            force: DVector::zeros(n_muscles),
            jac: DMatrix::zeros(n_dof, n_dof),
            work: DMatrix::zeros(n_dof, n_dof),
            col_rows: vec![0; n_dof * n_muscles],
            col_vals: vec![0.0; n_dof * n_muscles],
            col_len: vec![0; n_muscles],
            warm: false,
            lambda_prev: DVector::zeros(n_dof),
            have_prev: false,
        }
    }

    /// Forget the previous frame (the next solve starts from lambda = 0).
    pub fn reset(&mut self) {
        self.warm = false;
        self.have_prev = false;
    }

    /// Solves `p` (quadratic criterion), warm-started from the previous calls (the linear
    /// prediction 2 lambda_k - lambda_k-1 once two frames have been solved), into `out`.
    /// Allocates nothing. `p` must be valid ([`StaticProblem::validate`]) and of this size.
    pub fn solve(&mut self, p: &StaticProblem, out: &mut StaticSolution) {
        debug_assert_eq!((p.n_dof(), p.n_muscles()), (self.n_dof, self.n_muscles));
        self.load_columns(p);
        if !self.warm {
            self.lambda.fill(0.0);
            self.have_prev = false;
        }
        // The last frame's multipliers, kept for the next prediction; then the prediction
        // lambda_k + (lambda_k - lambda_k-1) when the two frames before were solved warm
        // (smooth movements make the multipliers nearly linear over a frame).
        let warm_at_entry = self.warm;
        if self.have_prev {
            for j in 0..self.n_dof {
                let l = self.lambda[j];
                self.lambda[j] = 2.0 * l - self.lambda_prev[j];
                self.lambda_prev[j] = l;
            }
        } else if self.warm {
            self.lambda_prev.copy_from(&self.lambda);
        }
        let cost = p.reserve_cost;
        // A warm start gets a few iterations; if the previous frame's multipliers are far from
        // this frame's, a cold start is cheaper than persisting.
        let first_cap = if self.warm {
            WARM_ITERATIONS
        } else {
            MAX_NEWTON
        };
        let (mut iterations, mut converged) = self.newton(p, cost, first_cap);
        if !converged && self.warm {
            self.lambda.fill(0.0);
            let (more, ok) = self.newton(p, cost, MAX_NEWTON);
            iterations += more;
            converged = ok;
        }
        if !converged && cost.is_some() {
            // A warm start far from this frame's answer, or reserves so expensive that the
            // multipliers must grow by orders of magnitude: start again from lambda = 0 and
            // raise the reserve cost in stages, each warm-started from the last.
            self.lambda.fill(0.0);
            let (more, ok) = self.continuation(p, cost);
            iterations += more;
            converged = ok;
        }
        if converged {
            self.finish(p, cost, out, iterations);
            out.status = match cost {
                Some(_) => reserve_status(&out.reserve),
                None => Status::Solved,
            };
            self.warm = true;
            // lambda_prev holds the previous frame's multipliers iff this one started warm.
            self.have_prev = warm_at_entry;
            return;
        }
        self.have_prev = false;
        if cost.is_none() {
            // No solution within the bounds (or none found): measure the infeasibility with
            // heavily penalised reserves, which always have a solution.
            self.lambda.fill(0.0);
            let (mut more, mut ok) = self.newton(p, Some(PENALTY_RESERVE_COST), MAX_NEWTON);
            if !ok {
                self.lambda.fill(0.0);
                let (again, fine) = self.continuation(p, Some(PENALTY_RESERVE_COST));
                more += again;
                ok = fine;
            }
            self.finish(p, Some(PENALTY_RESERVE_COST), out, iterations + more);
            let (dof, residual) =
                out.reserve
                    .iter()
                    .copied()
                    .enumerate()
                    .fold(
                        (0, 0.0f64),
                        |b, (j, r)| if r.abs() > b.1.abs() { (j, -r) } else { b },
                    );
            // The reported forces do not meet the torques: say by how much.
            out.reserve.fill(0.0);
            out.torque_residual = residual.abs();
            out.status = if ok {
                Status::Infeasible { dof, residual }
            } else {
                Status::MaxIterations
            };
            self.warm = false;
            return;
        }
        self.finish(p, cost, out, iterations);
        out.status = Status::MaxIterations;
        self.warm = false;
    }

    /// Newton solves at reserve costs 1, 10, 100, ... up to `cost` (directly for no
    /// reserves), each starting from the last one's multipliers.
    fn continuation(&mut self, p: &StaticProblem, cost: Option<f64>) -> (usize, bool) {
        let Some(target) = cost else {
            return self.newton(p, None, MAX_NEWTON);
        };
        let mut total = 0;
        let mut c = 1.0f64.min(target);
        loop {
            let (it, ok) = self.newton(p, Some(c), MAX_NEWTON);
            total += it;
            if c >= target {
                return (total, ok);
            }
            c = (c * 10.0).min(target);
        }
    }

    fn load_columns(&mut self, p: &StaticProblem) {
        for i in 0..self.n_muscles {
            let mut len = 0;
            for j in 0..self.n_dof {
                let v = p.moment_arm[(j, i)];
                if v != 0.0 {
                    self.col_rows[i * self.n_dof + len] = j;
                    self.col_vals[i * self.n_dof + len] = v;
                    len += 1;
                }
            }
            self.col_len[i] = len;
        }
    }

    /// Forces and the dual value at multipliers `lambda` (into `self.force`, `self.rt_lambda`).
    fn evaluate(&mut self, p: &StaticProblem, lambda_trial: bool, cost: Option<f64>) -> f64 {
        let lambda = if lambda_trial {
            &self.trial
        } else {
            &self.lambda
        };
        let mut dual = lambda.dot(&p.torque);
        for i in 0..self.n_muscles {
            let (rows, vals) = {
                let a = i * self.n_dof;
                let n = self.col_len[i];
                (&self.col_rows[a..a + n], &self.col_vals[a..a + n])
            };
            let g: f64 = rows.iter().zip(vals).map(|(&j, &v)| v * lambda[j]).sum();
            self.rt_lambda[i] = g;
            let k = p.f_max[i] * p.f_max[i] / (2.0 * p.weight[i]);
            let f = (k * g).clamp(p.lower[i], p.upper[i]);
            self.force[i] = f;
            // L = w (F/Fmax)^2 - (R^T lambda) F, summed, plus lambda . tau.
            dual += p.weight[i] * (f / p.f_max[i]).powi(2) - g * f;
        }
        if let Some(c) = cost {
            // min over r of c r^2 - lambda r = -lambda^2 / (4c).
            dual -= lambda.norm_squared() / (4.0 * c);
        }
        dual
    }

    /// R F(lambda) + r(lambda) - tau into `self.residual`, using `self.force`.
    fn torque_residual(&mut self, p: &StaticProblem, cost: Option<f64>) {
        self.residual.copy_from(&p.torque);
        self.residual.neg_mut();
        for i in 0..self.n_muscles {
            let f = self.force[i];
            let a = i * self.n_dof;
            for k in 0..self.col_len[i] {
                self.residual[self.col_rows[a + k]] += self.col_vals[a + k] * f;
            }
        }
        if let Some(c) = cost {
            for j in 0..self.n_dof {
                self.residual[j] += self.lambda[j] / (2.0 * c);
            }
        }
    }

    /// Newton iterations from `self.lambda`; (iterations, converged).
    fn newton(&mut self, p: &StaticProblem, cost: Option<f64>, max_iter: usize) -> (usize, bool) {
        let tol = TORQUE_TOLERANCE * p.torque.amax().max(1.0);
        // Scales from the sparse columns (load_columns): the largest k_i R_ji^2 and k_i |R_i|^2.
        let (mut scale, mut stiffest) = (0.0f64, 0.0f64);
        for i in 0..self.n_muscles {
            let k = p.f_max[i] * p.f_max[i] / (2.0 * p.weight[i]);
            let a = i * self.n_dof;
            let vals = &self.col_vals[a..a + self.col_len[i]];
            let (sq, big) = vals
                .iter()
                .fold((0.0f64, 0.0f64), |(s, b), v| (s + v * v, b.max(v.abs())));
            stiffest = stiffest.max(k * sq);
            scale = scale.max(p.f_max[i] * p.f_max[i] * big * big);
        }
        let scale = scale.max(1e-30);
        // With reserves, the torque residual cannot be resolved below the rounding of lambda
        // times the stiffest muscle's k |R_i|^2 (large when reserves are expensive and needed,
        // as lambda then is 2 c r): accept that floor too. Without reserves lambda is bounded
        // on feasible frames and diverges on infeasible ones, so no floor applies.
        let stiffest = stiffest * if cost.is_some() { 1.0 } else { 0.0 };
        let mut dual = self.evaluate(p, false, cost);
        for it in 0..max_iter {
            self.torque_residual(p, cost);
            let floor = 64.0 * f64::EPSILON * self.lambda.amax() * stiffest;
            if self.residual.amax() <= tol.max(floor) {
                return (it, true);
            }
            // J = sum over free muscles k_i R_i R_i^T (+ I / 2c), with a tiny ridge so that a
            // DoF no free muscle crosses cannot make it singular.
            self.jac.fill(0.0);
            for i in 0..self.n_muscles {
                let k = p.f_max[i] * p.f_max[i] / (2.0 * p.weight[i]);
                let u = k * self.rt_lambda[i];
                // On the lower kink (as at lambda = 0) the muscle counts as free: that choice
                // of generalised derivative makes the first step the unconstrained solution.
                if u < p.lower[i] || u >= p.upper[i] {
                    continue;
                }
                let base = i * self.n_dof;
                let len = self.col_len[i];
                let (rows, vals) = (
                    &self.col_rows[base..base + len],
                    &self.col_vals[base..base + len],
                );
                for (a, (&ja, &va)) in rows.iter().zip(vals).enumerate() {
                    for (&jb, &vb) in rows[..=a].iter().zip(&vals[..=a]) {
                        self.jac[(ja, jb)] += k * va * vb;
                    }
                }
            }
            // A DoF that no free muscle crosses makes J singular: a ridge relative to J's
            // diagonal (raised if the factorisation still fails) keeps the step finite; the
            // line search then decides how far to go.
            let mean_diag =
                (0..self.n_dof).map(|j| self.jac[(j, j)]).sum::<f64>() / self.n_dof as f64;
            let mut ridge = match cost {
                Some(c) => 1.0 / (2.0 * c),
                None => 0.0,
            } + 1e-12 * mean_diag.max(1e-30 * scale);
            let mut factored = false;
            for _ in 0..6 {
                self.work.copy_from(&self.jac);
                for j in 0..self.n_dof {
                    self.work[(j, j)] += ridge;
                }
                self.step.copy_from(&self.residual);
                self.step.neg_mut();
                if cholesky_solve(&mut self.work, &mut self.step) {
                    factored = true;
                    break;
                }
                ridge = ridge * 100.0 + 1e-12 * scale;
            }
            if !factored {
                return (it, false);
            }
            // Where no free muscle crosses a DoF the dual is locally linear in its multiplier
            // and the Newton step is as long as the ridge is small: cap it at ten times the
            // multipliers' size, a trust region the line search then refines.
            let cap = 10.0 * (1.0 + self.lambda.amax());
            let longest = self.step.amax();
            if longest > cap {
                self.step *= cap / longest;
            }
            // Exact line search: the dual along the step is concave and piecewise quadratic,
            // so its maximiser is found from the breakpoints of its derivative.
            let slope = -self.residual.dot(&self.step);
            let mut accepted = false;
            if let Some(t) = self.exact_step(p, cost, slope) {
                self.trial.copy_from(&self.lambda);
                self.trial.axpy(t, &self.step, 1.0);
                let trial_dual = self.evaluate(p, true, cost);
                let slack = 1e-13 * (1.0 + dual.abs());
                if trial_dual >= dual - slack {
                    std::mem::swap(&mut self.lambda, &mut self.trial);
                    dual = trial_dual;
                    accepted = true;
                }
            }
            // Safeguard (rounding at the optimum): backtracking, q must rise by a fraction of
            // the predicted ascent.
            let mut t = 1.0;
            for _ in 0..40 {
                if accepted {
                    break;
                }
                self.trial.copy_from(&self.lambda);
                self.trial.axpy(t, &self.step, 1.0);
                let trial_dual = self.evaluate(p, true, cost);
                // Near the optimum the dual's rise is below its rounding: allow for it.
                let slack = 1e-13 * (1.0 + dual.abs());
                if trial_dual >= dual + 1e-4 * t * slope - slack || t < 1e-12 {
                    std::mem::swap(&mut self.lambda, &mut self.trial);
                    dual = trial_dual;
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                return (it + 1, false);
            }
            if !self.lambda.iter().all(|v| v.is_finite()) {
                return (it + 1, false);
            }
        }
        self.evaluate(p, false, cost);
        self.torque_residual(p, cost);
        let floor = 64.0 * f64::EPSILON * self.lambda.amax() * stiffest;
        (max_iter, self.residual.amax() <= tol.max(floor))
    }

    /// The step length t > 0 that maximises the dual along `self.step` from `self.lambda`
    /// (with `self.rt_lambda` and `self.force` for lambda), or None if it is not finite.
    /// The dual's derivative along the step, phi'(t) = d.tau - sum_i s_i F_i(t) - d.(lambda +
    /// t d) / 2c with s = R^T d and F_i(t) = clip(k_i (g_i + t s_i), lower_i, upper_i), is
    /// continuous, piecewise linear and non-increasing; it changes slope only where a muscle
    /// reaches a bound. A bisection over the sorted breakpoints finds the segment where it
    /// crosses zero, and the root inside it is exact. No allocation.
    fn exact_step(&mut self, p: &StaticProblem, cost: Option<f64>, slope: f64) -> Option<f64> {
        if slope.is_nan() || slope <= 0.0 {
            return None;
        }
        self.breaks.clear();
        for i in 0..self.n_muscles {
            let a = i * self.n_dof;
            let n = self.col_len[i];
            let s: f64 = self.col_rows[a..a + n]
                .iter()
                .zip(&self.col_vals[a..a + n])
                .map(|(&j, &v)| v * self.step[j])
                .sum();
            self.rt_step[i] = s;
            if s != 0.0 {
                let k = p.f_max[i] * p.f_max[i] / (2.0 * p.weight[i]);
                for bound in [p.lower[i], p.upper[i]] {
                    let t = (bound / k - self.rt_lambda[i]) / s;
                    if t > 0.0 && t.is_finite() {
                        self.breaks.push(t);
                    }
                }
            }
        }
        self.breaks.sort_unstable_by(f64::total_cmp);
        let d_tau = self.step.dot(&p.torque);
        let (d_lambda, d_d) = (self.step.dot(&self.lambda), self.step.norm_squared());
        let derivative = |t: f64| -> f64 {
            let mut v = d_tau;
            for i in 0..self.n_muscles {
                let s = self.rt_step[i];
                if s != 0.0 {
                    let k = p.f_max[i] * p.f_max[i] / (2.0 * p.weight[i]);
                    v -= s * (k * (self.rt_lambda[i] + t * s)).clamp(p.lower[i], p.upper[i]);
                }
            }
            if let Some(c) = cost {
                v -= (d_lambda + t * d_d) / (2.0 * c);
            }
            v
        };
        // The last breakpoint with phi' > 0 (bisection; phi' is non-increasing).
        let (mut lo, mut hi) = (0usize, self.breaks.len());
        let mut t_lo = 0.0;
        let mut v_lo = slope;
        while lo < hi {
            let mid = (lo + hi) / 2;
            let v = derivative(self.breaks[mid]);
            if v > 0.0 {
                t_lo = self.breaks[mid];
                v_lo = v;
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        // phi' is linear from t_lo to the next breakpoint (or beyond the last one).
        let t_hi = match self.breaks.get(lo) {
            Some(&t) => t,
            None => {
                // Past every breakpoint: linear for ever; its slope from one more point.
                let probe = (2.0 * t_lo).max(1.0);
                let v = derivative(probe);
                if v >= v_lo {
                    // Not decreasing: the dual rises without bound along the step (no
                    // solution within the bounds); take the full Newton step.
                    return Some(probe);
                }
                return Some(t_lo + v_lo * (probe - t_lo) / (v_lo - v));
            }
        };
        let v_hi = derivative(t_hi);
        let t = if v_lo - v_hi > 0.0 {
            t_lo + v_lo * (t_hi - t_lo) / (v_lo - v_hi)
        } else {
            t_hi
        };
        t.is_finite().then_some(t)
    }

    fn finish(
        &mut self,
        p: &StaticProblem,
        cost: Option<f64>,
        out: &mut StaticSolution,
        iterations: usize,
    ) {
        self.evaluate(p, false, cost);
        self.torque_residual(p, cost);
        out.force.copy_from(&self.force);
        out.multiplier.copy_from(&self.lambda);
        match cost {
            Some(c) => {
                for j in 0..self.n_dof {
                    out.reserve[j] = self.lambda[j] / (2.0 * c);
                }
            }
            None => out.reserve.fill(0.0),
        }
        out.iterations = iterations;
        out.torque_residual = self.residual.amax();
    }
}

/// Solves A x = b in place for symmetric positive definite A given by its lower triangle;
/// false if A is not positive definite. O(n^3 / 3), no allocation.
fn cholesky_solve(a: &mut DMatrix<f64>, b: &mut DVector<f64>) -> bool {
    if !cholesky_factor(a) {
        return false;
    }
    cholesky_substitute(a, b);
    true
}

/// Overwrites the lower triangle of symmetric positive definite A with its Cholesky factor L
/// (A = L L^T); false if A is not positive definite. No allocation.
pub(crate) fn cholesky_factor(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    true
}

/// Solves L L^T x = b in place, with L from [`cholesky_factor`].
pub(crate) fn cholesky_substitute(a: &DMatrix<f64>, b: &mut DVector<f64>) {
    let n = b.len();
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[(i, k)] * b[k];
        }
        b[i] = s / a[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[(k, i)] * b[k];
        }
        b[i] = s / a[(i, i)];
    }
}
