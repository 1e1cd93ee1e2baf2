//! The scene unit runner: the object stage read back (objects and their grasps), then each
//! scene built, rendered and labelled in parallel, and the `scenes`, `scene_grasps` and MCAP
//! files written.

use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use super::units::{UnitRecord, done_unit, panic_message, unit_record_path};
use super::{FarmJob, Plan, Unit};
use crate::assets::object_db::{ItemFailure, ObjectEntry, PreparedObject, prepare_cached};
use crate::io::col;
use crate::io::columns::{Cols, read_parquet, write_atomic, write_parquet};
use crate::io::rows;
use crate::io::schema;
use crate::math::{joints_lerp, pose_from7, pose_lerp};
use crate::scene::{GraspRef, SceneContext, SceneGrasp, SceneOutput, run_scene};

/// What the scene stage reads of the object stage.
pub struct ObjectStageData {
    /// Prepared objects that succeeded, in discovery order.
    pub objects: Vec<Arc<PreparedObject>>,
    /// Their ids.
    pub ids: Vec<String>,
    /// `grasps[object][hand]`.
    pub grasps: Vec<Vec<Vec<GraspRef>>>,
}

/// Load the object stage's results: the object ids from the `objects` shards, the prepared
/// objects (cache or re-preparation: deterministic), and the grasps.
pub fn load_object_stage(job: &FarmJob, plan: &Plan) -> Result<ObjectStageData> {
    let s = &job.settings;
    let missing: Vec<&str> = plan
        .object_units
        .iter()
        .filter(|u| !unit_record_path(&job.out, u).exists())
        .map(|u| u.id.as_str())
        .collect();
    if !missing.is_empty() {
        bail!(
            "the object stage is incomplete in {}: {} of {} object units are missing ({}; run --stage objects first)",
            job.out.display(),
            missing.len(),
            plan.object_units.len(),
            missing.join(", ")
        );
    }
    let mut ids = Vec::new();
    let mut keys = Vec::new();
    let mut grasp_rows = Vec::new();
    for u in &plan.object_units {
        let id = &u.id;
        done_unit(&job.out, u).with_context(|| format!("object unit {id}: record or files do not match (corrupted, or made with other settings or object files)"))?;
        let ob = read_parquet(
            &job.out.join(format!("objects/objects-{id}.parquet")),
            Some(&[col::objects::OBJECT_ID, col::objects::OBJECT_KEY]),
        )?;
        ids.extend(Cols(&ob).str(col::objects::OBJECT_ID)?);
        keys.extend(Cols(&ob).str(col::objects::OBJECT_KEY)?);
        let gb = read_parquet(
            &job.out.join(format!("grasps/grasps-{id}.parquet")),
            Some(&[
                col::grasps::GRASP_ID,
                col::grasps::OBJECT_ID,
                col::grasps::HAND,
                col::grasps::OBJECT_FROM_WRIST,
                col::grasps::Q,
                col::grasps::PREGRASP_OBJECT_FROM_WRIST,
                col::grasps::PREGRASP_Q,
                col::grasps::SQUEEZE_Q,
                col::grasps::Q1,
                col::grasps::Q1_PASSED,
                col::grasps::VALID,
            ]),
        )?;
        grasp_rows.push(gb);
    }
    let by_name: std::collections::HashMap<&str, &ObjectEntry> =
        plan.entries.iter().map(|e| (e.name.as_str(), e)).collect();
    // the objects in discovery order (the units are grouped by split): the scenes draw from
    // this list, so they do not depend on how the units are cut
    let position: std::collections::HashMap<&str, usize> = plan
        .entries
        .iter()
        .enumerate()
        .map(|(i, e)| (e.name.as_str(), i))
        .collect();
    let mut order: Vec<(String, String)> = ids.into_iter().zip(keys).collect();
    order.sort_by_key(|(id, _)| position.get(id.as_str()).copied().unwrap_or(usize::MAX));
    let (ids, keys): (Vec<String>, Vec<String>) = order.into_iter().unzip();
    let objects: Vec<Arc<PreparedObject>> = ids
        .par_iter()
        .map(|id| {
            let e = by_name
                .get(id.as_str())
                .with_context(|| format!("object {id} of the dataset is not in the database"))?;
            prepare_cached(e, &s.db, job.cache.as_ref())
                .map(|(o, _)| Arc::new(o))
                .map_err(|e| anyhow::anyhow!("{e}"))
        })
        .collect::<Result<_>>()?;
    // exactly the objects the object stage prepared: the same content keys
    for ((o, id), key) in objects.iter().zip(&ids).zip(&keys) {
        if &o.key != key {
            bail!(
                "object {id}: prepared now with content key {} but the object stage made its grasps with {key} (its file, recipe or preparation changed since); run the object stage again (--stage objects --overwrite)",
                o.key
            );
        }
    }
    let index: std::collections::HashMap<&str, usize> =
        ids.iter().enumerate().map(|(i, n)| (n.as_str(), i)).collect();
    let hand_index: std::collections::HashMap<&str, usize> = job
        .hands
        .iter()
        .enumerate()
        .map(|(i, h)| (h.name.as_str(), i))
        .collect();
    let mut grasps = vec![vec![Vec::new(); job.hands.len()]; ids.len()];
    for gb in &grasp_rows {
        let c = Cols(gb);
        let (gid, oid, hand, pose, q, ppose, pq, sq, q1, valid) = (
            c.u64(col::grasps::GRASP_ID)?,
            c.str(col::grasps::OBJECT_ID)?,
            c.str(col::grasps::HAND)?,
            c.fixed_f64(col::grasps::OBJECT_FROM_WRIST)?,
            c.list_f64(col::grasps::Q)?,
            c.fixed_f64(col::grasps::PREGRASP_OBJECT_FROM_WRIST)?,
            c.list_f64(col::grasps::PREGRASP_Q)?,
            c.list_f64(col::grasps::SQUEEZE_Q)?,
            c.f64(col::grasps::Q1)?,
            c.bool(col::grasps::VALID)?,
        );
        let passed = c.fixed_bool(col::grasps::Q1_PASSED)?;
        for r in 0..gb.num_rows() {
            let (Some(&o), Some(&h)) = (index.get(oid[r].as_str()), hand_index.get(hand[r].as_str())) else {
                continue;
            };
            grasps[o][h].push(GraspRef {
                grasp_id: gid[r],
                object_from_wrist: pose_from7(&pose[r * 7..r * 7 + 7]),
                q: q[r].clone(),
                pregrasp_object_from_wrist: pose_from7(&ppose[r * 7..r * 7 + 7]),
                pregrasp_q: pq[r].clone(),
                squeeze_q: sq[r].clone(),
                q1: q1[r],
                q1_passed: std::array::from_fn(|k| passed[r * 6 + k]),
                valid: valid[r],
            });
        }
    }
    Ok(ObjectStageData { objects, ids, grasps })
}

/// Run one scene unit.
pub(super) fn run_scene_unit(
    job: &FarmJob,
    ctx: &SceneContext,
    data: &ObjectStageData,
    unit: &Unit,
) -> Result<UnitRecord> {
    let s = &job.settings;
    let id = &unit.id;
    let t0 = Instant::now();
    let results: Vec<(u64, Result<SceneOutput, String>)> = unit
        .items
        .par_iter()
        .map(|&i| {
            let i = i as u64;
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_scene(ctx, i)));
            let r = match r {
                Ok(Ok(x)) => Ok(x),
                Ok(Err(e)) => Err(e.to_string()),
                Err(p) => Err(format!("scene panicked: {}", panic_message(p))),
            };
            job.progress.tick(r.is_err());
            (i, r)
        })
        .collect();
    let mut failures = Vec::new();
    let mut outs = Vec::new();
    for (i, r) in results {
        match r {
            Ok(o) => outs.push(o),
            Err(reason) => failures.push(ItemFailure {
                item: format!("scene {i}"),
                stage: "scenes".into(),
                reason,
            }),
        }
    }
    let refs: Vec<&SceneOutput> = outs.iter().collect();
    let hand_names: Vec<String> = job.hands.iter().map(|h| h.name.clone()).collect();
    let mut files = Vec::new();
    files.push(write_parquet(
        &job.out,
        &format!("scenes/scenes-{id}.parquet"),
        &schema::table("scenes", s.db.cloud_points as i32),
        rows::scenes(&refs, s.seed, s.spec.table.size_m, &data.ids),
    )?);
    files.push(write_parquet(
        &job.out,
        &format!("scene_grasps/scene_grasps-{id}.parquet"),
        &schema::table("scene_grasps", s.db.cloud_points as i32),
        rows::scene_grasps(&refs, &data.ids, &hand_names),
    )?);
    let mut n_scene_grasps = 0;
    for o in &outs {
        n_scene_grasps += o.grasps.len() as u64;
    }
    if s.output.mcap_every > 0 {
        let views = mcap_views(job, ctx, data, &outs);
        let (bytes, msgs) = crate::io::mcap_view::write_mcap(&views)?;
        files.push(write_atomic(
            &job.out,
            &format!("mcap/scenes-{id}.mcap"),
            &bytes,
            msgs,
        )?);
    }
    let mut rowsm = std::collections::BTreeMap::new();
    rowsm.insert("scenes".to_string(), outs.len() as u64);
    rowsm.insert("scene_grasps".to_string(), n_scene_grasps);
    let mut seconds = std::collections::BTreeMap::new();
    seconds.insert("settle".to_string(), outs.iter().map(|o| o.times.settle_s).sum());
    seconds.insert("render".to_string(), outs.iter().map(|o| o.times.render_s).sum());
    seconds.insert("q2".to_string(), outs.iter().map(|o| o.times.label_s).sum());
    seconds.insert("lift".to_string(), outs.iter().map(|o| o.times.lift_s).sum());
    seconds.insert("total".to_string(), t0.elapsed().as_secs_f64());
    Ok(UnitRecord {
        kind: unit.kind.into(),
        unit: id.clone(),
        run_key: unit.key.clone(),
        files,
        failures,
        items: unit.items.len() as u64,
        rows: rowsm,
        seconds,
    })
}

fn mcap_views<'a>(
    job: &'a FarmJob,
    ctx: &'a SceneContext,
    data: &'a ObjectStageData,
    outs: &'a [SceneOutput],
) -> Vec<crate::io::mcap_view::SceneView<'a>> {
    let s = &job.settings.output;
    let mut views = Vec::new();
    for o in outs {
        if o.scene.index % u64::from(s.mcap_every.max(1)) != 0 {
            continue;
        }
        // an even sample of the scene's positives (up to half the grasps drawn), then of the rest
        let take = s.mcap_grasps_per_scene as usize;
        let (pos, rest): (Vec<&SceneGrasp>, Vec<&SceneGrasp>) =
            o.grasps.iter().partition(|g| g.label.class == 2);
        let even = |v: &[&'a SceneGrasp], m: usize| {
            (0..m.min(v.len()))
                .map(|k| v[k * v.len() / m.min(v.len())])
                .collect::<Vec<_>>()
        };
        let mut sample = even(&pos, take / 2);
        sample.extend(even(&rest, take - sample.len()));
        let grasps = sample
            .into_iter()
            .filter_map(|g| {
                let inst = &o.scene.instances[g.instance as usize - 1];
                let r = data.grasps[inst.object][g.hand]
                    .iter()
                    .find(|r| r.grasp_id == g.grasp_id)?;
                // a positive with its approach: the pregrasp and two interpolations, as Q2 checks it
                let pre = inst.scene_from_object * r.pregrasp_object_from_wrist;
                let ts: &[f64] = if g.label.class == 2 {
                    &[0.0, 1.0 / 3.0, 2.0 / 3.0]
                } else {
                    &[]
                };
                let approach = ts
                    .iter()
                    .map(|&t| {
                        (
                            pose_lerp(&pre, &g.scene_from_wrist, t),
                            joints_lerp(&r.pregrasp_q, &r.q, t),
                        )
                    })
                    .collect();
                Some(crate::io::mcap_view::DrawnGrasp {
                    hand: &job.hands[g.hand],
                    scene_from_wrist: g.scene_from_wrist,
                    q: r.q.as_slice(),
                    class: g.label.class,
                    approach,
                })
            })
            .filter(|d| d.q.len() == d.hand.dof())
            .collect();
        views.push(crate::io::mcap_view::SceneView {
            scene_id: o.scene.index,
            table: &ctx.table,
            objects: o
                .scene
                .instances
                .iter()
                .map(|i| {
                    (
                        data.ids[i.object].as_str(),
                        &data.objects[i.object].mesh,
                        i.scene_from_object,
                    )
                })
                .collect(),
            cameras: &o.cameras,
            cloud: &o.cloud,
            grasps,
        });
    }
    views
}
