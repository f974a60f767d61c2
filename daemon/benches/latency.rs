//! Per-call latency of the control step and of the SVD + pseudo-inverse,
//! as median and p99 over individually timed calls (divan and criterion
//! report central figures only; the 1 kHz loop cares about the tail).
//!
//! `cargo bench -p daemon --bench latency [-- FILTER]` prints a Markdown
//! table (µs); FILTER selects the cases whose "group case m×n" label
//! contains it. Each case: 2 000 warm-up calls, then 20 000 timed calls
//! (`SERVOD_BENCH_CALLS=N` times N instead, e.g. under callgrind). Shapes:
//! the Viper s850 task (J m × 6) and the Panda task (J m × 7).

mod common;

use common::{FaerPinv, Scene, DIMS, SCHEMES, SIZES};
use faer::Mat;
use servo::linalg::{Svd, DEFAULT_RCOND};
use servo::registry::Registry;
use servo::small_svd;
use std::hint::black_box;
use std::time::Instant;

const WARM_UP: usize = 2_000;
const CALLS: usize = 20_000;

/// Times `f` call by call; returns (median, p99) in µs.
fn measure(calls: usize, mut f: impl FnMut()) -> (f64, f64) {
    for _ in 0..WARM_UP.min(calls) {
        f();
    }
    let mut t = Vec::with_capacity(calls);
    for _ in 0..calls {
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
    calls: usize,
}

impl Table {
    fn case(&mut self, group: &str, name: &str, (m, n): (usize, usize), f: impl FnMut()) {
        let label = format!("{group} {name} {m}×{n}");
        if let Some(flt) = &self.filter {
            if !label.contains(flt.as_str()) {
                return;
            }
        }
        let (med, p99) = measure(self.calls, f);
        println!("| {group} | {name} | {m}×{n} | {med:.2} | {p99:.2} |");
    }
}

/// The Viper's task at m rows, then the Panda's.
fn scenes() -> impl Iterator<Item = Scene> {
    SIZES
        .into_iter()
        .map(Scene::new)
        .chain(SIZES.into_iter().map(Scene::panda))
}

fn main() {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with("--"));
    let calls = std::env::var("SERVOD_BENCH_CALLS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(CALLS)
        .max(1);
    let mut table = Table { filter, calls };
    println!("| group | case | J | median µs | p99 µs |");
    println!("|---|---|---|---|---|");

    let mut registry = Registry::new(DIMS);
    for scene in scenes() {
        let input = scene.input();
        for name in SCHEMES {
            let i = registry.index_of(name).expect("scheme is registered");
            let law = registry.get_mut(i);
            law.reset();
            let mut dq = [0.0; kinematics::MAX_DOF];
            law.compute(&input, &mut dq)
                .unwrap_or_else(|e| panic!("{name} at {}×{} fails: {e}", scene.m, scene.n));
            table.case("ControlLaw::compute", name, (scene.m, scene.n), || {
                let _ = black_box(law.compute(black_box(&input), &mut dq));
            });
        }
    }

    // The classic step (check, −λe, J⁺(−λe)) on each engine, same run:
    // the QR's certificate (`solve`), the Jacobi SVD of R (`solve_by_svd`,
    // the engine before the certificate) and faer's SVD
    // (`decompose_reference`, the engine before that).
    for scene in scenes() {
        let input = scene.input();
        let shape = (scene.m, scene.n);
        let mut svd = Svd::new(DIMS.max_task, DIMS.dof);
        svd.warm_up();
        let mut de = vec![0.0; scene.m];
        let mut dq = [0.0; kinematics::MAX_DOF];
        let mut step = |svd: &mut Svd, engine: u8| {
            let input = black_box(&input);
            let _ = servo::check_input(input, &DIMS);
            let j = input.task.j;
            let _ = if engine == 2 {
                svd.decompose_reference(j)
            } else {
                svd.decompose(j)
            };
            for (d, e) in de.iter_mut().zip(input.task.e) {
                *d = -0.5 * e;
            }
            let n = j.ncols();
            black_box(if engine == 1 {
                svd.solve_by_svd(DEFAULT_RCOND, &de, &mut dq[..n])
            } else {
                svd.solve(DEFAULT_RCOND, &de, &mut dq[..n])
            });
        };
        let group = "classic step by engine";
        table.case(group, "QR certificate (decompose + solve)", shape, || {
            step(&mut svd, 0)
        });
        table.case(
            group,
            "QR + Jacobi SVD (decompose + solve_by_svd)",
            shape,
            || step(&mut svd, 1),
        );
        table.case(
            group,
            "faer SVD (decompose_reference + solve)",
            shape,
            || step(&mut svd, 2),
        );
    }

    for scene in scenes() {
        let (m, n) = (scene.m, scene.n);
        let j = scene.j.as_ref();
        let mut svd = Svd::new(DIMS.max_task, DIMS.dof);
        svd.warm_up();
        let mut pinv = Mat::<f64>::zeros(n, m);
        let e: Vec<f64> = (0..m).map(|i| 1e-2 * (i as f64).sin()).collect();
        let mut x = [0.0; kinematics::MAX_DOF];
        table.case(
            "SVD + J⁺e",
            "daemon linalg::Svd decompose + solve",
            (m, n),
            || {
                let _ = black_box(svd.decompose(black_box(j)));
                black_box(svd.solve(DEFAULT_RCOND, &e, &mut x[..n]));
            },
        );
        table.case(
            "SVD + J⁺",
            "daemon linalg::Svd decompose + pinv_into",
            (m, n),
            || {
                let _ = black_box(svd.decompose(black_box(j)));
                black_box(svd.pinv_into(DEFAULT_RCOND, pinv.as_mut()));
            },
        );
        let mut faer = FaerPinv::new(m, n);
        table.case(
            "SVD + J⁺",
            "faer 0.24 no-alloc svd + pseudoinverse",
            (m, n),
            || {
                black_box(faer.run(black_box(j)));
            },
        );
        if n != 6 {
            continue;
        }
        let d = common::to_dmatrix(j);
        table.case(
            "SVD + J⁺",
            "nalgebra DMatrix svd + pseudo_inverse",
            (m, n),
            || {
                black_box(common::nalgebra_pinv_dyn(black_box(&d)));
            },
        );
        macro_rules! fixed {
            ($($m:literal),*) => {
                match m {
                    $($m => {
                        let s = common::to_smatrix::<$m>(j);
                        table.case("SVD + J⁺", "nalgebra SMatrix svd + pseudo_inverse", (m, n), || {
                            black_box(common::nalgebra_pinv_static::<$m>(black_box(&s)));
                        });
                    })*
                    _ => {}
                }
            };
        }
        fixed!(8, 14, 24, 96);
    }
    kernels(&mut table);
}

/// What reducing to and diagonalizing the 6 × 6 factor costs, and the QR
/// with its certificate alone. R = the 6 × 6 upper triangle of the 96-row
/// J; "diagonal" inputs need the QR and one checking sweep but no rotation.
fn kernels(table: &mut Table) {
    let scene = Scene::new(96);
    let r6 = Mat::<f64>::from_fn(6, 6, |i, k| if i <= k { scene.j[(i, k)] } else { 0.0 });
    let mut faer6 = FaerPinv::new(6, 6);
    table.case(
        "kernel",
        "faer 0.24 svd + pseudoinverse of a 6×6 R (the QR + faer option's floor)",
        (6, 6),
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
        (6, 6),
        || {
            let _ = black_box(svd6.decompose(black_box(r6.as_ref())));
            black_box(svd6.pinv_into(DEFAULT_RCOND, p6.as_mut()));
        },
    );
    let diagonal = |rows: usize| {
        Mat::<f64>::from_fn(rows, 6, |i, k| if i == k { 6.0 - i as f64 } else { 0.0 })
    };
    let panda = Scene::panda(96);
    for (name, a) in [
        ("small_svd::svd_tall (QR + Jacobi, no U)", r6.clone()),
        ("small_svd::svd_tall (QR + Jacobi, no U)", scene.j.clone()),
        ("small_svd::svd_tall (QR + Jacobi, no U)", panda.j.clone()),
        (
            "small_svd::svd_tall of a diagonal matrix (no rotation)",
            diagonal(6),
        ),
        (
            "small_svd::svd_tall of a diagonal matrix (no rotation)",
            diagonal(96),
        ),
    ] {
        let (rows, q) = a.shape();
        let src: Vec<f64> = (0..q)
            .flat_map(|c| (0..rows).map(move |r| (r, c)))
            .map(|(r, c)| a[(r, c)])
            .collect();
        let mut b = src.clone();
        let (mut sig, mut right) = ([0.0; 7], [0.0; 49]);
        table.case("kernel", name, (rows, q), || {
            b.copy_from_slice(&src);
            let _ = black_box(small_svd::svd_tall(
                &mut b, rows, rows, q, &mut sig, &mut right, q,
            ));
        });
    }
    for a in [&scene.j, &panda.j] {
        let (rows, q) = a.shape();
        let src: Vec<f64> = (0..q)
            .flat_map(|c| (0..rows).map(move |r| (r, c)))
            .map(|(r, c)| a[(r, c)])
            .collect();
        let y: Vec<f64> = (0..rows).map(|i| 1e-2 * (i as f64).sin()).collect();
        let mut b = src.clone();
        let (mut z, mut x) = (vec![0.0; rows], [0.0; 7]);
        table.case("kernel", "small_svd::qr_tall (QR alone)", (rows, q), || {
            b.copy_from_slice(&src);
            let _ = black_box(small_svd::qr_tall(&mut b, rows, rows, q));
        });
        table.case(
            "kernel",
            "small_svd::qr_tall + certify + apply_qt + solve",
            (rows, q),
            || {
                b.copy_from_slice(&src);
                if let Ok(qr) = small_svd::qr_tall(&mut b, rows, rows, q) {
                    if let Some(c) = qr.certify(&b, rows, DEFAULT_RCOND) {
                        qr.apply_qt(&b, rows, &y, &mut z);
                        c.solve(&qr, &z, &mut x);
                    }
                }
                black_box(&x);
            },
        );
    }
}
