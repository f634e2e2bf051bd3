//! How `--shard k/n` splits a sweep: each shard takes whole θ = 0 classes (the designs that
//! share one evaluation within a run, `crate::mechanism::class_key`), so that the shards of a
//! sweep together evaluate no more classes than one run does; designs without a class key are
//! dealt out one by one.
//!
//! The rule ([`ShardPlan`]): one counting pass over the grid gives every class its size; the
//! designs without a class key go round robin by their rank among them (the j-th to shard
//! j mod n); then the classes, largest first (ties: the one whose first design comes first),
//! each go to the shard with the fewest designs so far (ties: the lowest shard). The shards'
//! design counts then differ by at most the largest class. A grid of more than
//! [`PLAN_CLASS_LIMIT`] classes (memory) puts each class on the shard of a hash of its key
//! instead, which balances well at that many classes per shard. Either way a design's shard
//! depends only on the design, the grid and n, so every run of a shard takes the same designs
//! in index order.

use super::grid::SweepGrid;
use crate::design::Design;
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

/// Which of n shards a run evaluates (k from 1); [`ShardPlan`] says which designs that is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

/// The most shards a sweep is split into (the plan keeps a count per shard).
pub const MAX_SHARDS: u64 = 1 << 20;

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("'{s}' is not k/n (for example 2/8)"))?;
        let k: u64 = k
            .trim()
            .parse()
            .map_err(|_| format!("'{k}' is not a whole number"))?;
        let n: u64 = n
            .trim()
            .parse()
            .map_err(|_| format!("'{n}' is not a whole number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("shard {k}/{n} is out of range: need 1 <= k <= n"));
        }
        if n > MAX_SHARDS {
            return Err(format!("{n} shards is too many: at most {MAX_SHARDS}"));
        }
        Ok(Shard { k, n })
    }
}

/// How a folder's sweep was split into shards (`shard_rule` in sweep.json).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShardRule {
    /// Designs by index: shard k took the designs whose index i has i mod n = k − 1. What a
    /// folder without the field holds (written by an older version); it split the θ = 0
    /// classes, and `merge` and `--resume` refuse such shards.
    IndexModN,
    /// Whole θ = 0 classes ([`ShardPlan`]): this version's rule.
    Classes,
}

impl ShardRule {
    /// The rule of a sweep.json that does not name one: it predates the field.
    pub fn unrecorded() -> ShardRule {
        ShardRule::IndexModN
    }
}

/// Classes a plan counts one by one (some 100 bytes each); a grid with more is split by a hash
/// of the class key.
pub const PLAN_CLASS_LIMIT: usize = 1 << 18;

/// Which designs of a grid each of n shards takes (see the module's documentation).
pub struct ShardPlan<'a> {
    grid: &'a SweepGrid,
    n: u64,
    /// The shard (from 0) of each θ = 0 class; `None` where the grid has too many classes and
    /// the shard is a hash of the key.
    classes: Option<HashMap<crate::mechanism::ClassKey, u32>>,
    /// Designs of each shard.
    sizes: Vec<u64>,
}

/// The mechanism's exact class of a design, if it has one.
fn class_key(d: &Design) -> Option<crate::mechanism::ClassKey> {
    crate::mechanism::class_key(d)
}

/// A fixed hash of a class key (splitmix64 steps: the same on every platform and version).
fn hash(key: &crate::mechanism::ClassKey) -> u64 {
    let mix = |mut z: u64| {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    key.iter().fold(0x9e37_79b9_7f4a_7c15, |h, &w| mix(h ^ w))
}

impl<'a> ShardPlan<'a> {
    /// The split of `grid` into `n` shards: classes assigned by size, or by hash where the grid
    /// has more than [`PLAN_CLASS_LIMIT`] classes. One pass over the grid's designs.
    pub fn new(grid: &'a SweepGrid, n: u64) -> ShardPlan<'a> {
        ShardPlan::with_class_limit(grid, n, PLAN_CLASS_LIMIT)
    }

    /// The split by a hash of the class key, whatever the number of classes (what a grid of
    /// more than [`PLAN_CLASS_LIMIT`] classes gets).
    pub fn by_hash(grid: &'a SweepGrid, n: u64) -> ShardPlan<'a> {
        ShardPlan::with_class_limit(grid, n, 0)
    }

    fn with_class_limit(grid: &'a SweepGrid, n: u64, limit: usize) -> ShardPlan<'a> {
        assert!((1..=MAX_SHARDS).contains(&n), "1 <= n <= {MAX_SHARDS}");
        // Per class: its designs and its first design's index; and the sizes the hash gives,
        // in case the classes turn out too many to keep.
        let mut counted: Option<HashMap<crate::mechanism::ClassKey, (u64, u64)>> =
            Some(HashMap::new());
        let mut hashed = vec![0u64; n as usize];
        let mut keyless = 0u64;
        for (i, d) in grid.designs() {
            let Some(key) = class_key(&d) else {
                hashed[(keyless % n) as usize] += 1;
                keyless += 1;
                continue;
            };
            hashed[(hash(&key) % n) as usize] += 1;
            if let Some(map) = &mut counted {
                map.entry(key).or_insert((0, i)).0 += 1;
                if map.len() > limit {
                    counted = None;
                }
            }
        }
        let Some(counted) = counted else {
            return ShardPlan {
                grid,
                n,
                classes: None,
                sizes: hashed,
            };
        };
        // The keyless designs round robin, then the classes largest first onto the emptiest
        // shard (ties to the lowest one).
        let mut sizes: Vec<u64> = (0..n)
            .map(|s| keyless / n + u64::from(s < keyless % n))
            .collect();
        let mut order: Vec<(crate::mechanism::ClassKey, u64, u64)> = counted
            .into_iter()
            .map(|(key, (size, first))| (key, size, first))
            .collect();
        order.sort_unstable_by_key(|&(_, size, first)| (Reverse(size), first));
        let mut emptiest: BinaryHeap<Reverse<(u64, u32)>> = sizes
            .iter()
            .enumerate()
            .map(|(s, &size)| Reverse((size, s as u32)))
            .collect();
        let mut classes = HashMap::with_capacity(order.len());
        for (key, size, _) in order {
            let Reverse((load, s)) = emptiest.pop().expect("n >= 1 shards");
            classes.insert(key, s);
            sizes[s as usize] += size;
            emptiest.push(Reverse((load + size, s)));
        }
        ShardPlan {
            grid,
            n,
            classes: Some(classes),
            sizes,
        }
    }

    /// Designs of the grid.
    pub fn total(&self) -> u64 {
        self.sizes.iter().sum()
    }

    /// Designs of shard k (from 1).
    pub fn designs_in(&self, k: u64) -> u64 {
        self.sizes[(k - 1) as usize]
    }

    /// Whether classes were assigned by size (rather than by hash).
    pub fn by_size(&self) -> bool {
        self.classes.is_some()
    }

    /// The designs of shard k (from 1), numbered as in the whole grid, in index order.
    pub fn designs(&self, k: u64) -> impl Iterator<Item = (u64, Design)> + '_ {
        assert!((1..=self.n).contains(&k), "shard {k} of {}", self.n);
        let mut keyless = 0u64;
        self.grid
            .designs()
            .filter(move |(_, d)| self.shard_of(d, &mut keyless) == k - 1)
    }

    /// The shard (from 0) of a design, given the designs without a class key before it (and
    /// counting it if it is one).
    fn shard_of(&self, d: &Design, keyless: &mut u64) -> u64 {
        match (class_key(d), &self.classes) {
            (None, _) => {
                *keyless += 1;
                (*keyless - 1) % self.n
            }
            (Some(key), Some(classes)) => u64::from(classes[&key]),
            (Some(key), None) => hash(&key) % self.n,
        }
    }
}
