//! `hostile_plant NAMESPACE SECONDS STAMPS [PHASE_US [FIFO_PRIORITY]]`: a plant for the
//! schedule tests whose samples are valid in every way but their timing.
//! It runs viper-sim's plant model (`sim_plant::Plant`, default Viper scene)
//! at 1 kHz on absolute deadlines of CLOCK_MONOTONIC, offset by PHASE_US
//! within the millisecond, applies servod's commands as viper-sim does, and
//! publishes each instant's joint and camera samples, then `sample_event`.
//! STAMPS says what the stamps are:
//!
//! - `offset:MS`: the true instant plus MS ms (negative: in the past);
//! - `jump:MS`: alternately the true instant plus MS and minus MS ms;
//! - `burst:STALL_MS:EVERY_MS`: true stamps, but every EVERY_MS the plant
//!   stalls STALL_MS, then publishes every missed instant at once
//!   (catching up), as a driver descheduled by its OS does.
//!
//! With FIFO_PRIORITY (1..=99) it runs under SCHED_FIFO, as a real plant
//! does, so that a loaded test machine does not make its cycle slip.
//!
//! Prints the number of samples published on exit.

use sim_plant::io::PlantIo;
use sim_plant::plant::{Plant, Stamp};
use sim_plant::PlantConfig;
use std::time::Duration;

const PERIOD_NS: u64 = 1_000_000;

#[derive(Debug, Clone, Copy)]
enum Stamps {
    Offset(i64),
    Jump(i64),
    Burst { stall_ns: u64, every_ns: u64 },
}

fn parse(s: &str) -> Option<Stamps> {
    let ms = |v: &str| v.parse::<f64>().ok().map(|m| (m * 1e6) as i64);
    let mut parts = s.split(':');
    match (parts.next()?, parts.next(), parts.next()) {
        ("offset", Some(v), None) => Some(Stamps::Offset(ms(v)?)),
        ("jump", Some(v), None) => Some(Stamps::Jump(ms(v)?)),
        ("burst", Some(a), Some(b)) => Some(Stamps::Burst {
            stall_ns: ms(a)?.try_into().ok()?,
            every_ns: ms(b)?.try_into().ok()?,
        }),
        _ => None,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    const USAGE: &str = "usage: hostile_plant NAMESPACE SECONDS offset:MS|jump:MS|burst:STALL_MS:EVERY_MS [PHASE_US]";
    let mut args = std::env::args().skip(1);
    let ns = args.next().ok_or(USAGE)?;
    let seconds: f64 = args.next().ok_or(USAGE)?.parse()?;
    let stamps = parse(&args.next().ok_or(USAGE)?).ok_or(USAGE)?;
    let phase_ns: u64 = args.next().map_or(Ok(0), |p| p.parse::<u64>())? * 1000;
    if let Some(prio) = args.next() {
        let param = libc::sched_param {
            sched_priority: prio.parse()?,
        };
        // SAFETY: plain syscall on this process with a valid parameter.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            eprintln!("hostile_plant: SCHED_FIFO refused; running at normal priority");
        }
    }
    sim_plant::io::quiet_iceoryx2_logs();
    let mut io = PlantIo::open(&ns)?;
    let mut plant = Plant::new(PlantConfig::default())?;
    let now = realtime::clock::now_ns;
    let start = now();
    let end = start + (seconds * 1e9) as u64;
    // The first instant: the next millisecond boundary plus the phase.
    let mut instant = (start / PERIOD_NS + 1) * PERIOD_NS + phase_ns;
    let mut seq = 0u64;
    let mut next_stall = match stamps {
        Stamps::Burst { every_ns, .. } => start + every_ns,
        _ => u64::MAX,
    };
    while instant < end {
        if instant >= next_stall {
            if let Stamps::Burst { stall_ns, every_ns } = stamps {
                // Descheduled: nothing published, then every instant at once.
                std::thread::sleep(Duration::from_nanos(stall_ns));
                next_stall += every_ns;
            }
        }
        realtime::clock::WaitStrategy::Sleep.wait(instant);
        io.drain_commands(|c| {
            let _ = plant.receive_command(c);
        });
        io.serve_requests(&mut plant);
        plant.step(None, PERIOD_NS as f64 * 1e-9);
        seq += 1;
        let stamp_ns = match stamps {
            Stamps::Offset(d) => instant.saturating_add_signed(d),
            Stamps::Jump(d) if seq.is_multiple_of(2) => instant.saturating_add_signed(d),
            Stamps::Jump(d) => instant.saturating_add_signed(-d),
            Stamps::Burst { .. } => instant,
        };
        let out = plant.sample(Stamp { seq, stamp_ns });
        io.publish(&out);
        instant += PERIOD_NS;
    }
    println!("{seq}");
    Ok(())
}
