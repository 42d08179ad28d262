//! The other criteria of the static problem, solved exactly by a primal-dual interior-point
//! method built for its structure.
//!
//! - [`Criterion::Cubic`]: minimise sum_i w_i (F_i / Fmax_i)^3 (forces >= 0, where it is convex).
//! - [`Criterion::MinMax`]: minimise the largest F_i / Fmax_i, an LP made unique by a tiny
//!   quadratic term: minimise t + eps sum_i w_i (F_i / Fmax_i)^2 subject to F_i / Fmax_i <= t,
//!   with eps = [`MINMAX_REGULARISER`]. The regulariser moves t above the LP's optimum by at most
//!   eps sum_i w_i (at most 38e-6 for 38 muscles at unit weight) and picks, among the force sets
//!   that share the optimal largest ratio, the one of least sum of squares.
//! - [`Criterion::Quadratic`] (the paper's) is solved here too, as a cross-check of the dual
//!   solver; [`crate::DualSolver`] is the fast path for it.
//!
//! Variables are scaled as in the reference solver: x = F / Fmax, s = sqrt(c) r (reserves), and
//! t for min/max. Every inequality (upper and lower bounds, x_i <= t) has a slack and a dual;
//! each Newton step eliminates them and the primal variables (the Hessian is diagonal, plus one
//! row and column for t), leaving one n_dof x n_dof system A D^-1 A^T, factored by Cholesky and
//! used twice (Mehrotra's predictor and corrector). Muscles whose bounds coincide (zero
//! capacity) are fixed, not variables. Without reserves, a frame the method cannot make feasible
//! is re-solved with heavily penalised reserves and reported [`Status::Infeasible`] with the
//! residual, as the other solvers do.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::{reserve_status, StaticProblem, StaticSolution, Status};

/// What the static optimisation minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Criterion {
    /// sum_i w_i (F_i / Fmax_i)^2 (the paper, eq. 1).
    #[default]
    Quadratic,
    /// sum_i w_i (F_i / Fmax_i)^3 (Crowninshield & Brand 1981: maximises endurance).
    Cubic,
    /// max_i F_i / Fmax_i, with [`MINMAX_REGULARISER`] (Rasmussen et al. 2001: the min/max
    /// criterion, the limit of the p-norm criteria as p grows).
    MinMax,
}

/// eps of the min/max criterion's quadratic term (see the module docs).
pub const MINMAX_REGULARISER: f64 = 1e-6;

/// Iteration cap; the method typically needs 15-30 iterations.
const MAX_ITERATIONS: usize = 100;
/// Convergence: scaled primal and dual residuals and the complementarity gap below this.
const TOLERANCE: f64 = 1e-10;

/// The criterion's value at forces `force` (the min/max value without its regulariser).
pub fn criterion_value(p: &StaticProblem, criterion: Criterion, force: &DVector<f64>) -> f64 {
    let ratio = |i: usize| force[i] / p.force_scale[i];
    let n = p.n_muscles();
    match criterion {
        Criterion::Quadratic => (0..n).map(|i| p.weight[i] * ratio(i).powi(2)).sum(),
        Criterion::Cubic => (0..n)
            .map(|i| p.weight[i] * ratio(i).max(0.0).powi(3))
            .sum(),
        Criterion::MinMax => (0..n).map(ratio).fold(0.0, f64::max),
    }
}

/// The interior-point solver for problems of one shape and criterion. Its buffers are made
/// once; a solve allocates only in the rare infeasible-without-reserves path.
#[derive(Debug, Clone)]
pub struct InteriorSolver {
    criterion: Criterion,
    n_dof: usize,
    n_muscles: usize,
    /// Scaled bounds, and which muscles are variables (bounds apart).
    lo: Vec<f64>,
    up: Vec<f64>,
    free: Vec<usize>,
    /// The free muscles' columns of A = R diag(Fmax), sparse: rows and values from col_start.
    col_start: Vec<usize>,
    col_row: Vec<usize>,
    col_val: Vec<f64>,
    /// Torques left for the free muscles.
    b: Vec<f64>,
    x: Vec<f64>,
    s: Vec<f64>,
    t: f64,
    y: Vec<f64>,
    /// Slacks and duals of the upper, lower and (min/max) x <= t rows.
    su: Vec<f64>,
    zu: Vec<f64>,
    sl: Vec<f64>,
    zl: Vec<f64>,
    sm: Vec<f64>,
    zm: Vec<f64>,
    /// Per iteration: dual residuals (x, s), primal residual, D_x^-1, x <= t weights.
    rd: Vec<f64>,
    rd_s: Vec<f64>,
    rp: Vec<f64>,
    dinv: Vec<f64>,
    wm: Vec<f64>,
    /// The step: predictor's directions (for Mehrotra's second-order term), then the corrector's.
    step: Step,
    pred: Step,
    schur: DMatrix<f64>,
    rhs: DVector<f64>,
}

/// One Newton direction.
#[derive(Debug, Clone)]
struct Step {
    dx: Vec<f64>,
    ds: Vec<f64>,
    dy: Vec<f64>,
    dt: f64,
    dsu: Vec<f64>,
    dzu: Vec<f64>,
    dsl: Vec<f64>,
    dzl: Vec<f64>,
    dsm: Vec<f64>,
    dzm: Vec<f64>,
}

impl Step {
    fn new(n_dof: usize, n: usize) -> Step {
        let v = |k| vec![0.0; k];
        Step {
            dx: v(n),
            ds: v(n_dof),
            dy: v(n_dof),
            dt: 0.0,
            dsu: v(n),
            dzu: v(n),
            dsl: v(n),
            dzl: v(n),
            dsm: v(n),
            dzm: v(n),
        }
    }

    fn clear(&mut self) {
        for v in [
            &mut self.dx,
            &mut self.dsu,
            &mut self.dzu,
            &mut self.dsl,
            &mut self.dzl,
            &mut self.dsm,
            &mut self.dzm,
        ] {
            v.fill(0.0);
        }
        self.dt = 0.0;
    }
}

impl InteriorSolver {
    pub fn new(n_dof: usize, n_muscles: usize, criterion: Criterion) -> Self {
        let v = |n| vec![0.0; n];
        InteriorSolver {
            criterion,
            n_dof,
            n_muscles,
            lo: v(n_muscles),
            up: v(n_muscles),
            free: Vec::with_capacity(n_muscles),
            col_start: Vec::with_capacity(n_muscles + 1),
            col_row: Vec::with_capacity(n_dof * n_muscles),
            col_val: Vec::with_capacity(n_dof * n_muscles),
            b: v(n_dof),
            x: v(n_muscles),
            s: v(n_dof),
            t: 0.0,
            y: v(n_dof),
            su: v(n_muscles),
            zu: v(n_muscles),
            sl: v(n_muscles),
            zl: v(n_muscles),
            sm: v(n_muscles),
            zm: v(n_muscles),
            rd: v(n_muscles),
            rd_s: v(n_dof),
            rp: v(n_dof),
            dinv: v(n_muscles),
            wm: v(n_muscles),
            step: Step::new(n_dof, n_muscles),
            pred: Step::new(n_dof, n_muscles),
            schur: DMatrix::zeros(n_dof, n_dof),
            rhs: DVector::zeros(n_dof),
        }
    }

    pub fn criterion(&self) -> Criterion {
        self.criterion
    }

    /// Solves `p` with this solver's criterion into `out`.
    pub fn solve(&mut self, p: &StaticProblem, out: &mut StaticSolution) {
        if self.run(p, p.reserve_cost, out) {
            return;
        }
        if p.reserve_cost.is_none() {
            // Infeasible (or too hard) without reserves: measure how far, with penalised ones.
            let mut tmp = StaticSolution::zeros(self.n_dof, self.n_muscles);
            if self.run(p, Some(1e6), &mut tmp) {
                let (dof, r) =
                    tmp.reserve
                        .iter()
                        .copied()
                        .enumerate()
                        .fold(
                            (0, 0.0f64),
                            |b, (j, r)| if r.abs() > b.1.abs() { (j, r) } else { b },
                        );
                out.force.copy_from(&tmp.force);
                out.multiplier.copy_from(&tmp.multiplier);
                out.reserve.fill(0.0);
                out.iterations += tmp.iterations;
                out.torque_residual = r.abs();
                out.status = Status::Infeasible { dof, residual: -r };
                return;
            }
        }
        out.status = Status::MaxIterations;
    }

    /// The criterion's gradient and (diagonal) Hessian in x_i.
    fn grad_hess(&self, p: &StaticProblem, i: usize, x: f64) -> (f64, f64) {
        let w = p.weight[i];
        match self.criterion {
            Criterion::Quadratic => (2.0 * w * x, 2.0 * w),
            Criterion::Cubic => (3.0 * w * x * x, 6.0 * w * x.max(0.0)),
            Criterion::MinMax => (
                2.0 * MINMAX_REGULARISER * w * x,
                2.0 * MINMAX_REGULARISER * w,
            ),
        }
    }

    /// Sets up bounds, the free muscles' sparse columns and the starting point.
    fn setup(&mut self, p: &StaticProblem) {
        let (m, n) = (self.n_dof, self.n_muscles);
        let cubic = self.criterion == Criterion::Cubic;
        self.free.clear();
        self.col_start.clear();
        self.col_row.clear();
        self.col_val.clear();
        self.b.copy_from_slice(p.torque.as_slice());
        for i in 0..n {
            let l = p.lower[i] / p.force_scale[i];
            // The cubic criterion is only convex for F >= 0.
            self.lo[i] = if cubic { l.max(0.0) } else { l };
            self.up[i] = (p.upper[i] / p.force_scale[i]).max(self.lo[i]);
            if self.up[i] - self.lo[i] < 1e-12 {
                // A fixed muscle: its force is a known torque.
                for j in 0..m {
                    self.b[j] -= p.moment_arm[(j, i)] * p.force_scale[i] * self.lo[i];
                }
                self.x[i] = self.lo[i];
                continue;
            }
            self.free.push(i);
            self.col_start.push(self.col_row.len());
            for j in 0..m {
                let a = p.moment_arm[(j, i)] * p.force_scale[i];
                if a != 0.0 {
                    self.col_row.push(j);
                    self.col_val.push(a);
                }
            }
        }
        self.col_start.push(self.col_row.len());
        // Start in the middle of each box, t above every x, duals 1 / width.
        let mut x_max = 0.0f64;
        for &i in &self.free {
            self.x[i] = 0.5 * (self.lo[i] + self.up[i]);
            x_max = x_max.max(self.x[i]);
            let width = self.up[i] - self.lo[i];
            self.su[i] = self.up[i] - self.x[i];
            self.sl[i] = self.x[i] - self.lo[i];
            self.zu[i] = 1.0 / width;
            self.zl[i] = 1.0 / width;
        }
        self.t = x_max + 0.5;
        for &i in &self.free {
            self.sm[i] = self.t - self.x[i];
            self.zm[i] = 1.0;
        }
        self.s.fill(0.0);
        self.y.fill(0.0);
    }

    /// One interior-point solve with reserve cost `cost`; true when it converged (and `out`
    /// holds the answer and its status).
    fn run(&mut self, p: &StaticProblem, cost: Option<f64>, out: &mut StaticSolution) -> bool {
        let (m, n) = (self.n_dof, self.n_muscles);
        let minmax = self.criterion == Criterion::MinMax;
        let sqrt_c = cost.map(f64::sqrt);
        self.setup(p);
        let nf = self.free.len();
        let scale_b = self.b.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let n_ineq = (if minmax { 3 } else { 2 } * nf).max(1) as f64;
        let mut iterations = 0;
        let mut converged = false;
        while iterations < MAX_ITERATIONS {
            iterations += 1;
            // Residuals: r_p = A x + s / sqrt(c) - b; r_d = grad f + A^T y + G^T z.
            for j in 0..m {
                self.rp[j] = -self.b[j] + sqrt_c.map_or(0.0, |sc| self.s[j] / sc);
            }
            let (mut rd_max, mut gap, mut rt) = (0.0f64, 0.0, 0.0);
            for k in 0..nf {
                let i = self.free[k];
                let mut aty = 0.0;
                for v in self.col_start[k]..self.col_start[k + 1] {
                    let (j, a) = (self.col_row[v], self.col_val[v]);
                    self.rp[j] += a * self.x[i];
                    aty += a * self.y[j];
                }
                let mut rd = self.grad_hess(p, i, self.x[i]).0 + aty + self.zu[i] - self.zl[i];
                gap += self.su[i] * self.zu[i] + self.sl[i] * self.zl[i];
                if minmax {
                    rd += self.zm[i];
                    gap += self.sm[i] * self.zm[i];
                    rt -= self.zm[i];
                }
                self.rd[i] = rd;
                rd_max = rd_max.max(rd.abs());
            }
            if minmax {
                rt += 1.0;
                rd_max = rd_max.max(rt.abs());
            }
            if let Some(sc) = sqrt_c {
                for j in 0..m {
                    self.rd_s[j] = 2.0 * self.s[j] + self.y[j] / sc;
                    rd_max = rd_max.max(self.rd_s[j].abs());
                }
            }
            let rp_max = self.rp.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let mu = gap / n_ineq;
            if rp_max <= TOLERANCE * scale_b && rd_max <= TOLERANCE && mu <= TOLERANCE * 1e-5 {
                converged = true;
                break;
            }
            if !(rp_max.is_finite() && rd_max.is_finite() && mu.is_finite()) {
                break;
            }
            // D = H + G^T W G: diagonal in x, plus the t row and column for min/max.
            let mut sigma_t = 0.0;
            for &i in &self.free {
                let rest = self.grad_hess(p, i, self.x[i]).1
                    + self.zu[i] / self.su[i]
                    + self.zl[i] / self.sl[i];
                let wm = if minmax { self.zm[i] / self.sm[i] } else { 0.0 };
                self.dinv[i] = 1.0 / (rest + wm);
                self.wm[i] = wm;
                // sigma_t = sum wm - sum wm^2 / D, written without cancellation.
                sigma_t += wm * rest * self.dinv[i];
            }
            if minmax && sigma_t.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                break;
            }
            // Schur complement M = A D^-1 A^T (+ rank one for t, + reserves' I / (2c)).
            self.schur.fill(0.0);
            for k in 0..nf {
                let i = self.free[k];
                let (a0, a1) = (self.col_start[k], self.col_start[k + 1]);
                for u in a0..a1 {
                    let (j, aj) = (self.col_row[u], self.col_val[u] * self.dinv[i]);
                    for v in u..a1 {
                        self.schur[(j, self.col_row[v])] += aj * self.col_val[v];
                    }
                }
            }
            if minmax {
                self.rhs.fill(0.0);
                for k in 0..nf {
                    let i = self.free[k];
                    let g = self.wm[i] * self.dinv[i];
                    for u in self.col_start[k]..self.col_start[k + 1] {
                        self.rhs[self.col_row[u]] += self.col_val[u] * g;
                    }
                }
                for j in 0..m {
                    for k in j..m {
                        self.schur[(j, k)] += self.rhs[j] * self.rhs[k] / sigma_t;
                    }
                }
            }
            for j in 0..m {
                if let Some(sc) = sqrt_c {
                    self.schur[(j, j)] += 1.0 / (2.0 * sc * sc);
                }
                // A tiny ridge keeps a rank-deficient R (a DoF no free muscle crosses) factorable.
                self.schur[(j, j)] += 1e-14 * (1.0 + self.schur[(j, j)]);
            }
            if !crate::dense::cholesky_upper(&mut self.schur) {
                break;
            }
            // Mehrotra: the predictor (no centring), then the corrector.
            self.pred.clear();
            let alpha_aff = self.direction(p, sqrt_c, 0.0, false, rt, sigma_t);
            std::mem::swap(&mut self.pred, &mut self.step);
            let mut gap_aff = 0.0;
            for &i in &self.free {
                let a = alpha_aff;
                let d = &self.pred;
                gap_aff += (self.su[i] + a * d.dsu[i]) * (self.zu[i] + a * d.dzu[i])
                    + (self.sl[i] + a * d.dsl[i]) * (self.zl[i] + a * d.dzl[i]);
                if minmax {
                    gap_aff += (self.sm[i] + a * d.dsm[i]) * (self.zm[i] + a * d.dzm[i]);
                }
            }
            let centring = (gap_aff / n_ineq / mu.max(1e-300)).clamp(0.0, 1.0).powi(3);
            let alpha = self.direction(p, sqrt_c, centring * mu, true, rt, sigma_t);
            let alpha = (0.99 * alpha).min(1.0);
            let d = &self.step;
            let finite = alpha.is_finite()
                && d.dt.is_finite()
                && d.dx
                    .iter()
                    .chain(&d.dy)
                    .chain(&d.dzu)
                    .chain(&d.dzl)
                    .chain(&d.dzm)
                    .all(|v| v.is_finite());
            if !finite {
                break;
            }
            for &i in &self.free {
                self.x[i] += alpha * d.dx[i];
                self.su[i] += alpha * d.dsu[i];
                self.zu[i] += alpha * d.dzu[i];
                self.sl[i] += alpha * d.dsl[i];
                self.zl[i] += alpha * d.dzl[i];
                if minmax {
                    self.sm[i] += alpha * d.dsm[i];
                    self.zm[i] += alpha * d.dzm[i];
                }
            }
            self.t += alpha * d.dt;
            for j in 0..m {
                self.y[j] += alpha * d.dy[j];
                if sqrt_c.is_some() {
                    self.s[j] += alpha * d.ds[j];
                }
            }
        }
        out.iterations = iterations;
        for i in 0..n {
            let f = (self.x[i] * p.force_scale[i]).clamp(p.lower[i].min(p.upper[i]), p.upper[i]);
            out.force[i] = if self.criterion == Criterion::Cubic {
                f.max(0.0)
            } else {
                f
            };
        }
        for j in 0..m {
            out.multiplier[j] = -self.y[j];
            out.reserve[j] = sqrt_c.map_or(0.0, |sc| self.s[j] / sc);
        }
        // |R F + r - tau|_inf, without a temporary vector.
        out.torque_residual = (0..m)
            .map(|j| {
                let rf: f64 = (0..n).map(|i| p.moment_arm[(j, i)] * out.force[i]).sum();
                (rf + out.reserve[j] - p.torque[j]).abs()
            })
            .fold(0.0, f64::max);
        if !out.force.iter().all(|v| v.is_finite()) {
            out.force.fill(0.0);
            out.status = Status::NumericalError;
            return false;
        }
        out.status = if cost.is_some() {
            reserve_status(&out.reserve)
        } else {
            Status::Solved
        };
        converged
    }

    /// One Newton direction into `self.step` for complementarity target `target` (with the
    /// predictor's second-order term when `second`), using the factored Schur complement;
    /// returns the largest step to the boundary of the slacks and duals.
    ///
    /// With inequalities G v + slack = h (upper: +x_i, lower: -x_i, min/max: x_i - t), the dual
    /// step dz = -(r_c + z d_slack) / slack and d_slack = -G dv eliminate to
    /// D dv + A^T dy = q with q = -r_d + G^T (r_c / slack), then M dy = A D^-1 q + r_p.
    fn direction(
        &mut self,
        _p: &StaticProblem,
        sqrt_c: Option<f64>,
        target: f64,
        second: bool,
        rt: f64,
        sigma_t: f64,
    ) -> f64 {
        let m = self.n_dof;
        let minmax = self.criterion == Criterion::MinMax;
        let nf = self.free.len();
        let pr = &self.pred;
        let rc =
            |s: f64, z: f64, ds: f64, dz: f64| s * z - target + if second { ds * dz } else { 0.0 };
        let st = &mut self.step;
        // q, x part (in st.dx) and t part.
        let mut qt = -rt;
        for &i in &self.free {
            let mut q = -self.rd[i] + rc(self.su[i], self.zu[i], pr.dsu[i], pr.dzu[i]) / self.su[i]
                - rc(self.sl[i], self.zl[i], pr.dsl[i], pr.dzl[i]) / self.sl[i];
            if minmax {
                let term = rc(self.sm[i], self.zm[i], pr.dsm[i], pr.dzm[i]) / self.sm[i];
                q += term;
                qt -= term;
            }
            st.dx[i] = q;
        }
        // D^-1 q through the t elimination: dt = (qt + sum g_i q_i) / sigma_t, g = wm D^-1.
        let arrow_t = |dx: &[f64], qt: f64| -> f64 {
            if !minmax {
                return 0.0;
            }
            let mut acc = qt;
            for &i in &self.free {
                acc += self.wm[i] * self.dinv[i] * dx[i];
            }
            acc / sigma_t
        };
        let t0 = arrow_t(&st.dx, qt);
        for j in 0..m {
            self.rhs[j] = self.rp[j] + sqrt_c.map_or(0.0, |sc| -self.rd_s[j] / 2.0 / sc);
        }
        for k in 0..nf {
            let i = self.free[k];
            let u = self.dinv[i] * (st.dx[i] + self.wm[i] * t0);
            for v in self.col_start[k]..self.col_start[k + 1] {
                self.rhs[self.col_row[v]] += self.col_val[v] * u;
            }
        }
        crate::dense::cholesky_upper_substitute(&self.schur, &mut self.rhs);
        st.dy.copy_from_slice(self.rhs.as_slice());
        // dv = D^-1 (q - A^T dy), t by the same elimination.
        for k in 0..nf {
            let i = self.free[k];
            let mut aty = 0.0;
            for v in self.col_start[k]..self.col_start[k + 1] {
                aty += self.col_val[v] * st.dy[self.col_row[v]];
            }
            st.dx[i] -= aty;
        }
        st.dt = arrow_t(&st.dx, qt);
        for &i in &self.free {
            st.dx[i] = self.dinv[i] * (st.dx[i] + self.wm[i] * st.dt);
        }
        if let Some(sc) = sqrt_c {
            for j in 0..m {
                st.ds[j] = (-self.rd_s[j] - st.dy[j] / sc) / 2.0;
            }
        }
        // Slack and dual steps, and the step to the boundary.
        let mut alpha = 1.0f64;
        let mut limit = |v: f64, d: f64| {
            if d < 0.0 {
                alpha = alpha.min(-v / d);
            }
        };
        for &i in &self.free {
            let dx = st.dx[i];
            st.dsu[i] = -dx;
            st.dzu[i] = -(rc(self.su[i], self.zu[i], pr.dsu[i], pr.dzu[i])
                + self.zu[i] * st.dsu[i])
                / self.su[i];
            st.dsl[i] = dx;
            st.dzl[i] = -(rc(self.sl[i], self.zl[i], pr.dsl[i], pr.dzl[i])
                + self.zl[i] * st.dsl[i])
                / self.sl[i];
            limit(self.su[i], st.dsu[i]);
            limit(self.zu[i], st.dzu[i]);
            limit(self.sl[i], st.dsl[i]);
            limit(self.zl[i], st.dzl[i]);
            if minmax {
                st.dsm[i] = st.dt - dx;
                st.dzm[i] = -(rc(self.sm[i], self.zm[i], pr.dsm[i], pr.dzm[i])
                    + self.zm[i] * st.dsm[i])
                    / self.sm[i];
                limit(self.sm[i], st.dsm[i]);
                limit(self.zm[i], st.dzm[i]);
            }
        }
        alpha
    }
}
