//! Inference: N contact semantic maps for one object, written as Parquet and as an MCAP that
//! Foxglove shows as the object cloud coloured by class.
//!
//! The object is a dataset object id (`--data DIR`), a built-in object id (`mug_003`), or a mesh
//! file (OBJ/STL/PLY), which is prepared like the farm prepares objects (centred, sampled to the
//! canonical cloud).

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

use anyhow::{Context, Result};
use base64::Engine;
use burn::prelude::*;
use dexfarm::assets::object_db::{self, Layout, ObjectDbSettings, ObjectEntry, ObjectSource};
use dexfarm::io::columns::{parquet_bytes, write_atomic, Col, Rows};
use dexfarm::io::schema::{Column, Kind, Table};
use serde_json::json;

use crate::cvae::{Cvae, CLASSES};
use crate::data::eval_subset;
use crate::metrics::sample_maps;
use crate::train::TrainConfig;

/// An object cloud to condition on.
pub struct ObjectCloud {
    /// Object id (or the mesh file name).
    pub object_id: String,
    /// Canonical cloud, object frame, m.
    pub points: Vec<[f32; 3]>,
}

/// Resolve `--object`: an existing file path, else an id in the dataset (when given), else a
/// built-in object id.
pub fn resolve_object(object: &str, data: Option<&Path>) -> Result<ObjectCloud> {
    let p = Path::new(object);
    if p.is_file() {
        return prepared_cloud(ObjectEntry {
            name: p.file_stem().map_or_else(|| object.to_string(), |s| s.to_string_lossy().into_owned()),
            category: "mesh".into(),
            source: ObjectSource::File { path: p.to_path_buf(), collision: None, layout: Layout::MeshFile },
            scale: 1.0,
        });
    }
    if let Some(d) = data {
        let ds = dexfarm::farm::reader::Dataset::open(d)?;
        if let Some(o) = ds.objects()?.into_iter().find(|o| o.object_id == object) {
            return Ok(ObjectCloud { object_id: o.object_id, points: o.points });
        }
    }
    let (entries, _) = object_db::discover(&ObjectDbSettings::default());
    let entry = entries.into_iter().find(|e| e.name == object).with_context(|| format!("--object: `{object}` is not a file, {}a built-in object id", if data.is_some() { "an object of the dataset or " } else { "" }))?;
    prepared_cloud(entry)
}

/// Prepare an object as the farm does and take its canonical cloud.
fn prepared_cloud(entry: ObjectEntry) -> Result<ObjectCloud> {
    let prep = object_db::prepare(&entry, &ObjectDbSettings::default()).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(ObjectCloud { object_id: entry.name, points: prep.cloud.points.iter().map(|q| [q.x as f32, q.y as f32, q.z as f32]).collect() })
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
    Generated { object_id: obj.object_id.clone(), points, cloud_index: idx.iter().map(|&i| i as u32).collect(), labels, probs }
}

/// The table `infer cvae` writes: one row per generated map.
pub fn maps_table(p: usize) -> Table {
    let p = p as i32;
    Table {
        name: "generated_maps",
        doc: "One row per generated contact semantic map (CoSe-CVAE samples of one object).",
        columns: vec![
            Column { name: "object_id", kind: Kind::Str, doc: "object" },
            Column { name: "sample", kind: Kind::U32, doc: "sample index (z ~ N(0, I) from the seed)" },
            Column { name: "points", kind: Kind::Points(p), doc: "object points the map is on, object frame, m" },
            Column { name: "contact_semantic", kind: Kind::FixedU8(p), doc: "Ω: class per point (0 none, 1 thumb … 5 little), argmax" },
            Column { name: "probabilities", kind: Kind::FixedF32(p * CLASSES as i32), doc: "class probabilities per point, [P][6] flattened" },
        ],
    }
}

/// Colour per class: none grey, thumb red, index orange, middle yellow, ring green, little blue.
pub const CLASS_RGB: [[u8; 3]; CLASSES] = [[170, 170, 170], [228, 26, 28], [255, 127, 0], [230, 200, 0], [77, 175, 74], [55, 126, 184]];

/// Write `PREFIX.parquet` and `PREFIX.mcap`.
pub fn write(g: &Generated, prefix: &Path) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    let dir = prefix.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let stem = prefix.file_name().context("--out: needs a file name prefix")?.to_string_lossy().into_owned();
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let n = g.labels.len();
    let p = g.points.len();
    let table = maps_table(p);
    let rows = Rows::new()
        .col("object_id", Col::Str(vec![g.object_id.clone(); n]))
        .col("sample", Col::U32((0..n as u32).collect()))
        .col("points", Col::FlatF32((0..n).flat_map(|_| g.points.iter().flatten().copied()).collect()))
        .col("contact_semantic", Col::FlatU8(g.labels.iter().flatten().copied().collect()))
        .col("probabilities", Col::FlatF32(g.probs.iter().flatten().copied().collect()));
    let batch = rows.batch(&table)?;
    let bytes = parquet_bytes(&batch, &[("dexfarm.table", "generated_maps".to_string())])?;
    write_atomic(dir, &format!("{stem}.parquet"), &bytes, n as u64)?;
    // MCAP: one foxglove.PointCloud per sample, one second apart
    let mut w = mcap::WriteOptions::new().library(format!("dexfarm-learn {}", env!("CARGO_PKG_VERSION"))).create(Cursor::new(Vec::new()))?;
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
        w.write_to_known_channel(&mcap::records::MessageHeader { channel_id: ch, sequence: s as u32 + 1, log_time: t, publish_time: t }, serde_json::to_string(&msg)?.as_bytes())?;
    }
    w.finish()?;
    let mbytes = w.into_inner().into_inner();
    write_atomic(dir, &format!("{stem}.mcap"), &mbytes, n as u64)?;
    Ok((dir.join(format!("{stem}.parquet")), dir.join(format!("{stem}.mcap"))))
}
