//! Training the CoSe-CVAE: Adam, class-weighted cross-entropy + β·KL with linear KL annealing,
//! validation every epoch, checkpoints every epoch, resume, and a loss curve.
//!
//! A run folder holds:
//! ```text
//! RUN/config.json                 TrainConfig (model sizes, data settings, optimiser, seed)
//! RUN/state.json                  last finished epoch, its checkpoint, the class weights
//! RUN/history.jsonl               one line per epoch: train/val losses, β, samples/s
//! RUN/checkpoints/epoch-NNNN/     model.safetensors (weights), model.bpk + optim.bpk (resume)
//! RUN/model.safetensors           the latest weights (what `infer` loads)
//! RUN/index.html, report.md       the run's page: curves, metrics, epochs, config (`write_page`)
//! RUN/loss.png, kl.png            labelled curves per epoch: losses, KL (train and validation)
//! RUN/metrics.json                validation metrics against the prior baseline (see `metrics`)
//! ```
//! Every random draw (data order, augmentation, latent noise) flows from the seed, the epoch and
//! the step, so a resumed run continues exactly as an uninterrupted one.
//!
//! (Over 600 lines: the CoSe-CVAE's training with the run-folder helpers (checkpoints, resume,
//! history) that the evaluator's training borrows; moving those into a module of their own is part
//! of issue #47's layout of `learn/`, not done yet.)

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer, OptimizerRecord};
use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use serde::{Deserialize, Serialize};

use crate::cvae::{CLASSES, Cvae, CvaeConfig, class_weights, loss};
use crate::data::{Batch, DataConfig, MapData, Split, learn_rng, normals};
use crate::geom::BatchGeom;

/// The device models run on: burn's pure-Rust CPU backend (`flex`), or the first CUDA GPU when
/// the crate is built with `--features cuda` (burn's CUDA backend needs network access to build
/// in 0.22, see docs/LEARNING.md).
pub fn compute_device() -> Device {
    #[cfg(feature = "cuda")]
    {
        Device::cuda(0)
    }
    #[cfg(not(feature = "cuda"))]
    {
        Device::flex()
    }
}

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
    /// the object's cloud (see [`crate::cvae::Cvae::snap_anchors`]).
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

/// Progress of a run, saved after every epoch.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    /// Epochs finished.
    pub epochs_done: u64,
    /// Optimiser steps taken.
    pub steps: u64,
    /// Checkpoint folder of the last epoch, relative to the run.
    pub checkpoint: String,
    /// Class weights used.
    pub class_weights: Vec<f32>,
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

/// Scalar of a one-element tensor.
pub fn scalar(t: Tensor<1>) -> f64 {
    f64::from(t.into_scalar::<f32>())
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
        let out = crate::cvae::CvaeOut {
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

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<()> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, serde_json::to_vec_pretty(v)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Save a model's weights as safetensors.
pub fn save_safetensors<M: Module>(model: &M, path: &Path) -> Result<()> {
    let tmp = path.with_extension("safetensors.tmp");
    let _ = std::fs::remove_file(&tmp);
    let mut store = SafetensorsStore::from_file(tmp.clone());
    model
        .save_into(&mut store)
        .map_err(|e| anyhow::anyhow!("saving {}: {e:?}", path.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {}", tmp.display()))?;
    Ok(())
}

/// Load weights saved by [`save_safetensors`] into a model of `cfg`.
pub fn load_safetensors(cfg: &CvaeConfig, path: &Path, device: &Device) -> Result<Cvae> {
    cfg.validate()
        .with_context(|| format!("{}: the model config that goes with it", path.display()))?;
    load_weights(Cvae::new(cfg, device), path)
}

/// Load weights saved by [`save_safetensors`] into `model`, which must have every tensor.
pub fn load_weights<M: Module>(mut model: M, path: &Path) -> Result<M> {
    anyhow::ensure!(path.exists(), "{}: no such model file", path.display());
    let mut store = SafetensorsStore::from_file(path.to_path_buf());
    let r = model
        .load_from(&mut store)
        .map_err(|e| anyhow::anyhow!("{}: {e:?}", path.display()))?;
    anyhow::ensure!(
        r.errors.is_empty() && r.missing.is_empty(),
        "{}: does not fit the config ({} errors, {} missing tensors)",
        path.display(),
        r.errors.len(),
        r.missing.len()
    );
    Ok(model)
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

/// Progress reporting of [`train`].
pub trait Progress {
    /// Called after every step.
    fn step(&self, epoch: u64, step_in_epoch: u64, steps_in_epoch: u64, loss: f64, samples_per_s: f64);
    /// Called after every epoch.
    fn epoch(&self, rec: &EpochRecord);
    /// A line of text about the run (after an epoch of a model other than the CVAE).
    fn line(&self, _text: &str) {}
}

/// No output.
pub struct Quiet;
impl Progress for Quiet {
    fn step(&self, _: u64, _: u64, _: u64, _: f64, _: f64) {}
    fn epoch(&self, _: &EpochRecord) {}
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
        progress.epoch(&rec);
        history.push(rec);
        write_page(run, cfg, &history, &[])?;
    }
    Ok((history, model))
}

/// The run's page (`RUN/index.html`): loss and KL curves, the metrics and `pictures` (sampled
/// maps, [`crate::pictures::sampled_maps`]) once training has ended, the epochs, the config.
pub fn write_page(
    run: &Path,
    cfg: &TrainConfig,
    history: &[EpochRecord],
    pictures: &[dexfarm::plot::page::Picture],
) -> Result<()> {
    use dexfarm::plot::{Axis, Format};
    let col = |f: &dyn Fn(&EpochRecord) -> f64| history.iter().map(f).collect::<Vec<f64>>();
    let loss = crate::plot::epoch_curves(
        "CoSe-CVAE loss per epoch",
        Axis::new("loss per point (nats)", Format::Decimals(3)),
        &[
            ("train: reconstruction + β·KL", col(&|r| r.train_loss)),
            ("train: reconstruction", col(&|r| r.train_recon)),
            ("validation: reconstruction", col(&|r| r.val_recon)),
        ],
    );
    let kl = crate::plot::epoch_curves(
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
    crate::plot::write_run_page(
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

/// [`read_history`] for any record type with an epoch.
pub fn read_history_of<R: serde::de::DeserializeOwned>(
    run: &Path,
    epoch_of: impl Fn(&R) -> u64,
) -> Result<Vec<R>> {
    let p = run.join("history.jsonl");
    let Ok(text) = std::fs::read_to_string(&p) else {
        return Ok(Vec::new());
    };
    let mut out: Vec<R> = Vec::new();
    let lines = text.lines().count();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let Ok(r) = serde_json::from_str::<R>(line) else {
            if i + 1 == lines {
                break; // a torn last line from a crash
            }
            anyhow::bail!("{}: line {}: not an epoch record", p.display(), i + 1);
        };
        out.retain(|h| epoch_of(h) != epoch_of(&r));
        out.push(r);
    }
    out.sort_by_key(|h| epoch_of(h));
    Ok(out)
}

/// Start or resume a run folder: refuses an existing run without `resume`, and a resume with
/// settings that `compatible` rejects; writes `config.json`. Returns the saved state when
/// resuming.
pub fn open_run<C: Serialize + serde::de::DeserializeOwned>(
    run: &Path,
    cfg: &C,
    resume: bool,
    compatible: impl Fn(&C) -> bool,
) -> Result<Option<RunState>> {
    std::fs::create_dir_all(run.join("checkpoints"))
        .with_context(|| format!("creating {}", run.display()))?;
    let cfg_path = run.join("config.json");
    let state_path = run.join("state.json");
    let mut state = None;
    if resume && state_path.exists() {
        let saved: C = serde_json::from_str(&std::fs::read_to_string(&cfg_path)?)
            .with_context(|| format!("{}: bad config", cfg_path.display()))?;
        anyhow::ensure!(
            compatible(&saved),
            "{}: the run was made with other settings (model, data, seed or batch); use a new --out",
            cfg_path.display()
        );
        state = Some(
            serde_json::from_str(&std::fs::read_to_string(&state_path)?)
                .with_context(|| format!("{}: bad state", state_path.display()))?,
        );
    } else if state_path.exists() {
        anyhow::bail!(
            "{}: a run is already there (use --resume to continue it, or a new --out)",
            run.display()
        );
    }
    write_json(&cfg_path, cfg)?;
    Ok(state)
}

/// The model and optimiser of a run's last checkpoint.
pub fn load_checkpoint<M: Module>(
    run: &Path,
    st: &RunState,
    model: M,
    optim: ModuleOptimizer,
) -> Result<(M, ModuleOptimizer)> {
    let ck = run.join(&st.checkpoint);
    let model = model
        .try_load_file(ck.join("model.bpk"))
        .map_err(|e| anyhow::anyhow!("{}: {e:?}", ck.join("model.bpk").display()))?;
    let rec = OptimizerRecord::load(ck.join("optim.bpk"))
        .map_err(|e| anyhow::anyhow!("{}: {e:?}", ck.join("optim.bpk").display()))?;
    Ok((model, optim.load_record(rec)))
}

/// After an epoch: the checkpoint folder (weights as safetensors, model and optimiser records
/// for resume), the latest weights, the history line, then the state that points at the
/// checkpoint (so a crash in between leaves the previous state valid); keeps 3 checkpoints.
pub fn save_epoch<M: Module, R: Serialize>(
    run: &Path,
    epoch: u64,
    model: &M,
    optim: &ModuleOptimizer,
    rec: &R,
    steps: u64,
    class_weights: Vec<f32>,
) -> Result<()> {
    let name = format!("checkpoints/epoch-{:04}", epoch + 1);
    let ck = run.join(&name);
    std::fs::create_dir_all(&ck)?;
    save_safetensors(model, &ck.join("model.safetensors"))?;
    model
        .clone()
        .save_file(ck.join("model.bpk"))
        .map_err(|e| anyhow::anyhow!("{}: {e:?}", ck.display()))?;
    optim
        .to_record()
        .save(ck.join("optim.bpk"))
        .map_err(|e| anyhow::anyhow!("{}: {e:?}", ck.display()))?;
    save_safetensors(model, &run.join("model.safetensors"))?;
    let mut hf = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(run.join("history.jsonl"))?;
    writeln!(hf, "{}", serde_json::to_string(rec)?)?;
    hf.sync_all()?;
    write_json(
        &run.join("state.json"),
        &RunState {
            epochs_done: epoch + 1,
            steps,
            checkpoint: name,
            class_weights,
        },
    )?;
    prune_checkpoints(run, 3);
    Ok(())
}

fn prune_checkpoints(run: &Path, keep: usize) {
    let Ok(rd) = std::fs::read_dir(run.join("checkpoints")) else {
        return;
    };
    let mut dirs: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("epoch-"))
        })
        .collect();
    dirs.sort();
    if dirs.len() > keep {
        for d in &dirs[..dirs.len() - keep] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}
