//! From what the user typed to what the program runs: flags + scene spec → [`FarmSettings`]
//! (the spec's values, then each flag given on the command line over them; the master seed
//! comes from `--seed` alone), the cluster shard from flags or the scheduler's environment,
//! the hands loaded, and the thread pool. [`set_if`] and [`install_threads`] are shared with
//! the learning crate's binaries.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::args::{DbArgs, RunArgs, StageArg};
use crate::assets::object_db::{ObjectDbSettings, PrepCache};
use crate::assets::procedural::Category;
use crate::farm::FarmSettings;
use crate::hand::{HandModel, builtin};

/// Override `field` with a flag's value when the flag was given (`Some`).
pub fn set_if<T>(field: &mut T, flag: Option<T>) {
    if let Some(v) = flag {
        *field = v;
    }
}

/// Size rayon's global pool: `threads`, else the CPUs a SLURM task was given
/// (`SLURM_CPUS_PER_TASK`), else all cores. The pool can be set once per process; a second call
/// changes nothing.
pub fn install_threads(threads: Option<usize>) {
    let env_threads = std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|v| v.parse::<usize>().ok());
    if let Some(t) = threads.or(env_threads) {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build_global();
    }
}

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
    /// The object database settings these flags describe.
    pub fn settings(&self) -> Result<ObjectDbSettings> {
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
            seed: self.seed,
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

fn parse_type_mix(items: &[String]) -> Result<Vec<(crate::labels::GraspType, f64)>> {
    use crate::labels::GraspType;
    let mut type_mix = Vec::new();
    for item in items {
        let (name, w) = item
            .split_once('=')
            .with_context(|| format!("--grasp-types: '{item}' is not TYPE=WEIGHT"))?;
        let t = GraspType::requestable(name).with_context(|| {
            format!("--grasp-types: unknown type '{name}' (pinch, tripod, precision, power, lateral)")
        })?;
        let w: f64 = w
            .parse()
            .ok()
            .filter(|w: &f64| *w >= 0.0 && w.is_finite())
            .with_context(|| format!("--grasp-types: weight of '{name}' must be a number ≥ 0, got '{w}'"))?;
        type_mix.push((t, w));
    }
    Ok(type_mix)
}

/// The resolved settings of a farm run from the flags.
pub(super) fn farm_settings(args: &RunArgs) -> Result<FarmSettings> {
    use crate::scene::spec::SceneSpec;
    let mut spec = match &args.spec {
        Some(p) => SceneSpec::load(p)?,
        None => {
            let p = PathBuf::from("scene_specs/default.toml");
            if p.is_file() {
                SceneSpec::load(&p)?
            } else {
                SceneSpec::default()
            }
        }
    };
    set_if(&mut spec.scenes, args.scenes);
    set_if(&mut spec.objects.count_min, args.objects);
    set_if(&mut spec.objects.count_max, args.objects);
    set_if(&mut spec.grasps.per_object, args.grasps_per_object);
    set_if(&mut spec.grasps.iterations, args.iterations);
    set_if(&mut spec.grasps.polish, args.polish);
    spec.validate(Path::new("<command line>"))?;
    let db = args.db.settings()?;
    let synth = crate::grasp::synth::SynthSettings {
        iterations: spec.grasps.iterations as usize,
        type_mix: parse_type_mix(&args.grasp_types)?,
        polish: spec
            .grasps
            .polish
            .then(crate::grasp::polish::PolishSettings::default),
        weights: crate::grasp::energy::EnergyWeights {
            self_pen: spec.grasps.self_collision_weight,
            ..Default::default()
        },
        valid_max_self_penetration_m: spec.grasps.valid_max_self_penetration_m,
        attempts: spec.grasps.attempts,
        attempt_needs_closure: spec.grasps.attempt_needs_closure,
        cascade: spec.grasps.cascade,
        squeeze: crate::grasp::squeeze::SqueezeSettings {
            rule: spec.grasps.squeeze,
            ..Default::default()
        },
        q1: Some(crate::quality::Q1Settings {
            density_kg_m3: db.density_kg_m3,
            ..crate::quality::Q1Settings::for_protocol(spec.grasps.q1_protocol)
        }),
        ..Default::default()
    };
    Ok(FarmSettings::new(
        args.db.seed,
        db,
        args.hands.clone(),
        spec,
        synth,
    ))
}

pub(super) fn load_hands(names: &[String]) -> Result<Vec<HandModel>> {
    let mut hands = Vec::new();
    for h in names {
        hands.push(builtin::resolve(h).with_context(|| format!("--hands: {h}"))?);
    }
    Ok(hands)
}
