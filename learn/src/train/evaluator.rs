//! Training the evaluator (PointNetGPD++, [`crate::model::evaluator`]) on its samples
//! ([`crate::data::evaluator`]): Adam, cross-entropy over class-balanced draws, validation every
//! epoch, checkpoints and resume through the run folder of [`crate::train`], and its metrics and
//! page.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::activation::softmax;
use serde::{Deserialize, Serialize};

use crate::data::evaluator::{GpdBatch, GpdData, GpdDataConfig, GpdSample, make_batch};
use crate::model::evaluator::{GPD_CLASSES, Gpd, GpdConfig, gpd_loss};
use crate::train::{
    Progress, compute_device, load_checkpoint, open_run, read_history_of, save_epoch, scalar,
};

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
    /// Class-balanced draws per epoch (issue #45: a fixed-length epoch whatever the dataset's
    /// size; default 0: as many as there are training rows).
    #[serde(default)]
    pub epoch_samples: usize,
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
            epoch_samples: 0,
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
            && saved.epoch_samples == cfg.epoch_samples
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
        let order = data.balanced_order(cfg.seed, epoch, cfg.epoch_samples);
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
    let loss = crate::train::plot::epoch_curves(
        "PointNetGPD++ cross-entropy per epoch",
        Axis::new("cross-entropy per grasp (nats)", Format::Decimals(3)),
        &[
            ("train", col(&|r| r.train_loss)),
            ("validation", col(&|r| r.val_loss)),
        ],
    );
    let acc = crate::train::plot::epoch_curves(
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
    crate::train::plot::write_run_page(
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
