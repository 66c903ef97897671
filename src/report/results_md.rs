//! docs/RESULTS.md cannot drift from the records: its comparison tables are generated blocks,
//! and the figures its prose quotes carry a claim marker naming the headline they state.
//!
//! ```text
//! <!-- generated: comparisons e8 e8-paper-prior -->      a block: regenerated from the records
//! | comparison | … |
//! <!-- end generated -->
//! … cuts residual queries by 13%<!-- = e11.per_sphere_vs_global.fewer_residual --> …
//! ```
//!
//! Block kinds: `comparisons A [B]` (every expected-MSE reduction of study A, with B's beside
//! it, and the paper's), `expected_mse A` (method x phase), `known_motion A` (E10's per-method
//! table), `runs A` (E7's training runs), `paper A [B …]` (every headline of the listed studies that the paper
//! prints a number for). A claim marker checks that the text just before it ends with the
//! headline's value as its format shows it.

use std::fmt::Write as _;

use anyhow::{Result, bail};

use super::{Headline, show};

const BEGIN: &str = "<!-- generated:";
const END: &str = "<!-- end generated -->";
const CLAIM: &str = "<!-- = ";
/// The schedule's phase order (renderer::schedule), for tables by phase.
const PHASE_ORDER: [&str; 8] = ["cold", "warm", "revisit", "relight", "hidden_change", "smooth", "jump", "return"];

fn find<'a>(all: &'a [Headline], key: &str) -> Option<&'a Headline> {
    all.iter().find(|h| h.key == key)
}

/// The body of one generated block (without its marker lines).
pub fn block(spec: &str, all: &[Headline]) -> Result<String> {
    let words: Vec<&str> = spec.split_whitespace().collect();
    let mut out = String::new();
    match words.as_slice() {
        ["comparisons", a, rest @ ..] if rest.len() <= 1 => {
            let b = rest.first();
            let rows: Vec<&Headline> = all
                .iter()
                .filter(|h| h.study == *a && h.metric().contains("_vs_") && h.format == super::Format::Percent(2))
                .collect();
            if rows.is_empty() {
                bail!("block `{spec}`: no comparisons of {a} in the records");
            }
            let _ = write!(out, "| comparison | ours, {a} |");
            if let Some(b) = b {
                let _ = write!(out, " ours, {b} |");
            }
            out += " paper | verdict |\n|---|---|";
            out += if b.is_some() { "---|---|---|\n" } else { "---|---|\n" };
            for h in rows {
                let _ = write!(out, "| {} | {} |", readable(h.metric()), show(h.format, &h.ours));
                let mut verdict = h.verdict.label().to_string();
                if let Some(b) = b {
                    match find(all, &format!("{b}.{}", h.metric())) {
                        Some(g) => {
                            let _ = write!(out, " {} |", show(g.format, &g.ours));
                            verdict = format!("{} / {}", h.verdict.label(), g.verdict.label());
                        }
                        None => out += " - |",
                    }
                }
                let paper = h.paper.map_or_else(|| "(not reported)".to_string(), |_| h.show_paper());
                let _ = writeln!(out, " {paper} | {verdict} |");
            }
        }
        ["expected_mse", a] => {
            // method x phase, in the order the study lists them.
            let cells: Vec<&Headline> =
                all.iter().filter(|h| h.study == *a && h.metric().starts_with("expected_mse.")).collect();
            let split = |h: &Headline| -> (String, String) {
                let rest = &h.metric()["expected_mse.".len()..];
                let (m, p) = rest.split_once('.').unwrap_or((rest, ""));
                (m.to_string(), p.to_string())
            };
            let mut methods: Vec<String> = Vec::new();
            let mut phases: Vec<String> = Vec::new();
            for h in &cells {
                let (m, p) = split(h);
                if !methods.contains(&m) {
                    methods.push(m);
                }
                if !phases.contains(&p) {
                    phases.push(p);
                }
            }
            if cells.is_empty() {
                bail!("block `{spec}`: no expected MSE of {a} in the records");
            }
            // Phases in schedule order (the summary's map is alphabetical).
            phases.sort_by_key(|p| PHASE_ORDER.iter().position(|q| q == p).unwrap_or(PHASE_ORDER.len()));
            let _ = writeln!(out, "| method | {} |", phases.join(" | ").replace('_', " "));
            let _ = writeln!(out, "|---|{}", "---|".repeat(phases.len()));
            for m in &methods {
                let _ = write!(out, "| {} |", m.replace('_', " "));
                for p in &phases {
                    let v = find(all, &format!("{a}.expected_mse.{m}.{p}")).map_or("-".to_string(), |h| h.show_ours());
                    let _ = write!(out, " {v} |");
                }
                out.push('\n');
            }
        }
        ["known_motion", a] => {
            const COLUMNS: [(&str, &str); 7] = [
                ("smooth_mse", "smooth MSE"),
                ("smooth_queries_per_receiver", "queries/receiver (smooth)"),
                ("jump_mse", "jump MSE"),
                ("return_mse", "return MSE"),
                ("return_queries_per_receiver", "queries/receiver (return)"),
                ("false_accepts", "false accepts"),
                ("served_exact_terms", "served exact"),
            ];
            let methods: Vec<&str> = all
                .iter()
                .filter(|h| {
                    h.study == *a && h.metric().ends_with(".smooth_mse") && !h.metric().starts_with("expected_mse.")
                })
                .map(|h| &h.metric()[..h.metric().len() - ".smooth_mse".len()])
                .collect();
            if methods.is_empty() {
                bail!("block `{spec}`: no known-motion rows of {a} in the records");
            }
            let _ = writeln!(out, "| method | {} | paper |", COLUMNS.map(|c| c.1).join(" | "));
            let _ = writeln!(out, "|---|{}---|", "---|".repeat(COLUMNS.len()));
            for m in methods {
                let _ = write!(out, "| {} |", m.replace('_', " "));
                for (c, _) in COLUMNS {
                    let v = find(all, &format!("{a}.{m}.{c}")).map_or("-".to_string(), |h| h.show_ours());
                    let _ = write!(out, " {v} |");
                }
                let paper: Vec<String> =
                    [("smooth_mse", "smooth"), ("smooth_queries_per_receiver", "queries"), ("jump_mse", "jump")]
                        .iter()
                        .filter_map(|(c, label)| {
                            find(all, &format!("{a}.{m}.{c}"))
                                .filter(|h| h.paper.is_some())
                                .map(|h| format!("{label} {}", h.show_paper()))
                        })
                        .collect();
                let _ = writeln!(out, " {} |", paper.join(", "));
            }
        }
        ["runs", a] => {
            // One row per training run of E7 (`run.<name>.<field>` headlines).
            const COLUMNS: [(&str, &str); 5] = [
                ("parameters", "parameters"),
                ("test_brier", "test Brier"),
                ("selected_epoch", "selected epoch (of 40)"),
                ("train_seconds", "train s"),
                ("infer_evals_per_second", "infer evals/s"),
            ];
            let mut names: Vec<&str> = Vec::new();
            for h in all.iter().filter(|h| h.study == *a) {
                if let Some(rest) = h.metric().strip_prefix("run.") {
                    let name = rest.split_once('.').map_or(rest, |(n, _)| n);
                    if !names.contains(&name) {
                        names.push(name);
                    }
                }
            }
            if names.is_empty() {
                bail!("block `{spec}`: no training runs of {a} in the records");
            }
            let _ = writeln!(out, "| run | {} |", COLUMNS.map(|c| c.1).join(" | "));
            let _ = writeln!(out, "|---|{}", "---|".repeat(COLUMNS.len()));
            for n in names {
                let _ = write!(out, "| {n} |");
                for (c, _) in COLUMNS {
                    let v = find(all, &format!("{a}.run.{n}.{c}")).map_or("-".to_string(), |h| h.show_ours());
                    let _ = write!(out, " {v} |");
                }
                out.push('\n');
            }
        }
        ["paper", dirs @ ..] if !dirs.is_empty() => {
            out += "| headline | ours | paper | verdict |\n|---|---|---|---|\n";
            let rows: Vec<&Headline> =
                all.iter().filter(|h| dirs.contains(&h.study.as_str()) && h.paper.is_some()).collect();
            if rows.is_empty() {
                bail!("block `{spec}`: no headline of {dirs:?} has a paper number in the records");
            }
            for h in rows {
                let _ = writeln!(
                    out,
                    "| {}: {} | {} | {} | {} |",
                    h.study,
                    h.what,
                    h.show_ours(),
                    h.show_paper(),
                    h.verdict.label()
                );
            }
        }
        _ => bail!(
            "unknown generated block `{spec}` (kinds: `comparisons A [B]`, `expected_mse A`, `known_motion A`, `runs A`, `paper A [B ...]`)"
        ),
    }
    Ok(out)
}

/// `world_cv_vs_screen_cv.revisit` -> `world cv vs screen cv, revisit`.
fn readable(metric: &str) -> String {
    metric.replace('.', ", ").replace('_', " ")
}

/// One disagreement between the document and the records.
#[derive(Debug, PartialEq)]
pub struct Drift {
    pub line: usize,
    pub what: String,
}

/// `text` with every generated block regenerated, and the claims that disagree.
pub fn regenerate(text: &str, all: &[Headline]) -> Result<(String, Vec<Drift>)> {
    let mut out = String::new();
    let mut drift = Vec::new();
    let mut lines = text.lines().enumerate();
    while let Some((i, line)) = lines.next() {
        // Claims on this line.
        let mut rest = line;
        let mut before = String::new();
        while let Some(at) = rest.find(CLAIM) {
            before += &rest[..at];
            let tail = &rest[at + CLAIM.len()..];
            let Some(close) = tail.find("-->") else {
                drift.push(Drift { line: i + 1, what: "unterminated claim marker".into() });
                break;
            };
            let key = tail[..close].trim();
            match find(all, key) {
                None => {
                    drift.push(Drift { line: i + 1, what: format!("claim {key}: no such headline in the records") })
                }
                Some(h) => {
                    let want = h.format.show(h.ours.point);
                    let stated = before.trim_end_matches(['*', ' ']);
                    if !stated.ends_with(&want) {
                        let got: String = stated
                            .chars()
                            .rev()
                            .take(want.chars().count() + 4)
                            .collect::<Vec<_>>()
                            .into_iter()
                            .rev()
                            .collect();
                        drift.push(Drift {
                            line: i + 1,
                            what: format!("claim {key}: the records give {want}, the text says …{got}"),
                        });
                    }
                }
            }
            before += &rest[at..at + CLAIM.len() + close + 3];
            rest = &tail[close + 3..];
        }
        out += line;
        out.push('\n');
        let Some(spec) = line.trim().strip_prefix(BEGIN) else { continue };
        let spec = spec.trim().trim_end_matches("-->").trim();
        let mut old = String::new();
        let mut closed = false;
        for (_, l) in lines.by_ref() {
            if l.trim() == END {
                closed = true;
                break;
            }
            old += l;
            old.push('\n');
        }
        if !closed {
            bail!("line {}: generated block `{spec}` has no `{END}`", i + 1);
        }
        let new = block(spec, all)?;
        if new != old {
            drift.push(Drift { line: i + 1, what: format!("generated block `{spec}` differs from the records") });
        }
        out += &new;
        out += END;
        out.push('\n');
    }
    Ok((out, drift))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{Format, Interval, Nature, judge};

    fn h(key: &str, v: f64, f: Format) -> Headline {
        let (study, _) = key.split_once('.').unwrap();
        Headline {
            key: key.into(),
            study: study.into(),
            what: key.into(),
            format: f,
            nature: Nature::Estimate,
            ours: Interval::point(v),
            paper: None,
            verdict: judge(Nature::Estimate, Interval::point(v), None),
            source: String::new(),
        }
    }

    #[test]
    fn claims_are_checked_and_blocks_regenerated() {
        let all = vec![h("e11.x_vs_y.all", 0.031, Format::Percent(2)), h("e11.count", 1234.0, Format::Count)];
        let good = "It is **3.10%**<!-- = e11.x_vs_y.all --> and 1,234<!-- = e11.count --> terms.\n<!-- generated: comparisons e11 -->\nstale\n<!-- end generated -->\n";
        let (fixed, drift) = regenerate(good, &all).unwrap();
        assert_eq!(drift.len(), 1, "{drift:?}");
        assert!(drift[0].what.contains("generated block"));
        assert!(fixed.contains("| x vs y, all | 3.10% | (not reported) | ours only |"), "{fixed}");
        // Regenerated text has no drift left.
        assert!(regenerate(&fixed, &all).unwrap().1.is_empty());
        // A changed number in prose is caught.
        let bad = fixed.replacen("3.10%", "3.20%", 1);
        let drift = regenerate(&bad, &all).unwrap().1;
        assert_eq!(drift.len(), 1);
        assert!(drift[0].what.contains("records give 3.10%"), "{drift:?}");
        // An unknown key or block kind is reported, not ignored.
        assert_eq!(regenerate("x<!-- = e11.nope -->\n", &all).unwrap().1.len(), 1);
        assert!(regenerate("<!-- generated: nonsense -->\n<!-- end generated -->\n", &all).is_err());
        assert!(regenerate("<!-- generated: paper e11 -->\n", &all).is_err());
    }

    /// The drift check itself: docs/RESULTS.md against the shipped records.
    #[test]
    fn results_md_agrees_with_the_shipped_records() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let (all, _) = crate::report::headlines::collect(&root.join("studies"), None).unwrap();
        let text = std::fs::read_to_string(root.join("docs/RESULTS.md")).unwrap();
        let (_, drift) = regenerate(&text, &all).unwrap();
        assert!(
            drift.is_empty(),
            "docs/RESULTS.md drifted from the records (fix with `aureole report --write-results docs/RESULTS.md`):\n{drift:#?}"
        );
        let claims = text.matches(CLAIM).count();
        let blocks = text.matches(BEGIN).count();
        assert!(claims >= 10 && blocks >= 5, "only {claims} claims and {blocks} generated blocks");
    }
}
