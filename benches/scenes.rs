//! Scene stage benchmark: time per part for 5-object scenes on the built-in objects (one per
//! category), one thread. Prints a table of medians over several repetitions.
//! `cargo bench --bench scenes [-- REPS]` (`DEXFARM_BENCH_CCD=0`: `physics.ccd = false`); with
//! `DEXFARM_BENCH_EXPORT_DROPS=FILE` it also writes the objects' convex parts for the MuJoCo
//! baseline (`scripts/bench_settle_mujoco.py FILE`).
use std::time::Instant;

use dexfarm::assets::object_db::{ObjectDbSettings, prepare_all};
use dexfarm::geometry::mesh::Part;
use dexfarm::hand::builtin;
use dexfarm::math::{P3, Pose, V3};
use dexfarm::rng::{RngExt, Stage, stream};
use dexfarm::scene::build::{DropObject, Pool, build_scene};
use dexfarm::scene::camera::{Drawable, render, sample_camera};
use dexfarm::scene::q2::{HandChecker, SceneGeometry};
use dexfarm::scene::spec::SceneSpec;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let reps: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(5);
    let objs = prepare_all(
        &ObjectDbSettings {
            per_category: 1,
            ..Default::default()
        },
        None,
        &|| {},
    )
    .objects;
    let drops: Vec<DropObject> = objs.iter().map(|o| DropObject::new(o)).collect();
    // the same objects for the MuJoCo baseline (`scripts/bench_settle_mujoco.py`): each object's
    // convex parts (vertices, object frame, m)
    if let Some(path) = std::env::var_os("DEXFARM_BENCH_EXPORT_DROPS") {
        let parts = |o: &dexfarm::assets::object_db::PreparedObject| {
            o.convex_parts
                .iter()
                .map(|p| p.vertices.iter().map(|v| [v.x, v.y, v.z]).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        };
        let out: Vec<_> = objs.iter().map(|o| serde_json::json!({ "id": o.entry.name, "category": o.entry.category, "parts": parts(o) })).collect();
        std::fs::write(&path, serde_json::to_vec(&out).expect("json")).expect("write the exported drops");
        eprintln!("wrote {} objects to {}", out.len(), path.to_string_lossy());
    }
    // DEXFARM_BENCH_CCD=0: the drop without rapier's CCD (`physics.ccd = false`)
    let mut spec = SceneSpec::default();
    spec.physics.ccd = std::env::var("DEXFARM_BENCH_CCD").map_or(true, |v| v != "0");
    let pool = Pool::new(&drops, &spec).expect("pool");
    let scenes_per_rep = 16u64;
    let hand = builtin::load("dlr_hit2").expect("hand");
    let checker = HandChecker::new(&hand);
    let [sx, sy] = spec.table.size_m;
    let mut table =
        dexfarm::geometry::primitives::box_mesh(V3::new(sx, sy, spec.table.thickness_m), Part::Unknown);
    table.transform(&Pose::translation(0.0, 0.0, -spec.table.thickness_m / 2.0));
    let (mut settle, mut image, mut q2, mut q2v2, mut rays) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut steps = 0u32;
    let mut sink = 0.0;
    for rep in 0..reps {
        let t = Instant::now();
        let scenes: Vec<_> = (0..scenes_per_rep)
            .map(|i| build_scene(&pool, &spec, rep as u64, i).expect("scene"))
            .collect();
        settle.push(t.elapsed().as_secs_f64() / scenes_per_rep as f64);
        steps += scenes.iter().map(|s| s.stats.steps).sum::<u32>();
        let mut rng = stream(rep as u64, Stage::Scene, 99);
        let t = Instant::now();
        for s in &scenes {
            let mut items = vec![Drawable {
                mesh: &table,
                scene_from_mesh: Pose::identity(),
                id: 0,
                cull_back: true,
            }];
            for (k, i) in s.instances.iter().enumerate() {
                items.push(Drawable {
                    mesh: &objs[i.object].mesh,
                    scene_from_mesh: i.scene_from_object,
                    id: k as u16 + 1,
                    cull_back: objs[i.object].watertight,
                });
            }
            let cam = sample_camera(&spec.camera, &mut rng);
            let img = render(&cam, &items, spec.camera.clip_m);
            sink += img.depth[img.depth.len() / 2] as f64;
        }
        image.push(t.elapsed().as_secs_f64() / scenes.len() as f64);
        // the exact alternative: parry ray casting (BVH per mesh) through 20,000 random pixels
        {
            let s = &scenes[0];
            let mut casts = vec![(
                Drawable {
                    mesh: &table,
                    scene_from_mesh: Pose::identity(),
                    id: 0,
                    cull_back: true,
                },
                dexfarm::scene::camera::trimesh(&table).expect("table"),
            )];
            for (k, i) in s.instances.iter().enumerate() {
                let m = &objs[i.object].mesh;
                casts.push((
                    Drawable {
                        mesh: m,
                        scene_from_mesh: i.scene_from_object,
                        id: k as u16 + 1,
                        cull_back: true,
                    },
                    dexfarm::scene::camera::trimesh(m).expect("trimesh"),
                ));
            }
            let cam = sample_camera(&spec.camera, &mut rng);
            let k = cam.intrinsics;
            let px: Vec<(usize, usize)> = (0..20_000)
                .map(|_| {
                    (
                        rng.random_range(0..k.width as usize),
                        rng.random_range(0..k.height as usize),
                    )
                })
                .collect();
            let t = Instant::now();
            for &(u, v) in &px {
                if let Some((d, _)) =
                    dexfarm::scene::camera::ray_cast_pixel(&cam, &casts, u, v, spec.camera.clip_m)
                {
                    sink += d;
                }
            }
            rays.push(px.len() as f64 / t.elapsed().as_secs_f64());
        }
        // Q2: grasp-like poses, the palm 8–12 cm from each instance's centre facing it
        let mut n = 0usize;
        let (mut dt, mut dt2) = (0.0, 0.0);
        for s in &scenes {
            let geo_in: Vec<_> = s
                .instances
                .iter()
                .map(|i| (&*objs[i.object], &drops[i.object], i.scene_from_object))
                .collect();
            let geo = SceneGeometry::new(&geo_in);
            let mut poses = Vec::new();
            for (k, inst) in s.instances.iter().enumerate() {
                let c = inst.scene_from_object * P3::from(objs[inst.object].aabb.center().coords);
                for _ in 0..32 {
                    let d = V3::new(
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() * 0.5 + 0.1,
                    )
                    .normalize();
                    let pos = c + d * (0.08 + 0.04 * rng.random::<f64>());
                    let rot = nalgebra::UnitQuaternion::rotation_between(&hand.approach_wrist, &(-d))
                        .unwrap_or_else(nalgebra::UnitQuaternion::identity);
                    poses.push((k, Pose::from_parts(nalgebra::Translation3::from(pos.coords), rot)));
                }
            }
            let t = Instant::now();
            for (k, p) in &poses {
                let r = checker.check(&geo, p, &hand.open_pose, *k, spec.labels.clearance_cap_m);
                sink += r.penetration_m;
            }
            dt += t.elapsed().as_secs_f64();
            n += poses.len();
            // Q2 v2: the same grasps executed, from a pregrasp backed off 5 cm along the approach
            let t = Instant::now();
            for (k, p) in &poses {
                let pre = Pose::from_parts(
                    nalgebra::Translation3::from(
                        p.translation.vector - p.rotation * hand.approach_wrist * 0.05,
                    ),
                    p.rotation,
                );
                let e = checker.check_execution(
                    &geo,
                    &pre,
                    &hand.open_pose,
                    p,
                    &hand.open_pose,
                    &hand.open_pose,
                    *k,
                    spec.labels.clearance_cap_m,
                    spec.labels.approach_configs,
                );
                sink += e.approach_penetration_m;
            }
            dt2 += t.elapsed().as_secs_f64();
        }
        q2.push(n as f64 / dt);
        q2v2.push(n as f64 / dt2);
    }
    let (s, i, q, q_exec, r) = (
        median(settle),
        median(image),
        median(q2),
        median(q2v2),
        median(rays),
    );
    let k = spec.camera.intrinsics();
    println!(
        "scene stage, 5 objects per scene, one thread, median of {reps} × {scenes_per_rep} scenes (sink {sink:.3})"
    );
    println!("| part | per item | per second per core | target |");
    println!("|---|---|---|---|");
    println!(
        "| drop-settling ({:.0} steps/scene) | {:.1} ms/scene | {:.1} scenes/s | 16 |",
        steps as f64 / (reps as f64 * scenes_per_rep as f64),
        s * 1e3,
        1.0 / s
    );
    println!(
        "| depth image {}×{} (z-buffer) | {:.2} ms | {:.0} images/s | 100 |",
        k.width,
        k.height,
        i * 1e3,
        1.0 / i
    );
    println!(
        "| depth image by parry ray casting ({:.2} M rays/s) | {:.0} ms | {:.1} images/s | — |",
        r / 1e6,
        (k.width * k.height) as f64 / r * 1e3,
        r / (k.width * k.height) as f64
    );
    println!(
        "| Q2 hand-vs-scene check (dlr_hit2) | {:.1} µs | {:.0} checks/s | 50,000 |",
        1e6 / q,
        q
    );
    println!(
        "| Q2 v2: a grasp's execution ({} approach configurations + squeeze, dlr_hit2) | {:.1} µs | {:.0} grasps/s | — |",
        spec.labels.approach_configs + 1,
        1e6 / q_exec,
        q_exec
    );
}
