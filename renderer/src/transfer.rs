//! E11 (paper §29.8): one frozen state serving spatial, temporal and appearance queries.
//!
//! A coarse anchor grid (16 x 32 receivers: rows 0, 2, ..., 30; columns 0, 2, ..., 62) is
//! traced completely at t = 0 and frozen. The full 32 x 64 grid is then queried at known times
//! `t ∈ {0, 0.25, 0.5, 0.75, 1}` along announced affine sphere paths `c_s(t) = c_s + t w_s`.
//! Each query term takes the fact of its nearest anchor (same emitter) iff C3 certifies it for
//! the endpoint displacement `eta = |p_query - p_anchor|` plus the geometry motion since t = 0;
//! everything else is traced exactly. No new fact enters the frozen state. Each visibility
//! field then serves three known appearance readouts, so every output is an exact sum of
//! exact terms: it must equal an independent reference (quadratic oracle) to the last bit.

use datagen::Scene;
use datagen::rng::{SceneRng, Stream};
use datagen::scene::{EMITTERS, RECEIVERS, receiver_position, unoccluded_at};
use rayon::prelude::*;

use crate::Rgb;
use crate::certificate::{FLOOR36_GUARD, Fact, Ledger, Rule, displacement_bound};
use crate::methods::{ControlSource, UnsupportedControl};
use crate::stats::{Interval, mean, scene_means};

/// The prescribed query times.
pub use datagen::counterfactual::TIMES;
/// Fresh shared visibility: every term of the fine grid traced at every time.
pub const FRESH_QUERIES_PER_SCENE: u64 = (RECEIVERS * EMITTERS * TIMES.len()) as u64;
/// Initialisation: every anchor term (every other row and column) traced once at t = 0.
/// (`anchors().len() * EMITTERS`, unit-tested.)
pub const INIT_QUERIES_PER_SCENE: u64 =
    (datagen::scene::ROWS.div_ceil(2) * datagen::scene::COLS.div_ceil(2) * EMITTERS) as u64;

/// The three known appearance readouts served by each visibility field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Readout {
    /// The scene's own albedo and intensities.
    Base,
    /// The E8 relight (intensities x U(0.5, 2), albedo hue shift).
    Relit,
    /// Irradiance: white albedo.
    Irradiance,
}

impl Readout {
    pub const ALL: [Readout; 3] = [Readout::Base, Readout::Relit, Readout::Irradiance];
    pub fn name(self) -> &'static str {
        match self {
            Readout::Base => "base",
            Readout::Relit => "relit",
            Readout::Irradiance => "irradiance",
        }
    }
}

pub use datagen::counterfactual::{anchor_of, anchors};
use datagen::counterfactual::{geometry_at, velocities};

/// One (scene, rule, time) record.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TransferRecord {
    pub scene: u32,
    pub rule: Rule,
    pub time: f64,
    /// Anchor initialisation queries (charged to the t = 0 row).
    pub init_queries: u64,
    /// Terms traced because no anchor fact covered them.
    pub residual_queries: u64,
    /// Terms served from anchor facts.
    pub transferred_terms: u64,
    /// Transferred terms that disagree with the independent quadratic oracle.
    pub false_accepts: u64,
    /// Transferred terms that disagree with the engine's oracle.
    pub false_accepts_engine: u64,
    /// max |output - independent reference| over receivers, channels and readouts.
    pub max_abs_diff: f64,
}

/// E11 as the paper runs it: scenes 600-607, every rule, previews at t = 0, 0.5 and 1.
pub const STUDY_SCENES: datagen::SceneRange = datagen::SceneRange { first: 600, last: 607 };
pub const PREVIEW_TIMES: [f64; 3] = [0.0, 0.5, 1.0];

/// One rule's totals over a study's records (E11's table and `summary.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RuleSummary {
    pub init_queries: u64,
    pub residual_queries: u64,
    /// Initialisation plus residual.
    pub total_queries: u64,
    /// `1 - total / fresh`: against tracing every term fresh at every time.
    pub savings_including_init: f64,
    /// `1 - residual / fresh`.
    pub savings_after_init: f64,
    pub transferred_terms: u64,
    pub false_accepts: u64,
    pub false_accepts_engine: u64,
    pub max_abs_output_diff: f64,
}

impl RuleSummary {
    /// `rule`'s totals over `records` of `scenes` scenes.
    pub fn of(records: &[TransferRecord], rule: Rule, scenes: usize) -> Self {
        let of = || records.iter().filter(move |r| r.rule == rule);
        let sum = |f: fn(&TransferRecord) -> u64| of().map(f).sum::<u64>();
        let fresh = (FRESH_QUERIES_PER_SCENE * scenes as u64) as f64;
        let (init, residual) = (sum(|r| r.init_queries), sum(|r| r.residual_queries));
        let total = init + residual;
        RuleSummary {
            init_queries: init,
            residual_queries: residual,
            total_queries: total,
            savings_including_init: 1.0 - total as f64 / fresh,
            savings_after_init: 1.0 - residual as f64 / fresh,
            transferred_terms: sum(|r| r.transferred_terms),
            false_accepts: sum(|r| r.false_accepts),
            false_accepts_engine: sum(|r| r.false_accepts_engine),
            max_abs_output_diff: of().map(|r| r.max_abs_diff).fold(0.0f64, f64::max),
        }
    }

    /// `rule`'s residual queries at known time `t`, all scenes.
    pub fn residual_at(records: &[TransferRecord], rule: Rule, t: f64) -> u64 {
        records.iter().filter(|r| r.rule == rule && r.time == t).map(|r| r.residual_queries).sum()
    }
}

/// One scene's visibility fields and readouts at the preview times, for Figure 13.
pub struct TransferPreview {
    pub time: f64,
    pub readout: Readout,
    pub image: Vec<Rgb>,
}

pub struct TransferOutput {
    pub records: Vec<TransferRecord>,
    pub previews: Vec<TransferPreview>,
}

/// Readout coefficients `b_ij` of one appearance.
fn readout_scene(scene: &Scene, r: Readout) -> Scene {
    let mut s = scene.clone();
    match r {
        Readout::Base => {}
        Readout::Relit => crate::schedule::relight(&mut s),
        Readout::Irradiance => s.albedo.iter_mut().for_each(|a| *a = [1.0; 3]),
    }
    s
}

fn radiance(appearance: &Scene, i: usize, v: &[bool]) -> Rgb {
    let p = receiver_position(i);
    let mut out = [0.0; 3];
    for (j, e) in appearance.emitters.iter().enumerate() {
        if v[j] {
            let b = unoccluded_at(p, appearance.albedo[i], e);
            (0..3).for_each(|c| out[c] += b[c]);
        }
    }
    out
}

fn run_scene(id: u32, rules: &[Rule], preview_times: &[f64], keep_preview: bool) -> TransferOutput {
    let scene = Scene::generate(id);
    let w = velocities(&scene, "e11-path");
    let appearances: Vec<Scene> = Readout::ALL.iter().map(|&r| readout_scene(&scene, r)).collect();
    let mut records = Vec::new();
    let mut previews = Vec::new();
    for (ri, &rule) in rules.iter().enumerate() {
        // Initialisation: every anchor term traced at t = 0, then frozen.
        let mut ledger =
            Ledger::new(&scene.spheres).expect("floor36 geometry is finite and small").with_guard(FLOOR36_GUARD);
        let mut frozen: Vec<Option<Fact>> = vec![None; RECEIVERS * EMITTERS];
        let anchor_ids = anchors();
        for &a in &anchor_ids {
            for (j, e) in scene.emitters.iter().enumerate() {
                frozen[a * EMITTERS + j] = Some(ledger.record(receiver_position(a), e.position));
            }
        }
        let init = (anchor_ids.len() * EMITTERS) as u64;
        for (k, &t) in TIMES.iter().enumerate() {
            let g = geometry_at(&scene, &w, t);
            ledger.advance(&g).expect("announced floor36 motion stays finite and small");
            let (mut residual, mut transferred, mut fa, mut fe, mut max_diff) = (0u64, 0u64, 0u64, 0u64, 0.0f64);
            let mut fields: Vec<Vec<bool>> = Vec::with_capacity(RECEIVERS);
            for i in 0..RECEIVERS {
                let (p, a) = (receiver_position(i), anchor_of(i));
                let eta = if a == i { 0.0 } else { displacement_bound(p, receiver_position(a)) };
                let v: Vec<bool> = (0..EMITTERS)
                    .map(|j| {
                        let fact = frozen[a * EMITTERS + j].as_ref().expect("anchors are complete");
                        if ledger.valid(fact, eta, rule) {
                            transferred += 1;
                            fact.visible
                        } else {
                            residual += 1;
                            ledger.record(p, scene.emitters[j].position).visible
                        }
                    })
                    .collect();
                fields.push(v);
            }
            // Offline audit: independent oracle, all three readouts.
            for (i, v) in fields.iter().enumerate() {
                let p = receiver_position(i);
                let a = anchor_of(i);
                let eta = if a == i { 0.0 } else { displacement_bound(p, receiver_position(a)) };
                let reference: Vec<bool> =
                    scene.emitters.iter().map(|e| datagen::quadratic::visible(p, e.position, &g)).collect();
                for j in 0..EMITTERS {
                    let fact = frozen[a * EMITTERS + j].as_ref().expect("anchors are complete");
                    if ledger.valid(fact, eta, rule) {
                        fa += (fact.visible != reference[j]) as u64;
                        let engine = datagen::oracle::visible(p, scene.emitters[j].position, &g);
                        fe += (fact.visible != engine) as u64;
                    }
                }
                for ap in &appearances {
                    let (y, r) = (radiance(ap, i, v), radiance(ap, i, &reference));
                    (0..3).for_each(|c| max_diff = max_diff.max((y[c] - r[c]).abs()));
                }
            }
            if keep_preview && ri == 0 && preview_times.contains(&t) {
                for (ap, &readout) in appearances.iter().zip(&Readout::ALL) {
                    let image = (0..RECEIVERS).map(|i| radiance(ap, i, &fields[i])).collect();
                    previews.push(TransferPreview { time: t, readout, image });
                }
            }
            records.push(TransferRecord {
                scene: id,
                rule,
                time: t,
                init_queries: if k == 0 { init } else { 0 },
                residual_queries: residual,
                transferred_terms: transferred,
                false_accepts: fa,
                false_accepts_engine: fe,
                max_abs_diff: max_diff,
            });
        }
    }
    TransferOutput { records, previews }
}

/// Run E11 over `scenes`, parallel over scenes; previews of the first scene at `preview_times`
/// (first rule). Records are in (scene, rule, time) order whatever the thread count.
pub fn run(scenes: &[u32], rules: &[Rule], preview_times: &[f64], tick: impl Fn() + Sync) -> TransferOutput {
    let parts: Vec<TransferOutput> = scenes
        .par_iter()
        .enumerate()
        .map(|(k, &id)| {
            let out = run_scene(id, rules, preview_times, k == 0);
            tick();
            out
        })
        .collect();
    let mut out = TransferOutput { records: Vec::new(), previews: Vec::new() };
    for p in parts {
        out.records.extend(p.records);
        out.previews.extend(p.previews);
    }
    out
}

/// The sources the budgeted E11's controls can come from, evaluated at the query's time and
/// geometry (the counterfactual head with the frozen anchor's evidence).
pub const BUDGETED_TAKES: [ControlSource; 4] =
    [ControlSource::Zero, ControlSource::Constant, ControlSource::Prior(()), ControlSource::Counterfactual(())];

/// One (scene, time, control, budget) record of the budgeted E11 (base readout); `control`
/// is the caller's key for the source ([`BudgetArm`] in the cf study).
#[derive(Clone, Debug, serde::Serialize)]
pub struct BudgetRecord<K> {
    pub scene: u32,
    pub time: f64,
    pub control: K,
    /// Residual queries allowed per receiver (C2 over the unresolved terms).
    pub budget: usize,
    /// Residual queries made (a receiver with at most `budget` unresolved terms traces them
    /// all and is exact).
    pub residual_queries: u64,
    /// Mean expected linear-RGB MSE over the 2,048 receivers (exact for budgets <= 2, the C2
    /// path estimate above).
    pub expected_mse: f64,
}

/// Budgeted E11: as [`run`] with the global ledger, but the unresolved complement of each
/// receiver is sampled with `n` sequential residual queries (C2) behind the control, instead of
/// traced in full. Unbiased for every control; the error depends on the control.
/// `p_const` is the value of [`ControlSource::Constant`]; a source not in [`BUDGETED_TAKES`] is
/// refused.
pub fn budgeted<K: Copy + Send + Sync>(
    scenes: &[u32],
    sources: &[(K, ControlSource<&infer::Checkpoint>)],
    p_const: f64,
    budgets: &[usize],
) -> Result<Vec<BudgetRecord<K>>, UnsupportedControl> {
    for (_, src) in sources {
        src.supported_by("the budgeted E11", &BUDGETED_TAKES)?;
    }
    use crate::elimination::{Certified, risk};
    use crate::estimator::PhysicalQueries;
    use datagen::counterfactual::{cf_features, evidence, motion_since_snapshot};
    struct Truth<'a>(&'a [bool]);
    impl PhysicalQueries for Truth<'_> {
        fn query(&mut self, j: usize) -> bool {
            self.0[j]
        }
    }
    let parts: Vec<Vec<BudgetRecord<K>>> = scenes
        .par_iter()
        .map(|&id| {
            let scene = Scene::generate(id);
            let w = velocities(&scene, "e11-path");
            let mut ledger =
                Ledger::new(&scene.spheres).expect("floor36 geometry is finite and small").with_guard(FLOOR36_GUARD);
            let facts: Vec<Fact> = (0..RECEIVERS * EMITTERS)
                .map(|k| {
                    ledger.record(receiver_position(anchor_of(k / EMITTERS)), scene.emitters[k % EMITTERS].position)
                })
                .collect();
            let mut out = Vec::new();
            for &t in TIMES.iter() {
                let g = geometry_at(&scene, &w, t);
                ledger.advance(&g).expect("announced floor36 motion stays finite and small");
                let motion = motion_since_snapshot(&w, t);
                for &(key, ref src) in sources {
                    // Control guesses for every term of the grid at this time.
                    let p: Vec<f32> = match src {
                        ControlSource::Zero => vec![0.0; RECEIVERS * EMITTERS],
                        ControlSource::Constant => vec![p_const as f32; RECEIVERS * EMITTERS],
                        // Refused above (not in BUDGETED_TAKES).
                        ControlSource::Student(_) | ControlSource::Teacher(_) => continue,
                        ControlSource::Prior(ck) => {
                            let canon = datagen::scene::prior_spheres(&g).expect("floor36 geometry");
                            let f: Vec<f64> = (0..RECEIVERS * EMITTERS)
                                .flat_map(|k| {
                                    datagen::scene::prior_features(
                                        receiver_position(k / EMITTERS),
                                        scene.emitters[k % EMITTERS].position,
                                        &canon,
                                    )
                                })
                                .collect();
                            ck.predict(&f)
                        }
                        ControlSource::Counterfactual(ck) => {
                            let f: Vec<f64> = (0..RECEIVERS * EMITTERS)
                                .flat_map(|k| {
                                    let (i, j) = (k / EMITTERS, k % EMITTERS);
                                    cf_features(i, scene.emitters[j].position, &g, &evidence(&scene, i, j, motion))
                                })
                                .collect();
                            ck.predict(&f)
                        }
                    };
                    for &n in budgets {
                        let (mut total, mut queries) = (0.0, 0u64);
                        let mut crn = SceneRng::new(&format!("aureole/e11/budgeted/{id}/{t}/{n}"), Stream::Labels);
                        for i in 0..RECEIVERS {
                            let pi = receiver_position(i);
                            let eta = if anchor_of(i) == i {
                                0.0
                            } else {
                                displacement_bound(pi, receiver_position(anchor_of(i)))
                            };
                            let truth: Vec<bool> = (0..EMITTERS)
                                .map(|j| datagen::oracle::visible(pi, scene.emitters[j].position, &g))
                                .collect();
                            let b: Vec<Rgb> = (0..EMITTERS).map(|j| scene.unoccluded(i, j)).collect();
                            let known: Vec<Option<bool>> = (0..EMITTERS)
                                .map(|j| {
                                    let f = &facts[i * EMITTERS + j];
                                    ledger.valid(f, eta, Rule::GlobalLedger).then_some(f.visible)
                                })
                                .collect();
                            let vhat: Vec<f64> =
                                p[i * EMITTERS..(i + 1) * EMITTERS].iter().map(|&x| x as f64).collect();
                            let weights: Vec<f64> =
                                (0..EMITTERS).map(|j| crate::methods::shaped_weight(b[j], vhat[j])).collect();
                            let c = Certified {
                                b: b.into(),
                                known: known.into(),
                                vhat: vhat.into(),
                                weights: weights.into(),
                            };
                            let us: Vec<f64> = (0..n).map(|_| crn.uniform()).collect();
                            let o = c.sequential(&us, &mut Truth(&truth));
                            queries += o.traced.len() as u64;
                            total += risk(&c, &truth, n, true, &o.traced).0;
                        }
                        out.push(BudgetRecord {
                            scene: id,
                            time: t,
                            control: key,
                            budget: n,
                            residual_queries: queries,
                            expected_mse: total / RECEIVERS as f64,
                        });
                    }
                }
            }
            out
        })
        .collect();
    Ok(parts.into_iter().flatten().collect())
}

/// The cf study's budgets: residual queries per receiver.
pub const BUDGETS: [usize; 4] = [1, 2, 4, 8];

/// The controls the cf study's budgeted E11 compares (`budgeted-e11.csv`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BudgetArm {
    Constant,
    PlainPrior,
    CounterfactualHead,
}

impl serde::Serialize for BudgetArm {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.key())
    }
}

impl BudgetArm {
    /// Table order.
    pub const ALL: [BudgetArm; 3] = [BudgetArm::Constant, BudgetArm::PlainPrior, BudgetArm::CounterfactualHead];
    /// The arm the table's reductions are of, and the arms they are against.
    pub const COMPARED: BudgetArm = BudgetArm::CounterfactualHead;
    pub const BASELINES: [BudgetArm; 2] = [BudgetArm::PlainPrior, BudgetArm::Constant];

    /// The arm's key, frozen: the `control` of its records and the key of its bootstrap
    /// intervals (renaming a table's column must not move a published interval).
    pub fn key(self) -> &'static str {
        match self {
            BudgetArm::Constant => "constant",
            BudgetArm::PlainPrior => "plain prior",
            BudgetArm::CounterfactualHead => "counterfactual head",
        }
    }

    /// Its source, given the prior and the counterfactual head.
    pub fn source<'a>(
        self,
        prior: &'a infer::Checkpoint,
        counterfactual: &'a infer::Checkpoint,
    ) -> ControlSource<&'a infer::Checkpoint> {
        match self {
            BudgetArm::Constant => ControlSource::Constant,
            BudgetArm::PlainPrior => ControlSource::Prior(prior),
            BudgetArm::CounterfactualHead => ControlSource::Counterfactual(counterfactual),
        }
    }
}

/// One arm at one budget.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BudgetCell {
    pub arm: BudgetArm,
    /// Initialisation plus residual queries over the study's scenes.
    pub total_queries: u64,
    /// Expected MSE: the mean over scenes of per-scene means.
    pub expected_mse: f64,
}

/// One budget of the cf study's budgeted-E11 table.
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetRow {
    pub budget: usize,
    /// [`BudgetArm::ALL`] order.
    pub cells: Vec<BudgetCell>,
    /// The scene-bootstrap reduction of [`BudgetArm::COMPARED`] against each of
    /// [`BudgetArm::BASELINES`], keyed `aureole/cf/budgeted/{n}/{key}`.
    pub reductions: Vec<(BudgetArm, Interval)>,
}

/// The budgeted-E11 table from its records, one row per budget of `budgets`.
pub fn summarise_budgeted(scenes: &[u32], budgets: &[usize], records: &[BudgetRecord<BudgetArm>]) -> Vec<BudgetRow> {
    let per_scene = |arm: BudgetArm, n: usize| {
        scene_means(scenes, records, |r| r.scene, |r| (r.control == arm && r.budget == n).then_some(r.expected_mse))
    };
    let init = INIT_QUERIES_PER_SCENE * scenes.len() as u64;
    budgets
        .iter()
        .map(|&n| BudgetRow {
            budget: n,
            cells: BudgetArm::ALL
                .iter()
                .map(|&arm| BudgetCell {
                    arm,
                    total_queries: init
                        + records
                            .iter()
                            .filter(|r| r.control == arm && r.budget == n)
                            .map(|r| r.residual_queries)
                            .sum::<u64>(),
                    expected_mse: mean(&per_scene(arm, n)),
                })
                .collect(),
            reductions: BudgetArm::BASELINES
                .iter()
                .map(|&b| {
                    let seed = format!("aureole/cf/budgeted/{n}/{}", b.key());
                    (b, Interval::reduction(&per_scene(BudgetArm::COMPARED, n), &per_scene(b, n), &seed))
                })
                .collect(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_initialisation_count_is_every_anchor_term() {
        assert_eq!(INIT_QUERIES_PER_SCENE, (anchors().len() * EMITTERS) as u64);
    }

    /// The budgeted table from hand-made records: totals add the initialisation, expected
    /// MSEs average per-scene means, and the head is reduced against the baselines in order.
    #[test]
    fn budgeted_summaries_total_queries_and_reduce_the_head() {
        let rec = |scene, control, budget, residual_queries, expected_mse| BudgetRecord {
            scene,
            time: 0.0,
            control,
            budget,
            residual_queries,
            expected_mse,
        };
        let mut recs = Vec::new();
        for arm in BudgetArm::ALL {
            let base = if arm == BudgetArm::COMPARED { 1.0 } else { 2.0 };
            recs.extend([rec(600, arm, 2, 10, base), rec(600, arm, 2, 5, 3.0 * base), rec(601, arm, 2, 1, 4.0 * base)]);
            recs.push(rec(600, arm, 4, 1000, 0.0));
        }
        let rows = summarise_budgeted(&[600, 601], &[2, 4], &recs);
        assert_eq!(rows.iter().map(|r| r.budget).collect::<Vec<_>>(), vec![2, 4]);
        let cell = |a: BudgetArm| *rows[0].cells.iter().find(|c| c.arm == a).unwrap();
        assert_eq!(cell(BudgetArm::PlainPrior).total_queries, 2 * INIT_QUERIES_PER_SCENE + 16);
        assert_eq!(cell(BudgetArm::COMPARED).expected_mse, 3.0, "((1 + 3) / 2 + 4) / 2");
        assert_eq!(cell(BudgetArm::Constant).expected_mse, 6.0);
        assert_eq!(rows[0].reductions.iter().map(|r| r.0).collect::<Vec<_>>(), BudgetArm::BASELINES.to_vec());
        assert!(rows[0].reductions.iter().all(|(_, i)| (i.point - 0.5).abs() < 1e-15));
        assert!(rows[1].cells.iter().all(|c| c.total_queries == 2 * INIT_QUERIES_PER_SCENE + 1000));
    }

    /// A rule's totals from hand-made records: sums, the savings against fresh visibility, the
    /// largest difference, and nothing of another rule.
    #[test]
    fn rule_summaries_total_their_own_records() {
        let rec = |rule, time, init, residual, diff| TransferRecord {
            scene: 600,
            rule,
            time,
            init_queries: init,
            residual_queries: residual,
            transferred_terms: 10,
            false_accepts: 0,
            false_accepts_engine: 1,
            max_abs_diff: diff,
        };
        let records = [
            rec(Rule::GlobalLedger, 0.0, 100, 5, 1e-9),
            rec(Rule::GlobalLedger, 0.5, 0, 7, 3e-9),
            rec(Rule::Snapshot, 0.5, 0, 1_000, 1.0),
        ];
        let s = RuleSummary::of(&records, Rule::GlobalLedger, 1);
        let fresh = FRESH_QUERIES_PER_SCENE as f64;
        assert_eq!((s.init_queries, s.residual_queries, s.total_queries), (100, 12, 112));
        assert_eq!((s.transferred_terms, s.false_accepts_engine, s.max_abs_output_diff), (20, 2, 3e-9));
        assert_eq!(s.savings_including_init, 1.0 - 112.0 / fresh);
        assert_eq!(s.savings_after_init, 1.0 - 12.0 / fresh);
        assert_eq!(RuleSummary::residual_at(&records, Rule::GlobalLedger, 0.5), 7);
        assert_eq!(RuleSummary::residual_at(&records, Rule::PerSphere, 0.5), 0);
    }
}
