//! The physical studies (E8, E9, E10: paper §29.5-29.7) as data: what each runs (scenes,
//! sampling seed, schedule, methods, phases, preview frames, the "A vs B" comparisons its table
//! reports) and the typed aggregation of its records (per-scene means, bootstrap intervals,
//! E10's known-motion rows and matched-time points). The binary's `aureole study` parses the
//! arguments, runs [`crate::study`], and formats these values as markdown, JSON and figures;
//! no number in a study's table is computed anywhere else.
//!
//! Every interval is a [`crate::stats::Interval`] over [`crate::stats::RESAMPLES`] scene
//! resamples, keyed by the study's name, the methods' frozen [`Method::seed_key`]s and the
//! phase, so a display rename never moves a published interval.

use std::collections::BTreeMap;

use crate::methods::Method;
use crate::schedule::Phase;
use crate::stats::Interval;
use crate::study::{FrameRecord, Schedule, Timing};

/// A physical study; the serde name is the study's name in files (`shard.json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhysicalStudy {
    E8,
    E9,
    E10,
}

impl std::fmt::Display for PhysicalStudy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.plan().name)
    }
}

/// One "A vs B" line of a study's table: the expected-MSE reduction of `a` against `b` in
/// `phase`, `1 - mean(a) / mean(b)` over scenes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Comparison {
    pub a: Method,
    pub b: Method,
    pub phase: Phase,
}

/// What a study runs and reports.
#[derive(Clone, Debug)]
pub struct StudyPlan {
    pub name: &'static str,
    pub default_scenes: &'static str,
    pub default_budgets: &'static str,
    pub methods: Vec<Method>,
    /// The sampling seed (common random numbers across methods).
    pub seed: &'static str,
    pub schedule: Schedule,
    pub phases: Vec<Phase>,
    pub preview_frames: Vec<usize>,
    pub comparisons: Vec<Comparison>,
}

/// The protocol's per-receiver budget; tables and comparisons use it.
pub const MAIN_BUDGET: usize = 2;

/// Receivers of a study frame (the 16 x 20 viewport): per-receiver figures divide by it.
pub const VIEWPORT_RECEIVERS: usize =
    (crate::schedule::VIEW_ROWS.end - crate::schedule::VIEW_ROWS.start) * crate::schedule::VIEW_COLS;

impl PhysicalStudy {
    pub fn plan(self) -> StudyPlan {
        use Method::*;
        let vs = |a, b, phase| Comparison { a, b, phase };
        match self {
            PhysicalStudy::E8 | PhysicalStudy::E9 => {
                let e8 = self == PhysicalStudy::E8;
                StudyPlan {
                    name: if e8 { "e8" } else { "e9" },
                    default_scenes: if e8 { "100-107" } else { "300-307" },
                    default_budgets: "2",
                    methods: if e8 { Method::E8.to_vec() } else { Method::E9.to_vec() },
                    seed: if e8 { "aureole/e8/sampling" } else { "aureole/e9/sampling" },
                    schedule: Schedule::UnannouncedChange,
                    phases: Phase::E8.to_vec(),
                    preview_frames: crate::study::PREVIEW_FRAMES.to_vec(),
                    comparisons: if e8 {
                        vec![
                            vs(WorldCv, ScreenCv, Phase::Revisit),
                            vs(WorldCv, RawImportance, Phase::Revisit),
                            vs(ActiveWorldCv, WorldCv, Phase::HiddenChange),
                            vs(WorldCv, ScreenCv, Phase::HiddenChange),
                            vs(WorldCv, ConstantWorldCv, Phase::Revisit),
                            vs(NeuralCv, RawImportance, Phase::Cold),
                        ]
                    } else {
                        vec![
                            vs(GuardedActive, ActiveWorldCv, Phase::HiddenChange),
                            vs(GuardedActive, WorldCv, Phase::HiddenChange),
                            vs(GuardedActive, RawImportance, Phase::HiddenChange),
                            vs(GuardedActive, ScreenCv, Phase::HiddenChange),
                        ]
                    },
                }
            }
            PhysicalStudy::E10 => StudyPlan {
                name: "e10",
                default_scenes: "400-411",
                default_budgets: "2,1,4,8",
                methods: Method::E10.to_vec(),
                seed: "aureole/e10/sampling",
                schedule: Schedule::AnnouncedMotion,
                phases: Phase::E10.to_vec(),
                preview_frames: crate::study::E10_PREVIEW_FRAMES.to_vec(),
                comparisons: vec![
                    vs(CertificateElimination, GlobalReset, Phase::Smooth),
                    vs(CertificateElimination, GuardedActive, Phase::Smooth),
                    vs(CertificateElimination, CertificateIid, Phase::Smooth),
                    vs(CertificateElimination, ConstantPriorCertificates, Phase::Smooth),
                    vs(CertificateElimination, GlobalReset, Phase::Jump),
                    vs(CertificateElimination, GlobalReset, Phase::Return),
                    vs(CertificateEliminationPerSphere, CertificateElimination, Phase::Smooth),
                    vs(CertificateEliminationSnapshot, CertificateElimination, Phase::Smooth),
                    vs(CertificateEliminationPerSphere, CertificateElimination, Phase::Return),
                    vs(CertificateEliminationSnapshot, CertificateElimination, Phase::Return),
                    vs(CertificateElimination, UnsafeElimination, Phase::Jump),
                    vs(CertificateEliminationCf, CertificateElimination, Phase::Smooth),
                    vs(CertificateEliminationCf, CertificateElimination, Phase::Jump),
                ],
            },
        }
    }
}

/// The median (upper median for an even count; NaN for none).
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median online batch of a method at a budget, over one phase's frames or all of them.
pub fn batch_median(timings: &[Timing], m: Method, phase: Option<Phase>, budget: usize) -> f64 {
    median(
        timings
            .iter()
            .filter(|t| t.method == m && t.budget == budget && phase.is_none_or(|p| t.phase == p))
            .map(|t| t.batch_us)
            .collect(),
    )
}

/// Each scene's mean expected MSE per (method, phase), over the records given (a study's
/// main-budget records): the unit every interval resamples.
pub struct SceneMeans(BTreeMap<(Method, Phase), BTreeMap<u32, (f64, usize)>>);

impl SceneMeans {
    pub fn of(records: &[&FrameRecord]) -> Self {
        let mut per_scene: BTreeMap<(Method, Phase), BTreeMap<u32, (f64, usize)>> = BTreeMap::new();
        for r in records {
            let e = per_scene.entry((r.method, r.phase)).or_default().entry(r.scene).or_insert((0.0, 0));
            e.0 += r.expected_mse;
            e.1 += 1;
        }
        SceneMeans(per_scene)
    }
    /// Per-scene means of `m` in `p`, in scene order (empty if the run has none).
    pub fn means(&self, m: Method, p: Phase) -> Vec<f64> {
        self.0.get(&(m, p)).map_or_else(Vec::new, |s| s.values().map(|(sum, n)| sum / *n as f64).collect())
    }
    /// The mean over scenes of [`SceneMeans::means`].
    pub fn overall(&self, m: Method, p: Phase) -> f64 {
        let v = self.means(m, p);
        v.iter().sum::<f64>() / v.len() as f64
    }
    /// A comparison's reduction with its scene-bootstrap interval.
    pub fn reduction(&self, study: &str, c: Comparison) -> Interval {
        Interval::reduction(
            &self.means(c.a, c.phase),
            &self.means(c.b, c.phase),
            &format!("aureole/{study}/bootstrap/{}/{}/{}", c.a.seed_key(), c.b.seed_key(), c.phase.name()),
        )
    }
    /// A method's mean over scenes in a phase with its scene-bootstrap interval.
    pub fn mean(&self, study: &str, m: Method, p: Phase) -> Interval {
        Interval::mean(&self.means(m, p), &format!("aureole/{study}/bootstrap/mean/{}/{}", m.seed_key(), p.name()))
    }
}

/// One method's row of E10's known-motion table (`summary.json` key `known_motion`), budget
/// [`MAIN_BUDGET`]; per-receiver figures are means over the phase's frames.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct KnownMotionRow {
    pub smooth_mse: f64,
    pub smooth_queries_per_receiver: f64,
    pub jump_mse: f64,
    pub return_mse: f64,
    pub return_queries_per_receiver: f64,
    pub served_exact_per_receiver_last_smooth: f64,
    pub served_exact_per_receiver_return: f64,
    pub median_smooth_batch_us: f64,
    pub false_accepts: u64,
    pub false_accepts_engine: u64,
    pub served_exact_terms: u64,
}

/// One (method, budget) point of the matched-time comparison, over the smooth phase.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ParetoRow {
    pub method: Method,
    pub budget: usize,
    pub smooth_expected_mse: f64,
    pub smooth_queries_per_receiver: f64,
    pub smooth_median_batch_us: f64,
}

/// E10's records and timings, read by (method, phase, budget).
pub struct KnownMotion<'a> {
    records: &'a [FrameRecord],
    timings: &'a [Timing],
}

impl<'a> KnownMotion<'a> {
    pub fn new(records: &'a [FrameRecord], timings: &'a [Timing]) -> Self {
        KnownMotion { records, timings }
    }
    fn phase_mean(&self, m: Method, p: Phase, b: usize, f: &dyn Fn(&FrameRecord) -> f64) -> f64 {
        let v: Vec<f64> =
            self.records.iter().filter(|r| r.method == m && r.phase == p && r.budget == b).map(f).collect();
        v.iter().sum::<f64>() / v.len() as f64
    }
    fn queries_per_receiver(r: &FrameRecord) -> f64 {
        r.queries as f64 / VIEWPORT_RECEIVERS as f64
    }
    fn served_per_receiver(r: &FrameRecord) -> f64 {
        r.certified_terms as f64 / VIEWPORT_RECEIVERS as f64
    }

    /// The §29.7 columns of method `m` at [`MAIN_BUDGET`].
    pub fn row(&self, m: Method) -> KnownMotionRow {
        let b = MAIN_BUDGET;
        let main: Vec<&FrameRecord> = self.records.iter().filter(|r| r.method == m && r.budget == b).collect();
        let last_smooth = self.records.iter().filter(|r| r.phase == Phase::Smooth).map(|r| r.frame).max().unwrap_or(0);
        let served_last: Vec<f64> =
            main.iter().filter(|r| r.frame == last_smooth).map(|r| Self::served_per_receiver(r)).collect();
        KnownMotionRow {
            smooth_mse: self.phase_mean(m, Phase::Smooth, b, &|r| r.expected_mse),
            smooth_queries_per_receiver: self.phase_mean(m, Phase::Smooth, b, &Self::queries_per_receiver),
            jump_mse: self.phase_mean(m, Phase::Jump, b, &|r| r.expected_mse),
            return_mse: self.phase_mean(m, Phase::Return, b, &|r| r.expected_mse),
            return_queries_per_receiver: self.phase_mean(m, Phase::Return, b, &Self::queries_per_receiver),
            served_exact_per_receiver_last_smooth: served_last.iter().sum::<f64>() / served_last.len() as f64,
            served_exact_per_receiver_return: self.phase_mean(m, Phase::Return, b, &Self::served_per_receiver),
            median_smooth_batch_us: batch_median(self.timings, m, Some(Phase::Smooth), b),
            false_accepts: main.iter().map(|r| r.false_accepts).sum(),
            false_accepts_engine: main.iter().map(|r| r.false_accepts_engine).sum(),
            served_exact_terms: main.iter().map(|r| r.certified_terms).sum(),
        }
    }

    /// The matched-time points of every (method, budget), sorted by method then budget.
    pub fn pareto(&self, methods: &[Method], budgets: &[usize]) -> Vec<ParetoRow> {
        let mut rows: Vec<ParetoRow> = methods
            .iter()
            .flat_map(|&m| budgets.iter().map(move |&b| (m, b)))
            .map(|(m, b)| ParetoRow {
                method: m,
                budget: b,
                smooth_expected_mse: self.phase_mean(m, Phase::Smooth, b, &|r| r.expected_mse),
                smooth_queries_per_receiver: self.phase_mean(m, Phase::Smooth, b, &Self::queries_per_receiver),
                smooth_median_batch_us: batch_median(self.timings, m, Some(Phase::Smooth), b),
            })
            .collect();
        rows.sort_by_key(|r| (r.method, r.budget));
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every comparison names methods its study runs and a phase its schedule has, so no table
    /// line reads an empty series.
    #[test]
    fn every_comparison_is_between_methods_the_study_runs() {
        for s in [PhysicalStudy::E8, PhysicalStudy::E9, PhysicalStudy::E10] {
            let plan = s.plan();
            assert_eq!(s.to_string(), plan.name);
            for c in &plan.comparisons {
                assert!(plan.methods.contains(&c.a) && plan.methods.contains(&c.b), "{}: {c:?}", plan.name);
                assert!(plan.phases.contains(&c.phase), "{}: {c:?}", plan.name);
                assert_ne!(c.a, c.b);
            }
        }
        assert_eq!(VIEWPORT_RECEIVERS, crate::schedule::viewport(0).len());
    }

    #[test]
    fn median_is_the_upper_median_and_nan_when_empty() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 3.0);
        assert!(median(Vec::new()).is_nan());
    }
}
