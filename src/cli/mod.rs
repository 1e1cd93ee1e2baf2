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
    /// Object jobs: prepare objects (then grasps and labels, once implemented).
    Objects,
    /// Scene jobs (not implemented yet).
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
    /// Scene specification (TOML) [default: scene_specs/default.toml] (scenes: not implemented yet).
    #[arg(long, value_name = "FILE")]
    pub spec: Option<PathBuf>,
    /// Number of cluttered scenes (not implemented yet).
    #[arg(long, value_name = "N")]
    pub scenes: Option<u64>,
    /// Objects per scene (not implemented yet).
    #[arg(long, value_name = "M")]
    pub objects: Option<u32>,
    /// Hands, comma-separated: built-in names or sidecar paths.
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_value = "dlr_hit2")]
    pub hands: Vec<String>,
    /// Grasps synthesized per object and hand; writes OUT/grasps.parquet (energy, penetration,
    /// epsilon, Q1 by simulation, contact fingers) [default: none].
    #[arg(long, value_name = "K")]
    pub grasps_per_object: Option<u32>,
    /// Type-aware synthesis: requested mix of grasp types, e.g. `pinch=0.3,tripod=0.2,power=0.5`
    /// (types: pinch, tripod, precision, power, lateral) [default: none, plain synthesis].
    #[arg(long, value_name = "MIX", value_delimiter = ',')]
    pub grasp_types: Vec<String>,
    /// Annealing iterations per grasp (DexGraspNet: 6000).
    #[arg(long, value_name = "N", default_value_t = 6000)]
    pub iterations: usize,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "output")]
    pub out: PathBuf,
    /// Continue an interrupted run (not implemented yet: object preparation is cached anyway).
    #[arg(long)]
    pub resume: bool,
    /// Which stage to run.
    #[arg(long, value_enum, default_value = "all")]
    pub stage: StageArg,
    /// This shard's index, 0-based (not implemented yet).
    #[arg(long, value_name = "I")]
    pub shard_index: Option<u32>,
    /// Number of shards (not implemented yet).
    #[arg(long, value_name = "N")]
    pub shard_count: Option<u32>,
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
        if let Some(t) = self.threads {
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
                indicatif::ProgressStyle::with_template("{prefix:>10} [{bar:40}] {pos}/{len} {per_sec} eta {eta}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_prefix(label.to_string());
            b
        });
        Self { bar, total, done: AtomicUsize::new(0), start: Instant::now(), label: label.into(), quiet }
    }

    fn tick(&self) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(b) = &self.bar {
            b.inc(1);
        } else if !self.quiet {
            let step = (self.total / 10).max(1);
            if n % step == 0 || n == self.total {
                let s = self.start.elapsed().as_secs_f64();
                eprintln!("{}: {n}/{} ({:.1}/s, {:.1} s)", self.label, self.total, n as f64 / s.max(1e-9), s);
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

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Some(Command::Hands { what: HandsCmd::List }) => hands_list(),
        Some(Command::Hands { what: HandsCmd::Show { hand, json } }) => hands_show(&hand, json),
        Some(Command::Objects { what: ObjectsCmd::List { db, json } }) => objects_list(&db, json),
        Some(Command::Objects { what: ObjectsCmd::Show { name, db, export } }) => objects_show(&name, &db, export.as_deref()),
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

/// Synthesize `k` grasps per (object, hand) and write OUT/grasps.parquet (object order, then
/// hand order, then grasp index).
fn grasp_stage(set: &ObjectSet, hands: &[HandModel], k: u32, args: &RunArgs) -> Result<(usize, Vec<crate::assets::object_db::ItemFailure>)> {
    use rayon::prelude::*;
    let mut type_mix = Vec::new();
    for item in &args.grasp_types {
        let (name, w) = item.split_once('=').with_context(|| format!("--grasp-types: '{item}' is not TYPE=WEIGHT"))?;
        let t = [crate::labels::GraspType::Pinch, crate::labels::GraspType::Tripod, crate::labels::GraspType::Precision, crate::labels::GraspType::Power, crate::labels::GraspType::Lateral]
            .into_iter()
            .find(|t| t.name() == name)
            .with_context(|| format!("--grasp-types: unknown type '{name}' (pinch, tripod, precision, power, lateral)"))?;
        let w: f64 = w.parse().ok().filter(|w: &f64| *w >= 0.0 && w.is_finite()).with_context(|| format!("--grasp-types: weight of '{name}' must be a number ≥ 0, got '{w}'"))?;
        type_mix.push((t, w));
    }
    let settings = crate::grasp::synth::SynthSettings { seed: args.db.seed, iterations: args.iterations, type_mix, ..Default::default() };
    let pairs: Vec<(usize, usize)> = (0..set.objects.len()).flat_map(|o| (0..hands.len()).map(move |h| (o, h))).collect();
    let progress = Progress::new("grasps", pairs.len(), args.quiet);
    // a pair that panics (a bug, or geometry the optimiser cannot handle) is recorded as a
    // failure; the others go on
    let results: Vec<Result<Vec<crate::grasp::synth::Grasp>, String>> = pairs
        .par_iter()
        .map(|&(o, h)| {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| crate::grasp::synth::synthesize(&set.objects[o], &hands[h], &settings, k)));
            progress.tick();
            r.map_err(|e| e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_else(|| "panic".into()))
        })
        .collect();
    progress.finish();
    let mut failures = Vec::new();
    let mut rows = Vec::new();
    for (&(o, h), r) in pairs.iter().zip(&results) {
        let obj = &set.objects[o];
        match r {
            Ok(gs) => {
                for g in gs {
                    rows.push((crate::io::grasp_table::RowKey { object: &obj.entry.name, category: &obj.entry.category, hand: &hands[h].name }, g));
                }
            }
            Err(msg) => failures.push(crate::assets::object_db::ItemFailure { item: format!("{}/{}", obj.entry.name, hands[h].name), stage: "grasps".into(), reason: format!("grasp synthesis failed: {msg}") }),
        }
    }
    let path = args.out.join("grasps.parquet");
    crate::io::grasp_table::write(&path, &rows).with_context(|| format!("writing {}", path.display()))?;
    Ok((rows.len(), failures))
}

fn farm(args: &RunArgs) -> Result<ExitCode> {
    let t0 = Instant::now();
    let say = |s: String| {
        if !args.quiet {
            eprintln!("{s}");
        }
    };
    let mut not_yet = Vec::new();
    if args.spec.is_some() || args.scenes.is_some() || args.objects.is_some() || args.stage == StageArg::Scenes {
        not_yet.push("cluttered scenes (--spec, --scenes, --objects, --stage scenes): issue #5");
    }
    if args.shard_index.is_some() || args.shard_count.is_some() || args.resume {
        not_yet.push("sharding and resume (--shard-index, --shard-count, --resume): issue #6");
    }
    // hands: load and validate every requested hand first (a typo fails fast)
    let mut hands = Vec::new();
    for h in &args.hands {
        hands.push(builtin::resolve(h).with_context(|| format!("--hands: {h}"))?);
    }
    for h in &hands {
        say(format!("hand {}: {} DOF, {} fingers, {} surface points, {} contact candidates", h.name, h.dof(), h.fingers.len(), h.surface_points.len(), h.contact_candidates.len()));
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating output folder {}", args.out.display()))?;
    let mut n_objects = 0;
    let mut failures = Vec::new();
    let mut cache_hits = 0;
    if args.stage != StageArg::Scenes {
        let set = load_set(&args.db, &args.out, args.quiet)?;
        n_objects = set.objects.len();
        cache_hits = set.cache_hits;
        // write the prepared objects: meshes (object frame, metres) and a summary
        let meshes = args.out.join("meshes");
        std::fs::create_dir_all(&meshes).with_context(|| format!("creating {}", meshes.display()))?;
        for o in &set.objects {
            let p = meshes.join(format!("{}.obj", o.entry.name));
            o.mesh.write_obj(&p).with_context(|| format!("writing {}", p.display()))?;
        }
        let summary = serde_json::json!({
            "objects": set.objects.iter().map(|o| object_row(o)).collect::<Vec<_>>(),
            "failures": set.failures,
        });
        let p = args.out.join("objects_summary.json");
        std::fs::write(&p, serde_json::to_vec_pretty(&summary)?).with_context(|| format!("writing {}", p.display()))?;
        say(format!("prepared {} objects ({} from cache), {} failures; wrote {} and {}/", n_objects, set.cache_hits, set.failures.len(), p.display(), meshes.display()));
        for f in &set.failures {
            say(format!("  failed [{}] {}: {}", f.stage, f.item, f.reason));
        }
        failures = set.failures.clone();
        if let Some(k) = args.grasps_per_object {
            let t = Instant::now();
            let (n, grasp_failures) = grasp_stage(&set, &hands, k, args)?;
            say(format!("synthesized {n} grasps ({k} per object and hand, {} iterations) in {:.1} s; wrote {}", args.iterations, t.elapsed().as_secs_f64(), args.out.join("grasps.parquet").display()));
            for f in &grasp_failures {
                say(format!("  failed [{}] {}: {}", f.stage, f.item, f.reason));
            }
            failures.extend(grasp_failures);
        }
    }
    say("not done yet: cluttered scenes (issue #5), the Parquet/MCAP dataset with sharding and resume (issue #6).".into());
    for n in &not_yet {
        say(format!("  ignored flags — {n}"));
    }
    if args.json {
        println!(
            "{}",
            serde_json::json!({"objects": n_objects, "cache_hits": cache_hits, "failures": failures.len(), "hands": args.hands, "seconds": t0.elapsed().as_secs_f64(), "stages_not_implemented": ["scenes", "dataset"]})
        );
    }
    Ok(if failures.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(3) })
}
