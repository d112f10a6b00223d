//! Dense matrix products without allocation. nalgebra's blocked `gemm` (matrixmultiply) allocates a packing
//! buffer on every call, which the hot loops (calc_diff, the Riccati sweep) must not do; this kernel works in
//! place on column-major operands (matrices or column views), with an AVX2/FMA path chosen at run time.

use nalgebra::{Dim, Matrix, RawStorage, RawStorageMut};

/// `C = α·A·B + β·C` for column-major `A` (m × k), `B` (k × n) and `C` (m × n); `β = 0` ignores C's content.
/// A and C must have unit row stride (matrices and column ranges of matrices do); B may have any strides.
pub fn gemm<R1, C1, S1, R2, C2, S2, R3, C3, S3>(
    c: &mut Matrix<f64, R1, C1, S1>,
    alpha: f64,
    a: &Matrix<f64, R2, C2, S2>,
    b: &Matrix<f64, R3, C3, S3>,
    beta: f64,
) where
    R1: Dim,
    C1: Dim,
    S1: RawStorageMut<f64, R1, C1>,
    R2: Dim,
    C2: Dim,
    S2: RawStorage<f64, R2, C2>,
    R3: Dim,
    C3: Dim,
    S3: RawStorage<f64, R3, C3>,
{
    let (m, n) = c.shape();
    let k = a.ncols();
    assert!(
        a.nrows() == m && b.nrows() == k && b.ncols() == n,
        "gemm: dimension mismatch"
    );
    let (ars, acs) = a.strides();
    let (crs, ccs) = c.strides();
    let (brs, bcs) = b.strides();
    assert!(ars == 1 && crs == 1, "gemm: A and C need unit row stride");
    if beta == 0.0 {
        for j in 0..n {
            for i in 0..m {
                c[(i, j)] = 0.0;
            }
        }
    } else if beta != 1.0 {
        for j in 0..n {
            for i in 0..m {
                c[(i, j)] *= beta;
            }
        }
    }
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    // Safety: the pointers and strides come from the matrices themselves, whose extents were checked above;
    // the kernel reads A and B and writes C within those extents.
    unsafe {
        let ap = a.data.ptr();
        let bp = b.data.ptr();
        let cp = c.data.ptr_mut();
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return kernel_avx2(m, n, k, alpha, ap, acs, bp, brs, bcs, cp, ccs);
            }
        }
        kernel(m, n, k, alpha, ap, acs, bp, brs, bcs, cp, ccs)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel_avx2(
    m: usize,
    n: usize,
    k: usize,
    alpha: f64,
    a: *const f64,
    lda: usize,
    b: *const f64,
    brs: usize,
    bcs: usize,
    c: *mut f64,
    ldc: usize,
) {
    // The same loop, compiled with AVX2/FMA so the inner axpys vectorize 4-wide.
    unsafe { kernel(m, n, k, alpha, a, lda, b, brs, bcs, c, ldc) }
}

/// Register-blocked: 8 × 4 tiles of C accumulate over all of k in registers (the arrays below vectorize to
/// eight 4-wide registers with AVX2), then are added to C once; edges fall back to a simple loop.
#[inline(always)]
unsafe fn kernel(
    m: usize,
    n: usize,
    k: usize,
    alpha: f64,
    a: *const f64,
    lda: usize,
    b: *const f64,
    brs: usize,
    bcs: usize,
    c: *mut f64,
    ldc: usize,
) {
    const MR: usize = 8;
    const NR: usize = 4;
    unsafe {
        let m_main = m - m % MR;
        let n_main = n - n % NR;
        let mut j = 0;
        while j < n_main {
            let mut i = 0;
            while i < m_main {
                let mut acc = [[0.0f64; MR]; NR];
                for p in 0..k {
                    let ap = a.add(i + p * lda);
                    let mut av = [0.0f64; MR];
                    for r in 0..MR {
                        av[r] = *ap.add(r);
                    }
                    for cc in 0..NR {
                        let bv = *b.add(p * brs + (j + cc) * bcs);
                        for r in 0..MR {
                            acc[cc][r] += av[r] * bv;
                        }
                    }
                }
                for cc in 0..NR {
                    let cp = c.add(i + (j + cc) * ldc);
                    for r in 0..MR {
                        *cp.add(r) += alpha * acc[cc][r];
                    }
                }
                i += MR;
            }
            // Remaining rows of these columns.
            for cc in 0..NR {
                for r in m_main..m {
                    let mut s = 0.0;
                    for p in 0..k {
                        s += *a.add(r + p * lda) * *b.add(p * brs + (j + cc) * bcs);
                    }
                    *c.add(r + (j + cc) * ldc) += alpha * s;
                }
            }
            j += NR;
        }
        // Remaining columns.
        while j < n {
            let cj = std::slice::from_raw_parts_mut(c.add(j * ldc), m);
            for p in 0..k {
                let col = std::slice::from_raw_parts(a.add(p * lda), m);
                let bj = alpha * *b.add(p * brs + j * bcs);
                for r in 0..m {
                    cj[r] += col[r] * bj;
                }
            }
            j += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    #[test]
    fn matches_nalgebra_on_matrices_and_views() {
        for (m, n, k) in [(1, 1, 1), (5, 7, 3), (84, 84, 84), (36, 84, 84), (13, 6, 9)] {
            let a = DMatrix::from_fn(m, k, |i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
            let b = DMatrix::from_fn(k, n, |i, j| ((i * 5 + j) % 13) as f64 * 0.25);
            let c0 = DMatrix::from_fn(m, n, |i, j| (i + j) as f64);
            for (alpha, beta) in [(1.0, 0.0), (-0.5, 1.0), (2.0, 0.3)] {
                let mut want = c0.clone();
                want.gemm(alpha, &a, &b, beta);
                let mut got = c0.clone();
                gemm(&mut got, alpha, &a, &b, beta);
                assert!(
                    (&want - &got).amax() <= 1e-12 * want.amax().max(1.0),
                    "{m}x{n}x{k}"
                );
            }
        }
        // Column views, a transposed B view (non-unit row stride) and a sub-block of C.
        let big = DMatrix::from_fn(20, 30, |i, j| (i as f64 * 0.3 - j as f64 * 0.1).sin());
        let a = big.columns(3, 8);
        let bt = big.transpose();
        let b = bt.view((0, 5), (8, 6));
        let mut want = DMatrix::zeros(30, 20);
        want.view_mut((2, 1), (20, 6)).gemm(1.5, &a, &b, 0.0);
        let mut got = DMatrix::zeros(30, 20);
        gemm(&mut got.view_mut((2, 1), (20, 6)), 1.5, &a, &b, 0.0);
        assert!((&want - &got).amax() < 1e-12);
    }
}
