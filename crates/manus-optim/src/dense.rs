//! The dense step the static solvers share: Cholesky factorisation of the n_dof x n_dof
//! symmetric positive definite systems (the dual solver's Jacobian, the interior-point and
//! Lagrange-Newton methods' Schur complements) and its substitution, in place, on the upper
//! triangle of a column-major matrix, without allocation.
//!
//! Hand-written rather than faer's: at hand38's 24 DoF the two take the same time (1.95 against
//! 1.98 us for factor and solve; faer is ahead from about 50 DoF, 1.3x at 96), and this one
//! needs no scratch arena (docs/performance.md; `cargo bench -p manus-optim --bench cholesky`).

use nalgebra::{DMatrix, DVector};

/// Overwrites the upper triangle of symmetric positive definite A (given by its upper triangle)
/// with U, A = U^T U; false if A is not positive definite. The strict lower triangle is not
/// read or written. Column-major storage makes every inner product one of two contiguous column
/// slices (a lower-triangle factor strides across columns instead; the one the interior-point
/// and Lagrange solvers used was about a third slower at n = 24). No allocation.
pub fn cholesky_upper(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    let s = a.as_mut_slice();
    for j in 0..n {
        let (left, right) = s.split_at_mut((j + 1) * n);
        let col_j = &mut left[j * n..];
        let d = col_j[j] - dot(&col_j[..j], &col_j[..j]);
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        col_j[j] = d;
        let u_j = &col_j[..j];
        for col_i in right.chunks_exact_mut(n) {
            col_i[j] = (col_i[j] - dot(u_j, &col_i[..j])) / d;
        }
    }
    true
}

/// Solves U^T U x = b in place, with U from [`cholesky_upper`].
pub fn cholesky_upper_substitute(a: &DMatrix<f64>, b: &mut DVector<f64>) {
    let n = a.nrows();
    let s = a.as_slice();
    let b = b.as_mut_slice();
    // U^T y = b: row i of U^T is column i of U.
    for i in 0..n {
        let col = &s[i * n..i * n + i];
        b[i] = (b[i] - dot(col, &b[..i])) / s[i * n + i];
    }
    // U x = y, by columns: x_i, then remove its part from the rows above.
    for i in (0..n).rev() {
        b[i] /= s[i * n + i];
        let x = b[i];
        for (bk, u) in b[..i].iter_mut().zip(&s[i * n..i * n + i]) {
            *bk -= u * x;
        }
    }
}

/// a . b with four partial sums (so the compiler can keep several multiply-adds in flight).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A = B B^T + n I for a seeded B: the upper-triangle factor solves A x = b to rounding,
    /// and agrees with nalgebra's Cholesky; an indefinite matrix is refused.
    #[test]
    fn the_upper_cholesky_solves_spd_systems_and_refuses_indefinite_ones() {
        let n = 24;
        let mut seed = 0x5eed_u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let b_mat = DMatrix::from_fn(n, n, |_, _| next());
        let a = &b_mat * b_mat.transpose() + DMatrix::identity(n, n) * n as f64;
        let rhs = DVector::from_fn(n, |_, _| next());
        let mut upper = a.clone();
        // Poison the triangle the factor must not read.
        for j in 0..n {
            for i in j + 1..n {
                upper[(i, j)] = f64::NAN;
            }
        }
        assert!(cholesky_upper(&mut upper));
        let mut x_up = rhs.clone();
        cholesky_upper_substitute(&upper, &mut x_up);
        let residual = (&a * &x_up - &rhs).amax();
        assert!(residual < 1e-12, "{residual}");
        let x_ref = a.clone().cholesky().unwrap().solve(&rhs);
        assert!((&x_up - &x_ref).amax() < 1e-13);
        let mut indefinite = a.clone();
        indefinite[(5, 5)] = -1.0;
        assert!(!cholesky_upper(&mut indefinite));
    }
}
