//! Contact-map data for the CVAE, read through dexfarm's reader API.
//!
//! * The `objects` table (the canonical clouds, a few MB) is read once; the `grasps` table's maps
//!   are streamed shard by shard: an epoch visits the shards in an order drawn from
//!   (seed, epoch), holds `shuffle_shards` of them in a buffer, shuffles the buffer and cuts
//!   batches from it, so memory stays bounded by the buffer, not the dataset.
//! * Train/validation/test split by object: the test objects are whole categories and a fixed
//!   share drawn from the object id alone ([`TestSplit`], the same for every seed and every
//!   model); of the others, an
//!   object's side is drawn from (seed, object id), so no object is in two splits and the split
//!   does not depend on the dataset's order or size. Nothing trains or validates on test
//!   objects.
//! * Augmentation (training only): a random rotation about the object frame's vertical axis z,
//!   Gaussian point jitter (σ = 1 mm, GenDexGrasp) and, when the model takes fewer points than
//!   the dataset's clouds, a random subset of them. Validation uses a fixed subset per object and
//!   no augmentation. Every draw flows from the seed, the epoch and the grasp id.

//!
//! The evaluator's samples are [`evaluator`].

pub mod evaluator;

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use dexfarm::dataset::{ContactMapRow, Dataset, ObjectRow};
use dexfarm::rng::{
    RngExt, Stage, StreamRng, fnv1a64, mix64, sample_indices, shuffle, standard_normal, stream,
};

use crate::model::cvae::CLASSES;

// The split (train / validation / test of objects and scenes) is the farm's, so a dataset's
// `split` columns and the learning runs agree bit for bit (issue #48).
pub use dexfarm::io::split::{Split, TestSplit, split_of, val_or_train};

/// The command-line options of a test split (`train cvae`, `train gpd` and `infer eval` take
/// the same ones, and must be given the same values).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct TestSplitArgs {
    /// Test split: fraction of the objects left out as test ones, drawn from the object id
    /// alone, whatever the seed (default: 0.2).
    #[arg(long)]
    pub test_fraction: Option<f64>,
    /// Test split: fraction of the scenes left out (default: 0.2).
    #[arg(long)]
    pub test_scene_fraction: Option<f64>,
    /// Test split: whole categories left out, comma separated (the category split).
    #[arg(long)]
    pub test_categories: Option<String>,
}

impl TestSplitArgs {
    /// The split these options give ([`TestSplit::from_options`]).
    pub fn split(&self) -> Result<TestSplit> {
        TestSplit::from_options(
            self.test_fraction,
            self.test_scene_fraction,
            self.test_categories.as_deref(),
        )
    }
}

/// Data settings.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct DataConfig {
    /// Hand whose maps are used.
    pub hand: String,
    /// Only grasps flagged `valid` (Q1 ≥ 0.5, penetration within threshold).
    pub only_valid: bool,
    /// Fraction of objects held out for validation.
    pub val_fraction: f64,
    /// Point jitter σ, m (training only).
    pub jitter_m: f32,
    /// Random rotation about the vertical axis (training only).
    pub rotate: bool,
    /// Grasp shards held in the shuffle buffer.
    pub shuffle_shards: usize,
    /// Which map is learnt (default: the contact semantic map Ω).
    #[serde(default)]
    pub target: MapTarget,
    /// The test objects left out (default: [`TestSplit::default`]; a run made before reads as
    /// none).
    #[serde(default = "TestSplit::none")]
    pub test_split: TestSplit,
}

/// The map a CVAE learns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapTarget {
    /// Ω: which finger touches each point (classes 0 none, 1 thumb … 5 little).
    #[default]
    Semantic,
    /// Finger-agnostic contact from GenDexGrasp's contact distance map Ω_d: class 1 where
    /// Ω_d > [`CONTACT_THRESHOLD`], else 0 (the baseline of the paper's Table II).
    Contact,
}

/// Ω_d above this is "contact" for [`MapTarget::Contact`] (Ω_d = 0.5 at an aligned distance of
/// about 14 mm).
pub const CONTACT_THRESHOLD: f32 = 0.5;

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            hand: "dlr_hit2".into(),
            only_valid: true,
            val_fraction: 0.2,
            jitter_m: 0.001,
            rotate: true,
            shuffle_shards: 4,
            target: MapTarget::Semantic,
            test_split: TestSplit::default(),
        }
    }
}

/// One map ready for batching.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Grasp id.
    pub grasp_id: u64,
    /// Index into [`MapData::objects`].
    pub object: usize,
    /// The learnt map at the full cloud: Ω, or 0/1 contact for [`MapTarget::Contact`].
    pub omega: Vec<u8>,
}

/// A batch: `b` clouds of `n` points.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Clouds.
    pub b: usize,
    /// Points per cloud.
    pub n: usize,
    /// Coordinates, object frame (rotated/jittered for training), m, `[b·n·3]`.
    pub xyz: Vec<f32>,
    /// Ω per point, `[b·n]`.
    pub labels: Vec<u8>,
    /// Grasp ids.
    pub grasp_ids: Vec<u64>,
    /// Objects (indices into [`MapData::objects`]).
    pub objects: Vec<usize>,
}

/// The indexed dataset.
pub struct MapData {
    /// The opened dataset.
    pub dataset: Dataset,
    /// Every object row.
    pub objects: Vec<ObjectRow>,
    /// Split of each object.
    pub split: Vec<Split>,
    by_id: HashMap<String, usize>,
    shards: Vec<PathBuf>,
    /// Maps per split (train, validation, test).
    pub maps: [usize; 3],
    /// Class counts of the training maps (for the class weights and the prior baseline).
    pub train_counts: [u64; CLASSES],
    /// Finger sets (bit c−1 for class c) of the training maps.
    pub train_finger_sets: BTreeSet<u8>,
    cfg: DataConfig,
    seed: u64,
}

/// Bit c−1 set for every finger class c with at least `min_points` points in `labels`.
pub fn finger_set(labels: &[u8], min_points: usize) -> u8 {
    let mut counts = [0usize; CLASSES];
    for &l in labels {
        counts[(l as usize).min(CLASSES - 1)] += 1;
    }
    (1..CLASSES)
        .filter(|&c| counts[c] >= min_points.max(1))
        .fold(0u8, |m, c| m | (1 << (c - 1)))
}

/// Points a finger needs in a map of `n` points to count as labelled (4 of 2048, at least 2).
pub fn min_finger_points(n: usize) -> usize {
    (4 * n).div_ceil(2048).max(2)
}

fn normal(r: &mut StreamRng) -> f32 {
    standard_normal(r) as f32
}

/// `count` standard normal draws.
pub fn normals(r: &mut StreamRng, count: usize) -> Vec<f32> {
    (0..count).map(|_| normal(r)).collect()
}

/// A random stream of the learning stage for `(seed, a, b)`.
pub fn learn_rng(seed: u64, a: u64, b: u64) -> StreamRng {
    stream(
        seed,
        Stage::Learn,
        mix64(a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ mix64(b)),
    )
}

/// The fixed evaluation subset of an object's cloud (same for every map of the object).
pub fn eval_subset(seed: u64, object_id: &str, n: usize, k: usize) -> Vec<usize> {
    sample_indices(
        n,
        k,
        &mut learn_rng(seed, u64::MAX, fnv1a64(object_id.as_bytes())),
    )
}

impl MapData {
    /// Open a dataset and index its maps (one pass over the `grasps` shards, one at a time).
    pub fn open(dir: &Path, cfg: &DataConfig, seed: u64) -> Result<Self> {
        let dataset = Dataset::open(dir)?;
        dataset
            .hand(&cfg.hand)
            .with_context(|| format!("{}: data.hand", dir.display()))?;
        let objects = dataset.objects()?;
        anyhow::ensure!(
            !objects.is_empty(),
            "{}: the dataset has no objects",
            dir.display()
        );
        let by_id: HashMap<String, usize> = objects
            .iter()
            .enumerate()
            .map(|(i, o)| (o.object_id.clone(), i))
            .collect();
        cfg.test_split
            .check_categories(objects.iter().map(|o| o.category.as_str()), dir)?;
        let split: Vec<Split> = objects
            .iter()
            .map(|o| split_of(seed, &o.object_id, &o.category, cfg.val_fraction, &cfg.test_split))
            .collect();
        let shards = dataset.files("grasps");
        let mut me = Self {
            dataset,
            objects,
            split,
            by_id,
            shards,
            maps: [0, 0, 0],
            train_counts: [0; CLASSES],
            train_finger_sets: BTreeSet::new(),
            cfg: cfg.clone(),
            seed,
        };
        for s in 0..me.shards.len() {
            for m in me.read_shard(s)? {
                let side = me.split[m.object];
                me.maps[side as usize] += 1;
                if side == Split::Train {
                    for &l in &m.omega {
                        me.train_counts[(l as usize).min(CLASSES - 1)] += 1;
                    }
                    me.train_finger_sets
                        .insert(finger_set(&m.omega, min_finger_points(m.omega.len())));
                }
            }
        }
        anyhow::ensure!(
            me.maps[0] > 0,
            "{}: no training maps for hand {} (only_valid = {})",
            dir.display(),
            cfg.hand,
            cfg.only_valid
        );
        Ok(me)
    }

    /// The data settings.
    pub fn config(&self) -> &DataConfig {
        &self.cfg
    }

    /// The selected maps of one shard (hand and validity filtered).
    pub fn read_shard(&self, s: usize) -> Result<Vec<Sample>> {
        let f = &self.shards[s];
        let rows: Vec<ContactMapRow> = self.dataset.read_contact_maps(f)?;
        let mut out = Vec::new();
        for r in rows {
            if r.hand != self.cfg.hand || (self.cfg.only_valid && !r.valid) {
                continue;
            }
            let object = *self.by_id.get(&r.object_id).with_context(|| {
                format!(
                    "{}: grasp {} names object {} that is not in the objects table",
                    f.display(),
                    r.grasp_id,
                    r.object_id
                )
            })?;
            anyhow::ensure!(
                r.contact_semantic.len() == self.objects[object].points.len(),
                "{}: grasp {}: Ω has {} points, the object cloud {}",
                f.display(),
                r.grasp_id,
                r.contact_semantic.len(),
                self.objects[object].points.len()
            );
            let omega = match self.cfg.target {
                MapTarget::Semantic => r.contact_semantic,
                MapTarget::Contact => r
                    .contact_distance
                    .iter()
                    .map(|&v| u8::from(v > CONTACT_THRESHOLD))
                    .collect(),
            };
            out.push(Sample {
                grasp_id: r.grasp_id,
                object,
                omega,
            });
        }
        Ok(out)
    }

    /// Objects of a split, in dataset order.
    pub fn objects_of(&self, split: Split) -> Vec<usize> {
        (0..self.objects.len())
            .filter(|&i| self.split[i] == split)
            .collect()
    }

    /// Number of grasp shards.
    pub fn shard_count(&self) -> usize {
        self.shards.len()
    }

    /// The batches of one epoch of a split, streamed (see the module docs).
    pub fn batches(&self, split: Split, epoch: u64, batch: usize, points: usize) -> Batches<'_> {
        let mut order: Vec<usize> = (0..self.shards.len()).collect();
        if split == Split::Train {
            shuffle(&mut order, &mut learn_rng(self.seed, epoch, 0x5348_4152_4453));
        }
        Batches {
            data: self,
            split,
            epoch,
            batch: batch.max(1),
            points,
            order,
            next_shard: 0,
            buffer: Vec::new(),
            pos: 0,
        }
    }

    /// Turn samples into a batch of `points`-point clouds (augmented when `train`).
    pub fn make_batch(&self, samples: &[Sample], points: usize, train: bool, epoch: u64) -> Batch {
        let mut xyz = Vec::with_capacity(samples.len() * points * 3);
        let mut labels = Vec::with_capacity(samples.len() * points);
        for s in samples {
            let o = &self.objects[s.object];
            let n = o.points.len();
            let (idx, rot, jitter) = if train {
                let mut r = learn_rng(self.seed, epoch, s.grasp_id);
                let idx = sample_indices(n, points, &mut r);
                let th: f32 = if self.cfg.rotate {
                    r.random_range(0.0..std::f32::consts::TAU)
                } else {
                    0.0
                };
                (idx, th, Some(r))
            } else {
                (eval_subset(self.seed, &o.object_id, n, points), 0.0, None)
            };
            let (sn, cs) = rot.sin_cos();
            let mut jr = jitter;
            for &i in &idx {
                let p = o.points[i];
                let mut q = [cs * p[0] - sn * p[1], sn * p[0] + cs * p[1], p[2]];
                if let Some(r) = jr.as_mut()
                    && self.cfg.jitter_m > 0.0
                {
                    for v in &mut q {
                        *v += self.cfg.jitter_m * normal(r);
                    }
                }
                xyz.extend(q);
                labels.push(s.omega[i]);
            }
        }
        Batch {
            b: samples.len(),
            n: points,
            xyz,
            labels,
            grasp_ids: samples.iter().map(|s| s.grasp_id).collect(),
            objects: samples.iter().map(|s| s.object).collect(),
        }
    }
}

/// The streamed batches of one epoch.
pub struct Batches<'a> {
    data: &'a MapData,
    split: Split,
    epoch: u64,
    batch: usize,
    points: usize,
    order: Vec<usize>,
    next_shard: usize,
    buffer: Vec<Sample>,
    pos: usize,
}

impl Iterator for Batches<'_> {
    type Item = Result<Batch>;

    fn next(&mut self) -> Option<Self::Item> {
        let train = self.split == Split::Train;
        loop {
            let left = self.buffer.len() - self.pos;
            let more = self.next_shard < self.order.len();
            if left >= self.batch || (!more && left > 0) {
                let end = (self.pos + self.batch).min(self.buffer.len());
                let b = self
                    .data
                    .make_batch(&self.buffer[self.pos..end], self.points, train, self.epoch);
                self.pos = end;
                return Some(Ok(b));
            }
            if !more {
                return None;
            }
            // refill: keep the remainder, read the next group of shards, shuffle
            let mut buf: Vec<Sample> = self.buffer.drain(self.pos..).collect();
            self.pos = 0;
            let group = if train {
                self.data.cfg.shuffle_shards.max(1)
            } else {
                1
            };
            for _ in 0..group {
                if self.next_shard >= self.order.len() {
                    break;
                }
                let s = self.order[self.next_shard];
                self.next_shard += 1;
                match self.data.read_shard(s) {
                    Ok(v) => buf.extend(v.into_iter().filter(|m| self.data.split[m.object] == self.split)),
                    Err(e) => return Some(Err(e)),
                }
            }
            if train {
                shuffle(
                    &mut buf,
                    &mut learn_rng(
                        self.data.seed,
                        self.epoch,
                        0x4255_4646_0000 + self.next_shard as u64,
                    ),
                );
            }
            self.buffer = buf;
        }
    }
}
