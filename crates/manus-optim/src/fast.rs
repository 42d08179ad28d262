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
//! A warm solve's first step is not taken from the predicted multipliers' active set but from
//! the one the last solve converged on: the step to the answer of the problem with those
//! muscles free and the others at their bounds (the primal-dual active-set step), which is the
//! frame's answer when no muscle has changed sides. Where a frame needs reserves the
//! multipliers are large (lambda = 2 c r, ~1e4 at c = 1e6) and each free muscle's R_i^T lambda
//! is a small difference of large terms, so from one frame to the next a prediction of lambda
//! puts many free muscles at a bound and Newton spends its iterations bringing them back; the
//! active set itself barely moves. (Static-optimisation instructions per frame, 2026-12-21:
//! imported MyoArm, every frame with reserves, 694k -> 218k; hand38 open-close 284k -> 170k.)
//!
//! Everything per frame lives in buffers made by [`DualSolver::new`]: no allocation.

use nalgebra::{DMatrix, DVector};

use crate::dense::{cholesky_upper, cholesky_upper_substitute};
use crate::{reserve_status, StaticProblem, StaticSolution, Status};

/// Newton iterations allowed per solve.
pub const MAX_NEWTON: usize = 60;
/// Newton iterations a warm start gets before the solve starts cold.
pub const WARM_ITERATIONS: usize = 12;
/// Newton iterations [`DualSolver::solve_without_reserves`] allows: the feasible frames of the
/// built-in movements converge in fewer, warm-started from the frame before.
pub const POLISH_ITERATIONS: usize = 5;
/// Torque residual accepted, relative to max(1, |tau|_inf) [N m / N m].
pub const TORQUE_TOLERANCE: f64 = 1e-10;
/// Cost of the internal reserves that measure how infeasible a frame without reserves is (dear,
/// so that the forces are as close to meeting the torques as the bounds allow).
const PENALTY_RESERVE_COST: f64 = 1e6;

/// A breakpoint of the exact line search: at step length `t` the dual's second derivative
/// along the step changes by `curvature` (a muscle enters or leaves its free range).
#[derive(Debug, Clone, Copy)]
struct Break {
    t: f64,
    curvature: f64,
}

/// Orders `h` as a binary min-heap on `t` (Floyd's construction, O(n)).
fn heapify(h: &mut [Break]) {
    for i in (0..h.len() / 2).rev() {
        sift_down(h, i);
    }
}

fn sift_down(h: &mut [Break], mut i: usize) {
    loop {
        let (l, r) = (2 * i + 1, 2 * i + 2);
        let mut m = i;
        if l < h.len() && h[l].t < h[m].t {
            m = l;
        }
        if r < h.len() && h[r].t < h[m].t {
            m = r;
        }
        if m == i {
            return;
        }
        h.swap(i, m);
        i = m;
    }
}

/// Removes and returns the breakpoint of smallest `t`.
fn pop_min(h: &mut Vec<Break>) -> Option<Break> {
    let last = h.pop()?;
    if h.is_empty() {
        return Some(last);
    }
    let top = std::mem::replace(&mut h[0], last);
    sift_down(h, 0);
    Some(top)
}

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
    /// Breakpoints of the line search, at most two per muscle (a min-heap on t).
    breaks: Vec<Break>,
    force: DVector<f64>,
    jac: DMatrix<f64>,
    work: DMatrix<f64>,
    /// Nonzero rows of each column of R: (row, value), at most n_dof per column.
    col_rows: Vec<usize>,
    col_vals: Vec<f64>,
    col_len: Vec<usize>,
    /// Per muscle, from the problem (by `load_columns`): k_i = Fmax_i^2 / (2 w_i), the force
    /// per unit of R^T lambda, and w_i / Fmax_i^2, the criterion's weight of F_i^2.
    gain: Vec<f64>,
    cost_of_force: Vec<f64>,
    warm: bool,
    /// Each muscle's place at the last converged solve (-1 at its lower bound, 0 free, 1 at
    /// its upper bound), for the first step of the next warm solve; `have_states` if set.
    state: Vec<i8>,
    have_states: bool,
    /// `Some(cost)` when `force`, `rt_lambda` and `residual` are those of `lambda` at that
    /// reserve cost (as `newton` leaves them), so that `finish` need not compute them again.
    fresh: Option<Option<f64>>,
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
            gain: vec![0.0; n_muscles],
            cost_of_force: vec![0.0; n_muscles],
            warm: false,
            state: vec![0; n_muscles],
            have_states: false,
            fresh: None,
            lambda_prev: DVector::zeros(n_dof),
            have_prev: false,
        }
    }

    /// Forget the previous frame (the next solve starts from lambda = 0).
    pub fn reset(&mut self) {
        self.fresh = None;
        self.warm = false;
        self.have_prev = false;
        self.have_states = false;
    }

    /// Solves `p` without reserve torques whatever `p.reserve_cost` says, if the muscles can
    /// make its torques: returns `true` with the exact optimum in `out` (status `Solved`), or
    /// `false` (leaving `out` alone) when the Newton iterations do not converge within
    /// [`POLISH_ITERATIONS`], started from `out`'s multipliers (the solve with reserves that
    /// `out` holds). For the frames a solve with reserves answered `SolvedWithReserves`: where
    /// the muscles can make the torques, the reserve cost's trade-off leaves r = lambda / 2c of
    /// reserve, which this removes. Allocates nothing.
    pub fn solve_without_reserves(&mut self, p: &StaticProblem, out: &mut StaticSolution) -> bool {
        debug_assert_eq!((p.n_dof(), p.n_muscles()), (self.n_dof, self.n_muscles));
        self.load_columns(p);
        // From the solve with reserves: its multipliers are this problem's, less the reserves'
        // share (lambda = 2 c r), a close start where the reserves were a small leak.
        self.lambda.copy_from(&out.multiplier);
        // A frame that needs reserves has no solution here and Newton's iterations would run
        // to their cap: a frame's worth of iterations is enough for the ones that have one.
        let (iterations, converged) = self.newton(p, None, POLISH_ITERATIONS);
        if converged {
            self.finish(p, None, out, iterations);
            out.status = Status::Solved;
        }
        // The next frame may start from these multipliers
        // ([`DualSolver::solve_warm_without_reserves`]); there is no frame before them.
        self.warm = converged;
        self.have_prev = false;
        converged
    }

    /// A lower bound on the largest reserve torque |r|_inf any answer to `p` needs, proven by
    /// `y` (a Farkas certificate; 0 when `y` proves nothing): for any forces within the bounds,
    /// y . r = y . (tau - R F) >= y . tau - max over the bounds of y . R F (the sum over
    /// muscles of max(g_i lower_i, g_i upper_i), g = R^T y), and y . r <= |y|_1 |r|_inf. The
    /// multipliers of a solve with dear reserves point that way on a frame that needs them, so
    /// a frame proven here is not polished ([`DualSolver::solve_without_reserves`] could not
    /// converge on it), nor solved again with dearer reserves where the bound is above what
    /// counts as needing one. Allocates nothing.
    pub fn reserve_lower_bound(&self, p: &StaticProblem, y: &DVector<f64>) -> f64 {
        debug_assert_eq!((p.n_dof(), p.n_muscles()), (self.n_dof, self.n_muscles));
        let demand = y.dot(&p.torque);
        let (mut supply, mut scale) = (0.0, demand.abs());
        for i in 0..self.n_muscles {
            let g: f64 = (0..self.n_dof).map(|j| p.moment_arm[(j, i)] * y[j]).sum();
            let best = (g * p.lower[i]).max(g * p.upper[i]);
            supply += best;
            scale += best.abs();
        }
        // Each term is a sum of n_dof products: 1e-12 of the terms' size is far above their
        // rounding and far below what a frame that needs reserves is short by.
        let gap = demand - supply - 1e-12 * scale;
        let norm: f64 = y.iter().map(|v| v.abs()).sum();
        if gap > 0.0 && norm > 0.0 {
            gap / norm
        } else {
            0.0
        }
    }

    /// Solves `p` without reserve torques whatever `p.reserve_cost` says, warm-started as
    /// [`DualSolver::solve`] is (from this solver's previous frames, with the linear
    /// prediction), within `max_iter` Newton iterations: `true` with the exact optimum in `out`
    /// (status `Solved`); `false`, leaving `out` alone and this solver cold, if it does not
    /// converge (a frame that needs reserves, or an active set far from the last frame's).
    /// For a movement's frames that the muscles alone can balance, one solve instead of a solve
    /// with reserves and a polish. Allocates nothing.
    pub fn solve_warm_without_reserves(
        &mut self,
        p: &StaticProblem,
        out: &mut StaticSolution,
        max_iter: usize,
    ) -> bool {
        debug_assert_eq!((p.n_dof(), p.n_muscles()), (self.n_dof, self.n_muscles));
        if !self.warm {
            return false;
        }
        self.load_columns(p);
        let warm_at_entry = self.predict_start();
        let (iterations, converged) = self.newton_from(p, None, max_iter, true);
        if converged {
            self.finish(p, None, out, iterations);
            out.status = Status::Solved;
            self.have_prev = warm_at_entry;
        } else {
            self.warm = false;
            self.have_prev = false;
        }
        converged
    }

    /// Takes `multiplier` and the active set of `from` (another solver's answer to this frame)
    /// as this solver's last frame, so that its next solve is warm-started from them, as if it
    /// had solved the frame itself.
    pub fn seed(&mut self, multiplier: &DVector<f64>, from: &DualSolver) {
        self.fresh = None;
        self.lambda_prev.copy_from(&self.lambda);
        self.lambda.copy_from(multiplier);
        self.have_prev = self.warm;
        self.warm = true;
        self.state.copy_from_slice(&from.state);
        self.have_states = from.have_states;
    }

    /// Solves `p` with reserves of cost `target` (in place of `p.reserve_cost`: a setting of
    /// this solve, not an edit of the problem) from `start`, the multipliers of the same frame
    /// solved with reserves `factor` times cheaper, raising the cost tenfold per stage, each
    /// stage warm-started from the last: `true` with the answer in `out` (status from its
    /// reserves); `false`, leaving `out` alone, if a stage does not converge. Allocates
    /// nothing.
    pub fn solve_dearer(
        &mut self,
        p: &StaticProblem,
        start: &DVector<f64>,
        target: f64,
        factor: f64,
        out: &mut StaticSolution,
    ) -> bool {
        self.load_columns(p);
        // r = lambda / 2c: at a cost ten times higher the same reserve needs a tenfold lambda,
        // which the frames that need little reserve approach from below.
        self.lambda.copy_from(start);
        let mut c = target / factor;
        let mut total = 0;
        loop {
            c = (c * 10.0).min(target);
            let (it, ok) = self.newton(p, Some(c), MAX_NEWTON);
            total += it;
            if !ok {
                self.warm = false;
                return false;
            }
            if c >= target {
                break;
            }
        }
        self.finish(p, Some(target), out, total);
        out.status = reserve_status(&out.reserve);
        self.warm = true;
        self.have_prev = false;
        true
    }

    /// Moves the multipliers to the start of a warm solve: the previous frame's, or the linear
    /// prediction lambda_k + (lambda_k - lambda_k-1) when the two frames before were solved
    /// warm (smooth movements make the multipliers nearly linear over a frame), keeping the
    /// last frame's for the next prediction. Returns whether the solve starts warm.
    fn predict_start(&mut self) -> bool {
        if !self.warm {
            self.lambda.fill(0.0);
            self.have_prev = false;
            return false;
        }
        if self.have_prev {
            for j in 0..self.n_dof {
                let l = self.lambda[j];
                self.lambda[j] = 2.0 * l - self.lambda_prev[j];
                self.lambda_prev[j] = l;
            }
        } else {
            self.lambda_prev.copy_from(&self.lambda);
        }
        true
    }

    /// Solves `p` (quadratic criterion), warm-started from the previous calls (the linear
    /// prediction 2 lambda_k - lambda_k-1 once two frames have been solved), into `out`.
    /// Allocates nothing. `p` must be valid ([`StaticProblem::validate`]) and of this size.
    pub fn solve(&mut self, p: &StaticProblem, out: &mut StaticSolution) {
        debug_assert_eq!((p.n_dof(), p.n_muscles()), (self.n_dof, self.n_muscles));
        self.load_columns(p);
        let warm_at_entry = self.predict_start();
        let cost = p.reserve_cost;
        // A warm start gets a few iterations; if the previous frame's multipliers are far from
        // this frame's, a cold start is cheaper than persisting.
        let first_cap = if self.warm {
            WARM_ITERATIONS
        } else {
            MAX_NEWTON
        };
        let (mut iterations, mut converged) = self.newton_from(p, cost, first_cap, self.warm);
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

    /// The problem's sparse columns of R and per-muscle constants, for the iterations.
    fn load_columns(&mut self, p: &StaticProblem) {
        self.fresh = None;
        let n = self.n_dof;
        for (i, column) in p.moment_arm.as_slice().chunks_exact(n).enumerate() {
            let (rows, vals) = (
                &mut self.col_rows[i * n..(i + 1) * n],
                &mut self.col_vals[i * n..(i + 1) * n],
            );
            let mut len = 0;
            for (j, &v) in column.iter().enumerate() {
                if v != 0.0 {
                    rows[len] = j;
                    vals[len] = v;
                    len += 1;
                }
            }
            self.col_len[i] = len;
            let (f_max, w) = (p.force_scale[i], p.weight[i]);
            self.gain[i] = f_max * f_max / (2.0 * w);
            self.cost_of_force[i] = w / (f_max * f_max);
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
        let squared = lambda.norm_squared();
        let lambda = lambda.as_slice();
        let (lower, upper) = (p.lower.as_slice(), p.upper.as_slice());
        let n = self.n_dof;
        for i in 0..self.n_muscles {
            let len = self.col_len[i];
            let (rows, vals) = (
                &self.col_rows[i * n..i * n + len],
                &self.col_vals[i * n..i * n + len],
            );
            let g: f64 = rows.iter().zip(vals).map(|(&j, &v)| v * lambda[j]).sum();
            self.rt_lambda[i] = g;
            let f = (self.gain[i] * g).clamp(lower[i], upper[i]);
            self.force[i] = f;
            // L = w (F/Fmax)^2 - (R^T lambda) F, summed, plus lambda . tau.
            dual += (self.cost_of_force[i] * f - g) * f;
        }
        if let Some(c) = cost {
            // min over r of c r^2 - lambda r = -lambda^2 / (4c).
            dual -= squared / (4.0 * c);
        }
        dual
    }

    /// R F(lambda) + r(lambda) - tau into `self.residual`, using `self.force`.
    fn torque_residual(&mut self, p: &StaticProblem, cost: Option<f64>) {
        let n = self.n_dof;
        let residual = self.residual.as_mut_slice();
        for (r, t) in residual.iter_mut().zip(p.torque.iter()) {
            *r = -t;
        }
        for i in 0..self.n_muscles {
            let (f, len) = (self.force[i], self.col_len[i]);
            let rows = &self.col_rows[i * n..i * n + len];
            let vals = &self.col_vals[i * n..i * n + len];
            for (&j, &v) in rows.iter().zip(vals) {
                residual[j] += v * f;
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
        self.newton_from(p, cost, max_iter, false)
    }

    /// Newton iterations from `self.lambda`; (iterations, converged). With `active_first` (and
    /// a converged solve before), the first step is the one the last solve's active set gives
    /// (see `solve`).
    fn newton_from(
        &mut self,
        p: &StaticProblem,
        cost: Option<f64>,
        max_iter: usize,
        active_first: bool,
    ) -> (usize, bool) {
        let active_first = active_first && self.have_states;
        // Set again on the way out where it holds.
        self.fresh = None;
        let tol = TORQUE_TOLERANCE * p.torque.amax().max(1.0);
        // Scales from the sparse columns (load_columns): the largest k_i R_ji^2 and k_i |R_i|^2.
        let (mut scale, mut stiffest) = (0.0f64, 0.0f64);
        for i in 0..self.n_muscles {
            let k = self.gain[i];
            let a = i * self.n_dof;
            let vals = &self.col_vals[a..a + self.col_len[i]];
            let (sq, big) = vals
                .iter()
                .fold((0.0f64, 0.0f64), |(s, b), v| (s + v * v, b.max(v.abs())));
            stiffest = stiffest.max(k * sq);
            scale = scale.max(p.force_scale[i] * p.force_scale[i] * big * big);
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
                self.record_states(p);
                self.fresh = Some(cost);
                return (it, true);
            }
            let from_states = active_first && it == 0;
            if from_states {
                self.active_set_residual(p, cost);
            }
            // J = sum over free muscles k_i R_i R_i^T (+ I / 2c), with a tiny ridge so that a
            // DoF no free muscle crosses cannot make it singular.
            // (On the slices: nalgebra's element iterators are several times slower here.)
            self.jac.as_mut_slice().fill(0.0);
            for i in 0..self.n_muscles {
                let k = self.gain[i];
                let u = k * self.rt_lambda[i];
                // On the lower kink (as at lambda = 0) the muscle counts as free: that choice
                // of generalised derivative makes the first step the unconstrained solution.
                let free = if from_states {
                    self.state[i] == 0
                } else {
                    u >= p.lower[i] && u < p.upper[i]
                };
                if !free {
                    continue;
                }
                let base = i * self.n_dof;
                let len = self.col_len[i];
                let (rows, vals) = (
                    &self.col_rows[base..base + len],
                    &self.col_vals[base..base + len],
                );
                // The upper triangle (row jb <= column ja: the rows are in increasing order),
                // which `cholesky_upper` factors with contiguous columns.
                let jac = self.jac.as_mut_slice();
                let n_dof = self.n_dof;
                for (a, (&ja, &va)) in rows.iter().zip(vals).enumerate() {
                    let kv = k * va;
                    let col = &mut jac[ja * n_dof..(ja + 1) * n_dof];
                    for (&jb, &vb) in rows[..=a].iter().zip(&vals[..=a]) {
                        col[jb] += kv * vb;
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
                self.work
                    .as_mut_slice()
                    .copy_from_slice(self.jac.as_slice());
                for j in 0..self.n_dof {
                    self.work[(j, j)] += ridge;
                }
                self.step.copy_from(&self.residual);
                self.step.neg_mut();
                if cholesky_upper(&mut self.work) {
                    cholesky_upper_substitute(&self.work, &mut self.step);
                    factored = true;
                    break;
                }
                ridge = ridge * 100.0 + 1e-12 * scale;
            }
            if !factored {
                return (it, false);
            }
            if from_states {
                // The full step to the answer of the last solve's active set.
                self.lambda += &self.step;
                if !self.lambda.iter().all(|v| v.is_finite()) {
                    return (it + 1, false);
                }
                dual = self.evaluate(p, false, cost);
                continue;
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
        let converged = self.residual.amax() <= tol.max(floor);
        if converged {
            self.record_states(p);
        }
        self.fresh = Some(cost);
        (max_iter, converged)
    }

    /// Each muscle's place at `self.lambda` (with `self.rt_lambda` current), as the Jacobian
    /// counts it.
    fn record_states(&mut self, p: &StaticProblem) {
        for i in 0..self.n_muscles {
            let u = self.gain[i] * self.rt_lambda[i];
            self.state[i] = if u < p.lower[i] {
                -1
            } else if u >= p.upper[i] {
                1
            } else {
                0
            };
        }
        self.have_states = true;
    }

    /// R F + r - tau into `self.residual` with the forces the recorded states give at
    /// `self.lambda`: k_i R_i^T lambda for the free muscles, the bound for the others. The
    /// Newton step from it with those muscles free solves the problem on that active set.
    fn active_set_residual(&mut self, p: &StaticProblem, cost: Option<f64>) {
        for i in 0..self.n_muscles {
            self.force[i] = match self.state[i] {
                -1 => p.lower[i],
                1 => p.upper[i],
                _ => self.gain[i] * self.rt_lambda[i],
            };
        }
        self.torque_residual(p, cost);
    }

    /// The step length t > 0 that maximises the dual along `self.step` from `self.lambda`
    /// (with `self.rt_lambda` and `self.force` for lambda), or None if it is not finite.
    /// The dual's derivative along the step, phi'(t) = d.tau - sum_i s_i F_i(t) - d.(lambda +
    /// t d) / 2c with s = R^T d and F_i(t) = clip(k_i (g_i + t s_i), lower_i, upper_i), is
    /// continuous, piecewise linear and non-increasing; its slope phi'' = -sum over free
    /// muscles k_i s_i^2 - |d|^2 / 2c changes only where a muscle reaches or leaves a bound.
    /// The search walks those breakpoints in increasing order (a min-heap: near the optimum the
    /// root comes after a few of them, so most are never ordered), updating phi' and phi''
    /// by each muscle's change, and returns the root of the segment where phi' reaches zero.
    /// No allocation.
    fn exact_step(&mut self, p: &StaticProblem, cost: Option<f64>, slope: f64) -> Option<f64> {
        if slope.is_nan() || slope <= 0.0 {
            return None;
        }
        self.breaks.clear();
        let mut curvature = match cost {
            Some(c) => -self.step.norm_squared() / (2.0 * c),
            None => 0.0,
        };
        // The largest single change of phi'', for telling a rounding residue from curvature.
        let mut largest = -curvature;
        for i in 0..self.n_muscles {
            let a = i * self.n_dof;
            let n = self.col_len[i];
            let s: f64 = self.col_rows[a..a + n]
                .iter()
                .zip(&self.col_vals[a..a + n])
                .map(|(&j, &v)| v * self.step[j])
                .sum();
            self.rt_step[i] = s;
            if s == 0.0 {
                continue;
            }
            let k = self.gain[i];
            let (lo, hi) = (p.lower[i], p.upper[i]);
            let u = k * self.rt_lambda[i];
            // Free just after t = 0: strictly inside, or on a bound and moving inwards.
            let free = (u > lo || (u == lo && s > 0.0)) && (u < hi || (u == hi && s < 0.0));
            let ks2 = k * s * s;
            largest = largest.max(ks2);
            if free {
                curvature -= ks2;
            }
            // Where u + t k s meets each bound: entering the free range adds -k s^2 to phi'',
            // leaving it removes it.
            let ks = k * s;
            let (enter, leave) = if s > 0.0 { (lo, hi) } else { (hi, lo) };
            let t_enter = (enter - u) / ks;
            let t_leave = (leave - u) / ks;
            if t_enter > 0.0 && t_enter.is_finite() {
                self.breaks.push(Break {
                    t: t_enter,
                    curvature: -ks2,
                });
            }
            if t_leave > 0.0 && t_leave.is_finite() {
                self.breaks.push(Break {
                    t: t_leave,
                    curvature: ks2,
                });
            }
        }
        heapify(&mut self.breaks);
        let (mut t, mut v) = (0.0f64, slope);
        while let Some(b) = pop_min(&mut self.breaks) {
            let v_at = v + curvature * (b.t - t);
            if v_at <= 0.0 {
                break;
            }
            t = b.t;
            v = v_at;
            curvature += b.curvature;
        }
        // phi'' is a running sum of +-k s^2 terms: below 1e-12 of the largest it is their
        // rounding, not curvature.
        let root = if curvature < -1e-12 * largest {
            t - v / curvature
        } else {
            // No curvature past the last breakpoint and still rising: the dual rises without
            // bound along the step (no solution within the bounds); take a long step.
            (2.0 * t).max(1.0)
        };
        root.is_finite().then_some(root.max(t))
    }

    fn finish(
        &mut self,
        p: &StaticProblem,
        cost: Option<f64>,
        out: &mut StaticSolution,
        iterations: usize,
    ) {
        if self.fresh != Some(cost) {
            self.evaluate(p, false, cost);
            self.torque_residual(p, cost);
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Two flexors and an extensor on one joint, asked for 0.3 N m: with cheap reserves
    /// (c = 10) the solve leaves r = lambda / 2c of reserve; the re-solve without reserves gives
    /// the no-reserve optimum exactly (the closed form F_i = Fmax_i^2 r_i tau / sum Fmax_k^2
    /// r_k^2 over the muscles that pull, the extensor at 0). Asked for 3 N m, beyond the 1.5 N m
    /// the flexors can make, it does not converge and leaves the answer with reserves alone.
    #[test]
    fn solve_without_reserves_removes_the_trade_off_and_leaves_infeasible_frames_alone() {
        let r = DMatrix::from_row_slice(1, 3, &[0.01, 0.005, -0.008]);
        let f_max = DVector::from_column_slice(&[100.0, 100.0, 80.0]);
        let mut p = StaticProblem::paper(r.clone(), DVector::from_element(1, 0.3), f_max.clone())
            .unwrap()
            .with_reserves(10.0);
        let mut solver = DualSolver::new(1, 3);
        let mut exact = DualSolver::new(1, 3);
        let mut out = StaticSolution::zeros(1, 3);
        solver.solve(&p, &mut out);
        assert!(
            matches!(out.status, Status::SolvedWithReserves { .. }),
            "{out:?}"
        );
        assert!(exact.solve_without_reserves(&p, &mut out));
        assert_eq!(out.status, Status::Solved);
        assert_eq!(out.reserve[0], 0.0);
        let sum: f64 = (0..2).map(|i| (f_max[i] * r[(0, i)]).powi(2)).sum();
        for i in 0..2 {
            let expected = f_max[i].powi(2) * r[(0, i)] * 0.3 / sum;
            assert!((out.force[i] - expected).abs() < 1e-9, "{out:?}");
        }
        assert!(out.force[2].abs() < 1e-12);
        // Beyond the flexors' capacity: no answer without reserves, `out` untouched.
        p.torque[0] = 3.0;
        solver.solve(&p, &mut out);
        let before = out.clone();
        assert!(matches!(out.status, Status::SolvedWithReserves { .. }));
        assert!(!exact.solve_without_reserves(&p, &mut out));
        assert_eq!(out, before);
    }

    /// The three problems of the test above, as one movement: (torque of the one DoF) ->
    /// problem with cheap reserves (c = 10).
    fn one_joint(tau: f64) -> StaticProblem {
        let r = DMatrix::from_row_slice(1, 3, &[0.01, 0.005, -0.008]);
        let f_max = DVector::from_column_slice(&[100.0, 100.0, 80.0]);
        StaticProblem::paper(r, DVector::from_element(1, tau), f_max)
            .unwrap()
            .with_reserves(10.0)
    }

    /// A warm solve whose active set has not changed since the last one is answered by its
    /// first step (the answer on that active set), wherever the linear prediction of the
    /// multipliers puts the muscles. Two DoF, three muscles (one crossing both), every muscle
    /// free at every frame: from frames at 0.3 and 0.9 N m the prediction is the multipliers of
    /// 1.5 N m, which put muscles at Fmax, while the frame asks for 0.4 N m (all free).
    #[test]
    fn an_unchanged_active_set_is_solved_in_one_step() {
        let r = DMatrix::from_row_slice(2, 3, &[0.01, 0.005, 0.0, 0.0, 0.006, 0.01]);
        let f_max = DVector::from_element(3, 100.0);
        let frame = |tau: f64| {
            StaticProblem::paper(r.clone(), DVector::from_element(2, tau), f_max.clone()).unwrap()
        };
        let mut solver = DualSolver::new(2, 3);
        let mut out = StaticSolution::zeros(2, 3);
        let mut cold = DualSolver::new(2, 3);
        let mut exact = StaticSolution::zeros(2, 3);
        for (k, tau) in [0.3, 0.9, 0.4].into_iter().enumerate() {
            solver.solve(&frame(tau), &mut out);
            assert_eq!(out.status, Status::Solved);
            assert!(out.force.iter().all(|f| *f > 0.0 && *f < 100.0), "{out:?}");
            cold.reset();
            cold.solve(&frame(tau), &mut exact);
            assert!((&out.force - &exact.force).amax() < 1e-9);
            if k == 2 {
                // The prediction (1.5 N m) would put the first muscle beyond Fmax.
                let predicted = 2.0 * 0.9 - 0.3;
                let mut beyond = StaticSolution::zeros(2, 3);
                cold.reset();
                cold.solve(&frame(predicted), &mut beyond);
                assert!(beyond.force.iter().any(|f| *f >= 100.0), "{beyond:?}");
                assert_eq!(out.iterations, 1);
            }
        }
    }

    /// The multipliers of a solve with reserves prove a torque beyond the muscles' capacity
    /// out of reach, by as much as it is (one DoF: the bound is exact); no multipliers can do
    /// so for a torque within it (weak duality: y . tau = y . R F for the F that makes it, at
    /// most the bound).
    #[test]
    fn multipliers_prove_infeasible_frames_and_never_feasible_ones() {
        let mut solver = DualSolver::new(1, 3);
        let mut out = StaticSolution::zeros(1, 3);
        let p = one_joint(3.0);
        solver.solve(&p, &mut out);
        // 1.5 N m short by 1.5: the bound is what is missing.
        let bound = solver.reserve_lower_bound(&p, &out.multiplier);
        assert!((bound - 1.5).abs() < 1e-9, "{bound}");
        // Extension beyond the extensor's 0.64 N m: the other sign.
        let p = one_joint(-0.7);
        solver.reset();
        solver.solve(&p, &mut out);
        assert!(out.multiplier[0] < 0.0);
        let bound = solver.reserve_lower_bound(&p, &out.multiplier);
        assert!((bound - 0.06).abs() < 1e-9, "{bound}");
        for tau in [-0.6, 0.0, 0.3, 1.49] {
            let p = one_joint(tau);
            for y in [-1e6, -1.0, 0.0, 1e-3, 1.0, 1e6] {
                let y = DVector::from_element(1, y);
                assert_eq!(solver.reserve_lower_bound(&p, &y), 0.0, "tau {tau} y {y}");
            }
        }
    }

    /// Over a movement that leaves the muscles' capacity and comes back, the warm solve
    /// without reserves gives the cold no-reserve optimum on every frame within reach and
    /// declines the ones beyond it (leaving the answer alone), and solve_dearer gives what a
    /// cold solve at the dearer cost gives.
    #[test]
    fn warm_solves_without_reserves_and_dearer_reserves_match_cold_solves() {
        let mut warm = DualSolver::new(1, 3);
        let mut cold = DualSolver::new(1, 3);
        let mut with_reserves = DualSolver::new(1, 3);
        let mut dearer = DualSolver::new(1, 3);
        let (mut a, mut b) = (StaticSolution::zeros(1, 3), StaticSolution::zeros(1, 3));
        let mut declined = 0;
        for k in 0..60 {
            // 0 -> 2 N m and back (capacity 1.5 N m), in steps of 1/15 N m.
            let tau = 2.0 * (1.0 - ((k as f64) / 30.0 - 1.0).abs());
            let mut p = one_joint(tau);
            with_reserves.solve(&p, &mut a);
            if !warm.solve_warm_without_reserves(&p, &mut a, POLISH_ITERATIONS) {
                // Cold, or beyond reach: the polish from the solve with reserves decides.
                let before = a.clone();
                if !warm.solve_without_reserves(&p, &mut a) {
                    assert!(tau > 1.5 - 1e-9, "frame {k}: tau {tau}");
                    assert_eq!(a, before);
                    declined += 1;
                    // Dearer reserves from this solve's multipliers, against a cold solve.
                    p.reserve_cost = Some(1e4);
                    assert!(dearer.solve_dearer(&p, &before.multiplier, 1e4, 1e3, &mut b));
                    cold.reset();
                    let mut c = StaticSolution::zeros(1, 3);
                    cold.solve(&p, &mut c);
                    assert!((&b.force - &c.force).amax() < 1e-9, "frame {k}");
                    assert!((&b.reserve - &c.reserve).amax() < 1e-12, "frame {k}");
                    continue;
                }
            }
            assert!(tau <= 1.5 + 1e-9, "frame {k}: tau {tau}");
            let q = StaticProblem {
                reserve_cost: None,
                ..p.clone()
            };
            cold.reset();
            cold.solve(&q, &mut b);
            assert_eq!(a.status, Status::Solved);
            assert!((&a.force - &b.force).amax() < 1e-9, "frame {k}");
        }
        // Frames 23-37 are beyond 1.5 N m.
        assert_eq!(declined, 15);
    }

    #[test]
    fn the_heap_yields_breakpoints_in_increasing_order() {
        let ts = [0.5, 3.0, 0.1, 2.0, 0.1, 7.5, 1.0];
        let mut h: Vec<Break> = ts.iter().map(|&t| Break { t, curvature: 0.0 }).collect();
        heapify(&mut h);
        let mut out = Vec::new();
        while let Some(b) = pop_min(&mut h) {
            out.push(b.t);
        }
        let mut sorted = ts.to_vec();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(out, sorted);
    }
}
