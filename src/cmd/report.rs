//! `aureole report`: summary.json and a self-contained report.html from a records directory,
//! and the drift check of docs/RESULTS.md.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::report::{self, RunInfo, Summary, headlines, html, results_md};

/// Report study records: every headline beside the paper's number, with a verdict.
///
/// Reads a records directory (one subdirectory per study: the shipped `studies/`, or what
/// `aureole reproduce --out DIR` wrote) and writes `summary.json` (every headline number under
/// a stable key, the paper's number, the verdict) and `report.html` (one self-contained file:
/// tables, verdicts and every figure embedded; opens offline). Verdict rules: an exact quantity
/// reproduces when it matches the paper's printed digits; an estimate when the 95% intervals
/// overlap; it *differs* when only the direction agrees. With --check-results FILE, checks the
/// generated tables and claim markers of a results document (docs/RESULTS.md) against the
/// records and fails on any drift; --write-results FILE regenerates its tables.
#[derive(clap::Args)]
pub struct Args {
    /// Records directory.
    #[arg(long, default_value = "studies")]
    pub records: PathBuf,
    /// Directory for report.html and summary.json (default: the records directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Check FILE's generated tables and claims against the records; exit non-zero on drift.
    #[arg(long, value_name = "FILE", conflicts_with = "write_results")]
    pub check_results: Option<PathBuf>,
    /// Regenerate FILE's generated tables from the records (claims are checked, not edited).
    #[arg(long, value_name = "FILE")]
    pub write_results: Option<PathBuf>,
    /// Replace an existing report.html and summary.json.
    #[arg(long)]
    pub force: bool,
}

/// The file `aureole reproduce` writes beside the studies: how each was run.
pub const RUNS_FILE: &str = "reproduce.json";

#[derive(serde::Serialize, serde::Deserialize)]
pub struct Runs {
    pub schema_version: u32,
    pub runs: BTreeMap<String, RunInfo>,
}

pub fn read_runs(records: &Path) -> Result<BTreeMap<String, RunInfo>> {
    let p = records.join(RUNS_FILE);
    if !p.exists() {
        return Ok(BTreeMap::new());
    }
    let bytes = datagen::tensorfile::read_bounded(&p, 1 << 20)?;
    let r: Runs = serde_json::from_slice(&bytes).with_context(|| format!("{}: not a reproduce record", p.display()))?;
    Ok(r.runs)
}

pub fn run(a: Args) -> Result<()> {
    if !a.records.is_dir() {
        bail!("{} is not a directory of study records (see `aureole reproduce --help`)", a.records.display());
    }
    let (all, not_run) = headlines::collect(&a.records, None)?;
    if all.is_empty() {
        bail!(
            "{} holds no finished study (expected subdirectories such as e8/ with summary.json)",
            a.records.display()
        );
    }
    if let Some(doc) = a.check_results.as_ref().or(a.write_results.as_ref()) {
        let text = std::fs::read_to_string(doc).with_context(|| format!("cannot read {}", doc.display()))?;
        let (new, drift) = results_md::regenerate(&text, &all)?;
        if a.write_results.is_some() && new != text {
            datagen::tensorfile::write_atomic(doc, new.as_bytes(), true)?;
            eprintln!("regenerated the tables of {}", doc.display());
        }
        let drift: Vec<_> =
            drift.into_iter().filter(|d| a.check_results.is_some() || !d.what.starts_with("generated block")).collect();
        for d in &drift {
            eprintln!("{}:{}: {}", doc.display(), d.line, d.what);
        }
        if !drift.is_empty() {
            bail!("{} disagrees with the records in {} ({} places)", doc.display(), a.records.display(), drift.len());
        }
        println!("{} agrees with the records in {}", doc.display(), a.records.display());
        return Ok(());
    }
    let out = a.out.clone().unwrap_or_else(|| a.records.clone());
    write(&a.records, &out, &all, not_run, a.force)
}

/// Write summary.json and report.html for `all` into `out`.
pub fn write(records: &Path, out: &Path, all: &[report::Headline], not_run: Vec<String>, force: bool) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let summary = Summary::new(records, all, not_run, read_runs(records)?);
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    let page = html::render(&summary, all, records)?;
    for (name, bytes) in [("summary.json", json.as_bytes()), ("report.html", page.as_bytes())] {
        let p = out.join(name);
        datagen::tensorfile::write_atomic(&p, bytes, force).map_err(|e| match e {
            datagen::DatagenError::Exists { .. } => {
                anyhow::anyhow!("{} exists (pass --force to replace it)", p.display())
            }
            e => e.into(),
        })?;
    }
    let counts: Vec<String> =
        summary.verdict_counts.iter().map(|(v, n)| format!("{} {n}", v.replace('_', " "))).collect();
    println!(
        "{} headlines ({}); wrote {} and {}",
        all.len(),
        counts.join(", "),
        out.join("summary.json").display(),
        out.join("report.html").display()
    );
    Ok(())
}
