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
use crate::schedule::viewport;

/// Where a control's visibility guesses come from, all evaluated with frame t's knowledge
/// (the teacher additionally with the privileged future state: a reference, not a method).
pub enum Source<'a> {
    Constant(f64),
    /// The 16-feature prior at the geometry of frame t.
    StalePrior(&'a infer::Checkpoint),
    /// A causal student (29 features: the prior's at t, displacements t-1 -> t, horizon).
    Student(&'a infer::Checkpoint),
    /// The privileged teacher (causal features plus the sphere state at t + tau).
    Teacher(&'a infer::Checkpoint),
}

/// Frames t at which controls are prepared (t + 8 stays inside the sequence).
pub const FRAMES_T: [usize; 3] = [4, 10, 16];

/// One (scene, t, horizon, control) record: exact expected MSE of R1 with `draws` iid rays per
/// receiver from `q ∝ lum(b)`, mean over the 320 receivers of the viewport and the channels.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AheadRecord {
    pub scene: u32,
    pub t: usize,
    pub horizon: usize,
    pub control: String,
    pub expected_mse: f64,
}

fn guesses(src: &Source<'_>, seq: &MotionSequence, t: usize, tau: usize, receivers: &[usize]) -> Vec<f32> {
    let terms: Vec<(usize, usize)> = receivers.iter().flat_map(|&i| (0..EMITTERS).map(move |j| (i, j))).collect();
    let causal = |&(i, j): &(usize, usize)| {
        causal_features(&seq.frames[t - 1], &seq.frames[t], seq.scene.emitters[j].position, i, tau).0
    };
    match src {
        Source::Constant(p) => vec![*p as f32; terms.len()],
        Source::StalePrior(ck) => ck.predict(&terms.iter().flat_map(|x| causal(x)[..16].to_vec()).collect::<Vec<_>>()),
        Source::Student(ck) => ck.predict(&terms.iter().flat_map(causal).collect::<Vec<_>>()),
        Source::Teacher(ck) => ck.predict(
            &terms
                .iter()
                .flat_map(|x| causal(x).into_iter().chain(privileged(seq, t, tau, x.0, x.1).future))
                .collect::<Vec<_>>(),
        ),
    }
}

/// Run every (scene, t, horizon) with every control; parallel over scenes, deterministic order.
pub fn run(scenes: &[u32], sources: &[(&str, Source<'_>)], draws: usize) -> Vec<AheadRecord> {
    let receivers = viewport(0);
    let per_scene: Vec<Vec<AheadRecord>> = scenes
        .par_iter()
        .map(|&id| {
            let seq = MotionSequence::generate(id);
            let mut out = Vec::new();
            for t in FRAMES_T {
                for tau in HORIZONS {
                    for (name, src) in sources {
                        let v = guesses(src, &seq, t, tau, &receivers);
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
                            control: name.to_string(),
                            expected_mse: total / receivers.len() as f64,
                        });
                    }
                }
            }
            out
        })
        .collect();
    per_scene.into_iter().flatten().collect()
}
