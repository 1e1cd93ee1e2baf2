//! Cluttered scenes (Algorithm 1's second half): build a pile with rapier, see it with virtual
//! depth cameras, and label every instance's grasps for the scene (Q2, classes).
//!
//! - [`spec`] — the TOML scene specification;
//! - [`build`] — drop-settling;
//! - [`camera`] — camera poses, the rasteriser, the ray-casting oracle, partial clouds;
//! - [`q2`] — collision scores, classes, the evaluator's crop and hand cloud;
//! - [`lift`] — scene grasps executed and lifted in the settled pile (class 2 is a lift that
//!   held).

pub mod build;
pub mod camera;
pub mod lift;
pub mod q2;
pub mod spec;

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::assets::object_db::PreparedObject;
use crate::geometry::mesh::{Mesh, Part};
use crate::hand::HandModel;
use crate::math::{P3, Pose};
use crate::quality::Q1Settings;
use crate::quality::executed::{ExecutedGrasp, ExecutionModel};
use crate::rng::{Stage, stream};
pub use build::{DropObject, Instance, Pool, Scene, SceneError, SettleStats, build_scene};
pub use camera::{
    Camera, Drawable, PartialCloud, back_project, downsample, render, sample_camera, visible_points,
};
pub use lift::{LiftResult, lift};
use q2::label;
pub use q2::{HandChecker, SceneGeometry, SceneGraspLabel, crop_indices, hand_cloud};
pub use spec::{CameraSpec, CropSpec, LabelSpec, LiftSpec, SceneSpec, SpecError};

/// What the scene stage needs of an object-level grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspRef {
    /// Grasp id in the dataset (unique over the run).
    pub grasp_id: u64,
    /// Grasp wrist pose, object frame.
    pub object_from_wrist: Pose,
    /// Grasp joints, rad.
    pub q: Vec<f64>,
    /// Pre-grasp wrist pose, object frame.
    pub pregrasp_object_from_wrist: Pose,
    /// Pre-grasp joints, rad.
    pub pregrasp_q: Vec<f64>,
    /// Squeeze joint targets, rad.
    pub squeeze_q: Vec<f64>,
    /// Q1 (0 when it was not computed).
    pub q1: f64,
    /// Q1's six trials, `+x, −x, +y, −y, +z, −z` of the object frame (all false when not run).
    pub q1_passed: [bool; 6],
    /// Valid at object level (Q1 ≥ 0.5 and own penetration within the threshold).
    pub valid: bool,
}

/// Everything the scenes of a run share.
pub struct SceneContext<'a> {
    /// The scene specification.
    pub spec: &'a SceneSpec,
    /// Master seed.
    pub seed: u64,
    /// Prepared objects (the pool; instance `object` indexes this).
    pub objects: &'a [std::sync::Arc<PreparedObject>],
    /// Their drop shapes.
    pub drops: Vec<DropObject>,
    /// Hands.
    pub hands: &'a [HandModel],
    /// Grasps per object per hand: `grasps[object][hand]`.
    pub grasps: &'a [Vec<Vec<GraspRef>>],
    /// The table mesh (scene frame, top at z = 0).
    pub table: Mesh,
    /// Q1 v2's settings, which the lift check executes its grasps with.
    pub q1: Q1Settings,
    /// Each hand prepared for execution (the lift check).
    pub execution: Vec<ExecutionModel>,
}

impl<'a> SceneContext<'a> {
    /// Prepare the shared parts; `q1` are the execution settings of the lift check.
    pub fn new(
        spec: &'a SceneSpec,
        seed: u64,
        objects: &'a [std::sync::Arc<PreparedObject>],
        hands: &'a [HandModel],
        grasps: &'a [Vec<Vec<GraspRef>>],
        q1: Q1Settings,
    ) -> Self {
        let drops = objects.iter().map(|o| DropObject::new(o)).collect();
        let [sx, sy] = spec.table.size_m;
        let mut table = crate::geometry::primitives::box_mesh(
            nalgebra::Vector3::new(sx, sy, spec.table.thickness_m),
            Part::Unknown,
        );
        table.transform(&Pose::translation(0.0, 0.0, -spec.table.thickness_m / 2.0));
        let execution = hands.iter().map(|h| ExecutionModel::new(h, &q1)).collect();
        Self {
            spec,
            seed,
            objects,
            drops,
            hands,
            grasps,
            table,
            q1,
            execution,
        }
    }
}

/// One labelled grasp of one instance in a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneGrasp {
    /// Instance (1-based, as in the segmentation).
    pub instance: u16,
    /// Hand index into the run's hands.
    pub hand: usize,
    /// Object-level grasp id.
    pub grasp_id: u64,
    /// Wrist pose, scene frame (`scene_from_object · object_from_wrist`).
    pub scene_from_wrist: Pose,
    /// Q2 along the execution, and the class.
    pub label: SceneGraspLabel,
    /// The grasp-and-lift check: every lift candidate, and the sample of the other classes
    /// (`lift.sample_per_class`).
    pub lift: Option<LiftResult>,
}

/// Wall time of each part of a scene, s (not part of the data: it goes to the manifest).
#[derive(Clone, Copy, Debug, Default)]
pub struct SceneTimes {
    /// Drop-settling.
    pub settle_s: f64,
    /// Rendering, back-projection and visibility.
    pub render_s: f64,
    /// Q2 and classes.
    pub label_s: f64,
    /// The grasp-and-lift checks.
    pub lift_s: f64,
}

/// A finished scene.
#[derive(Clone, Debug)]
pub struct SceneOutput {
    /// Instances and settle statistics.
    pub scene: Scene,
    /// One camera per view.
    pub cameras: Vec<Camera>,
    /// The fused partial cloud (scene frame), downsampled to the spec's point count.
    pub cloud: PartialCloud,
    /// Points seen before downsampling.
    pub raw_points: u32,
    /// Fraction of each instance's canonical surface points seen by some view.
    pub visible_fraction: Vec<f32>,
    /// Points of each instance in the kept cloud.
    pub instance_points: Vec<u32>,
    /// Labelled grasps, instance order, then hand order, then grasp order: with
    /// `labels.place_only_executable`, only the grasps valid at object level whose execution
    /// clears the table.
    pub grasps: Vec<SceneGrasp>,
    /// Timings.
    pub times: SceneTimes,
}

/// Build, render and label scene `index`.
pub fn run_scene(ctx: &SceneContext, index: u64) -> Result<SceneOutput, SceneError> {
    let spec = ctx.spec;
    let t0 = Instant::now();
    let pool = Pool::new(&ctx.drops, spec)?;
    let scene = build_scene(&pool, spec, ctx.seed, index)?;
    let t1 = Instant::now();
    // cameras and clouds draw from their own stream so changing the camera leaves the pile alone
    let mut rng = stream(ctx.seed ^ 0x00ca_3e7a, Stage::Scene, index);
    let mut items = vec![Drawable {
        mesh: &ctx.table,
        scene_from_mesh: Pose::identity(),
        id: 0,
        cull_back: true,
    }];
    for (k, inst) in scene.instances.iter().enumerate() {
        items.push(Drawable {
            mesh: &ctx.objects[inst.object].mesh,
            scene_from_mesh: inst.scene_from_object,
            id: (k + 1) as u16,
            cull_back: ctx.objects[inst.object].watertight,
        });
    }
    let mut cameras = Vec::new();
    let mut cloud = PartialCloud::default();
    let mut seen: Vec<Vec<bool>> = scene
        .instances
        .iter()
        .map(|i| vec![false; ctx.objects[i.object].cloud.points.len()])
        .collect();
    for v in 0..spec.camera.views {
        let cam = sample_camera(&spec.camera, &mut rng);
        let img = render(&cam, &items, spec.camera.clip_m);
        back_project(
            &cam,
            &img,
            v as u8,
            spec.camera.depth_noise_m,
            &mut rng,
            &mut cloud,
        );
        for (k, inst) in scene.instances.iter().enumerate() {
            let o = &ctx.objects[inst.object];
            visible_points(
                &cam,
                &img,
                (k + 1) as u16,
                &inst.scene_from_object,
                &o.cloud.points,
                &o.cloud.normals,
                0.005,
                &mut seen[k],
            );
        }
        cameras.push(cam);
    }
    let raw_points = cloud.points.len() as u32;
    let cloud = downsample(&cloud, spec.camera.points as usize, &mut rng);
    let visible_fraction = seen
        .iter()
        .map(|s| s.iter().filter(|&&b| b).count() as f32 / s.len().max(1) as f32)
        .collect();
    let mut instance_points = vec![0u32; scene.instances.len()];
    for &i in &cloud.instance {
        if i > 0 {
            instance_points[i as usize - 1] += 1;
        }
    }
    let t2 = Instant::now();
    let geo_in: Vec<(&PreparedObject, &DropObject, Pose)> = scene
        .instances
        .iter()
        .map(|i| (&*ctx.objects[i.object], &ctx.drops[i.object], i.scene_from_object))
        .collect();
    let geo = SceneGeometry::new(&geo_in);
    let mut grasps = Vec::new();
    let cap = spec.labels.clearance_cap_m;
    // per instance: how its neighbours touch it (the largest upward contact normal; NaN: none)
    let touch: Vec<f64> = (0..scene.instances.len())
        .map(|k| {
            let (a, pa) = (
                &ctx.drops[scene.instances[k].object],
                &scene.instances[k].scene_from_object,
            );
            let ups = scene
                .instances
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != k)
                .filter_map(|(_, b)| {
                    build::contact_up(
                        a,
                        pa,
                        &ctx.drops[b.object],
                        &b.scene_from_object,
                        spec.labels.contact_margin_m,
                    )
                });
            ups.fold(f64::NAN, f64::max)
        })
        .collect();
    // the table alone: a grasp whose execution passes through it is never placed
    let table_only = SceneGeometry::new(&[]);
    for (h, hand) in ctx.hands.iter().enumerate() {
        let checker = HandChecker::new(hand);
        for (k, inst) in scene.instances.iter().enumerate() {
            for g in &ctx.grasps[inst.object][h] {
                let scene_from_wrist = inst.scene_from_object * g.object_from_wrist;
                let pre = inst.scene_from_object * g.pregrasp_object_from_wrist;
                let execution_q2 = |geo: &SceneGeometry| {
                    checker.check_execution(
                        geo,
                        &pre,
                        &g.pregrasp_q,
                        &scene_from_wrist,
                        &g.q,
                        &g.squeeze_q,
                        k,
                        cap,
                        spec.labels.approach_configs,
                    )
                };
                if spec.labels.place_only_executable {
                    if !g.valid {
                        continue;
                    }
                    let t = execution_q2(&table_only);
                    if spec
                        .labels
                        .collides(t.deepest_penetration_m(), t.pregrasp.clearance_m)
                    {
                        continue;
                    }
                }
                let q2 = execution_q2(&geo);
                let holds = spec
                    .labels
                    .holds_against_gravity(&inst.scene_from_object, &g.q1_passed);
                grasps.push(SceneGrasp {
                    instance: (k + 1) as u16,
                    hand: h,
                    grasp_id: g.grasp_id,
                    scene_from_wrist,
                    label: label(q2, g.q1, g.valid, holds, touch[k], &spec.labels),
                    lift: None,
                });
            }
        }
    }
    // instance order, then hand, then grasp
    grasps.sort_by_key(|g| (g.instance, g.hand));
    let t3 = Instant::now();
    // every lift candidate is lifted (its class is the lift's outcome); besides them a sample
    // of the collisions and negatives, per class evenly in the grasp order
    let mut to_lift: Vec<usize> = (0..grasps.len())
        .filter(|&i| grasps[i].label.lift_candidate)
        .collect();
    for (class, &want) in spec.lift.sample_per_class.iter().enumerate() {
        let of_class: Vec<usize> = (0..grasps.len())
            .filter(|&i| usize::from(grasps[i].label.class) == class && !grasps[i].label.lift_candidate)
            .collect();
        let m = (want as usize).min(of_class.len());
        to_lift.extend((0..m).map(|k| of_class[k * of_class.len() / m]));
    }
    to_lift.sort_unstable();
    let piles: Vec<(&DropObject, Pose)> = scene
        .instances
        .iter()
        .map(|i| (&ctx.drops[i.object], i.scene_from_object))
        .collect();
    for i in to_lift {
        let sg = &grasps[i];
        let inst = &scene.instances[sg.instance as usize - 1];
        let Some(g) = ctx.grasps[inst.object][sg.hand]
            .iter()
            .find(|g| g.grasp_id == sg.grasp_id)
        else {
            continue;
        };
        let pre = inst.scene_from_object * g.pregrasp_object_from_wrist;
        let lg = ExecutedGrasp {
            pregrasp_world_from_wrist: &pre,
            pregrasp_q: &g.pregrasp_q,
            world_from_wrist: &sg.scene_from_wrist,
            q: &g.q,
            squeeze_q: &g.squeeze_q,
        };
        let r = lift::lift(
            spec,
            &piles,
            sg.instance as usize - 1,
            &ctx.hands[sg.hand],
            &ctx.execution[sg.hand],
            &ctx.q1,
            &lg,
        );
        grasps[i].label.lifted(r.success);
        grasps[i].lift = Some(r);
    }
    let t4 = Instant::now();
    let times = SceneTimes {
        settle_s: (t1 - t0).as_secs_f64(),
        render_s: (t2 - t1).as_secs_f64(),
        label_s: (t3 - t2).as_secs_f64(),
        lift_s: (t4 - t3).as_secs_f64(),
    };
    Ok(SceneOutput {
        scene,
        cameras,
        cloud,
        raw_points,
        visible_fraction,
        instance_points,
        grasps,
        times,
    })
}

/// The points of one instance in a scene cloud (scene frame).
pub fn instance_cloud(cloud: &PartialCloud, instance: u16) -> Vec<P3> {
    cloud
        .points
        .iter()
        .zip(&cloud.instance)
        .filter(|(_, i)| **i == instance)
        .map(|(p, _)| P3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .collect()
}
