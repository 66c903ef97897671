//! Scene-id ranges and their uses (PROTOCOL §2). Disjoint by construction: a [`SplitPlan`] can
//! only be built through [`SplitPlan::new`], which refuses any overlap between its splits and
//! with the study and reserved ranges, so no code path can train on an evaluation scene.

use std::fmt;
use std::ops::RangeInclusive;

use crate::error::{DatagenError, Result};

/// An inclusive, non-empty range of scene ids, written `a-b` (or a single id `a`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct SceneRange {
    pub first: u32,
    pub last: u32,
}

impl SceneRange {
    pub fn new(first: u32, last: u32) -> Result<Self> {
        if first > last {
            return Err(DatagenError::BadRange {
                text: format!("{first}-{last}"),
                why: "first id is larger than last".into(),
            });
        }
        Ok(SceneRange { first, last })
    }
    pub fn ids(&self) -> RangeInclusive<u32> {
        self.first..=self.last
    }
    pub fn len(&self) -> usize {
        (self.last - self.first) as usize + 1
    }
    pub fn is_empty(&self) -> bool {
        false
    }
    pub fn overlaps(&self, o: &SceneRange) -> bool {
        self.first <= o.last && o.first <= self.last
    }
    pub fn contains(&self, id: u32) -> bool {
        self.ids().contains(&id)
    }
}

/// One part of a deterministic partition of a scene range into `count` contiguous shards
/// (written `index/count`, 0-based, as Slurm array and Kubernetes Indexed Job indices are).
/// Shard `k` covers the ids `first + ⌊k·len/count⌋ ..= first + ⌊(k+1)·len/count⌋ - 1`: every id in
/// exactly one shard, in order, so merging the shards' rows in shard order is the single run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = DatagenError;
    fn from_str(text: &str) -> Result<Self> {
        let bad = |why: &str| DatagenError::BadShard { text: text.into(), why: why.into() };
        let (i, n) = text.split_once('/').ok_or_else(|| bad("expected index/count, e.g. 0/8"))?;
        let index: u32 = i.trim().parse().map_err(|_| bad("the index is not a number"))?;
        let count: u32 = n.trim().parse().map_err(|_| bad("the count is not a number"))?;
        if count == 0 || index >= count {
            return Err(bad("need 0 <= index < count"));
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl SceneRange {
    /// The ids of `shard`, or None when the shard is empty (more shards than scenes).
    pub fn shard(&self, shard: Shard) -> Option<SceneRange> {
        let len = self.len() as u64;
        let at = |k: u64| self.first as u64 + k * len / shard.count as u64;
        let (lo, hi) = (at(shard.index as u64), at(shard.index as u64 + 1));
        (hi > lo).then(|| SceneRange { first: lo as u32, last: (hi - 1) as u32 })
    }
}

impl fmt::Display for SceneRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}-{}", self.first, self.last)
    }
}

impl std::str::FromStr for SceneRange {
    type Err = DatagenError;
    fn from_str(text: &str) -> Result<Self> {
        let bad = |why: &str| DatagenError::BadRange { text: text.into(), why: why.into() };
        let num = |s: &str| s.trim().parse::<u32>().map_err(|_| bad("ids are non-negative integers"));
        match text.split_once('-') {
            Some((a, b)) => SceneRange::new(num(a)?, num(b)?).map_err(|_| bad("first id is larger than last")),
            None => {
                let a = num(text)?;
                Ok(SceneRange { first: a, last: a })
            }
        }
    }
}

/// The three prior-training splits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Split {
    /// The scenes the prior is fitted on (default 0-47).
    Train,
    /// The scenes that choose the checkpoint's epoch (default 48-55; alias `validation`).
    #[cfg_attr(feature = "clap", value(alias = "validation"))]
    Val,
    /// Held out for the reported scores (default 56-63).
    Test,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "train" => Ok(Split::Train),
            "val" | "validation" => Ok(Split::Val),
            "test" => Ok(Split::Test),
            other => Err(DatagenError::UnknownSplit(other.into())),
        }
    }
}

impl fmt::Display for Split {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Ranges used by the studies and held back for independent evaluation (PROTOCOL §2). Prior
/// splits may not touch them.
pub const PROTECTED: [(&str, SceneRange); 5] = [
    ("E8 study", SceneRange { first: 100, last: 107 }),
    ("E9 study", SceneRange { first: 300, last: 307 }),
    ("E10 study", SceneRange { first: 400, last: 411 }),
    ("E11 study", SceneRange { first: 600, last: 607 }),
    ("reserved independent evaluation", SceneRange { first: 900, last: 999 }),
];

/// Train / validation / test scene ranges, proven pairwise disjoint and clear of [`PROTECTED`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitPlan {
    train: SceneRange,
    val: SceneRange,
    test: SceneRange,
}

impl Default for SplitPlan {
    /// PROTOCOL §2: train 0-47, validation 48-55, test 56-63.
    fn default() -> Self {
        SplitPlan::new(
            SceneRange { first: 0, last: 47 },
            SceneRange { first: 48, last: 55 },
            SceneRange { first: 56, last: 63 },
        )
        .expect("the protocol's ranges are disjoint")
    }
}

impl SplitPlan {
    pub fn new(train: SceneRange, val: SceneRange, test: SceneRange) -> Result<Self> {
        let mut uses =
            vec![("train split".to_string(), train), ("val split".to_string(), val), ("test split".to_string(), test)];
        uses.extend(PROTECTED.iter().map(|(n, r)| (n.to_string(), *r)));
        check_disjoint(&uses)?;
        Ok(SplitPlan { train, val, test })
    }
    pub fn range(&self, split: Split) -> SceneRange {
        match split {
            Split::Train => self.train,
            Split::Val => self.val,
            Split::Test => self.test,
        }
    }
}

/// Refuse a set of (use, range) pairs that overlap; used when files made separately
/// (e.g. a train and a val dataset) are brought together.
pub fn check_disjoint(uses: &[(String, SceneRange)]) -> Result<()> {
    for (i, (an, a)) in uses.iter().enumerate() {
        for (bn, b) in &uses[i + 1..] {
            if a.overlaps(b) {
                return Err(DatagenError::Overlap {
                    a: a.to_string(),
                    a_use: an.clone(),
                    b: b.to_string(),
                    b_use: bn.clone(),
                });
            }
        }
    }
    Ok(())
}
