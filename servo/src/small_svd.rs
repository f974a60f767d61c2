//! Allocation-free thin SVD of a tall matrix with at most seven columns, the
//! fast path of `linalg::Svd` (faer's SVD stays the reference and fallback).
//!
//! B (p × q, p ≥ q, q ≤ 7) is reduced to a q × q problem by one Householder
//! QR with column pivoting, B P = Q R (Golub & Van Loan, Matrix Computations,
//! Alg. 5.4.1; `qr_tall`). Then either:
//!
//! - `Qr::certify`: bounds from R alone prove the numerical rank r under the
//!   threshold rcond·σ_max (σ_max ≤ ‖R‖_F, σ_r ≥ 1/‖R11⁻¹‖_F,
//!   σ_{r+1} ≤ ‖R22‖_F; Golub & Van Loan §5.4.1–5.5), and B⁺y follows from a
//!   triangular solve, P R⁻¹ Qᵀ y at full rank or, at r < q, the complete
//!   orthogonal decomposition [R11 R12] = [T 0] Z (LAPACK dtzrzf) with R22
//!   dropped — no SVD at all; or
//! - `Qr::svd`: Rᵀ is diagonalized by one-sided Jacobi rotations (Hestenes
//!   1958; on Rᵀ after a pivoted QR, as Drmač & Veselić 2008 recommend, it
//!   converges in a few sweeps): Rᵀ W = U' Σ, hence B = (Q W) Σ (P U')ᵀ.
//!
//! All q × q work is on fixed-size arrays, so the compiler unrolls it; the
//! only p-sized work is the QR and, when asked for, forming L = Q W
//! (`LeftFactor::form`) or applying Qᵀ to a vector (`Qr::apply_qt`).
//!
//! Never panics for any input: shapes are checked first, non-finite input and
//! (never seen) non-convergence are returned as errors. Inputs far from unit
//! magnitude are scaled by a power of two first (exact), so squares neither
//! overflow nor underflow.

/// Largest number of columns (the joints of a 7-DOF arm).
pub const MAX_Q: usize = 7;

/// Sweeps of Jacobi rotations before giving up (2–6 are typical).
const MAX_SWEEPS: usize = 40;

/// Every pair of 6 columns once, in 5 rounds of 3 disjoint pairs (the
/// circle method); for q < 6 the pairs with a column ≥ q are skipped.
const PAIRS: [(usize, usize); 15] = [
    (0, 1),
    (2, 5),
    (3, 4),
    (0, 2),
    (1, 3),
    (4, 5),
    (0, 3),
    (2, 4),
    (1, 5),
    (0, 4),
    (3, 5),
    (1, 2),
    (0, 5),
    (1, 4),
    (2, 3),
];

/// Every pair of 7 columns once, in 7 rounds of 3 disjoint pairs (the
/// circle method on 7 columns and an idle eighth): the order for q = 7.
const PAIRS7: [(usize, usize); 21] = [
    (1, 6),
    (2, 5),
    (3, 4),
    (0, 2),
    (3, 6),
    (4, 5),
    (1, 3),
    (0, 4),
    (5, 6),
    (2, 4),
    (1, 5),
    (0, 6),
    (3, 5),
    (2, 6),
    (0, 1),
    (4, 6),
    (0, 3),
    (1, 2),
    (0, 5),
    (1, 4),
    (2, 3),
];

/// Why the fast SVD produced nothing (outputs are then unspecified).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SmallSvdError {
    /// Buffer lengths or strides do not fit p × q, or q ∉ 1..=7, or p < q.
    Shape,
    /// A non-finite entry in B (or produced by overflow).
    NonFinite,
    /// The Jacobi sweeps did not converge.
    NoConvergence,
    /// Finite input whose singular values overflowed.
    Overflow,
}

/// Column `j` (rows 0..p) of a column-major buffer with stride `ld`.
#[inline(always)]
fn col(a: &[f64], ld: usize, p: usize, j: usize) -> &[f64] {
    &a[j * ld..j * ld + p]
}

#[inline(always)]
fn col_mut(a: &mut [f64], ld: usize, p: usize, j: usize) -> &mut [f64] {
    &mut a[j * ld..j * ld + p]
}

/// aᵀ b over the shorter of the two.
#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Eight partial sums: four independent SSE2 chains hide the add
    // latency (the QR's inner loops are bound by it with fewer).
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [0.0; 8];
    let (ca, ra) = a.split_at(len - len % 8);
    let (cb, rb) = b.split_at(len - len % 8);
    for (x, y) in ca.chunks_exact(8).zip(cb.chunks_exact(8)) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// y ← y + α x.
#[inline(always)]
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// aᵀ b of fixed length, as two interleaved sums (half the latency).
#[inline(always)]
fn dot_q<const Q: usize>(a: &[f64; Q], b: &[f64; Q]) -> f64 {
    let mut s = [0.0; 2];
    for k in 0..Q {
        s[k % 2] += a[k] * b[k];
    }
    s[0] + s[1]
}

/// The left factor L = Q [W; 0] (Q from the QR factors left in `b`, W the
/// accumulated rotations), formed only when asked for: Lᵀ y = Wᵀ (Qᵀ y)
/// needs only `Qr::apply_qt` (4pq flops instead of 4pq²).
#[derive(Debug, Clone, Copy)]
pub struct LeftFactor {
    p: usize,
    q: usize,
    tau: [f64; MAX_Q],
    /// Columns of W, in the order of σ.
    w: [[f64; MAX_Q]; MAX_Q],
}

impl LeftFactor {
    /// The factor of no decomposition (p = q = 0).
    pub const fn empty() -> Self {
        Self {
            p: 0,
            q: 0,
            tau: [0.0; MAX_Q],
            w: [[0.0; MAX_Q]; MAX_Q],
        }
    }

    /// Rows p and columns q of L.
    pub fn shape(&self) -> (usize, usize) {
        (self.p, self.q)
    }

    /// Writes L (p × q, column stride `ldl`) into `left`. `qr` and `ldb`
    /// are the `b` and `ldb` that `qr_tall` overwrote. False (nothing
    /// written) when a buffer is too small.
    pub fn form(&self, qr: &[f64], ldb: usize, left: &mut [f64], ldl: usize) -> bool {
        let (p, q) = (self.p, self.q);
        if q == 0 || !fits(qr.len(), ldb, p, q) || !fits(left.len(), ldl, p, q) {
            return false;
        }
        for (t, wt) in self.w.iter().enumerate().take(q) {
            let lc = col_mut(left, ldl, p, t);
            lc[..q].copy_from_slice(&wt[..q]);
            lc[q..].fill(0.0);
        }
        // L = H_0 ⋯ H_{q−1} [W; 0], the last reflector first.
        for k in (0..q).rev() {
            let t_k = self.tau[k];
            if t_k == 0.0 {
                continue;
            }
            let v = &qr[k * ldb + k + 1..k * ldb + p];
            for t in 0..q {
                let lc = &mut left[t * ldl + k..t * ldl + p];
                let (head, tail) = lc.split_at_mut(1);
                let tw = t_k * (head[0] + dot(v, tail));
                head[0] -= tw;
                axpy(-tw, v, tail);
            }
        }
        true
    }
}

/// A p × q column-major buffer of length `len` with stride `ld` fits.
fn fits(len: usize, ld: usize, p: usize, q: usize) -> bool {
    q >= 1
        && ld >= p
        && (q - 1)
            .checked_mul(ld)
            .and_then(|x| x.checked_add(p))
            .is_some_and(|x| x <= len)
}

/// Largest |b_ij| of the p × q matrix, and whether every entry is finite
/// (x · 0 is NaN exactly for infinite or NaN x). Four lanes: vectorizes.
fn max_abs(b: &[f64], ldb: usize, p: usize, q: usize) -> (f64, bool) {
    let mut lanes = [0.0_f64; 4];
    let mut probe = [0.0_f64; 8];
    for j in 0..q {
        let c = col(b, ldb, p, j);
        let (body, rest) = c.split_at(p - p % 8);
        for ch in body.chunks_exact(8) {
            for k in 0..8 {
                let a = ch[k].abs();
                lanes[k % 4] = if a > lanes[k % 4] { a } else { lanes[k % 4] };
                probe[k] += ch[k] * 0.0;
            }
        }
        for &x in rest {
            let a = x.abs();
            lanes[0] = if a > lanes[0] { a } else { lanes[0] };
            probe[0] += x * 0.0;
        }
    }
    let amax = lanes
        .iter()
        .fold(0.0_f64, |m, &x| if x > m { x } else { m });
    let finite = probe.iter().sum::<f64>() == 0.0;
    (amax, finite)
}

/// How far a certified singular value must clear the threshold rcond·σ_max
/// (the bounds are exact in exact arithmetic; the factor absorbs rounding
/// in them and in the reference SVD's own σ).
const CERT_MARGIN: f64 = 2.0;

/// Largest ‖R22‖_F / σ_r at which dropping R22 (the complete orthogonal
/// decomposition) stands for truncating the SVD at rank r < q: the two
/// rank-r matrices differ by at most 2‖R22‖, so their pseudo-inverses by at
/// most 2√2 ‖R22‖ / σ_r relative (Wedin 1973): here below 3e-11.
const COD_TOL: f64 = 1e-11;

/// The pivoted Householder QR of a tall B (p × q, p ≥ q ≤ 7), whose factors
/// `qr_tall` left in B's buffer: s B P = Q R with s a power of two (1 unless
/// |B| is far from unit size).
#[derive(Debug, Clone, Copy)]
pub struct Qr {
    p: usize,
    q: usize,
    tau: [f64; MAX_Q],
    /// Column k of B P is column perm[k] of B.
    perm: [usize; MAX_Q],
    /// 1 / s: σ(B) = unscale · σ(R).
    unscale: f64,
    /// B = 0 (no reflector, R = 0).
    zero: bool,
}

/// Householder QR with column pivoting of the p × q matrix B, stored
/// column-major in `b` with column stride `ldb` and overwritten by the
/// factors (R on and above the diagonal, the reflectors below it).
pub fn qr_tall(b: &mut [f64], ldb: usize, p: usize, q: usize) -> Result<Qr, SmallSvdError> {
    if q == 0 || q > MAX_Q || p < q || !fits(b.len(), ldb, p, q) {
        return Err(SmallSvdError::Shape);
    }
    // Scale by a power of two when |B| is far from 1, so that no square
    // below over- or underflows.
    let (amax, finite) = max_abs(b, ldb, p, q);
    if !finite {
        return Err(SmallSvdError::NonFinite);
    }
    let mut qr = Qr {
        p,
        q,
        tau: [0.0; MAX_Q],
        perm: core::array::from_fn(|i| i),
        unscale: 1.0,
        zero: amax == 0.0,
    };
    if qr.zero {
        return Ok(qr);
    }
    if !(2f64.powi(-300)..=2f64.powi(300)).contains(&amax) {
        let e = amax.log2().floor() as i32;
        let scale = 2f64.powi(-e);
        qr.unscale = 2f64.powi(e);
        for j in 0..q {
            for x in col_mut(b, ldb, p, j) {
                *x *= scale;
            }
        }
    }
    (qr.tau, qr.perm) = householder_qr(b, ldb, p, q);
    // σ_max ≤ ‖R‖_F: finite here means every σ is.
    let fro2: f64 = (0..q)
        .map(|j| dot(&b[j * ldb..j * ldb + j + 1], &b[j * ldb..j * ldb + j + 1]))
        .sum();
    if !(fro2.sqrt() * qr.unscale).is_finite() {
        return Err(SmallSvdError::Overflow);
    }
    Ok(qr)
}

impl Qr {
    /// Rows p and columns q of B.
    pub fn shape(&self) -> (usize, usize) {
        (self.p, self.q)
    }

    /// The scaled R (q × q, upper triangular) as rows: `r[i][j]`.
    pub fn r_rows(&self, qr: &[f64], ldb: usize) -> [[f64; MAX_Q]; MAX_Q] {
        let mut r = [[0.0; MAX_Q]; MAX_Q];
        if self.zero || !fits(qr.len(), ldb, self.p, self.q) {
            return r;
        }
        for (i, row) in r.iter_mut().enumerate().take(self.q) {
            for (j, x) in row.iter_mut().enumerate().take(self.q).skip(i) {
                *x = qr[j * ldb + i];
            }
        }
        r
    }

    /// L = Q W for the rotations W of an SVD of R.
    pub fn left(&self, w: &[[f64; MAX_Q]; MAX_Q]) -> LeftFactor {
        LeftFactor {
            p: self.p,
            q: self.q,
            tau: self.tau,
            w: *w,
        }
    }

    /// z[..p] = Qᵀ y. False (nothing written) when a buffer is too small.
    pub fn apply_qt(&self, qr: &[f64], ldb: usize, y: &[f64], z: &mut [f64]) -> bool {
        let (p, q) = (self.p, self.q);
        if !fits(qr.len(), ldb, p, q) || y.len() < p || z.len() < p {
            return false;
        }
        let z = &mut z[..p];
        z.copy_from_slice(&y[..p]);
        // Qᵀ = H_{q−1} ⋯ H_0: the first reflector first.
        for k in 0..q {
            let t_k = self.tau[k];
            if t_k == 0.0 {
                continue;
            }
            let v = &qr[k * ldb + k + 1..k * ldb + p];
            let (head, tail) = z[k..].split_at_mut(1);
            let tw = t_k * (head[0] + dot(v, tail));
            head[0] -= tw;
            axpy(-tw, v, tail);
        }
        true
    }

    /// SVD of B from the QR: one-sided Jacobi on Rᵀ. Writes σ (non-
    /// increasing) into `sigma[..q]` and the right factor P U' (q × q,
    /// column stride `ldr`) into `right`; returns W (columns, in the order
    /// of σ), with which `left` gives L.
    pub fn svd(
        &self,
        qr: &[f64],
        ldb: usize,
        sigma: &mut [f64],
        right: &mut [f64],
        ldr: usize,
    ) -> Result<[[f64; MAX_Q]; MAX_Q], SmallSvdError> {
        let q = self.q;
        if !fits(qr.len(), ldb, self.p, q) || !fits(right.len(), ldr, q, q) || sigma.len() < q {
            return Err(SmallSvdError::Shape);
        }
        // Column c of Rᵀ is row c of R.
        let rt = self.r_rows(qr, ldb);
        let mut w = [[0.0; MAX_Q]; MAX_Q];
        let mut u = [[0.0; MAX_Q]; MAX_Q];
        let mut s = [0.0; MAX_Q];
        if self.zero {
            // B = 0: σ = 0, L = first q columns of I_p (no reflector), R = I_q.
            for t in 0..q {
                w[t][t] = 1.0;
                u[t][t] = 1.0;
            }
        } else {
            let ok = match q {
                1 => jacobi::<1>(&rt, &mut w, &mut u, &mut s),
                2 => jacobi::<2>(&rt, &mut w, &mut u, &mut s),
                3 => jacobi::<3>(&rt, &mut w, &mut u, &mut s),
                4 => jacobi::<4>(&rt, &mut w, &mut u, &mut s),
                5 => jacobi::<5>(&rt, &mut w, &mut u, &mut s),
                6 => jacobi::<6>(&rt, &mut w, &mut u, &mut s),
                _ => jacobi::<7>(&rt, &mut w, &mut u, &mut s),
            };
            if !ok {
                return Err(SmallSvdError::NoConvergence);
            }
        }
        Ok(self.install(&s, &w, &u, sigma, right, ldr))
    }

    /// The SVD of B from an SVD R = W Σ Yᵀ of the scaled R computed
    /// elsewhere (`w`, `y`: columns, in the order of σ): writes σ(B) and
    /// P Y as `svd` does, and returns W.
    pub fn install(
        &self,
        s: &[f64; MAX_Q],
        w: &[[f64; MAX_Q]; MAX_Q],
        y: &[[f64; MAX_Q]; MAX_Q],
        sigma: &mut [f64],
        right: &mut [f64],
        ldr: usize,
    ) -> [[f64; MAX_Q]; MAX_Q] {
        let q = self.q;
        if !fits(right.len(), ldr, q, q) || sigma.len() < q {
            return *w;
        }
        for t in 0..q {
            sigma[t] = s[t] * self.unscale;
            let rc = col_mut(right, ldr, q, t);
            for r in 0..q {
                rc[self.perm[r]] = y[t][r];
            }
        }
        *w
    }

    /// The numerical rank r of B under the threshold rcond·σ_max when R
    /// alone proves it (σ_r > 2 rcond ‖R‖_F ≥ rcond σ_max and σ_{r+1} below
    /// half the threshold), with what B⁺y in that rank needs; `None` when
    /// the bounds cannot decide (a σ near the threshold, or an R22 too
    /// large to drop): then the SVD must.
    pub fn certify(&self, qr: &[f64], ldb: usize, rcond: f64) -> Option<Certificate> {
        let q = self.q;
        if self.zero || !fits(qr.len(), ldb, self.p, q) {
            return None;
        }
        let r = self.r_rows(qr, ldb);
        // tail2[k] = ‖R[k.., k..]‖_F² (σ_{k+1} ≤ its root; tail2[0] ≥ σ_max²).
        let mut tail2 = [0.0; MAX_Q + 1];
        for i in (0..q).rev() {
            tail2[i] = tail2[i + 1] + dot(&r[i][i..q], &r[i][i..q]);
        }
        let ub_max = tail2[0].sqrt();
        // σ_max ≥ the largest column norm |r_00| (pivoted) and ≥ ‖R‖_F / √q.
        let lb_max = r[0][0].abs().max(ub_max / (q as f64).sqrt());
        // lead2[k] = ‖R[..k, ..k]⁻¹‖_F² (σ_k ≥ 1/its root), column by
        // column of R⁻¹; a zero pivot gives inf or NaN, which fails below.
        let mut lead2 = [0.0; MAX_Q + 1];
        let mut inv = [0.0; MAX_Q];
        for j in 0..q {
            inv[j] = 1.0 / r[j][j];
            for i in (0..j).rev() {
                // Exclusive range: RangeInclusive costs a branch per step.
                let s = dot(&r[i][i + 1..j + 1], &inv[i + 1..j + 1]);
                inv[i] = -s / r[i][i];
            }
            lead2[j + 1] = lead2[j] + dot(&inv[..=j], &inv[..=j]);
        }
        for rank in (1..=q).rev() {
            let lb = 1.0 / lead2[rank].sqrt();
            // σ_rank may fall under the threshold (or lb is NaN): try a
            // lower rank.
            let kept = lb > CERT_MARGIN * rcond * ub_max;
            if !kept {
                continue;
            }
            // σ_rank is kept, so the rank is `rank` or none the QR proves.
            let tail = tail2[rank].sqrt();
            let cut = rank == q || CERT_MARGIN * tail < rcond * lb_max;
            return (cut && tail <= COD_TOL * lb).then(|| Certificate::new(&r, q, rank));
        }
        None
    }
}

/// A rank r proved by `Qr::certify`, and [R11 R12] = [T 0] Z with Z =
/// H_0 ⋯ H_{r−1} (identity when r = q; reflector k acts on coordinates k and
/// r..q).
#[derive(Debug, Clone, Copy)]
pub struct Certificate {
    rank: usize,
    q: usize,
    /// T (r × r, upper triangular) as rows.
    t: [[f64; MAX_Q]; MAX_Q],
    /// Reflector k's vector on coordinates r..q (implicit 1 at k).
    zv: [[f64; MAX_Q]; MAX_Q],
    ztau: [f64; MAX_Q],
}

impl Certificate {
    /// RZ factorization of the leading `rank` rows of R (LAPACK dtzrzf):
    /// reflector k, from the last row up, zeroes row k's entries r..q.
    fn new(r: &[[f64; MAX_Q]; MAX_Q], q: usize, rank: usize) -> Self {
        let mut c = Self {
            rank,
            q,
            t: *r,
            zv: [[0.0; MAX_Q]; MAX_Q],
            ztau: [0.0; MAX_Q],
        };
        for k in (0..rank).rev() {
            let alpha = c.t[k][k];
            let xnorm2 = dot(&c.t[k][rank..q], &c.t[k][rank..q]);
            if xnorm2 == 0.0 {
                continue;
            }
            let beta = -alpha.signum() * (alpha * alpha + xnorm2).sqrt();
            let tau = (beta - alpha) / beta;
            let inv = 1.0 / (alpha - beta);
            for j in rank..q {
                c.zv[k][j] = c.t[k][j] * inv;
                c.t[k][j] = 0.0;
            }
            c.t[k][k] = beta;
            c.ztau[k] = tau;
            // Rows above: row ← row H_k.
            for i in 0..k {
                let s = c.t[i][k] + dot(&c.zv[k][rank..q], &c.t[i][rank..q]);
                let ts = tau * s;
                c.t[i][k] -= ts;
                for j in rank..q {
                    c.t[i][j] -= ts * c.zv[k][j];
                }
            }
        }
        c
    }

    /// The certified rank.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// y ← H_{r−1} ⋯ H_0 y = Zᵀ y.
    fn apply_zt(&self, y: &mut [f64; MAX_Q]) {
        let (r, q) = (self.rank, self.q);
        for k in 0..r {
            let tau = self.ztau[k];
            if tau == 0.0 {
                continue;
            }
            let ts = tau * (y[k] + dot(&self.zv[k][r..q], &y[r..q]));
            y[k] -= ts;
            axpy(-ts, &self.zv[k][r..q], &mut y[r..q]);
        }
    }

    /// x = B⁺ y in the certified rank from c = (Qᵀ y)[..q]: P Zᵀ [T⁻¹ c; 0]
    /// (the minimum-norm solution; P R⁻¹ c at full rank). `x` has q entries.
    pub fn solve(&self, qr: &Qr, c: &[f64], x: &mut [f64]) {
        let (r, q) = (self.rank, self.q);
        if c.len() < r || x.len() < q || qr.q != q {
            return;
        }
        let mut y = [0.0; MAX_Q];
        for i in (0..r).rev() {
            let s = c[i] - dot(&self.t[i][i + 1..r], &y[i + 1..r]);
            y[i] = s / self.t[i][i];
        }
        self.apply_zt(&mut y);
        // B⁺ = s (sB)⁺, s = 1 / unscale.
        let s = 1.0 / qr.unscale;
        for j in 0..q {
            x[qr.perm[j]] = y[j] * s;
        }
    }

    /// Null-space basis vector j − r (j in r..q) of the rank-r matrix, in
    /// B's column order: P Zᵀ e_j.
    pub fn null_vector(&self, qr: &Qr, j: usize) -> [f64; MAX_Q] {
        let mut y = [0.0; MAX_Q];
        let mut x = [0.0; MAX_Q];
        if j < self.rank || j >= self.q || qr.q != self.q {
            return x;
        }
        y[j] = 1.0;
        self.apply_zt(&mut y);
        for k in 0..self.q {
            x[qr.perm[k]] = y[k];
        }
        x
    }
}

/// Thin SVD B = L Σ Rᵀ of the p × q matrix B, stored column-major in `b`
/// with column stride `ldb` (overwritten by the QR factors, which the
/// returned `LeftFactor` reads to form L): `qr_tall` then `Qr::svd`.
///
/// On success `sigma[..q]` holds σ non-increasing and `right` the q × q
/// factor R (column stride `ldr`); L and R have orthonormal columns
/// (completed to a basis where σ = 0).
pub fn svd_tall(
    b: &mut [f64],
    ldb: usize,
    p: usize,
    q: usize,
    sigma: &mut [f64],
    right: &mut [f64],
    ldr: usize,
) -> Result<LeftFactor, SmallSvdError> {
    if !fits(right.len(), ldr, q, q) || sigma.len() < q {
        return Err(SmallSvdError::Shape);
    }
    let qr = qr_tall(b, ldb, p, q)?;
    let w = qr.svd(b, ldb, sigma, right, ldr)?;
    Ok(qr.left(&w))
}

/// Householder QR with column pivoting in place (LAPACK dgeqp2/dlaqp2):
/// R on and above the diagonal, the reflectors' vectors below it (implicit
/// leading 1), H_k = I − τ_k v_k v_kᵀ. Returns τ and the permutation
/// (column k of B P is column perm[k] of B).
fn householder_qr(b: &mut [f64], ldb: usize, p: usize, q: usize) -> ([f64; MAX_Q], [usize; MAX_Q]) {
    let tol3z = f64::EPSILON.sqrt();
    let mut tau = [0.0; MAX_Q];
    let mut perm: [usize; MAX_Q] = core::array::from_fn(|i| i);
    let mut nrm = [0.0; MAX_Q];
    let mut nrm0 = [0.0; MAX_Q];
    for j in 0..q {
        let c = col(b, ldb, p, j);
        nrm[j] = dot(c, c).sqrt();
        nrm0[j] = nrm[j];
    }
    for k in 0..q {
        let mut piv = k;
        for j in k + 1..q {
            if nrm[j] > nrm[piv] {
                piv = j;
            }
        }
        if piv != k {
            let (lo, hi) = b.split_at_mut(piv * ldb);
            lo[k * ldb..k * ldb + p].swap_with_slice(&mut hi[..p]);
            perm.swap(k, piv);
            nrm.swap(k, piv);
            nrm0.swap(k, piv);
        }
        let (done, rest) = b.split_at_mut((k + 1) * ldb);
        let ck = &mut done[k * ldb + k..k * ldb + p];
        let (head, v) = ck.split_at_mut(1);
        let alpha = head[0];
        let xnorm2 = dot(v, v);
        if xnorm2 == 0.0 {
            tau[k] = 0.0;
        } else {
            let beta = -alpha.signum() * (alpha * alpha + xnorm2).sqrt();
            tau[k] = (beta - alpha) / beta;
            let inv = 1.0 / (alpha - beta);
            for x in v.iter_mut() {
                *x *= inv;
            }
            head[0] = beta;
        }
        let t_k = tau[k];
        for j in k + 1..q {
            let cj = &mut rest[(j - k - 1) * ldb + k..(j - k - 1) * ldb + p];
            let (hj, tj) = cj.split_at_mut(1);
            if t_k != 0.0 {
                let wdot = hj[0] + dot(v, tj);
                let tw = t_k * wdot;
                hj[0] -= tw;
                axpy(-tw, v, tj);
            }
            // Downdate the partial column norm; recompute on cancellation.
            if nrm[j] != 0.0 {
                let ratio = hj[0].abs() / nrm[j];
                let temp = (1.0 - ratio * ratio).max(0.0);
                let rel = nrm[j] / nrm0[j];
                if temp * rel * rel <= tol3z {
                    nrm[j] = dot(tj, tj).sqrt();
                    nrm0[j] = nrm[j];
                } else {
                    nrm[j] *= temp.sqrt();
                }
            }
        }
    }
    (tau, perm)
}

/// One-sided Jacobi on X = Rᵀ (Q × Q, columns `rt[c][..Q]`): rotations on
/// column pairs until every pair is orthogonal to working precision. Writes
/// W (accumulated rotations), U' (orthonormal, X W = U' Σ) and σ, sorted
/// non-increasing. False when the sweeps do not converge.
fn jacobi<const Q: usize>(
    rt: &[[f64; MAX_Q]; MAX_Q],
    w_out: &mut [[f64; MAX_Q]; MAX_Q],
    u_out: &mut [[f64; MAX_Q]; MAX_Q],
    s_out: &mut [f64; MAX_Q],
) -> bool {
    let mut x = [[0.0; Q]; Q];
    let mut w = [[0.0; Q]; Q];
    for c in 0..Q {
        x[c].copy_from_slice(&rt[c][..Q]);
        w[c][c] = 1.0;
    }
    // Squared tolerance on the cosine of the angle between two columns.
    let tol = 2.0 * Q as f64 * f64::EPSILON;
    let tol2 = tol * tol;
    let mut converged = Q == 1;
    for _ in 0..MAX_SWEEPS {
        if converged {
            break;
        }
        // ‖x_c‖², refreshed every sweep and updated by each rotation.
        let mut nrm = [0.0; Q];
        for c in 0..Q {
            nrm[c] = dot_q(&x[c], &x[c]);
        }
        let mut rotated = false;
        // Round-robin order: the 3 pairs of a round are disjoint, so their
        // (square-root- and division-bound) angles are computed side by
        // side and the CPU overlaps the three dependency chains.
        let pairs: &[(usize, usize)] = if Q > 6 { &PAIRS7 } else { &PAIRS };
        for round in pairs.chunks_exact(3) {
            let mut g = [0.0; 3];
            let mut na = [0.0; 3];
            let mut nb = [0.0; 3];
            let mut rot = [false; 3];
            for k in 0..3 {
                let (i, j) = round[k];
                if i < Q && j < Q {
                    g[k] = dot_q(&x[i], &x[j]);
                    na[k] = nrm[i];
                    nb[k] = nrm[j];
                    rot[k] = g[k] * g[k] > tol2 * na[k] * nb[k];
                }
            }
            if !(rot[0] || rot[1] || rot[2]) {
                continue;
            }
            rotated = true;
            // The rotation that zeroes x_iᵀ x_j (Rutishauser's angle):
            // d = ‖x_j‖² − ‖x_i‖², r = √(d² + 4g²), h = |d| + r,
            // tan θ = 2g sign(d) / h, cos θ = √(h / 2r).
            let mut t = [0.0; 3];
            let mut c = [1.0; 3];
            for k in 0..3 {
                let d = nb[k] - na[k];
                let r = (d * d + 4.0 * g[k] * g[k]).sqrt();
                let h = d.abs() + r;
                if rot[k] && h > 0.0 {
                    t[k] = 2.0 * g[k] * d.signum() / h;
                    c[k] = (h / (2.0 * r)).sqrt();
                }
            }
            for k in 0..3 {
                let (i, j) = round[k];
                if !(rot[k] && i < Q && j < Q) {
                    continue;
                }
                let (c, t) = (c[k], t[k]);
                let s = c * t;
                nrm[i] = na[k] - t * g[k];
                nrm[j] = nb[k] + t * g[k];
                for r in 0..Q {
                    let (xi, xj) = (x[i][r], x[j][r]);
                    x[i][r] = c * xi - s * xj;
                    x[j][r] = s * xi + c * xj;
                    let (wi, wj) = (w[i][r], w[j][r]);
                    w[i][r] = c * wi - s * wj;
                    w[j][r] = s * wi + c * wj;
                }
            }
        }
        converged = !rotated;
    }
    if !converged {
        return false;
    }
    let mut sig = [0.0; Q];
    let mut order = [0; Q];
    for c in 0..Q {
        sig[c] = dot_q(&x[c], &x[c]).sqrt();
        order[c] = c;
    }
    // Insertion sort, σ non-increasing (stable).
    for i in 1..Q {
        let mut k = i;
        while k > 0 && sig[order[k - 1]] < sig[order[k]] {
            order.swap(k - 1, k);
            k -= 1;
        }
    }
    // U' = X Σ⁻¹ in sorted order, re-orthogonalized (modified Gram–Schmidt),
    // with a standard basis vector where σ = 0 or the column is dependent.
    let mut u = [[0.0; Q]; Q];
    for t in 0..Q {
        let c = order[t];
        let mut v = x[c];
        let mut good = sig[c] > 0.0;
        if good {
            for e in v.iter_mut() {
                *e /= sig[c];
            }
            orthogonalize(&mut v, &u[..t]);
            good = dot_q(&v, &v) > 0.25;
        }
        if !good {
            for e in 0..Q {
                v = [0.0; Q];
                v[e] = 1.0;
                orthogonalize(&mut v, &u[..t]);
                orthogonalize(&mut v, &u[..t]);
                if dot_q(&v, &v) > 0.25 {
                    break;
                }
            }
        }
        let nv = dot_q(&v, &v).sqrt();
        for (dst, e) in u[t].iter_mut().zip(v) {
            *dst = e / nv;
        }
        s_out[t] = sig[c];
        w_out[t][..Q].copy_from_slice(&w[c]);
    }
    for t in 0..Q {
        u_out[t][..Q].copy_from_slice(&u[t]);
    }
    true
}

/// v ← v − Σ (u_sᵀ v) u_s over orthonormal `basis`.
#[inline(always)]
fn orthogonalize<const Q: usize>(v: &mut [f64; Q], basis: &[[f64; Q]]) {
    for b in basis {
        let d = dot_q(b, v);
        for k in 0..Q {
            v[k] -= d * b[k];
        }
    }
}
