//! Random static problems for the solver tests (shared by solvers.rs and criteria.rs).

use manus_optim::StaticProblem;
use nalgebra::{DMatrix, DVector};

/// splitmix64: seeded, reproducible uniform numbers in [0, 1).
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() * n as f64) as usize % n
    }
}

/// A random problem: R with 1-5 nonzeros per column, moment arms 5-20 mm of either sign, Fmax
/// 20-1000 N, and tau = R F* for forces F* drawn inside the bounds (so it is feasible).
pub fn random_problem(seed: u64, n_dof: usize, n_muscles: usize) -> (StaticProblem, DVector<f64>) {
    let mut rng = Rng(seed);
    let mut r = DMatrix::zeros(n_dof, n_muscles);
    for i in 0..n_muscles {
        for _ in 0..1 + rng.below(5) {
            let sign = if rng.next() < 0.5 { -1.0 } else { 1.0 };
            r[(rng.below(n_dof), i)] = sign * rng.range(0.005, 0.02);
        }
    }
    let f_max = DVector::from_fn(n_muscles, |_, _| rng.range(20.0, 1000.0));
    let f_star = DVector::from_fn(n_muscles, |i, _| rng.range(0.0, 0.6) * f_max[i]);
    let tau = &r * &f_star;
    (StaticProblem::paper(r, tau, f_max).unwrap(), f_star)
}
