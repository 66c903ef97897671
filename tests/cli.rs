//! The `aureole` binary as a user meets it: outputs, determinism and clear refusals.

use std::path::Path;
use std::process::{Command, Output};

fn aureole(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_aureole")).args(args).output().expect("binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_refused(o: &Output, want: &str) {
    assert!(!o.status.success(), "should fail: {}", String::from_utf8_lossy(&o.stdout));
    let e = stderr(o);
    assert!(e.contains(want), "stderr should mention '{want}': {e}");
    assert!(!e.contains("panicked"), "a refusal is never a panic: {e}");
}

#[test]
fn datagen_writes_three_identical_files_twice_and_summarises() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    for d in [a.path(), b.path()] {
        let o = aureole(&["datagen", "--split", "all", "--out", d.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = String::from_utf8_lossy(&o.stdout);
        for (split, rows) in [("train", "73728"), ("val", "12288"), ("test", "12288")] {
            let line = out.lines().find(|l| l.starts_with(split)).expect("a summary row per split");
            assert!(line.contains(rows), "{line}");
            let vis: f64 = line.split_whitespace().nth(4).unwrap().parse().unwrap();
            assert!((0.55..0.75).contains(&vis), "mean visibility {vis} far from PROTOCOL's ~0.65");
        }
    }
    for s in ["train", "val", "test"] {
        let f = format!("floor36-{s}.safetensors");
        let (x, y) = (std::fs::read(a.path().join(&f)).unwrap(), std::fs::read(b.path().join(&f)).unwrap());
        assert_eq!(x, y, "{f} differs between runs");
        datagen::RayDataset::load(&a.path().join(&f), Some(datagen::Split::parse(s).unwrap())).unwrap();
    }
}

#[test]
fn datagen_refuses_bad_input_without_partial_output() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().to_str().unwrap();
    assert_refused(&aureole(&["datagen", "--split", "tran", "--out", out]), "invalid value 'tran'");
    assert_refused(&aureole(&["datagen", "--out", out, "--val-ids", "40-50"]), "overlap");
    assert_refused(&aureole(&["datagen", "--out", out, "--test-ids", "100-107"]), "E8 study");
    assert_refused(&aureole(&["datagen", "--out", out, "--train-ids", "9-3"]), "invalid scene-id range");
    assert!(std::fs::read_dir(d.path()).unwrap().next().is_none(), "refused runs leave nothing behind");

    assert!(aureole(&["datagen", "--split", "val", "--out", out]).status.success());
    let before = std::fs::read(d.path().join("floor36-val.safetensors")).unwrap();
    assert_refused(&aureole(&["datagen", "--split", "val", "--out", out]), "already exists (pass --force");
    assert_eq!(std::fs::read(d.path().join("floor36-val.safetensors")).unwrap(), before);
    // `all` refuses before writing train, because val exists.
    assert_refused(&aureole(&["datagen", "--split", "all", "--out", out]), "already exists");
    assert!(!d.path().join("floor36-train.safetensors").exists());
    assert!(aureole(&["datagen", "--split", "val", "--out", out, "--force"]).status.success());
}

#[test]
fn datagen_reports_an_unwritable_destination() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("not-a-dir");
    std::fs::write(&file, b"x").unwrap();
    assert_refused(&aureole(&["datagen", "--split", "val", "--out", file.to_str().unwrap()]), "cannot create");
}

#[test]
fn scene_png_and_contact_sheet() {
    let d = tempfile::tempdir().unwrap();
    let one = d.path().join("s.png");
    let o = aureole(&["scene", "--id", "100", "--png", one.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_png(&one, 512, 256);
    assert_refused(&aureole(&["scene", "--id", "100", "--png", one.to_str().unwrap()]), "already exists");
    let sheet = d.path().join("val.png");
    let o = aureole(&["scene", "--split", "val", "--png", sheet.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_png(&sheet, 6 * (128 + 4) + 4, 2 * (64 + 4) + 4);
    assert_refused(
        &aureole(&["scene", "--split", "nope", "--png", sheet.to_str().unwrap()]),
        "possible values: train, val, test",
    );
}

fn assert_png(p: &Path, w: u32, h: u32) {
    let bytes = std::fs::read(p).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), w);
    assert_eq!(u32::from_be_bytes(bytes[20..24].try_into().unwrap()), h);
}

#[test]
fn help_explains_every_subcommand() {
    let o = aureole(&["--help"]);
    let text = String::from_utf8_lossy(&o.stdout);
    for sub in ["demo", "datagen", "scene", "train", "eval", "study", "reproduce", "report"] {
        assert!(text.contains(sub), "{text}");
    }
    let o = aureole(&["datagen", "--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("disjoint"));
}

#[test]
fn train_resumes_after_interruption_and_eval_scores_it() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let small =
        ["--preset", "paper", "--epochs", "3", "--rays-per-scene", "64", "--train-ids", "0-5", "--hidden", "8,8"];
    let args = |out: &Path, extra: &[&str]| {
        let mut v = vec!["train", "--out", out.to_str().unwrap()];
        v.extend_from_slice(&small);
        v.extend_from_slice(extra);
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |v: Vec<String>| aureole(&v.iter().map(String::as_str).collect::<Vec<_>>());
    let o = run(args(&a, &[]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("selected epoch"));
    for f in ["checkpoint.safetensors", "curve.csv", "curve.png", "run.json"] {
        assert!(a.join(f).exists(), "{f}");
    }
    assert_png(&a.join("curve.png"), 900, 560);
    // Interrupted after epoch 1, then the same command again: the same checkpoint bytes.
    let o = run(args(&b, &["--stop-after-epoch", "1"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!b.join("checkpoint.safetensors").exists());
    let o = run(args(&b, &[]));
    assert!(stderr(&o).contains("resuming"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(a.join("checkpoint.safetensors")).unwrap(),
        std::fs::read(b.join("checkpoint.safetensors")).unwrap()
    );
    // An interrupted finish (run.json written, the checkpoint, its commit marker, not yet):
    // the same command finishes the run from its state, to the same bytes.
    let c = d.path().join("c");
    let o = run(args(&c, &["--stop-after-epoch", "1"]));
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(c.join("run.json"), b"{}").unwrap();
    let o = run(args(&c, &[]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(a.join("checkpoint.safetensors")).unwrap(),
        std::fs::read(c.join("checkpoint.safetensors")).unwrap()
    );
    assert_ne!(std::fs::read(c.join("run.json")).unwrap(), b"{}", "run.json rewritten by the finish");
    // A finished run is not silently replaced.
    assert_refused(&run(args(&a, &[])), "already holds a finished run");
    assert_refused(&run(args(&a, &["--backend", "cuda"])), "invalid value 'cuda' for '--backend");
    assert_refused(&run(args(&d.path().join("c"), &["--val-ids", "3-9"])), "overlap");

    let ck = a.join("checkpoint.safetensors");
    let o = aureole(&["eval", "--checkpoint", ck.to_str().unwrap(), "--split", "test"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("prior") && text.contains("constant") && text.contains("reliability"), "{text}");
    // A damaged checkpoint is refused by eval with the reason.
    let mut bytes = std::fs::read(&ck).unwrap();
    bytes.truncate(bytes.len() - 10);
    let bad = d.path().join("bad.safetensors");
    std::fs::write(&bad, bytes).unwrap();
    assert_refused(&aureole(&["eval", "--checkpoint", bad.to_str().unwrap()]), "not a valid safetensors");
}

#[test]
fn eval_defaults_to_the_embedded_prior() {
    let o = aureole(&["eval", "--split", "val"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("16-48-48-1 prior on val (scenes 48-55"));
}

#[test]
fn study_e8_writes_records_summary_table_and_figures() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("e8");
    let o = aureole(&["study", "e8", "--out", out.to_str().unwrap(), "--scenes", "100-101", "--replicates", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("world_cv vs screen_cv, revisit"), "{text}");
    for f in ["records.csv", "summary.json", "table.md", "mse-by-phase.png", "hidden-change.png"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let records = std::fs::read_to_string(out.join("records.csv")).unwrap();
    assert_eq!(records.lines().count(), 1 + 2 * 44 * 7, "one row per scene, replicate, frame and method");
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["expected_mse"]["world_cv"]["revisit"].as_f64().unwrap() > 0.0);
    let embedded = infer::Checkpoint::from_bytes(
        Path::new("embedded"),
        &std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/checkpoints/prior.safetensors")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["checkpoint_sha256"], embedded.content_sha256().as_str(), "the record names its prior");
    assert_refused(
        &aureole(&["study", "e8", "--out", out.to_str().unwrap(), "--scenes", "100-101", "--replicates", "1"]),
        "already holds",
    );
}

/// The shipped future-teacher heads are what `aureole train --head future-teacher` makes, byte
/// for byte (flex, ~3.5 minutes on 2 cores).
#[test]
fn slow_shipped_heads_reproduce_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let o = aureole(&["train", "--head", "future-teacher", "--out", dir.path().to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["future-teacher.safetensors", "future-student-distilled.safetensors", "future-student-hard.safetensors"] {
        let shipped = std::fs::read(format!("{}/checkpoints/heads/{f}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        assert!(std::fs::read(dir.path().join(f)).unwrap() == shipped, "{f} is not reproduced");
    }
    let again = aureole(&["train", "--head", "future-teacher", "--out", dir.path().to_str().unwrap()]);
    assert_refused(&again, "already holds");
    assert_refused(
        &aureole(&["train", "--head", "oracle", "--out", dir.path().to_str().unwrap()]),
        "possible values: future-teacher, counterfactual",
    );
}

/// The shipped counterfactual head is what `aureole train --head counterfactual` makes, byte
/// for byte (flex, ~1.5 minutes on 2 cores).
#[test]
fn slow_shipped_counterfactual_head_reproduces_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let o = aureole(&["train", "--head", "counterfactual", "--out", dir.path().to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let f = "counterfactual.safetensors";
    let shipped = std::fs::read(format!("{}/checkpoints/heads/{f}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    assert!(std::fs::read(dir.path().join(f)).unwrap() == shipped, "{f} is not reproduced");
}

/// The physical studies' records for one scene each, rerun, are the shipped ones byte for
/// byte (every method, budget and frame of E10's scene 400 and E8's scene 100): the renderer's
/// frame code, memories and certificates change no shipped number without this failing.
#[test]
fn physical_studies_reproduce_their_shipped_records_on_one_scene() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for (study, scene) in [("e10", 400), ("e8", 100)] {
        let dir = tempfile::tempdir().unwrap();
        let range = format!("{scene}-{scene}");
        let o = aureole(&["study", study, "--scenes", &range, "--out", dir.path().to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let rows = |path: &std::path::Path| -> Vec<String> {
            let text = std::fs::read_to_string(path).unwrap();
            let prefix = format!("{scene},");
            text.lines().filter(|l| l.starts_with(&prefix)).map(str::to_string).collect()
        };
        let (made, shipped) =
            (rows(&dir.path().join("records.csv")), rows(&root.join("studies").join(study).join("records.csv")));
        assert!(shipped.len() > 500, "{study}: the shipped records hold scene {scene}");
        assert!(made == shipped, "{study}: scene {scene}'s records differ from the shipped ones");
    }
}

/// `aureole study ft` and `aureole study cf` on the shipped heads write the shipped records
/// and tables byte for byte (the figures are drawn from the same CSVs): the test-split scores,
/// the controls prepared ahead and the budgeted E11, with their scene-bootstrap intervals.
#[test]
fn shipped_head_studies_reproduce_from_their_checkpoints() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for (study, data) in
        [("ft", &["table.csv", "ahead.csv", "table.md"][..]), ("cf", &["budgeted-e11.csv", "table.md"])]
    {
        let shipped = root.join("studies").join(study);
        let dir = tempfile::tempdir().unwrap();
        for e in std::fs::read_dir(&shipped).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_str().unwrap().to_string();
            if name.ends_with(".safetensors") || name.ends_with(".curve.csv") {
                std::fs::copy(&p, dir.path().join(&name)).unwrap();
            }
        }
        let o = aureole(&["study", study, "--out", dir.path().to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        for f in data {
            let made = std::fs::read(dir.path().join(f)).unwrap();
            assert!(made == std::fs::read(shipped.join(f)).unwrap(), "study {study}: {f} is not reproduced");
        }
    }
}

/// The shipped witness studies are exactly what the commands write (same seed, same bytes),
/// so every number in RESULTS.md's belief-layer section comes from a command in the repo.
#[test]
fn shipped_witness_studies_reproduce_byte_for_byte() {
    fn png_size(bytes: &[u8]) -> (u32, u32) {
        let r = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().expect("a decodable PNG");
        (r.info().width, r.info().height)
    }
    let tmp = tempfile::tempdir().unwrap();
    for (study, extra) in [
        ("e1", None),
        ("e2", None),
        ("e1", Some("--pan")),
        ("e2", Some("--pan")),
        ("e3", None),
        ("e4", None),
        ("e5", None),
        ("e6", None),
    ] {
        let name = if extra.is_some() { format!("{study}-pan") } else { study.to_string() };
        let out = tmp.path().join(&name);
        let mut args = vec!["study", study, "--out", out.to_str().unwrap()];
        args.extend(extra);
        let o = aureole(&args);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies").join(&name);
        let mut files: Vec<_> = std::fs::read_dir(&shipped).unwrap().map(|e| e.unwrap().file_name()).collect();
        files.sort();
        assert!(files.len() >= 2, "{name} ships its outputs");
        for f in files {
            let (a, b) = (std::fs::read(shipped.join(&f)).unwrap(), std::fs::read(out.join(&f)).unwrap());
            if f.to_string_lossy().ends_with(".png") {
                // Figures are compared by the data behind them (the CSV/JSON beside them, byte
                // for byte); a plotters or font upgrade may move pixels. The figure itself must
                // still be a decodable PNG of the shipped size.
                assert_eq!(png_size(&a), png_size(&b), "{name}/{}: figure size", f.to_string_lossy());
            } else {
                assert!(a == b, "{name}/{} differs from the shipped file", f.to_string_lossy());
            }
        }
        // A second run into the same directory refuses to overwrite.
        let again = aureole(&args);
        assert!(!again.status.success() && stderr(&again).contains("--force"), "{name} must not overwrite silently");
    }
}

/// Issue 12: hostile arguments are refused with a clear error, quickly, never a panic or an
/// allocation abort.
#[test]
fn hostile_arguments_are_refused_clearly() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().to_str().unwrap();
    let cf = "checkpoints/heads/counterfactual.safetensors";
    assert_refused(&aureole(&["demo", "--checkpoint", cf]), "this is a 'counterfactual' checkpoint");
    assert_refused(&aureole(&["demo", "--checkpoint", "/dev/zero"]), "not a regular file");
    assert_refused(&aureole(&["eval", "--checkpoint", "/", "--split", "test"]), "not a regular file");
    assert_refused(
        &aureole(&["datagen", "--split", "train", "--out", out, "--train-ids", "1000-4294967295"]),
        "rows a dataset may have",
    );
    let run = d.path().join("run");
    assert_refused(
        &aureole(&["train", "--out", run.to_str().unwrap(), "--rays-per-scene", "100000"]),
        "rays per scene must be 1..=",
    );
}

/// Issue 16: `datagen --shard i/n` then `--merge` writes the single run's bytes.
#[test]
fn datagen_shards_merge_to_the_single_run_bytes() {
    let d = tempfile::tempdir().unwrap();
    let (one, many) = (d.path().join("one"), d.path().join("many"));
    assert!(aureole(&["datagen", "--split", "val", "--out", one.to_str().unwrap()]).status.success());
    for i in 0..3 {
        let shard = format!("{i}/3");
        let o = aureole(&["datagen", "--split", "val", "--shard", &shard, "--out", many.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        if i == 1 {
            // Merging before every shard exists is refused.
            assert_refused(
                &aureole(&["datagen", "--split", "val", "--merge", "--out", many.to_str().unwrap()]),
                "is missing",
            );
        }
    }
    let o = aureole(&["datagen", "--split", "val", "--merge", "--out", many.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let f = "floor36-val.safetensors";
    assert_eq!(std::fs::read(one.join(f)).unwrap(), std::fs::read(many.join(f)).unwrap());
    assert_refused(
        &aureole(&["datagen", "--split", "val", "--shard", "3/3", "--out", many.to_str().unwrap()]),
        "invalid shard",
    );
}

/// Issue 16: `aureole reproduce` runs studies into one directory, labels quick runs, reuses
/// finished ones, refuses to mix modes or to write into a directory it did not make, and
/// writes a self-contained report and a summary with stable keys.
#[test]
fn reproduce_quick_subset_writes_a_self_contained_report() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("repro");
    let o_str = out.to_str().unwrap();
    let o = aureole(&["reproduce", "--out", o_str, "--quick", "--only", "e3,e5,e11"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("data:image/png;base64,"), "figures are embedded");
    assert!(!html.contains("src=\"http") && !html.contains("<script"), "no network, no scripts");
    assert!(html.contains("Quick run") && html.contains("e11"), "the quick study is labelled");
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let h = &summary["headlines"];
    assert_eq!(h["e3.future_loss_greedy_loss"]["verdict"], "reproduces");
    assert_eq!(h["e11.global_ledger.init_queries"]["ours"]["point"], 147456.0 / 4.0, "quick E11: 2 of 8 scenes");
    assert_eq!(summary["runs"]["e11"]["quick"], true);
    assert_eq!(summary["runs"]["e3"]["quick"], false, "e3 has no reduced version: it ran in full");
    assert!(summary["studies_not_run"].as_array().unwrap().iter().any(|s| s == "e10"));
    assert!(out.join("e11/QUICK-RUN.txt").exists());
    assert!(std::fs::read_to_string(out.join("e11/table.md")).unwrap().starts_with("**QUICK"));
    // Finished studies are reused; a full run is not mixed into a quick directory.
    let again = aureole(&["reproduce", "--out", o_str, "--quick", "--only", "e3"]);
    assert!(again.status.success() && stderr(&again).contains("reused"), "{}", stderr(&again));
    assert_refused(&aureole(&["reproduce", "--out", o_str, "--only", "e11"]), "holds a --quick run");
    assert_refused(&aureole(&["reproduce", "--out", o_str, "--only", "e99"]), "unknown study");
    // A directory reproduce did not write is refused.
    let foreign = tmp.path().join("mine");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), b"mine").unwrap();
    assert_refused(&aureole(&["reproduce", "--out", foreign.to_str().unwrap(), "--only", "e3"]), "not written by");
    // `aureole report` of the same records gives the same summary.
    let rep = tmp.path().join("rep");
    let o = aureole(&["report", "--records", o_str, "--out", rep.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(rep.join("summary.json")).unwrap(), std::fs::read(out.join("summary.json")).unwrap());
    assert_refused(&aureole(&["report", "--records", o_str, "--out", rep.to_str().unwrap()]), "--force");
}

/// Issue 16: RESULTS.md's drift check as a user runs it, and that it fails on a changed number.
#[test]
fn results_md_drift_check_passes_and_catches_a_change() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let studies = root.join("studies");
    let doc = root.join("docs/RESULTS.md");
    let o = aureole(&["report", "--records", studies.to_str().unwrap(), "--check-results", doc.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("RESULTS.md");
    let text = std::fs::read_to_string(&doc).unwrap();
    assert!(text.contains("3.1%<!-- = e11.per_sphere_vs_global.more_transferred -->"));
    std::fs::write(&bad, text.replace("3.1%<!-- = e11.per_sphere", "13%<!-- = e11.per_sphere")).unwrap();
    let o = aureole(&["report", "--records", studies.to_str().unwrap(), "--check-results", bad.to_str().unwrap()]);
    assert_refused(&o, "records give 3.1%");
}

/// Issue 16: a physical study run as shards and merged has the single run's records byte for
/// byte, and its summary apart from timing; a broken split is refused.
#[test]
fn study_shards_merge_to_the_single_run_records() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |s: &str| tmp.path().join(s).to_str().unwrap().to_string();
    let base = ["study", "e8", "--scenes", "100-102", "--replicates", "1"];
    let run = |extra: &[&str]| {
        let mut args: Vec<&str> = base.to_vec();
        args.extend(extra);
        let o = aureole(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    };
    run(&["--out", &p("single")]);
    for i in 0..3 {
        run(&["--shard", &format!("{i}/3"), "--out", &p(&format!("s{i}"))]);
    }
    let o = aureole(&["study", "merge", "--out", &p("merged"), &p("s2"), &p("s0"), &p("s1")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |d: &str, f: &str| std::fs::read(tmp.path().join(d).join(f)).unwrap();
    assert!(read("single", "records.csv") == read("merged", "records.csv"), "merged records differ");
    let untimed = |d: &str| {
        let mut v: serde_json::Value = serde_json::from_slice(&read(d, "summary.json")).unwrap();
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    assert_eq!(untimed("single"), untimed("merged"));
    // Missing, doubled or foreign shards are refused.
    assert_refused(&aureole(&["study", "merge", "--out", &p("m2"), &p("s0"), &p("s1")]), "shard 2/3 is missing");
    assert_refused(&aureole(&["study", "merge", "--out", &p("m2"), &p("s0"), &p("s0"), &p("s1")]), "given twice");
    run(&["--shard", "0/2", "--out", &p("other")]);
    assert_refused(&aureole(&["study", "merge", "--out", &p("m2"), &p("other"), &p("s1"), &p("s2")]), "one split");
    assert_refused(&aureole(&["study", "merge", "--out", &p("m2"), &p("single")]), "not a shard directory");
    // A shard made with other weights is another run, even with the same architecture,
    // selected epoch and constant predictor: shard.json names the checkpoint's content hash.
    let shipped =
        infer::Checkpoint::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/checkpoints/prior.safetensors")))
            .unwrap();
    let mut layers = shipped.layers().to_vec();
    layers[0].weight[0] += 1e-3;
    infer::Checkpoint::new(
        layers,
        shipped.input_mean().to_vec(),
        shipped.input_std().to_vec(),
        shipped.metadata().clone(),
    )
    .unwrap()
    .save(Path::new(&p("other.safetensors")), false)
    .unwrap();
    run(&["--shard", "1/3", "--checkpoint", &p("other.safetensors"), "--out", &p("other1")]);
    assert_refused(
        &aureole(&["study", "merge", "--out", &p("m2"), &p("s0"), &p("other1"), &p("s2")]),
        "is a shard of another run",
    );
}

/// Issue 14 (first part): a scene exported to a file renders the same image as the generated
/// scene, and a file with a bad value is refused with its line and field.
#[test]
fn scene_files_round_trip_and_bad_values_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |s: &str| tmp.path().join(s).to_str().unwrap().to_string();
    let o = aureole(&["scene", "--id", "100", "--export", &p("s.toml"), "--png", &p("gen.png")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = aureole(&["scene", "--file", &p("s.toml"), "--png", &p("file.png")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(p("gen.png")).unwrap() == std::fs::read(p("file.png")).unwrap(), "same scene, same image");
    let shipped =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scene-100.toml")).unwrap();
    assert_eq!(std::fs::read_to_string(p("s.toml")).unwrap(), shipped, "the worked example is the export of scene 100");
    let text = shipped.replacen("\nradius = ", "\nradius = -", 1);
    std::fs::write(p("bad.toml"), text).unwrap();
    assert_refused(&aureole(&["scene", "--file", &p("bad.toml"), "--png", &p("x.png")]), "spheres[0].radius");
    assert_refused(&aureole(&["scene", "--export", &p("s.toml"), "--id", "100"]), "already exists");
}

/// `aureole scene --terms` writes every term with the oracle's clearance (round-trip decimals)
/// for checking another ray tracer against ours; an existing file is not replaced.
#[test]
fn scene_terms_csv_holds_every_term_with_the_oracles_clearance() {
    use datagen::scene::{EMITTERS, RECEIVERS};
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("terms.csv");
    let o = aureole(&["scene", "--id", "7", "--terms", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("receiver,emitter,px,py,pz,lx,ly,lz,clearance,visible"));
    let scene = datagen::Scene::generate(7);
    let mut n = 0;
    for (t, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let (i, j) = (t / EMITTERS, t % EMITTERS);
        assert_eq!((f[0].parse::<usize>().unwrap(), f[1].parse::<usize>().unwrap()), (i, j));
        let d: f64 = f[8].parse().unwrap();
        assert_eq!(d.to_bits(), scene.clearance(i, j).to_bits(), "term {t}");
        assert_eq!(f[9] == "1", scene.visible(i, j));
        n += 1;
    }
    assert_eq!(n, RECEIVERS * EMITTERS);
    assert_refused(&aureole(&["scene", "--id", "7", "--terms", csv.to_str().unwrap()]), "already exists");
}

/// `aureole render` on a hand-edited scene file: every output written, the deterministic table
/// the same twice, zero false certificates for the sound methods, and a second run refused
/// without --force. Certificate elimination on a static scene certifies two new terms per
/// receiver and frame, so after 36 / 2 = 18 frames it needs no query and is exact.
#[test]
fn render_a_hand_edited_scene_file_with_several_methods() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scene-100.toml")).unwrap();
    let edited = text
        .replacen("id = 100", "id = 9001", 1)
        .replacen("center = [1.22663096616298, 1.3701051962963988, 1.6812052366857722]", "center = [0.5, 0.25, 1.5]", 1)
        .replacen("radius = 1.1693318182907815", "radius = 0.75", 1);
    assert_ne!(edited, text);
    let scene = tmp.path().join("mine.toml");
    std::fs::write(&scene, edited).unwrap();
    let methods = "raw-importance,guarded-active,certificate-elimination,constant-prior-certificates";
    // 19 frames for the determinism and certification checks; the two-budget and overwrite
    // checks need only what they name, so they render 2 (the fast tier's time).
    let render_frames = |out: &Path, frames: &str, extra: &[&str]| {
        let mut args = vec!["render", "--scene", scene.to_str().unwrap(), "--method", methods, "--frames", frames];
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        args.extend_from_slice(extra);
        aureole(&args)
    };
    let render = |out: &Path, extra: &[&str]| render_frames(out, "19", extra);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for d in [&a, &b] {
        let o = render(d, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let c = tmp.path().join("c");
    let stdout = String::from_utf8_lossy(&render_frames(&c, "2", &["--budget", "1,4"]).stdout).into_owned();
    assert!(stdout.contains("scene 9001") && stdout.contains("budget 4 rays"), "{stdout}");
    for f in ["comparison-b1.png", "comparison-b4.png", "certificate-elimination-b4.exr", "trade.png"] {
        assert!(c.join(f).is_file(), "{f} missing from a two-budget render");
    }
    for f in ["reference.png", "reference.exr", "comparison.png", "trade.png", "timings.csv", "render.json"] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    for m in methods.split(',') {
        assert!(a.join(format!("{m}.png")).is_file() && a.join(format!("{m}.exr")).is_file(), "{m} images missing");
        let exr = std::fs::read(a.join(format!("{m}.exr"))).unwrap();
        assert_eq!(&exr[..4], &[0x76, 0x2f, 0x31, 0x01], "{m}.exr is not OpenEXR");
        assert_eq!(exr, std::fs::read(b.join(format!("{m}.exr"))).unwrap(), "{m}.exr differs between runs");
    }
    let table = std::fs::read_to_string(a.join("frames.csv")).unwrap();
    assert_eq!(table, std::fs::read_to_string(b.join("frames.csv")).unwrap(), "frames.csv differs between runs");
    let rows: Vec<Vec<String>> = table.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect();
    assert_eq!(rows.len(), 4 * 19, "one row per method and frame");
    let header: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} column"));
    let (method, frame, false_accepts) = (col("method"), col("frame"), col("false_accepts"));
    for r in &rows {
        assert_eq!(r[false_accepts], "0", "a sound method served a false certificate: {r:?}");
    }
    let get = |m: &str, f: &str, c: &str| -> f64 {
        rows.iter().find(|r| r[method] == m && r[frame] == f).unwrap()[col(c)].parse().unwrap()
    };
    assert_eq!(get("raw_importance", "0", "queries"), 2.0 * 2048.0, "raw importance spends its whole budget");
    assert_eq!(get("certificate_elimination", "0", "queries"), 2.0 * 2048.0);
    assert_eq!(get("certificate_elimination", "17", "certified_terms"), 34.0 * 2048.0);
    for c in ["queries", "expected_mse", "observed_se", "max_abs_error"] {
        assert_eq!(get("certificate_elimination", "18", c), 0.0, "frame 18 is fully certified: {c}");
    }
    assert!(get("raw_importance", "18", "max_abs_error") > 0.0);
    assert_refused(&render_frames(&a, "2", &[]), "already exists");
    assert!(render_frames(&a, "2", &["--force"]).status.success());
    assert_refused(&aureole(&["render", "--id", "5", "--method", "no-such", "--out", "x"]), "unknown method");
    assert_refused(&aureole(&["render", "--id", "5", "--budget", "0", "--out", "x"]), "--budget");
}

/// Issue 14's chain on a user's own scenes: a directory of scene files (sphere and emitter
/// counts other than 3 and 36) goes through `datagen --scenes-dir`, `train --family files` and
/// `render --checkpoint` with every method and no false certificate; a directory that would
/// leak (the same scene in two splits, under another id), has an id gap or lacks a split is
/// refused before anything is written.
#[test]
fn your_own_scene_files_go_through_datagen_train_and_render() {
    use datagen::scene::Emitter;
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("scenes");
    let p = |s: &str| tmp.path().join(s).to_str().unwrap().to_string();
    let mut rng = datagen::rng::SceneRng::new("tests/cli/own-scenes", datagen::rng::Stream::Motion);
    let mut write = |split: &str, id: u32| {
        let mut s = datagen::Family::Varied.generate(id).unwrap();
        let n = 2 + rng.below(11) as usize; // 2-12 emitters
        s.emitters = (0..n)
            .map(|_| Emitter {
                position: glam::DVec3::new(rng.range(-3.0, 3.0), rng.range(-5.0, 5.0), rng.range(2.0, 4.5)),
                intensity: [0; 3].map(|_| rng.range(1.0, 3.0) * 36.0 / n as f64),
            })
            .collect();
        // Receivers of their own: a coarser grid on scene 3, floor points on scene 5.
        if id == 3 {
            s.receivers = datagen::scene::Receivers::Grid(datagen::scene::Grid {
                rows: 20,
                cols: 10,
                x: (-2.5, 2.5),
                y: (-4.5, 4.5),
                z: 0.0,
            });
        }
        if id == 5 {
            let positions =
                (0..400).map(|_| glam::DVec3::new(rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), 0.0)).collect();
            let points = datagen::scene::Points { positions, normals: vec![glam::DVec3::Z; 400] };
            s.receivers = datagen::scene::Receivers::Points(std::sync::Arc::new(points));
        }
        s.albedo = vec![[0.5; 3]; s.receivers.len()];
        std::fs::create_dir_all(root.join(split)).unwrap();
        let path = root.join(split).join(format!("room-{id}.toml"));
        std::fs::write(&path, datagen::scenefile::export(&s, "hand")).unwrap();
        path
    };
    (1..=6).for_each(|id| drop(write("train", id)));
    (7..=8).for_each(|id| drop(write("val", id)));
    let test_file = write("test", 9);
    let data = p("data");
    let scenes = root.to_str().unwrap();
    let o = aureole(&["datagen", "--scenes-dir", scenes, "--out", &data, "--rays-per-scene", "256"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let train_ds = datagen::RayDataset::load(&tmp.path().join("data/files-train.safetensors"), None).unwrap();
    assert_eq!((train_ds.family, train_ds.rows()), (datagen::Family::Files, 6 * 256));
    assert!(train_ds.emitter_id.iter().any(|&j| j >= 3) && train_ds.emitter_id.iter().all(|&j| j < 12));
    let o = aureole(&[
        "train",
        "--family",
        "files",
        "--data",
        &data,
        "--train-ids",
        "1-6",
        "--val-ids",
        "7-8",
        "--test-ids",
        "9-9",
        "--rays-per-scene",
        "256",
        "--epochs",
        "3",
        "--out",
        &p("run"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = aureole(&["eval", "--family", "files", "--data", &data, "--checkpoint", &p("run/checkpoint.safetensors")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("test (scenes 9-9, 256 rays)"), "{}", stderr(&o));
    let hand = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/atrium.toml");
    let o = aureole(&[
        "render",
        "--scene",
        hand.to_str().unwrap(),
        "--method",
        "all",
        "--frames",
        "2",
        "--checkpoint",
        &p("run/checkpoint.safetensors"),
        "--out",
        &p("render"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(table.contains("7 emitters, 5 spheres"), "{table}");
    for line in table.lines().filter(|l| l.trim_start().starts_with("certificate-elimination ")) {
        assert!(line.trim_end().ends_with(" 0"), "a false certificate: {line}");
    }
    // The physical study on the user's scene (announced motion): no false certificate.
    let o = aureole(&[
        "study",
        "e10",
        "--scenes-file",
        test_file.to_str().unwrap(),
        "--budgets",
        "2",
        "--replicates",
        "1",
        "--out",
        &p("e10"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut rows = csv::Reader::from_path(tmp.path().join("e10/records.csv")).unwrap();
    let head = rows.headers().unwrap().clone();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let (method, scene, fa) = (col("method"), col("scene"), col("false_accepts"));
    let mut certified_rows = 0;
    for r in rows.records().map(Result::unwrap) {
        assert_eq!(&r[scene], "9");
        if &r[method] != "unsafe_elimination" {
            assert_eq!(&r[fa], "0", "a false certificate: {r:?}");
            certified_rows += 1;
        }
    }
    assert!(certified_rows > 100, "{certified_rows} records");
    let summary = std::fs::read_to_string(tmp.path().join("e10/summary.json")).unwrap();
    assert!(summary.contains("room-9.toml sha256:"), "the summary names the scene file");
    // Point receivers render to CSV (no floor to draw); the studies, whose viewports pan
    // across floor36's grid, refuse them and write nothing.
    let alcove = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/alcove.toml");
    let o = aureole(&["render", "--scene", alcove.to_str().unwrap(), "--frames", "2", "--out", &p("alcove")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv_text = std::fs::read_to_string(tmp.path().join("alcove/certificate-elimination.csv")).unwrap();
    assert!(csv_text.starts_with("receiver,x,y,z,r,g,b\n") && csv_text.lines().count() == 37, "{csv_text}");
    assert!(!tmp.path().join("alcove/reference.png").exists() && tmp.path().join("alcove/reference.csv").exists());
    // The same receivers from a points file beside the scene render the same bytes; a scene
    // naming a points file that is not there is refused naming it, with nothing written.
    let scene = datagen::scenefile::load(&alcove).unwrap().scene;
    let data = datagen::pointsfile::PointsData::of(&scene).expect("alcove.toml has point receivers");
    std::fs::write(tmp.path().join("alcove.safetensors"), datagen::pointsfile::encode(&data)).unwrap();
    let text = std::fs::read_to_string(&alcove).unwrap();
    let (head, tail) = (&text[..text.find("[receivers]").unwrap()], &text[text.find("[[emitters]]").unwrap()..]);
    let bulk = format!("{head}[receivers]\nlayout = \"points_file\"\nfile = \"alcove.safetensors\"\n\n{tail}");
    std::fs::write(tmp.path().join("alcove-bulk.toml"), &bulk).unwrap();
    let o = aureole(&["render", "--scene", &p("alcove-bulk.toml"), "--frames", "2", "--out", &p("alcove-bulk")]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["certificate-elimination.csv", "reference.csv", "frames.csv"] {
        let (a, b) = (tmp.path().join("alcove").join(f), tmp.path().join("alcove-bulk").join(f));
        assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap(), "{f}");
    }
    std::fs::write(tmp.path().join("alcove-gone.toml"), bulk.replace("alcove.safetensors", "gone.safetensors"))
        .unwrap();
    assert_refused(
        &aureole(&["render", "--scene", &p("alcove-gone.toml"), "--out", &p("alcove-gone")]),
        "gone.safetensors",
    );
    assert!(!tmp.path().join("alcove-gone").exists(), "a refused render writes nothing");
    assert_refused(
        &aureole(&["study", "e10", "--scenes-file", alcove.to_str().unwrap(), "--out", &p("alcove-e10")]),
        "its own receivers (36 of them)",
    );
    assert!(!tmp.path().join("alcove-e10").exists(), "a refused study writes nothing");
    // Refusals, with nothing written.
    let refuse = |want: &str| {
        let out = p("refused");
        assert_refused(&aureole(&["datagen", "--scenes-dir", scenes, "--out", &out]), want);
        assert!(!Path::new(&out).join("files-train.safetensors").exists(), "{want}: nothing written");
    };
    let copy = std::fs::read_to_string(root.join("train/room-2.toml")).unwrap().replacen("id = 2", "id = 10", 1);
    std::fs::write(root.join("test/room-10.toml"), copy).unwrap();
    refuse("the same scene as");
    std::fs::remove_file(root.join("test/room-10.toml")).unwrap();
    let far = std::fs::read_to_string(&test_file).unwrap().replacen("id = 9", "id = 11", 1);
    std::fs::write(
        root.join("test/room-11.toml"),
        far.replacen("position = ", "position = [0.125, 0.5, 3.0] # was ", 1),
    )
    .unwrap();
    refuse("have a gap (no scene 10)");
    std::fs::remove_file(root.join("test/room-11.toml")).unwrap();
    let bare = std::fs::read_to_string(&test_file).unwrap();
    let bare = &bare[..bare.find("[[spheres]]").expect("the test scene has spheres")];
    std::fs::write(&test_file, bare.replacen("id = 9\n", "id = 9\nspheres = []\n", 1)).unwrap();
    refuse("a scene without spheres has nothing for a prior to learn");
    std::fs::remove_dir_all(root.join("test")).unwrap();
    refuse("cannot read the test folder");
    assert_refused(
        &aureole(&["datagen", "--scenes-dir", scenes, "--family", "varied", "--out", &p("x")]),
        "cannot be used",
    );
    assert_refused(&aureole(&["datagen", "--family", "files", "--out", &p("x")]), "--scenes-dir");
}

/// A scene file that announces motion and views renders its schedule (the images are the last
/// frame's window); asking for more frames than announced, or a study of a moving file, is
/// refused with nothing written.
#[test]
fn render_a_scene_with_announced_motion_and_views() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |s: &str| tmp.path().join(s).to_str().unwrap().to_string();
    let carousel = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/carousel.toml");
    let o = aureole(&["render", "--scene", carousel.to_str().unwrap(), "--out", &p("carousel")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("announced motion over 12 frames"));
    let frames = std::fs::read_to_string(tmp.path().join("carousel/frames.csv")).unwrap();
    let elim: Vec<&str> = frames.lines().filter(|l| l.starts_with("certificate_elimination,")).collect();
    assert_eq!(elim.len(), 12, "{frames}");
    assert!(elim[0].contains(",cold,768,") && elim[11].contains(",moving,1152,"), "{elim:?}");
    // The last view is the whole 24 x 48 floor, 8 pixels a cell.
    assert_png(&tmp.path().join("carousel/reference.png"), 48 * 8, 24 * 8);
    assert_refused(
        &aureole(&["render", "--scene", carousel.to_str().unwrap(), "--frames", "13", "--out", &p("carousel13")]),
        "announces 12 frames",
    );
    let atrium = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/atrium.toml")).unwrap();
    let moving = tmp.path().join("moving-atrium.toml");
    std::fs::write(
        &moving,
        atrium.replacen("radius = 0.8\n", "radius = 0.8\nkeyframes = [{ frame = 3, center = [0.3, 0.6, 1.6] }]\n", 1),
    )
    .unwrap();
    assert_refused(
        &aureole(&["study", "e10", "--scenes-file", moving.to_str().unwrap(), "--out", &p("moving-e10")]),
        "announces its own motion or views",
    );
    assert!(!tmp.path().join("moving-e10").exists(), "a refused study writes nothing");
}

/// `scene --export` of a scene whose point receivers would pass the scene file's cap inline
/// writes them to a points file beside the document (first, so the document that names it is
/// the commit marker), the document loads back as the same scene, re-exporting the export gives
/// the same bytes, and an existing output is refused without `--force`.
#[test]
fn an_export_too_large_to_write_inline_moves_its_points_beside_the_document() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_owned();
    // 700,000 receivers on the floor with unround coordinates and albedos: ~110 bytes a point
    // inline, past the 64 MiB cap; the points file (F64, one shared normal) is 34 MB.
    let n = 700_000usize;
    // (0.318 is an arbitrary offset, not 1/π.)
    #[allow(clippy::approx_constant)]
    let positions: Vec<[f64; 3]> = (0..n)
        .map(|k| {
            let (r, c) = ((k / 1000) as f64, (k % 1000) as f64);
            [-2.0 + 4.0 * (r + 0.318) / 700.0, -4.0 + 8.0 * (c + 0.577) / 1000.0, 0.0]
        })
        .collect();
    let albedo =
        (0..n).map(|k| [0.1, 0.2, 0.3].map(|a| a + 0.6 * ((k as f64 + a) * 0.618_033_988_749_895).fract())).collect();
    let data = datagen::pointsfile::PointsData { positions, normals: vec![[0.0, 0.0, 1.0]], albedo };
    std::fs::write(tmp.path().join("floor.safetensors"), datagen::pointsfile::encode(&data)).unwrap();
    let terrain = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/terrain.toml")).unwrap();
    std::fs::write(tmp.path().join("floor.toml"), terrain.replace("\"terrain.safetensors\"", "\"floor.safetensors\""))
        .unwrap();
    let o = aureole(&["scene", "--file", &p("floor.toml"), "--export", &p("copy.toml")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("copy.points.safetensors (700000 point receivers)"), "{out}");
    let doc = std::fs::read_to_string(tmp.path().join("copy.toml")).unwrap();
    assert!(
        doc.len() < 1 << 20 && doc.contains("file = \"copy.points.safetensors\""),
        "{}",
        &doc[..doc.len().min(600)]
    );
    let (a, b) = (
        datagen::scenefile::load(&tmp.path().join("floor.toml")).unwrap().scene,
        datagen::scenefile::load(&tmp.path().join("copy.toml")).unwrap().scene,
    );
    assert_eq!(a.receivers.len(), n);
    assert_eq!(format!("{:?}", a.receivers), format!("{:?}", b.receivers), "the same receivers");
    assert_eq!((a.albedo, a.emitters, a.spheres), (b.albedo, b.emitters, b.spheres));
    // Re-exporting the export gives identical bytes; an existing output needs --force.
    let o = aureole(&["scene", "--file", &p("copy.toml"), "--export", &p("again.toml")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |f: &str| std::fs::read(tmp.path().join(f)).unwrap();
    assert_eq!(read("copy.points.safetensors"), read("again.points.safetensors"));
    assert_eq!(String::from_utf8(read("again.toml")).unwrap(), doc.replace("copy.points", "again.points"));
    assert_refused(&aureole(&["scene", "--file", &p("copy.toml"), "--export", &p("again.toml")]), "already exists");
}
