//! Domain values → table rows (the `objects`, `hands`, `grasps`, `scenes` and `scene_grasps`
//! tables of `io::schema`).
//!
//! (Over 600 lines: one builder per table, each column named beside the value it takes, in the
//! schema's order; rustfmt lays every column out on several lines.)

use crate::assets::object_db::PreparedObject;
use crate::grasp::synth::Grasp;
use crate::hand::HandModel;
use crate::io::columns::{Col, Rows};
use crate::math::pose7;
use crate::scene::SceneOutput;

/// Flatten point lists.
fn flat3(points: impl Iterator<Item = [f64; 3]>) -> Vec<f32> {
    points.flat_map(|p| p.map(|x| x as f32)).collect()
}

/// Rows of the `objects` table. `index[k]` is object k's discovery index.
pub fn objects(objs: &[&PreparedObject], density_kg_m3: f64) -> Rows {
    let split = crate::io::split::DatasetSplit::default();
    let by_category = crate::io::split::DatasetSplit::category();
    let e = |o: &PreparedObject| o.aabb.extents();
    Rows::new()
        .col(
            "object_id",
            Col::Str(objs.iter().map(|o| o.entry.name.clone()).collect()),
        )
        .col(
            "object_key",
            Col::Str(objs.iter().map(|o| o.key.clone()).collect()),
        )
        .col(
            "category",
            Col::Str(objs.iter().map(|o| o.entry.category.clone()).collect()),
        )
        .col(
            "split",
            Col::Str(
                objs.iter()
                    .map(|o| split.object(&o.entry.name, &o.entry.category).name().to_string())
                    .collect(),
            ),
        )
        .col(
            "category_split",
            Col::Str(
                objs.iter()
                    .map(|o| {
                        by_category
                            .object(&o.entry.name, &o.entry.category)
                            .name()
                            .to_string()
                    })
                    .collect(),
            ),
        )
        .col(
            "source",
            Col::Str(objs.iter().map(|o| o.entry.source_description()).collect()),
        )
        .col("scale", Col::F64(objs.iter().map(|o| o.entry.scale).collect()))
        .col(
            "object_from_source",
            Col::FlatF64(objs.iter().flat_map(|o| pose7(&o.object_from_source)).collect()),
        )
        .col("mass_kg", Col::F64(objs.iter().map(|o| o.mass.mass_kg).collect()))
        .col("density_kg_m3", Col::F64(vec![density_kg_m3; objs.len()]))
        .col(
            "com_m",
            Col::FlatF64(
                objs.iter()
                    .flat_map(|o| [o.mass.com.x, o.mass.com.y, o.mass.com.z])
                    .collect(),
            ),
        )
        .col(
            "extents_m",
            Col::FlatF64(
                objs.iter()
                    .flat_map(|o| {
                        let x = e(o);
                        [x.x, x.y, x.z]
                    })
                    .collect(),
            ),
        )
        .col(
            "watertight",
            Col::Bool(objs.iter().map(|o| o.watertight).collect()),
        )
        .col(
            "convex_parts",
            Col::U32(objs.iter().map(|o| o.convex_parts.len() as u32).collect()),
        )
        .col(
            "points",
            Col::FlatF32(flat3(
                objs.iter()
                    .flat_map(|o| o.cloud.points.iter().map(|p| [p.x, p.y, p.z])),
            )),
        )
        .col(
            "normals",
            Col::FlatF32(flat3(
                objs.iter()
                    .flat_map(|o| o.cloud.normals.iter().map(|p| [p.x, p.y, p.z])),
            )),
        )
        .col(
            "part_labels",
            Col::FlatU8(
                objs.iter()
                    .flat_map(|o| o.cloud.parts.iter().map(|p| *p as u8))
                    .collect(),
            ),
        )
        .col(
            "mesh_path",
            Col::Str(objs.iter().map(|o| mesh_path(&o.entry.name)).collect()),
        )
        .col(
            "convex_path",
            Col::Str(objs.iter().map(|o| convex_path(&o.entry.name)).collect()),
        )
}

/// Relative path of an object's prepared mesh.
pub fn mesh_path(id: &str) -> String {
    format!("meshes/{id}.obj")
}

/// Relative path of an object's convex parts.
pub fn convex_path(id: &str) -> String {
    format!("meshes/{id}_convex.obj")
}

/// Rows of the `hands` table.
pub fn hands(hands: &[HandModel], urdf_paths: &[String], sidecar_paths: &[String]) -> Rows {
    let limits: Vec<(Vec<f64>, Vec<f64>)> = hands.iter().map(|h| h.tree.limits()).collect();
    Rows::new()
        .col("hand", Col::Str(hands.iter().map(|h| h.name.clone()).collect()))
        .col("dof", Col::U32(hands.iter().map(|h| h.dof() as u32).collect()))
        .col(
            "joint_names",
            Col::ListStr(hands.iter().map(|h| h.joint_names()).collect()),
        )
        .col(
            "joint_lower",
            Col::ListF64(limits.iter().map(|l| l.0.clone()).collect()),
        )
        .col(
            "joint_upper",
            Col::ListF64(limits.iter().map(|l| l.1.clone()).collect()),
        )
        .col(
            "open_pose",
            Col::ListF64(hands.iter().map(|h| h.open_pose.clone()).collect()),
        )
        .col(
            "finger_roles",
            Col::ListStr(
                hands
                    .iter()
                    .map(|h| h.fingers.iter().map(|f| f.role.name().to_string()).collect())
                    .collect(),
            ),
        )
        .col(
            "finger_classes",
            Col::ListU8(
                hands
                    .iter()
                    .map(|h| h.fingers.iter().map(|f| f.role.class()).collect())
                    .collect(),
            ),
        )
        .col(
            "approach_wrist",
            Col::FlatF64(
                hands
                    .iter()
                    .flat_map(|h| [h.approach_wrist.x, h.approach_wrist.y, h.approach_wrist.z])
                    .collect(),
            ),
        )
        .col("urdf_path", Col::Str(urdf_paths.to_vec()))
        .col("sidecar_path", Col::Str(sidecar_paths.to_vec()))
}

/// One grasp with its identity.
pub struct GraspRow<'a> {
    /// Dataset-wide id.
    pub grasp_id: u64,
    /// Object id.
    pub object_id: &'a str,
    /// Hand name.
    pub hand: &'a str,
    /// The grasp.
    pub grasp: &'a Grasp,
}

/// Rows of the `grasps` table.
pub fn grasps(rows: &[GraspRow]) -> Rows {
    let g = |f: &dyn Fn(&Grasp) -> f64| Col::F64(rows.iter().map(|r| f(r.grasp)).collect());
    let q1 = |r: &GraspRow| r.grasp.q1;
    Rows::new()
        .col("grasp_id", Col::U64(rows.iter().map(|r| r.grasp_id).collect()))
        .col(
            "object_id",
            Col::Str(rows.iter().map(|r| r.object_id.to_string()).collect()),
        )
        .col(
            "hand",
            Col::Str(rows.iter().map(|r| r.hand.to_string()).collect()),
        )
        .col(
            "grasp_index",
            Col::U32(rows.iter().map(|r| r.grasp.index).collect()),
        )
        .col(
            "object_from_wrist",
            Col::FlatF64(
                rows.iter()
                    .flat_map(|r| pose7(&r.grasp.object_from_wrist))
                    .collect(),
            ),
        )
        .col(
            "q",
            Col::ListF64(rows.iter().map(|r| r.grasp.q.clone()).collect()),
        )
        .col(
            "pregrasp_object_from_wrist",
            Col::FlatF64(
                rows.iter()
                    .flat_map(|r| pose7(&r.grasp.pregrasp_object_from_wrist))
                    .collect(),
            ),
        )
        .col(
            "pregrasp_q",
            Col::ListF64(rows.iter().map(|r| r.grasp.pregrasp_q.clone()).collect()),
        )
        .col(
            "squeeze_q",
            Col::ListF64(rows.iter().map(|r| r.grasp.squeeze_q.clone()).collect()),
        )
        .col(
            "approach_clear",
            Col::Bool(rows.iter().map(|r| r.grasp.approach.clear).collect()),
        )
        .col("pregrasp_clearance_m", g(&|x| x.approach.pregrasp_clearance_m))
        .col("approach_min_clearance_m", g(&|x| x.approach.min_clearance_m))
        .col("approach_min_at", g(&|x| x.approach.min_at))
        .col("approach_self_penetration_m", g(&|x| x.approach.self_overlap_m))
        .col(
            "pregrasp_candidate",
            Col::U32(rows.iter().map(|r| r.grasp.approach.candidate).collect()),
        )
        .col(
            "q1_simulated",
            Col::Bool(rows.iter().map(|r| q1(r).is_some()).collect()),
        )
        .col(
            "q1",
            Col::F64(rows.iter().map(|r| q1(r).map_or(f64::NAN, |q| q.q1)).collect()),
        )
        .col(
            "q1_passed",
            Col::FlatBool(
                rows.iter()
                    .flat_map(|r| q1(r).map(|q| q.passed).unwrap_or([false; 6]))
                    .collect(),
            ),
        )
        .col(
            "q1_displacement_m",
            Col::FlatF64(
                rows.iter()
                    .flat_map(|r| q1(r).map(|q| q.displacement_m).unwrap_or([f64::NAN; 6]))
                    .collect(),
            ),
        )
        .col(
            "q1_rotation_rad",
            Col::FlatF64(
                rows.iter()
                    .flat_map(|r| q1(r).map(|q| q.rotation_rad).unwrap_or([f64::NAN; 6]))
                    .collect(),
            ),
        )
        .col(
            "q1_execution_displacement_m",
            Col::F64(
                rows.iter()
                    .map(|r| q1(r).map_or(f64::NAN, |q| q.execution_displacement_m))
                    .collect(),
            ),
        )
        .col(
            "q1_execution_rotation_rad",
            Col::F64(
                rows.iter()
                    .map(|r| q1(r).map_or(f64::NAN, |q| q.execution_rotation_rad))
                    .collect(),
            ),
        )
        .col(
            "q1_trials_run",
            Col::U8(rows.iter().map(|r| q1(r).map_or(0, |q| q.trials_run)).collect()),
        )
        .col("epsilon", g(&|x| x.epsilon))
        .col("penetration_m", g(&|x| x.max_penetration_m))
        .col("self_penetration_m", g(&|x| x.self_penetration_m))
        .col("energy", g(&|x| x.energy))
        .col("e_fc", g(&|x| x.terms.fc))
        .col("e_dis", g(&|x| x.terms.dis))
        .col("e_pen", g(&|x| x.terms.pen))
        .col("e_spen", g(&|x| x.terms.spen))
        .col("e_self", g(&|x| x.terms.self_pen))
        .col("e_joints", g(&|x| x.terms.joints))
        .col(
            "contact_fingers",
            Col::U8(rows.iter().map(|r| r.grasp.contact_fingers).collect()),
        )
        .col(
            "palm_contact",
            Col::Bool(rows.iter().map(|r| r.grasp.palm_contact).collect()),
        )
        .col(
            "grasp_type",
            Col::Str(
                rows.iter()
                    .map(|r| r.grasp.grasp_type.name().to_string())
                    .collect(),
            ),
        )
        .col(
            "requested_type",
            Col::OptStr(
                rows.iter()
                    .map(|r| r.grasp.requested_type.map(|t| t.name().to_string()))
                    .collect(),
            ),
        )
        .col(
            "affordance",
            Col::Str(
                rows.iter()
                    .map(|r| r.grasp.affordance.name().to_string())
                    .collect(),
            ),
        )
        .col("valid", Col::Bool(rows.iter().map(|r| r.grasp.valid).collect()))
        .col(
            "attempts",
            Col::U32(rows.iter().map(|r| r.grasp.attempts).collect()),
        )
        .col(
            "contact_semantic",
            Col::FlatU8(
                rows.iter()
                    .flat_map(|r| r.grasp.contact_semantic.iter().copied())
                    .collect(),
            ),
        )
        .col(
            "contact_palm",
            Col::FlatBool(
                rows.iter()
                    .flat_map(|r| r.grasp.palm_map.iter().copied())
                    .collect(),
            ),
        )
        .col(
            "contact_distance",
            Col::FlatF32(
                rows.iter()
                    .flat_map(|r| r.grasp.contact_distance.iter().copied())
                    .collect(),
            ),
        )
}

/// Rows of the `scenes` table. `object_ids[k]` names pool object k.
pub fn scenes(scenes: &[&SceneOutput], seed: u64, table_size_m: [f64; 2], object_ids: &[String]) -> Rows {
    let split = crate::io::split::DatasetSplit::default();
    let st = |f: &dyn Fn(&crate::scene::build::SettleStats) -> u32| {
        Col::U32(scenes.iter().map(|s| f(&s.scene.stats)).collect())
    };
    Rows::new()
        .col(
            "scene_id",
            Col::U64(scenes.iter().map(|s| s.scene.index).collect()),
        )
        .col("seed", Col::U64(vec![seed; scenes.len()]))
        .col(
            "split",
            Col::Str(
                scenes
                    .iter()
                    .map(|s| split.scene(s.scene.index).name().to_string())
                    .collect(),
            ),
        )
        .col(
            "table_size_m",
            Col::FlatF64(scenes.iter().flat_map(|_| table_size_m).collect()),
        )
        .col(
            "instance_object_id",
            Col::ListStr(
                scenes
                    .iter()
                    .map(|s| {
                        s.scene
                            .instances
                            .iter()
                            .map(|i| object_ids[i.object].clone())
                            .collect()
                    })
                    .collect(),
            ),
        )
        .col(
            "instance_scene_from_object",
            Col::ListFlatF64(
                scenes
                    .iter()
                    .map(|s| {
                        s.scene
                            .instances
                            .iter()
                            .flat_map(|i| pose7(&i.scene_from_object))
                            .collect()
                    })
                    .collect(),
            ),
        )
        .col(
            "instance_visible_fraction",
            Col::ListF32(scenes.iter().map(|s| s.visible_fraction.clone()).collect()),
        )
        .col(
            "instance_points",
            Col::ListU32(scenes.iter().map(|s| s.instance_points.clone()).collect()),
        )
        .col(
            "camera_intrinsics",
            Col::ListFlatF64(
                scenes
                    .iter()
                    .map(|s| {
                        s.cameras
                            .iter()
                            .flat_map(|c| {
                                let k = c.intrinsics;
                                [k.fx, k.fy, k.cx, k.cy, k.width as f64, k.height as f64]
                            })
                            .collect()
                    })
                    .collect(),
            ),
        )
        .col(
            "camera_scene_from_camera",
            Col::ListFlatF64(
                scenes
                    .iter()
                    .map(|s| {
                        s.cameras
                            .iter()
                            .flat_map(|c| pose7(&c.scene_from_camera))
                            .collect()
                    })
                    .collect(),
            ),
        )
        .col(
            "cloud_points",
            Col::ListFlatF32(
                scenes
                    .iter()
                    .map(|s| s.cloud.points.iter().flatten().copied().collect())
                    .collect(),
            ),
        )
        .col(
            "cloud_normals",
            Col::ListFlatF32(
                scenes
                    .iter()
                    .map(|s| s.cloud.normals.iter().flatten().copied().collect())
                    .collect(),
            ),
        )
        .col(
            "cloud_instance",
            Col::ListU16(scenes.iter().map(|s| s.cloud.instance.clone()).collect()),
        )
        .col(
            "cloud_view",
            Col::ListU8(scenes.iter().map(|s| s.cloud.view.clone()).collect()),
        )
        .col(
            "raw_points",
            Col::U32(scenes.iter().map(|s| s.raw_points).collect()),
        )
        .col("settle_steps", st(&|x| x.steps))
        .col("settle_final_steps", st(&|x| x.final_steps))
        .col("settle_hit_cap", st(&|x| x.hit_cap))
        .col("settle_replaced", st(&|x| x.replaced))
        .col("settle_rejected_poses", st(&|x| x.rejected_poses))
        .col(
            "settle_final_max_speed_m_s",
            Col::F64(scenes.iter().map(|s| s.scene.stats.final_max_speed_m_s).collect()),
        )
        .col(
            "rest_drift_m",
            Col::F64(scenes.iter().map(|s| s.scene.stats.rest_drift_m).collect()),
        )
        .col(
            "rest_drift_rad",
            Col::F64(scenes.iter().map(|s| s.scene.stats.rest_drift_rad).collect()),
        )
        .col("rest_resettles", st(&|x| x.rest_resettles))
        .col("settle_respawns", st(&|x| x.respawns))
        .col(
            "rest_penetration_m",
            Col::F64(scenes.iter().map(|s| s.scene.stats.rest_penetration_m).collect()),
        )
        .col(
            "rest_table_penetration_m",
            Col::F64(
                scenes
                    .iter()
                    .map(|s| s.scene.stats.rest_table_penetration_m)
                    .collect(),
            ),
        )
}

/// Rows of the `scene_grasps` table.
pub fn scene_grasps(scenes: &[&SceneOutput], object_ids: &[String], hand_names: &[String]) -> Rows {
    let all: Vec<(&SceneOutput, &crate::scene::SceneGrasp)> = scenes
        .iter()
        .flat_map(|s| s.grasps.iter().map(move |g| (*s, g)))
        .collect();
    let f = |f: &dyn Fn(&crate::scene::SceneGrasp) -> f64| Col::F64(all.iter().map(|(_, g)| f(g)).collect());
    Rows::new()
        .col(
            "scene_id",
            Col::U64(all.iter().map(|(s, _)| s.scene.index).collect()),
        )
        .col(
            "instance",
            Col::U16(all.iter().map(|(_, g)| g.instance).collect()),
        )
        .col(
            "object_id",
            Col::Str(
                all.iter()
                    .map(|(s, g)| object_ids[s.scene.instances[g.instance as usize - 1].object].clone())
                    .collect(),
            ),
        )
        .col(
            "grasp_id",
            Col::U64(all.iter().map(|(_, g)| g.grasp_id).collect()),
        )
        .col(
            "hand",
            Col::Str(all.iter().map(|(_, g)| hand_names[g.hand].clone()).collect()),
        )
        .col(
            "scene_from_wrist",
            Col::FlatF64(all.iter().flat_map(|(_, g)| pose7(&g.scene_from_wrist)).collect()),
        )
        .col("q2_penetration_m", f(&|g| g.label.q2.grasp.penetration_m))
        .col("q2_clearance_m", f(&|g| g.label.q2.grasp.clearance_m))
        .col(
            "pregrasp_penetration_m",
            f(&|g| g.label.q2.pregrasp.penetration_m),
        )
        .col("pregrasp_clearance_m", f(&|g| g.label.q2.pregrasp.clearance_m))
        .col(
            "approach_penetration_m",
            f(&|g| g.label.q2.approach_penetration_m),
        )
        .col(
            "approach_min_clearance_m",
            f(&|g| g.label.q2.approach_min_clearance_m),
        )
        .col("approach_min_at", f(&|g| g.label.q2.approach_min_at))
        .col("squeeze_penetration_m", f(&|g| g.label.q2.squeeze.penetration_m))
        .col(
            "lift_checked",
            Col::Bool(all.iter().map(|(_, g)| g.lift.is_some()).collect()),
        )
        .col(
            "lift_success",
            Col::Bool(
                all.iter()
                    .map(|(_, g)| g.lift.is_some_and(|l| l.success))
                    .collect(),
            ),
        )
        .col(
            "lift_rejected",
            Col::Bool(
                all.iter()
                    .map(|(_, g)| g.lift.is_some_and(|l| l.rejected))
                    .collect(),
            ),
        )
        .col("lift_rise_m", f(&|g| g.lift.map_or(f64::NAN, |l| l.rise_m)))
        .col(
            "lift_carry_error_m",
            f(&|g| g.lift.map_or(f64::NAN, |l| l.carry_error_m)),
        )
        .col(
            "lift_other_displacement_m",
            f(&|g| g.lift.map_or(f64::NAN, |l| l.other_displacement_m)),
        )
        .col(
            "holds_against_gravity",
            Col::Bool(all.iter().map(|(_, g)| g.label.holds_against_gravity).collect()),
        )
        .col("neighbour_contact_up", f(&|g| g.label.neighbour_contact_up))
        .col(
            "collides",
            Col::Bool(all.iter().map(|(_, g)| g.label.collides).collect()),
        )
        .col("class", Col::U8(all.iter().map(|(_, g)| g.label.class).collect()))
}
