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

/// The motion record of a scene: path ledgers (global and per sphere, rounded up as they are
/// accumulated) and the geometry snapshot of every frame that made facts.
#[derive(Clone, Debug)]
pub struct Ledger {
    global: f64,
    per_sphere: Vec<f64>,
    current: Vec<Sphere>,
    snapshots: Vec<Vec<Sphere>>,
    /// Guard relative to the scene scale (PROTOCOL §4: a small positive margin).
    guard: f64,
}

/// A stored exact fact about one segment.
#[derive(Clone, Debug, PartialEq)]
pub struct Fact {
    pub visible: bool,
    pub clearance: f64,
    /// Each sphere's own clearance `dist(c_s, S) - r_s` at record time.
    pub per_sphere: Vec<f64>,
    pub global_at: f64,
    pub per_sphere_at: Vec<f64>,
    pub snapshot: usize,
}

/// `|Δc| + |Δr|` of one sphere, rounded up.
fn sphere_motion(a: &Sphere, b: &Sphere) -> f64 {
    ((a.center - b.center).length().next_up() + (a.radius - b.radius).abs()).next_up()
}

impl Ledger {
    /// A ledger at the initial geometry; `scale` sets the guard (`1e-9 * scale`, C3 numerics).
    pub fn new(spheres: &[Sphere], scale: f64) -> Self {
        Ledger {
            global: 0.0,
            per_sphere: vec![0.0; spheres.len()],
            current: spheres.to_vec(),
            snapshots: vec![spheres.to_vec()],
            guard: 1e-9 * scale,
        }
    }

    /// Advance to the next frame's announced geometry (same sphere identities).
    pub fn advance(&mut self, spheres: &[Sphere]) {
        assert_eq!(spheres.len(), self.current.len(), "births and removals need invalidation, not a ledger");
        let mut step = 0.0f64;
        for (k, (a, b)) in self.current.iter().zip(spheres).enumerate() {
            let d = sphere_motion(a, b);
            self.per_sphere[k] = (self.per_sphere[k] + d).next_up();
            step = step.max(d);
        }
        self.global = (self.global + step).next_up();
        self.current = spheres.to_vec();
        self.snapshots.push(spheres.to_vec());
    }

    pub fn global(&self) -> f64 {
        self.global
    }
    pub fn current(&self) -> &[Sphere] {
        &self.current
    }

    /// Trace the segment at the current geometry and record the fact.
    pub fn record(&self, p: DVec3, l: DVec3) -> Fact {
        let seg = Segment::new(p, l);
        let per_sphere: Vec<f64> = self.current.iter().map(|s| seg.distance(s.center) - s.radius).collect();
        let clearance = seg.clearance(&self.current);
        Fact {
            visible: datagen::oracle::visible_from_clearance(clearance),
            clearance,
            per_sphere,
            global_at: self.global,
            per_sphere_at: self.per_sphere.clone(),
            snapshot: self.snapshots.len() - 1,
        }
    }

    /// Is `fact` still the true answer for its segment moved by at most `eta` (0 for the same
    /// endpoints)? Conservative: margins rounded down, motion rounded up, plus the guard.
    pub fn valid(&self, fact: &Fact, eta: f64, rule: Rule) -> bool {
        if fact.clearance.is_nan() {
            return false; // broken geometry is never certified
        }
        let covers = |margin: f64, rho: f64| margin.abs().next_down() > (rho + eta).next_up() + self.guard;
        // Identical geometry and endpoints allow direct reuse even with zero margin, but each
        // rule can only see identity through its own bookkeeping: the path ledgers know that
        // nothing moved since the record, the snapshot rule compares the geometries themselves.
        let unmoved = match rule {
            Rule::GlobalLedger => self.global == fact.global_at,
            Rule::PerSphere => self.per_sphere == fact.per_sphere_at,
            Rule::Snapshot => self.snapshots[fact.snapshot] == self.current,
        };
        if eta == 0.0 && unmoved {
            return true;
        }
        // Motion bound of sphere k since the fact was made, per rule.
        let then = &self.snapshots[fact.snapshot];
        let rho = |k: usize| match rule {
            Rule::PerSphere => (self.per_sphere[k] - fact.per_sphere_at[k]).next_up(),
            Rule::Snapshot => sphere_motion(&then[k], &self.current[k]),
            Rule::GlobalLedger => unreachable!("handled below"),
        };
        match rule {
            Rule::GlobalLedger => covers(fact.clearance, (self.global - fact.global_at).next_up()),
            // A clear segment constrains every sphere; a blocked one needs one continuing witness.
            _ if fact.visible => {
                (0..self.current.len()).all(|k| fact.per_sphere[k] > 0.0 && covers(fact.per_sphere[k], rho(k)))
            }
            _ => (0..self.current.len()).any(|k| fact.per_sphere[k] < 0.0 && covers(fact.per_sphere[k], rho(k))),
        }
    }
}

/// Known-path lifetime (C3): a fact of margin `m` stays valid for `tau < m / v` under a speed
/// (plus radius-change rate) bound `v`; returned rounded down.
pub fn lifetime(margin: f64, speed_bound: f64) -> f64 {
    if speed_bound <= 0.0 { f64::INFINITY } else { (margin.abs().next_down() / speed_bound.next_up()).next_down() }
}
