//! The pipeline of ContactDexNet's Eq. 1 and its evaluation in simulation.
//!
//! **Plan** (one target object, alone or in a scene): N contact semantic maps from the CVAE →
//! N grasps by detection (`dexfarm::grasp::detect`, any hand with a sidecar) → a score for each
//! from the evaluator (PointNetGPD++ on the hand cloud and the scene points in the crop) → the
//! chosen grasp: the highest positive-class probability among the grasps predicted positive
//! (among those not predicted to collide when none is, among all when every one is), or,
//! without the evaluator, one detected grasp drawn at random from the seed. In a pile the
//! evaluator chooses only among the grasps whose execution (approach, grasp, squeeze) keeps
//! clear of the other instances' points in the scene cloud and of the table ([`Observed`]; all
//! of them when none does).
//!
//! **Judge** ([`crate::infer::judge`]): the farm's own labels with the dataset's thresholds. Alone, the
//! chosen grasp succeeds when it is valid (Q1 v2 ≥ 0.5, penetration and self-overlap within
//! their thresholds, a clear approach); in a scene, when its class is 2 (Q2 along the execution,
//! the trials along gravity, no neighbour on top) and the grasp-and-lift check in the settled
//! pile succeeds. A failure names its cause (collision, penetration, self-overlap, approach, no
//! contact, slip; "no detection" when no map gave a grasp). In a scene the detection keeps the
//! hand 1 cm above the table top. The detection labels its grasps with the dataset's approach
//! and contact settings.
//!
//! **Eval**: the test objects ([`crate::data::TestSplit`], which no model trained or was
//! validated on) alone with the known hand (`dlr_hit2`) and the unknown hand (`leap`), and the
//! instances of test objects in the test scenes with the known hand; every model must have been
//! trained with the evaluation's test split (it refuses otherwise). Per cell the successes,
//! trials and a 95 % Wilson interval, for the rows of [`crate::infer::table`]. With a second CVAE
//! trained on finger-agnostic contact maps (`train cvae --target contact`, Ω_d > 0.5), the
//! baseline row plans GenDexGrasp-style: its maps, fitted by any fingers, the best-fitting grasp
//! chosen (no evaluator). All random draws flow from the seed, so a run is reproducible.
//!
//! (Over 600 lines: the pipeline for one target and its evaluation over the test split share the
//! models, their settings and the judge.)

use std::path::Path;

use anyhow::{Context, Result};
use burn::prelude::*;
use burn::tensor::activation::softmax;
use dexfarm::assets::{self, Layout, ObjectDbSettings, ObjectEntry, ObjectSource, PreparedObject};
use dexfarm::dataset::Dataset;
use dexfarm::detect::{DetectSettings, Detection, WristPrior};
use dexfarm::hand::HandModel;
use dexfarm::math::Pose;
use dexfarm::rng::RngExt;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::data::evaluator::{GpdSample, gpd_input, make_batch, scene_split};
use crate::data::{Split, TestSplit, learn_rng, split_of};
use crate::infer::cache::{EvalCache, key_of};
use crate::infer::{ObjectCloud, detect_grasps, generate};
use crate::model::cvae::Cvae;
use crate::model::evaluator::{GPD_CLASSES, Gpd, GpdConfig};
use crate::train::cvae::TrainConfig;
use crate::train::weights_key;

/// How the plan picks its grasp.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Select {
    /// The evaluator's best (ours).
    Evaluator,
    /// A detected grasp at random (ours without the evaluator).
    Random,
    /// The grasp whose contacts match its map best (highest map IoU; the contact-map baseline,
    /// which has no evaluator).
    BestFit,
}

/// One candidate grasp of a plan.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Index of its generated map.
    pub sample: u32,
    /// The detected grasp (object frame) and how well it matches its map.
    pub detection: Detection,
    /// The wrist pose in the scene frame.
    pub scene_from_wrist: Pose,
    /// Evaluator probabilities (collision, negative, positive), when scored.
    pub probs: Option<[f32; GPD_CLASSES]>,
    /// Whether its execution (approach, grasp, squeeze) collides with the pile as the scene
    /// cloud shows it ([`Target::observed`]; none when alone).
    pub observed_collides: Option<bool>,
}

/// A plan: the candidates and the chosen one.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Candidates in map order.
    pub candidates: Vec<Candidate>,
    /// Index of the chosen candidate (None when no map gave a grasp).
    pub chosen: Option<usize>,
}

/// The object to grasp: prepared (mesh, SDF source, convex parts), its cloud for the CVAE, its
/// pose and the scene cloud the evaluator crops (the object's own cloud when alone).
pub struct Target<'a> {
    /// The prepared object.
    pub obj: &'a PreparedObject,
    /// The CVAE's input cloud (object frame).
    pub cloud: &'a ObjectCloud,
    /// Pose of the object in the scene frame (identity when alone).
    pub scene_from_object: Pose,
    /// Scene points the evaluator sees (scene frame).
    pub scene_cloud: &'a [[f32; 3]],
    /// In a pile: what the scene cloud shows of it (see [`Observed`]); none alone.
    pub observed: Option<Observed<'a>>,
}

/// A pile as the robot's own view shows it: the scene cloud's points of every instance (no
/// meshes, no hidden sides) and which instance is the target. A candidate whose execution comes
/// closer to another instance's seen points (or the table) than the labels allow collides
/// ([`dexfarm::scene::LabelSpec::collides`], Q2 along the execution against the points only).
#[derive(Clone, Copy)]
pub struct Observed<'a> {
    /// The seen points of each instance, scene frame ([`dexfarm::scene::SceneGeometry::from_points`]).
    pub geometry: &'a dexfarm::scene::SceneGeometry,
    /// The target's instance, 0-based.
    pub instance: usize,
    /// The dataset's label settings (thresholds, approach configurations).
    pub labels: &'a dexfarm::scene::LabelSpec,
}

/// What the cameras saw of each of a scene's `instances` instances: the scene cloud's points
/// by segmentation id (`k + 1` = instance `k`; the table's points, id 0, are left out: the table
/// is the plane z = 0), as geometry for [`Observed`].
pub fn seen_pile(
    points: &[[f32; 3]],
    segmentation: &[u16],
    instances: usize,
) -> dexfarm::scene::SceneGeometry {
    let mut seen = vec![Vec::new(); instances];
    for (p, &i) in points.iter().zip(segmentation) {
        if let Some(v) = (i as usize).checked_sub(1).and_then(|k| seen.get_mut(k)) {
            v.push(dexfarm::math::P3::new(p[0] as f64, p[1] as f64, p[2] as f64));
        }
    }
    dexfarm::scene::SceneGeometry::from_points(&seen)
}

impl Observed<'_> {
    /// Whether `grasp` (object frame) of the target at `scene_from_object` collides with what
    /// is seen of the rest of the pile along its execution.
    pub fn collides(
        &self,
        hand: &HandModel,
        grasp: &dexfarm::grasp::Grasp,
        scene_from_object: &Pose,
    ) -> bool {
        let checker = dexfarm::scene::HandChecker::new(hand);
        let (pre, at) = (
            scene_from_object * grasp.approach.pregrasp_object_from_wrist,
            scene_from_object * grasp.object_from_wrist,
        );
        let l = self.labels;
        let e = checker.check_execution(
            self.geometry,
            &pre,
            &grasp.approach.pregrasp_q,
            &at,
            &grasp.q,
            &grasp.squeeze_q,
            self.instance,
            l.clearance_cap_m,
            l.approach_configs,
        );
        l.collides(e.deepest_penetration_m(), e.pregrasp.clearance_m)
    }
}

/// The trained models a plan uses.
pub struct Models<'a> {
    /// CVAE and its run config.
    pub cvae: (&'a Cvae, &'a TrainConfig),
    /// Evaluator and its sizes (needed for [`Select::Evaluator`]).
    pub gpd: Option<(&'a Gpd, &'a GpdConfig)>,
}

/// Plan a grasp of `hand` on `target` from `n` generated maps; with `prior` (known grasps of
/// `hand` and a start count) the detection starts from known grasps placed on each map
/// ([`detect_grasps`]).
#[allow(clippy::too_many_arguments)]
pub fn plan(
    models: &Models,
    hand: &HandModel,
    target: &Target,
    n: usize,
    seed: u64,
    crop: &dexfarm::scene::CropSpec,
    select: Select,
    detect: &DetectSettings,
    prior: Option<(&WristPrior, usize)>,
) -> Result<Plan> {
    let (cvae, ccfg) = models.cvae;
    let g = generate(cvae, ccfg, target.cloud, n, seed);
    let mut settings = detect.clone();
    settings.label.q1 = None; // Q1 is the judge's, for the chosen grasp only
    let det = detect_grasps(
        &g,
        target.obj,
        hand,
        settings,
        ccfg.data.target == crate::data::MapTarget::Contact,
        prior,
    );
    let mut candidates: Vec<Candidate> = det
        .grasps
        .into_iter()
        .map(|(sample, detection)| {
            let observed_collides = target
                .observed
                .map(|o| o.collides(hand, &detection.grasp, &target.scene_from_object));
            Candidate {
                sample,
                scene_from_wrist: target.scene_from_object * detection.grasp.object_from_wrist,
                detection,
                probs: None,
                observed_collides,
            }
        })
        .collect();
    if candidates.is_empty() {
        return Ok(Plan {
            candidates,
            chosen: None,
        });
    }
    if let Some((gpd, gcfg)) = models.gpd {
        let samples: Vec<GpdSample> = candidates
            .iter()
            .map(|c| {
                let mut rng = learn_rng(seed, 0x504c_414e, u64::from(c.sample));
                let (hand_xyz, scene_xyz, crop_points) = gpd_input(
                    hand,
                    &c.detection.grasp.q,
                    &c.scene_from_wrist,
                    target.scene_cloud,
                    crop,
                    gcfg,
                    &mut rng,
                );
                GpdSample {
                    scene_id: 0,
                    instance: 0,
                    object_id: target.obj.entry.name.clone(),
                    grasp_id: 0,
                    class: 0,
                    hand_xyz,
                    scene_xyz,
                    crop_points,
                }
            })
            .collect();
        let refs: Vec<&GpdSample> = samples.iter().collect();
        let b = make_batch(gcfg, &refs, None);
        let p = softmax(gpd.valid().forward(&b.hand, &b.scene), 1).into_data();
        let v: &[f32] = p.as_slice::<f32>().expect("f32 probabilities");
        for (c, pr) in candidates.iter_mut().zip(v.chunks(GPD_CLASSES)) {
            c.probs = Some([pr[0], pr[1], pr[2]]);
        }
    }
    let chosen = choose(&candidates, select, seed)?;
    Ok(Plan { candidates, chosen })
}

/// The candidate a selection rule picks (see the module doc).
pub fn choose(candidates: &[Candidate], select: Select, seed: u64) -> Result<Option<usize>> {
    if candidates.is_empty() {
        return Ok(None);
    }
    Ok(match select {
        Select::Evaluator => {
            anyhow::ensure!(
                candidates.iter().all(|c| c.probs.is_some()),
                "plan: selecting by the evaluator needs an evaluator model"
            );
            let p2 = |c: &Candidate| c.probs.map_or(0.0, |p| p[2]);
            let argmax = |c: &Candidate| {
                c.probs.map_or(0, |p| {
                    if p[2] >= p[0] && p[2] >= p[1] {
                        2
                    } else if p[1] >= p[0] {
                        1
                    } else {
                        0
                    }
                })
            };
            // in a pile: the candidates whose execution is clear of what is seen (all when none is)
            let clear: Vec<usize> = (0..candidates.len())
                .filter(|&i| candidates[i].observed_collides != Some(true))
                .collect();
            let pool = if clear.is_empty() {
                (0..candidates.len()).collect()
            } else {
                clear
            };
            // then the evaluator: its positives, else those it does not call collisions, else all
            let best_class = pool.iter().map(|&i| argmax(&candidates[i])).max().unwrap_or(0);
            pool.into_iter()
                .filter(|&i| argmax(&candidates[i]) >= best_class)
                .max_by(|&a, &b| p2(&candidates[a]).total_cmp(&p2(&candidates[b])).then(b.cmp(&a)))
        }
        Select::Random => {
            let mut rng = learn_rng(seed, 0x5241_4e44, candidates.len() as u64);
            Some((rng.random::<f64>() * candidates.len() as f64) as usize % candidates.len())
        }
        Select::BestFit => (0..candidates.len()).max_by(|&a, &b| {
            candidates[a]
                .detection
                .map_iou
                .total_cmp(&candidates[b].detection.map_iou)
                .then(b.cmp(&a))
        }),
    })
}

pub use crate::infer::judge::{Failure, Judge, Outcome, SceneJudge};

pub use crate::infer::table::{Cell, EvalTable, Row, mcnemar, wilson};

/// Evaluation settings (every key optional in a spec file).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct EvalConfig {
    /// Maps (and detected grasps) per target (default: `8`).
    pub maps: usize,
    /// Held-out objects at most, for each single-object cell (default: `8`).
    pub objects: usize,
    /// Held-out scenes at most (default: `4`); every instance of a scene is a target.
    pub scenes: usize,
    /// Known hand (default: `dlr_hit2`).
    pub known_hand: String,
    /// Unknown hand (default: `leap`).
    pub unknown_hand: String,
    /// Master seed.
    pub seed: u64,
    /// Detection settings.
    pub detect: DetectSettings,
    /// What the evaluator sees of an object alone (default: [`SingleView::Camera`]).
    #[serde(default)]
    pub single_view: SingleView,
    /// Detection starts from known grasps (default: `0`, off): with `K > 0` the known hand's
    /// valid grasps of the dataset's objects that the CVAE trained on form a
    /// [`WristPrior`], and each map is detected from its `K` best-placed grasps, keeping the
    /// fit of lowest synthesis energy. In a scene the target's own grasps are left out (its
    /// object may be a training one). The unknown hand never gets a prior (its grasps are
    /// what the model is not supposed to know). Detection from the prior runs with
    /// [`DetectSettings::for_prior`]; the other detections keep `detect` as it is.
    #[serde(default)]
    pub prior_starts: usize,
    /// The test split the table is reported on; every model must have been trained with it.
    #[serde(default)]
    pub test_split: TestSplit,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            maps: 8,
            objects: 8,
            scenes: 4,
            known_hand: "dlr_hit2".into(),
            unknown_hand: "leap".into(),
            seed: 0,
            detect: DetectSettings::default(),
            single_view: SingleView::default(),
            prior_starts: 0,
            test_split: TestSplit::default(),
        }
    }
}

/// The points the evaluator crops around a grasp of an object alone (the single-object cells).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SingleView {
    /// A partial cloud from the dataset's scene cameras (the spec's views, distances, elevations
    /// and azimuths about the object frame's origin, z up, no table), as the evaluator saw
    /// scenes in training.
    #[default]
    Camera,
    /// The object's whole canonical cloud (every side at once), as before session 8.
    Full,
}

/// The partial cloud (object frame) of an object alone, seen by `camera.views` cameras drawn
/// from `camera` about the object frame's origin, downsampled to `camera.points`: what the
/// dataset's scene cameras would see of it without a table or neighbours. Deterministic in
/// `seed` and the object id.
pub fn lone_object_view(
    obj: &PreparedObject,
    camera: &dexfarm::scene::CameraSpec,
    seed: u64,
) -> Vec<[f32; 3]> {
    use dexfarm::scene::{Drawable, PartialCloud, back_project, downsample, render, sample_camera};
    let mut rng = dexfarm::rng::stream(
        seed ^ 0x5eed_1a7e,
        dexfarm::rng::Stage::Learn,
        dexfarm::rng::fnv1a64(obj.entry.name.as_bytes()),
    );
    let items = [Drawable {
        mesh: &obj.mesh,
        scene_from_mesh: Pose::identity(),
        id: 1,
        cull_back: obj.watertight,
    }];
    let mut cloud = PartialCloud::default();
    for v in 0..camera.views.max(1) {
        let cam = sample_camera(camera, &mut rng);
        let img = render(&cam, &items, camera.clip_m);
        back_project(&cam, &img, v as u8, camera.depth_noise_m, &mut rng, &mut cloud);
    }
    downsample(&cloud, camera.points as usize, &mut rng).points
}

/// A dataset object as a prepared object: the built-in object of that id, else the dataset's
/// own mesh (`meshes/ID.obj`, with `meshes/ID_convex.obj` as its collision shape).
pub fn dataset_object(data: &Path, object_id: &str) -> Result<PreparedObject> {
    let s = ObjectDbSettings::default();
    let (entries, _) = assets::discover(&s);
    let entry = match entries.into_iter().find(|e| e.name == object_id) {
        Some(e) => e,
        None => {
            let mesh = data.join("meshes").join(format!("{object_id}.obj"));
            anyhow::ensure!(
                mesh.exists(),
                "{}: object `{object_id}` is neither built-in nor has its mesh in the dataset",
                mesh.display()
            );
            let convex = data.join("meshes").join(format!("{object_id}_convex.obj"));
            ObjectEntry {
                name: object_id.into(),
                category: "dataset".into(),
                source: ObjectSource::File {
                    path: mesh,
                    collision: convex.exists().then_some(convex),
                    layout: Layout::MeshFile,
                },
                scale: 1.0,
            }
        }
    };
    assets::prepare(&entry, &s).map_err(|e| anyhow::anyhow!("{object_id}: {e}"))
}

/// Run the evaluation (see the module doc). `progress` gets a line per target and per trial.
pub fn evaluate(
    data: &Path,
    cvae: (&Cvae, &TrainConfig),
    gpd: (&Gpd, &crate::train::evaluator::GpdTrainConfig),
    contact: Option<(&Cvae, &TrainConfig)>,
    cfg: &EvalConfig,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<EvalTable> {
    evaluate_cached(data, cvae, gpd, contact, cfg, None, progress)
}

/// The key of an evaluation's cache ([`EvalCache`]): every model's weights and run config, the
/// evaluation's settings and the dataset's run key.
pub fn eval_key(
    ds: &Dataset,
    cvae: (&Cvae, &TrainConfig),
    gpd: (&Gpd, &crate::train::evaluator::GpdTrainConfig),
    contact: Option<(&Cvae, &TrainConfig)>,
    cfg: &EvalConfig,
) -> Result<u64> {
    let mut parts: Vec<Vec<u8>> = vec![
        weights_key(cvae.0)?.to_le_bytes().to_vec(),
        serde_json::to_vec(cvae.1)?,
        weights_key(gpd.0)?.to_le_bytes().to_vec(),
        serde_json::to_vec(gpd.1)?,
        serde_json::to_vec(cfg)?,
        ds.manifest.run_key.as_bytes().to_vec(),
    ];
    if let Some((m, c)) = contact {
        parts.push(weights_key(m)?.to_le_bytes().to_vec());
        parts.push(serde_json::to_vec(c)?);
    }
    Ok(key_of(&parts.iter().map(Vec::as_slice).collect::<Vec<_>>()))
}

/// [`evaluate`], keeping every finished target under `cache` (a folder; see [`EvalCache`]): a
/// target kept there by an evaluation of the same key is read back, not planned again, so a
/// killed run resumes where it stopped with the same table.
pub fn evaluate_cached(
    data: &Path,
    cvae: (&Cvae, &TrainConfig),
    gpd: (&Gpd, &crate::train::evaluator::GpdTrainConfig),
    contact: Option<(&Cvae, &TrainConfig)>,
    cfg: &EvalConfig,
    cache: Option<&Path>,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<EvalTable> {
    let ds = Dataset::open(data)?;
    let cache = match cache {
        Some(root) => {
            let c = EvalCache::new(root, eval_key(&ds, cvae, gpd, contact, cfg)?);
            progress(&format!(
                "eval cache {}: {} targets kept",
                c.dir().display(),
                c.len()
            ));
            Some(c)
        }
        None => None,
    };
    // a finished target read back, or planned, judged and kept
    let target_log = |unit: &str, run: &dyn Fn() -> Result<TargetLog>| -> Result<TargetLog> {
        if let Some(log) = cache.as_ref().and_then(|c| c.load::<TargetLog>(unit)) {
            progress(&format!("{unit}: from the cache"));
            return Ok(log);
        }
        let log = run()?;
        if let Some(c) = &cache {
            c.store(unit, &log)?;
        }
        progress(&format!("{unit}: planned and judged"));
        Ok(log)
    };
    let known = ds.hand(&cfg.known_hand).cloned().or_else(|_| {
        dexfarm::hand::HandModel::resolve(&cfg.known_hand).map_err(|e| anyhow::anyhow!("{e}"))
    })?;
    let unknown = ds.hand(&cfg.unknown_hand).cloned().or_else(|_| {
        dexfarm::hand::HandModel::resolve(&cfg.unknown_hand).map_err(|e| anyhow::anyhow!("{e}"))
    })?;
    let labels = ds.manifest.settings.spec.labels.clone();
    let judge_by = Judge::of(&ds);
    // the detection labels its grasps (contacts, approach) as the farm labelled the dataset's
    let mut detect = cfg.detect.clone();
    detect.label.contact_threshold_m = judge_by.synth.contact_threshold_m;
    detect.label.approach = judge_by.synth.approach.clone();
    let models = Models {
        cvae,
        gpd: Some((gpd.0, &gpd.1.model)),
    };
    let baseline = contact.map(|c| Models { cvae: c, gpd: None });
    // every model left out the table's test objects and scenes
    let test = &cfg.test_split;
    let runs = [
        ("the CVAE", Some(&cvae.1.data.test_split)),
        ("the evaluator", Some(&gpd.1.data.test_split)),
        ("the contact-map CVAE", contact.map(|c| &c.1.data.test_split)),
    ];
    for (what, split) in runs {
        if let Some(split) = split {
            anyhow::ensure!(
                split == test,
                "eval: {what} run was trained with test split {split:?}, the evaluation uses {test:?}: a model trained on test objects (runs made before the test split record fraction 0) cannot be judged on them; retrain it"
            );
        }
    }
    let all_objects = ds.objects()?;
    test.check_categories(all_objects.iter().map(|o| o.category.as_str()), data)?;
    let category: std::collections::HashMap<String, String> = all_objects
        .iter()
        .map(|o| (o.object_id.clone(), o.category.clone()))
        .collect();
    let is_test = |id: &str| category.get(id).is_some_and(|c| test.holds(id, c));
    let (ccfg_seed, ccfg_val) = (cvae.1.seed, cvae.1.data.val_fraction);
    // the known hand's grasps of the CVAE's training objects, as detection starts
    let prior = if cfg.prior_starts > 0 {
        let p = WristPrior::from_known(
            ds.valid_maps(&known.name, &|id| {
                category
                    .get(id)
                    .is_some_and(|c| split_of(ccfg_seed, id, c, ccfg_val, test) == Split::Train)
            })?
            .known_grasps(),
        );
        progress(&format!(
            "wrist prior: {} valid {} grasps of training objects, {} starts per map",
            p.entries.len(),
            known.name,
            cfg.prior_starts
        ));
        Some(p)
    } else {
        None
    };
    let known_prior = prior.as_ref().map(|p| (p, cfg.prior_starts));
    // test objects alone, prepared once for both hands
    let objects: Vec<_> = all_objects
        .iter()
        .filter(|o| test.holds(&o.object_id, &o.category))
        .take(cfg.objects)
        .collect();
    let alone: Vec<(PreparedObject, ObjectCloud, Vec<[f32; 3]>)> = objects
        .par_iter()
        .map(|o| {
            let obj = dataset_object(data, &o.object_id)?;
            let view = match cfg.single_view {
                SingleView::Camera => lone_object_view(&obj, &ds.manifest.settings.spec.camera, cfg.seed),
                SingleView::Full => o.points.clone(),
            };
            let cloud = ObjectCloud {
                object_id: o.object_id.clone(),
                points: o.points.clone(),
            };
            Ok((obj, cloud, view))
        })
        .collect::<Result<_>>()?;
    // the targets are planned and judged in parallel, each from its own seed, and recorded in
    // their order: the table does not depend on the thread count
    let alone_targets: Vec<(usize, usize)> = (0..alone.len()).flat_map(|i| [(i, 0), (i, 1)]).collect();
    let alone_logs: Vec<TargetLog> = alone_targets
        .par_iter()
        .map(|&(i, cell)| {
            let (obj, cloud, view) = &alone[i];
            let unit = format!("cell {cell} {}", cloud.object_id);
            target_log(&unit, &|| {
                let hand = if cell == 0 { &known } else { &unknown };
                let target = Target {
                    obj,
                    cloud,
                    scene_from_object: Pose::identity(),
                    scene_cloud: view,
                    observed: None,
                };
                let crop = labels.crop_for(&hand.name);
                let hand_prior = if cell == 0 { known_prior } else { None };
                let p = plan(
                    &models,
                    hand,
                    &target,
                    cfg.maps,
                    cfg.seed,
                    &crop,
                    Select::Evaluator,
                    &detect,
                    hand_prior,
                )?;
                let judge_one =
                    |c: &Candidate| judge_by.judge(obj, hand, &c.detection.grasp, &c.scene_from_wrist, None);
                let name = &cloud.object_id;
                let mut log = TargetLog::ours(cell, name, &p, cfg.seed, &judge_one)?;
                if let Some(bm) = &baseline {
                    let p = plan(
                        bm,
                        hand,
                        &target,
                        cfg.maps,
                        cfg.seed,
                        &crop,
                        Select::BestFit,
                        &detect,
                        None,
                    )?;
                    log.trials.push((
                        Row::Baseline,
                        cell,
                        name.clone(),
                        p.chosen.map(|i| judge_one(&p.candidates[i])),
                    ));
                }
                Ok(log)
            })
        })
        .collect::<Result<_>>()?;
    // the test objects in the test scenes, with the known hand
    let objects_by_id: std::collections::HashMap<&str, _> =
        all_objects.iter().map(|o| (o.object_id.as_str(), o)).collect();
    let scenes: Vec<_> = ds
        .scenes()
        .filter_map(|s| s.ok())
        .filter(|s| scene_split(gpd.1.seed, s.scene_id, gpd.1.data.val_fraction, test) == Split::Test)
        .take(cfg.scenes)
        .collect();
    let crop = labels.crop_for(&known.name);
    let piles: Vec<ScenePile> = scenes
        .par_iter()
        .map(|s| ScenePile::new(data, s))
        .collect::<Result<_>>()?;
    let scene_targets: Vec<(usize, usize)> = scenes
        .iter()
        .enumerate()
        .flat_map(|(i, s)| {
            // a target must be an object no model has seen
            let is_test = &is_test;
            s.instance_object_id
                .iter()
                .enumerate()
                .filter(move |(_, id)| is_test(id))
                .map(move |(k, _)| (i, k))
        })
        .collect();
    let scene_logs: Vec<TargetLog> = scene_targets
        .par_iter()
        .map(|&(i, k)| {
            let unit = format!("cell 2 scene {} #{}", scenes[i].scene_id, k + 1);
            target_log(&unit, &|| {
                let (s, pile) = (&scenes[i], &piles[i]);
                let id = &s.instance_object_id[k];
                let row = objects_by_id.get(id.as_str()).with_context(|| {
                    format!("scene {}: object {id} is not in the objects table", s.scene_id)
                })?;
                let cloud = ObjectCloud {
                    object_id: id.clone(),
                    points: row.points.clone(),
                };
                let target = Target {
                    obj: &pile.prepared[k],
                    cloud: &cloud,
                    scene_from_object: s.instance_scene_from_object[k],
                    scene_cloud: &s.cloud_points,
                    observed: Some(Observed {
                        geometry: &pile.seen,
                        instance: k,
                        labels: &labels,
                    }),
                };
                let drops: Vec<(&dexfarm::scene::DropObject, Pose)> = pile
                    .drops
                    .iter()
                    .zip(&s.instance_scene_from_object)
                    .map(|(d, p)| (d, *p))
                    .collect();
                let sj = SceneJudge {
                    geometry: &pile.geometry,
                    piles: &drops,
                    instance: k,
                };
                let seed = cfg.seed ^ s.scene_id;
                let on_table = DetectSettings {
                    plane: Some(dexfarm::detect::Plane::table(
                        &s.instance_scene_from_object[k],
                        0.01,
                    )),
                    ..detect.clone()
                };
                // the target's own grasps are left out of the prior (a scene may hold training objects)
                let own_out = prior.as_ref().map(|p| WristPrior {
                    entries: p
                        .entries
                        .iter()
                        .filter(|e| e.object_id.as_deref() != Some(id.as_str()))
                        .cloned()
                        .collect(),
                });
                let p = plan(
                    &models,
                    &known,
                    &target,
                    cfg.maps,
                    seed,
                    &crop,
                    Select::Evaluator,
                    &on_table,
                    own_out.as_ref().map(|p| (p, cfg.prior_starts)),
                )?;
                let name = format!("scene {} #{}", s.scene_id, k + 1);
                let judge_one = |c: &Candidate| {
                    judge_by.judge(
                        &pile.prepared[k],
                        &known,
                        &c.detection.grasp,
                        &c.scene_from_wrist,
                        Some(&sj),
                    )
                };
                let mut log = TargetLog::ours(2, &name, &p, seed, &judge_one)?;
                if let Some(bm) = &baseline {
                    let p = plan(
                        bm,
                        &known,
                        &target,
                        cfg.maps,
                        seed,
                        &crop,
                        Select::BestFit,
                        &on_table,
                        None,
                    )?;
                    log.trials.push((
                        Row::Baseline,
                        2,
                        name.clone(),
                        p.chosen.map(|i| judge_one(&p.candidates[i])),
                    ));
                }
                Ok(log)
            })
        })
        .collect::<Result<_>>()?;
    let mut table = EvalTable::default();
    for log in alone_logs.into_iter().chain(scene_logs) {
        log.record(&mut table, progress);
    }
    Ok(table)
}

/// What the plans of one target recorded: its trials (row, cell, target, outcome) and, for
/// ours' candidates, whether they all collide and the fraction that succeed. Targets are planned
/// in parallel; their logs are recorded in the targets' order.
#[derive(Serialize, Deserialize)]
struct TargetLog {
    trials: Vec<(Row, usize, String, Option<Outcome>)>,
    /// (cell, every candidate collides, fraction of candidates that succeed: 0 without any)
    candidates: (usize, bool, f64),
}

impl TargetLog {
    /// Ours' candidates, every one judged: the evaluator's choice, a random draw, the best map
    /// fit, the oracle and the expected random candidate all read the same verdicts.
    fn ours(
        cell: usize,
        name: &str,
        p: &Plan,
        seed: u64,
        judge_one: &dyn Fn(&Candidate) -> Outcome,
    ) -> Result<Self> {
        let outcomes: Vec<Outcome> = p.candidates.iter().map(judge_one).collect();
        let mut trials = Vec::new();
        for (row, select) in [
            (Row::Ours, Select::Evaluator),
            (Row::Random, Select::Random),
            (Row::BestFit, Select::BestFit),
        ] {
            trials.push((
                row,
                cell,
                name.to_string(),
                choose(&p.candidates, select, seed)?.map(|i| outcomes[i]),
            ));
        }
        let oracle = outcomes.iter().find(|o| o.success).copied().or_else(|| {
            choose(&p.candidates, Select::Evaluator, seed)
                .ok()
                .flatten()
                .map(|i| outcomes[i])
        });
        trials.push((Row::Oracle, cell, name.to_string(), oracle));
        let all_collide =
            !outcomes.is_empty() && outcomes.iter().all(|o| o.failure == Some(Failure::Collision));
        let succeed = if outcomes.is_empty() {
            0.0
        } else {
            outcomes.iter().filter(|o| o.success).count() as f64 / outcomes.len() as f64
        };
        Ok(Self {
            trials,
            candidates: (cell, all_collide, succeed),
        })
    }

    /// Record the log in `table`, a progress line per trial.
    fn record(self, table: &mut EvalTable, progress: &(dyn Fn(&str) + Sync)) {
        let q1 = |o: &Outcome| o.q1.map_or("not simulated".to_string(), |q| format!("{q:.2}"));
        for (row, cell, name, o) in self.trials {
            progress(&format!(
                "{row:?} cell {cell} {name}: {}",
                o.map_or("no detection".to_string(), |o| format!(
                    "Q1 {}, collides {}, {}",
                    q1(&o),
                    o.collides,
                    o.failure.map_or("success", Failure::name)
                ))
            ));
            table.record(row, cell, name, o);
        }
        let (cell, all_collide, succeed) = self.candidates;
        table.all_collide[cell] += usize::from(all_collide);
        let e = &mut table.expected_random[cell];
        e.trials += 1;
        e.sum += succeed;
    }
}

/// A test scene's pile, prepared once for all its targets: every instance's object and drop
/// shapes, the geometry the judge's Q2 reads, and what the cameras saw of each instance.
struct ScenePile {
    prepared: Vec<PreparedObject>,
    drops: Vec<dexfarm::scene::DropObject>,
    geometry: dexfarm::scene::SceneGeometry,
    seen: dexfarm::scene::SceneGeometry,
}

impl ScenePile {
    fn new(data: &Path, s: &dexfarm::dataset::SceneRow) -> Result<Self> {
        let prepared: Vec<PreparedObject> = s
            .instance_object_id
            .iter()
            .map(|id| dataset_object(data, id))
            .collect::<Result<_>>()?;
        let drops: Vec<dexfarm::scene::DropObject> =
            prepared.iter().map(dexfarm::scene::DropObject::new).collect();
        let geo_in: Vec<(&PreparedObject, &dexfarm::scene::DropObject, Pose)> = prepared
            .iter()
            .zip(&drops)
            .zip(&s.instance_scene_from_object)
            .map(|((o, d), p)| (o, d, *p))
            .collect();
        let geometry = dexfarm::scene::SceneGeometry::new(&geo_in);
        let seen = seen_pile(&s.cloud_points, &s.cloud_instance, s.instance_object_id.len());
        Ok(Self {
            prepared,
            drops,
            geometry,
            seen,
        })
    }
}
