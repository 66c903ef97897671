//! The extra heads' data and their use behind the correction boundary: the causal input path
//! cannot see the future, and the corrected output stays unbiased with any head as control.

use datagen::SceneRange;
use datagen::motion::{HeadRows, MotionSequence, causal_features};

use glam::DVec3;

/// Two sequences that agree up to frame 12 and differ after it give identical causal rows for
/// every row at t <= 12 - and different privileged parts where the future matters.
#[test]
fn the_student_input_is_the_same_whatever_the_future_holds() {
    let a = MotionSequence::generate(60);
    let mut b = a.clone();
    for frame in b.frames.iter_mut().skip(13) {
        for s in frame.iter_mut() {
            s.center += DVec3::new(0.7, -0.4, 0.0);
        }
    }
    let scenes = SceneRange { first: 60, last: 60 };
    let (ra, rb) = (HeadRows::of_sequences(scenes, std::slice::from_ref(&a)), HeadRows::of_sequences(scenes, &[b]));
    let (mut same, mut differ) = (0, 0);
    for k in 0..ra.rows() {
        // Rows with t <= 12 (all rows whose causal frames are untouched) must agree exactly.
        let future_moved = ra.privileged[k].future != rb.privileged[k].future;
        let history_moved =
            ra.stale_label[k] != rb.stale_label[k] || ra.stale_prior_features[k] != rb.stale_prior_features[k];
        if !history_moved {
            assert_eq!(ra.causal[k], rb.causal[k], "row {k}: causal input changed with the future");
            same += 1;
            differ += future_moved as usize;
        }
    }
    assert!(same > 500 && differ > 100, "rows with an unchanged history whose future moved: {differ} of {same}");
}

/// R1 with a head's predictions as the control is unbiased: the exact mean over all 36
/// possible draws equals the exact radiance, whatever the control.
#[test]
fn corrected_output_is_unbiased_with_every_head_control() {
    use renderer::estimator::{Frozen, PhysicalQueries};
    let seq = MotionSequence::generate(58);
    let (t, tau, i) = (10, 4, 20 * 64 + 30);
    struct Truth(Vec<bool>);
    impl PhysicalQueries for Truth {
        fn query(&mut self, j: usize) -> bool {
            self.0[j]
        }
    }
    let truth: Vec<bool> = (0..36).map(|j| seq.visible(t + tau, i, j)).collect();
    let b: Vec<renderer::Rgb> = (0..36).map(|j| seq.scene.unoccluded(i, j)).collect();
    let exact: renderer::Rgb =
        (0..3).map(|c| (0..36).map(|j| b[j][c] * truth[j] as u8 as f64).sum()).collect::<Vec<_>>().try_into().unwrap();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("checkpoints/heads");
    let student = infer::Checkpoint::load(&dir.join("future-student-distilled.safetensors")).unwrap();
    let feats: Vec<f64> = (0..36)
        .flat_map(|j| causal_features(&seq.frames[t - 1], &seq.frames[t], seq.scene.emitters[j].position, i, tau).0)
        .collect();
    // The counterfactual head with the evidence of the term's nearest anchor at t = 0.
    let cf = infer::Checkpoint::load(&dir.join("counterfactual.safetensors")).unwrap();
    let cf_feats: Vec<f64> = (0..36)
        .flat_map(|j| {
            let e = datagen::counterfactual::evidence(&seq.scene, i, j, 0.3);
            datagen::counterfactual::cf_features(i, seq.scene.emitters[j].position, &seq.frames[t + tau], &e)
        })
        .collect();
    let controls: Vec<Vec<f64>> = vec![
        student.predict(&feats).iter().map(|&p| p as f64).collect(),
        cf.predict(&cf_feats).iter().map(|&p| p as f64).collect(),
        (0..36).map(|j| if truth[j] { 0.0 } else { 1.0 }).collect(), // adversarial: always wrong
        vec![0.5; 36],
    ];
    let w: Vec<f64> = b.iter().map(|&x| datagen::scene::luminance(x)).collect();
    for vhat in controls {
        let f = Frozen::new(b.clone(), &vhat, &w).unwrap();
        let mut mean = [0.0; 3];
        for j in 0..36 {
            let q = f.proposal()[j];
            // The midpoint uniform of term j's CDF interval selects j.
            let lo: f64 = f.proposal()[..j].iter().sum();
            let y = f.correct(&f.sample(&[lo + 0.5 * q], &mut Truth(truth.clone())));
            (0..3).for_each(|c| mean[c] += q * y[c]);
        }
        for c in 0..3 {
            assert!(
                (mean[c] - exact[c]).abs() <= 1e-12 * exact[c].abs().max(1.0),
                "biased: {} vs {}",
                mean[c],
                exact[c]
            );
        }
    }
}
