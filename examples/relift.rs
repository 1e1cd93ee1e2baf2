//! The in-pile lifts of a dataset again, under other lift settings: how the class-2 label depends
//! on the lift world's solver settings inside our own engine (issue #46; the second engine is
//! `scripts/crosscheck_mujoco.py --scenes`).
//!
//! ```text
//! cargo run --release --example relift -- DATASET [--substeps 4] [--pgs 4] [--rest-window 25] [--limit N]
//!     [--per-category 8]
//! ```
//! Re-runs every lifted scene grasp of the dataset (up to `--limit`, in file order) in its own
//! settled pile with the dataset's lift settings but `--substeps` / `--pgs` / `--rest-window` (a
//! dataset made before the hold's rest stop reads as `--rest-window 25`; 0 runs the whole hold), on all cores, and
//! prints how many held before and after, how many changed, and the CPU seconds per lift.
//! Objects are the built-in ones, prepared again with `--per-category` (the dataset's own, 8 for
//! the default job); rows of other objects are skipped.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

use dexfarm::assets::object_db::{ObjectDbSettings, discover, prepare};
use dexfarm::dataset::{Dataset, read_scene_grasp_labels};
use dexfarm::math::Pose;
use dexfarm::quality::Q1Settings;
use dexfarm::quality::executed::{ExecutedGrasp, ExecutionModel};
use dexfarm::scene::{DropObject, lift};
use rayon::prelude::*;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(
        args.first()
            .ok_or_else(|| anyhow::anyhow!("usage: relift DATASET [options]"))?,
    );
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .map(|v| v.parse::<usize>())
            .transpose()
    };
    let ds = Dataset::open(&dir)?;
    let mut spec = ds.manifest.settings.spec.clone();
    if let Some(v) = flag("--substeps")? {
        spec.lift.solver_substeps = v;
    }
    if let Some(v) = flag("--pgs")? {
        spec.lift.pgs_iterations = v;
    }
    if let Some(v) = flag("--rest-window")? {
        spec.lift.rest_window_steps = v;
    }
    let limit = flag("--limit")?.unwrap_or(usize::MAX);
    let db = ObjectDbSettings {
        per_category: flag("--per-category")?.unwrap_or(8) as u32,
        ..Default::default()
    };
    let (entries, _) = discover(&db);
    let grasps = ds.object_grasps()?;
    let q1 = Q1Settings::default();
    let hands: Vec<_> = ds.hands().to_vec();
    let models: Vec<ExecutionModel> = hands.iter().map(|h| ExecutionModel::new(h, &q1)).collect();
    let scenes: HashMap<u64, _> = ds
        .scenes()
        .filter_map(|s| s.ok())
        .map(|s| (s.scene_id, s))
        .collect();
    let mut rows = Vec::new();
    for f in ds.files("scene_grasps") {
        rows.extend(
            read_scene_grasp_labels(&f)?
                .into_iter()
                .filter(|r| r.lift_checked),
        );
    }
    rows.truncate(limit);
    let mut drops = HashMap::new();
    for r in &rows {
        for id in &scenes[&r.scene_id].instance_object_id {
            if !drops.contains_key(id)
                && let Some(e) = entries.iter().find(|e| &e.name == id)
            {
                drops.insert(id.clone(), DropObject::new(&prepare(e, &db)?));
            }
        }
    }
    let t0 = Instant::now();
    let out: Vec<Option<(bool, bool, f64)>> = rows
        .par_iter()
        .map(|r| {
            let s = &scenes[&r.scene_id];
            let piles: Option<Vec<(&DropObject, Pose)>> = s
                .instance_object_id
                .iter()
                .zip(&s.instance_scene_from_object)
                .map(|(id, p)| drops.get(id).map(|d| (d, *p)))
                .collect();
            let piles = piles?;
            let g = &grasps[&r.grasp_id];
            let h = hands.iter().position(|h| h.name == r.hand)?;
            let k = r.instance as usize - 1;
            let pre = piles[k].1 * g.pregrasp_object_from_wrist;
            let lg = ExecutedGrasp {
                pregrasp_world_from_wrist: &pre,
                pregrasp_q: &g.pregrasp_q,
                world_from_wrist: &r.scene_from_wrist,
                q: &g.q,
                squeeze_q: &g.squeeze_q,
            };
            let t = Instant::now();
            let l = lift(&spec, &piles, k, &hands[h], &models[h], &q1, &lg);
            Some((r.lift_success, l.success, t.elapsed().as_secs_f64()))
        })
        .collect();
    let wall = t0.elapsed().as_secs_f64();
    let out_index: Vec<usize> = (0..out.len()).filter(|&i| out[i].is_some()).collect();
    let done: Vec<(bool, bool, f64)> = out.into_iter().flatten().collect();
    let n = done.len();
    let before = done.iter().filter(|d| d.0).count();
    let after = done.iter().filter(|d| d.1).count();
    let changed = done.iter().filter(|d| d.0 != d.1).count();
    let cpu: f64 = done.iter().map(|d| d.2).sum();
    // which lifts changed, by their place in the file order (to compare two settings' lists)
    let changed_at: Vec<String> = out_index
        .iter()
        .zip(&done)
        .filter(|(_, d)| d.0 != d.1)
        .map(|(i, _)| i.to_string())
        .collect();
    println!(
        "lifts {n} (substeps {}, pgs {}, rest window {}): held {before} in the dataset, {after} now, {changed} changed; {:.3} CPU s per lift, {wall:.1} s wall",
        spec.lift.solver_substeps,
        spec.lift.pgs_iterations,
        spec.lift.rest_window_steps,
        cpu / n.max(1) as f64
    );
    println!("changed (lift number in file order): {}", changed_at.join(" "));
    Ok(())
}
