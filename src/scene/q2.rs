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
//! smallest signed distance, clipped to `clearance_cap_m` (negative = penetration). A grasp
//! **collides** when its penetration exceeds `penetration_threshold_m` (default 2 mm) or its
//! pre-grasp's clearance is below `clearance_m` (default 2.5 mm).
//!
//! # Class
//! 0 = collides; 1 = negative (Q1 < 0.5, or the grasp's own object penetration above the
//! synthesis' validity threshold, i.e. not `valid`); 2 = positive.

use rapier3d_f64::parry::shape::SharedShape;
use serde::{Deserialize, Serialize};

use super::build::DropObject;
use super::spec::{CropSpec, LabelSpec};
use crate::assets::object_db::PreparedObject;
use crate::geometry::grid::PointGrid;
use crate::geometry::mesh::Aabb;
use crate::hand::shapes::shape_signed_distance;
use crate::hand::{HandModel, Shape};
use crate::math::{to_glam, Pose, P3, V3};

/// Scene geometry for collision checks: every instance's surface points in a grid, its convex
/// parts and bounding box, scene frame.
pub struct SceneGeometry {
    points: Vec<P3>,
    point_instance: Vec<u16>,
    grid: PointGrid,
    /// (scene_from_object, parts, scene-frame AABB) per instance.
    instances: Vec<(Pose, Vec<SharedShape>, Aabb)>,
}

impl SceneGeometry {
    /// Build from the instances: (prepared object, its drop shapes, scene_from_object).
    pub fn new(instances: &[(&PreparedObject, &DropObject, Pose)]) -> Self {
        let mut points = Vec::new();
        let mut point_instance = Vec::new();
        let mut inst = Vec::new();
        for (k, (obj, d, pose)) in instances.iter().enumerate() {
            let mut lo = P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
            let mut hi = -lo;
            for p in &obj.cloud.points {
                let q = pose * p;
                points.push(q);
                point_instance.push(k as u16);
                lo = lo.inf(&q);
                hi = hi.sup(&q);
            }
            for v in &obj.mesh.vertices {
                let q = pose * v;
                lo = lo.inf(&q);
                hi = hi.sup(&q);
            }
            inst.push((*pose, d.parts.clone(), Aabb { min: lo, max: hi }));
        }
        let grid = PointGrid::new(&points, 0.01);
        Self { points, point_instance, grid, instances: inst }
    }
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
    /// (link, point in link frame)
    keypoints: Vec<(usize, P3)>,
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

/// Lowest z of a primitive posed by `scene_from_shape`.
fn lowest_z(s: &Shape, scene_from_shape: &Pose) -> f64 {
    let r = scene_from_shape.rotation.to_rotation_matrix();
    let m = r.matrix();
    let z = scene_from_shape.translation.vector.z;
    let az = m[(2, 2)]; // z component of the shape's local z axis
    match s {
        Shape::Box { half } => z - (m[(2, 0)].abs() * half.x + m[(2, 1)].abs() * half.y + m[(2, 2)].abs() * half.z),
        Shape::Capsule { radius, half_length } => z - az.abs() * half_length - radius,
        Shape::Cylinder { radius, half_length } => z - az.abs() * half_length - radius * (1.0 - az * az).max(0.0).sqrt(),
        Shape::Sphere { radius } => z - radius,
        Shape::Mesh(mesh) => mesh.vertices.iter().map(|v| (scene_from_shape * v).z).fold(f64::INFINITY, f64::min),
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
        let keypoints = hand.surface_points.iter().step_by(8).map(|p| (p.link, p.p_link)).collect();
        Self { hand, prims, keypoints }
    }

    /// Q2 of the hand at `scene_from_wrist` with joints `q` against everything but instance
    /// `exclude` (0-based; `usize::MAX` excludes nothing).
    pub fn check(&self, geo: &SceneGeometry, scene_from_wrist: &Pose, q: &[f64], exclude: usize, cap_m: f64) -> Q2 {
        let fk = self.hand.forward(q);
        let mut min_sd = cap_m;
        for (l, link_from_shape, shape, rb) in &self.prims {
            let scene_from_shape = scene_from_wrist * fk[*l] * link_from_shape;
            min_sd = min_sd.min(lowest_z(shape, &scene_from_shape));
            if matches!(shape, Shape::Mesh(_)) {
                continue;
            }
            let c = P3::from(scene_from_shape.translation.vector);
            let shape_from_scene = scene_from_shape.inverse();
            let reach = rb + cap_m;
            geo.grid.for_each_near(&c, reach, |i| {
                if geo.point_instance[i] as usize == exclude {
                    return;
                }
                let p = &geo.points[i];
                if (p - c).norm_squared() > reach * reach {
                    return;
                }
                let sd = shape_signed_distance(shape, &(shape_from_scene * p));
                if sd < min_sd {
                    min_sd = sd;
                }
            });
        }
        // keypoints buried in other instances
        for (l, p_link) in &self.keypoints {
            let p = scene_from_wrist * (fk[*l] * p_link);
            for (k, (pose, parts, aabb)) in geo.instances.iter().enumerate() {
                if k == exclude || !aabb.contains(&p, 0.0) {
                    continue;
                }
                let local = to_glam(&(pose.inverse() * p));
                for part in parts {
                    let proj = part.project_local_point(local, false);
                    if proj.is_inside {
                        let depth = (proj.point - local).length();
                        min_sd = min_sd.min(-depth);
                    }
                }
            }
        }
        Q2 { penetration_m: (-min_sd).max(0.0), clearance_m: min_sd.min(cap_m) }
    }
}

/// The scene label of one grasp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneGraspLabel {
    /// Q2 at the grasp.
    pub grasp: Q2,
    /// Q2 at the pre-grasp.
    pub pregrasp: Q2,
    /// Penetration above the threshold or pre-grasp clearance below the setting.
    pub collides: bool,
    /// 0 collision, 1 negative, 2 positive.
    pub class: u8,
}

/// Label a grasp from its Q2 checks and its object-level quality.
pub fn label(grasp: Q2, pregrasp: Q2, q1: f64, valid: bool, spec: &LabelSpec) -> SceneGraspLabel {
    let collides = grasp.penetration_m > spec.penetration_threshold_m || pregrasp.clearance_m < spec.clearance_m;
    let class = if collides {
        0
    } else if q1 < 0.5 || !valid {
        1
    } else {
        2
    };
    SceneGraspLabel { grasp, pregrasp, collides, class }
}

/// Indices of the scene points inside a hand's crop cylinder (axis along the approach direction
/// through the wrist origin, from `start_m` to `start_m + height_m`, radius `radius_m`).
pub fn crop_indices(points: &[[f32; 3]], scene_from_wrist: &Pose, approach_wrist: &V3, crop: &CropSpec) -> Vec<u32> {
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
    hand.surface_points.iter().map(|p| (target_from_wrist * (fk[p.link] * p.p_link), p.class)).unzip()
}
