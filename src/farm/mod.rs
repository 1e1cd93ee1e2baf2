//! The farm: a deterministic job list in shards, run on all cores, written atomically, resumable,
//! splittable across a cluster's job array, and merged into one dataset with a manifest.
//!
//! # Units, shards and resume
//! Object jobs come in *object units* (`output.objects_per_shard` objects of the database in
//! discovery order: prepare, synthesize K grasps per hand, Q1, ε, Ω, Ω_d, grasp types), scene
//! jobs in *scene units* (`output.scenes_per_shard` scenes: build, render, Q2, classes). Unit `u`
//! writes its files under fixed names (`objects/objects-u.parquet`, …), each to a temporary name
//! first and renamed when complete, then a unit record `.dexfarm/units/KIND-u.json` with every
//! file's rows and sha256. A unit is done when its record exists and its files match it, so a
//! run killed at any moment and started again redoes only the missing units — and, because every
//! random draw flows from the master seed and the item's index, ends with the same bytes.
//!
//! A cluster task `--shard-index I --shard-count N` runs the units `u` with `u mod N = I`; `merge`
//! checks that every unit of the plan is there, made with the same settings, validates the
//! dataset ([`FarmJob::check`]) and writes `manifest.json` and `failures.jsonl`. A single run does the merge itself when it has run
//! every unit.

mod merge;
mod objects;
mod plan;
mod scenes;
mod settings;
mod units;

pub mod inputs;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::assets::object_db::PrepCache;
use crate::hand::HandModel;
use crate::scene::SceneContext;
use units::{claim_folder, pending_units, run_pending};

pub use merge::merge;
pub use plan::{grasp_id, plan, Plan};
pub use scenes::{load_object_stage, ObjectStageData};
pub use settings::{FarmSettings, Manifest, Stages, Versions};
pub use units::{made_units, UnitRecord};

/// How a run reports progress.
pub trait Progress: Sync {
    /// A stage starts with `total` items.
    fn start(&self, stage: &str, total: u64);
    /// One item of the stage is done (`failed` if it failed).
    fn tick(&self, failed: bool);
    /// The stage is over.
    fn finish(&self);
}

/// No progress output.
pub struct Silent;
impl Progress for Silent {
    fn start(&self, _: &str, _: u64) {}
    fn tick(&self, _: bool) {}
    fn finish(&self) {}
}

/// What to run.
pub struct FarmJob<'a> {
    /// Settings.
    pub settings: FarmSettings,
    /// Loaded hands, in `settings.hands` order.
    pub hands: Vec<HandModel>,
    /// Output folder.
    pub out: PathBuf,
    /// Stages.
    pub stages: Stages,
    /// Cluster shard (index, count).
    pub shard: (u32, u32),
    /// Replace a dataset of other settings in `out`.
    pub overwrite: bool,
    /// Preparation cache.
    pub cache: Option<PrepCache>,
    /// Progress sink.
    pub progress: &'a dyn Progress,
    /// The check a merge runs on the dataset before it writes the manifest: the problems
    /// found, none when it is valid (the read side's `dexfarm::dataset::validate_manifest`;
    /// `None` writes the manifest unchecked).
    pub check: Option<&'a Check<'a>>,
}

/// A dataset check: the folder and the manifest about to be written → the problems found.
pub type Check<'a> = dyn Fn(&std::path::Path, &Manifest) -> Result<Vec<String>> + Sync + 'a;

/// What a run did.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct FarmSummary {
    /// Units run now.
    pub units_run: u32,
    /// Units found done and skipped.
    pub units_skipped: u32,
    /// Failures in the units this run touched (run or skipped).
    pub failures: u64,
    /// Whether the dataset is complete and the manifest written.
    pub merged: bool,
    /// Rows per table in the dataset (when merged).
    pub rows: std::collections::BTreeMap<String, u64>,
    /// Bytes of the dataset's files (when merged).
    pub bytes: u64,
    /// Wall time, s.
    pub seconds: f64,
}

/// Run the farm job: claim the folder, run this shard's missing units of the requested stages,
/// and merge when every unit is there.
pub fn run(job: &FarmJob) -> Result<FarmSummary> {
    let t0 = Instant::now();
    let s = &job.settings;
    let (si, sn) = job.shard;
    if sn == 0 || si >= sn {
        bail!("--shard-index {si} must be below --shard-count {sn}");
    }
    std::fs::create_dir_all(&job.out).with_context(|| format!("creating output folder {}", job.out.display()))?;
    claim_folder(&job.out, s, job.overwrite)?;
    if sn == 1 {
        crate::io::columns::clean_tmp(&job.out);
    }
    let key = s.run_key();
    let plan = plan(s);
    let mine = |u: u32| u % sn == si;
    let mut summary = FarmSummary::default();
    if job.stages != Stages::Scenes {
        let units: Vec<u32> = (0..plan.object_units).filter(|&u| mine(u)).collect();
        let per = s.spec.output.objects_per_shard.max(1) as usize;
        let total: usize = units.iter().map(|&u| (plan.entries.len() - u as usize * per).min(per)).sum();
        job.progress.start("objects", total as u64);
        let pending = pending_units(job, "objects", &units, &key, &mut summary);
        run_pending(job, &pending, &mut summary, |u| objects::run_object_unit(job, &plan, u, &key))?;
        job.progress.finish();
    }
    if job.stages != Stages::Objects && s.spec.scenes > 0 {
        let units: Vec<u32> = (0..plan.scene_units).filter(|&u| mine(u)).collect();
        let per = u64::from(s.spec.output.scenes_per_shard.max(1));
        let total: u64 = units.iter().map(|&u| (s.spec.scenes - u64::from(u) * per).min(per)).sum();
        job.progress.start("scenes", total);
        let pending = pending_units(job, "scenes", &units, &key, &mut summary);
        if !pending.is_empty() {
            let data = load_object_stage(job, &plan)?;
            // the lift check executes grasps as Q1 v2 does, whichever protocol labelled Q1
            let q1 = s.synth.q1.filter(|q| q.protocol == crate::quality::sim_trial::Q1Protocol::Executed).unwrap_or_default();
            let ctx = SceneContext::new(&s.spec, s.seed, &data.objects, &job.hands, &data.grasps, q1);
            run_pending(job, &pending, &mut summary, |u| scenes::run_scene_unit(job, &ctx, &data, u, &key))?;
        }
        job.progress.finish();
    }
    if sn == 1 {
        let m = merge(job, &plan, job.stages)?;
        summary.merged = true;
        summary.rows = m.rows.clone();
        summary.bytes = m.files.iter().map(|f| f.bytes).sum();
        summary.failures = m.counts.get("failures").copied().unwrap_or(0);
    }
    summary.seconds = t0.elapsed().as_secs_f64();
    Ok(summary)
}

