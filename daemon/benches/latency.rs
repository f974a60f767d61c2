//! Per-call latency of the control step and of the SVD + pseudo-inverse,
//! as median and p99 over individually timed calls (divan and criterion
//! report central figures only; the 1 kHz loop cares about the tail).
//!
//! `cargo bench -p daemon --bench latency [-- FILTER]` prints a Markdown
//! table (µs). Each case: 2 000 warm-up calls, then 20 000 timed calls.

mod common;

use common::{FaerPinv, Scene, DIMS, SCHEMES, SIZES};
use daemon::control::linalg::{Svd, DEFAULT_RCOND};
use daemon::control::registry::Registry;
use faer::Mat;
use std::hint::black_box;
use std::time::Instant;

const WARM_UP: usize = 2_000;
const CALLS: usize = 20_000;

/// Times `f` call by call; returns (median, p99) in µs.
fn measure(mut f: impl FnMut()) -> (f64, f64) {
    for _ in 0..WARM_UP {
        f();
    }
    let mut t = Vec::with_capacity(CALLS);
    for _ in 0..CALLS {
        let t0 = Instant::now();
        f();
        t.push(t0.elapsed().as_nanos() as u64);
    }
    t.sort_unstable();
    let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
    (at(0.5), at(0.99))
}

struct Table {
    filter: Option<String>,
    rows: Vec<String>,
}

impl Table {
    fn case(&mut self, group: &str, name: &str, m: usize, f: impl FnMut()) {
        let label = format!("{group} {name} {m}");
        if let Some(flt) = &self.filter {
            if !label.contains(flt.as_str()) {
                return;
            }
        }
        let (med, p99) = measure(f);
        let row = format!("| {group} | {name} | {m}×6 | {med:.2} | {p99:.2} |");
        println!("{row}");
        self.rows.push(row);
    }
}

fn main() {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with("--"));
    let mut table = Table {
        filter,
        rows: Vec::new(),
    };
    println!("| group | case | J | median µs | p99 µs |");
    println!("|---|---|---|---|---|");

    let mut registry = Registry::new(DIMS);
    for m in SIZES {
        let scene = Scene::new(m);
        let input = scene.input();
        for name in SCHEMES {
            let i = registry.index_of(name).expect("scheme is registered");
            let law = registry.get_mut(i);
            law.reset();
            let mut dq = [0.0; 6];
            law.compute(&input, &mut dq)
                .unwrap_or_else(|e| panic!("{name} at m = {m} fails: {e}"));
            table.case("ControlLaw::compute", name, m, || {
                let _ = black_box(law.compute(black_box(&input), &mut dq));
            });
        }
    }

    // The classic step (check, −λe, J⁺(−λe)) on either engine: the fast
    // path, and faer's SVD as `linalg` used it before (`decompose_reference`).
    for m in SIZES {
        let scene = Scene::new(m);
        let input = scene.input();
        let mut svd = Svd::new(DIMS.max_task, 6);
        svd.warm_up();
        let mut de = vec![0.0; m];
        let mut dq = [0.0; 6];
        let mut step = |svd: &mut Svd, reference: bool| {
            let input = black_box(&input);
            let _ = daemon::control::check_input(input, &DIMS);
            let j = input.task.j;
            let _ = if reference {
                svd.decompose_reference(j)
            } else {
                svd.decompose(j)
            };
            for (d, e) in de.iter_mut().zip(input.task.e) {
                *d = -0.5 * e;
            }
            black_box(svd.solve(DEFAULT_RCOND, &de, &mut dq));
        };
        table.case("classic step by engine", "fast path (decompose)", m, || {
            step(&mut svd, false)
        });
        table.case(
            "classic step by engine",
            "faer SVD, the engine before (decompose_reference)",
            m,
            || step(&mut svd, true),
        );
    }

    for m in SIZES {
        let scene = Scene::new(m);
        let j = scene.j.as_ref();
        let mut svd = Svd::new(DIMS.max_task, 6);
        svd.warm_up();
        let mut pinv = Mat::<f64>::zeros(6, m);
        let e: Vec<f64> = (0..m).map(|i| 1e-2 * (i as f64).sin()).collect();
        let mut x = [0.0; 6];
        table.case(
            "SVD + J⁺e",
            "daemon linalg::Svd decompose + solve",
            m,
            || {
                let _ = black_box(svd.decompose(black_box(j)));
                black_box(svd.solve(DEFAULT_RCOND, &e, &mut x));
            },
        );
        table.case(
            "SVD + J⁺",
            "daemon linalg::Svd decompose + pinv_into",
            m,
            || {
                let _ = black_box(svd.decompose(black_box(j)));
                black_box(svd.pinv_into(DEFAULT_RCOND, pinv.as_mut()));
            },
        );
        let mut faer = FaerPinv::new(m, 6);
        table.case(
            "SVD + J⁺",
            "faer 0.24 no-alloc svd + pseudoinverse",
            m,
            || {
                black_box(faer.run(black_box(j)));
            },
        );
        let d = common::to_dmatrix(j);
        table.case(
            "SVD + J⁺",
            "nalgebra DMatrix svd + pseudo_inverse",
            m,
            || {
                black_box(common::nalgebra_pinv_dyn(black_box(&d)));
            },
        );
        macro_rules! fixed {
            ($($m:literal),*) => {
                match m {
                    $($m => {
                        let s = common::to_smatrix::<$m>(j);
                        table.case("SVD + J⁺", "nalgebra SMatrix svd + pseudo_inverse", m, || {
                            black_box(common::nalgebra_pinv_static::<$m>(black_box(&s)));
                        });
                    })*
                    _ => {}
                }
            };
        }
        fixed!(8, 14, 24, 96);
    }
    // The kernel: what reducing to and diagonalizing the 6 × 6 factor costs.
    // R = the 6 × 6 upper triangle of the 96-row J; "diagonal" inputs need
    // the QR and one checking sweep but no rotation (the fixed cost).
    let scene = Scene::new(96);
    let r6 = Mat::<f64>::from_fn(6, 6, |i, k| if i <= k { scene.j[(i, k)] } else { 0.0 });
    let mut faer6 = FaerPinv::new(6, 6);
    table.case(
        "kernel",
        "faer 0.24 svd + pseudoinverse of a 6×6 R (the QR + faer option's floor)",
        6,
        || {
            black_box(faer6.run(black_box(r6.as_ref())));
        },
    );
    let mut svd6 = Svd::new(6, 6);
    svd6.warm_up();
    let mut p6 = Mat::<f64>::zeros(6, 6);
    table.case(
        "kernel",
        "daemon linalg::Svd decompose + pinv_into of a 6×6 R",
        6,
        || {
            let _ = black_box(svd6.decompose(black_box(r6.as_ref())));
            black_box(svd6.pinv_into(DEFAULT_RCOND, p6.as_mut()));
        },
    );
    let diagonal = |rows: usize| {
        Mat::<f64>::from_fn(rows, 6, |i, k| if i == k { 6.0 - i as f64 } else { 0.0 })
    };
    for (name, a) in [
        ("small_svd::svd_tall (QR + Jacobi, no U)", r6.clone()),
        ("small_svd::svd_tall (QR + Jacobi, no U)", scene.j.clone()),
        (
            "small_svd::svd_tall of a diagonal matrix (no rotation)",
            diagonal(6),
        ),
        (
            "small_svd::svd_tall of a diagonal matrix (no rotation)",
            diagonal(96),
        ),
    ] {
        let rows = a.nrows();
        let src: Vec<f64> = (0..6)
            .flat_map(|c| (0..rows).map(move |r| (r, c)))
            .map(|(r, c)| a[(r, c)])
            .collect();
        let mut b = src.clone();
        let (mut sig, mut right) = ([0.0; 6], [0.0; 36]);
        table.case("kernel", name, rows, || {
            b.copy_from_slice(&src);
            let _ = black_box(daemon::control::small_svd::svd_tall(
                &mut b, rows, rows, 6, &mut sig, &mut right, 6,
            ));
        });
    }
}
