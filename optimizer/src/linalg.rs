//! Dense matrix products without allocation. nalgebra's blocked `gemm` (matrixmultiply) allocates a packing
//! buffer on every call, which the hot loops (calc_diff, the Riccati sweep) must not do; this kernel works in
//! place on column-major operands (matrices or column views), with an AVX2 path chosen at run time.

use nalgebra::{DMatrix, Dim, Matrix, RawStorage, RawStorageMut};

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
    if m == 0 || n == 0 {
        return;
    }
    // The AVX-512 kernel starts a β = 0 product from zero registers instead of a zeroed C (the same bits).
    #[cfg(target_arch = "x86_64")]
    let zero_c = beta == 0.0 && k > 0 && use_avx512();
    #[cfg(not(target_arch = "x86_64"))]
    let zero_c = false;
    if beta != 1.0 && !zero_c {
        for j in 0..n {
            // Safety: C has unit row stride, so its column j is m contiguous entries from (0, j).
            let col = unsafe { std::slice::from_raw_parts_mut(c.data.ptr_mut().add(j * ccs), m) };
            if beta == 0.0 {
                col.fill(0.0);
            } else {
                col.iter_mut().for_each(|v| *v *= beta);
            }
        }
    }
    if k == 0 {
        return;
    }
    // Safety: the pointers and strides come from the matrices themselves, whose extents were checked above;
    // the kernel reads A and B and writes C within those extents.
    unsafe {
        let g = Operands {
            m,
            n,
            k,
            alpha,
            a: a.data.ptr(),
            lda: acs,
            b: b.data.ptr(),
            brs,
            bcs,
            c: c.data.ptr_mut(),
            ldc: ccs,
            zero_c,
        };
        #[cfg(target_arch = "x86_64")]
        {
            if use_avx512() {
                return kernel_avx512(&g);
            }
            if use_avx2() {
                return kernel_avx2(&g);
            }
        }
        kernel(&g)
    }
}

/// Whether [`gemm`] takes its AVX-512 path: the CPU has AVX-512F, [`use_avx2`] holds and `GAITOPT_NO_AVX512`
/// is not `1` (the variable keeps the AVX2 kernel, for A/B timings; the results are the same bits either way).
#[cfg(target_arch = "x86_64")]
#[inline]
fn use_avx512() -> bool {
    static AVX512: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVX512.get_or_init(|| {
        use_avx2()
            && std::env::var_os("GAITOPT_NO_AVX512").is_none_or(|v| v != "1")
            && std::arch::is_x86_feature_detected!("avx512f")
    })
}

/// Whether [`gemm`] takes its AVX2 path: the CPU has AVX2 and `GAITOPT_PORTABLE_KERNELS` is not `1`. The
/// variable forces the portable kernel, to measure what differs between machines with and without AVX2; it is
/// read once per process.
#[cfg(target_arch = "x86_64")]
#[inline]
fn use_avx2() -> bool {
    static AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVX2.get_or_init(|| {
        std::env::var_os("GAITOPT_PORTABLE_KERNELS").is_none_or(|v| v != "1")
            && std::arch::is_x86_feature_detected!("avx2")
    })
}

/// Sets a matrix or a column-major view to zero, column by column with `memset` (nalgebra's `fill` walks a
/// strided element iterator, a visible cost on the large Jacobians of the hot loops).
pub fn set_zero<R: Dim, C: Dim, S: RawStorageMut<f64, R, C>>(m: &mut Matrix<f64, R, C, S>) {
    let (nr, nc) = m.shape();
    let (rs, cs) = m.strides();
    if rs != 1 || nr == 0 {
        m.fill(0.0);
        return;
    }
    for j in 0..nc {
        // Safety: with unit row stride, column j is nr contiguous entries from (0, j), inside the storage.
        unsafe { std::slice::from_raw_parts_mut(m.data.ptr_mut().add(j * cs), nr) }.fill(0.0);
    }
}

/// `C = α·A·B` (as [`gemm`] with `β = 0`) for a `B` with many exact zeros: each column of C sums only over the
/// nonzero entries of B's column (the RNEA derivatives' tree pattern, where a torque does not depend on another
/// branch's joints; a contact Jacobian's columns off the contact's chain). The zeros are found as the product
/// runs, so no pattern is needed. Bit-identical to `gemm(c, α, a, b, 0.0)` for finite A: gemm's sums start at
/// +0 and only add exact zero products for those entries, which leave a nonzero sum unchanged and turn no +0
/// into −0; every other operation (order, the α placement of gemm's column split) is the same.
pub fn gemm_sparse_b<R1, C1, S1, R2, C2, S2, R3, C3, S3>(
    c: &mut Matrix<f64, R1, C1, S1>,
    alpha: f64,
    a: &Matrix<f64, R2, C2, S2>,
    b: &Matrix<f64, R3, C3, S3>,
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
        "gemm_sparse_b: dimension mismatch"
    );
    #[cfg(target_arch = "x86_64")]
    {
        let (ars, acs) = a.strides();
        let (brs, bcs) = b.strides();
        let (crs, ccs) = c.strides();
        if use_avx2() && m > 0 && n > 0 && ars == 1 && brs == 1 && crs == 1 {
            // Safety: the pointers and strides come from the matrices themselves, whose extents were checked
            // above; all three have unit row stride.
            unsafe {
                sparse_avx::product(
                    sparse_avx::Dims {
                        m,
                        n,
                        k,
                        lda: acs,
                        ldb: bcs,
                        ldc: ccs,
                    },
                    alpha,
                    a.data.ptr(),
                    b.data.ptr(),
                    c.data.ptr_mut(),
                )
            };
            return;
        }
    }
    gemm(c, alpha, a, b, 0.0);
}

/// The AVX2 kernel of [`gemm_sparse_b`]: one column of C at a time, up to 48 rows of it held in registers while
/// the column's nonzero entries of B are broadcast against A's columns.
#[cfg(target_arch = "x86_64")]
mod sparse_avx {
    use std::arch::x86_64::*;

    /// Rows per block: 12 accumulators of 4 lanes.
    const MB: usize = 48;

    /// Shapes and column strides (all three operands have unit row stride).
    pub(super) struct Dims {
        pub(super) m: usize,
        pub(super) n: usize,
        pub(super) k: usize,
        pub(super) lda: usize,
        pub(super) ldb: usize,
        pub(super) ldc: usize,
    }

    /// All of C (m × n; A m × k, B k × n), column-major with the column strides of `d`.
    ///
    /// # Safety
    /// The CPU has AVX2; `a`, `b`, `c` point to operands of the shapes and strides of `d`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn product(d: Dims, alpha: f64, a: *const f64, b: *const f64, c: *mut f64) {
        let Dims {
            m,
            n,
            k,
            lda,
            ldb,
            ldc,
        } = d;
        // gemm's column split: its last n % 4 columns take `Σ A_p·(α B_pj)`, the others `α·Σ A_p B_pj`.
        let n_main = n - n % 4;
        for j in 0..n {
            let direct = j >= n_main;
            let bcol = unsafe { b.add(j * ldb) };
            let mut i = 0;
            while i < m {
                let rows = (m - i).min(MB);
                let g = Block {
                    k,
                    lda,
                    a: unsafe { a.add(i) },
                    bcol,
                    c: unsafe { c.add(i + j * ldc) },
                    rows,
                    alpha,
                    direct,
                };
                unsafe { dispatch(&g) };
                i += rows;
            }
        }
    }

    struct Block {
        k: usize,
        lda: usize,
        a: *const f64,
        bcol: *const f64,
        c: *mut f64,
        rows: usize,
        alpha: f64,
        direct: bool,
    }

    #[inline(always)]
    unsafe fn dispatch(g: &Block) {
        macro_rules! go {
            ($($r:literal)*) => {
                match (g.rows / 4, g.rows % 4 != 0) {
                    $(($r, false) => unsafe { block::<$r, false>(g) },
                      ($r, true) => unsafe { block::<$r, true>(g) },)*
                    _ => unreachable!("at most 48 rows per block"),
                }
            };
        }
        go!(0 1 2 3 4 5 6 7 8 9 10 11 12)
    }

    /// `R` full registers of rows, and with `TAIL` a masked one for the last 1–3.
    #[inline(always)]
    unsafe fn block<const R: usize, const TAIL: bool>(g: &Block) {
        unsafe {
            let t = (g.rows % 4) as i64;
            let mask = _mm256_set_epi64x(0, -((t > 2) as i64), -((t > 1) as i64), -1);
            let mut acc = [_mm256_setzero_pd(); R];
            let mut acc_t = _mm256_setzero_pd();
            // The direct columns scale B's entry first, the others the sum at the end (1·b is exact).
            let scale = if g.direct { g.alpha } else { 1.0 };
            for p in 0..g.k {
                let bv = *g.bcol.add(p);
                if bv == 0.0 {
                    continue;
                }
                let s = _mm256_set1_pd(scale * bv);
                let ap = g.a.add(p * g.lda);
                for (r, acc) in acc.iter_mut().enumerate() {
                    *acc = _mm256_add_pd(*acc, _mm256_mul_pd(_mm256_loadu_pd(ap.add(4 * r)), s));
                }
                if TAIL {
                    let av = _mm256_maskload_pd(ap.add(4 * R), mask);
                    acc_t = _mm256_add_pd(acc_t, _mm256_mul_pd(av, s));
                }
            }
            // gemm zeroes C, then adds its sum (direct: the sum started from that zero already).
            let al = _mm256_set1_pd(g.alpha);
            for (r, acc) in acc.iter().enumerate() {
                _mm256_storeu_pd(g.c.add(4 * r), finish(*acc, al, g.direct));
            }
            if TAIL {
                _mm256_maskstore_pd(g.c.add(4 * R), mask, finish(acc_t, al, g.direct));
            }
        }
    }

    /// C's entry from its sum: `0 + α·v` (as gemm's `C += α·acc` on a zeroed C), or v itself for direct columns.
    #[inline(always)]
    unsafe fn finish(v: __m256d, al: __m256d, direct: bool) -> __m256d {
        unsafe {
            if direct {
                v
            } else {
                _mm256_add_pd(_mm256_setzero_pd(), _mm256_mul_pd(al, v))
            }
        }
    }
}

/// [`gemm`] for a square block-diagonal `A` given by its diagonal blocks `(first index, size)` (the tangent
/// Jacobians of `integrate` and `difference`, one block per joint): each block's rows only meet their own columns
/// of A, so its exact zeros are skipped. Every entry of C gets exactly the operations [`gemm`] would apply (which
/// only adds exact zero products to its sums), so the results are bit-identical to the dense product's.
pub fn gemm_block_diagonal<S1, S3>(
    c: &mut Matrix<f64, nalgebra::Dyn, nalgebra::Dyn, S1>,
    alpha: f64,
    a: &DMatrix<f64>,
    blocks: impl Iterator<Item = (usize, usize)> + Clone,
    b: &Matrix<f64, nalgebra::Dyn, nalgebra::Dyn, S3>,
    beta: f64,
) where
    S1: RawStorageMut<f64, nalgebra::Dyn, nalgebra::Dyn>,
    S3: RawStorage<f64, nalgebra::Dyn, nalgebra::Dyn>,
{
    let n = c.ncols();
    assert!(
        a.is_square() && a.nrows() == c.nrows() && b.nrows() == a.nrows() && b.ncols() == n,
        "gemm_block_diagonal: dimension mismatch"
    );
    // gemm's column split: the last n % 4 columns are updated directly, the others through an accumulator.
    let n_main = n - n % 4;
    for (i0, len) in blocks.clone() {
        if len > 1 {
            gemm(
                &mut c.view_mut((i0, 0), (len, n)),
                alpha,
                &a.view((i0, i0), (len, len)),
                &b.view((i0, 0), (len, n)),
                beta,
            );
        }
    }
    // The 1 × 1 blocks column by column (contiguous when C and B have unit row stride, as matrices and their
    // row or column ranges do).
    let unit = c.strides().0 == 1 && b.strides().0 == 1;
    for j in 0..n {
        let one = |x: f64, aii: f64, bij: f64| {
            let x = if beta == 0.0 {
                0.0
            } else if beta != 1.0 {
                x * beta
            } else {
                x
            };
            if j < n_main {
                x + alpha * (0.0 + aii * bij)
            } else {
                x + aii * (alpha * bij)
            }
        };
        if unit {
            // Safety: unit row stride checked just above, j < ncols of both.
            let (cj, bj) = unsafe { (column_mut(c, j), column(b, j)) };
            for (i0, len) in blocks.clone() {
                if len == 1 {
                    cj[i0] = one(cj[i0], a[(i0, i0)], bj[i0]);
                }
            }
        } else {
            for (i0, len) in blocks.clone() {
                if len == 1 {
                    c[(i0, j)] = one(c[(i0, j)], a[(i0, i0)], b[(i0, j)]);
                }
            }
        }
    }
}

/// The lower triangle of `C = α·A·B + β·C` for a square C (operands as for [`gemm`]), for products known to be
/// symmetric: column panels from their diagonal block down, about half of [`gemm`]'s work. Entries above the
/// diagonal inside the panels' diagonal blocks are updated too, the others left alone: callers mirror the
/// strict lower triangle over the upper one ([`mirror_lower`]).
pub fn gemm_lower<S2, S3>(
    c: &mut DMatrix<f64>,
    alpha: f64,
    a: &Matrix<f64, nalgebra::Dyn, nalgebra::Dyn, S2>,
    b: &Matrix<f64, nalgebra::Dyn, nalgebra::Dyn, S3>,
    beta: f64,
) where
    S2: RawStorage<f64, nalgebra::Dyn, nalgebra::Dyn>,
    S3: RawStorage<f64, nalgebra::Dyn, nalgebra::Dyn>,
{
    let n = c.nrows();
    assert!(
        c.is_square() && a.nrows() == n && b.ncols() == n && a.ncols() == b.nrows(),
        "gemm_lower: dimension mismatch"
    );
    // A multiple of the AVX2 kernel's 6-column panels and of the portable kernel's 4.
    const NB: usize = 12;
    let k = a.ncols();
    let mut j0 = 0;
    while j0 < n {
        let w = NB.min(n - j0);
        gemm(
            &mut c.view_mut((j0, j0), (n - j0, w)),
            alpha,
            &a.view((j0, 0), (n - j0, k)),
            &b.view((0, j0), (k, w)),
            beta,
        );
        j0 += w;
    }
}

/// Copies the strict lower triangle of a square matrix over its upper triangle, in 4 × 4 tiles (so that the
/// strided writes of a row stay within few cache lines).
pub fn mirror_lower(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    assert!(m.is_square(), "mirror_lower: not square");
    let v = m.as_mut_slice();
    for jb in (0..n).step_by(4) {
        let je = (jb + 4).min(n);
        for ib in (jb..n).step_by(4) {
            let ie = (ib + 4).min(n);
            for j in jb..je {
                for i in ib.max(j + 1)..ie {
                    v[j + i * n] = v[i + j * n];
                }
            }
        }
    }
}

/// `dst = srcᵀ` for any source (a view of rows, say) into a plain matrix: for the small `nv`-row blocks of the
/// structured Riccati sweep, where [`transpose`]'s blocking does not pay.
pub fn transpose_view<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
    src: &Matrix<f64, R, C, S>,
    dst: &mut DMatrix<f64>,
) {
    let (m, n) = src.shape();
    assert!(dst.shape() == (n, m), "transpose_view: dimension mismatch");
    let (rs, cs) = src.strides();
    let d = dst.as_mut_slice();
    let p = src.data.ptr();
    for j in 0..n {
        for i in 0..m {
            // Safety: (i, j) is inside src's extents, so i·rs + j·cs is inside its storage.
            d[j + i * n] = unsafe { *p.add(i * rs + j * cs) };
        }
    }
}

/// Column `j` of a matrix or view with unit row stride, as a slice.
///
/// # Safety
/// `m` must have unit row stride and `j < m.ncols()`.
unsafe fn column<S: RawStorage<f64, nalgebra::Dyn, nalgebra::Dyn>>(
    m: &Matrix<f64, nalgebra::Dyn, nalgebra::Dyn, S>,
    j: usize,
) -> &[f64] {
    let (_, cs) = m.strides();
    unsafe { std::slice::from_raw_parts(m.data.ptr().add(j * cs), m.nrows()) }
}

/// The mutable counterpart of [`column`].
///
/// # Safety
/// As for [`column`].
unsafe fn column_mut<S: RawStorageMut<f64, nalgebra::Dyn, nalgebra::Dyn>>(
    m: &mut Matrix<f64, nalgebra::Dyn, nalgebra::Dyn, S>,
    j: usize,
) -> &mut [f64] {
    let (_, cs) = m.strides();
    let r = m.nrows();
    unsafe { std::slice::from_raw_parts_mut(m.data.ptr_mut().add(j * cs), r) }
}

/// `C = α·B·J + β·C` for a square block-diagonal `J` given by its diagonal blocks `(first index, size)`:
/// C's columns of a block combine only B's columns of that block. C and B need unit row stride (matrices and
/// their column or row ranges); `β = 0` ignores C's content.
pub fn gemm_right_block_diagonal<S1, S2>(
    c: &mut Matrix<f64, nalgebra::Dyn, nalgebra::Dyn, S1>,
    alpha: f64,
    b: &Matrix<f64, nalgebra::Dyn, nalgebra::Dyn, S2>,
    j: &DMatrix<f64>,
    blocks: &[(usize, usize)],
    beta: f64,
) where
    S1: RawStorageMut<f64, nalgebra::Dyn, nalgebra::Dyn>,
    S2: RawStorage<f64, nalgebra::Dyn, nalgebra::Dyn>,
{
    let m = c.nrows();
    assert!(
        j.is_square() && b.ncols() == j.nrows() && c.ncols() == j.ncols() && b.nrows() == m,
        "gemm_right_block_diagonal: dimension mismatch"
    );
    assert!(
        c.strides().0 == 1 && b.strides().0 == 1,
        "gemm_right_block_diagonal: C and B need unit row stride"
    );
    let nj = j.nrows();
    let js = j.as_slice();
    for &(i0, len) in blocks {
        assert!(i0 + len <= nj, "gemm_right_block_diagonal: block outside J");
        if len == 1 {
            // One pass: C_j = β·C_j + (α·J_jj)·B_j.
            let f = alpha * js[i0 + i0 * nj];
            // Safety: unit row stride checked above, i0 < ncols of both.
            let (cj, bj) = unsafe { (column_mut(c, i0), column(b, i0)) };
            if beta == 0.0 {
                cj.iter_mut().zip(bj).for_each(|(x, y)| *x = f * y);
            } else if beta == 1.0 {
                cj.iter_mut().zip(bj).for_each(|(x, y)| *x += f * y);
            } else {
                cj.iter_mut()
                    .zip(bj)
                    .for_each(|(x, y)| *x = beta * *x + f * y);
            }
            continue;
        }
        for cc in i0..i0 + len {
            // Safety: unit row stride checked above, cc < ncols.
            let cj = unsafe { column_mut(c, cc) };
            if beta == 0.0 {
                cj.fill(0.0);
            } else if beta != 1.0 {
                cj.iter_mut().for_each(|v| *v *= beta);
            }
            for p in i0..i0 + len {
                let f = alpha * js[p + cc * nj];
                // Safety: as above, p < b.ncols().
                let bp = unsafe { column(b, p) };
                for (x, y) in cj.iter_mut().zip(bp) {
                    *x += f * y;
                }
            }
        }
    }
}

/// `X = L⁻¹` for the lower-triangular factor in the leading `n × n` block of `l` (as
/// [`cholesky_in_place`](crate::algorithms::factorization::cholesky_in_place) leaves it), column by column by
/// forward substitution down contiguous columns of L; X's strict upper triangle is zero. Four columns advance
/// together, step k of each after step k of the previous one, so that their division-and-update chains overlap
/// (each column gets the same operations in the same order as alone).
pub fn lower_inverse(l: &DMatrix<f64>, n: usize, x: &mut DMatrix<f64>) {
    let (ld, lx) = (l.nrows(), x.nrows());
    assert!(
        l.ncols() >= n && ld >= n && lx >= n && x.ncols() >= n,
        "lower_inverse: dimension mismatch"
    );
    const G: usize = 4;
    let (ls, xs) = (l.as_slice(), x.as_mut_slice());
    let mut j0 = 0;
    while j0 < n {
        let g = G.min(n - j0);
        for j in j0..j0 + g {
            let col = &mut xs[j * lx..j * lx + n];
            col.fill(0.0);
            col[j] = 1.0;
        }
        for k in j0..n {
            let lk = &ls[k * ld..k * ld + n];
            // Columns j0..=k of the group have reached step k.
            for j in j0..j0 + g.min(k - j0 + 1) {
                let col = &mut xs[j * lx..j * lx + n];
                let xk = col[k] / lk[k];
                col[k] = xk;
                for (xi, lik) in col[k + 1..].iter_mut().zip(&lk[k + 1..]) {
                    *xi -= lik * xk;
                }
            }
        }
        j0 += g;
    }
}

/// `dst = srcᵀ` for plain matrices, in 4 × 4 blocks so that both sides stay in cache lines (nalgebra's
/// `transpose_to` writes one strided element at a time).
pub fn transpose(src: &DMatrix<f64>, dst: &mut DMatrix<f64>) {
    let (m, n) = src.shape();
    assert!(dst.shape() == (n, m), "transpose: dimension mismatch");
    let s = src.as_slice();
    let d = dst.as_mut_slice();
    let (m4, n4) = (m - m % 4, n - n % 4);
    for j0 in (0..n4).step_by(4) {
        for i0 in (0..m4).step_by(4) {
            // Full block: four contiguous reads of src's columns, four contiguous writes of dst's columns.
            let mut b = [[0.0; 4]; 4];
            for (c, col) in b.iter_mut().enumerate() {
                col.copy_from_slice(&s[i0 + (j0 + c) * m..i0 + (j0 + c) * m + 4]);
            }
            for r in 0..4 {
                let o = j0 + (i0 + r) * n;
                d[o..o + 4].copy_from_slice(&[b[0][r], b[1][r], b[2][r], b[3][r]]);
            }
        }
    }
    // Edges: the last m % 4 rows and n % 4 columns of src.
    for j in 0..n {
        let rows = if j < n4 { m4..m } else { 0..m };
        for i in rows {
            d[j + i * n] = s[i + j * m];
        }
    }
}

/// Asks the cache hierarchy for `data` ahead of its use (a hint: no effect on results). The Riccati sweep reads
/// each node's derivatives once per iteration, too far apart for the hardware prefetchers to see coming.
#[inline]
pub fn prefetch(data: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T1, _mm_prefetch};
        // One request per 64-byte line.
        for line in data.chunks(8) {
            // Safety: a prefetch never faults, and the pointer is inside `data`.
            unsafe { _mm_prefetch::<_MM_HINT_T1>(line.as_ptr().cast()) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = data;
}

/// `dst = src` for plain matrices of equal shape (one `memcpy`).
pub fn copy(dst: &mut DMatrix<f64>, src: &DMatrix<f64>) {
    assert!(dst.shape() == src.shape(), "copy: dimension mismatch");
    dst.as_mut_slice().copy_from_slice(src.as_slice());
}

/// A SIMD kernel's driver over the columns, for the micro-kernels of module `$m` under target feature `$feature`:
/// the portable kernel's column split (its last n % 4 columns are updated directly, its others through an
/// accumulator), so that every kernel gives bit-identical results.
macro_rules! simd_kernel {
    ($(#[$doc:meta])* $name:ident, $feature:literal, $m:ident) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name(g: &Operands) {
            let n = g.n;
            let n_main = n - n % 4;
            let mut j = 0;
            unsafe {
                while j + $m::NC <= n_main {
                    $m::panel::<{ $m::NC }>(g, j);
                    j += $m::NC;
                }
                match n_main - j {
                    1 => $m::panel::<1>(g, j),
                    2 => $m::panel::<2>(g, j),
                    3 => $m::panel::<3>(g, j),
                    4 => $m::panel::<4>(g, j),
                    5 => $m::panel::<5>(g, j),
                    _ => {}
                }
                for j in n_main..n {
                    $m::direct_column(g, j);
                }
            }
        }
    };
}

simd_kernel!(
    /// The AVX2 kernel: 4-lane registers.
    kernel_avx2,
    "avx2",
    avx
);
simd_kernel!(
    /// [`kernel_avx2`] on 8-lane registers: entry by entry the same operations in the same order (so the same
    /// bits), twice the lanes per instruction.
    kernel_avx512,
    "avx512f",
    avx512
);

/// AVX-512 micro-kernels: [`avx`]'s on 16-row tiles of two 8-lane registers, the rows past the last full tile
/// through lane masks (separate multiplies and adds, no FMA, as there).
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::Operands;
    use std::arch::x86_64::*;

    /// Columns per panel: a 16 × NC tile keeps 2·NC accumulators (of 32 registers).
    pub(super) const NC: usize = 6;

    /// The mask of the first `r` ≤ 8 lanes.
    #[inline(always)]
    fn lanes(r: usize) -> __mmask8 {
        if r >= 8 {
            0xff
        } else {
            ((1u32 << r) - 1) as __mmask8
        }
    }

    /// Columns `j..j + W` of C, all rows.
    #[inline(always)]
    pub(super) unsafe fn panel<const W: usize>(g: &Operands, j: usize) {
        unsafe {
            let mut i = 0;
            while i + 16 <= g.m {
                tile::<W, 2>(g, i, j, 0xff);
                i += 16;
            }
            let r = g.m - i;
            if r > 8 {
                tile::<W, 2>(g, i, j, lanes(r - 8));
            } else if r > 0 {
                tile::<W, 1>(g, i, j, lanes(r));
            }
        }
    }

    /// `V` registers of rows from row i (the last one's lanes by `last`), columns `j..j + W`:
    /// `C += α·(Σ_p A_p B_pj)`, the sum accumulated in registers.
    #[inline(always)]
    unsafe fn tile<const W: usize, const V: usize>(
        g: &Operands,
        i: usize,
        j: usize,
        last: __mmask8,
    ) {
        unsafe {
            let mut acc = [[_mm512_setzero_pd(); V]; W];
            let mut ap = g.a.add(i);
            let mut bp = g.b.add(j * g.bcs);
            for _ in 0..g.k {
                let mut av = [_mm512_setzero_pd(); V];
                for (v, a) in av.iter_mut().enumerate() {
                    let m = if v + 1 == V { last } else { 0xff };
                    *a = _mm512_maskz_loadu_pd(m, ap.add(8 * v));
                }
                for (cc, acc) in acc.iter_mut().enumerate() {
                    let bv = _mm512_set1_pd(*bp.add(cc * g.bcs));
                    for v in 0..V {
                        acc[v] = _mm512_add_pd(acc[v], _mm512_mul_pd(av[v], bv));
                    }
                }
                ap = ap.add(g.lda);
                bp = bp.add(g.brs);
            }
            let al = _mm512_set1_pd(g.alpha);
            for (cc, acc) in acc.iter().enumerate() {
                for (v, acc) in acc.iter().enumerate() {
                    let m = if v + 1 == V { last } else { 0xff };
                    let cp = g.c.add(i + 8 * v + (j + cc) * g.ldc);
                    let c = if g.zero_c {
                        _mm512_setzero_pd()
                    } else {
                        _mm512_maskz_loadu_pd(m, cp)
                    };
                    _mm512_mask_storeu_pd(cp, m, _mm512_add_pd(c, _mm512_mul_pd(al, *acc)));
                }
            }
        }
    }

    /// Column j of C updated term by term, `C_j += A_p·(α B_pj)` for p in order (C held in registers).
    #[inline(always)]
    pub(super) unsafe fn direct_column(g: &Operands, j: usize) {
        unsafe {
            let mut i = 0;
            while i < g.m {
                let r = (g.m - i).min(16);
                let (m0, m1) = (lanes(r), lanes(r.saturating_sub(8)));
                let cp = g.c.add(i + j * g.ldc);
                let (mut c0, mut c1) = if g.zero_c {
                    (_mm512_setzero_pd(), _mm512_setzero_pd())
                } else {
                    (
                        _mm512_maskz_loadu_pd(m0, cp),
                        _mm512_maskz_loadu_pd(m1, cp.add(8)),
                    )
                };
                let mut ap = g.a.add(i);
                let mut bp = g.b.add(j * g.bcs);
                for _ in 0..g.k {
                    let bj = _mm512_set1_pd(g.alpha * *bp);
                    c0 = _mm512_add_pd(c0, _mm512_mul_pd(_mm512_maskz_loadu_pd(m0, ap), bj));
                    if r > 8 {
                        c1 = _mm512_add_pd(
                            c1,
                            _mm512_mul_pd(_mm512_maskz_loadu_pd(m1, ap.add(8)), bj),
                        );
                    }
                    ap = ap.add(g.lda);
                    bp = bp.add(g.brs);
                }
                _mm512_mask_storeu_pd(cp, m0, c0);
                if r > 8 {
                    _mm512_mask_storeu_pd(cp.add(8), m1, c1);
                }
                i += r;
            }
        }
    }
}

/// The raw operands of one product `C += α·A·B` (see [`gemm`]): both kernels take them.
struct Operands {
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
    /// C is taken as zero, not read (the AVX-512 kernel only; the others need a zeroed C).
    zero_c: bool,
}

/// AVX2 micro-kernels. Every entry of C is computed exactly as in the portable [`kernel`] (separate multiplies
/// and adds in the same order, no FMA contraction), so the results do not depend on the path taken: the solves
/// are sensitive enough to rounding that a different one changes their iteration counts.
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::Operands;
    use std::arch::x86_64::*;

    /// Columns per panel: an 8 × NC tile keeps 2·NC accumulators in the 16 ymm registers.
    pub(super) const NC: usize = 6;

    /// All-lanes mask, and the mask of the first `r` < 4 lanes.
    #[inline(always)]
    unsafe fn row_mask(r: usize) -> __m256i {
        let r = r as i64;
        unsafe { _mm256_set_epi64x(-((r > 3) as i64), -((r > 2) as i64), -((r > 1) as i64), -1) }
    }

    #[inline(always)]
    unsafe fn load(p: *const f64, mask: __m256i, masked: bool) -> __m256d {
        unsafe {
            if masked {
                _mm256_maskload_pd(p, mask)
            } else {
                _mm256_loadu_pd(p)
            }
        }
    }

    #[inline(always)]
    unsafe fn store(p: *mut f64, v: __m256d, mask: __m256i, masked: bool) {
        unsafe {
            if masked {
                _mm256_maskstore_pd(p, mask, v)
            } else {
                _mm256_storeu_pd(p, v)
            }
        }
    }

    /// Columns `j..j + W` of C, all rows: `C += α·(Σ_p A_p B_pj)`, the sum accumulated in registers.
    #[inline(always)]
    pub(super) unsafe fn panel<const W: usize>(g: &Operands, j: usize) {
        unsafe {
            let mut i = 0;
            while i + 8 <= g.m {
                tile8::<W>(g, i, j);
                i += 8;
            }
            if i + 4 <= g.m {
                tile4::<W>(g, i, j, row_mask(4), false);
                i += 4;
            }
            if i < g.m {
                tile4::<W>(g, i, j, row_mask(g.m - i), true);
            }
        }
    }

    #[inline(always)]
    unsafe fn tile8<const W: usize>(g: &Operands, i: usize, j: usize) {
        unsafe {
            let mut acc = [[_mm256_setzero_pd(); 2]; W];
            let mut ap = g.a.add(i);
            let mut bp = g.b.add(j * g.bcs);
            for _ in 0..g.k {
                let a0 = _mm256_loadu_pd(ap);
                let a1 = _mm256_loadu_pd(ap.add(4));
                for (cc, acc) in acc.iter_mut().enumerate() {
                    let bv = _mm256_broadcast_sd(&*bp.add(cc * g.bcs));
                    acc[0] = _mm256_add_pd(acc[0], _mm256_mul_pd(a0, bv));
                    acc[1] = _mm256_add_pd(acc[1], _mm256_mul_pd(a1, bv));
                }
                ap = ap.add(g.lda);
                bp = bp.add(g.brs);
            }
            let al = _mm256_set1_pd(g.alpha);
            for (cc, acc) in acc.iter().enumerate() {
                let cp = g.c.add(i + (j + cc) * g.ldc);
                let v = _mm256_add_pd(_mm256_loadu_pd(cp), _mm256_mul_pd(al, acc[0]));
                _mm256_storeu_pd(cp, v);
                let cp = cp.add(4);
                let v = _mm256_add_pd(_mm256_loadu_pd(cp), _mm256_mul_pd(al, acc[1]));
                _mm256_storeu_pd(cp, v);
            }
        }
    }

    /// Four rows, or (`masked`) the rows of `mask`: the last 1–3 rows of C, read and written through it.
    #[inline(always)]
    unsafe fn tile4<const W: usize>(g: &Operands, i: usize, j: usize, mask: __m256i, masked: bool) {
        unsafe {
            let mut acc = [_mm256_setzero_pd(); W];
            let mut ap = g.a.add(i);
            let mut bp = g.b.add(j * g.bcs);
            for _ in 0..g.k {
                let a0 = load(ap, mask, masked);
                for (cc, acc) in acc.iter_mut().enumerate() {
                    let bv = _mm256_broadcast_sd(&*bp.add(cc * g.bcs));
                    *acc = _mm256_add_pd(*acc, _mm256_mul_pd(a0, bv));
                }
                ap = ap.add(g.lda);
                bp = bp.add(g.brs);
            }
            let al = _mm256_set1_pd(g.alpha);
            for (cc, acc) in acc.iter().enumerate() {
                let cp = g.c.add(i + (j + cc) * g.ldc);
                let v = _mm256_add_pd(load(cp, mask, masked), _mm256_mul_pd(al, *acc));
                store(cp, v, mask, masked);
            }
        }
    }

    /// Column j of C updated term by term, `C_j += A_p·(α B_pj)` for p in order (C held in registers).
    #[inline(always)]
    pub(super) unsafe fn direct_column(g: &Operands, j: usize) {
        unsafe {
            let mut i = 0;
            while i < g.m {
                let r = (g.m - i).min(4);
                let masked = r < 4;
                let mask = row_mask(r);
                if r == 4 && i + 8 <= g.m {
                    let cp = g.c.add(i + j * g.ldc);
                    let mut c0 = _mm256_loadu_pd(cp);
                    let mut c1 = _mm256_loadu_pd(cp.add(4));
                    let mut ap = g.a.add(i);
                    let mut bp = g.b.add(j * g.bcs);
                    for _ in 0..g.k {
                        let bj = _mm256_set1_pd(g.alpha * *bp);
                        c0 = _mm256_add_pd(c0, _mm256_mul_pd(_mm256_loadu_pd(ap), bj));
                        c1 = _mm256_add_pd(c1, _mm256_mul_pd(_mm256_loadu_pd(ap.add(4)), bj));
                        ap = ap.add(g.lda);
                        bp = bp.add(g.brs);
                    }
                    _mm256_storeu_pd(cp, c0);
                    _mm256_storeu_pd(cp.add(4), c1);
                    i += 8;
                    continue;
                }
                let cp = g.c.add(i + j * g.ldc);
                let mut c0 = load(cp, mask, masked);
                let mut ap = g.a.add(i);
                let mut bp = g.b.add(j * g.bcs);
                for _ in 0..g.k {
                    let bj = _mm256_set1_pd(g.alpha * *bp);
                    c0 = _mm256_add_pd(c0, _mm256_mul_pd(load(ap, mask, masked), bj));
                    ap = ap.add(g.lda);
                    bp = bp.add(g.brs);
                }
                store(cp, c0, mask, masked);
                i += r;
            }
        }
    }
}

/// The portable fallback: 8 × 4 tiles of C accumulate over all of k in registers, then are added to C once;
/// edges fall back to a simple loop.
#[inline(always)]
unsafe fn kernel(g: &Operands) {
    let &Operands {
        m,
        n,
        k,
        alpha,
        a,
        lda,
        b,
        brs,
        bcs,
        c,
        ldc,
        ..
    } = g;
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
        for (m, n, k) in [
            (1, 1, 1),
            (5, 7, 3),
            (84, 84, 84),
            (36, 84, 84),
            (13, 6, 9),
            (3, 11, 2),
            (42, 120, 42),
            (7, 5, 84),
            (86, 13, 0),
        ] {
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
        // The dispatched path (AVX2 where available) and the portable kernel agree to the bit.
        for (m, n, k) in [
            (84, 84, 84),
            (36, 42, 84),
            (13, 7, 9),
            (3, 2, 5),
            (86, 5, 36),
        ] {
            let a = DMatrix::from_fn(m, k, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
            let b = DMatrix::from_fn(k, n, |i, j| ((i * 5 + j) as f64 * 0.11).cos());
            let mut want = DMatrix::from_fn(m, n, |i, j| (i + j) as f64 * 0.1);
            let mut got = want.clone();
            gemm(&mut got, -0.7, &a, &b, 1.0);
            // Safety: the operands are plain column-major matrices of the stated shapes.
            unsafe {
                kernel(&Operands {
                    m,
                    n,
                    k,
                    alpha: -0.7,
                    a: a.as_ptr(),
                    lda: m,
                    b: b.as_ptr(),
                    brs: 1,
                    bcs: k,
                    c: want.as_mut_ptr(),
                    ldc: m,
                    zero_c: false,
                });
            }
            assert_eq!(want, got, "{m}x{n}x{k}");
        }
        // The block-diagonal product, against the dense one (both C-update paths: 42 = 40 + 2 columns).
        let blocks = [(0, 6), (6, 1), (7, 1), (8, 3), (11, 1)];
        let mut a = DMatrix::zeros(12, 12);
        for &(i0, len) in &blocks {
            for r in i0..i0 + len {
                for c in i0..i0 + len {
                    a[(r, c)] =
                        ((r * 13 + c * 7) as f64 * 0.29).sin() + if r == c { 1.0 } else { 0.0 };
                }
            }
        }
        let b = DMatrix::from_fn(12, 42, |i, j| ((i * 3 + j * 11) as f64 * 0.17).cos());
        for (alpha, beta) in [(1.0, 0.0), (0.0001, 1.0), (-0.3, 0.5)] {
            let c0 = DMatrix::from_fn(12, 42, |i, j| (i as f64 - j as f64) * 0.01);
            let mut want = c0.clone();
            gemm(&mut want, alpha, &a, &b, beta);
            let mut got = c0.clone();
            gemm_block_diagonal(&mut got, alpha, &a, blocks.iter().copied(), &b, beta);
            assert_eq!(want, got, "alpha {alpha}, beta {beta}");
        }
        // The blocked transpose, edges included.
        for (m, n) in [(84, 84), (84, 36), (7, 13), (3, 2), (0, 5)] {
            let a = DMatrix::from_fn(m, n, |i, j| (i * 100 + j) as f64);
            let mut t = DMatrix::zeros(n, m);
            transpose(&a, &mut t);
            assert_eq!(t, a.transpose(), "{m}x{n}");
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

    #[test]
    fn grouped_lower_inverse_is_the_column_by_column_one_to_the_bit() {
        for n in [1, 2, 3, 4, 5, 7, 9, 36] {
            let a = DMatrix::from_fn(n, n, |i, j| {
                ((i * 7 + j * 3) as f64 * 0.37).sin() + if i == j { 3.0 + i as f64 } else { 0.0 }
            });
            let mut l = DMatrix::zeros(n + 2, n + 1);
            for j in 0..n {
                for i in j..n {
                    l[(i, j)] = a[(i, j)];
                }
            }
            let mut got = DMatrix::from_element(n + 1, n, 7.0);
            lower_inverse(&l, n, &mut got);
            let mut want = DMatrix::from_element(n + 1, n, 7.0);
            for j in 0..n {
                let mut col = vec![0.0; n];
                col[j] = 1.0;
                for k in j..n {
                    let xk = col[k] / l[(k, k)];
                    col[k] = xk;
                    for i in k + 1..n {
                        col[i] -= l[(i, k)] * xk;
                    }
                }
                for i in 0..n {
                    want[(i, j)] = col[i];
                }
            }
            let bits = |x: &DMatrix<f64>| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&want), bits(&got), "n {n}");
        }
    }

    #[test]
    fn kernels_agree_to_the_bit() {
        // Every row tail of the 16-row AVX-512 tiles and the 8-row AVX2 ones, every panel width and both column
        // kinds (n % 4 direct columns), against the portable kernel.
        let bits = |x: &DMatrix<f64>| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for m in 1..=35 {
            for (n, k) in [(1, 3), (4, 7), (7, 1), (13, 42), (36, 5)] {
                let a = DMatrix::from_fn(m, k, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
                let b = DMatrix::from_fn(k, n, |i, j| ((i * 5 + j) as f64 * 0.11).cos());
                let c0 = DMatrix::from_fn(m, n, |i, j| (i + 2 * j) as f64 * 0.1 - 1.0);
                let run = |f: unsafe fn(&Operands)| {
                    let mut c = c0.clone();
                    // Safety: plain column-major matrices of the stated shapes; the caller checked the CPU.
                    unsafe {
                        f(&Operands {
                            m,
                            n,
                            k,
                            alpha: -0.7,
                            a: a.as_ptr(),
                            lda: m,
                            b: b.as_ptr(),
                            brs: 1,
                            bcs: k,
                            c: c.as_mut_ptr(),
                            ldc: m,
                            zero_c: false,
                        })
                    };
                    bits(&c)
                };
                let want = run(kernel);
                // β = 0 through the dispatched path (the AVX-512 kernel does not read C then).
                let mut zeroed = DMatrix::zeros(m, n);
                // Safety: as above.
                unsafe {
                    kernel(&Operands {
                        m,
                        n,
                        k,
                        alpha: -0.7,
                        a: a.as_ptr(),
                        lda: m,
                        b: b.as_ptr(),
                        brs: 1,
                        bcs: k,
                        c: zeroed.as_mut_ptr(),
                        ldc: m,
                        zero_c: false,
                    })
                };
                let mut got = DMatrix::from_element(m, n, f64::NAN);
                gemm(&mut got, -0.7, &a, &b, 0.0);
                assert_eq!(bits(&zeroed), bits(&got), "beta 0, {m}x{n}x{k}");
                #[cfg(target_arch = "x86_64")]
                {
                    if std::arch::is_x86_feature_detected!("avx2") {
                        assert_eq!(want, run(kernel_avx2), "avx2 {m}x{n}x{k}");
                    }
                    if std::arch::is_x86_feature_detected!("avx512f") {
                        assert_eq!(want, run(kernel_avx512), "avx512 {m}x{n}x{k}");
                    }
                }
            }
        }
    }

    #[test]
    fn sparse_b_product_is_gemm_to_the_bit() {
        // Zeros of both signs in B, all row-block sizes (a 48-row block and tails of 0–3 rows), both of gemm's
        // column kinds (n % 4 direct columns), and signed zeros in the results (all-zero columns of B).
        for (m, n, k) in [
            (42, 42, 42),
            (42, 12, 42),
            (1, 1, 1),
            (3, 5, 7),
            (50, 9, 13),
            (97, 6, 20),
            (4, 4, 0),
        ] {
            let a = DMatrix::from_fn(m, k, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
            let b = DMatrix::from_fn(k, n, |i, j| match (i * 5 + j * 3) % 7 {
                0 | 3 => 0.0,
                5 => -0.0,
                _ if j % 5 == 2 => 0.0,
                _ => ((i * 5 + j) as f64 * 0.11).cos(),
            });
            for alpha in [1.0, -1.0, 0.3] {
                let mut want = DMatrix::from_element(m, n, 9.0);
                gemm(&mut want, alpha, &a, &b, 0.0);
                let mut got = DMatrix::from_element(m, n, -9.0);
                gemm_sparse_b(&mut got, alpha, &a, &b);
                let bits = |x: &DMatrix<f64>| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&want), bits(&got), "{m}x{n}x{k} alpha {alpha}");
            }
        }
    }
}
