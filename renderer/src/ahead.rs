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
pub fn run(
    scenes: &[u32],
    sources: &[(&str, Source<'_>)],
    p_const: f64,
    draws: usize,
) -> Result<Vec<AheadRecord>, UnsupportedControl> {
    for (_, src) in sources {
        src.supported_by("a control prepared ahead", &TAKES)?;
    }
    let receivers = viewport(0);
    let per_scene: Vec<Vec<AheadRecord>> = scenes
        .par_iter()
        .map(|&id| {
            let seq = MotionSequence::generate(id);
            let mut out = Vec::new();
            for t in FRAMES_T {
                for tau in HORIZONS {
                    for (name, src) in sources {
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
                            control: name.to_string(),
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
