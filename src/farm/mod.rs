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
//! checks that every unit of the plan is there, made with the same settings, and writes
//! `manifest.json` and `failures.jsonl`. A single run does the merge itself when it has run
//! every unit.

pub mod inputs;
pub mod reader;
pub mod report;
pub mod rows;
pub mod validate;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::assets::object_db::{discover, prepare_cached, ItemFailure, ObjectDbSettings, ObjectEntry, PrepCache, PreparedObject};
use crate::grasp::synth::{Grasp, SynthSettings};
use crate::hand::HandModel;
use crate::io::columns::{read_parquet, sha256_hex, write_atomic, write_parquet, Cols, FileRecord};
use crate::io::schema::{self, SCHEMA_VERSION};
use crate::math::{joints_lerp, pose_from7, pose_lerp};
use crate::scene::spec::SceneSpec;
use crate::scene::{run_scene, GraspRef, SceneContext, SceneGrasp, SceneOutput};

/// Which stages a run does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stages {
    /// Object jobs only.
    Objects,
    /// Scene jobs only (the object stage must be complete).
    Scenes,
    /// Both.
    All,
}

/// Everything that decides a dataset's content: the settings, the contents of the input files
/// and the build ([`inputs`]). Its sha256 is the run key: a folder holds one run key, and resume
/// and `merge` refuse units of another.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FarmSettings {
    /// Master seed.
    pub seed: u64,
    /// Object database.
    pub db: ObjectDbSettings,
    /// Hands as given (built-in names or sidecar paths) and their resolved names.
    pub hands: Vec<String>,
    /// Scene spec (with CLI overrides applied).
    pub spec: SceneSpec,
    /// Grasp synthesis settings.
    pub synth: SynthSettings,
    /// Versions that change outputs.
    pub versions: Versions,
    /// The input files and their sha256 ([`inputs::collect`]; empty until
    /// [`FarmSettings::with_inputs`]).
    #[serde(default)]
    pub inputs: Vec<inputs::InputFile>,
}

/// Versions recorded with a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Versions {
    /// dexfarm crate version.
    pub dexfarm: String,
    /// Dataset schema version.
    pub schema: u32,
    /// Object preparation version.
    pub preparation: u32,
    /// The build: crate version + a hash of the sources (`build.rs`).
    #[serde(default)]
    pub build: String,
}

impl Versions {
    /// This build's versions.
    pub fn current() -> Self {
        Self { dexfarm: env!("CARGO_PKG_VERSION").into(), schema: SCHEMA_VERSION, preparation: crate::assets::object_db::PREPARATION_VERSION, build: env!("DEXFARM_BUILD_ID").into() }
    }
}

impl FarmSettings {
    /// Hex sha256 of the canonical JSON of the settings (inputs and build included).
    pub fn run_key(&self) -> String {
        sha256_hex(serde_json::to_string(self).unwrap_or_default().as_bytes())
    }

    /// These settings with [`Self::inputs`] read from the files now on disk: the user hands'
    /// (`hands`, as loaded) and the user objects' of the database.
    pub fn with_inputs(mut self, hands: &[HandModel]) -> Self {
        let (entries, _) = discover(&self.db);
        self.inputs = inputs::collect(hands, &entries);
        self
    }
}

/// A finished unit: its files, failures, item count and wall time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitRecord {
    /// `objects` or `scenes`.
    pub kind: String,
    /// Unit index.
    pub unit: u32,
    /// Run key it was made with.
    pub run_key: String,
    /// Files written (relative paths).
    pub files: Vec<FileRecord>,
    /// Items that failed.
    pub failures: Vec<ItemFailure>,
    /// Items done (objects prepared or scenes built).
    pub items: u64,
    /// Rows per table.
    pub rows: std::collections::BTreeMap<String, u64>,
    /// Wall time per part, s.
    pub seconds: std::collections::BTreeMap<String, f64>,
}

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
}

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

const STATE: &str = ".dexfarm";

fn unit_record_path(out: &Path, kind: &str, unit: u32) -> PathBuf {
    out.join(STATE).join("units").join(format!("{kind}-{unit:05}.json"))
}

/// Read a unit record if it exists and all its files are present with the recorded checksums.
fn done_unit(out: &Path, kind: &str, unit: u32, run_key: &str) -> Option<UnitRecord> {
    let text = std::fs::read_to_string(unit_record_path(out, kind, unit)).ok()?;
    let rec: UnitRecord = serde_json::from_str(&text).ok()?;
    if rec.run_key != run_key {
        return None;
    }
    for f in &rec.files {
        let bytes = std::fs::read(out.join(&f.path)).ok()?;
        if bytes.len() as u64 != f.bytes || sha256_hex(&bytes) != f.sha256 {
            return None;
        }
    }
    Some(rec)
}

fn write_unit_record(out: &Path, rec: &UnitRecord) -> Result<()> {
    let rel = format!("{STATE}/units/{}-{:05}.json", rec.kind, rec.unit);
    write_atomic(out, &rel, serde_json::to_string_pretty(rec)?.as_bytes(), 0)?;
    Ok(())
}

/// The run-state file: settings and run key. Refuses a folder made with other settings unless
/// `overwrite`, in which case the old dataset is removed first.
fn claim_folder(out: &Path, settings: &FarmSettings, overwrite: bool) -> Result<()> {
    let key = settings.run_key();
    let run = out.join(STATE).join("run.json");
    if let Ok(text) = std::fs::read_to_string(&run) {
        let old: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not a run file", run.display()))?;
        if old["run_key"].as_str() != Some(key.as_str()) {
            if !overwrite {
                bail!(
                    "{} holds a dataset made with other settings (run key {} ≠ {}: {}); use another --out, the same settings, or --overwrite to replace it",
                    out.display(),
                    old["run_key"].as_str().unwrap_or("?"),
                    key,
                    inputs::explain_change(&old["settings"], &serde_json::to_value(settings)?, 6)
                );
            }
            remove_dataset(out)?;
        }
    } else if out.is_dir() && has_dataset_files(out) {
        if !overwrite {
            bail!("{} is not empty and holds no dexfarm run state; use another --out or --overwrite", out.display());
        }
        remove_dataset(out)?;
    }
    let v = serde_json::json!({ "run_key": key, "settings": settings });
    write_atomic(out, &format!("{STATE}/run.json"), serde_json::to_string_pretty(&v)?.as_bytes(), 0)?;
    Ok(())
}

const DATASET_ENTRIES: [&str; 10] = ["objects", "grasps", "scenes", "scene_grasps", "mcap", "meshes", "hands", "manifest.json", "failures.jsonl", STATE];

/// Whether the folder holds dataset files (other things — logs, caches, reports — are fine).
fn has_dataset_files(out: &Path) -> bool {
    DATASET_ENTRIES.iter().filter(|e| **e != STATE).any(|e| out.join(e).exists())
}

fn remove_dataset(out: &Path) -> Result<()> {
    for e in DATASET_ENTRIES {
        let p = out.join(e);
        if p.is_dir() {
            std::fs::remove_dir_all(&p).with_context(|| format!("removing {}", p.display()))?;
        } else if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    Ok(())
}

/// The job plan: database entries and unit counts.
pub struct Plan {
    /// Database entries in discovery order.
    pub entries: Vec<ObjectEntry>,
    /// Discovery failures (unrecognised folders).
    pub discovery_failures: Vec<ItemFailure>,
    /// Object units.
    pub object_units: u32,
    /// Scene units.
    pub scene_units: u32,
}

/// Plan a run.
pub fn plan(settings: &FarmSettings) -> Plan {
    let (entries, discovery_failures) = discover(&settings.db);
    let per = settings.spec.output.objects_per_shard.max(1) as usize;
    let object_units = entries.len().div_ceil(per) as u32;
    let scene_units = (settings.spec.scenes.div_ceil(settings.spec.output.scenes_per_shard.max(1) as u64)) as u32;
    Plan { entries, discovery_failures, object_units, scene_units }
}

/// The grasp id of grasp `g` of (object index, hand index).
pub fn grasp_id(object_index: u32, hand: usize, hands: usize, per_object: u32, g: u32) -> u64 {
    (u64::from(object_index) * hands as u64 + hand as u64) * u64::from(per_object) + u64::from(g)
}

fn panic_message(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_else(|| "panic".into())
}

/// The convex parts as OBJ text: one group `part_K` per part, object frame, metres.
fn convex_obj(o: &PreparedObject) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("# dexfarm convex decomposition, metres, one group per part\n");
    let mut base = 1;
    for (k, c) in o.convex_parts.iter().enumerate() {
        let _ = writeln!(s, "g part_{k}");
        for v in &c.vertices {
            let _ = writeln!(s, "v {:.9} {:.9} {:.9}", v.x, v.y, v.z);
        }
        for t in &c.triangles {
            let _ = writeln!(s, "f {} {} {}", t[0] + base, t[1] + base, t[2] + base);
        }
        base += c.vertices.len() as u32;
    }
    s
}

/// Run one object unit.
fn run_object_unit(job: &FarmJob, plan: &Plan, unit: u32, key: &str) -> Result<UnitRecord> {
    let s = &job.settings;
    let per = s.spec.output.objects_per_shard.max(1) as usize;
    let lo = unit as usize * per;
    let hi = (lo + per).min(plan.entries.len());
    let t0 = Instant::now();
    let prepared: Vec<(usize, Result<(PreparedObject, bool), String>)> = (lo..hi)
        .into_par_iter()
        .map(|i| {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| prepare_cached(&plan.entries[i], &s.db, job.cache.as_ref())));
            let r = match r {
                Ok(Ok(x)) => Ok(x),
                Ok(Err(e)) => Err(e.to_string()),
                Err(p) => Err(format!("preparation panicked: {}", panic_message(p))),
            };
            (i, r)
        })
        .collect();
    let t_prep = t0.elapsed().as_secs_f64();
    let mut failures = Vec::new();
    let mut objs: Vec<(usize, PreparedObject)> = Vec::new();
    for (i, r) in prepared {
        match r {
            Ok((o, _)) => objs.push((i, o)),
            Err(reason) => {
                failures.push(ItemFailure { item: plan.entries[i].name.clone(), stage: "objects".into(), reason });
                job.progress.tick(true);
            }
        }
    }
    // grasps: every (object, hand, grasp) is its own job
    let k = s.spec.grasps.per_object;
    let t1 = Instant::now();
    let jobs: Vec<(usize, usize, u32)> = (0..objs.len()).flat_map(|o| (0..job.hands.len()).flat_map(move |h| (0..k).map(move |g| (o, h, g)))).collect();
    let sdfs: Vec<crate::grasp::sdf::ObjectSdf> = objs.par_iter().map(|(_, o)| crate::grasp::sdf::ObjectSdf::new(o)).collect();
    let syns: Vec<Vec<crate::grasp::synth::Synthesizer>> =
        objs.iter().zip(&sdfs).map(|((_, o), sdf)| job.hands.iter().map(|h| crate::grasp::synth::Synthesizer::new(o, h, sdf, s.synth.clone())).collect()).collect();
    // an object counts as done (progress) when its last grasp is
    let left: Vec<std::sync::atomic::AtomicUsize> = objs.iter().map(|_| std::sync::atomic::AtomicUsize::new(job.hands.len() * k as usize)).collect();
    for l in &left {
        if l.load(std::sync::atomic::Ordering::Relaxed) == 0 {
            job.progress.tick(false);
        }
    }
    let results: Vec<Result<Grasp, String>> = jobs
        .par_iter()
        .map_init(std::collections::HashMap::new, |energies, &(o, h, g)| {
            let obj = &objs[o].1;
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let energy = energies.entry((o, h)).or_insert_with(|| crate::grasp::energy::GraspEnergy::new(&job.hands[h], &sdfs[o], &obj.cloud.points, s.synth.weights));
                syns[o][h].grasp(energy, g)
            }))
            .map_err(panic_message);
            if left[o].fetch_sub(1, std::sync::atomic::Ordering::Relaxed) == 1 {
                job.progress.tick(false);
            }
            r
        })
        .collect();
    let t_grasp = t1.elapsed().as_secs_f64();
    let mut grasps: Vec<(u64, usize, usize, Grasp)> = Vec::new();
    let mut failed_pairs = std::collections::BTreeSet::new();
    for (&(o, h, g), r) in jobs.iter().zip(results) {
        match r {
            Ok(gr) => grasps.push((grasp_id(objs[o].0 as u32, h, job.hands.len(), k, g), o, h, gr)),
            Err(msg) => {
                if failed_pairs.insert((o, h)) {
                    failures.push(ItemFailure { item: format!("{}/{}", objs[o].1.entry.name, job.hands[h].name), stage: "grasps".into(), reason: format!("grasp synthesis failed: {msg}") });
                }
            }
        }
    }
    // files
    let mut files = Vec::new();
    for (_, o) in &objs {
        files.push(write_atomic(&job.out, &rows::mesh_path(&o.entry.name), o.mesh.to_obj().as_bytes(), 0)?);
        files.push(write_atomic(&job.out, &rows::convex_path(&o.entry.name), convex_obj(o).as_bytes(), 0)?);
    }
    let n = s.db.cloud_points as i32;
    let orefs: Vec<(&PreparedObject, u32)> = objs.iter().map(|(i, o)| (o, *i as u32)).collect();
    files.push(write_parquet(&job.out, &format!("objects/objects-{unit:05}.parquet"), &schema::table("objects", n), rows::objects(&orefs, s.db.density_kg_m3))?);
    let grows: Vec<rows::GraspRow> = grasps.iter().map(|(id, o, h, g)| rows::GraspRow { grasp_id: *id, object_id: &objs[*o].1.entry.name, hand: &job.hands[*h].name, grasp: g }).collect();
    files.push(write_parquet(&job.out, &format!("grasps/grasps-{unit:05}.parquet"), &schema::table("grasps", n), rows::grasps(&grows))?);
    let mut rowsm = std::collections::BTreeMap::new();
    rowsm.insert("objects".to_string(), objs.len() as u64);
    rowsm.insert("grasps".to_string(), grasps.len() as u64);
    let mut seconds = std::collections::BTreeMap::new();
    seconds.insert("prepare".to_string(), t_prep);
    seconds.insert("grasps".to_string(), t_grasp);
    seconds.insert("total".to_string(), t0.elapsed().as_secs_f64());
    Ok(UnitRecord { kind: "objects".into(), unit, run_key: key.into(), files, failures, items: (hi - lo) as u64, rows: rowsm, seconds })
}

/// What the scene stage reads of the object stage.
pub struct ObjectStageData {
    /// Prepared objects that succeeded, in discovery order.
    pub objects: Vec<Arc<PreparedObject>>,
    /// Their ids.
    pub ids: Vec<String>,
    /// `grasps[object][hand]`.
    pub grasps: Vec<Vec<Vec<GraspRef>>>,
}

/// Load the object stage's results: the object ids from the `objects` shards, the prepared
/// objects (cache or re-preparation: deterministic), and the grasps.
pub fn load_object_stage(job: &FarmJob, plan: &Plan) -> Result<ObjectStageData> {
    let s = &job.settings;
    let key = s.run_key();
    let mut missing = Vec::new();
    for u in 0..plan.object_units {
        if !unit_record_path(&job.out, "objects", u).exists() {
            missing.push(u);
        }
    }
    if !missing.is_empty() {
        bail!("the object stage is incomplete in {}: object units {:?} of {} are missing (run --stage objects first)", job.out.display(), missing, plan.object_units);
    }
    let mut ids = Vec::new();
    let mut grasp_rows = Vec::new();
    for u in 0..plan.object_units {
        done_unit(&job.out, "objects", u, &key).with_context(|| format!("object unit {u}: record or files do not match (corrupted or made with other settings)"))?;
        let ob = read_parquet(&job.out.join(format!("objects/objects-{u:05}.parquet")), Some(&["object_id"]))?;
        ids.extend(Cols(&ob).str("object_id")?);
        let gb = read_parquet(&job.out.join(format!("grasps/grasps-{u:05}.parquet")), Some(&["grasp_id", "object_id", "hand", "object_from_wrist", "q", "pregrasp_object_from_wrist", "pregrasp_q", "squeeze_q", "q1", "q1_passed", "valid"]))?;
        grasp_rows.push(gb);
    }
    let by_name: std::collections::HashMap<&str, &ObjectEntry> = plan.entries.iter().map(|e| (e.name.as_str(), e)).collect();
    let objects: Vec<Arc<PreparedObject>> = ids
        .par_iter()
        .map(|id| {
            let e = by_name.get(id.as_str()).with_context(|| format!("object {id} of the dataset is not in the database"))?;
            prepare_cached(e, &s.db, job.cache.as_ref()).map(|(o, _)| Arc::new(o)).map_err(|e| anyhow::anyhow!("{e}"))
        })
        .collect::<Result<_>>()?;
    let index: std::collections::HashMap<&str, usize> = ids.iter().enumerate().map(|(i, n)| (n.as_str(), i)).collect();
    let hand_index: std::collections::HashMap<&str, usize> = job.hands.iter().enumerate().map(|(i, h)| (h.name.as_str(), i)).collect();
    let mut grasps = vec![vec![Vec::new(); job.hands.len()]; ids.len()];
    for gb in &grasp_rows {
        let c = Cols(gb);
        let (gid, oid, hand, pose, q, ppose, pq, sq, q1, valid) = (
            c.u64("grasp_id")?,
            c.str("object_id")?,
            c.str("hand")?,
            c.fixed_f64("object_from_wrist")?,
            c.list_f64("q")?,
            c.fixed_f64("pregrasp_object_from_wrist")?,
            c.list_f64("pregrasp_q")?,
            c.list_f64("squeeze_q")?,
            c.f64("q1")?,
            c.bool("valid")?,
        );
        let passed = c.fixed_bool("q1_passed")?;
        for r in 0..gb.num_rows() {
            let (Some(&o), Some(&h)) = (index.get(oid[r].as_str()), hand_index.get(hand[r].as_str())) else { continue };
            grasps[o][h].push(GraspRef {
                grasp_id: gid[r],
                object_from_wrist: pose_from7(&pose[r * 7..r * 7 + 7]),
                q: q[r].clone(),
                pregrasp_object_from_wrist: pose_from7(&ppose[r * 7..r * 7 + 7]),
                pregrasp_q: pq[r].clone(),
                squeeze_q: sq[r].clone(),
                q1: q1[r],
                q1_passed: std::array::from_fn(|k| passed[r * 6 + k]),
                valid: valid[r],
            });
        }
    }
    Ok(ObjectStageData { objects, ids, grasps })
}

/// Run one scene unit.
fn run_scene_unit(job: &FarmJob, ctx: &SceneContext, data: &ObjectStageData, unit: u32, key: &str) -> Result<UnitRecord> {
    let s = &job.settings;
    let per = s.spec.output.scenes_per_shard.max(1) as u64;
    let lo = u64::from(unit) * per;
    let hi = (lo + per).min(s.spec.scenes);
    let t0 = Instant::now();
    let results: Vec<(u64, Result<SceneOutput, String>)> = (lo..hi)
        .into_par_iter()
        .map(|i| {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_scene(ctx, i)));
            let r = match r {
                Ok(Ok(x)) => Ok(x),
                Ok(Err(e)) => Err(e.to_string()),
                Err(p) => Err(format!("scene panicked: {}", panic_message(p))),
            };
            job.progress.tick(r.is_err());
            (i, r)
        })
        .collect();
    let mut failures = Vec::new();
    let mut outs = Vec::new();
    for (i, r) in results {
        match r {
            Ok(o) => outs.push(o),
            Err(reason) => failures.push(ItemFailure { item: format!("scene {i}"), stage: "scenes".into(), reason }),
        }
    }
    let refs: Vec<&SceneOutput> = outs.iter().collect();
    let hand_names: Vec<String> = job.hands.iter().map(|h| h.name.clone()).collect();
    let mut files = Vec::new();
    files.push(write_parquet(&job.out, &format!("scenes/scenes-{unit:05}.parquet"), &schema::table("scenes", s.db.cloud_points as i32), rows::scenes(&refs, s.seed, s.spec.table.size_m, &data.ids))?);
    files.push(write_parquet(&job.out, &format!("scene_grasps/scene_grasps-{unit:05}.parquet"), &schema::table("scene_grasps", s.db.cloud_points as i32), rows::scene_grasps(&refs, &data.ids, &hand_names))?);
    let mut n_scene_grasps = 0;
    for o in &outs {
        n_scene_grasps += o.grasps.len() as u64;
    }
    if s.spec.output.mcap_every > 0 {
        let views = mcap_views(job, ctx, data, &outs);
        let (bytes, msgs) = crate::io::mcap_view::write_mcap(&views)?;
        files.push(write_atomic(&job.out, &format!("mcap/scenes-{unit:05}.mcap"), &bytes, msgs)?);
    }
    let mut rowsm = std::collections::BTreeMap::new();
    rowsm.insert("scenes".to_string(), outs.len() as u64);
    rowsm.insert("scene_grasps".to_string(), n_scene_grasps);
    let mut seconds = std::collections::BTreeMap::new();
    seconds.insert("settle".to_string(), outs.iter().map(|o| o.times.settle_s).sum());
    seconds.insert("render".to_string(), outs.iter().map(|o| o.times.render_s).sum());
    seconds.insert("q2".to_string(), outs.iter().map(|o| o.times.label_s).sum());
    seconds.insert("lift".to_string(), outs.iter().map(|o| o.times.lift_s).sum());
    seconds.insert("total".to_string(), t0.elapsed().as_secs_f64());
    Ok(UnitRecord { kind: "scenes".into(), unit, run_key: key.into(), files, failures, items: hi - lo, rows: rowsm, seconds })
}

fn mcap_views<'a>(job: &'a FarmJob, ctx: &'a SceneContext, data: &'a ObjectStageData, outs: &'a [SceneOutput]) -> Vec<crate::io::mcap_view::SceneView<'a>> {
    let s = &job.settings.spec.output;
    let mut views = Vec::new();
    for o in outs {
        if o.scene.index % u64::from(s.mcap_every.max(1)) != 0 {
            continue;
        }
        // an even sample of the scene's positives (up to half the grasps drawn), then of the rest
        let take = s.mcap_grasps_per_scene as usize;
        let (pos, rest): (Vec<&SceneGrasp>, Vec<&SceneGrasp>) = o.grasps.iter().partition(|g| g.label.class == 2);
        let even = |v: &[&'a SceneGrasp], m: usize| (0..m.min(v.len())).map(|k| v[k * v.len() / m.min(v.len())]).collect::<Vec<_>>();
        let mut sample = even(&pos, take / 2);
        sample.extend(even(&rest, take - sample.len()));
        let grasps = sample
            .into_iter()
            .filter_map(|g| {
                let inst = &o.scene.instances[g.instance as usize - 1];
                let r = data.grasps[inst.object][g.hand].iter().find(|r| r.grasp_id == g.grasp_id)?;
                // a positive with its approach: the pregrasp and two interpolations, as Q2 checks it
                let pre = inst.scene_from_object * r.pregrasp_object_from_wrist;
                let ts: &[f64] = if g.label.class == 2 { &[0.0, 1.0 / 3.0, 2.0 / 3.0] } else { &[] };
                let approach = ts.iter().map(|&t| (pose_lerp(&pre, &g.scene_from_wrist, t), joints_lerp(&r.pregrasp_q, &r.q, t))).collect();
                Some(crate::io::mcap_view::DrawnGrasp { hand: &job.hands[g.hand], scene_from_wrist: g.scene_from_wrist, q: r.q.as_slice(), class: g.label.class, approach })
            })
            .filter(|d| d.q.len() == d.hand.dof())
            .collect();
        views.push(crate::io::mcap_view::SceneView {
            scene_id: o.scene.index,
            table: &ctx.table,
            objects: o.scene.instances.iter().map(|i| (data.ids[i.object].as_str(), &data.objects[i.object].mesh, i.scene_from_object)).collect(),
            cameras: &o.cameras,
            cloud: &o.cloud,
            grasps,
        });
    }
    views
}

/// Write `hands/` (URDF, sidecar, named mesh files) and `hands/hands.parquet`.
fn write_hands(job: &FarmJob) -> Result<Vec<FileRecord>> {
    let mut files = Vec::new();
    let (mut urdfs, mut sidecars) = (Vec::new(), Vec::new());
    for h in &job.hands {
        let urdf_name = h.urdf_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| format!("{}.urdf", h.name));
        let dir = format!("hands/{}", h.name);
        files.push(write_atomic(&job.out, &format!("{dir}/{urdf_name}"), h.urdf_text.as_bytes(), 0)?);
        // the sidecar names its URDF relative to itself: point it at the copy beside it
        let mut sc: toml::Table = toml::from_str(&h.sidecar_text).with_context(|| format!("{}: re-reading the sidecar", h.sidecar_path.display()))?;
        let same = sc.get("urdf").and_then(|v| v.as_str()) == Some(urdf_name.as_str());
        let text = if same {
            h.sidecar_text.clone()
        } else {
            sc.insert("urdf".into(), toml::Value::String(urdf_name.clone()));
            toml::to_string(&sc)?
        };
        files.push(write_atomic(&job.out, &format!("{dir}/{}.toml", h.name), text.as_bytes(), 0)?);
        // mesh files the URDF names by a relative path
        let base = h.urdf_path.parent().map(Path::to_path_buf).unwrap_or_default();
        for part in h.urdf_text.split("filename=\"").skip(1) {
            let Some(name) = part.split('"').next() else { continue };
            let rel = Path::new(name);
            if rel.is_absolute() || name.contains("://") || name.contains("..") {
                continue;
            }
            if let Ok(bytes) = std::fs::read(base.join(rel)) {
                files.push(write_atomic(&job.out, &format!("{dir}/{name}"), &bytes, 0)?);
            }
        }
        urdfs.push(format!("{dir}/{urdf_name}"));
        sidecars.push(format!("{dir}/{}.toml", h.name));
    }
    files.push(write_parquet(&job.out, "hands/hands.parquet", &schema::table("hands", 0), rows::hands(&job.hands, &urdfs, &sidecars))?);
    Ok(files)
}

/// The manifest.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// Dataset schema version.
    pub schema_version: u32,
    /// Run key (sha256 of the settings).
    pub run_key: String,
    /// Full resolved settings.
    pub settings: FarmSettings,
    /// Master seed.
    pub seed: u64,
    /// Every file (units in order, then hands), with rows and checksums.
    pub files: Vec<FileRecord>,
    /// Rows per table.
    pub rows: std::collections::BTreeMap<String, u64>,
    /// Counts: objects planned, scenes planned, failures.
    pub counts: std::collections::BTreeMap<String, u64>,
    /// Summed wall time per stage part, s (over all units; not part of the content).
    pub seconds: std::collections::BTreeMap<String, f64>,
}

/// Merge: check that every unit of the plan is complete with this run key, then write
/// `hands/`, `failures.jsonl` and `manifest.json`. Returns the manifest.
pub fn merge(job: &FarmJob, plan: &Plan, stages: Stages) -> Result<Manifest> {
    let s = &job.settings;
    let key = s.run_key();
    let mut recs = Vec::new();
    let mut missing = Vec::new();
    let kinds: Vec<(&str, u32)> = match stages {
        Stages::Objects => vec![("objects", plan.object_units)],
        Stages::Scenes | Stages::All => vec![("objects", plan.object_units), ("scenes", plan.scene_units)],
    };
    for (kind, n) in &kinds {
        for u in 0..*n {
            match done_unit(&job.out, kind, u, &key) {
                Some(r) => recs.push(r),
                None => {
                    let why = match std::fs::read_to_string(unit_record_path(&job.out, kind, u)).ok().and_then(|t| serde_json::from_str::<UnitRecord>(&t).ok()) {
                        None => "missing",
                        Some(r) if r.run_key != key => "made with other settings",
                        Some(_) => "files do not match their checksums",
                    };
                    missing.push(format!("{kind} unit {u} ({why})"));
                }
            }
        }
    }
    if !missing.is_empty() {
        bail!("cannot merge {}: {} of {} units are not complete: {}", job.out.display(), missing.len(), kinds.iter().map(|k| k.1).sum::<u32>(), missing.join(", "));
    }
    let mut files: Vec<FileRecord> = recs.iter().flat_map(|r| r.files.clone()).collect();
    files.extend(write_hands(job)?);
    let mut failures: Vec<ItemFailure> = plan.discovery_failures.clone();
    failures.extend(recs.iter().flat_map(|r| r.failures.clone()));
    let mut text = String::new();
    for f in &failures {
        text.push_str(&serde_json::to_string(f)?);
        text.push('\n');
    }
    write_atomic(&job.out, "failures.jsonl", text.as_bytes(), failures.len() as u64)?;
    let mut rows = std::collections::BTreeMap::new();
    let mut seconds = std::collections::BTreeMap::new();
    for r in &recs {
        for (k, v) in &r.rows {
            *rows.entry(k.clone()).or_insert(0) += v;
        }
        for (k, v) in &r.seconds {
            *seconds.entry(format!("{}.{k}", r.kind)).or_insert(0.0) += v;
        }
    }
    rows.insert("hands".into(), job.hands.len() as u64);
    let mut counts = std::collections::BTreeMap::new();
    counts.insert("objects_planned".into(), plan.entries.len() as u64);
    counts.insert("scenes_planned".into(), if stages == Stages::Objects { 0 } else { s.spec.scenes });
    counts.insert("failures".into(), failures.len() as u64);
    counts.insert("object_units".into(), u64::from(plan.object_units));
    counts.insert("scene_units".into(), if stages == Stages::Objects { 0 } else { u64::from(plan.scene_units) });
    let m = Manifest { schema_version: SCHEMA_VERSION, run_key: key, settings: s.clone(), seed: s.seed, files, rows, counts, seconds };
    write_atomic(&job.out, "manifest.json", serde_json::to_string_pretty(&m)?.as_bytes(), 0)?;
    crate::io::columns::clean_tmp(&job.out);
    Ok(m)
}

/// Split `units` of `kind` into done ones (counted, their items ticked) and pending ones.
fn pending_units(job: &FarmJob, kind: &str, units: &[u32], key: &str, summary: &mut FarmSummary) -> Vec<u32> {
    let mut pending = Vec::new();
    for &u in units {
        match done_unit(&job.out, kind, u, key) {
            Some(rec) => {
                summary.units_skipped += 1;
                summary.failures += rec.failures.len() as u64;
                for _ in 0..rec.items {
                    job.progress.tick(false);
                }
            }
            None => pending.push(u),
        }
    }
    pending
}

/// Run the pending units side by side (each is also parallel inside), so one unit's writing
/// overlaps another's computing; each writes only its own files, then its record.
fn run_pending(job: &FarmJob, pending: &[u32], summary: &mut FarmSummary, run_unit: impl Fn(u32) -> Result<UnitRecord> + Sync) -> Result<()> {
    let recs: Vec<Result<UnitRecord>> = pending
        .par_iter()
        .map(|&u| {
            let rec = run_unit(u)?;
            write_unit_record(&job.out, &rec)?;
            Ok(rec)
        })
        .collect();
    for r in recs {
        summary.failures += r?.failures.len() as u64;
        summary.units_run += 1;
    }
    Ok(())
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
        run_pending(job, &pending, &mut summary, |u| run_object_unit(job, &plan, u, &key))?;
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
            run_pending(job, &pending, &mut summary, |u| run_scene_unit(job, &ctx, &data, u, &key))?;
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
