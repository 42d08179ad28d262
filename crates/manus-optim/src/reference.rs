//! The reference solver: the same quadratic program in clarabel (an interior-point conic
//! solver), kept across frames with clarabel's data-update API (presolve off, structural zeros
//! kept, so every frame has the same sparsity and only numbers change).
//!
//! Variables are scaled for conditioning: x = [F / Fmax; sqrt(c) r] (the second part only with
//! reserves); minimise 1/2 x^T P x with P = diag(2 w_i, 2), subject to
//! R diag(Fmax) x_F + x_r / sqrt(c) = tau (zero cone), x_F <= upper / Fmax and
//! -x_F <= -lower / Fmax (nonnegative cone). clarabel's equality duals z satisfy
//! P x + A^T z = 0, so the multipliers of R F + r = tau are lambda = -z.

use crate::{reserve_status, Criterion, StaticProblem, StaticSolution, Status};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// clarabel kept across frames for problems of one shape.
pub struct ClarabelSolver {
    n_dof: usize,
    n_muscles: usize,
    reserves: bool,
    solver: Option<DefaultSolver<f64>>,
    a_values: Vec<f64>,
    b: Vec<f64>,
    p_values: Vec<f64>,
}

impl std::fmt::Debug for ClarabelSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelSolver")
            .field("n_dof", &self.n_dof)
            .field("n_muscles", &self.n_muscles)
            .field("reserves", &self.reserves)
            .field("built", &self.solver.is_some())
            .finish()
    }
}

fn settings() -> DefaultSettings<f64> {
    // Tolerances tighter than clarabel's defaults (1e-8), so that it can serve as the
    // reference the fast solver is held to (1e-6 of Fmax on forces).
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .max_iter(400)
        .build()
        .expect("valid clarabel settings")
}

impl ClarabelSolver {
    /// A solver for `n_dof x n_muscles` problems, with or without reserve actuators.
    pub fn new(n_dof: usize, n_muscles: usize, reserves: bool) -> Self {
        ClarabelSolver {
            n_dof,
            n_muscles,
            reserves,
            solver: None,
            a_values: Vec::new(),
            b: Vec::new(),
            p_values: Vec::new(),
        }
    }

    fn fill(&mut self, p: &StaticProblem, c: f64) {
        let (m, n) = (self.n_dof, self.n_muscles);
        self.a_values.clear();
        for i in 0..n {
            for j in 0..m {
                self.a_values.push(p.moment_arm[(j, i)] * p.force_scale[i]);
            }
            self.a_values.push(1.0);
            self.a_values.push(-1.0);
        }
        if self.reserves {
            self.a_values.extend(std::iter::repeat_n(1.0 / c.sqrt(), m));
        }
        self.b.clear();
        self.b.extend(p.torque.iter());
        self.b.extend((0..n).map(|i| p.upper[i] / p.force_scale[i]));
        self.b
            .extend((0..n).map(|i| -p.lower[i] / p.force_scale[i]));
        self.p_values.clear();
        self.p_values.extend((0..n).map(|i| 2.0 * p.weight[i]));
        if self.reserves {
            self.p_values.extend(std::iter::repeat_n(2.0, m));
        }
    }

    fn build(&self) -> Option<DefaultSolver<f64>> {
        let (m, n) = (self.n_dof, self.n_muscles);
        let nvar = n + if self.reserves { m } else { 0 };
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        for i in 0..n {
            rowval.extend(0..m);
            rowval.push(m + i);
            rowval.push(m + n + i);
            colptr.push(rowval.len());
        }
        if self.reserves {
            for j in 0..m {
                rowval.push(j);
                colptr.push(rowval.len());
            }
        }
        let a = CscMatrix::new(m + 2 * n, nvar, colptr, rowval, self.a_values.clone());
        let pm = CscMatrix::new(
            nvar,
            nvar,
            (0..=nvar).collect(),
            (0..nvar).collect(),
            self.p_values.clone(),
        );
        let q = vec![0.0; nvar];
        let cones = [
            SupportedConeT::ZeroConeT(m),
            SupportedConeT::NonnegativeConeT(2 * n),
        ];
        DefaultSolver::new(&pm, &q, &a, &self.b, &cones, settings()).ok()
    }

    /// Solves `p` into `out`: updates the kept solver's numbers, or builds it on first use.
    pub fn solve(&mut self, p: &StaticProblem, out: &mut StaticSolution) {
        self.solve_with_reserve_cost(p, p.reserve_cost, out);
    }

    /// Solves `p` with reserves of cost `cost` in place of `p.reserve_cost` (a re-solve with
    /// dearer reserves is a setting of the solve, not an edit of the problem). A solver made
    /// without reserves ignores it.
    pub fn solve_with_reserve_cost(
        &mut self,
        p: &StaticProblem,
        cost: Option<f64>,
        out: &mut StaticSolution,
    ) {
        let c = cost.unwrap_or(crate::DEFAULT_RESERVE_COST);
        self.fill(p, c);
        let updated = match self.solver.as_mut() {
            Some(s) => {
                s.update_A(&self.a_values).is_ok()
                    && s.update_b(&self.b).is_ok()
                    && s.update_P(&self.p_values).is_ok()
            }
            None => false,
        };
        if !updated {
            self.solver = self.build();
        }
        self.run(p, c, out);
    }

    /// Solves `p` with a solver built for this frame alone (the cost of not keeping one).
    pub fn solve_rebuilt(&mut self, p: &StaticProblem, out: &mut StaticSolution) {
        let c = p.reserve_cost.unwrap_or(crate::DEFAULT_RESERVE_COST);
        self.fill(p, c);
        self.solver = self.build();
        self.run(p, c, out);
    }

    /// The solve itself, `c` the reserves' cost the numbers were filled with.
    fn run(&mut self, p: &StaticProblem, c: f64, out: &mut StaticSolution) {
        let (m, n) = (self.n_dof, self.n_muscles);
        let Some(solver) = self.solver.as_mut() else {
            out.status = Status::NumericalError;
            return;
        };
        solver.solve();
        let sol = &solver.solution;
        out.iterations = sol.iterations as usize;
        for i in 0..n {
            out.force[i] = (sol.x[i] * p.force_scale[i]).clamp(p.lower[i], p.upper[i]);
        }
        for j in 0..m {
            out.multiplier[j] = -sol.z[j];
            out.reserve[j] = if self.reserves {
                sol.x[n + j] / c.sqrt()
            } else {
                0.0
            };
        }
        let residual = &p.moment_arm * &out.force + &out.reserve - &p.torque;
        out.torque_residual = residual.amax();
        // clarabel can stop short of its tolerances on the badly scaled frames where expensive
        // reserves carry large torques; a solution that meets R F + r = tau to 1e-6 is used.
        let meets = out.torque_residual <= 1e-6 * p.torque.amax().max(1.0);
        let stopped_short = matches!(
            sol.status,
            SolverStatus::InsufficientProgress
                | SolverStatus::MaxIterations
                | SolverStatus::NumericalError
        );
        out.status =
            match sol.status {
                _ if stopped_short && meets && self.reserves => reserve_status(&out.reserve),
                SolverStatus::Solved | SolverStatus::AlmostSolved => {
                    if self.reserves {
                        reserve_status(&out.reserve)
                    } else {
                        Status::Solved
                    }
                }
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
                    if !self.reserves =>
                {
                    // Measure how far with penalised reserves (1e6: a heavier penalty than this
                    // is beyond clarabel's accuracy on these scales).
                    let mut with = ClarabelSolver::new(m, n, true);
                    let penalised = p.clone().with_reserves(1e6);
                    let mut tmp = StaticSolution::zeros(m, n);
                    with.solve(&penalised, &mut tmp);
                    if matches!(
                        tmp.status,
                        Status::Solved | Status::SolvedWithReserves { .. }
                    ) {
                        out.force.copy_from(&tmp.force);
                        let (dof, r) = tmp.reserve.iter().copied().enumerate().fold(
                            (0, 0.0f64),
                            |b, (j, r)| if r.abs() > b.1.abs() { (j, r) } else { b },
                        );
                        out.torque_residual = r.abs();
                        Status::Infeasible { dof, residual: -r }
                    } else {
                        Status::NumericalError
                    }
                }
                SolverStatus::MaxIterations | SolverStatus::MaxTime => Status::MaxIterations,
                _ => Status::NumericalError,
            };
        if !out.force.iter().all(|v| v.is_finite()) {
            out.force.fill(0.0);
            out.status = Status::NumericalError;
        }
    }
}

/// The reference for the other criteria (built per call: these are for checking and for
/// occasional use, not the per-frame path). Variables [x = F / Fmax; s = sqrt(c) r; e or t]:
/// - cubic: minimise sum w_i e_i + sum s_j^2 with (e_i, 1, x_i) in clarabel's power cone of
///   exponent 1/3 (e^(1/3) 1^(2/3) >= |x|, i.e. e >= |x|^3; x >= 0 by the bounds);
/// - min/max: minimise t + eps sum w_i x_i^2 + sum s_j^2 with x_i <= t;
/// - quadratic: as [`ClarabelSolver`].
///
/// The equality rows, bounds and reserve scaling are [`ClarabelSolver`]'s.
pub fn solve_criterion(p: &StaticProblem, criterion: Criterion, out: &mut StaticSolution) {
    let (m, n) = (p.n_dof(), p.n_muscles());
    let reserves = p.reserve_cost.is_some();
    let c = p.reserve_cost.unwrap_or(crate::DEFAULT_RESERVE_COST);
    let k = if reserves { m } else { 0 };
    let extra = match criterion {
        Criterion::Quadratic => 0,
        Criterion::Cubic => n,
        Criterion::MinMax => 1,
    };
    let nvar = n + k + extra;
    // Constraint rows: m equalities, n upper, n lower, then the criterion's rows.
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nvar];
    let mut b = Vec::new();
    b.extend(p.torque.iter());
    let lower = |i: usize| {
        let l = p.lower[i] / p.force_scale[i];
        if criterion == Criterion::Cubic {
            l.max(0.0)
        } else {
            l
        }
    };
    b.extend((0..n).map(|i| (p.upper[i] / p.force_scale[i]).max(lower(i))));
    b.extend((0..n).map(|i| -lower(i)));
    for (i, col) in cols.iter_mut().enumerate().take(n) {
        for j in 0..m {
            col.push((j, p.moment_arm[(j, i)] * p.force_scale[i]));
        }
        col.push((m + i, 1.0));
        col.push((m + n + i, -1.0));
    }
    for j in 0..k {
        cols[n + j].push((j, 1.0 / c.sqrt()));
    }
    let mut cones = vec![
        SupportedConeT::ZeroConeT(m),
        SupportedConeT::NonnegativeConeT(2 * n),
    ];
    let base = m + 2 * n;
    match criterion {
        Criterion::Quadratic => {}
        Criterion::Cubic => {
            // Rows base + 3i .. base + 3i + 2: s = (e_i, 1, x_i).
            for i in 0..n {
                cols[n + k + i].push((base + 3 * i, -1.0));
                cols[i].push((base + 3 * i + 2, -1.0));
                b.extend([0.0, 1.0, 0.0]);
                cones.push(SupportedConeT::PowerConeT(1.0 / 3.0));
            }
        }
        Criterion::MinMax => {
            // Rows base + i: s = t - x_i >= 0.
            for i in 0..n {
                cols[i].push((base + i, 1.0));
                cols[n + k].push((base + i, -1.0));
                b.push(0.0);
            }
            cones.push(SupportedConeT::NonnegativeConeT(n));
        }
    }
    let n_rows = b.len();
    let mut colptr = vec![0];
    let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
    for col in &mut cols {
        col.sort_by_key(|e| e.0);
        for &(r, v) in col.iter() {
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(n_rows, nvar, colptr, rowval, nzval);
    // P (upper triangle, diagonal) and q.
    let mut p_diag = vec![0.0; nvar];
    let mut q = vec![0.0; nvar];
    for (d, w) in p_diag.iter_mut().zip(p.weight.iter()) {
        *d = match criterion {
            Criterion::Quadratic => 2.0 * w,
            Criterion::Cubic => 0.0,
            Criterion::MinMax => 2.0 * crate::MINMAX_REGULARISER * w,
        };
    }
    for d in p_diag.iter_mut().skip(n).take(k) {
        *d = 2.0;
    }
    match criterion {
        Criterion::Quadratic => {}
        Criterion::Cubic => {
            for i in 0..n {
                q[n + k + i] = p.weight[i];
            }
        }
        Criterion::MinMax => q[n + k] = 1.0,
    }
    let (mut pc, mut pr, mut pv) = (vec![0], Vec::new(), Vec::new());
    for (i, d) in p_diag.iter().enumerate() {
        if *d != 0.0 {
            pr.push(i);
            pv.push(*d);
        }
        pc.push(pr.len());
    }
    let pm = CscMatrix::new(nvar, nvar, pc, pr, pv);
    let Ok(mut solver) = DefaultSolver::new(&pm, &q, &a, &b, &cones, settings()) else {
        out.status = Status::NumericalError;
        return;
    };
    solver.solve();
    let sol = &solver.solution;
    out.iterations = sol.iterations as usize;
    for i in 0..n {
        out.force[i] = (sol.x[i] * p.force_scale[i]).clamp(p.lower[i].min(p.upper[i]), p.upper[i]);
    }
    for j in 0..m {
        out.multiplier[j] = -sol.z[j];
        out.reserve[j] = if reserves {
            sol.x[n + j] / c.sqrt()
        } else {
            0.0
        };
    }
    out.torque_residual = (&p.moment_arm * &out.force + &out.reserve - &p.torque).amax();
    out.status = match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            if reserves {
                reserve_status(&out.reserve)
            } else {
                Status::Solved
            }
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            let dof = 0;
            Status::Infeasible {
                dof,
                residual: out.torque_residual,
            }
        }
        SolverStatus::MaxIterations | SolverStatus::MaxTime => Status::MaxIterations,
        _ => Status::NumericalError,
    };
}
