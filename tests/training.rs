//! burn training: determinism, exact resume, validation-based choice, and agreement between
//! burn's forward and the burn-free `infer` path. All burn-using tests live in this one file so
//! the suite links burn into one test binary.

use datagen::oracle::{Sphere, clearance};
use datagen::{RayDataset, SceneRange, Split, SplitPlan};
use glam::DVec3;
use train::{Augment, TrainConfig, TrainingData};

fn tiny(augment: Augment) -> (TrainConfig, TrainingData) {
    let cfg = TrainConfig {
        epochs: 4,
        rays_per_scene: 96,
        train_ids: SceneRange::new(0, 7).unwrap(),
        val_ids: SceneRange::new(48, 49).unwrap(),
        hidden: vec![12, 12],
        augment,
        ..TrainConfig::paper()
    };
    let tr = RayDataset::generate("train", cfg.train_ids, cfg.rays_per_scene, || {}).unwrap();
    let va = RayDataset::generate("val", cfg.val_ids, cfg.rays_per_scene, || {}).unwrap();
    let data = TrainingData::new(&tr, &va, augment);
    (cfg, data)
}

fn run(
    cfg: &TrainConfig,
    data: &TrainingData,
    dir: Option<&std::path::Path>,
    stop: Option<usize>,
) -> Option<train::RunOutcome> {
    train::train(cfg, data, dir, stop, |_, _| {}).unwrap()
}

#[test]
fn same_seed_same_checkpoint_bytes_and_a_new_seed_differs() {
    let (cfg, data) = tiny(Augment::Reflections);
    let a = run(&cfg, &data, None, None).unwrap().checkpoint.to_bytes();
    let b = run(&cfg, &data, None, None).unwrap().checkpoint.to_bytes();
    assert_eq!(a, b);
    let other = TrainConfig { seed: 2, ..cfg };
    assert_ne!(run(&other, &data, None, None).unwrap().checkpoint.to_bytes(), a);
}

#[test]
fn an_interrupted_run_resumes_to_the_same_bytes() {
    let (cfg, data) = tiny(Augment::None);
    let whole = run(&cfg, &data, None, None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    assert!(run(&cfg, &data, Some(dir.path()), Some(2)).is_none(), "stopped after epoch 2");
    let resumed = run(&cfg, &data, Some(dir.path()), None).unwrap();
    assert_eq!(resumed.epochs_run_here, 2, "only epochs 3 and 4 run after the resume");
    assert_eq!(resumed.checkpoint.to_bytes(), whole.checkpoint.to_bytes());
    let strip = |c: &[train::EpochRecord]| c.iter().map(|r| (r.epoch, r.train_bce, r.val_bce)).collect::<Vec<_>>();
    assert_eq!(strip(&resumed.curve), strip(&whole.curve), "curve identical apart from wall times");
    // A different configuration refuses to resume someone else's state.
    let dir2 = tempfile::tempdir().unwrap();
    run(&cfg, &data, Some(dir2.path()), Some(1));
    let other = TrainConfig { learning_rate: 5e-3, ..cfg };
    let e = train::train(&other, &data, Some(dir2.path()), None, |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("different configuration"), "{e}");
}

#[test]
fn the_checkpoint_is_the_epoch_with_the_lowest_validation_bce() {
    let (cfg, data) = tiny(Augment::None);
    let cfg = TrainConfig { epochs: 8, learning_rate: 1e-2, ..cfg };
    let o = run(&cfg, &data, None, None).unwrap();
    let best = o.curve.iter().min_by(|a, b| a.val_bce.partial_cmp(&b.val_bce).unwrap()).unwrap();
    assert_eq!(o.selected_epoch, best.epoch);
    assert_eq!(o.checkpoint.metadata()["selected_epoch"], best.epoch.to_string());
    // The checkpoint really holds that epoch's weights: its validation BCE, recomputed by
    // `infer`, matches the curve's entry for the selected epoch.
    let va = RayDataset::generate("val", cfg.val_ids, cfg.rays_per_scene, || {}).unwrap();
    let p = o.checkpoint.predict(&va.features);
    let s = infer::metrics::score(&p, &va.label);
    assert!((s.bce - best.val_bce).abs() < 1e-5, "{} vs {}", s.bce, best.val_bce);
}

/// f64 reference logits of standardised rows, and for each row a rigorous bound on the error of
/// any f32 evaluation (summation in any order, with or without FMA): per layer
/// `|δout| <= γ_{n+1} (|b| + Σ|w||a|) + Σ|w| |δin|`, `γ_k = k u / (1 - k u)`, `u = 2^-24`, ReLU
/// 1-Lipschitz; input rounding of the f32 standardised values is the same on both paths.
fn reference_with_bound(ck: &infer::Checkpoint, x: &[f32]) -> Vec<(f64, f64)> {
    let u = 2f64.powi(-24);
    let layers = ck.layers();
    x.chunks_exact(16)
        .map(|row| {
            let mut a: Vec<f64> = row.iter().map(|&v| v as f64).collect();
            let mut err = vec![0.0f64; 16];
            for (k, l) in layers.iter().enumerate() {
                let g = (l.inputs + 1) as f64 * u / (1.0 - (l.inputs + 1) as f64 * u);
                let (mut na, mut ne) = (vec![0.0; l.outputs], vec![0.0; l.outputs]);
                for o in 0..l.outputs {
                    let w = &l.weight[o * l.inputs..(o + 1) * l.inputs];
                    let s: f64 = l.bias[o] as f64 + w.iter().zip(&a).map(|(&w, &a)| w as f64 * a).sum::<f64>();
                    let mag: f64 =
                        (l.bias[o] as f64).abs() + w.iter().zip(&a).map(|(&w, &a)| (w as f64 * a).abs()).sum::<f64>();
                    let prop: f64 = w.iter().zip(&err).map(|(&w, &e)| (w as f64).abs() * e).sum();
                    let last = k + 1 == layers.len();
                    na[o] = if last { s } else { s.max(0.0) };
                    ne[o] = g * mag * (1.0 + 1e-9) + prop;
                }
                a = na;
                err = ne;
            }
            (a[0], err[0])
        })
        .collect()
}

fn burn_vs_infer(file: &str) -> (f32, f64, f64) {
    let path = format!("{}/checkpoints/{file}", env!("CARGO_MANIFEST_DIR"));
    let ck = infer::Checkpoint::load(std::path::Path::new(&path)).unwrap();
    let test = RayDataset::generate("test", SplitPlan::default().range(Split::Test), 1536, || {}).unwrap();
    let device = burn::tensor::Device::flex();
    let net = model::VisibilityPrior::from_dense(ck.layers(), &device);
    assert_eq!(net.to_dense(), ck.layers(), "burn <-> checkpoint layout conversion is exact");
    let mut x = vec![0.0f32; test.features.len()];
    for (row, z) in test.features.chunks_exact(16).zip(x.chunks_exact_mut(16)) {
        infer::standardize_into(row, ck.input_mean(), ck.input_std(), z);
    }
    let reference = reference_with_bound(&ck, &x);
    let t = burn::tensor::Tensor::<2>::from_data(burn::tensor::TensorData::new(x, [test.rows(), 16]), &device);
    let burn_p = burn::tensor::activation::sigmoid(net.forward(t)).into_data();
    let burn_p = burn_p.as_slice::<f32>().unwrap();
    let ours = ck.predict(&test.features);
    let (mut worst, mut worst_ratio, mut widest) = (0.0f32, 0.0f64, 0.0f64);
    // Each path's largest distance from the f64 evaluation: [burn, infer].
    let mut from_f64 = [0.0f64; 2];
    for ((&b, &i), &(z, e)) in burn_p.iter().zip(&ours).zip(&reference) {
        let p = 1.0 / (1.0 + (-z).exp());
        // Sigmoid is 1/4-Lipschitz; each f32 sigmoid adds a few ulps of rounding.
        let bound = 0.25 * e + 4.0 * f32::EPSILON as f64;
        for (got, far) in [b as f64, i as f64].into_iter().zip(&mut from_f64) {
            assert!((got - p).abs() <= bound, "{file}: |{got} - {p}| exceeds the f32 forward-error bound {bound:e}");
            *far = far.max((got - p).abs());
        }
        worst = worst.max((b - i).abs());
        worst_ratio = worst_ratio.max((b - i).abs() as f64 / (2.0 * bound));
        widest = widest.max(bound);
    }
    println!(
        "{file}: max |burn - infer| = {worst:e}; largest per-row bound {widest:e}; worst ratio to 2*bound {worst_ratio:.3}; \
         max distance from the f64 evaluation: burn {:.2e}, infer {:.2e}",
        from_f64[0], from_f64[1]
    );
    (worst, worst_ratio, widest)
}

#[test]
fn burn_and_infer_agree_on_the_whole_test_split() {
    // The paper-protocol prior (logits within about ±12): agreement to 1e-6, as the issue asks
    // and as the paper reports for NumPy vs PyTorch (1.19e-7).
    let (worst, ..) = burn_vs_infer("prior-paper.safetensors");
    // docs/RESULTS.md "Inference agreement" quotes these lines (`-- --nocapture`).
    eprintln!("paper prior: max |burn - infer| = {worst:e}");
    assert!(worst <= 1e-6, "paper prior: max |burn - infer| = {worst:e}");
    // The improved prior is sharper (logits up to ~50), so f32 rounding alone moves
    // probabilities by several 1e-6 on either path; both stay inside the rigorous bound.
    let (worst, ratio, _) = burn_vs_infer("prior.safetensors");
    eprintln!("improved prior: max |burn - infer| = {worst:e}, largest share of the f32 bound used = {ratio:e}");
    assert!(ratio <= 1.0);
}

#[test]
fn reflections_are_exact_symmetries_of_the_oracle() {
    for id in 0..20 {
        let s = datagen::Scene::generate(id);
        for (i, j) in [(0, 0), (100, 5), (2047, 35), (1000, 17)] {
            let p = datagen::scene::receiver_position(i);
            let l = s.emitters[j].position;
            let d = clearance(p, l, &s.spheres);
            for (sx, sy) in [(-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
                let f = |v: DVec3| DVec3::new(sx * v.x, sy * v.y, v.z);
                let refl: Vec<Sphere> =
                    s.spheres.iter().map(|q| Sphere { center: f(q.center), radius: q.radius }).collect();
                assert_eq!(clearance(f(p), f(l), &refl).to_bits(), d.to_bits(), "scene {id} term ({i},{j})");
            }
        }
    }
}

#[test]
fn bad_configurations_are_refused() {
    let (cfg, data) = tiny(Augment::None);
    for bad in [
        TrainConfig { epochs: 0, ..cfg.clone() },
        TrainConfig { learning_rate: f64::NAN, ..cfg.clone() },
        TrainConfig { hidden: vec![0], ..cfg.clone() },
    ] {
        assert!(train::train(&bad, &data, None, None, |_, _| {}).is_err());
    }
    #[cfg(not(feature = "wgpu"))]
    {
        let w = TrainConfig { backend: train::Backend::Wgpu, ..cfg };
        assert!(train::train(&w, &data, None, None, |_, _| {}).unwrap_err().to_string().contains("not available"));
    }
}

/// The shipped checkpoints are what `aureole train --preset …` makes, byte for byte (flex).
/// The improved runs take about a minute each on 2 cores.
#[test]
fn slow_shipped_checkpoints_reproduce_byte_for_byte() {
    let varied = TrainConfig { family: datagen::Family::Varied, ..TrainConfig::improved() };
    for (file, cfg) in [
        ("prior-paper.safetensors", TrainConfig::paper()),
        ("prior.safetensors", TrainConfig::improved()),
        ("prior-varied.safetensors", varied),
    ] {
        let shipped = std::fs::read(format!("{}/checkpoints/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let plan = SplitPlan::new(cfg.train_ids, cfg.val_ids, SplitPlan::default().range(Split::Test)).unwrap();
        let gen_split = |split: Split| {
            RayDataset::generate_family(cfg.family, split.name(), plan.range(split), cfg.rays_per_scene, || {}).unwrap()
        };
        let (tr, va) = (gen_split(Split::Train), gen_split(Split::Val));
        let data = TrainingData::new(&tr, &va, cfg.augment);
        let ck = run(&cfg, &data, None, None).unwrap().checkpoint;
        assert!(ck.to_bytes() == shipped, "{file} is not reproduced by `{}`", cfg.command());
    }
}

/// wgpu (lavapipe without a GPU) trains the same model as the CPU: a handful of steps from the
/// same initial weights and batches, compared weight by weight with flex. Built and run by CI
/// with `--features wgpu`, so the backend cannot rot.
#[cfg(feature = "wgpu")]
#[test]
fn wgpu_training_matches_the_cpu() {
    let (cfg, data) = tiny(Augment::None);
    let cfg = TrainConfig { epochs: 2, batch_size: 64, ..cfg };
    let cpu = run(&cfg, &data, None, None).unwrap();
    let gpu = run(&TrainConfig { backend: train::Backend::Wgpu, ..cfg.clone() }, &data, None, None).unwrap();
    let steps = 2 * data.train.rows().div_ceil(64);
    let mut worst = 0.0f32;
    for (a, b) in cpu.checkpoint.layers().iter().zip(gpu.checkpoint.layers()) {
        for (x, y) in a.weight.iter().zip(&b.weight).chain(a.bias.iter().zip(&b.bias)) {
            worst = worst.max((x - y).abs());
        }
    }
    println!("wgpu vs flex after {steps} Adam steps: max |Δw| = {worst:e}");
    assert!(worst < 1e-3, "wgpu drifted from the CPU: max |Δw| = {worst:e} after {steps} steps");
    for (a, b) in cpu.curve.iter().zip(&gpu.curve) {
        assert!((a.val_bce - b.val_bce).abs() < 1e-4, "epoch {}: val BCE {} vs {}", a.epoch, a.val_bce, b.val_bce);
    }
}

/// P3 on a case with a known answer: the teacher sees a hidden fair bit h that the causal
/// student cannot; distillation on the teacher's probabilities (soft BCE) drives the student
/// to the causal optimum, the teacher's average over h, not to either branch.
#[test]
fn p3_distillation_learns_the_teacher_average_and_not_the_hidden_bit() {
    use datagen::rng::{SceneRng, Stream};
    use train::head::{HeadData, HeadSpec, fit_head};
    let table = [[0.05f32, 0.45], [0.2, 0.9], [0.7, 0.9], [0.1, 0.3]];
    let average: Vec<f32> = table.iter().map(|t| (t[0] + t[1]) / 2.0).collect();
    let mut rng = SceneRng::new("tests/training/p3", Stream::Labels);
    let mut draw = |n: usize| {
        let (mut x, mut soft, mut hard) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..n {
            let c = rng.below(4) as usize;
            let h = rng.below(2) as usize;
            x.extend([c as f64, (c % 2) as f64]);
            soft.push(table[c][h]);
            hard.push((rng.uniform() < table[c][h] as f64) as u8 as f32);
        }
        (x, soft, hard)
    };
    let (xt, soft, _) = draw(8192);
    let (xv, _, yv) = draw(4096);
    let spec = HeadSpec {
        epochs: 30,
        batch_size: 64,
        hidden: vec![8, 8],
        ..HeadSpec::standard("p3-student", vec!["x".into(), "x_mod_2".into()], 5)
    };
    let run = fit_head(&spec, &HeadData { x_train: &xt, y_train: &soft, x_val: &xv, y_val: &yv }).unwrap();
    let p = run.checkpoint.predict(&[0.0, 0.0, 1.0, 1.0, 2.0, 0.0, 3.0, 1.0]);
    for c in 0..4 {
        assert!((p[c] - average[c]).abs() < 0.03, "x = {c}: student {} vs teacher average {}", p[c], average[c]);
    }
    // No causal predictor beats the average on fresh labels; the student comes close to it.
    let bce = |q: &[f32]| -> f64 {
        let mut s = 0.0;
        for (k, &y) in yv.iter().enumerate() {
            let c = xv[2 * k] as usize;
            let q = q[c] as f64;
            s -= y as f64 * q.ln() + (1.0 - y as f64) * (1.0 - q).ln();
        }
        s / yv.len() as f64
    };
    let best = bce(&average);
    assert!(bce(&p) >= best - 1e-3 && bce(&p) < best + 0.01, "student {} vs optimum {best}", bce(&p));
    // Soft targets outside [0, 1] or NaN features are refused, not trained on.
    let bad = vec![1.5f32; soft.len()];
    assert!(fit_head(&spec, &HeadData { x_train: &xt, y_train: &bad, x_val: &xv, y_val: &yv }).is_err());
}

/// Issue 12: resume state is validated (shapes, dtypes, epoch counts, the recorded best), never
/// trusted: each damage is a typed `ResumeCorrupt`, not a panic.
#[test]
fn damaged_resume_state_is_refused() {
    use datagen::tensorfile::{Tensor, Values, encode, parse_verified};
    let (cfg, data) = tiny(Augment::None);
    let dir = tempfile::tempdir().unwrap();
    assert!(run(&cfg, &data, Some(dir.path()), Some(2)).is_none());
    let state = dir.path().join("state.safetensors");
    let good = std::fs::read(&state).unwrap();
    // Rewrite the state with `edit` applied to its tensors and metadata (fresh checksum).
    type Tensors = Vec<(String, Vec<usize>, Vec<f32>)>;
    let rewrite = |edit: &dyn Fn(&mut Tensors, &mut std::collections::BTreeMap<String, String>)| {
        let (st, mut meta) = parse_verified(&state, &good).unwrap();
        let mut t: Tensors = st
            .names()
            .iter()
            .map(|n| {
                let v = st.tensor(n).unwrap();
                let f = v.data().chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
                (n.to_string(), v.shape().to_vec(), f)
            })
            .collect();
        meta.remove("content_sha256");
        edit(&mut t, &mut meta);
        let tensors: Vec<Tensor> =
            t.iter().map(|(n, s, v)| Tensor { name: n, shape: s.clone(), data: Values::F32(v) }).collect();
        std::fs::write(&state, encode(&tensors, &meta)).unwrap();
        train::train(&cfg, &data, Some(dir.path()), None, |_, _| {}).unwrap_err().to_string()
    };
    let flat = |t: &mut Vec<(String, Vec<usize>, Vec<f32>)>, _: &mut std::collections::BTreeMap<String, String>| {
        let w = t.iter_mut().find(|x| x.0 == "current.0.weight").unwrap();
        w.1 = vec![w.2.len()];
    };
    for (what, e) in [
        ("1-D weights", rewrite(&flat)),
        ("best epoch past the curve", rewrite(&|_, m| drop(m.insert("best_epoch".into(), "9".into())))),
        ("epochs past the run", rewrite(&|_, m| drop(m.insert("epochs_done".into(), "99".into())))),
        ("zero epochs", rewrite(&|_, m| drop(m.insert("epochs_done".into(), "0".into())))),
        ("a best that is not its curve entry", rewrite(&|_, m| drop(m.insert("best_val_bce_bits".into(), "0".into())))),
        (
            "NaN weights",
            rewrite(&|t, _| {
                t.iter_mut().for_each(|x| {
                    if x.0 == "best.1.bias" {
                        x.2[0] = f32::NAN
                    }
                })
            }),
        ),
    ] {
        assert!(e.contains("resume state") && e.contains("unusable"), "{what}: {e}");
    }
    std::fs::write(&state, &good).unwrap();
    assert!(run(&cfg, &data, Some(dir.path()), None).is_some(), "the undamaged state still resumes");
}

#[allow(dead_code)] // shared with tests/fuzz.rs, which uses all of it
#[path = "common/mutate.rs"]
mod mutate;

/// Issue 12, part 5: the resume-state reader under raw and structure-aware mutations of a real
/// state file: never a panic (the long campaign: `-- --ignored`, figures in RELIABILITY.md).
fn fuzz_resume_state(executions: u64, tag: &str) -> mutate::Campaign {
    let (cfg, data) = tiny(Augment::None);
    let dir = tempfile::tempdir().unwrap();
    assert!(run(&cfg, &data, Some(dir.path()), Some(2)).is_none());
    let seed = std::fs::read(dir.path().join(train::RESUME_STATE_FILE)).unwrap();
    assert_eq!(train::check_resume_state(&seed, &cfg).unwrap(), 2);
    mutate::campaign(tag, &[seed], executions, |b| train::check_resume_state(b, &cfg).is_ok())
}

#[test]
fn fuzz_the_resume_state_reader() {
    let c = fuzz_resume_state(20_000, "resume-state");
    eprintln!(
        "fuzz resume-state: {} executions, {} accepted, slowest {:.3} ms, 0 panics",
        c.executions,
        c.accepted,
        c.slowest_seconds * 1e3
    );
}

#[test]
#[ignore]
fn long_fuzz_the_resume_state_reader() {
    let n = std::env::var("AUREOLE_FUZZ_EXECUTIONS").ok().and_then(|s| s.parse().ok()).unwrap_or(3_400_000);
    let c = fuzz_resume_state(n, "resume-state-long");
    eprintln!(
        "fuzz resume-state: {} executions, {} accepted, slowest {:.3} ms, 0 panics",
        c.executions,
        c.accepted,
        c.slowest_seconds * 1e3
    );
    assert!(c.slowest_seconds < 1.0);
}
