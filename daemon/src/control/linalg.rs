//! Allocation-free SVD and pseudo-inverse of small task Jacobians (m × n,
//! n ≤ 6), on faer's low-level SVD with a workspace sized at construction.
//!
//! `notes/faer.md`: the first call on a thread allocates a per-thread matmul
//! buffer, so call `warm_up` on the real-time thread before the loop.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::svd::{self, ComputeSvdVectors};
use faer::{Mat, MatMut, MatRef, Par};

/// Default relative threshold on singular values (σ_i < tol · σ_max → 0).
pub const DEFAULT_RCOND: f64 = 1e-6;

/// SVD of a matrix of at most `max_m` rows and `n` columns: A = U Σ Vᵀ,
/// thin (k = min(m, n) singular triplets).
pub struct Svd {
    max_m: usize,
    n: usize,
    /// Shape of the last successful decomposition (0 × 0 when none).
    m: usize,
    cols: usize,
    u: Mat<f64>,
    v: Mat<f64>,
    s: Mat<f64>,
    mem: MemBuffer,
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
        Self {
            max_m,
            n,
            m: 0,
            cols: 0,
            u: Mat::zeros(max_m, k),
            v: Mat::zeros(n, k),
            s: Mat::zeros(k, 1),
            mem: MemBuffer::new(StackReq::any_of(&reqs)),
        }
    }

    /// Runs one decomposition of a small matrix so that per-thread buffers
    /// are allocated now, not in the first tick.
    pub fn warm_up(&mut self) {
        let a = Mat::<f64>::from_fn(self.max_m, self.n, |i, j| {
            (i * 7 + j * 3) as f64 % 5.0 + 1.0
        });
        let _ = self.decompose(a.as_ref());
        let a = Mat::<f64>::from_fn(self.max_m.min(8), self.n, |i, j| ((i + 1) * (j + 2)) as f64);
        let _ = self.decompose(a.as_ref());
    }

    /// Decomposes `a`. Rejects non-finite input before touching faer.
    pub fn decompose(&mut self, a: MatRef<'_, f64>) -> Result<(), SvdFailure> {
        let (m, n) = a.shape();
        if m == 0 || m > self.max_m || n == 0 || n > self.n || !super::mat_finite(a) {
            self.m = 0;
            return Err(SvdFailure);
        }
        let k = m.min(n);
        let mut stack = MemStack::new(&mut self.mem);
        let s = self
            .s
            .as_mut()
            .submatrix_mut(0, 0, k, 1)
            .col_mut(0)
            .as_diagonal_mut();
        let u = self.u.as_mut().submatrix_mut(0, 0, m, k);
        let v = self.v.as_mut().submatrix_mut(0, 0, n, k);
        let out = svd::svd(
            a,
            s,
            Some(u),
            Some(v),
            Par::Seq,
            &mut stack,
            Default::default(),
        );
        if out.is_err() {
            self.m = 0;
            self.cols = 0;
            return Err(SvdFailure);
        }
        self.m = m;
        self.cols = n;
        Ok(())
    }

    /// Number of singular triplets k = min(m, n) of the last decomposition.
    pub fn k(&self) -> usize {
        self.m.min(self.cols)
    }

    /// Singular values, non-increasing (k).
    pub fn singular_values(&self) -> &[f64] {
        &self.s.col_as_slice(0)[..self.k()]
    }

    /// Left singular vectors U (m × k).
    pub fn u(&self) -> MatRef<'_, f64> {
        self.u.as_ref().submatrix(0, 0, self.m, self.k())
    }

    /// Right singular vectors V (n × k).
    pub fn v(&self) -> MatRef<'_, f64> {
        self.v.as_ref().submatrix(0, 0, self.cols, self.k())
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
    /// `b` has m entries, `x` has n. Returns the rank used.
    pub fn solve(&self, rcond: f64, b: &[f64], x: &mut [f64]) -> usize {
        let r = self.rank(rcond);
        let (u, v, s) = (self.u(), self.v(), self.singular_values());
        x[..self.cols].fill(0.0);
        for i in 0..r {
            let mut c = 0.0;
            for row in 0..self.m {
                c += u[(row, i)] * b[row];
            }
            let c = c / s[i];
            for (j, xj) in x[..self.cols].iter_mut().enumerate() {
                *xj += v[(j, i)] * c;
            }
        }
        r
    }

    /// Writes A⁺ (n × m) into `out` over the first `rank` triplets; returns it.
    pub fn pinv_into(&self, rcond: f64, mut out: MatMut<'_, f64>) -> usize {
        let r = self.rank(rcond);
        let (u, v, s) = (self.u(), self.v(), self.singular_values());
        for col in 0..self.m {
            for row in 0..self.cols {
                let mut acc = 0.0;
                for i in 0..r {
                    acc += v[(row, i)] * u[(col, i)] / s[i];
                }
                out[(row, col)] = acc;
            }
        }
        r
    }

    /// Writes the null-space projector I − A⁺A = I − V_r V_rᵀ (n × n).
    pub fn null_projector_into(&self, rcond: f64, mut out: MatMut<'_, f64>) -> usize {
        let r = self.rank(rcond);
        let v = self.v();
        for a in 0..self.cols {
            for b in 0..self.cols {
                let mut acc = if a == b { 1.0 } else { 0.0 };
                for i in 0..r {
                    acc -= v[(a, i)] * v[(b, i)];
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
}
