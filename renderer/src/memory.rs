//! World memory, the certified fact store, and screen history (paper §6.1, §19.7, §19.9).
//!
//! Both memories are sparse at receiver granularity: a receiver gets one contiguous block of
//! 36 term slots the first time any of its terms is observed, so a receiver's batch reads one
//! cache-resident block instead of 36 scattered hash entries. World memory holds one record per
//! (receiver, emitter) term ever observed, holding the
//! exact visibility seen last and the trust epoch it was accepted in. Nothing else is stored:
//! unoccluded contributions, albedo and intensities belong to the engine and are recomputed
//! when needed. A record is *trusted* iff its epoch is the memory's current epoch; revoking
//! the epoch (the contradiction guard) distrusts every record at once while keeping the values
//! as fallible controls.

use datagen::scene::EMITTERS;
use rustc_hash::FxHashMap as HashMap;

use crate::certificate::{Fact, FactSlot, Ledger, NO_SPHERE, Rule, SphereExpiries, SphereMargins, TRACKED};

/// Key of a term: `receiver * 36 + emitter`.
pub type TermKey = u32;

pub fn key(receiver: usize, emitter: usize) -> TermKey {
    (receiver * EMITTERS + emitter) as TermKey
}

/// What memory knows of one term.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Record {
    pub visible: bool,
    pub epoch: u32,
}

/// One boxed block per receiver touched so far and the number of terms stored in them: the
/// bookkeeping both memories share.
#[derive(Clone, Debug)]
struct Receivers<B> {
    blocks: HashMap<u32, Box<B>>,
    len: usize,
}

impl<B> Default for Receivers<B> {
    fn default() -> Self {
        Receivers { blocks: HashMap::default(), len: 0 }
    }
}

/// `(receiver, emitter)` of a term key.
fn split(k: TermKey) -> (u32, usize) {
    (k / EMITTERS as u32, k as usize % EMITTERS)
}

impl<B> Receivers<B> {
    fn receiver(&self, receiver: usize) -> Option<&B> {
        self.blocks.get(&(receiver as u32)).map(|b| &**b)
    }
    /// The block of receiver `r`, made by `empty` on first use.
    fn block_mut(&mut self, r: u32, empty: impl FnOnce() -> B) -> &mut B {
        self.blocks.entry(r).or_insert_with(|| Box::new(empty()))
    }
    fn clear(&mut self) {
        self.blocks.clear();
        self.len = 0;
    }
}

/// Slots of the receivers touched so far: one block of 36 per receiver, allocated on first use.
#[derive(Clone, Debug)]
pub struct Blocks<T: Copy>(Receivers<[Option<T>; EMITTERS]>);

impl<T: Copy> Default for Blocks<T> {
    fn default() -> Self {
        Blocks(Receivers::default())
    }
}

impl<T: Copy> Blocks<T> {
    pub fn get(&self, k: TermKey) -> Option<&T> {
        let (r, j) = split(k);
        self.0.receiver(r as usize)?[j].as_ref()
    }
    /// The 36 slots of one receiver (None if it was never touched).
    pub fn receiver(&self, receiver: usize) -> Option<&[Option<T>; EMITTERS]> {
        self.0.receiver(receiver)
    }
    /// Insert `fresh` or update the slot in place.
    pub fn upsert(&mut self, k: TermKey, fresh: T, update: impl FnOnce(&mut T)) {
        let (r, j) = split(k);
        let slot = &mut self.0.block_mut(r, || [None; EMITTERS])[j];
        let added = match slot {
            Some(v) => {
                update(v);
                false
            }
            None => {
                *slot = Some(fresh);
                true
            }
        };
        self.0.len += added as usize;
    }
    /// Terms stored.
    pub fn len(&self) -> usize {
        self.0.len
    }
    pub fn is_empty(&self) -> bool {
        self.0.len == 0
    }
    pub fn clear(&mut self) {
        self.0.clear();
    }
}

/// Persistent, sparse world memory with trust epochs.
#[derive(Clone, Debug, Default)]
pub struct WorldMemory {
    records: Blocks<Record>,
    epoch: u32,
}

/// One receiver's facts, laid out by field: a check under the global ledger reads 12 bytes
/// per term (expiry, geometry), so a receiver's batch touches a few cache lines. What only
/// the per-sphere or snapshot rule reads is kept only for them.
#[derive(Clone, Debug)]
pub struct FactBlock {
    present: u64,
    /// Terms whose `previous` is set (so a miss never touches the cold array).
    has_previous: u64,
    visible: u64,
    geometry: [u32; EMITTERS],
    expiry: [f64; EMITTERS],
    /// Per-sphere rule only.
    sphere_expiry: Option<Box<[SphereExpiries; EMITTERS]>>,
    /// Snapshot rule only: the overall clearance and the tracked spheres' certified margins.
    margins: Option<Box<[(f64, SphereMargins); EMITTERS]>>,
    /// Snapshot rule only: the fact before the newest, made at another geometry.
    previous: Option<Box<[Option<Fact>; EMITTERS]>>,
}

/// Fields a store did not keep: NaN never certifies anything.
const UNKNOWN_EXPIRIES: SphereExpiries =
    SphereExpiries { spheres: [NO_SPHERE; TRACKED], expiry: [f64::NAN; TRACKED], rest: f64::NAN };
const UNKNOWN_MARGINS: SphereMargins =
    SphereMargins { spheres: [NO_SPHERE; TRACKED], margin: [f64::NAN; TRACKED], rest: f64::NAN };

impl FactBlock {
    fn empty(rule: Option<Rule>, margins: bool) -> Self {
        FactBlock {
            present: 0,
            has_previous: 0,
            visible: 0,
            geometry: [0; EMITTERS],
            expiry: [f64::NAN; EMITTERS],
            sphere_expiry: (rule == Some(Rule::PerSphere)).then(|| Box::new([UNKNOWN_EXPIRIES; EMITTERS])),
            margins: (margins || rule == Some(Rule::Snapshot))
                .then(|| Box::new([(f64::NAN, UNKNOWN_MARGINS); EMITTERS])),
            previous: (rule == Some(Rule::Snapshot)).then(|| Box::new([None; EMITTERS])),
        }
    }
    fn has(&self, j: usize) -> bool {
        self.present >> j & 1 == 1
    }
    fn bit(&self, j: usize) -> bool {
        self.visible >> j & 1 == 1
    }
    /// The term's facts as a [`FactSlot`] (fields this store does not keep are NaN).
    pub fn slot(&self, j: usize) -> Option<FactSlot> {
        let (clearance, margins) = self.margins.as_ref().map_or((f64::NAN, UNKNOWN_MARGINS), |m| m[j]);
        self.has(j).then(|| FactSlot {
            newest: Fact {
                visible: self.bit(j),
                clearance,
                margins,
                geometry: self.geometry[j],
                expiry: self.expiry[j],
                sphere_expiry: self.sphere_expiry.as_ref().map_or(UNKNOWN_EXPIRIES, |e| e[j]),
            },
            previous: self.previous.as_ref().and_then(|p| p[j]),
        })
    }
    /// The newest fact's clearance and ledger entry, where the store keeps margins (evidence for
    /// the counterfactual control).
    pub fn newest_evidence(&self, j: usize) -> Option<(bool, f64, u32)> {
        let m = self.margins.as_ref()?;
        self.has(j).then(|| (self.bit(j), m[j].0, self.geometry[j]))
    }
    /// The newest stored visibility, valid or not (global reset, the unsafe control).
    pub fn newest_visible(&self, j: usize) -> Option<bool> {
        self.has(j).then(|| self.bit(j))
    }
    /// [`FactSlot::certified`] (same endpoints), reading the newest fact's fields in place.
    #[inline]
    pub fn certified(&self, j: usize, ledger: &Ledger, rule: Rule) -> Option<bool> {
        if !self.has(j) {
            return None;
        }
        let (v, g) = (self.bit(j), self.geometry[j]);
        let ok = match rule {
            Rule::GlobalLedger => ledger.global_valid(self.expiry[j], g, 0.0),
            Rule::PerSphere => {
                ledger.per_sphere_valid(v, self.sphere_expiry.as_ref().map_or(&UNKNOWN_EXPIRIES, |e| &e[j]), g, 0.0)
            }
            Rule::Snapshot => {
                let (c, m) = self.margins.as_ref().map_or((f64::NAN, UNKNOWN_MARGINS), |m| m[j]);
                ledger.snapshot_valid(v, c, &m, g, 0.0)
            }
        };
        if ok {
            return Some(v);
        }
        if self.has_previous >> j & 1 == 0 {
            return None;
        }
        self.previous.as_ref()?[j].filter(|f| ledger.valid(f, 0.0, rule)).map(|f| f.visible)
    }
    /// [`FactBlock::certified`] for all 36 terms at once (one pass over the block).
    pub fn certify_all(&self, ledger: &Ledger, rule: Rule) -> [Option<bool>; EMITTERS] {
        if rule != Rule::GlobalLedger {
            return std::array::from_fn(|j| self.certified(j, ledger, rule));
        }
        // The global ledger's check (`Ledger::global_valid` at eta = 0) as a bitmask over the
        // block, branch-free: the ledger side is the same for every term, so it is computed
        // once. Terms that fail and have an older fact take the general path.
        let (bound, now) = (ledger.global().next_up(), ledger.geometry());
        let mut ok = 0u64;
        for j in 0..EMITTERS {
            let (e, g) = (self.expiry[j], self.geometry[j]);
            ok |= ((bound < e) as u64 | ((g == now) & !e.is_nan()) as u64) << j;
        }
        ok &= self.present;
        std::array::from_fn(|j| {
            if ok >> j & 1 == 1 {
                Some(self.bit(j))
            } else if self.has_previous >> j & 1 == 1 {
                self.certified(j, ledger, rule)
            } else {
                None
            }
        })
    }
    fn set(&mut self, j: usize, slot: FactSlot) {
        let f = slot.newest;
        self.present |= 1 << j;
        self.visible = (self.visible & !(1 << j)) | ((f.visible as u64) << j);
        self.geometry[j] = f.geometry;
        self.expiry[j] = f.expiry;
        if let Some(e) = &mut self.sphere_expiry {
            e[j] = f.sphere_expiry;
        }
        if let Some(m) = &mut self.margins {
            m[j] = (f.clearance, f.margins);
        }
        let keep = match &mut self.previous {
            Some(p) => {
                p[j] = slot.previous;
                slot.previous.is_some()
            }
            None => false,
        };
        self.has_previous = (self.has_previous & !(1 << j)) | ((keep as u64) << j);
    }
}

/// The certified methods' memory: the facts of every term ever traced (per term a
/// [`FactSlot`]: the newest fact and, for the snapshot rule, one older at another geometry),
/// one [`FactBlock`] per touched receiver.
///
/// Only the snapshot rule keeps the older fact. Under a path ledger it can never be valid when
/// the newest is not: by C3 the newer margin is at least the older one minus the motion
/// between them, which the ledger already charged, so keeping it would cost memory and reads
/// for nothing. Per-sphere clearances are kept only for the rules that read them.
#[derive(Clone, Debug, Default)]
pub struct FactStore {
    terms: Receivers<FactBlock>,
    rule: Option<Rule>,
    margins: bool,
}

impl FactStore {
    /// A store for facts checked under `rule` (None: stored values are used without a rule).
    pub fn new(rule: Option<Rule>) -> Self {
        FactStore { rule, ..FactStore::default() }
    }
    /// As [`FactStore::new`], also keeping every fact's clearance.
    pub fn with_margins(rule: Option<Rule>) -> Self {
        FactStore { rule, margins: true, ..FactStore::default() }
    }
    pub fn receiver(&self, receiver: usize) -> Option<&FactBlock> {
        self.terms.receiver(receiver)
    }
    /// Record a new fact for term `k` (superseding as [`FactSlot::push`] does).
    pub fn commit(&mut self, k: TermKey, f: Fact) {
        let (r, j) = split(k);
        let (rule, margins) = (self.rule, self.margins);
        let block = self.terms.block_mut(r, || FactBlock::empty(rule, margins));
        let (slot, fresh) = match block.slot(j) {
            Some(mut s) => {
                s.push(f);
                (s, false)
            }
            None => (FactSlot::new(f), true),
        };
        block.set(j, slot);
        self.terms.len += fresh as usize;
    }
    /// Terms stored.
    pub fn len(&self) -> usize {
        self.terms.len
    }
    pub fn is_empty(&self) -> bool {
        self.terms.len == 0
    }
    pub fn clear(&mut self) {
        self.terms.clear();
    }
}

impl WorldMemory {
    pub fn get(&self, k: TermKey) -> Option<Record> {
        self.records.get(k).copied()
    }
    /// The 36 records of one receiver, read once per receiver by the methods.
    pub fn receiver(&self, receiver: usize) -> Option<&[Option<Record>; EMITTERS]> {
        self.records.receiver(receiver)
    }
    /// Is `r` accepted in the current trust epoch?
    pub fn is_trusted(&self, r: &Record) -> bool {
        r.epoch == self.epoch
    }
    /// A record accepted in the current trust epoch.
    pub fn trusted(&self, k: TermKey) -> Option<bool> {
        self.records.get(k).filter(|r| r.epoch == self.epoch).map(|r| r.visible)
    }
    /// Would this fresh observation contradict a trusted record?
    pub fn contradicts(&self, k: TermKey, visible: bool) -> bool {
        self.trusted(k).is_some_and(|v| v != visible)
    }
    /// Accept an exact observation in the current epoch.
    pub fn commit(&mut self, k: TermKey, visible: bool) {
        let r = Record { visible, epoch: self.epoch };
        self.records.upsert(k, r, |old| *old = r);
    }
    /// The guard: distrust every record (values stay as controls).
    pub fn revoke(&mut self) {
        self.epoch += 1;
    }
    pub fn epoch(&self) -> u32 {
        self.epoch
    }
    pub fn len(&self) -> usize {
        self.records.len()
    }
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
    /// Payload bytes: key + value + epoch per record (block and hash-table overhead excluded).
    pub fn payload_bytes(&self) -> usize {
        self.records.len() * (std::mem::size_of::<TermKey>() + 1 + std::mem::size_of::<u32>())
    }
}

/// Screen-space history: the terms observed in the previous frame only.
#[derive(Clone, Debug, Default)]
pub struct ScreenHistory {
    previous: HashMap<TermKey, bool>,
    current: HashMap<TermKey, bool>,
}

impl ScreenHistory {
    pub fn get(&self, k: TermKey) -> Option<bool> {
        self.previous.get(&k).copied()
    }
    pub fn record(&mut self, k: TermKey, visible: bool) {
        self.current.insert(k, visible);
    }
    /// End of frame: this frame's observations become the history of the next.
    pub fn end_frame(&mut self) {
        self.previous = std::mem::take(&mut self.current);
    }
    /// A gap without this viewport on screen: nothing survives.
    pub fn clear(&mut self) {
        self.previous.clear();
        self.current.clear();
    }
}
