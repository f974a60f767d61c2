//! Recording adds no allocation to the tick: a counting allocator around
//! `Controller::step` plus the `Recorder` pushes (ticks and requests), with
//! the writer thread running and compressing to a file at the same time.
//!
//! The counter is per thread (only the tick thread counts), so the writer's
//! own allocations do not count. One `#[test]`: the harness runs the tests
//! of a binary on parallel threads.

use alloc_counter::counted;
use daemon::controller::{Controller, ControllerConfig};
use daemon::record::{self, Header};
use servo::task::TaskConfig;
use shm_types::{ControlRequest, ControlResponse, RequestCode};
use sim_plant::{Plant, PlantConfig, Stamp};

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

#[test]
fn recording_ticks_and_requests_allocates_nothing_in_the_tick() {
    assert!(
        alloc_counter::counted(|| drop(std::hint::black_box(vec![0_u8; 16]))) > 0,
        "the counting allocator is installed (a Vec is counted)"
    );
    const TICKS: u64 = 3000;
    let config = ControllerConfig {
        lockstep: true,
        initial_scheme: "classic".into(),
        ..ControllerConfig::default()
    };
    let path =
        std::env::temp_dir().join(format!("servod-record-alloc-{}.mcap", std::process::id()));
    let header = Header::new(config.clone(), TaskConfig::default(), Vec::new());
    let (mut rec, writer) = record::start(&path, &header).expect("start recording");
    let mut ctl = Controller::new(config, TaskConfig::default()).expect("controller");
    ctl.warm_up();
    let mut plant = Plant::new(PlantConfig::default()).expect("plant");
    plant.set_lockstep(true);
    let status = ControlRequest::new(RequestCode::Status);
    let mut resp = ControlResponse::default();
    let mut inside = 0;
    let mut accepted = 0;
    // Preallocated: pushing into it inside the counted region allocates nothing.
    let mut push_ns: Vec<u64> = Vec::with_capacity(TICKS as usize);
    for k in 1..=TICKS {
        let now = k * 1_000_000;
        let out = plant.sample(Stamp {
            seq: k,
            stamp_ns: now,
        });
        let (j, s) = (out.joint.as_ref(), out.sensor.as_ref());
        let mut cmd = Default::default();
        inside += counted(|| {
            if k % 100 == 0 {
                rec.request(ctl.tick_index(), now, &status);
                ctl.handle(&status, &mut resp);
            }
            cmd = *ctl.step(now, j, s);
            ctl.record_timing(1, 1, 0, false);
            let t0 = std::time::Instant::now();
            accepted += rec.tick(now, j, s, &ctl) as u64;
            push_ns.push(t0.elapsed().as_nanos() as u64);
        });
        plant.step(Some(&cmd), 1e-3);
    }
    push_ns.sort_unstable();
    let pct = |p: f64| push_ns[((push_ns.len() - 1) as f64 * p) as usize];
    let dropped = rec.dropped();
    drop(rec);
    let summary = writer.finish().expect("finish");
    let _ = std::fs::remove_file(&path);
    println!(
        "{TICKS} ticks: {inside} allocations in the tick; {accepted} ticks pushed, \
         {dropped} records dropped; writer wrote {} ticks, {} bytes; \
         push p50 {} ns, p99 {} ns, max {} ns",
        summary.ticks,
        summary.bytes,
        pct(0.5),
        pct(0.99),
        pct(1.0)
    );
    assert_eq!(ctl.fault(), 0, "the ticks computed (no fault)");
    assert!(accepted > 0, "records went through the ring");
    assert_eq!(
        summary.ticks, accepted,
        "the writer wrote every tick the ring accepted"
    );
    assert_eq!(inside, 0, "{inside} allocations in {TICKS} recorded ticks");
}
