//! Inference: N contact semantic maps for one object, written as Parquet and as an MCAP that
//! Foxglove shows as the object cloud coloured by class.
//!
//! The object is a dataset object id (`--data DIR`), a built-in object id (`mug_003`), or a mesh
//! file (OBJ/STL/PLY), which is prepared like the farm prepares objects (centred, sampled to the
//! canonical cloud).
//!
//! Below it: [`metrics`] (the maps against the ground truth and a class-prior baseline),
//! [`pictures`] (sampled maps on a run's page); above it: [`plan`] (maps → detected grasps →
//! evaluator, `infer eval`), [`judge`] (the farm's labels as the judge), [`table`] (the success
//! table's rows and tests).
//!
//! (Over 600 lines: one command's path from a model to its files — the object, the sampled maps,
//! the two tables' definitions and writers, the MCAP — kept together so the tables and their
//! writers cannot drift apart.)

pub mod cache;
pub mod judge;
pub mod metrics;
pub mod pictures;
pub mod plan;
pub mod suite;
pub mod table;

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

use anyhow::{Context, Result};
use base64::Engine;
use burn::prelude::*;
use dexfarm::assets::{self, Layout, ObjectDbSettings, ObjectEntry, ObjectSource};
use dexfarm::io::{Col, Rows, parquet_bytes, write_atomic};
use dexfarm::io::{Column, Kind, Table};
use serde_json::json;

use crate::data::eval_subset;
use crate::infer::metrics::sample_maps;
use crate::model::cvae::{CLASSES, Cvae};
use crate::train::cvae::TrainConfig;

/// An object cloud to condition on.
pub struct ObjectCloud {
    /// Object id (or the mesh file name).
    pub object_id: String,
    /// Canonical cloud, object frame, m.
    pub points: Vec<[f32; 3]>,
}

/// A user mesh file `p` (given as `object`) as an object-database entry: named by its file
/// stem, category `mesh`, scale 1.
fn mesh_file_entry(object: &str, p: &Path) -> ObjectEntry {
    ObjectEntry {
        name: p
            .file_stem()
            .map_or_else(|| object.to_string(), |s| s.to_string_lossy().into_owned()),
        category: "mesh".into(),
        source: ObjectSource::File {
            path: p.to_path_buf(),
            collision: None,
            layout: Layout::MeshFile,
        },
        scale: 1.0,
    }
}

/// Resolve `--object`: an existing file path, else an id in the dataset (when given), else a
/// built-in object id.
pub fn resolve_object(object: &str, data: Option<&Path>) -> Result<ObjectCloud> {
    let p = Path::new(object);
    if p.is_file() {
        return prepared_cloud(mesh_file_entry(object, p));
    }
    if let Some(d) = data {
        let ds = dexfarm::dataset::Dataset::open(d)?;
        if let Some(o) = ds.objects()?.into_iter().find(|o| o.object_id == object) {
            return Ok(ObjectCloud {
                object_id: o.object_id,
                points: o.points,
            });
        }
    }
    let (entries, _) = assets::discover(&ObjectDbSettings::default());
    let entry = entries.into_iter().find(|e| e.name == object).with_context(|| {
        format!(
            "--object: `{object}` is not a file, {}a built-in object id",
            if data.is_some() {
                "an object of the dataset or "
            } else {
                ""
            }
        )
    })?;
    prepared_cloud(entry)
}

/// Prepare an object as the farm does and take its canonical cloud.
fn prepared_cloud(entry: ObjectEntry) -> Result<ObjectCloud> {
    let prep = assets::prepare(&entry, &ObjectDbSettings::default()).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(ObjectCloud {
        object_id: entry.name,
        points: prep
            .cloud
            .points
            .iter()
            .map(|q| [q.x as f32, q.y as f32, q.z as f32])
            .collect(),
    })
}

/// Generated maps of one object.
pub struct Generated {
    /// Object id.
    pub object_id: String,
    /// The points the maps are on (a subset of the cloud when the model takes fewer), m.
    pub points: Vec<[f32; 3]>,
    /// Indices of `points` in the object's canonical cloud.
    pub cloud_index: Vec<u32>,
    /// Labels per sample.
    pub labels: Vec<Vec<u8>>,
    /// Class probabilities per sample, `[P·6]`.
    pub probs: Vec<Vec<f32>>,
}

/// Generate `n` maps.
pub fn generate(model: &Cvae, cfg: &TrainConfig, obj: &ObjectCloud, n: usize, seed: u64) -> Generated {
    let device = crate::train::compute_device();
    let model = model.valid().to_device(&device);
    let idx = eval_subset(seed, &obj.object_id, obj.points.len(), cfg.model.backbone.points);
    let points: Vec<[f32; 3]> = idx.iter().map(|&i| obj.points[i]).collect();
    let xyz: Vec<f32> = points.iter().flatten().copied().collect();
    let (labels, probs) = sample_maps(&model, cfg, &xyz, n, seed, &device);
    Generated {
        object_id: obj.object_id.clone(),
        points,
        cloud_index: idx.iter().map(|&i| i as u32).collect(),
        labels,
        probs,
    }
}

/// Version of the two tables this crate writes ([`maps_table`], [`grasps_table`]), in every file's
/// Parquet metadata as `dexfarm_learn.table_version` beside `dexfarm.table`; bump on any change
/// of either. (The farm's own tables carry `dexfarm.schema_version`, `dexfarm::io::schema`.)
pub const TABLES_VERSION: u32 = 1;

/// The Parquet metadata of a file of the table `name` of this crate.
fn table_metadata(name: &str) -> [(&'static str, String); 2] {
    [
        ("dexfarm.table", name.to_string()),
        ("dexfarm_learn.table_version", TABLES_VERSION.to_string()),
    ]
}

/// The table `infer cvae` writes: one row per generated map.
pub fn maps_table(p: usize) -> Table {
    let p = p as i32;
    Table {
        name: "generated_maps",
        doc: "One row per generated contact semantic map (CoSe-CVAE samples of one object).",
        columns: vec![
            Column {
                name: "object_id",
                kind: Kind::Str,
                doc: "object",
            },
            Column {
                name: "sample",
                kind: Kind::U32,
                doc: "sample index (z ~ N(0, I) from the seed)",
            },
            Column {
                name: "points",
                kind: Kind::Points(p),
                doc: "object points the map is on, object frame, m",
            },
            Column {
                name: "contact_semantic",
                kind: Kind::FixedU8(p),
                doc: "Ω: class per point (0 none, 1 thumb … 5 little), argmax",
            },
            Column {
                name: "probabilities",
                kind: Kind::FixedF32(p * CLASSES as i32),
                doc: "class probabilities per point, [P][6] flattened",
            },
        ],
    }
}

/// Colour per class: none grey, thumb red, index orange, middle yellow, ring green, little blue.
pub const CLASS_RGB: [[u8; 3]; CLASSES] = [
    [170, 170, 170],
    [228, 26, 28],
    [255, 127, 0],
    [230, 200, 0],
    [77, 175, 74],
    [55, 126, 184],
];

/// The folder of an output path (`.` for a bare name), made if missing, and its file name;
/// `missing` is the error where the path has no file name.
fn out_folder_and_name<'a>(path: &'a Path, missing: &'static str) -> Result<(&'a Path, String)> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().context(missing)?.to_string_lossy().into_owned();
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok((dir, name))
}

/// Write `PREFIX.parquet` and `PREFIX.mcap`.
pub fn write(g: &Generated, prefix: &Path) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    let (dir, stem) = out_folder_and_name(prefix, "--out: needs a file name prefix")?;
    let n = g.labels.len();
    let p = g.points.len();
    let table = maps_table(p);
    let rows = Rows::new()
        .col_of_own_table("object_id", Col::Str(vec![g.object_id.clone(); n]))
        .col_of_own_table("sample", Col::U32((0..n as u32).collect()))
        .col_of_own_table(
            "points",
            Col::FlatF32((0..n).flat_map(|_| g.points.iter().flatten().copied()).collect()),
        )
        .col_of_own_table(
            "contact_semantic",
            Col::FlatU8(g.labels.iter().flatten().copied().collect()),
        )
        .col_of_own_table(
            "probabilities",
            Col::FlatF32(g.probs.iter().flatten().copied().collect()),
        );
    let batch = rows.batch(&table)?;
    let bytes = parquet_bytes(&batch, &table_metadata("generated_maps"))?;
    write_atomic(dir, &format!("{stem}.parquet"), &bytes, n as u64)?;
    // MCAP: one foxglove.PointCloud per sample, one second apart
    let mut w = mcap::WriteOptions::new()
        .library(format!("dexfarm-learn {}", env!("CARGO_PKG_VERSION")))
        .create(Cursor::new(Vec::new()))?;
    let schema = r#"{"title":"foxglove.PointCloud","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"pose":{"type":"object"},"point_stride":{"type":"integer"},"fields":{"type":"array"},"data":{"type":"string","contentEncoding":"base64"}}}"#;
    let sid = w.add_schema("foxglove.PointCloud", "jsonschema", schema.as_bytes())?;
    let ch = w.add_channel(sid, "/contact_map", "json", &BTreeMap::new())?;
    for (s, labels) in g.labels.iter().enumerate() {
        let mut data = Vec::with_capacity(p * 17);
        for (q, &l) in g.points.iter().zip(labels) {
            for x in q {
                data.extend_from_slice(&x.to_le_bytes());
            }
            let c = CLASS_RGB[(l as usize).min(CLASSES - 1)];
            data.extend_from_slice(&[c[0], c[1], c[2], 255, l]);
        }
        let sec = s as u64 + 1;
        let msg = json!({
            "timestamp": {"sec": sec, "nsec": 0}, "frame_id": "object",
            "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "point_stride": 17,
            "fields": [{"name": "x", "offset": 0, "type": 7}, {"name": "y", "offset": 4, "type": 7}, {"name": "z", "offset": 8, "type": 7},
                       {"name": "red", "offset": 12, "type": 1}, {"name": "green", "offset": 13, "type": 1}, {"name": "blue", "offset": 14, "type": 1},
                       {"name": "alpha", "offset": 15, "type": 1}, {"name": "class", "offset": 16, "type": 1}],
            "data": base64::engine::general_purpose::STANDARD.encode(&data),
        });
        let t = sec * 1_000_000_000;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: s as u32 + 1,
                log_time: t,
                publish_time: t,
            },
            serde_json::to_string(&msg)?.as_bytes(),
        )?;
    }
    w.finish()?;
    let mbytes = w.into_inner().into_inner();
    write_atomic(dir, &format!("{stem}.mcap"), &mbytes, n as u64)?;
    Ok((
        dir.join(format!("{stem}.parquet")),
        dir.join(format!("{stem}.mcap")),
    ))
}

/// Prepare `--object` as a mesh the detector can use (a mesh file or a built-in object id; a
/// dataset holds clouds, not meshes).
pub fn resolve_prepared(object: &str) -> Result<dexfarm::assets::PreparedObject> {
    let p = Path::new(object);
    let entry = if p.is_file() {
        mesh_file_entry(object, p)
    } else {
        let (entries, _) = assets::discover(&ObjectDbSettings::default());
        entries.into_iter().find(|e| e.name == object).with_context(|| format!("--object: grasp detection needs the object's mesh, and `{object}` is neither a mesh file nor a built-in object id"))?
    };
    assets::prepare(&entry, &ObjectDbSettings::default()).map_err(|e| anyhow::anyhow!("{e}"))
}

/// A generated map on the model's point subset, carried to every point of `cloud` (object
/// frame, m) by its nearest subset point.
pub fn lift_map(points: &[[f32; 3]], labels: &[u8], cloud: &[dexfarm::math::P3]) -> Vec<u8> {
    let sub: Vec<dexfarm::math::P3> = points
        .iter()
        .map(|p| dexfarm::math::P3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
        .collect();
    cloud
        .iter()
        .map(|q| {
            let (i, _) = sub
                .iter()
                .enumerate()
                .map(|(i, s)| (i, (s - q).norm_squared()))
                .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            labels.get(i).copied().unwrap_or(0)
        })
        .collect()
}

/// One detected grasp per generated map (maps without a finger of the hand are skipped).
pub struct DetectedGrasps {
    /// Hand name.
    pub hand: String,
    /// (sample index, detection).
    pub grasps: Vec<(u32, dexfarm::detect::Detection)>,
}

/// Detect a grasp of `hand` from every generated map (deterministic; no random draws). With
/// `any_finger` (maps of a [`crate::data::MapTarget::Contact`] model) every labelled point is a
/// contact any finger may make. With `prior` (known grasps of this hand and a start count `k`)
/// every map is detected from the prior's starts ([`dexfarm::detect::Starts::Prior`]), with the
/// settings made by [`dexfarm::detect::DetectSettings::for_prior`] (not for `any_finger`
/// maps, which have no finger patches to place a known grasp on).
pub fn detect_grasps(
    g: &Generated,
    obj: &dexfarm::assets::PreparedObject,
    hand: &dexfarm::hand::HandModel,
    settings: dexfarm::detect::DetectSettings,
    any_finger: bool,
    prior: Option<(&dexfarm::detect::WristPrior, usize)>,
) -> DetectedGrasps {
    use dexfarm::detect::{Detector, MapQuery, Starts};
    let prior = prior.filter(|_| !any_finger);
    let settings = if prior.is_some() {
        settings.for_prior()
    } else {
        settings
    };
    let sdf = dexfarm::grasp::ObjectSdf::new(obj);
    let weights = settings.label.weights;
    let det = Detector::new(obj, hand, &sdf, settings);
    let mut energy = dexfarm::grasp::GraspEnergy::new(hand, &sdf, &obj.cloud.points, weights);
    let grasps = g
        .labels
        .iter()
        .enumerate()
        .filter_map(|(s, labels)| {
            let mut omega = lift_map(&g.points, labels, &obj.cloud.points);
            if any_finger {
                for c in &mut omega {
                    if *c > 0 {
                        *c = dexfarm::detect::ANY_FINGER;
                    }
                }
            }
            match prior {
                Some((p, k)) => det.detect(
                    &mut energy,
                    &MapQuery::new(&omega, s as u32).with_starts(Starts::Prior { prior: p, k }),
                ),
                _ => det.detect(&mut energy, &MapQuery::new(&omega, s as u32)),
            }
            .ok()
            .map(|d| (s as u32, d))
        })
        .collect();
    DetectedGrasps {
        hand: hand.name.clone(),
        grasps,
    }
}

/// The table of detected grasps: one row per map that gave a grasp.
pub fn grasps_table() -> Table {
    Table {
        name: "detected_grasps",
        doc: "One row per grasp detected from a generated contact map. Poses are object_from_wrist [x, y, z (m), qx, qy, qz, qw].",
        columns: vec![
            Column {
                name: "object_id",
                kind: Kind::Str,
                doc: "object",
            },
            Column {
                name: "sample",
                kind: Kind::U32,
                doc: "the generated map's sample index",
            },
            Column {
                name: "hand",
                kind: Kind::Str,
                doc: "hand name",
            },
            Column {
                name: "object_from_wrist",
                kind: Kind::FixedF64(7),
                doc: "wrist pose in the object frame",
            },
            Column {
                name: "q",
                kind: Kind::ListF64,
                doc: "actuated joints, rad",
            },
            Column {
                name: "pregrasp_object_from_wrist",
                kind: Kind::FixedF64(7),
                doc: "pre-grasp wrist pose",
            },
            Column {
                name: "pregrasp_q",
                kind: Kind::ListF64,
                doc: "pre-grasp joints, rad",
            },
            Column {
                name: "squeeze_q",
                kind: Kind::ListF64,
                doc: "squeeze joint targets, rad",
            },
            Column {
                name: "map_fingers",
                kind: Kind::U8,
                doc: "finger classes of the map the hand has (bit c − 1)",
            },
            Column {
                name: "contact_fingers",
                kind: Kind::U8,
                doc: "fingers of the detected grasp touching the object (bit c − 1)",
            },
            Column {
                name: "map_iou",
                kind: Kind::F64,
                doc: "mean per-finger IoU of the grasp's Ω against the map",
            },
            Column {
                name: "coverage_rms_m",
                kind: Kind::F64,
                doc: "RMS distance from map points to the nearest point of their finger, m",
            },
            Column {
                name: "max_penetration_m",
                kind: Kind::F64,
                doc: "deepest hand–object penetration, m",
            },
            Column {
                name: "epsilon",
                kind: Kind::F64,
                doc: "Ferrari–Canny ε of the squeezed contacts",
            },
            Column {
                name: "q1",
                kind: Kind::F64,
                doc: "Q1 by simulation (NaN when switched off)",
            },
            Column {
                name: "scene_from_wrist",
                kind: Kind::FixedF64(7),
                doc: "wrist pose in the scene frame (= object_from_wrist for an object alone)",
            },
            Column {
                name: "p_collision",
                kind: Kind::F64,
                doc: "evaluator probability of class 0 (NaN without the evaluator)",
            },
            Column {
                name: "p_negative",
                kind: Kind::F64,
                doc: "evaluator probability of class 1",
            },
            Column {
                name: "p_positive",
                kind: Kind::F64,
                doc: "evaluator probability of class 2",
            },
            Column {
                name: "chosen",
                kind: Kind::Bool,
                doc: "the grasp the plan chose",
            },
        ],
    }
}

/// Scores of detected grasps from a plan: the wrist in the scene frame, evaluator
/// probabilities and the chosen grasp.
pub struct PlanScores {
    /// Per grasp.
    pub scene_from_wrist: Vec<dexfarm::math::Pose>,
    /// Per grasp, when scored.
    pub probs: Vec<Option<[f32; 3]>>,
    /// Index of the chosen grasp.
    pub chosen: Option<usize>,
}

/// Write the detected grasps as `PATH` (Parquet), with a plan's scores when given.
pub fn write_grasps(
    object_id: &str,
    d: &DetectedGrasps,
    scores: Option<&PlanScores>,
    path: &Path,
) -> Result<std::path::PathBuf> {
    let (dir, name) = out_folder_and_name(path, "grasps output needs a file name")?;
    let n = d.grasps.len();
    let gs: Vec<&dexfarm::grasp::Grasp> = d.grasps.iter().map(|(_, x)| &x.grasp).collect();
    let rows = Rows::new()
        .col_of_own_table("object_id", Col::Str(vec![object_id.to_string(); n]))
        .col_of_own_table("sample", Col::U32(d.grasps.iter().map(|(s, _)| *s).collect()))
        .col_of_own_table("hand", Col::Str(vec![d.hand.clone(); n]))
        .col_of_own_table(
            "object_from_wrist",
            Col::FlatF64(
                gs.iter()
                    .flat_map(|g| dexfarm::math::pose7(&g.object_from_wrist))
                    .collect(),
            ),
        )
        .col_of_own_table("q", Col::ListF64(gs.iter().map(|g| g.q.clone()).collect()))
        .col_of_own_table(
            "pregrasp_object_from_wrist",
            Col::FlatF64(
                gs.iter()
                    .flat_map(|g| dexfarm::math::pose7(&g.pregrasp_object_from_wrist))
                    .collect(),
            ),
        )
        .col_of_own_table(
            "pregrasp_q",
            Col::ListF64(gs.iter().map(|g| g.pregrasp_q.clone()).collect()),
        )
        .col_of_own_table(
            "squeeze_q",
            Col::ListF64(gs.iter().map(|g| g.squeeze_q.clone()).collect()),
        )
        .col_of_own_table(
            "map_fingers",
            Col::U8(d.grasps.iter().map(|(_, x)| x.map_fingers.bits()).collect()),
        )
        .col_of_own_table(
            "contact_fingers",
            Col::U8(gs.iter().map(|g| g.contact_fingers).collect()),
        )
        .col_of_own_table(
            "map_iou",
            Col::F64(d.grasps.iter().map(|(_, x)| x.map_iou).collect()),
        )
        .col_of_own_table(
            "coverage_rms_m",
            Col::F64(d.grasps.iter().map(|(_, x)| x.coverage_rms_m).collect()),
        )
        .col_of_own_table(
            "max_penetration_m",
            Col::F64(gs.iter().map(|g| g.max_penetration_m).collect()),
        )
        .col_of_own_table("epsilon", Col::F64(gs.iter().map(|g| g.epsilon).collect()))
        .col_of_own_table(
            "q1",
            Col::F64(gs.iter().map(|g| g.q1.map_or(f64::NAN, |r| r.q1)).collect()),
        )
        .col_of_own_table(
            "scene_from_wrist",
            Col::FlatF64(
                (0..n)
                    .flat_map(|i| {
                        dexfarm::math::pose7(
                            scores.map_or(&gs[i].object_from_wrist, |s| &s.scene_from_wrist[i]),
                        )
                    })
                    .collect(),
            ),
        );
    let prob = |c: usize| {
        Col::F64(
            (0..n)
                .map(|i| {
                    scores
                        .and_then(|s| s.probs[i])
                        .map_or(f64::NAN, |p| f64::from(p[c]))
                })
                .collect(),
        )
    };
    let rows = rows
        .col_of_own_table("p_collision", prob(0))
        .col_of_own_table("p_negative", prob(1))
        .col_of_own_table("p_positive", prob(2))
        .col_of_own_table(
            "chosen",
            Col::Bool(
                (0..n)
                    .map(|i| scores.is_some_and(|s| s.chosen == Some(i)))
                    .collect(),
            ),
        );
    let batch = rows.batch(&grasps_table())?;
    let bytes = parquet_bytes(&batch, &table_metadata("detected_grasps"))?;
    write_atomic(dir, &name, &bytes, n as u64)?;
    Ok(dir.join(name))
}
