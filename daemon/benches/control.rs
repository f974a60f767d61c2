//! divan benchmarks of the control step and its SVD.
//!
//! - `compute`: one full `ControlLaw::compute` of every scheme at m = 8, 14,
//!   24, 96 task rows (IBVS with m/2 points, joint + visibility constraints,
//!   an occluder; see `common`).
//! - `compute_7dof`: the same on the 7-joint Panda (J m × 7).
//! - `svd_pinv`: SVD + pseudo-inverse of the same J alone, daemon's
//!   `linalg::Svd` against faer's plain no-alloc SVD and nalgebra.
//!
//! `cargo bench -p daemon --bench control`. For p99 see `benches/latency.rs`.

mod common;

use common::{FaerPinv, Scene, DIMS, SIZES};
use divan::{black_box, Bencher};
use faer::Mat;
use servo::linalg::{Svd, DEFAULT_RCOND};
use servo::registry::Registry;

fn main() {
    divan::main();
}

fn run_scheme(bencher: Bencher, name: &str, m: usize) {
    run_on(bencher, name, Scene::new(m));
}

fn run_on(bencher: Bencher, name: &str, scene: Scene) {
    let m = scene.m;
    let input = scene.input();
    let mut registry = Registry::new(DIMS);
    let law = registry.get_mut(registry.index_of(name).expect("scheme is registered"));
    let mut dq = [0.0; kinematics::MAX_DOF];
    law.compute(&input, &mut dq)
        .unwrap_or_else(|e| panic!("{name} at m = {m} fails: {e}"));
    bencher.bench_local(|| black_box(law.compute(black_box(&input), &mut dq)).is_ok());
}

mod compute {
    use super::*;

    #[divan::bench(args = SIZES)]
    fn classic(bencher: Bencher, m: usize) {
        run_scheme(bencher, "classic", m);
    }

    #[divan::bench(args = SIZES)]
    fn gpm(bencher: Bencher, m: usize) {
        run_scheme(bencher, "gpm", m);
    }

    #[divan::bench(args = SIZES)]
    fn directional(bencher: Bencher, m: usize) {
        run_scheme(bencher, "directional", m);
    }

    #[divan::bench(args = SIZES)]
    fn fusion(bencher: Bencher, m: usize) {
        run_scheme(bencher, "fusion", m);
    }

    #[divan::bench(args = SIZES)]
    fn weighted(bencher: Bencher, m: usize) {
        run_scheme(bencher, "weighted", m);
    }
}

/// The same steps on the 7-joint Panda (J m × 7).
mod compute_7dof {
    use super::*;

    #[divan::bench(args = SIZES)]
    fn classic(bencher: Bencher, m: usize) {
        run_on(bencher, "classic", Scene::panda(m));
    }

    #[divan::bench(args = SIZES)]
    fn gpm(bencher: Bencher, m: usize) {
        run_on(bencher, "gpm", Scene::panda(m));
    }

    #[divan::bench(args = SIZES)]
    fn directional(bencher: Bencher, m: usize) {
        run_on(bencher, "directional", Scene::panda(m));
    }

    #[divan::bench(args = SIZES)]
    fn fusion(bencher: Bencher, m: usize) {
        run_on(bencher, "fusion", Scene::panda(m));
    }

    #[divan::bench(args = SIZES)]
    fn weighted(bencher: Bencher, m: usize) {
        run_on(bencher, "weighted", Scene::panda(m));
    }
}

mod svd_pinv {
    use super::*;

    #[divan::bench(args = SIZES)]
    fn daemon_linalg(bencher: Bencher, m: usize) {
        let scene = Scene::new(m);
        let mut svd = Svd::new(DIMS.max_task, 6);
        svd.warm_up();
        let mut pinv = Mat::<f64>::zeros(6, m);
        bencher.bench_local(|| {
            let ok = svd.decompose(black_box(scene.j.as_ref())).is_ok();
            black_box(svd.pinv_into(DEFAULT_RCOND, pinv.as_mut()));
            ok
        });
    }

    #[divan::bench(args = SIZES)]
    fn faer_no_alloc(bencher: Bencher, m: usize) {
        let scene = Scene::new(m);
        let mut faer = FaerPinv::new(m, 6);
        bencher.bench_local(|| faer.run(black_box(scene.j.as_ref())));
    }

    #[divan::bench(args = SIZES)]
    fn nalgebra_dmatrix(bencher: Bencher, m: usize) {
        let d = common::to_dmatrix(Scene::new(m).j.as_ref());
        bencher.bench_local(|| common::nalgebra_pinv_dyn(black_box(&d)));
    }

    #[divan::bench(consts = [8, 14, 24, 96])]
    fn nalgebra_smatrix<const M: usize>(bencher: Bencher)
    where
        kinematics::nalgebra::Const<M>: kinematics::nalgebra::DimMin<
            kinematics::nalgebra::Const<6>,
            Output = kinematics::nalgebra::Const<6>,
        >,
    {
        let s = common::to_smatrix::<M>(Scene::new(M).j.as_ref());
        bencher.bench_local(|| common::nalgebra_pinv_static::<M>(black_box(&s)));
    }
}
