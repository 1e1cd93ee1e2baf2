//! Column values → Arrow arrays of the schema's kinds, and atomic, deterministic Parquet files.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, ListArray, StringArray,
    UInt8Array, UInt16Array, UInt32Array, UInt64Array,
};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{DataType, Field};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;
use sha2::{Digest, Sha256};

use super::schema::{Kind, Name, Table};

/// The values of one column, row-major.
#[derive(Clone, Debug)]
pub enum Col {
    /// bool
    Bool(Vec<bool>),
    /// u8
    U8(Vec<u8>),
    /// u16
    U16(Vec<u16>),
    /// u32
    U32(Vec<u32>),
    /// u64
    U64(Vec<u64>),
    /// f32
    F32(Vec<f32>),
    /// f64
    F64(Vec<f64>),
    /// strings
    Str(Vec<String>),
    /// nullable strings
    OptStr(Vec<Option<String>>),
    /// fixed-size lists, flattened (bool)
    FlatBool(Vec<bool>),
    /// fixed-size lists, flattened (u8)
    FlatU8(Vec<u8>),
    /// fixed-size lists, flattened (f32; also point sets, n × 3 per row)
    FlatF32(Vec<f32>),
    /// fixed-size lists, flattened (f64)
    FlatF64(Vec<f64>),
    /// variable lists of f64
    ListF64(Vec<Vec<f64>>),
    /// variable lists of f32
    ListF32(Vec<Vec<f32>>),
    /// variable lists of u8
    ListU8(Vec<Vec<u8>>),
    /// variable lists of u16
    ListU16(Vec<Vec<u16>>),
    /// variable lists of u32
    ListU32(Vec<Vec<u32>>),
    /// variable lists of strings
    ListStr(Vec<Vec<String>>),
    /// variable lists of fixed-size f64 lists, flattened per row
    ListFlatF64(Vec<Vec<f64>>),
    /// variable lists of [x, y, z] f32, flattened per row
    ListFlatF32(Vec<Vec<f32>>),
}

fn item(dt: DataType) -> Arc<Field> {
    Arc::new(Field::new("item", dt, false))
}

fn fixed(values: ArrayRef, n: i32) -> ArrayRef {
    let f = item(values.data_type().clone());
    Arc::new(FixedSizeListArray::new(f, n, values, None))
}

fn list<T>(rows: &[Vec<T>], values: ArrayRef, per_item: usize) -> ArrayRef {
    let f = item(values.data_type().clone());
    let offsets = OffsetBuffer::from_lengths(rows.iter().map(|r| r.len() / per_item));
    Arc::new(ListArray::new(f, offsets, values, None))
}

/// Build the Arrow array of `kind` from `col`; panics when they do not match (a bug).
pub fn to_array(kind: Kind, col: Col) -> ArrayRef {
    match (kind, col) {
        (Kind::Bool, Col::Bool(v)) => Arc::new(BooleanArray::from(v)),
        (Kind::U8, Col::U8(v)) => Arc::new(UInt8Array::from(v)),
        (Kind::U16, Col::U16(v)) => Arc::new(UInt16Array::from(v)),
        (Kind::U32, Col::U32(v)) => Arc::new(UInt32Array::from(v)),
        (Kind::U64, Col::U64(v)) => Arc::new(UInt64Array::from(v)),
        (Kind::F32, Col::F32(v)) => Arc::new(Float32Array::from(v)),
        (Kind::F64, Col::F64(v)) => Arc::new(Float64Array::from(v)),
        (Kind::Str, Col::Str(v)) => Arc::new(StringArray::from(v)),
        (Kind::OptStr, Col::OptStr(v)) => Arc::new(StringArray::from(v)),
        (Kind::FixedF64(n), Col::FlatF64(v)) => fixed(Arc::new(Float64Array::from(v)), n),
        (Kind::FixedBool(n), Col::FlatBool(v)) => fixed(Arc::new(BooleanArray::from(v)), n),
        (Kind::FixedU8(n), Col::FlatU8(v)) => fixed(Arc::new(UInt8Array::from(v)), n),
        (Kind::FixedF32(n), Col::FlatF32(v)) => fixed(Arc::new(Float32Array::from(v)), n),
        (Kind::Points(n), Col::FlatF32(v)) => fixed(fixed(Arc::new(Float32Array::from(v)), 3), n),
        (Kind::ListF64, Col::ListF64(r)) => {
            let v = Arc::new(Float64Array::from(r.concat()));
            list(&r, v, 1)
        }
        (Kind::ListF32, Col::ListF32(r)) => {
            let v = Arc::new(Float32Array::from(r.concat()));
            list(&r, v, 1)
        }
        (Kind::ListU8, Col::ListU8(r)) => {
            let v = Arc::new(UInt8Array::from(r.concat()));
            list(&r, v, 1)
        }
        (Kind::ListU16, Col::ListU16(r)) => {
            let v = Arc::new(UInt16Array::from(r.concat()));
            list(&r, v, 1)
        }
        (Kind::ListU32, Col::ListU32(r)) => {
            let v = Arc::new(UInt32Array::from(r.concat()));
            list(&r, v, 1)
        }
        (Kind::ListStr, Col::ListStr(r)) => {
            let v = Arc::new(StringArray::from(r.concat()));
            list(&r, v, 1)
        }
        (Kind::ListFixedF64(n), Col::ListFlatF64(r)) => {
            let v = fixed(Arc::new(Float64Array::from(r.concat())), n);
            list(&r, v, n as usize)
        }
        (Kind::ListPoints, Col::ListFlatF32(r)) => {
            let v = fixed(Arc::new(Float32Array::from(r.concat())), 3);
            list(&r, v, 3)
        }
        (k, _) => panic!("column kind {k:?} does not match the values given (a bug in farm::rows)"),
    }
}

/// A table's rows as named columns (in any order; every schema column must be present).
pub struct Rows {
    cols: Vec<(&'static str, Col)>,
}

impl Rows {
    /// Empty.
    pub fn new() -> Self {
        Self { cols: Vec::new() }
    }
    /// Add the schema column `name` (`io::col::<table>::<COLUMN>`).
    pub fn col(mut self, name: Name, c: Col) -> Self {
        self.cols.push((name.as_str(), c));
        self
    }
    /// Add a column of a table defined outside the schema (the learning crate's outputs) by the
    /// name its own definition gives; [`Self::batch`] checks it against that definition.
    pub fn col_of_own_table(mut self, name: &'static str, c: Col) -> Self {
        self.cols.push((name, c));
        self
    }
    /// The record batch of `table`.
    pub fn batch(mut self, table: &Table) -> anyhow::Result<RecordBatch> {
        let mut arrays = Vec::with_capacity(table.columns.len());
        for c in &table.columns {
            let k = self
                .cols
                .iter()
                .position(|(n, _)| *n == c.name)
                .ok_or_else(|| anyhow::anyhow!("table {}: column {} missing", table.name, c.name))?;
            let (_, col) = self.cols.swap_remove(k);
            arrays.push(to_array(c.kind, col));
        }
        if let Some((n, _)) = self.cols.first() {
            anyhow::bail!("table {}: column {n} is not in the schema", table.name);
        }
        Ok(RecordBatch::try_new(table.schema(), arrays)?)
    }
}

impl Default for Rows {
    fn default() -> Self {
        Self::new()
    }
}

/// A file written: its path relative to the dataset, rows, bytes and sha256.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FileRecord {
    /// Path relative to the dataset folder (forward slashes).
    pub path: String,
    /// Rows (Parquet) or messages (MCAP); 0 for other files.
    pub rows: u64,
    /// Size, bytes.
    pub bytes: u64,
    /// Hex sha256 of the content.
    pub sha256: String,
}

/// Hex sha256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Folder (below the dataset) of files being written.
pub const TMP_DIR: &str = ".dexfarm/tmp";

fn host_tag() -> String {
    let h = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::env::var("HOSTNAME"))
        .unwrap_or_default();
    h.trim()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '-')
        .collect()
}

/// Write `bytes` to `dir/rel` atomically: a temporary file in `dir/.dexfarm/tmp` (named by
/// host, process and a counter, so tasks on several machines never collide), fsync, rename.
/// A crash leaves either the old file, the new one, or a temporary file that is never read.
pub fn write_atomic(dir: &Path, rel: &str, bytes: &[u8], rows: u64) -> anyhow::Result<FileRecord> {
    use anyhow::Context;
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let path = dir.join(rel);
    let parent = path.parent().unwrap_or(dir);
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    let tmp_dir = dir.join(TMP_DIR);
    std::fs::create_dir_all(&tmp_dir).with_context(|| format!("creating {}", tmp_dir.display()))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = tmp_dir.join(format!(
        "{}-{}-{}-{name}",
        host_tag(),
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes).with_context(|| {
            format!(
                "writing {} ({} bytes) for {}",
                tmp.display(),
                bytes.len(),
                path.display()
            )
        })?;
        f.sync_all().with_context(|| format!("syncing {}", tmp.display()))
    })();
    if written.is_err() {
        // a full disk: give back what the partial file took (it is never renamed into place)
        let _ = std::fs::remove_file(&tmp);
    }
    written?;
    std::fs::rename(&tmp, &path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(FileRecord {
        path: rel.to_string(),
        rows,
        bytes: bytes.len() as u64,
        sha256: sha256_hex(bytes),
    })
}

/// Remove temporary files left by killed writers (only when no other writer can be running:
/// a single-machine run at its start, or `merge`).
pub fn clean_tmp(dir: &Path) {
    let _ = std::fs::remove_dir_all(dir.join(TMP_DIR));
}

/// Parquet bytes of one batch: zstd level 3, row groups of at most 1024 rows, no timestamps,
/// so the same rows always give the same bytes.
pub fn parquet_bytes(batch: &RecordBatch, kv: &[(&str, String)]) -> anyhow::Result<Vec<u8>> {
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3)?))
        .set_max_row_group_row_count(Some(1024))
        .set_created_by(format!("dexfarm {}", env!("CARGO_PKG_VERSION")))
        // schema version and table name as Parquet key-value metadata, in a fixed order (Arrow's
        // schema metadata is a hash map, whose order would change the bytes from run to run)
        .set_key_value_metadata(Some(
            kv.iter()
                .map(|(k, v)| parquet::file::metadata::KeyValue::new(k.to_string(), v.to_string()))
                .collect(),
        ))
        .build();
    let mut buf = Vec::new();
    let mut w = ArrowWriter::try_new(&mut buf, batch.schema(), Some(props))?;
    w.write(batch)?;
    w.close()?;
    Ok(buf)
}

/// Write `rows` of `table` as Parquet at `dir/rel`, atomically.
pub fn write_parquet(dir: &Path, rel: &str, table: &Table, rows: Rows) -> anyhow::Result<FileRecord> {
    let batch = rows.batch(table)?;
    let n = batch.num_rows() as u64;
    let bytes = parquet_bytes(
        &batch,
        &[
            (
                "dexfarm.schema_version",
                super::schema::SCHEMA_VERSION.to_string(),
            ),
            ("dexfarm.table", table.name.to_string()),
        ],
    )?;
    write_atomic(dir, rel, &bytes, n)
}

/// Read a whole Parquet file (all row groups concatenated), optionally only some columns (by
/// the schema's names, [`crate::io::schema::col`]).
pub fn read_parquet(path: &Path, columns: Option<&[Name]>) -> anyhow::Result<RecordBatch> {
    use anyhow::Context;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let b =
        ParquetRecordBatchReaderBuilder::try_new(f).with_context(|| format!("reading {}", path.display()))?;
    let b = match columns {
        Some(cols) => {
            let schema = b.parquet_schema();
            let idx: Vec<usize> = cols
                .iter()
                .map(|c| {
                    (0..schema.root_schema().get_fields().len())
                        .find(|&i| schema.root_schema().get_fields()[i].name() == c.as_str())
                        .with_context(|| format!("{}: no column {c}", path.display()))
                })
                .collect::<anyhow::Result<_>>()?;
            let mask = parquet::arrow::ProjectionMask::roots(schema, idx);
            b.with_projection(mask)
        }
        None => b,
    };
    let md = b.schema().metadata().clone();
    let reader = b.build()?;
    let schema = Arc::new(
        arrow::record_batch::RecordBatchReader::schema(&reader)
            .as_ref()
            .clone()
            .with_metadata(md),
    );
    let batches: Vec<RecordBatch> = reader
        .collect::<Result<_, _>>()
        .with_context(|| format!("decoding {}", path.display()))?;
    Ok(arrow::compute::concat_batches(&schema, &batches)?)
}

/// Typed access to a batch's columns, by the schema's names ([`crate::io::schema::col`]).
pub struct Cols<'a>(pub &'a RecordBatch);

impl<'a> Cols<'a> {
    fn get<T: 'static>(&self, name: Name) -> anyhow::Result<&'a T> {
        let c = self
            .0
            .column_by_name(name.as_str())
            .ok_or_else(|| anyhow::anyhow!("no column {name}"))?;
        c.as_any()
            .downcast_ref::<T>()
            .ok_or_else(|| anyhow::anyhow!("column {name} has type {}", c.data_type()))
    }
    /// u64 column.
    pub fn u64(&self, name: Name) -> anyhow::Result<&'a [u64]> {
        Ok(self.get::<UInt64Array>(name)?.values())
    }
    /// u32 column.
    pub fn u32(&self, name: Name) -> anyhow::Result<&'a [u32]> {
        Ok(self.get::<UInt32Array>(name)?.values())
    }
    /// u16 column.
    pub fn u16(&self, name: Name) -> anyhow::Result<&'a [u16]> {
        Ok(self.get::<UInt16Array>(name)?.values())
    }
    /// u8 column.
    pub fn u8(&self, name: Name) -> anyhow::Result<&'a [u8]> {
        Ok(self.get::<UInt8Array>(name)?.values())
    }
    /// f64 column.
    pub fn f64(&self, name: Name) -> anyhow::Result<&'a [f64]> {
        Ok(self.get::<Float64Array>(name)?.values())
    }
    /// bool column.
    pub fn bool(&self, name: Name) -> anyhow::Result<Vec<bool>> {
        Ok(self
            .get::<BooleanArray>(name)?
            .iter()
            .map(|b| b.unwrap_or(false))
            .collect())
    }
    /// string column.
    pub fn str(&self, name: Name) -> anyhow::Result<Vec<String>> {
        Ok(self
            .get::<StringArray>(name)?
            .iter()
            .map(|s| s.unwrap_or("").to_string())
            .collect())
    }
    /// Fixed-size list of f64, flattened.
    pub fn fixed_f64(&self, name: Name) -> anyhow::Result<&'a [f64]> {
        let a = self.get::<FixedSizeListArray>(name)?;
        a.values()
            .as_any()
            .downcast_ref::<Float64Array>()
            .map(|v| v.values().as_ref())
            .ok_or_else(|| anyhow::anyhow!("column {name}: not f64 items"))
    }
    /// Fixed-size list of bool, flattened.
    pub fn fixed_bool(&self, name: Name) -> anyhow::Result<Vec<bool>> {
        let a = self.get::<FixedSizeListArray>(name)?;
        let v = a
            .values()
            .as_any()
            .downcast_ref::<BooleanArray>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not bool items"))?;
        Ok(v.iter().map(|b| b.unwrap_or(false)).collect())
    }
    /// Fixed-size list of u8, flattened.
    pub fn fixed_u8(&self, name: Name) -> anyhow::Result<&'a [u8]> {
        let a = self.get::<FixedSizeListArray>(name)?;
        a.values()
            .as_any()
            .downcast_ref::<UInt8Array>()
            .map(|v| v.values().as_ref())
            .ok_or_else(|| anyhow::anyhow!("column {name}: not u8 items"))
    }
    /// Fixed-size list of f32 (or of points), flattened.
    pub fn fixed_f32(&self, name: Name) -> anyhow::Result<&'a [f32]> {
        let a = self.get::<FixedSizeListArray>(name)?;
        let v = a.values();
        if let Some(f) = v.as_any().downcast_ref::<Float32Array>() {
            return Ok(f.values().as_ref());
        }
        let inner = v
            .as_any()
            .downcast_ref::<FixedSizeListArray>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not f32 items"))?;
        inner
            .values()
            .as_any()
            .downcast_ref::<Float32Array>()
            .map(|v| v.values().as_ref())
            .ok_or_else(|| anyhow::anyhow!("column {name}: not f32 points"))
    }
    /// Variable list of f64: row `i`'s values.
    pub fn list_f64(&self, name: Name) -> anyhow::Result<Vec<Vec<f64>>> {
        let a = self.get::<ListArray>(name)?;
        let v = a
            .values()
            .as_any()
            .downcast_ref::<Float64Array>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not f64 items"))?;
        let o = a.value_offsets();
        Ok((0..a.len())
            .map(|i| v.values()[o[i] as usize..o[i + 1] as usize].to_vec())
            .collect())
    }
    /// Variable list of strings.
    pub fn list_str(&self, name: Name) -> anyhow::Result<Vec<Vec<String>>> {
        let a = self.get::<ListArray>(name)?;
        let v = a
            .values()
            .as_any()
            .downcast_ref::<StringArray>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not string items"))?;
        let o = a.value_offsets();
        Ok((0..a.len())
            .map(|i| {
                (o[i] as usize..o[i + 1] as usize)
                    .map(|k| v.value(k).to_string())
                    .collect()
            })
            .collect())
    }
    /// Variable list of fixed-size f64 lists (width `n`), flattened per row.
    pub fn list_fixed_f64(&self, name: Name) -> anyhow::Result<Vec<Vec<f64>>> {
        let a = self.get::<ListArray>(name)?;
        let inner = a
            .values()
            .as_any()
            .downcast_ref::<FixedSizeListArray>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not fixed-size items"))?;
        let n = inner.value_length() as usize;
        let v = inner
            .values()
            .as_any()
            .downcast_ref::<Float64Array>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not f64"))?;
        let o = a.value_offsets();
        Ok((0..a.len())
            .map(|i| v.values()[o[i] as usize * n..o[i + 1] as usize * n].to_vec())
            .collect())
    }
    /// Variable list of points, flattened per row.
    pub fn list_points(&self, name: Name) -> anyhow::Result<Vec<Vec<f32>>> {
        let a = self.get::<ListArray>(name)?;
        let inner = a
            .values()
            .as_any()
            .downcast_ref::<FixedSizeListArray>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not fixed-size items"))?;
        let v = inner
            .values()
            .as_any()
            .downcast_ref::<Float32Array>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not f32"))?;
        let o = a.value_offsets();
        Ok((0..a.len())
            .map(|i| v.values()[o[i] as usize * 3..o[i + 1] as usize * 3].to_vec())
            .collect())
    }
    /// Variable list of u8.
    pub fn list_u8(&self, name: Name) -> anyhow::Result<Vec<Vec<u8>>> {
        let a = self.get::<ListArray>(name)?;
        let v = a
            .values()
            .as_any()
            .downcast_ref::<UInt8Array>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not u8"))?;
        let o = a.value_offsets();
        Ok((0..a.len())
            .map(|i| v.values()[o[i] as usize..o[i + 1] as usize].to_vec())
            .collect())
    }
    /// Variable list of u16.
    pub fn list_u16(&self, name: Name) -> anyhow::Result<Vec<Vec<u16>>> {
        let a = self.get::<ListArray>(name)?;
        let v = a
            .values()
            .as_any()
            .downcast_ref::<UInt16Array>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not u16"))?;
        let o = a.value_offsets();
        Ok((0..a.len())
            .map(|i| v.values()[o[i] as usize..o[i + 1] as usize].to_vec())
            .collect())
    }
    /// Variable list of u32.
    pub fn list_u32(&self, name: Name) -> anyhow::Result<Vec<Vec<u32>>> {
        let a = self.get::<ListArray>(name)?;
        let v = a
            .values()
            .as_any()
            .downcast_ref::<UInt32Array>()
            .ok_or_else(|| anyhow::anyhow!("column {name}: not u32"))?;
        let o = a.value_offsets();
        Ok((0..a.len())
            .map(|i| v.values()[o[i] as usize..o[i + 1] as usize].to_vec())
            .collect())
    }
}
