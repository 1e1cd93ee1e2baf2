//! The `synth` command line: argument definitions (clap), the inspect commands for hands and
//! objects, and the farm entry point (which runs the stages that exist so far).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::assets::object_db::{discover, prepare_all, MeshUnits, ObjectDbSettings, ObjectSet, PrepCache, PreparedObject};
use crate::assets::procedural::Category;
use crate::geometry::mesh::Part;
use crate::hand::{builtin, HandModel, JointKind, CLASS_NAMES};

/// Dataset farm for multi-fingered robot-hand grasping in clutter (ContactDexNet).
///
/// Without a subcommand, runs the farm on the built-in defaults. Units: metres, radians,
/// kilograms. Exit codes: 0 success, 1 fatal error, 2 usage error, 3 finished but some items
/// failed (see the failure list).
#[derive(Parser, Debug)]
#[command(name = "synth", version, args_conflicts_with_subcommands = true, disable_help_subcommand = true)]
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
    /// with the same settings (names the missing ones), then write manifest.json and
    /// failures.jsonl. Reads the run's settings from DIR/.dexfarm/run.json.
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
    /// Write DIR/report/report.md with PNG plots (class balance, Q1/Q2/ε, grasp types,
    /// per-category yield, settle statistics, time per stage).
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

impl StageArg {
    fn stages(self) -> crate::farm::Stages {
        match self {
            StageArg::Objects => crate::farm::Stages::Objects,
            StageArg::Scenes => crate::farm::Stages::Scenes,
            StageArg::All => crate::farm::Stages::All,
        }
    }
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
    /// Master seed (procedural objects, point sampling; later grasps and scenes).
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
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

impl DbArgs {
    /// The object database settings these flags describe.
    pub fn settings(&self) -> Result<ObjectDbSettings> {
        let mut categories = Vec::new();
        for c in &self.categories {
            let cat = Category::from_name(c).with_context(|| {
                let all: Vec<&str> = crate::assets::procedural::CATEGORIES.iter().map(|c| c.name()).collect();
                format!("--categories: unknown category '{c}' (known: {})", all.join(", "))
            })?;
            categories.push(cat);
        }
        if !(self.density > 0.0 && self.density.is_finite()) {
            bail!("--density: must be a positive number of kg/m³, got {}", self.density);
        }
        if let Some(s) = self.object_scales.iter().find(|s| !(**s > 0.0 && s.is_finite())) {
            bail!("--object-scales: scales must be positive, got {s}");
        }
        let mut user_dirs = self.object_db.clone();
        if user_dirs.is_empty() {
            let d = PathBuf::from("object_db");
            let has_content = std::fs::read_dir(&d).map(|r| r.filter_map(|e| e.ok()).any(|e| e.file_name() != ".gitkeep")).unwrap_or(false);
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

    fn cache(&self, out: &Path) -> Option<PrepCache> {
        if self.no_cache {
            return None;
        }
        Some(PrepCache::new(self.cache_dir.clone().unwrap_or_else(|| out.join("cache/objects"))))
    }

    fn install_threads(&self) -> Result<()> {
        // on a cluster, use the CPUs the scheduler gave the task, not the node's
        let env_threads = std::env::var("SLURM_CPUS_PER_TASK").ok().and_then(|v| v.parse::<usize>().ok());
        if let Some(t) = self.threads.or(env_threads) {
            // the global pool can be set once; a second call in one process is harmless
            let _ = rayon::ThreadPoolBuilder::new().num_threads(t.max(1)).build_global();
        }
        Ok(())
    }
}

/// Progress for one stage: an indicatif bar on a terminal, plain periodic lines otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: AtomicUsize,
    start: Instant,
    label: String,
    quiet: bool,
}

impl Progress {
    fn new(label: &str, total: usize, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template("{prefix:>10} [{bar:40}] {pos}/{len} {per_sec} eta {eta} {msg}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_prefix(label.to_string());
            b
        });
        Self { bar, total, done: AtomicUsize::new(0), start: Instant::now(), label: label.into(), quiet }
    }

    fn tick(&self) {
        self.tick_failed(0);
    }

    /// One item done; `failed` items of the stage have failed so far.
    fn tick_failed(&self, failed: usize) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(b) = &self.bar {
            b.inc(1);
        } else if !self.quiet {
            let step = (self.total / 10).max(1);
            if n % step == 0 || n == self.total {
                let s = self.start.elapsed().as_secs_f64();
                let rate = n as f64 / s.max(1e-9);
                let eta = (self.total - n.min(self.total)) as f64 / rate.max(1e-9);
                eprintln!("{}: {n}/{} ({rate:.1}/s, {s:.1} s, eta {eta:.0} s, {failed} failed)", self.label, self.total);
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Entry point of the `synth` binary.
pub fn main() -> ExitCode {
    // `synth … | head` should end quietly like any Unix tool, not panic on a closed pipe
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread or I/O exists
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("synth: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Run `synth` with these arguments (the first is the program name) in this process, as the
/// binary would; for tools and tests that build datasets without the `synth` executable.
pub fn run_args<I, T>(args: I) -> Result<ExitCode>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    run(Cli::try_parse_from(args)?)
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Some(Command::Hands { what: HandsCmd::List }) => hands_list(),
        Some(Command::Hands { what: HandsCmd::Show { hand, json } }) => hands_show(&hand, json),
        Some(Command::Objects { what: ObjectsCmd::List { db, json } }) => objects_list(&db, json),
        Some(Command::Objects { what: ObjectsCmd::Show { name, db, export } }) => objects_show(&name, &db, export.as_deref()),
        Some(Command::Merge { out, stage }) => merge_cmd(&out, stage),
        Some(Command::Validate { dir, json }) => validate_cmd(&dir, json),
        Some(Command::Report { dir }) => {
            let p = crate::farm::report::report(&dir)?;
            println!("wrote {}", p.display());
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Schema) => {
            print!("{}", crate::io::schema::markdown());
            Ok(ExitCode::SUCCESS)
        }
        None => farm(&cli.run),
    }
}

fn load_set(db: &DbArgs, out: &Path, quiet: bool) -> Result<ObjectSet> {
    db.install_threads()?;
    let settings = db.settings()?;
    let (entries, _) = discover(&settings);
    let progress = Progress::new("objects", entries.len(), quiet);
    let cache = db.cache(out);
    let set = prepare_all(&settings, cache.as_ref(), &|| progress.tick());
    progress.finish();
    Ok(set)
}

fn hands_list() -> Result<ExitCode> {
    println!("{:<10} {:>4} {:>7}  fingers (class)", "hand", "DOF", "joints");
    for name in builtin::names() {
        let h = builtin::load(name).with_context(|| format!("loading built-in hand {name}"))?;
        let fingers: Vec<String> = h.fingers.iter().map(|f| format!("{} ({})", f.role.name(), f.role.class())).collect();
        println!("{:<10} {:>4} {:>7}  {}", h.name, h.dof(), h.tree.joints.len(), fingers.join(", "));
    }
    println!("\nA user hand is a URDF plus a sidecar .toml: `synth hands show path/to/hand.toml`.");
    Ok(ExitCode::SUCCESS)
}

fn hands_show(spec: &str, json: bool) -> Result<ExitCode> {
    let h = builtin::resolve(spec)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&hand_json(&h))?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("hand {}  (sidecar {}, URDF {})", h.name, h.sidecar_path.display(), h.urdf_path.display());
    println!("DOF {} (actuated joints), {} joints, {} links", h.dof(), h.tree.joints.len(), h.tree.links.len());
    println!("palm link {}; approach (palm normal, wrist frame) [{:.3}, {:.3}, {:.3}]", h.tree.links[h.palm_link].name, h.approach_wrist.x, h.approach_wrist.y, h.approach_wrist.z);
    println!("\n{:>3} {:<14} {:<10} {:<18} {:<18} {:>9} {:>9} {:>8}  {:<12} finger", "#", "joint", "type", "parent", "child", "lower", "upper", "open", "drive");
    for j in &h.tree.joints {
        let kind = match j.kind {
            JointKind::Fixed => "fixed",
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
        };
        let (act, drive) = match j.drive {
            None => (String::from("-"), String::from("-")),
            Some((a, m, o)) => {
                let is_own = h.tree.actuated[a] == h.tree.joint_index(&j.name).unwrap_or(usize::MAX);
                (a.to_string(), if is_own { "actuated".into() } else { format!("{m}·{}+{o}", h.tree.joints[h.tree.actuated[a]].name) })
            }
        };
        let unit = if j.kind == JointKind::Prismatic { "m" } else { "rad" };
        let open = j.drive.map(|(a, m, o)| m * h.open_pose[a] + o).unwrap_or(0.0);
        println!(
            "{:>3} {:<14} {:<10} {:<18} {:<18} {:>9.4} {:>9.4} {:>8.3}  {:<12} {}  [{unit}]",
            act,
            j.name,
            kind,
            h.tree.links[j.parent].name,
            h.tree.links[j.child].name,
            j.lower,
            j.upper,
            open,
            drive,
            CLASS_NAMES[h.link_class[j.child] as usize]
        );
    }
    println!("\nfingers:");
    let fk = h.forward(&h.open_pose);
    for (f, (_, tip)) in h.fingers.iter().zip(h.fingertips(&fk)) {
        let links: Vec<&str> = f.links.iter().map(|&l| h.tree.links[l].name.as_str()).collect();
        let n_cand = h.contact_candidates.iter().filter(|c| c.class == f.role.class()).count();
        println!(
            "  {:<7} class {}  links [{}]  tip {} @ ({:.4}, {:.4}, {:.4})  tip at open pose (wrist) ({:.4}, {:.4}, {:.4}) m  {} contact candidates",
            f.role.name(),
            f.role.class(),
            links.join(", "),
            h.tree.links[f.tip_link].name,
            f.tip_point.x,
            f.tip_point.y,
            f.tip_point.z,
            tip.x,
            tip.y,
            tip.z,
            n_cand
        );
    }
    let palm_pts = h.surface_points.iter().filter(|p| p.palm).count();
    println!("\nsurface points: {} ({} on the palm); contact candidates: {}", h.surface_points.len(), palm_pts, h.contact_candidates.len());
    Ok(ExitCode::SUCCESS)
}

fn hand_json(h: &HandModel) -> serde_json::Value {
    serde_json::json!({
        "name": h.name,
        "dof": h.dof(),
        "joint_names": h.joint_names(),
        "limits_rad": h.tree.limits(),
        "open_pose_rad": h.open_pose,
        "palm_link": h.tree.links[h.palm_link].name,
        "approach_wrist": [h.approach_wrist.x, h.approach_wrist.y, h.approach_wrist.z],
        "fingers": h.fingers.iter().map(|f| serde_json::json!({
            "role": f.role.name(), "class": f.role.class(),
            "links": f.links.iter().map(|&l| h.tree.links[l].name.clone()).collect::<Vec<_>>(),
            "tip_link": h.tree.links[f.tip_link].name, "tip_point": [f.tip_point.x, f.tip_point.y, f.tip_point.z],
        })).collect::<Vec<_>>(),
        "surface_points": h.surface_points.len(),
        "contact_candidates": h.contact_candidates.len(),
    })
}

fn object_row(o: &PreparedObject) -> serde_json::Value {
    let e = o.aabb.extents();
    serde_json::json!({
        "name": o.entry.name, "category": o.entry.category, "source": o.entry.source_description(),
        "triangles": o.mesh.triangles.len(), "watertight": o.watertight, "convex_parts": o.convex_parts.len(),
        "mass_kg": o.mass.mass_kg, "extents_m": [e.x, e.y, e.z], "key": o.key,
    })
}

fn objects_list(db: &DbArgs, json: bool) -> Result<ExitCode> {
    let set = load_set(db, Path::new("output"), json)?;
    if json {
        let v = serde_json::json!({
            "objects": set.objects.iter().map(|o| object_row(o)).collect::<Vec<_>>(),
            "failures": set.failures,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("{:<24} {:<13} {:>6} {:>5} {:>6} {:>8}  {:<20}", "object", "category", "tris", "water", "parts", "mass g", "extents cm");
        for o in &set.objects {
            let e = o.aabb.extents() * 100.0;
            println!(
                "{:<24} {:<13} {:>6} {:>5} {:>6} {:>8.1}  {:.1} × {:.1} × {:.1}",
                o.entry.name,
                o.entry.category,
                o.mesh.triangles.len(),
                if o.watertight { "yes" } else { "no" },
                o.convex_parts.len(),
                o.mass.mass_kg * 1000.0,
                e.x,
                e.y,
                e.z
            );
        }
        let mut counts = std::collections::BTreeMap::<&str, usize>::new();
        for o in &set.objects {
            *counts.entry(o.entry.category.as_str()).or_default() += 1;
        }
        println!("\n{} objects ({} from cache):", set.objects.len(), set.cache_hits);
        for (c, n) in counts {
            println!("  {c:<14} {n}");
        }
        print_failures(&set);
    }
    Ok(if set.failures.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(3) })
}

fn print_failures(set: &ObjectSet) {
    if set.failures.is_empty() {
        println!("failures: none");
    } else {
        println!("failures: {}", set.failures.len());
        for f in &set.failures {
            println!("  [{}] {}: {}", f.stage, f.item, f.reason);
        }
    }
}

fn objects_show(name: &str, db: &DbArgs, export: Option<&Path>) -> Result<ExitCode> {
    db.install_threads()?;
    let settings = db.settings()?;
    let (entries, _) = discover(&settings);
    let e = entries.iter().find(|e| e.name == name).with_context(|| format!("no object named '{name}' (see `synth objects list`)"))?;
    let cache = db.cache(Path::new("output"));
    let (o, _) = crate::assets::object_db::prepare_cached(e, &settings, cache.as_ref())?;
    println!("{}", serde_json::to_string_pretty(&object_row(&o))?);
    println!("topology: {:?}; repairs: {:?}", o.topology, o.repairs);
    println!("centre of mass (object frame, m): ({:.4}, {:.4}, {:.4}); volume {:.3e} m³", o.mass.com.x, o.mass.com.y, o.mass.com.z, o.mass.volume_m3);
    let mut parts = std::collections::BTreeMap::<&str, usize>::new();
    for p in &o.cloud.parts {
        *parts.entry(p.name()).or_default() += 1;
    }
    println!("canonical cloud: {} points; by part: {parts:?}", o.cloud.points.len());
    if let Some(dir) = export {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let p = dir.join(format!("{}.obj", o.entry.name));
        o.mesh.write_obj(&p).with_context(|| format!("writing {}", p.display()))?;
        let mut parts_mesh = crate::geometry::mesh::Mesh::default();
        for c in &o.convex_parts {
            parts_mesh.append(&crate::geometry::mesh::Mesh::new(c.vertices.clone(), c.triangles.clone(), Part::Unknown));
        }
        let q = dir.join(format!("{}_convex.obj", o.entry.name));
        parts_mesh.write_obj(&q).with_context(|| format!("writing {}", q.display()))?;
        println!("wrote {} and {}", p.display(), q.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Progress of the farm's stages: an indicatif bar on a terminal, plain periodic lines otherwise.
struct FarmProgress {
    quiet: bool,
    state: std::sync::Mutex<Option<Progress>>,
    failed: AtomicUsize,
}

impl crate::farm::Progress for FarmProgress {
    fn start(&self, stage: &str, total: u64) {
        self.failed.store(0, Ordering::Relaxed);
        if let Ok(mut s) = self.state.lock() {
            *s = Some(Progress::new(stage, total as usize, self.quiet));
        }
    }
    fn tick(&self, failed: bool) {
        if failed {
            self.failed.fetch_add(1, Ordering::Relaxed);
        }
        if let Ok(s) = self.state.lock() {
            if let Some(p) = s.as_ref() {
                p.tick_failed(self.failed.load(Ordering::Relaxed));
                if failed {
                    if let Some(b) = &p.bar {
                        b.set_message(format!("{} failed", self.failed.load(Ordering::Relaxed)));
                    }
                }
            }
        }
    }
    fn finish(&self) {
        if let Ok(mut s) = self.state.lock() {
            if let Some(p) = s.take() {
                p.finish();
                if !self.quiet {
                    let secs = p.start.elapsed().as_secs_f64();
                    let n = p.done.load(Ordering::Relaxed);
                    eprintln!("{}: {n} done in {secs:.1} s ({:.2}/s), {} failed", p.label, n as f64 / secs.max(1e-9), self.failed.load(Ordering::Relaxed));
                }
            }
        }
    }
}

fn shard_from_env(args: &RunArgs) -> Result<(u32, u32)> {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.trim().parse::<u32>().ok());
    // array task ids are the shard indices: submit arrays as --array=0-(N-1) (a resubmitted
    // single task, --array=3, keeps its index; pass --shard-count then, as SLURM's count is 1)
    let index = args.shard_index.or_else(|| env("SLURM_ARRAY_TASK_ID")).or_else(|| env("JOB_COMPLETION_INDEX")).unwrap_or(0);
    let count = args.shard_count.or_else(|| env("SLURM_ARRAY_TASK_COUNT")).unwrap_or(1);
    if count == 0 || index >= count {
        bail!("--shard-index {index} must be below --shard-count {count} (from the flags or SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT/JOB_COMPLETION_INDEX; array ids are shard indices, 0-based, and a resubmitted task needs --shard-count)");
    }
    Ok((index, count))
}

fn parse_type_mix(items: &[String]) -> Result<Vec<(crate::labels::GraspType, f64)>> {
    use crate::labels::GraspType;
    let mut type_mix = Vec::new();
    for item in items {
        let (name, w) = item.split_once('=').with_context(|| format!("--grasp-types: '{item}' is not TYPE=WEIGHT"))?;
        let t = GraspType::requestable(name)
            .with_context(|| format!("--grasp-types: unknown type '{name}' (pinch, tripod, precision, power, lateral)"))?;
        let w: f64 = w.parse().ok().filter(|w: &f64| *w >= 0.0 && w.is_finite()).with_context(|| format!("--grasp-types: weight of '{name}' must be a number ≥ 0, got '{w}'"))?;
        type_mix.push((t, w));
    }
    Ok(type_mix)
}

/// The resolved settings of a farm run from the flags.
fn farm_settings(args: &RunArgs) -> Result<crate::farm::FarmSettings> {
    use crate::scene::spec::SceneSpec;
    let mut spec = match &args.spec {
        Some(p) => SceneSpec::load(p)?,
        None => {
            let p = PathBuf::from("scene_specs/default.toml");
            if p.is_file() { SceneSpec::load(&p)? } else { SceneSpec::default() }
        }
    };
    if let Some(n) = args.scenes {
        spec.scenes = n;
    }
    if let Some(m) = args.objects {
        spec.objects.count_min = m;
        spec.objects.count_max = m;
    }
    if let Some(k) = args.grasps_per_object {
        spec.grasps.per_object = k;
    }
    if let Some(i) = args.iterations {
        spec.grasps.iterations = i;
    }
    if let Some(p) = args.polish {
        spec.grasps.polish = p;
    }
    spec.validate(Path::new("<command line>"))?;
    let db = args.db.settings()?;
    let synth = crate::grasp::synth::SynthSettings {
        seed: args.db.seed,
        iterations: spec.grasps.iterations as usize,
        type_mix: parse_type_mix(&args.grasp_types)?,
        polish: spec.grasps.polish.then(crate::grasp::polish::PolishSettings::default),
        weights: crate::grasp::energy::EnergyWeights { self_pen: spec.grasps.self_collision_weight, ..Default::default() },
        valid_max_self_penetration_m: spec.grasps.valid_max_self_penetration_m,
        q1: Some(crate::quality::sim_trial::Q1Settings { density_kg_m3: db.density_kg_m3, ..crate::quality::sim_trial::Q1Settings::for_protocol(spec.grasps.q1_protocol) }),
        ..Default::default()
    };
    Ok(crate::farm::FarmSettings { seed: args.db.seed, db, hands: args.hands.clone(), spec, synth, versions: crate::farm::Versions::current(), inputs: Vec::new() })
}

fn load_hands(names: &[String]) -> Result<Vec<HandModel>> {
    let mut hands = Vec::new();
    for h in names {
        hands.push(builtin::resolve(h).with_context(|| format!("--hands: {h}"))?);
    }
    Ok(hands)
}

fn farm(args: &RunArgs) -> Result<ExitCode> {
    args.db.install_threads()?;
    let settings = farm_settings(args)?;
    let hands = load_hands(&args.hands)?;
    let settings = settings.with_inputs(&hands);
    let default_out = args.out.is_none();
    let out = args.out.clone().unwrap_or_else(|| Path::new("output").join(&settings.run_key()[..12]));
    let say = |s: String| {
        if !args.quiet {
            eprintln!("{s}");
        }
    };
    for h in &hands {
        say(format!("hand {}: {} DOF, {} fingers", h.name, h.dof(), h.fingers.len()));
    }
    let shard = shard_from_env(args)?;
    let sp = &settings.spec;
    say(format!(
        "farm: {} scenes of {}–{} objects, {} grasps per object and hand ({} iterations), seed {}, shard {}/{}, {} threads → {}",
        sp.scenes,
        sp.objects.count_min,
        sp.objects.count_max,
        sp.grasps.per_object,
        sp.grasps.iterations,
        settings.seed,
        shard.0,
        shard.1,
        rayon::current_num_threads(),
        out.display()
    ));
    if default_out {
        point_latest_at(&out)?;
    }
    let progress = FarmProgress { quiet: args.quiet, state: std::sync::Mutex::new(None), failed: AtomicUsize::new(0) };
    let job = crate::farm::FarmJob {
        settings,
        hands,
        out: out.clone(),
        stages: args.stage.stages(),
        shard,
        overwrite: args.overwrite,
        // the default folders of different settings share one preparation cache
        cache: args.db.cache(if default_out { Path::new("output") } else { &out }),
        progress: &progress,
    };
    let summary = crate::farm::run(&job)?;
    if summary.merged {
        say(format!(
            "dataset complete in {}: {} ({} bytes) in {:.1} s; units run {}, kept {}; failures {} (failures.jsonl)",
            out.display(),
            summary.rows.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", "),
            summary.bytes,
            summary.seconds,
            summary.units_run,
            summary.units_skipped,
            summary.failures
        ));
    } else {
        say(format!("shard {}/{} done in {:.1} s: units run {}, kept {}; failures {}; run `synth merge --out {}` when every shard is done", shard.0, shard.1, summary.seconds, summary.units_run, summary.units_skipped, summary.failures, out.display()));
    }
    let mut invalid = false;
    if args.check && summary.merged {
        let v = crate::farm::validate::validate(&out)?;
        for e in &v.errors {
            eprintln!("invalid: {e}");
        }
        invalid = !v.errors.is_empty();
        say(format!("check: {} ({:?})", if invalid { "INVALID" } else { "valid" }, v.checked));
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    }
    Ok(if invalid {
        ExitCode::from(1)
    } else if summary.failures > 0 {
        ExitCode::from(3)
    } else {
        ExitCode::SUCCESS
    })
}

/// `output/latest` → the run folder `out` (a relative symbolic link; replaced when it exists).
fn point_latest_at(out: &Path) -> Result<()> {
    let latest = Path::new("output/latest");
    std::fs::create_dir_all("output").context("output: cannot create the folder")?;
    if latest.is_symlink() {
        std::fs::remove_file(latest).with_context(|| format!("{}: cannot replace the link", latest.display()))?;
    } else if latest.exists() {
        anyhow::bail!("{}: exists and is not a link; move it away", latest.display());
    }
    let target = out.file_name().map(PathBuf::from).unwrap_or_else(|| out.to_path_buf());
    #[cfg(unix)]
    std::os::unix::fs::symlink(&target, latest).with_context(|| format!("{}: cannot create the link", latest.display()))?;
    Ok(())
}

fn merge_cmd(out: &Path, stage: StageArg) -> Result<ExitCode> {
    let run = out.join(".dexfarm/run.json");
    let text = std::fs::read_to_string(&run).with_context(|| format!("{}: no run state (was a farm run made into {}?)", run.display(), out.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not a run file", run.display()))?;
    let settings: crate::farm::FarmSettings = serde_json::from_value(v["settings"].clone()).with_context(|| format!("{}: settings of another dexfarm version", run.display()))?;
    let hands = load_hands(&settings.hands)?;
    // the files as they are now and this build: units made under anything else are refused
    let settings = crate::farm::FarmSettings { versions: crate::farm::Versions::current(), ..settings }.with_inputs(&hands);
    if v["run_key"].as_str() != Some(settings.run_key().as_str()) {
        anyhow::bail!("cannot merge {}: its units were made under other inputs ({}); run the farm again with the same files and build, or with --overwrite", out.display(), crate::farm::inputs::explain_change(&v["settings"], &serde_json::to_value(&settings)?, 6));
    }
    let plan = crate::farm::plan(&settings);
    let job = crate::farm::FarmJob { settings, hands, out: out.to_path_buf(), stages: stage.stages(), shard: (0, 1), overwrite: false, cache: None, progress: &crate::farm::Silent };
    let m = crate::farm::merge(&job, &plan, stage.stages())?;
    println!("merged {}: {}; {} failures", out.display(), m.rows.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", "), m.counts.get("failures").copied().unwrap_or(0));
    Ok(ExitCode::SUCCESS)
}

fn validate_cmd(dir: &Path, json: bool) -> Result<ExitCode> {
    let v = crate::farm::validate::validate(dir)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for e in &v.errors {
            println!("invalid: {e}");
        }
        println!("{}: {} ({})", dir.display(), if v.errors.is_empty() { "valid" } else { "INVALID" }, v.checked.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", "));
    }
    Ok(if v.errors.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
