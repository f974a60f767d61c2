//! `servod-experiment` (what `servoctl experiment` runs): runs one of the papers' experiments (a named,
//! versioned scenario of `experiments::scenarios`) in lockstep, in-process,
//! and writes its CSV, PNG figures and `report.md` to the output folder.
//!
//! `servoctl experiment --list` lists the scenarios. The table of the
//! paper's numbers beside the measured ones is printed at the end (or, with
//! `--json`, one JSON object with every row).

use anyhow::{bail, Context, Result};
use clap::Args;
use experiments::report::Report;
use experiments::scenarios::{self, RunOptions};
use std::io::IsTerminal;
use std::path::PathBuf;

/// Options of `experiment`.
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  servoctl experiment --list\n  servoctl experiment kermorgant2014-wall\n  servoctl experiment kermorgant2011-sweep --quick --out /tmp/sweep\n  servoctl experiment marchand1996-point --json\n\nOutputs go to experiments/<name>/ unless --out is given: <run>.csv (every logged signal), *.png (the paper's figures), report.md (paper vs measured)."
)]
pub struct ExperimentArgs {
    /// Scenario name (see --list).
    #[arg(required_unless_present = "list")]
    pub name: Option<String>,
    /// List the scenarios and exit.
    #[arg(long)]
    pub list: bool,
    /// Output folder (default: experiments/<name>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run the small sample used by the tests and CI instead of the full experiment.
    #[arg(long)]
    pub quick: bool,
    /// Worker threads of sweeps (default: the number of cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

/// A validated `experiment` command.
#[derive(Debug)]
pub enum ExperimentPlan {
    List,
    Run {
        name: &'static str,
        options: RunOptions,
    },
}

/// Checks the arguments: a known scenario name, at least one thread.
/// Most worker threads an experiment may use.
pub const MAX_THREADS: usize = 256;

pub fn plan(args: &ExperimentArgs) -> Result<ExperimentPlan> {
    if args.list {
        return Ok(ExperimentPlan::List);
    }
    let Some(name) = args.name.as_deref() else {
        bail!("give a scenario name, or --list");
    };
    let Some(s) = scenarios::find(name) else {
        return Err(client::rpc::Refused::local(format!(
            "unknown scenario {}; known: {} (servoctl experiment --list)",
            client::args::shorten(name),
            scenarios::names()
        ))
        .into());
    };
    if let Some(out) = &args.out {
        client::args::check_path(out, "--out")?;
    }
    let threads = match args.threads {
        Some(n) if !(1..=MAX_THREADS).contains(&n) => {
            return Err(client::rpc::Refused::local(format!(
                "--threads must be in 1..={MAX_THREADS}, got {n}"
            ))
            .into())
        }
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(2, |n| n.get()),
    };
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("experiments").join(s.name));
    Ok(ExperimentPlan::Run {
        name: s.name,
        options: RunOptions {
            quick: args.quick,
            out_dir,
            threads,
            progress: false,
        },
    })
}

/// Runs the plan and prints the result (text or JSON).
pub fn run(plan: &ExperimentPlan, json: bool) -> Result<()> {
    match plan {
        ExperimentPlan::List => {
            if json {
                let list: Vec<_> = scenarios::all()
                    .iter()
                    .map(|s| {
                        serde_json::json!({
                            "name": s.name,
                            "version": s.version,
                            "paper": s.paper,
                            "summary": s.summary,
                        })
                    })
                    .collect();
                println!("{}", serde_json::to_string_pretty(&list)?);
            } else {
                for s in scenarios::all() {
                    println!("{:<26} v{}  {}", s.name, s.version, s.summary);
                }
            }
            Ok(())
        }
        ExperimentPlan::Run { name, options } => {
            let s = scenarios::find(name).context("scenario vanished")?;
            let mut options = options.clone();
            options.progress = !json && std::io::stderr().is_terminal();
            if !json {
                eprintln!(
                    "running {} v{}{} → {}",
                    s.name,
                    s.version,
                    if options.quick { " (quick)" } else { "" },
                    options.out_dir.display()
                );
            }
            let report = s.run(&options)?;
            print_report(&report, &options, json)
        }
    }
}

fn print_report(r: &Report, o: &RunOptions, json: bool) -> Result<()> {
    if json {
        let rows: Vec<_> = r
            .comparisons
            .iter()
            .map(|c| {
                serde_json::json!({
                    "quantity": c.quantity,
                    "paper": c.paper,
                    "measured": c.measured,
                    "verdict": c.verdict.label(),
                    "note": c.note,
                })
            })
            .collect();
        let v = serde_json::json!({
            "scenario": r.scenario,
            "version": r.version,
            "quick": r.quick,
            "out_dir": o.out_dir.display().to_string(),
            "elapsed_s": r.elapsed_s,
            "figures": r.figures.iter().map(|f| f.file.clone()).collect::<Vec<_>>(),
            "csv": r.csv,
            "comparisons": rows,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("{} v{} — {}", r.scenario, r.version, r.title);
        print!("{}", r.comparison_table());
        println!(
            "wrote {} ({} figure(s), {} CSV) in {:.1} s",
            o.out_dir.join("report.md").display(),
            r.figures.len(),
            r.csv.len(),
            r.elapsed_s
        );
    }
    Ok(())
}
