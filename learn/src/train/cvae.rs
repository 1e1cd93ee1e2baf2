//! Training the CoSe-CVAE: Adam, class-weighted cross-entropy + β·KL with linear KL annealing,
//! validation every epoch, checkpoints every epoch, resume (the run folder of [`crate::train`]),
//! and its page: loss and KL curves (`RUN/loss.png`, `RUN/kl.png`), the metrics against the
//! prior baseline (`RUN/metrics.json`, [`crate::infer::metrics`]).

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::data::{Batch, DataConfig, MapData, Split, learn_rng, normals};
use crate::model::cvae::{CLASSES, Cvae, CvaeConfig, class_weights, loss};
use crate::model::geom::BatchGeom;
use crate::train::{
    Progress, compute_device, load_checkpoint, load_weights, open_run, read_history_of, save_epoch, scalar,
};

/// Everything a training run depends on.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TrainConfig {
    /// Preset the model sizes came from (`small`, `paper`).
    pub preset: String,
    /// Model sizes.
    pub model: CvaeConfig,
    /// Data settings.
    pub data: DataConfig,
    /// Epochs.
    pub epochs: u64,
    /// Maps per batch.
    pub batch: usize,
    /// Adam learning rate (paper: 1e-4; the small preset defaults to 1e-3 for short CPU runs).
    pub lr: f64,
    /// KL weight β after annealing.
    pub beta: f32,
    /// Epochs over which β rises linearly from 0 to `beta`.
    pub kl_warmup_epochs: u64,
    /// Class weights ω_c ∝ f_c^(−power) from the training class frequencies (0: none, 1: inverse).
    pub class_weight_power: f64,
    /// Samples per validation object for the metrics.
    pub eval_samples: usize,
    /// Sampling with `direct_anchors`: move each drawn finger anchor onto the nearest point of
    /// the object's cloud (see [`crate::model::cvae::Cvae::snap_anchors`]).
    #[serde(default)]
    pub snap_anchors: bool,
    /// Master seed.
    pub seed: u64,
}

impl TrainConfig {
    /// Defaults for a preset.
    pub fn for_preset(preset: &str) -> Result<Self> {
        let model = CvaeConfig::preset(preset)?;
        let lr = if preset == "paper" { 1e-4 } else { 1e-3 };
        Ok(Self {
            preset: preset.into(),
            model,
            data: DataConfig::default(),
            epochs: 30,
            batch: 8,
            lr,
            beta: 0.001,
            kl_warmup_epochs: 10,
            class_weight_power: 1.0,
            eval_samples: 16,
            snap_anchors: true,
            seed: 0,
        })
    }

    /// β at an epoch (0-based).
    pub fn beta_at(&self, epoch: u64) -> f32 {
        if self.kl_warmup_epochs == 0 {
            self.beta
        } else {
            self.beta * ((epoch + 1) as f32 / self.kl_warmup_epochs as f32).min(1.0)
        }
    }
}

/// One epoch's record in `history.jsonl`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Epoch (0-based).
    pub epoch: u64,
    /// β used.
    pub beta: f32,
    /// Mean training loss (recon + β·kl).
    pub train_loss: f64,
    /// Mean training reconstruction (weighted CE).
    pub train_recon: f64,
    /// Mean training KL.
    pub train_kl: f64,
    /// Validation reconstruction with z = μ.
    pub val_recon: f64,
    /// Validation KL.
    pub val_kl: f64,
    /// Training maps per second (forward + backward + step).
    pub samples_per_s: f64,
    /// Steps so far.
    pub steps: u64,
}

impl EpochRecord {
    /// The epoch's line for a progress report.
    pub fn summary(&self) -> String {
        format!(
            "epoch {:>3}: train {:.4} (recon {:.4}, kl {:.3}, β {:.4})  val recon {:.4} kl {:.3}  {:.1} maps/s",
            self.epoch + 1,
            self.train_loss,
            self.train_recon,
            self.train_kl,
            self.beta,
            self.val_recon,
            self.val_kl,
            self.samples_per_s
        )
    }
}

/// One-hot `[B, N, 6]` and the class-weighted target of a batch.
pub fn targets(b: &Batch, w: &[f32; CLASSES], device: &Device) -> (Tensor<3>, Tensor<3>) {
    let mut oh = vec![0f32; b.b * b.n * CLASSES];
    let mut tw = vec![0f32; b.b * b.n * CLASSES];
    for (i, &l) in b.labels.iter().enumerate() {
        let c = (l as usize).min(CLASSES - 1);
        oh[i * CLASSES + c] = 1.0;
        tw[i * CLASSES + c] = w[c];
    }
    let shape = [b.b, b.n, CLASSES];
    (
        Tensor::from_data(TensorData::new(oh, shape), device),
        Tensor::from_data(TensorData::new(tw, shape), device),
    )
}

/// The geometry of a batch for a model.
pub fn geom(cfg: &CvaeConfig, b: &Batch) -> BatchGeom {
    BatchGeom::new(&b.xyz, b.b, b.n, &cfg.backbone.level_specs())
}

/// One optimiser step on a batch; returns the model and (loss, recon, kl).
#[allow(clippy::too_many_arguments)] // one step: the model, its optimiser and the batch with its place
pub fn train_step(
    model: Cvae,
    optim: &mut ModuleOptimizer,
    cfg: &TrainConfig,
    b: &Batch,
    w: &[f32; CLASSES],
    epoch: u64,
    step: u64,
    device: &Device,
) -> (Cvae, [f64; 3]) {
    let g = geom(&cfg.model, b);
    let (oh, tw) = targets(b, w, device);
    let eps = normals(
        &mut learn_rng(cfg.seed ^ 0x004e_4f49_5345, epoch, step),
        b.b * cfg.model.latent,
    );
    let eps = Tensor::from_data(TensorData::new(eps, [b.b, cfg.model.latent]), device);
    let out = model.forward(&g, oh, eps);
    let l = loss(&out, tw, cfg.beta_at(epoch));
    let vals = [
        scalar(l.total.clone()),
        scalar(l.recon.clone()),
        scalar(l.kl.clone()),
    ];
    let grads = GradientsParams::from_grads(l.total.backward(), &model);
    (optim.step(cfg.lr, model, grads), vals)
}

/// Validation (recon with z = μ, KL) over a split.
pub fn evaluate_loss(
    model: &Cvae,
    data: &MapData,
    cfg: &TrainConfig,
    w: &[f32; CLASSES],
    split: Split,
    device: &Device,
) -> Result<(f64, f64)> {
    let m = model.valid();
    let (mut r, mut k, mut n) = (0.0, 0.0, 0usize);
    for b in data.batches(split, 0, cfg.batch, cfg.model.backbone.points) {
        let b = b?;
        let g = geom(&cfg.model, &b);
        let (oh, tw) = targets(&b, w, device);
        let (mu, logvar) = m.encode(&g, oh);
        let out = crate::model::cvae::CvaeOut {
            logits: m.decode(&g, mu.clone()),
            mu,
            logvar,
        };
        let l = loss(&out, tw, 0.0);
        r += scalar(l.recon) * b.b as f64;
        k += scalar(l.kl) * b.b as f64;
        n += b.b;
    }
    Ok(if n == 0 {
        (f64::NAN, f64::NAN)
    } else {
        (r / n as f64, k / n as f64)
    })
}

/// Load weights saved by [`save_safetensors`] into a model of `cfg`.
pub fn load_safetensors(cfg: &CvaeConfig, path: &Path, device: &Device) -> Result<Cvae> {
    cfg.validate()
        .with_context(|| format!("{}: the model config that goes with it", path.display()))?;
    load_weights(Cvae::new(cfg, device), path)
}

/// A trained run: its config and model.
pub fn load_run(run: &Path, device: &Device) -> Result<(TrainConfig, Cvae)> {
    let cp = run.join("config.json");
    let cfg: TrainConfig = serde_json::from_str(
        &std::fs::read_to_string(&cp)
            .with_context(|| format!("{}: not a training run (no config.json)", run.display()))?,
    )
    .with_context(|| format!("{}: bad config", cp.display()))?;
    let model = load_safetensors(&cfg.model, &run.join("model.safetensors"), device)?;
    Ok((cfg, model))
}

/// Train (or resume) a run. Returns the epoch records of the whole run.
pub fn train(
    cfg: &TrainConfig,
    data_dir: &Path,
    run: &Path,
    resume: bool,
    progress: &dyn Progress,
) -> Result<Vec<EpochRecord>> {
    let data = MapData::open(data_dir, &cfg.data, cfg.seed)?;
    Ok(train_on(cfg, &data, run, resume, progress)?.0)
}

/// [`train`] on an opened dataset (opened with `cfg.data` and `cfg.seed`); also returns the
/// trained model.
pub fn train_on(
    cfg: &TrainConfig,
    data: &MapData,
    run: &Path,
    resume: bool,
    progress: &dyn Progress,
) -> Result<(Vec<EpochRecord>, Cvae)> {
    anyhow::ensure!(
        data.config() == &cfg.data,
        "train_on: the dataset was opened with other data settings"
    );
    cfg.model.validate().context("model config")?;
    std::fs::create_dir_all(run.join("checkpoints"))
        .with_context(|| format!("creating {}", run.display()))?;
    let device = compute_device().autodiff();
    device.seed(cfg.seed);
    let mut model = Cvae::new(&cfg.model, &device);
    let mut optim = AdamConfig::new().init();
    let mut start = 0u64;
    let mut steps = 0u64;
    let mut history: Vec<EpochRecord> = Vec::new();
    let w = class_weights(&data.train_counts, cfg.class_weight_power);
    if let Some(st) = open_run(run, cfg, resume, |saved: &TrainConfig| {
        saved.model == cfg.model
            && saved.data == cfg.data
            && saved.seed == cfg.seed
            && saved.batch == cfg.batch
    })? {
        let (m, o) = load_checkpoint(run, &st, model, optim)?;
        (model, optim) = (m, o);
        start = st.epochs_done;
        steps = st.steps;
        history = read_history(run)?
            .into_iter()
            .filter(|h| h.epoch < start)
            .collect();
    }
    for epoch in start..cfg.epochs {
        let t0 = Instant::now();
        let (mut sl, mut sr, mut sk, mut n, mut k) = (0.0, 0.0, 0.0, 0usize, 0u64);
        let est_steps = (data.maps[0] as u64).div_ceil(cfg.batch as u64);
        for b in data.batches(Split::Train, epoch, cfg.batch, cfg.model.backbone.points) {
            let b = b?;
            let (m, v) = train_step(model, &mut optim, cfg, &b, &w, epoch, steps, &device);
            model = m;
            steps += 1;
            k += 1;
            sl += v[0] * b.b as f64;
            sr += v[1] * b.b as f64;
            sk += v[2] * b.b as f64;
            n += b.b;
            progress.step(epoch, k, est_steps, v[0], n as f64 / t0.elapsed().as_secs_f64());
        }
        let secs = t0.elapsed().as_secs_f64();
        let (vr, vk) = evaluate_loss(&model, data, cfg, &w, Split::Val, &device)?;
        let rec = EpochRecord {
            epoch,
            beta: cfg.beta_at(epoch),
            train_loss: sl / n as f64,
            train_recon: sr / n as f64,
            train_kl: sk / n as f64,
            val_recon: vr,
            val_kl: vk,
            samples_per_s: n as f64 / secs,
            steps,
        };
        save_epoch(run, epoch, &model, &optim, &rec, steps, w.to_vec())?;
        progress.line(&rec.summary());
        history.push(rec);
        write_page(run, cfg, &history, &[])?;
    }
    Ok((history, model))
}

/// The run's page (`RUN/index.html`): loss and KL curves, the metrics and `pictures` (sampled
/// maps, [`crate::infer::pictures::sampled_maps`]) once training has ended, the epochs, the config.
pub fn write_page(
    run: &Path,
    cfg: &TrainConfig,
    history: &[EpochRecord],
    pictures: &[dexfarm::plot::page::Picture],
) -> Result<()> {
    use dexfarm::plot::{Axis, Format};
    let col = |f: &dyn Fn(&EpochRecord) -> f64| history.iter().map(f).collect::<Vec<f64>>();
    let loss = crate::train::plot::epoch_curves(
        "CoSe-CVAE loss per epoch",
        Axis::new("loss per point (nats)", Format::Decimals(3)),
        &[
            ("train: reconstruction + β·KL", col(&|r| r.train_loss)),
            ("train: reconstruction", col(&|r| r.train_recon)),
            ("validation: reconstruction", col(&|r| r.val_recon)),
        ],
    );
    let kl = crate::train::plot::epoch_curves(
        "CoSe-CVAE KL divergence per epoch",
        Axis::new("KL per sample (nats)", Format::Decimals(3)),
        &[
            ("train", col(&|r| r.train_kl)),
            ("validation", col(&|r| r.val_kl)),
        ],
    );
    let f = |v: f64| format!("{v:.4}");
    let rows = history
        .iter()
        .map(|r| {
            vec![
                (r.epoch + 1).to_string(),
                format!("{:.3}", r.beta),
                f(r.train_loss),
                f(r.train_recon),
                f(r.train_kl),
                f(r.val_recon),
                f(r.val_kl),
                format!("{:.1}", r.samples_per_s),
            ]
        })
        .collect();
    let headers = [
        "epoch",
        "β",
        "train loss",
        "train reconstruction",
        "train KL",
        "validation reconstruction",
        "validation KL",
        "samples/s",
    ]
    .map(String::from)
    .to_vec();
    crate::train::plot::write_run_page(
        run,
        "CoSe-CVAE training run",
        vec![("loss.png", loss), ("kl.png", kl)],
        pictures,
        dexfarm::plot::page::Table { headers, rows },
        &serde_json::to_string_pretty(cfg)?,
    )
}

/// The epoch records of a run (the last record of an epoch wins, so a rerun epoch replaces one
/// written before a crash).
pub fn read_history(run: &Path) -> Result<Vec<EpochRecord>> {
    read_history_of(run, |r: &EpochRecord| r.epoch)
}
