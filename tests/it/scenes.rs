//! Cluttered scenes: spec parsing, drop-settling invariants, determinism across thread counts,
//! the depth camera against exact ray casting, Q2 of buried and free grasps, the crop.
use std::path::Path;
use std::sync::OnceLock;

use dexfarm::assets::object_db::{prepare_all, ObjectDbSettings, PreparedObject};
use dexfarm::geometry::mesh::Part;
use dexfarm::geometry::primitives::box_mesh;
use dexfarm::hand::builtin;
use dexfarm::math::{Pose, P3, V3};
use dexfarm::rng::{stream, RngExt, Stage};
use dexfarm::scene::build::{build_scene, lowest_point_z, pair_penetration, DropObject, Pool};
use dexfarm::scene::camera::{look_at, ray_cast_pixel, render, trimesh, Drawable};
use dexfarm::scene::q2::{crop_indices, label, HandChecker, SceneGeometry};
use dexfarm::scene::spec::{CropSpec, SceneSpec};

fn objects() -> &'static Vec<PreparedObject> {
    static O: OnceLock<Vec<PreparedObject>> = OnceLock::new();
    O.get_or_init(|| prepare_all(&ObjectDbSettings { per_category: 1, ..Default::default() }, None, &|| {}).objects.iter().map(|o| (**o).clone()).collect())
}

fn spec_file(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scene_specs").join(name)
}

#[test]
fn shipped_specs_parse_and_typos_are_rejected_with_file_and_key() {
    let d = SceneSpec::load(&spec_file("default.toml")).expect("default.toml");
    assert_eq!(d, SceneSpec::default(), "default.toml must state the built-in defaults");
    let ci = SceneSpec::load(&spec_file("ci.toml")).expect("ci.toml");
    assert!(ci.scenes < d.scenes);
    let p = Path::new("specs/typo.toml");
    let e = SceneSpec::from_toml("scenes = 3\n[physics]\nfriciton = 0.5\n", p).expect_err("typo");
    let msg = e.to_string();
    println!("{msg}");
    assert!(msg.contains("specs/typo.toml") && msg.contains("friciton") && msg.contains("line 3"), "{msg}");
    let e = SceneSpec::from_toml("[physics]\ndt_s = 0.5\n", p).expect_err("range");
    let msg = e.to_string();
    println!("{msg}");
    assert!(msg.contains("physics.dt_s") && msg.contains("(0, 0.05]"), "{msg}");
    let e = SceneSpec::from_toml("[objects]\ncount_min = 4\ncount_max = 2\n", p).expect_err("order");
    assert!(e.to_string().contains("objects.count_max"), "{e}");
    let e = SceneSpec::from_toml("[camera]\npreset = \"kinect\"\n", p).expect_err("variant");
    assert!(e.to_string().contains("kinect"), "{e}");
}

#[test]
fn settled_piles_are_on_the_table_not_inside_each_other_and_stop_early() {
    let objs = objects();
    let drops: Vec<DropObject> = objs.iter().map(DropObject::new).collect();
    let spec = SceneSpec::default();
    let pool = Pool::new(&drops, &spec).expect("pool");
    for index in 0..4 {
        let s = build_scene(&pool, &spec, 7, index).expect("scene");
        println!("scene {index}: {:?} {:?}", s.instances.iter().map(|i| &i.object_id).collect::<Vec<_>>(), s.stats);
        assert_eq!(s.instances.len(), 5, "{:?}", s.stats);
        assert!(s.stats.settled_early >= 5, "every kept drop settled before the cap: {:?}", s.stats);
        assert!(s.stats.final_steps < spec.settle.max_steps, "{:?}", s.stats);
        assert!(s.stats.steps < spec.settle.max_steps * 5, "settling stops early: {:?}", s.stats);
        for (a, ia) in s.instances.iter().enumerate() {
            let low = lowest_point_z(&drops[ia.object], &ia.scene_from_object);
            assert!(low > -0.003, "{} ends {low} m below the table top", ia.object_id);
            let t = ia.scene_from_object.translation.vector;
            assert!(t.x.abs() < 0.5 && t.y.abs() < 0.4, "on the table: {t:?}");
            for ib in &s.instances[a + 1..] {
                let pen = pair_penetration(&drops[ia.object], &ia.scene_from_object, &drops[ib.object], &ib.scene_from_object);
                assert!(pen < 0.003, "{} and {} interpenetrate by {pen} m", ia.object_id, ib.object_id);
            }
        }
    }
}

#[test]
fn same_seed_same_scenes_with_1_and_2_threads() {
    use rayon::prelude::*;
    let objs = objects();
    let drops: Vec<DropObject> = objs.iter().map(DropObject::new).collect();
    let spec = SceneSpec::default();
    let pool = Pool::new(&drops, &spec).expect("pool");
    let run = |t: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(t).build().expect("pool").install(|| (0..4u64).into_par_iter().map(|i| build_scene(&pool, &spec, 11, i).expect("scene")).collect::<Vec<_>>())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a, b, "poses must be bit-identical");
    assert_ne!(a[0], a[1]);
    assert_eq!(a[2], build_scene(&pool, &spec, 11, 2).expect("scene"));
}

#[test]
fn camera_sees_the_front_face_of_a_box_at_distance_minus_half_size_and_matches_ray_casting() {
    let spec = SceneSpec::default();
    let k = spec.camera.intrinsics();
    let cube = box_mesh(V3::new(0.1, 0.1, 0.1), Part::Unknown);
    let mut table = box_mesh(V3::new(1.0, 0.8, 0.05), Part::Unknown);
    table.transform(&Pose::translation(0.0, 0.0, -0.025));
    let cube_pose = Pose::translation(0.0, 0.0, 0.05);
    // a camera on the +x axis at 0.6 m from the cube centre, level with it
    let cam = look_at(k, P3::new(0.6, 0.0, 0.05), P3::new(0.0, 0.0, 0.05));
    let items = [Drawable { mesh: &table, scene_from_mesh: Pose::identity(), id: 0, cull_back: true }, Drawable { mesh: &cube, scene_from_mesh: cube_pose, id: 1, cull_back: true }];
    let img = render(&cam, &items, spec.camera.clip_m);
    let c = (k.height as usize / 2) * k.width as usize + k.width as usize / 2;
    assert_eq!(img.segmentation[c], 1);
    assert!((img.depth[c] as f64 - 0.55).abs() < 1e-3, "front face depth {}", img.depth[c]);
    // the whole front face: 0.1 m at 0.55 m is about 615·0.1/0.55 ≈ 112 px wide, all at 0.55 m
    let cube_px: Vec<usize> = (0..img.depth.len()).filter(|&i| img.segmentation[i] == 1).collect();
    assert!(cube_px.len() > 100 * 100 && cube_px.len() < 115 * 115, "{} px", cube_px.len());
    assert!(cube_px.iter().all(|&i| (img.depth[i] as f64 - 0.55).abs() < 1e-3), "only the front face is visible from the front");
    // against exact ray casting at random pixels of a tilted view of a real object pile
    let objs = objects();
    let mug = objs.iter().find(|o| o.entry.category == "mug").expect("mug");
    let bowl = objs.iter().find(|o| o.entry.category == "bowl").expect("bowl");
    let scene_items = [
        Drawable { mesh: &table, scene_from_mesh: Pose::identity(), id: 0, cull_back: true },
        Drawable { mesh: &mug.mesh, scene_from_mesh: dexfarm::math::pose_from_xyz_rpy([0.05, 0.0, 0.05], [0.3, 0.2, 0.1]), id: 1, cull_back: true },
        Drawable { mesh: &bowl.mesh, scene_from_mesh: dexfarm::math::pose_from_xyz_rpy([-0.08, 0.05, 0.03], [0.0, 0.0, 0.7]), id: 2, cull_back: false },
    ];
    let cam = look_at(k, P3::new(0.4, -0.3, 0.5), P3::new(0.0, 0.0, 0.0));
    let img = render(&cam, &scene_items, spec.camera.clip_m);
    let casts: Vec<(Drawable, _)> = scene_items.iter().map(|d| (Drawable { mesh: d.mesh, scene_from_mesh: d.scene_from_mesh, id: d.id, cull_back: false }, trimesh(d.mesh).expect("trimesh"))).collect();
    let mut rng = stream(3, Stage::Scene, 0);
    let (mut same, mut n, mut worst) = (0, 0, 0.0f64);
    for _ in 0..3000 {
        let (u, v) = (rng.random_range(0..k.width as usize), rng.random_range(0..k.height as usize));
        let i = v * k.width as usize + u;
        let exact = ray_cast_pixel(&cam, &casts, u, v, spec.camera.clip_m);
        n += 1;
        match exact {
            Some((d, id)) if img.segmentation[i] == id => {
                same += 1;
                worst = worst.max((d - img.depth[i] as f64).abs());
            }
            None if img.segmentation[i] == dexfarm::scene::camera::NOTHING => same += 1,
            _ => {}
        }
    }
    println!("{same}/{n} pixels agree on what they see; worst depth error {worst:e} m");
    assert!(worst < 1e-3, "depth must match ray casting within 1 mm: {worst}");
    assert!(same as f64 >= 0.995 * n as f64, "only silhouette pixels may disagree: {same}/{n}");
}

#[test]
fn q2_of_a_buried_grasp_is_large_and_of_a_free_grasp_zero() {
    let objs = objects();
    let hand = builtin::load("dlr_hit2").expect("hand");
    let boxo = objs.iter().find(|o| o.entry.category == "box").expect("box");
    let can = objs.iter().find(|o| o.entry.category == "can").expect("can");
    let (db, dc) = (DropObject::new(boxo), DropObject::new(can));
    let pb = Pose::translation(0.0, 0.0, boxo.aabb.extents().z / 2.0);
    let pc = Pose::translation(0.3, 0.0, can.aabb.extents().z / 2.0);
    let geo = SceneGeometry::new(&[(boxo, &db, pb), (can, &dc, pc)]);
    let checker = HandChecker::new(&hand);
    let q = hand.open_pose.clone();
    let spec = SceneSpec::default();
    let cap = spec.labels.clearance_cap_m;
    // free: high above everything
    let free = checker.check(&geo, &Pose::translation(0.0, 0.0, 0.6), &q, usize::MAX, cap);
    assert_eq!(free.penetration_m, 0.0);
    assert_eq!(free.clearance_m, cap);
    // the wrist at the can's centre: the hand is buried in the can
    let buried = checker.check(&geo, &pc, &q, 0, cap);
    println!("buried: {buried:?}");
    assert!(buried.penetration_m > 0.01, "{buried:?}");
    // the can is excluded when it is the grasped instance
    let own = checker.check(&geo, &(pc * Pose::translation(0.0, 0.0, 0.0)), &q, 1, cap);
    assert!(own.penetration_m < buried.penetration_m, "{own:?}");
    // below the table
    let under = checker.check(&geo, &Pose::translation(0.0, 0.5, -0.05), &q, usize::MAX, cap);
    assert!(under.penetration_m > 0.03, "{under:?}");
    // classes from the labels
    let l = label(buried, free, 1.0, true, &spec.labels);
    assert_eq!((l.collides, l.class), (true, 0));
    let l = label(free, free, 1.0, true, &spec.labels);
    assert_eq!((l.collides, l.class), (false, 2));
    let l = label(free, free, 0.33, false, &spec.labels);
    assert_eq!(l.class, 1);
}

#[test]
fn crop_keeps_exactly_the_points_inside_the_cylinder() {
    let crop = CropSpec { radius_m: 0.1, height_m: 0.3, start_m: -0.05 };
    let wrist = dexfarm::math::pose_from_xyz_rpy([0.1, 0.2, 0.3], [0.4, -0.2, 1.0]);
    let a = V3::new(1.0, 0.0, 0.0);
    let pts_w = [P3::new(0.0, 0.0, 0.0), P3::new(0.24, 0.09, 0.0), P3::new(0.26, 0.0, 0.0), P3::new(-0.06, 0.0, 0.0), P3::new(0.1, 0.0, 0.11), P3::new(-0.04, 0.0, -0.099)];
    let pts: Vec<[f32; 3]> = pts_w.iter().map(|p| wrist * p).map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
    assert_eq!(crop_indices(&pts, &wrist, &a, &crop), vec![0, 1, 5]);
}

#[test]
fn q2_table_penetration_matches_the_lowest_vertex_of_the_hand_meshes() {
    // an empty scene: Q2 is the hand against the table plane only
    let hand = builtin::load("dlr_hit2").expect("hand");
    let geo = SceneGeometry::new(&[]);
    let checker = HandChecker::new(&hand);
    let mut rng = stream(5, Stage::Scene, 1);
    let meshes: Vec<(usize, dexfarm::geometry::mesh::Mesh)> =
        hand.tree.links.iter().enumerate().flat_map(|(l, link)| link.colliders.iter().map(move |c| (l, dexfarm::hand::shapes::collider_mesh(c)))).collect();
    for _ in 0..50 {
        let rpy = [rng.random::<f64>() * 6.3, rng.random::<f64>() * 6.3, rng.random::<f64>() * 6.3];
        let wrist = dexfarm::math::pose_from_xyz_rpy([0.0, 0.0, 0.05 + rng.random::<f64>() * 0.1], rpy);
        let q: Vec<f64> = hand.tree.limits().0.iter().zip(hand.tree.limits().1.iter()).map(|(lo, hi)| lo + rng.random::<f64>() * (hi - lo)).collect();
        let fk = hand.forward(&q);
        let mut low = f64::INFINITY;
        for (l, m) in &meshes {
            for v in &m.vertices {
                // collider meshes are in the link frame (shape pose applied)
                low = low.min((wrist * (fk[*l] * v)).z);
            }
        }
        let r = checker.check(&geo, &wrist, &q, usize::MAX, 0.01);
        let want = (-low).max(0.0);
        assert!((r.penetration_m - want).abs() < 1.5e-3 && r.penetration_m >= want - 1e-12, "Q2 {} vs lowest mesh vertex {}", r.penetration_m, want);
    }
}
