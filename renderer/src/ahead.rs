//! Controls prepared ahead (paper §11): the control for frame t + tau is computed at frame t,
//! before that frame's geometry is known, then corrected by fresh physical rays at t + tau
//! behind the same R1 boundary. Whatever the control (constant, the prior at the stale
//! geometry, a causal student, the privileged teacher as a reference), the corrected output is
//! unbiased; what changes is its variance, which the audit computes exactly.

use datagen::motion::{HORIZONS, MotionSequence, causal_features, privileged};
use datagen::scene::{EMITTERS, luminance, receiver_position};
use rayon::prelude::*;

use crate::Rgb;
use crate::audit;
use crate::estimator::Frozen;
use crate::methods::{ControlSource, UnsupportedControl};
use crate::schedule::viewport;
use crate::stats::{Interval, mean, scene_means};

/// The sources a control prepared ahead can come from, all evaluated with frame t's knowledge
/// (the prior at frame t's geometry, i.e. stale; the teacher additionally with the privileged
/// future state: a reference, not a method).
pub const TAKES: [ControlSource; 5] = [
    ControlSource::Zero,
    ControlSource::Constant,
    ControlSource::Prior(()),
    ControlSource::Student(()),
    ControlSource::Teacher(()),
];

/// Frames t at which controls are prepared (t + 8 stays inside the sequence).
pub const FRAMES_T: [usize; 3] = [4, 10, 16];

/// Fresh rays per receiver at t + tau that correct every control (the protocol's budget).
pub const DRAWS: usize = 2;

/// One (scene, t, horizon, control) record: exact expected MSE of R1 with `draws` iid rays per
/// receiver from `q ∝ lum(b)`, mean over the receivers of the viewport and the channels.
/// `control` is the caller's key for the source ([`AheadArm`] in the ft study).
#[derive(Clone, Debug, serde::Serialize)]
pub struct AheadRecord<K> {
    pub scene: u32,
    pub t: usize,
    pub horizon: usize,
    pub control: K,
    pub expected_mse: f64,
}

/// The controls the ft study compares (`aureole study ft`, `ahead.csv`): each is a
/// [`ControlSource`] and which of the study's networks it evaluates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AheadArm {
    Constant,
    StalePrior,
    HardStudent,
    DistilledStudent,
    Teacher,
}

impl serde::Serialize for AheadArm {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.key())
    }
}

/// The networks the ft study's arms evaluate.
#[derive(Clone, Copy)]
pub struct AheadNetworks<'a> {
    pub prior: &'a infer::Checkpoint,
    pub hard_student: &'a infer::Checkpoint,
    pub distilled_student: &'a infer::Checkpoint,
    pub teacher: &'a infer::Checkpoint,
}

impl AheadArm {
    /// Table order.
    pub const ALL: [AheadArm; 5] = [
        AheadArm::Constant,
        AheadArm::StalePrior,
        AheadArm::HardStudent,
        AheadArm::DistilledStudent,
        AheadArm::Teacher,
    ];
    /// The arm the table's reductions are of, and the arms they are against.
    pub const COMPARED: AheadArm = AheadArm::DistilledStudent;
    pub const BASELINES: [AheadArm; 3] = [AheadArm::StalePrior, AheadArm::Constant, AheadArm::HardStudent];

    /// The arm's key, frozen: the `control` of its records and the key of its bootstrap
    /// intervals (renaming a table's column must not move a published interval).
    pub fn key(self) -> &'static str {
        match self {
            AheadArm::Constant => "constant",
            AheadArm::StalePrior => "stale prior",
            AheadArm::HardStudent => "hard student",
            AheadArm::DistilledStudent => "distilled student",
            AheadArm::Teacher => "teacher (privileged reference)",
        }
    }

    pub fn source<'a>(self, nets: &AheadNetworks<'a>) -> Source<'a> {
        match self {
            AheadArm::Constant => ControlSource::Constant,
            AheadArm::StalePrior => ControlSource::Prior(nets.prior),
            AheadArm::HardStudent => ControlSource::Student(nets.hard_student),
            AheadArm::DistilledStudent => ControlSource::Student(nets.distilled_student),
            AheadArm::Teacher => ControlSource::Teacher(nets.teacher),
        }
    }
}

/// One horizon of the ft study's renderer table.
#[derive(Clone, Debug, PartialEq)]
pub struct AheadRow {
    pub horizon: usize,
    /// Each arm's expected MSE, the mean over scenes of per-scene means, [`AheadArm::ALL`] order.
    pub mean: Vec<(AheadArm, f64)>,
    /// The scene-bootstrap reduction of [`AheadArm::COMPARED`] against each of
    /// [`AheadArm::BASELINES`].
    pub reductions: Vec<(AheadArm, Interval)>,
}

/// The ft study's renderer table from its records: one row per horizon of [`HORIZONS`].
/// Intervals are keyed `aureole/ft/ahead/{tau}/{key}`.
pub fn summarise(scenes: &[u32], records: &[AheadRecord<AheadArm>]) -> Vec<AheadRow> {
    let per_scene = |arm: AheadArm, tau: usize| {
        scene_means(scenes, records, |r| r.scene, |r| (r.horizon == tau && r.control == arm).then_some(r.expected_mse))
    };
    HORIZONS
        .iter()
        .map(|&tau| AheadRow {
            horizon: tau,
            mean: AheadArm::ALL.iter().map(|&a| (a, mean(&per_scene(a, tau)))).collect(),
            reductions: AheadArm::BASELINES
                .iter()
                .map(|&b| {
                    let seed = format!("aureole/ft/ahead/{tau}/{}", b.key());
                    (b, Interval::reduction(&per_scene(AheadArm::COMPARED, tau), &per_scene(b, tau), &seed))
                })
                .collect(),
        })
        .collect()
}

type Source<'a> = ControlSource<&'a infer::Checkpoint>;

fn guesses(
    src: &Source<'_>,
    p_const: f64,
    seq: &MotionSequence,
    t: usize,
    tau: usize,
    receivers: &[usize],
) -> Vec<f32> {
    let terms: Vec<(usize, usize)> = receivers.iter().flat_map(|&i| (0..EMITTERS).map(move |j| (i, j))).collect();
    let causal = |&(i, j): &(usize, usize)| {
        causal_features(&seq.frames[t - 1], &seq.frames[t], seq.scene.emitters[j].position, i, tau).0
    };
    match src {
        ControlSource::Zero => vec![0.0; terms.len()],
        ControlSource::Constant => vec![p_const as f32; terms.len()],
        ControlSource::Prior(ck) => ck.predict(
            &terms.iter().flat_map(|x| causal(x)[..datagen::scene::PRIOR_FEATURES].to_vec()).collect::<Vec<_>>(),
        ),
        ControlSource::Student(ck) => ck.predict(&terms.iter().flat_map(causal).collect::<Vec<_>>()),
        ControlSource::Teacher(ck) => ck.predict(
            &terms
                .iter()
                .flat_map(|x| causal(x).into_iter().chain(privileged(seq, t, tau, x.0, x.1).future))
                .collect::<Vec<_>>(),
        ),
        // Refused by `run` before any scene is rendered (not in TAKES).
        ControlSource::Counterfactual(_) => Vec::new(),
    }
}

/// Run every (scene, t, horizon) with every control; parallel over scenes, deterministic order.
/// `p_const` is the value of [`ControlSource::Constant`]; a source not in [`TAKES`] is refused.
pub fn run<K: Copy + Send + Sync>(
    scenes: &[u32],
    sources: &[(K, Source<'_>)],
    p_const: f64,
    draws: usize,
) -> Result<Vec<AheadRecord<K>>, UnsupportedControl> {
    for (_, src) in sources {
        src.supported_by("a control prepared ahead", &TAKES)?;
    }
    let receivers = viewport(0);
    let per_scene: Vec<Vec<AheadRecord<K>>> = scenes
        .par_iter()
        .map(|&id| {
            let seq = MotionSequence::generate(id);
            let mut out = Vec::new();
            for t in FRAMES_T {
                for tau in HORIZONS {
                    for &(key, ref src) in sources {
                        let v = guesses(src, p_const, &seq, t, tau, &receivers);
                        let mut total = 0.0;
                        for (slot, &i) in receivers.iter().enumerate() {
                            let b: Vec<Rgb> = (0..EMITTERS).map(|j| seq.scene.unoccluded(i, j)).collect();
                            let w: Vec<f64> = b.iter().map(|&x| luminance(x)).collect();
                            let vhat: Vec<f64> =
                                v[slot * EMITTERS..(slot + 1) * EMITTERS].iter().map(|&p| p as f64).collect();
                            let frozen =
                                Frozen::new(b.clone(), &vhat, &w).expect("luminance proposals cover every term");
                            let p = receiver_position(i);
                            let exact: Vec<Rgb> = (0..EMITTERS)
                                .map(|j| {
                                    let vis = datagen::oracle::visible(
                                        p,
                                        seq.scene.emitters[j].position,
                                        &seq.frames[t + tau],
                                    );
                                    b[j].map(|x| x * vis as u8 as f64)
                                })
                                .collect();
                            total += audit::iid_risk(&frozen, &exact, draws);
                        }
                        out.push(AheadRecord {
                            scene: id,
                            t,
                            horizon: tau,
                            control: key,
                            expected_mse: total / receivers.len() as f64,
                        });
                    }
                }
            }
            out
        })
        .collect();
    Ok(per_scene.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table from hand-made records: each scene weighs the same however many records it
    /// has, other horizons are ignored, and the reductions are of the distilled student
    /// against the baselines, in order.
    #[test]
    fn the_summary_averages_scenes_and_reduces_the_compared_arm() {
        let rec = |scene, horizon, control, expected_mse| AheadRecord { scene, t: 4, horizon, control, expected_mse };
        let mut recs = Vec::new();
        for arm in AheadArm::ALL {
            let base = if arm == AheadArm::COMPARED { 1.0 } else { 4.0 };
            // Scene 0: two records (mean base); scene 1: one record (3 base).
            recs.extend([rec(0, 1, arm, 0.5 * base), rec(0, 1, arm, 1.5 * base), rec(1, 1, arm, 3.0 * base)]);
            recs.extend([rec(0, 2, arm, 1e9), rec(1, 2, arm, 1e9)]);
        }
        let rows = summarise(&[0, 1], &recs);
        assert_eq!(rows.iter().map(|r| r.horizon).collect::<Vec<_>>(), HORIZONS.to_vec());
        let one = &rows[0];
        assert_eq!(one.mean.iter().map(|m| m.0).collect::<Vec<_>>(), AheadArm::ALL.to_vec());
        let of = |a: AheadArm| one.mean.iter().find(|m| m.0 == a).unwrap().1;
        assert_eq!(of(AheadArm::COMPARED), 2.0, "(1 + 3) / 2, not (0.5 + 1.5 + 3) / 3");
        assert_eq!(of(AheadArm::Constant), 8.0);
        assert_eq!(one.reductions.iter().map(|r| r.0).collect::<Vec<_>>(), AheadArm::BASELINES.to_vec());
        for (_, i) in &one.reductions {
            assert!((i.point - 0.75).abs() < 1e-15, "1 - 2 / 8");
            assert!(i.lo <= i.point && i.point <= i.hi);
        }
        assert!(rows[1].mean.iter().all(|m| m.1 == 1e9), "horizon 2 has its own records only");
        assert!(rows[2].mean.iter().all(|m| m.1.is_nan()), "a horizon without records is NaN, not 0");
    }

    /// Records name their arm by its frozen key (ahead.csv's `control` column).
    #[test]
    fn arms_serialise_as_their_keys() {
        for a in AheadArm::ALL {
            assert_eq!(serde_json::to_string(&a).unwrap(), format!("\"{}\"", a.key()));
        }
    }
}
