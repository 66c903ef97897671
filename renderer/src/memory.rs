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

/// Slots of the receivers touched so far: one block of 36 per receiver, allocated on first use.
#[derive(Clone, Debug)]
pub struct Blocks<T: Copy> {
    blocks: HashMap<u32, Box<[Option<T>; EMITTERS]>>,
    len: usize,
}

impl<T: Copy> Default for Blocks<T> {
    fn default() -> Self {
        Blocks { blocks: HashMap::default(), len: 0 }
    }
}

impl<T: Copy> Blocks<T> {
    fn split(k: TermKey) -> (u32, usize) {
        (k / EMITTERS as u32, k as usize % EMITTERS)
    }
    pub fn get(&self, k: TermKey) -> Option<&T> {
        let (r, j) = Self::split(k);
        self.blocks.get(&r)?[j].as_ref()
    }
    /// The 36 slots of one receiver (None if it was never touched).
    pub fn receiver(&self, receiver: usize) -> Option<&[Option<T>; EMITTERS]> {
        self.blocks.get(&(receiver as u32)).map(|b| &**b)
    }
    /// Insert `fresh` or update the slot in place.
    pub fn upsert(&mut self, k: TermKey, fresh: T, update: impl FnOnce(&mut T)) {
        let (r, j) = Self::split(k);
        let slot = &mut self.blocks.entry(r).or_insert_with(|| Box::new([None; EMITTERS]))[j];
        match slot {
            Some(v) => update(v),
            None => {
                *slot = Some(fresh);
                self.len += 1;
            }
        }
    }
    /// Terms stored.
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn clear(&mut self) {
        self.blocks.clear();
        self.len = 0;
    }
}

/// Persistent, sparse world memory with trust epochs.
#[derive(Clone, Debug, Default)]
pub struct WorldMemory {
    records: Blocks<Record>,
    epoch: u32,
}

/// The certified methods' memory: the facts of every term ever traced (`FactSlot`: the
/// newest fact and one older at another geometry).
pub type FactStore = Blocks<crate::certificate::FactSlot>;

impl WorldMemory {
    pub fn get(&self, k: TermKey) -> Option<Record> {
        self.records.get(k).copied()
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
