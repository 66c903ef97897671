//! World memory and screen history (paper §6.1, §19.7).
//!
//! World memory is sparse: one record per (receiver, emitter) term ever observed, holding the
//! exact visibility seen last and the trust epoch it was accepted in. Nothing else is stored:
//! unoccluded contributions, albedo and intensities belong to the engine and are recomputed
//! when needed. A record is *trusted* iff its epoch is the memory's current epoch; revoking
//! the epoch (the contradiction guard) distrusts every record at once while keeping the values
//! as fallible controls.

use std::collections::HashMap;

use datagen::scene::EMITTERS;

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

/// Persistent, sparse world memory with trust epochs.
#[derive(Clone, Debug, Default)]
pub struct WorldMemory {
    records: HashMap<TermKey, Record>,
    epoch: u32,
}

impl WorldMemory {
    pub fn get(&self, k: TermKey) -> Option<Record> {
        self.records.get(&k).copied()
    }
    /// A record accepted in the current trust epoch.
    pub fn trusted(&self, k: TermKey) -> Option<bool> {
        self.records.get(&k).filter(|r| r.epoch == self.epoch).map(|r| r.visible)
    }
    /// Would this fresh observation contradict a trusted record?
    pub fn contradicts(&self, k: TermKey, visible: bool) -> bool {
        self.trusted(k).is_some_and(|v| v != visible)
    }
    /// Accept an exact observation in the current epoch.
    pub fn commit(&mut self, k: TermKey, visible: bool) {
        self.records.insert(k, Record { visible, epoch: self.epoch });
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
    /// Payload bytes: key + value + epoch per record (hash-table overhead excluded).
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
