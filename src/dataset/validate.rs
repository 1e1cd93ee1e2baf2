//! `synth validate DIR`: checks a dataset against its manifest and its definitions.
//!
//! - the manifest's schema version is this build's, every listed file exists with the recorded
//!   size and sha256, and every Parquet file carries the schema version and the table's columns;
//! - row counts per table match the manifest;
//! - `grasps`: Q1 in [0, 1], `contact_semantic` only uses classes of fingers the hand has,
//!   `contact_distance` in [0, 1], grasp ids unique;
//! - `scene_grasps`: every row joins a grasp of the same hand; `collides` agrees with Q2 along
//!   the execution and the thresholds; every lift candidate was lifted; `class` agrees with
//!   `collides`, Q1, `valid`, the pile's checks and the lift; with
//!   `labels.place_only_executable` every placed grasp is valid;
//!   `lift_success` agrees with the lift's measured values and thresholds, which only checked
//!   rows carry.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use anyhow::{Context, Result};

use crate::farm::Manifest;
use crate::io::col;
use crate::io::columns::{Cols, read_parquet, sha256_hex};
use crate::io::schema::{self, SCHEMA_VERSION};

/// The outcome of a check.
#[derive(Debug, Default, serde::Serialize)]
pub struct Validation {
    /// Problems found (empty: the dataset is valid).
    pub errors: Vec<String>,
    /// What was checked, with counts.
    pub checked: std::collections::BTreeMap<String, u64>,
}

impl Validation {
    fn err(&mut self, e: String) {
        if self.errors.len() < 200 {
            self.errors.push(e);
        }
    }
}

/// Check the dataset in `dir` against its `manifest.json`.
pub fn validate(dir: &Path) -> Result<Validation> {
    let mp = dir.join("manifest.json");
    let text = std::fs::read_to_string(&mp)
        .with_context(|| format!("{}: cannot read the manifest", mp.display()))?;
    let m: Manifest =
        serde_json::from_str(&text).with_context(|| format!("{}: not a dexfarm manifest", mp.display()))?;
    validate_manifest(dir, &m)
}

/// Check the files of `dir` against the manifest `m` (not yet written, when `merge` checks a
/// dataset before writing its manifest).
pub fn validate_manifest(dir: &Path, m: &Manifest) -> Result<Validation> {
    let mut v = Validation::default();
    if m.schema_version != SCHEMA_VERSION {
        v.err(format!(
            "manifest schema version {} ≠ {SCHEMA_VERSION}",
            m.schema_version
        ));
        return Ok(v);
    }
    // files and checksums
    for f in &m.files {
        match std::fs::read(dir.join(&f.path)) {
            Err(e) => v.err(format!("{}: missing ({e})", f.path)),
            Ok(b) => {
                if b.len() as u64 != f.bytes {
                    v.err(format!(
                        "{}: size {} ≠ {} in the manifest",
                        f.path,
                        b.len(),
                        f.bytes
                    ));
                } else if sha256_hex(&b) != f.sha256 {
                    v.err(format!(
                        "{}: checksum mismatch (corrupted or changed since the manifest)",
                        f.path
                    ));
                }
            }
        }
    }
    *v.checked.entry("files".into()).or_default() += m.files.len() as u64;
    if !v.errors.is_empty() {
        return Ok(v);
    }
    let n = m.settings.db.cloud_points as i32;
    let mut rows = std::collections::BTreeMap::<String, u64>::new();
    for f in m.files.iter().filter(|f| f.path.ends_with(".parquet")) {
        let name = f.path.split('/').next().unwrap_or("");
        let table = if f.path == "hands/hands.parquet" {
            "hands"
        } else {
            name
        };
        let def = schema::table(table, n);
        let b = match read_parquet(&dir.join(&f.path), None) {
            Ok(b) => b,
            Err(e) => {
                v.err(format!("{}: unreadable: {e:#}", f.path));
                continue;
            }
        };
        if b.schema()
            .metadata()
            .get("dexfarm.schema_version")
            .map(String::as_str)
            != Some(&SCHEMA_VERSION.to_string())
        {
            v.err(format!(
                "{}: no or wrong dexfarm.schema_version in the file metadata",
                f.path
            ));
        }
        for c in &def.columns {
            match b.schema().field_with_name(c.name) {
                Ok(field) if *field.data_type() == c.kind.data_type() => {}
                Ok(field) => v.err(format!(
                    "{}: column {} has type {} (schema: {})",
                    f.path,
                    c.name,
                    field.data_type(),
                    c.kind.describe()
                )),
                Err(_) => v.err(format!("{}: column {} missing", f.path, c.name)),
            }
        }
        if b.num_rows() as u64 != f.rows {
            v.err(format!(
                "{}: {} rows, manifest says {}",
                f.path,
                b.num_rows(),
                f.rows
            ));
        }
        *rows.entry(table.to_string()).or_default() += b.num_rows() as u64;
    }
    for (t, r) in &m.rows {
        if rows.get(t).copied().unwrap_or(0) != *r {
            v.err(format!(
                "table {t}: {} rows in the files, manifest says {r}",
                rows.get(t).copied().unwrap_or(0)
            ));
        }
    }
    if !v.errors.is_empty() {
        return Ok(v);
    }
    // hands and their finger classes
    let hb = read_parquet(&dir.join("hands/hands.parquet"), None)?;
    let hc = Cols(&hb);
    let names = hc.str(col::hands::HAND)?;
    let classes: Vec<HashSet<u8>> = hc
        .list_u8(col::hands::FINGER_CLASSES)?
        .into_iter()
        .map(|c| c.into_iter().collect())
        .collect();
    let hand_classes: HashMap<String, HashSet<u8>> = names.into_iter().zip(classes).collect();
    // grasps
    let mut grasp_info: HashMap<u64, (String, f64, bool, [bool; 6])> = HashMap::new();
    for f in m.files.iter().filter(|f| f.path.starts_with("grasps/")) {
        let b = read_parquet(
            &dir.join(&f.path),
            Some(&[
                col::grasps::GRASP_ID,
                col::grasps::HAND,
                col::grasps::Q1,
                col::grasps::VALID,
                col::grasps::CONTACT_SEMANTIC,
                col::grasps::CONTACT_DISTANCE,
                col::grasps::PENETRATION_M,
                col::grasps::SELF_PENETRATION_M,
                col::grasps::APPROACH_CLEAR,
                col::grasps::PREGRASP_CLEARANCE_M,
                col::grasps::APPROACH_MIN_CLEARANCE_M,
                col::grasps::APPROACH_SELF_PENETRATION_M,
                col::grasps::Q1_TRIALS_RUN,
                col::grasps::Q1_PASSED,
                col::grasps::Q1_SIMULATED,
                col::grasps::ATTEMPTS,
            ]),
        )?;
        let c = Cols(&b);
        let (id, hand, q1, valid, sem, dist) = (
            c.u64(col::grasps::GRASP_ID)?,
            c.str(col::grasps::HAND)?,
            c.f64(col::grasps::Q1)?,
            c.bool(col::grasps::VALID)?,
            c.fixed_u8(col::grasps::CONTACT_SEMANTIC)?,
            c.fixed_f32(col::grasps::CONTACT_DISTANCE)?,
        );
        let (pen, self_pen, clear) = (
            c.f64(col::grasps::PENETRATION_M)?,
            c.f64(col::grasps::SELF_PENETRATION_M)?,
            c.bool(col::grasps::APPROACH_CLEAR)?,
        );
        let (pre_clear, way_min, way_self) = (
            c.f64(col::grasps::PREGRASP_CLEARANCE_M)?,
            c.f64(col::grasps::APPROACH_MIN_CLEARANCE_M)?,
            c.f64(col::grasps::APPROACH_SELF_PENETRATION_M)?,
        );
        let (trials_run, passed) = (
            c.u8(col::grasps::Q1_TRIALS_RUN)?,
            c.fixed_bool(col::grasps::Q1_PASSED)?,
        );
        let (simulated, attempts) = (c.bool(col::grasps::Q1_SIMULATED)?, c.u32(col::grasps::ATTEMPTS)?);
        let syn = &m.settings.synth;
        let k = n as usize;
        for r in 0..b.num_rows() {
            // Q1 counts passed trials out of six, and only trials that ran can pass
            if trials_run[r] > 6 || q1[r] * 6.0 > f64::from(trials_run[r]) + 1e-9 {
                v.err(format!(
                    "{}: grasp {}: q1 = {} but {} trials ran",
                    f.path, id[r], q1[r], trials_run[r]
                ));
            }
            // a grasp not simulated reads as such, and only the cascade leaves one out: a run with
            // Q1 simulates every grasp that passes the cheaper rules (all of them without the cascade)
            if !simulated[r] {
                if !q1[r].is_nan() || trials_run[r] != 0 || passed[r * 6..r * 6 + 6].iter().any(|&p| p) {
                    v.err(format!(
                        "{}: grasp {}: Q1 not simulated but q1 = {}, {} trials ran",
                        f.path, id[r], q1[r], trials_run[r]
                    ));
                }
                if syn.q1.is_some() && (!syn.cascade || syn.is_executable(pen[r], self_pen[r], clear[r])) {
                    v.err(format!("{}: grasp {}: Q1 not simulated, but the grasp passes the cheaper rules of validity (the cascade simulates those)", f.path, id[r]));
                }
            }
            if attempts[r] < 1 || attempts[r] > syn.attempts.max(1) {
                v.err(format!(
                    "{}: grasp {}: attempts = {} outside [1, {}]",
                    f.path,
                    id[r],
                    attempts[r],
                    syn.attempts.max(1)
                ));
            }
            // the validity rule and the approach rule of docs/Q1.md, from the run's own settings
            if clear[r] != syn.approach.is_clear(pre_clear[r], way_min[r], way_self[r]) {
                v.err(format!("{}: grasp {}: approach_clear = {} but pregrasp clearance {} m, deepest on the way {} m, self-overlap {} m", f.path, id[r], clear[r], pre_clear[r], -way_min[r], way_self[r]));
            }
            if valid[r] != syn.is_valid(simulated[r].then_some(q1[r]), pen[r], self_pen[r], clear[r]) {
                v.err(format!("{}: grasp {}: valid = {} but Q1 {}, penetration {} m, self-penetration {} m, approach clear {}", f.path, id[r], valid[r], q1[r], pen[r], self_pen[r], clear[r]));
            }
            if simulated[r] && !(0.0..=1.0).contains(&q1[r]) {
                v.err(format!(
                    "{}: grasp {}: q1 = {} outside [0, 1]",
                    f.path, id[r], q1[r]
                ));
            }
            let allowed = hand_classes.get(&hand[r]);
            if let Some(bad) = sem[r * k..(r + 1) * k]
                .iter()
                .find(|&&c| c != 0 && !allowed.is_some_and(|a| a.contains(&c)))
            {
                v.err(format!(
                    "{}: grasp {}: contact_semantic class {bad} is not a finger of hand {}",
                    f.path, id[r], hand[r]
                ));
            }
            if let Some(bad) = dist[r * k..(r + 1) * k]
                .iter()
                .find(|d| !(0.0..=1.0).contains(*d))
            {
                v.err(format!(
                    "{}: grasp {}: contact_distance {bad} outside [0, 1]",
                    f.path, id[r]
                ));
            }
            if grasp_info
                .insert(
                    id[r],
                    (
                        hand[r].clone(),
                        q1[r],
                        valid[r],
                        std::array::from_fn(|k| passed[r * 6 + k]),
                    ),
                )
                .is_some()
            {
                v.err(format!("{}: grasp id {} appears twice", f.path, id[r]));
            }
        }
        *v.checked.entry("grasps".into()).or_default() += b.num_rows() as u64;
    }
    // the split columns follow their one definition (io::split)
    // and every shard holds one side of each (the units are cut by split)
    let split = crate::io::split::DatasetSplit::default();
    let by_category = crate::io::split::DatasetSplit::category();
    for f in m.files.iter().filter(|f| f.path.starts_with("objects/")) {
        let b = read_parquet(
            &dir.join(&f.path),
            Some(&[
                col::objects::OBJECT_ID,
                col::objects::CATEGORY,
                col::objects::SPLIT,
                col::objects::CATEGORY_SPLIT,
            ]),
        )?;
        let c = Cols(&b);
        let mut sides = std::collections::BTreeSet::new();
        for (((id, cat), s), cs) in c
            .str(col::objects::OBJECT_ID)?
            .iter()
            .zip(c.str(col::objects::CATEGORY)?)
            .zip(c.str(col::objects::SPLIT)?)
            .zip(c.str(col::objects::CATEGORY_SPLIT)?)
        {
            for (column, got, want) in [
                ("split", &s, split.object(id, &cat).name()),
                ("category_split", &cs, by_category.object(id, &cat).name()),
            ] {
                if got != want {
                    v.err(format!(
                        "{}: object {id}: {column} {got:?}, its definition gives {want:?}",
                        f.path
                    ));
                }
            }
            sides.insert((s, cs));
        }
        if sides.len() > 1 {
            v.err(format!(
                "{}: the shard mixes sides of the splits {sides:?} (a unit holds one)",
                f.path
            ));
        }
    }
    // scene grasps, with the instance poses of their scenes
    let l = &m.settings.spec.labels;
    let mut scene_poses: HashMap<u64, Vec<f64>> = HashMap::new();
    for f in m.files.iter().filter(|f| f.path.starts_with("scenes/")) {
        let b = read_parquet(
            &dir.join(&f.path),
            Some(&[
                col::scenes::SCENE_ID,
                col::scenes::INSTANCE_SCENE_FROM_OBJECT,
                col::scenes::SPLIT,
            ]),
        )?;
        let c = Cols(&b);
        let mut sides = std::collections::BTreeSet::new();
        for (id, s) in c
            .u64(col::scenes::SCENE_ID)?
            .iter()
            .zip(c.str(col::scenes::SPLIT)?)
        {
            let want = split.scene(*id).name();
            if s != want {
                v.err(format!(
                    "{}: scene {id}: split {s:?}, its definition gives {want:?}",
                    f.path
                ));
            }
            sides.insert(s);
        }
        if sides.len() > 1 {
            v.err(format!(
                "{}: the shard mixes the splits {sides:?} (a unit holds one)",
                f.path
            ));
        }
        scene_poses.extend(
            c.u64(col::scenes::SCENE_ID)?
                .iter()
                .copied()
                .zip(c.list_fixed_f64(col::scenes::INSTANCE_SCENE_FROM_OBJECT)?),
        );
    }
    for f in m.files.iter().filter(|f| f.path.starts_with("scene_grasps/")) {
        let rows = super::reader::read_scene_grasp_labels(&dir.join(&f.path))?;
        let lift = &m.settings.spec.lift;
        for (r, g) in rows.iter().enumerate() {
            let Some((h, q1, valid, passed)) = grasp_info.get(&g.grasp_id) else {
                v.err(format!(
                    "{}: row {r}: grasp_id {} does not join the grasps table",
                    f.path, g.grasp_id
                ));
                continue;
            };
            if *h != g.hand {
                v.err(format!(
                    "{}: row {r}: hand {} ≠ the grasp's hand {h}",
                    f.path, g.hand
                ));
            }
            // the approach includes the grasp: its deepest penetration is at least the grasp's
            if g.approach_penetration_m < g.q2_penetration_m {
                v.err(format!(
                    "{}: row {r}: approach_penetration_m {} is below the grasp's q2_penetration_m {}",
                    f.path, g.approach_penetration_m, g.q2_penetration_m
                ));
            }
            let deepest = g.approach_penetration_m.max(g.squeeze_penetration_m);
            if l.collides(deepest, g.pregrasp_clearance_m) != g.collides {
                v.err(format!("{}: row {r}: collides = {} but the deepest penetration on the execution is {deepest} m and the pre-grasp clearance {} m", f.path, g.collides, g.pregrasp_clearance_m));
            }
            let measured = [g.lift_rise_m, g.lift_carry_error_m, g.lift_other_displacement_m];
            if g.lift_checked {
                if measured.iter().any(|x| !x.is_finite())
                    || g.lift_success
                        != lift.success(g.lift_rise_m, g.lift_carry_error_m, g.lift_other_displacement_m)
                {
                    v.err(format!(
                        "{}: row {r}: lift_success = {} but rise {} m, carry error {} m, others moved {} m",
                        f.path,
                        g.lift_success,
                        g.lift_rise_m,
                        g.lift_carry_error_m,
                        g.lift_other_displacement_m
                    ));
                }
                let r0 = crate::scene::LiftResult::rejected(lift.height_m);
                if g.lift_rejected && measured != [r0.rise_m, r0.carry_error_m, r0.other_displacement_m] {
                    v.err(format!(
                        "{}: row {r}: lift_rejected but lift values {measured:?}, not a rejected lift's",
                        f.path
                    ));
                }
            } else if g.lift_success || g.lift_rejected || measured.iter().any(|x| !x.is_nan()) {
                v.err(format!("{}: row {r}: not lift-checked but lift_success = {}, lift_rejected = {} and lift values {measured:?}", f.path, g.lift_success, g.lift_rejected));
            }
            let k = usize::from(g.instance).wrapping_sub(1) * 7;
            match scene_poses.get(&g.scene_id).and_then(|p| p.get(k..k + 7)) {
                Some(p)
                    if l.holds_against_gravity(&crate::math::pose_from7(p), passed)
                        != g.holds_against_gravity =>
                {
                    v.err(format!("{}: row {r}: holds_against_gravity = {} but Q1's trials {passed:?} and the instance's pose say otherwise", f.path, g.holds_against_gravity));
                }
                Some(_) => {}
                None => v.err(format!(
                    "{}: row {r}: scene {} has no instance {}",
                    f.path, g.scene_id, g.instance
                )),
            }
            let candidate =
                !g.collides && l.lift_candidate(*q1, *valid, g.holds_against_gravity, g.neighbour_contact_up);
            if candidate && !g.lift_checked {
                v.err(format!(
                    "{}: row {r}: a lift candidate (no collision, Q1 {q1}, valid, holds against gravity, free above) that was not lifted",
                    f.path
                ));
            }
            if l.place_only_executable && !*valid {
                v.err(format!(
                    "{}: row {r}: grasp {} is not valid at object level, and labels.place_only_executable places only valid grasps",
                    f.path, g.grasp_id
                ));
            }
            let want = l.class(
                g.collides,
                *q1,
                *valid,
                g.holds_against_gravity,
                g.neighbour_contact_up,
                g.lift_success,
            );
            if g.class != want {
                v.err(format!(
                    "{}: row {r}: class {} but collides {}, Q1 {q1}, valid {valid}, lift_success {} give {want}",
                    f.path, g.class, g.collides, g.lift_success
                ));
            }
        }
        *v.checked.entry("scene_grasps".into()).or_default() += rows.len() as u64;
    }
    // the dataset card names exactly these shards, each in its split
    let want = crate::io::card::render(&crate::farm::card_input(dir, m)?)?;
    match std::fs::read_to_string(dir.join("README.md")) {
        Ok(card) if card == want => *v.checked.entry("card".into()).or_default() += 1,
        Ok(_) => v.err(format!(
            "{}: the dataset card differs from the one its files and manifest give (edited, or stale)",
            dir.join("README.md").display()
        )),
        Err(e) => v.err(format!(
            "{}: no dataset card ({e})",
            dir.join("README.md").display()
        )),
    }
    Ok(v)
}
