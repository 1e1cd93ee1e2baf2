//! Cluttered scenes: spec parsing, drop-settling invariants, determinism across thread counts,
//! the depth camera against exact ray casting, Q2 of buried and free grasps, the crop.
//!
//! (Over 600 lines: the integration tests of one area (scenes), one module per area as in the rest
//! of `tests/it/`.)
use std::path::Path;
use std::sync::OnceLock;

use dexfarm::assets::object_db::{ObjectDbSettings, PreparedObject, prepare_all};
use dexfarm::farm::RunSpec;
use dexfarm::geometry::mesh::Part;
use dexfarm::geometry::primitives::box_mesh;
use dexfarm::hand::builtin;
use dexfarm::math::{P3, Pose, V3};
use dexfarm::rng::{RngExt, Stage, stream};
use dexfarm::scene::build::{DropObject, Pool, build_scene, lowest_point_z, pair_penetration};
use dexfarm::scene::camera::{Drawable, look_at, ray_cast_pixel, render, trimesh};
use dexfarm::scene::q2::{HandChecker, SceneGeometry, crop_indices, label};
use dexfarm::scene::spec::{CropSpec, SceneSpec};

fn objects() -> &'static Vec<PreparedObject> {
    static O: OnceLock<Vec<PreparedObject>> = OnceLock::new();
    O.get_or_init(|| {
        prepare_all(
            &ObjectDbSettings {
                per_category: 1,
                ..Default::default()
            },
            None,
            &|| {},
        )
        .objects
        .iter()
        .map(|o| (**o).clone())
        .collect()
    })
}

fn spec_file(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scene_specs")
        .join(name)
}

#[test]
fn shipped_specs_parse_and_typos_are_rejected_with_file_and_key() {
    let run = RunSpec::load(Some(&spec_file("default.toml"))).expect("default.toml");
    assert_eq!(
        run,
        RunSpec::default(),
        "default.toml must state the built-in defaults"
    );
    let d = run.scene;
    assert_eq!(d, SceneSpec::default());
    let ci = RunSpec::load(Some(&spec_file("ci.toml"))).expect("ci.toml").scene;
    assert!(ci.scenes < d.scenes);
    let p = Path::new("specs/typo.toml");
    let e = RunSpec::from_toml("scenes = 3\n[physics]\nfriciton = 0.5\n", p).expect_err("typo");
    let msg = e.to_string();
    println!("{msg}");
    assert!(
        msg.contains("specs/typo.toml") && msg.contains("friciton") && msg.contains("line 3"),
        "{msg}"
    );
    let e = RunSpec::from_toml("[physics]\ndt_s = 0.5\n", p).expect_err("range");
    let msg = e.to_string();
    println!("{msg}");
    assert!(msg.contains("physics.dt_s") && msg.contains("(0, 0.05]"), "{msg}");
    let e = RunSpec::from_toml("[objects]\ncount_min = 4\ncount_max = 2\n", p).expect_err("order");
    assert!(e.to_string().contains("objects.count_max"), "{e}");
    let e = RunSpec::from_toml("[camera]\npreset = \"kinect\"\n", p).expect_err("variant");
    assert!(e.to_string().contains("kinect"), "{e}");
    // issue #32's corpus: a wrong type and an unknown table
    let e = RunSpec::from_toml("scenes = \"many\"\n", p).expect_err("type");
    assert!(
        e.to_string().contains("specs/typo.toml") && e.to_string().contains("line 1"),
        "{e}"
    );
    let e = RunSpec::from_toml("[lfit]\nheight_m = 0.1\n", p).expect_err("unknown table");
    assert!(
        e.to_string().contains("specs/typo.toml") && e.to_string().contains("lfit"),
        "{e}"
    );
}

#[test]
fn settled_piles_are_on_the_table_not_inside_each_other_and_stop_early() {
    let objs = objects();
    let drops: Vec<DropObject> = objs.iter().map(DropObject::new).collect();
    let spec = SceneSpec::default();
    let pool = Pool::new(&drops, &spec).expect("pool");
    for index in 0..4 {
        let s = build_scene(&pool, &spec, 7, index).expect("scene");
        println!(
            "scene {index}: {:?} {:?}",
            s.instances.iter().map(|i| &i.object_id).collect::<Vec<_>>(),
            s.stats
        );
        assert_eq!(s.instances.len(), 5, "{:?}", s.stats);
        assert!(
            s.stats.settled_early >= 5,
            "every kept drop settled before the cap: {:?}",
            s.stats
        );
        assert!(s.stats.final_steps < spec.settle.max_steps, "{:?}", s.stats);
        assert!(
            s.stats.steps < spec.settle.max_steps * 5,
            "settling stops early: {:?}",
            s.stats
        );
        for (a, ia) in s.instances.iter().enumerate() {
            let low = lowest_point_z(&drops[ia.object], &ia.scene_from_object);
            assert!(low > -0.003, "{} ends {low} m below the table top", ia.object_id);
            let t = ia.scene_from_object.translation.vector;
            assert!(t.x.abs() < 0.5 && t.y.abs() < 0.4, "on the table: {t:?}");
            for ib in &s.instances[a + 1..] {
                let pen = pair_penetration(
                    &drops[ia.object],
                    &ia.scene_from_object,
                    &drops[ib.object],
                    &ib.scene_from_object,
                );
                assert!(
                    pen <= s.stats.rest_penetration_m,
                    "{} and {} interpenetrate by {pen} m, more than the recorded deepest",
                    ia.object_id,
                    ib.object_id
                );
            }
        }
        // at rest (issue 29): the rest check passed and nothing interpenetrates by more than 1 mm
        assert!(
            s.stats.rest_drift_m <= spec.settle.rest_max_drift_m
                && s.stats.rest_drift_rad <= spec.settle.rest_max_drift_rad,
            "{:?}",
            s.stats
        );
        assert!(
            s.stats.rest_penetration_m <= 0.001 && s.stats.rest_table_penetration_m <= 0.001,
            "{:?}",
            s.stats
        );
    }
}

/// Issue 29: a settled scene, re-simulated from its recorded poses in a fresh rapier world
/// (new contacts, no damping at all, every body awake) for 1 s, stays put within 2 mm and 2°.
#[test]
fn issue_29_a_settled_scene_resimulated_from_its_poses_stays_put() {
    use dexfarm::math::{from_parry_pose, to_parry_pose};
    use rapier3d_f64::prelude as rp;
    let objs = objects();
    let drops: Vec<DropObject> = objs.iter().map(DropObject::new).collect();
    let spec = SceneSpec::default();
    let pool = Pool::new(&drops, &spec).expect("pool");
    let ph = &spec.physics;
    let mut worst = (0.0f64, 0.0f64);
    for index in 0..6 {
        let s = build_scene(&pool, &spec, 3, index).unwrap_or_else(|e| panic!("scene {index}: {e}"));
        let mut world = rp::PhysicsWorld {
            gravity: rp::Vector::new(0.0, 0.0, -ph.gravity_m_s2),
            ..Default::default()
        };
        world.integration_parameters.dt = ph.dt_s;
        world.integration_parameters.contact_recycling = false;
        world.integration_parameters.contact_clustering = false;
        // the scene's contact stiffness: with rapier's softer default the pile sinks into itself
        // by tenths of a millimetre and tips (measured: 2.8 mm and 3.6° in scene 3)
        world.integration_parameters.contact_softness.natural_frequency = ph.contact_stiffness_hz;
        let [sx, sy] = spec.table.size_m;
        let table = world.insert_body(rp::RigidBodyBuilder::fixed().translation(rp::Vector::new(
            0.0,
            0.0,
            -spec.table.thickness_m / 2.0,
        )));
        world.insert_collider(
            rp::ColliderBuilder::cuboid(sx / 2.0, sy / 2.0, spec.table.thickness_m / 2.0)
                .friction(ph.friction),
            Some(table),
        );
        let handles: Vec<_> = s
            .instances
            .iter()
            .map(|i| {
                let h = world.insert_body(
                    rp::RigidBodyBuilder::dynamic()
                        .pose(to_parry_pose(&i.scene_from_object))
                        .can_sleep(false),
                );
                world.insert_collider(
                    rp::ColliderBuilder::new(drops[i.object].shape.clone())
                        .density(ph.density_kg_m3)
                        .friction(ph.friction),
                    Some(h),
                );
                h
            })
            .collect();
        let (mut d, mut r) = (0.0f64, 0.0f64);
        for _ in 0..(1.0 / ph.dt_s).round() as usize {
            world.step();
            for (h, i) in handles.iter().zip(&s.instances) {
                let p = from_parry_pose(world.bodies[*h].position());
                d = d.max((p.translation.vector - i.scene_from_object.translation.vector).norm());
                r = r.max(p.rotation.angle_to(&i.scene_from_object.rotation));
            }
        }
        println!(
            "scene {index}: re-simulated drift {d:.5} m {:.3}°; recorded {:?}",
            r.to_degrees(),
            s.stats
        );
        worst = (worst.0.max(d), worst.1.max(r));
    }
    assert!(
        worst.0 <= 0.002 && worst.1 <= 2f64.to_radians(),
        "worst drift {worst:?}"
    );
}

#[test]
fn same_seed_same_scenes_with_1_and_2_threads() {
    use rayon::prelude::*;
    let objs = objects();
    let drops: Vec<DropObject> = objs.iter().map(DropObject::new).collect();
    let spec = SceneSpec::default();
    let pool = Pool::new(&drops, &spec).expect("pool");
    let run = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .expect("pool")
            .install(|| {
                (0..4u64)
                    .into_par_iter()
                    .map(|i| build_scene(&pool, &spec, 11, i).expect("scene"))
                    .collect::<Vec<_>>()
            })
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
    let items = [
        Drawable {
            mesh: &table,
            scene_from_mesh: Pose::identity(),
            id: 0,
            cull_back: true,
        },
        Drawable {
            mesh: &cube,
            scene_from_mesh: cube_pose,
            id: 1,
            cull_back: true,
        },
    ];
    let img = render(&cam, &items, spec.camera.clip_m);
    let c = (k.height as usize / 2) * k.width as usize + k.width as usize / 2;
    assert_eq!(img.segmentation[c], 1);
    assert!(
        (img.depth[c] as f64 - 0.55).abs() < 1e-3,
        "front face depth {}",
        img.depth[c]
    );
    // the whole front face: 0.1 m at 0.55 m is about 615·0.1/0.55 ≈ 112 px wide, all at 0.55 m
    let cube_px: Vec<usize> = (0..img.depth.len())
        .filter(|&i| img.segmentation[i] == 1)
        .collect();
    assert!(
        cube_px.len() > 100 * 100 && cube_px.len() < 115 * 115,
        "{} px",
        cube_px.len()
    );
    assert!(
        cube_px.iter().all(|&i| (img.depth[i] as f64 - 0.55).abs() < 1e-3),
        "only the front face is visible from the front"
    );
    // against exact ray casting at random pixels of a tilted view of a real object pile
    let objs = objects();
    let mug = objs.iter().find(|o| o.entry.category == "mug").expect("mug");
    let bowl = objs.iter().find(|o| o.entry.category == "bowl").expect("bowl");
    let scene_items = [
        Drawable {
            mesh: &table,
            scene_from_mesh: Pose::identity(),
            id: 0,
            cull_back: true,
        },
        Drawable {
            mesh: &mug.mesh,
            scene_from_mesh: dexfarm::math::pose_from_xyz_rpy([0.05, 0.0, 0.05], [0.3, 0.2, 0.1]),
            id: 1,
            cull_back: true,
        },
        Drawable {
            mesh: &bowl.mesh,
            scene_from_mesh: dexfarm::math::pose_from_xyz_rpy([-0.08, 0.05, 0.03], [0.0, 0.0, 0.7]),
            id: 2,
            cull_back: false,
        },
    ];
    let cam = look_at(k, P3::new(0.4, -0.3, 0.5), P3::new(0.0, 0.0, 0.0));
    let img = render(&cam, &scene_items, spec.camera.clip_m);
    let casts: Vec<(Drawable, _)> = scene_items
        .iter()
        .map(|d| {
            (
                Drawable {
                    mesh: d.mesh,
                    scene_from_mesh: d.scene_from_mesh,
                    id: d.id,
                    cull_back: false,
                },
                trimesh(d.mesh).expect("trimesh"),
            )
        })
        .collect();
    let mut rng = stream(3, Stage::Scene, 0);
    let (mut same, mut n, mut worst) = (0, 0, 0.0f64);
    for _ in 0..3000 {
        let (u, v) = (
            rng.random_range(0..k.width as usize),
            rng.random_range(0..k.height as usize),
        );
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
    assert!(
        same as f64 >= 0.995 * n as f64,
        "only silhouette pixels may disagree: {same}/{n}"
    );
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
    // classes from the labels: the hand held still at the free pose, and buried in the can
    let still = |w: &Pose, exclude| checker.check_execution(&geo, w, &q, w, &q, &q, exclude, cap, 10);
    let l = label(still(&pc, 0), 1.0, true, true, f64::NAN, &spec.labels);
    assert_eq!((l.collides, l.class), (true, 0));
    let free_exec = still(&Pose::translation(0.0, 0.0, 0.6), usize::MAX);
    assert_eq!(free_exec.grasp, free);
    // free and passing the cheap checks: a lift candidate, class 2 once its lift holds
    let mut l = label(free_exec, 1.0, true, true, f64::NAN, &spec.labels);
    assert_eq!((l.collides, l.lift_candidate, l.class), (false, true, 1));
    l.lifted(true);
    assert_eq!(l.class, 2);
    let mut l = label(free_exec, 0.33, false, true, f64::NAN, &spec.labels);
    assert!(!l.lift_candidate);
    l.lifted(true);
    assert_eq!(l.class, 1, "not a candidate: a lift does not make it positive");
}

/// Issue 29: Q2 along the approach. The hand slides sideways through a neighbour on the way
/// from a free pregrasp to a free grasp: the pregrasp and grasp checks alone pass it, the
/// approach does not; and a squeeze into a neighbour collides though the approach is clear.
#[test]
fn issue_29_an_approach_through_a_neighbour_is_class_0_though_its_ends_are_free() {
    let objs = objects();
    let hand = builtin::load("dlr_hit2").expect("hand");
    let boxo = objs.iter().find(|o| o.entry.category == "box").expect("box");
    let can = objs.iter().find(|o| o.entry.category == "can").expect("can");
    let (db, dc) = (DropObject::new(boxo), DropObject::new(can));
    // the target (instance 0, excluded) far away; the neighbour can (instance 1) at the origin
    let pb = Pose::translation(0.0, 0.8, boxo.aabb.extents().z / 2.0);
    let pc = Pose::translation(0.0, 0.0, can.aabb.extents().z / 2.0);
    let geo = SceneGeometry::new(&[(boxo, &db, pb), (can, &dc, pc)]);
    let checker = HandChecker::new(&hand);
    let spec = SceneSpec::default();
    let cap = spec.labels.clearance_cap_m;
    let q = hand.open_pose.clone();
    // the wrist 8 cm above the table, moving along x from one side of the can to the other
    let (pre, grasp) = (
        Pose::translation(-0.35, 0.0, 0.08),
        Pose::translation(0.35, 0.0, 0.08),
    );
    let e = checker.check_execution(
        &geo,
        &pre,
        &q,
        &grasp,
        &q,
        &q,
        0,
        cap,
        spec.labels.approach_configs,
    );
    println!("{e:?}");
    assert!(
        e.pregrasp.clearance_m >= spec.labels.clearance_m && e.grasp.penetration_m == 0.0,
        "the ends must be free: {e:?}"
    );
    assert_eq!(
        e.squeeze, e.grasp,
        "squeeze joints = grasp joints: the same check"
    );
    assert!(
        e.approach_penetration_m > 0.01,
        "the middle of the approach is inside the can: {e:?}"
    );
    assert!(
        (0.3..=0.7).contains(&e.approach_min_at),
        "deepest near the middle: {e:?}"
    );
    assert_eq!(e.approach_min_clearance_m, -e.approach_penetration_m);
    let l = label(e, 1.0, true, true, f64::NAN, &spec.labels);
    assert_eq!((l.collides, l.class), (true, 0));
    // the same approach with the can as the grasped instance: nothing else is in the way
    let own = checker.check_execution(
        &geo,
        &pre,
        &q,
        &grasp,
        &q,
        &q,
        1,
        cap,
        spec.labels.approach_configs,
    );
    // free of the neighbour: a lift candidate, class 2 once its lift in the pile holds
    let mut l = label(own, 1.0, true, true, f64::NAN, &spec.labels);
    assert!(l.lift_candidate && l.class == 1, "{own:?}");
    l.lifted(true);
    assert_eq!(l.class, 2, "{own:?}");
    // the hand still beside the can (held up at the height of the fingers: Q2 needs no physics)
    // at a pose where closing its fingers reaches into it
    let up = Pose::translation(0.0, 0.0, 0.2);
    let geo = SceneGeometry::new(&[(boxo, &db, pb), (can, &dc, up)]);
    let (lo, hi) = hand.tree.limits();
    let closed: Vec<f64> = lo.iter().zip(&hi).map(|(a, b)| a + 0.9 * (b - a)).collect();
    let poses = (1..=40)
        .flat_map(|i| (0..=10).map(move |j| Pose::translation(-0.005 * i as f64, 0.0, 0.02 * j as f64)));
    let hit = poses
        .map(|w| checker.check_execution(&geo, &w, &q, &w, &q, &closed, 0, cap, 10))
        .find(|s| {
            s.approach_penetration_m == 0.0
                && s.pregrasp.clearance_m >= spec.labels.clearance_m
                && s.squeeze.penetration_m > 0.002
        });
    let s = hit.expect("some pose beside the can is clear with open fingers and closes into it");
    println!("squeeze into the can: {s:?}");
    assert_eq!(
        label(s, 1.0, true, true, f64::NAN, &spec.labels).class,
        0,
        "{s:?}"
    );
}

#[test]
fn crop_keeps_exactly_the_points_inside_the_cylinder() {
    let crop = CropSpec {
        radius_m: 0.1,
        height_m: 0.3,
        start_m: -0.05,
    };
    let wrist = dexfarm::math::pose_from_xyz_rpy([0.1, 0.2, 0.3], [0.4, -0.2, 1.0]);
    let a = V3::new(1.0, 0.0, 0.0);
    let pts_w = [
        P3::new(0.0, 0.0, 0.0),
        P3::new(0.24, 0.09, 0.0),
        P3::new(0.26, 0.0, 0.0),
        P3::new(-0.06, 0.0, 0.0),
        P3::new(0.1, 0.0, 0.11),
        P3::new(-0.04, 0.0, -0.099),
    ];
    let pts: Vec<[f32; 3]> = pts_w
        .iter()
        .map(|p| wrist * p)
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    assert_eq!(crop_indices(&pts, &wrist, &a, &crop), vec![0, 1, 5]);
}

#[test]
fn q2_table_penetration_matches_the_lowest_vertex_of_the_hand_meshes() {
    // an empty scene: Q2 is the hand against the table plane only
    let hand = builtin::load("dlr_hit2").expect("hand");
    let geo = SceneGeometry::new(&[]);
    let checker = HandChecker::new(&hand);
    let mut rng = stream(5, Stage::Scene, 1);
    let meshes: Vec<(usize, dexfarm::geometry::mesh::Mesh)> = hand
        .tree
        .links
        .iter()
        .enumerate()
        .flat_map(|(l, link)| {
            link.colliders
                .iter()
                .map(move |c| (l, dexfarm::hand::shapes::collider_mesh(c)))
        })
        .collect();
    for _ in 0..50 {
        let rpy = [
            rng.random::<f64>() * 6.3,
            rng.random::<f64>() * 6.3,
            rng.random::<f64>() * 6.3,
        ];
        let wrist = dexfarm::math::pose_from_xyz_rpy([0.0, 0.0, 0.05 + rng.random::<f64>() * 0.1], rpy);
        let q: Vec<f64> = hand
            .tree
            .limits()
            .0
            .iter()
            .zip(hand.tree.limits().1.iter())
            .map(|(lo, hi)| lo + rng.random::<f64>() * (hi - lo))
            .collect();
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
        assert!(
            (r.penetration_m - want).abs() < 1.5e-3 && r.penetration_m >= want - 1e-12,
            "Q2 {} vs lowest mesh vertex {}",
            r.penetration_m,
            want
        );
    }
}

/// The pinch from above of the lift tests: the two-finger test hand (its palm raised 10 cm
/// above the fingers) prepared for execution, the 4 cm cube's drop shape, and the grasp's wrist
/// poses (scene frame): the approach (wrist +z) points down, the fingers span z 5–45 mm about
/// the cube's faces (which they touch at q = 0.005) when the cube rests on the table, and the
/// pregrasp is 5 cm higher with the fingers open.
struct PinchFromAbove {
    _tmp: tempfile::TempDir,
    hand: dexfarm::hand::HandModel,
    cube: DropObject,
    q1: dexfarm::quality::Q1Settings,
    model: dexfarm::quality::executed::ExecutionModel,
    grasp: Pose,
    pre: Pose,
}

impl PinchFromAbove {
    fn new() -> Self {
        let tmp = tempfile::tempdir().expect("tmp");
        let urdf =
            crate::grasp::PINCH_URDF.replace(r#"<origin xyz="0 0 -0.05"/>"#, r#"<origin xyz="0 0 -0.10"/>"#);
        let (hand, cube) = crate::grasp::hand_and_cube(tmp.path(), &urdf);
        let q1 = dexfarm::quality::Q1Settings::default();
        let model = dexfarm::quality::executed::ExecutionModel::new(&hand, &q1);
        let down = nalgebra::UnitQuaternion::from_axis_angle(&V3::x_axis(), std::f64::consts::PI);
        let grasp = Pose::from_parts(nalgebra::Translation3::new(0.0, 0.0, 0.025), down);
        Self {
            _tmp: tmp,
            hand,
            cube: DropObject::new(&cube),
            q1,
            model,
            pre: Pose::translation(0.0, 0.0, 0.05) * grasp,
            grasp,
        }
    }

    /// The grasp closing to `q` and squeezing to `squeeze`.
    fn grasp<'a>(&'a self, q: &'a [f64], squeeze: &'a [f64]) -> dexfarm::quality::ExecutedGrasp<'a> {
        dexfarm::quality::ExecutedGrasp {
            pregrasp_world_from_wrist: &self.pre,
            pregrasp_q: &[0.0, 0.0],
            world_from_wrist: &self.grasp,
            q,
            squeeze_q: squeeze,
        }
    }

    /// Lift instance `target` of `instances` (poses of the cube) with `g` under `spec`.
    fn lift(
        &self,
        spec: &SceneSpec,
        instances: &[Pose],
        target: usize,
        g: &dexfarm::quality::ExecutedGrasp,
    ) -> dexfarm::scene::LiftResult {
        let piles: Vec<(&DropObject, Pose)> = instances.iter().map(|p| (&self.cube, *p)).collect();
        dexfarm::scene::lift::lift(spec, &piles, target, &self.hand, &self.model, &self.q1, g)
    }
}

/// Issue 29: grasp and lift in the pile. A 4 cm cube on the table, pinched from above by the
/// two-finger test hand (its palm raised 10 cm above the fingers), rises with the wrist; the same
/// grasp with a second cube resting on the first fails: the second cube does not stay put.
#[test]
fn issue_29_a_lone_box_lifted_from_above_succeeds_and_with_a_box_on_top_fails() {
    use dexfarm::quality::ExecutedGrasp;
    use dexfarm::scene::lift::lift;
    let p = PinchFromAbove::new();
    let (hand, d, q1, model, pre, grasp) = (&p.hand, &p.cube, &p.q1, &p.model, p.pre, p.grasp);
    let spec = SceneSpec::default();
    let g = p.grasp(&[0.005, 0.005], &[0.009, 0.009]);
    let bottom = Pose::translation(0.0, 0.0, 0.02);
    let alone = lift(&spec, &[(d, bottom)], 0, hand, model, q1, &g);
    println!("alone: {alone:?}");
    assert!(
        alone.success && alone.rise_m > 0.19 && alone.carry_error_m < 0.005,
        "{alone:?}"
    );
    let top = Pose::translation(0.0, 0.0, 0.06);
    let stacked = lift(&spec, &[(d, bottom), (d, top)], 0, hand, model, q1, &g);
    println!("with a cube on top: {stacked:?}");
    assert!(
        !stacked.success && stacked.other_displacement_m > spec.lift.max_other_displacement_m,
        "{stacked:?}"
    );
    // the same lift of the top cube's neighbour: the result does not depend on instance order
    let swapped = lift(&spec, &[(d, top), (d, bottom)], 1, hand, model, q1, &g);
    assert_eq!(swapped.success, stacked.success);
    assert!(!alone.rejected && !stacked.rejected);
    // the rejection: the same grasp 8 cm lower (the fingers' pregrasp, z 55–95 mm before, 2.5 cm
    // into the table) is not executed, and nor is a pregrasp with a finger inside a neighbour
    let sunk = Pose::translation(0.0, 0.0, -0.08);
    let (pre_low, grasp_low) = (sunk * pre, sunk * grasp);
    let low = ExecutedGrasp {
        pregrasp_world_from_wrist: &pre_low,
        world_from_wrist: &grasp_low,
        ..g
    };
    let r = lift(&spec, &[(d, sunk * bottom)], 0, hand, model, q1, &low);
    assert_eq!(
        r,
        dexfarm::scene::LiftResult::rejected(spec.lift.height_m),
        "{r:?}"
    );
    assert!(!r.success && r.rejected);
    let inside = Pose::translation(0.0, 0.03, 0.075);
    let r = lift(&spec, &[(d, bottom), (d, inside)], 0, hand, model, q1, &g);
    assert!(r.rejected && !r.success, "a pregrasp inside the neighbour: {r:?}");
}

/// Issue 46: class 2 is the grasp executed in the pile. The lone cube's pinch from above is a
/// lift candidate and its lift holds: class 2. The same pinch with the fingers left open (they
/// never close on the cube) leaves the cube on the table: a negative, though the cheap checks
/// pass. With a neighbour standing where a finger comes down (its top under the finger's path,
/// clear of the pregrasp), the execution shoves the neighbour: beyond the tolerance on the
/// others' displacement it is not class 2.
#[test]
fn issue_46_class_2_is_a_lift_that_held_in_the_pile() {
    let p = PinchFromAbove::new();
    let spec = SceneSpec::default();
    let l = &spec.labels;
    let g = p.grasp(&[0.005, 0.005], &[0.009, 0.009]);
    let bottom = Pose::translation(0.0, 0.0, 0.02);
    // the cheap checks of a positive pass for all three (Q1 1, valid, gravity trial, nothing on it)
    assert!(l.lift_candidate(1.0, true, true, f64::NAN));
    let class_of = |r: &dexfarm::scene::LiftResult| l.class(false, 1.0, true, true, f64::NAN, r.success);
    let held = p.lift(&spec, &[bottom], 0, &g);
    assert!(held.success, "{held:?}");
    assert_eq!(class_of(&held), 2);
    let open = p.grasp(&[0.0, 0.0], &[0.0, 0.0]);
    let left = p.lift(&spec, &[bottom], 0, &open);
    println!("fingers open: {left:?}");
    assert!(
        !left.success && !left.rejected && left.rise_m < 0.01,
        "the cube stays on the table: {left:?}"
    );
    assert_eq!(class_of(&left), 1);
    // the neighbour's top face (z = 4 cm) lies under the +y finger (|y| 25–35 mm at q = 0),
    // 15 mm below the finger's tip at the pregrasp: the finger comes down on it and shoves it
    // aside (Q2 would call the grasp a collision; here only the execution is judged)
    let beside = Pose::translation(0.0, 0.047, 0.02);
    let shoved = p.lift(&spec, &[bottom, beside], 0, &g);
    println!("a neighbour under a finger's path: {shoved:?}");
    assert!(
        !shoved.rejected && shoved.other_displacement_m > 0.003,
        "the execution moves the neighbour: {shoved:?}"
    );
    // every step counts against the tolerance (`lift.max_other_displacement_m`): with 3 mm the
    // execution that moved the neighbour fails and is not class 2, the lone cube's still holds
    let mut strict = spec.clone();
    strict.lift.max_other_displacement_m = 0.003;
    let shoved = p.lift(&strict, &[bottom, beside], 0, &g);
    assert!(
        !shoved.success && shoved.other_displacement_m > 0.003,
        "{shoved:?}"
    );
    assert_eq!(class_of(&shoved), 1);
    assert!(p.lift(&strict, &[bottom], 0, &g).success);
}

/// Issue 46: the lift's hold stops at rest once moving on at the last window's pace could not
/// change the verdict (`lift.rest_window_steps`). On the lone cube held, the cube left on the
/// table with open fingers and the shoved neighbour under a strict tolerance, the verdict is the
/// whole hold's; the held lift stops before the hold's end with its rise and carry error within
/// 0.1 mm of the whole hold's, and a lift that failed before the hold runs the same steps.
#[test]
fn issue_46_the_hold_stops_at_rest_with_the_whole_holds_verdict() {
    let p = PinchFromAbove::new();
    let mut whole = SceneSpec::default();
    whole.lift.rest_window_steps = 0;
    whole.lift.max_other_displacement_m = 0.003;
    let mut at_rest = whole.clone();
    at_rest.lift.rest_window_steps = 25;
    let (held, open) = (
        p.grasp(&[0.005, 0.005], &[0.009, 0.009]),
        p.grasp(&[0.0, 0.0], &[0.0, 0.0]),
    );
    let bottom = Pose::translation(0.0, 0.0, 0.02);
    let beside = Pose::translation(0.0, 0.047, 0.02);
    let steps_of = |s: &SceneSpec| {
        let q = &p.q1.execution;
        2 * q.targets_per_phase * q.steps_per_target
            + ((s.lift.lift_time_s + s.lift.hold_time_s) / p.q1.dt_s).round() as usize
    };
    for (name, instances, g) in [
        ("held", vec![bottom], &held),
        ("open fingers", vec![bottom], &open),
        ("shoved neighbour", vec![bottom, beside], &held),
    ] {
        let a = p.lift(&whole, &instances, 0, g);
        let b = p.lift(&at_rest, &instances, 0, g);
        println!("{name}: whole hold {a:?}, stopped at rest {b:?}");
        assert_eq!(a.success, b.success, "{name}");
        assert!(b.steps_run <= a.steps_run, "{name}");
        assert!(
            (a.rise_m - b.rise_m).abs() < 1e-4 && (a.carry_error_m - b.carry_error_m).abs() < 1e-4,
            "{name}"
        );
        if name == "held" {
            assert!(a.success && a.steps_run as usize == steps_of(&whole), "{a:?}");
            assert!(
                (b.steps_run as usize) < steps_of(&whole),
                "the held cube comes to rest: {b:?}"
            );
        }
        if name == "shoved neighbour" {
            assert!(
                !a.success && a.steps_run == b.steps_run,
                "failed before the hold: {a:?}"
            );
        }
    }
}

/// Issue 29: a positive needs the object-level trials that push the object the way the scene's
/// gravity does: for an upright object the −z trial alone, for one tilted 45° about x the −z and
/// one y trial, and a failed trial elsewhere does not matter.
#[test]
fn issue_29_the_trials_along_the_scene_gravity_decide_holds_against_gravity() {
    let l = SceneSpec::default().labels;
    let all = [true; 6];
    let without = |k: usize| std::array::from_fn::<bool, 6, _>(|i| i != k);
    let upright = Pose::translation(0.1, 0.2, 0.05);
    assert!(l.holds_against_gravity(&upright, &all));
    assert!(
        !l.holds_against_gravity(&upright, &without(5)),
        "−z is the way gravity pushes"
    );
    for k in 0..5 {
        assert!(
            l.holds_against_gravity(&upright, &without(k)),
            "trial {k} is not along gravity"
        );
    }
    // tilted: the object's −z and one of its y axes both lie 45° from the scene's −z
    let tilted = Pose::from_parts(
        nalgebra::Translation3::new(0.0, 0.0, 0.05),
        nalgebra::UnitQuaternion::from_axis_angle(&V3::x_axis(), std::f64::consts::FRAC_PI_4),
    );
    let down = tilted.inverse_transform_vector(&-V3::z());
    let y_trial = if down.y > 0.0 { 2 } else { 3 };
    println!("gravity in the object frame {down:?}: trials 5 and {y_trial}");
    assert!(
        !l.holds_against_gravity(&tilted, &without(5))
            && !l.holds_against_gravity(&tilted, &without(y_trial))
    );
    assert!(l.holds_against_gravity(&tilted, &without(4)), "+z is 135° away");
    // the class follows: a valid Q1 = 0.83 grasp without its gravity trial is a negative
    assert_eq!(l.class(false, 5.0 / 6.0, true, false, f64::NAN, true), 1);
    assert_eq!(l.class(false, 5.0 / 6.0, true, true, f64::NAN, true), 2);
    // … and class 2 is the lift's outcome: the same grasp whose lift failed is a negative
    assert_eq!(l.class(false, 5.0 / 6.0, true, true, f64::NAN, false), 1);
}

/// Issue 29: how neighbours touch an instance, against the geometry of two 4 cm cubes: stacked
/// (+1 from the bottom one, −1 from the top one), side by side (0), 1 cm apart (none); and the
/// class rule keeps out a grasp of an instance touched from the side or from above.
#[test]
fn issue_29_contact_up_sees_stacked_side_by_side_and_apart_cubes() {
    use dexfarm::scene::build::contact_up;
    let tmp = tempfile::tempdir().expect("tmp");
    let (_, cube) = crate::grasp::hand_and_cube(tmp.path(), crate::grasp::PINCH_URDF);
    let d = DropObject::new(&cube);
    let m = SceneSpec::default().labels.contact_margin_m;
    let (bottom, top) = (
        Pose::translation(0.0, 0.0, 0.02),
        Pose::translation(0.0, 0.0, 0.0605),
    );
    let up = contact_up(&d, &bottom, &d, &top, m).expect("stacked cubes touch");
    let down = contact_up(&d, &top, &d, &bottom, m).expect("stacked cubes touch");
    println!("stacked: {up} from below, {down} from above");
    assert!(up > 0.99 && down < -0.99);
    let side = contact_up(&d, &bottom, &d, &Pose::translation(0.0405, 0.0, 0.02), m).expect("side by side");
    assert!(side.abs() < 1e-6, "{side}");
    assert_eq!(
        contact_up(&d, &bottom, &d, &Pose::translation(0.05, 0.0, 0.02), m),
        None
    );
    let l = SceneSpec::default().labels;
    assert_eq!(
        l.class(false, 1.0, true, true, up, true),
        1,
        "another rests on it"
    );
    assert_eq!(
        l.class(false, 1.0, true, true, side, true),
        1,
        "another stands against it"
    );
    assert_eq!(
        l.class(false, 1.0, true, true, down, true),
        2,
        "it rests on another"
    );
    assert_eq!(
        l.class(false, 1.0, true, true, f64::NAN, true),
        2,
        "nothing touches it"
    );
    assert!(!l.lift_candidate(1.0, true, true, up) && l.lift_candidate(1.0, true, true, down));
}
