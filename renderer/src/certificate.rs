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
    /// Guard relative to the scene scale (PROTOCOL §4: a small positive margin).
    guard: f64,
}

/// Most spheres a ledger tracks: facts keep per-sphere clearances inline (no allocation per
/// fact; floor36 has 3).
pub const MAX_SPHERES: usize = 4;

/// A stored exact fact about one segment (48 bytes, `Copy`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fact {
    pub visible: bool,
    pub clearance: f64,
    /// Each sphere's own clearance `dist(c_s, S) - r_s` at record time (first `spheres` used).
    pub per_sphere: [f64; MAX_SPHERES],
    /// The ledger entry (geometry) the fact was made at.
    pub geometry: u32,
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
            guard: 1e-9 * scale,
        }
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
        Fact {
            visible: datagen::oracle::visible_from_clearance(clearance),
            clearance,
            per_sphere,
            geometry: self.geometry(),
        }
    }

    /// Is `fact` still the true answer for its segment moved by at most `eta` (0 for the same
    /// endpoints)? Conservative: margins rounded down, motion rounded up, plus the guard.
    pub fn valid(&self, fact: &Fact, eta: f64, rule: Rule) -> bool {
        if fact.clearance.is_nan() {
            return false; // broken geometry is never certified
        }
        let k = fact.geometry as usize;
        let now = self.entries() - 1;
        let covers = |margin: f64, rho: f64| margin.abs().next_down() > (rho + eta).next_up() + self.guard;
        // Identical geometry and endpoints allow direct reuse even with zero margin, but each
        // rule can only see identity through its own bookkeeping: the path ledgers know that
        // nothing moved since the record, the snapshot rule compares the geometries themselves.
        let unmoved = match rule {
            Rule::GlobalLedger => self.global[now] == self.global[k],
            Rule::PerSphere => self.path(now) == self.path(k),
            Rule::Snapshot => self.identical[k],
        };
        if eta == 0.0 && unmoved {
            return true;
        }
        // Motion bound of sphere s since the fact was made, per rule.
        let rho = |s: usize| match rule {
            Rule::PerSphere => (self.path(now)[s] - self.path(k)[s]).next_up(),
            Rule::Snapshot => self.since_snapshot[k * self.spheres + s],
            Rule::GlobalLedger => unreachable!("handled below"),
        };
        match rule {
            Rule::GlobalLedger => covers(fact.clearance, (self.global[now] - self.global[k]).next_up()),
            // A clear segment constrains every sphere; a blocked one needs one continuing witness.
            _ if fact.visible => {
                (0..self.spheres).all(|s| fact.per_sphere[s] > 0.0 && covers(fact.per_sphere[s], rho(s)))
            }
            _ => (0..self.spheres).any(|s| fact.per_sphere[s] < 0.0 && covers(fact.per_sphere[s], rho(s))),
        }
    }
}

/// Known-path lifetime (C3): a fact of margin `m` stays valid for `tau < m / v` under a speed
/// (plus radius-change rate) bound `v`; returned rounded down.
pub fn lifetime(margin: f64, speed_bound: f64) -> f64 {
    if speed_bound <= 0.0 { f64::INFINITY } else { (margin.abs().next_down() / speed_bound.next_up()).next_down() }
}
