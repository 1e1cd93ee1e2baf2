//! The object unit runner: prepare the unit's objects, synthesize and label every (object, hand,
//! grasp) in parallel, then write the meshes, the convex parts and the `objects` and `grasps`
//! shards.

use std::time::Instant;

use anyhow::Result;
use rayon::prelude::*;

use super::units::{UnitRecord, panic_message};
use super::{FarmJob, Plan, Unit, grasp_id};
use crate::assets::object_db::{ItemFailure, PreparedObject, prepare_cached};
use crate::grasp::synth::Grasp;
use crate::io::columns::{write_atomic, write_parquet};
use crate::io::rows;
use crate::io::schema;

/// The convex parts as OBJ text: one group `part_K` per part, object frame, metres.
fn convex_obj(o: &PreparedObject) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("# dexfarm convex decomposition, metres, one group per part\n");
    let mut base = 1;
    for (k, c) in o.convex_parts.iter().enumerate() {
        let _ = writeln!(s, "g part_{k}");
        for v in &c.vertices {
            let _ = writeln!(s, "v {:.9} {:.9} {:.9}", v.x, v.y, v.z);
        }
        for t in &c.triangles {
            let _ = writeln!(s, "f {} {} {}", t[0] + base, t[1] + base, t[2] + base);
        }
        base += c.vertices.len() as u32;
    }
    s
}

/// Run one object unit.
pub(super) fn run_object_unit(job: &FarmJob, plan: &Plan, unit: &Unit) -> Result<UnitRecord> {
    let s = &job.settings;
    let id = &unit.id;
    let t0 = Instant::now();
    let prepared: Vec<(usize, Result<(PreparedObject, bool), String>)> = unit
        .items
        .par_iter()
        .map(|&i| {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                prepare_cached(&plan.entries[i], &s.db, job.cache.as_ref())
            }));
            let r = match r {
                Ok(Ok(x)) => Ok(x),
                Ok(Err(e)) => Err(e.to_string()),
                Err(p) => Err(format!("preparation panicked: {}", panic_message(p))),
            };
            (i, r)
        })
        .collect();
    let t_prep = t0.elapsed().as_secs_f64();
    let mut failures = Vec::new();
    let mut objs: Vec<(usize, PreparedObject)> = Vec::new();
    for (i, r) in prepared {
        match r {
            Ok((o, _)) => objs.push((i, o)),
            Err(reason) => {
                failures.push(ItemFailure {
                    item: plan.entries[i].name.clone(),
                    stage: "objects".into(),
                    reason,
                });
                job.progress.tick(true);
            }
        }
    }
    // grasps: every (object, hand, grasp) is its own job
    let k = s.grasps_per_object;
    let t1 = Instant::now();
    let jobs: Vec<(usize, usize, u32)> = (0..objs.len())
        .flat_map(|o| (0..job.hands.len()).flat_map(move |h| (0..k).map(move |g| (o, h, g))))
        .collect();
    let sdfs: Vec<crate::grasp::sdf::ObjectSdf> = objs
        .par_iter()
        .map(|(_, o)| crate::grasp::sdf::ObjectSdf::new(o))
        .collect();
    let syns: Vec<Vec<crate::grasp::synth::Synthesizer>> = objs
        .iter()
        .zip(&sdfs)
        .map(|((_, o), sdf)| {
            job.hands
                .iter()
                .map(|h| crate::grasp::synth::Synthesizer::new(o, h, sdf, s.synth.clone()))
                .collect()
        })
        .collect();
    // an object counts as done (progress) when its last grasp is
    let left: Vec<std::sync::atomic::AtomicUsize> = objs
        .iter()
        .map(|_| std::sync::atomic::AtomicUsize::new(job.hands.len() * k as usize))
        .collect();
    for l in &left {
        if l.load(std::sync::atomic::Ordering::Relaxed) == 0 {
            job.progress.tick(false);
        }
    }
    let results: Vec<Result<Grasp, String>> = jobs
        .par_iter()
        .map_init(std::collections::HashMap::new, |energies, &(o, h, g)| {
            let obj = &objs[o].1;
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let energy = energies.entry((o, h)).or_insert_with(|| {
                    crate::grasp::energy::GraspEnergy::new(
                        &job.hands[h],
                        &sdfs[o],
                        &obj.cloud.points,
                        s.synth.weights,
                    )
                });
                syns[o][h].grasp(energy, g)
            }))
            .map_err(panic_message);
            if left[o].fetch_sub(1, std::sync::atomic::Ordering::Relaxed) == 1 {
                job.progress.tick(false);
            }
            r
        })
        .collect();
    let t_grasp = t1.elapsed().as_secs_f64();
    let mut grasps: Vec<(u64, usize, usize, Grasp)> = Vec::new();
    let mut failed_pairs = std::collections::BTreeSet::new();
    for (&(o, h, g), r) in jobs.iter().zip(results) {
        match r {
            Ok(gr) => grasps.push((grasp_id(&objs[o].1, &job.hands[h].name, g), o, h, gr)),
            Err(msg) => {
                if failed_pairs.insert((o, h)) {
                    failures.push(ItemFailure {
                        item: format!("{}/{}", objs[o].1.entry.name, job.hands[h].name),
                        stage: "grasps".into(),
                        reason: format!("grasp synthesis failed: {msg}"),
                    });
                }
            }
        }
    }
    // files
    let mut files = Vec::new();
    for (_, o) in &objs {
        files.push(write_atomic(
            &job.out,
            &rows::mesh_path(&o.entry.name),
            o.mesh.to_obj().as_bytes(),
            0,
        )?);
        files.push(write_atomic(
            &job.out,
            &rows::convex_path(&o.entry.name),
            convex_obj(o).as_bytes(),
            0,
        )?);
    }
    let n = s.db.cloud_points as i32;
    let orefs: Vec<&PreparedObject> = objs.iter().map(|(_, o)| o).collect();
    files.push(write_parquet(
        &job.out,
        &format!("objects/objects-{id}.parquet"),
        &schema::table("objects", n),
        rows::objects(&orefs, s.db.density_kg_m3),
    )?);
    let grows: Vec<rows::GraspRow> = grasps
        .iter()
        .map(|(id, o, h, g)| rows::GraspRow {
            grasp_id: *id,
            object_id: &objs[*o].1.entry.name,
            hand: &job.hands[*h].name,
            grasp: g,
        })
        .collect();
    files.push(write_parquet(
        &job.out,
        &format!("grasps/grasps-{id}.parquet"),
        &schema::table("grasps", n),
        rows::grasps(&grows),
    )?);
    let mut rowsm = std::collections::BTreeMap::new();
    rowsm.insert("objects".to_string(), objs.len() as u64);
    rowsm.insert("grasps".to_string(), grasps.len() as u64);
    let mut seconds = std::collections::BTreeMap::new();
    seconds.insert("prepare".to_string(), t_prep);
    seconds.insert("grasps".to_string(), t_grasp);
    // CPU-seconds per stage of the grasps (summed over threads)
    for stage in crate::grasp::synth::GraspStage::ALL {
        seconds.insert(
            format!("grasp_{}", stage.name()),
            syns.iter().flatten().map(|syn| syn.clock().seconds(stage)).sum(),
        );
    }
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
