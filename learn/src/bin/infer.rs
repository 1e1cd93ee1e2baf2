//! `infer cvae --model RUN --object MESH_OR_ID -n 16 --out PREFIX [--hand HAND]`: contact maps for
//! an object, and with `--hand` a grasp detected from each.
//! `infer plan --cvae RUN --gpd RUN --data DIR [--scene ID] --target INSTANCE_OR_OBJECT`: the
//! pipeline's grasp for one target. `infer eval --cvae RUN --gpd RUN --data DIR`: success rates
//! in simulation. `infer metrics --model RUN --data DIR`: the validation metrics of a run against
//! the prior.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use dexfarm_learn::data::{MapData, Split};
use dexfarm_learn::infer::metrics::{evaluate, table};
use dexfarm_learn::infer::{detect_grasps, generate, resolve_object, resolve_prepared, write, write_grasps};
use dexfarm_learn::train::cvae::load_run;

#[derive(Parser)]
#[command(name = "infer", about = "Run trained models.")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// N contact semantic maps for one object (Parquet + MCAP).
    Cvae {
        /// Run folder written by `train cvae`.
        #[arg(long)]
        model: PathBuf,
        /// A mesh file (OBJ/STL/PLY), an object id of --data, or a built-in object id.
        #[arg(long)]
        object: String,
        /// Dataset to look the object id up in.
        #[arg(long)]
        data: Option<PathBuf>,
        /// Maps to generate.
        #[arg(short = 'n', long, default_value_t = 16)]
        n: usize,
        /// Output prefix: writes PREFIX.parquet and PREFIX.mcap.
        #[arg(long, default_value = "maps")]
        out: PathBuf,
        /// Seed of the latent draws.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Also detect a grasp of this hand (built-in name or sidecar file) from every map and
        /// write PREFIX_grasps.parquet; needs --object to be a mesh file or a built-in id.
        #[arg(long)]
        hand: Option<String>,
        /// With --hand: skip the Q1 simulation of the detected grasps.
        #[arg(long)]
        no_q1: bool,
    },
    /// Plan a grasp: N maps from the CVAE → N grasps by detection → evaluator scores → the best
    /// (writes PREFIX.parquet with every candidate and the chosen one).
    Plan {
        /// CVAE run folder.
        #[arg(long)]
        cvae: PathBuf,
        /// Evaluator run folder (without it: a detected grasp at random).
        #[arg(long)]
        gpd: Option<PathBuf>,
        /// Dataset with the scene (and the object clouds).
        #[arg(long)]
        data: PathBuf,
        /// Scene id; without it the object is planned alone (the evaluator then sees it from the
        /// dataset's scene cameras, `plan::lone_object_view`).
        #[arg(long)]
        scene: Option<u64>,
        /// Target: instance number in the scene (1-based), or with no --scene an object id.
        #[arg(long)]
        target: String,
        /// Hand (built-in name or sidecar file).
        #[arg(long, default_value = "dlr_hit2")]
        hand: String,
        /// Maps to generate.
        #[arg(short = 'n', long, default_value_t = 8)]
        n: usize,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output prefix.
        #[arg(long, default_value = "plan")]
        out: PathBuf,
        /// Start each detection from the K best-placed valid grasps of --hand in --data (the
        /// target object's own left out), keeping the fit of lowest synthesis energy, with the
        /// detection's facing (cos −0.3) and 15 joints-first iterations. 0: off.
        #[arg(long, default_value_t = 0)]
        prior_starts: usize,
    },
    /// Success rates in simulation (the paper's Table II) on held-out objects and scenes.
    Eval {
        /// CVAE run folder.
        #[arg(long)]
        cvae: PathBuf,
        /// Evaluator run folder.
        #[arg(long)]
        gpd: PathBuf,
        /// A CVAE run trained with `--target contact`: adds the contact-map baseline row.
        #[arg(long)]
        cvae_contact: Option<PathBuf>,
        /// Dataset (with scenes).
        #[arg(long)]
        data: PathBuf,
        /// Test objects per single-object cell, at most.
        #[arg(long, default_value_t = 8)]
        objects: usize,
        /// Test scenes, at most (their instances of test objects are the clutter targets).
        #[arg(long, default_value_t = 4)]
        scenes: usize,
        /// The test split the models were trained with.
        #[command(flatten)]
        test: dexfarm_learn::data::TestSplitArgs,
        /// Maps per target.
        #[arg(short = 'n', long, default_value_t = 8)]
        n: usize,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Writes PREFIX.md (the table), PREFIX.png (it as a bar chart with the intervals) and
        /// PREFIX.json (every trial).
        #[arg(long, default_value = "eval")]
        out: PathBuf,
        /// What the evaluator sees of an object alone: `camera` (a partial view from the
        /// dataset's scene cameras, as in training) or `full` (its whole canonical cloud).
        #[arg(long, value_enum, default_value_t = dexfarm_learn::infer::plan::SingleView::Camera)]
        single_view: dexfarm_learn::infer::plan::SingleView,
        /// Start each detection of the known hand from the K best-placed valid grasps of the
        /// CVAE's training objects in --data, keeping the fit of lowest synthesis energy, with
        /// the detection's facing (cos −0.3) and 15 joints-first iterations (the unknown hand's
        /// detection is unchanged). 0: off.
        #[arg(long, default_value_t = 0)]
        prior_starts: usize,
        /// Keep every finished target in this folder (`DIR/KEY/`, the key of the models, the
        /// settings and the dataset): a killed run resumes where it stopped, a rerun with the
        /// same models and settings reads its targets back.
        #[arg(long)]
        cache: Option<PathBuf>,
    },
    /// The whole success table by one resumable command: every model trained for each seed of
    /// the spec, every cell evaluated, OUT/table.{md,json,png} written (issue #45; see
    /// `dexfarm_learn::infer::suite`). Run it again to resume a killed run.
    Table {
        /// Table spec (TOML, `learn/table.toml`; every key optional).
        #[arg(long)]
        spec: Option<PathBuf>,
        /// Dataset (with scenes).
        #[arg(long)]
        data: PathBuf,
        /// Output folder (run folders, the eval cache, the table).
        #[arg(long)]
        out: PathBuf,
    },
    /// Validation metrics of a run against the class-prior baseline.
    Metrics {
        /// Run folder.
        #[arg(long)]
        model: PathBuf,
        /// Dataset the run was trained on.
        #[arg(long)]
        data: PathBuf,
        /// Samples per object.
        #[arg(short = 'n', long, default_value_t = 16)]
        n: usize,
        /// Sample finger anchors as drawn, without moving them onto the cloud (models with
        /// direct anchors; see `Cvae::snap_anchors`).
        #[arg(long)]
        no_snap: bool,
    },
}

fn main() -> ExitCode {
    let device = dexfarm_learn::train::compute_device();
    let r = (|| -> anyhow::Result<()> {
        match Cli::parse().cmd {
            Cmd::Cvae {
                model,
                object,
                data,
                n,
                out,
                seed,
                hand,
                no_q1,
            } => {
                let (cfg, m) = load_run(&model, &device)?;
                // refuse a bad hand or object before generating anything
                let detect = match &hand {
                    Some(h) => Some((
                        dexfarm::hand::HandModel::resolve(h).map_err(|e| anyhow::anyhow!("--hand: {e}"))?,
                        resolve_prepared(&object)?,
                    )),
                    None => None,
                };
                let obj = resolve_object(&object, data.as_deref())?;
                let g = generate(&m, &cfg, &obj, n, seed);
                let (pq, mc) = write(&g, &out)?;
                println!(
                    "{} maps of {} on {} points: {} and {}",
                    n,
                    g.object_id,
                    g.points.len(),
                    pq.display(),
                    mc.display()
                );
                if let Some((hand, prepared)) = detect {
                    let mut settings = dexfarm::detect::DetectSettings::default();
                    if no_q1 {
                        settings.label.q1 = None;
                    }
                    let d = detect_grasps(
                        &g,
                        &prepared,
                        &hand,
                        settings,
                        cfg.data.target == dexfarm_learn::data::MapTarget::Contact,
                        None,
                    );
                    let mut path = out.clone().into_os_string();
                    path.push("_grasps.parquet");
                    let p = write_grasps(&g.object_id, &d, None, std::path::Path::new(&path))?;
                    println!(
                        "{} grasps of {} detected from {} maps: {}",
                        d.grasps.len(),
                        d.hand,
                        n,
                        p.display()
                    );
                }
            }
            Cmd::Plan {
                cvae,
                gpd,
                data,
                scene,
                target,
                hand,
                n,
                seed,
                out,
                prior_starts,
            } => {
                use dexfarm_learn::infer::plan::{Models, Select, Target, dataset_object, plan};
                let (ccfg, cm) = load_run(&cvae, &device)?;
                let g = gpd
                    .as_ref()
                    .map(|p| dexfarm_learn::train::evaluator::load_gpd_run(p, &device))
                    .transpose()?;
                let hand =
                    dexfarm::hand::HandModel::resolve(&hand).map_err(|e| anyhow::anyhow!("--hand: {e}"))?;
                let ds = dexfarm::dataset::Dataset::open(&data)?;
                let objects = ds.objects()?;
                let cloud_of = |id: &str| -> anyhow::Result<dexfarm_learn::infer::ObjectCloud> {
                    let o = objects
                        .iter()
                        .find(|o| o.object_id == id)
                        .ok_or_else(|| anyhow::anyhow!("object `{id}` is not in {}", data.display()))?;
                    Ok(dexfarm_learn::infer::ObjectCloud {
                        object_id: o.object_id.clone(),
                        points: o.points.clone(),
                    })
                };
                let (object_id, pose, scene_cloud) = match scene {
                    Some(sid) => {
                        let sc = ds
                            .scenes()
                            .filter_map(|s| s.ok())
                            .find(|s| s.scene_id == sid)
                            .ok_or_else(|| {
                                anyhow::anyhow!("--scene: no scene {sid} in {}", data.display())
                            })?;
                        let k: usize = target.parse().map_err(|_| {
                            anyhow::anyhow!(
                                "--target: with --scene, an instance number (1-based), not `{target}`"
                            )
                        })?;
                        anyhow::ensure!(
                            k >= 1 && k <= sc.instance_object_id.len(),
                            "--target: scene {sid} has instances 1..={}",
                            sc.instance_object_id.len()
                        );
                        let seen = dexfarm_learn::infer::plan::seen_pile(
                            &sc.cloud_points,
                            &sc.cloud_instance,
                            sc.instance_object_id.len(),
                        );
                        (
                            sc.instance_object_id[k - 1].clone(),
                            sc.instance_scene_from_object[k - 1],
                            Some((sc.cloud_points.clone(), seen, k - 1)),
                        )
                    }
                    None => (target.clone(), dexfarm::math::Pose::identity(), None),
                };
                let cloud = cloud_of(&object_id)?;
                let obj = dataset_object(&data, &object_id)?;
                // an object alone: the evaluator sees it as the dataset's scene cameras would
                let labels = ds.manifest.settings.spec.labels.clone();
                let (scene_cloud, observed) = match &scene_cloud {
                    Some((c, seen, k)) => (
                        c.clone(),
                        Some(dexfarm_learn::infer::plan::Observed {
                            geometry: seen,
                            instance: *k,
                            labels: &labels,
                        }),
                    ),
                    None => (
                        dexfarm_learn::infer::plan::lone_object_view(
                            &obj,
                            &ds.manifest.settings.spec.camera,
                            seed,
                        ),
                        None,
                    ),
                };
                let t = Target {
                    obj: &obj,
                    cloud: &cloud,
                    scene_from_object: pose,
                    scene_cloud: &scene_cloud,
                    observed,
                };
                let models = Models {
                    cvae: (&cm, &ccfg),
                    gpd: g.as_ref().map(|(c, m)| (m, &c.model)),
                };
                let crop = ds.manifest.settings.spec.labels.crop_for(&hand.name);
                let select = if g.is_some() {
                    Select::Evaluator
                } else {
                    Select::Random
                };
                let mut detect = dexfarm::detect::DetectSettings::default();
                if scene.is_some() {
                    detect.plane = Some(dexfarm::detect::Plane::table(&pose, 0.01));
                }
                let prior = if prior_starts > 0 {
                    let p = dexfarm::detect::WristPrior::from_known(
                        ds.valid_maps(&hand.name, &|id| id != object_id)?.known_grasps(),
                    );
                    eprintln!(
                        "wrist prior: {} valid {} grasps of {}",
                        p.entries.len(),
                        hand.name,
                        data.display()
                    );
                    Some(p)
                } else {
                    None
                };
                let p = plan(
                    &models,
                    &hand,
                    &t,
                    n,
                    seed,
                    &crop,
                    select,
                    &detect,
                    prior.as_ref().map(|p| (p, prior_starts)),
                )?;
                let d = dexfarm_learn::infer::DetectedGrasps {
                    hand: hand.name.clone(),
                    grasps: p
                        .candidates
                        .iter()
                        .map(|c| (c.sample, c.detection.clone()))
                        .collect(),
                };
                let scores = dexfarm_learn::infer::PlanScores {
                    scene_from_wrist: p.candidates.iter().map(|c| c.scene_from_wrist).collect(),
                    probs: p.candidates.iter().map(|c| c.probs).collect(),
                    chosen: p.chosen,
                };
                let mut path = out.into_os_string();
                path.push(".parquet");
                let f = write_grasps(&object_id, &d, Some(&scores), std::path::Path::new(&path))?;
                match p.chosen {
                    Some(i) => println!(
                        "{} candidates from {n} maps; chosen: map {} (p_positive {}), {}",
                        p.candidates.len(),
                        p.candidates[i].sample,
                        p.candidates[i]
                            .probs
                            .map_or("–".into(), |x| format!("{:.3}", x[2])),
                        f.display()
                    ),
                    None => println!("no map gave a grasp of {}; {}", hand.name, f.display()),
                }
            }
            Cmd::Eval {
                cvae,
                gpd,
                cvae_contact,
                data,
                objects,
                scenes,
                test,
                n,
                seed,
                out,
                single_view,
                prior_starts,
                cache,
            } => {
                let test_split = test.split()?;
                let (ccfg, cm) = load_run(&cvae, &device)?;
                anyhow::ensure!(
                    ccfg.data.target == dexfarm_learn::data::MapTarget::Semantic,
                    "--cvae: {} learns contact maps; give it as --cvae-contact",
                    cvae.display()
                );
                let (gcfg, gm) = dexfarm_learn::train::evaluator::load_gpd_run(&gpd, &device)?;
                let contact = cvae_contact.as_ref().map(|p| load_run(p, &device)).transpose()?;
                if let (Some((c, _)), Some(p)) = (&contact, &cvae_contact) {
                    anyhow::ensure!(
                        c.data.target == dexfarm_learn::data::MapTarget::Contact,
                        "--cvae-contact: {} was not trained with --target contact",
                        p.display()
                    );
                }
                let cfg = dexfarm_learn::infer::plan::EvalConfig {
                    maps: n,
                    objects,
                    scenes,
                    seed,
                    single_view,
                    prior_starts,
                    test_split,
                    ..Default::default()
                };
                let t = dexfarm_learn::infer::plan::evaluate_cached(
                    &data,
                    (&cm, &ccfg),
                    (&gm, &gcfg),
                    contact.as_ref().map(|(c, m)| (m, c)),
                    &cfg,
                    cache.as_deref(),
                    &|l| eprintln!("{l}"),
                )?;
                let md = format!(
                    "{}\nHow the trials ended (the judge's failure causes, `dexfarm_learn::infer::judge`):\n\n{}",
                    t.markdown(&cfg),
                    t.causes_markdown(&cfg)
                );
                let mut p = out.clone().into_os_string();
                p.push(".md");
                std::fs::write(&p, &md)?;
                let mut png = out.clone().into_os_string();
                png.push(".png");
                std::fs::write(&png, t.chart(&cfg).png((1000, 420))?)?;
                let mut j = out.into_os_string();
                j.push(".json");
                std::fs::write(&j, serde_json::to_vec_pretty(&t)?)?;
                println!("{md}");
            }
            Cmd::Table { spec, data, out } => {
                let spec = match &spec {
                    Some(p) => dexfarm_learn::infer::suite::TableSpec::read(p)?,
                    None => dexfarm_learn::infer::suite::TableSpec::default(),
                };
                let t0 = std::time::Instant::now();
                dexfarm_learn::infer::suite::run_table(&spec, &data, &out, &|l| eprintln!("{l}"))?;
                let md = std::fs::read_to_string(out.join("table.md"))?;
                println!("{md}");
                println!(
                    "table: {} in {:.0} s",
                    dexfarm_learn::infer::suite::outputs(&out)
                        .iter()
                        .map(|p| p.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                    t0.elapsed().as_secs_f64()
                );
            }
            Cmd::Metrics {
                model,
                data,
                n,
                no_snap,
            } => {
                let (mut cfg, m) = load_run(&model, &device)?;
                cfg.snap_anchors &= !no_snap;
                let d = MapData::open(&data, &cfg.data, cfg.seed)?;
                let met = evaluate(&m, &d, &cfg, Split::Val, n)?;
                println!("{}", table(&met));
            }
        }
        Ok(())
    })();
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
