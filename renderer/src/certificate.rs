//! Certificates (§19.9 C3): stored exact facts that stay valid while their clearance covers
//! the motion since they were made.
//!
//! A fact records the term's visibility, its signed clearance (overall and per sphere) and
//! where the motion ledger stood. At a later frame it is valid iff its clearance magnitude,
//! **rounded down**, exceeds the motion bound, **rounded up**, plus the endpoint displacement
//! `eta` plus a scale-relative guard. C3 (`|d' - d| <= rho + eta`) then guarantees the stored
//! visibility is still the true one. Three rules bound `rho`:
//! - [`Rule::GlobalLedger`]: the paper's path ledger `B_t = Σ_frames max_s (|Δc_s| + |Δr_s|)`;
//! - [`Rule::PerSphere`]: a dependency ledger per sphere. A visible fact needs every sphere to
//!   stay clear (each sphere's own clearance covers that sphere's path length); a blocked fact
//!   needs one witness sphere that still blocks (its depth covers its own path length);
//! - [`Rule::Snapshot`]: C3 bounds the change by the *distance* between the record's geometry
//!   and the current one, not by the path travelled, so each fact is checked against the
//!   geometry snapshot of its frame: motion that returns restores the certificate.
//!
//! Identical geometry and endpoints (zero motion, same receiver) allow direct reuse even with
//! zero margin: then the stored bit *is* the current answer.

use datagen::oracle::{Segment, Sphere};
use glam::DVec3;

/// Which bound on geometry motion a fact is checked against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    GlobalLedger,
    PerSphere,
    Snapshot,
}

/// The motion record of a scene: one entry per distinct geometry it has seen (a frame whose
/// geometry is identical to the previous one adds nothing), with the path ledgers (global and
/// per sphere, rounded up as they are accumulated) and the geometry snapshot at that entry.
/// Bounds from every entry to the current geometry are refreshed once per [`Ledger::advance`],
/// so checking a fact costs a few comparisons, not a geometry walk.
#[derive(Clone, Debug)]
pub struct Ledger {
    spheres: usize,
    /// `B` at each entry.
    global: Vec<f64>,
    /// Per-sphere path length at each entry (entries x spheres).
    per_sphere: Vec<f64>,
    /// Geometry at each entry (entries x spheres).
    snapshots: Vec<Sphere>,
    /// `sphere_motion(snapshot_k[s], current[s])` (entries x spheres), for the snapshot rule.
    since_snapshot: Vec<f64>,
    /// Entry k's geometry is identical to the current one.
    identical: Vec<bool>,
    /// Derived from the current entry on every advance (see [`AtRest`]).
    at_rest: AtRest,
    /// Guard relative to the scene scale (PROTOCOL §4: a small positive margin).
    guard: f64,
}

/// What the checks need from the current entry, refreshed on advance: identity flags per past
/// entry (direct reuse), the current ledgers, and the snapshot rule's thresholds
/// `rho.next_up() + guard` per past entry and sphere.
#[derive(Clone, Debug, Default)]
struct AtRest {
    global_unmoved: Vec<bool>,
    path_unmoved: Vec<bool>,
    global_now: f64,
    path_now: [f64; MAX_SPHERES],
    snapshot: Vec<f64>,
}

/// Most spheres a ledger tracks: facts keep per-sphere clearances inline (no allocation per
/// fact; floor36 has 3).
pub const MAX_SPHERES: usize = 4;

/// A stored exact fact about one segment (`Copy`, no allocation).
///
/// The path-ledger rules are stored as *expiries*: C3 keeps the fact true while the motion
/// charged since it was made, plus the endpoint displacement, stays below its margin minus the
/// guard, i.e. while `B_t + eta < B_k + |m| - guard`. The right side is fixed at record time
/// (rounded down), so a check is one comparison against the current ledger (rounded up): the
/// same C3 condition as `|m| > (B_t - B_k) + eta + guard`, evaluated without a subtraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fact {
    pub visible: bool,
    pub clearance: f64,
    /// Each sphere's own clearance `dist(c_s, S) - r_s` at record time (first `spheres` used).
    pub per_sphere: [f64; MAX_SPHERES],
    /// The ledger entry (geometry) the fact was made at.
    pub geometry: u32,
    /// Global ledger value the fact holds below: `B_k + |m| - guard`, rounded down (NaN for
    /// broken geometry, which never certifies).
    pub expiry: f64,
    /// Per-sphere ledger expiries: for a clear segment every sphere must stay below its own;
    /// for a blocked one any witness sphere (negative clearance) may; `-inf` where a sphere
    /// cannot carry the fact, `+inf` for unused slots of a clear one.
    pub sphere_expiry: [f64; MAX_SPHERES],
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

/// `|Δc| + |Δr|` of one sphere, rounded up.
fn sphere_motion(a: &Sphere, b: &Sphere) -> f64 {
    ((a.center - b.center).length().next_up() + (a.radius - b.radius).abs()).next_up()
}

impl Ledger {
    /// A ledger at the initial geometry; `scale` sets the guard (`1e-9 * scale`, C3 numerics).
    pub fn new(spheres: &[Sphere], scale: f64) -> Self {
        let n = spheres.len();
        assert!(n <= MAX_SPHERES, "a ledger tracks at most {MAX_SPHERES} spheres, got {n}");
        Ledger {
            spheres: n,
            global: vec![0.0],
            per_sphere: vec![0.0; n],
            snapshots: spheres.to_vec(),
            since_snapshot: vec![0.0; n],
            identical: vec![true],
            at_rest: AtRest::default(),
            guard: 1e-9 * scale,
        }
        .refreshed()
    }

    /// Recompute the same-endpoint thresholds against the current entry.
    fn refreshed(mut self) -> Self {
        self.refresh();
        self
    }
    fn refresh(&mut self) {
        let (entries, now, g) = (self.entries(), self.entries() - 1, self.guard);
        self.at_rest = AtRest {
            global_unmoved: (0..entries).map(|k| self.global[now] == self.global[k]).collect(),
            path_unmoved: (0..entries).map(|k| self.path(now) == self.path(k)).collect(),
            global_now: self.global[now],
            path_now: std::array::from_fn(|s| if s < self.spheres { self.path(now)[s] } else { 0.0 }),
            snapshot: self.since_snapshot.iter().map(|&rho| rho.next_up() + g).collect(),
        };
    }

    /// Advance to the next frame's announced geometry (same sphere identities). Returns
    /// whether anything moved; identical geometry leaves the ledger as it was.
    pub fn advance(&mut self, spheres: &[Sphere]) -> bool {
        assert_eq!(spheres.len(), self.spheres, "births and removals need invalidation, not a ledger");
        if spheres == self.current() {
            return false;
        }
        let last = self.entries() - 1;
        let mut step = 0.0f64;
        for (k, (a, b)) in self.current().to_vec().iter().zip(spheres).enumerate() {
            let d = sphere_motion(a, b);
            self.per_sphere.push((self.per_sphere[last * self.spheres + k] + d).next_up());
            step = step.max(d);
        }
        self.global.push((self.global[last] + step).next_up());
        self.snapshots.extend_from_slice(spheres);
        let entries = self.entries();
        self.identical = (0..entries).map(|e| self.snapshot(e) == spheres).collect();
        self.since_snapshot = (0..entries)
            .flat_map(|e| self.snapshot(e).iter().zip(spheres).map(|(a, b)| sphere_motion(a, b)).collect::<Vec<_>>())
            .collect();
        self.refresh();
        true
    }

    fn entries(&self) -> usize {
        self.global.len()
    }
    fn snapshot(&self, e: usize) -> &[Sphere] {
        &self.snapshots[e * self.spheres..(e + 1) * self.spheres]
    }
    fn path(&self, e: usize) -> &[f64] {
        &self.per_sphere[e * self.spheres..(e + 1) * self.spheres]
    }

    pub fn global(&self) -> f64 {
        self.global[self.entries() - 1]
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

    /// Trace the segment at the current geometry and record the fact.
    pub fn record(&self, p: DVec3, l: DVec3) -> Fact {
        let seg = Segment::new(p, l);
        let mut per_sphere = [f64::INFINITY; MAX_SPHERES];
        for (d, s) in per_sphere.iter_mut().zip(self.current()) {
            *d = seg.distance(s.center) - s.radius;
        }
        let clearance = seg.clearance(self.current());
        let visible = datagen::oracle::visible_from_clearance(clearance);
        let now = self.entries() - 1;
        let expiry =
            |margin: f64, ledger: f64| (ledger + (margin.abs().next_down() - self.guard).next_down()).next_down();
        let sphere_expiry = std::array::from_fn(|s| match s < self.spheres {
            false if visible => f64::INFINITY,
            false => f64::NEG_INFINITY,
            true if (visible && per_sphere[s] > 0.0) || (!visible && per_sphere[s] < 0.0) => {
                expiry(per_sphere[s], self.path(now)[s])
            }
            true => f64::NEG_INFINITY,
        });
        Fact {
            visible,
            clearance,
            per_sphere,
            geometry: self.geometry(),
            expiry: if clearance.is_nan() { f64::NAN } else { expiry(clearance, self.global[now]) },
            sphere_expiry,
        }
    }

    /// Is `fact` still the true answer for its segment moved by at most `eta` (0 for the same
    /// endpoints)? Conservative: margins rounded down, motion rounded up, plus the guard.
    /// Identical geometry and endpoints allow direct reuse even with zero margin, but each rule
    /// can only see identity through its own bookkeeping: the path ledgers know that nothing
    /// moved since the record, the snapshot rule compares the geometries themselves.
    pub fn valid(&self, fact: &Fact, eta: f64, rule: Rule) -> bool {
        match rule {
            Rule::GlobalLedger => self.global_valid(fact.expiry, fact.geometry, eta),
            Rule::PerSphere => self.per_sphere_valid(fact.visible, &fact.sphere_expiry, fact.geometry, eta),
            Rule::Snapshot => self.snapshot_valid(fact.visible, fact.clearance, &fact.per_sphere, fact.geometry, eta),
        }
    }

    /// The global path ledger on a fact's expiry: `(B_t + eta)↑ < B_k + |m|↓ - guard`.
    #[inline]
    pub fn global_valid(&self, expiry: f64, geometry: u32, eta: f64) -> bool {
        (self.at_rest.global_now + eta).next_up() < expiry
            || (eta == 0.0 && self.at_rest.global_unmoved[geometry as usize] && !expiry.is_nan())
    }

    /// The per-sphere dependency ledger on a fact's sphere expiries: a clear segment needs every
    /// sphere below its own expiry, a blocked one any witness.
    #[inline]
    pub fn per_sphere_valid(&self, visible: bool, sphere_expiry: &[f64; MAX_SPHERES], geometry: u32, eta: f64) -> bool {
        let holds = |s: usize| (self.at_rest.path_now[s] + eta).next_up() < sphere_expiry[s];
        let n = self.spheres;
        let by_margin = if visible { (0..n).all(holds) } else { (0..n).any(holds) };
        // NaN expiries (broken geometry) fail every comparison, so they never certify.
        by_margin
            || (eta == 0.0
                && self.at_rest.path_unmoved[geometry as usize]
                && !sphere_expiry[..n].iter().any(|e| e.is_nan()))
    }

    /// The snapshot-distance rule: each sphere's distance from the record's geometry, not its
    /// path, bounds the change (C3 needs only the two geometries).
    pub fn snapshot_valid(
        &self,
        visible: bool,
        clearance: f64,
        per_sphere: &[f64; MAX_SPHERES],
        geometry: u32,
        eta: f64,
    ) -> bool {
        if clearance.is_nan() {
            return false; // broken geometry is never certified
        }
        let (k, n) = (geometry as usize, self.spheres);
        if eta == 0.0 && self.identical[k] {
            return true;
        }
        let need = |s: usize| {
            if eta == 0.0 {
                self.at_rest.snapshot[k * n + s]
            } else {
                (self.since_snapshot[k * n + s] + eta).next_up() + self.guard
            }
        };
        let covers = |s: usize| per_sphere[s].abs().next_down() > need(s);
        // A clear segment constrains every sphere; a blocked one needs one continuing witness.
        if visible {
            (0..n).all(|s| per_sphere[s] > 0.0 && covers(s))
        } else {
            (0..n).any(|s| per_sphere[s] < 0.0 && covers(s))
        }
    }
}

/// Known-path lifetime (C3): a fact of margin `m` stays valid for `tau < m / v` under a speed
/// (plus radius-change rate) bound `v`; returned rounded down.
pub fn lifetime(margin: f64, speed_bound: f64) -> f64 {
    if speed_bound <= 0.0 { f64::INFINITY } else { (margin.abs().next_down() / speed_bound.next_up()).next_down() }
}
