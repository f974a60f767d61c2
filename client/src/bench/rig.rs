//! The pair a benchmark starts: `servod` and `viper-sim` on a private
//! namespace in real-time mode, with the pass-through real-time options,
//! the plant's target chosen by `--points`, and the plant's run report
//! (`viper-sim --latency-out`) read back when it stops.
//!
//! The children live in their own process group (a terminal Ctrl-C reaches
//! only `servoctl`) and get SIGTERM if `servoctl` dies. Dropping the `Rig`
//! stops what still runs: SIGTERM, a grace time, then SIGKILL.

use anyhow::{anyhow, Context, Result};
use sim_plant::run::{PlantRunReport, RUN_REPORT_FORMAT};
use sim_plant::{PlantConfig, TargetLayout};
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How long a child gets between SIGTERM and SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(3);

/// Real-time options passed to both processes (and used by the bare loop).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtArgs {
    pub priority: Option<i32>,
    pub cpu: Option<usize>,
    pub lock_memory: bool,
    pub spin_us: Option<u64>,
}

impl RtArgs {
    /// The flags, as both `servod` and `viper-sim` spell them.
    pub fn flags(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(p) = self.priority {
            v.extend(["--rt-priority".to_string(), p.to_string()]);
        }
        if let Some(c) = self.cpu {
            v.extend(["--cpu".to_string(), c.to_string()]);
        }
        if self.lock_memory {
            v.push("--lock-memory".to_string());
        }
        if let Some(s) = self.spin_us {
            v.extend(["--spin-us".to_string(), s.to_string()]);
        }
        v
    }
}

/// The plant's scene for `--points N`: the default square for 4 (or none),
/// a rows × cols grid when N factors with both sides ≥ 2 (the squarest
/// one), a ring of N points otherwise.
pub fn plant_config(points: Option<usize>) -> PlantConfig {
    let mut cfg = PlantConfig::default();
    let Some(n) = points else {
        return cfg;
    };
    if n == 4 {
        cfg.target.layout = TargetLayout::Square;
        return cfg;
    }
    let rows = (2..=n)
        .take_while(|r| r * r <= n)
        .filter(|r| n % r == 0)
        .last();
    match rows {
        Some(rows) => {
            cfg.target.layout = TargetLayout::Grid;
            cfg.target.rows = rows;
            cfg.target.cols = n / rows;
        }
        None => {
            cfg.target.layout = TargetLayout::Ring;
            cfg.target.n_points = n;
        }
    }
    cfg
}

struct Proc {
    name: &'static str,
    child: Child,
    log: PathBuf,
}

/// The started children, in start order.
#[derive(Default)]
pub struct Rig {
    procs: Vec<Proc>,
}

impl Rig {
    /// Starts `path args…`, stdout and stderr into `log`.
    pub fn spawn(
        &mut self,
        name: &'static str,
        path: &Path,
        args: &[String],
        log: PathBuf,
    ) -> Result<u32> {
        let out = File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
        let err = out.try_clone().context("cannot duplicate the log file")?;
        let mut command = Command::new(path);
        command
            .args(args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0);
        // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
        unsafe {
            command.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        let child = command
            .spawn()
            .with_context(|| format!("cannot start {name} ({})", path.display()))?;
        let pid = child.id();
        tracing::info!(name, pid, log = %log.display(), "started");
        self.procs.push(Proc { name, child, log });
        Ok(pid)
    }

    /// Fails when a child has exited, quoting the end of its log.
    pub fn check_alive(&mut self) -> Result<()> {
        for p in &mut self.procs {
            if let Some(status) = p.child.try_wait().context("cannot poll a child")? {
                return Err(anyhow!(
                    "{} exited early ({status}); end of {}:\n{}",
                    p.name,
                    p.log.display(),
                    log_tail(&p.log, 15)
                ));
            }
        }
        Ok(())
    }

    /// Sends `signal` to the child called `name`.
    pub fn signal(&self, name: &str, signal: libc::c_int) -> Result<()> {
        let p = self
            .procs
            .iter()
            .find(|p| p.name == name)
            .ok_or_else(|| anyhow!("no child called {name}"))?;
        // SAFETY: kill(2) on the pid of a child we have not reaped yet.
        if unsafe { libc::kill(p.child.id() as libc::pid_t, signal) } != 0 {
            return Err(anyhow!(
                "cannot signal {name}: {}",
                std::io::Error::last_os_error()
            ));
        }
        Ok(())
    }

    /// Stops the child called `name`: SIGTERM, up to `STOP_GRACE`, SIGKILL.
    pub fn stop(&mut self, name: &str) -> Option<ExitStatus> {
        let i = self.procs.iter().position(|p| p.name == name)?;
        let mut p = self.procs.remove(i);
        stop_one(&mut p)
    }

    /// Stops every child still running, in start order.
    pub fn stop_all(&mut self) {
        for mut p in self.procs.drain(..) {
            stop_one(&mut p);
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        self.stop_all();
    }
}

fn stop_one(p: &mut Proc) -> Option<ExitStatus> {
    if let Ok(Some(status)) = p.child.try_wait() {
        return Some(status);
    }
    // SAFETY: kill(2) on the pid of a child we have not reaped yet.
    unsafe { libc::kill(p.child.id() as libc::pid_t, libc::SIGTERM) };
    let deadline = Instant::now() + STOP_GRACE;
    loop {
        match p.child.try_wait() {
            Ok(Some(status)) => return Some(status),
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
            _ => {
                eprintln!(
                    "warning: {} ignored SIGTERM for {} s; killing it",
                    p.name,
                    STOP_GRACE.as_secs()
                );
                let _ = p.child.kill();
                return p.child.wait().ok();
            }
        }
    }
}

/// The last `n` lines of a log file.
pub fn log_tail(path: &Path, n: usize) -> String {
    match std::fs::read_to_string(path) {
        Ok(text) => {
            let lines: Vec<&str> = text.lines().collect();
            let tail = lines[lines.len().saturating_sub(n)..].join("\n");
            if tail.is_empty() {
                "(empty)".to_string()
            } else {
                tail
            }
        }
        Err(e) => format!("(cannot read: {e})"),
    }
}

/// Reads the report `viper-sim --latency-out` wrote.
pub fn read_plant_report(path: &Path) -> Result<PlantRunReport> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("viper-sim wrote no run report at {}", path.display()))?;
    let report: PlantRunReport = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a viper-sim run report", path.display()))?;
    if report.format != RUN_REPORT_FORMAT {
        return Err(anyhow!(
            "{}: format {:?}, expected {RUN_REPORT_FORMAT:?} (rebuild viper-sim and servoctl together)",
            path.display(),
            report.format
        ));
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_choose_the_square_a_grid_or_a_ring() {
        assert_eq!(plant_config(None), PlantConfig::default(), "default scene");
        assert_eq!(plant_config(Some(4)).target.point_count(), 4, "square");
        let g = plant_config(Some(12)).target;
        assert_eq!(
            (g.layout, g.rows, g.cols),
            (TargetLayout::Grid, 3, 4),
            "12 = 3 × 4, the squarest grid"
        );
        let r = plant_config(Some(7)).target;
        assert_eq!(
            (r.layout, r.point_count()),
            (TargetLayout::Ring, 7),
            "a prime count is a ring"
        );
        for n in 1..=16 {
            assert_eq!(
                plant_config(Some(n)).target.point_count(),
                n,
                "--points {n} gives {n} points"
            );
        }
    }

    #[test]
    fn rt_flags_are_spelled_like_servod_and_viper_sim_spell_them() {
        let f = RtArgs {
            priority: Some(80),
            cpu: Some(1),
            lock_memory: true,
            spin_us: Some(50),
        }
        .flags();
        assert_eq!(
            f,
            [
                "--rt-priority",
                "80",
                "--cpu",
                "1",
                "--lock-memory",
                "--spin-us",
                "50"
            ],
            "pass-through flags"
        );
        assert!(RtArgs::default().flags().is_empty(), "nothing asked");
    }
}
