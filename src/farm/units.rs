//! Unit records and the run folder: a unit is done when its record `.dexfarm/units/KIND-ID.json`
//! exists, was made under the unit's key ([`super::Unit::key`]) and its files match it; the
//! folder's run file `.dexfarm/run.json` holds the folder key and the settings it was claimed
//! with. Resume and `merge` read both.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{FarmJob, FarmSettings, FarmSummary, Plan, Unit, inputs};
use crate::assets::object_db::ItemFailure;
use crate::io::columns::{FileRecord, sha256_hex, write_atomic};

/// A finished unit: its files, failures, item count and wall time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitRecord {
    /// `objects` or `scenes`.
    pub kind: String,
    /// Unit id ([`Unit::id`]).
    pub unit: String,
    /// The unit key it was made under ([`Unit::key`]).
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

fn record_rel(kind: &str, id: &str) -> String {
    format!("{STATE}/units/{kind}-{id}.json")
}

pub(super) fn unit_record_path(out: &Path, unit: &Unit) -> PathBuf {
    out.join(record_rel(unit.kind, &unit.id))
}

/// The unit's record if it exists, whatever key it was made under.
pub(super) fn read_record(out: &Path, unit: &Unit) -> Option<UnitRecord> {
    serde_json::from_str(&std::fs::read_to_string(unit_record_path(out, unit)).ok()?).ok()
}

/// Read a unit record if it exists, was made under the unit's key and all its files are
/// present with the recorded checksums.
pub(super) fn done_unit(out: &Path, unit: &Unit) -> Option<UnitRecord> {
    let rec = read_record(out, unit)?;
    if rec.run_key != unit.key {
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

/// The records in `out`: (kind, id) in name order.
fn records(out: &Path) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = std::fs::read_dir(out.join(STATE).join("units"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let (kind, id) = name.strip_suffix(".json")?.split_once('-')?;
            Some((kind.to_string(), id.to_string()))
        })
        .collect();
    v.sort();
    v
}

/// The units that have a record in `out`, per kind: scene units as index ranges, object units
/// by count and first and last id: `objects 3 (box_000 … mug_001); scenes 0–3, 5` (`none` when
/// there is none).
pub fn made_units(out: &Path) -> String {
    let mut by_kind: std::collections::BTreeMap<String, Vec<u32>> = std::collections::BTreeMap::new();
    let mut named: std::collections::BTreeMap<String, Vec<String>> = std::collections::BTreeMap::new();
    for (kind, id) in records(out) {
        match id.parse::<u32>() {
            Ok(u) if kind == "scenes" => by_kind.entry(kind).or_default().push(u),
            _ => named.entry(kind).or_default().push(id),
        }
    }
    let mut parts = Vec::new();
    for (kind, ids) in named {
        let span = if ids.len() == 1 {
            ids[0].clone()
        } else {
            format!("{} … {}", ids[0], ids[ids.len() - 1])
        };
        parts.push(format!("{kind} {} ({span})", ids.len()));
    }
    for (kind, mut us) in by_kind {
        us.sort_unstable();
        let mut ranges: Vec<(u32, u32)> = Vec::new();
        for u in us {
            match ranges.last_mut() {
                Some(r) if r.1 + 1 == u => r.1 = u,
                _ => ranges.push((u, u)),
            }
        }
        let text: Vec<String> = ranges
            .iter()
            .map(|&(a, b)| {
                if a == b {
                    a.to_string()
                } else {
                    format!("{a}–{b}")
                }
            })
            .collect();
        parts.push(format!("{kind} {}", text.join(", ")));
    }
    if parts.is_empty() {
        "none".into()
    } else {
        parts.join("; ")
    }
}

pub(super) fn write_unit_record(out: &Path, rec: &UnitRecord) -> Result<()> {
    write_atomic(
        out,
        &record_rel(&rec.kind, &rec.unit),
        serde_json::to_string_pretty(rec)?.as_bytes(),
        0,
    )?;
    Ok(())
}

/// The run-state file: the folder key, the run key and the settings. Refuses a folder whose
/// units cannot be kept under `settings` ([`refusal`]) unless `overwrite`, in which case the old
/// dataset is removed first. Objects added or removed since the last claim are no reason: their
/// units are made or dropped; the returned notes say which.
pub(super) fn claim_folder(out: &Path, settings: &FarmSettings, overwrite: bool) -> Result<Vec<String>> {
    let run = out.join(STATE).join("run.json");
    let mut notes = Vec::new();
    if let Ok(text) = std::fs::read_to_string(&run) {
        let old: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}: not a run file", run.display()))?;
        match refusal(&old, settings)? {
            Some(why) if !overwrite => bail!(
                "{} holds a dataset made with other settings or inputs ({why}; units made under the old key: {}); use another --out, the same settings and files, or --overwrite to replace it",
                out.display(),
                made_units(out)
            ),
            Some(_) => remove_dataset(out)?,
            None => {
                notes = inputs::objects_added_or_removed(&old["settings"], &serde_json::to_value(settings)?)
            }
        }
    } else if out.is_dir() && has_dataset_files(out) {
        if !overwrite {
            bail!(
                "{} is not empty and holds no dexfarm run state; use another --out or --overwrite",
                out.display()
            );
        }
        remove_dataset(out)?;
    }
    let v = serde_json::json!({ "folder_key": settings.folder_key(), "run_key": settings.run_key(), "settings": settings });
    write_atomic(
        out,
        &format!("{STATE}/run.json"),
        serde_json::to_string_pretty(&v)?.as_bytes(),
        0,
    )?;
    Ok(notes)
}

/// Why the units of a folder whose run file is `old` cannot be kept under `settings`, if they
/// cannot: another folder key (settings, hands and their files, build: [`FarmSettings::folder_key`])
/// or an object file edited since (an object may come or go; its file may not change under the
/// same name). `None` when they can.
pub fn refusal(old: &serde_json::Value, settings: &FarmSettings) -> Result<Option<String>> {
    let new = serde_json::to_value(settings)?;
    let same_folder = old["folder_key"].as_str() == Some(settings.folder_key().as_str());
    if same_folder && inputs::edited(&old["settings"], &new).is_empty() {
        return Ok(None);
    }
    let why = inputs::explain_change(&old["settings"], &new, 6);
    if same_folder {
        return Ok(Some(why));
    }
    let old_key: String = old["folder_key"]
        .as_str()
        .unwrap_or("unrecorded")
        .chars()
        .take(12)
        .collect();
    Ok(Some(format!(
        "folder key {old_key} ≠ {}: {why}",
        &settings.folder_key()[..12]
    )))
}

const DATASET_ENTRIES: [&str; 10] = [
    "objects",
    "grasps",
    "scenes",
    "scene_grasps",
    "mcap",
    "meshes",
    "hands",
    "manifest.json",
    "failures.jsonl",
    STATE,
];

/// Whether the folder holds dataset files (other things — logs, caches, reports — are fine).
fn has_dataset_files(out: &Path) -> bool {
    DATASET_ENTRIES
        .iter()
        .filter(|e| **e != STATE)
        .any(|e| out.join(e).exists())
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

/// Split `units` into done ones (counted, their items ticked) and pending ones.
pub(super) fn pending_units<'p>(
    job: &FarmJob,
    units: &[&'p Unit],
    summary: &mut FarmSummary,
) -> Vec<&'p Unit> {
    let mut pending = Vec::new();
    for &u in units {
        match done_unit(&job.out, u) {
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
pub(super) fn run_pending(
    job: &FarmJob,
    pending: &[&Unit],
    summary: &mut FarmSummary,
    run_unit: impl Fn(&Unit) -> Result<UnitRecord> + Sync,
) -> Result<()> {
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

/// Remove the records of units that are not in `plan` (an object removed from the database, or
/// one added before the first of a unit, renames or merges units) and their files, except the
/// files a unit of the plan also lists. Returns how many records went.
pub(super) fn drop_stale_units(out: &Path, plan: &Plan, kept: &[UnitRecord]) -> Result<usize> {
    let planned: std::collections::BTreeSet<(&str, &str)> = plan
        .object_units
        .iter()
        .chain(&plan.scene_units)
        .map(|u| (u.kind, u.id.as_str()))
        .collect();
    let keep: std::collections::BTreeSet<&str> = kept
        .iter()
        .flat_map(|r| r.files.iter().map(|f| f.path.as_str()))
        .collect();
    let mut n = 0;
    for (kind, id) in records(out) {
        if planned.contains(&(kind.as_str(), id.as_str())) {
            continue;
        }
        let path = out.join(record_rel(&kind, &id));
        if let Some(rec) = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<UnitRecord>(&t).ok())
        {
            for f in rec.files.iter().filter(|f| !keep.contains(f.path.as_str())) {
                let p = out.join(&f.path);
                if p.exists() {
                    std::fs::remove_file(&p)
                        .with_context(|| format!("removing {} of the stale unit {kind} {id}", p.display()))?;
                }
            }
        }
        std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
        n += 1;
    }
    Ok(n)
}

pub(super) fn panic_message(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "panic".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn made_units_lists_scene_ranges_and_object_ids() {
        let tmp = tempfile::tempdir().expect("tmp");
        assert_eq!(made_units(tmp.path()), "none");
        let dir = tmp.path().join(STATE).join("units");
        std::fs::create_dir_all(&dir).expect("dir");
        for name in [
            "scenes-00000.json",
            "scenes-00001.json",
            "scenes-00002.json",
            "scenes-00003.json",
            "scenes-00005.json",
            "objects-box_000.json",
            "objects-mug-a.json",
            "objects-can_001.json",
            "notes.txt",
        ] {
            std::fs::write(dir.join(name), "{}").expect("write");
        }
        assert_eq!(
            made_units(tmp.path()),
            "objects 3 (box_000 … mug-a); scenes 0–3, 5"
        );
    }
}
