//! PointNetGPD++, the grasp evaluator (ContactDexNet, "Grasp Evaluation Model"): two PointNet++
//! encoders — the hand point cloud H at the grasp and the partial scene points P inside the
//! crop cylinder around the grasp, both in the hand (wrist) frame — whose global features are
//! concatenated and classified into 3 classes (0 collision, 1 negative, 2 positive) with
//! cross-entropy; Adam (paper: lr 1e-3).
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
//!
//! (Over 600 lines: the evaluator's model, data, training and metrics; splitting it as burn's guide
//! does (model, data, train) is part of issue #47's layout of `learn/`, not done yet.)

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::activation::{log_softmax, relu, softmax};
use dexfarm::dataset::Dataset;
use dexfarm::rng::{RngExt, sample_indices};
use serde::{Deserialize, Serialize};

use crate::data::{Split, TestSplit, learn_rng, split_of};
use crate::geom::BatchGeom;
use crate::pointnet::{BackboneConfig, Encoder, SaConfig, coord_features};
use crate::train::{
    Progress, compute_device, load_checkpoint, open_run, read_history_of, save_epoch, scalar,
};

/// Classes of a scene grasp: 0 collision, 1 negative, 2 positive.
pub const GPD_CLASSES: usize = 3;

/// Model sizes.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GpdConfig {
    /// Encoder of the hand cloud H.
    pub hand: BackboneConfig,
    /// Encoder of the cropped scene points P.
    pub scene: BackboneConfig,
    /// Hidden widths of the classifier on the concatenated global features.
    pub head: Vec<usize>,
}

fn backbone(
    points: usize,
    centres: [usize; 2],
    radii_m: [f32; 2],
    samples: usize,
    widths: [[usize; 3]; 2],
    global: Vec<usize>,
) -> BackboneConfig {
    BackboneConfig {
        points,
        sa: (0..2)
            .map(|i| SaConfig {
                centres: centres[i],
                radius_m: radii_m[i],
                samples,
                mlp: widths[i].to_vec(),
            })
            .collect(),
        global_mlp: global,
    }
}

impl GpdConfig {
    /// Trains on 2 CPU cores: 256 points per cloud.
    pub fn small() -> Self {
        let b = || {
            backbone(
                256,
                [64, 16],
                [0.03, 0.08],
                16,
                [[32, 32, 64], [64, 64, 128]],
                vec![128, 256],
            )
        };
        Self {
            hand: b(),
            scene: b(),
            head: vec![256, 128],
        }
    }

    /// Paper-sized: 1024 points per cloud, PointNet++ SSG widths.
    pub fn paper() -> Self {
        let b = || {
            backbone(
                1024,
                [256, 64],
                [0.02, 0.06],
                32,
                [[64, 64, 128], [128, 128, 256]],
                vec![256, 512, 1024],
            )
        };
        Self {
            hand: b(),
            scene: b(),
            head: vec![512, 256],
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "small" => Ok(Self::small()),
            "paper" => Ok(Self::paper()),
            other => anyhow::bail!("preset: unknown preset `{other}` (small, paper)"),
        }
    }

    /// Check the sizes fit together.
    pub fn validate(&self) -> Result<()> {
        for (name, b) in [("hand", &self.hand), ("scene", &self.scene)] {
            anyhow::ensure!(
                !b.sa.is_empty() && !b.global_mlp.is_empty(),
                "{name}: needs set abstraction levels and a global mlp"
            );
            let mut n = b.points;
            for (i, s) in b.sa.iter().enumerate() {
                anyhow::ensure!(
                    s.centres > 0 && s.centres <= n,
                    "{name}.sa[{i}].centres: {} of {n} points",
                    s.centres
                );
                anyhow::ensure!(
                    s.radius_m > 0.0 && s.samples > 0 && !s.mlp.is_empty(),
                    "{name}.sa[{i}]: radius, samples and mlp must be positive / non-empty"
                );
                n = s.centres;
            }
        }
        Ok(())
    }
}

/// The evaluator.
#[derive(Module, Debug)]
pub struct Gpd {
    hand: Encoder,
    scene: Encoder,
    head: Vec<Linear>,
    out: Linear,
}

impl Gpd {
    /// A fresh model (parameters drawn from the device seed, in module order).
    pub fn new(cfg: &GpdConfig, device: &Device) -> Self {
        let mut c = cfg.hand.global_width() + cfg.scene.global_width();
        let mut head = Vec::new();
        for &w in &cfg.head {
            head.push(LinearConfig::new(c, w).init(device));
            c = w;
        }
        let m = Self {
            hand: Encoder::new(3, &cfg.hand, device),
            scene: Encoder::new(3, &cfg.scene, device),
            head,
            out: LinearConfig::new(c, GPD_CLASSES).init(device),
        };
        m.visit(&mut crate::cvae::Touch);
        m
    }

    /// Logits `[B, 3]` from the hand clouds `gh` and the scene crops `gs` (wrist frame).
    pub fn forward(&self, gh: &BatchGeom, gs: &BatchGeom) -> Tensor<2> {
        let device = self.out.weight.device();
        let (_, fh) = self.hand.forward(coord_features(gh, &device), gh);
        let (_, fs) = self.scene.forward(coord_features(gs, &device), gs);
        let mut x = Tensor::cat(vec![fh, fs], 1);
        for l in &self.head {
            x = relu(l.forward(x));
        }
        self.out.forward(x)
    }
}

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

    /// The class-balanced training order of an epoch (as many draws as training rows).
    pub fn balanced_order(&self, seed: u64, epoch: u64) -> Vec<usize> {
        let mut by_class: Vec<Vec<usize>> = vec![Vec::new(); GPD_CLASSES];
        for (i, s) in self.train.iter().enumerate() {
            by_class[s.class as usize].push(i);
        }
        let present: Vec<&Vec<usize>> = by_class.iter().filter(|v| !v.is_empty()).collect();
        if present.is_empty() {
            return Vec::new();
        }
        let mut rng = learn_rng(seed ^ GPD_TAG, epoch, u64::MAX);
        (0..self.train.len())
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

/// Mean cross-entropy of logits `[B, 3]` against `class`.
pub fn gpd_loss(logits: Tensor<2>, class: &[u8]) -> Tensor<1> {
    let device = logits.device();
    let b = class.len();
    let mut oh = vec![0f32; b * GPD_CLASSES];
    for (i, &c) in class.iter().enumerate() {
        oh[i * GPD_CLASSES + c as usize] = 1.0;
    }
    let oh = Tensor::<2>::from_data(TensorData::new(oh, [b, GPD_CLASSES]), &device);
    (log_softmax(logits, 1) * oh).sum().neg().div_scalar(b as f32)
}

/// Everything a training run of the evaluator depends on.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GpdTrainConfig {
    /// Always `gpd` (tells the run folders apart).
    pub model_kind: String,
    /// Preset the sizes came from.
    pub preset: String,
    /// Sizes.
    pub model: GpdConfig,
    /// Data.
    pub data: GpdDataConfig,
    /// Epochs.
    pub epochs: u64,
    /// Grasps per batch.
    pub batch: usize,
    /// Adam learning rate (paper: 1e-3).
    pub lr: f64,
    /// Master seed.
    pub seed: u64,
}

impl GpdTrainConfig {
    /// Defaults for a preset.
    pub fn for_preset(preset: &str) -> Result<Self> {
        Ok(Self {
            model_kind: "gpd".into(),
            preset: preset.into(),
            model: GpdConfig::preset(preset)?,
            data: GpdDataConfig::default(),
            epochs: 20,
            batch: 16,
            lr: 1e-3,
            seed: 0,
        })
    }
}

/// One epoch of an evaluator run (`history.jsonl`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GpdEpochRecord {
    /// Epoch (0-based).
    pub epoch: u64,
    /// Mean training cross-entropy (class-balanced draws).
    pub train_loss: f64,
    /// Validation cross-entropy (all rows, as they are).
    pub val_loss: f64,
    /// Validation accuracy.
    pub val_accuracy: f64,
    /// Training grasps per second.
    pub samples_per_s: f64,
    /// Steps so far.
    pub steps: u64,
}

/// Validation metrics of the evaluator.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct GpdMetrics {
    /// Rows scored.
    pub rows: usize,
    /// Mean cross-entropy.
    pub loss: f64,
    /// Fraction predicted right.
    pub accuracy: f64,
    /// Per class: precision (None when never predicted) and recall (None when absent).
    pub precision: [Option<f64>; GPD_CLASSES],
    /// Per class recall.
    pub recall: [Option<f64>; GPD_CLASSES],
    /// Objects (scene, instance) with a grasp.
    pub objects: usize,
    /// Fraction of objects whose top-1 grasp (highest positive probability) is positive.
    pub top1_precision: f64,
    /// Fraction of objects with at least one positive grasp (the top-1 ceiling).
    pub top1_ceiling: f64,
}

/// Class probabilities `[rows][3]` of samples.
pub fn predict(model: &Gpd, cfg: &GpdConfig, samples: &[GpdSample], batch: usize) -> Vec<[f32; GPD_CLASSES]> {
    let m = model.valid();
    let mut out = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(batch.max(1)) {
        let refs: Vec<&GpdSample> = chunk.iter().collect();
        let b = make_batch(cfg, &refs, None);
        let p = softmax(m.forward(&b.hand, &b.scene), 1).into_data();
        let v: &[f32] = p.as_slice::<f32>().expect("f32 probabilities");
        out.extend(v.chunks(GPD_CLASSES).map(|c| [c[0], c[1], c[2]]));
    }
    out
}

/// Score predictions against the samples' labels.
pub fn score(samples: &[GpdSample], probs: &[[f32; GPD_CLASSES]]) -> GpdMetrics {
    let n = samples.len();
    let mut m = GpdMetrics {
        rows: n,
        ..Default::default()
    };
    if n == 0 {
        return m;
    }
    let mut conf = [[0usize; GPD_CLASSES]; GPD_CLASSES];
    let mut loss = 0.0;
    for (s, p) in samples.iter().zip(probs) {
        let pred = (0..GPD_CLASSES)
            .max_by(|&a, &b| p[a].total_cmp(&p[b]).then(b.cmp(&a)))
            .unwrap_or(0);
        conf[s.class as usize][pred] += 1;
        loss -= f64::from(p[s.class as usize].max(1e-12)).ln();
    }
    m.loss = loss / n as f64;
    m.accuracy = (0..GPD_CLASSES).map(|c| conf[c][c]).sum::<usize>() as f64 / n as f64;
    for c in 0..GPD_CLASSES {
        let predicted: usize = (0..GPD_CLASSES).map(|t| conf[t][c]).sum();
        let actual: usize = conf[c].iter().sum();
        m.precision[c] = (predicted > 0).then(|| conf[c][c] as f64 / predicted as f64);
        m.recall[c] = (actual > 0).then(|| conf[c][c] as f64 / actual as f64);
    }
    let mut groups: BTreeMap<(u64, u16), Vec<usize>> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        groups.entry((s.scene_id, s.instance)).or_default().push(i);
    }
    m.objects = groups.len();
    let (mut hit, mut ceil) = (0usize, 0usize);
    for rows in groups.values() {
        let best = rows
            .iter()
            .copied()
            .max_by(|&a, &b| probs[a][2].total_cmp(&probs[b][2]).then(b.cmp(&a)))
            .expect("non-empty group");
        hit += usize::from(samples[best].class == 2);
        ceil += usize::from(rows.iter().any(|&r| samples[r].class == 2));
    }
    m.top1_precision = hit as f64 / m.objects as f64;
    m.top1_ceiling = ceil as f64 / m.objects as f64;
    m
}

/// A markdown table of metrics.
pub fn metrics_table(m: &GpdMetrics) -> String {
    let f = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.3}"));
    let mut t = String::from(
        "| rows | objects | loss | accuracy | precision 0/1/2 | recall 0/1/2 | top-1 precision | top-1 ceiling |\n|---|---|---|---|---|---|---|---|\n",
    );
    t += &format!(
        "| {} | {} | {:.3} | {:.3} | {} / {} / {} | {} / {} / {} | {:.3} | {:.3} |\n",
        m.rows,
        m.objects,
        m.loss,
        m.accuracy,
        f(m.precision[0]),
        f(m.precision[1]),
        f(m.precision[2]),
        f(m.recall[0]),
        f(m.recall[1]),
        f(m.recall[2]),
        m.top1_precision,
        m.top1_ceiling
    );
    t
}

/// One optimiser step; returns the model and the batch loss.
pub fn train_step(model: Gpd, optim: &mut ModuleOptimizer, lr: f64, b: &GpdBatch) -> (Gpd, f64) {
    let l = gpd_loss(model.forward(&b.hand, &b.scene), &b.class);
    let v = scalar(l.clone());
    let grads = GradientsParams::from_grads(l.backward(), &model);
    (optim.step(lr, model, grads), v)
}

/// Train (or resume) an evaluator run in `run` (the same folder layout as the CVAE's).
pub fn train_gpd(
    cfg: &GpdTrainConfig,
    data: &GpdData,
    run: &Path,
    resume: bool,
    progress: &dyn Progress,
) -> Result<(Vec<GpdEpochRecord>, Gpd)> {
    anyhow::ensure!(
        data.config() == &cfg.data,
        "train_gpd: the dataset was opened with other data settings"
    );
    anyhow::ensure!(
        !data.train.is_empty(),
        "no training scene grasps of hand `{}` (a dataset needs its scene stage for the evaluator)",
        cfg.data.hand
    );
    cfg.model.validate().context("model config")?;
    let device = compute_device().autodiff();
    device.seed(cfg.seed);
    let mut model = Gpd::new(&cfg.model, &device);
    let mut optim = AdamConfig::new().init();
    let (mut start, mut steps, mut history) = (0u64, 0u64, Vec::new());
    if let Some(st) = open_run(run, cfg, resume, |saved: &GpdTrainConfig| {
        saved.model == cfg.model
            && saved.data == cfg.data
            && saved.seed == cfg.seed
            && saved.batch == cfg.batch
    })? {
        (model, optim) = load_checkpoint(run, &st, model, optim)?;
        start = st.epochs_done;
        steps = st.steps;
        history = read_history_of(run, |r: &GpdEpochRecord| r.epoch)?
            .into_iter()
            .filter(|h| h.epoch < start)
            .collect();
    }
    for epoch in start..cfg.epochs {
        let t0 = Instant::now();
        let order = data.balanced_order(cfg.seed, epoch);
        let total = order.len().div_ceil(cfg.batch) as u64;
        let (mut sum, mut n) = (0.0, 0usize);
        for (k, chunk) in order.chunks(cfg.batch).enumerate() {
            let refs: Vec<&GpdSample> = chunk.iter().map(|&i| &data.train[i]).collect();
            let b = make_batch(
                &cfg.model,
                &refs,
                Some((cfg.data.jitter_m, cfg.seed, epoch, steps)),
            );
            let (m, v) = train_step(model, &mut optim, cfg.lr, &b);
            model = m;
            steps += 1;
            sum += v * refs.len() as f64;
            n += refs.len();
            progress.step(
                epoch,
                k as u64 + 1,
                total,
                v,
                n as f64 / t0.elapsed().as_secs_f64(),
            );
        }
        let secs = t0.elapsed().as_secs_f64();
        let vm = score(&data.val, &predict(&model, &cfg.model, &data.val, cfg.batch));
        let rec = GpdEpochRecord {
            epoch,
            train_loss: sum / n.max(1) as f64,
            val_loss: if vm.rows > 0 { vm.loss } else { f64::NAN },
            val_accuracy: vm.accuracy,
            samples_per_s: n as f64 / secs,
            steps,
        };
        save_epoch(run, epoch, &model, &optim, &rec, steps, Vec::new())?;
        progress.line(&format!(
            "epoch {}: train CE {:.4}, val CE {:.4}, val accuracy {:.3}, {:.1} grasps/s",
            epoch + 1,
            rec.train_loss,
            rec.val_loss,
            rec.val_accuracy,
            rec.samples_per_s
        ));
        history.push(rec);
        write_page(run, cfg, &history)?;
    }
    Ok((history, model))
}

/// The run's page (`RUN/index.html`): cross-entropy and accuracy curves, the epochs, the config.
pub fn write_page(run: &Path, cfg: &GpdTrainConfig, history: &[GpdEpochRecord]) -> Result<()> {
    use dexfarm::plot::{Axis, Format};
    let col = |f: &dyn Fn(&GpdEpochRecord) -> f64| history.iter().map(f).collect::<Vec<f64>>();
    let loss = crate::plot::epoch_curves(
        "PointNetGPD++ cross-entropy per epoch",
        Axis::new("cross-entropy per grasp (nats)", Format::Decimals(3)),
        &[
            ("train", col(&|r| r.train_loss)),
            ("validation", col(&|r| r.val_loss)),
        ],
    );
    let acc = crate::plot::epoch_curves(
        "PointNetGPD++ validation accuracy per epoch",
        Axis::new("accuracy (fraction of grasps, 3 classes)", Format::Fraction),
        &[("validation", col(&|r| r.val_accuracy))],
    );
    let f = |v: f64| format!("{v:.4}");
    let rows = history
        .iter()
        .map(|r| {
            vec![
                (r.epoch + 1).to_string(),
                f(r.train_loss),
                f(r.val_loss),
                format!("{:.3}", r.val_accuracy),
                format!("{:.1}", r.samples_per_s),
            ]
        })
        .collect();
    let headers = [
        "epoch",
        "train cross-entropy",
        "validation cross-entropy",
        "validation accuracy",
        "grasps/s",
    ]
    .map(String::from)
    .to_vec();
    crate::plot::write_run_page(
        run,
        "PointNetGPD++ training run",
        vec![("loss.png", loss), ("accuracy.png", acc)],
        &[],
        dexfarm::plot::page::Table { headers, rows },
        &serde_json::to_string_pretty(cfg)?,
    )
}

/// A trained evaluator run: its config and model.
pub fn load_gpd_run(run: &Path, device: &Device) -> Result<(GpdTrainConfig, Gpd)> {
    let cp = run.join("config.json");
    let cfg: GpdTrainConfig = serde_json::from_str(
        &std::fs::read_to_string(&cp)
            .with_context(|| format!("{}: not a training run (no config.json)", run.display()))?,
    )
    .with_context(|| format!("{}: not an evaluator run", cp.display()))?;
    let model = crate::train::load_weights(Gpd::new(&cfg.model, device), &run.join("model.safetensors"))?;
    Ok((cfg, model))
}
