//! Unit records and the run folder: a unit is done when its record `.dexfarm/units/KIND-u.json`
//! exists and its files match it; the folder's run file `.dexfarm/run.json` holds the run key
//! and the settings it was claimed with. Resume and `merge` read both.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{inputs, FarmJob, FarmSettings, FarmSummary};
use crate::assets::object_db::ItemFailure;
use crate::io::columns::{sha256_hex, write_atomic, FileRecord};

/// A finished unit: its files, failures, item count and wall time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitRecord {
    /// `objects` or `scenes`.
    pub kind: String,
    /// Unit index.
    pub unit: u32,
    /// Run key it was made with.
    pub run_key: String,
    /// Files written (relative paths).
    pub files: Vec<FileRecord>,
    /// Items that failed.
    pub failures: Vec<ItemFailure>,
    /// Items done (objects prepared or scenes built).
    pub items: u64,
    /// Rows per table.
    pub rows: std::collections::BTreeMap<String, u64>,
    /// Wall time per part, s.
    pub seconds: std::collections::BTreeMap<String, f64>,
}

const STATE: &str = ".dexfarm";

pub(super) fn unit_record_path(out: &Path, kind: &str, unit: u32) -> PathBuf {
    out.join(STATE).join("units").join(format!("{kind}-{unit:05}.json"))
}

/// Read a unit record if it exists and all its files are present with the recorded checksums.
pub(super) fn done_unit(out: &Path, kind: &str, unit: u32, run_key: &str) -> Option<UnitRecord> {
    let text = std::fs::read_to_string(unit_record_path(out, kind, unit)).ok()?;
    let rec: UnitRecord = serde_json::from_str(&text).ok()?;
    if rec.run_key != run_key {
        return None;
    }
    for f in &rec.files {
        let bytes = std::fs::read(out.join(&f.path)).ok()?;
        if bytes.len() as u64 != f.bytes || sha256_hex(&bytes) != f.sha256 {
            return None;
        }
    }
    Some(rec)
}

/// The units that have a record in `out`, per kind, as index ranges: `objects 0–3, 5; scenes 0`
/// (`none` when there is none).
pub fn made_units(out: &Path) -> String {
    let mut by_kind: std::collections::BTreeMap<String, Vec<u32>> = std::collections::BTreeMap::new();
    for e in std::fs::read_dir(out.join(STATE).join("units")).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some((kind, rest)) = name.strip_suffix(".json").and_then(|n| n.rsplit_once('-')) else { continue };
        if let Ok(u) = rest.parse::<u32>() {
            by_kind.entry(kind.to_string()).or_default().push(u);
        }
    }
    let mut parts = Vec::new();
    for (kind, mut us) in by_kind {
        us.sort_unstable();
        let mut ranges: Vec<(u32, u32)> = Vec::new();
        for u in us {
            match ranges.last_mut() {
                Some(r) if r.1 + 1 == u => r.1 = u,
                _ => ranges.push((u, u)),
            }
        }
        let text: Vec<String> = ranges.iter().map(|&(a, b)| if a == b { a.to_string() } else { format!("{a}–{b}") }).collect();
        parts.push(format!("{kind} {}", text.join(", ")));
    }
    if parts.is_empty() { "none".into() } else { parts.join("; ") }
}

pub(super) fn write_unit_record(out: &Path, rec: &UnitRecord) -> Result<()> {
    let rel = format!("{STATE}/units/{}-{:05}.json", rec.kind, rec.unit);
    write_atomic(out, &rel, serde_json::to_string_pretty(rec)?.as_bytes(), 0)?;
    Ok(())
}

/// The run-state file: settings and run key. Refuses a folder made with other settings unless
/// `overwrite`, in which case the old dataset is removed first.
pub(super) fn claim_folder(out: &Path, settings: &FarmSettings, overwrite: bool) -> Result<()> {
    let key = settings.run_key();
    let run = out.join(STATE).join("run.json");
    if let Ok(text) = std::fs::read_to_string(&run) {
        let old: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not a run file", run.display()))?;
        if old["run_key"].as_str() != Some(key.as_str()) {
            if !overwrite {
                bail!(
                    "{} holds a dataset made with other settings (run key {} ≠ {}: {}; units made under the old key: {}); use another --out, the same settings, or --overwrite to replace it",
                    out.display(),
                    old["run_key"].as_str().unwrap_or("?"),
                    key,
                    inputs::explain_change(&old["settings"], &serde_json::to_value(settings)?, 6),
                    made_units(out)
                );
            }
            remove_dataset(out)?;
        }
    } else if out.is_dir() && has_dataset_files(out) {
        if !overwrite {
            bail!("{} is not empty and holds no dexfarm run state; use another --out or --overwrite", out.display());
        }
        remove_dataset(out)?;
    }
    let v = serde_json::json!({ "run_key": key, "settings": settings });
    write_atomic(out, &format!("{STATE}/run.json"), serde_json::to_string_pretty(&v)?.as_bytes(), 0)?;
    Ok(())
}

const DATASET_ENTRIES: [&str; 10] = ["objects", "grasps", "scenes", "scene_grasps", "mcap", "meshes", "hands", "manifest.json", "failures.jsonl", STATE];

/// Whether the folder holds dataset files (other things — logs, caches, reports — are fine).
fn has_dataset_files(out: &Path) -> bool {
    DATASET_ENTRIES.iter().filter(|e| **e != STATE).any(|e| out.join(e).exists())
}

fn remove_dataset(out: &Path) -> Result<()> {
    for e in DATASET_ENTRIES {
        let p = out.join(e);
        if p.is_dir() {
            std::fs::remove_dir_all(&p).with_context(|| format!("removing {}", p.display()))?;
        } else if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    Ok(())
}

/// Split `units` of `kind` into done ones (counted, their items ticked) and pending ones.
pub(super) fn pending_units(job: &FarmJob, kind: &str, units: &[u32], key: &str, summary: &mut FarmSummary) -> Vec<u32> {
    let mut pending = Vec::new();
    for &u in units {
        match done_unit(&job.out, kind, u, key) {
            Some(rec) => {
                summary.units_skipped += 1;
                summary.failures += rec.failures.len() as u64;
                for _ in 0..rec.items {
                    job.progress.tick(false);
                }
            }
            None => pending.push(u),
        }
    }
    pending
}

/// Run the pending units side by side (each is also parallel inside), so one unit's writing
/// overlaps another's computing; each writes only its own files, then its record.
pub(super) fn run_pending(job: &FarmJob, pending: &[u32], summary: &mut FarmSummary, run_unit: impl Fn(u32) -> Result<UnitRecord> + Sync) -> Result<()> {
    let recs: Vec<Result<UnitRecord>> = pending
        .par_iter()
        .map(|&u| {
            let rec = run_unit(u)?;
            write_unit_record(&job.out, &rec)?;
            Ok(rec)
        })
        .collect();
    for r in recs {
        summary.failures += r?.failures.len() as u64;
        summary.units_run += 1;
    }
    Ok(())
}

pub(super) fn panic_message(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_else(|| "panic".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn made_units_lists_index_ranges_per_kind() {
        let tmp = tempfile::tempdir().expect("tmp");
        assert_eq!(made_units(tmp.path()), "none");
        let dir = tmp.path().join(STATE).join("units");
        std::fs::create_dir_all(&dir).expect("dir");
        for name in ["objects-00000.json", "objects-00001.json", "objects-00002.json", "objects-00003.json", "objects-00005.json", "scenes-00000.json", "notes.txt"] {
            std::fs::write(dir.join(name), "{}").expect("write");
        }
        assert_eq!(made_units(tmp.path()), "objects 0–3, 5; scenes 0");
    }
}
