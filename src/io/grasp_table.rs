//! The interim `grasps.parquet` table written by `synth --grasps-per-object K`: one row per
//! synthesized grasp. Poses are `object_from_wrist` (translation m, quaternion w x y z); joint
//! vectors are rad in the hand's actuated-joint order. zstd-compressed.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow::array::{ArrayRef, BooleanArray, FixedSizeListArray, Float64Array, ListArray, StringArray, UInt32Array, UInt8Array};
use arrow::buffer::NullBuffer;
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;

use crate::grasp::synth::Grasp;
use crate::math::Pose;

/// One row's identity: object name, category and hand.
pub struct RowKey<'a> {
    /// Object name.
    pub object: &'a str,
    /// Object category.
    pub category: &'a str,
    /// Hand name.
    pub hand: &'a str,
}

fn fixed(values: Vec<f64>, n: i32) -> ArrayRef {
    let item = Arc::new(Field::new("item", DataType::Float64, false));
    Arc::new(FixedSizeListArray::new(item, n, Arc::new(Float64Array::from(values)), None))
}

fn list(rows: &[&[f64]]) -> ArrayRef {
    let item = Arc::new(Field::new("item", DataType::Float64, false));
    let offsets = OffsetBuffer::from_lengths(rows.iter().map(|r| r.len()));
    let values = Float64Array::from(rows.iter().flat_map(|r| r.iter().copied()).collect::<Vec<_>>());
    Arc::new(ListArray::new(item, offsets, Arc::new(values), None))
}

fn pose_cols(poses: &[&Pose]) -> (ArrayRef, ArrayRef) {
    let t: Vec<f64> = poses.iter().flat_map(|p| p.translation.vector.iter().copied().collect::<Vec<_>>()).collect();
    let q: Vec<f64> = poses.iter().flat_map(|p| { let q = p.rotation; [q.w, q.i, q.j, q.k] }).collect();
    (fixed(t, 3), fixed(q, 4))
}

/// The table's schema.
pub fn schema() -> Arc<Schema> {
    let f3 = DataType::FixedSizeList(Arc::new(Field::new("item", DataType::Float64, false)), 3);
    let f4 = DataType::FixedSizeList(Arc::new(Field::new("item", DataType::Float64, false)), 4);
    let l = DataType::List(Arc::new(Field::new("item", DataType::Float64, false)));
    let mut fields = vec![
        Field::new("object", DataType::Utf8, false),
        Field::new("category", DataType::Utf8, false),
        Field::new("hand", DataType::Utf8, false),
        Field::new("grasp_index", DataType::UInt32, false),
        Field::new("wrist_translation_m", f3.clone(), false),
        Field::new("wrist_quat_wxyz", f4.clone(), false),
        Field::new("joints_rad", l.clone(), false),
        Field::new("pregrasp_translation_m", f3, false),
        Field::new("pregrasp_quat_wxyz", f4, false),
        Field::new("pregrasp_joints_rad", l.clone(), false),
        Field::new("squeeze_joints_rad", l, false),
    ];
    for n in ["energy", "e_fc", "e_dis_m", "e_pen_m", "e_spen_m", "e_joints_rad", "max_penetration_m", "epsilon"] {
        fields.push(Field::new(n, DataType::Float64, false));
    }
    fields.push(Field::new("q1", DataType::Float64, true));
    fields.push(Field::new("q1_trials_passed", DataType::FixedSizeList(Arc::new(Field::new("item", DataType::Boolean, false)), 6), true));
    fields.push(Field::new("q1_displacement_m", DataType::FixedSizeList(Arc::new(Field::new("item", DataType::Float64, false)), 6), true));
    fields.push(Field::new("valid", DataType::Boolean, false));
    fields.push(Field::new("contact_fingers", DataType::UInt8, false));
    fields.push(Field::new("grasp_type", DataType::Utf8, false));
    fields.push(Field::new("requested_type", DataType::Utf8, true));
    fields.push(Field::new("affordance", DataType::Utf8, false));
    fields.push(Field::new("contact_semantic", DataType::List(Arc::new(Field::new("item", DataType::UInt8, false))), false));
    fields.push(Field::new("palm_contact_map", DataType::List(Arc::new(Field::new("item", DataType::Boolean, false))), false));
    fields.push(Field::new("contact_distance", DataType::List(Arc::new(Field::new("item", DataType::Float32, false))), false));
    fields.push(Field::new("palm_contact", DataType::Boolean, false));
    let mut meta = std::collections::HashMap::new();
    meta.insert("dexfarm.table".to_string(), "grasps-interim".to_string());
    meta.insert("dexfarm.units".to_string(), "m, rad; poses object_from_wrist".to_string());
    Arc::new(Schema::new_with_metadata(fields, meta))
}

/// Write grasps (in the given order) to `path` atomically (temporary file, then rename).
pub fn write(path: &Path, rows: &[(RowKey, &Grasp)]) -> anyhow::Result<()> {
    let sch = schema();
    let g: Vec<&Grasp> = rows.iter().map(|r| r.1).collect();
    let (wt, wq) = pose_cols(&g.iter().map(|g| &g.object_from_wrist).collect::<Vec<_>>());
    let (pt, pq) = pose_cols(&g.iter().map(|g| &g.pregrasp_object_from_wrist).collect::<Vec<_>>());
    let f = |h: fn(&Grasp) -> f64| -> ArrayRef { Arc::new(Float64Array::from(g.iter().map(|x| h(x)).collect::<Vec<_>>())) };
    let cols: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(rows.iter().map(|r| r.0.object).collect::<Vec<_>>())),
        Arc::new(StringArray::from(rows.iter().map(|r| r.0.category).collect::<Vec<_>>())),
        Arc::new(StringArray::from(rows.iter().map(|r| r.0.hand).collect::<Vec<_>>())),
        Arc::new(UInt32Array::from(g.iter().map(|x| x.index).collect::<Vec<_>>())),
        wt,
        wq,
        list(&g.iter().map(|x| x.q.as_slice()).collect::<Vec<_>>()),
        pt,
        pq,
        list(&g.iter().map(|x| x.pregrasp_q.as_slice()).collect::<Vec<_>>()),
        list(&g.iter().map(|x| x.squeeze_q.as_slice()).collect::<Vec<_>>()),
        f(|x| x.energy),
        f(|x| x.terms.fc),
        f(|x| x.terms.dis),
        f(|x| x.terms.pen),
        f(|x| x.terms.spen),
        f(|x| x.terms.joints),
        f(|x| x.max_penetration_m),
        f(|x| x.epsilon),
        Arc::new(Float64Array::from(g.iter().map(|x| x.q1.map(|r| r.q1)).collect::<Vec<_>>())),
        {
            let valid = NullBuffer::from(g.iter().map(|x| x.q1.is_some()).collect::<Vec<_>>());
            let vals = BooleanArray::from(g.iter().flat_map(|x| x.q1.map(|r| r.passed).unwrap_or([false; 6])).collect::<Vec<_>>());
            Arc::new(FixedSizeListArray::new(Arc::new(Field::new("item", DataType::Boolean, false)), 6, Arc::new(vals), Some(valid)))
        },
        {
            let valid = NullBuffer::from(g.iter().map(|x| x.q1.is_some()).collect::<Vec<_>>());
            let vals = Float64Array::from(g.iter().flat_map(|x| x.q1.map(|r| r.displacement_m).unwrap_or([0.0; 6])).collect::<Vec<_>>());
            Arc::new(FixedSizeListArray::new(Arc::new(Field::new("item", DataType::Float64, false)), 6, Arc::new(vals), Some(valid)))
        },
        Arc::new(BooleanArray::from(g.iter().map(|x| x.valid).collect::<Vec<_>>())),
        Arc::new(UInt8Array::from(g.iter().map(|x| x.contact_fingers).collect::<Vec<_>>())),
        Arc::new(StringArray::from(g.iter().map(|x| x.grasp_type.name()).collect::<Vec<_>>())),
        Arc::new(StringArray::from(g.iter().map(|x| x.requested_type.map(|t| t.name())).collect::<Vec<_>>())),
        Arc::new(StringArray::from(g.iter().map(|x| x.affordance.name()).collect::<Vec<_>>())),
        {
            let offsets = OffsetBuffer::from_lengths(g.iter().map(|x| x.contact_semantic.len()));
            let vals = UInt8Array::from(g.iter().flat_map(|x| x.contact_semantic.iter().copied()).collect::<Vec<_>>());
            Arc::new(ListArray::new(Arc::new(Field::new("item", DataType::UInt8, false)), offsets, Arc::new(vals), None))
        },
        {
            let offsets = OffsetBuffer::from_lengths(g.iter().map(|x| x.palm_map.len()));
            let vals = BooleanArray::from(g.iter().flat_map(|x| x.palm_map.iter().copied()).collect::<Vec<_>>());
            Arc::new(ListArray::new(Arc::new(Field::new("item", DataType::Boolean, false)), offsets, Arc::new(vals), None))
        },
        {
            let offsets = OffsetBuffer::from_lengths(g.iter().map(|x| x.contact_distance.len()));
            let vals = arrow::array::Float32Array::from(g.iter().flat_map(|x| x.contact_distance.iter().copied()).collect::<Vec<_>>());
            Arc::new(ListArray::new(Arc::new(Field::new("item", DataType::Float32, false)), offsets, Arc::new(vals), None))
        },
        Arc::new(BooleanArray::from(g.iter().map(|x| x.palm_contact).collect::<Vec<_>>())),
    ];
    let batch = RecordBatch::try_new(sch.clone(), cols)?;
    let tmp = path.with_extension("parquet.tmp");
    let props = WriterProperties::builder().set_compression(Compression::ZSTD(ZstdLevel::try_new(3)?)).build();
    let mut w = ArrowWriter::try_new(File::create(&tmp)?, sch, Some(props))?;
    w.write(&batch)?;
    w.close()?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}
