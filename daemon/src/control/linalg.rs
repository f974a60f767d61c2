//! Allocation-free SVD and pseudo-inverse of small task Jacobians (m × n,
//! min(m, n) ≤ 7), in a workspace sized at construction.
//!
//! Fast path (`small_svd`): one Householder QR with column pivoting reduces
//! the tall J (or Jᵀ when m < n) to its n × n factor R (n ≤ 7), whose SVD comes from
//! one-sided Jacobi rotations on fixed-size arrays. U = Q W is formed only
//! when `u()` or `pinv_into` asks for it; `solve` applies Qᵀ to b instead.
//! faer's SVD, the original engine, is the reference (`decompose_reference`,
//! what the tests compare against) and the fallback should the fast path
//! ever fail on finite input; on 8×6 … 96×6 the fast path is several times
//! faster (BENCHMARKS.md, "Computation"): faer's generic SVD carries fixed
//! overhead at these sizes.
//!
//! `notes/faer.md`: the first faer call on a thread allocates a per-thread
//! matmul buffer, so call `warm_up` on the real-time thread before the loop.

use super::small_svd::{self, LeftFactor, SmallSvdError};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::svd::{self, ComputeSvdVectors};
use faer::{ColMut, Mat, MatMut, MatRef, Par};
use std::cell::{Cell, OnceCell};

/// Default relative threshold on singular values (σ_i < tol · σ_max → 0).
pub const DEFAULT_RCOND: f64 = 1e-6;

/// SVD of a matrix of at most `max_m` rows and `n` columns: A = U Σ Vᵀ,
/// thin (k = min(m, n) singular triplets).
///
/// U lives in one preallocated buffer (max_m × k_max, column stride max_m)
/// that moves between `u_spare` and `u_cell` without allocating: in the
/// cell once U is valid for the last decomposition (formed lazily by `u()`
/// on the tall fast path), in the spare otherwise.
pub struct Svd {
    max_m: usize,
    n: usize,
    /// Shape of the last successful decomposition (0 × 0 when none).
    m: usize,
    cols: usize,
    u_cell: OnceCell<Vec<f64>>,
    u_spare: Cell<Vec<f64>>,
    /// The last decomposition was the tall fast path: U = `left` formed
    /// from the QR factors in `work`.
    lazy_u: bool,
    left: LeftFactor,
    /// V, column-major, column stride `n` (n × k_max).
    v: Vec<f64>,
    /// σ (k_max).
    s: Vec<f64>,
    /// A or Aᵀ, overwritten by its QR factors (column stride `ldw`).
    work: Vec<f64>,
    ldw: usize,
    /// max_m entries for `solve` on the tall fast path (moves in and out).
    scratch: Cell<Vec<f64>>,
    /// faer's workspace, for the reference path.
    mem: MemBuffer,
    fallbacks: u64,
}

/// The SVD failed (non-finite input or no convergence); outputs are invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SvdFailure;

impl Svd {
    /// Workspace for every shape 1..=max_m × 1..=n.
    pub fn new(max_m: usize, n: usize) -> Self {
        let max_m = max_m.max(1);
        let n = n.max(1);
        let mut reqs = Vec::with_capacity(max_m * n);
        for m in 1..=max_m {
            for c in 1..=n {
                reqs.push(svd::svd_scratch::<f64>(
                    m,
                    c,
                    ComputeSvdVectors::Thin,
                    ComputeSvdVectors::Thin,
                    Par::Seq,
                    Default::default(),
                ));
            }
        }
        let k = max_m.min(n);
        let ldw = max_m.max(n);
        Self {
            max_m,
            n,
            m: 0,
            cols: 0,
            u_cell: OnceCell::new(),
            u_spare: Cell::new(vec![0.0; max_m * k]),
            lazy_u: false,
            left: LeftFactor::empty(),
            v: vec![0.0; n * k],
            s: vec![0.0; k],
            work: vec![0.0; ldw * k],
            ldw,
            scratch: Cell::new(vec![0.0; max_m]),
            mem: MemBuffer::new(StackReq::any_of(&reqs)),
            fallbacks: 0,
        }
    }

    /// Runs decompositions (fast path and faer's) so that per-thread
    /// buffers are allocated now, not in the first tick.
    pub fn warm_up(&mut self) {
        let a = Mat::<f64>::from_fn(self.max_m, self.n, |i, j| {
            (i * 7 + j * 3) as f64 % 5.0 + 1.0
        });
        let _ = self.decompose_reference(a.as_ref());
        let _ = self.decompose(a.as_ref());
        let _ = self.u();
        let a = Mat::<f64>::from_fn(self.max_m.min(8), self.n, |i, j| ((i + 1) * (j + 2)) as f64);
        let _ = self.decompose_reference(a.as_ref());
        let _ = self.decompose(a.as_ref());
        let _ = self.u();
    }

    /// Forgets the last decomposition and takes the U buffer back.
    fn reset(&mut self) -> Vec<f64> {
        self.m = 0;
        self.cols = 0;
        self.lazy_u = false;
        self.left = LeftFactor::empty();
        match self.u_cell.take() {
            Some(buf) => buf,
            None => self.u_spare.take(),
        }
    }

    /// Decomposes `a`. Rejects non-finite input before any arithmetic.
    pub fn decompose(&mut self, a: MatRef<'_, f64>) -> Result<(), SvdFailure> {
        let (m, n) = a.shape();
        let mut u = self.reset();
        if m == 0 || m > self.max_m || n == 0 || n > self.n {
            self.u_spare.set(u);
            return Err(SvdFailure);
        }
        let k = m.min(n);
        if k > small_svd::MAX_Q {
            self.u_spare.set(u);
            return self.decompose_reference(a);
        }
        // B = A (m ≥ n) or Aᵀ (m < n), p × k with p = max(m, n).
        let ldw = self.ldw;
        let tall = m >= n;
        for j in 0..n {
            let c = a.col(j);
            if tall {
                let dst = &mut self.work[j * ldw..j * ldw + m];
                match c.try_as_col_major() {
                    Some(c) => dst.copy_from_slice(c.as_slice()),
                    None => {
                        for (i, d) in dst.iter_mut().enumerate() {
                            *d = c[i];
                        }
                    }
                }
            } else {
                for i in 0..m {
                    self.work[i * ldw + j] = c[i];
                }
            }
        }
        let (p, ldv) = (m.max(n), self.n);
        let out = if tall {
            // U = left, formed on demand; V = right.
            small_svd::svd_tall(&mut self.work, ldw, p, k, &mut self.s, &mut self.v, ldv)
        } else {
            // Aᵀ = L Σ Rᵀ: V = L (n × m, formed now), U = R (m × m).
            small_svd::svd_tall(&mut self.work, ldw, p, k, &mut self.s, &mut u, self.max_m)
                .and_then(|left| {
                    if left.form(&self.work, ldw, &mut self.v, ldv) {
                        Ok(left)
                    } else {
                        Err(SmallSvdError::Shape)
                    }
                })
        };
        match out {
            Ok(left) => {
                self.m = m;
                self.cols = n;
                if tall {
                    self.left = left;
                    self.lazy_u = true;
                    self.u_spare.set(u);
                } else {
                    let _ = self.u_cell.set(u);
                }
                Ok(())
            }
            Err(SmallSvdError::NonFinite) => {
                self.u_spare.set(u);
                Err(SvdFailure)
            }
            Err(_) => {
                self.u_spare.set(u);
                self.fallbacks += 1;
                self.decompose_reference(a)
            }
        }
    }

    /// Decomposes `a` with faer's plain SVD (allocation-free after `new`
    /// and `warm_up`): the reference the fast path is tested against, and
    /// its fallback. Same outputs and accessors as `decompose`.
    pub fn decompose_reference(&mut self, a: MatRef<'_, f64>) -> Result<(), SvdFailure> {
        let (m, n) = a.shape();
        let mut u = self.reset();
        if m == 0 || m > self.max_m || n == 0 || n > self.n || !super::mat_finite(a) {
            self.u_spare.set(u);
            return Err(SvdFailure);
        }
        let k = m.min(n);
        let stack = MemStack::new(&mut self.mem);
        let out = svd::svd(
            a,
            ColMut::from_slice_mut(&mut self.s[..k]).as_diagonal_mut(),
            Some(MatMut::from_column_major_slice_with_stride_mut(
                &mut u, m, k, self.max_m,
            )),
            Some(MatMut::from_column_major_slice_with_stride_mut(
                &mut self.v,
                n,
                k,
                self.n,
            )),
            Par::Seq,
            stack,
            Default::default(),
        );
        if out.is_err() {
            self.u_spare.set(u);
            return Err(SvdFailure);
        }
        self.m = m;
        self.cols = n;
        let _ = self.u_cell.set(u);
        Ok(())
    }

    /// How many decompositions fell back from the fast path to faer's SVD.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Number of singular triplets k = min(m, n) of the last decomposition.
    pub fn k(&self) -> usize {
        self.m.min(self.cols)
    }

    /// Singular values, non-increasing (k).
    pub fn singular_values(&self) -> &[f64] {
        &self.s[..self.k()]
    }

    /// The U buffer, formed now if the last decomposition left it implicit.
    fn u_buf(&self) -> &[f64] {
        self.u_cell.get_or_init(|| {
            let mut buf = self.u_spare.take();
            if self.lazy_u {
                self.left.form(&self.work, self.ldw, &mut buf, self.max_m);
            }
            buf
        })
    }

    /// Left singular vectors U (m × k).
    pub fn u(&self) -> MatRef<'_, f64> {
        let buf = self.u_buf();
        let (m, k) = (self.m, self.k());
        if m > 0 && buf.len() < (k - 1) * self.max_m + m {
            return MatRef::from_column_major_slice(&[], 0, 0);
        }
        MatRef::from_column_major_slice_with_stride(buf, m, k, self.max_m)
    }

    /// Right singular vectors V (n × k).
    pub fn v(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice_with_stride(&self.v, self.cols, self.k(), self.n)
    }

    /// Column i of V (n entries).
    fn v_col(&self, i: usize) -> &[f64] {
        &self.v[i * self.n..i * self.n + self.cols]
    }

    /// Numerical rank: singular values above `rcond · σ_max`.
    pub fn rank(&self, rcond: f64) -> usize {
        let s = self.singular_values();
        match s.first() {
            Some(&s0) if s0 > 0.0 => s.iter().take_while(|&&x| x > rcond * s0).count(),
            _ => 0,
        }
    }

    /// x = A⁺ b without forming A⁺: V Σ⁺ Uᵀ b over the first `rank` triplets.
    /// `b` has m entries, `x` has n. Returns the rank used (0, x untouched,
    /// when `b` or `x` is shorter than that).
    pub fn solve(&self, rcond: f64, b: &[f64], x: &mut [f64]) -> usize {
        let (Some(b), Some(x)) = (b.get(..self.m), x.get_mut(..self.cols)) else {
            return 0;
        };
        let r = self.rank(rcond);
        x.fill(0.0);
        let (m, ld) = (self.m, self.max_m);
        if r > small_svd::MAX_Q {
            // Only the faer path (k > 7) gets here.
            let u = self.u_buf();
            for (i, &s) in self.s[..r].iter().enumerate() {
                let ci = small_svd::dot(u.get(i * ld..i * ld + m).unwrap_or(&[]), b) / s;
                small_svd::axpy(ci, self.v_col(i), x);
            }
            return r;
        }
        // c = Uᵀ b: from U if it exists, else as Wᵀ Qᵀ b (U never formed).
        let mut c = [0.0; small_svd::MAX_Q];
        if self.lazy_u && self.u_cell.get().is_none() {
            let mut scratch = self.scratch.take();
            let ok = self
                .left
                .transpose_mul(&self.work, self.ldw, b, &mut scratch, &mut c);
            self.scratch.set(scratch);
            if !ok {
                return 0;
            }
        } else {
            let u = self.u_buf();
            for (i, ci) in c.iter_mut().enumerate().take(r) {
                *ci = small_svd::dot(u.get(i * ld..i * ld + m).unwrap_or(&[]), b);
            }
        }
        for (i, (&ci, &s)) in c.iter().zip(&self.s[..r]).enumerate() {
            small_svd::axpy(ci / s, self.v_col(i), x);
        }
        r
    }

    /// Writes A⁺ (n × m) into `out` over the first `rank` triplets; returns
    /// it (0, `out` untouched, when `out` is smaller than n × m).
    pub fn pinv_into(&self, rcond: f64, mut out: MatMut<'_, f64>) -> usize {
        let (m, n) = (self.m, self.cols);
        if out.nrows() < n || out.ncols() < m {
            return 0;
        }
        let r = self.rank(rcond);
        let (u, ld) = (self.u_buf(), self.max_m);
        for col in 0..m {
            for row in 0..n {
                out[(row, col)] = 0.0;
            }
        }
        for (i, &s) in self.s[..r].iter().enumerate() {
            let v = self.v_col(i);
            for (col, &uc) in u.get(i * ld..i * ld + m).unwrap_or(&[]).iter().enumerate() {
                let c = uc / s;
                for (row, &vr) in v.iter().enumerate() {
                    out[(row, col)] += vr * c;
                }
            }
        }
        r
    }

    /// Writes the null-space projector I − A⁺A = I − V_r V_rᵀ (n × n);
    /// returns the rank (0, `out` untouched, when `out` is smaller than n × n).
    pub fn null_projector_into(&self, rcond: f64, mut out: MatMut<'_, f64>) -> usize {
        let n = self.cols;
        if out.nrows() < n || out.ncols() < n {
            return 0;
        }
        let r = self.rank(rcond);
        for a in 0..n {
            for b in 0..n {
                let mut acc = if a == b { 1.0 } else { 0.0 };
                for i in 0..r {
                    let v = self.v_col(i);
                    acc -= v[a] * v[b];
                }
                out[(a, b)] = acc;
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(m: usize, n: usize, seed: u64) -> Mat<f64> {
        let mut state = seed;
        Mat::from_fn(m, n, |_, _| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
    }

    #[test]
    fn pseudo_inverse_satisfies_the_penrose_conditions() {
        let mut svd = Svd::new(20, 6);
        for (m, seed) in [(8, 1), (6, 2), (3, 3), (20, 4)] {
            let a = sample(m, 6, seed);
            svd.decompose(a.as_ref()).expect("finite input decomposes");
            let mut p = Mat::zeros(6, m);
            svd.pinv_into(DEFAULT_RCOND, p.as_mut());
            let apa = &a * &p * &a;
            let err = (&apa - &a).norm_max();
            assert!(err < 1e-12, "A A⁺ A = A violated by {err} for m = {m}");
            let mut x = vec![0.0; 6];
            let b: Vec<f64> = (0..m).map(|i| i as f64 - 1.5).collect();
            svd.solve(DEFAULT_RCOND, &b, &mut x);
            let px: Vec<f64> = (0..6)
                .map(|r| (0..m).map(|c| p[(r, c)] * b[c]).sum())
                .collect();
            let diff: f64 = x
                .iter()
                .zip(&px)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(diff < 1e-12, "solve must equal A⁺ b, differs by {diff}");
        }
    }

    #[test]
    fn rank_deficient_input_reports_its_rank() {
        let mut svd = Svd::new(8, 6);
        let mut a = sample(8, 6, 9);
        for i in 0..8 {
            a[(i, 5)] = a[(i, 0)] + a[(i, 1)];
        }
        svd.decompose(a.as_ref()).expect("decomposes");
        assert_eq!(svd.rank(DEFAULT_RCOND), 5, "one dependent column");
    }

    #[test]
    fn non_finite_input_is_refused_without_panicking() {
        let mut svd = Svd::new(8, 6);
        let mut a = sample(8, 6, 5);
        a[(3, 2)] = f64::NAN;
        assert_eq!(svd.decompose(a.as_ref()), Err(SvdFailure));
        assert_eq!(svd.k(), 0, "a failed decomposition exposes nothing");
    }

    /// A test matrix of a given structure (`kind`): 0 dense, 1 rank r < k
    /// (product of m × r and r × n factors), 2 a duplicated column and a
    /// zero row, 3 rows scaled over two decades (mixed units, as in J).
    fn structured(m: usize, n: usize, kind: u8, seed: u64) -> Mat<f64> {
        let k = m.min(n);
        match kind {
            1 if k > 1 => {
                let r = 1 + (seed as usize) % (k - 1);
                let x = sample(m, r, seed);
                let y = sample(r, n, seed ^ 0x9e37_79b9);
                &x * &y
            }
            2 => {
                let mut a = sample(m, n, seed);
                for i in 0..m {
                    a[(i, n - 1)] = a[(i, 0)];
                }
                if m > 1 {
                    for c in 0..n {
                        a[(m / 2, c)] = 0.0;
                    }
                }
                a
            }
            3 => {
                let mut a = sample(m, n, seed);
                let scales = sample(m, 1, seed.rotate_left(17));
                for i in 0..m {
                    let f = 10f64.powf(scales[(i, 0)]);
                    for c in 0..n {
                        a[(i, c)] *= f;
                    }
                }
                a
            }
            _ => sample(m, n, seed),
        }
    }

    /// What comparing the fast path with faer's SVD found.
    enum Agreement {
        /// Everything agreed, A⁺ included.
        Full,
        /// σ, U, V agreed; A⁺ not compared: a singular value lies near the
        /// truncation threshold, where A⁺ itself is ill-defined.
        NoPinv,
    }

    fn max_abs(a: MatRef<'_, f64>) -> f64 {
        let mut m = 0.0_f64;
        for j in 0..a.ncols() {
            for i in 0..a.nrows() {
                m = m.max(a[(i, j)].abs());
            }
        }
        m
    }

    /// The fast path against `decompose_reference` on `a`: σ to 1e-12 σ_max,
    /// U and V orthonormal, A = U Σ Vᵀ, same rank, and A⁺ and A⁺ b to 1e-10
    /// relative (unless a σ_i / σ_max lies in [1e-9, 1e-4], around rcond).
    fn agrees_with_faer(a: MatRef<'_, f64>) -> Result<Agreement, String> {
        let (m, n) = a.shape();
        let mut fast = Svd::new(100, 7);
        let mut reference = Svd::new(100, 7);
        fast.decompose(a)
            .map_err(|_| format!("fast path failed on {m}×{n}"))?;
        reference
            .decompose_reference(a)
            .map_err(|_| format!("faer failed on {m}×{n}"))?;
        if fast.fallbacks() != 0 {
            return Err(format!("{m}×{n} fell back to faer"));
        }
        let k = m.min(n);
        let (sf, sr) = (fast.singular_values(), reference.singular_values());
        if sf.len() != k || sr.len() != k {
            return Err(format!(
                "{m}×{n}: {} and {} singular values, expected {k}",
                sf.len(),
                sr.len()
            ));
        }
        let s_max = sr[0].max(f64::MIN_POSITIVE);
        for i in 0..k {
            if (sf[i] - sr[i]).abs() > 1e-12 * s_max {
                return Err(format!("{m}×{n}: σ_{i} = {} vs faer {}", sf[i], sr[i]));
            }
            if i > 0 && sf[i] > sf[i - 1] {
                return Err(format!("{m}×{n}: σ not non-increasing: {sf:?}"));
            }
        }
        // b = a deterministic vector, before U is ever formed (lazy path).
        let b: Vec<f64> = (0..m).map(|i| (i as f64 * 0.7).sin()).collect();
        let (mut xf, mut xr) = (vec![0.0; n], vec![0.0; n]);
        let rank_f = fast.solve(DEFAULT_RCOND, &b, &mut xf);
        let rank_r = reference.solve(DEFAULT_RCOND, &b, &mut xr);
        let (u, v) = (fast.u(), fast.v());
        if u.shape() != (m, k) || v.shape() != (n, k) {
            return Err(format!("{m}×{n}: U {:?}, V {:?}", u.shape(), v.shape()));
        }
        let eye = Mat::<f64>::identity(k, k);
        let ou = max_abs((u.transpose() * u - &eye).as_ref());
        let ov = max_abs((v.transpose() * v - &eye).as_ref());
        if ou > 1e-12 || ov > 1e-12 {
            return Err(format!("{m}×{n}: UᵀU − I = {ou:e}, VᵀV − I = {ov:e}"));
        }
        let sigma = Mat::<f64>::from_fn(k, k, |i, j| if i == j { sf[i] } else { 0.0 });
        let rec = max_abs((u * &sigma * v.transpose() - a).as_ref());
        if rec > 1e-12 * max_abs(a).max(f64::MIN_POSITIVE) {
            return Err(format!("{m}×{n}: ‖A − UΣVᵀ‖ = {rec:e}"));
        }
        let ambiguous = sr.iter().any(|&x| (1e-9..=1e-4).contains(&(x / s_max)));
        if ambiguous {
            return Ok(Agreement::NoPinv);
        }
        if rank_f != rank_r {
            return Err(format!("{m}×{n}: rank {rank_f} vs faer {rank_r}"));
        }
        let (mut pf, mut pr) = (Mat::zeros(n, m), Mat::zeros(n, m));
        fast.pinv_into(DEFAULT_RCOND, pf.as_mut());
        reference.pinv_into(DEFAULT_RCOND, pr.as_mut());
        let scale = max_abs(pr.as_ref()).max(f64::MIN_POSITIVE);
        let dp = max_abs((&pf - &pr).as_ref());
        if dp > 1e-10 * scale {
            return Err(format!("{m}×{n}: A⁺ differs by {:e} relative", dp / scale));
        }
        let xs = xr.iter().fold(f64::MIN_POSITIVE, |a, x| a.max(x.abs()));
        let dx = xf
            .iter()
            .zip(&xr)
            .fold(0.0_f64, |a, (p, q)| a.max((p - q).abs()));
        if dx > 1e-10 * xs.max(scale * 1e-3) {
            return Err(format!("{m}×{n}: A⁺ b differs by {dx:e}"));
        }
        Ok(Agreement::Full)
    }

    #[test]
    fn fast_path_agrees_with_faer_on_every_shape_up_to_100_by_7() {
        let (mut full, mut total) = (0, 0);
        for m in 1..=100 {
            for n in 1..=7 {
                for kind in 0..4u8 {
                    let seed = (m * 131 + n * 7 + kind as usize) as u64;
                    let a = structured(m, n, kind, seed);
                    match agrees_with_faer(a.as_ref()) {
                        Ok(Agreement::Full) => full += 1,
                        Ok(Agreement::NoPinv) => {}
                        Err(e) => panic!("kind {kind}: {e}"),
                    }
                    total += 1;
                }
            }
        }
        assert!(
            full * 10 > total * 9,
            "A⁺ compared on only {full} of {total} matrices"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]
        #[test]
        fn fast_path_agrees_with_faer_on_random_matrices(
            m in 1usize..=100,
            n in 1usize..=7,
            kind in 0u8..4,
            seed in proptest::prelude::any::<u64>(),
        ) {
            let a = structured(m, n, kind, seed);
            match agrees_with_faer(a.as_ref()) {
                Ok(Agreement::Full) => {}
                Ok(Agreement::NoPinv) => proptest::prop_assume!(false),
                Err(e) => proptest::prop_assert!(false, "kind {}: {}", kind, e),
            }
        }
    }

    #[test]
    fn zero_matrix_has_zero_singular_values_and_orthonormal_vectors() {
        for (m, n) in [(8, 6), (3, 6), (6, 6), (1, 1)] {
            let a = Mat::<f64>::zeros(m, n);
            let mut svd = Svd::new(8, 6);
            svd.decompose(a.as_ref()).expect("zero matrix decomposes");
            assert!(
                svd.singular_values().iter().all(|&s| s == 0.0),
                "σ of 0 must be 0: {:?}",
                svd.singular_values()
            );
            assert_eq!(svd.rank(DEFAULT_RCOND), 0, "rank of 0");
            let k = m.min(n);
            let u = svd.u();
            let err = max_abs((u.transpose() * u - Mat::<f64>::identity(k, k)).as_ref());
            assert!(
                err < 1e-15,
                "U of a {m}×{n} zero matrix is orthonormal ({err:e})"
            );
            let mut x = vec![7.0; n];
            assert_eq!(svd.solve(DEFAULT_RCOND, &vec![1.0; m], &mut x), 0, "rank 0");
            assert!(x.iter().all(|&v| v == 0.0), "A⁺ b = 0 for A = 0: {x:?}");
        }
    }

    #[test]
    fn wide_and_single_row_matrices_agree_with_faer() {
        for (m, n, seed) in [(1, 6, 1), (2, 6, 2), (5, 6, 3), (1, 1, 4), (3, 4, 5)] {
            let a = sample(m, n, seed);
            if let Err(e) = agrees_with_faer(a.as_ref()) {
                panic!("{e}");
            }
        }
    }

    #[test]
    fn extreme_magnitudes_are_scaled_without_overflow() {
        // σ(sA) = s σ(A) and (sA)⁺ = A⁺ / s, against faer at s = 1 (faer
        // itself loses accuracy at |A| ~ 1e-300: σ off by 25 % here).
        let a = sample(10, 6, 11);
        let mut reference = Svd::new(10, 6);
        reference
            .decompose_reference(a.as_ref())
            .expect("faer at unit scale");
        let mut p_ref = Mat::zeros(6, 10);
        reference.pinv_into(DEFAULT_RCOND, p_ref.as_mut());
        for scale in [1e-300, 1e-200, 1e-20, 1e20, 1e200, 1e300] {
            let sa = Mat::<f64>::from_fn(10, 6, |i, j| a[(i, j)] * scale);
            let mut fast = Svd::new(10, 6);
            fast.decompose(sa.as_ref())
                .expect("scaled input decomposes");
            assert_eq!(fast.fallbacks(), 0, "no fallback at scale {scale:e}");
            for (sf, sr) in fast
                .singular_values()
                .iter()
                .zip(reference.singular_values())
            {
                let rel = (sf / scale - sr).abs() / sr;
                assert!(
                    rel < 1e-13,
                    "scale {scale:e}: σ/s = {} vs {sr} ({rel:e})",
                    sf / scale
                );
            }
            let mut p = Mat::zeros(6, 10);
            fast.pinv_into(DEFAULT_RCOND, p.as_mut());
            let d = max_abs((&p * scale - &p_ref).as_ref()) / max_abs(p_ref.as_ref());
            assert!(
                d < 1e-12,
                "scale {scale:e}: s (sA)⁺ differs from A⁺ by {d:e}"
            );
        }
    }

    #[test]
    fn a_strided_view_decomposes_like_its_copy() {
        // Aᵀ of a 6 × 8 matrix is an 8 × 6 view with row stride ≠ 1.
        let b = sample(6, 8, 21);
        let view = b.as_ref().transpose();
        let copy = Mat::<f64>::from_fn(8, 6, |i, j| view[(i, j)]);
        let (mut s1, mut s2) = (Svd::new(8, 6), Svd::new(8, 6));
        s1.decompose(view).expect("view decomposes");
        s2.decompose(copy.as_ref()).expect("copy decomposes");
        assert_eq!(
            s1.singular_values(),
            s2.singular_values(),
            "same numbers either way"
        );
    }

    #[test]
    fn solve_gives_the_same_answer_before_and_after_u_is_formed() {
        let a = sample(40, 6, 31);
        let b: Vec<f64> = (0..40).map(|i| i as f64 * 0.01 - 0.2).collect();
        let mut svd = Svd::new(40, 6);
        svd.decompose(a.as_ref()).expect("decomposes");
        let (mut lazy, mut formed) = ([0.0; 6], [0.0; 6]);
        svd.solve(DEFAULT_RCOND, &b, &mut lazy);
        let _ = svd.u();
        svd.solve(DEFAULT_RCOND, &b, &mut formed);
        for (p, q) in lazy.iter().zip(&formed) {
            assert!(
                (p - q).abs() < 1e-13,
                "Wᵀ Qᵀ b and Uᵀ b differ: {lazy:?} vs {formed:?}"
            );
        }
    }

    #[test]
    fn too_short_buffers_are_refused_without_panicking() {
        let a = sample(8, 6, 41);
        let mut svd = Svd::new(8, 6);
        svd.decompose(a.as_ref()).expect("decomposes");
        let mut x = [0.0; 5];
        assert_eq!(
            svd.solve(DEFAULT_RCOND, &[1.0; 8], &mut x),
            0,
            "x too short"
        );
        let mut x = [0.0; 6];
        assert_eq!(
            svd.solve(DEFAULT_RCOND, &[1.0; 7], &mut x),
            0,
            "b too short"
        );
        let mut p = Mat::<f64>::zeros(6, 7);
        assert_eq!(
            svd.pinv_into(DEFAULT_RCOND, p.as_mut()),
            0,
            "A⁺ buffer too small"
        );
        let mut big = Mat::<f64>::zeros(9, 6);
        assert_eq!(
            svd.decompose(big.as_mut().as_ref()),
            Err(SvdFailure),
            "9 rows > max 8"
        );
        assert_eq!(svd.k(), 0, "a refused shape exposes nothing");
    }

    #[test]
    fn infinite_input_is_refused_by_both_paths() {
        let mut svd = Svd::new(8, 6);
        let mut a = sample(8, 6, 51);
        a[(7, 5)] = f64::INFINITY;
        assert_eq!(svd.decompose(a.as_ref()), Err(SvdFailure), "fast path");
        assert_eq!(
            svd.decompose_reference(a.as_ref()),
            Err(SvdFailure),
            "faer path"
        );
        assert_eq!(
            svd.fallbacks(),
            0,
            "non-finite input is not a reason to fall back"
        );
    }
}
