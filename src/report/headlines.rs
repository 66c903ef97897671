//! The headline numbers of each study, read (typed) from the files a study run writes.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use serde::de::DeserializeOwned;

use super::{Format, Headline, Interval, Nature, judge, paper_for};

/// A study directory the report knows: its title, the file whose presence marks a finished
/// run, and the function reading its headlines.
pub struct StudyDir {
    pub dir: &'static str,
    pub title: &'static str,
    pub done_file: &'static str,
    extract: fn(&mut Sink) -> Result<()>,
}

/// Every study directory, in the order of the paper (and of the report).
pub const STUDIES: &[StudyDir] = &[
    StudyDir { dir: "e1", title: "E1: atlas persistence (§29.1-29.2, P8)", done_file: "summary.json", extract: atlas },
    StudyDir { dir: "e1-pan", title: "E1, panning visit camera (ours)", done_file: "summary.json", extract: atlas },
    StudyDir {
        dir: "e2", title: "E2: hidden material change (§29.1-29.2)", done_file: "summary.json", extract: atlas
    },
    StudyDir { dir: "e2-pan", title: "E2, panning visit camera (ours)", done_file: "summary.json", extract: atlas },
    StudyDir { dir: "e3", title: "E3: known-model sample allocation (§29.2, P5)", done_file: "e3.json", extract: e3 },
    StudyDir { dir: "e4", title: "E4: task-weighted transform coding (§19.1, P9)", done_file: "e4.json", extract: e4 },
    StudyDir {
        dir: "e5",
        title: "E5: nuisance state, synergy, double counting (§29.2)",
        done_file: "e5.json",
        extract: e5,
    },
    StudyDir { dir: "e6", title: "E6: correlated weak signals (§15)", done_file: "e6.json", extract: e6 },
    StudyDir { dir: "e7", title: "E7: the visibility prior (§29.4)", done_file: "e7.json", extract: e7 },
    StudyDir {
        dir: "e8",
        title: "E8: the physical ray benchmark (§29.5)",
        done_file: "summary.json",
        extract: physical,
    },
    StudyDir {
        dir: "e8-paper-prior",
        title: "E8 with the paper-protocol prior",
        done_file: "summary.json",
        extract: physical,
    },
    StudyDir { dir: "e9", title: "E9: the contradiction guard (§29.6)", done_file: "summary.json", extract: physical },
    StudyDir {
        dir: "e9-paper-prior",
        title: "E9 with the paper-protocol prior",
        done_file: "summary.json",
        extract: physical,
    },
    StudyDir {
        dir: "e10",
        title: "E10: certificates under announced known motion (§29.7)",
        done_file: "summary.json",
        extract: physical,
    },
    StudyDir {
        dir: "e10-paper-prior",
        title: "E10 with the paper-protocol prior",
        done_file: "summary.json",
        extract: physical,
    },
    StudyDir {
        dir: "e11",
        title: "E11: one frozen state for spatial, temporal and appearance queries (§29.8)",
        done_file: "summary.json",
        extract: e11,
    },
    StudyDir { dir: "ft", title: "The future-teacher head (§11, P3)", done_file: "table.md", extract: ft },
    StudyDir { dir: "cf", title: "The counterfactual head (§12, eq. 13)", done_file: "table.md", extract: cf },
    StudyDir {
        dir: "sphere-counts",
        title: "One prior for any sphere count: neural vs constant by count (ours, issue 14)",
        done_file: "summary.json",
        extract: sphere_counts,
    },
];

/// `sphere-counts.<prior>.<n>.<metric>`: per prior and sphere count, the neural prior's test
/// Brier and both reductions against the constant, with their scene-bootstrap intervals.
fn sphere_counts(s: &mut Sink) -> Result<()> {
    let rows: Vec<renderer::sphere_counts::Row> = s.json("summary.json")?;
    let ci = |i: renderer::stats::Interval| Interval::with_ci(i.point, i.lo, i.hi);
    for r in rows {
        let (p, n) = (r.prior.as_str(), r.spheres);
        let key = |m: &str| format!("{p}.{n}.{m}");
        let what = |m: &str| format!("{p} prior, {n} sphere(s): {m}");
        s.push(
            &key("brier_neural"),
            &what("test Brier"),
            Format::Fixed(4),
            Nature::Estimate,
            ci(r.brier_neural),
            "summary.json",
        );
        s.push(
            &key("brier_reduction"),
            &what("test Brier reduction vs the constant"),
            Format::Percent(1),
            Nature::Estimate,
            ci(r.brier_reduction),
            "summary.json",
        );
        s.push(
            &key("mse_reduction"),
            &what("renderer expected-MSE reduction vs the constant (cold frame, budget 2)"),
            Format::Percent(1),
            Nature::Estimate,
            ci(r.mse_reduction),
            "summary.json",
        );
    }
    Ok(())
}

impl StudyDir {
    pub fn get(dir: &str) -> Option<&'static StudyDir> {
        STUDIES.iter().find(|s| s.dir == dir)
    }

    /// This study's headlines from `records/<dir>`; `None` when it has not been run there.
    pub fn headlines(&self, records: &Path) -> Result<Option<Vec<Headline>>> {
        let root = records.join(self.dir);
        if !root.join(self.done_file).exists() {
            return Ok(None);
        }
        let mut sink = Sink { root: &root, study: self.dir, out: Vec::new() };
        (self.extract)(&mut sink).with_context(|| format!("cannot read the headlines of {}", root.display()))?;
        Ok(Some(sink.out))
    }
}

/// Collects one study's headlines.
struct Sink<'a> {
    root: &'a Path,
    study: &'static str,
    out: Vec<Headline>,
}

impl Sink<'_> {
    fn json<T: DeserializeOwned>(&self, file: &str) -> Result<T> {
        crate::records::read_json(&self.root.join(file), 1 << 28)
    }

    fn csv<T: DeserializeOwned>(&self, file: &str) -> Result<Vec<T>> {
        crate::records::read_csv(&self.root.join(file), 1 << 30)
    }

    fn push(&mut self, metric: &str, what: &str, format: Format, nature: Nature, ours: Interval, source: &str) {
        let paper = paper_for(self.study, metric, format);
        self.out.push(Headline {
            key: format!("{}.{metric}", self.study),
            study: self.study.to_string(),
            what: what.to_string(),
            format,
            nature,
            ours,
            paper,
            verdict: judge(nature, ours, paper),
            source: format!("{}/{source}", self.study),
        });
    }
}

fn triple(v: [f64; 3]) -> Interval {
    Interval::with_ci(v[0], v[1], v[2])
}

#[derive(Deserialize)]
struct AtlasMethod {
    method: String,
    first_return: [f64; 3],
    all_return: [f64; 3],
}

#[derive(Deserialize)]
struct AtlasSummary {
    methods: Vec<AtlasMethod>,
    world_vs_screen_first_return_reduction: [f64; 3],
    world_vs_screen_all_return_reduction: [f64; 3],
}

fn atlas(s: &mut Sink) -> Result<()> {
    let a: AtlasSummary = s.json("summary.json")?;
    let est = Nature::Estimate;
    let m = |name: &str| a.methods.iter().find(|m| m.method == name).with_context(|| format!("no method {name}"));
    let (world, screen) = (m("world")?, m("screen")?);
    s.push(
        "world.first_return_mse",
        "world memory: output MSE, first return frame",
        Format::Fixed(6),
        est,
        triple(world.first_return),
        "summary.json",
    );
    s.push(
        "screen.first_return_mse",
        "screen history: output MSE, first return frame",
        Format::Fixed(6),
        est,
        triple(screen.first_return),
        "summary.json",
    );
    s.push(
        "world.all_return_mse",
        "world memory: output MSE, all 24 return frames",
        Format::Fixed(6),
        est,
        triple(world.all_return),
        "summary.json",
    );
    s.push(
        "screen.all_return_mse",
        "screen history: output MSE, all 24 return frames",
        Format::Fixed(6),
        est,
        triple(screen.all_return),
        "summary.json",
    );
    s.push(
        "world_vs_screen.first_return",
        "world vs screen: MSE reduction, first return frame",
        Format::Percent(2),
        est,
        triple(a.world_vs_screen_first_return_reduction),
        "summary.json",
    );
    s.push(
        "world_vs_screen.all_return",
        "world vs screen: MSE reduction, all 24 return frames",
        Format::Percent(2),
        est,
        triple(a.world_vs_screen_all_return_reduction),
        "summary.json",
    );
    s.push(
        "stale_world_over_screen.first_return",
        "world memory / screen history MSE, first return frame",
        Format::Times(2),
        est,
        Interval::point(world.first_return[0] / screen.first_return[0]),
        "summary.json",
    );
    Ok(())
}

#[derive(Deserialize)]
struct E3 {
    uniform_loss: f64,
    uncertainty_loss: f64,
    future_loss_loss: f64,
    reduction: f64,
    monte_carlo: [f64; 3],
}

fn e3(s: &mut Sink) -> Result<()> {
    let e: E3 = s.json("e3.json")?;
    let x = Nature::Exact;
    s.push(
        "uniform_loss",
        "uniform allocation: expected loss",
        Format::Fixed(6),
        x,
        Interval::point(e.uniform_loss),
        "e3.json",
    );
    s.push(
        "uncertainty_only_loss",
        "uncertainty-only allocation: expected loss",
        Format::Fixed(6),
        x,
        Interval::point(e.uncertainty_loss),
        "e3.json",
    );
    s.push(
        "future_loss_greedy_loss",
        "future-loss greedy allocation: expected loss",
        Format::Fixed(6),
        x,
        Interval::point(e.future_loss_loss),
        "e3.json",
    );
    s.push(
        "reduction_vs_uniform",
        "greedy vs uniform: loss reduction",
        Format::Percent(2),
        x,
        Interval::point(e.reduction),
        "e3.json",
    );
    s.push(
        "monte_carlo_greedy_loss",
        "greedy policy, Monte Carlo loss (2,000 draws, our seeds)",
        Format::Fixed(6),
        Nature::Estimate,
        triple(e.monte_carlo),
        "e3.json",
    );
    Ok(())
}

#[derive(Deserialize)]
struct E4 {
    predicted: f64,
    measured: f64,
    unweighted_predicted: f64,
}

fn e4(s: &mut Sink) -> Result<()> {
    let e: E4 = s.json("e4.json")?;
    s.push(
        "optimal_predicted_distortion",
        "optimal rank-4 code: predicted weighted distortion (eq. 25)",
        Format::Fixed(6),
        Nature::OwnModel,
        Interval::point(e.predicted),
        "e4.json",
    );
    s.push(
        "optimal_measured_distortion",
        "optimal rank-4 code: measured (100,000 draws)",
        Format::Fixed(6),
        Nature::Estimate,
        Interval::point(e.measured),
        "e4.json",
    );
    s.push(
        "w_blind_predicted_distortion",
        "W-blind code: predicted weighted distortion",
        Format::Fixed(6),
        Nature::Exact,
        Interval::point(e.unweighted_predicted),
        "e4.json",
    );
    Ok(())
}

#[derive(Deserialize)]
struct E5 {
    task_variance_nuisance_known: f64,
    task_variance_nuisance_deleted: f64,
    variance_counted_twenty_times: f64,
    second_query_alone: f64,
    second_query_after_first: f64,
    teacher_mse: f64,
    causal_mse: f64,
}

fn e5(s: &mut Sink) -> Result<()> {
    let e: E5 = s.json("e5.json")?;
    let x = Nature::Exact;
    for (metric, what, v, d) in [
        ("task_variance_nuisance_known", "task variance, nuisance retained (known)", e.task_variance_nuisance_known, 5),
        ("task_variance_nuisance_deleted", "task variance, nuisance deleted", e.task_variance_nuisance_deleted, 5),
        (
            "one_ray_counted_twenty_times",
            "variance of one ray counted twenty times",
            e.variance_counted_twenty_times,
            6,
        ),
        ("value_of_h2_alone", "value of query h2 alone", e.second_query_alone, 5),
        ("value_of_h2_after_h1", "value of query h2 after h1", e.second_query_after_first, 5),
        ("future_bit_teacher_mse", "future bit: teacher MSE", e.teacher_mse, 0),
        ("future_bit_causal_mse", "future bit: best causal MSE", e.causal_mse, 0),
    ] {
        s.push(metric, what, Format::Fixed(d), x, Interval::point(v), "e5.json");
    }
    Ok(())
}

#[derive(Deserialize)]
struct E6 {
    correct_predicted: f64,
    correct_measured: f64,
    independent_predicted: f64,
    independent_measured: f64,
    understatement: f64,
}

fn e6(s: &mut Sink) -> Result<()> {
    let e: E6 = s.json("e6.json")?;
    s.push(
        "correct_predicted_risk",
        "correct joint update: predicted risk",
        Format::Fixed(6),
        Nature::Exact,
        Interval::point(e.correct_predicted),
        "e6.json",
    );
    s.push(
        "correct_measured_risk",
        "correct joint update: measured risk",
        Format::Fixed(6),
        Nature::Estimate,
        Interval::point(e.correct_measured),
        "e6.json",
    );
    s.push(
        "independence_predicted_risk",
        "independence assumed: predicted risk",
        Format::Fixed(6),
        Nature::Exact,
        Interval::point(e.independent_predicted),
        "e6.json",
    );
    s.push(
        "independence_measured_risk",
        "independence assumed: measured risk",
        Format::Fixed(6),
        Nature::Estimate,
        Interval::point(e.independent_measured),
        "e6.json",
    );
    s.push(
        "independence_understatement",
        "independence model understates its realised risk by",
        Format::Percent(2),
        Nature::OwnModel,
        Interval::point(e.understatement),
        "e6.json",
    );
    Ok(())
}

#[derive(Deserialize)]
struct E7Run {
    run: String,
    train_scenes: usize,
    train_ids: String,
    hidden: String,
    parameters: usize,
    selected_epoch: usize,
    test_bce: f64,
    test_brier: f64,
    constant_test_brier: f64,
    brier_reduction_vs_constant: f64,
    train_seconds: f64,
    infer_evals_per_second: f64,
}

fn e7(s: &mut Sink) -> Result<()> {
    let runs: Vec<E7Run> = s.json("e7.json")?;
    let run = |name: &str| runs.iter().find(|r| r.run == name).with_context(|| format!("e7.json has no run {name}"));
    let (paper, improved) = (run("paper")?, run("improved")?);
    let est = Nature::Estimate;
    s.push(
        "constant_test_brier",
        "constant (training mean visibility): test Brier",
        Format::Fixed(4),
        est,
        Interval::point(paper.constant_test_brier),
        "e7.json",
    );
    s.push(
        "paper_prior_test_brier",
        "prior, paper protocol: test Brier",
        Format::Fixed(4),
        est,
        Interval::point(paper.test_brier),
        "e7.json",
    );
    s.push(
        "paper_prior_test_bce",
        "prior, paper protocol: test BCE",
        Format::Fixed(4),
        est,
        Interval::point(paper.test_bce),
        "e7.json",
    );
    s.push(
        "paper_prior_selected_epoch",
        "prior, paper protocol: selected epoch (of 40)",
        Format::Count,
        Nature::Exact,
        Interval::point(paper.selected_epoch as f64),
        "e7.json",
    );
    s.push(
        "paper_prior_brier_reduction",
        "prior, paper protocol: Brier reduction vs constant",
        Format::Percent(0),
        est,
        Interval::point(paper.brier_reduction_vs_constant),
        "e7.json",
    );
    s.push(
        "paper_prior_train_seconds",
        "prior, paper protocol: training time (s, this machine)",
        Format::Fixed(2),
        est,
        Interval::point(paper.train_seconds),
        "e7.json",
    );
    s.push(
        "improved_prior_test_brier",
        "prior, improved recipe (shipped): test Brier",
        Format::Fixed(4),
        est,
        Interval::point(improved.test_brier),
        "e7.json",
    );
    s.push(
        "improved_prior_test_bce",
        "prior, improved recipe (shipped): test BCE",
        Format::Fixed(4),
        est,
        Interval::point(improved.test_bce),
        "e7.json",
    );
    s.push(
        "improved_prior_selected_epoch",
        "prior, improved recipe: selected epoch (of 40)",
        Format::Count,
        Nature::Exact,
        Interval::point(improved.selected_epoch as f64),
        "e7.json",
    );
    s.push(
        "improved_prior_train_seconds",
        "prior, improved recipe: training time (s, this machine)",
        Format::Fixed(1),
        est,
        Interval::point(improved.train_seconds),
        "e7.json",
    );
    s.push(
        "paper_over_improved_brier",
        "paper-protocol prior's Brier / improved prior's",
        Format::Times(1),
        est,
        Interval::point(paper.test_brier / improved.test_brier),
        "e7.json",
    );
    s.push(
        "constant_over_improved_brier",
        "constant's Brier / improved prior's",
        Format::Times(1),
        est,
        Interval::point(improved.constant_test_brier / improved.test_brier),
        "e7.json",
    );
    // Every run (the table of RESULTS.md's scaling and width sweep).
    for r in &runs {
        let k = |f: &str| format!("run.{}.{f}", r.run);
        let what = |f: &str| {
            format!("run {} ({} training scenes {}, hidden {}): {f}", r.run, r.train_scenes, r.train_ids, r.hidden)
        };
        s.push(
            &k("parameters"),
            &what("parameters"),
            Format::Count,
            Nature::Exact,
            Interval::point(r.parameters as f64),
            "e7.json",
        );
        s.push(&k("test_brier"), &what("test Brier"), Format::Fixed(4), est, Interval::point(r.test_brier), "e7.json");
        s.push(
            &k("selected_epoch"),
            &what("selected epoch"),
            Format::Count,
            Nature::Exact,
            Interval::point(r.selected_epoch as f64),
            "e7.json",
        );
        s.push(
            &k("train_seconds"),
            &what("training seconds"),
            Format::Fixed(1),
            est,
            Interval::point(r.train_seconds),
            "e7.json",
        );
        s.push(
            &k("infer_evals_per_second"),
            &what("infer evaluations/s (one thread, in-process median)"),
            Format::Sci(2),
            est,
            Interval::point(r.infer_evals_per_second),
            "e7.json",
        );
    }
    Ok(())
}

#[derive(Deserialize)]
struct Reduction {
    a: String,
    b: String,
    phase: String,
    reduction: f64,
    ci95: [f64; 2],
}

#[derive(Deserialize)]
struct KnownMotion {
    false_accepts: u64,
    smooth_mse: f64,
    smooth_queries_per_receiver: f64,
    jump_mse: f64,
    return_mse: f64,
    return_queries_per_receiver: f64,
    served_exact_terms: u64,
}

#[derive(Deserialize)]
struct PhysicalSummary {
    expected_mse: BTreeMap<String, BTreeMap<String, f64>>,
    reductions: Vec<Reduction>,
    frame_method_records: u64,
    online_queries: u64,
    #[serde(default)]
    known_motion: Option<BTreeMap<String, KnownMotion>>,
}

#[derive(Deserialize)]
struct PhysicalRecord {
    phase: String,
    method: String,
    budget: u32,
    false_accepts: u64,
}

/// The protocol's budget, the one the tables use.
const MAIN_BUDGET: u32 = 2;

fn physical(s: &mut Sink) -> Result<()> {
    let p: PhysicalSummary = s.json("summary.json")?;
    let est = Nature::Estimate;
    for r in &p.reductions {
        s.push(
            &format!("{}_vs_{}.{}", r.a, r.b, r.phase),
            &format!("{} vs {}, {}: expected-MSE reduction", r.a, r.b, r.phase),
            Format::Percent(2),
            est,
            Interval::with_ci(r.reduction, r.ci95[0], r.ci95[1]),
            "summary.json",
        );
    }
    for (method, phases) in &p.expected_mse {
        for (phase, v) in phases {
            s.push(
                &format!("expected_mse.{method}.{phase}"),
                &format!("{method}, {phase}: expected MSE"),
                Format::Fixed(6),
                est,
                Interval::point(*v),
                "summary.json",
            );
        }
    }
    s.push(
        "frame_method_records",
        "frame-method records",
        Format::Count,
        Nature::Exact,
        Interval::point(p.frame_method_records as f64),
        "summary.json",
    );
    s.push(
        "online_queries",
        "online shadow-ray queries",
        Format::Count,
        Nature::Exact,
        Interval::point(p.online_queries as f64),
        "summary.json",
    );
    let Some(km) = &p.known_motion else { return Ok(()) };
    for (method, k) in km {
        let pt = Interval::point;
        s.push(
            &format!("{method}.smooth_mse"),
            &format!("{method}: smooth-phase expected MSE"),
            Format::Fixed(7),
            est,
            pt(k.smooth_mse),
            "summary.json",
        );
        s.push(
            &format!("{method}.smooth_queries_per_receiver"),
            &format!("{method}: queries per receiver, smooth"),
            Format::Fixed(3),
            est,
            pt(k.smooth_queries_per_receiver),
            "summary.json",
        );
        s.push(
            &format!("{method}.jump_mse"),
            &format!("{method}: jump-phase expected MSE"),
            Format::Fixed(7),
            est,
            pt(k.jump_mse),
            "summary.json",
        );
        s.push(
            &format!("{method}.return_mse"),
            &format!("{method}: return-phase expected MSE"),
            Format::Fixed(7),
            est,
            pt(k.return_mse),
            "summary.json",
        );
        s.push(
            &format!("{method}.return_queries_per_receiver"),
            &format!("{method}: queries per receiver, return"),
            Format::Fixed(3),
            est,
            pt(k.return_queries_per_receiver),
            "summary.json",
        );
        s.push(
            &format!("{method}.false_accepts"),
            &format!("{method}: false accepts, all phases"),
            Format::Count,
            Nature::Exact,
            pt(k.false_accepts as f64),
            "summary.json",
        );
        s.push(
            &format!("{method}.served_exact_terms"),
            &format!("{method}: terms served exact"),
            Format::Count,
            Nature::Exact,
            pt(k.served_exact_terms as f64),
            "summary.json",
        );
    }
    // Served-exact terms over the certified methods (prose: "13.5-17.7 million").
    let certified: Vec<f64> = km
        .iter()
        .filter(|(m, _)| m.starts_with("certificate") || m.as_str() == "constant_prior_certificates")
        .map(|(_, k)| k.served_exact_terms as f64)
        .collect();
    if !certified.is_empty() {
        let (lo, hi) = certified.iter().fold((f64::INFINITY, 0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        s.push(
            "certified_methods.served_exact_terms_min",
            "fewest terms served exact by a certified method",
            Format::Count,
            Nature::Exact,
            Interval::point(lo),
            "summary.json",
        );
        s.push(
            "certified_methods.served_exact_terms_max",
            "most terms served exact by a certified method",
            Format::Count,
            Nature::Exact,
            Interval::point(hi),
            "summary.json",
        );
    }
    if km.contains_key("unsafe_elimination") {
        let records: Vec<PhysicalRecord> = s.csv("records.csv")?;
        let jump: u64 = records
            .iter()
            .filter(|r| r.method == "unsafe_elimination" && r.phase == "jump" && r.budget == MAIN_BUDGET)
            .map(|r| r.false_accepts)
            .sum();
        s.push(
            "unsafe_elimination.false_accepts_jump",
            "unsafe elimination: false entries served in the jump phase",
            Format::Count,
            est,
            Interval::point(jump as f64),
            "records.csv",
        );
    }
    Ok(())
}

#[derive(Deserialize)]
struct TransferRule {
    false_accepts: u64,
    init_queries: u64,
    max_abs_output_diff: f64,
    residual_queries: u64,
    savings_after_init: f64,
    savings_including_init: f64,
    transferred_terms: u64,
}

#[derive(Deserialize)]
struct E11 {
    fresh_shared_queries: u64,
    rules: BTreeMap<String, TransferRule>,
}

fn e11(s: &mut Sink) -> Result<()> {
    let e: E11 = s.json("summary.json")?;
    let x = Nature::Exact;
    s.push(
        "fresh_shared_queries",
        "queries of fresh shared visibility",
        Format::Count,
        x,
        Interval::point(e.fresh_shared_queries as f64),
        "summary.json",
    );
    for (rule, r) in &e.rules {
        let pt = Interval::point;
        s.push(
            &format!("{rule}.init_queries"),
            &format!("{rule}: initialisation queries"),
            Format::Count,
            x,
            pt(r.init_queries as f64),
            "summary.json",
        );
        s.push(
            &format!("{rule}.residual_queries"),
            &format!("{rule}: residual queries"),
            Format::Count,
            Nature::Estimate,
            pt(r.residual_queries as f64),
            "summary.json",
        );
        s.push(
            &format!("{rule}.savings_including_init"),
            &format!("{rule}: savings incl. initialisation"),
            Format::Percent(2),
            Nature::Estimate,
            pt(r.savings_including_init),
            "summary.json",
        );
        s.push(
            &format!("{rule}.savings_after_init"),
            &format!("{rule}: savings after initialisation"),
            Format::Percent(2),
            Nature::Estimate,
            pt(r.savings_after_init),
            "summary.json",
        );
        s.push(
            &format!("{rule}.false_accepts"),
            &format!("{rule}: false accepts"),
            Format::Count,
            x,
            pt(r.false_accepts as f64),
            "summary.json",
        );
        s.push(
            &format!("{rule}.transferred_terms"),
            &format!("{rule}: transferred terms"),
            Format::Count,
            x,
            pt(r.transferred_terms as f64),
            "summary.json",
        );
        s.push(
            &format!("{rule}.max_abs_output_diff"),
            &format!("{rule}: max |output - reference|"),
            Format::Sci(1),
            x,
            pt(r.max_abs_output_diff),
            "summary.json",
        );
    }
    let (Some(g), Some(p)) = (e.rules.get("global_ledger"), e.rules.get("per_sphere")) else {
        bail!("summary.json lacks the global_ledger or per_sphere rule");
    };
    s.push(
        "per_sphere_vs_global.more_transferred",
        "per-sphere ledger: more transferred terms than the global ledger",
        Format::Percent(1),
        x,
        Interval::point(p.transferred_terms as f64 / g.transferred_terms as f64 - 1.0),
        "summary.json",
    );
    s.push(
        "per_sphere_vs_global.fewer_residual",
        "per-sphere ledger: fewer residual queries than the global ledger",
        Format::Percent(0),
        x,
        Interval::point(1.0 - p.residual_queries as f64 / g.residual_queries as f64),
        "summary.json",
    );
    Ok(())
}

#[derive(Deserialize)]
struct FtRow {
    horizon: u32,
    predictor: String,
    brier: f64,
    bce: f64,
}

/// `prior at stale geometry t` -> `prior_at_stale_geometry_t`.
fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').to_string()
}

fn ft(s: &mut Sink) -> Result<()> {
    let rows: Vec<FtRow> = s.csv("table.csv")?;
    let est = Nature::Estimate;
    for r in &rows {
        let p = slug(&r.predictor);
        s.push(
            &format!("tau{}.{p}.brier", r.horizon),
            &format!("tau = {}, {}: test Brier", r.horizon, r.predictor),
            Format::Fixed(4),
            est,
            Interval::point(r.brier),
            "table.csv",
        );
        s.push(
            &format!("tau{}.{p}.bce", r.horizon),
            &format!("tau = {}, {}: test BCE", r.horizon, r.predictor),
            Format::Fixed(3),
            est,
            Interval::point(r.bce),
            "table.csv",
        );
    }
    Ok(())
}

#[derive(Deserialize)]
struct BudgetedRow {
    control: String,
    budget: u32,
    residual_queries: u64,
    expected_mse: f64,
}

fn cf(s: &mut Sink) -> Result<()> {
    let rows: Vec<BudgetedRow> = s.csv("budgeted-e11.csv")?;
    let mut groups: BTreeMap<(u32, String), (f64, usize, u64)> = BTreeMap::new();
    for r in &rows {
        let g = groups.entry((r.budget, r.control.clone())).or_default();
        *g = (g.0 + r.expected_mse, g.1 + 1, g.2 + r.residual_queries);
    }
    for ((budget, control), (sum, count, _)) in &groups {
        s.push(
            &format!("budgeted_e11.n{budget}.{}.expected_mse", slug(control)),
            &format!("budgeted E11, n = {budget}, {control} control: expected MSE"),
            Format::Sci(3),
            Nature::Estimate,
            Interval::point(sum / *count as f64),
            "budgeted-e11.csv",
        );
    }
    Ok(())
}

/// Every finished study's headlines under `records`, and the directories not run there.
pub fn collect(records: &Path, only: Option<&[String]>) -> Result<(Vec<Headline>, Vec<String>)> {
    let (mut all, mut not_run) = (Vec::new(), Vec::new());
    for st in STUDIES.iter().filter(|s| only.is_none_or(|o| o.iter().any(|d| d == s.dir))) {
        match st.headlines(records)? {
            Some(h) => all.extend(h),
            None => not_run.push(st.dir.to_string()),
        }
    }
    Ok((all, not_run))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped records give every study's headlines, and the verdicts the rules give are
    /// those docs/RESULTS.md discusses.
    #[test]
    fn shipped_records_have_every_headline() {
        let records = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
        let (all, not_run) = collect(&records, None).unwrap();
        assert!(not_run.is_empty(), "not run: {not_run:?}");
        let get = |k: &str| all.iter().find(|h| h.key == k).unwrap_or_else(|| panic!("no headline {k}"));
        use crate::report::Verdict::*;
        assert_eq!(get("e8.world_cv_vs_screen_cv.revisit").verdict, Reproduces);
        assert_eq!(get("e8.world_cv_vs_screen_cv.hidden_change").verdict, DoesNotReproduce);
        assert_eq!(get("e3.future_loss_greedy_loss").verdict, Reproduces);
        assert_eq!(get("e5.value_of_h2_after_h1").verdict, Reproduces);
        assert_eq!(get("e11.global_ledger.init_queries").verdict, Reproduces);
        assert_eq!(get("e10.certificate_elimination.false_accepts").verdict, Reproduces);
        assert_eq!(get("e4.optimal_predicted_distortion").verdict, NotComparable);
        assert_eq!(get("e1-pan.world_vs_screen.first_return").verdict, NoPaperNumber);
        // Keys are unique.
        for (i, h) in all.iter().enumerate() {
            assert!(all[..i].iter().all(|g| g.key != h.key), "duplicate {}", h.key);
        }
    }

    #[test]
    fn a_malformed_summary_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("e3")).unwrap();
        std::fs::write(dir.path().join("e3/e3.json"), b"{\"uniform_loss\": \"x\"}").unwrap();
        let err = format!("{:#}", StudyDir::get("e3").unwrap().headlines(dir.path()).unwrap_err());
        assert!(err.contains("e3.json"), "{err}");
        // Absent: not run, not an error.
        assert!(StudyDir::get("e5").unwrap().headlines(dir.path()).unwrap().is_none());
    }
}
