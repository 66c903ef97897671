//! Checkpoint files: every kind of damage is refused with an error that names it.

use std::collections::BTreeMap;
use std::path::Path;

use datagen::tensorfile::{Tensor, Values, encode, parse_verified};
use infer::{Checkpoint, Dense};

fn good() -> Checkpoint {
    let layers = vec![
        Dense { inputs: 16, outputs: 4, weight: (0..64).map(|k| k as f32 * 0.01).collect(), bias: vec![0.1; 4] },
        Dense { inputs: 4, outputs: 1, weight: vec![0.5, -0.5, 0.25, 1.0], bias: vec![0.0] },
    ];
    let mut m = BTreeMap::new();
    m.insert("head".into(), "visibility-prior".into());
    m.insert("generator_version".into(), datagen::scene::GENERATOR_VERSION.into());
    m.insert("feature_names".into(), serde_json::to_string(&datagen::scene::FEATURE_NAMES).unwrap());
    Checkpoint::new(layers, vec![0.0; 16], vec![1.0; 16], m).unwrap()
}

fn err_of(bytes: &[u8]) -> String {
    Checkpoint::from_bytes(Path::new("ck.safetensors"), bytes).unwrap_err().to_string()
}

/// Re-encode `good()` after editing its tensors and metadata (with a fresh, valid checksum).
fn edited(f: impl FnOnce(&mut Vec<(String, Vec<usize>, Vec<f32>)>, &mut BTreeMap<String, String>)) -> Vec<u8> {
    let ck = good();
    let (st, mut meta) = {
        let b = ck.to_bytes();
        let (st, m) = parse_verified(Path::new("x"), &b).unwrap();
        let t: Vec<(String, Vec<usize>, Vec<f32>)> = st
            .names()
            .iter()
            .map(|n| {
                let v = st.tensor(n).unwrap();
                (
                    n.to_string(),
                    v.shape().to_vec(),
                    v.data().chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect(),
                )
            })
            .collect();
        (t, m)
    };
    let mut st = st;
    meta.remove("content_sha256");
    f(&mut st, &mut meta);
    let tensors: Vec<Tensor> =
        st.iter().map(|(n, s, v)| Tensor { name: n, shape: s.clone(), data: Values::F32(v) }).collect();
    encode(&tensors, &meta)
}

#[test]
fn a_good_checkpoint_round_trips() {
    let ck = good();
    let back = Checkpoint::from_bytes(Path::new("x"), &ck.to_bytes()).unwrap();
    assert_eq!(back.layers(), ck.layers());
    assert_eq!(back.to_bytes(), ck.to_bytes());
    assert_eq!(ck.parameters(), 64 + 4 + 4 + 1);
    assert_eq!(ck.metadata()["architecture"], "16-4-1");
}

/// Records cite a checkpoint by `content_sha256()`: the checksum its file carries, the same for
/// the shipped file, and different for different weights.
#[test]
fn the_content_hash_records_cite_is_the_files_checksum() {
    for file in ["prior.safetensors", "prior-paper.safetensors"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("checkpoints").join(file);
        let bytes = std::fs::read(&path).unwrap();
        let (_, meta) = parse_verified(&path, &bytes).unwrap();
        let ck = Checkpoint::load(&path).unwrap();
        assert_eq!(ck.content_sha256(), meta["content_sha256"], "{file}");
        assert_eq!(ck.content_sha256().len(), 64);
    }
    let a = good();
    let (_, meta) = parse_verified(Path::new("mem"), &a.to_bytes()).unwrap();
    assert_eq!(a.content_sha256(), meta["content_sha256"]);
    let mut layers = a.layers().to_vec();
    layers[0].weight[0] += 1.0;
    let b = Checkpoint::new(layers, a.input_mean().to_vec(), a.input_std().to_vec(), a.metadata().clone()).unwrap();
    assert_ne!(a.content_sha256(), b.content_sha256());
}

/// Every shipped study record names the checkpoint it was made with: a training run's
/// `run.json` its own checkpoint, a physical study's `summary.json` the shipped prior it ran.
#[test]
fn shipped_records_name_their_checkpoint() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let json = |p: &Path| -> serde_json::Value { serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap() };
    let priors: Vec<Checkpoint> = ["prior.safetensors", "prior-paper.safetensors"]
        .iter()
        .map(|f| Checkpoint::load(&root.join("checkpoints").join(f)).unwrap())
        .collect();
    let mut checked = 0;
    for entry in std::fs::read_dir(root.join("studies")).unwrap() {
        let dir = entry.unwrap().path();
        let summary = dir.join("summary.json");
        if summary.exists() && json(&summary).get("checkpoint_sha256").is_some() {
            let v = json(&summary);
            // `-paper-prior` studies run with `--checkpoint checkpoints/prior-paper.safetensors`
            // (RESULTS.md); both priors share the training split, so p_const cannot tell them apart.
            let paper = dir.file_name().unwrap().to_string_lossy().ends_with("-paper-prior");
            let made_with = &priors[paper as usize];
            assert_eq!(v["p_const"].as_f64(), Some(made_with.train_mean_visibility().unwrap()));
            assert_eq!(v["checkpoint_sha256"], made_with.content_sha256().as_str(), "{}", summary.display());
            checked += 1;
        }
    }
    for entry in std::fs::read_dir(root.join("studies/e7")).unwrap() {
        let dir = entry.unwrap().path();
        if dir.join("run.json").exists() {
            let ck = Checkpoint::load(&dir.join("checkpoint.safetensors")).unwrap();
            assert_eq!(
                json(&dir.join("run.json"))["checkpoint_sha256"],
                ck.content_sha256().as_str(),
                "{}",
                dir.display()
            );
            checked += 1;
        }
    }
    assert!(checked >= 14, "{checked} records checked");
}

#[test]
fn truncated_and_edited_files_are_refused() {
    let b = good().to_bytes();
    assert!(err_of(&b[..b.len() - 7]).contains("not a valid safetensors"));
    assert!(err_of(&b[..3]).contains("not a valid safetensors"));
    let mut flipped = b.clone();
    let n = flipped.len() - 5;
    flipped[n] ^= 0x40;
    assert!(err_of(&flipped).contains("checksum mismatch"));
}

#[test]
fn renamed_missing_and_extra_tensors_are_refused() {
    let e = err_of(&edited(|t, _| t.iter_mut().find(|x| x.0 == "net.2.bias").unwrap().0 = "net.2.b".into()));
    assert!(e.contains("net.2.bias") || e.contains("net.2.b"), "{e}");
    let e = err_of(&edited(|t, _| t.retain(|x| x.0 != "input.std")));
    assert!(e.contains("'input.std': missing"), "{e}");
    let e = err_of(&edited(|t, _| t.push(("extra".into(), vec![1], vec![0.0]))));
    assert!(e.contains("'extra': unexpected tensor"), "{e}");
}

#[test]
fn wrong_shapes_and_dtypes_are_refused() {
    let e = err_of(&edited(|t, _| {
        let w = t.iter_mut().find(|x| x.0 == "net.0.weight").unwrap();
        w.1 = vec![8, 8]; // 64 values, but 8 inputs where standardisation has 16
    }));
    assert!(e.contains("input.mean") || e.contains("net."), "{e}");
    let e = err_of(&edited(|t, _| t.iter_mut().find(|x| x.0 == "net.2.bias").unwrap().1 = vec![1, 1]));
    assert!(e.contains("net.2.bias"), "{e}");
    // F64 instead of F32: rebuild that one tensor by hand.
    let ck = good();
    let (st, mut meta) = {
        let b = ck.to_bytes();
        let (st, m) = parse_verified(Path::new("x"), &b).unwrap();
        (
            st.names()
                .iter()
                .map(|n| (n.to_string(), st.tensor(n).unwrap().shape().to_vec(), st.tensor(n).unwrap().data().to_vec()))
                .collect::<Vec<_>>(),
            m,
        )
    };
    meta.remove("content_sha256");
    let f64s: Vec<f64> = vec![0.0; 16];
    let f32s: Vec<Vec<f32>> = st
        .iter()
        .map(|(_, _, d)| d.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect())
        .collect();
    let tensors: Vec<Tensor> = st
        .iter()
        .zip(&f32s)
        .map(|((n, s, _), v)| Tensor {
            name: n,
            shape: s.clone(),
            data: if n == "input.mean" { Values::F64(&f64s) } else { Values::F32(v) },
        })
        .collect();
    let e = err_of(&encode(&tensors, &meta));
    assert!(e.contains("'input.mean': dtype F64, expected F32"), "{e}");
}

#[test]
fn non_finite_weights_and_bad_scales_are_refused() {
    let e = err_of(&edited(|t, _| t.iter_mut().find(|x| x.0 == "net.0.weight").unwrap().2[5] = f32::NAN));
    assert!(e.contains("'net.0.weight' has an invalid value at index 5"), "{e}");
    let e = err_of(&edited(|t, _| t.iter_mut().find(|x| x.0 == "net.2.bias").unwrap().2[0] = f32::INFINITY));
    assert!(e.contains("net.2.bias"), "{e}");
    let e = err_of(&edited(|t, _| t.iter_mut().find(|x| x.0 == "input.std").unwrap().2[3] = 0.0));
    assert!(e.contains("'input.std' has an invalid value at index 3"), "{e}");
}

#[test]
fn inconsistent_metadata_is_refused() {
    let e = err_of(&edited(|_, m| {
        m.insert("architecture".into(), "16-48-48-1".into());
    }));
    assert!(e.contains("'architecture'") && e.contains("16-4-1"), "{e}");
    let e = err_of(&edited(|_, m| {
        m.remove("feature_names");
    }));
    assert!(e.contains("'feature_names': missing"), "{e}");
    let e = err_of(&edited(|_, m| {
        m.insert("format".into(), "something-else".into());
    }));
    assert!(e.contains("'format'"), "{e}");
    let e = err_of(&edited(|_, m| {
        m.insert("format_version".into(), "99".into());
    }));
    assert!(e.contains("format_version"), "{e}");
}

#[test]
fn the_shipped_prior_loads_and_is_sane() {
    let ck =
        Checkpoint::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/checkpoints/prior.safetensors"))).unwrap();
    assert_eq!(ck.metadata()["architecture"], "16-48-48-1");
    assert_eq!(ck.parameters(), 3217);
    for key in [
        "train_scene_ids",
        "val_scene_ids",
        "selected_epoch",
        "validation_bce",
        "train_dataset_sha256",
        "val_dataset_sha256",
        "seed",
        "backend",
        "command",
        "train_mean_visibility",
    ] {
        assert!(ck.metadata().contains_key(key), "shipped checkpoint lacks '{key}'");
    }
    let p = ck.predict(&[0.0; 32]);
    assert!(p.iter().all(|v| (0.0..=1.0).contains(v)));
}

/// Issue 12: hostile files get a clear error, never a panic, hang or unbounded read.
#[test]
fn hostile_checkpoints_are_refused_quickly() {
    // ~750k zero-width layers used to pass the header cap and take O(n²) name checks.
    let many = edited(|t, _| {
        for k in 2..10_000 {
            t.push((format!("net.{}.weight", 2 * k), vec![0, 0], vec![]));
        }
    });
    let t0 = std::time::Instant::now();
    assert!(err_of(&many).contains("a checkpoint has at most"), "{}", err_of(&many));
    assert!(t0.elapsed().as_secs_f64() < 5.0, "refused without a quadratic scan");
    // A zero-width (0-input) network.
    let zero = edited(|t, m| {
        for (n, s, v) in t.iter_mut() {
            match n.as_str() {
                "net.0.weight" => (*s, *v) = (vec![4, 0], vec![]),
                "input.mean" | "input.std" => (*s, *v) = (vec![0], vec![]),
                _ => {}
            }
        }
        m.insert("architecture".into(), "0-4-1".into());
        m.insert("feature_names".into(), "[]".into());
    });
    assert!(err_of(&zero).contains("every width must be 1..="), "{}", err_of(&zero));
    // Mean and std of different shapes; 2-D standardisation.
    let odd = edited(|t, _| {
        for (n, s, _) in t.iter_mut() {
            if n == "input.std" {
                *s = vec![16, 1];
            }
        }
    });
    assert!(err_of(&odd).contains("standardisation tensors are 1-D"), "{}", err_of(&odd));
    // A header length far past the cap is refused before parsing.
    let mut huge = good().to_bytes();
    huge[..8].copy_from_slice(&(1u64 << 40).to_le_bytes());
    assert!(err_of(&huge).contains("header of"), "{}", err_of(&huge));
    for short in [&[][..], &[1, 2, 3][..], &[0u8; 8][..]] {
        let _ = err_of(short); // refused, not a panic
    }
}

#[test]
fn only_regular_files_of_bounded_size_are_read() {
    for p in ["/dev/zero", "/", "checkpoints"] {
        let e = Checkpoint::load(Path::new(p)).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{p}: {e}");
    }
    let d = tempfile::tempdir().unwrap();
    let big = d.path().join("big.safetensors");
    std::fs::File::create(&big).unwrap().set_len(infer::MAX_FILE_BYTES + 1).unwrap();
    let e = Checkpoint::load(&big).unwrap_err().to_string();
    assert!(e.contains("more than the"), "{e}");
}

#[test]
fn a_head_handed_to_a_command_that_needs_a_prior_is_named() {
    let p = Path::new("checkpoints/heads/counterfactual.safetensors");
    let cf = Checkpoint::load(p).unwrap();
    assert_eq!(cf.head(), Some(infer::Head::Counterfactual));
    let e = cf.expect_head(p, infer::Head::VisibilityPrior, 16).unwrap_err().to_string();
    assert!(e.contains("this is a 'counterfactual' checkpoint") && e.contains("needs a visibility prior"), "{e}");
    let prior = Checkpoint::load(Path::new("checkpoints/prior.safetensors")).unwrap();
    assert_eq!(prior.selected_epoch(), Some(38));
    let e = prior.clone().expect_head(p, infer::Head::VisibilityPrior, 17).unwrap_err().to_string();
    assert!(e.contains("takes 16 inputs"), "{e}");
    assert!(prior.expect_head(p, infer::Head::VisibilityPrior, 16).is_ok());
}

#[test]
fn writes_never_clobber_and_never_follow_a_planted_link() {
    use datagen::tensorfile::write_atomic;
    let d = tempfile::tempdir().unwrap();
    let target = d.path().join("user-file");
    std::fs::write(&target, b"mine").unwrap();
    let out = d.path().join("out.bin");
    std::os::unix::fs::symlink(&target, &out).unwrap();
    let e = write_atomic(&out, b"new", false).unwrap_err().to_string();
    assert!(e.contains("already exists"), "{e}");
    assert_eq!(std::fs::read(&target).unwrap(), b"mine", "the link's target is untouched");
    // With overwrite the link itself is replaced (rename), never written through.
    write_atomic(&out, b"new", true).unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"mine");
    assert_eq!(std::fs::read(&out).unwrap(), b"new");
    assert!(!std::fs::symlink_metadata(&out).unwrap().file_type().is_symlink());
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "{names:?}");
}
