//! Q1 v2 of a dataset's grasps again, under other execution settings: how a label depends on the
//! protocol's open settings inside our own engine (issue #44; the MuJoCo side is
//! `scripts/crosscheck_mujoco.py --stress`).
//!
//! ```text
//! cargo run --release --example relabel_q1 -- DATASET [--per-category N] [--acceleration 20]
//!     [--armature 0] [--stiffness 3] [--damping 0.03] [--friction 0.5] [--targets 10]
//!     [--steps-per-target 10] [--substeps 4] [--hands leap]
//! ```
//! Prints `grasp_id,hand,object_id,q1_dataset,q1_relabelled` for every grasp the dataset
//! simulated. Objects are the built-in ones, prepared again with the given `--per-category` (the
//! dataset's own); user objects are not found and are skipped.

use std::collections::HashMap;
use std::path::PathBuf;

use dexfarm::assets::object_db::{ObjectDbSettings, discover, prepare};
use dexfarm::hand::builtin;
use dexfarm::io::col;
use dexfarm::io::columns::{Cols, read_parquet};
use dexfarm::math::pose_from7;
use dexfarm::quality::executed::ExecutedGrasp;
use dexfarm::quality::{Q1Model, Q1Settings};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(
        args.first()
            .ok_or_else(|| anyhow::anyhow!("usage: relabel_q1 DATASET [options]"))?,
    );
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let num = |name: &str| flag(name).map(|v| v.parse::<f64>()).transpose();
    let mut s = Q1Settings::default();
    if let Some(v) = num("--acceleration")? {
        s.acceleration_m_s2 = v;
    }
    if let Some(v) = num("--armature")? {
        s.execution.armature_kg_m2 = v;
    }
    if let Some(v) = num("--stiffness")? {
        s.execution.stiffness_nm_per_rad = v;
    }
    if let Some(v) = num("--damping")? {
        s.execution.joint_damping = v;
    }
    if let Some(v) = num("--friction")? {
        s.friction = v;
    }
    if let Some(v) = num("--substeps")? {
        s.execution.solver_substeps = v as usize;
    }
    if let Some(v) = num("--targets")? {
        s.execution.targets_per_phase = v as usize;
    }
    if let Some(v) = num("--steps-per-target")? {
        s.execution.steps_per_target = v as usize;
    }
    let hands_wanted: Option<Vec<String>> = flag("--hands").map(|h| h.split(',').map(String::from).collect());
    let db = ObjectDbSettings {
        per_category: flag("--per-category")
            .map(|v| v.parse())
            .transpose()?
            .unwrap_or(8),
        ..Default::default()
    };
    let (entries, _) = discover(&db);
    let mut objects = HashMap::new();
    let mut models: HashMap<(String, String), Q1Model> = HashMap::new();
    println!("grasp_id,hand,object_id,q1_dataset,q1_relabelled");
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("grasps"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    files.sort();
    for f in files {
        let b = read_parquet(&f, None)?;
        let c = Cols(&b);
        let (id, oid, hand, pose, q, pre_pose, pre_q, sq, q1) = (
            c.u64(col::grasps::GRASP_ID)?,
            c.str(col::grasps::OBJECT_ID)?,
            c.str(col::grasps::HAND)?,
            c.fixed_f64(col::grasps::OBJECT_FROM_WRIST)?,
            c.list_f64(col::grasps::Q)?,
            c.fixed_f64(col::grasps::PREGRASP_OBJECT_FROM_WRIST)?,
            c.list_f64(col::grasps::PREGRASP_Q)?,
            c.list_f64(col::grasps::SQUEEZE_Q)?,
            c.f64(col::grasps::Q1)?,
        );
        // datasets before schema 8 simulated every grasp
        let sim: Vec<bool> = c
            .bool(col::grasps::Q1_SIMULATED)
            .map(|v| v.to_vec())
            .unwrap_or_else(|_| vec![true; b.num_rows()]);
        for r in 0..b.num_rows() {
            if !sim[r] || hands_wanted.as_ref().is_some_and(|h| !h.contains(&hand[r])) {
                continue;
            }
            if !objects.contains_key(&oid[r]) {
                let Some(e) = entries.iter().find(|e| e.name == oid[r]) else {
                    continue;
                };
                objects.insert(oid[r].clone(), prepare(e, &db)?);
            }
            let obj = &objects[&oid[r]];
            let model = models
                .entry((oid[r].clone(), hand[r].clone()))
                .or_insert_with(|| {
                    let h = builtin::load(&hand[r]).expect("a built-in hand");
                    Q1Model::new(obj, &h, s.for_object(obj))
                });
            let (w, pw) = (
                pose_from7(&pose[r * 7..r * 7 + 7]),
                pose_from7(&pre_pose[r * 7..r * 7 + 7]),
            );
            let g = ExecutedGrasp {
                pregrasp_world_from_wrist: &pw,
                pregrasp_q: &pre_q[r],
                world_from_wrist: &w,
                q: &q[r],
                squeeze_q: &sq[r],
            };
            println!("{},{},{},{},{}", id[r], hand[r], oid[r], q1[r], model.q1(&g).q1);
        }
    }
    Ok(())
}
