//! What the user can type: the clap definitions of `synth`'s commands and flags, and nothing
//! else (turning them into settings is [`super::resolve`]).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::assets::object_db::MeshUnits;

/// Dataset farm for multi-fingered robot-hand grasping in clutter (ContactDexNet).
///
/// Without a subcommand, runs the farm on the built-in defaults. Units: metres, radians,
/// kilograms. Exit codes: 0 success, 1 fatal error, 2 usage error, 3 finished but some items
/// failed (see the failure list).
#[derive(Parser, Debug)]
#[command(
    name = "synth",
    version,
    args_conflicts_with_subcommands = true,
    disable_help_subcommand = true
)]
pub struct Cli {
    /// Inspect hands or objects instead of running the farm.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Farm options (when no subcommand is given).
    #[command(flatten)]
    pub run: RunArgs,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// List or inspect hands (built-in or a sidecar file).
    Hands {
        /// What to do.
        #[command(subcommand)]
        what: HandsCmd,
    },
    /// List or inspect the object database (prepares objects; uses the cache).
    Objects {
        /// What to do.
        #[command(subcommand)]
        what: ObjectsCmd,
    },
    /// Combine the shards of a run made as a cluster job array: check that every unit is there
    /// with the same settings (names the missing ones), validate the dataset as `synth
    /// validate` does, then write manifest.json and failures.jsonl. Reads the run's settings
    /// from DIR/.dexfarm/run.json.
    Merge {
        /// The dataset folder the shards wrote into.
        #[arg(long, value_name = "DIR", default_value = "output/latest")]
        out: PathBuf,
        /// Stages to merge (objects: only the object stage).
        #[arg(long, value_enum, default_value = "all")]
        stage: StageArg,
    },
    /// Check a dataset: schema version, checksums, value ranges, classes against Q1 and Q2,
    /// finger classes, joins. Exit code 0 when valid, 1 with the problems listed.
    Validate {
        /// Dataset folder.
        dir: PathBuf,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write DIR/report/index.html (and report.md): tables per category and hand, labelled
    /// charts (class balance, lift, Q1/Q2/ε, grasp types, yield, settling, time per stage), the
    /// run's settings and failures, and a gallery of rendered grasps and scenes.
    Report {
        /// Dataset folder.
        dir: PathBuf,
    },
    /// Print the dataset schema as Markdown (docs/SCHEMA.md is this output).
    Schema,
}

/// `synth hands …`
#[derive(Subcommand, Debug)]
pub enum HandsCmd {
    /// List the built-in hands with their DOF and fingers.
    List,
    /// Show a hand's joint table, fingers, palm, contact candidates and open pose.
    Show {
        /// A built-in hand name (dlr_hit2, leap) or a path to a hand sidecar .toml.
        hand: String,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// `synth objects …`
#[derive(Subcommand, Debug)]
pub enum ObjectsCmd {
    /// List every object (name, category, size, mass, watertightness), counts per category and
    /// the failures.
    List {
        /// Object database options.
        #[command(flatten)]
        db: DbArgs,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
        /// Master seed of the procedural objects and the point sampling (a farm run's `--seed`).
        #[arg(long, value_name = "S", default_value_t = 0)]
        seed: u64,
    },
    /// Show one prepared object in detail.
    Show {
        /// Object name as listed (e.g. `mug_003`).
        name: String,
        /// Object database options.
        #[command(flatten)]
        db: DbArgs,
        /// Also write its prepared mesh and convex parts as OBJ files into this folder.
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
        /// Master seed of the procedural objects and the point sampling (a farm run's `--seed`).
        #[arg(long, value_name = "S", default_value_t = 0)]
        seed: u64,
    },
}

/// Which stages to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StageArg {
    /// Object jobs: prepare objects, synthesize and label their grasps.
    Objects,
    /// Scene jobs: build, render and label scenes (needs the object stage).
    Scenes,
    /// Both stages.
    All,
}

/// Object database options, shared by the farm and the inspect commands.
#[derive(Args, Debug, Clone)]
pub struct DbArgs {
    /// Folder of user meshes (OBJ/STL/PLY, URDF, YCB or DexGraspNet layout); repeatable.
    /// Default: `object_db/` when it holds anything besides `.gitkeep`.
    #[arg(long = "object-db", value_name = "DIR")]
    pub object_db: Vec<PathBuf>,
    /// Leave out the built-in procedural objects.
    #[arg(long)]
    pub no_builtin: bool,
    /// Built-in instances per category [default: 8, i.e. 104 objects in 13 categories].
    #[arg(long, value_name = "N", default_value_t = 8)]
    pub per_category: u32,
    /// Built-in categories to include, comma-separated [default: all].
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub categories: Vec<String>,
    /// Length unit of user mesh files.
    #[arg(long, value_enum, default_value = "m")]
    pub mesh_units: MeshUnits,
    /// Scales applied to user meshes (after units), comma-separated; each makes its own object
    /// (DexGraspNet: 0.06,0.08,0.1,0.12,0.15) [default: 1].
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_value = "1")]
    pub object_scales: Vec<f64>,
    /// Object density for mass and inertia, kg/m³.
    #[arg(long, value_name = "KG_PER_M3", default_value_t = 500.0)]
    pub density: f64,
    /// Cache of prepared objects [default: OUT/cache/objects, or output/cache/objects].
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Do not read or write the preparation cache.
    #[arg(long)]
    pub no_cache: bool,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "T")]
    pub threads: Option<usize>,
}

/// Farm options. Names are fixed: scripts and CI jobs depend on them.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Object database options.
    #[command(flatten)]
    pub db: DbArgs,
    /// Scene specification (TOML) [default: scene_specs/default.toml, or the built-in defaults
    /// it states when that file is not there].
    #[arg(long, value_name = "FILE")]
    pub spec: Option<PathBuf>,
    /// Master seed: every random draw of the run (objects, grasps, scenes) flows from it
    /// (overrides the spec's `seed`, default 0).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Number of cluttered scenes (overrides the spec's `scenes`).
    #[arg(long, value_name = "N")]
    pub scenes: Option<u64>,
    /// Objects per scene (sets the spec's objects.count_min and count_max).
    #[arg(long, value_name = "M")]
    pub objects: Option<u32>,
    /// Hands, comma-separated: built-in names or sidecar paths.
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_value = "dlr_hit2")]
    pub hands: Vec<String>,
    /// Grasps synthesized per object and hand (overrides the spec's grasps.per_object).
    #[arg(long, value_name = "K")]
    pub grasps_per_object: Option<u32>,
    /// Type-aware synthesis: requested mix of grasp types, e.g. `pinch=0.3,tripod=0.2,power=0.5`
    /// (types: pinch, tripod, precision, power, lateral) [default: none, plain synthesis].
    #[arg(long, value_name = "MIX", value_delimiter = ',')]
    pub grasp_types: Vec<String>,
    /// Annealing iterations per grasp (overrides the spec's grasps.iterations; DexGraspNet: 6000).
    #[arg(long, value_name = "N")]
    pub iterations: Option<u32>,
    /// Polish grasps that penetrate the object more than 0.5 mm after the annealing (overrides
    /// the spec's grasps.polish; `false` keeps DexGraspNet's annealed grasp).
    #[arg(long, value_name = "BOOL")]
    pub polish: Option<bool>,
    /// Output folder [default: output/KEY, KEY the first 12 hex digits of the run key, so each
    /// set of settings and inputs has its own folder and finds it again to resume; output/latest
    /// then points at the last run's].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Continue an interrupted run. Resuming is automatic with the same settings: units whose
    /// files are complete and match their checksums are kept, the rest are redone.
    #[arg(long)]
    pub resume: bool,
    /// Replace a dataset made with other settings in --out (otherwise refused).
    #[arg(long)]
    pub overwrite: bool,
    /// Which stage to run.
    #[arg(long, value_enum, default_value = "all")]
    pub stage: StageArg,
    /// This task's shard index, 0-based [default: SLURM_ARRAY_TASK_ID (submit 0-based arrays),
    /// or JOB_COMPLETION_INDEX (Kubernetes Indexed Job), or 0].
    #[arg(long, value_name = "I")]
    pub shard_index: Option<u32>,
    /// Number of shards (tasks of the job array) [default: SLURM_ARRAY_TASK_COUNT, or 1].
    #[arg(long, value_name = "N")]
    pub shard_count: Option<u32>,
    /// Validate the dataset after the run (as `synth validate`).
    #[arg(long)]
    pub check: bool,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
    /// Print a JSON summary on stdout at the end.
    #[arg(long)]
    pub json: bool,
}
