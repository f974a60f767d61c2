//! Sweeps: many independent servoings run in parallel threads in-process
//! (`std::thread::scope`, work handed out one item at a time), with an
//! indicatif progress bar when asked for; and the space-filling design
//! (Halton sequence) that chooses their initial conditions.

use indicatif::{ProgressBar, ProgressStyle};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Runs `f` on every item with `threads` workers; results keep the items'
/// order. `label` names the progress bar, shown only when `progress`.
pub fn parallel_map<T, R, F>(
    items: &[T],
    threads: usize,
    progress: bool,
    label: &str,
    f: F,
) -> Vec<R>
where
    T: Sync,
    R: Send,
    F: Fn(&T) -> R + Sync,
{
    let bar = if progress {
        let b = ProgressBar::new(items.len() as u64);
        if let Ok(style) = ProgressStyle::with_template(
            "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} (eta {eta})",
        ) {
            b.set_style(style);
        }
        b.set_message(label.to_string());
        Some(b)
    } else {
        None
    };
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    let workers = threads.clamp(1, items.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else { break };
                let r = f(item);
                if let Ok(mut s) = slots.lock() {
                    s[i] = Some(r);
                }
                if let Some(b) = &bar {
                    b.inc(1);
                }
            });
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    slots
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
        .collect()
}

const PRIMES: [u32; 12] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37];

/// Radical inverse of `i` in base `b` (van der Corput).
fn radical_inverse(mut i: u64, b: u32) -> f64 {
    let b = b as u64;
    let mut f = 1.0;
    let mut r = 0.0;
    while i > 0 {
        f /= b as f64;
        r += f * (i % b) as f64;
        i /= b;
    }
    r
}

/// The `i`-th point (from 1) of the `dim`-dimensional Halton sequence, in
/// [0, 1)^dim: a deterministic space-filling design (dim ≤ 12).
pub fn halton(i: u64, dim: usize) -> Vec<f64> {
    PRIMES
        .iter()
        .take(dim)
        .map(|&b| radical_inverse(i, b))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_map_keeps_the_order_of_the_items() {
        let items: Vec<u64> = (0..50).collect();
        let out = parallel_map(&items, 2, false, "t", |x| x * x);
        assert_eq!(out.len(), 50, "one result per item");
        assert!(
            out.iter().enumerate().all(|(i, &v)| v == (i * i) as u64),
            "results in item order"
        );
    }

    #[test]
    fn halton_points_fill_the_unit_square_evenly() {
        let pts: Vec<Vec<f64>> = (1..=64).map(|i| halton(i, 2)).collect();
        // Every quarter of the square holds 16 ± 2 of 64 points.
        for (qx, qy) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            let n = pts
                .iter()
                .filter(|p| (p[0] >= 0.5) as i32 == qx && (p[1] >= 0.5) as i32 == qy)
                .count();
            assert!((14..=18).contains(&n), "quarter ({qx},{qy}) holds {n}");
        }
        assert_eq!(halton(1, 2), vec![0.5, 1.0 / 3.0], "first point");
    }
}
