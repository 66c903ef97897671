//! World memory, the certified fact store, and screen history (paper §6.1, §19.7, §19.9).
//!
//! Both memories are sparse at receiver granularity: a receiver gets one contiguous block of
//! term slots (one per emitter, grown to the highest emitter observed) the first time any of
//! its terms is observed, so a receiver's batch reads one cache-resident block instead of a
//! hash entry per emitter; the receivers' blocks are found by receiver id in a dense table
//! (hashed only past any scene's receiver count). A store told the scene's emitter count
//! (`sized_for`) bounds its blocks' growth by it (a world memory's blocks are then allocated
//! once); a slot past the end of a block is simply unknown. A frame's commit grows a block at
//! most once, for the highest emitter among its receiver's new facts. A renderer's fact store
//! gets every receiver's whole block at set-up instead (`FactStore::reserve`), so its frames
//! neither allocate nor grow blocks; an empty block reads as no block. A certificate store's new facts
//! wait for their commit in its own [`PendingFacts`], holding only what it keeps. World memory holds one record per
//! (receiver, emitter) term ever observed, holding the exact visibility seen last and the trust
//! epoch it was accepted in. Nothing else is stored:
//! unoccluded contributions, albedo and intensities belong to the engine and are recomputed
//! when needed. A record is *trusted* iff its epoch is the memory's current epoch; revoking
//! the epoch (the contradiction guard) distrusts every record at once while keeping the values
//! as fallible controls.

use rustc_hash::FxHashMap as HashMap;

use crate::certificate::{Fact, FactFields, FactSlot, Ledger, LedgerFact, Rule, SphereExpiries, SphereMargins};

/// One block's global-ledger check: its hot fields and the ledger side, the same for every term.
struct GlobalCheck<'a> {
    flags: &'a [u8],
    expiry: &'a [f64],
    geometry: &'a [u32],
    /// `(B_t + 0)↑`, what a fact's expiry must exceed.
    bound: f64,
    /// The current ledger entry (a fact made at it is reused even with zero margin).
    now: u32,
}

/// [`FactBlock::certify_into`]'s check of every stored term into `dst` (`dst.len()` terms), as
/// vector lanes where the CPU has AVX2 (the answers are comparisons: the same on every
/// kernel). Returns whether a failing term has an older fact.
fn global_check(c: GlobalCheck<'_>, dst: &mut [Option<bool>]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if datagen::simd::Kernel::detect() != datagen::simd::Kernel::Portable {
        // SAFETY: `Kernel::detect` found AVX2 (or AVX-512, which implies it).
        return unsafe { global_check_avx2(c, dst) };
    }
    global_check_lanes(c, dst)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn global_check_avx2(c: GlobalCheck<'_>, dst: &mut [Option<bool>]) -> bool {
    global_check_lanes(c, dst)
}

/// The check, written once and inlined into each kernel: branch-free per term, a select into
/// place, the "has an older fact" flags or-ed as bytes (the shape the compiler vectorises).
#[inline(always)]
fn global_check_lanes(c: GlobalCheck<'_>, dst: &mut [Option<bool>]) -> bool {
    let n = dst.len();
    let (flags, expiry, geometry) = (&c.flags[..n], &c.expiry[..n], &c.geometry[..n]);
    let mut older = 0u8;
    for j in 0..n {
        let (f, e, g) = (flags[j], expiry[j], geometry[j]);
        let ok = (f & PRESENT != 0) & ((c.bound < e) | ((g == c.now) & !e.is_nan()));
        dst[j] = if ok { Some(f & VISIBLE != 0) } else { None };
        older |= if ok { 0 } else { f };
    }
    older & HAS_PREVIOUS != 0
}

/// Key of a term: its receiver and emitter (any counts up to `u32::MAX` each).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TermKey {
    pub receiver: u32,
    pub emitter: u32,
}

pub fn key(receiver: usize, emitter: usize) -> TermKey {
    debug_assert!(receiver <= u32::MAX as usize && emitter <= u32::MAX as usize);
    TermKey { receiver: receiver as u32, emitter: emitter as u32 }
}

/// What memory knows of one term: the visibility observed and the trust epoch it was accepted
/// in, packed into four non-zero bytes (`(epoch + 1) << 1 | visible`), so an `Option<Record>`
/// slot is four bytes too (a `(bool, u32)` pair took eight): a world memory's blocks, and the
/// fresh memory a cold frame faults in for them, are half the size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Record(std::num::NonZeroU32);

impl Record {
    /// The largest epoch a record holds: [`WorldMemory::revoke`] starts over below it.
    pub const MAX_EPOCH: u32 = (1 << 31) - 2;

    /// `epoch` at most [`Record::MAX_EPOCH`] (larger ones are held as it).
    #[inline]
    pub fn new(visible: bool, epoch: u32) -> Record {
        let bits = ((epoch.min(Self::MAX_EPOCH) + 1) << 1) | visible as u32;
        Record(std::num::NonZeroU32::new(bits).expect("(epoch + 1) << 1 is never 0"))
    }
    #[inline]
    pub fn visible(self) -> bool {
        self.0.get() & 1 != 0
    }
    #[inline]
    pub fn epoch(self) -> u32 {
        (self.0.get() >> 1) - 1
    }
}

/// One block per receiver touched so far and the number of terms stored in them: the
/// bookkeeping both memories share. Receivers below [`DENSE_RECEIVERS`] (every receiver of any
/// scene) are a table indexed by receiver id, so a frame's blocks can be borrowed disjointly
/// and committed in parallel without hashing; other ids (this type takes any `u32`) go to a
/// hash table, so a stray huge id costs one entry, not a table up to it. Blocks sit in the
/// table itself, not boxed: one pointer chase and one pointer a receiver fewer (the time saved
/// was within this machine's noise; the bytes are in docs/BENCHMARKS.md, "Memory per stored
/// fact").
#[derive(Clone, Debug)]
struct Receivers<B> {
    /// Block of receiver `r < DENSE_RECEIVERS` at index `r`, grown to the highest one touched.
    dense: Vec<Option<B>>,
    sparse: HashMap<u32, B>,
    len: usize,
}

/// Receiver ids kept in the dense table: the most receivers a scene can have.
const DENSE_RECEIVERS: usize = datagen::scene::MAX_RECEIVERS;

impl<B> Default for Receivers<B> {
    fn default() -> Self {
        Receivers { dense: Vec::new(), sparse: HashMap::default(), len: 0 }
    }
}

/// `(receiver, emitter)` of a term key.
fn split(k: TermKey) -> (u32, usize) {
    (k.receiver, k.emitter as usize)
}

/// Heap bytes of a hash table with `capacity` entries of `(K, V)`: hashbrown keeps one control
/// byte per bucket and at least 8 buckets per 7 entries (its load factor), so this is a lower
/// bound of what the allocator holds, within a factor 8/7 of the buckets.
fn hash_table_bytes<K, V>(capacity: usize) -> usize {
    if capacity == 0 { 0 } else { capacity.div_ceil(7) * 8 * (std::mem::size_of::<(K, V)>() + 1) }
}

/// Heap bytes of a vector's allocation.
fn vec_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

impl<B> Receivers<B> {
    fn receiver(&self, receiver: usize) -> Option<&B> {
        if receiver < DENSE_RECEIVERS {
            self.dense.get(receiver).and_then(Option::as_ref)
        } else {
            self.sparse.get(&(receiver as u32))
        }
    }
    /// The block of receiver `r`, made by `empty` on first use.
    fn block_mut(&mut self, r: u32, empty: impl FnOnce() -> B) -> &mut B {
        let i = r as usize;
        if i < DENSE_RECEIVERS {
            if self.dense.len() <= i {
                self.dense.resize_with(i + 1, || None);
            }
            self.dense[i].get_or_insert_with(empty)
        } else {
            self.sparse.entry(r).or_insert_with(empty)
        }
    }
    /// Heap bytes: the receiver tables (a block per dense slot, touched or not; hashbrown: a
    /// key, a block and a control byte per bucket) plus what `block_heap` says each block owns.
    fn heap_bytes(&self, block_heap: impl Fn(&B) -> usize) -> usize {
        vec_bytes(&self.dense)
            + hash_table_bytes::<u32, B>(self.sparse.capacity())
            + self.dense.iter().flatten().map(&block_heap).sum::<usize>()
            + self.sparse.values().map(&block_heap).sum::<usize>()
    }
    fn clear(&mut self) {
        self.dense.clear();
        self.sparse.clear();
        self.len = 0;
    }

    /// Apply a frame's items to their receivers' blocks: the same blocks as `apply` to each
    /// item in order (`apply` returns whether the item added a term). The frame comes as the
    /// vectors its tiles made, in order (joining them into one would be a serial copy of every
    /// item). A large frame's items come in runs of one receiver, receivers ascending across
    /// the tiles (a frame's receivers are distinct), so the tiles are applied in parallel, one
    /// task per tile, in one pass; items within a run keep their order, which is all a block
    /// depends on. Any other order, or a frame of one tile, is applied serially, to the same
    /// result.
    ///
    /// Why this shape (measured on the 65,536-receiver grid, docs/BENCHMARKS.md): one parallel
    /// call per tile lasts about a millisecond, too short for the second thread to join in
    /// (no speedup at all); and each tile's items are dropped by the task that applied them,
    /// so a cold frame's new blocks reuse that memory instead of faulting in fresh pages
    /// (holding every tile's items to the end cost a tenth of the cold frame).
    fn apply_frame<T: Send + Sync>(
        &mut self,
        tiles: Vec<Vec<(TermKey, T)>>,
        empty: impl Fn() -> B + Sync,
        reserve: impl Fn(&mut B, usize) + Sync,
        apply: impl Fn(&mut B, usize, &T) -> bool + Sync,
    ) where
        B: Send,
    {
        /// Below this many items the parallel bookkeeping costs more than it saves.
        const PARALLEL_ITEMS: usize = 1 << 13;
        use rayon::prelude::*;
        // Each tile's runs: (receiver, its items within the tile). Found in parallel for a
        // large frame: this pass over every item (a cold frame's 2.4 million at 65,536
        // receivers) and the slot pass below took 2.4-3.8 ms of that frame's commit, serially,
        // in front of the parallel apply (temporary timers, docs/BENCHMARKS.md).
        let tile_runs = |tile: &Vec<(TermKey, T)>| {
            let mut runs: Vec<(u32, std::ops::Range<usize>)> = Vec::new();
            for (at, (k, _)) in tile.iter().enumerate() {
                match runs.last_mut() {
                    Some((r, range)) if *r == k.receiver => range.end = at + 1,
                    _ => runs.push((k.receiver, at..at + 1)),
                }
            }
            runs
        };
        let items: usize = tiles.iter().map(Vec::len).sum();
        let runs: Vec<Vec<(u32, std::ops::Range<usize>)>> = if tiles.len() >= 2 && items >= PARALLEL_ITEMS {
            tiles.par_iter().map(tile_runs).collect()
        } else {
            tiles.iter().map(tile_runs).collect()
        };
        let receivers = || runs.iter().flatten().map(|(r, _)| *r);
        let ascending = receivers().zip(receivers().skip(1)).all(|(a, b)| a < b);
        let first = runs.iter().find_map(|r| r.first()).map(|(r, _)| *r);
        let last = runs.iter().rev().find_map(|r| r.last()).map(|(r, _)| *r);
        let dense = last.is_some_and(|r| (r as usize) < DENSE_RECEIVERS);
        // A run's block is made room for once, for its highest emitter (a cold frame's block is
        // then one allocation, not one per growth).
        let apply_run = |block: &mut B, run: &[(TermKey, T)]| {
            reserve(block, run.iter().map(|(k, _)| k.emitter as usize).max().unwrap_or(0));
            run.iter().filter(|(k, v)| apply(block, k.emitter as usize, v)).count()
        };
        if tiles.len() < 2 || items < PARALLEL_ITEMS || !ascending || !dense {
            for (tile, runs) in tiles.iter().zip(&runs) {
                for (r, range) in runs {
                    let added = apply_run(self.block_mut(*r, &empty), &tile[range.clone()]);
                    self.len += added;
                }
            }
            return;
        }
        let (first, top) = (first.unwrap_or(0) as usize, last.unwrap_or(0) as usize + 1);
        if self.dense.len() < top {
            self.dense.resize_with(top, || None);
        }
        // Each tile with its receivers' slots, by one pass over the frame's part of the table
        // (runs ascend). A new block is made where it is filled.
        let mut slots = (first..).zip(&mut self.dense[first..top]);
        let mut work = Vec::with_capacity(tiles.len());
        for (tile, runs) in tiles.into_iter().zip(runs) {
            let slotted: Vec<_> = runs
                .into_iter()
                .map(|(r, range)| {
                    let slot =
                        slots.find_map(|(i, s)| (i == r as usize).then_some(s)).expect("runs ascend below `top`");
                    (slot, range)
                })
                .collect();
            work.push((tile, slotted));
        }
        let added: usize = work
            .into_par_iter()
            .map(|(tile, slotted)| {
                let mut added = 0;
                for (slot, range) in slotted {
                    added += apply_run(slot.get_or_insert_with(&empty), &tile[range]);
                }
                // `tile` is dropped here, by the task that applied it.
                added
            })
            .sum();
        self.len += added;
    }
}

/// Slots of the receivers touched so far: one block per receiver, allocated on first use and
/// grown to the highest emitter stored.
#[derive(Debug)]
pub struct Blocks<T: Copy> {
    slots: Receivers<Vec<Option<T>>>,
    /// The scene's emitter count where known (0: unknown; [`Blocks::sized_for`]).
    emitters: usize,
}

/// A copy whose blocks keep their capacity, so a frame rendered from a copy grows them as it
/// would the original's. Why: the benches time batches on copies of a method's state, and a
/// derived copy held only each block's stored slots, so every warm frame of the v2 guard (which
/// adds a receiver's newly traced emitters) reallocated every block it grew, work the real
/// frame never does, since a block's first allocation holds every emitter. On the
/// 65,536-receiver grid the copies' commit took 2.3-5.5 ms on one thread and 5.7-12.3 ms on
/// two, the render's own 0.9-1.2 ms (docs/trials/2026-12-25-frame-speedup/).
impl<T: Copy> Clone for Blocks<T> {
    fn clone(&self) -> Self {
        let keep = |b: &Vec<Option<T>>| {
            let mut copy = Vec::with_capacity(b.capacity());
            copy.extend_from_slice(b);
            copy
        };
        let Receivers { dense, sparse, len } = &self.slots;
        let slots = Receivers {
            dense: dense.iter().map(|b| b.as_ref().map(keep)).collect(),
            sparse: sparse.iter().map(|(&r, b)| (r, keep(b))).collect(),
            len: *len,
        };
        Blocks { slots, emitters: self.emitters }
    }
}

impl<T: Copy> Default for Blocks<T> {
    fn default() -> Self {
        Blocks { slots: Receivers::default(), emitters: 0 }
    }
}

impl<T: Copy> Blocks<T> {
    /// A block's first allocation holds `emitters` slots (the scene's emitter count), so it is
    /// never reallocated as higher emitters arrive; without it blocks grow by doubling. Only
    /// the slots up to the highest emitter stored are written (touched).
    pub fn sized_for(emitters: usize) -> Self {
        Blocks { emitters, ..Blocks::default() }
    }
    pub fn get(&self, k: TermKey) -> Option<&T> {
        let (r, j) = split(k);
        self.slots.receiver(r as usize)?.get(j)?.as_ref()
    }
    /// The slots of one receiver (None if it was never touched); slot `j` is emitter `j`, and
    /// emitters past the end were never stored.
    pub fn receiver(&self, receiver: usize) -> Option<&[Option<T>]> {
        self.slots.receiver(receiver).map(|b| b.as_slice())
    }
    /// Insert `fresh` or update the slot in place.
    pub fn upsert(&mut self, k: TermKey, fresh: T, update: impl FnOnce(&mut T)) {
        let (r, j) = split(k);
        let emitters = self.emitters;
        let added = upsert_slot(self.slots.block_mut(r, Vec::new), j, emitters, fresh, update);
        self.slots.len += added as usize;
    }
    /// A frame's upserts, given as its tiles' vectors in order: the same slots as
    /// [`Blocks::upsert`] of each in order (tiles in parallel for a large frame).
    fn upsert_frame<V: Send + Sync>(&mut self, items: Vec<Vec<(TermKey, V)>>, fresh: impl Fn(&V) -> T + Sync)
    where
        T: Send,
    {
        let emitters = self.emitters;
        // (A block's first allocation already holds every emitter where the count is known.)
        self.slots.apply_frame(
            items,
            Vec::new,
            |_, _| {},
            |block, j, v| {
                let r = fresh(v);
                upsert_slot(block, j, emitters, r, |old| *old = r)
            },
        );
    }
    /// Terms stored.
    pub fn len(&self) -> usize {
        self.slots.len
    }
    /// Heap bytes held (receiver table, blocks, slots).
    pub fn heap_bytes(&self) -> usize {
        self.slots.heap_bytes(vec_bytes)
    }
    pub fn is_empty(&self) -> bool {
        self.slots.len == 0
    }
    pub fn clear(&mut self) {
        self.slots.clear();
    }
}

/// Insert `fresh` at slot `j` of a block or update it in place; true if the slot was empty.
/// A block without room for `j` first reserves `emitters` slots where that covers `j`
/// ([`Blocks::sized_for`]).
fn upsert_slot<T: Copy>(
    block: &mut Vec<Option<T>>,
    j: usize,
    emitters: usize,
    fresh: T,
    update: impl FnOnce(&mut T),
) -> bool {
    if block.len() <= j {
        if block.capacity() <= j && emitters > j {
            block.reserve_exact(emitters - block.len());
        }
        block.resize(j + 1, None);
    }
    match &mut block[j] {
        Some(v) => {
            update(v);
            false
        }
        slot @ None => {
            *slot = Some(fresh);
            true
        }
    }
}

/// Persistent, sparse world memory with trust epochs.
#[derive(Clone, Debug, Default)]
pub struct WorldMemory {
    records: Blocks<Record>,
    epoch: u32,
}

/// One receiver's facts, laid out by field and indexed by emitter: a check under the global
/// ledger reads 13 bytes per term (flags, expiry, geometry), so a receiver's batch touches a
/// few cache lines. What only the per-sphere or snapshot rule reads is kept only for them.
/// Every field has the same length, at least the highest emitter stored plus one and at most
/// the store's emitter count where it knows it ([`FactStore::sized_for`]); a slot past the
/// end, or one without the present bit, holds no fact.
#[derive(Clone, Debug)]
pub struct FactBlock {
    /// Expiries, geometry entries and flags in one allocation (a cold frame makes a block per
    /// receiver: one allocation each, not three).
    hot: HotFields,
    /// What only the per-sphere and snapshot rules (and the counterfactual control) read, boxed
    /// so a global-ledger block stays one allocation (memory per stored fact, issue 15).
    cold: Option<Box<ColdFields>>,
}

/// A block's fields the global ledger reads, for `len` emitters, in one allocation of words:
/// `len` expiries (`f64`), then `len` geometry entries (`u32`, two a word), then `len` flag
/// bytes ([`PRESENT`], [`VISIBLE`], [`HAS_PREVIOUS`]; eight a word), each part starting on a
/// word. Viewed through `bytemuck`, so every part is an ordinary slice.
#[derive(Clone, Debug, Default)]
struct HotFields {
    words: Box<[u64]>,
    len: usize,
}

impl HotFields {
    /// Words holding `n` slots: where the geometry part and the flag part start, and the total.
    fn layout(n: usize) -> (usize, usize, usize) {
        let geometry = n;
        let flags = geometry + n.div_ceil(2);
        (geometry, flags, flags + n.div_ceil(8))
    }
    #[inline]
    fn len(&self) -> usize {
        self.len
    }
    #[inline]
    fn expiry(&self) -> &[f64] {
        bytemuck::cast_slice(&self.words[..self.len()])
    }
    #[inline]
    fn geometry(&self) -> &[u32] {
        let (g, f, _) = Self::layout(self.len());
        &bytemuck::cast_slice(&self.words[g..f])[..self.len()]
    }
    #[inline]
    fn flags(&self) -> &[u8] {
        let (_, f, _) = Self::layout(self.len());
        &bytemuck::cast_slice(&self.words[f..])[..self.len()]
    }
    /// The three parts, writable: (flags, geometry, expiry).
    #[inline]
    fn parts_mut(&mut self) -> (&mut [u8], &mut [u32], &mut [f64]) {
        let n = self.len();
        let (g, f, _) = Self::layout(n);
        let (expiry, rest) = self.words.split_at_mut(g);
        let (geometry, flags) = rest.split_at_mut(f - g);
        (
            &mut bytemuck::cast_slice_mut(flags)[..n],
            &mut bytemuck::cast_slice_mut(geometry)[..n],
            bytemuck::cast_slice_mut(expiry),
        )
    }
    /// The same slots and `n - len` new ones that hold no fact (`n >= len`), in one new
    /// allocation of exactly the words they need.
    fn resized(&self, n: usize) -> Self {
        let mut out = HotFields { words: vec![0u64; Self::layout(n).2].into_boxed_slice(), len: n };
        let old = self.len();
        let (flags, geometry, expiry) = out.parts_mut();
        flags[..old].copy_from_slice(self.flags());
        geometry[..old].copy_from_slice(self.geometry());
        expiry[..old].copy_from_slice(self.expiry());
        expiry[old..].fill(f64::NAN);
        out
    }
    fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.words)
    }
    /// The address of every cache line the words touch, from the first word's to the last
    /// word's ([`FactBlock::prefetch`]). The words start wherever the allocator put them
    /// (16-byte aligned), so 64-byte steps from the first word can miss the last line (a
    /// 36-emitter block's 472 bytes do when they start 48 bytes into a line).
    #[inline(always)]
    fn lines(&self) -> impl Iterator<Item = usize> {
        const LINE: usize = 64;
        let span = self.words.as_ptr_range();
        let (start, end) = (span.start as usize, span.end as usize);
        let first = if start == end { end } else { start & !(LINE - 1) }; // (empty: no line)
        (first..end).step_by(LINE)
    }
}

/// A [`FactBlock`]'s fields for the rules other than the global ledger.
#[derive(Clone, Debug, Default)]
struct ColdFields {
    /// Per-sphere rule only.
    sphere_expiry: Option<Vec<SphereExpiries>>,
    /// Snapshot rule (and stores with margins): the overall clearance and the tracked
    /// spheres' certified margins.
    margins: Option<Vec<(f64, SphereMargins)>>,
    /// Snapshot rule only: the fact before the newest, made at another geometry.
    previous: Option<Vec<Option<Fact>>>,
}

/// The term has a fact.
const PRESENT: u8 = 1;
/// The newest fact says visible.
const VISIBLE: u8 = 2;
/// The term's `previous` is set (so a miss never touches the cold array).
const HAS_PREVIOUS: u8 = 4;

impl FactBlock {
    fn empty(rule: Option<Rule>, margins: bool) -> Self {
        let cold = ColdFields {
            sphere_expiry: (rule == Some(Rule::PerSphere)).then(Vec::new),
            margins: (margins || rule == Some(Rule::Snapshot)).then(Vec::new),
            previous: (rule == Some(Rule::Snapshot)).then(Vec::new),
        };
        let any = cold.sphere_expiry.is_some() || cold.margins.is_some() || cold.previous.is_some();
        FactBlock { hot: HotFields::default(), cold: any.then(|| Box::new(cold)) }
    }
    fn sphere_expiry(&self) -> Option<&Vec<SphereExpiries>> {
        self.cold.as_ref()?.sphere_expiry.as_ref()
    }
    fn margins(&self) -> Option<&Vec<(f64, SphereMargins)>> {
        self.cold.as_ref()?.margins.as_ref()
    }
    fn previous(&self) -> Option<&Vec<Option<Fact>>> {
        self.cold.as_ref()?.previous.as_ref()
    }
    /// Ask the CPU to start loading the fields the global ledger's check reads (a hint: no
    /// effect on any value). A large frame's tile calls it for a receiver a little ahead.
    #[inline(always)]
    pub fn prefetch(&self) {
        #[cfg(target_arch = "x86_64")]
        for at in self.hot.lines() {
            // SAFETY: a prefetch reads nothing into the program and cannot fault, whatever the
            // address (each one here is a line the block's words touch).
            unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(at as *const i8) };
        }
    }
    /// Heap bytes of its fields' allocations.
    fn heap_bytes(&self) -> usize {
        self.hot.heap_bytes()
            + self.cold.as_ref().map_or(0, |c| {
                std::mem::size_of::<ColdFields>()
                    + c.sphere_expiry.as_ref().map_or(0, vec_bytes)
                    + c.margins.as_ref().map_or(0, vec_bytes)
                    + c.previous.as_ref().map_or(0, vec_bytes)
            })
    }
    /// Make room for emitter `j` (new slots hold no fact). The first growth is exactly `j + 1`,
    /// so a cold frame's two facts a receiver do not allocate every emitter's slot (measured: at
    /// a million receivers, sizing blocks for all 36 emitters at once doubled the cold frame's
    /// batch, and at 65,536 it slowed the two-thread cold commit by ~1.6x). Any later growth
    /// goes straight to `hint` (the scene's emitter count), so a block is reallocated at most
    /// once after its first frame and a full block holds no slack (measured: growing by
    /// doubling instead made the warm commits at 65,536 receivers ~1.2x slower on one thread
    /// and ~1.9x on two, docs/BENCHMARKS.md). Without a hint (0), or past it, growth doubles, so growing
    /// emitter by emitter stays linear. The hot arrays are one allocation of exactly their
    /// size ([`HotFields`]). A frame's commit grows a block once, for the highest emitter among
    /// its receiver's new facts (`Receivers::apply_frame`), so a cold frame allocates each
    /// block once.
    fn grow(&mut self, j: usize, hint: usize) {
        /// Grown to exactly `n` (no capacity slack).
        fn exact<T: Clone>(v: &mut Vec<T>, n: usize, fill: T) {
            v.reserve_exact(n - v.len());
            v.resize(n, fill);
        }
        let len = self.hot.len();
        if j < len {
            return;
        }
        let n = match len {
            0 => j + 1,
            _ if hint > j => hint,
            _ => (j + 1).max(2 * len),
        };
        self.hot = self.hot.resized(n);
        if let Some(c) = &mut self.cold {
            if let Some(e) = &mut c.sphere_expiry {
                exact(e, n, SphereExpiries::UNKNOWN);
            }
            if let Some(m) = &mut c.margins {
                exact(m, n, (f64::NAN, SphereMargins::UNKNOWN));
            }
            if let Some(p) = &mut c.previous {
                exact(p, n, None);
            }
        }
    }
    #[inline]
    fn flag(&self, j: usize, bit: u8) -> bool {
        self.hot.flags().get(j).is_some_and(|f| f & bit != 0)
    }
    fn has(&self, j: usize) -> bool {
        self.flag(j, PRESENT)
    }
    fn bit(&self, j: usize) -> bool {
        self.flag(j, VISIBLE)
    }
    /// The term's facts as a [`FactSlot`] (fields this store does not keep are NaN).
    pub fn slot(&self, j: usize) -> Option<FactSlot> {
        if !self.has(j) {
            return None;
        }
        let (clearance, margins) = self.margins().map_or((f64::NAN, SphereMargins::UNKNOWN), |m| m[j]);
        Some(FactSlot {
            newest: Fact {
                visible: self.bit(j),
                clearance,
                margins,
                geometry: self.hot.geometry()[j],
                expiry: self.hot.expiry()[j],
                sphere_expiry: self.sphere_expiry().map_or(SphereExpiries::UNKNOWN, |e| e[j]),
            },
            previous: self.previous().and_then(|p| p[j]),
        })
    }
    /// The newest fact's clearance and ledger entry, where the store keeps margins (evidence for
    /// the counterfactual control).
    pub fn newest_evidence(&self, j: usize) -> Option<(bool, f64, u32)> {
        let m = self.margins()?;
        self.has(j).then(|| (self.bit(j), m[j].0, self.hot.geometry()[j]))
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
        let (v, g) = (self.bit(j), self.hot.geometry()[j]);
        let ok = match rule {
            Rule::GlobalLedger => ledger.global_valid(self.hot.expiry()[j], g, 0.0),
            Rule::PerSphere => {
                ledger.per_sphere_valid(v, self.sphere_expiry().map_or(&SphereExpiries::UNKNOWN, |e| &e[j]), g, 0.0)
            }
            Rule::Snapshot => {
                let (c, m) = self.margins().map_or((f64::NAN, SphereMargins::UNKNOWN), |m| m[j]);
                ledger.snapshot_valid(v, c, &m, g, 0.0)
            }
        };
        if ok {
            return Some(v);
        }
        if !self.flag(j, HAS_PREVIOUS) {
            return None;
        }
        self.previous()?[j].filter(|f| ledger.valid(f, 0.0, rule)).map(|f| f.visible)
    }
    /// [`FactBlock::certified`] for emitters `0..emitters` at once (one pass over the block).
    pub fn certify_all(&self, ledger: &Ledger, rule: Rule, emitters: usize) -> Vec<Option<bool>> {
        let mut out = Vec::with_capacity(emitters);
        self.certify_into(ledger, rule, emitters, &mut out);
        out
    }
    /// [`FactBlock::certify_all`] appended to `out` (a frame's batch keeps every receiver's
    /// answers in one buffer per tile instead of a vector per receiver).
    pub fn certify_into(&self, ledger: &Ledger, rule: Rule, emitters: usize, out: &mut Vec<Option<bool>>) {
        if rule != Rule::GlobalLedger {
            out.extend((0..emitters).map(|j| self.certified(j, ledger, rule)));
            return;
        }
        // The global ledger's check (`Ledger::global_valid` at eta = 0), branch-free per term:
        // the ledger side is the same for every term, so it is computed once. Terms that fail
        // and have an older fact take the general path.
        // Written into place (no per-term push) with a select, not a branch; an older fact is
        // looked at in a second pass, only if some failing term has one.
        let (bound, now) = (ledger.global().next_up(), ledger.geometry());
        let stored = self.hot.len().min(emitters);
        let base = out.len();
        out.resize(base + emitters, None);
        let dst = &mut out[base..base + stored];
        let (flags, expiry, geometry) = (self.hot.flags(), self.hot.expiry(), self.hot.geometry());
        let older = global_check(GlobalCheck { flags, expiry, geometry, bound, now }, dst);
        if older {
            for j in 0..stored {
                if dst[j].is_none() && flags[j] & HAS_PREVIOUS != 0 {
                    dst[j] = self.certified(j, ledger, rule);
                }
            }
        }
    }
    /// Record a new fact for emitter `j` (`hint`: [`FactBlock::grow`]); true if the term had none.
    fn commit(&mut self, j: usize, f: Fact, hint: usize) -> bool {
        if self.cold.is_none() {
            return self.commit_ledger(j, LedgerFact::from(&f), hint);
        }
        let (slot, fresh) = match self.slot(j) {
            Some(mut s) => {
                s.push(f);
                (s, false)
            }
            None => (FactSlot::new(f), true),
        };
        self.set(j, slot, hint);
        fresh
    }

    /// [`FactBlock::commit`] of a block that keeps only the hot fields (no older fact: the
    /// newest simply replaces).
    fn commit_ledger(&mut self, j: usize, f: LedgerFact, hint: usize) -> bool {
        debug_assert!(self.cold.is_none(), "a block with cold fields needs the whole fact");
        self.grow(j, hint);
        let (flags, geometry, expiry) = self.hot.parts_mut();
        // (Slots a growth adds hold no fact, so this is whether the term had one before.)
        let fresh = flags[j] & PRESENT == 0;
        (geometry[j], expiry[j]) = (f.geometry, f.expiry);
        flags[j] = PRESENT | if f.visible { VISIBLE } else { 0 };
        fresh
    }

    fn set(&mut self, j: usize, slot: FactSlot, hint: usize) {
        self.grow(j, hint);
        let f = slot.newest;
        let mut keep = false;
        if let Some(c) = &mut self.cold {
            if let Some(e) = &mut c.sphere_expiry {
                e[j] = f.sphere_expiry;
            }
            if let Some(m) = &mut c.margins {
                m[j] = (f.clearance, f.margins);
            }
            if let Some(p) = &mut c.previous {
                p[j] = slot.previous;
                keep = slot.previous.is_some();
            }
        }
        let (flags, geometry, expiry) = self.hot.parts_mut();
        (geometry[j], expiry[j]) = (f.geometry, f.expiry);
        flags[j] = PRESENT | if f.visible { VISIBLE } else { 0 } | if keep { HAS_PREVIOUS } else { 0 };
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
    /// The most emitters a receiver's block grows to (0: unknown; [`FactStore::sized_for`]).
    emitters: usize,
}

impl FactStore {
    /// A store for facts checked under `rule` (None: stored values are used without a rule).
    pub fn new(rule: Option<Rule>) -> Self {
        FactStore { rule, ..FactStore::default() }
    }
    /// Blocks never grow past `emitters` terms (the scene's emitter count), so a full block
    /// holds no growth slack; without it blocks double as facts arrive.
    pub fn sized_for(self, emitters: usize) -> Self {
        FactStore { emitters, ..self }
    }
    /// Give each of receivers `0..receivers` its block of every emitter now
    /// ([`FactStore::sized_for`]'s count; nothing without one), in parallel: a render's set-up,
    /// so that no frame allocates a block or grows one. Stores the same facts as a store
    /// without it, and reads the same: a block's empty slots hold no fact, like a missing block.
    ///
    /// Why (docs/trials/2026-12-25-fresh-pages/): blocks made by the frames are first-touch
    /// memory. On the VM of docs/BENCHMARKS.md a fresh page costs 2-3 us and two threads fault
    /// at most 1.6-1.9x faster than one (in some rounds no faster), so the frame where every
    /// block grew was the one frame that kept missing issue 15's 2-core speedup. Sizing blocks
    /// for every emitter at their first fact instead only moved those faults into the cold
    /// frame. The price: a store holds a whole block per receiver from the start (472 bytes for
    /// 36 emitters, the full store's size), where a lazily grown one reaches it after its
    /// second frame.
    pub fn reserve(&mut self, receivers: usize) {
        use rayon::prelude::*;
        let (rule, margins, hint) = (self.rule, self.margins, self.emitters);
        let top = receivers.min(DENSE_RECEIVERS);
        if hint == 0 || top == 0 {
            return;
        }
        if self.terms.dense.len() < top {
            self.terms.dense.resize_with(top, || None);
        }
        self.terms.dense[..top].par_iter_mut().with_min_len(1 << 12).for_each(|slot| {
            slot.get_or_insert_with(|| FactBlock::empty(rule, margins)).grow(hint - 1, hint);
        });
    }
    /// As [`FactStore::new`], also keeping every fact's clearance.
    pub fn with_margins(rule: Option<Rule>) -> Self {
        FactStore { rule, margins: true, ..FactStore::default() }
    }
    pub fn receiver(&self, receiver: usize) -> Option<&FactBlock> {
        self.terms.receiver(receiver)
    }
    /// The fields of a fact this store keeps (what its facts need be recorded with).
    pub fn fields(&self) -> FactFields {
        if FactBlock::empty(self.rule, self.margins).cold.is_none() {
            FactFields::GlobalLedger
        } else {
            FactFields::All
        }
    }
    /// Record a new fact for term `k` (superseding as [`FactSlot::push`] does).
    pub fn commit(&mut self, k: TermKey, f: Fact) {
        let (r, j) = split(k);
        let (rule, margins, hint) = (self.rule, self.margins, self.emitters);
        let fresh = self.terms.block_mut(r, || FactBlock::empty(rule, margins)).commit(j, f, hint);
        self.terms.len += fresh as usize;
    }

    /// Record a frame's new facts, given as its tiles' vectors in order: the same store as
    /// [`FactStore::commit`] of each in order (tiles in parallel for a large frame).
    pub fn commit_all(&mut self, facts: Vec<Vec<(TermKey, Fact)>>) {
        let (rule, margins, hint) = (self.rule, self.margins, self.emitters);
        self.terms.apply_frame(
            facts,
            || FactBlock::empty(rule, margins),
            |block, j| block.grow(j, hint),
            |block, j, f| block.commit(j, *f, hint),
        );
    }
    /// An empty buffer for a frame's (or a tile's) new facts, holding what this store keeps.
    pub fn pending(&self, capacity: usize) -> PendingFacts {
        PendingFacts::of(self.fields(), capacity)
    }
    /// Record a frame's new facts, given as its tiles' buffers in order ([`FactStore::pending`]
    /// of this store): the same store as [`FactStore::commit`] of each fact in order.
    pub fn commit_pending(&mut self, tiles: Vec<PendingFacts>) {
        let (rule, margins, hint) = (self.rule, self.margins, self.emitters);
        let all_ledger = tiles.iter().all(|t| matches!(t.0, Pending::Ledger(_)));
        if all_ledger && self.fields() == FactFields::GlobalLedger {
            let ledger = tiles.into_iter().map(|t| if let Pending::Ledger(v) = t.0 { v } else { Vec::new() }).collect();
            self.terms.apply_frame(
                ledger,
                || FactBlock::empty(rule, margins),
                |block, j| block.grow(j, hint),
                |block, j, f| block.commit_ledger(j, *f, hint),
            );
            return;
        }
        // A store's buffers are all of its own kind; any other mix (buffers of another store)
        // is committed as whole facts, tiles kept in order, so a later fact still supersedes.
        let full = tiles
            .into_iter()
            .map(|t| match t.0 {
                Pending::Ledger(v) => v.into_iter().map(|(k, f)| (k, f.into())).collect(),
                Pending::Full(v) => v,
            })
            .collect();
        self.commit_all(full);
    }
    /// The store split for a frame's tiles, `tiles` being consecutive ranges of slots of
    /// `receivers` covering them in order: each tile gets its receivers' blocks as its own
    /// ([`TileFacts::commit`] then stores a receiver's new facts as soon as it is done, while
    /// its block is still in cache), when the frame's receivers ascend (so they are distinct and
    /// each block belongs to one tile) and are all in the dense table. Any other frame gets the
    /// store to read, and its facts wait in the tiles' buffers for
    /// [`FactStore::commit_pending`]. Either way the store ends as one commit of every fact in
    /// order; [`FactStore::count_committed`] adds what the tiles stored.
    ///
    /// Why (measured on the 65,536-receiver grid, docs/BENCHMARKS.md): a separate commit after
    /// the tiles read every block a second time, from memory, and was the part of a warm frame
    /// that scaled worst on two cores.
    pub fn split_for_tiles(&mut self, receivers: &[usize], tiles: &[std::ops::Range<usize>]) -> Vec<TileFacts<'_>> {
        let (rule, margins, hint, fields) = (self.rule, self.margins, self.emitters, self.fields());
        let ascending = receivers.windows(2).all(|w| w[0] < w[1]);
        let top = receivers.last().map_or(0, |&r| r + 1);
        // Tiles that are not non-empty consecutive ranges from 0 to `receivers.len()` share the
        // store too (no caller makes them; a split of them could not be disjoint).
        let tiled = tiles.first().map(|r| r.start) == Some(0)
            && tiles.last().map(|r| r.end) == Some(receivers.len())
            && tiles.windows(2).all(|w| w[0].end == w[1].start)
            && tiles.iter().all(|r| !r.is_empty());
        if !ascending || !tiled || top > DENSE_RECEIVERS || receivers.is_empty() {
            let store: &FactStore = self;
            return tiles.iter().map(|_| TileFacts::Shared(store)).collect();
        }
        if self.terms.dense.len() < top {
            self.terms.dense.resize_with(top, || None);
        }
        let mut rest: &mut [Option<FactBlock>] = &mut self.terms.dense[..top];
        let mut offset = 0;
        let mut views = Vec::with_capacity(tiles.len());
        for range in tiles {
            let (first, last) = (receivers[range.start], receivers[range.end - 1]);
            let (_, tail) = std::mem::take(&mut rest).split_at_mut(first - offset);
            let (blocks, tail) = tail.split_at_mut(last + 1 - first);
            rest = tail;
            offset = last + 1;
            views.push(TileFacts::Own(OwnBlocks { blocks, first, rule, margins, hint, fields, added: 0 }));
        }
        views
    }
    /// Count the terms that [`TileFacts::commit`] added (their tiles' [`TileFacts::added`]).
    pub fn count_committed(&mut self, added: usize) {
        self.terms.len += added;
    }
    /// Terms stored.
    pub fn len(&self) -> usize {
        self.terms.len
    }
    /// Heap bytes held (receiver table, blocks, per-field arrays).
    pub fn heap_bytes(&self) -> usize {
        self.terms.heap_bytes(FactBlock::heap_bytes)
    }
    pub fn is_empty(&self) -> bool {
        self.terms.len == 0
    }
    pub fn clear(&mut self) {
        self.terms.clear();
    }
}

/// One tile's access to a [`FactStore`] during a frame ([`FactStore::split_for_tiles`]).
pub enum TileFacts<'a> {
    /// The blocks of the tile's receivers, its own: new facts are stored per receiver.
    Own(OwnBlocks<'a>),
    /// The whole store, to read: new facts wait in the tile's buffer.
    Shared(&'a FactStore),
}

/// The blocks of receivers `first..first + blocks.len()`, with what a block is made and grown by.
pub struct OwnBlocks<'a> {
    blocks: &'a mut [Option<FactBlock>],
    first: usize,
    rule: Option<Rule>,
    margins: bool,
    hint: usize,
    fields: FactFields,
    added: usize,
}

impl OwnBlocks<'_> {
    /// Store `run`, one receiver's new facts in order, into that receiver's block (made room
    /// for once, for the highest emitter, as a frame's commit does), leaving `run` empty;
    /// returns the terms added.
    fn commit_run<T>(
        &mut self,
        run: &mut Vec<(TermKey, T)>,
        apply: impl Fn(&mut FactBlock, usize, T) -> bool,
    ) -> usize {
        let Some(receiver) = run.first().map(|(k, _)| k.receiver as usize) else { return 0 };
        debug_assert!(run.iter().all(|(k, _)| k.receiver as usize == receiver), "one receiver's facts");
        let (rule, margins, hint) = (self.rule, self.margins, self.hint);
        let block = self.blocks[receiver - self.first].get_or_insert_with(|| FactBlock::empty(rule, margins));
        block.grow(run.iter().map(|(k, _)| k.emitter as usize).max().unwrap_or(0), hint);
        run.drain(..).map(|(k, f)| apply(block, k.emitter as usize, f) as usize).sum()
    }
}

impl TileFacts<'_> {
    /// The block of receiver `i` (one of the tile's).
    #[inline]
    pub fn receiver(&self, i: usize) -> Option<&FactBlock> {
        match self {
            TileFacts::Own(o) => o.blocks.get(i.wrapping_sub(o.first)).and_then(Option::as_ref),
            TileFacts::Shared(store) => store.receiver(i),
        }
    }
    /// An empty buffer for new facts of the kind the store keeps, for `capacity` of them.
    pub fn pending(&self, capacity: usize) -> PendingFacts {
        match self {
            TileFacts::Own(o) => PendingFacts::of(o.fields, capacity),
            TileFacts::Shared(store) => store.pending(capacity),
        }
    }
    /// Store the new facts of one receiver, all of `pending` (which is left empty), in order:
    /// what [`FactStore::commit_pending`] would do with them. A shared store keeps them
    /// waiting for it instead.
    #[inline]
    pub fn commit(&mut self, pending: &mut PendingFacts) {
        let TileFacts::Own(o) = self else { return };
        let hint = o.hint;
        o.added += match &mut pending.0 {
            Pending::Ledger(v) => o.commit_run(v, |block, j, f| block.commit_ledger(j, f, hint)),
            Pending::Full(v) => o.commit_run(v, |block, j, f| block.commit(j, f, hint)),
        };
    }
    /// Terms this tile's commits added.
    pub fn added(&self) -> usize {
        match self {
            TileFacts::Own(o) => o.added,
            TileFacts::Shared(_) => 0,
        }
    }
}

/// A frame's new facts until they are committed, holding only what their store keeps
/// ([`FactStore::pending`]): a [`LedgerFact`] each for a global-ledger store, else the whole
/// [`Fact`].
#[derive(Clone, Debug)]
pub struct PendingFacts(Pending);

impl Default for PendingFacts {
    /// An empty buffer (what is left behind when a tile's buffer is taken for its commit).
    fn default() -> Self {
        PendingFacts(Pending::Ledger(Vec::new()))
    }
}

#[derive(Clone, Debug)]
enum Pending {
    Ledger(Vec<(TermKey, LedgerFact)>),
    Full(Vec<(TermKey, Fact)>),
}

impl PendingFacts {
    fn of(fields: FactFields, capacity: usize) -> Self {
        PendingFacts(match fields {
            FactFields::GlobalLedger => Pending::Ledger(Vec::with_capacity(capacity)),
            FactFields::All => Pending::Full(Vec::with_capacity(capacity)),
        })
    }
    /// Trace the segment `p -> l` through `ledger` and keep its fact for term `k`; returns the
    /// traced visibility.
    #[inline(always)]
    pub fn record(&mut self, ledger: &Ledger, k: TermKey, p: glam::DVec3, l: glam::DVec3) -> bool {
        match &mut self.0 {
            Pending::Ledger(v) => {
                let f = ledger.record_ledger(p, l);
                v.push((k, f));
                f.visible
            }
            Pending::Full(v) => {
                let f = ledger.record(p, l);
                v.push((k, f));
                f.visible
            }
        }
    }
    /// Facts held.
    pub fn len(&self) -> usize {
        match &self.0 {
            Pending::Ledger(v) => v.len(),
            Pending::Full(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl From<LedgerFact> for Fact {
    /// The whole fact of a ledger fact: the fields it does not hold are unknown (NaN), which
    /// certifies nothing.
    fn from(f: LedgerFact) -> Self {
        Fact {
            visible: f.visible,
            clearance: f64::NAN,
            margins: SphereMargins::UNKNOWN,
            geometry: f.geometry,
            expiry: f.expiry,
            sphere_expiry: SphereExpiries::UNKNOWN,
        }
    }
}

impl WorldMemory {
    /// A memory whose receivers' blocks are allocated once, for `emitters` terms
    /// ([`Blocks::sized_for`]: measured, the doubling growth's reallocations were half of a
    /// warm 65,536-receiver frame's commit).
    pub fn sized_for(emitters: usize) -> Self {
        WorldMemory { records: Blocks::sized_for(emitters), epoch: 0 }
    }
    pub fn get(&self, k: TermKey) -> Option<Record> {
        self.records.get(k).copied()
    }
    /// The records of one receiver by emitter (shorter than the scene's emitter count where the
    /// highest emitters were never observed), read once per receiver by the methods.
    pub fn receiver(&self, receiver: usize) -> Option<&[Option<Record>]> {
        self.records.receiver(receiver)
    }
    /// Is `r` accepted in the current trust epoch?
    pub fn is_trusted(&self, r: &Record) -> bool {
        r.epoch() == self.epoch
    }
    /// [`WorldMemory::is_trusted`] of a slot that may be empty (`false`), without a branch:
    /// a record's bits shifted right by one are its epoch plus one, and an empty slot's are 0.
    #[inline(always)]
    pub fn trusts(&self, slot: Option<Record>) -> bool {
        (slot.map_or(0, |r| r.0.get()) >> 1) as u64 == self.epoch as u64 + 1
    }
    /// A record accepted in the current trust epoch.
    pub fn trusted(&self, k: TermKey) -> Option<bool> {
        self.records.get(k).filter(|r| self.is_trusted(r)).map(|r| r.visible())
    }
    /// Would this fresh observation contradict a trusted record?
    pub fn contradicts(&self, k: TermKey, visible: bool) -> bool {
        self.trusted(k).is_some_and(|v| v != visible)
    }
    /// Accept an exact observation in the current epoch.
    pub fn commit(&mut self, k: TermKey, visible: bool) {
        let r = Record::new(visible, self.epoch);
        self.records.upsert(k, r, |old| *old = r);
    }
    /// Accept a frame's observations, given as its tiles' vectors in order: the same memory as
    /// [`WorldMemory::commit`] of each in order (tiles in parallel for a large frame).
    pub fn commit_all(&mut self, observations: Vec<Vec<(TermKey, bool)>>) {
        let epoch = self.epoch;
        self.records.upsert_frame(observations, |&visible| Record::new(visible, epoch));
    }
    /// The guard: distrust every record (values stay as controls). After
    /// [`Record::MAX_EPOCH`] revocations (two billion frames) the records are dropped and the
    /// epochs start over, so an old record can never read as trusted again.
    pub fn revoke(&mut self) {
        if self.epoch >= Record::MAX_EPOCH {
            self.records.clear();
            self.epoch = 0;
        } else {
            self.epoch += 1;
        }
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
    /// Heap bytes held (receiver table, blocks, records).
    pub fn heap_bytes(&self) -> usize {
        self.records.heap_bytes()
    }
}

/// Screen-space history: the terms observed in the previous frame only.
#[derive(Clone, Debug, Default)]
pub struct ScreenHistory {
    previous: HashMap<TermKey, bool>,
    current: HashMap<TermKey, bool>,
}

impl ScreenHistory {
    /// Heap bytes of both frames' tables.
    pub fn heap_bytes(&self) -> usize {
        hash_table_bytes::<TermKey, bool>(self.previous.capacity())
            + hash_table_bytes::<TermKey, bool>(self.current.capacity())
    }
    /// Terms the next frame can read.
    pub fn len(&self) -> usize {
        self.previous.len()
    }
    pub fn is_empty(&self) -> bool {
        self.previous.is_empty()
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A copy of a world memory's blocks (dense and sparse receivers) holds the same slots in
    /// blocks of the same capacity, so the copy grows a block in place where the original would.
    #[test]
    fn a_copy_keeps_every_block_and_its_capacity() {
        let mut b = Blocks::<bool>::sized_for(36);
        let receivers = [3, DENSE_RECEIVERS + 1];
        for &r in &receivers {
            b.upsert(key(r, 0), true, |_| {});
            b.upsert(key(r, 4), false, |_| {});
        }
        let mut c = b.clone();
        assert_eq!(c.len(), b.len());
        for &r in &receivers {
            let (x, y) = (b.slots.receiver(r).unwrap(), c.slots.receiver(r).unwrap());
            assert_eq!(x, y);
            assert_eq!(x.capacity(), y.capacity());
            assert!(y.capacity() >= 36 && y.len() == 5, "{r}: {} slots of {}", y.len(), y.capacity());
            let at = y.as_ptr();
            c.upsert(key(r, 35), true, |_| {});
            assert_eq!(c.slots.receiver(r).unwrap().as_ptr(), at, "{r}: grown in place");
        }
    }

    /// A block's prefetch asks for every cache line its words touch and no other, at every
    /// size a block is grown to (each a separate allocation, so the offsets vary).
    #[test]
    fn a_prefetch_covers_every_line_of_the_block() {
        for n in 0..=80 {
            let hot = HotFields::default().resized(n);
            let lines: Vec<usize> = hot.lines().collect();
            let touched: std::collections::BTreeSet<usize> =
                hot.words.iter().map(|w| w as *const u64 as usize & !63).collect();
            assert_eq!(lines, touched.into_iter().collect::<Vec<_>>(), "{n} slots");
        }
    }

    /// The branch-free trust test is [`WorldMemory::is_trusted`] on every slot, at the epochs
    /// where the shift-and-compare could go wrong (0, the wrap at [`Record::MAX_EPOCH`]),
    /// for records of neighbouring epochs and either visibility, and false on an empty slot.
    #[test]
    fn the_branch_free_trust_test_is_is_trusted() {
        let epochs = [0, 1, 2, 1000, Record::MAX_EPOCH - 1, Record::MAX_EPOCH];
        let mut memory = WorldMemory::sized_for(36);
        let mut checked = 0;
        // Walk the memory's own epoch through 0, 1, 2, then to the top and over its wrap.
        for step in 0..6u32 {
            let now = memory.epoch();
            assert!(!memory.trusts(None), "an empty slot at epoch {now}");
            for &e in &epochs {
                for e in [e.saturating_sub(1), e, e.saturating_add(1)] {
                    for visible in [false, true] {
                        let r = Record::new(visible, e);
                        assert_eq!(memory.trusts(Some(r)), memory.is_trusted(&r), "record epoch {e} at {now}");
                        checked += memory.is_trusted(&r) as u32;
                    }
                }
            }
            if step == 2 {
                memory.epoch = Record::MAX_EPOCH - 1;
            } else {
                memory.revoke();
            }
        }
        assert!(checked > 0, "some records were trusted");
    }

    /// A frame's observations accepted at once (receivers in parallel) make the world memory
    /// that accepting them one by one makes, over two epochs.
    #[test]
    fn accepting_a_frame_at_once_is_accepting_it_in_order() {
        let frame = |shift: usize| -> Vec<(TermKey, bool)> {
            (0..5_000)
                .flat_map(|i| {
                    [(i * 5 + shift) % 36, (i * 13 + 1) % 36]
                        .map(move |j| (key(i, j), (i + j + shift).is_multiple_of(3)))
                })
                .collect()
        };
        let (mut serial, mut parallel) = (WorldMemory::default(), WorldMemory::default());
        // Blocks allocated once for 36 emitters hold the same records.
        let mut sized = WorldMemory::sized_for(36);
        for step in 0..2 {
            if step == 1 {
                serial.revoke();
                parallel.revoke();
                sized.revoke();
            }
            let obs = frame(step);
            assert!(obs.len() >= 1 << 13);
            obs.iter().for_each(|&(k, v)| serial.commit(k, v));
            // As one tile (the serial path), then as tiles of 500 receivers (two observations
            // each, the parallel path).
            let tiles: Vec<Vec<(TermKey, bool)>> =
                if step == 0 { vec![obs.clone()] } else { obs.chunks(1_000).map(<[_]>::to_vec).collect() };
            sized.commit_all(tiles.clone());
            parallel.commit_all(tiles);
            assert_eq!((serial.len(), serial.len()), (parallel.len(), sized.len()));
            for i in 0..5_000 {
                assert_eq!(serial.receiver(i), parallel.receiver(i), "receiver {i}");
                assert_eq!(serial.receiver(i), sized.receiver(i), "receiver {i}");
            }
        }
        // A frame in another order (receivers descending) and with ids past any scene's
        // (kept apart in the sparse table): the serial path, the same memory, and no dense
        // table up to the huge ids.
        let mut odd = frame(2);
        odd.reverse();
        let huge = [u32::MAX as usize, u32::MAX as usize - 7, super::DENSE_RECEIVERS];
        odd.extend(huge.iter().map(|&i| (key(i, 3), true)));
        odd.iter().for_each(|&(k, v)| serial.commit(k, v));
        parallel.commit_all(vec![odd.clone()]);
        assert_eq!(serial.len(), parallel.len());
        for i in (0..5_000).chain(huge) {
            assert_eq!(serial.receiver(i), parallel.receiver(i), "receiver {i}");
            assert!(parallel.receiver(i).is_some(), "receiver {i}");
        }
        assert!(parallel.heap_bytes() < 1 << 22, "{} heap bytes", parallel.heap_bytes());
    }

    /// One empty store of each kind: the global-ledger store (sized for floor36's emitters),
    /// the per-sphere and snapshot rules', the rule-less one and the global ledger's with
    /// margins kept. The first and the rule-less one keep a fact's global-ledger fields only,
    /// the others whole facts.
    fn every_kind_of_store() -> [fn() -> FactStore; 5] {
        [
            || FactStore::new(Some(Rule::GlobalLedger)).sized_for(36),
            || FactStore::new(Some(Rule::PerSphere)),
            || FactStore::new(Some(Rule::Snapshot)),
            || FactStore::new(None),
            || FactStore::with_margins(Some(Rule::GlobalLedger)),
        ]
    }

    /// A frame's facts kept in a store's own pending buffers (ledger facts for a global-ledger
    /// store, whole facts otherwise) and committed by tile give the store that committing
    /// every whole fact in order gives, for every kind of store, over two geometries.
    #[test]
    fn pending_facts_commit_as_the_whole_facts_do() {
        let scene = datagen::Scene::generate(100);
        let stores = every_kind_of_store();
        for (kind, make) in stores.iter().enumerate() {
            let mut ledger = Ledger::new(&scene.spheres).unwrap();
            let (mut whole, mut pending) = (make(), make());
            assert_eq!(pending.fields() == FactFields::GlobalLedger, kind == 0 || kind == 3, "store {kind}");
            let mut spheres = scene.spheres.clone();
            for step in 0..2 {
                if step == 1 {
                    spheres[0].center.y += 0.05;
                    ledger.advance(&spheres).unwrap();
                }
                let terms: Vec<(usize, usize)> =
                    (0..2048).flat_map(|i| [(i, (i + step) % 36), (i, (7 * i) % 36)]).collect();
                let mut tiles: Vec<PendingFacts> = Vec::new();
                for chunk in terms.chunks(1000) {
                    let mut t = pending.pending(chunk.len());
                    for &(i, j) in chunk {
                        let (p, l) = (scene.receiver(i), scene.emitters[j].position);
                        let f = ledger.record(p, l);
                        assert_eq!(t.record(&ledger, key(i, j), p, l), f.visible);
                        whole.commit(key(i, j), f);
                    }
                    tiles.push(t);
                }
                assert_eq!(tiles.iter().map(PendingFacts::len).sum::<usize>(), terms.len());
                pending.commit_pending(tiles);
                assert_eq!(whole.len(), pending.len(), "store {kind}, step {step}");
                for i in (0..2048).step_by(37) {
                    for j in 0..36 {
                        let (a, b) =
                            (whole.receiver(i).and_then(|b| b.slot(j)), pending.receiver(i).and_then(|b| b.slot(j)));
                        assert_eq!(format!("{a:?}"), format!("{b:?}"), "store {kind}, step {step}, term ({i}, {j})");
                    }
                }
            }
        }
    }

    /// Tiles that own their receivers' blocks and store each receiver's facts as it is done
    /// ([`FactStore::split_for_tiles`]) leave the store that one commit of the frame's buffers
    /// leaves, for every kind of store, over two frames (new blocks, then grown ones): with
    /// ascending receivers (owned blocks, gaps between the tiles' receivers), and with
    /// receivers out of order or past the dense table (the store shared, facts left waiting).
    #[test]
    fn tiles_owning_their_blocks_commit_as_the_frame_does() {
        let scene = datagen::Scene::generate(100);
        let stores = every_kind_of_store();
        let ascending: Vec<usize> = (0..2048).filter(|i| i % 3 != 1).collect();
        let reversed: Vec<usize> = ascending.iter().rev().copied().collect();
        let mut sparse = ascending.clone();
        sparse.push(DENSE_RECEIVERS + 5);
        let odd = [0..10, 5..ascending.len()];
        assert!(
            FactStore::default().split_for_tiles(&ascending, &odd).iter().all(|v| matches!(v, TileFacts::Shared(_)))
        );
        for (frame, owned) in [(&ascending, true), (&reversed, false), (&sparse, false)] {
            let n = frame.len();
            let ranges = [0..400, 400..401, 401..n];
            for (kind, make) in stores.iter().enumerate() {
                let mut ledger = Ledger::new(&scene.spheres).unwrap();
                let (mut whole, mut tiled) = (make(), make());
                let mut spheres = scene.spheres.clone();
                for step in 0..2 {
                    if step == 1 {
                        spheres[0].center.y += 0.05;
                        ledger.advance(&spheres).unwrap();
                    }
                    let terms = |i: usize| [(i + step) % 36, (7 * i + 3 * step) % 36];
                    let mut buffers = Vec::new();
                    let mut views = tiled.split_for_tiles(frame, &ranges);
                    assert_eq!(views.iter().all(|v| matches!(v, TileFacts::Own(_))), owned);
                    let mut added = 0;
                    for (view, range) in views.iter_mut().zip(&ranges) {
                        let (mut mine, mut theirs) = (view.pending(2 * range.len()), whole.pending(2 * range.len()));
                        for &i in &frame[range.clone()] {
                            for j in terms(i) {
                                let (p, l) = (scene.receiver(i % 2048), scene.emitters[j].position);
                                mine.record(&ledger, key(i, j), p, l);
                                theirs.record(&ledger, key(i, j), p, l);
                            }
                            view.commit(&mut mine);
                            assert_eq!(mine.is_empty(), owned, "an owned block takes its facts at once");
                        }
                        added += view.added();
                        buffers.push((mine, theirs));
                    }
                    drop(views);
                    let (mine, theirs): (Vec<_>, Vec<_>) = buffers.into_iter().unzip();
                    tiled.count_committed(added);
                    tiled.commit_pending(mine);
                    whole.commit_pending(theirs);
                    let at = format!("frame {n} owned {owned}, store {kind}, step {step}");
                    // The same blocks, byte for byte (the receiver table may differ in
                    // capacity: a frame split for tiles sizes it exactly, not by doubling).
                    let blocks = |s: &FactStore| s.heap_bytes() - vec_bytes(&s.terms.dense);
                    assert_eq!((whole.len(), blocks(&whole)), (tiled.len(), blocks(&tiled)), "{at}");
                    for &i in frame.iter().step_by(7) {
                        for j in 0..36 {
                            let slot = |s: &FactStore| format!("{:?}", s.receiver(i).and_then(|b| b.slot(j)));
                            assert_eq!(slot(&whole), slot(&tiled), "{at}, term ({i}, {j})");
                        }
                    }
                }
            }
        }
    }

    /// A store whose receivers got their blocks up front ([`FactStore::reserve`]) holds and
    /// reads what a store that makes them as facts arrive does, for every kind of store, over
    /// three frames (the frames' own commits by tile, then a shared commit, at two geometries):
    /// every slot, every certificate check, the count of terms; an empty block reads as no
    /// block. Filled, both hold the same bytes of blocks.
    #[test]
    fn blocks_made_up_front_hold_and_read_what_growing_ones_do() {
        let scene = datagen::Scene::generate(100);
        let frame: Vec<usize> = (0..2048).filter(|i| i % 5 != 2).collect();
        let ranges = [0..700, 700..701, 701..frame.len()];
        for (kind, make) in every_kind_of_store().iter().enumerate() {
            let mut ledger = Ledger::new(&scene.spheres).unwrap();
            let mut spheres = scene.spheres.clone();
            let (mut grown, mut reserved) = (make().sized_for(36), make().sized_for(36));
            reserved.reserve(2048);
            assert!(reserved.is_empty() && reserved.receiver(2047).is_some() && reserved.receiver(2048).is_none());
            for step in 0..3 {
                if step == 1 {
                    spheres[1].center.x -= 0.04;
                    ledger.advance(&spheres).unwrap();
                }
                let terms = |i: usize| [(i + 5 * step) % 36, (11 * i + step) % 36];
                for store in [&mut grown, &mut reserved] {
                    if step < 2 {
                        let mut views = store.split_for_tiles(&frame, &ranges);
                        let mut added = 0;
                        for (view, range) in views.iter_mut().zip(&ranges) {
                            let mut pending = view.pending(2 * range.len());
                            for &i in &frame[range.clone()] {
                                for j in terms(i) {
                                    pending.record(&ledger, key(i, j), scene.receiver(i), scene.emitters[j].position);
                                }
                                view.commit(&mut pending);
                            }
                            added += view.added();
                        }
                        drop(views);
                        store.count_committed(added);
                    } else {
                        let mut pending = store.pending(0);
                        for &i in frame.iter().rev() {
                            for j in terms(i) {
                                pending.record(&ledger, key(i, j), scene.receiver(i), scene.emitters[j].position);
                            }
                        }
                        store.commit_pending(vec![pending]);
                    }
                }
                let at = format!("store {kind}, step {step}");
                assert_eq!(grown.len(), reserved.len(), "{at}");
                for i in (0..2048).step_by(3) {
                    for j in 0..36 {
                        let slot = |s: &FactStore| format!("{:?}", s.receiver(i).and_then(|b| b.slot(j)));
                        assert_eq!(slot(&grown), slot(&reserved), "{at}, term ({i}, {j})");
                    }
                    if let Some(rule) = make().rule {
                        let check = |s: &FactStore| {
                            let mut known = Vec::new();
                            match s.receiver(i) {
                                Some(b) => b.certify_into(&ledger, rule, 36, &mut known),
                                None => known.resize(36, None),
                            }
                            known
                        };
                        assert_eq!(check(&grown), check(&reserved), "{at}, receiver {i}");
                    }
                }
            }
            // Every term filled: the lazily grown blocks have reached every emitter too.
            for store in [&mut grown, &mut reserved] {
                for i in 0..2048 {
                    for j in 0..36 {
                        store.commit(key(i, j), ledger.record(scene.receiver(i), scene.emitters[j].position));
                    }
                }
            }
            let blocks = |s: &FactStore| s.heap_bytes() - vec_bytes(&s.terms.dense);
            assert_eq!((grown.len(), blocks(&grown)), (reserved.len(), blocks(&reserved)), "store {kind}, filled");
        }
    }

    /// Buffers of another store's kind (a default buffer holds ledger facts) are committed as
    /// whole facts with the tiles kept in order: the later tile's fact is the newest.
    #[test]
    fn mixed_pending_buffers_commit_in_tile_order() {
        let scene = datagen::Scene::generate(100);
        let mut spheres = scene.spheres.clone();
        let mut ledger = Ledger::new(&spheres).unwrap();
        let mut store = FactStore::new(Some(Rule::PerSphere));
        let (p, l) = (scene.receiver(5), scene.emitters[3].position);
        let mut whole = FactStore::new(Some(Rule::PerSphere));
        let mut first = PendingFacts::default();
        first.record(&ledger, key(5, 3), p, l);
        whole.commit(key(5, 3), LedgerFact::from(&ledger.record(p, l)).into());
        spheres[0].center.y += 0.05;
        ledger.advance(&spheres).unwrap();
        let mut second = store.pending(1);
        second.record(&ledger, key(5, 3), p, l);
        whole.commit(key(5, 3), ledger.record(p, l));
        store.commit_pending(vec![first, second]);
        let slot = |s: &FactStore| format!("{:?}", s.receiver(5).and_then(|b| b.slot(3)));
        assert_eq!(slot(&store), slot(&whole));
        assert_eq!(store.receiver(5).and_then(|b| b.slot(3)).unwrap().newest.geometry, 1, "the later tile's fact");
    }

    /// A record keeps its visibility and epoch for every epoch it can hold, an `Option` of it
    /// is four bytes, and revoking past the last epoch drops the records rather than letting an
    /// old one read as trusted.
    #[test]
    fn records_pack_visibility_and_epoch_into_four_bytes() {
        assert_eq!(std::mem::size_of::<Option<Record>>(), 4);
        for epoch in [0, 1, 2, 1 << 20, Record::MAX_EPOCH - 1, Record::MAX_EPOCH] {
            for visible in [false, true] {
                let r = Record::new(visible, epoch);
                assert_eq!((r.visible(), r.epoch()), (visible, epoch));
            }
        }
        assert_eq!(Record::new(true, u32::MAX).epoch(), Record::MAX_EPOCH, "held as the largest");
        let mut memory = WorldMemory::sized_for(4);
        memory.epoch = Record::MAX_EPOCH - 1;
        memory.commit(key(0, 1), true);
        memory.revoke();
        memory.commit(key(0, 2), false);
        assert_eq!((memory.trusted(key(0, 1)), memory.trusted(key(0, 2))), (None, Some(false)));
        memory.revoke();
        assert_eq!((memory.epoch(), memory.len()), (0, 0), "started over");
        assert_eq!(memory.get(key(0, 2)), None, "an epoch-0 record of the old count is gone");
    }

    /// Memory per world record (issue 15): a full world memory sized for its 36 emitters holds
    /// at most 5 heap bytes a record (4 of them the record), however its terms arrived; grown
    /// without the size it holds more, and the same records.
    #[test]
    fn a_full_sized_world_memory_holds_at_most_5_bytes_a_record() {
        let fill = |mut memory: WorldMemory| {
            // Emitters in a scattered order, two a receiver a frame (the guard at budget 2).
            for frame in 0..18 {
                let terms = |i: usize| [(7 * frame + i) % 36, (7 * frame + 18 + i) % 36];
                memory.commit_all(vec![(0..2048).flat_map(|i| terms(i).map(|j| (key(i, j), j % 2 == 0))).collect()]);
            }
            memory
        };
        let (sized, grown) = (fill(WorldMemory::sized_for(36)), fill(WorldMemory::default()));
        assert_eq!((sized.len(), grown.len()), (2048 * 36, 2048 * 36));
        let per_record = |m: &WorldMemory| m.heap_bytes() as f64 / m.len() as f64;
        assert!((4.0..=5.0).contains(&per_record(&sized)), "{} B a record", per_record(&sized));
        assert!(per_record(&grown) > per_record(&sized), "{} B a record", per_record(&grown));
        for i in [0, 1000, 2047] {
            assert_eq!(sized.receiver(i), grown.receiver(i));
        }
    }

    /// Memory per stored fact (issue 15): a full global-ledger store of a floor36 grid, sized
    /// for its 36 emitters, holds at most 16 heap bytes a fact (13 of them the fact's flags,
    /// entry and expiry), and the same store grown fact by fact without the size still stays
    /// under twice that; every fact is kept either way.
    #[test]
    fn a_full_global_ledger_store_holds_at_most_16_bytes_a_fact() {
        let scene = datagen::Scene::generate(100);
        let ledger = Ledger::new(&scene.spheres).unwrap();
        let fact = ledger.record(scene.receiver(0), scene.emitters[0].position);
        let fill = |mut store: FactStore| {
            for j in 0..36 {
                store.commit_all(vec![(0..2048).map(|i| (key(i, j), fact)).collect()]);
            }
            store
        };
        let sized = fill(FactStore::new(Some(Rule::GlobalLedger)).sized_for(36));
        let grown = fill(FactStore::new(Some(Rule::GlobalLedger)));
        assert_eq!((sized.len(), grown.len()), (2048 * 36, 2048 * 36));
        let per_fact = |s: &FactStore| s.heap_bytes() as f64 / s.len() as f64;
        assert!((13.0..=16.0).contains(&per_fact(&sized)), "{} B a fact", per_fact(&sized));
        assert!(per_fact(&grown) < 32.0, "{} B a fact", per_fact(&grown));
        for i in [0, 1000, 2047] {
            for j in [0, 17, 35] {
                let (a, b) = (sized.receiver(i).unwrap(), grown.receiver(i).unwrap());
                assert_eq!(a.newest_visible(j), Some(fact.visible));
                assert_eq!(a.certified(j, &ledger, Rule::GlobalLedger), b.certified(j, &ledger, Rule::GlobalLedger));
                assert!(a.certified(j, &ledger, Rule::GlobalLedger).is_some(), "a fresh fact is certified");
            }
        }
    }

    /// A frame's facts committed at once (receivers in parallel) make the store that committing
    /// them one by one makes, for every rule, including a second frame over existing blocks.
    #[test]
    fn committing_a_frame_at_once_is_committing_it_in_order() {
        let scene = datagen::Scene::generate(100);
        let mut ledger = Ledger::new(&scene.spheres).unwrap();
        let frame = |ledger: &Ledger, shift: usize| -> Vec<(TermKey, Fact)> {
            (0..3_000)
                .flat_map(|i| [(i * 7 + shift) % 36, (i * 11 + 3) % 36, (i + shift) % 36].map(move |j| (i, j)))
                .map(|(i, j)| (key(i, j), ledger.record(scene.receiver(i), scene.emitters[j].position)))
                .collect()
        };
        for rule in [None, Some(Rule::GlobalLedger), Some(Rule::PerSphere), Some(Rule::Snapshot)] {
            // Committed one by one; at once, as tiles of 500 receivers (three facts each, the
            // parallel path); at once, cut mid-receiver (a receiver's run split across two
            // tiles: the serial path).
            let mut stores = [FactStore::new(rule), FactStore::new(rule), FactStore::new(rule)];
            for step in 0..2 {
                if step == 1 {
                    let mut moved = scene.spheres.clone();
                    moved[0].center.x += 0.01;
                    ledger.advance(&moved).unwrap();
                }
                let facts = frame(&ledger, step);
                assert!(facts.len() >= 1 << 13, "large enough for the parallel path");
                facts.iter().for_each(|&(k, f)| stores[0].commit(k, f));
                stores[1].commit_all(facts.chunks(1_500).map(<[_]>::to_vec).collect());
                stores[2].commit_all(facts.chunks(1_001).map(<[_]>::to_vec).collect());
                let [serial, tiled, cut] = &stores;
                assert_eq!((serial.len(), serial.len()), (tiled.len(), cut.len()), "{rule:?}");
                // The same facts in every slot (a frame's commit grows a block once for its
                // highest emitter, so the blocks' lengths may differ).
                let facts = |s: &FactStore, i: usize| {
                    let block = s.receiver(i).unwrap();
                    format!("{:?}", (0..36).map(|j| block.slot(j)).collect::<Vec<_>>())
                };
                for i in 0..3_000 {
                    assert_eq!(facts(serial, i), facts(cut, i), "{rule:?}, receiver {i}");
                    assert_eq!(facts(serial, i), facts(tiled, i), "{rule:?}, receiver {i}");
                }
            }
        }
    }

    /// The global-ledger block check gives the same answers on every kernel this CPU has, and
    /// the per-term rule's: random flags (absent, visible, with an older fact), expiries
    /// around the bound (NaN and infinities included) and facts at and before the current
    /// entry, blocks of 0 to 70 terms.
    #[test]
    fn the_block_check_is_the_same_on_every_kernel() {
        let mut rng = datagen::rng::SceneRng::new("tests/memory/block-check", datagen::rng::Stream::Labels);
        let (bound, now) = (0.25f64, 7u32);
        for trial in 0..2_000 {
            let n = trial % 71;
            let flags: Vec<u8> = (0..n).map(|_| rng.below(8) as u8).collect();
            let expiry: Vec<f64> = (0..n)
                .map(|_| match rng.below(6) {
                    0 => f64::NAN,
                    1 => f64::INFINITY,
                    2 => bound,
                    3 => bound.next_up(),
                    _ => rng.range(0.0, 0.5),
                })
                .collect();
            let geometry: Vec<u32> = (0..n).map(|_| now - rng.below(2) as u32).collect();
            let check = || GlobalCheck { flags: &flags, expiry: &expiry, geometry: &geometry, bound, now };
            let mut want = vec![None; n];
            let mut older = false;
            for j in 0..n {
                let (f, e, g) = (flags[j], expiry[j], geometry[j]);
                let ok = f & PRESENT != 0 && (bound < e || (g == now && !e.is_nan()));
                want[j] = ok.then_some(f & VISIBLE != 0);
                older |= !ok && f & HAS_PREVIOUS != 0;
            }
            let mut got = vec![Some(true); n];
            assert_eq!(global_check_lanes(check(), &mut got), older, "trial {trial}");
            assert_eq!(got, want, "trial {trial}, portable");
            #[cfg(target_arch = "x86_64")]
            if datagen::simd::Kernel::detect() != datagen::simd::Kernel::Portable {
                let mut got = vec![None; n];
                // SAFETY: the CPU has AVX2 (checked above).
                assert_eq!(unsafe { global_check_avx2(check(), &mut got) }, older, "trial {trial}");
                assert_eq!(got, want, "trial {trial}, AVX2");
            }
        }
    }
}
