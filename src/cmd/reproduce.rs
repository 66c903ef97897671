//! `aureole reproduce`: every study in one command, then the report.
//!
//! Each study runs as a child `aureole study …` process (its output in DIR/logs/). Studies
//! without timing fields run several at once, longest first; those that record times run
//! alone, so their times measure the study and not its neighbours. The deterministic records
//! are the same whatever the order or the number of jobs (every study is seeded).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use super::report::{RUNS_FILE, Runs, read_runs};
use crate::report::{RunInfo, headlines};

/// Reproduce every study (E1-E11, the heads), then write the report.
///
/// Runs each study into DIR/<study> (the layout of the shipped `studies/`), reusing finished
/// ones (and E7's finished training runs; interrupted runs resume), with one progress display
/// for the whole run. Studies that record times (E7-E10) run alone; the others run several at
/// once (--jobs). Then writes DIR/summary.json and DIR/report.html (see `aureole report`).
/// The full run takes about 11 minutes on 2 cores (docs/BENCHMARKS.md); --quick runs a reduced
/// but honest version in about 1.5 minutes: fewer scenes and one replicate for E8-E11, one budget
/// for E10, E7's paper and improved runs only, and the shipped head checkpoints (byte-identical
/// to a retrain, tests/cli.rs) instead of retraining them. Every quick output is labelled so.
#[derive(clap::Args)]
pub struct Args {
    /// Output directory (created; a directory not written by `aureole reproduce` is refused).
    #[arg(long, default_value = "reproduction")]
    pub out: PathBuf,
    /// Only these studies, comma-separated (e.g. e7,e10,e10-paper-prior). Default: all.
    #[arg(long, value_delimiter = ',', value_parser = study_name)]
    pub only: Vec<String>,
    /// The reduced version (a few minutes), labelled as such in every output.
    #[arg(long)]
    pub quick: bool,
    /// Studies run at once (default: one per two cores, at least 2).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub jobs: Option<u32>,
    /// Rerun studies that already finished in DIR (E7's finished training runs are still reused).
    #[arg(long)]
    pub force: bool,
    /// Let the studies that record times (E7-E10) share the machine with others: faster, but
    /// their timing fields then measure a loaded machine. By default each runs alone.
    #[arg(long)]
    pub share_timed: bool,
}

fn study_name(s: &str) -> Result<String, String> {
    match headlines::StudyDir::get(s) {
        Some(_) => Ok(s.to_string()),
        None => Err(format!(
            "unknown study {s:?}; known: {}",
            headlines::STUDIES.iter().map(|s| s.dir).collect::<Vec<_>>().join(", ")
        )),
    }
}

/// One study of the plan: its `aureole study` arguments and its cost on 2 cores (seconds,
/// measured; only the progress display's estimate uses them).
struct Job {
    dir: &'static str,
    args: Vec<String>,
    seconds: f64,
    /// Head checkpoints a quick run copies in instead of training them.
    reuse_heads: &'static [&'static str],
    /// The study records times (training seconds, inference throughput, batch medians): it
    /// runs alone, so another study's load does not enter its records.
    timed: bool,
    note: String,
}

const PAPER_PRIOR: &str = "checkpoints/prior-paper.safetensors";
const FUTURE_HEADS: &[&str] = &[
    "future-teacher.safetensors",
    "future-teacher.curve.csv",
    "future-student-distilled.safetensors",
    "future-student-distilled.curve.csv",
    "future-student-hard.safetensors",
    "future-student-hard.curve.csv",
];
const CF_HEAD: &[&str] = &["counterfactual.safetensors", "counterfactual.curve.csv"];

/// The repository file `rel` (the working directory first, then the source tree this binary
/// was built from).
fn repo_file(rel: &str) -> Result<PathBuf> {
    let here = PathBuf::from(rel);
    if here.exists() {
        return Ok(here);
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    if built.exists() {
        return Ok(built);
    }
    bail!("{rel} not found (run from the repository root)")
}

fn plan(quick: bool) -> Result<Vec<Job>> {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<String>>();
    let paper = repo_file(PAPER_PRIOR)?.display().to_string();
    let pp = ["--checkpoint", paper.as_str()];
    let mut jobs = Vec::new();
    let mut job = |dir: &'static str,
                   full: Vec<String>,
                   quick_extra: &[&str],
                   secs: (f64, f64),
                   heads: &'static [&'static str],
                   quick_note: &str| {
        let mut args = full;
        if quick {
            args.extend(s(quick_extra));
        }
        let reduced = quick && (!quick_extra.is_empty() || !heads.is_empty());
        let note = if reduced {
            format!("QUICK (reduced): {quick_note}. Command: aureole {}", args.join(" "))
        } else {
            format!("Full protocol. Command: aureole {}", args.join(" "))
        };
        let timed = matches!(dir, "e7" | "e8" | "e8-paper-prior" | "e9" | "e9-paper-prior" | "e10" | "e10-paper-prior");
        jobs.push(Job {
            dir,
            args,
            seconds: if quick { secs.1 } else { secs.0 },
            reuse_heads: if quick { heads } else { &[] },
            timed,
            note,
        });
    };
    let st = |name: &str, extra: &[&str]| -> Vec<String> {
        [vec!["study".to_string(), name.to_string()], s(extra)].concat()
    };
    job("e1", st("e1", &[]), &[], (1.0, 1.0), &[], "");
    job("e1-pan", st("e1", &["--pan"]), &[], (1.0, 1.0), &[], "");
    job("e2", st("e2", &[]), &[], (1.0, 1.0), &[], "");
    job("e2-pan", st("e2", &["--pan"]), &[], (1.0, 1.0), &[], "");
    job("e3", st("e3", &[]), &[], (1.0, 1.0), &[], "");
    job("e4", st("e4", &[]), &[], (3.0, 3.0), &[], "");
    job("e5", st("e5", &[]), &[], (1.0, 1.0), &[], "");
    job("e6", st("e6", &[]), &[], (1.0, 1.0), &[], "");
    job(
        "e7",
        st("e7", &[]),
        &["--quick"],
        (235.0, 50.0),
        &[],
        "the paper and improved runs only (no scaling or width sweep)",
    );
    let e8q = ["--scenes", "100-103", "--replicates", "1"];
    job("e8", st("e8", &[]), &e8q, (7.0, 2.0), &[], "scenes 100-103, 1 replicate");
    job("e8-paper-prior", st("e8", &pp), &e8q, (7.0, 2.0), &[], "scenes 100-103, 1 replicate");
    let e9q = ["--scenes", "300-303", "--replicates", "1"];
    job("e9", st("e9", &[]), &e9q, (5.0, 1.5), &[], "scenes 300-303, 1 replicate");
    job("e9-paper-prior", st("e9", &pp), &e9q, (5.0, 1.5), &[], "scenes 300-303, 1 replicate");
    let e10q = ["--scenes", "400-403", "--replicates", "1", "--budgets", "2"];
    job("e10", st("e10", &[]), &e10q, (130.0, 9.0), &[], "scenes 400-403, 1 replicate, budget 2 only");
    let e10pp = [&pp[..], &["--budgets", "2"]].concat();
    job("e10-paper-prior", st("e10", &e10pp), &e10q[..4], (66.0, 9.0), &[], "scenes 400-403, 1 replicate");
    job("e11", st("e11", &[]), &["--scenes", "600-601"], (2.0, 1.0), &[], "scenes 600-601");
    job("ft", st("ft", &[]), &[], (200.0, 2.0), FUTURE_HEADS, "the shipped head checkpoints evaluated, not retrained");
    job("cf", st("cf", &[]), &[], (70.0, 4.0), CF_HEAD, "the shipped head checkpoint evaluated, not retrained");
    job("sphere-counts", st("sphere-counts", &[]), &[], (45.0, 45.0), &[], "");
    Ok(jobs)
}

struct Running {
    job: usize,
    child: Child,
    started: Instant,
}

pub fn run(a: Args) -> Result<()> {
    let out = a.out.clone();
    let existing = read_runs(&out)?;
    if out.exists() && !out.join(RUNS_FILE).exists() && std::fs::read_dir(&out)?.next().is_some() && !a.force {
        bail!(
            "{} exists and was not written by `aureole reproduce`; choose another --out (or pass --force)",
            out.display()
        );
    }
    std::fs::create_dir_all(out.join("logs")).with_context(|| format!("cannot create {}", out.display()))?;
    let mut jobs = plan(a.quick)?;
    if !a.only.is_empty() {
        jobs.retain(|j| a.only.iter().any(|o| o == j.dir));
    }
    // A study finished in DIR is reused; a reduced (--quick) one is refused for a full run
    // rather than silently mixed in (a report must not present quick numbers as full).
    let mut todo = Vec::new();
    let mut runs: BTreeMap<String, RunInfo> = existing.clone();
    for (k, j) in jobs.iter().enumerate() {
        let done = headlines::StudyDir::get(j.dir).is_some_and(|s| out.join(j.dir).join(s.done_file).exists());
        match existing.get(j.dir) {
            // A full result serves a quick run too; a reduced one never serves a full run.
            Some(r) if done && !a.force && r.quick && !a.quick => bail!(
                "{}/{} holds a --quick run; pass --force to replace it with the full one, or use another --out",
                out.display(),
                j.dir
            ),
            Some(_) if done && !a.force => eprintln!("{}: finished in {}, reused", j.dir, out.display()),
            _ => todo.push(k),
        }
    }
    let jobs_at_once =
        a.jobs.map_or_else(|| std::thread::available_parallelism().map_or(2, |n| (n.get() / 2).max(2)), |n| n as usize);
    // Longest first: the wall time is then close to max(longest, total / jobs).
    todo.sort_by(|&x, &y| jobs[y].seconds.total_cmp(&jobs[x].seconds));
    let total: f64 = todo.iter().map(|&k| jobs[k].seconds).sum();
    let pb = indicatif::ProgressBar::new((total * 10.0).round().max(1.0) as u64);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "reproduce [{bar:40}] {percent:>3}% {msg}\n          elapsed {elapsed_precise}, about {eta_precise} left",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    let exe = std::env::current_exe().context("cannot find this executable to run the studies")?;
    let t0 = Instant::now();
    let (mut queue, mut running, mut finished_cost, mut failed) =
        (todo.clone(), Vec::<Running>::new(), 0.0, Vec::new());
    let mut finished = 0usize;
    queue.reverse(); // pop() takes the longest first
    while !queue.is_empty() || !running.is_empty() {
        while running.len() < jobs_at_once && failed.is_empty() {
            // A timed study starts only on an idle machine and holds it; the untimed ones
            // share it (longest first). Untimed studies go first so the timed ones end alone.
            let alone = |k: usize| jobs[k].timed && !a.share_timed;
            if running.iter().any(|r| alone(r.job)) {
                break;
            }
            let pick = queue
                .iter()
                .rposition(|&k| !alone(k))
                .or_else(|| running.is_empty().then(|| queue.len().checked_sub(1)).flatten());
            let Some(at) = pick else { break };
            let k = queue.remove(at);
            let j = &jobs[k];
            let dir = out.join(j.dir);
            std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            for f in j.reuse_heads {
                let (from, to) = (repo_file(&format!("checkpoints/heads/{f}"))?, dir.join(f));
                if !to.exists() {
                    std::fs::copy(&from, &to)
                        .with_context(|| format!("cannot copy {} to {}", from.display(), to.display()))?;
                }
            }
            let mut args = j.args.clone();
            args.extend(["--out".to_string(), dir.display().to_string()]);
            // Every study but E7 refuses to replace its outputs without --force; here they are
            // ours (DIR was written by reproduce) and unfinished or to be rerun. E7 resumes and
            // reuses its training runs, and retrains them only when the user asks.
            if j.dir != "e7" || a.force {
                args.push("--force".into());
            }
            let log = std::fs::File::create(out.join("logs").join(format!("{}.log", j.dir)))?;
            let child = Command::new(&exe)
                .args(&args)
                .stdin(Stdio::null())
                .stdout(log.try_clone()?)
                .stderr(log)
                .spawn()
                .with_context(|| format!("cannot start {} {}", exe.display(), args.join(" ")))?;
            running.push(Running { job: k, child, started: Instant::now() });
        }
        std::thread::sleep(Duration::from_millis(200));
        let mut k = 0;
        while k < running.len() {
            if let Some(status) = running[k].child.try_wait()? {
                let r = running.swap_remove(k);
                let j = &jobs[r.job];
                finished_cost += j.seconds;
                finished += 1;
                let secs = r.started.elapsed().as_secs_f64();
                if status.success() {
                    say(&pb, format!("{:>16}: done in {secs:.1} s", j.dir));
                    if a.quick && j.note.starts_with("QUICK") {
                        label_quick(&out.join(j.dir), &j.note)?;
                    }
                    runs.insert(
                        j.dir.to_string(),
                        RunInfo { quick: a.quick && j.note.starts_with("QUICK"), description: j.note.clone() },
                    );
                    save_runs(&out, &runs)?;
                } else {
                    say(
                        &pb,
                        format!(
                            "{:>16}: FAILED ({status}); log: {}",
                            j.dir,
                            out.join("logs").join(format!("{}.log", j.dir)).display()
                        ),
                    );
                    failed.push(j.dir);
                }
            } else {
                k += 1;
            }
        }
        let partial: f64 =
            running.iter().map(|r| r.started.elapsed().as_secs_f64().min(0.95 * jobs[r.job].seconds)).sum();
        pb.set_position(((finished_cost + partial) * 10.0) as u64);
        let names: Vec<&str> = running.iter().map(|r| jobs[r.job].dir).collect();
        pb.set_message(format!("{finished}/{} studies; running {}", todo.len(), names.join(", ")));
    }
    pb.finish_and_clear();
    if !failed.is_empty() {
        bail!(
            "{} failed (their logs are in {}); the others' records are kept",
            failed.join(", "),
            out.join("logs").display()
        );
    }
    eprintln!("{} studies in {:.1} s", todo.len(), t0.elapsed().as_secs_f64());
    let (all, not_run) = headlines::collect(&out, None)?;
    super::report::write(&out, &out, &all, not_run, true)?;
    println!("open {} in a browser", out.join("report.html").display());
    Ok(())
}

/// A line above the progress bar, or on stderr when the bar is hidden (not a terminal).
fn say(pb: &indicatif::ProgressBar, line: String) {
    if pb.is_hidden() {
        eprintln!("{line}");
    } else {
        pb.println(line);
    }
}

/// Marks a quick study's outputs: a QUICK-RUN.txt beside them and a first line in its tables.
fn label_quick(dir: &Path, note: &str) -> Result<()> {
    datagen::tensorfile::write_atomic(&dir.join("QUICK-RUN.txt"), format!("{note}\n").as_bytes(), true)?;
    for table in ["table.md", "e7.md"] {
        let p = dir.join(table);
        if p.exists() {
            let md = std::fs::read_to_string(&p)?;
            if !md.starts_with("**QUICK") {
                datagen::tensorfile::write_atomic(&p, format!("**{note}**\n\n{md}").as_bytes(), true)?;
            }
        }
    }
    Ok(())
}

fn save_runs(out: &Path, runs: &BTreeMap<String, RunInfo>) -> Result<()> {
    let r = Runs { schema_version: 1, runs: runs.clone() };
    datagen::tensorfile::write_atomic(
        &out.join(RUNS_FILE),
        (serde_json::to_string_pretty(&r)? + "\n").as_bytes(),
        true,
    )?;
    Ok(())
}
