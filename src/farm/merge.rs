//! Merge: every unit of the plan checked complete under its key, then `hands/` and
//! `failures.jsonl` written, the dataset validated ([`super::FarmJob::check`]) and, when it is
//! valid, `manifest.json` written and the units no longer in the plan dropped.

use std::path::Path;

use anyhow::{Context, Result, bail};

use super::units::{done_unit, drop_stale_units, read_record};
use super::{FarmJob, Manifest, Plan, Stages, Unit};
use crate::assets::object_db::ItemFailure;
use crate::io::columns::{FileRecord, write_atomic, write_parquet};
use crate::io::rows;
use crate::io::schema::{self, SCHEMA_VERSION};

/// Write `hands/` (URDF, sidecar, named mesh files) and `hands/hands.parquet`.
fn write_hands(job: &FarmJob) -> Result<Vec<FileRecord>> {
    let mut files = Vec::new();
    let (mut urdfs, mut sidecars) = (Vec::new(), Vec::new());
    for h in &job.hands {
        let urdf_name = h
            .urdf_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("{}.urdf", h.name));
        let dir = format!("hands/{}", h.name);
        files.push(write_atomic(
            &job.out,
            &format!("{dir}/{urdf_name}"),
            h.urdf_text.as_bytes(),
            0,
        )?);
        // the sidecar names its URDF relative to itself: point it at the copy beside it
        let mut sc: toml::Table = toml::from_str(&h.sidecar_text)
            .with_context(|| format!("{}: re-reading the sidecar", h.sidecar_path.display()))?;
        let same = sc.get("urdf").and_then(|v| v.as_str()) == Some(urdf_name.as_str());
        let text = if same {
            h.sidecar_text.clone()
        } else {
            sc.insert("urdf".into(), toml::Value::String(urdf_name.clone()));
            toml::to_string(&sc)?
        };
        files.push(write_atomic(
            &job.out,
            &format!("{dir}/{}.toml", h.name),
            text.as_bytes(),
            0,
        )?);
        // mesh files the URDF names by a relative path
        let base = h.urdf_path.parent().map(Path::to_path_buf).unwrap_or_default();
        for part in h.urdf_text.split("filename=\"").skip(1) {
            let Some(name) = part.split('"').next() else {
                continue;
            };
            let rel = Path::new(name);
            if rel.is_absolute() || name.contains("://") || name.contains("..") {
                continue;
            }
            if let Ok(bytes) = std::fs::read(base.join(rel)) {
                files.push(write_atomic(&job.out, &format!("{dir}/{name}"), &bytes, 0)?);
            }
        }
        urdfs.push(format!("{dir}/{urdf_name}"));
        sidecars.push(format!("{dir}/{}.toml", h.name));
    }
    files.push(write_parquet(
        &job.out,
        "hands/hands.parquet",
        &schema::table("hands", 0),
        rows::hands(&job.hands, &urdfs, &sidecars),
    )?);
    Ok(files)
}

/// The dataset card of a manifest about to be written ([`crate::io::card`]).
pub fn card(job: &FarmJob, m: &Manifest) -> Result<String> {
    crate::io::card::render(&card_input(&job.out, m)?)
}

/// The card's input for a dataset folder and its manifest.
pub fn card_input<'a>(dir: &'a Path, m: &'a Manifest) -> Result<crate::io::card::CardInput<'a>> {
    Ok(crate::io::card::CardInput {
        dir,
        files: m.files.iter().map(|f| f.path.as_str()).collect(),
        rows: &m.rows,
        seed: m.settings.seed,
        hands: m.settings.hands.clone(),
        settings: serde_json::to_value(&m.settings)?,
        user_meshes: !m.settings.db.user_dirs.is_empty(),
    })
}

/// Merge: check that every unit of the plan is complete with this run key, write `hands/` and
/// `failures.jsonl`, run the job's check, and write `manifest.json` only when it finds no
/// problem, then drop the units no longer in the plan. Returns the manifest and how many units
/// were dropped.
pub fn merge(job: &FarmJob, plan: &Plan, stages: Stages) -> Result<(Manifest, usize)> {
    let s = &job.settings;
    let key = s.run_key();
    let mut recs = Vec::new();
    let mut missing = Vec::new();
    let units: Vec<&Unit> = match stages {
        Stages::Objects => plan.object_units.iter().collect(),
        Stages::Scenes | Stages::All => plan.object_units.iter().chain(&plan.scene_units).collect(),
    };
    for u in &units {
        match done_unit(&job.out, u) {
            Some(r) => recs.push(r),
            None => {
                let why = match read_record(&job.out, u) {
                    None => "missing",
                    Some(r) if r.run_key != u.key => "made with other settings or object files",
                    Some(_) => "files do not match their checksums",
                };
                missing.push(format!("{} unit {} ({why})", u.kind, u.id));
            }
        }
    }
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(8).map(String::as_str).collect();
        let more = if missing.len() > shown.len() {
            format!(" and {} more", missing.len() - shown.len())
        } else {
            String::new()
        };
        bail!(
            "cannot merge {}: {} of {} units are not complete: {}{more}",
            job.out.display(),
            missing.len(),
            units.len(),
            shown.join(", ")
        );
    }
    let mut files: Vec<FileRecord> = recs.iter().flat_map(|r| r.files.clone()).collect();
    files.extend(write_hands(job)?);
    let mut failures: Vec<ItemFailure> = plan.discovery_failures.clone();
    failures.extend(recs.iter().flat_map(|r| r.failures.clone()));
    let mut text = String::new();
    for f in &failures {
        text.push_str(&serde_json::to_string(f)?);
        text.push('\n');
    }
    write_atomic(&job.out, "failures.jsonl", text.as_bytes(), failures.len() as u64)?;
    let mut rows = std::collections::BTreeMap::new();
    let mut seconds = std::collections::BTreeMap::new();
    for r in &recs {
        for (k, v) in &r.rows {
            *rows.entry(k.clone()).or_insert(0) += v;
        }
        for (k, v) in &r.seconds {
            *seconds.entry(format!("{}.{k}", r.kind)).or_insert(0.0) += v;
        }
    }
    rows.insert("hands".into(), job.hands.len() as u64);
    let mut counts = std::collections::BTreeMap::new();
    counts.insert("objects_planned".into(), plan.entries.len() as u64);
    counts.insert(
        "scenes_planned".into(),
        if stages == Stages::Objects {
            0
        } else {
            s.spec.scenes
        },
    );
    counts.insert("failures".into(), failures.len() as u64);
    counts.insert("object_units".into(), plan.object_units.len() as u64);
    counts.insert(
        "scene_units".into(),
        if stages == Stages::Objects {
            0
        } else {
            plan.scene_units.len() as u64
        },
    );
    let m = Manifest {
        schema_version: SCHEMA_VERSION,
        run_key: key,
        settings: s.clone(),
        files,
        rows,
        counts,
        seconds,
    };
    // the dataset card (README.md), before the check that compares it
    write_atomic(&job.out, "README.md", card(job, &m)?.as_bytes(), 0)?;
    // no manifest for a dataset that does not validate
    if let Some(check) = job.check {
        let problems = check(&job.out, &m)?;
        if !problems.is_empty() {
            let shown: Vec<&str> = problems.iter().take(5).map(String::as_str).collect();
            bail!(
                "cannot merge {}: the dataset does not validate ({} problem{}, no manifest written): {}",
                job.out.display(),
                problems.len(),
                if problems.len() == 1 { "" } else { "s" },
                shown.join("; ")
            );
        }
    }
    write_atomic(
        &job.out,
        "manifest.json",
        serde_json::to_string_pretty(&m)?.as_bytes(),
        0,
    )?;
    crate::io::columns::clean_tmp(&job.out);
    let dropped = drop_stale_units(&job.out, plan, &recs)?;
    Ok((m, dropped))
}
