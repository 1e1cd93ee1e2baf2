//! Q2, the collision score of a grasp in a scene, the class labels, and the evaluator's inputs.
//!
//! # Q2 (documented in `docs/LABELS.md`)
//! The hand at a grasp (scene frame) is checked against every *other* object instance and the
//! table, in the style of DexGraspNet 2.0's checker:
//! - the signed distance of every other instance's surface points (its canonical 2048-point
//!   cloud placed in the scene) to each of the hand's collision primitives (capsules, boxes,
//!   cylinders, spheres), found through a uniform grid;
//! - the signed distance of each primitive to the table plane z = 0 (analytic, lowest point);
//! - hand keypoints (every 8th hand surface point) inside another instance's convex parts, which
//!   catches a hand buried in an object where no surface point is near a primitive.
//!
//! `penetration_m` = the deepest of these (0 when nothing penetrates); `clearance_m` = the
//! smallest signed distance, clipped to `clearance_cap_m` (negative = penetration).
//!
//! # Q2 along the execution ([`ExecutionQ2`])
//! A grasp is checked as a robot executes it: at `approach_configs + 1` configurations of the
//! straight approach pregrasp → grasp (`t = 0, 1/n, …, 1`, wrist and joints together), then at
//! the squeeze. It **collides** ([`LabelSpec::collides`]) when anything penetrates deeper than
//! `penetration_threshold_m` (default 1 mm) at any of them, or the pregrasp is closer than
//! `clearance_m` (default 2.5 mm). The grasped object itself is not part of Q2: its approach is
//! the object-level approach check ([`crate::grasp::approach`]).
//!
//! # Class
//! 0 = collides; 2 = positive: the grasp passed the cheap checks of a positive
//! ([`LabelSpec::lift_candidate`]: Q1 ≥ 0.5, `valid`, every Q1 trial that pushes the object the
//! way the scene's gravity does passed, no neighbour on it or beside it) and was then executed
//! and lifted in the pile with success ([`crate::scene::lift`]); 1 = negative: any other grasp.

use serde::{Deserialize, Serialize};

use super::build::DropObject;
use super::spec::{CropSpec, LabelSpec};
use crate::assets::object_db::PreparedObject;
use crate::geometry::grid::PointGrid;
use crate::geometry::mesh::Aabb;
use crate::hand::shapes::shape_signed_distance;
use crate::hand::{HandModel, Shape};
use crate::math::{P3, Pose, V3, joints_lerp, pose_lerp};

/// One instance's collision data, scene frame.
struct InstanceGeometry {
    points: Vec<P3>,
    grid: PointGrid,
    object_from_scene: Pose,
    /// Convex parts as outward face planes (unit normal, offset: inside iff n·p ≤ d for all),
    /// with their object-frame bounding boxes.
    parts: Vec<(Vec<(V3, f64)>, Aabb)>,
    /// Scene-frame bounding box of the mesh and cloud.
    aabb: Aabb,
}

/// Scene geometry for collision checks: every instance's surface points in its own grid, its
/// convex parts and bounding box, scene frame.
pub struct SceneGeometry {
    instances: Vec<InstanceGeometry>,
}

impl SceneGeometry {
    /// Build from the instances: (prepared object, its drop shapes, scene_from_object).
    pub fn new(instances: &[(&PreparedObject, &DropObject, Pose)]) -> Self {
        let instances = instances
            .iter()
            .map(|(obj, d, pose)| {
                let points: Vec<P3> = obj.cloud.points.iter().map(|p| pose * p).collect();
                let mut lo = P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
                let mut hi = -lo;
                for q in points
                    .iter()
                    .copied()
                    .chain(obj.mesh.vertices.iter().map(|v| pose * v))
                {
                    lo = lo.inf(&q);
                    hi = hi.sup(&q);
                }
                let _ = d;
                let parts = obj
                    .convex_parts
                    .iter()
                    .map(|cp| {
                        let planes = cp
                            .triangles
                            .iter()
                            .filter_map(|t| {
                                let [a, b, c] = t.map(|i| cp.vertices[i as usize]);
                                let n = (b - a).cross(&(c - a)).try_normalize(1e-18)?;
                                Some((n, n.dot(&a.coords)))
                            })
                            .collect();
                        let m = crate::geometry::mesh::Mesh::new(
                            cp.vertices.clone(),
                            Vec::new(),
                            crate::geometry::mesh::Part::Unknown,
                        );
                        (planes, m.aabb())
                    })
                    .collect();
                // points in cell order, so a query walks memory in sequence
                let order = PointGrid::new(&points, 0.0075).cell_order().to_vec();
                let points: Vec<P3> = order.iter().map(|&i| points[i as usize]).collect();
                let grid = PointGrid::new(&points, 0.0075);
                InstanceGeometry {
                    points,
                    grid,
                    object_from_scene: pose.inverse(),
                    parts,
                    aabb: Aabb { min: lo, max: hi },
                }
            })
            .collect();
        Self { instances }
    }

    /// Geometry known only by points, scene frame: one point set per instance (e.g. what a
    /// depth camera saw of each, [`crate::scene::instance_cloud`]), without convex parts, so
    /// only the points' signed distances to the hand's primitives count (and the table). A
    /// grasp's Q2 against it is what a robot can check from its own view of the pile.
    pub fn from_points(instances: &[Vec<P3>]) -> Self {
        let instances = instances
            .iter()
            .map(|pts| {
                let mut lo = P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
                let mut hi = -lo;
                for q in pts {
                    lo = lo.inf(q);
                    hi = hi.sup(q);
                }
                let order = PointGrid::new(pts, 0.0075).cell_order().to_vec();
                let points: Vec<P3> = order.iter().map(|&i| pts[i as usize]).collect();
                let grid = PointGrid::new(&points, 0.0075);
                InstanceGeometry {
                    points,
                    grid,
                    object_from_scene: Pose::identity(),
                    parts: Vec::new(),
                    aabb: Aabb { min: lo, max: hi },
                }
            })
            .collect();
        Self { instances }
    }
}

/// Distance between a point and a box (0 inside).
fn box_distance(b: &Aabb, p: &P3) -> f64 {
    let d = (b.min - p).sup(&(p - b.max)).sup(&V3::zeros());
    d.norm()
}

/// Q2 of one hand configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Q2 {
    /// Deepest penetration into other objects or the table, m (≥ 0).
    pub penetration_m: f64,
    /// Smallest signed distance to other objects or the table, m, clipped to the cap.
    pub clearance_m: f64,
}

/// A hand prepared for Q2: its primitives and keypoints.
pub struct HandChecker<'a> {
    hand: &'a HandModel,
    /// (link, link_from_shape, shape, bounding radius)
    prims: Vec<(usize, Pose, &'a Shape, f64)>,
    /// Keypoints per link: (link, bounding-sphere centre in the link frame, radius, points in
    /// the link frame).
    keypoints: Vec<(usize, P3, f64, Vec<P3>)>,
}

fn bounding_radius(s: &Shape) -> f64 {
    match s {
        Shape::Box { half } => half.norm(),
        Shape::Capsule { radius, half_length } => radius + half_length,
        Shape::Cylinder { radius, half_length } => (radius * radius + half_length * half_length).sqrt(),
        Shape::Sphere { radius } => *radius,
        Shape::Mesh(m) => m.vertices.iter().map(|v| v.coords.norm()).fold(0.0, f64::max),
    }
}

/// Half-extents of a primitive's bounding box in the frame that `frame_from_shape`'s rotation
/// maps into (the box is centred on the shape origin).
fn half_extents(s: &Shape, frame_from_shape: &Pose, rb: f64) -> V3 {
    let m = frame_from_shape.rotation.to_rotation_matrix();
    let m = m.matrix();
    let col = |j: usize| V3::new(m[(0, j)].abs(), m[(1, j)].abs(), m[(2, j)].abs());
    match s {
        Shape::Box { half } => col(0) * half.x + col(1) * half.y + col(2) * half.z,
        Shape::Capsule { radius, half_length } => col(2) * *half_length + V3::repeat(*radius),
        Shape::Cylinder { radius, half_length } => col(2) * *half_length + V3::repeat(*radius),
        Shape::Sphere { radius } => V3::repeat(*radius),
        Shape::Mesh(_) => V3::repeat(rb),
    }
}

/// Lowest z of a primitive posed by `scene_from_shape`.
fn lowest_z(s: &Shape, scene_from_shape: &Pose) -> f64 {
    let r = scene_from_shape.rotation.to_rotation_matrix();
    let m = r.matrix();
    let z = scene_from_shape.translation.vector.z;
    let az = m[(2, 2)]; // z component of the shape's local z axis
    match s {
        Shape::Box { half } => {
            z - (m[(2, 0)].abs() * half.x + m[(2, 1)].abs() * half.y + m[(2, 2)].abs() * half.z)
        }
        Shape::Capsule { radius, half_length } => z - az.abs() * half_length - radius,
        Shape::Cylinder { radius, half_length } => {
            z - az.abs() * half_length - radius * (1.0 - az * az).max(0.0).sqrt()
        }
        Shape::Sphere { radius } => z - radius,
        Shape::Mesh(mesh) => mesh
            .vertices
            .iter()
            .map(|v| (scene_from_shape * v).z)
            .fold(f64::INFINITY, f64::min),
    }
}

impl<'a> HandChecker<'a> {
    /// Collect the hand's primitives and keypoints.
    pub fn new(hand: &'a HandModel) -> Self {
        let mut prims = Vec::new();
        for (l, link) in hand.tree.links.iter().enumerate() {
            for c in &link.colliders {
                prims.push((l, c.link_from_shape, &c.shape, bounding_radius(&c.shape)));
            }
        }
        let mut by_link: std::collections::BTreeMap<usize, Vec<P3>> = std::collections::BTreeMap::new();
        for p in hand.surface_points.iter().step_by(8) {
            by_link.entry(p.link).or_default().push(p.p_link);
        }
        let keypoints = by_link
            .into_iter()
            .map(|(l, pts)| {
                let c = P3::from(pts.iter().map(|p| p.coords).sum::<V3>() / pts.len() as f64);
                let r = pts.iter().map(|p| (p - c).norm()).fold(0.0, f64::max);
                (l, c, r, pts)
            })
            .collect();
        Self {
            hand,
            prims,
            keypoints,
        }
    }

    /// Q2 of the hand at `scene_from_wrist` with joints `q` against everything but instance
    /// `exclude` (0-based; `usize::MAX` excludes nothing).
    pub fn check(
        &self,
        geo: &SceneGeometry,
        scene_from_wrist: &Pose,
        q: &[f64],
        exclude: usize,
        cap_m: f64,
    ) -> Q2 {
        let fk = self.hand.forward(q);
        let mut min_sd = cap_m;
        // primitives in the scene frame, their bounding spheres, the table
        let mut posed = Vec::with_capacity(self.prims.len());
        for (l, link_from_shape, shape, rb) in &self.prims {
            let scene_from_shape = scene_from_wrist * fk[*l] * link_from_shape;
            min_sd = min_sd.min(lowest_z(shape, &scene_from_shape));
            posed.push((
                scene_from_shape,
                P3::from(scene_from_shape.translation.vector),
                *shape,
                *rb,
            ));
        }
        let mut keypoints: Vec<Option<Vec<P3>>> = vec![None; self.keypoints.len()];
        for (k, inst) in geo.instances.iter().enumerate() {
            if k == exclude {
                continue;
            }
            let mut near = false;
            for (scene_from_shape, c, shape, rb) in &posed {
                // only distances below the smallest found so far matter (never above the cap)
                let margin = min_sd.max(0.0);
                let gap = box_distance(&inst.aabb, c);
                if gap > rb + margin {
                    // still counts as near for the keypoint test when within the cap
                    near |= gap <= rb + cap_m;
                    continue;
                }
                near = true;
                if matches!(shape, Shape::Mesh(_)) {
                    continue;
                }
                // shape frame = R_inv (p − c): a matrix product is cheaper than a quaternion turn
                let r_inv = scene_from_shape
                    .rotation
                    .inverse()
                    .to_rotation_matrix()
                    .into_inner();
                let h = half_extents(shape, scene_from_shape, *rb) + V3::repeat(margin);
                let (lo, hi) = (c - h, c + h);
                inst.grid.for_each_in_box(&lo, &hi, |i| {
                    let p = &inst.points[i];
                    if p.x < lo.x || p.y < lo.y || p.z < lo.z || p.x > hi.x || p.y > hi.y || p.z > hi.z {
                        return;
                    }
                    let d = p - c;
                    // the bounding sphere bounds the distance from below (|d| − rb ≤ sd): skip
                    // points that cannot beat the smallest distance found so far, comparing
                    // squares (no square root on the common path)
                    let reach = min_sd + rb;
                    if reach <= 0.0 || d.norm_squared() >= reach * reach {
                        return;
                    }
                    let sd = shape_signed_distance(shape, &P3::from(r_inv * d));
                    if sd < min_sd {
                        min_sd = sd;
                    }
                });
            }
            if !near {
                continue;
            }
            // hand keypoints buried in this instance's convex parts (links whose keypoints'
            // bounding sphere misses the instance's box are skipped)
            for (g, (l, centre, radius, pts)) in self.keypoints.iter().enumerate() {
                let scene_from_link = scene_from_wrist * fk[*l];
                if box_distance(&inst.aabb, &(scene_from_link * centre)) > *radius {
                    continue;
                }
                let kp =
                    keypoints[g].get_or_insert_with(|| pts.iter().map(|p| scene_from_link * p).collect());
                for p in kp.iter() {
                    if !inst.aabb.contains(p, 0.0) {
                        continue;
                    }
                    let local = inst.object_from_scene * p;
                    for (planes, bb) in &inst.parts {
                        if !bb.contains(&local, 0.0) {
                            continue;
                        }
                        // inside a convex polyhedron, the distance to its boundary is the smallest
                        // distance to its face planes
                        let mut depth = f64::INFINITY;
                        for (n, d) in planes {
                            let gap = d - n.dot(&local.coords);
                            if gap <= 0.0 {
                                depth = f64::NEG_INFINITY;
                                break;
                            }
                            depth = depth.min(gap);
                        }
                        if depth.is_finite() && depth > 0.0 {
                            min_sd = min_sd.min(-depth);
                        }
                    }
                }
            }
        }
        Q2 {
            penetration_m: (-min_sd).max(0.0),
            clearance_m: min_sd.min(cap_m),
        }
    }
}

/// Q2 along a grasp's execution in the scene: the approach pregrasp → grasp (straight, as
/// [`crate::math::pose_lerp`] and [`crate::math::joints_lerp`] move it), then the squeeze.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExecutionQ2 {
    /// Q2 at the pregrasp (t = 0).
    pub pregrasp: Q2,
    /// Q2 at the grasp (t = 1).
    pub grasp: Q2,
    /// Q2 at the squeeze (the grasp's wrist pose, the squeeze joint targets).
    pub squeeze: Q2,
    /// Deepest penetration over the approach configurations t = 0, 1/n, …, 1 (pregrasp and grasp
    /// included), m (≥ 0).
    pub approach_penetration_m: f64,
    /// Smallest signed distance over the same configurations, m (clipped at the cap).
    pub approach_min_clearance_m: f64,
    /// Where on the approach that smallest distance is (t: 0 pregrasp … 1 grasp; the first
    /// such configuration).
    pub approach_min_at: f64,
}

impl ExecutionQ2 {
    /// The deepest penetration anywhere on the execution (approach and squeeze), m: the value
    /// [`LabelSpec::collides`] compares.
    pub fn deepest_penetration_m(&self) -> f64 {
        self.approach_penetration_m.max(self.squeeze.penetration_m)
    }
}

impl HandChecker<'_> {
    /// [`ExecutionQ2`] of a grasp: `configs` steps of the approach from (`pre`, `pre_q`) to
    /// (`grasp`, `q`) (wrist poses scene frame, joints rad), then `squeeze_q` at `grasp`; against
    /// everything but instance `exclude`.
    #[allow(clippy::too_many_arguments)]
    pub fn check_execution(
        &self,
        geo: &SceneGeometry,
        pre: &Pose,
        pre_q: &[f64],
        grasp: &Pose,
        q: &[f64],
        squeeze_q: &[f64],
        exclude: usize,
        cap_m: f64,
        configs: usize,
    ) -> ExecutionQ2 {
        let n = configs.max(1);
        let at = |t: f64| {
            self.check(
                geo,
                &pose_lerp(pre, grasp, t),
                &joints_lerp(pre_q, q, t),
                exclude,
                cap_m,
            )
        };
        let (pregrasp, grasp_q2) = (at(0.0), at(1.0));
        let (mut min_c, mut min_at) = (pregrasp.clearance_m, 0.0);
        for k in 1..=n {
            let t = k as f64 / n as f64;
            let c = if k == n {
                grasp_q2.clearance_m
            } else {
                at(t).clearance_m
            };
            if c < min_c {
                (min_c, min_at) = (c, t);
            }
        }
        let squeeze = self.check(geo, grasp, squeeze_q, exclude, cap_m);
        ExecutionQ2 {
            pregrasp,
            grasp: grasp_q2,
            squeeze,
            approach_penetration_m: (-min_c).max(0.0),
            approach_min_clearance_m: min_c,
            approach_min_at: min_at,
        }
    }
}

/// The scene label of one grasp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneGraspLabel {
    /// Q2 along the execution.
    pub q2: ExecutionQ2,
    /// [`LabelSpec::holds_against_gravity`]: the object-level trials that push the object the
    /// way the scene's gravity does all passed.
    pub holds_against_gravity: bool,
    /// The largest upward component of the contact normals from the grasped instance to the
    /// instances touching it ([`crate::scene::build::contact_up`]; NaN: none touches it).
    pub neighbour_contact_up: f64,
    /// [`LabelSpec::collides`] of it.
    pub collides: bool,
    /// Does not collide and passes [`LabelSpec::lift_candidate`]: the grasp is executed and
    /// lifted in the pile, and its class is the lift's outcome.
    pub lift_candidate: bool,
    /// 0 collision, 1 negative, 2 positive ([`LabelSpec::class`]); before the lift a candidate
    /// is 1 until [`SceneGraspLabel::lifted`] says otherwise.
    pub class: u8,
}

impl SceneGraspLabel {
    /// The lift's outcome: a candidate whose lift held becomes class 2.
    pub fn lifted(&mut self, success: bool) {
        if self.lift_candidate && success {
            self.class = 2;
        }
    }
}

/// Label a grasp from its Q2 along the execution, its object-level quality and whether its
/// trials along the scene's gravity held; the class is final for collisions and negatives, and
/// a lift candidate's waits for its lift ([`SceneGraspLabel::lifted`]).
pub fn label(
    q2: ExecutionQ2,
    q1: f64,
    valid: bool,
    holds_against_gravity: bool,
    neighbour_contact_up: f64,
    spec: &LabelSpec,
) -> SceneGraspLabel {
    let collides = spec.collides(q2.deepest_penetration_m(), q2.pregrasp.clearance_m);
    let lift_candidate =
        !collides && spec.lift_candidate(q1, valid, holds_against_gravity, neighbour_contact_up);
    SceneGraspLabel {
        q2,
        holds_against_gravity,
        neighbour_contact_up,
        collides,
        lift_candidate,
        class: spec.class(
            collides,
            q1,
            valid,
            holds_against_gravity,
            neighbour_contact_up,
            false,
        ),
    }
}

/// Indices of the scene points inside a hand's crop cylinder (axis along the approach direction
/// through the wrist origin, from `start_m` to `start_m + height_m`, radius `radius_m`).
pub fn crop_indices(
    points: &[[f32; 3]],
    scene_from_wrist: &Pose,
    approach_wrist: &V3,
    crop: &CropSpec,
) -> Vec<u32> {
    let wrist_from_scene = scene_from_wrist.inverse();
    let a = approach_wrist.normalize();
    let mut out = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let pw = wrist_from_scene * P3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let axial = pw.coords.dot(&a);
        if axial < crop.start_m || axial > crop.start_m + crop.height_m {
            continue;
        }
        if (pw.coords - a * axial).norm() <= crop.radius_m {
            out.push(i as u32);
        }
    }
    out
}

/// The hand point cloud H at a configuration: the hand's surface points in the target frame
/// (`target_from_wrist` — e.g. the scene or the object frame), with their finger classes.
pub fn hand_cloud(hand: &HandModel, target_from_wrist: &Pose, q: &[f64]) -> (Vec<P3>, Vec<u8>) {
    let fk = hand.forward(q);
    hand.surface_points
        .iter()
        .map(|p| (target_from_wrist * (fk[p.link] * p.p_link), p.class))
        .unzip()
}
