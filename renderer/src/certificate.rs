//! Certificates (§19.9 C3): stored exact facts that stay valid while their clearance covers
//! the motion since they were made.
//!
//! A fact records the term's visibility, its signed clearance and, per sphere, a *certified
//! margin*, and where the motion ledger stood. At a later frame it is valid iff its margin
//! exceeds the motion bound, **rounded up**, plus the endpoint displacement `eta`. C3
//! (`|d' - d| <= rho + eta`) then guarantees the stored visibility is still the true one. Three
//! rules bound `rho`:
//! - [`Rule::GlobalLedger`]: the paper's path ledger `B_t = Σ_frames max_s (|Δc_s| + |Δr_s|)`;
//! - [`Rule::PerSphere`]: a dependency ledger per sphere. A visible fact needs every sphere to
//!   stay clear (each sphere's own clearance covers that sphere's path length); a blocked fact
//!   needs one witness sphere that still blocks (its depth covers its own path length);
//! - [`Rule::Snapshot`]: C3 bounds the change by the *distance* between the record's geometry
//!   and the current one, not by the path travelled, so each fact is checked against the
//!   geometry snapshot of its frame: motion that returns restores the certificate.
//!
//! Any number of spheres: a fact names at most [`TRACKED`] of them (the smallest signed
//! margins: the closest clear spheres, the deepest witnesses) and keeps one *rest margin*, the
//! smallest margin of the others, which the per-sphere rule checks against the global ledger
//! (it bounds every sphere's own path) and the snapshot rule against the largest snapshot
//! distance of any sphere. A blocked fact needs one witness, so it drops the others. Per-fact
//! memory is fixed; a scene of at most `TRACKED` spheres is certified as if every sphere had a
//! slot (slot `s` is sphere `s`). `tests/adversarial.rs` runs 5-16 spheres per segment with one
//! sphere at a time pushed past its clearance, tracked or not.
//!
//! Identical geometry and endpoints (the fact was made at the current ledger entry, `eta == 0`)
//! allow direct reuse even with zero margin: then the stored bit *is* the current answer.
//! "Unmoved" is entry identity (the path rules) or snapshot equality (the snapshot rule), never
//! equality of two ledger values.
//!
//! # Soundness at every finite input (no caller-chosen scale)
//!
//! The computed clearance `d̂_s` of sphere `s` differs from the exact clearance `d_s` of the
//! f64 inputs by at most [`datagen::oracle::clearance_error_bound`]
//! `E_s = 2^-46 (X_s + r_s) + 2^-500`, with `X_s` the largest coordinate magnitude of
//! `p`, `l` and `c_s` (the derivation is in that function's documentation). So a fact keeps,
//! per sphere, the certified margin `m_s = sign(d̂_s) (|d̂_s|↓ - max(E_s, guard))↓`, or 0 where
//! the error bound covers the clearance (0 certifies nothing: both `> 0` and `< 0` fail). Every
//! exact `d_s` lies on the same side of 0 as `m_s` and at least `|m_s|` from it, so a visible
//! fact needs every `m_s > 0` and the fact's margin is `min_s m_s`; a blocked fact needs one
//! witness `m_s < 0` and its margin is the largest such `|m_s|`.
//!
//! The motion bound is rigorous too: [`motion_bound`] and [`displacement_bound`] return an
//! upper bound of the exact `|Δc| + |Δr|` and `|Δp|` of the f64 values (norm rounding, the
//! subtraction's rounding and underflow all covered); ledger sums are rounded up.
//!
//! `guard` (default 0, [`Ledger::with_guard`]) can only enlarge the per-sphere error bound;
//! the studies set PROTOCOL §4's policy margin `1e-9 * 8`. Geometry outside the domain where
//! the bound is proven (non-finite, a negative radius, a magnitude above [`MAX_MAGNITUDE`]) is
//! a typed [`GeometryError`] at [`Ledger::new`]/[`Ledger::advance`]; a segment endpoint outside
//! it records a fact that never certifies (NaN margins), and so does a NaN clearance; `eta`
//! must be finite and `>= 0` or no fact is valid.
//!
//! `renderer/tests/certificates.rs` checks all of this against exact rational arithmetic on adversarial
//! geometry (sizes 1e-6..1e6, offsets up to 1e8 sizes, motion using up to 1 - 1e-12 of the
//! margin): zero false accepts.

use datagen::oracle::{MAX_MAGNITUDE, Segment, Sphere, clearance_error_bound, max_abs};
use glam::DVec3;

/// Which bound on geometry motion a fact is checked against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    GlobalLedger,
    PerSphere,
    Snapshot,
}

impl Rule {
    pub const ALL: [Rule; 3] = [Rule::GlobalLedger, Rule::PerSphere, Rule::Snapshot];

    /// The serde name (records, summaries, figure legends).
    pub const fn name(self) -> &'static str {
        match self {
            Rule::GlobalLedger => "global_ledger",
            Rule::PerSphere => "per_sphere",
            Rule::Snapshot => "snapshot",
        }
    }
}

/// Geometry a ledger refuses: outside the domain where the certificate's error bound is proven.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A sphere's centre or radius is NaN or infinite.
    #[error("sphere {sphere}: {field} is not finite ({value})")]
    NonFinite { sphere: usize, field: &'static str, value: f64 },
    /// A coordinate or radius magnitude above [`MAX_MAGNITUDE`] (2^500): products would overflow.
    #[error(
        "sphere {sphere}: {field} = {value:e} exceeds the largest magnitude a certificate covers ({MAX_MAGNITUDE:e})"
    )]
    TooLarge { sphere: usize, field: &'static str, value: f64 },
    /// A negative radius.
    #[error("sphere {sphere}: radius {value} is negative")]
    NegativeRadius { sphere: usize, value: f64 },
    /// More spheres than a ledger can name (fact slots hold `u32` sphere indices).
    #[error("{found} spheres; a ledger tracks at most {MAX_LEDGER_SPHERES}")]
    TooManySpheres { found: usize },
    /// A frame with a different sphere count: births and removals need invalidation, not a ledger.
    #[error("{found} spheres after {expected}: births and removals need invalidation, not a ledger")]
    SphereCount { expected: usize, found: usize },
    /// The ledger would overflow (its sum or its entry counter).
    #[error("the motion ledger overflowed after {entries} entries")]
    Overflow { entries: usize },
}

/// The motion record of a scene: one entry per distinct geometry it has seen (a frame whose
/// geometry is identical to the previous one adds nothing), with the global path ledger at
/// each entry and the per-sphere path ledgers at the current one (both rounded up as they are
/// accumulated; a fact's expiry is fixed when it is recorded, so older per-sphere ledgers are
/// never read), and the geometry snapshot at each entry (or only the current one:
/// [`Snapshots`]).
///
/// An advance costs O(spheres): the snapshot rule's bounds from every entry to the current
/// geometry (O(entries x spheres)) are computed on that rule's first check after the advance
/// (the private `SnapshotBounds`), so a ledger read only by the global or per-sphere rule never builds
/// them. Checking a fact then costs a few comparisons, not a geometry walk.
#[derive(Clone, Debug)]
pub struct Ledger {
    spheres: usize,
    /// `B` at each entry.
    global: Vec<f64>,
    /// Geometry at each kept entry, from entry `first_snapshot` on (kept entries x spheres):
    /// every entry under [`Snapshots::Every`], only the current one under
    /// [`Snapshots::CurrentOnly`].
    snapshots: Vec<Sphere>,
    first_snapshot: usize,
    history: Snapshots,
    /// The snapshot rule's bounds to the current geometry, once asked for since the last advance.
    since_snapshot: std::sync::OnceLock<SnapshotBounds>,
    /// Per current sphere: the largest coordinate magnitude of its centre (for the error bound).
    center_extent: Vec<f64>,
    /// The current spheres' [`datagen::oracle::radius_sum`] (the oracle's near-tangency
    /// trigger), so a fact's clearance does not walk every sphere again for it.
    radius_sum: f64,
    /// The current spheres' largest centre extent and radius: the error bound of any of them
    /// is at most the bound of these two (see [`Ledger::uniform_bound`]).
    extent_max: f64,
    radius_max: f64,
    /// The current entry's ledgers, read by every check: `B`, and each sphere's path length.
    global_now: f64,
    path_now: Vec<f64>,
    /// A policy margin that can only enlarge each sphere's error bound (PROTOCOL §4).
    guard: f64,
    /// The current geometry's bounding-sphere hierarchy, for scenes of at least
    /// [`HIERARCHY_SPHERES`] spheres: a fact's nearest margins found without a scan of every
    /// sphere, the same fact bit for bit.
    hierarchy: Option<std::sync::Arc<datagen::oracle::SphereBvh>>,
}

/// Which geometry snapshots a [`Ledger`] keeps. Only [`Rule::Snapshot`] reads a past entry's
/// geometry; the path rules read the ledgers alone. A long many-sphere animation checked by a
/// path rule need not hold every frame's geometry (10,000 spheres x 1,000 frames is 320 MB).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Snapshots {
    /// Every entry's geometry (the default): all three rules work.
    Every,
    /// The current geometry only. The snapshot rule then certifies only facts made at the
    /// current entry (the geometry of an older one is gone, so nothing bounds its change);
    /// the path rules are unaffected, bit for bit.
    CurrentOnly,
}

/// The snapshot rule's view of a ledger: per kept entry k (from `first_snapshot`) and sphere s,
/// `motion_bound(snapshot_k[s], current[s])`; per kept entry, the largest of those (what the
/// rule charges the spheres a fact does not track) and whether its geometry is identical to
/// the current one.
#[derive(Clone, Debug)]
struct SnapshotBounds {
    /// kept entries x spheres.
    per_sphere: Vec<f64>,
    max: Vec<f64>,
    identical: Vec<bool>,
}

/// From this many spheres a ledger records facts through the bounding-sphere hierarchy.
pub use datagen::oracle::HIERARCHY_SPHERES;

/// PROTOCOL §4's policy margin for floor36 studies: `1e-9` of the scene scale 8. It only
/// enlarges the rigorous bound (about `1.7e-13` there), as [`Ledger::with_guard`] allows.
pub const FLOOR36_GUARD: f64 = 1e-9 * 8.0;

/// Spheres a fact tracks by name (inline, no allocation per fact; floor36 has 3). A scene with
/// more spheres is certified too: a fact names the `TRACKED` spheres with the smallest signed
/// margins (the closest clear ones, the deepest witnesses) and keeps one *rest margin* for all
/// the others, checked against a bound that covers every sphere (the global path ledger, or the
/// largest snapshot distance). So per-fact memory does not grow with the scene, and a scene of
/// at most `TRACKED` spheres is certified exactly as when every sphere had a slot.
pub const TRACKED: usize = 4;

/// Most spheres a ledger accepts (sphere indices in a fact are `u32`; the snapshot table holds
/// entries x spheres values).
pub const MAX_LEDGER_SPHERES: usize = 1 << 24;

/// An unused tracking slot.
pub const NO_SPHERE: u32 = u32::MAX;

/// What the per-sphere rule reads of a fact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereExpiries {
    /// The tracked spheres (slot `s` is sphere `s` when the scene has at most [`TRACKED`]),
    /// [`NO_SPHERE`] for unused slots.
    pub spheres: [u32; TRACKED],
    /// Per slot, the sphere's own path-ledger value the fact holds below: for a clear segment
    /// every tracked sphere must stay below its own; for a blocked one any witness sphere
    /// (negative margin) may; `-inf` where a sphere cannot carry the fact, `+inf` for unused
    /// slots of a clear one, NaN for broken geometry.
    pub expiry: [f64; TRACKED],
    /// A clear fact's untracked spheres: the global ledger value they hold below (`B_k + m_rest`,
    /// rounded down; `+inf` when every sphere is tracked). The global ledger bounds each
    /// sphere's own path, so this covers them all. Unused for a blocked fact (`+inf`).
    pub rest: f64,
}

impl SphereExpiries {
    /// Fields not computed or not kept: NaN never certifies anything.
    pub const UNKNOWN: SphereExpiries =
        SphereExpiries { spheres: [NO_SPHERE; TRACKED], expiry: [f64::NAN; TRACKED], rest: f64::NAN };
}

/// What the snapshot rule reads of a fact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereMargins {
    /// As [`SphereExpiries::spheres`].
    pub spheres: [u32; TRACKED],
    /// Per slot, the sphere's certified margin (module docs): its computed clearance moved
    /// toward zero by the rigorous error bound (and the guard); 0 where they cover it, NaN for
    /// broken input, `+inf` for unused slots.
    pub margin: [f64; TRACKED],
    /// A clear fact's smallest certified margin among untracked spheres (`+inf` when every
    /// sphere is tracked); unused for a blocked fact (`+inf`).
    pub rest: f64,
}

impl SphereMargins {
    /// Fields not computed or not kept: NaN never certifies anything.
    pub const UNKNOWN: SphereMargins =
        SphereMargins { spheres: [NO_SPHERE; TRACKED], margin: [f64::NAN; TRACKED], rest: f64::NAN };
}

/// Which of a fact's fields [`Ledger::record_fields`] computes: what the store keeping it reads.
/// A field left out is unknown (NaN), which certifies nothing, so a fact of either kind is
/// sound under every rule; the lighter one is simply useless to the per-sphere and snapshot
/// rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FactFields {
    /// Every field.
    All,
    /// What the global ledger reads: visibility, clearance, ledger entry and expiry, without
    /// the per-sphere slots and their expiries (measured: with it the E10 elimination batch went
    /// from 1.00-1.02x to 0.90-0.92x the guard's at n = 4, issue 15).
    GlobalLedger,
}

/// A stored exact fact about one segment (`Copy`, no allocation).
///
/// The path-ledger rules are stored as *expiries*: C3 keeps the fact true while the motion
/// charged since it was made, plus the endpoint displacement, stays below its certified margin,
/// i.e. while `B_t + eta < B_k + m`. The right side is fixed at record time (rounded down), so
/// a check is one comparison against the current ledger (rounded up): the same C3 condition as
/// `m > (B_t - B_k) + eta`, evaluated without a subtraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fact {
    pub visible: bool,
    /// The computed clearance at record time (evidence; certification reads the margins).
    pub clearance: f64,
    /// The tracked spheres' certified margins (the snapshot rule).
    pub margins: SphereMargins,
    /// The ledger entry (geometry) the fact was made at.
    pub geometry: u32,
    /// Global ledger value the fact holds below: `B_k + m`, rounded down (NaN for broken
    /// geometry, which never certifies). `m` is over every sphere, tracked or not.
    pub expiry: f64,
    /// The tracked spheres' per-sphere ledger expiries (the per-sphere rule).
    pub sphere_expiry: SphereExpiries,
}

/// What a global-ledger store keeps of a fact ([`FactFields::GlobalLedger`] without the
/// clearance): 16 bytes where a [`Fact`] is 136, so a frame's new facts wait for their commit
/// in a seventh of the memory (a million-receiver frame's two new facts a receiver were 300 MB).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LedgerFact {
    pub visible: bool,
    /// The ledger entry the fact was made at.
    pub geometry: u32,
    /// As [`Fact::expiry`].
    pub expiry: f64,
}

impl From<&Fact> for LedgerFact {
    fn from(f: &Fact) -> Self {
        LedgerFact { visible: f.visible, geometry: f.geometry, expiry: f.expiry }
    }
}

/// What memory keeps for one term: the newest fact and the one before it if that was made
/// at a different geometry. Two, not one, because a jump re-queries terms whose pre-jump facts
/// the snapshot rule can revive after a return; a fact at the same geometry is superseded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FactSlot {
    pub newest: Fact,
    pub previous: Option<Fact>,
}

impl FactSlot {
    pub fn new(f: Fact) -> Self {
        FactSlot { newest: f, previous: None }
    }
    /// Record a newer fact for the same term.
    pub fn push(&mut self, f: Fact) {
        if f.geometry != self.newest.geometry {
            self.previous = Some(self.newest);
        }
        self.newest = f;
    }
    /// The stored visibility some fact certifies under `rule`, newest first. Two valid facts
    /// about the same term at the current geometry cannot disagree (both equal the truth).
    pub fn certified(&self, ledger: &Ledger, eta: f64, rule: Rule) -> Option<bool> {
        std::iter::once(&self.newest)
            .chain(self.previous.as_ref())
            .find(|f| ledger.valid(f, eta, rule))
            .map(|f| f.visible)
    }
}

/// `1 + 2^-50`: covers the relative rounding of a computed norm (at most `3.6 u`, `u = 2^-53`)
/// plus the sum and the radius difference.
const NORM_UP: f64 = 1.0 + 1.0 / (1u64 << 50) as f64;
/// `2^-500`: covers underflow in the squares of a norm (absolute error at most `sqrt(3 * 2^-1075)`).
const NORM_FLOOR: f64 = f64::from_bits(523u64 << 52);

/// A rigorous upper bound of the exact Euclidean distance between two f64 points. The computed
/// difference is exact to `u` per component (exact when it underflows), the computed norm to
/// `2.51 u` relative plus `sqrt(3 * 2^-1075)` absolute; `NORM_UP` and `NORM_FLOOR` cover both.
pub fn displacement_bound(a: DVec3, b: DVec3) -> f64 {
    if a == b {
        return 0.0;
    }
    ((a - b).length() * NORM_UP).next_up() + NORM_FLOOR
}

/// A rigorous upper bound of the exact `|Δc| + |Δr|` of one sphere (0 when nothing changed).
pub fn motion_bound(a: &Sphere, b: &Sphere) -> f64 {
    if a == b {
        return 0.0;
    }
    let dc = if a.center == b.center { 0.0 } else { (a.center - b.center).length() + NORM_FLOOR };
    ((dc + (a.radius - b.radius).abs()) * NORM_UP).next_up().next_up()
}

/// A certified margin: `d` moved toward zero by `bound`, rounded toward zero; 0 when the bound
/// covers it, NaN for NaN.
///
/// Written without branches on the data (a fact's spheres are clear or blocked at random, so a
/// branch per sign was mispredicted about once a query): `x↓` of a positive finite `x` is the
/// f64 one below it, `bits - 1`. Where `|d| = 0` or `x <= 0` the margin is 0 whatever those bit
/// patterns give, so they need no care. `bound` must be `>= 0` (an error bound). The same bits
/// as the plain form (`(|d|.next_down() - bound).next_down()`, `tests::certified_margins_are_the_plain_forms_bits`).
#[inline(always)]
fn certified_margin(d: f64, bound: f64) -> f64 {
    let below = |x: f64| f64::from_bits(x.to_bits().wrapping_sub(1));
    let a = f64::from_bits(d.abs().to_bits().saturating_sub(1)); // |d|↓, with 0↓ read as 0
    let x = a - bound;
    let m = below(x);
    let certified = if x > 0.0 && m > 0.0 { m.copysign(d) } else { 0.0 };
    if d.is_nan() { f64::NAN } else { certified }
}

/// A scan's running global-rule quantities over every sphere: the oracle's minimum (NaN
/// propagating, one distance per sphere, not two), the smallest certified margin, the deepest
/// certified witness (the global rule's margin) and whether any margin is NaN (broken input).
struct GlobalScan {
    min: f64,
    smallest: f64,
    deepest: f64,
    nan: bool,
}

impl GlobalScan {
    fn new() -> Self {
        GlobalScan { min: f64::INFINITY, smallest: f64::INFINITY, deepest: 0.0, nan: false }
    }
    /// Take one sphere's `(d, m)`; returns `m`.
    #[inline(always)]
    fn sphere(&mut self, (d, m): (f64, f64)) -> f64 {
        self.min = if d < self.min || d.is_nan() { d } else { self.min };
        self.nan |= m.is_nan();
        self.smallest = self.smallest.min(m);
        // (A select, not a branch: the sign is the data's.)
        self.deepest = self.deepest.max(if m < 0.0 { -m } else { 0.0 });
        m
    }
}

/// Check geometry against the domain where the certificate's error bound is proven.
pub fn check_geometry(spheres: &[Sphere]) -> Result<(), GeometryError> {
    if spheres.len() > MAX_LEDGER_SPHERES {
        return Err(GeometryError::TooManySpheres { found: spheres.len() });
    }
    for (sphere, s) in spheres.iter().enumerate() {
        for (field, value) in
            [("centre.x", s.center.x), ("centre.y", s.center.y), ("centre.z", s.center.z), ("radius", s.radius)]
        {
            if !value.is_finite() {
                return Err(GeometryError::NonFinite { sphere, field, value });
            }
            if value.abs() > MAX_MAGNITUDE {
                return Err(GeometryError::TooLarge { sphere, field, value });
            }
        }
        if s.radius < 0.0 {
            return Err(GeometryError::NegativeRadius { sphere, value: s.radius });
        }
    }
    Ok(())
}

impl Ledger {
    /// A ledger at the initial geometry. Its only margin is the rigorous error bound of each
    /// clearance (module docs); [`Ledger::with_guard`] adds a policy margin.
    pub fn new(spheres: &[Sphere]) -> Result<Self, GeometryError> {
        check_geometry(spheres)?;
        let n = spheres.len();
        let mut ledger = Ledger {
            spheres: n,
            global: vec![0.0],
            snapshots: spheres.to_vec(),
            first_snapshot: 0,
            history: Snapshots::Every,
            since_snapshot: std::sync::OnceLock::new(),
            center_extent: Vec::new(),
            radius_sum: 0.0,
            extent_max: 0.0,
            radius_max: 0.0,
            global_now: 0.0,
            path_now: vec![0.0; n],
            guard: 0.0,
            hierarchy: None,
        };
        ledger.refresh();
        Ok(ledger)
    }

    /// Enlarge every clearance's error bound to at least `guard` (a policy margin, e.g.
    /// PROTOCOL §4's `1e-9 * scene scale`). It cannot shrink the rigorous bound. A negative or
    /// non-finite guard is ignored (treated as 0), so no value weakens soundness.
    pub fn with_guard(mut self, guard: f64) -> Self {
        self.guard = if guard.is_finite() && guard > 0.0 { guard } else { 0.0 };
        self
    }

    /// Keep `history`'s snapshots from now on ([`Snapshots::CurrentOnly`] drops the older
    /// ones at once). A ledger is checked under one rule for its life: choose before the first
    /// advance, or the snapshot rule loses the entries dropped here.
    pub fn keeping(mut self, history: Snapshots) -> Self {
        self.history = history;
        if history == Snapshots::CurrentOnly {
            self.drop_history();
        }
        self
    }

    /// Under [`Snapshots::CurrentOnly`], forget every geometry but the current one.
    fn drop_history(&mut self) {
        let now = self.entries() - 1;
        if self.first_snapshot < now {
            self.snapshots.drain(..(now - self.first_snapshot) * self.spheres);
            self.first_snapshot = now;
            self.since_snapshot = std::sync::OnceLock::new();
        }
    }

    fn refresh(&mut self) {
        let now = self.entries() - 1;
        self.global_now = self.global[now];
        self.since_snapshot = std::sync::OnceLock::new();
        self.center_extent = self.current().iter().map(|s| max_abs(s.center)).collect();
        self.radius_sum = datagen::oracle::radius_sum(self.current());
        self.extent_max = self.center_extent.iter().fold(0.0f64, |a, &e| a.max(e));
        self.radius_max = self.current().iter().fold(0.0f64, |a, s| a.max(s.radius.abs()));
        // Checked geometry always indexes; were it refused, the scan would serve instead.
        self.hierarchy = (self.spheres >= HIERARCHY_SPHERES)
            .then(|| datagen::oracle::SphereBvh::build(self.current()).ok().map(std::sync::Arc::new))
            .flatten();
    }

    /// Advance to the next frame's announced geometry (same sphere identities). Returns
    /// whether anything moved; identical geometry leaves the ledger as it was. Geometry outside
    /// the certified domain, a changed sphere count or an overflowing ledger is an error and
    /// leaves the ledger unchanged.
    pub fn advance(&mut self, spheres: &[Sphere]) -> Result<bool, GeometryError> {
        if spheres.len() != self.spheres {
            return Err(GeometryError::SphereCount { expected: self.spheres, found: spheres.len() });
        }
        check_geometry(spheres)?;
        if spheres == self.current() {
            return Ok(false);
        }
        let (last, entries) = (self.entries() - 1, self.entries());
        let overflow = GeometryError::Overflow { entries };
        if entries >= u32::MAX as usize {
            return Err(overflow);
        }
        let mut step = 0.0f64;
        let mut paths = Vec::with_capacity(self.spheres);
        for (path, (a, b)) in self.path_now.iter().zip(self.current().iter().zip(spheres)) {
            let d = motion_bound(a, b);
            paths.push((path + d).next_up());
            step = step.max(d);
        }
        let global = (self.global[last] + step).next_up();
        if !global.is_finite() || paths.iter().any(|p| !p.is_finite()) {
            return Err(overflow);
        }
        self.path_now = paths;
        self.global.push(global);
        self.snapshots.extend_from_slice(spheres);
        if self.history == Snapshots::CurrentOnly {
            self.drop_history();
        }
        self.refresh();
        Ok(true)
    }

    /// The snapshot rule's bounds from every entry to the current geometry (built on first use
    /// after an advance; the same values on any thread, so which thread builds them does not
    /// matter).
    fn snapshot_bounds(&self) -> &SnapshotBounds {
        self.since_snapshot.get_or_init(|| {
            let (n, now) = (self.spheres, self.current());
            let mut bounds = SnapshotBounds {
                per_sphere: Vec::with_capacity(self.entries() * n),
                max: Vec::with_capacity(self.entries()),
                identical: Vec::with_capacity(self.entries()),
            };
            for e in self.first_snapshot..self.entries() {
                let snapshot = self.snapshot(e);
                let start = bounds.per_sphere.len();
                bounds.per_sphere.extend(snapshot.iter().zip(now).map(|(a, b)| motion_bound(a, b)));
                bounds.max.push(bounds.per_sphere[start..].iter().fold(0.0f64, |a, &b| a.max(b)));
                bounds.identical.push(snapshot == now);
            }
            bounds
        })
    }

    fn entries(&self) -> usize {
        self.global.len()
    }
    /// The geometry at kept entry `e` (`e >= first_snapshot`).
    fn snapshot(&self, e: usize) -> &[Sphere] {
        let k = e - self.first_snapshot;
        &self.snapshots[k * self.spheres..(k + 1) * self.spheres]
    }

    pub fn global(&self) -> f64 {
        self.global_now
    }
    /// The global ledger at entry `geometry` (a fact's stamp `B_k`).
    pub fn global_at(&self, geometry: u32) -> f64 {
        self.global[geometry as usize]
    }

    pub fn current(&self) -> &[Sphere] {
        self.snapshot(self.entries() - 1)
    }
    /// The current ledger entry: facts made at it are facts about the current geometry.
    pub fn geometry(&self) -> u32 {
        (self.entries() - 1) as u32
    }

    /// Trace the segment at the current geometry and record the fact (every field).
    pub fn record(&self, p: DVec3, l: DVec3) -> Fact {
        self.record_fields(p, l, FactFields::All)
    }

    /// [`Ledger::record`] computing only `fields`; the fields it shares with the full fact are
    /// the full fact's, bit for bit, and the others are unknown (NaN).
    pub fn record_fields(&self, p: DVec3, l: DVec3, fields: FactFields) -> Fact {
        let endpoints = max_abs(p).max(max_abs(l));
        match &self.hierarchy {
            Some(h) if endpoints <= MAX_MAGNITUDE => {
                let f = self.record_near(p, l, endpoints, h).unwrap_or_else(|| self.record_scan(p, l, fields));
                match fields {
                    FactFields::All => f,
                    FactFields::GlobalLedger => {
                        Fact { margins: SphereMargins::UNKNOWN, sphere_expiry: SphereExpiries::UNKNOWN, ..f }
                    }
                }
            }
            _ => self.record_scan(p, l, fields),
        }
    }

    /// [`Ledger::record`] through the hierarchy: only the spheres whose margin could be among
    /// the `TRACKED + 1` smallest (the tracked slots and the rest margin) or whose distance
    /// could be the minimum are visited. Every margin is at least `d - bound` with `bound` at
    /// most `b_max` (the error bound at the largest extent and radius, or the guard), so a
    /// sphere skipped while `d` exceeds the fifth-smallest margin plus `2 b_max` cannot be
    /// among them; ties are broken by index as the scan's stable insertion does. `None` (the
    /// scan then serves) when a visited value is NaN.
    fn record_near(&self, p: DVec3, l: DVec3, endpoints: f64, h: &datagen::oracle::SphereBvh) -> Option<Fact> {
        let seg = Segment::new(p, l);
        let (extent, r_max) = h.extent();
        let b_max = clearance_error_bound(endpoints.max(extent), r_max).max(self.guard);
        let uniform = self.uniform_bound(endpoints);
        let mut min = f64::INFINITY;
        // The TRACKED + 1 smallest (margin, index), sorted by (total order, index).
        let mut best = [(f64::INFINITY, u32::MAX); TRACKED + 1];
        let mut kept = 0usize;
        let mut nan = false;
        let current = self.current();
        h.for_each_within(&seg, endpoints, f64::INFINITY, |id, d| {
            nan |= d.is_nan();
            min = min.min(d);
            let bound = match uniform {
                Some(b) => b,
                None => {
                    clearance_error_bound(endpoints.max(self.center_extent[id]), current[id].radius).max(self.guard)
                }
            };
            let m = certified_margin(d, bound);
            nan |= m.is_nan();
            let entry = (m, id as u32);
            let before = |a: &(f64, u32), b: &(f64, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).is_lt();
            if kept < best.len() || before(&entry, &best[kept - 1]) {
                let mut slot = kept.min(best.len() - 1);
                kept = (kept + 1).min(best.len());
                while slot > 0 && before(&entry, &best[slot - 1]) {
                    best[slot] = best[slot - 1];
                    slot -= 1;
                }
                best[slot] = entry;
            }
            let fifth = if kept == best.len() { best[TRACKED].0 } else { f64::INFINITY };
            min.max(fifth + 2.0 * b_max)
        });
        if nan || kept < best.len() {
            return None;
        }
        let smallest = best[0].0;
        let deepest = if smallest < 0.0 { -smallest } else { 0.0 };
        let spheres = std::array::from_fn(|s| best[s].1);
        let margins = std::array::from_fn(|s| best[s].0);
        Some(self.fact(&seg, min, smallest, deepest, false, spheres, margins, best[TRACKED].0))
    }

    /// [`Ledger::record_fields`] by a scan of every sphere.
    fn record_scan(&self, p: DVec3, l: DVec3, fields: FactFields) -> Fact {
        let seg = Segment::new(p, l);
        let endpoints = max_abs(p).max(max_abs(l));
        // Endpoints outside the proven domain (or NaN) leave every margin NaN: never certified.
        let in_domain = endpoints <= MAX_MAGNITUDE;
        let n = self.spheres;
        // Tracked slots: spheres 0..n in order when they fit, else the TRACKED smallest signed
        // margins (ties by index), kept sorted; `rest` is the smallest margin left out.
        let mut spheres = [NO_SPHERE; TRACKED];
        let mut margins = [f64::INFINITY; TRACKED];
        let mut kept = 0usize;
        let mut rest = f64::INFINITY;
        // Over every sphere: the oracle's minimum (one distance per sphere, not two), the
        // smallest margin and the deepest witness (the global rule's margin), broken input.
        let at = (&seg, endpoints, in_domain, self.uniform_bound(endpoints));
        let mut acc = GlobalScan::new();
        for (id, (s, &extent)) in self.current().iter().zip(&self.center_extent).enumerate() {
            let m = acc.sphere(self.sphere_margin(at, s, extent));
            if fields == FactFields::GlobalLedger {
                continue;
            }
            if n <= TRACKED {
                (spheres[id], margins[id]) = (id as u32, m);
                continue;
            }
            // Insertion into the sorted slots; what falls off the end joins the rest.
            let id = id as u32;
            if kept < TRACKED {
                kept += 1;
            } else if m.total_cmp(&margins[TRACKED - 1]).is_lt() {
                rest = rest.min(margins[TRACKED - 1]);
            } else {
                rest = rest.min(m);
                continue;
            }
            let mut slot = kept - 1;
            while slot > 0 && m.total_cmp(&margins[slot - 1]).is_lt() {
                (margins[slot], spheres[slot]) = (margins[slot - 1], spheres[slot - 1]);
                slot -= 1;
            }
            (margins[slot], spheres[slot]) = (m, id);
        }
        let GlobalScan { min, smallest, deepest, nan } = acc;
        match fields {
            FactFields::All => self.fact(&seg, min, smallest, deepest, nan, spheres, margins, rest),
            FactFields::GlobalLedger => self.global_fact(&seg, min, smallest, deepest, nan),
        }
    }

    /// What a global-ledger store keeps of the fact of `p → l`: `LedgerFact::from(&self.
    /// record_fields(p, l, FactFields::GlobalLedger))`, bit for bit, without building the
    /// fact (136 bytes) around it. Every certified-elimination query pays this.
    #[inline(always)]
    pub fn record_ledger(&self, p: DVec3, l: DVec3) -> LedgerFact {
        let endpoints = max_abs(p).max(max_abs(l));
        let in_domain = endpoints <= MAX_MAGNITUDE;
        if self.hierarchy.is_some() && in_domain {
            return LedgerFact::from(&self.record_fields(p, l, FactFields::GlobalLedger));
        }
        let seg = Segment::new(p, l);
        let at = (&seg, endpoints, in_domain, self.uniform_bound(endpoints));
        let mut acc = GlobalScan::new();
        for (s, &extent) in self.current().iter().zip(&self.center_extent) {
            acc.sphere(self.sphere_margin(at, s, extent));
        }
        let (visible, _, expiry) = self.global_parts(&seg, acc.min, acc.smallest, acc.deepest, acc.nan);
        LedgerFact { visible, geometry: self.geometry(), expiry }
    }

    /// The error bound every sphere gets for a segment whose endpoints' largest coordinate
    /// magnitude is `endpoints`, when the policy guard covers them all: a sphere's bound is
    /// `max(E(max(endpoints, extent_s), r_s), guard)`, and `E` is monotone in both arguments
    /// (each rounding is), so if `E` of the largest extent and radius is at most the guard,
    /// every sphere's bound is exactly the guard (the studies' floor36 case: `1.7e-13` against
    /// `8e-9`). `None` when some sphere's own bound may exceed it.
    #[inline(always)]
    fn uniform_bound(&self, endpoints: f64) -> Option<f64> {
        (clearance_error_bound(endpoints.max(self.extent_max), self.radius_max) <= self.guard).then_some(self.guard)
    }

    /// One sphere's computed clearance `d` and certified margin (NaN outside the domain), with
    /// the segment's [`Ledger::uniform_bound`] if it has one.
    #[inline(always)]
    fn sphere_margin(
        &self,
        (seg, endpoints, in_domain, uniform): (&Segment, f64, bool, Option<f64>),
        s: &Sphere,
        extent: f64,
    ) -> (f64, f64) {
        let d = seg.distance(s.center) - s.radius;
        let bound = match uniform {
            Some(b) => b,
            None => clearance_error_bound(endpoints.max(extent), s.radius).max(self.guard),
        };
        (d, if in_domain { certified_margin(d, bound) } else { f64::NAN })
    }

    /// The fact of a traced segment from its sphere minimum and margins (both record paths).
    #[allow(clippy::too_many_arguments)]
    fn fact(
        &self,
        seg: &Segment,
        min: f64,
        smallest: f64,
        deepest: f64,
        nan: bool,
        spheres: [u32; TRACKED],
        margins: [f64; TRACKED],
        rest: f64,
    ) -> Fact {
        let n = self.spheres;
        let global = self.global_fact(seg, min, smallest, deepest, nan);
        let (visible, clearance) = (global.visible, global.clearance);
        let broken = clearance.is_nan() || nan;
        let now = self.entries() - 1;
        let expiry = |margin: f64, ledger: f64| (ledger + margin).next_down();
        let used = n.min(TRACKED);
        let sphere_expiry = std::array::from_fn(|s| match s < used {
            false if visible => f64::INFINITY,
            false => f64::NEG_INFINITY,
            true if broken => f64::NAN,
            true if (visible && margins[s] > 0.0) || (!visible && margins[s] < 0.0) => {
                expiry(margins[s].abs(), self.path_now[spheres[s] as usize])
            }
            true => f64::NEG_INFINITY,
        });
        // The untracked spheres matter only to a clear fact (a blocked one needs one witness).
        let rest = match (broken, visible) {
            (true, _) => f64::NAN,
            (false, true) => rest,
            (false, false) => f64::INFINITY,
        };
        let rest_expiry = if rest < f64::INFINITY { expiry(rest, self.global[now]) } else { rest };
        Fact {
            margins: SphereMargins { spheres, margin: margins, rest },
            sphere_expiry: SphereExpiries { spheres, expiry: sphere_expiry, rest: rest_expiry },
            ..global
        }
    }

    /// The fields the global ledger reads (the rest unknown), from the sphere minimum, the
    /// smallest margin and the deepest witness over every sphere.
    #[inline]
    fn global_fact(&self, seg: &Segment, min: f64, smallest: f64, deepest: f64, nan: bool) -> Fact {
        let (visible, clearance, expiry) = self.global_parts(seg, min, smallest, deepest, nan);
        Fact {
            visible,
            clearance,
            margins: SphereMargins::UNKNOWN,
            geometry: self.geometry(),
            expiry,
            sphere_expiry: SphereExpiries::UNKNOWN,
        }
    }

    /// Visibility, clearance and global-ledger expiry from the sphere minimum, the smallest
    /// margin and the deepest witness over every sphere.
    #[inline(always)]
    fn global_parts(&self, seg: &Segment, min: f64, smallest: f64, deepest: f64, nan: bool) -> (bool, f64, f64) {
        let clearance = seg.clearance_from_min_summed(min, self.radius_sum, self.current());
        let visible = datagen::oracle::visible_from_clearance(clearance);
        let broken = clearance.is_nan() || nan;
        // The fact's margin: a clear segment is as safe as its closest sphere; a blocked one as
        // its deepest certified witness (0 when none is certified).
        let margin = if visible { smallest } else { deepest };
        (visible, clearance, if broken { f64::NAN } else { (self.global_now + margin).next_down() })
    }

    /// Is `fact` still the true answer for its segment moved by at most `eta` (0 for the same
    /// endpoints)? Conservative: margins rounded down, motion rounded up. Identical geometry
    /// and endpoints allow direct reuse even with zero margin, but each rule can only see
    /// identity through its own bookkeeping: the path ledgers know whether the fact was made at
    /// the current entry, the snapshot rule compares the geometries themselves.
    pub fn valid(&self, fact: &Fact, eta: f64, rule: Rule) -> bool {
        match rule {
            Rule::GlobalLedger => self.global_valid(fact.expiry, fact.geometry, eta),
            Rule::PerSphere => self.per_sphere_valid(fact.visible, &fact.sphere_expiry, fact.geometry, eta),
            Rule::Snapshot => self.snapshot_valid(fact.visible, fact.clearance, &fact.margins, fact.geometry, eta),
        }
    }

    /// The global path ledger on a fact's expiry: `(B_t + eta)↑ < B_k + m↓`.
    #[inline]
    pub fn global_valid(&self, expiry: f64, geometry: u32, eta: f64) -> bool {
        if !eta_in_domain(eta) {
            return false;
        }
        (self.global_now + eta).next_up() < expiry || (eta == 0.0 && geometry == self.geometry() && !expiry.is_nan())
    }

    /// The per-sphere dependency ledger on a fact's sphere expiries: a clear segment needs every
    /// tracked sphere below its own expiry and the global ledger below the rest's, a blocked
    /// one any tracked witness.
    #[inline]
    pub fn per_sphere_valid(&self, visible: bool, e: &SphereExpiries, geometry: u32, eta: f64) -> bool {
        if !eta_in_domain(eta) {
            return false;
        }
        let used = self.spheres.min(TRACKED);
        // `get`: a slot naming no sphere of this ledger (a store that did not keep the fields)
        // certifies nothing.
        let holds = |s: usize| {
            self.path_now.get(e.spheres[s] as usize).is_some_and(|&path| (path + eta).next_up() < e.expiry[s])
        };
        let by_margin = if visible {
            (0..used).all(holds) && (self.global_now + eta).next_up() < e.rest
        } else {
            (0..used).any(holds)
        };
        // NaN expiries (broken geometry) fail every comparison, so they never certify.
        by_margin
            || (eta == 0.0
                && geometry == self.geometry()
                && !e.expiry[..used].iter().any(|x| x.is_nan())
                && !e.rest.is_nan())
    }

    /// The snapshot-distance rule: each sphere's distance from the record's geometry, not its
    /// path, bounds the change (C3 needs only the two geometries); the untracked spheres of a
    /// clear fact are charged the largest such distance.
    pub fn snapshot_valid(&self, visible: bool, clearance: f64, m: &SphereMargins, geometry: u32, eta: f64) -> bool {
        let (entry, n) = (geometry as usize, self.spheres);
        let used = n.min(TRACKED);
        if !eta_in_domain(eta)
            || clearance.is_nan()
            || entry >= self.entries()
            || entry < self.first_snapshot // its geometry was not kept: nothing bounds the change
            || m.margin[..used].iter().any(|x| x.is_nan())
            || m.rest.is_nan()
        {
            return false; // broken geometry is never certified
        }
        let bounds = self.snapshot_bounds();
        let k = entry - self.first_snapshot;
        if eta == 0.0 && bounds.identical[k] {
            return true;
        }
        let need = |rho: f64| if eta == 0.0 { rho } else { (rho + eta).next_up() };
        let covers = |s: usize| {
            let id = m.spheres[s] as usize;
            id < n && m.margin[s].abs() > need(bounds.per_sphere[k * n + id])
        };
        // A clear segment constrains every sphere; a blocked one needs one continuing witness.
        if visible {
            (0..used).all(|s| m.margin[s] > 0.0 && covers(s)) && m.rest > need(bounds.max[k])
        } else {
            (0..used).any(|s| m.margin[s] < 0.0 && covers(s))
        }
    }
}

/// An endpoint displacement a check can use: finite and `>= 0` (NaN fails).
#[inline]
fn eta_in_domain(eta: f64) -> bool {
    (0.0..f64::INFINITY).contains(&eta)
}

/// Known-path lifetime (C3): a fact of margin `m` stays valid for `tau < m / v` under a speed
/// (plus radius-change rate) bound `v`; returned rounded down.
pub fn lifetime(margin: f64, speed_bound: f64) -> f64 {
    if speed_bound <= 0.0 { f64::INFINITY } else { (margin.abs().next_down() / speed_bound.next_up()).next_down() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use datagen::rng::{SceneRng, Stream};

    /// A fact's bits, NaN included (`Fact` compares NaN unequal to itself).
    fn bits(f: &Fact) -> String {
        format!("{f:?}")
    }

    /// `n` spheres over floor36's extent, radii shrinking as `n` grows; the last two are copies
    /// of the first (tied margins).
    fn random_spheres(rng: &mut SceneRng, n: usize) -> Vec<Sphere> {
        let r = 0.6 / (n as f64).cbrt();
        let mut spheres: Vec<Sphere> = (0..n)
            .map(|_| Sphere {
                center: DVec3::new(rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), rng.range(0.2, 3.0)),
                radius: r * rng.range(0.3, 1.0),
            })
            .collect();
        if n >= 3 {
            spheres[n - 1] = spheres[0];
            spheres[n - 2] = spheres[0];
        }
        spheres
    }

    /// A floor-to-light segment; `grazing`: aimed past a sphere's rim, at exactly its radius
    /// from the centre along the perpendicular (up to rounding).
    fn random_segment(rng: &mut SceneRng, spheres: &[Sphere], grazing: bool) -> (DVec3, DVec3) {
        let p = DVec3::new(rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), 0.0);
        let mut l = DVec3::new(rng.range(-3.0, 3.0), rng.range(-5.0, 5.0), rng.range(2.0, 4.0));
        if grazing {
            let s = spheres[rng.below(spheres.len() as u64) as usize];
            let to = s.center - p;
            let side = to.cross(DVec3::Z).normalize() * s.radius;
            l = p + (to + side) * 1.5;
        }
        (p, l)
    }

    /// A fact recorded with only the global ledger's fields has the full fact's values of those
    /// fields bit for bit, and the others unknown: it certifies exactly what the full fact does
    /// under the global ledger and nothing under the other rules. Scans of at most and of more
    /// than `TRACKED` spheres, the hierarchy, grazing segments, after motion, at and after the
    /// record's entry, with an endpoint displacement.
    #[test]
    fn global_ledger_facts_are_the_full_facts_global_fields() {
        let mut rng = SceneRng::new("tests/certificate/global-fields", Stream::Motion);
        for n in [1, 3, TRACKED, TRACKED + 3, HIERARCHY_SPHERES + 16] {
            let mut spheres = random_spheres(&mut rng, n);
            let mut ledger = Ledger::new(&spheres).unwrap().with_guard(FLOOR36_GUARD);
            let mut facts = Vec::new();
            for step in 0..3 {
                if step > 0 {
                    spheres.iter_mut().for_each(|s| s.center.x += rng.range(-1e-3, 1e-3));
                    assert!(ledger.advance(&spheres).unwrap());
                }
                for k in 0..300 {
                    let (p, l) = random_segment(&mut rng, &spheres, k % 3 == 0);
                    let (all, global) = (ledger.record(p, l), ledger.record_fields(p, l, FactFields::GlobalLedger));
                    let bits = |f: &Fact| (f.visible, f.clearance.to_bits(), f.geometry, f.expiry.to_bits());
                    assert_eq!(bits(&all), bits(&global), "{n} spheres, step {step}, segment {k}");
                    let stored = ledger.record_ledger(p, l);
                    let lbits = |f: LedgerFact| (f.visible, f.geometry, f.expiry.to_bits());
                    assert_eq!(
                        lbits(stored),
                        lbits(LedgerFact::from(&global)),
                        "{n} spheres, step {step}, segment {k}"
                    );
                    assert_eq!(format!("{:?}", global.margins), format!("{:?}", SphereMargins::UNKNOWN));
                    assert_eq!(format!("{:?}", global.sphere_expiry), format!("{:?}", SphereExpiries::UNKNOWN));
                    facts.push((all, global));
                }
                let mut certified = 0;
                for (all, global) in &facts {
                    for eta in [0.0, 1e-4] {
                        let by_global = ledger.valid(global, eta, Rule::GlobalLedger);
                        assert_eq!(by_global, ledger.valid(all, eta, Rule::GlobalLedger));
                        certified += by_global as usize;
                        assert!(!ledger.valid(global, eta, Rule::PerSphere));
                        assert!(!ledger.valid(global, eta, Rule::Snapshot));
                    }
                }
                assert!(certified > 0, "{n} spheres, step {step}: some fact certified");
            }
            // Endpoints outside the domain, non-finite or degenerate: the same (never valid) facts.
            let c = spheres[0].center;
            for (p, l) in [
                (DVec3::new(f64::NAN, 0.0, 0.0), c),
                (DVec3::splat(f64::INFINITY), c),
                (DVec3::new(1e200, 0.0, 0.0), c),
                (c, c),
                (DVec3::ZERO, DVec3::new(0.0, 0.0, 1e-170)),
            ] {
                let (global, stored) =
                    (ledger.record_fields(p, l, FactFields::GlobalLedger), ledger.record_ledger(p, l));
                assert_eq!(
                    (stored.visible, stored.geometry, stored.expiry.to_bits()),
                    (global.visible, global.geometry, global.expiry.to_bits()),
                    "{n} spheres, {p} -> {l}"
                );
            }
        }
    }

    /// Facts recorded through the hierarchy are the scan's, bit for bit: clear, blocked and
    /// grazing segments (tangent to a sphere within a few ulps), sphere counts from the
    /// hierarchy's threshold to 2,000, after motion, with and without a guard, and tied
    /// margins (copies of one sphere).
    #[test]
    fn facts_through_the_hierarchy_are_the_scans_bit_for_bit() {
        let mut rng = SceneRng::new("tests/certificate/hierarchy", Stream::Motion);
        for (n, guard) in [(HIERARCHY_SPHERES, 0.0), (150, FLOOR36_GUARD), (600, 0.0), (2_000, 1e-6)] {
            let mut spheres = random_spheres(&mut rng, n);
            let mut ledger = Ledger::new(&spheres).unwrap().with_guard(guard);
            assert!(ledger.hierarchy.is_some());
            for step in 0..2 {
                if step == 1 {
                    spheres.iter_mut().for_each(|s| s.center.x += rng.range(-0.01, 0.01));
                    assert!(ledger.advance(&spheres).unwrap());
                }
                let mut checked = [0usize; 3];
                for k in 0..400 {
                    let (p, l) = random_segment(&mut rng, &spheres, k % 4 == 0);
                    let (near, scan) = (ledger.record(p, l), ledger.record_scan(p, l, FactFields::All));
                    assert_eq!(bits(&near), bits(&scan), "{n} spheres, step {step}, segment {k}");
                    checked[(scan.clearance > 0.0) as usize] += 1;
                    checked[2] += (scan.clearance.abs() < 1e-3) as usize;
                }
                assert!(
                    checked.iter().all(|&c| c > 0),
                    "{n} spheres: clear, blocked and grazing all seen: {checked:?}"
                );
            }
        }
    }

    /// An advance costs O(spheres): the snapshot rule's bounds (entries x spheres) are built on
    /// that rule's first check after it, never by global- or per-sphere-rule checks, and they
    /// are each entry's motion bound to the current geometry, with an entry whose geometry
    /// comes back flagged identical.
    #[test]
    fn snapshot_bounds_are_built_only_for_the_snapshot_rule() {
        let mut rng = SceneRng::new("tests/certificate/snapshot-bounds", Stream::Motion);
        let start = random_spheres(&mut rng, 5);
        let mut ledger = Ledger::new(&start).unwrap();
        let mut frames = vec![start.clone()];
        for t in 1..6 {
            let geometry = if t == 4 {
                start.clone() // back to entry 0's geometry: a new entry, identical to entry 0
            } else {
                let mut g = frames[t - 1].clone();
                g.iter_mut().for_each(|s| s.center.y += rng.range(-0.02, 0.02));
                g
            };
            assert!(ledger.advance(&geometry).unwrap());
            frames.push(geometry);
            let (p, l) = random_segment(&mut rng, &frames[t], false);
            let fact = ledger.record(p, l);
            for rule in [Rule::GlobalLedger, Rule::PerSphere] {
                let _ = ledger.valid(&fact, 0.0, rule);
            }
            assert!(ledger.since_snapshot.get().is_none(), "frame {t}: no snapshot check, no bounds");
            let _ = ledger.valid(&fact, 0.0, Rule::Snapshot);
            let bounds = ledger.since_snapshot.get().expect("a snapshot check builds them");
            assert_eq!(bounds.max.len(), t + 1);
            for (e, g) in frames.iter().enumerate() {
                let want: Vec<f64> = g.iter().zip(&frames[t]).map(|(a, b)| motion_bound(a, b)).collect();
                assert_eq!(bounds.per_sphere[e * 5..(e + 1) * 5], want[..], "frame {t}, entry {e}");
                assert_eq!(bounds.max[e], want.iter().fold(0.0f64, |a, &b| a.max(b)));
                assert_eq!(bounds.identical[e], *g == frames[t], "frame {t}, entry {e}");
            }
            if t == 4 {
                assert!(bounds.identical[0] && bounds.identical[4] && !bounds.identical[3]);
            }
        }
    }

    /// A ledger that keeps only the current geometry holds one frame's spheres however long it
    /// runs, and certifies the same facts under the path rules, bit for bit; under the snapshot
    /// rule it certifies only facts of the current entry (whose geometry it has), each of
    /// which the full ledger certifies too: never more. Motion that returns to an old geometry
    /// is where the two differ (the full ledger restores those facts).
    #[test]
    fn a_ledger_keeping_only_the_current_geometry_checks_the_path_rules_unchanged() {
        let mut rng = SceneRng::new("tests/certificate/current-only", Stream::Motion);
        for n in [3, TRACKED + 3] {
            let start = random_spheres(&mut rng, n);
            let mut every = Ledger::new(&start).unwrap().with_guard(FLOOR36_GUARD);
            let mut current = every.clone().keeping(Snapshots::CurrentOnly);
            let (mut geometry, mut facts) = (start.clone(), Vec::new());
            let mut restored = 0;
            for t in 0..12 {
                if t > 0 {
                    geometry = if t == 8 {
                        start.clone()
                    } else {
                        geometry
                            .iter()
                            .map(|s| Sphere { center: s.center + DVec3::X * rng.range(-2e-3, 2e-3), ..*s })
                            .collect()
                    };
                    assert_eq!(every.advance(&geometry).unwrap(), current.advance(&geometry).unwrap());
                }
                assert_eq!(current.snapshots.len(), n, "frame {t}: one geometry kept");
                for k in 0..60 {
                    let (p, l) = random_segment(&mut rng, &geometry, k % 3 == 0);
                    let (a, b) = (every.record(p, l), current.record(p, l));
                    assert_eq!(bits(&a), bits(&b), "frame {t}, segment {k}: the same fact");
                    facts.push(a);
                }
                for (i, f) in facts.iter().enumerate() {
                    for eta in [0.0, 1e-4] {
                        for rule in [Rule::GlobalLedger, Rule::PerSphere] {
                            assert_eq!(every.valid(f, eta, rule), current.valid(f, eta, rule), "frame {t}, fact {i}");
                        }
                        let (full, kept) = (every.valid(f, eta, Rule::Snapshot), current.valid(f, eta, Rule::Snapshot));
                        assert!(!kept || full, "frame {t}, fact {i}: never more than the full ledger");
                        assert_eq!(kept, full && f.geometry == current.geometry(), "frame {t}, fact {i}");
                        restored += (full && !kept) as usize;
                    }
                }
            }
            assert!(restored > 0, "{n} spheres: returning motion restores old facts in the full ledger");
        }
    }

    /// The branch-free certified margin is the plain form's, bit for bit: special values
    /// (zeros, subnormals, the smallest normal, infinities, NaN) crossed with bounds from 0 to
    /// past the value, and random magnitudes at every scale.
    #[test]
    fn certified_margins_are_the_plain_forms_bits() {
        let plain = |d: f64, bound: f64| {
            let m = (d.abs().next_down() - bound).next_down();
            if d.is_nan() {
                f64::NAN
            } else if m > 0.0 {
                m.copysign(d)
            } else {
                0.0
            }
        };
        let tiny = f64::from_bits(1);
        let mut values = vec![0.0, tiny, 2.0 * tiny, f64::MIN_POSITIVE, 1e-300, 1.7e-13, 8e-9, 1.0, 1e300, f64::MAX];
        values.extend([f64::INFINITY, f64::NAN]);
        let mut rng = SceneRng::new("tests/certificate/margins", Stream::Motion);
        for _ in 0..20_000 {
            values.push(10f64.powf(rng.range(-320.0, 308.0)));
        }
        let signed: Vec<f64> = values.iter().flat_map(|&v| [v, -v]).collect();
        let mut bounds = vec![
            0.0,
            tiny,
            f64::MIN_POSITIVE,
            f64::from_bits((1023u64 - 500) << 52),
            1.7e-13,
            FLOOR36_GUARD,
            1.0,
            1e300,
        ];
        for _ in 0..50 {
            bounds.push(10f64.powf(rng.range(-300.0, 300.0)));
        }
        let mut checked = 0;
        for &d in &signed {
            for &b in &bounds {
                let (want, got) = (plain(d, b), certified_margin(d, b));
                assert!(
                    want.to_bits() == got.to_bits() || (want.is_nan() && got.is_nan()),
                    "d {d:e}, bound {b:e}: {want:e} != {got:e}"
                );
                // The value itself and the bound equal to it (margin 0 exactly at the edge).
                let (want, got) = (plain(d, d.abs()), certified_margin(d, d.abs()));
                assert!(want.to_bits() == got.to_bits() || (want.is_nan() && got.is_nan()), "d {d:e} at its own bound");
                checked += 1;
            }
        }
        assert!(checked > 1_000_000);
    }

    /// Where a segment has a uniform bound, it is every sphere's own bound, bit for bit: scenes
    /// from 1e-6 to 1e6 in size and up to 1e8 sizes from the origin, guards from 0 to past every
    /// rigorous bound; both outcomes are seen.
    #[test]
    fn a_uniform_bound_is_every_spheres_own_bound() {
        let mut rng = SceneRng::new("tests/certificate/uniform-bound", Stream::Motion);
        let mut seen = [0usize; 2];
        for trial in 0..4_000 {
            let size = 10f64.powf(rng.range(-6.0, 6.0));
            let offset = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0))
                * size
                * 10f64.powf(rng.range(-2.0, 8.0));
            let spheres: Vec<Sphere> = random_spheres(&mut rng, 1 + trial % 9)
                .into_iter()
                .map(|s| Sphere { center: s.center * size + offset, radius: s.radius * size })
                .collect();
            let (p, l) = random_segment(&mut rng, &spheres, false);
            let (p, l) = (p * size + offset, l * size + offset);
            let endpoints = max_abs(p).max(max_abs(l));
            let rigorous = clearance_error_bound(endpoints.max(max_abs(offset) + 5.0 * size), size);
            let guard = [0.0, rigorous * rng.range(0.5, 2.0), 1e-9 * size, 1e-3 * size][trial % 4];
            let ledger = Ledger::new(&spheres).unwrap().with_guard(guard);
            let Some(b) = ledger.uniform_bound(endpoints) else {
                seen[0] += 1;
                continue;
            };
            seen[1] += 1;
            for (s, &extent) in spheres.iter().zip(&ledger.center_extent) {
                let own = clearance_error_bound(endpoints.max(extent), s.radius).max(guard);
                assert_eq!(own.to_bits(), b.to_bits(), "trial {trial}: size {size:e}, guard {guard:e}");
            }
        }
        assert!(seen.iter().all(|&n| n > 500), "both outcomes: {seen:?}");
    }
}
