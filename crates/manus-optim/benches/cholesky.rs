//! Criterion group `cholesky`: the solvers' dense step (factor an n x n symmetric positive
//! definite Schur complement and solve one right-hand side) by manus's hand-written upper
//! Cholesky (`manus_optim::dense`, used by the dual, interior-point and Lagrange solvers) and by
//! faer's in-place LL^T with preallocated scratch (no allocation in either loop), at n = 24
//! (hand38's and MyoArm's DoF) and 12, 48, 96 for the trend. The matrices are seeded
//! (B^T B + n I with B uniform in [-1, 1]); both answers are checked against each other first.
//!
//! Run: `cargo bench -p manus-optim --bench cholesky`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Mat, Par};
use manus_optim::dense::{cholesky_upper, cholesky_upper_substitute};
use nalgebra::{DMatrix, DVector};

fn spd(n: usize, mut seed: u64) -> DMatrix<f64> {
    let b = DMatrix::from_fn(n, n, |_, _| {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    });
    b.transpose() * &b + DMatrix::identity(n, n) * n as f64
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("cholesky");
    for n in [12usize, 24, 48, 96] {
        let a = spd(n, n as u64);
        let rhs = DVector::from_fn(n, |i, _| 1.0 + i as f64);

        // manus: factor the upper triangle in place, two substitutions.
        let mut work = a.clone();
        let mut x = rhs.clone();
        // faer: lower LL^T in place with its scratch, two triangular solves.
        let fa0 = Mat::<f64>::from_fn(n, n, |i, j| a[(i, j)]);
        let fx0 = Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
        let mut fa = Mat::<f64>::zeros(n, n);
        let mut fx = Mat::<f64>::zeros(n, 1);
        let mut buffer = MemBuffer::new(cholesky_in_place_scratch::<f64>(
            n,
            Par::Seq,
            Default::default(),
        ));
        let mut faer_solve = |fa: &mut Mat<f64>, fx: &mut Mat<f64>| {
            fa.copy_from(&fa0);
            fx.copy_from(&fx0);
            let stack = MemStack::new(&mut buffer);
            cholesky_in_place(
                fa.as_mut(),
                Default::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .expect("positive definite");
            solve_lower_triangular_in_place(fa.as_ref(), fx.as_mut(), Par::Seq);
            solve_upper_triangular_in_place(fa.as_ref().transpose(), fx.as_mut(), Par::Seq);
        };
        // The two agree (to 1e-12 relative) before they are timed.
        work.copy_from(&a);
        x.copy_from(&rhs);
        assert!(cholesky_upper(&mut work));
        cholesky_upper_substitute(&work, &mut x);
        faer_solve(&mut fa, &mut fx);
        let scale = x.amax();
        for i in 0..n {
            assert!(
                (x[i] - fx[(i, 0)]).abs() <= 1e-12 * scale,
                "n = {n}, row {i}"
            );
        }

        group.bench_with_input(BenchmarkId::new("manus_upper", n), &n, |bch, _| {
            bch.iter(|| {
                work.copy_from(&a);
                x.copy_from(&rhs);
                assert!(cholesky_upper(&mut work));
                cholesky_upper_substitute(&work, &mut x);
                x[0]
            })
        });
        group.bench_with_input(BenchmarkId::new("faer_llt", n), &n, |bch, _| {
            bch.iter(|| {
                faer_solve(&mut fa, &mut fx);
                fx[(0, 0)]
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
