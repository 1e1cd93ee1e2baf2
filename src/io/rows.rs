//! Domain values → table rows (the `objects`, `hands`, `grasps`, `scenes` and `scene_grasps`
//! tables of `io::schema`).
//!
//! (Over 600 lines: one builder per table, each column named beside the value it takes, in the
//! schema's order; rustfmt lays every column out on several lines.)

use crate::assets::object_db::PreparedObject;
use crate::grasp::synth::Grasp;
use crate::hand::HandModel;
use crate::io::columns::{Col, Rows};
use crate::io::schema::col;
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
            col::objects::OBJECT_ID,
            Col::Str(objs.iter().map(|o| o.entry.name.clone()).collect()),
        )
        .col(
            col::objects::OBJECT_KEY,
            Col::Str(objs.iter().map(|o| o.key.clone()).collect()),
        )
        .col(
            col::objects::CATEGORY,
            Col::Str(objs.iter().map(|o| o.entry.category.clone()).collect()),
        )
        .col(
            col::objects::SPLIT,
            Col::Str(
                objs.iter()
                    .map(|o| split.object(&o.entry.name, &o.entry.category).name().to_string())
                    .collect(),
            ),
        )
        .col(
            col::objects::CATEGORY_SPLIT,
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
            col::objects::SOURCE,
            Col::Str(objs.iter().map(|o| o.entry.source_description()).collect()),
        )
        .col(
            col::objects::SCALE,
            Col::F64(objs.iter().map(|o| o.entry.scale).collect()),
        )
        .col(
            col::objects::OBJECT_FROM_SOURCE,
            Col::FlatF64(objs.iter().flat_map(|o| pose7(&o.object_from_source)).collect()),
        )
        .col(
            col::objects::MASS_KG,
            Col::F64(objs.iter().map(|o| o.mass.mass_kg).collect()),
        )
        .col(
            col::objects::DENSITY_KG_M3,
            Col::F64(vec![density_kg_m3; objs.len()]),
        )
        .col(
            col::objects::COM_M,
            Col::FlatF64(
                objs.iter()
                    .flat_map(|o| [o.mass.com.x, o.mass.com.y, o.mass.com.z])
                    .collect(),
            ),
        )
        .col(
            col::objects::EXTENTS_M,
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
            col::objects::WATERTIGHT,
            Col::Bool(objs.iter().map(|o| o.watertight).collect()),
        )
        .col(
            col::objects::CONVEX_PARTS,
            Col::U32(objs.iter().map(|o| o.convex_parts.len() as u32).collect()),
        )
        .col(
            col::objects::POINTS,
            Col::FlatF32(flat3(
                objs.iter()
                    .flat_map(|o| o.cloud.points.iter().map(|p| [p.x, p.y, p.z])),
            )),
        )
        .col(
            col::objects::NORMALS,
            Col::FlatF32(flat3(
                objs.iter()
                    .flat_map(|o| o.cloud.normals.iter().map(|p| [p.x, p.y, p.z])),
            )),
        )
        .col(
            col::objects::PART_LABELS,
            Col::FlatU8(
                objs.iter()
                    .flat_map(|o| o.cloud.parts.iter().map(|p| *p as u8))
                    .collect(),
            ),
        )
        .col(
            col::objects::MESH_PATH,
            Col::Str(objs.iter().map(|o| mesh_path(&o.entry.name)).collect()),
        )
        .col(
            col::objects::CONVEX_PATH,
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
        .col(
            col::hands::HAND,
            Col::Str(hands.iter().map(|h| h.name.clone()).collect()),
        )
        .col(
            col::hands::DOF,
            Col::U32(hands.iter().map(|h| h.dof() as u32).collect()),
        )
        .col(
            col::hands::JOINT_NAMES,
            Col::ListStr(hands.iter().map(|h| h.joint_names()).collect()),
        )
        .col(
            col::hands::JOINT_LOWER,
            Col::ListF64(limits.iter().map(|l| l.0.clone()).collect()),
        )
        .col(
            col::hands::JOINT_UPPER,
            Col::ListF64(limits.iter().map(|l| l.1.clone()).collect()),
        )
        .col(
            col::hands::OPEN_POSE,
            Col::ListF64(hands.iter().map(|h| h.open_pose.clone()).collect()),
        )
        .col(
            col::hands::FINGER_ROLES,
            Col::ListStr(
                hands
                    .iter()
                    .map(|h| h.fingers.iter().map(|f| f.role.name().to_string()).collect())
                    .collect(),
            ),
        )
        .col(
            col::hands::FINGER_CLASSES,
            Col::ListU8(
                hands
                    .iter()
                    .map(|h| h.fingers.iter().map(|f| f.role.class()).collect())
                    .collect(),
            ),
        )
        .col(
            col::hands::APPROACH_WRIST,
            Col::FlatF64(
                hands
                    .iter()
                    .flat_map(|h| [h.approach_wrist.x, h.approach_wrist.y, h.approach_wrist.z])
                    .collect(),
            ),
        )
        .col(col::hands::URDF_PATH, Col::Str(urdf_paths.to_vec()))
        .col(col::hands::SIDECAR_PATH, Col::Str(sidecar_paths.to_vec()))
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
        .col(
            col::grasps::GRASP_ID,
            Col::U64(rows.iter().map(|r| r.grasp_id).collect()),
        )
        .col(
            col::grasps::OBJECT_ID,
            Col::Str(rows.iter().map(|r| r.object_id.to_string()).collect()),
        )
        .col(
            col::grasps::HAND,
            Col::Str(rows.iter().map(|r| r.hand.to_string()).collect()),
        )
        .col(
            col::grasps::GRASP_INDEX,
            Col::U32(rows.iter().map(|r| r.grasp.index).collect()),
        )
        .col(
            col::grasps::OBJECT_FROM_WRIST,
            Col::FlatF64(
                rows.iter()
                    .flat_map(|r| pose7(&r.grasp.object_from_wrist))
                    .collect(),
            ),
        )
        .col(
            col::grasps::Q,
            Col::ListF64(rows.iter().map(|r| r.grasp.q.clone()).collect()),
        )
        .col(
            col::grasps::PREGRASP_OBJECT_FROM_WRIST,
            Col::FlatF64(
                rows.iter()
                    .flat_map(|r| pose7(&r.grasp.pregrasp_object_from_wrist))
                    .collect(),
            ),
        )
        .col(
            col::grasps::PREGRASP_Q,
            Col::ListF64(rows.iter().map(|r| r.grasp.pregrasp_q.clone()).collect()),
        )
        .col(
            col::grasps::SQUEEZE_Q,
            Col::ListF64(rows.iter().map(|r| r.grasp.squeeze_q.clone()).collect()),
        )
        .col(
            col::grasps::APPROACH_CLEAR,
            Col::Bool(rows.iter().map(|r| r.grasp.approach.clear).collect()),
        )
        .col(
            col::grasps::PREGRASP_CLEARANCE_M,
            g(&|x| x.approach.pregrasp_clearance_m),
        )
        .col(
            col::grasps::APPROACH_MIN_CLEARANCE_M,
            g(&|x| x.approach.min_clearance_m),
        )
        .col(col::grasps::APPROACH_MIN_AT, g(&|x| x.approach.min_at))
        .col(
            col::grasps::APPROACH_SELF_PENETRATION_M,
            g(&|x| x.approach.self_overlap_m),
        )
        .col(
            col::grasps::PREGRASP_CANDIDATE,
            Col::U32(rows.iter().map(|r| r.grasp.approach.candidate).collect()),
        )
        .col(
            col::grasps::Q1_SIMULATED,
            Col::Bool(rows.iter().map(|r| q1(r).is_some()).collect()),
        )
        .col(
            col::grasps::Q1,
            Col::F64(rows.iter().map(|r| q1(r).map_or(f64::NAN, |q| q.q1)).collect()),
        )
        .col(
            col::grasps::Q1_PASSED,
            Col::FlatBool(
                rows.iter()
                    .flat_map(|r| q1(r).map(|q| q.passed).unwrap_or([false; 6]))
                    .collect(),
            ),
        )
        .col(
            col::grasps::Q1_DISPLACEMENT_M,
            Col::FlatF64(
                rows.iter()
                    .flat_map(|r| q1(r).map(|q| q.displacement_m).unwrap_or([f64::NAN; 6]))
                    .collect(),
            ),
        )
        .col(
            col::grasps::Q1_ROTATION_RAD,
            Col::FlatF64(
                rows.iter()
                    .flat_map(|r| q1(r).map(|q| q.rotation_rad).unwrap_or([f64::NAN; 6]))
                    .collect(),
            ),
        )
        .col(
            col::grasps::Q1_EXECUTION_DISPLACEMENT_M,
            Col::F64(
                rows.iter()
                    .map(|r| q1(r).map_or(f64::NAN, |q| q.execution_displacement_m))
                    .collect(),
            ),
        )
        .col(
            col::grasps::Q1_EXECUTION_ROTATION_RAD,
            Col::F64(
                rows.iter()
                    .map(|r| q1(r).map_or(f64::NAN, |q| q.execution_rotation_rad))
                    .collect(),
            ),
        )
        .col(
            col::grasps::Q1_TRIALS_RUN,
            Col::U8(rows.iter().map(|r| q1(r).map_or(0, |q| q.trials_run)).collect()),
        )
        .col(col::grasps::EPSILON, g(&|x| x.epsilon))
        .col(col::grasps::PENETRATION_M, g(&|x| x.max_penetration_m))
        .col(col::grasps::SELF_PENETRATION_M, g(&|x| x.self_penetration_m))
        .col(col::grasps::ENERGY, g(&|x| x.energy))
        .col(col::grasps::E_FC, g(&|x| x.terms.fc))
        .col(col::grasps::E_DIS, g(&|x| x.terms.dis))
        .col(col::grasps::E_PEN, g(&|x| x.terms.pen))
        .col(col::grasps::E_SPEN, g(&|x| x.terms.spen))
        .col(col::grasps::E_SELF, g(&|x| x.terms.self_pen))
        .col(col::grasps::E_JOINTS, g(&|x| x.terms.joints))
        .col(
            col::grasps::CONTACT_FINGERS,
            Col::U8(rows.iter().map(|r| r.grasp.contact_fingers).collect()),
        )
        .col(
            col::grasps::PALM_CONTACT,
            Col::Bool(rows.iter().map(|r| r.grasp.palm_contact).collect()),
        )
        .col(
            col::grasps::GRASP_TYPE,
            Col::Str(
                rows.iter()
                    .map(|r| r.grasp.grasp_type.name().to_string())
                    .collect(),
            ),
        )
        .col(
            col::grasps::REQUESTED_TYPE,
            Col::OptStr(
                rows.iter()
                    .map(|r| r.grasp.requested_type.map(|t| t.name().to_string()))
                    .collect(),
            ),
        )
        .col(
            col::grasps::AFFORDANCE,
            Col::Str(
                rows.iter()
                    .map(|r| r.grasp.affordance.name().to_string())
                    .collect(),
            ),
        )
        .col(
            col::grasps::VALID,
            Col::Bool(rows.iter().map(|r| r.grasp.valid).collect()),
        )
        .col(
            col::grasps::ATTEMPTS,
            Col::U32(rows.iter().map(|r| r.grasp.attempts).collect()),
        )
        .col(
            col::grasps::CONTACT_SEMANTIC,
            Col::FlatU8(
                rows.iter()
                    .flat_map(|r| r.grasp.contact_semantic.iter().copied())
                    .collect(),
            ),
        )
        .col(
            col::grasps::CONTACT_PALM,
            Col::FlatBool(
                rows.iter()
                    .flat_map(|r| r.grasp.palm_map.iter().copied())
                    .collect(),
            ),
        )
        .col(
            col::grasps::CONTACT_DISTANCE,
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
            col::scenes::SCENE_ID,
            Col::U64(scenes.iter().map(|s| s.scene.index).collect()),
        )
        .col(col::scenes::SEED, Col::U64(vec![seed; scenes.len()]))
        .col(
            col::scenes::SPLIT,
            Col::Str(
                scenes
                    .iter()
                    .map(|s| split.scene(s.scene.index).name().to_string())
                    .collect(),
            ),
        )
        .col(
            col::scenes::TABLE_SIZE_M,
            Col::FlatF64(scenes.iter().flat_map(|_| table_size_m).collect()),
        )
        .col(
            col::scenes::INSTANCE_OBJECT_ID,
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
            col::scenes::INSTANCE_SCENE_FROM_OBJECT,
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
            col::scenes::INSTANCE_VISIBLE_FRACTION,
            Col::ListF32(scenes.iter().map(|s| s.visible_fraction.clone()).collect()),
        )
        .col(
            col::scenes::INSTANCE_POINTS,
            Col::ListU32(scenes.iter().map(|s| s.instance_points.clone()).collect()),
        )
        .col(
            col::scenes::CAMERA_INTRINSICS,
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
            col::scenes::CAMERA_SCENE_FROM_CAMERA,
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
            col::scenes::CLOUD_POINTS,
            Col::ListFlatF32(
                scenes
                    .iter()
                    .map(|s| s.cloud.points.iter().flatten().copied().collect())
                    .collect(),
            ),
        )
        .col(
            col::scenes::CLOUD_NORMALS,
            Col::ListFlatF32(
                scenes
                    .iter()
                    .map(|s| s.cloud.normals.iter().flatten().copied().collect())
                    .collect(),
            ),
        )
        .col(
            col::scenes::CLOUD_INSTANCE,
            Col::ListU16(scenes.iter().map(|s| s.cloud.instance.clone()).collect()),
        )
        .col(
            col::scenes::CLOUD_VIEW,
            Col::ListU8(scenes.iter().map(|s| s.cloud.view.clone()).collect()),
        )
        .col(
            col::scenes::RAW_POINTS,
            Col::U32(scenes.iter().map(|s| s.raw_points).collect()),
        )
        .col(col::scenes::SETTLE_STEPS, st(&|x| x.steps))
        .col(col::scenes::SETTLE_FINAL_STEPS, st(&|x| x.final_steps))
        .col(col::scenes::SETTLE_HIT_CAP, st(&|x| x.hit_cap))
        .col(col::scenes::SETTLE_REPLACED, st(&|x| x.replaced))
        .col(col::scenes::SETTLE_REJECTED_POSES, st(&|x| x.rejected_poses))
        .col(
            col::scenes::SETTLE_FINAL_MAX_SPEED_M_S,
            Col::F64(scenes.iter().map(|s| s.scene.stats.final_max_speed_m_s).collect()),
        )
        .col(
            col::scenes::REST_DRIFT_M,
            Col::F64(scenes.iter().map(|s| s.scene.stats.rest_drift_m).collect()),
        )
        .col(
            col::scenes::REST_DRIFT_RAD,
            Col::F64(scenes.iter().map(|s| s.scene.stats.rest_drift_rad).collect()),
        )
        .col(col::scenes::REST_RESETTLES, st(&|x| x.rest_resettles))
        .col(col::scenes::SETTLE_RESPAWNS, st(&|x| x.respawns))
        .col(
            col::scenes::REST_PENETRATION_M,
            Col::F64(scenes.iter().map(|s| s.scene.stats.rest_penetration_m).collect()),
        )
        .col(
            col::scenes::REST_TABLE_PENETRATION_M,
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
            col::scene_grasps::SCENE_ID,
            Col::U64(all.iter().map(|(s, _)| s.scene.index).collect()),
        )
        .col(
            col::scene_grasps::INSTANCE,
            Col::U16(all.iter().map(|(_, g)| g.instance).collect()),
        )
        .col(
            col::scene_grasps::OBJECT_ID,
            Col::Str(
                all.iter()
                    .map(|(s, g)| object_ids[s.scene.instances[g.instance as usize - 1].object].clone())
                    .collect(),
            ),
        )
        .col(
            col::scene_grasps::GRASP_ID,
            Col::U64(all.iter().map(|(_, g)| g.grasp_id).collect()),
        )
        .col(
            col::scene_grasps::HAND,
            Col::Str(all.iter().map(|(_, g)| hand_names[g.hand].clone()).collect()),
        )
        .col(
            col::scene_grasps::SCENE_FROM_WRIST,
            Col::FlatF64(all.iter().flat_map(|(_, g)| pose7(&g.scene_from_wrist)).collect()),
        )
        .col(
            col::scene_grasps::Q2_PENETRATION_M,
            f(&|g| g.label.q2.grasp.penetration_m),
        )
        .col(
            col::scene_grasps::Q2_CLEARANCE_M,
            f(&|g| g.label.q2.grasp.clearance_m),
        )
        .col(
            col::scene_grasps::PREGRASP_PENETRATION_M,
            f(&|g| g.label.q2.pregrasp.penetration_m),
        )
        .col(
            col::scene_grasps::PREGRASP_CLEARANCE_M,
            f(&|g| g.label.q2.pregrasp.clearance_m),
        )
        .col(
            col::scene_grasps::APPROACH_PENETRATION_M,
            f(&|g| g.label.q2.approach_penetration_m),
        )
        .col(
            col::scene_grasps::APPROACH_MIN_CLEARANCE_M,
            f(&|g| g.label.q2.approach_min_clearance_m),
        )
        .col(
            col::scene_grasps::APPROACH_MIN_AT,
            f(&|g| g.label.q2.approach_min_at),
        )
        .col(
            col::scene_grasps::SQUEEZE_PENETRATION_M,
            f(&|g| g.label.q2.squeeze.penetration_m),
        )
        .col(
            col::scene_grasps::LIFT_CHECKED,
            Col::Bool(all.iter().map(|(_, g)| g.lift.is_some()).collect()),
        )
        .col(
            col::scene_grasps::LIFT_SUCCESS,
            Col::Bool(
                all.iter()
                    .map(|(_, g)| g.lift.is_some_and(|l| l.success))
                    .collect(),
            ),
        )
        .col(
            col::scene_grasps::LIFT_REJECTED,
            Col::Bool(
                all.iter()
                    .map(|(_, g)| g.lift.is_some_and(|l| l.rejected))
                    .collect(),
            ),
        )
        .col(
            col::scene_grasps::LIFT_RISE_M,
            f(&|g| g.lift.map_or(f64::NAN, |l| l.rise_m)),
        )
        .col(
            col::scene_grasps::LIFT_CARRY_ERROR_M,
            f(&|g| g.lift.map_or(f64::NAN, |l| l.carry_error_m)),
        )
        .col(
            col::scene_grasps::LIFT_OTHER_DISPLACEMENT_M,
            f(&|g| g.lift.map_or(f64::NAN, |l| l.other_displacement_m)),
        )
        .col(
            col::scene_grasps::HOLDS_AGAINST_GRAVITY,
            Col::Bool(all.iter().map(|(_, g)| g.label.holds_against_gravity).collect()),
        )
        .col(
            col::scene_grasps::NEIGHBOUR_CONTACT_UP,
            f(&|g| g.label.neighbour_contact_up),
        )
        .col(
            col::scene_grasps::COLLIDES,
            Col::Bool(all.iter().map(|(_, g)| g.label.collides).collect()),
        )
        .col(
            col::scene_grasps::CLASS,
            Col::U8(all.iter().map(|(_, g)| g.label.class).collect()),
        )
}
