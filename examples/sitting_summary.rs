//! The summary of one `benches/sitting.sh` run (docs/BENCHMARKS.md, "Issue 15 in one
//! sitting"): each of issue 15's speed goals beside what that sitting measured, read from its
//! raw outputs, with every round's value and the median over rounds or pairs. Prints Markdown.
//!
//! ```bash
//! benches/sitting.sh target/sitting        # runs this at the end, writing summary.md
//! cargo run --release --example sitting_summary -- target/sitting
//! ```

use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Issue 15's goals, as the issue states them.
const BATCH_OF_NUMPY: f64 = 1.0 / 40.0;
const SPHERE_TESTS_PER_S: f64 = 5e8;
const PRIOR_EVALUATIONS_PER_S: f64 = 12e6;
const TWO_CORE_SPEEDUP: f64 = 1.8;
const SPEEDUP_FROM_RECEIVERS: u64 = 65_536;
const BYTES_PER_GLOBAL_FACT: f64 = 16.0;

/// The studies' median (upper median for an even count, NaN for none), over a borrowed slice:
/// one definition of "median" for the studies and the sittings.
fn median(v: &[f64]) -> f64 {
    renderer::studies::median(v.to_vec())
}

/// The smallest and largest of `v` (`(inf, -inf)` for none).
fn range(v: &[f64]) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)))
}

fn read(dir: &Path, name: &str) -> Result<String> {
    let p: PathBuf = dir.join(name);
    std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))
}

/// The number after `key` on `line` (e.g. `median   232.1 us` with key `median`).
fn after(line: &str, key: &str) -> Option<f64> {
    let mut words = line.split_whitespace();
    words.by_ref().find(|w| *w == key)?;
    words.next()?.parse().ok()
}

/// `(bench name, median elements per second)` of every criterion benchmark in `text`.
fn criterion_throughputs(text: &str) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let mut name = String::new();
    for line in text.lines() {
        let first = line.split_whitespace().next().unwrap_or("");
        let starts_name = !line.starts_with(char::is_whitespace)
            && !first.is_empty()
            && !["Benchmarking", "Warning:", "Found", "Gnuplot"].contains(&first)
            && first.contains('/');
        if starts_name {
            name = first.to_string();
        }
        if let Some(rest) = line.trim_start().strip_prefix("thrpt:")
            && !rest.contains('%')
        {
            // [low unit median unit high unit]
            let w: Vec<&str> = rest.trim().trim_matches(['[', ']']).split_whitespace().collect();
            if let (Some(v), Some(unit)) = (w.get(2).and_then(|v| v.parse::<f64>().ok()), w.get(3)) {
                let scale = match unit.trim_end_matches("elem/s") {
                    "G" => 1e9,
                    "M" => 1e6,
                    "K" => 1e3,
                    _ => 1.0,
                };
                out.push((name.clone(), v * scale));
            }
        }
    }
    out
}

struct Rounds {
    /// Per round: NumPy `cert-const` and `v2-const` medians (us), if the anchor ran.
    numpy: Vec<Option<(f64, f64)>>,
    /// Per round: the interleaved pass's median (us) by `e10/<method>/n<k>`.
    batch: Vec<BTreeMap<String, f64>>,
    /// Per round: sphere tests per second by oracle path.
    oracle: Vec<BTreeMap<String, f64>>,
    /// Per round: evaluations per second by prior bench.
    prior: Vec<BTreeMap<String, f64>>,
}

fn rounds(dir: &Path) -> Result<Rounds> {
    let mut r = Rounds { numpy: vec![], batch: vec![], oracle: vec![], prior: vec![] };
    for k in 1.. {
        if !dir.join(format!("batch-{k}.txt")).exists() {
            break;
        }
        let anchor = read(dir, &format!("anchor-{k}.txt"))?;
        let pick = |variant: &str| {
            anchor.lines().find(|l| l.split_whitespace().next() == Some(variant)).and_then(|l| after(l, "median"))
        };
        r.numpy.push(pick("cert-const").zip(pick("v2-const")));
        let batch = read(dir, &format!("batch-{k}.txt"))?;
        r.batch.push(
            batch
                .lines()
                .filter(|l| l.trim_start().starts_with("e10/") && l.contains("median"))
                .filter_map(|l| Some((l.split_whitespace().next()?.to_string(), after(l, "median")?)))
                .collect(),
        );
        let oracle = read(dir, &format!("oracle-{k}.txt"))?;
        r.oracle.push(
            oracle
                .lines()
                .filter(|l| l.contains("sphere tests/s"))
                .filter_map(|l| {
                    let name = l.split("exact").next()?.trim().to_string();
                    Some((name, after(l, "exact:")?))
                })
                .collect(),
        );
        r.prior.push(criterion_throughputs(&read(dir, &format!("prior-{k}.txt"))?).into_iter().collect());
    }
    if r.batch.is_empty() {
        bail!("{} holds no batch-1.txt: run benches/sitting.sh first", dir.display());
    }
    Ok(r)
}

fn verdict(met: bool) -> &'static str {
    if met { "**met**" } else { "**not met**" }
}

fn per_round(values: &[f64], fmt: impl Fn(f64) -> String) -> String {
    values.iter().map(|&v| fmt(v)).collect::<Vec<_>>().join(", ")
}

/// One row of the goals table: every round's value, their median, and where the issue sets a
/// goal, whether the median meets it.
fn goal_row(
    s: &mut String,
    item: u8,
    goal: &str,
    values: &[f64],
    fmt: impl Fn(f64) -> String,
    meets: Option<&dyn Fn(f64) -> bool>,
) -> std::fmt::Result {
    let m = median(values);
    let v = meets.map_or("", |f| verdict(f(m)));
    writeln!(s, "| {item} | {goal} | {} | {} | {v} |", per_round(values, &fmt), fmt(m))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [dir] = args.as_slice() else {
        bail!("usage: sitting_summary OUT_DIR (the directory benches/sitting.sh wrote)");
    };
    print!("{}", summary(Path::new(dir))?);
    Ok(())
}

/// The Markdown summary of the sitting in `dir`.
fn summary(dir: &Path) -> Result<String> {
    let r = rounds(dir)?;
    let mut s = String::new();
    writeln!(s, "# One sitting of issue 15's measurements\n")?;
    writeln!(s, "Machine and commit (`machine.txt`):\n\n```\n{}```\n", read(dir, "machine.txt")?)?;
    writeln!(s, "Steps and their start times (`steps.txt`):\n\n```\n{}```\n", read(dir, "steps.txt")?)?;
    let n = r.batch.len();
    writeln!(s, "Per round: {n} rounds, values in round order, then the median.\n")?;
    writeln!(s, "| item | goal | measured (rounds) | median | |\n|---|---|---|---|---|")?;

    // Items 1 and 2: the 320-receiver E10 batch.
    let batch = |m: &str, k: usize| -> Vec<f64> {
        r.batch.iter().filter_map(|b| b.get(&format!("e10/{m}/n{k}")).copied()).collect()
    };
    let us = |v: f64| format!("{v:.0} us");
    let ratio = |v: f64| format!("{v:.3}");
    let (elim, guard) = (batch("certificate_elimination", 2), batch("guarded_active", 2));
    if r.numpy.iter().all(Option::is_some) && r.numpy.len() == n {
        let numpy: Vec<(f64, f64)> = r.numpy.iter().flatten().copied().collect();
        let cert: Vec<f64> = numpy.iter().map(|p| p.0).collect();
        let of = |ours: &[f64]| ours.iter().zip(&cert).map(|(a, b)| a / b).collect::<Vec<_>>();
        let v2 = |ours: &[f64]| ours.iter().zip(&numpy).map(|(a, b)| a / b.1).collect::<Vec<_>>();
        goal_row(&mut s, 1, "NumPy `cert-const` (the yardstick)", &cert, us, None)?;
        let within = |m: f64| m <= BATCH_OF_NUMPY;
        goal_row(&mut s, 1, "elimination (n = 2) / NumPy `cert-const` <= 1/40", &of(&elim), ratio, Some(&within))?;
        goal_row(&mut s, 1, "v2 guard (n = 2) / NumPy `cert-const` <= 1/40", &of(&guard), ratio, Some(&within))?;
        goal_row(&mut s, 1, "v2 guard (n = 2) / NumPy `v2-const` (reported)", &v2(&guard), ratio, None)?;
    } else {
        writeln!(s, "| 1 | elimination / NumPy `cert-const` <= 1/40 | anchor not run | | |")?;
    }
    goal_row(&mut s, 1, "elimination batch (n = 2)", &elim, us, None)?;
    goal_row(&mut s, 1, "v2 guard batch (n = 2)", &guard, us, None)?;
    for k in [1, 2, 4, 8] {
        let q: Vec<f64> =
            batch("certificate_elimination", k).iter().zip(batch("guarded_active", k)).map(|(e, g)| e / g).collect();
        let at_most_the_guard = |m: f64| m <= 1.0;
        // The issue sets the goal at n = 1, 2 and 4.
        let (goal, meets): (_, Option<&dyn Fn(f64) -> bool>) = if k <= 4 {
            (format!("elimination / guard at n = {k} <= 1"), Some(&at_most_the_guard))
        } else {
            (format!("elimination / guard at n = {k} (reported)"), None)
        };
        goal_row(&mut s, 2, &goal, &q, ratio, meets)?;
    }

    // Item 3: the oracle.
    let paths: Vec<String> = r.oracle.first().map(|o| o.keys().cloned().collect()).unwrap_or_default();
    let rate = |v: f64| format!("{:.2e}", v);
    let mut best = 0.0f64;
    for p in &paths {
        let v: Vec<f64> = r.oracle.iter().filter_map(|o| o.get(p).copied()).collect();
        if p.starts_with("batch") {
            best = best.max(median(&v));
        }
        goal_row(&mut s, 3, &format!("floor36 sphere tests / s, {p}"), &v, rate, None)?;
    }
    writeln!(
        s,
        "| 3 | the fastest batch kernel of this CPU >= 5e8 / s | | {} | {} |",
        rate(best),
        verdict(best >= SPHERE_TESTS_PER_S)
    )?;

    // Item 4: inference.
    let benches: Vec<String> = r.prior.first().map(|o| o.keys().cloned().collect()).unwrap_or_default();
    for b in &benches {
        let v: Vec<f64> = r.prior.iter().filter_map(|o| o.get(b).copied()).collect();
        let name = b.rsplit('/').next().unwrap_or(b);
        let fast_enough = |m: f64| m >= PRIOR_EVALUATIONS_PER_S;
        // The goal is the default path's.
        let (goal, meets): (_, Option<&dyn Fn(f64) -> bool>) = if name == "infer" {
            (format!("prior evaluations / s, `{name}` (the default path) >= 12 M"), Some(&fast_enough))
        } else {
            (format!("prior evaluations / s, `{name}`"), None)
        };
        goal_row(&mut s, 4, &goal, &v, |x| format!("{:.2} M", x / 1e6), meets)?;
    }

    // Item 5: frames on both cores.
    let speedups = read(dir, "speedup.csv")?;
    // Per (receivers, method, frame): every pair's one-thread ms, two-thread ms and speedup.
    type Pairs = (Vec<f64>, Vec<f64>, Vec<f64>);
    let mut by: BTreeMap<(u64, String, u32), Pairs> = BTreeMap::new();
    for line in speedups.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let [_, receivers, method, frame, one, two, speedup] = f.as_slice() else { continue };
        let e = by.entry((receivers.parse()?, method.to_string(), frame.parse()?)).or_default();
        e.0.push(one.parse()?);
        e.1.push(two.parse()?);
        e.2.push(speedup.parse()?);
    }
    writeln!(
        s,
        "\nItem 5, frames on one and two threads (`speedup.csv`, medians over pairs; 2-core speedup: median of the pairs' ratios, then their range; goal >= 1.8x at >= 65,536 receivers):\n"
    )?;
    writeln!(
        s,
        "| receivers | method | frame | 1 thread ms | 2 threads ms | ns / term, 1 thread | speedup | pairs | |\n|---|---|---|---|---|---|---|---|---|"
    )?;
    for ((receivers, method, frame), (one, two, sp)) in &by {
        let judged = *receivers >= SPEEDUP_FROM_RECEIVERS;
        let (lo, hi) = range(sp);
        writeln!(
            s,
            "| {receivers} | {method} | {} | {:.2} | {:.2} | {:.0} | {:.2}x | {lo:.2}-{hi:.2} | {} |",
            match frame {
                0 => "0 (cold)".to_string(),
                1 => "1 (warm; blocks grow)".to_string(),
                f => format!("{f} (warm)"),
            },
            median(one),
            median(two),
            median(one) * 1e6 / (*receivers as f64 * 36.0),
            median(sp),
            if judged { verdict(median(sp) >= TWO_CORE_SPEEDUP) } else { "" }
        )?;
    }
    // The machine's own two-core speedup in the same minutes (sittings from 2026-12-25 on).
    if let Ok(control) = read(dir, "control.csv") {
        write_control(&mut s, &control)?;
    }
    // The same frames timed on both thread counts inside one process (sittings from
    // 2026-12-25 14:10 on).
    if let Ok(interleaved) = read(dir, "interleaved.csv") {
        write_interleaved(&mut s, &interleaved)?;
    }
    let frames = read(dir, "frames-1-1.md").unwrap_or_default();
    writeln!(s, "\nPeak RSS and wall per process, first pair's one-thread run (`frames-1-1.md`):\n\n{frames}")?;
    let memory = read(dir, "memory.txt")?;
    let full = memory
        .lines()
        .filter(|l| l.starts_with("| certificate_elimination |"))
        .filter_map(|l| l.split('|').nth(4)?.trim().parse::<f64>().ok())
        .next_back();
    writeln!(
        s,
        "Memory per stored fact (`memory.txt`; goal <= 16 B per term for the global-ledger store when full: {}):\n\n{memory}",
        match full {
            Some(b) => format!("{b} B, {}", verdict(b <= BYTES_PER_GLOBAL_FACT)),
            None => "not found".into(),
        }
    )?;
    let pareto = read(dir, "pareto.txt")?;
    writeln!(s, "The matched-time front at 65,536 receivers (`pareto.txt`, `pareto/pareto.png`):\n\n{pareto}")?;
    // Ours on the same segments: the oracle passes' sphere tests over the scene's spheres.
    let spheres = read(dir, "oracle-1.txt")?
        .lines()
        .find_map(|l| l.split(" segments x ").nth(1)?.split_whitespace().next()?.parse::<f64>().ok());
    writeln!(s, "Item 6, shadow rays side by side (`shadow.txt`):\n\n```\n{}```\n", read(dir, "shadow.txt")?)?;
    if let Some(spheres) = spheres {
        writeln!(
            s,
            "Ours on floor36's segments (item 3's rounds; rays / s = sphere tests / s over {spheres} spheres):\n"
        )?;
        for p in &paths {
            let v: Vec<f64> = r.oracle.iter().filter_map(|o| o.get(p).map(|t| t / spheres)).collect();
            writeln!(
                s,
                "- {p}: {:.1} M rays / s (median; rounds {})",
                median(&v) / 1e6,
                per_round(&v, |x| format!("{:.1}", x / 1e6))
            )?;
        }
    }
    Ok(s)
}

/// The paragraph on `control.csv` (`examples/two_core_control.rs`, run after every pair of
/// frame renders): per kind of work, the median of its rounds' speedups, their range, and how
/// many reached item 5's 1.8x.
fn write_control(s: &mut String, control: &str) -> Result<()> {
    let mut by: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for line in control.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let [_, kind, _, _, _, speedup] = f.as_slice() else { bail!("control.csv: a line of 6 fields, not {line:?}") };
        by.entry(kind.to_string()).or_default().push(speedup.parse()?);
    }
    writeln!(
        s,
        "\nThe machine's own 2-core speedup in the same minutes (`control.csv`, `examples/two_core_control.rs` after every pair: in-register arithmetic, no memory traffic; the ceiling of any code's speedup then):\n"
    )?;
    writeln!(s, "| work | rounds | speedup, median | range | rounds >= 1.8x |\n|---|---|---|---|---|")?;
    for (kind, v) in &by {
        let (lo, hi) = range(v);
        let what = match kind.as_str() {
            "latency" => "one dependent chain a thread (latency-bound)",
            "throughput" => "eight AVX2 FMA chains a thread (throughput-bound)",
            other => other,
        };
        let met = v.iter().filter(|&&x| x >= TWO_CORE_SPEEDUP).count();
        writeln!(s, "| {what} | {} | {:.2}x | {lo:.2}-{hi:.2} | {met} of {} |", v.len(), median(v), v.len())?;
    }
    Ok(())
}

/// The paragraph on `interleaved.csv` (`examples/frame_speedup.rs`, one process per grid after
/// every pair of frame renders): per (receivers, method, frame), the medians over processes of
/// the one- and two-thread batch, of the speedups and of the machine's own speedup measured
/// just before each, and the verdict on the median speedup from 65,536 receivers on.
fn write_interleaved(s: &mut String, csv: &str) -> Result<()> {
    // (receivers, method, frame) -> one-thread ms, two-thread ms, speedup, control speedup.
    type Runs = [Vec<f64>; 4];
    let mut by: BTreeMap<(u64, String, u32), Runs> = BTreeMap::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        // Sittings of 2026-12-25 14:10 wrote a round and the render's own batch too.
        let (receivers, method, frame, one, two, speedup, control) = match f.as_slice() {
            [_, r, m, f, o, t, s, c] | [_, r, m, f, _, o, t, s, c, _] => (r, m, f, o, t, s, c),
            _ => bail!("interleaved.csv: a line of 8 fields (or 10), not {line:?}"),
        };
        let e = by.entry((receivers.parse()?, method.to_string(), frame.parse()?)).or_default();
        for (v, x) in e.iter_mut().zip([one, two, speedup, control]) {
            v.push(x.parse()?);
        }
    }
    writeln!(
        s,
        "\nItem 5 in one process (`interleaved.csv`, `examples/frame_speedup.rs` on each grid after every pair: each frame on one thread and on two, seconds apart, medians over the processes; control: the machine's own speedup on in-register AVX2 work just before):\n"
    )?;
    writeln!(
        s,
        "| receivers | method | frame | processes | 1 thread ms | 2 threads ms | speedup | range | control | |\n|---|---|---|---|---|---|---|---|---|---|"
    )?;
    for ((receivers, method, frame), [one, two, sp, control]) in &by {
        let (lo, hi) = range(sp);
        let judged = *receivers >= SPEEDUP_FROM_RECEIVERS;
        writeln!(
            s,
            "| {receivers} | {method} | {frame} | {} | {:.2} | {:.2} | {:.2}x | {lo:.2}-{hi:.2} | {:.2}x | {} |",
            sp.len(),
            median(one),
            median(two),
            median(sp),
            median(control),
            if judged { verdict(median(sp) >= TWO_CORE_SPEEDUP) } else { "" }
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shipped sitting's `summary.md` is what its shipped raw outputs say.
    #[test]
    fn each_shipped_summary_is_its_raw_outputs() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/sittings");
        let mut seen = 0;
        for entry in std::fs::read_dir(&root).unwrap() {
            let dir = entry.unwrap().path();
            let shipped = std::fs::read_to_string(dir.join("summary.md")).unwrap();
            assert_eq!(summary(&dir).unwrap(), shipped, "{}", dir.display());
            seen += 1;
        }
        assert!(seen > 0, "no sitting shipped in {}", root.display());
    }

    /// A copy of the first shipped sitting, in a temporary folder, for a test to change.
    fn copy_of_shipped_sitting() -> tempfile::TempDir {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/sittings/2026-12-21");
        let tmp = tempfile::tempdir().unwrap();
        for entry in std::fs::read_dir(&shipped).unwrap() {
            let p = entry.unwrap().path();
            std::fs::copy(&p, tmp.path().join(p.file_name().unwrap())).unwrap();
        }
        tmp
    }

    /// The summary reads its numbers from the raw outputs: a changed NumPy median changes the
    /// ratio it reports; a folder without a sitting is refused with what to run.
    #[test]
    fn the_summary_follows_the_raw_outputs() {
        let tmp = copy_of_shipped_sitting();
        let anchor = tmp.path().join("anchor-1.txt");
        let text = std::fs::read_to_string(&anchor).unwrap();
        assert!(text.contains("cert-const median   1977.3 us"));
        std::fs::write(&anchor, text.replace("cert-const median   1977.3 us", "cert-const median   19773.0 us"))
            .unwrap();
        let changed = summary(tmp.path()).unwrap();
        assert!(
            changed.contains("| 1 | NumPy `cert-const` (the yardstick) | 19773 us, 2766 us, 2593 us | 2766 us |  |"),
            "{changed}"
        );
        let empty = tempfile::tempdir().unwrap();
        let err = summary(empty.path()).unwrap_err().to_string();
        assert!(err.contains("run benches/sitting.sh first"), "{err}");
    }

    /// A sitting with interleaved frames gets their paragraph: per frame, the medians over the
    /// processes and the verdict from 65,536 receivers on; a malformed line is refused.
    #[test]
    fn the_interleaved_paragraph_follows_interleaved_csv() {
        let tmp = copy_of_shipped_sitting();
        let without = summary(tmp.path()).unwrap();
        let head = "pair,receivers,method,frame,one_thread_ms,two_threads_ms,speedup,control_speedup\n";
        let csv = format!(
            "{head}1,65536,guarded_active,2,30.0,15.0,2.000,1.900\n\
             2,65536,guarded_active,2,30.0,20.0,1.500,1.100\n\
             3,65536,guarded_active,2,33.0,18.0,1.833,2.000\n\
             1,4096,guarded_active,2,2.0,2.0,1.000,1.950\n"
        );
        std::fs::write(tmp.path().join("interleaved.csv"), csv).unwrap();
        let with = summary(tmp.path()).unwrap();
        assert!(
            with.contains("| 65536 | guarded_active | 2 | 3 | 30.00 | 18.00 | 1.83x | 1.50-2.00 | 1.90x | **met** |"),
            "{with}"
        );
        assert!(
            with.contains("| 4096 | guarded_active | 2 | 1 | 2.00 | 2.00 | 1.00x | 1.00-1.00 | 1.95x |  |"),
            "{with}"
        );
        let start = with.find("\nItem 5 in one process").unwrap();
        let end = with[start..].find("\nPeak RSS").unwrap() + start;
        assert_eq!(with.replace(&with[start..end], ""), without);
        std::fs::write(tmp.path().join("interleaved.csv"), format!("{head}1,65536,guarded_active\n")).unwrap();
        let err = summary(tmp.path()).unwrap_err().to_string();
        assert!(err.contains("interleaved.csv"), "{err}");
    }

    /// A sitting with the machine's own control gets its paragraph, from its rounds: per kind,
    /// the median, the range and the rounds at 1.8x or more; a malformed line is refused.
    #[test]
    fn the_control_paragraph_follows_control_csv() {
        let tmp = copy_of_shipped_sitting();
        let without = summary(tmp.path()).unwrap();
        assert!(!without.contains("control.csv"), "no control, no paragraph");
        let csv = "pair,kind,round,one_thread_ms,two_threads_ms,speedup\n\
                   1,latency,1,350.0,175.0,2.000\n1,latency,2,350.0,180.0,1.944\n\
                   1,throughput,1,300.0,150.0,2.000\n1,throughput,2,300.0,250.0,1.200\n\
                   2,latency,1,350.0,190.0,1.842\n2,throughput,1,300.0,200.0,1.500\n";
        std::fs::write(tmp.path().join("control.csv"), csv).unwrap();
        let with = summary(tmp.path()).unwrap();
        assert!(
            with.contains("| one dependent chain a thread (latency-bound) | 3 | 1.94x | 1.84-2.00 | 3 of 3 |"),
            "{with}"
        );
        assert!(
            with.contains("| eight AVX2 FMA chains a thread (throughput-bound) | 3 | 1.50x | 1.20-2.00 | 1 of 3 |"),
            "{with}"
        );
        assert_eq!(
            with.replace(&with[with.find("\nThe machine's own").unwrap()..with.find("\nPeak RSS").unwrap()], ""),
            without
        );
        std::fs::write(
            tmp.path().join("control.csv"),
            "pair,kind,round,one_thread_ms,two_threads_ms,speedup\n1,latency,1\n",
        )
        .unwrap();
        let err = summary(tmp.path()).unwrap_err().to_string();
        assert!(err.contains("control.csv"), "{err}");
    }
}
