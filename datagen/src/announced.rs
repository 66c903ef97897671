//! A scene's announced schedule: where its spheres are at each frame (keyframes joined by
//! straight lines or circular arcs) and which receivers each frame shows (a viewport that may
//! pan). Scene files carry it (docs/SCENES.md, `[schedule]` and `keyframes`); `aureole render`
//! renders it frame by frame, advancing the certificate ledger with each frame's geometry.
//!
//! Invariants: frame 0 is the scene as written (`spheres_at(0)` is the scene's spheres, bit for
//! bit) and a keyframe's frame has the keyframe's values exactly, so a file round-trips and a
//! sphere that has arrived is where the file says; between keyframes the path is a pure
//! function of the two keyframes and the frame number (no accumulation, so frame 900 is as
//! exact as frame 1). [`Announced::check`] refuses a schedule whose geometry leaves what the
//! scene may hold at any frame (a sphere through a grid's floor, a point receiver inside a
//! sphere, a viewport outside the receivers), so every frame a render sees is a valid scene.
//! The motion is *announced*: the renderer knows each frame's geometry before it renders it,
//! which is what lets certificates carry over (paper §8: the ledger bounds the motion since a
//! fact was made).

use glam::DVec3;

use crate::oracle::{MAX_MAGNITUDE, Sphere, SphereBvh};
use crate::receivers::Receivers;
use crate::scene::Scene;

/// Most frames a schedule may announce (the renderer's frame cap is this one).
pub const MAX_FRAMES: usize = 1_000;
/// Relative tolerance on an arc's two distances from its pivot: an arc keyframe must lie on
/// the circle its previous keyframe starts on, to this relative precision.
pub const ARC_RADIUS_TOLERANCE: f64 = 1e-9;

/// How a sphere travels from the previous keyframe to this one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Path {
    /// A straight line at constant speed.
    Line,
    /// The shorter circular arc about `pivot` at constant angular speed (both ends at the same
    /// distance from it).
    Arc { pivot: DVec3 },
}

/// Where one sphere is at frame `frame` (its radius may change too), and how it got there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keyframe {
    pub frame: usize,
    pub center: DVec3,
    pub radius: f64,
    pub path: Path,
}

/// Which receivers a frame shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Window {
    /// Grid cells `rows[0]..rows[1]` x `cols[0]..cols[1]` (half-open), shown row-major.
    Cells { rows: [usize; 2], cols: [usize; 2] },
    /// Receivers `range[0]..range[1]` (half-open) of a point list.
    Receivers([usize; 2]),
}

/// A viewport from frame `from` on (until the next view starts), moving `pan` = [rows, cols]
/// grid cells per frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct View {
    pub from: usize,
    pub window: Window,
    pub pan: [i64; 2],
}

/// The receivers one frame shows: ids in the order they are rendered and, for a grid window,
/// its shape (`rows x cols`, row-major), so the frame can be drawn as an image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Shown {
    pub ids: Vec<usize>,
    pub shape: Option<(usize, usize)>,
}

/// A scene's announced schedule (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Announced {
    /// Frames rendered: `0..frames`.
    pub frames: usize,
    /// Per sphere (in the scene's order), its keyframes in increasing frame order; empty for a
    /// sphere that stays where it is.
    pub tracks: Vec<Vec<Keyframe>>,
    /// Viewports in increasing `from` order, the first from frame 0; empty = every receiver
    /// at every frame.
    pub views: Vec<View>,
}

/// Why a schedule cannot be rendered: the field it is about and the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refusal {
    pub field: String,
    pub why: String,
}

fn refuse<T>(field: impl Into<String>, why: impl Into<String>) -> Result<T, Refusal> {
    Err(Refusal { field: field.into(), why: why.into() })
}

/// Distances below this fraction of the radius make an arc's turn angle meaningless (the two
/// ends are the same direction): it is walked as a line, which is then a point.
const SAME_DIRECTION: f64 = 1e-12;

/// Position on the path from `a` to `b` at fraction `s` in [0, 1].
fn along(path: Path, a: DVec3, b: DVec3, s: f64) -> DVec3 {
    match path {
        Path::Line => a + (b - a) * s,
        Path::Arc { pivot } => {
            let (u, w) = (a - pivot, b - pivot);
            let (ru, rw) = (u.length(), w.length());
            let theta = u.cross(w).length().atan2(u.dot(w));
            if theta <= SAME_DIRECTION {
                return a + (b - a) * s;
            }
            // Slerp of the unit directions, radius interpolated (equal within tolerance).
            let d = (u / ru * ((1.0 - s) * theta).sin() + w / rw * (s * theta).sin()) / theta.sin();
            pivot + d * (ru + (rw - ru) * s)
        }
    }
}

impl Announced {
    /// The schedule of a scene that does not move and shows every receiver.
    pub fn still(frames: usize) -> Self {
        Announced { frames, tracks: Vec::new(), views: Vec::new() }
    }

    /// Whether any sphere moves.
    pub fn moves(&self) -> bool {
        self.tracks.iter().any(|t| !t.is_empty())
    }

    /// The spheres at frame `t` (frames past the last keyframe keep its values).
    pub fn spheres_at(&self, initial: &[Sphere], t: usize) -> Vec<Sphere> {
        initial
            .iter()
            .enumerate()
            .map(|(k, s0)| {
                let Some(track) = self.tracks.get(k).filter(|t| !t.is_empty()) else { return *s0 };
                let mut prev = (0usize, s0.center, s0.radius);
                for key in track {
                    if t == key.frame {
                        return Sphere { center: key.center, radius: key.radius };
                    }
                    if t < key.frame {
                        let s = (t - prev.0) as f64 / (key.frame - prev.0) as f64;
                        let center = along(key.path, prev.1, key.center, s);
                        return Sphere { center, radius: prev.2 + (key.radius - prev.2) * s };
                    }
                    prev = (key.frame, key.center, key.radius);
                }
                Sphere { center: prev.1, radius: prev.2 }
            })
            .collect()
    }

    /// The view in force at frame `t` and how far it has panned.
    fn view_at(&self, t: usize) -> Option<(View, i64)> {
        let v = *self.views.iter().rev().find(|v| v.from <= t)?;
        Some((v, (t - v.from) as i64))
    }

    /// The receivers frame `t` shows (every receiver without views).
    pub fn shown(&self, receivers: &Receivers, t: usize) -> Shown {
        let grid_shape = receivers.grid().map(|g| (g.rows, g.cols));
        match (self.view_at(t), receivers.grid()) {
            (None, _) => Shown { ids: (0..receivers.len()).collect(), shape: grid_shape },
            (Some((v, steps)), grid) => match (v.window, grid) {
                (Window::Cells { rows, cols }, Some(g)) => {
                    let r0 = (rows[0] as i64 + v.pan[0] * steps) as usize;
                    let c0 = (cols[0] as i64 + v.pan[1] * steps) as usize;
                    let (nr, nc) = (rows[1] - rows[0], cols[1] - cols[0]);
                    let ids = (r0..r0 + nr).flat_map(|r| (c0..c0 + nc).map(move |c| r * g.cols + c)).collect();
                    Shown { ids, shape: Some((nr, nc)) }
                }
                (Window::Receivers(range), _) => Shown { ids: (range[0]..range[1]).collect(), shape: None },
                // `check` refuses a cell window on point receivers.
                (Window::Cells { .. }, None) => Shown { ids: Vec::new(), shape: None },
            },
        }
    }

    /// Why this schedule cannot be rendered over `scene`, if it cannot (module docs). The
    /// geometry of every frame at which something moves is checked.
    pub fn check(&self, scene: &Scene) -> Result<(), Refusal> {
        if !(1..=MAX_FRAMES).contains(&self.frames) {
            return refuse("schedule.frames", format!("{} frames, expected 1..={MAX_FRAMES}", self.frames));
        }
        if self.tracks.len() > scene.spheres.len() {
            return refuse("spheres", format!("{} tracks for {} spheres", self.tracks.len(), scene.spheres.len()));
        }
        let finite = |v: DVec3| v.is_finite() && v.abs().max_element() <= MAX_MAGNITUDE;
        for (k, track) in self.tracks.iter().enumerate() {
            let s0 = scene.spheres[k];
            let mut prev = (0usize, s0.center, s0.radius);
            for (n, key) in track.iter().enumerate() {
                let field = format!("spheres[{k}].keyframes[{n}]");
                if key.frame <= prev.0 {
                    return refuse(
                        format!("{field}.frame"),
                        format!(
                            "frame {} does not come after {} (keyframes are in increasing frame order, after frame 0, which is the sphere as written)",
                            key.frame, prev.0
                        ),
                    );
                }
                if key.frame >= self.frames {
                    return refuse(
                        format!("{field}.frame"),
                        format!("frame {} is past the schedule's last frame ({})", key.frame, self.frames - 1),
                    );
                }
                if !finite(key.center) {
                    return refuse(
                        format!("{field}.center"),
                        format!("{:?} must be finite (|x| <= 2^500)", key.center),
                    );
                }
                if !(key.radius.is_finite() && key.radius > 0.0 && key.radius <= MAX_MAGNITUDE) {
                    return refuse(format!("{field}.radius"), format!("{} must be positive and finite", key.radius));
                }
                if let Path::Arc { pivot } = key.path {
                    if !finite(pivot) {
                        return refuse(format!("{field}.pivot"), format!("{pivot:?} must be finite"));
                    }
                    let (u, w) = (prev.1 - pivot, key.center - pivot);
                    let (ru, rw) = (u.length(), w.length());
                    if !(ru > 0.0 && rw > 0.0) || (ru - rw).abs() > ARC_RADIUS_TOLERANCE * ru.max(rw) {
                        return refuse(
                            format!("{field}.pivot"),
                            format!(
                                "an arc's ends must be equally far from its pivot (and not at it): {ru} from the previous position, {rw} from this one"
                            ),
                        );
                    }
                    if u.cross(w).length() <= SAME_DIRECTION * ru * rw && u.dot(w) < 0.0 {
                        return refuse(
                            format!("{field}.pivot"),
                            "a half turn about the pivot has no one plane: add a keyframe on the way",
                        );
                    }
                }
                prev = (key.frame, key.center, key.radius);
            }
        }
        self.check_views(&scene.receivers)?;
        self.check_geometry(scene)
    }

    fn check_views(&self, receivers: &Receivers) -> Result<(), Refusal> {
        // Order first: each view's span ends where the next begins.
        for (n, v) in self.views.iter().enumerate() {
            let field = format!("schedule.views[{n}].frame");
            if n == 0 && v.from != 0 {
                return refuse(field, format!("the first view starts at frame 0, not {}", v.from));
            }
            if n > 0 && v.from <= self.views[n - 1].from {
                return refuse(field, "views are in increasing frame order");
            }
            if v.from >= self.frames {
                return refuse(
                    field,
                    format!("frame {} is past the schedule's last frame ({})", v.from, self.frames - 1),
                );
            }
        }
        for (n, v) in self.views.iter().enumerate() {
            let field = format!("schedule.views[{n}]");
            // The last frame this view is in force.
            let until = self.views.get(n + 1).map_or(self.frames - 1, |w| w.from - 1);
            let steps = (until - v.from) as i64;
            match (v.window, receivers.grid()) {
                (Window::Cells { rows, cols }, Some(g)) => {
                    for (axis, [lo, hi], size, pan) in
                        [("rows", rows, g.rows, v.pan[0]), ("cols", cols, g.cols, v.pan[1])]
                    {
                        if lo >= hi {
                            return refuse(
                                format!("{field}.{axis}"),
                                format!("[{lo}, {hi}] is empty (write [first, end))"),
                            );
                        }
                        // Linear in the frame: in range at both ends means in range throughout.
                        let end = pan.checked_mul(steps).and_then(|d| (lo as i64).checked_add(d));
                        let ok = |start: Option<i64>| {
                            start.is_some_and(|s| {
                                s >= 0 && s.checked_add((hi - lo) as i64).is_some_and(|e| e <= size as i64)
                            })
                        };
                        if !ok(Some(lo as i64)) || !ok(end) {
                            return refuse(
                                format!("{field}.{axis}"),
                                format!(
                                    "[{lo}, {hi}) panned by {pan} per frame over frames {}..={until} leaves the grid's {size} {axis}",
                                    v.from
                                ),
                            );
                        }
                    }
                }
                (Window::Receivers([lo, hi]), None) => {
                    if v.pan != [0, 0] {
                        return refuse(format!("{field}.pan"), "a point list's view does not pan");
                    }
                    if !(lo < hi && hi <= receivers.len()) {
                        return refuse(
                            format!("{field}.receivers"),
                            format!("[{lo}, {hi}) is not a non-empty range of the {} receivers", receivers.len()),
                        );
                    }
                }
                (Window::Cells { .. }, None) => {
                    return refuse(
                        field,
                        "rows/cols windows are for grids; a point list's view is receivers = [first, end)",
                    );
                }
                (Window::Receivers(_), Some(_)) => {
                    return refuse(field, "a grid's view is rows = [first, end) and cols = [first, end)");
                }
            }
        }
        Ok(())
    }

    /// Every frame's geometry is a scene the stack can hold: finite spheres, none through a
    /// grid's floor, no point receiver inside one.
    fn check_geometry(&self, scene: &Scene) -> Result<(), Refusal> {
        if !self.moves() {
            return Ok(());
        }
        let last_key = self.tracks.iter().flat_map(|t| t.last()).map(|k| k.frame).max().unwrap_or(0);
        let floor = scene.receivers.grid().map(|g| g.z);
        for t in 1..=last_key {
            let spheres = self.spheres_at(&scene.spheres, t);
            for (k, s) in spheres.iter().enumerate() {
                if !(finite_sphere(s)) {
                    return refuse(format!("spheres[{k}]"), format!("at frame {t} it is not finite: {s:?}"));
                }
                if let Some(z) = floor
                    && s.center.z - z < s.radius
                {
                    return refuse(
                        format!("spheres[{k}].keyframes"),
                        format!(
                            "at frame {t} the sphere reaches below the floor (centre z {} - floor {z} < radius {}): receivers would lie inside it",
                            s.center.z, s.radius
                        ),
                    );
                }
            }
            if let Receivers::Points(p) = &scene.receivers {
                let bvh =
                    SphereBvh::build(&spheres).map_err(|e| Refusal { field: "spheres".into(), why: e.to_string() })?;
                if let Some(i) = p.positions.iter().position(|&q| bvh.clearance(q, q) < 0.0) {
                    return refuse(
                        format!("receivers.points[{i}]"),
                        format!("{:?} lies inside a sphere at frame {t}", p.positions[i].to_array()),
                    );
                }
            }
        }
        Ok(())
    }
}

fn finite_sphere(s: &Sphere) -> bool {
    s.center.is_finite()
        && s.center.abs().max_element() <= MAX_MAGNITUDE
        && s.radius.is_finite()
        && s.radius > 0.0
        && s.radius <= MAX_MAGNITUDE
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene::generate(100)
    }

    fn key(frame: usize, c: [f64; 3], path: Path) -> Keyframe {
        Keyframe { frame, center: DVec3::from_array(c), radius: 0.25, path }
    }

    #[test]
    fn keyframes_hold_exactly_and_paths_join_them() {
        let s = scene();
        let c0 = s.spheres[0].center;
        let pivot = c0 + DVec3::new(0.0, 0.5, 0.0);
        // A quarter turn about the pivot over 4 frames, then a line over 2.
        let quarter = pivot + DVec3::new(0.5, 0.0, 0.0);
        let a = Announced {
            frames: 10,
            tracks: vec![vec![
                Keyframe { frame: 4, center: quarter, radius: s.spheres[0].radius, path: Path::Arc { pivot } },
                Keyframe { frame: 6, center: quarter + DVec3::new(0.0, 0.2, 0.0), radius: 0.5, path: Path::Line },
            ]],
            views: vec![],
        };
        assert_eq!(a.spheres_at(&s.spheres, 0), s.spheres, "frame 0 is the scene as written");
        assert_eq!(a.spheres_at(&s.spheres, 4)[0].center, quarter, "exact at a keyframe");
        for t in 1..4 {
            let p = a.spheres_at(&s.spheres, t)[0].center;
            assert!(((p - pivot).length() - 0.5).abs() < 1e-15, "frame {t} on the circle");
            // Constant angular speed: 22.5 degrees a frame.
            let angle = (p - pivot).angle_between(c0 - pivot);
            assert!((angle - t as f64 * std::f64::consts::FRAC_PI_8).abs() < 1e-12, "frame {t}: {angle}");
        }
        let mid = a.spheres_at(&s.spheres, 5)[0];
        assert_eq!((mid.center, mid.radius), (quarter + DVec3::new(0.0, 0.1, 0.0), (s.spheres[0].radius + 0.5) / 2.0));
        for t in 6..10 {
            assert_eq!(a.spheres_at(&s.spheres, t)[0].radius, 0.5, "frame {t} holds the last keyframe");
        }
        assert_eq!(a.spheres_at(&s.spheres, 7)[1..], s.spheres[1..], "spheres without a track stay");
        assert!(a.check(&s).is_ok(), "{:?}", a.check(&s));
    }

    #[test]
    fn schedules_that_cannot_be_rendered_name_the_field() {
        let s = scene();
        let c0 = s.spheres[0].center.to_array();
        let moved = [c0[0] + 0.1, c0[1], c0[2]];
        let with = |track: Vec<Keyframe>| Announced { frames: 8, tracks: vec![track], views: vec![] }.check(&s);
        let field = |r: Result<(), Refusal>| r.unwrap_err().field;
        assert_eq!(field(with(vec![key(0, moved, Path::Line)])), "spheres[0].keyframes[0].frame");
        assert_eq!(field(with(vec![key(8, moved, Path::Line)])), "spheres[0].keyframes[0].frame");
        assert_eq!(
            field(with(vec![key(3, moved, Path::Line), key(3, moved, Path::Line)])),
            "spheres[0].keyframes[1].frame"
        );
        assert_eq!(field(with(vec![key(2, [f64::NAN, 0.0, 1.0], Path::Line)])), "spheres[0].keyframes[0].center");
        let off_circle = Path::Arc { pivot: DVec3::from_array([c0[0] + 1.0, c0[1], c0[2]]) };
        let r = with(vec![key(2, [c0[0] + 1.0, c0[1] + 0.5, c0[2]], off_circle)]).unwrap_err();
        assert!(r.field.ends_with(".pivot") && r.why.contains("equally far"), "{r:?}");
        let half_turn = Path::Arc { pivot: DVec3::from_array([c0[0] + 0.5, c0[1], c0[2]]) };
        assert!(with(vec![key(2, [c0[0] + 1.0, c0[1], c0[2]], half_turn)]).unwrap_err().why.contains("half turn"));
        // Through the floor at an intermediate frame only: z goes 0.1 below the radius at
        // frame 2 on the way down to a keyframe that is itself refused... the frame is named.
        let low = [c0[0], c0[1], 0.05];
        let r = with(vec![key(4, low, Path::Line)]).unwrap_err();
        assert!(r.why.contains("below the floor") && r.why.contains("at frame"), "{r:?}");
        // Views: out of the grid when panned, wrong kind for the layout, not from frame 0.
        let view = |from, rows, cols, pan| View { from, window: Window::Cells { rows, cols }, pan };
        let views = |v: Vec<View>| Announced { frames: 8, tracks: vec![], views: v }.check(&s);
        assert!(views(vec![view(0, [0, 8], [0, 16], [0, 4])]).is_ok(), "16 + 7 * 4 = 44 <= 64 columns");
        let r = views(vec![view(0, [0, 8], [0, 16], [0, 8])]).unwrap_err();
        assert!(r.field == "schedule.views[0].cols" && r.why.contains("leaves the grid"), "{r:?}");
        assert!(views(vec![view(0, [0, 8], [0, 16], [-1, 0])]).is_err(), "rows pan below 0");
        assert_eq!(views(vec![view(1, [0, 8], [0, 16], [0, 0])]).unwrap_err().field, "schedule.views[0].frame");
        assert!(views(vec![view(0, [4, 4], [0, 16], [0, 0])]).unwrap_err().why.contains("empty"));
        let pts = View { from: 0, window: Window::Receivers([0, 3]), pan: [0, 0] };
        assert!(views(vec![pts]).unwrap_err().why.contains("rows = [first, end)"));
    }

    #[test]
    fn a_panning_window_shows_its_cells_row_major() {
        let s = scene();
        let a = Announced {
            frames: 5,
            tracks: vec![],
            views: vec![
                View { from: 0, window: Window::Cells { rows: [2, 4], cols: [10, 13] }, pan: [0, 2] },
                View { from: 3, window: Window::Cells { rows: [0, 1], cols: [0, 2] }, pan: [1, 0] },
            ],
        };
        assert!(a.check(&s).is_ok());
        let cols = 64;
        let at = |r: usize, c: usize| r * cols + c;
        assert_eq!(
            a.shown(&s.receivers, 0),
            Shown { ids: vec![at(2, 10), at(2, 11), at(2, 12), at(3, 10), at(3, 11), at(3, 12)], shape: Some((2, 3)) }
        );
        assert_eq!(a.shown(&s.receivers, 2).ids[0], at(2, 14));
        assert_eq!(a.shown(&s.receivers, 4), Shown { ids: vec![at(1, 0), at(1, 1)], shape: Some((1, 2)) });
        assert_eq!(Announced::still(3).shown(&s.receivers, 2).ids.len(), 2048);
    }
}
