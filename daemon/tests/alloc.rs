//! The tick allocates nothing: a counting global allocator around
//! `Controller::step` (and the request handler), for every scheme and for
//! the 8-, 14- and 96-feature tasks at 6 and 7 joints, after warm-up.
//!
//! One `#[test]` only: the counter is global, and the harness runs tests of
//! one binary on parallel threads.

use daemon::controller::{Controller, ControllerConfig};
use kinematics::Robot;
use servo::task::{TaskConfig, TaskKind};
use shm_types::{ControlRequest, ControlResponse, RequestCode};
use sim_plant::{Plant, PlantConfig, Stamp, TargetLayout};

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

/// A task shape to exercise.
struct Case {
    label: &'static str,
    plant: PlantConfig,
    task: TaskConfig,
}

fn cases() -> Vec<Case> {
    let ibvs_only = TaskConfig {
        visibility_constraints: false,
        eye_to_hand_constraints: false,
        ..TaskConfig::default()
    };
    let mut big = PlantConfig::default();
    big.target.layout = TargetLayout::Grid;
    big.target.rows = 3;
    big.target.cols = 4;
    big.fixed_camera.enabled = true;
    // The same shapes on the 7-joint Panda (fixed camera on its flange).
    let panda = PlantConfig {
        robot: "panda_dh".into(),
        ..PlantConfig::default()
    };
    let mut panda_big = PlantConfig {
        robot: "panda_dh".into(),
        ..big.clone()
    };
    let flange = kinematics::PandaDh::default().f_m_e(&kinematics::panda_dh::Q_READY);
    let f = flange.translation.vector;
    panda_big.fixed_camera.look_at_m = [f.x, f.y, f.z];
    vec![
        // m = 8: 4-point IBVS; fusion/weighted add 6 joints (14 rows).
        Case {
            label: "ibvs-4pt",
            plant: PlantConfig::default(),
            task: ibvs_only,
        },
        // 4-point IBVS with eye-in-hand visibility: 8 + 6 + 8 rows.
        Case {
            label: "ibvs-4pt+visibility",
            plant: PlantConfig::default(),
            task: TaskConfig::default(),
        },
        // The 2014 paper's 96 features: PBVS 6 + 2×12 + 2×30 + 6 joints.
        Case {
            label: "pbvs+12pt+30markers",
            plant: big,
            task: TaskConfig {
                kind: TaskKind::Pbvs,
                ..TaskConfig::default()
            },
        },
        // 7 joints: 4-point IBVS with visibility (8 + 7 + 8 rows).
        Case {
            label: "7dof-ibvs-4pt+vis",
            plant: panda,
            task: TaskConfig::default(),
        },
        // 7 joints, 97 rows: PBVS 6 + 2×12 + 2×30 + 7 joints.
        Case {
            label: "7dof-pbvs+12pt+30mk",
            plant: panda_big,
            task: TaskConfig {
                kind: TaskKind::Pbvs,
                ..TaskConfig::default()
            },
        },
    ]
}

/// Runs `ticks` closed-loop lockstep ticks; returns allocations inside them.
fn count_ticks(plant: &mut Plant, ctl: &mut Controller, first_seq: u64, ticks: u64) -> u64 {
    let mut inside = 0;
    let mut resp = ControlResponse::default();
    let status = ControlRequest::new(RequestCode::Status);
    for k in 0..ticks {
        let seq = first_seq + k;
        let out = plant.sample(Stamp {
            seq,
            stamp_ns: seq * 1_000_000,
        });
        let before = alloc_counter::allocations();
        let cmd = *ctl.step(seq * 1_000_000, out.joint.as_ref(), out.sensor.as_ref());
        assert_eq!(
            ctl.fault(),
            0,
            "tick {seq} faulted ({}): nothing computed",
            shm_types::fault::describe(ctl.fault())
        );
        if k % 100 == 0 {
            ctl.handle(&status, &mut resp);
        }
        inside += alloc_counter::allocations() - before;
        plant.step(Some(&cmd), 1e-3);
    }
    inside
}

#[test]
fn every_scheme_ticks_without_allocating_for_8_14_and_96_features_at_6_and_7_joints() {
    assert!(
        alloc_counter::counted(|| drop(std::hint::black_box(vec![0_u8; 16]))) > 0,
        "the counting allocator is installed (a Vec is counted)"
    );
    let mut report = Vec::new();
    for case in cases() {
        let probe =
            Controller::new(ControllerConfig::default(), case.task.clone()).expect("controller");
        let schemes: Vec<String> = {
            let mut resp = ControlResponse::default();
            let mut v = Vec::new();
            let mut probe = probe;
            for name in shm_types::SCHEME_NAMES {
                let mut req = ControlRequest::new(RequestCode::Switch);
                req.name = shm_types::FixedText::new(name);
                probe.handle(&req, &mut resp);
                if resp.code == 0 {
                    v.push(name.to_string());
                }
            }
            v
        };
        for scheme in &schemes {
            let cfg = ControllerConfig {
                lockstep: true,
                initial_scheme: scheme.clone(),
                ..Default::default()
            };
            let mut ctl = Controller::new(cfg, case.task.clone()).expect("controller");
            ctl.warm_up();
            let mut plant = Plant::new(case.plant.clone()).expect("plant config");
            plant.set_lockstep(true);
            // Counted from the very first tick: `warm_up` must have done
            // every first-call allocation (faer's per-thread arena).
            let n = count_ticks(&mut plant, &mut ctl, 1, 3000);
            let rows = ctl.telemetry.n_weights;
            report.push(format!(
                "{:>22} {:>12}: {n} allocations in 3000 ticks (task rows {}, constraints {rows}, error {:.2} px)",
                case.label,
                scheme,
                ctl.builder().task_rows(),
                ctl.telemetry.error_px
            ));
            assert_eq!(
                n,
                0,
                "scheme {scheme} on {} allocated {n} times in 3000 ticks (fault bits {})",
                case.label,
                ctl.fault()
            );
        }
    }
    println!("{}", report.join("\n"));
}
