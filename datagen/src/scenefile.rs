//! Scene files: a scene as data a user can read, write and edit (TOML, versioned; the format
//! is documented in docs/SCENES.md, with a worked example in `examples/scene-100.toml`).
//!
//! Invariants: `load(export(s)) == s` bit for bit (every f64 is written in its shortest
//! round-tripping form); a file is refused, never silently adapted, when it has an unknown
//! field, a wrong type, a non-finite or out-of-range number, or describes a scene this version
//! of the stack cannot model (receivers other than the floor36 grid: issue 14 is lifting that;
//! any sphere count up to [`MAX_SCENE_SPHERES`] and any emitter count in `1..=`
//! [`MAX_EMITTERS`] are modelled); the error names the file, the line and the field.

use std::ops::Range;
use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::error::{DatagenError, Result};
use crate::oracle::{MAX_MAGNITUDE, Sphere};
use crate::scene::{COLS, Emitter, FLOOR_X, FLOOR_Y, MAX_EMITTERS, RECEIVERS, ROWS, Rgb, Scene};

/// The version this code writes and reads.
pub const SCENE_FILE_VERSION: u32 = 1;
/// Most spheres a scene file may hold (any count up to it is modelled: the prior sees the
/// nearest ones per segment, certificates track any number).
pub const MAX_SCENE_SPHERES: usize = 100_000;
/// Scene files larger than this are refused before parsing.
pub const MAX_SCENE_FILE_BYTES: u64 = 64 << 20;

/// How the receivers are laid out. Version 1 knows one layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReceiverLayout {
    /// A `rows x cols` grid of cell centres on the plane `z`, rows along x, columns along y.
    Grid,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Receivers {
    layout: ReceiverLayout,
    rows: usize,
    cols: usize,
    x: [f64; 2],
    y: [f64; 2],
    z: f64,
    normal: [f64; 3],
    /// RGB albedo in [0, 1]: one triple for every receiver, or one per receiver, row-major
    /// (receiver `r * cols + c`).
    albedo: Albedo,
}

/// A uniform albedo (what a hand-written scene usually wants) or a texture.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum Albedo {
    Uniform([f64; 3]),
    PerReceiver(Vec<[f64; 3]>),
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EmitterEntry {
    position: [f64; 3],
    intensity: [f64; 3],
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereEntry {
    center: [f64; 3],
    radius: f64,
}

#[derive(Serialize)]
struct FileOut<'a> {
    version: u32,
    family: &'a str,
    id: u32,
    receivers: Receivers,
    emitters: Vec<EmitterEntry>,
    spheres: Vec<SphereEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileIn {
    version: Spanned<u32>,
    /// Where the scene came from (e.g. "floor36"); informational.
    #[serde(default)]
    #[allow(dead_code)]
    family: Option<String>,
    id: u32,
    receivers: Spanned<Receivers>,
    emitters: Spanned<Vec<Spanned<EmitterEntry>>>,
    spheres: Spanned<Vec<Spanned<SphereEntry>>>,
}

/// The scene as a TOML document (`family` says which generator made it).
pub fn export(scene: &Scene, family: &str) -> String {
    let v = |d: DVec3| [d.x, d.y, d.z];
    let file = FileOut {
        version: SCENE_FILE_VERSION,
        family,
        id: scene.id,
        receivers: Receivers {
            layout: ReceiverLayout::Grid,
            rows: ROWS,
            cols: COLS,
            x: [FLOOR_X.0, FLOOR_X.1],
            y: [FLOOR_Y.0, FLOOR_Y.1],
            z: 0.0,
            normal: [0.0, 0.0, 1.0],
            albedo: Albedo::PerReceiver(scene.albedo.clone()),
        },
        emitters: scene
            .emitters
            .iter()
            .map(|e| EmitterEntry { position: v(e.position), intensity: e.intensity })
            .collect(),
        spheres: scene.spheres.iter().map(|s| SphereEntry { center: v(s.center), radius: s.radius }).collect(),
    };
    let body = toml::to_string(&file).expect("a scene always serialises");
    format!("# AUREOLE-R scene file, format version {SCENE_FILE_VERSION} (docs/SCENES.md).\n{body}")
}

/// 1-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// Parse and validate a scene file's text (`path` names it in errors).
pub fn parse(text: &str, path: &Path) -> Result<Scene> {
    let err = |span: Option<Range<usize>>, field: &str, why: String| DatagenError::SceneFile {
        path: path.into(),
        line: span.map(|s| line_of(text, s.start)),
        field: field.into(),
        why,
    };
    // toml's message names the offending key ("unknown field `colour`", "missing field ..."),
    // its span gives the line.
    let file: FileIn = toml::from_str(text).map_err(|e| err(e.span(), "document", e.message().to_string()))?;
    if *file.version.get_ref() != SCENE_FILE_VERSION {
        return Err(err(
            Some(file.version.span()),
            "version",
            format!(
                "format version {} is not supported (this build reads {SCENE_FILE_VERSION})",
                file.version.get_ref()
            ),
        ));
    }
    let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite() && x.abs() <= MAX_MAGNITUDE);
    // Receivers: the one grid the rest of the stack models in this version.
    let rspan = file.receivers.span();
    let r = file.receivers.into_inner();
    let grid_ok = r.rows == ROWS
        && r.cols == COLS
        && r.x == [FLOOR_X.0, FLOOR_X.1]
        && r.y == [FLOOR_Y.0, FLOOR_Y.1]
        && r.z == 0.0
        && r.normal == [0.0, 0.0, 1.0];
    if !grid_ok {
        return Err(err(
            Some(rspan),
            "receivers",
            format!(
                "this version models only the floor36 grid ({ROWS} x {COLS} on z = 0, x {:?}, y {:?}, normal +z); other layouts are issue 14",
                FLOOR_X, FLOOR_Y
            ),
        ));
    }
    let albedo = match r.albedo {
        Albedo::Uniform(a) => vec![a; RECEIVERS],
        Albedo::PerReceiver(v) if v.len() == RECEIVERS => v,
        Albedo::PerReceiver(v) => {
            return Err(err(
                Some(rspan),
                "receivers.albedo",
                format!("{} entries, expected one RGB triple or rows x cols = {RECEIVERS}", v.len()),
            ));
        }
    };
    if let Some(i) = albedo.iter().position(|a| a.iter().any(|&v| !(0.0..=1.0).contains(&v))) {
        return Err(err(
            Some(rspan),
            &format!("receivers.albedo[{i}]"),
            format!("{:?} is outside [0, 1] or not a number", albedo[i]),
        ));
    }
    // Emitters.
    let espan = file.emitters.span();
    let entries = file.emitters.into_inner();
    if entries.is_empty() {
        return Err(err(Some(espan), "emitters", "a scene needs at least one emitter".into()));
    }
    if entries.len() > MAX_EMITTERS {
        return Err(err(
            Some(espan),
            "emitters",
            format!("{} emitters; a scene holds at most {MAX_EMITTERS}", entries.len()),
        ));
    }
    let mut emitters = Vec::with_capacity(entries.len());
    for (j, e) in entries.into_iter().enumerate() {
        let span = e.span();
        let e = e.into_inner();
        if !finite(&e.position) || e.position[2] <= 0.0 {
            return Err(err(
                Some(span),
                &format!("emitters[{j}].position"),
                format!("{:?} must be finite and above the floor (z > 0)", e.position),
            ));
        }
        if !finite(&e.intensity) || e.intensity.iter().any(|&v| v < 0.0) {
            return Err(err(
                Some(span),
                &format!("emitters[{j}].intensity"),
                format!("{:?} must be finite and >= 0", e.intensity),
            ));
        }
        emitters.push(Emitter { position: DVec3::from_array(e.position), intensity: e.intensity as Rgb });
    }
    // Spheres.
    let sspan = file.spheres.span();
    let entries = file.spheres.into_inner();
    if entries.len() > MAX_SCENE_SPHERES {
        return Err(err(
            Some(sspan),
            "spheres",
            format!("{} spheres; a scene file holds at most {MAX_SCENE_SPHERES}", entries.len()),
        ));
    }
    let mut spheres = Vec::with_capacity(entries.len());
    for (k, s) in entries.into_iter().enumerate() {
        let span = s.span();
        let s = s.into_inner();
        if !finite(&s.center) {
            return Err(err(
                Some(span),
                &format!("spheres[{k}].center"),
                format!("{:?} must be finite (|x| <= 2^500)", s.center),
            ));
        }
        if !(s.radius.is_finite() && s.radius > 0.0 && s.radius <= MAX_MAGNITUDE) {
            return Err(err(
                Some(span),
                &format!("spheres[{k}].radius"),
                format!("{} must be positive and finite", s.radius),
            ));
        }
        // Receivers lie on the floor: a sphere reaching below it would hold receivers inside.
        if s.center[2] < s.radius {
            return Err(err(
                Some(span),
                &format!("spheres[{k}]"),
                format!(
                    "reaches below the floor (centre z {} < radius {}): receivers would lie inside it",
                    s.center[2], s.radius
                ),
            ));
        }
        spheres.push(Sphere { center: DVec3::from_array(s.center), radius: s.radius });
    }
    let scene = Scene { id: file.id, albedo, emitters, spheres };
    scene.validate().map_err(|e| err(None, "scene", e.to_string()))?;
    Ok(scene)
}

/// Read (bounded) and parse a scene file.
pub fn load(path: &Path) -> Result<Scene> {
    let bytes = crate::tensorfile::read_bounded(path, MAX_SCENE_FILE_BYTES)?;
    let text = String::from_utf8(bytes).map_err(|_| DatagenError::SceneFile {
        path: path.into(),
        line: None,
        field: "document".into(),
        why: "not UTF-8 text".into(),
    })?;
    parse(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn export_then_parse_is_the_same_scene_bit_for_bit() {
        for id in [0, 100, 401, 999] {
            let s = Scene::generate(id);
            let back = parse(&export(&s, "floor36"), Path::new("t.toml")).unwrap();
            assert_eq!(back, s, "scene {id}");
            // Bit for bit, not only ==.
            for (a, b) in back.spheres.iter().zip(&s.spheres) {
                assert_eq!(a.radius.to_bits(), b.radius.to_bits());
                assert_eq!(a.center.to_array().map(f64::to_bits), b.center.to_array().map(f64::to_bits));
            }
        }
    }

    #[test]
    fn the_hand_written_example_loads_with_its_own_counts_and_a_uniform_albedo() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/atrium.toml");
        let scene = load(&path).unwrap();
        assert_eq!((scene.spheres.len(), scene.emitters.len()), (5, 7));
        assert!(scene.albedo.iter().all(|a| *a == [0.6, 0.55, 0.5]) && scene.albedo.len() == RECEIVERS);
        let text = std::fs::read_to_string(&path).unwrap();
        refused(
            &text.replace("albedo = [0.6, 0.55, 0.5]", "albedo = [[0.6, 0.55, 0.5], [0.1, 0.1, 0.1]]"),
            &["receivers.albedo", "2 entries", "one RGB triple"],
        );
        refused(&text.replace("albedo = [0.6, 0.55, 0.5]", "albedo = [1.6, 0.55, 0.5]"), &["albedo", "outside [0, 1]"]);
        // Exported and read back: the same scene.
        assert_eq!(parse(&export(&scene, "file"), Path::new("x.toml")).unwrap(), scene);
    }

    fn refused(text: &str, want: &[&str]) {
        let e = parse(text, Path::new("s.toml")).unwrap_err().to_string();
        for w in want {
            assert!(e.contains(w), "error {e:?} should contain {w:?}");
        }
    }

    #[test]
    fn bad_files_are_refused_with_line_and_field() {
        let good = export(&Scene::generate(100), "floor36");
        let line_of_text = |needle: &str| good.lines().position(|l| l.contains(needle)).unwrap() + 1;
        // A negative radius: the sphere's table line and the field.
        let first_radius = good.lines().find(|l| l.starts_with("radius")).unwrap().to_string();
        refused(&good.replacen(&first_radius, "radius = -0.5", 1), &["spheres[0].radius", "positive"]);
        // Non-finite numbers.
        let first_pos = good.lines().find(|l| l.starts_with("position")).unwrap().to_string();
        refused(&good.replacen(&first_pos, "position = [nan, 0.0, 3.0]", 1), &["emitters[0].position", "finite"]);
        // Unknown field, named with its line.
        let at = line_of_text("radius");
        let with_unknown = good.replacen(&first_radius, &format!("{first_radius}\ncolour = 3"), 1);
        refused(&with_unknown, &[&format!("s.toml:{}", at + 1), "colour"]);
        // Zero emitters, a sphere through the floor, a wrong version, a wrong type.
        let no_emitters: String = {
            let mut out = String::new();
            let mut skip = false;
            for l in good.lines() {
                if l.starts_with("[[emitters]]") {
                    skip = true;
                    continue;
                }
                if l.starts_with('[') {
                    skip = false;
                }
                if !skip {
                    out += l;
                    out.push('\n');
                }
            }
            out.replacen("version = 1", "version = 1\nemitters = []", 1)
        };
        refused(&no_emitters, &["emitters", "at least one emitter"]);
        let sphere_z = good.lines().find(|l| l.starts_with("center")).unwrap().to_string();
        refused(&good.replacen(&sphere_z, "center = [0.0, 0.0, 0.1]", 1), &["spheres[0]", "below the floor"]);
        refused(&good.replacen("version = 1", "version = 2", 1), &["s.toml:2", "version", "not supported"]);
        refused(&good.replacen("id = 100", "id = \"x\"", 1), &["id"]);
        refused("not toml at all [", &["s.toml"]);
    }
}
