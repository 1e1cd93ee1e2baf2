//! MCAP files that Foxglove opens as they are: JSON messages with Foxglove's well-known schema
//! names (`foxglove.SceneUpdate`, `foxglove.PointCloud`, `foxglove.FrameTransforms`), one scene
//! per second of log time so a user scrubs through the shard's scenes.
//!
//! Topics: `/tf` (scene → camera_k), `/scene` (table, object meshes, and a sample of grasps drawn
//! as the hand's collision primitives coloured by class: red collision, orange negative, green
//! positive; each positive also with its approach, the pregrasp and interpolations on the way
//! to the grasp drawn faint, entities `grasp_K_approach_J`), `/cloud` (the partial cloud with
//! an `instance` field for colouring).
//! Written with the `mcap` crate alone (no Foxglove SDK: its protobuf stack would double our
//! compile time); the JSON schemas below are the subsets of Foxglove's published schemas that we
//! fill.

use std::collections::BTreeMap;
use std::io::Cursor;

use base64::Engine;
use serde_json::{Value, json};

use crate::geometry::mesh::Mesh;
use crate::hand::{HandModel, Shape};
use crate::math::Pose;
use crate::scene::camera::{Camera, PartialCloud};

const VEC3: &str =
    r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUAT: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;
const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}}"#;

fn pose_schema() -> String {
    format!(r#"{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}}}}"#)
}

fn schema_scene_update() -> String {
    let color = r#"{"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}"#;
    let pose = pose_schema();
    let prim = format!(r#"{{"type":"object","properties":{{"pose":{pose},"size":{VEC3},"color":{color}}}}}"#);
    let cyl = format!(
        r#"{{"type":"object","properties":{{"pose":{pose},"size":{VEC3},"bottom_scale":{{"type":"number"}},"top_scale":{{"type":"number"}},"color":{color}}}}}"#
    );
    let tri = format!(
        r#"{{"type":"object","properties":{{"pose":{pose},"points":{{"type":"array","items":{VEC3}}},"color":{color},"colors":{{"type":"array","items":{color}}},"indices":{{"type":"array","items":{{"type":"integer"}}}}}}}}"#
    );
    format!(
        r#"{{"title":"foxglove.SceneUpdate","type":"object","properties":{{"deletions":{{"type":"array","items":{{"type":"object","properties":{{"timestamp":{TIME},"type":{{"type":"integer"}},"id":{{"type":"string"}}}}}}}},"entities":{{"type":"array","items":{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"id":{{"type":"string"}},"lifetime":{TIME},"frame_locked":{{"type":"boolean"}},"metadata":{{"type":"array"}},"arrows":{{"type":"array"}},"cubes":{{"type":"array","items":{prim}}},"spheres":{{"type":"array","items":{prim}}},"cylinders":{{"type":"array","items":{cyl}}},"lines":{{"type":"array"}},"triangles":{{"type":"array","items":{tri}}},"texts":{{"type":"array"}},"models":{{"type":"array"}}}}}}}}}}}}"#
    )
}

fn schema_point_cloud() -> String {
    let pose = pose_schema();
    format!(
        r#"{{"title":"foxglove.PointCloud","type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"pose":{pose},"point_stride":{{"type":"integer"}},"fields":{{"type":"array","items":{{"type":"object","properties":{{"name":{{"type":"string"}},"offset":{{"type":"integer"}},"type":{{"type":"integer"}}}}}}}},"data":{{"type":"string","contentEncoding":"base64"}}}}}}"#
    )
}

fn schema_frame_transforms() -> String {
    format!(
        r#"{{"title":"foxglove.FrameTransforms","type":"object","properties":{{"transforms":{{"type":"array","items":{{"type":"object","properties":{{"timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VEC3},"rotation":{QUAT}}}}}}}}}}}"#
    )
}

fn r4(x: f64) -> f64 {
    (x * 1e5).round() / 1e5
}

fn jpose(p: &Pose) -> Value {
    let t = p.translation.vector;
    let q = p.rotation;
    json!({"position": {"x": r4(t.x), "y": r4(t.y), "z": r4(t.z)}, "orientation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w}})
}

fn color(c: [f64; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

fn stamp(sec: u64) -> Value {
    json!({"sec": sec, "nsec": 0})
}

fn mesh_entity(id: &str, mesh: &Mesh, pose: &Pose, c: [f64; 4], sec: u64) -> Value {
    let points: Vec<Value> = mesh
        .vertices
        .iter()
        .map(|v| json!({"x": r4(v.x), "y": r4(v.y), "z": r4(v.z)}))
        .collect();
    let indices: Vec<u32> = mesh.triangles.iter().flat_map(|t| t.iter().copied()).collect();
    json!({
        "timestamp": stamp(sec), "frame_id": "scene", "id": id, "lifetime": stamp(0), "frame_locked": false, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [], "texts": [], "models": [],
        "triangles": [{"pose": jpose(pose), "points": points, "color": color(c), "colors": [], "indices": indices}],
    })
}

/// The hand's collision primitives at a configuration as a scene entity.
pub fn hand_entity(
    id: &str,
    hand: &HandModel,
    scene_from_wrist: &Pose,
    q: &[f64],
    c: [f64; 4],
    sec: u64,
) -> Value {
    let fk = hand.forward(q);
    let (mut cubes, mut spheres, mut cylinders) = (Vec::new(), Vec::new(), Vec::new());
    for (l, link) in hand.tree.links.iter().enumerate() {
        for col in &link.colliders {
            let p = scene_from_wrist * fk[l] * col.link_from_shape;
            match &col.shape {
                Shape::Box { half } => cubes.push(json!({"pose": jpose(&p), "size": {"x": 2.0 * half.x, "y": 2.0 * half.y, "z": 2.0 * half.z}, "color": color(c)})),
                Shape::Sphere { radius } => spheres.push(json!({"pose": jpose(&p), "size": {"x": 2.0 * radius, "y": 2.0 * radius, "z": 2.0 * radius}, "color": color(c)})),
                Shape::Cylinder { radius, half_length } => cylinders.push(json!({"pose": jpose(&p), "size": {"x": 2.0 * radius, "y": 2.0 * radius, "z": 2.0 * half_length}, "bottom_scale": 1.0, "top_scale": 1.0, "color": color(c)})),
                Shape::Capsule { radius, half_length } => {
                    cylinders.push(json!({"pose": jpose(&p), "size": {"x": 2.0 * radius, "y": 2.0 * radius, "z": 2.0 * half_length}, "bottom_scale": 1.0, "top_scale": 1.0, "color": color(c)}));
                    for s in [-1.0, 1.0] {
                        let e = p * Pose::translation(0.0, 0.0, s * half_length);
                        spheres.push(json!({"pose": jpose(&e), "size": {"x": 2.0 * radius, "y": 2.0 * radius, "z": 2.0 * radius}, "color": color(c)}));
                    }
                }
                // mesh colliders are not drawn (no mesh resource in the view)
                Shape::Mesh(_) => {}
            }
        }
    }
    json!({
        "timestamp": stamp(sec), "frame_id": "scene", "id": id, "lifetime": stamp(0), "frame_locked": false, "metadata": [],
        "arrows": [], "lines": [], "texts": [], "models": [], "triangles": [],
        "cubes": cubes, "spheres": spheres, "cylinders": cylinders,
    })
}

/// A grasp to draw: hand, scene_from_wrist, joints, class.
pub struct DrawnGrasp<'a> {
    /// Hand.
    pub hand: &'a HandModel,
    /// Wrist pose, scene frame.
    pub scene_from_wrist: Pose,
    /// Joints, rad.
    pub q: &'a [f64],
    /// 0 collision, 1 negative, 2 positive.
    pub class: u8,
    /// Configurations of the approach drawn before the grasp, faint (wrist pose scene frame,
    /// joints): the pregrasp and a few interpolations, for the class-2 grasps.
    pub approach: Vec<(Pose, Vec<f64>)>,
}

/// One scene's content for the view.
pub struct SceneView<'a> {
    /// Scene id (log time = scene id + 1 seconds).
    pub scene_id: u64,
    /// Table mesh, scene frame.
    pub table: &'a Mesh,
    /// (object id, mesh in the object frame, scene_from_object).
    pub objects: Vec<(&'a str, &'a Mesh, Pose)>,
    /// Cameras.
    pub cameras: &'a [Camera],
    /// The partial cloud.
    pub cloud: &'a PartialCloud,
    /// A sample of grasps.
    pub grasps: Vec<DrawnGrasp<'a>>,
}

const PALETTE: [[f64; 4]; 8] = [
    [0.12, 0.47, 0.71, 1.0],
    [1.0, 0.5, 0.05, 1.0],
    [0.17, 0.63, 0.17, 1.0],
    [0.58, 0.4, 0.74, 1.0],
    [0.55, 0.34, 0.29, 1.0],
    [0.89, 0.47, 0.76, 1.0],
    [0.74, 0.74, 0.13, 1.0],
    [0.09, 0.75, 0.81, 1.0],
];

/// Write the scenes of one shard as MCAP bytes (zstd chunks). Returns (bytes, messages).
pub fn write_mcap(scenes: &[SceneView]) -> anyhow::Result<(Vec<u8>, u64)> {
    let mut w = mcap::WriteOptions::new()
        .library(format!("dexfarm {}", env!("CARGO_PKG_VERSION")))
        .create(Cursor::new(Vec::new()))?;
    let s_scene = w.add_schema(
        "foxglove.SceneUpdate",
        "jsonschema",
        schema_scene_update().as_bytes(),
    )?;
    let s_cloud = w.add_schema(
        "foxglove.PointCloud",
        "jsonschema",
        schema_point_cloud().as_bytes(),
    )?;
    let s_tf = w.add_schema(
        "foxglove.FrameTransforms",
        "jsonschema",
        schema_frame_transforms().as_bytes(),
    )?;
    let md = BTreeMap::new();
    let c_scene = w.add_channel(s_scene, "/scene", "json", &md)?;
    let c_cloud = w.add_channel(s_cloud, "/cloud", "json", &md)?;
    let c_tf = w.add_channel(s_tf, "/tf", "json", &md)?;
    let mut seq = 0u32;
    let mut msgs = 0u64;
    for sv in scenes {
        let sec = sv.scene_id + 1;
        let t = sec * 1_000_000_000;
        let mut put = |w: &mut mcap::Writer<Cursor<Vec<u8>>>, ch: u16, v: &Value| -> anyhow::Result<()> {
            seq += 1;
            msgs += 1;
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: seq,
                    log_time: t,
                    publish_time: t,
                },
                serde_json::to_string(v)?.as_bytes(),
            )?;
            Ok(())
        };
        let tfs: Vec<Value> = sv
            .cameras
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let p = jpose(&c.scene_from_camera);
                json!({"timestamp": stamp(sec), "parent_frame_id": "scene", "child_frame_id": format!("camera_{k}"), "translation": p["position"], "rotation": p["orientation"]})
            })
            .collect();
        put(&mut w, c_tf, &json!({ "transforms": tfs }))?;
        let mut entities = vec![mesh_entity(
            "table",
            sv.table,
            &Pose::identity(),
            [0.6, 0.6, 0.6, 1.0],
            sec,
        )];
        for (k, (id, mesh, pose)) in sv.objects.iter().enumerate() {
            entities.push(mesh_entity(
                &format!("instance_{}_{id}", k + 1),
                mesh,
                pose,
                PALETTE[k % PALETTE.len()],
                sec,
            ));
        }
        for (k, g) in sv.grasps.iter().enumerate() {
            let c = match g.class {
                0 => [0.85, 0.1, 0.1, 0.6],
                1 => [1.0, 0.6, 0.0, 0.6],
                _ => [0.1, 0.8, 0.2, 0.8],
            };
            entities.push(hand_entity(
                &format!("grasp_{k}"),
                g.hand,
                &g.scene_from_wrist,
                g.q,
                c,
                sec,
            ));
            for (j, (w, q)) in g.approach.iter().enumerate() {
                entities.push(hand_entity(
                    &format!("grasp_{k}_approach_{j}"),
                    g.hand,
                    w,
                    q,
                    [c[0], c[1], c[2], 0.15],
                    sec,
                ));
            }
        }
        put(
            &mut w,
            c_scene,
            &json!({"deletions": [{"timestamp": stamp(sec), "type": 1, "id": ""}], "entities": entities}),
        )?;
        let mut data = Vec::with_capacity(sv.cloud.points.len() * 16);
        for (p, i) in sv.cloud.points.iter().zip(&sv.cloud.instance) {
            for x in p {
                data.extend_from_slice(&x.to_le_bytes());
            }
            data.extend_from_slice(&(*i as f32).to_le_bytes());
        }
        let fields = json!([
            {"name": "x", "offset": 0, "type": 7}, {"name": "y", "offset": 4, "type": 7},
            {"name": "z", "offset": 8, "type": 7}, {"name": "instance", "offset": 12, "type": 7}
        ]);
        put(
            &mut w,
            c_cloud,
            &json!({"timestamp": stamp(sec), "frame_id": "scene", "pose": jpose(&Pose::identity()), "point_stride": 16, "fields": fields, "data": base64::engine::general_purpose::STANDARD.encode(&data)}),
        )?;
    }
    w.finish()?;
    let bytes = w.into_inner().into_inner();
    Ok((bytes, msgs))
}
