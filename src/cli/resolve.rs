//! From what the user typed to what the program runs: flags + scene spec → [`FarmSettings`]
//! (through the library's [`RunSpec`]: the spec's values, then each flag given on the command
//! line over them, [`RunOverrides`]; the master seed comes from `--seed` alone), the cluster
//! shard from flags or the scheduler's environment, the hands loaded, and the thread pool.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::args::{DbArgs, RunArgs, StageArg};
use crate::assets::object_db::{ObjectDbSettings, PrepCache};
use crate::assets::procedural::Category;
use crate::farm::{FarmSettings, RunOverrides, RunSpec, install_threads};
use crate::hand::{HandModel, builtin};

impl StageArg {
    pub(super) fn stages(self) -> crate::farm::Stages {
        match self {
            StageArg::Objects => crate::farm::Stages::Objects,
            StageArg::Scenes => crate::farm::Stages::Scenes,
            StageArg::All => crate::farm::Stages::All,
        }
    }
}

impl DbArgs {
    /// The object database settings these flags describe, of the master seed `seed`.
    pub fn settings(&self, seed: u64) -> Result<ObjectDbSettings> {
        let mut categories = Vec::new();
        for c in &self.categories {
            let cat = Category::from_name(c).with_context(|| {
                let all: Vec<&str> = crate::assets::procedural::CATEGORIES
                    .iter()
                    .map(|c| c.name())
                    .collect();
                format!("--categories: unknown category '{c}' (known: {})", all.join(", "))
            })?;
            categories.push(cat);
        }
        if !(self.density > 0.0 && self.density.is_finite()) {
            bail!(
                "--density: must be a positive number of kg/m³, got {}",
                self.density
            );
        }
        if let Some(s) = self.object_scales.iter().find(|s| !(**s > 0.0 && s.is_finite())) {
            bail!("--object-scales: scales must be positive, got {s}");
        }
        let mut user_dirs = self.object_db.clone();
        if user_dirs.is_empty() {
            let d = PathBuf::from("object_db");
            let has_content = std::fs::read_dir(&d)
                .map(|r| r.filter_map(|e| e.ok()).any(|e| e.file_name() != ".gitkeep"))
                .unwrap_or(false);
            if has_content {
                user_dirs.push(d);
            }
        }
        for d in &user_dirs {
            if !d.is_dir() {
                bail!("--object-db: not a folder: {}", d.display());
            }
        }
        Ok(ObjectDbSettings {
            seed,
            builtin: !self.no_builtin,
            per_category: self.per_category,
            categories,
            user_dirs,
            mesh_units: self.mesh_units,
            scales: self.object_scales.clone(),
            density_kg_m3: self.density,
            ..Default::default()
        })
    }

    pub(super) fn cache(&self, out: &Path) -> Option<PrepCache> {
        if self.no_cache {
            return None;
        }
        Some(PrepCache::new(
            self.cache_dir
                .clone()
                .unwrap_or_else(|| out.join("cache/objects")),
        ))
    }

    pub(super) fn install_threads(&self) {
        install_threads(self.threads);
    }
}

pub(super) fn shard_from_env(args: &RunArgs) -> Result<(u32, u32)> {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.trim().parse::<u32>().ok());
    // array task ids are the shard indices: submit arrays as --array=0-(N-1) (a resubmitted
    // single task, --array=3, keeps its index; pass --shard-count then, as SLURM's count is 1)
    let index = args
        .shard_index
        .or_else(|| env("SLURM_ARRAY_TASK_ID"))
        .or_else(|| env("JOB_COMPLETION_INDEX"))
        .unwrap_or(0);
    let count = args
        .shard_count
        .or_else(|| env("SLURM_ARRAY_TASK_COUNT"))
        .unwrap_or(1);
    if count == 0 || index >= count {
        bail!(
            "--shard-index {index} must be below --shard-count {count} (from the flags or SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT/JOB_COMPLETION_INDEX; array ids are shard indices, 0-based, and a resubmitted task needs --shard-count)"
        );
    }
    Ok((index, count))
}

/// The resolved settings of a farm run from the flags: the spec file (or the default one), the
/// flags over it ([`RunArgs::overrides`]), the object database of the flags.
pub(super) fn farm_settings(args: &RunArgs) -> Result<FarmSettings> {
    let run = RunSpec::load(args.spec.as_deref())?.with(&args.overrides())?;
    Ok(FarmSettings::from_spec(
        &run,
        args.db.settings(run.seed)?,
        args.hands.clone(),
    )?)
}

impl RunArgs {
    /// The flags that go over the spec (each names the field it overrides).
    pub(super) fn overrides(&self) -> RunOverrides {
        RunOverrides {
            seed: self.seed,
            scenes: self.scenes,
            objects: self.objects,
            grasps_per_object: self.grasps_per_object,
            iterations: self.iterations,
            polish: self.polish,
            grasp_types: (!self.grasp_types.is_empty()).then(|| self.grasp_types.clone()),
        }
    }
}

pub(super) fn load_hands(names: &[String]) -> Result<Vec<HandModel>> {
    let mut hands = Vec::new();
    for h in names {
        hands.push(builtin::resolve(h).with_context(|| format!("--hands: {h}"))?);
    }
    Ok(hands)
}
