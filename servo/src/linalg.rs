//! Allocation-free SVD and pseudo-inverse of small task Jacobians (m × n,
//! min(m, n) ≤ 7), in a workspace sized at construction.
//!
//! Fast path (`small_svd`): one Householder QR with column pivoting reduces
//! the tall J (or Jᵀ when m < n) to its n × n factor R (n ≤ 7). For a tall
//! J, `decompose` stops there: `solve`, `rank` and `null_projector_into`
//! first ask the QR for a certificate of the rank under the threshold
//! (`small_svd::Qr::certify`) and, when it holds (full rank, or a rank
//! deficiency as clear as the 7-joint arm's structural one), answer from R
//! by triangular solves without any SVD. The SVD of R (one-sided Jacobi on
//! fixed-size arrays) is computed only when σ, U, V or A⁺ is asked for or the
//! certificate fails; U = Q W only when `u()` or `pinv_into` asks for it.
//! faer's SVD, the original engine, is the reference (`decompose_reference`,
//! what the tests compare against); it is also the fallback for the SVD of R
//! should the Jacobi sweeps ever fail to converge. On 8×6 … 96×7 the fast
//! path is several times faster (BENCHMARKS.md, "Computation"): faer's
//! generic SVD carries fixed overhead at these sizes.
//!
//! `notes/faer.md`: the first faer call on a thread allocates a per-thread
//! matmul buffer, so call `warm_up` on the real-time thread before the loop.

use super::small_svd::{self, Certificate, Qr, SmallSvdError, MAX_Q};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::svd::{self, ComputeSvdVectors};
use faer::{ColMut, Mat, MatMut, MatRef, Par};
use std::cell::{Cell, OnceCell, RefCell};

/// Default relative threshold on singular values (σ_i < tol · σ_max → 0).
pub const DEFAULT_RCOND: f64 = 1e-6;

/// σ and V of the last decomposition, and the rotations W that give U = Q W
/// on the tall fast path.
#[derive(Default)]
struct Spectral {
    /// σ (k_max).
    s: Vec<f64>,
    /// V, column-major, column stride `n` (n × k_max).
    v: Vec<f64>,
    w: [[f64; MAX_Q]; MAX_Q],
}

/// SVD of a matrix of at most `max_m` rows and `n` columns: A = U Σ Vᵀ,
/// thin (k = min(m, n) singular triplets).
///
/// σ, V (`Spectral`) and U live in buffers preallocated by `new` that move
/// between a spare `Cell` and a `OnceCell` without allocating: in the cell
/// once valid for the last decomposition (formed on first use on the tall
/// fast path), in the spare otherwise.
pub struct Svd {
    max_m: usize,
    n: usize,
    /// Shape of the last successful decomposition (0 × 0 when none).
    m: usize,
    cols: usize,
    /// The last decomposition was the tall fast path: its QR (factors in
    /// `work`), from which everything else is formed on demand.
    qr: Option<Qr>,
    spec_cell: OnceCell<Spectral>,
    spec_spare: Cell<Spectral>,
    /// U (max_m × k_max, column stride max_m).
    u_cell: OnceCell<Vec<f64>>,
    u_spare: Cell<Vec<f64>>,
    /// A or Aᵀ, overwritten by its QR factors (column stride `ldw`).
    work: Vec<f64>,
    ldw: usize,
    /// max_m entries for Qᵀ b (moves in and out).
    scratch: Cell<Vec<f64>>,
    /// faer's workspace, for the reference path and the fallback.
    mem: RefCell<MemBuffer>,
    fallbacks: Cell<u64>,
    /// Tests: skip the Jacobi sweeps, as if they had not converged.
    #[cfg(test)]
    no_jacobi: bool,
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
            qr: None,
            spec_cell: OnceCell::new(),
            spec_spare: Cell::new(Spectral {
                s: vec![0.0; k],
                v: vec![0.0; n * k],
                w: [[0.0; MAX_Q]; MAX_Q],
            }),
            u_cell: OnceCell::new(),
            u_spare: Cell::new(vec![0.0; max_m * k]),
            work: vec![0.0; ldw * k],
            ldw,
            scratch: Cell::new(vec![0.0; max_m]),
            mem: RefCell::new(MemBuffer::new(StackReq::any_of(&reqs))),
            fallbacks: Cell::new(0),
            #[cfg(test)]
            no_jacobi: false,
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
        // The fallback's faer SVD of an R.
        let k = self.max_m.min(self.n).min(MAX_Q);
        let r = Mat::<f64>::from_fn(k, k, |i, j| if i <= j { (i + j + 1) as f64 } else { 0.0 });
        let mut s = [0.0; MAX_Q];
        let (mut w, mut y) = ([[0.0; MAX_Q]; MAX_Q], [[0.0; MAX_Q]; MAX_Q]);
        self.faer_svd_of(r.as_ref(), &mut s, &mut w, &mut y);
    }

    /// Forgets the last decomposition and takes its buffers back.
    fn reset(&mut self) -> (Spectral, Vec<f64>) {
        self.m = 0;
        self.cols = 0;
        self.qr = None;
        let spec = match self.spec_cell.take() {
            Some(s) => s,
            None => self.spec_spare.take(),
        };
        let u = match self.u_cell.take() {
            Some(buf) => buf,
            None => self.u_spare.take(),
        };
        (spec, u)
    }

    /// Puts the buffers back unused (no valid decomposition).
    fn give_back(&mut self, spec: Spectral, u: Vec<f64>) {
        self.spec_spare.set(spec);
        self.u_spare.set(u);
    }

    /// Decomposes `a`. Rejects non-finite input before any arithmetic.
    /// On a tall `a` (m ≥ n ≤ 7) only the QR is computed now.
    pub fn decompose(&mut self, a: MatRef<'_, f64>) -> Result<(), SvdFailure> {
        let (m, n) = a.shape();
        let (mut spec, mut u) = self.reset();
        if m == 0 || m > self.max_m || n == 0 || n > self.n {
            self.give_back(spec, u);
            return Err(SvdFailure);
        }
        let k = m.min(n);
        if k > MAX_Q {
            self.give_back(spec, u);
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
        let qr = match small_svd::qr_tall(&mut self.work, ldw, m.max(n), k) {
            Ok(qr) => qr,
            Err(SmallSvdError::NonFinite) => {
                self.give_back(spec, u);
                return Err(SvdFailure);
            }
            Err(_) => {
                self.give_back(spec, u);
                self.fallbacks.set(self.fallbacks.get() + 1);
                return self.decompose_reference(a);
            }
        };
        self.m = m;
        self.cols = n;
        if tall {
            // σ, V (and U) on demand.
            self.qr = Some(qr);
            self.give_back(spec, u);
        } else {
            // Aᵀ = L Σ Rᵀ: V = L (n × m, formed now), U = R (m × m).
            spec.w = self.svd_of_r(&qr, &mut spec.s, &mut u, self.max_m);
            qr.left(&spec.w).form(&self.work, ldw, &mut spec.v, self.n);
            let _ = self.spec_cell.set(spec);
            let _ = self.u_cell.set(u);
        }
        Ok(())
    }

    /// The SVD of the QR's R by Jacobi (faer's SVD of R should the sweeps
    /// fail): σ into `sigma`, the right factor into `right` (stride `ldr`);
    /// returns W.
    fn svd_of_r(
        &self,
        qr: &Qr,
        sigma: &mut [f64],
        right: &mut [f64],
        ldr: usize,
    ) -> [[f64; MAX_Q]; MAX_Q] {
        #[cfg(test)]
        let jacobi = !self.no_jacobi;
        #[cfg(not(test))]
        let jacobi = true;
        if jacobi {
            if let Ok(w) = qr.svd(&self.work, self.ldw, sigma, right, ldr) {
                return w;
            }
        }
        self.fallbacks.set(self.fallbacks.get() + 1);
        let q = qr.shape().1;
        let rows = qr.r_rows(&self.work, self.ldw);
        let mut r = [0.0; MAX_Q * MAX_Q];
        for (i, row) in rows.iter().enumerate().take(q) {
            for (j, &x) in row.iter().enumerate().take(q) {
                r[j * q + i] = x;
            }
        }
        let mut s = [0.0; MAX_Q];
        let (mut w, mut y) = ([[0.0; MAX_Q]; MAX_Q], [[0.0; MAX_Q]; MAX_Q]);
        self.faer_svd_of(
            MatRef::from_column_major_slice(&r[..q * q], q, q),
            &mut s,
            &mut w,
            &mut y,
        );
        qr.install(&s, &w, &y, sigma, right, ldr)
    }

    /// faer's SVD of a q × q matrix (q ≤ 7): σ, and U and V as columns.
    /// On failure (R is finite, so never) σ = 0 and U = V = I.
    fn faer_svd_of(
        &self,
        r: MatRef<'_, f64>,
        s: &mut [f64; MAX_Q],
        u: &mut [[f64; MAX_Q]; MAX_Q],
        v: &mut [[f64; MAX_Q]; MAX_Q],
    ) {
        let q = r.nrows().min(MAX_Q);
        let (mut ub, mut vb) = ([0.0; MAX_Q * MAX_Q], [0.0; MAX_Q * MAX_Q]);
        let ok = self.mem.try_borrow_mut().is_ok_and(|mut mem| {
            svd::svd(
                r.submatrix(0, 0, q, q),
                ColMut::from_slice_mut(&mut s[..q]).as_diagonal_mut(),
                Some(MatMut::from_column_major_slice_mut(&mut ub[..q * q], q, q)),
                Some(MatMut::from_column_major_slice_mut(&mut vb[..q * q], q, q)),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .is_ok()
        });
        for t in 0..q {
            for i in 0..q {
                (u[t][i], v[t][i]) = if ok {
                    (ub[t * q + i], vb[t * q + i])
                } else {
                    let e = if i == t { 1.0 } else { 0.0 };
                    (e, e)
                };
            }
            if !ok {
                s[t] = 0.0;
            }
        }
    }

    /// Decomposes `a` with faer's plain SVD (allocation-free after `new`
    /// and `warm_up`): the reference the fast path is tested against. Same
    /// outputs and accessors as `decompose`.
    pub fn decompose_reference(&mut self, a: MatRef<'_, f64>) -> Result<(), SvdFailure> {
        let (m, n) = a.shape();
        let (mut spec, mut u) = self.reset();
        if m == 0 || m > self.max_m || n == 0 || n > self.n || !super::mat_finite(a) {
            self.give_back(spec, u);
            return Err(SvdFailure);
        }
        let k = m.min(n);
        let Ok(mut mem) = self.mem.try_borrow_mut() else {
            self.give_back(spec, u);
            return Err(SvdFailure);
        };
        let out = {
            svd::svd(
                a,
                ColMut::from_slice_mut(&mut spec.s[..k]).as_diagonal_mut(),
                Some(MatMut::from_column_major_slice_with_stride_mut(
                    &mut u, m, k, self.max_m,
                )),
                Some(MatMut::from_column_major_slice_with_stride_mut(
                    &mut spec.v,
                    n,
                    k,
                    self.n,
                )),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
        };
        drop(mem);
        if out.is_err() {
            self.give_back(spec, u);
            return Err(SvdFailure);
        }
        self.m = m;
        self.cols = n;
        let _ = self.spec_cell.set(spec);
        let _ = self.u_cell.set(u);
        Ok(())
    }

    /// How many SVDs of R fell back from the Jacobi sweeps to faer's SVD
    /// (and decompositions from the fast path to faer's SVD of A).
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks.get()
    }

    /// Number of singular triplets k = min(m, n) of the last decomposition.
    pub fn k(&self) -> usize {
        self.m.min(self.cols)
    }

    /// σ, V and W, formed now if the last decomposition left them implicit.
    fn spectral(&self) -> &Spectral {
        self.spec_cell.get_or_init(|| {
            let mut spec = self.spec_spare.take();
            if let Some(qr) = &self.qr {
                let mut s = core::mem::take(&mut spec.s);
                let mut v = core::mem::take(&mut spec.v);
                spec.w = self.svd_of_r(qr, &mut s, &mut v, self.n);
                (spec.s, spec.v) = (s, v);
            }
            spec
        })
    }

    /// Singular values, non-increasing (k).
    pub fn singular_values(&self) -> &[f64] {
        let s = &self.spectral().s;
        &s[..self.k().min(s.len())]
    }

    /// The U buffer, formed now if the last decomposition left it implicit.
    fn u_buf(&self) -> &[f64] {
        self.u_cell.get_or_init(|| {
            let mut buf = self.u_spare.take();
            if let Some(qr) = &self.qr {
                let w = self.spectral().w;
                qr.left(&w).form(&self.work, self.ldw, &mut buf, self.max_m);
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
        MatRef::from_column_major_slice_with_stride(&self.spectral().v, self.cols, self.k(), self.n)
    }

    /// Column i of V (n entries).
    fn v_col(&self, i: usize) -> &[f64] {
        self.spectral()
            .v
            .get(i * self.n..i * self.n + self.cols)
            .unwrap_or(&[])
    }

    /// The rank under `rcond · σ_max` when the QR alone proves it (tall
    /// fast path only), with what solving in that rank needs.
    fn certificate(&self, rcond: f64) -> Option<(&Qr, Certificate)> {
        let qr = self.qr.as_ref()?;
        Some((qr, qr.certify(&self.work, self.ldw, rcond)?))
    }

    /// The rank under `rcond · σ_max` if the QR proves it without an SVD
    /// (`solve`, `rank` and `null_projector_into` then need none).
    pub fn certified_rank(&self, rcond: f64) -> Option<usize> {
        self.certificate(rcond).map(|(_, c)| c.rank())
    }

    /// Numerical rank: singular values above `rcond · σ_max` (from the
    /// QR's certificate when it holds).
    pub fn rank(&self, rcond: f64) -> usize {
        self.certified_rank(rcond)
            .unwrap_or_else(|| self.svd_rank(rcond))
    }

    /// Singular values above `rcond · σ_max`, counted.
    fn svd_rank(&self, rcond: f64) -> usize {
        let s = self.singular_values();
        match s.first() {
            Some(&s0) if s0 > 0.0 => s.iter().take_while(|&&x| x > rcond * s0).count(),
            _ => 0,
        }
    }

    /// x = A⁺ b without forming A⁺ (A⁺ truncated at `rcond · σ_max`): from
    /// the QR when it certifies the rank, else V Σ⁺ Uᵀ b. `b` has m entries,
    /// `x` has n. Returns the rank used (0, x untouched, when `b` or `x` is
    /// shorter than that).
    pub fn solve(&self, rcond: f64, b: &[f64], x: &mut [f64]) -> usize {
        if let Some((qr, cert)) = self.certificate(rcond) {
            let (Some(b), Some(x)) = (b.get(..self.m), x.get_mut(..self.cols)) else {
                return 0;
            };
            let mut z = self.scratch.take();
            let ok = qr.apply_qt(&self.work, self.ldw, b, &mut z);
            if ok {
                cert.solve(qr, &z, x);
            }
            self.scratch.set(z);
            return if ok { cert.rank() } else { 0 };
        }
        self.solve_by_svd(rcond, b, x)
    }

    /// x = A⁺ b as V Σ⁺ Uᵀ b, from the SVD even where the QR would certify
    /// the rank (what `solve` did before the certificate; for comparisons).
    pub fn solve_by_svd(&self, rcond: f64, b: &[f64], x: &mut [f64]) -> usize {
        let (Some(b), Some(x)) = (b.get(..self.m), x.get_mut(..self.cols)) else {
            return 0;
        };
        let spec = self.spectral();
        let r = self.svd_rank(rcond);
        x.fill(0.0);
        let (m, ld) = (self.m, self.max_m);
        let mut c = [0.0; MAX_Q];
        match &self.qr {
            // c = Uᵀ b as Wᵀ Qᵀ b when U is not formed.
            Some(qr) if self.u_cell.get().is_none() && r <= MAX_Q => {
                let mut z = self.scratch.take();
                let ok = qr.apply_qt(&self.work, self.ldw, b, &mut z);
                for (ci, wi) in c.iter_mut().zip(&spec.w).take(r) {
                    *ci = small_svd::dot(&wi[..self.cols], &z[..self.cols]);
                }
                self.scratch.set(z);
                if !ok {
                    return 0;
                }
            }
            _ => {
                let u = self.u_buf();
                for (i, &s) in spec.s[..r].iter().enumerate() {
                    let ci = small_svd::dot(u.get(i * ld..i * ld + m).unwrap_or(&[]), b);
                    if i < MAX_Q {
                        c[i] = ci;
                    } else {
                        // Only faer's path (k > 7) gets here.
                        small_svd::axpy(ci / s, self.v_col(i), x);
                    }
                }
            }
        }
        for (i, (&ci, &s)) in c.iter().zip(&spec.s[..r]).enumerate() {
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
        let r = self.svd_rank(rcond);
        let (u, ld) = (self.u_buf(), self.max_m);
        for col in 0..m {
            for row in 0..n {
                out[(row, col)] = 0.0;
            }
        }
        for (i, &s) in self.spectral().s[..r].iter().enumerate() {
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

    /// Writes the null-space projector I − A⁺A (n × n): N Nᵀ over the null
    /// vectors the QR certifies, else I − V_r V_rᵀ. Returns the rank (0,
    /// `out` untouched, when `out` is smaller than n × n).
    pub fn null_projector_into(&self, rcond: f64, mut out: MatMut<'_, f64>) -> usize {
        let n = self.cols;
        if out.nrows() < n || out.ncols() < n {
            return 0;
        }
        if let Some((qr, cert)) = self.certificate(rcond) {
            let mut basis = [[0.0; MAX_Q]; MAX_Q];
            let r = cert.rank();
            for (j, b) in basis.iter_mut().enumerate().take(n).skip(r) {
                *b = cert.null_vector(qr, j);
            }
            for a in 0..n {
                for b in 0..n {
                    out[(a, b)] = basis[r..n].iter().map(|x| x[a] * x[b]).sum();
                }
            }
            return r;
        }
        let r = self.svd_rank(rcond);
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
    /// U and V orthonormal, A = U Σ Vᵀ, same rank, and A⁺, A⁺ b (certified
    /// or not) and I − A⁺A to 1e-10 relative (unless a σ_i / σ_max lies in
    /// [1e-9, 1e-4], around rcond). `no_jacobi`: the SVD of R by faer's
    /// fallback instead of the Jacobi sweeps.
    fn agrees_with_faer(a: MatRef<'_, f64>) -> Result<Agreement, String> {
        compare_with_faer(a, false)
    }

    fn compare_with_faer(a: MatRef<'_, f64>, no_jacobi: bool) -> Result<Agreement, String> {
        let (m, n) = a.shape();
        let mut fast = Svd::new(100, 7);
        fast.no_jacobi = no_jacobi;
        let mut reference = Svd::new(100, 7);
        fast.decompose(a)
            .map_err(|_| format!("fast path failed on {m}×{n}"))?;
        reference
            .decompose_reference(a)
            .map_err(|_| format!("faer failed on {m}×{n}"))?;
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
        let (mut nf, mut nr) = (Mat::zeros(n, n), Mat::zeros(n, n));
        fast.null_projector_into(DEFAULT_RCOND, nf.as_mut());
        reference.null_projector_into(DEFAULT_RCOND, nr.as_mut());
        let dn = max_abs((&nf - &nr).as_ref());
        if dn > 1e-10 {
            return Err(format!("{m}×{n}: I − A⁺A differs by {dn:e}"));
        }
        match (no_jacobi, fast.fallbacks()) {
            (false, 0) => Ok(Agreement::Full),
            (false, f) => Err(format!("{m}×{n} fell back to faer {f} times")),
            (true, 0) => Err(format!("{m}×{n}: the faer fallback did not run")),
            (true, _) => Ok(Agreement::Full),
        }
    }

    #[test]
    fn fast_path_agrees_with_faer_on_every_shape_up_to_100_by_7() {
        let (mut full, mut total) = (0, 0);
        // Matrices whose J⁺e came from the QR alone: full rank, and rank
        // deficient (the complete orthogonal decomposition).
        let (mut certified_full, mut certified_cod) = (0, 0);
        let mut svd = Svd::new(100, 7);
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
                    svd.decompose(a.as_ref()).expect("decomposes");
                    match svd.certified_rank(DEFAULT_RCOND) {
                        Some(r) if r == n => certified_full += 1,
                        Some(_) => certified_cod += 1,
                        None => {}
                    }
                }
            }
        }
        assert!(
            full * 10 > total * 9,
            "A⁺ compared on only {full} of {total} matrices"
        );
        assert!(
            certified_full > total / 2 && certified_cod > total / 10,
            "the certificate decided only {certified_full} full-rank and \
             {certified_cod} rank-deficient cases of {total}"
        );
    }

    #[test]
    fn faer_fallback_for_the_svd_of_r_agrees_with_faer() {
        for (m, n) in [(8, 6), (96, 6), (8, 7), (96, 7), (7, 7), (3, 6), (1, 1)] {
            for kind in 0..4u8 {
                let a = structured(m, n, kind, (m * 7 + n) as u64 + kind as u64);
                if let Err(e) = compare_with_faer(a.as_ref(), true) {
                    panic!("kind {kind}: {e}");
                }
            }
        }
    }

    /// An m × n matrix with orthonormal columns (m ≥ n).
    fn orthonormal(m: usize, n: usize, seed: u64) -> Mat<f64> {
        let mut svd = Svd::new(m, n);
        svd.decompose_reference(sample(m, n, seed).as_ref())
            .expect("random matrix decomposes");
        svd.u().to_owned()
    }

    #[test]
    fn singular_values_near_the_threshold_give_faers_truncated_pseudo_inverse() {
        // σ = 1, …, 1e-3 geometric, and the last σ_n = f · rcond · σ_max:
        // cut for f < 1, kept for f > 1. Near f = 1 the bounds cannot
        // decide and the SVD does; far from it the certificate does.
        let mut certified = 0;
        for (m, n) in [(8, 6), (96, 6), (8, 7), (96, 7), (7, 7), (6, 6)] {
            for (i, f) in [0.3, 0.7, 0.95, 1.05, 1.5, 3.0, 30.0, 1e3]
                .into_iter()
                .enumerate()
            {
                let seed = (m * 17 + n + i) as u64;
                let (u, v) = (orthonormal(m, n, seed), orthonormal(n, n, seed + 99));
                let sigma = Mat::<f64>::from_fn(n, n, |r, c| match (r == c, r + 1 == n) {
                    (false, _) => 0.0,
                    (true, true) => f * DEFAULT_RCOND,
                    (true, false) => 1e-3f64.powf(r as f64 / (n - 2) as f64),
                });
                let a = &u * &sigma * v.transpose();
                let (mut fast, mut reference) = (Svd::new(m, n), Svd::new(m, n));
                fast.decompose(a.as_ref()).expect("decomposes");
                reference.decompose_reference(a.as_ref()).expect("faer");
                let want = if f < 1.0 { n - 1 } else { n };
                let b: Vec<f64> = (0..m).map(|k| (k as f64 * 0.3).cos()).collect();
                let (mut xf, mut xr) = (vec![0.0; n], vec![0.0; n]);
                let rf = fast.solve(DEFAULT_RCOND, &b, &mut xf);
                let rr = reference.solve(DEFAULT_RCOND, &b, &mut xr);
                assert_eq!((rf, rr), (want, want), "{m}×{n}, f = {f}: ranks");
                certified += usize::from(fast.certified_rank(DEFAULT_RCOND).is_some());
                let (mut pf, mut pr) = (Mat::zeros(n, m), Mat::zeros(n, m));
                fast.pinv_into(DEFAULT_RCOND, pf.as_mut());
                reference.pinv_into(DEFAULT_RCOND, pr.as_mut());
                let scale = max_abs(pr.as_ref());
                let dp = max_abs((&pf - &pr).as_ref()) / scale;
                // A⁺b relative to the bound max|A⁺| ‖b‖₁ of |A⁺b| (at
                // κ ≈ 1e6 the two engines differ by ε κ ≈ 1e-10 of ‖x‖).
                let xs = scale * b.iter().map(|x| x.abs()).sum::<f64>();
                let dx = xf
                    .iter()
                    .zip(&xr)
                    .fold(0.0_f64, |a, (p, q)| a.max((p - q).abs()))
                    / xs;
                // Both engines are accurate to about ε κ (κ = σ_max / σ_r of
                // the kept σ): 1e-10 unless σ_n ≈ 1e-6 σ_max is kept.
                let kappa = 1.0 / if f < 1.0 { 1e-3 } else { f * DEFAULT_RCOND };
                let tol = (4.0 * f64::EPSILON * kappa).max(1e-10);
                assert!(
                    dp < tol && dx < tol,
                    "{m}×{n}, f = {f}: A⁺ differs by {dp:e}, A⁺b by {dx:e} relative (tol {tol:e})"
                );
            }
        }
        assert!(certified > 0, "the far cases must be certified");
    }

    #[test]
    fn rank_six_jacobians_of_seven_joints_are_solved_without_an_svd() {
        // J = L cVe eJe has rank 6 when eJe is 6 × 7: here X (m × 6) Y (6 × 7).
        for m in [7, 8, 14, 24, 50, 96, 100] {
            let a = &sample(m, 6, m as u64) * &sample(6, 7, 3 * m as u64);
            let mut svd = Svd::new(m, 7);
            svd.decompose(a.as_ref()).expect("decomposes");
            assert_eq!(
                svd.certified_rank(DEFAULT_RCOND),
                Some(6),
                "{m}×7 of rank 6: the QR proves the rank"
            );
            assert!(
                matches!(agrees_with_faer(a.as_ref()), Ok(Agreement::Full)),
                "{m}×7: {:?}",
                agrees_with_faer(a.as_ref()).err()
            );
        }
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
