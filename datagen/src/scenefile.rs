//! Scene files: a scene as data a user can read, write and edit (TOML, versioned; the format
//! is documented in docs/SCENES.md, with a worked example in `examples/scene-100.toml`).
//!
//! Invariants: `load(export(s)) == s` bit for bit (every f64 is written in its shortest
//! round-tripping form); a file is refused, never silently adapted, when it has an unknown
//! field, a wrong type, a non-finite or out-of-range number, or describes a scene this version
//! of the stack cannot model (any sphere count up to [`MAX_SCENE_SPHERES`], any emitter count
//! in `1..=`[`MAX_EMITTERS`] and `1..=`[`crate::receivers::MAX_RECEIVERS`] receivers, as a
//! floor grid or as points with normals, are modelled); the error names the file, the line and
//! the field.

use std::ops::Range;
use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::announced::{Announced, Keyframe, Path as KeyPath, Refusal, View, Window};
use crate::error::{DatagenError, Result};
use crate::oracle::{MAX_MAGNITUDE, Sphere};
use crate::scene::{Emitter, Grid, MAX_EMITTERS, Points, Receivers, Rgb, Scene};

/// The version this code writes and reads.
pub const SCENE_FILE_VERSION: u32 = 1;
/// Most spheres a scene file may hold (any count up to it is modelled: the prior sees the
/// nearest ones per segment, certificates track any number).
pub const MAX_SCENE_SPHERES: usize = 100_000;
/// Scene files larger than this are refused before parsing.
pub const MAX_SCENE_FILE_BYTES: u64 = 64 << 20;

/// The receivers as written: a grid on a floor plane, or a list of points with normals.
#[derive(Serialize, Deserialize)]
#[serde(tag = "layout", rename_all = "snake_case", deny_unknown_fields)]
enum ReceiversEntry {
    /// A `rows x cols` grid of cell centres on the plane `z`, rows along x, columns along y,
    /// facing `normal` (which must be +z: a grid is a floor; other orientations are points).
    Grid {
        rows: usize,
        cols: usize,
        x: [f64; 2],
        y: [f64; 2],
        z: f64,
        normal: [f64; 3],
        /// RGB albedo in [0, 1]: one triple for every receiver, or one per receiver, row-major
        /// (receiver `r * cols + c`).
        albedo: Albedo,
    },
    /// Receivers one by one: `points[i]` facing `normals` (one for all, or one each).
    Points { points: Vec<[f64; 3]>, normals: Normals, albedo: Albedo },
    /// Receivers one by one from a safetensors file ([`crate::pointsfile`]: positions, normals
    /// and albedo), `file` relative to the scene file's folder: scenes of up to
    /// [`crate::receivers::MAX_RECEIVERS`] points, which inline TOML cannot hold under
    /// [`MAX_SCENE_FILE_BYTES`].
    PointsFile { file: String },
}

/// One normal for every point receiver, or one each.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum Normals {
    One([f64; 3]),
    Each(Vec<[f64; 3]>),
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
    /// Announced motion: where the sphere is at later frames.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    keyframes: Vec<KeyframeEntry>,
}

/// A sphere at frame `frame`: its centre, its radius (default: unchanged) and, with `pivot`,
/// the circular arc about it that brings it there (default: a straight line).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct KeyframeEntry {
    frame: usize,
    center: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    radius: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pivot: Option<[f64; 3]>,
}

/// The `[schedule]` table: how many frames, and which receivers each shows.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScheduleEntry {
    /// Frames rendered (default: one past the last keyframe or view).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frames: Option<usize>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    views: Vec<ViewEntry>,
}

/// A viewport from `frame` on: grid cells `rows` x `cols` (half-open) panning by `pan` cells a
/// frame, or point receivers `receivers` (half-open).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ViewEntry {
    frame: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rows: Option<[usize; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cols: Option<[usize; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    receivers: Option<[usize; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pan: Option<[i64; 2]>,
}

/// What a scene file holds: the scene as written (its frame 0) and, when the file announces
/// one, its schedule of motion and views ([`crate::announced`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SceneFile {
    pub scene: Scene,
    pub schedule: Option<Announced>,
}

#[derive(Serialize)]
struct FileOut<'a> {
    version: u32,
    family: &'a str,
    id: u32,
    receivers: ReceiversEntry,
    emitters: Vec<EmitterEntry>,
    spheres: Vec<SphereEntry>,
    #[serde(skip_serializing_if = "Option::is_none")]
    schedule: Option<ScheduleEntry>,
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
    receivers: Spanned<ReceiversEntry>,
    emitters: Spanned<Vec<Spanned<EmitterEntry>>>,
    spheres: Spanned<Vec<Spanned<SphereEntry>>>,
    #[serde(default)]
    schedule: Option<Spanned<ScheduleEntry>>,
}

/// The scene as a TOML document (`family` says which generator made it).
pub fn export(scene: &Scene, family: &str) -> String {
    export_file(&SceneFile { scene: scene.clone(), schedule: None }, family)
}

/// A scene and its schedule as a TOML document: `parse_file(export_file(f)) == f` bit for bit.
pub fn export_file(file: &SceneFile, family: &str) -> String {
    export_with(file, family, receivers_entry(&file.scene))
}

/// [`export_file`] of a scene with point receivers, its points written to a points file
/// ([`crate::pointsfile`]) that the document names `points_file` (a path relative to the
/// document's folder): the form for point sets too large for an inline document
/// ([`MAX_SCENE_FILE_BYTES`]). Returns the document and the points file's bytes; the two
/// load back as the same scene, bit for bit. `None` for a grid (it has no points to move).
pub fn export_file_with_points(file: &SceneFile, family: &str, points_file: &str) -> Option<(String, Vec<u8>)> {
    let data = crate::pointsfile::PointsData::of(&file.scene)?;
    let entry = ReceiversEntry::PointsFile { file: points_file.to_string() };
    Some((export_with(file, family, entry), crate::pointsfile::encode(&data)))
}

fn export_with(file: &SceneFile, family: &str, receivers: ReceiversEntry) -> String {
    let (scene, schedule) = (&file.scene, file.schedule.as_ref());
    let v = |d: DVec3| [d.x, d.y, d.z];
    let keyframes = |k: usize| -> Vec<KeyframeEntry> {
        let Some(track) = schedule.and_then(|a| a.tracks.get(k)) else { return Vec::new() };
        let mut radius = scene.spheres[k].radius;
        track
            .iter()
            .map(|key| {
                let changed = (key.radius.to_bits() != radius.to_bits()).then_some(key.radius);
                radius = key.radius;
                let pivot = match key.path {
                    KeyPath::Line => None,
                    KeyPath::Arc { pivot } => Some(v(pivot)),
                };
                KeyframeEntry { frame: key.frame, center: v(key.center), radius: changed, pivot }
            })
            .collect()
    };
    let schedule = schedule.map(|a| ScheduleEntry {
        frames: Some(a.frames),
        views: a
            .views
            .iter()
            .map(|view| {
                let (rows, cols, receivers) = match view.window {
                    Window::Cells { rows, cols } => (Some(rows), Some(cols), None),
                    Window::Receivers(r) => (None, None, Some(r)),
                };
                let pan = (view.pan != [0, 0]).then_some(view.pan);
                ViewEntry { frame: view.from, rows, cols, receivers, pan }
            })
            .collect(),
    });
    let file = FileOut {
        version: SCENE_FILE_VERSION,
        family,
        id: scene.id,
        receivers,
        emitters: scene
            .emitters
            .iter()
            .map(|e| EmitterEntry { position: v(e.position), intensity: e.intensity })
            .collect(),
        spheres: scene
            .spheres
            .iter()
            .enumerate()
            .map(|(k, s)| SphereEntry { center: v(s.center), radius: s.radius, keyframes: keyframes(k) })
            .collect(),
        schedule,
    };
    let body = toml::to_string(&file).expect("a scene always serialises");
    format!("# AUREOLE-R scene file, format version {SCENE_FILE_VERSION} (docs/SCENES.md).\n{body}")
}

/// The scene's receivers and albedo as written in a file (a uniform albedo and a shared
/// normal are written once).
fn receivers_entry(scene: &Scene) -> ReceiversEntry {
    let albedo = match scene.albedo.split_first() {
        Some((a, rest)) if rest.iter().all(|b| b == a) => Albedo::Uniform(*a),
        _ => Albedo::PerReceiver(scene.albedo.clone()),
    };
    match &scene.receivers {
        Receivers::Grid(g) => ReceiversEntry::Grid {
            rows: g.rows,
            cols: g.cols,
            x: [g.x.0, g.x.1],
            y: [g.y.0, g.y.1],
            z: g.z,
            normal: [0.0, 0.0, 1.0],
            albedo,
        },
        Receivers::Points(p) => ReceiversEntry::Points {
            points: p.positions.iter().map(|v| v.to_array()).collect(),
            normals: match p.normals.split_first() {
                Some((n, rest)) if rest.iter().all(|m| m == n) => Normals::One(n.to_array()),
                _ => Normals::Each(p.normals.iter().map(|v| v.to_array()).collect()),
            },
            albedo,
        },
    }
}

/// The first albedo with a channel outside [0, 1] (or NaN).
fn albedo_out_of_range(albedo: &[Rgb]) -> Option<usize> {
    albedo.iter().position(|a| a.iter().any(|&v| !(0.0..=1.0).contains(&v)))
}

/// 1-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// Parse and validate a scene file's text (`path` names it in errors).
pub fn parse(text: &str, path: &Path) -> Result<SceneFile> {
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
    // Receivers: a floor grid, or points with normals.
    let rspan = file.receivers.span();
    let (receivers, albedo) = match file.receivers.into_inner() {
        ReceiversEntry::Grid { rows, cols, x, y, z, normal, albedo } => {
            if normal != [0.0, 0.0, 1.0] {
                return Err(err(
                    Some(rspan.clone()),
                    "receivers.normal",
                    format!(
                        "{normal:?}: a grid is a floor facing +z ([0, 0, 1]); receivers facing elsewhere are written as layout = \"points\""
                    ),
                ));
            }
            let g = Grid { rows, cols, x: (x[0], x[1]), y: (y[0], y[1]), z };
            g.check().map_err(|why| err(Some(rspan.clone()), "receivers", why))?;
            (Receivers::Grid(g), albedo)
        }
        ReceiversEntry::PointsFile { file } => {
            let at = match Path::new(&file) {
                f if f.is_absolute() => f.to_path_buf(),
                f => path.parent().unwrap_or(Path::new("")).join(f),
            };
            let data = crate::pointsfile::load(&at)?;
            let points = Points {
                positions: data.positions.into_iter().map(DVec3::from_array).collect(),
                normals: data.normals.into_iter().map(DVec3::from_array).collect(),
            };
            let r = Receivers::Points(std::sync::Arc::new(points));
            r.check().map_err(|why| err(Some(rspan.clone()), "receivers", format!("{}: {why}", at.display())))?;
            // The albedo check below names the scene file; a points file's row is named in it.
            if let Some(i) = albedo_out_of_range(&data.albedo) {
                return Err(DatagenError::SceneFile {
                    path: at,
                    line: None,
                    field: format!("albedo[{i}]"),
                    why: format!("{:?} is outside [0, 1] or not a number", data.albedo[i]),
                });
            }
            (r, Albedo::PerReceiver(data.albedo))
        }
        ReceiversEntry::Points { points, normals, albedo } => {
            let n = points.len();
            let normals = match normals {
                Normals::One(v) => vec![DVec3::from_array(v); n],
                Normals::Each(v) if v.len() == n => v.into_iter().map(DVec3::from_array).collect(),
                Normals::Each(v) => {
                    return Err(err(
                        Some(rspan),
                        "receivers.normals",
                        format!("{} normals for {n} points: give one [x, y, z] for all, or one per point", v.len()),
                    ));
                }
            };
            let points = Points { positions: points.into_iter().map(DVec3::from_array).collect(), normals };
            let r = Receivers::Points(std::sync::Arc::new(points));
            r.check().map_err(|why| err(Some(rspan.clone()), "receivers", why))?;
            (r, albedo)
        }
    };
    let count = receivers.len();
    let albedo = match albedo {
        Albedo::Uniform(a) => vec![a; count],
        Albedo::PerReceiver(v) if v.len() == count => v,
        Albedo::PerReceiver(v) => {
            return Err(err(
                Some(rspan),
                "receivers.albedo",
                format!("{} entries, expected one RGB triple or one per receiver ({count})", v.len()),
            ));
        }
    };
    if let Some(i) = albedo_out_of_range(&albedo) {
        return Err(err(
            Some(rspan),
            &format!("receivers.albedo[{i}]"),
            format!("{:?} is outside [0, 1] or not a number", albedo[i]),
        ));
    }
    // A grid is a floor: emitters above it, spheres not through it.
    let floor = receivers.grid().map(|g| g.z);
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
        if !finite(&e.position) || floor.is_some_and(|z| e.position[2] <= z) {
            return Err(err(
                Some(span),
                &format!("emitters[{j}].position"),
                format!("{:?} must be finite and above the floor (z > {})", e.position, floor.unwrap_or(0.0)),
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
    let mut tracks: Vec<(Vec<KeyframeEntry>, Range<usize>)> = Vec::with_capacity(entries.len());
    for (k, s) in entries.into_iter().enumerate() {
        let span = s.span();
        let s = s.into_inner();
        tracks.push((s.keyframes, span.clone()));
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
        // Grid receivers lie on the floor: a sphere reaching below it would hold receivers
        // inside. (Point receivers are checked one by one below.)
        if let Some(z) = floor
            && s.center[2] - z < s.radius
        {
            return Err(err(
                Some(span),
                &format!("spheres[{k}]"),
                format!(
                    "reaches below the floor (centre z {} - floor {z} < radius {}): receivers would lie inside it",
                    s.center[2], s.radius
                ),
            ));
        }
        spheres.push(Sphere { center: DVec3::from_array(s.center), radius: s.radius });
    }
    if let (Receivers::Points(p), false) = (&receivers, spheres.is_empty()) {
        // A receiver strictly inside a sphere: the distance from the point to the sphere
        // set (a zero-length segment), through the hierarchy so a million points against
        // thousands of spheres stays fast.
        let bvh = crate::oracle::SphereBvh::build(&spheres)
            .map_err(|e| err(Some(sspan.clone()), "spheres", e.to_string()))?;
        if let Some(i) = p.positions.iter().position(|&q| bvh.clearance(q, q) < 0.0) {
            return Err(err(
                Some(rspan),
                &format!("receivers.points[{i}]"),
                format!("{:?} lies inside a sphere", p.positions[i].to_array()),
            ));
        }
    }
    let scene = Scene { id: file.id, receivers, albedo, emitters, spheres };
    scene.validate().map_err(|e| err(None, "scene", e.to_string()))?;
    let schedule = schedule(file.schedule, tracks, &scene).map_err(|(span, r)| err(span, &r.field, r.why))?;
    Ok(SceneFile { scene, schedule })
}

/// The announced schedule of a file: `None` when it has neither a `[schedule]` table nor a
/// keyframe. A refusal carries the span it is about (the sphere's table, or the schedule's).
fn schedule(
    entry: Option<Spanned<ScheduleEntry>>,
    tracks: Vec<(Vec<KeyframeEntry>, Range<usize>)>,
    scene: &Scene,
) -> std::result::Result<Option<Announced>, (Option<Range<usize>>, Refusal)> {
    if entry.is_none() && tracks.iter().all(|(t, _)| t.is_empty()) {
        return Ok(None);
    }
    let sspan = entry.as_ref().map(|e| e.span());
    let entry = entry.map(Spanned::into_inner).unwrap_or(ScheduleEntry { frames: None, views: Vec::new() });
    let sphere_spans: Vec<Range<usize>> = tracks.iter().map(|(_, s)| s.clone()).collect();
    let at = |field: &str| -> Option<Range<usize>> {
        let k = field.strip_prefix("spheres[")?.split(']').next()?.parse::<usize>().ok()?;
        sphere_spans.get(k).cloned()
    };
    let refusal = |field: String, why: String| {
        let span = if field.starts_with("schedule") { sspan.clone() } else { at(&field) };
        (span, Refusal { field, why })
    };
    let tracks: Vec<Vec<Keyframe>> = tracks
        .into_iter()
        .enumerate()
        .map(|(k, (keys, _))| {
            let mut radius = scene.spheres[k].radius;
            keys.into_iter()
                .map(|e| {
                    radius = e.radius.unwrap_or(radius);
                    let path = e.pivot.map_or(KeyPath::Line, |p| KeyPath::Arc { pivot: DVec3::from_array(p) });
                    Keyframe { frame: e.frame, center: DVec3::from_array(e.center), radius, path }
                })
                .collect()
        })
        .collect();
    let mut views = Vec::with_capacity(entry.views.len());
    for (n, v) in entry.views.into_iter().enumerate() {
        let window = match (v.rows, v.cols, v.receivers) {
            (Some(rows), Some(cols), None) => Window::Cells { rows, cols },
            (None, None, Some(r)) => Window::Receivers(r),
            _ => {
                return Err(refusal(
                    format!("schedule.views[{n}]"),
                    "a view is rows = [first, end) and cols = [first, end) (a grid), or receivers = [first, end) (points)"
                        .into(),
                ));
            }
        };
        views.push(View { from: v.frame, window, pan: v.pan.unwrap_or([0, 0]) });
    }
    let last = tracks.iter().flatten().map(|k| k.frame).chain(views.iter().map(|v| v.from)).max().unwrap_or(0);
    let announced = Announced { frames: entry.frames.unwrap_or(last + 1), tracks, views };
    announced.check(scene).map_err(|r| refusal(r.field, r.why))?;
    Ok(Some(announced))
}

/// Read (bounded) and parse a scene file.
pub fn load(path: &Path) -> Result<SceneFile> {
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
            let back = parse(&export(&s, "floor36"), Path::new("t.toml")).unwrap().scene;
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
        let scene = load(&path).unwrap().scene;
        assert_eq!((scene.spheres.len(), scene.emitters.len()), (5, 7));
        assert!(scene.albedo.iter().all(|a| *a == [0.6, 0.55, 0.5]) && scene.albedo.len() == crate::scene::RECEIVERS);
        assert!(scene.receivers.is_floor36());
        let text = std::fs::read_to_string(&path).unwrap();
        refused(
            &text.replace("albedo = [0.6, 0.55, 0.5]", "albedo = [[0.6, 0.55, 0.5], [0.1, 0.1, 0.1]]"),
            &["receivers.albedo", "2 entries", "one RGB triple"],
        );
        refused(&text.replace("albedo = [0.6, 0.55, 0.5]", "albedo = [1.6, 0.55, 0.5]"), &["albedo", "outside [0, 1]"]);
        // Exported and read back: the same scene.
        assert_eq!(parse(&export(&scene, "file"), Path::new("x.toml")).unwrap().scene, scene);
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

    #[test]
    fn point_receivers_load_with_their_normals_and_round_trip_bit_for_bit() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/alcove.toml");
        let scene = load(&path).unwrap().scene;
        let Receivers::Points(p) = &scene.receivers else { panic!("alcove.toml has point receivers") };
        assert_eq!((p.positions.len(), scene.emitters.len(), scene.spheres.len()), (36, 3, 2));
        assert_eq!((p.positions[0], p.normals[0]), (DVec3::new(0.0, -1.25, 0.25), DVec3::X));
        assert_eq!((p.positions[35], p.normals[35]), (DVec3::new(0.75, 1.25, 0.0), DVec3::Z));
        assert_eq!(scene.albedo, vec![[0.8, 0.75, 0.7]; 36]);
        // A wall receiver faces +x: an emitter behind the wall (x < 0) would give it nothing,
        // one in front gives cos = (l - p)·n / |l - p|.
        let b = scene.unoccluded(0, 0);
        let v = scene.emitters[0].position - p.positions[0];
        let want = 0.8 * 9.0 * (v.x / v.length()) / (std::f64::consts::PI * v.length_squared());
        assert!((b[0] - want).abs() <= 1e-15 * want, "{} vs {want}", b[0]);
        assert_eq!(parse(&export(&scene, "file"), Path::new("x.toml")).unwrap().scene, scene);
        // One normal for all, of any length: the same directions, stored as written.
        let text = std::fs::read_to_string(&path).unwrap();
        let start = text.find("normals = [\n").unwrap();
        let end = start + text[start..].find("]\n").unwrap() + 2;
        let one = format!("{}normals = [0.0, 0.0, 2.0]\n{}", &text[..start], &text[end..]);
        let s1 = parse(&one, Path::new("one.toml")).unwrap().scene;
        let Receivers::Points(q) = &s1.receivers else { unreachable!() };
        assert!(q.normals.iter().all(|&n| n == DVec3::new(0.0, 0.0, 2.0)));
        assert_eq!(parse(&export(&s1, "file"), Path::new("y.toml")).unwrap().scene, s1);
        // Refusals, each naming its field.
        refused(
            &format!("{}normals = [[1.0, 0.0, 0.0]]\n{}", &text[..start], &text[end..]),
            &["receivers.normals", "1 normals for 36 points"],
        );
        refused(
            &format!("{}normals = [0.0, 0.0, 0.0]\n{}", &text[..start], &text[end..]),
            &["receivers", "normal of receiver 0", "zero"],
        );
        refused(&text.replacen("[0.0, -1.25, 0.25]", "[0.0, -1.25, inf]", 1), &["receivers", "receiver 0", "finite"]);
        refused(
            &text.replacen("[0.0, -1.25, 0.25]", "[1.2, 0.0, 1.0]", 1),
            &["receivers.points[0]", "inside a sphere"],
        );
        refused(
            &text.replacen("albedo = [0.8, 0.75, 0.7]", "albedo = [[0.8, 0.75, 0.7]]", 1),
            &["receivers.albedo", "one per receiver (36)"],
        );
        refused(&text.replacen("layout = \"points\"", "layout = \"mesh\"", 1), &["mesh"]);
    }

    /// The scene file `text` with its receivers table replaced by a points file named `file`.
    fn pointing_to(text: &str, file: &str) -> String {
        let mut doc: toml::Table = text.parse().unwrap();
        let mut r = toml::Table::new();
        r.insert("layout".into(), "points_file".into());
        r.insert("file".into(), file.into());
        doc.insert("receivers".into(), toml::Value::Table(r));
        toml::to_string(&doc).unwrap()
    }

    /// A points file holds the scene the same points written inline do, bit for bit (F64, and
    /// F32 widened exactly; shared and per-point rows; the path relative to the scene file's
    /// folder or absolute), and a bad one is refused naming the file and the tensor.
    #[test]
    fn point_receivers_from_a_points_file_are_the_inline_scene_bit_for_bit() {
        use crate::pointsfile::{PointsData, encode};
        use crate::tensorfile::{Tensor, Values};
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/alcove.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let inline = load(&path).unwrap().scene;
        let dir = tempfile::tempdir().unwrap();
        let data = PointsData::of(&inline).expect("alcove.toml has point receivers");
        std::fs::write(dir.path().join("alcove.safetensors"), encode(&data)).unwrap();
        let scene_path = dir.path().join("alcove.toml");
        let from_file = parse(&pointing_to(&text, "alcove.safetensors"), &scene_path).unwrap().scene;
        assert_eq!(from_file, inline);
        let absolute = dir.path().join("alcove.safetensors").display().to_string();
        assert_eq!(parse(&pointing_to(&text, &absolute), Path::new("elsewhere/s.toml")).unwrap().scene, inline);
        // Exported with its points beside it: the same scene back, and a grid has none to move.
        let whole = load(&path).unwrap();
        let (doc, bytes) = export_file_with_points(&whole, "file", "out.points.safetensors").unwrap();
        std::fs::write(dir.path().join("out.points.safetensors"), bytes).unwrap();
        assert_eq!(parse(&doc, &dir.path().join("out.toml")).unwrap(), whole);
        let grid = SceneFile { scene: Scene::generate(100), schedule: None };
        assert!(export_file_with_points(&grid, "floor36", "x.safetensors").is_none());
        // Per-point albedo and normals (no shared row), and F32 values widened exactly.
        let varied = PointsData {
            albedo: (0..data.positions.len()).map(|i| [0.5, 0.25 + i as f64 / 256.0, 0.125]).collect(),
            normals: (0..data.positions.len()).map(|i| [1.0, 0.0, 0.5 + i as f64]).collect(),
            ..data.clone()
        };
        std::fs::write(dir.path().join("varied.safetensors"), encode(&varied)).unwrap();
        let s = parse(&pointing_to(&text, "varied.safetensors"), &scene_path).unwrap().scene;
        assert_eq!(s.albedo, varied.albedo);
        let f32s = |rows: &[[f64; 3]]| rows.iter().flatten().map(|&x| x as f32).collect::<Vec<f32>>();
        let (pos, nor, alb) = (f32s(&varied.positions), f32s(&varied.normals), f32s(&varied.albedo));
        let n = varied.positions.len();
        let t = |name, v: &'static [f32]| Tensor { name, shape: vec![v.len() / 3, 3], data: Values::F32(v) };
        let leak = |v: Vec<f32>| -> &'static [f32] { Box::leak(v.into_boxed_slice()) };
        let bytes = crate::tensorfile::encode(
            &[t("positions", leak(pos)), t("normals", leak(nor)), t("albedo", leak(alb))],
            &Default::default(),
        );
        std::fs::write(dir.path().join("f32.safetensors"), &bytes).unwrap();
        assert_eq!(parse(&pointing_to(&text, "f32.safetensors"), &scene_path).unwrap().scene, s, "exact in f32");
        // Refusals: each names the points file and what is wrong.
        let write_bad = |name: &str, tensors: &[Tensor<'_>]| {
            std::fs::write(dir.path().join(name), crate::tensorfile::encode(tensors, &Default::default())).unwrap();
            parse(&pointing_to(&text, name), &scene_path).unwrap_err().to_string()
        };
        let flat = |rows: &[[f64; 3]]| rows.iter().flatten().copied().collect::<Vec<f64>>();
        let (pos, alb) = (flat(&data.positions), flat(&data.albedo));
        let f64t = |name, shape: Vec<usize>, v| Tensor { name, shape, data: Values::F64(v) };
        let one = [0.0, 0.0, 1.0];
        let cases: Vec<(&str, Vec<Tensor<'_>>, &[&str])> = vec![
            ("missing.safetensors", vec![f64t("positions", vec![n, 3], &pos)], &["normals", "missing"]),
            (
                "extra.safetensors",
                vec![
                    f64t("positions", vec![n, 3], &pos),
                    f64t("normals", vec![1, 3], &one),
                    f64t("albedo", vec![n, 3], &alb),
                    f64t("colour", vec![1, 3], &one),
                ],
                &["colour", "unknown tensor"],
            ),
            (
                "shape.safetensors",
                vec![
                    f64t("positions", vec![n * 3], &pos),
                    f64t("normals", vec![1, 3], &one),
                    f64t("albedo", vec![n, 3], &alb),
                ],
                &["positions", "shape", "[N, 3]"],
            ),
            (
                "rows.safetensors",
                vec![
                    f64t("positions", vec![n, 3], &pos),
                    f64t("normals", vec![1, 3], &one),
                    f64t("albedo", vec![2, 3], &alb[..6]),
                ],
                &["albedo", "2 rows for 36 positions"],
            ),
            (
                "dtype.safetensors",
                vec![
                    f64t("positions", vec![n, 3], &pos),
                    Tensor { name: "normals", shape: vec![1, 3], data: Values::U32(&[0, 0, 1]) },
                    f64t("albedo", vec![n, 3], &alb),
                ],
                &["normals", "dtype U32"],
            ),
        ];
        for (name, tensors, want) in &cases {
            let e = write_bad(name, tensors);
            assert!(e.contains(name), "{e:?} names the points file");
            for w in *want {
                assert!(e.contains(w), "{e:?} should contain {w:?}");
            }
        }
        let mut nan = pos.clone();
        nan[4] = f64::NAN;
        let e = write_bad(
            "nan.safetensors",
            &[f64t("positions", vec![n, 3], &nan), f64t("normals", vec![1, 3], &one), f64t("albedo", vec![n, 3], &alb)],
        );
        assert!(e.contains("nan.safetensors") && e.contains("receiver 1") && e.contains("finite"), "{e}");
        let mut bright = alb.clone();
        bright[5] = 1.5;
        let e = write_bad(
            "bright.safetensors",
            &[
                f64t("positions", vec![n, 3], &pos),
                f64t("normals", vec![1, 3], &one),
                f64t("albedo", vec![n, 3], &bright),
            ],
        );
        assert!(e.contains("bright.safetensors: albedo[1]") && e.contains("outside [0, 1]"), "{e}");
        // A file changed after it was written (its recorded checksum no longer matches).
        let mut tampered = encode(&data);
        let last = tampered.len() - 1;
        tampered[last] ^= 1;
        std::fs::write(dir.path().join("tampered.safetensors"), tampered).unwrap();
        let e = parse(&pointing_to(&text, "tampered.safetensors"), &scene_path).unwrap_err().to_string();
        assert!(e.contains("tampered.safetensors") && e.contains("checksum"), "{e}");
        // Not there, a folder, not safetensors at all.
        let e = parse(&pointing_to(&text, "absent.safetensors"), &scene_path).unwrap_err().to_string();
        assert!(e.contains("absent.safetensors"), "{e}");
        std::fs::create_dir(dir.path().join("folder.safetensors")).unwrap();
        let e = parse(&pointing_to(&text, "folder.safetensors"), &scene_path).unwrap_err().to_string();
        assert!(e.contains("folder.safetensors") && e.contains("not a regular file"), "{e}");
        std::fs::write(dir.path().join("junk.safetensors"), b"\xff\xff\xff\xff\xff\xff\xff\x7fjunk").unwrap();
        let e = parse(&pointing_to(&text, "junk.safetensors"), &scene_path).unwrap_err().to_string();
        assert!(e.contains("junk.safetensors"), "{e}");
    }

    #[test]
    fn announced_motion_and_views_load_round_trip_and_refuse_with_line_and_field() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/carousel.toml");
        let file = load(&path).unwrap();
        let a = file.schedule.as_ref().expect("carousel.toml announces a schedule");
        assert_eq!((a.frames, a.views.len()), (12, 2));
        assert_eq!(a.tracks.iter().map(Vec::len).collect::<Vec<_>>(), [2, 1, 1, 0]);
        assert!(matches!(a.tracks[0][1].path, KeyPath::Arc { pivot } if pivot == DVec3::new(0.0, 0.0, 0.6)));
        assert_eq!(a.tracks[2][0].radius, 0.5, "a keyframe's own radius");
        assert_eq!(a.tracks[1][0].radius, 0.25, "unchanged when not written");
        let back = parse(&export_file(&file, "file"), Path::new("x.toml")).unwrap();
        assert_eq!(back, file, "round trip");
        // A file without keyframes or [schedule] has no schedule, and its export is the
        // scene-only format.
        assert_eq!(parse(&export(&file.scene, "f"), Path::new("y.toml")).unwrap().schedule, None);
        let text = std::fs::read_to_string(&path).unwrap();
        let line = |needle: &str| text.lines().position(|l| l.contains(needle)).unwrap() + 1;
        // An arc whose end is not on the circle: the sphere's table line, the keyframe's field.
        refused(
            &text.replace("{ frame = 10, center = [-0.8, 0.0, 0.6]", "{ frame = 10, center = [-0.7, 0.0, 0.6]"),
            &["spheres[0].keyframes[1].pivot", "equally far", &format!("s.toml:{}", line("[[spheres]]"))],
        );
        refused(
            &text.replace("{ frame = 11, center = [-0.5, -0.8, 0.3] }", "{ frame = 12, center = [-0.5, -0.8, 0.3] }"),
            &["spheres[1].keyframes[0].frame", "past the schedule's last frame (11)"],
        );
        refused(
            &text.replace("{ frame = 11, center = [-0.5, -0.8, 0.3] }", "{ frame = 11, center = [-0.5, -0.8, 0.1] }"),
            &["spheres[1].keyframes", "below the floor", "at frame"],
        );
        let views_line = format!("s.toml:{}", line("[schedule]"));
        refused(
            &text.replace("pan = [0, 1]", "pan = [0, 3]"),
            &["schedule.views[0].cols", "leaves the grid", &views_line],
        );
        refused(
            &text.replace("{ frame = 9, rows = [0, 24]", "{ frame = 9, receivers = [0, 24]"),
            &["schedule.views[1]", "a view is rows"],
        );
        refused(&text.replace("frames = 12", "frames = 2000"), &["schedule.frames", "1..=1000"]);
        refused(&text.replace("radius = 0.5 }", "radius = 0.5, speed = 2 }"), &["speed"]);
        // Without `frames`, the schedule runs to its last keyframe or view.
        let open = parse(&text.replace("frames = 12\n", ""), Path::new("o.toml")).unwrap();
        assert_eq!(open.schedule.unwrap().frames, 12, "the ball's keyframe at frame 11");
    }

    #[test]
    fn a_grid_of_any_size_on_any_floor_height_loads_and_round_trips() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/atrium.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let grid = text
            .replace("rows = 32", "rows = 48")
            .replace("cols = 64", "cols = 20")
            .replace("x = [-2.0, 2.0]", "x = [-3.0, 3.0]")
            .replace("z = 0.0", "z = 0.05");
        let scene = parse(&grid, Path::new("g.toml")).unwrap().scene;
        let g = *scene.receivers.grid().unwrap();
        assert_eq!((g.rows, g.cols, g.x, g.z, scene.receivers.len()), (48, 20, (-3.0, 3.0), 0.05, 960));
        assert_eq!(scene.receiver(0), DVec3::new(-3.0 + 0.0625, -4.0 + 0.2, 0.05));
        assert_eq!(scene.terms(), 960 * 7);
        assert_eq!(parse(&export(&scene, "file"), Path::new("x.toml")).unwrap().scene, scene);
        refused(
            &grid.replace("normal = [0.0, 0.0, 1.0]", "normal = [1.0, 0.0, 0.0]"),
            &["receivers.normal", "layout = \"points\""],
        );
        refused(&grid.replace("rows = 48", "rows = 0"), &["receivers", "no receivers"]);
        refused(&grid.replace("rows = 48", "rows = 4000000"), &["receivers", "more than 4194304"]);
        refused(&grid.replace("x = [-3.0, 3.0]", "x = [3.0, -3.0]"), &["receivers", "x[0] < x[1]"]);
        // The floor is at z = 0.05 now: a lamp at 0.04 is below it.
        refused(
            &grid.replacen("position = [0.0, -3.0, 3.5]", "position = [0.0, -3.0, 0.04]", 1),
            &["emitters[0].position", "above the floor"],
        );
    }
}
