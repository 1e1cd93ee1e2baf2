//! A run as its spec file and the command line describe it, for the CLI and library callers
//! alike: [`RunSpec`] (the spec file: the master `seed`, the scene spec, `[grasps]` and
//! `[output]`) and [`RunOverrides`] (the one place where a flag goes over a spec field);
//! `FarmSettings::from_spec` (`super::settings`) makes the settings of the run from them, each
//! value of the spec once, with the grasp synthesis the spec's `[grasps]` asks for. [`set_if`]
//! and [`install_threads`] are the small helpers every binary of the workspace uses for flags
//! and the thread pool.
//!
//! ```no_run
//! use dexfarm::farm::{FarmSettings, RunOverrides, RunSpec};
//! let run = RunSpec::load(Some(std::path::Path::new("scene_specs/ci.toml")))?
//!     .with(&RunOverrides { scenes: Some(4), ..Default::default() })?;
//! let db = dexfarm::assets::ObjectDbSettings::default();
//! let settings = FarmSettings::from_spec(&run, db, vec!["dlr_hit2".into()])?;
//! # let _ = settings;
//! # anyhow::Ok(())
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::grasp::synth::SynthSettings;
use crate::scene::spec::{
    CameraSpec, Check, LabelSpec, LiftSpec, ObjectsSpec, PhysicsSpec, SceneSpec, SettleSpec, SpawnSpec,
    SpecError, TableSpec,
};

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

/// What a run is made from besides its objects and hands: the spec file's values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunSpec {
    /// Master seed: every random draw of the run (the object database, the synthesis, the
    /// scenes) flows from it and an item's identity (the file's `seed`, default 0; `--seed`).
    pub seed: u64,
    /// How scenes are made and labelled (the file's other keys and sections).
    pub scene: SceneSpec,
    /// Object-level grasp synthesis (`[grasps]`).
    pub grasps: GraspSpec,
    /// Sharding and visualisation (`[output]`).
    pub output: OutputSpec,
}

/// The spec file as written: [`RunSpec`]'s parts side by side, so that an unknown key anywhere
/// is an error (serde cannot deny unknown keys through a flattened struct).
#[derive(Deserialize)]
#[serde(deny_unknown_fields, default)]
struct SpecFile {
    seed: u64,
    scenes: u64,
    table: TableSpec,
    objects: ObjectsSpec,
    spawn: SpawnSpec,
    physics: PhysicsSpec,
    settle: SettleSpec,
    camera: CameraSpec,
    labels: LabelSpec,
    lift: LiftSpec,
    grasps: GraspSpec,
    output: OutputSpec,
}

impl Default for SpecFile {
    fn default() -> Self {
        let SceneSpec {
            scenes,
            table,
            objects,
            spawn,
            physics,
            settle,
            camera,
            labels,
            lift,
        } = SceneSpec::default();
        Self {
            seed: 0,
            scenes,
            table,
            objects,
            spawn,
            physics,
            settle,
            camera,
            labels,
            lift,
            grasps: GraspSpec::default(),
            output: OutputSpec::default(),
        }
    }
}

impl From<SpecFile> for RunSpec {
    fn from(f: SpecFile) -> Self {
        Self {
            seed: f.seed,
            scene: SceneSpec {
                scenes: f.scenes,
                table: f.table,
                objects: f.objects,
                spawn: f.spawn,
                physics: f.physics,
                settle: f.settle,
                camera: f.camera,
                labels: f.labels,
                lift: f.lift,
            },
            grasps: f.grasps,
            output: f.output,
        }
    }
}

/// Object-level grasp synthesis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspSpec {
    /// Grasps per object and hand (default 8; `--grasps-per-object` overrides).
    pub per_object: u32,
    /// Annealing iterations per grasp (default 2000; DexGraspNet's 6000 fill as many slots with
    /// valid grasps at 1.4× the cost, `docs/bench.md` session 30; `--iterations` overrides).
    pub iterations: u32,
    /// Polish grasps that penetrate the object more than 0.5 mm after the annealing
    /// (`dexfarm::grasp::polish`; default true; `--polish` overrides).
    pub polish: bool,
    /// Weight of E_self, the overlap of the hand's own collision shapes in the synthesis energy,
    /// per metre (default 100, as E_pen's; 0 leaves self-collision to the label alone).
    pub self_collision_weight: f64,
    /// A grasp is valid only when its deepest self-overlap (`self_penetration_m`) is at most
    /// this, m (default 0.001).
    pub valid_max_self_penetration_m: f64,
    /// Q1's protocol: `"executed"` (default; Q1 v2, the grasp executed by a force-limited hand
    /// from its pregrasp) or `"kinematic"` (the first protocol, for comparison); `docs/Q1.md`.
    pub q1_protocol: crate::quality::Q1Protocol,
    /// Synthesis attempts per grasp: fresh starts until one is valid, the last kept when none is
    /// (default 6; 1 is one DexGraspNet grasp per slot).
    pub attempts: u32,
    /// An attempt before the last with no force closure (ε = 0) is given up on without
    /// simulating it (default false).
    pub attempt_needs_closure: bool,
    /// Simulate Q1 only for grasps that pass the cheaper rules of validity (penetration,
    /// self-penetration, approach); the others are marked not simulated (default true).
    pub cascade: bool,
    /// How the squeeze's contact forces are chosen: `"balanced"` (default; the least net wrench
    /// on the object) or `"first_order"` (DexGraspNet's unit push along every contact normal);
    /// `dexfarm::grasp::squeeze`.
    pub squeeze: crate::grasp::squeeze::SqueezeRule,
    /// Type-aware synthesis: the requested mix of grasp types as `"TYPE=WEIGHT"` items in order,
    /// e.g. `["pinch=0.3", "power=0.7"]` (types: pinch, tripod, precision, power, lateral;
    /// weights ≥ 0); empty (default) is plain synthesis. `--grasp-types` overrides.
    pub types: Vec<String>,
}

impl GraspSpec {
    /// [`Self::types`] parsed: (type, weight) in the given order, or the item at fault and why.
    pub fn type_mix(&self) -> Result<Vec<(crate::labels::GraspType, f64)>, (String, String)> {
        use crate::labels::GraspType;
        let mut mix = Vec::new();
        for item in &self.types {
            let Some((name, w)) = item.split_once('=') else {
                return Err((item.clone(), format!("'{item}' is not TYPE=WEIGHT")));
            };
            let Some(t) = GraspType::requestable(name) else {
                return Err((
                    item.clone(),
                    format!("unknown type '{name}' (pinch, tripod, precision, power, lateral)"),
                ));
            };
            let Some(w) = w.parse::<f64>().ok().filter(|w| *w >= 0.0 && w.is_finite()) else {
                return Err((
                    item.clone(),
                    format!("weight of '{name}' must be a number ≥ 0, got '{w}'"),
                ));
            };
            mix.push((t, w));
        }
        Ok(mix)
    }
}

/// Output sharding and visualisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Objects per object shard, on average: units are cut by the objects' names (`farm::plan`)
    /// (default 8).
    pub objects_per_shard: u32,
    /// Scenes per scene shard (default 50).
    pub scenes_per_shard: u32,
    /// Grasps drawn per scene in the MCAP files (default 8; 0 = none).
    pub mcap_grasps_per_scene: u32,
    /// Write every n-th scene into the shard's MCAP (default 1 = every scene; 0 = no MCAP).
    pub mcap_every: u32,
}

impl Default for GraspSpec {
    fn default() -> Self {
        Self {
            per_object: 8,
            iterations: 2000,
            polish: true,
            self_collision_weight: 100.0,
            valid_max_self_penetration_m: 0.001,
            q1_protocol: crate::quality::Q1Protocol::Executed,
            attempts: 6,
            attempt_needs_closure: false,
            cascade: true,
            squeeze: crate::grasp::squeeze::SqueezeRule::Balanced,
            types: Vec::new(),
        }
    }
}
impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            objects_per_shard: 8,
            scenes_per_shard: 50,
            mcap_grasps_per_scene: 8,
            mcap_every: 1,
        }
    }
}

/// The flags a command line can put over a [`RunSpec`]; `None` (or empty) leaves the spec's
/// value. Each names the spec field it overrides.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunOverrides {
    /// `--seed`: `seed`.
    pub seed: Option<u64>,
    /// `--scenes`: `scenes`.
    pub scenes: Option<u64>,
    /// `--objects`: `objects.count_min` and `objects.count_max`.
    pub objects: Option<u32>,
    /// `--grasps-per-object`: `grasps.per_object`.
    pub grasps_per_object: Option<u32>,
    /// `--iterations`: `grasps.iterations`.
    pub iterations: Option<u32>,
    /// `--polish`: `grasps.polish`.
    pub polish: Option<bool>,
    /// `--grasp-types`: `grasps.types`.
    pub grasp_types: Option<Vec<String>>,
}

impl RunSpec {
    /// The spec file at `path` (unknown keys and bad values are errors naming the file and
    /// key), or without one `scene_specs/default.toml` when it is there, else the built-in
    /// defaults.
    pub fn load(path: Option<&Path>) -> Result<Self, SpecError> {
        let default = PathBuf::from("scene_specs/default.toml");
        let path = match path {
            Some(p) => p,
            None if default.is_file() => &default,
            None => return Ok(Self::default()),
        };
        let text = std::fs::read_to_string(path).map_err(|e| SpecError {
            file: path.to_path_buf(),
            key: "file".into(),
            message: format!("cannot read ({e})"),
        })?;
        Self::from_toml(&text, path)
    }

    /// Parse spec text; `path` is used in messages.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, SpecError> {
        let file: SpecFile = toml::from_str(text).map_err(|e| {
            let he = crate::hand::toml_error(path, text, &e);
            SpecError {
                file: path.to_path_buf(),
                key: he.element.clone(),
                message: he.reason.clone(),
            }
        })?;
        let run = Self::from(file);
        run.validate(path)?;
        Ok(run)
    }

    /// Check every value against its range; `file` is used in messages.
    pub fn validate(&self, file: &Path) -> Result<(), SpecError> {
        self.scene.validate(file)?;
        let (grasps, output) = (&self.grasps, &self.output);
        let c = Check { file };
        c.count("grasps.per_object", grasps.per_object.into(), 0, 1_000_000)?;
        c.count("grasps.iterations", grasps.iterations.into(), 1, 10_000_000)?;
        c.count("grasps.attempts", grasps.attempts.into(), 1, 1000)?;
        if let Err((_, why)) = grasps.type_mix() {
            return Err(c.err("grasps.types", why));
        }
        c.range(
            "grasps.self_collision_weight",
            grasps.self_collision_weight,
            0.0,
            false,
            1e6,
        )?;
        c.range(
            "grasps.valid_max_self_penetration_m",
            grasps.valid_max_self_penetration_m,
            0.0,
            false,
            0.1,
        )?;
        c.count(
            "output.objects_per_shard",
            output.objects_per_shard.into(),
            1,
            1_000_000,
        )?;
        c.count(
            "output.scenes_per_shard",
            output.scenes_per_shard.into(),
            1,
            1_000_000,
        )?;
        c.count(
            "output.mcap_grasps_per_scene",
            output.mcap_grasps_per_scene.into(),
            0,
            10_000,
        )?;
        Ok(())
    }

    /// This run with the flags `o` over it, checked again (a bad flag value is an error naming
    /// `<command line>` and the spec key).
    pub fn with(mut self, o: &RunOverrides) -> Result<Self, SpecError> {
        let (s, g) = (&mut self.scene, &mut self.grasps);
        set_if(&mut self.seed, o.seed);
        set_if(&mut s.scenes, o.scenes);
        set_if(&mut s.objects.count_min, o.objects);
        set_if(&mut s.objects.count_max, o.objects);
        set_if(&mut g.per_object, o.grasps_per_object);
        set_if(&mut g.iterations, o.iterations);
        set_if(&mut g.polish, o.polish);
        set_if(&mut g.types, o.grasp_types.clone());
        self.validate(Path::new("<command line>"))?;
        Ok(self)
    }

    /// The grasp synthesis the spec asks for, on objects of density `density_kg_m3` (Q1's
    /// object mass); its seed is set by [`FarmSettings::new`](super::FarmSettings::new).
    pub fn synth_settings(&self, density_kg_m3: f64) -> Result<SynthSettings, SpecError> {
        let g = &self.grasps;
        let type_mix = g.type_mix().map_err(|(_, message)| SpecError {
            file: PathBuf::from("<spec>"),
            key: "grasps.types".into(),
            message,
        })?;
        Ok(SynthSettings {
            iterations: g.iterations as usize,
            type_mix,
            polish: g.polish.then(crate::grasp::polish::PolishSettings::default),
            weights: crate::grasp::energy::EnergyWeights {
                self_pen: g.self_collision_weight,
                ..Default::default()
            },
            valid_max_self_penetration_m: g.valid_max_self_penetration_m,
            attempts: g.attempts,
            attempt_needs_closure: g.attempt_needs_closure,
            cascade: g.cascade,
            squeeze: crate::grasp::squeeze::SqueezeSettings {
                rule: g.squeeze,
                ..Default::default()
            },
            q1: Some(crate::quality::Q1Settings {
                density_kg_m3,
                ..crate::quality::Q1Settings::for_protocol(g.q1_protocol)
            }),
            ..Default::default()
        })
    }
}
