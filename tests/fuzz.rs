//! Fuzzing the loaders and scene validation on stable Rust (issue 12, part 5): raw and
//! structure-aware mutations of valid files (`common::mutate`), every input under
//! `catch_unwind`. A panic saves the input under `tests/data/fuzz-crashes/` and fails; inputs
//! that once broke a loader are kept under `tests/data/hostile/` and replayed here. The normal
//! run does what fits the CI budget; `--ignored` runs the long campaign (figures in
//! docs/RELIABILITY.md). The resume-state reader is fuzzed in `tests/training.rs` (it lives in
//! the crate that links burn).

#[path = "common/mutate.rs"]
mod mutate;

use std::path::Path;

use datagen::oracle::Sphere;
use datagen::rng::{SceneRng, Stream};
use datagen::{RayDataset, Scene, SceneRange};
use glam::DVec3;
use infer::Checkpoint;
use mutate::{Campaign, campaign};
use renderer::certificate::{Ledger, Rule};

fn checkpoint_seeds() -> Vec<Vec<u8>> {
    ["prior.safetensors", "prior-paper.safetensors", "heads/counterfactual.safetensors"]
        .iter()
        .map(|f| std::fs::read(Path::new("checkpoints").join(f)).unwrap())
        .collect()
}

fn checkpoint_target(bytes: &[u8]) -> bool {
    match Checkpoint::from_bytes(Path::new("fuzz"), bytes) {
        Ok(ck) => {
            // A checkpoint that loads must evaluate without panicking.
            let p = ck.predict(&vec![0.5; ck.inputs() * 3]);
            assert!(p.iter().all(|v| (0.0..=1.0).contains(v)));
            true
        }
        Err(e) => {
            assert!(!e.to_string().is_empty());
            false
        }
    }
}

fn dataset_seeds() -> Vec<Vec<u8>> {
    let d = RayDataset::generate("train", SceneRange::new(0, 1).unwrap(), 8, || {}).unwrap();
    vec![d.to_bytes()]
}

fn dataset_target(bytes: &[u8]) -> bool {
    RayDataset::from_bytes(Path::new("fuzz"), bytes, None).is_ok()
}

/// Points files (`datagen::pointsfile`): the hand-written point scene's receivers, with shared
/// and with per-point normals and albedo.
fn points_file_seeds() -> Vec<Vec<u8>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/alcove.toml");
    let scene = datagen::scenefile::load(&path).unwrap().scene;
    let each = datagen::pointsfile::PointsData::of(&scene).expect("alcove.toml has point receivers");
    let n = each.positions.len();
    let shared = datagen::pointsfile::PointsData { normals: vec![[0.0, 0.0, 1.0]; n], ..each.clone() };
    let each =
        datagen::pointsfile::PointsData { albedo: (0..n).map(|i| [0.5, i as f64 / 64.0, 0.25]).collect(), ..each };
    vec![datagen::pointsfile::encode(&shared), datagen::pointsfile::encode(&each)]
}

/// A points file decodes into rows of one length each, or is refused naming the file.
fn points_file_target(bytes: &[u8]) -> bool {
    match datagen::pointsfile::decode(Path::new("fuzz.safetensors"), bytes) {
        Ok(d) => {
            assert!(!d.positions.is_empty());
            assert_eq!((d.normals.len(), d.albedo.len()), (d.positions.len(), d.positions.len()));
            true
        }
        Err(e) => {
            assert!(e.to_string().starts_with("fuzz.safetensors"), "{e}");
            false
        }
    }
}

/// A scene with some fields replaced by hostile values: validation must refuse it or the
/// oracle, the certificate ledger and its checks must all run on it without panicking.
fn scene_trial(rng: &mut SceneRng) -> bool {
    let hostile = [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e200, -1e-300, 5e-324, 1e16, f64::MAX];
    let pick = |rng: &mut SceneRng| hostile[rng.below(hostile.len() as u64) as usize];
    let mut s = Scene::generate(rng.below(64) as u32);
    for _ in 0..1 + rng.below(3) {
        let (ks, ke, ka) = (
            rng.below(s.spheres.len().max(1) as u64) as usize,
            rng.below(s.emitters.len() as u64) as usize,
            rng.below(s.albedo.len() as u64) as usize,
        );
        match rng.below(5) {
            0 if !s.spheres.is_empty() => s.spheres[ks].radius = pick(rng),
            1 if !s.spheres.is_empty() => s.spheres[ks].center.z = pick(rng),
            2 => s.emitters[ke].position.x = pick(rng),
            3 => s.albedo[ka][0] = pick(rng),
            4 => s.spheres.truncate(rng.below(5) as usize),
            _ => {}
        }
    }
    let valid = s.validate().is_ok();
    if valid {
        let _ = s.clearance(rng.below(2048) as usize, rng.below(36) as usize);
    }
    // The ledger is public API: it must refuse or handle any geometry, valid scene or not.
    let (p, l) = (DVec3::new(pick(rng), 0.3, 0.0), DVec3::new(0.1, 0.2, 3.0));
    if let Ok(mut ledger) = Ledger::new(&s.spheres) {
        let f = ledger.record(p, l);
        let moved: Vec<Sphere> =
            s.spheres.iter().map(|q| Sphere { center: q.center + DVec3::splat(pick(rng)), radius: q.radius }).collect();
        let _ = ledger.advance(&moved);
        for rule in [Rule::GlobalLedger, Rule::PerSphere, Rule::Snapshot] {
            let _ = ledger.valid(&f, pick(rng).abs(), rule);
        }
    }
    valid
}

fn report(name: &str, c: &Campaign) {
    eprintln!(
        "fuzz {name}: {} executions, {} accepted, slowest {:.3} ms, 0 panics",
        c.executions,
        c.accepted,
        c.slowest_seconds * 1e3
    );
}

fn scene_campaign(executions: u64, tag: &str) -> Campaign {
    let mut rng = SceneRng::new(tag, Stream::Spheres);
    let mut c = Campaign::default();
    for _ in 0..executions {
        let t0 = std::time::Instant::now();
        c.accepted += scene_trial(&mut rng) as u64;
        c.slowest_seconds = c.slowest_seconds.max(t0.elapsed().as_secs_f64());
        c.executions += 1;
    }
    c
}

/// One campaign over every target: `n` executions for (checkpoint, dataset, scene, scene
/// file, points file); `suffix` names the campaign, so the quick sample and the normal run
/// mutate differently.
fn fuzz_every_target(n: [u64; 5], suffix: &str) {
    let c = campaign(&format!("checkpoint{suffix}"), &checkpoint_seeds(), n[0], checkpoint_target);
    report("checkpoint", &c);
    assert!(c.accepted >= 3, "the valid seeds load");
    let c = campaign(&format!("dataset{suffix}"), &dataset_seeds(), n[1], dataset_target);
    report("dataset", &c);
    assert!(c.accepted >= 1);
    let c = scene_campaign(n[2], &format!("tests/fuzz/scene{suffix}"));
    report("scene", &c);
    let c = mutate::campaign_with(
        &format!("scene-file{suffix}"),
        &scene_file_seeds(),
        n[3],
        mutate::Mutator::text,
        scene_file_target,
    );
    report("scene-file", &c);
    assert!(c.accepted >= 1, "the exported scene loads");
    let c = campaign(&format!("points-file{suffix}"), &points_file_seeds(), n[4], points_file_target);
    report("points-file", &c);
    assert!(c.accepted >= 2, "the valid seeds load");
}

/// The fast tier's sample (a few seconds).
#[test]
fn fuzz_loaders_and_scene_validation_quick() {
    fuzz_every_target([2_000, 1_000, 1_000, 200, 1_000], "-quick");
}

/// The normal run: 103,000 executions, what fits the CI budget (the long run is below).
#[test]
fn slow_fuzz_loaders_and_scene_validation() {
    fuzz_every_target([40_000, 20_000, 20_000, 3_000, 20_000], "");
}

fn scene_file_seeds() -> Vec<Vec<u8>> {
    // A generated scene and the hand-written examples: a grid, point receivers, and announced
    // motion with views.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut seeds = vec![datagen::scenefile::export(&datagen::Scene::generate(100), "floor36").into_bytes()];
    for f in ["atrium.toml", "alcove.toml", "carousel.toml"] {
        seeds.push(std::fs::read(root.join(f)).unwrap());
    }
    seeds
}

/// A scene file either loads into a valid scene or is refused with an error naming the file.
fn scene_file_target(bytes: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(bytes) else { return false };
    match datagen::scenefile::parse(text, Path::new("fuzz.toml")) {
        Ok(f) => {
            f.scene.validate().unwrap();
            if let Some(a) = &f.schedule {
                a.check(&f.scene).unwrap();
            }
            true
        }
        Err(e) => {
            assert!(e.to_string().starts_with("fuzz.toml"), "{e}");
            false
        }
    }
}

/// The long campaign: `cargo test --release --test fuzz -- --ignored --nocapture`
/// (`AUREOLE_FUZZ_EXECUTIONS` per target, default 3.4e6: 1.36e7 over its four targets).
#[test]
#[ignore]
fn long_fuzz_campaign() {
    let n = std::env::var("AUREOLE_FUZZ_EXECUTIONS").ok().and_then(|s| s.parse().ok()).unwrap_or(3_400_000);
    let runs: Vec<(&str, Campaign)> = std::thread::scope(|s| {
        let a = s.spawn(|| campaign("checkpoint-long", &checkpoint_seeds(), n, checkpoint_target));
        let b = s.spawn(|| campaign("dataset-long", &dataset_seeds(), n, dataset_target));
        let c = scene_campaign(n, "tests/fuzz/scene-long");
        let d = campaign("points-file-long", &points_file_seeds(), n, points_file_target);
        vec![("checkpoint", a.join().unwrap()), ("dataset", b.join().unwrap()), ("scene", c), ("points file", d)]
    });
    for (name, c) in &runs {
        report(name, c);
        assert!(c.slowest_seconds < 1.0, "{name}: an input took {:.3} s", c.slowest_seconds);
    }
}

/// Inputs that once made a loader panic, hang or read without bound (found by review and by
/// the fuzzer): each is refused with an error now.
#[test]
fn hostile_regression_files_are_refused() {
    let dir = Path::new("tests/data/hostile");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let bytes = std::fs::read(&p).unwrap();
        assert!(!checkpoint_target(&bytes), "{} loads as a checkpoint", p.display());
        assert!(!dataset_target(&bytes), "{} loads as a dataset", p.display());
        n += 1;
    }
    assert!(n >= 3, "the regression files are there");
}
