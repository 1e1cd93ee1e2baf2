//! The evaluator's samples (PointNetGPD++, [`crate::model::evaluator`]).
//!
//! # Data
//! Rows of the dataset's `scene_grasps` table (through the reader API, joined to their object
//! grasps), for one hand:
//! * H: the hand's surface points at the grasp joints, wrist frame (the hand model's forward
//!   kinematics), subsampled to `hand.points`;
//! * P: the scene's partial cloud points inside the run's crop cylinder, moved into the wrist
//!   frame, subsampled (or repeated, when fewer) to `scene.points`; a grasp whose crop is empty
//!   gets P at the wrist origin;
//! * split by scene *and* object: a row is for validation when its scene is held out
//!   (`val_fraction` of the scenes, drawn from the seed), for training when its scene and its
//!   object are both training ones; training rows on held-out objects are dropped, so
//!   validation objects are never trained on in any scene; test scenes and the rows of test
//!   objects ([`crate::data::TestSplit`]) are left out everywhere;
//! * class-balanced sampling: every training draw picks a class uniformly among the classes
//!   present, then a row of that class, from the seed and the epoch; jitter σ = `jitter_m`.
//!
//! The samples are built once, in memory (a few KB each); scenes are read shard by shard.

use std::path::Path;

use anyhow::{Context, Result};
use dexfarm::dataset::Dataset;
use dexfarm::rng::{RngExt, sample_indices};
use serde::{Deserialize, Serialize};

use crate::data::{Split, TestSplit, learn_rng, split_of};
use crate::model::evaluator::{GPD_CLASSES, GpdConfig};
use crate::model::geom::BatchGeom;

/// Data settings.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GpdDataConfig {
    /// Hand whose scene grasps are learnt (default: `dlr_hit2`).
    pub hand: String,
    /// Fraction of scenes held out (default: `0.2`); objects are held out with the same fraction.
    pub val_fraction: f64,
    /// Training point jitter σ, m (default: `0.001`).
    pub jitter_m: f32,
    /// The test objects and scenes left out (default: [`TestSplit::default`]; a run made before
    /// reads as none).
    #[serde(default = "TestSplit::none")]
    pub test_split: TestSplit,
}

impl Default for GpdDataConfig {
    fn default() -> Self {
        Self {
            hand: "dlr_hit2".into(),
            val_fraction: 0.2,
            jitter_m: 0.001,
            test_split: TestSplit::default(),
        }
    }
}

/// One scene grasp as the evaluator sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct GpdSample {
    /// Scene.
    pub scene_id: u64,
    /// Instance of the grasped object (1-based).
    pub instance: u16,
    /// Its object id.
    pub object_id: String,
    /// The object grasp (row of the `grasps` table).
    pub grasp_id: u64,
    /// Label: 0 collision, 1 negative, 2 positive.
    pub class: u8,
    /// H, wrist frame, `[K_h·3]`, m.
    pub hand_xyz: Vec<f32>,
    /// P, wrist frame, `[K_s·3]`, m.
    pub scene_xyz: Vec<f32>,
    /// Scene points in the crop before resampling.
    pub crop_points: usize,
}

/// The scene grasps of a dataset, split.
pub struct GpdData {
    cfg: GpdDataConfig,
    /// Training samples.
    pub train: Vec<GpdSample>,
    /// Validation samples.
    pub val: Vec<GpdSample>,
    /// Training-scene rows dropped because their object is a validation one.
    pub dropped: usize,
    /// Rows left out for the test split: every row of a test scene, and the rows of test objects
    /// in the other scenes.
    pub test_rows: usize,
}

const GPD_TAG: u64 = 0x0047_5044_2b2b;

/// Resample `pts` (`[n·3]`) to `k` points: a seeded subset, or every point repeated in order
/// when there are fewer; the origin when empty.
fn resample(pts: &[f32], k: usize, rng: &mut dexfarm::rng::StreamRng) -> Vec<f32> {
    let n = pts.len() / 3;
    if n == 0 {
        return vec![0.0; k * 3];
    }
    let idx: Vec<usize> = if n >= k {
        sample_indices(n, k, rng)
    } else {
        (0..k).map(|i| i % n).collect()
    };
    idx.iter()
        .flat_map(|&i| pts[i * 3..i * 3 + 3].iter().copied())
        .collect()
}

pub use dexfarm::io::split::scene_split;

/// The evaluator's inputs for a hand configuration: H (the hand's surface points at joints `q`,
/// wrist frame) and P (the points of `scene_cloud` (scene frame) inside the crop cylinder at
/// `scene_from_wrist`, moved to the wrist frame), resampled to the model's sizes; and how many
/// points the crop held.
pub fn gpd_input(
    hand: &dexfarm::hand::HandModel,
    q: &[f64],
    scene_from_wrist: &dexfarm::math::Pose,
    scene_cloud: &[[f32; 3]],
    crop: &dexfarm::scene::CropSpec,
    cfg: &GpdConfig,
    rng: &mut dexfarm::rng::StreamRng,
) -> (Vec<f32>, Vec<f32>, usize) {
    let (h, _) = dexfarm::scene::hand_cloud(hand, &dexfarm::math::Pose::identity(), q);
    let h: Vec<f32> = h
        .iter()
        .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    let idx = dexfarm::scene::crop_indices(scene_cloud, scene_from_wrist, &hand.approach_wrist, crop);
    let wrist_from_scene = scene_from_wrist.inverse();
    let p: Vec<f32> = idx
        .iter()
        .flat_map(|&i| {
            let q = scene_cloud[i as usize];
            let w =
                wrist_from_scene * dexfarm::math::P3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]));
            [w.x as f32, w.y as f32, w.z as f32]
        })
        .collect();
    (
        resample(&h, cfg.hand.points, rng),
        resample(&p, cfg.scene.points, rng),
        idx.len(),
    )
}

impl GpdData {
    /// Read every scene grasp of `cfg.hand` from the dataset at `dir`.
    pub fn open(dir: &Path, cfg: &GpdDataConfig, model: &GpdConfig, seed: u64) -> Result<Self> {
        let ds = Dataset::open(dir)?;
        let hand = ds
            .hand(&cfg.hand)
            .with_context(|| format!("--hand: `{}` is not a hand of {}", cfg.hand, dir.display()))?
            .clone();
        let crop = ds.manifest.settings.spec.labels.crop_for(&hand.name);
        let (mut train, mut val, mut dropped, mut test_rows) = (Vec::new(), Vec::new(), 0usize, 0usize);
        let objects = ds.objects()?;
        cfg.test_split
            .check_categories(objects.iter().map(|o| o.category.as_str()), dir)?;
        let category: std::collections::HashMap<String, String> =
            objects.into_iter().map(|o| (o.object_id, o.category)).collect();
        for scene in ds.scenes() {
            let scene = scene?;
            let split = scene_split(seed, scene.scene_id, cfg.val_fraction, &cfg.test_split);
            for (row, sg) in ds.scene_grasps_of(&scene)?.into_iter().enumerate() {
                if sg.grasp.hand != hand.name {
                    continue;
                }
                let object_id = sg.grasp.object_id.clone();
                let cat = category.get(&object_id).with_context(|| {
                    format!(
                        "{}: scene {}: object {object_id} is not in the objects table",
                        dir.display(),
                        scene.scene_id
                    )
                })?;
                let obj_split = split_of(seed, &object_id, cat, cfg.val_fraction, &cfg.test_split);
                // test scenes and test objects nowhere, validation objects only in validation scenes
                if split == Split::Test || obj_split == Split::Test {
                    test_rows += 1;
                    continue;
                }
                if split == Split::Train && obj_split == Split::Val {
                    dropped += 1;
                    continue;
                }
                let mut rng = learn_rng(seed ^ GPD_TAG, scene.scene_id, row as u64);
                let (hand_xyz, scene_xyz, crop_points) = gpd_input(
                    &hand,
                    &sg.grasp.q,
                    &sg.scene_from_wrist,
                    &scene.cloud_points,
                    &crop,
                    model,
                    &mut rng,
                );
                let s = GpdSample {
                    scene_id: scene.scene_id,
                    instance: sg.instance,
                    object_id,
                    grasp_id: sg.grasp.grasp_id,
                    class: sg.class.min(2),
                    hand_xyz,
                    scene_xyz,
                    crop_points,
                };
                if split == Split::Train {
                    train.push(s)
                } else {
                    val.push(s)
                }
            }
        }
        Ok(Self {
            cfg: cfg.clone(),
            train,
            val,
            dropped,
            test_rows,
        })
    }

    /// The settings it was opened with.
    pub fn config(&self) -> &GpdDataConfig {
        &self.cfg
    }

    /// Samples of a split.
    pub fn split(&self, s: Split) -> &[GpdSample] {
        match s {
            Split::Train => &self.train,
            Split::Val => &self.val,
            Split::Test => &[],
        }
    }

    /// Rows per class of a split.
    pub fn counts(&self, s: Split) -> [usize; GPD_CLASSES] {
        let mut c = [0; GPD_CLASSES];
        for x in self.split(s) {
            c[x.class as usize] += 1;
        }
        c
    }

    /// The class-balanced training order of an epoch: `draws` draws (0: as many as training
    /// rows), each a present class at random, then a row of it at random.
    pub fn balanced_order(&self, seed: u64, epoch: u64, draws: usize) -> Vec<usize> {
        let mut by_class: Vec<Vec<usize>> = vec![Vec::new(); GPD_CLASSES];
        for (i, s) in self.train.iter().enumerate() {
            by_class[s.class as usize].push(i);
        }
        let present: Vec<&Vec<usize>> = by_class.iter().filter(|v| !v.is_empty()).collect();
        if present.is_empty() {
            return Vec::new();
        }
        let mut rng = learn_rng(seed ^ GPD_TAG, epoch, u64::MAX);
        let draws = if draws == 0 { self.train.len() } else { draws };
        (0..draws)
            .map(|_| {
                let c = present[(rng.random::<f64>() * present.len() as f64) as usize % present.len()];
                c[(rng.random::<f64>() * c.len() as f64) as usize % c.len()]
            })
            .collect()
    }
}

/// A batch: geometry of both clouds and the labels.
pub struct GpdBatch {
    /// Hand clouds.
    pub hand: BatchGeom,
    /// Scene crops.
    pub scene: BatchGeom,
    /// Labels.
    pub class: Vec<u8>,
}

/// Assemble a batch; `jitter` = Some((σ m, rng stream key)) adds Gaussian jitter to both clouds.
pub fn make_batch(cfg: &GpdConfig, samples: &[&GpdSample], jitter: Option<(f32, u64, u64, u64)>) -> GpdBatch {
    let mut h: Vec<f32> = samples.iter().flat_map(|s| s.hand_xyz.iter().copied()).collect();
    let mut p: Vec<f32> = samples.iter().flat_map(|s| s.scene_xyz.iter().copied()).collect();
    if let Some((sigma, seed, epoch, step)) = jitter
        && sigma > 0.0
    {
        let mut rng = learn_rng(seed ^ GPD_TAG ^ 0x4a49_5454, epoch, step);
        for v in h.iter_mut().chain(p.iter_mut()) {
            *v += sigma * dexfarm::rng::standard_normal(&mut rng) as f32;
        }
    }
    let b = samples.len();
    GpdBatch {
        hand: BatchGeom::new(&h, b, cfg.hand.points, &cfg.hand.level_specs()),
        scene: BatchGeom::new(&p, b, cfg.scene.points, &cfg.scene.level_specs()),
        class: samples.iter().map(|s| s.class).collect(),
    }
}
