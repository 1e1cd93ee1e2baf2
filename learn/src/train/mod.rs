//! Training: the run folder both models' trainings share (the device, checkpoints, resume, the
//! history, progress), the CoSe-CVAE's training ([`cvae`]), the evaluator's ([`evaluator`]) and
//! their run pages ([`plot`]).
//!
//! A run folder holds:
//! ```text
//! RUN/config.json                 the training config (model sizes, data settings, optimiser, seed)
//! RUN/state.json                  last finished epoch, its checkpoint, the class weights
//! RUN/history.jsonl               one line per epoch (the model's epoch record)
//! RUN/checkpoints/epoch-NNNN/     model.safetensors (weights), model.bpk + optim.bpk (resume)
//! RUN/model.safetensors           the latest weights (what `infer` loads)
//! RUN/index.html, report.md       the run's page: curves, metrics, epochs, config
//! RUN/*.png                       labelled curves per epoch
//! RUN/metrics.json                validation metrics
//! ```
//! Every random draw (data order, augmentation, latent noise) flows from the seed, the epoch and
//! the step, so a resumed run continues exactly as an uninterrupted one.

pub mod cvae;
pub mod evaluator;
pub mod plot;

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use burn::module::Module;
use burn::optim::{ModuleOptimizer, OptimizerRecord};
use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use serde::{Deserialize, Serialize};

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

/// Scalar of a one-element tensor.
pub fn scalar(t: Tensor<1>) -> f64 {
    f64::from(t.into_scalar::<f32>())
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

/// A key of a model's weights: FNV-1a of its tensors' bytes as safetensors lays them out (the
/// header, whose metadata order is not fixed, left out). Equal weights give equal keys on any
/// machine; any changed weight changes it.
pub fn weights_key<M: Module>(model: &M) -> Result<u64> {
    let mut store = SafetensorsStore::from_bytes(None);
    model
        .save_into(&mut store)
        .map_err(|e| anyhow::anyhow!("hashing a model's weights: {e:?}"))?;
    let bytes = store
        .get_bytes()
        .map_err(|e| anyhow::anyhow!("hashing a model's weights: {e:?}"))?;
    let header = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize)
        .context("hashing a model's weights: no safetensors header")?;
    let data = bytes
        .get(8 + header..)
        .context("hashing a model's weights: a truncated safetensors buffer")?;
    Ok(dexfarm::rng::fnv1a64(data))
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

/// Progress reporting of a training ([`cvae::train`], [`evaluator::train_gpd`]).
pub trait Progress {
    /// Called after every step.
    fn step(&self, epoch: u64, step_in_epoch: u64, steps_in_epoch: u64, loss: f64, samples_per_s: f64);
    /// A line of text about the run (after every epoch: its summary).
    fn line(&self, _text: &str) {}
}

/// No output.
pub struct Quiet;
impl Progress for Quiet {
    fn step(&self, _: u64, _: u64, _: u64, _: f64, _: f64) {}
}

/// [`cvae::read_history`] for any record type with an epoch (the last record of an epoch
/// wins, so a rerun epoch replaces one written before a crash).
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

/// Write `v` as pretty JSON to `path` atomically (a temporary file, then a rename).
pub(crate) fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<()> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, serde_json::to_vec_pretty(v)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}
