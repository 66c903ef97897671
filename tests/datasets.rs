//! Ray-label datasets: determinism, disjoint splits, and refusal of damaged files.

use std::path::Path;

use datagen::dataset::{RAYS_PER_SCENE, labelled_terms};
use datagen::scene::{EMITTERS, TERMS};
use datagen::splits::{PROTECTED, check_disjoint};
use datagen::tensorfile::{Tensor, Values, encode};
use datagen::{DatagenError, RayDataset, Scene, SceneRange, Split, SplitPlan};

fn small() -> RayDataset {
    RayDataset::generate("val", SceneRange::new(48, 49).unwrap(), 64, || {}).unwrap()
}

#[test]
fn scenes_are_pure_functions_of_their_id() {
    assert_eq!(Scene::generate(17), Scene::generate(17));
    assert_ne!(Scene::generate(17).spheres, Scene::generate(18).spheres);
    // Pin the bits of one scene so a generator change cannot slip through unversioned:
    // the digest of the JSON form changes iff any value changes.
    let json = serde_json::to_string(&Scene::generate(0)).unwrap();
    let digest = sha256_hex(json.as_bytes());
    let pinned = include_str!("data/scene0.sha256").trim();
    assert_eq!(digest, pinned, "scene 0 changed: bump GENERATOR_VERSION and re-pin tests/data/scene0.sha256");
}

fn sha256_hex(b: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(b).iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn generated_scenes_respect_the_protocol_ranges() {
    for id in 0..200 {
        let s = Scene::generate(id);
        s.validate().unwrap();
        for sp in &s.spheres {
            assert!((0.6..1.2).contains(&sp.radius));
            assert!((-1.6..1.6).contains(&sp.center.x) && (-3.4..3.4).contains(&sp.center.y));
            assert!(sp.center.z >= f64::max(0.9, sp.radius + 0.05) && sp.center.z < f64::max(1.8, sp.radius + 0.1));
        }
        for (j, e) in s.emitters.iter().enumerate() {
            let (ix, iy) = (j / 6, j % 6);
            assert!((e.position.x - (-2.5 + ix as f64)).abs() <= 0.2);
            assert!((e.position.y - (-4.5 + 1.8 * iy as f64)).abs() <= 0.2);
            assert_eq!(e.position.z, 4.0);
        }
        assert!(s.albedo.iter().flatten().all(|&a| (0.05..=0.95).contains(&a)));
        let mean: f64 = (0..datagen::scene::RECEIVERS)
            .map(|i| (0..EMITTERS).map(|j| s.unoccluded(i, j).iter().sum::<f64>()).sum::<f64>())
            .sum::<f64>()
            / (3 * datagen::scene::RECEIVERS) as f64;
        assert!((mean - 0.5).abs() < 1e-12, "mean unoccluded radiance {mean}");
    }
}

#[test]
fn invalid_scenes_are_refused() {
    let mut s = Scene::generate(3);
    s.spheres[1].radius = -0.1;
    assert!(s.validate().unwrap_err().to_string().contains("sphere 1"));
    let mut s = Scene::generate(3);
    s.spheres[0].center.z = s.spheres[0].radius * 0.5;
    assert!(s.validate().unwrap_err().to_string().contains("penetrates the floor"));
    let mut s = Scene::generate(3);
    s.emitters[4].intensity[2] = f64::NAN;
    assert!(s.validate().is_err());
    let mut s = Scene::generate(3);
    s.albedo.pop();
    assert!(s.validate().is_err());
}

#[test]
fn labelled_terms_are_distinct_and_cover_the_domain() {
    let t = labelled_terms(datagen::Family::Floor36, 5, TERMS, RAYS_PER_SCENE);
    let mut u = t.clone();
    u.sort();
    u.dedup();
    assert_eq!(u.len(), RAYS_PER_SCENE, "no duplicate pairs within a scene");
    assert!(t.iter().all(|&k| (k as usize) < TERMS));
    // All of the domain when asked for all of it.
    let mut all = labelled_terms(datagen::Family::Floor36, 5, TERMS, TERMS);
    all.sort();
    assert!(all.iter().enumerate().all(|(k, &v)| k as u32 == v));
}

#[test]
fn dataset_rows_match_the_oracle_and_round_trip() {
    let d = small();
    assert_eq!(d.rows(), 2 * 64);
    for r in 0..d.rows() {
        let s = Scene::generate(d.scene_id[r]);
        let (i, j) = (d.receiver_id[r] as usize, d.emitter_id[r] as usize);
        assert_eq!(d.clearance[r], s.clearance(i, j));
        assert_eq!(d.label[r] == 1, s.visible(i, j));
        assert_eq!(&d.features[16 * r..16 * r + 16], &s.features(i, j, &s.canonical_spheres().unwrap()));
    }
    let bytes = d.to_bytes();
    assert_eq!(bytes, small().to_bytes(), "same inputs, same bytes");
    let back = RayDataset::from_bytes(Path::new("mem"), &bytes, Some(Split::Val)).unwrap();
    assert_eq!(back, d);
}

#[test]
fn canonical_sphere_order_is_sorted_by_x() {
    for id in 0..50 {
        let c = Scene::generate(id).canonical_spheres().unwrap();
        assert!(c.windows(2).all(|w| w[0].center.x <= w[1].center.x));
    }
}

/// The prior's features describe exactly three spheres: any other count is refused with the
/// count named, never truncated to three or padded with zeros.
#[test]
fn prior_features_refuse_other_sphere_counts() {
    let mut s = Scene::generate(7);
    let three = s.spheres.clone();
    for n in [0usize, 1, 2, 4, 7] {
        s.spheres = three.iter().cycle().take(n).copied().collect();
        let e = s.canonical_spheres().unwrap_err();
        assert_eq!(e, datagen::error::SceneError::PriorSphereCount { found: n });
        assert!(
            e.to_string().starts_with(&format!("{n} spheres; datasets and the canonical feature order take exactly 3"))
        );
    }
}

/// Scenes of any count: the prior sees the 3 spheres nearest the segment (all 3 on floor36,
/// exactly the canonical ones), the nearest repeated when there are fewer, nothing when none.
#[test]
fn the_prior_sees_the_nearest_spheres_of_any_scene() {
    use datagen::oracle::{Sphere, segment_distance};
    use datagen::scene::{nearest_prior_spheres, receiver_position};
    let s = Scene::generate(7);
    let (p, l) = (receiver_position(100), s.emitters[5].position);
    assert_eq!(nearest_prior_spheres(p, l, &s.spheres), Some(s.canonical_spheres().unwrap()));
    assert_eq!(nearest_prior_spheres(p, l, &[]), None);
    let one = [s.spheres[1]];
    assert_eq!(nearest_prior_spheres(p, l, &one), Some([one[0]; 3]));
    // Many spheres: the chosen three have the smallest clearances, in canonical order.
    let mut rng = datagen::rng::SceneRng::new("tests/datasets/nearest", datagen::rng::Stream::Motion);
    let many: Vec<Sphere> = (0..40)
        .map(|_| Sphere {
            center: glam::DVec3::new(rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), rng.range(0.5, 3.0)),
            radius: rng.range(0.1, 0.4),
        })
        .collect();
    let got = nearest_prior_spheres(p, l, &many).unwrap();
    let d = |x: &Sphere| segment_distance(p, l, x.center) - x.radius;
    let mut all: Vec<f64> = many.iter().map(d).collect();
    all.sort_by(f64::total_cmp);
    let mut picked: Vec<f64> = got.iter().map(d).collect();
    picked.sort_by(f64::total_cmp);
    assert_eq!(picked, all[..3].to_vec());
    assert_eq!(got.to_vec(), datagen::scene::canonical_order(&got));
    // From HIERARCHY_SPHERES on, a view finds them through the hierarchy: the scan's choice
    // exactly, ties (copies of one sphere) included, over many segments.
    for n in [datagen::oracle::HIERARCHY_SPHERES, 500, 3_000] {
        let r = 0.6 / (n as f64).cbrt();
        let mut many: Vec<Sphere> = (0..n)
            .map(|_| Sphere {
                center: glam::DVec3::new(rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), rng.range(0.5, 3.0)),
                radius: r * rng.range(0.3, 1.0),
            })
            .collect();
        many[n - 1] = many[3];
        many[n - 2] = many[3];
        let view = datagen::scene::PriorView::new(&many);
        for k in 0..500 {
            let p = glam::DVec3::new(rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), 0.0);
            let l = if k % 5 == 0 {
                many[3].center * 2.0 - p // through the tied copies
            } else {
                glam::DVec3::new(rng.range(-3.0, 3.0), rng.range(-5.0, 5.0), rng.range(2.0, 4.0))
            };
            assert_eq!(view.spheres_for(p, l), nearest_prior_spheres(p, l, &many), "{n} spheres, segment {k}");
        }
    }
}

fn expect_err(bytes: &[u8], want: &str) {
    let e = RayDataset::from_bytes(Path::new("f.safetensors"), bytes, Some(Split::Val)).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains(want), "error '{msg}' should mention '{want}'");
}

#[test]
fn damaged_files_are_refused_with_a_named_reason() {
    let good = small().to_bytes();
    expect_err(&good[..good.len() - 100], "not a valid safetensors");
    expect_err(&good[..5], "not a valid safetensors");
    let mut flipped = good.clone();
    let n = flipped.len();
    flipped[n - 3] ^= 0x01;
    expect_err(&flipped, "checksum mismatch");
    // Wrong split requested.
    let e = RayDataset::from_bytes(Path::new("f"), &good, Some(Split::Train)).unwrap_err();
    assert!(e.to_string().contains("'split'"), "{e}");
}

/// Re-encode a small dataset's tensors with some change, with a valid checksum, so the loader's
/// structural checks (not the checksum) must catch it.
fn rebuilt(
    edit: impl FnOnce(
        &mut std::collections::BTreeMap<String, String>,
        &mut Vec<(String, Vec<usize>, Vec<u8>, &'static str)>,
    ),
) -> Vec<u8> {
    let d = small();
    let n = d.rows();
    let b64 = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let b32 = |v: &[u32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let mut t: Vec<(String, Vec<usize>, Vec<u8>, &'static str)> = vec![
        ("features".into(), vec![n, 16], b64(&d.features), "f64"),
        ("clearance".into(), vec![n], b64(&d.clearance), "f64"),
        ("label".into(), vec![n], d.label.clone(), "u8"),
        ("scene_id".into(), vec![n], b32(&d.scene_id), "u32"),
        ("receiver_id".into(), vec![n], b32(&d.receiver_id), "u32"),
        ("emitter_id".into(), vec![n], b32(&d.emitter_id), "u32"),
    ];
    let (_, meta) = datagen::tensorfile::parse_verified(Path::new("x"), &d.to_bytes()).unwrap();
    let mut meta = meta;
    meta.remove("content_sha256");
    edit(&mut meta, &mut t);
    let f64v: Vec<Vec<f64>> =
        t.iter().map(|x| x.2.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()).collect();
    let u32v: Vec<Vec<u32>> =
        t.iter().map(|x| x.2.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect()).collect();
    let f32v: Vec<Vec<f32>> =
        t.iter().map(|x| x.2.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()).collect();
    let tensors: Vec<Tensor> = t
        .iter()
        .enumerate()
        .map(|(k, (name, shape, bytes, ty))| Tensor {
            name,
            shape: shape.clone(),
            data: match *ty {
                "f64" => Values::F64(&f64v[k]),
                "u32" => Values::U32(&u32v[k]),
                "f32" => Values::F32(&f32v[k]),
                _ => Values::U8(bytes),
            },
        })
        .collect();
    encode(&tensors, &meta)
}

#[test]
fn structurally_wrong_files_are_refused_even_with_a_valid_checksum() {
    expect_err(
        &rebuilt(|m, _| {
            m.insert("family".into(), "floor99".into());
        }),
        "'family'",
    );
    expect_err(
        &rebuilt(|m, _| {
            m.insert("generator_version".into(), "floor36/v0".into());
        }),
        "'generator_version'",
    );
    expect_err(
        &rebuilt(|m, _| {
            m.insert("rows".into(), "7".into());
        }),
        "'rows'",
    );
    expect_err(
        &rebuilt(|_, t| {
            t[0].0 = "feature".into();
        }),
        "unexpected tensor",
    );
    expect_err(
        &rebuilt(|_, t| {
            t.remove(5);
        }),
        "'emitter_id': missing",
    );
    expect_err(
        &rebuilt(|_, t| {
            // features as float32: wrong dtype
            let f: Vec<u8> = t[0]
                .2
                .chunks_exact(8)
                .flat_map(|c| (f64::from_le_bytes(c.try_into().unwrap()) as f32).to_le_bytes())
                .collect();
            t[0].2 = f;
            t[0].3 = "f32";
        }),
        "dtype F32, expected F64",
    );
    expect_err(
        &rebuilt(|_, t| {
            t[1].1 = vec![t[1].1[0] / 2, 2];
        }),
        "shape",
    );
    expect_err(
        &rebuilt(|_, t| {
            t[0].2[0..8].copy_from_slice(&f64::NAN.to_le_bytes());
        }),
        "not finite",
    );
    expect_err(
        &rebuilt(|_, t| {
            t[2].2[3] ^= 1; // flip a label: disagrees with its clearance
        }),
        "disagrees with its clearance",
    );
    expect_err(
        &rebuilt(|_, t| {
            t[3].2[0..4].copy_from_slice(&900u32.to_le_bytes());
        }),
        "outside 48-49",
    );
}

#[test]
fn overlapping_splits_are_refused() {
    let r = |s: &str| s.parse::<SceneRange>().unwrap();
    assert!(SplitPlan::new(r("0-47"), r("48-55"), r("56-63")).is_ok());
    let e = SplitPlan::new(r("0-47"), r("47-55"), r("56-63")).unwrap_err();
    assert!(matches!(e, DatagenError::Overlap { .. }), "{e}");
    assert!(SplitPlan::new(r("0-47"), r("48-55"), r("10")).is_err());
    // Study and reserved scenes can never become prior training data.
    for (name, range) in PROTECTED {
        let e = SplitPlan::new(SceneRange::new(range.last, range.last).unwrap(), r("10000-10007"), r("10008-10015"))
            .unwrap_err();
        assert!(e.to_string().contains(name), "{e}");
    }
    assert!(check_disjoint(&[("a".into(), r("1-5")), ("b".into(), r("6-9"))]).is_ok());
    assert!(check_disjoint(&[("a".into(), r("1-5")), ("b".into(), r("5-9"))]).is_err());
    assert!("9-3".parse::<SceneRange>().is_err());
    assert!("x-3".parse::<SceneRange>().is_err());
}

/// Issue 12: sizes from flags or headers are checked before anything is allocated.
#[test]
fn absurd_dataset_sizes_are_refused_before_allocation() {
    let all = SceneRange::new(1000, u32::MAX).unwrap();
    let e = RayDataset::generate("train", all, 512, || {}).unwrap_err().to_string();
    assert!(e.contains("rows a dataset may have"), "{e}");
    let one = SceneRange::new(0, 0).unwrap();
    for rays in [0, 100_000] {
        let e = RayDataset::generate("train", one, rays, || {}).unwrap_err().to_string();
        assert!(e.contains("rays per scene must be 1..="), "{e}");
    }
    for p in ["/dev/zero", "/"] {
        let e = RayDataset::load(std::path::Path::new(p), None).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{p}: {e}");
    }
}

/// Issue 16: shards of any count partition a range exactly, and merging them gives the single
/// run's bytes; gaps, overlaps and mixed splits are refused.
#[test]
fn shard_then_merge_equals_the_single_run() {
    use datagen::Shard;
    let range = SceneRange::new(48, 55).unwrap();
    let whole = RayDataset::generate("val", range, 24, || {}).unwrap();
    for count in [1u32, 2, 3, 8, 11] {
        let parts: Vec<RayDataset> = (0..count)
            .filter_map(|index| range.shard(Shard { index, count }))
            .map(|r| RayDataset::generate("val", r, 24, || {}).unwrap())
            .collect();
        let covered: usize = parts.iter().map(|p| p.scenes.len()).sum();
        assert_eq!(covered, range.len(), "{count} shards cover every scene once");
        let mut reversed = parts;
        reversed.reverse(); // the order shards arrive in does not matter
        assert_eq!(RayDataset::merge(reversed).unwrap().to_bytes(), whole.to_bytes(), "{count} shards");
    }
    let a = RayDataset::generate("val", SceneRange::new(48, 50).unwrap(), 24, || {}).unwrap();
    let c = RayDataset::generate("val", SceneRange::new(52, 55).unwrap(), 24, || {}).unwrap();
    let e = RayDataset::merge(vec![a.clone(), c]).unwrap_err().to_string();
    assert!(e.contains("not contiguous"), "{e}");
    let t = RayDataset::generate("test", SceneRange::new(51, 51).unwrap(), 24, || {}).unwrap();
    assert!(RayDataset::merge(vec![a.clone(), t]).unwrap_err().to_string().contains("differ"));
    for bad in ["3/3", "1/0", "x/2", "2"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

/// The varied family (issue 14): 1-12 spheres per scene, rows whose features show the 3
/// spheres nearest each ray, files that name their family and round-trip; floor36 is unchanged
/// and a file is never read as another family's.
#[test]
fn varied_family_datasets_name_their_family_and_round_trip() {
    use datagen::Family;
    let range = SceneRange::new(0, 11).unwrap();
    let counts: Vec<usize> = range.ids().map(|id| Family::Varied.generate(id).unwrap().spheres.len()).collect();
    assert!(counts.iter().all(|&n| (1..=datagen::family::VARIED_MAX_SPHERES).contains(&n)));
    assert!(counts.iter().any(|&n| n != 3), "varied counts: {counts:?}");
    let d = RayDataset::generate_family(Family::Varied, "val", range, 32, || {}).unwrap();
    assert_eq!(d.family, Family::Varied);
    let bytes = d.to_bytes();
    let back = RayDataset::from_bytes(Path::new("mem"), &bytes, Some(Split::Val)).unwrap();
    assert_eq!(back, d);
    let f36 = RayDataset::generate("val", range, 32, || {}).unwrap();
    assert_eq!(f36.family, Family::Floor36);
    assert_ne!(f36.features, d.features);
    assert!(RayDataset::merge(vec![d, f36]).unwrap_err().to_string().contains("cannot merge"));
    assert_eq!("varied".parse::<Family>(), Ok(Family::Varied));
    assert!("floor37".parse::<Family>().unwrap_err().contains("known: floor36, varied"));
    assert_eq!(
        datagen::dataset_path(Path::new("d"), Family::Varied, Split::Val),
        Path::new("d/varied-val.safetensors")
    );
}
