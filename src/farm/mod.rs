//! The farm: a deterministic job list in shards, run on all cores, written atomically, resumable,
//! splittable across a cluster's job array, and merged into one dataset with a manifest.
//!
//! # Units, shards and resume
//! Object jobs come in *object units* (runs of consecutive objects of the database, cut by the
//! objects' names, `output.objects_per_shard` on average, [`plan`]: prepare, synthesize K grasps
//! per hand, Q1, ε, Ω, Ω_d, grasp types), scene jobs in *scene units* (`output.scenes_per_shard`
//! scenes: build, render, Q2, classes). A unit with id `ID` (its first object's name, or the
//! scene unit's index) writes its files under fixed names (`objects/objects-ID.parquet`, …), each
//! to a temporary name first and renamed when complete, then a unit record
//! `.dexfarm/units/KIND-ID.json` with its key and every file's rows and sha256. A unit is done
//! when its record exists under its key and its files match it, so a run killed at any moment
//! and started again redoes only the missing units — and, because every random draw flows from
//! the master seed and the item's identity, ends with the same bytes. An object added to the
//! database makes its own unit (or remakes the one it lands in) and every scene unit; the other
//! object units are kept.
//!
//! A cluster task `--shard-index I --shard-count N` runs the units at positions `k` (in plan
//! order) with `k mod N = I`; `merge` checks that every unit of the plan is there under its key,
//! validates the dataset ([`FarmJob::check`]), writes `manifest.json` and `failures.jsonl`, then
//! drops the records and files of units no longer in the plan. A single run does the merge
//! itself when it has run every unit.

mod merge;
mod objects;
mod plan;
mod scenes;
mod settings;
mod units;

pub mod inputs;
pub mod spec;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use crate::assets::object_db::PrepCache;
use crate::hand::HandModel;
use crate::scene::SceneContext;
use units::{claim_folder, pending_units, run_pending};

pub use merge::{card_input, merge};
pub use plan::{Plan, Unit, cut_by_name, grasp_id, plan};
pub use scenes::{ObjectStageData, load_object_stage};
pub use settings::{FarmSettings, Manifest, Stages, Versions};
pub use spec::{GraspSpec, OutputSpec, RunOverrides, RunSpec, install_threads, set_if};
pub use units::{UnitRecord, made_units, refusal};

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
    /// What changed in the folder's objects since it was last claimed (files added or no longer
    /// inputs), and stale units dropped by the merge.
    #[serde(default)]
    pub notes: Vec<String>,
}

/// The units at positions `k` with `k mod count = index`: a cluster task's share.
fn mine(units: &[Unit], (index, count): (u32, u32)) -> Vec<&Unit> {
    units
        .iter()
        .enumerate()
        .filter(|(k, _)| *k as u32 % count == index)
        .map(|(_, u)| u)
        .collect()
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
    std::fs::create_dir_all(&job.out)
        .with_context(|| format!("creating output folder {}", job.out.display()))?;
    let mut summary = FarmSummary {
        notes: claim_folder(&job.out, s, job.overwrite)?,
        ..FarmSummary::default()
    };
    if sn == 1 {
        crate::io::columns::clean_tmp(&job.out);
    }
    let plan = plan(s);
    let items = |units: &[&Unit]| units.iter().map(|u| u.items.len() as u64).sum::<u64>();
    if job.stages != Stages::Scenes {
        let units = mine(&plan.object_units, (si, sn));
        job.progress.start("objects", items(&units));
        let pending = pending_units(job, &units, &mut summary);
        run_pending(job, &pending, &mut summary, |u| {
            objects::run_object_unit(job, &plan, u)
        })?;
        job.progress.finish();
    }
    if job.stages != Stages::Objects && s.spec.scenes > 0 {
        let units = mine(&plan.scene_units, (si, sn));
        job.progress.start("scenes", items(&units));
        let pending = pending_units(job, &units, &mut summary);
        if !pending.is_empty() {
            let data = load_object_stage(job, &plan)?;
            // the lift check executes grasps as Q1 v2 does, whichever protocol labelled Q1
            let q1 = s
                .synth
                .q1
                .filter(|q| q.protocol == crate::quality::Q1Protocol::Executed)
                .unwrap_or_default();
            let ctx = SceneContext::new(&s.spec, s.seed, &data.objects, &job.hands, &data.grasps, q1);
            run_pending(job, &pending, &mut summary, |u| {
                scenes::run_scene_unit(job, &ctx, &data, u)
            })?;
        }
        job.progress.finish();
    }
    if sn == 1 {
        let (m, dropped) = merge(job, &plan, job.stages)?;
        if dropped > 0 {
            summary.notes.push(format!(
                "dropped {dropped} unit{} no longer in the plan",
                if dropped == 1 { "" } else { "s" }
            ));
        }
        summary.merged = true;
        summary.rows = m.rows.clone();
        summary.bytes = m.files.iter().map(|f| f.bytes).sum();
        summary.failures = m.counts.get("failures").copied().unwrap_or(0);
    }
    summary.seconds = t0.elapsed().as_secs_f64();
    Ok(summary)
}
