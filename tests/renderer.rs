//! World memory, the contradiction guard, the active proposal's detection bound (P14), and
//! the determinism of study records.

use renderer::memory::ScreenHistory;
use renderer::memory::{WorldMemory, key};
use renderer::methods::{Method, OnlineState, control_into, proposal_into};
use renderer::study::{StudyConfig, run};

#[test]
fn the_guard_revokes_trust_but_keeps_values_as_controls() {
    let mut m = WorldMemory::default();
    m.commit(key(5, 3), true);
    m.commit(key(5, 4), false);
    assert_eq!(m.trusted(key(5, 3)), Some(true));
    assert!(m.contradicts(key(5, 3), false));
    assert!(!m.contradicts(key(5, 3), true));
    assert!(!m.contradicts(key(6, 0), false), "no record, no contradiction");
    m.revoke();
    assert_eq!(m.trusted(key(5, 3)), None, "revoked: no longer trusted");
    assert_eq!(m.get(key(5, 3)).map(|r| r.visible()), Some(true), "value kept as a fallible control");
    assert!(!m.contradicts(key(5, 3), false), "untrusted records cannot be contradicted");
    m.commit(key(5, 4), true);
    assert_eq!(m.trusted(key(5, 4)), Some(true), "new observations are trusted in the new epoch");
    assert_eq!(m.len(), 2, "memory holds only what was observed");
}

fn state<'a>(memory: &'a WorldMemory, screen: &'a ScreenHistory, prior: &'a [f32]) -> OnlineState<'a> {
    OnlineState { memory, screen, prior, p_const: 0.64 }
}

#[test]
fn controls_follow_the_protocol_table() {
    let mut memory = WorldMemory::default();
    memory.commit(key(0, 1), false);
    let mut screen = ScreenHistory::default();
    screen.record(key(0, 2), true);
    screen.end_frame();
    let prior = [0.3f32; 36];
    let s = state(&memory, &screen, &prior);
    let v = |m: Method| {
        let mut out = Vec::new();
        control_into(m.spec(), 0, &s, &mut out);
        out
    };
    assert!(v(Method::RawImportance).iter().all(|&x| x == 0.0));
    assert_eq!(v(Method::NeuralCv)[1], 0.3f32 as f64);
    assert_eq!(v(Method::ScreenCv)[2], 1.0);
    assert_eq!(v(Method::ScreenCv)[1], 0.3f32 as f64, "screen history ignores world memory");
    assert_eq!(v(Method::WorldCv)[1], 0.0);
    assert_eq!(v(Method::ConstantWorldCv)[7], 0.64);
}

/// P14: a stale trusted fact at term j of a queried receiver is hit by each active draw with
/// probability at least 0.1/36, so P(no detection after N draws) <= (1 - 0.1/36)^N: checked
/// exactly on the real active proposal. The worst case for a trusted term is the main branch
/// with open (untrusted) terms taking the 0.9 value mass, so every trusted term sits exactly at
/// the exploration floor; the all-trusted fallback is checked too.
#[test]
fn p14_detection_delay_bound_holds_for_the_active_proposal() {
    let screen = ScreenHistory::default();
    let prior = [0.5f32; 36];
    let b: Vec<renderer::Rgb> = (0..36).map(|j| [1.0 + j as f64, 2.0, 0.5]).collect();
    let alpha = 0.1 / 36.0;
    for open in [1usize, 5, 35, 0] {
        let mut memory = WorldMemory::default();
        // Terms 0..open stay untrusted (unobserved); the rest are trusted records.
        for j in open..36 {
            memory.commit(key(9, j), true);
        }
        let mut w = vec![f64::NAN; 3]; // cleared first: stale contents must not leak
        proposal_into(Method::ActiveWorldCv.spec(), 9, &b, &state(&memory, &screen, &prior), &mut w);
        let total: f64 = w.iter().sum();
        assert!((total - 1.0).abs() < 1e-12, "the proposal is normalised");
        assert_eq!(w.len(), 36, "one weight per term");
        for (j, &wj) in w.iter().enumerate() {
            let q = wj / total;
            assert!(q >= alpha - 1e-15, "{open} open, term {j}: q {q} below the exploration floor");
            if j >= open && open > 0 {
                assert!((q - alpha).abs() < 1e-15, "a trusted term gets exactly the floor (the bound is tight)");
            }
            for n in [1usize, 10, 100, 1000] {
                // Relative slack: powi's own rounding grows with n, and q sits exactly at alpha.
                assert!((1.0 - q).powi(n as i32) <= (1.0 - alpha).powi(n as i32) * (1.0 + 1e-12));
            }
            assert!(1.0 / q <= 1.0 / alpha + 1e-9, "expected delay bound");
        }
    }
}

#[test]
fn every_method_keeps_support_on_every_contributing_term() {
    let mut memory = WorldMemory::default();
    for j in 0..30 {
        memory.commit(key(1, j), j % 2 == 0);
    }
    let screen = ScreenHistory::default();
    let prior = [0.0f32; 36];
    let b: Vec<renderer::Rgb> = (0..36).map(|j| [0.1 * j as f64 + 0.01, 0.2, 0.3]).collect();
    for m in Method::E8.iter().chain(&[Method::GuardedActive]) {
        let mut w = Vec::new();
        proposal_into(m.spec(), 1, &b, &state(&memory, &screen, &prior), &mut w);
        assert!(w.iter().all(|&x| x > 0.0), "{m:?}");
    }
}

fn tiny(methods: Vec<Method>) -> StudyConfig {
    StudyConfig {
        name: "t".into(),
        schedule: renderer::study::Schedule::UnannouncedChange,
        scenes: vec![100, 101],
        replicates: 2,
        methods,
        sampling_seed: "tests/renderer".into(),
        rays_per_receiver: 2,
        preview: None,
        preview_frames: Vec::new(),
        counterfactual: None,
        scene_files: None,
    }
}

#[test]
fn study_records_are_deterministic_and_independent_of_the_thread_count() {
    let ck = infer::Checkpoint::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/checkpoints/prior.safetensors"
    )))
    .unwrap();
    let cfg = tiny(vec![Method::WorldCv, Method::GuardedActive, Method::WorldPlugIn]);
    let csv = |recs: &[renderer::study::FrameRecord]| {
        let mut w = csv::Writer::from_writer(Vec::new());
        recs.iter().for_each(|r| w.serialize(r).unwrap());
        w.into_inner().unwrap()
    };
    let many = csv(&run(&cfg, &ck, 0.64, || {}).records);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| csv(&run(&cfg, &ck, 0.64, || {}).records));
    assert_eq!(many, one);
    let out = run(&cfg, &ck, 0.64, || {});
    // Budget: two queries per receiver per frame for ray methods, none for the plug-in.
    for r in &out.records {
        let want = if r.method == Method::WorldPlugIn { 0 } else { 2 * 320 };
        assert_eq!(r.queries, want);
    }
    // Relight does not change visibility: world memory keeps its records and trust.
    assert!(out.records.iter().filter(|r| r.method == Method::WorldCv).all(|r| r.trust_epoch == 0));
    // The guard fires only after the hidden change.
    for r in out.records.iter().filter(|r| r.method == Method::GuardedActive) {
        if r.phase != renderer::schedule::Phase::HiddenChange {
            assert_eq!(r.trust_epoch, 0, "frame {}: revoked before any change", r.frame);
        }
    }
    assert!(
        out.records.iter().any(|r| r.method == Method::GuardedActive && r.trust_epoch > 0),
        "the hidden change is detected"
    );
}

fn shipped_prior() -> infer::Checkpoint {
    infer::Checkpoint::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/checkpoints/prior.safetensors")))
        .unwrap()
}

/// E10 on one scene: supported certificate methods never serve a false fact (audited against
/// the independent quadratic oracle), the unsafe control does after the jump, global reset
/// keeps nothing across motion, budgets are respected, and records do not depend on threads.
#[test]
fn e10_certificates_are_sound_and_the_unsafe_control_is_not() {
    use renderer::schedule::Phase;
    let ck = shipped_prior();
    let cfg = StudyConfig {
        schedule: renderer::study::Schedule::AnnouncedMotion,
        scenes: vec![405],
        replicates: 1,
        methods: vec![
            Method::GlobalReset,
            Method::CertificateElimination,
            Method::CertificateEliminationSnapshot,
            Method::CertificateIid,
            Method::UnsafeElimination,
        ],
        ..tiny(vec![])
    };
    let out = run(&cfg, &ck, 0.64, || {});
    assert_eq!(out.records.len(), 5 * 72);
    for r in &out.records {
        assert!(r.queries <= 2 * 320, "budget exceeded");
        if r.method != Method::UnsafeElimination {
            assert_eq!(
                r.false_accepts + r.false_accepts_engine,
                0,
                "{:?} frame {}: false certificate",
                r.method,
                r.frame
            );
        }
        if r.method == Method::GlobalReset && r.phase == Phase::Smooth {
            assert_eq!((r.certified_terms, r.queries), (0, 2 * 320), "reset keeps nothing across motion");
        }
    }
    let unsafe_jump: u64 = out
        .records
        .iter()
        .filter(|r| r.method == Method::UnsafeElimination && r.phase == Phase::Jump)
        .map(|r| r.false_accepts)
        .sum();
    assert!(unsafe_jump > 0, "the negative control must serve stale facts after the jump");
    let served = |m: Method, p: Phase| -> u64 {
        out.records.iter().filter(|r| r.method == m && r.phase == p).map(|r| r.certified_terms).sum()
    };
    assert!(
        served(Method::CertificateEliminationSnapshot, Phase::Return)
            > served(Method::CertificateElimination, Phase::Return),
        "the snapshot rule revives pre-jump facts after the return"
    );
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| run(&cfg, &ck, 0.64, || {}));
    let key = |o: &renderer::study::StudyOutput| {
        o.records.iter().map(|r| (r.expected_mse.to_bits(), r.queries, r.certified_terms)).collect::<Vec<_>>()
    };
    assert_eq!(key(&out), key(&one));
}

/// The audit's truth is computed once per frame and shared by the methods rendered in one run:
/// every method's records are the ones it gets rendered alone (announced motion with a jump
/// and a return). The table's own guard against another frame's input is tested in
/// `study.rs` (`a_frames_truth_is_always_the_asked_inputs`).
#[test]
fn a_methods_records_do_not_depend_on_the_methods_beside_it() {
    let ck = shipped_prior();
    let methods = [Method::GuardedActive, Method::CertificateElimination, Method::UnsafeElimination];
    let cfg = |methods: Vec<Method>| StudyConfig {
        schedule: renderer::study::Schedule::AnnouncedMotion,
        scenes: vec![405],
        replicates: 1,
        methods,
        ..tiny(vec![])
    };
    let key = |r: &renderer::study::FrameRecord| {
        (r.method, r.frame, r.expected_mse.to_bits(), r.observed_se.to_bits(), r.false_accepts, r.false_accepts_engine)
    };
    let together: Vec<_> = run(&cfg(methods.to_vec()), &ck, 0.64, || {}).records.iter().map(key).collect();
    let alone: Vec<_> = methods
        .iter()
        .flat_map(|&m| run(&cfg(vec![m]), &ck, 0.64, || {}).records.iter().map(key).collect::<Vec<_>>())
        .collect();
    assert_eq!(together.len(), 3 * 72);
    assert_eq!(together, alone);
    assert!(together.iter().any(|k| k.4 > 0), "the unsafe control's false accepts are counted");
}

/// E11: every output is an exact sum of exact terms, so it equals the independent reference
/// to the last bit; no transferred fact is false; the accounting adds up.
#[test]
fn e11_outputs_equal_the_independent_reference_exactly() {
    use renderer::certificate::Rule;
    use renderer::transfer::{TIMES, run};
    let rules = [Rule::GlobalLedger, Rule::PerSphere, Rule::Snapshot];
    let out = run(&[603], &rules, &[0.5], || {});
    assert_eq!(out.records.len(), rules.len() * TIMES.len());
    for r in &out.records {
        assert_eq!(r.max_abs_diff, 0.0, "{:?} t {}", r.rule, r.time);
        assert_eq!(r.false_accepts + r.false_accepts_engine, 0);
        assert_eq!(r.residual_queries + r.transferred_terms, 2048 * 36);
        assert_eq!(r.init_queries, if r.time == 0.0 { 512 * 36 } else { 0 });
    }
    let residual = |rule: Rule| out.records.iter().filter(|r| r.rule == rule).map(|r| r.residual_queries).sum::<u64>();
    assert!(residual(Rule::PerSphere) <= residual(Rule::GlobalLedger), "per-sphere bounds are never looser");
    assert!(residual(Rule::GlobalLedger) + 512 * 36 < 2048 * 36 * 5, "the frozen state saves work");
    assert_eq!(out.previews.len(), 3, "three readouts at t = 0.5");
}

/// `render::render` on a whole scene: the reference is the exact sum under the independent
/// quadratic oracle, a static scene is fully certified after 36 / 2 frames (then exact with no
/// query), and nothing depends on how often it runs.
#[test]
fn rendering_a_scene_reaches_the_exact_reference_by_certificates() {
    use datagen::scene::{EMITTERS, RECEIVERS, receiver_position};
    use renderer::render::{RenderConfig, render};
    let prior = infer::Checkpoint::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/checkpoints/prior.safetensors"
    )))
    .unwrap();
    let scene = datagen::Scene::generate(104);
    let cfg = RenderConfig {
        methods: vec![Method::CertificateElimination, Method::RawImportance],
        budget: 2,
        frames: 19,
        sampling_seed: "test/render".into(),
        counterfactual: None,
        schedule: None,
    };
    let a = render(&scene, &cfg, &prior, 0.64, || {}).unwrap();
    for i in 0..RECEIVERS {
        let mut want = [0.0; 3];
        for j in 0..EMITTERS {
            if datagen::quadratic::visible(receiver_position(i), scene.emitters[j].position, &scene.spheres) {
                let b = scene.unoccluded(i, j);
                (0..3).for_each(|c| want[c] += b[c]);
            }
        }
        assert_eq!(a.reference[i], want, "reference of receiver {i}");
    }
    let cert = &a.methods[0];
    assert_eq!(cert.frames[17].certified_terms, 34 * RECEIVERS as u64);
    assert_eq!(cert.frames[18].queries, 0);
    assert_eq!(cert.estimate, a.reference, "fully certified: the estimate is the exact image");
    assert!(a.methods[1].frames.iter().all(|f| f.queries == 2 * RECEIVERS as u64 && f.certified_terms == 0));
    let b = render(&scene, &cfg, &prior, 0.64, || {}).unwrap();
    assert_eq!(a.methods[1].estimate, b.methods[1].estimate, "the same seed gives the same estimate");
}

/// Renders `scene` with every method for 2 frames, then with certificate elimination until
/// every term is certified (two new terms a frame); asserts that no sound method serves a
/// false certificate or a non-finite figure and that the fully certified frame is the exact
/// image. Returns both renders (every method, elimination).
fn every_method_is_sound_and_certifies_the_exact_image(
    scene: &datagen::Scene,
    case: &str,
    seed: &str,
) -> (renderer::render::SceneRender, renderer::render::SceneRender) {
    use renderer::render::{RenderConfig, render};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let prior = infer::Checkpoint::load(&root.join("checkpoints/prior.safetensors")).unwrap();
    let cf = infer::Checkpoint::load(&root.join("checkpoints/heads/counterfactual.safetensors")).unwrap();
    let all = RenderConfig {
        methods: Method::ALL.to_vec(),
        budget: 2,
        frames: 2,
        sampling_seed: seed.into(),
        counterfactual: Some(std::sync::Arc::new(cf)),
        schedule: None,
    };
    let out = render(scene, &all, &prior, 0.64, || {}).unwrap();
    for m in out.methods.iter().filter(|m| !m.method.spec().negative_control()) {
        assert_eq!(m.estimate.len(), scene.receivers.len(), "{case}");
        for f in &m.frames {
            assert_eq!(f.false_accepts, 0, "{case}, {:?} frame {}: false certificate", m.method, f.frame);
            assert!(f.expected_mse.is_finite() && f.max_abs_error.is_finite(), "{case}, {:?}", m.method);
        }
    }
    let frames = scene.emitters.len().div_ceil(2) + 1;
    let cert = RenderConfig { methods: vec![Method::CertificateElimination], frames, ..all };
    let certified = render(scene, &cert, &prior, 0.64, || {}).unwrap();
    let m = &certified.methods[0];
    assert_eq!(m.frames[frames - 1].queries, 0, "{case}: a static scene is fully certified");
    assert_eq!(m.estimate, certified.reference, "{case}: certified estimate is the exact image");
    (out, certified)
}

/// Issue 14: scenes with 0, 1, 2, 5 and 30 spheres (a floor36 scene's receivers and lights with
/// hand-placed spheres, through a scene file) render with every method: the prior sees the
/// nearest spheres per segment (or none), certificates track any count, no sound method
/// serves a false certificate, and certificate elimination reaches the exact image.
///
/// The small edge cases (no sphere, one emitter, seven) run in the fast tier; the ordinary
/// counts, the crowded scene and more emitters than a 64-bit word (36 frames) in `slow_`.
#[test]
fn scenes_with_edge_sphere_and_emitter_counts_render_with_every_method() {
    any_sphere_and_emitter_count(&[(0, 36), (4, 1), (5, 7)]);
}

/// The rest of the sweep: 1, 2, 5 and 30 spheres under 36 emitters, and 3 under 70.
#[test]
fn slow_scenes_with_any_sphere_and_emitter_count_render_with_every_method() {
    any_sphere_and_emitter_count(&[(1, 36), (2, 36), (5, 36), (30, 36), (3, 70)]);
}

/// `(spheres, emitters)` cases; each case's geometry comes from a stream named by its counts,
/// so a case renders the same scene in whichever test runs it.
fn any_sphere_and_emitter_count(cases: &[(usize, usize)]) {
    use datagen::oracle::Sphere;
    use datagen::scene::{Emitter, RECEIVERS};
    for &(n, emitters) in cases {
        let mut rng = datagen::rng::SceneRng::new(
            &format!("tests/renderer/any-sphere-count/{n}-{emitters}"),
            datagen::rng::Stream::Motion,
        );
        let mut scene = datagen::Scene::generate(104);
        let radius = 1.0 / (1.0 + n as f64).sqrt();
        scene.spheres = (0..n)
            .map(|_| {
                let r = radius * rng.range(0.5, 1.0);
                let c = glam::DVec3::new(rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), rng.range(r, 3.0));
                Sphere { center: c, radius: r }
            })
            .collect();
        if emitters != scene.emitters.len() {
            let scale = 36.0 / emitters as f64;
            scene.emitters = (0..emitters)
                .map(|_| Emitter {
                    position: glam::DVec3::new(rng.range(-3.0, 3.0), rng.range(-5.0, 5.0), rng.range(1.5, 4.5)),
                    intensity: [0; 3].map(|_| scale * rng.range(1.0, 3.0)),
                })
                .collect();
        }
        let text = datagen::scenefile::export(&scene, "hand-placed");
        let scene = datagen::scenefile::parse(&text, std::path::Path::new("any.toml")).unwrap().scene;
        assert_eq!((scene.spheres.len(), scene.emitters.len()), (n, emitters));
        let case = format!("{n} spheres, {emitters} emitters");
        let (_, certified) = every_method_is_sound_and_certifies_the_exact_image(&scene, &case, "test/render/any");
        // Two new terms a frame: all but two are certified the frame before the last.
        let frames = certified.methods[0].frames.len();
        if emitters % 2 == 0 {
            let m = &certified.methods[0];
            assert_eq!(m.frames[frames - 2].certified_terms, (emitters as u64 - 2) * RECEIVERS as u64, "{case}");
        }
    }
}

/// Receivers that are not floor36's grid (issue 14): a grid of another size on a raised floor
/// and point receivers facing several ways. The reference is checked against an independent
/// computation (the quadratic visibility oracle and the cosine written out), every method
/// renders with zero false certificates, and a fully certified frame is the exact image.
#[test]
fn receivers_of_any_layout_render_with_every_method_against_an_independent_reference() {
    use datagen::oracle::Sphere;
    use datagen::scene::{Emitter, Grid, Points, Receivers};
    use glam::DVec3;
    let mut rng = datagen::rng::SceneRng::new("tests/renderer/layouts", datagen::rng::Stream::Motion);
    let mut r = |a: f64, b: f64| rng.range(a, b);
    // Point receivers: a wall at x = 0 facing +x, a floor patch facing +z, and a tilted
    // patch with normals of assorted lengths.
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for k in 0..300 {
        let (p, n) = match k % 3 {
            0 => (DVec3::new(0.0, r(-2.0, 2.0), r(0.0, 2.0)), DVec3::X),
            1 => (DVec3::new(r(0.2, 2.0), r(-2.0, 2.0), 0.0), DVec3::Z),
            _ => (
                DVec3::new(r(0.2, 1.0), r(-2.0, 2.0), r(1.5, 2.0)),
                DVec3::new(r(0.1, 1.0), r(-1.0, 1.0), -r(0.1, 2.0)),
            ),
        };
        positions.push(p);
        normals.push(n);
    }
    let points = Receivers::Points(std::sync::Arc::new(Points { positions, normals }));
    let grid = Receivers::Grid(Grid { rows: 40, cols: 12, x: (-1.0, 3.0), y: (-1.5, 1.5), z: 0.3 });
    for (case, receivers, emitters, spheres) in [("points", points, 5usize, 4usize), ("grid 40 x 12", grid, 3, 2)] {
        let floor = receivers.grid().map_or(0.0, |g| g.z);
        let emitters: Vec<Emitter> = (0..emitters)
            .map(|_| Emitter {
                position: DVec3::new(r(1.0, 4.0), r(-3.0, 3.0), floor + r(0.5, 3.0)),
                intensity: [0; 3].map(|_| r(2.0, 8.0)),
            })
            .collect();
        let spheres: Vec<Sphere> = (0..spheres)
            .map(|_| {
                let radius = r(0.1, 0.4);
                Sphere { center: DVec3::new(r(0.6, 2.5), r(-1.5, 1.5), floor + radius + r(0.1, 1.0)), radius }
            })
            .collect();
        let albedo = (0..receivers.len()).map(|_| [0; 3].map(|_| r(0.1, 0.9))).collect();
        let scene = datagen::Scene { id: 1, receivers, albedo, emitters, spheres };
        // Through a file and back: what a user's scene goes through.
        let scene =
            datagen::scenefile::parse(&datagen::scenefile::export(&scene, "test"), std::path::Path::new("l.toml"))
                .unwrap()
                .scene;
        let (out, _) = every_method_is_sound_and_certifies_the_exact_image(&scene, case, "test/render/layouts");
        // The reference, independently: quadratic visibility, cos = (l - p)·n / (|l - p| |n|).
        for i in 0..scene.receivers.len() {
            let p = scene.receiver(i);
            let n = match &scene.receivers {
                Receivers::Points(pts) => pts.normals[i],
                Receivers::Grid(_) => DVec3::Z,
            };
            let mut want = [0.0; 3];
            for e in &scene.emitters {
                let v = e.position - p;
                let cos = v.dot(n) / (v.length() * n.length());
                if cos > 0.0 && datagen::quadratic::visible(p, e.position, &scene.spheres) {
                    (0..3).for_each(|c| {
                        want[c] +=
                            scene.albedo[i][c] * e.intensity[c] * cos / (std::f64::consts::PI * v.length_squared())
                    });
                }
            }
            let got = out.reference[i];
            assert!(
                (0..3).all(|c| (got[c] - want[c]).abs() <= 1e-12 * (1.0 + want[c])),
                "{case}: receiver {i}: {got:?} vs {want:?}"
            );
        }
        // The points case holds dark receivers (facing away from every emitter): exact at 0,
        // drawing nothing.
        let dark = (0..scene.receivers.len())
            .filter(|&i| (0..scene.emitters.len()).all(|j| scene.unoccluded(i, j) == [0.0; 3]))
            .count();
        assert!(case != "points" || dark > 0, "{case}: no dark receiver to test");
    }
}

/// The exact direct light of `ids` over `spheres`, independently of the engine: the quadratic
/// oracle and the Lambertian term written out (floor receivers face +z).
fn independent_image(scene: &datagen::Scene, spheres: &[datagen::oracle::Sphere], ids: &[usize]) -> Vec<[f64; 3]> {
    ids.iter()
        .map(|&i| {
            let p = scene.receiver(i);
            let n = match &scene.receivers {
                datagen::scene::Receivers::Points(pts) => pts.normals[i],
                datagen::scene::Receivers::Grid(_) => glam::DVec3::Z,
            };
            let mut want = [0.0; 3];
            for e in &scene.emitters {
                let v = e.position - p;
                let cos = v.dot(n) / (v.length() * n.length());
                if cos > 0.0 && datagen::quadratic::visible(p, e.position, spheres) {
                    (0..3).for_each(|c| {
                        want[c] +=
                            scene.albedo[i][c] * e.intensity[c] * cos / (std::f64::consts::PI * v.length_squared())
                    });
                }
            }
            want
        })
        .collect()
}

/// Issue 14 (announced motion and views): `examples/carousel.toml` (a globe on arcs, a ball on a
/// line, a swelling sphere, a panning camera) renders frame by frame with every method. Every
/// frame is the schedule's geometry and view; no sound method serves a false certificate at
/// any frame (the ledger follows the motion) while the stale-memory negative control does; the
/// last frame's reference is the exact image at the last frame's geometry; and a schedule that
/// neither moves nor pans renders exactly as the still scene.
#[test]
fn announced_motion_renders_frame_by_frame_with_certificates_that_follow_it() {
    use renderer::render::{RenderConfig, render};
    use renderer::schedule::Phase;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = datagen::scenefile::load(&root.join("examples/carousel.toml")).unwrap();
    let (scene, schedule) = (&file.scene, std::sync::Arc::new(file.schedule.clone().unwrap()));
    let prior = infer::Checkpoint::load(&root.join("checkpoints/prior.safetensors")).unwrap();
    let cf = infer::Checkpoint::load(&root.join("checkpoints/heads/counterfactual.safetensors")).unwrap();
    let cfg = RenderConfig {
        methods: Method::ALL.to_vec(),
        budget: 2,
        frames: schedule.frames,
        sampling_seed: "test/render/carousel".into(),
        counterfactual: Some(std::sync::Arc::new(cf)),
        schedule: Some(schedule.clone()),
    };
    let out = render(scene, &cfg, &prior, 0.64, || {}).unwrap();
    for m in &out.methods {
        let phases: Vec<Phase> = m.frames.iter().map(|f| f.phase).collect();
        assert_eq!(phases[0], Phase::Cold);
        assert!(phases[1..].iter().all(|&p| p == Phase::Moving), "the ball moves until the last frame");
        let shown: Vec<usize> = m.frames.iter().map(|f| f.receivers).collect();
        assert_eq!(shown, [[768; 9].as_slice(), &[1152; 3]].concat(), "24 x 32 window, then the whole floor");
        if m.method.spec().negative_control() {
            let stale: u64 = m.frames.iter().map(|f| f.false_accepts).sum();
            assert!(stale > 0, "unsafe elimination must be caught serving stale visibility under motion");
            continue;
        }
        for f in &m.frames {
            assert_eq!(
                f.false_accepts, 0,
                "{:?} frame {}: false certificate under announced motion",
                m.method, f.frame
            );
            assert!(f.expected_mse.is_finite() && f.max_abs_error.is_finite(), "{:?}", m.method);
        }
        assert_eq!(m.estimate.len(), 1152);
    }
    // Certificates carry across moving frames: some terms are served exact after frame 0.
    let elim = out.methods.iter().find(|m| m.method == Method::CertificateElimination).unwrap();
    assert!(elim.frames[1..].iter().all(|f| f.certified_terms > 0), "{:?}", elim.frames);
    // The last frame's reference, independently, at the schedule's last geometry.
    let last = schedule.spheres_at(&scene.spheres, schedule.frames - 1);
    assert_ne!(last, scene.spheres, "the spheres moved");
    assert_eq!(out.shown.ids, (0..1152).collect::<Vec<_>>());
    assert_eq!(out.shown.shape, Some((24, 48)));
    let want = independent_image(scene, &last, &out.shown.ids);
    for (i, (got, want)) in out.reference.iter().zip(&want).enumerate() {
        assert!(
            (0..3).all(|c| (got[c] - want[c]).abs() <= 1e-12 * (1.0 + want[c])),
            "receiver {i}: {got:?} vs {want:?}"
        );
    }
    // The image at frame 0's geometry differs: the reference is not the still scene's.
    assert_ne!(independent_image(scene, &scene.spheres, &out.shown.ids), want);
    // A schedule that neither moves nor pans is the still scene, record for record.
    let still = |schedule| {
        let c = RenderConfig {
            methods: vec![Method::CertificateElimination, Method::GuardedActive],
            frames: 3,
            schedule,
            ..cfg.clone()
        };
        let r = render(scene, &c, &prior, 0.64, || {}).unwrap();
        serde_json::to_string(&r.methods.iter().map(|m| &m.frames).collect::<Vec<_>>()).unwrap()
    };
    assert_eq!(still(None), still(Some(std::sync::Arc::new(datagen::announced::Announced::still(3)))));
}

/// Issue 14's sphere-count ablation: records are deterministic, the shipped
/// `studies/sphere-counts/records.csv` rows are what the code computes (one scene per count
/// here; `aureole study sphere-counts` runs all), and the summary's intervals hold their points.
#[test]
fn the_sphere_count_ablation_reproduces_its_shipped_records() {
    use renderer::sphere_counts::{COUNTS, Record, run, summarise};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let shipped: Vec<Record> = csv::Reader::from_path(root.join("studies/sphere-counts/records.csv"))
        .unwrap()
        .deserialize()
        .map(|r| r.unwrap())
        .collect();
    let prior = infer::Checkpoint::load(&root.join("checkpoints/prior-varied.safetensors")).unwrap();
    let p_const = prior.train_mean_visibility().unwrap();
    let scenes = datagen::SceneRange::new(56, 56).unwrap();
    let a = run("varied", &prior, p_const, scenes, &COUNTS, || {}).unwrap();
    assert_eq!(a, run("varied", &prior, p_const, scenes, &COUNTS, || {}).unwrap(), "deterministic");
    for r in &a {
        let s = shipped.iter().find(|s| s.prior == "varied" && s.spheres == r.spheres && s.scene == r.scene);
        assert_eq!(Some(r), s, "shipped record of {} spheres, scene {}", r.spheres, r.scene);
    }
    for row in summarise(&shipped) {
        for i in [row.brier_neural, row.mse_neural, row.brier_reduction, row.mse_reduction] {
            assert!(i.lo <= i.point && i.point <= i.hi, "{row:?}");
        }
        assert_eq!(row.scenes, 8);
    }
}

/// Issue 15, item 5: a frame larger than one batch tile runs its tiles in parallel, and its
/// records, estimates and committed facts (seen through the next frame) are the same bytes
/// on one thread and on several.
#[test]
fn large_frames_render_the_same_bytes_on_any_thread_count() {
    use renderer::render::{RenderConfig, render};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let prior = infer::Checkpoint::load(&root.join("checkpoints/prior.safetensors")).unwrap();
    let mut scene = datagen::Scene::generate(100);
    // 96 x 96 = 9,216 receivers: three tiles of at most 4,096, and more than 8,192 facts a frame.
    let grid = datagen::scene::Grid { rows: 96, cols: 96, x: (-2.0, 2.0), y: (-4.0, 4.0), z: 0.0 };
    scene.receivers = datagen::scene::Receivers::Grid(grid);
    scene.albedo = vec![[0.5; 3]; 96 * 96];
    let cfg = RenderConfig {
        methods: vec![Method::CertificateElimination, Method::GuardedActive],
        budget: 2,
        frames: 2,
        sampling_seed: "test/render/threads".into(),
        counterfactual: None,
        schedule: None,
    };
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let out = pool.install(|| render(&scene, &cfg, &prior, 0.64, || {}).unwrap());
        let bits: Vec<u64> =
            out.methods.iter().flat_map(|m| m.estimate.iter().flatten().map(|v| v.to_bits())).collect();
        (serde_json::to_string(&out.methods.iter().map(|m| &m.frames).collect::<Vec<_>>()).unwrap(), bits)
    };
    let one = on(1);
    assert!(one.0.contains("\"certified_terms\":"), "records were written");
    assert_eq!(one, on(2), "records and estimates on 1 and 2 threads");
}

/// One control-source type, and each consumer refuses the sources it cannot evaluate with a
/// typed error that names them, before any scene is rendered: the ahead study has no facts for
/// a counterfactual head, the budgeted E11 no motion history for the future heads.
#[test]
fn control_sources_a_consumer_cannot_evaluate_are_refused_by_name() {
    use renderer::methods::ControlSource;
    let prior = shipped_prior();
    let e = renderer::ahead::run(&[0], &[("cf", ControlSource::Counterfactual(&prior))], 0.5, 2).unwrap_err();
    assert_eq!(e.control, "counterfactual head");
    assert!(e.to_string().contains("takes: zero, constant, prior, future student, future teacher"), "{e}");
    let e = renderer::transfer::budgeted(&[600], &[("s", ControlSource::Student(&prior))], 0.5, &[2]).unwrap_err();
    assert_eq!(e.control, "future student");
    assert!(e.to_string().contains("budgeted E11"), "{e}");
    // The sources they do take run (zero and constant need no network).
    let ok = renderer::ahead::run(&[0], &[("zero", ControlSource::Zero)], 0.5, 2).unwrap();
    assert!(!ok.is_empty() && ok.iter().all(|r| r.expected_mse > 0.0));
}
