//! What an experiment writes: CSV tables of every logged signal and a
//! `report.md` that sets the paper's numbers beside the measured ones.
//!
//! A `Table` is a named set of f64 columns (one row per logged tick, or one
//! row per servoing in a sweep). A `Report` is the structured result of a
//! scenario: its set-up, the comparison rows (paper vs measured, with a
//! verdict and the reason for any difference), the figures and the CSVs it
//! wrote; `Report::write_markdown` renders it.

use anyhow::Context;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Columns of f64 values, written as CSV (header line, then one line per row).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    pub fn new<S: AsRef<str>>(columns: &[S]) -> Self {
        Self {
            columns: columns.iter().map(|c| c.as_ref().to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends one row; it must have one value per column.
    pub fn push(&mut self, row: Vec<f64>) {
        debug_assert_eq!(row.len(), self.columns.len(), "row width");
        self.rows.push(row);
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Index of a column by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The values of one column (empty when unknown).
    pub fn column(&self, name: &str) -> Vec<f64> {
        match self.index(name) {
            Some(i) => self.rows.iter().map(|r| r[i]).collect(),
            None => Vec::new(),
        }
    }

    /// Writes the table as CSV: full precision, `nan` for missing values.
    pub fn write_csv(&self, path: &Path) -> anyhow::Result<()> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let mut w = std::io::BufWriter::new(file);
        writeln!(w, "{}", self.columns.join(","))?;
        let mut line = String::new();
        for row in &self.rows {
            line.clear();
            for (k, v) in row.iter().enumerate() {
                if k > 0 {
                    line.push(',');
                }
                if v.is_finite() {
                    write!(line, "{v}")?;
                } else {
                    line.push_str("nan");
                }
            }
            writeln!(w, "{line}")?;
        }
        w.flush()?;
        Ok(())
    }
}

/// How a measured value compares with the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Same claim holds, or the number is within the stated tolerance.
    Reproduced,
    /// Same qualitative behaviour, different number (explained in the note).
    Partly,
    /// The claim does not hold in this simulation (explained in the note).
    NotReproduced,
    /// The paper gives no number (measured value for the record).
    NoPaperValue,
}

impl Verdict {
    /// `Reproduced` when the paper's claim holds, `NotReproduced` otherwise.
    pub fn reproduced_if(holds: bool) -> Self {
        Self::reproduced_or(holds, Self::NotReproduced)
    }

    /// `Reproduced` when the paper's claim holds, `otherwise` when it does not.
    pub fn reproduced_or(holds: bool, otherwise: Self) -> Self {
        if holds {
            Self::Reproduced
        } else {
            otherwise
        }
    }

    /// `Reproduced` when the claim holds, `Partly` when only `partly` does,
    /// `NotReproduced` otherwise.
    pub fn graded(holds: bool, partly: bool) -> Self {
        match (holds, partly) {
            (true, _) => Self::Reproduced,
            (false, true) => Self::Partly,
            (false, false) => Self::NotReproduced,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Self::Reproduced => "reproduced",
            Self::Partly => "partly",
            Self::NotReproduced => "not reproduced",
            Self::NoPaperValue => "—",
        }
    }
}

/// One line of the paper-vs-measured table.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub quantity: String,
    pub paper: String,
    pub measured: String,
    pub verdict: Verdict,
    /// Where and why the numbers differ (empty when they agree).
    pub note: String,
}

impl Comparison {
    pub fn new(
        quantity: impl Into<String>,
        paper: impl Into<String>,
        measured: impl Into<String>,
        verdict: Verdict,
        note: impl Into<String>,
    ) -> Self {
        Self {
            quantity: quantity.into(),
            paper: paper.into(),
            measured: measured.into(),
            verdict,
            note: note.into(),
        }
    }
}

/// A PNG the scenario wrote, with its caption.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub file: String,
    pub caption: String,
}

/// The result of one scenario run.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub scenario: String,
    pub version: u32,
    pub title: String,
    pub paper: String,
    pub quick: bool,
    /// The command that reproduces the run.
    pub command: String,
    /// What was simulated (one bullet each).
    pub setup: Vec<String>,
    pub comparisons: Vec<Comparison>,
    pub figures: Vec<Figure>,
    /// CSV files written beside the report.
    pub csv: Vec<String>,
    /// What is not reproduced and why, or other remarks.
    pub notes: Vec<String>,
    /// Wall-clock time of the run, s.
    pub elapsed_s: f64,
}

impl Report {
    pub fn new(scenario: &str, version: u32, title: &str, paper: &str, quick: bool) -> Self {
        let command = if quick {
            format!("servoctl experiment {scenario} --quick")
        } else {
            format!("servoctl experiment {scenario}")
        };
        Self {
            scenario: scenario.into(),
            version,
            title: title.into(),
            paper: paper.into(),
            quick,
            command,
            setup: Vec::new(),
            comparisons: Vec::new(),
            figures: Vec::new(),
            csv: Vec::new(),
            notes: Vec::new(),
            elapsed_s: 0.0,
        }
    }

    pub fn compare(&mut self, c: Comparison) {
        self.comparisons.push(c);
    }

    pub fn figure(&mut self, file: &str, caption: &str) {
        self.figures.push(Figure {
            file: file.into(),
            caption: caption.into(),
        });
    }

    /// Writes `table` as `<dir>/<name>` and records it.
    pub fn write_csv(&mut self, dir: &Path, name: &str, table: &Table) -> anyhow::Result<()> {
        table.write_csv(&dir.join(name))?;
        self.csv.push(name.into());
        Ok(())
    }

    /// The paper-vs-measured table in Markdown.
    pub fn comparison_table(&self) -> String {
        let mut s = String::new();
        s.push_str("| quantity | paper | measured | verdict | where / why they differ |\n");
        s.push_str("|---|---|---|---|---|\n");
        for c in &self.comparisons {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                cell(&c.quantity),
                cell(&c.paper),
                cell(&c.measured),
                c.verdict.label(),
                cell(&c.note)
            );
        }
        s
    }

    /// The whole report in Markdown.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# {} — {} (v{})\n",
            self.scenario, self.title, self.version
        );
        let _ = writeln!(s, "Paper: {}\n", self.paper);
        let _ = writeln!(s, "Command: `{}`", self.command);
        if self.quick {
            s.push_str("\n**Quick form**: a small sample of the full run (tests and CI).\n");
        }
        let _ = writeln!(s, "\nWall-clock time: {:.1} s\n", self.elapsed_s);
        s.push_str("## What was simulated\n\n");
        for line in &self.setup {
            let _ = writeln!(s, "- {line}");
        }
        s.push_str("\n## Paper vs measured\n\n");
        s.push_str(&self.comparison_table());
        if !self.figures.is_empty() {
            s.push_str("\n## Figures\n\n");
            for f in &self.figures {
                let _ = writeln!(s, "![{}]({})\n\n*{}*\n", f.caption, f.file, f.caption);
            }
        }
        if !self.notes.is_empty() {
            s.push_str("## Notes: what differs and why\n\n");
            for n in &self.notes {
                let _ = writeln!(s, "- {n}");
            }
        }
        if !self.csv.is_empty() {
            s.push_str("\n## Data\n\nCSV files (not committed; rerun the command):");
            for c in &self.csv {
                let _ = write!(s, " `{c}`");
            }
            s.push('\n');
        }
        s
    }

    /// Writes `<dir>/report.md`.
    pub fn write_markdown(&self, dir: &Path) -> anyhow::Result<PathBuf> {
        let path = dir.join("report.md");
        std::fs::write(&path, self.markdown())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(path)
    }
}

/// A Markdown table cell: no line breaks, pipes escaped.
fn cell(s: &str) -> String {
    s.replace('\n', " ").replace('|', "\\|")
}

/// Formats a value with `digits` decimals, or "—" when not finite.
pub fn fmt(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "—".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_round_trips_through_csv_text() {
        let mut t = Table::new(&["t_s", "q1"]);
        t.push(vec![0.0, 1.5]);
        t.push(vec![0.01, f64::NAN]);
        let dir = std::env::temp_dir().join(format!("report-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("t.csv");
        t.write_csv(&path).expect("write");
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(text, "t_s,q1\n0,1.5\n0.01,nan\n", "CSV text");
        assert_eq!(t.column("q1")[0], 1.5, "column lookup");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_markdown_table_escapes_pipes_and_shows_the_verdict() {
        let mut r = Report::new("x", 1, "title", "paper", true);
        r.compare(Comparison::new("a|b", "1", "2", Verdict::Partly, "why"));
        let md = r.markdown();
        assert!(md.contains("| a\\|b | 1 | 2 | partly | why |"), "{md}");
        assert!(md.contains("--quick"), "quick command shown: {md}");
    }
}
