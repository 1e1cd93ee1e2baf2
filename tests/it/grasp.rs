//! Grasp synthesis building blocks: the object SDF against a brute-force oracle, the energy
//! gradient against central finite differences, epsilon against scipy/Qhull reference cases.
//!
//! (Over 600 lines: the integration tests of one area (grasp synthesis, ε and Q1), one module per
//! area as in the rest of `tests/it/`.)
use dexfarm::assets::object_db::{ObjectDbSettings, PreparedObject, discover, prepare};
use dexfarm::grasp::energy::{EnergyWeights, GraspEnergy, pose_from_x, rot6d, x_from_pose};
use dexfarm::grasp::sdf::ObjectSdf;
use dexfarm::hand::builtin;
use dexfarm::math::{P3, V3, pose_from_xyz_rpy};
use dexfarm::quality::epsilon::{contact_wrenches, epsilon_from_wrenches};
use dexfarm::rng::{RngExt, Stage, stream};

fn object(name: &str) -> PreparedObject {
    let s = ObjectDbSettings::default();
    let (e, _) = discover(&s);
    prepare(e.iter().find(|e| e.name == name).expect("entry"), &s).expect("prepares")
}

/// Brute force: distance to every triangle, sign by the generalised winding number over every
/// closed component (inside if inside any).
fn oracle(o: &PreparedObject, p: &P3) -> f64 {
    let m = &o.mesh;
    let mut d = f64::INFINITY;
    for t in 0..m.triangles.len() {
        let [a, b, c] = m.corners(t);
        d = d.min(point_triangle_distance(p, &a, &b, &c));
    }
    let (comp, n) = m.components();
    let inside = (0..n as u32).any(|k| {
        let w: f64 = (0..m.triangles.len())
            .filter(|&t| comp[t] == k)
            .map(|t| {
                let [a, b, c] = m.corners(t);
                solid_angle(p, &a, &b, &c)
            })
            .sum::<f64>()
            / (4.0 * std::f64::consts::PI);
        w > 0.5
    });
    if inside { -d } else { d }
}

fn solid_angle(p: &P3, a: &P3, b: &P3, c: &P3) -> f64 {
    let (a, b, c) = (a - p, b - p, c - p);
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let num = a.dot(&b.cross(&c));
    let den = la * lb * lc + a.dot(&b) * lc + b.dot(&c) * la + c.dot(&a) * lb;
    2.0 * num.atan2(den)
}

fn point_triangle_distance(p: &P3, a: &P3, b: &P3, c: &P3) -> f64 {
    // project onto the plane; if inside the triangle that is the distance, else the nearest edge
    let n = (b - a).cross(&(c - a));
    let nn = n.norm_squared();
    if nn > 0.0 {
        let q = p - n * ((p - a).dot(&n) / nn);
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|(u, v)| (*v - *u).cross(&(q - *u)).dot(&n) >= 0.0);
        if inside {
            return (p - q).norm();
        }
    }
    [(a, b), (b, c), (c, a)]
        .iter()
        .map(|(u, v)| {
            let e = *v - *u;
            let t = ((p - *u).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            (p - (*u + e * t)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn object_sdf_matches_a_brute_force_oracle_within_2cm_of_the_surface() {
    for name in ["box_000", "mug_001", "banana_000", "hammer_002"] {
        let o = object(name);
        let sdf = ObjectSdf::new(&o);
        let mut r = stream(11, Stage::Grasp, 0);
        let mut worst: f64 = 0.0;
        let mut near = None;
        for k in 0..300 {
            let i = (k * 7) % o.cloud.points.len();
            let off = r.random::<f64>() * 0.04 - 0.02;
            let jitter = V3::new(
                r.random::<f64>() - 0.5,
                r.random::<f64>() - 0.5,
                r.random::<f64>() - 0.5,
            ) * 0.004;
            let p = o.cloud.points[i] + o.cloud.normals[i] * off + jitter;
            let (d, g) = sdf.distance_and_gradient(&p);
            // a search bounded by any surface point (here the previous query's nearest point)
            // gives the same bits
            let (dn, gn, q) = sdf.distance_and_gradient_near(&p, near.as_ref());
            assert_eq!(
                (d.to_bits(), g),
                (dn.to_bits(), gn),
                "{name}: bounded query at {p}"
            );
            near = q;
            let want = oracle(&o, &p);
            worst = worst.max((d - want).abs());
            assert!((g.norm() - 1.0).abs() < 1e-9);
            // gradient: a small step along it changes the distance by the step (where smooth)
            let h = 1e-5;
            let dp = sdf.distance(&(p + g * h)) - sdf.distance(&(p - g * h));
            if d.abs() > 1e-3 && (dp / (2.0 * h) - 1.0).abs() > 1e-3 {
                let (d2, _) = sdf.distance_and_gradient(&(p + g * 2e-4));
                assert!(d2 > d, "{name}: distance does not grow along the gradient at {p}");
            }
        }
        println!("{name}: worst |sdf − oracle| = {worst:.2e} m over 300 points within 2 cm");
        assert!(worst < 5e-4, "{name}: {worst}");
    }
}

#[test]
fn sdf_hessian_matches_differences_of_the_gradient() {
    let o = object("mug_000");
    let sdf = ObjectSdf::new(&o);
    let mut r = stream(12, Stage::Grasp, 0);
    let mut checked = 0;
    for k in 0..400 {
        let i = (k * 13) % o.cloud.points.len();
        let p = o.cloud.points[i] + o.cloud.normals[i] * (0.002 + 0.01 * r.random::<f64>());
        let (_, g, h) = sdf.distance_gradient_hessian(&p);
        let eps = 1e-7;
        let mut fd = nalgebra::Matrix3::zeros();
        let mut smooth = true;
        for a in 0..3 {
            let mut e = V3::zeros();
            e[a] = eps;
            let (_, gp, hp) = sdf.distance_gradient_hessian(&(p + e));
            let (_, gm, hm) = sdf.distance_gradient_hessian(&(p - e));
            smooth &= (hp - h).norm() < 1e-6 * (1.0 + h.norm()) && (hm - h).norm() < 1e-6 * (1.0 + h.norm());
            fd.set_column(a, &((gp - gm) / (2.0 * eps)));
        }
        if smooth {
            assert!(
                (fd - h).norm() < 1e-4 * (1.0 + h.norm()),
                "at {p}: fd {fd} vs {h}, g {g}"
            );
            checked += 1;
        }
    }
    assert!(checked > 300, "{checked}");
}

#[test]
fn rot6d_rates_match_differences() {
    let r6 = [0.3, -0.8, 0.5, 0.9, 0.2, -0.1];
    let (r, om) = rot6d(&r6);
    for k in 0..6 {
        let mut a = r6;
        let mut b = r6;
        a[k] += 1e-7;
        b[k] -= 1e-7;
        let dr = (rot6d(&a).0 - rot6d(&b).0) / 2e-7;
        let want = dexfarm::math::skew(&om[k]) * r;
        assert!((dr - want).norm() < 1e-6, "{k}: {dr} vs {want}");
    }
}

#[test]
fn energy_gradient_matches_central_differences_on_random_poses_of_both_hands() {
    let o = object("mug_002");
    let sdf = ObjectSdf::new(&o);
    for name in builtin::names() {
        let hand = builtin::load(name).expect("hand");
        let mut en = GraspEnergy::new(&hand, &sdf, &o.cloud.points, EnergyWeights::default());
        let mut r = stream(21, Stage::Grasp, 1);
        let (lo, hi) = hand.tree.limits();
        let mut smooth_cases = 0;
        let mut pen_cases = 0;
        let mut self_cases = 0;
        for trial in 0..30 {
            // palm 4–9 cm from the object centre, facing it, fingers anywhere in their limits
            let dist = 0.04 + 0.05 * r.random::<f64>();
            let yaw = r.random::<f64>() * std::f64::consts::TAU;
            let pose = pose_from_xyz_rpy([0.0; 3], [r.random::<f64>() - 0.5, r.random::<f64>() - 0.5, yaw]);
            let q: Vec<f64> = lo
                .iter()
                .zip(&hi)
                .map(|(l, u)| l + (u - l) * r.random::<f64>() * 1.1 - 0.02)
                .collect();
            let fk = hand.forward(&q);
            let palm = fk[hand.palm_link].translation.vector + hand.approach_wrist * 0.03;
            let dir = pose.rotation * hand.approach_wrist;
            let t = -dir * dist - pose.rotation * palm;
            let wrist = dexfarm::math::Pose::from_parts(t.into(), pose.rotation);
            let x = x_from_pose(&wrist, &q);
            assert!((pose_from_x(&x).translation.vector - t).norm() < 1e-12);
            let n = hand.contact_candidates.len();
            let contacts = [
                trial % n,
                (trial * 7 + 3) % n,
                (trial * 13 + 5) % n,
                (trial * 31 + 11) % n,
            ];
            let mut g = vec![0.0; en.dim()];
            let e0 = en.evaluate(&x, &contacts, Some(&mut g));
            if e0.pen > 0.0 {
                pen_cases += 1;
            }
            let w = EnergyWeights::default();
            let h = 1e-7;
            let mut fd = vec![0.0; x.len()];
            for k in 0..x.len() {
                let (mut a, mut b) = (x.clone(), x.clone());
                a[k] += h;
                b[k] -= h;
                fd[k] = (en.evaluate(&a, &contacts, None).total(&w)
                    - en.evaluate(&b, &contacts, None).total(&w))
                    / (2.0 * h);
            }
            // the energy is piecewise smooth (max, |·|, SDF features): compare where a second
            // step size agrees with the first
            let mut fd2 = vec![0.0; x.len()];
            for k in 0..x.len() {
                let (mut a, mut b) = (x.clone(), x.clone());
                a[k] += h * 10.0;
                b[k] -= h * 10.0;
                fd2[k] = (en.evaluate(&a, &contacts, None).total(&w)
                    - en.evaluate(&b, &contacts, None).total(&w))
                    / (20.0 * h);
            }
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let diff = |a: &[f64], b: &[f64]| norm(&a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<_>>());
            if diff(&fd, &fd2) > 1e-6 * norm(&fd).max(1.0) {
                continue; // a kink within the stencil
            }
            let rel = diff(&fd, &g) / norm(&fd).max(1e-6);
            assert!(
                rel < 1e-4,
                "{name} trial {trial}: relative gradient error {rel:.2e}\nanalytic {g:?}\nfd {fd:?}\nterms {e0:?}"
            );
            smooth_cases += 1;
            self_cases += usize::from(e0.self_pen > 0.0);
        }
        println!(
            "{name}: {smooth_cases} smooth cases checked, {pen_cases} with penetration, {self_cases} smooth with E_self > 0"
        );
        assert!(
            self_cases >= 3,
            "{name}: E_self's gradient checked in only {self_cases} cases"
        );
        assert!(smooth_cases >= 15, "{name}: only {smooth_cases} smooth cases");
    }
}

#[test]
fn epsilon_matches_the_qhull_reference_cases() {
    let Some(path) = crate::util::refdata("epsilon_cases.json") else {
        return;
    };
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("json");
    let p3 = |a: &serde_json::Value| {
        P3::new(
            a[0].as_f64().unwrap_or(0.0),
            a[1].as_f64().unwrap_or(0.0),
            a[2].as_f64().unwrap_or(0.0),
        )
    };
    let mut worst: f64 = 0.0;
    let cases = v["cases"].as_array().expect("cases");
    for (i, c) in cases.iter().enumerate() {
        let arr = |k: &str| c[k].as_array().expect(k).iter().map(p3).collect::<Vec<_>>();
        let (pts, nrm, t1, t2) = (arr("points"), arr("normals"), arr("tangent1"), arr("tangent2"));
        let tang: Vec<(V3, V3)> = t1.iter().zip(&t2).map(|(a, b)| (a.coords, b.coords)).collect();
        let nv: Vec<V3> = nrm.iter().map(|n| n.coords).collect();
        let w = contact_wrenches(
            &pts,
            &nv,
            &tang,
            &p3(&c["center"]),
            c["mu"].as_f64().expect("mu"),
            c["edges"].as_u64().expect("edges") as usize,
            c["torque_scale"].as_f64().expect("ts"),
        );
        let e = epsilon_from_wrenches(&w);
        let want = c["epsilon"].as_f64().expect("eps");
        worst = worst.max((e - want).abs());
        assert!(
            (e - want).abs() < 1e-9 + 1e-7 * want,
            "case {i} ({}): {e} vs {want}",
            c["kind"]
        );
    }
    println!(
        "epsilon: {} cases, worst |ε − ε_qhull| = {worst:.2e}",
        cases.len()
    );
}

#[test]
fn synthesis_is_identical_on_1_and_2_threads_and_lowers_the_energy() {
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    let o = object("box_002");
    for name in builtin::names() {
        let hand = builtin::load(name).expect("hand");
        let settings = SynthSettings {
            iterations: 150,
            seed: 3,
            ..Default::default()
        };
        let run = |t: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .expect("pool")
                .install(|| synthesize(&o, &hand, &settings, 6))
        };
        let a = run(1);
        let b = run(2);
        // compared as printed: a trial that did not run reads NaN, which `==` never equals, and
        // `{:?}` prints every f64 so that it reads back to the same bits
        assert!(
            format!("{a:?}") == format!("{b:?}"),
            "{name}: 1 vs 2 threads differ"
        );
        // a different seed gives different grasps
        let c = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("pool")
            .install(|| {
                synthesize(
                    &o,
                    &hand,
                    &SynthSettings {
                        seed: 4,
                        ..settings.clone()
                    },
                    6,
                )
            });
        assert_ne!(a[0].object_from_wrist, c[0].object_from_wrist);
        for g in &a {
            // (the energy of one annealing may end higher than it started: 150 steps at a high
            // temperature accept uphill moves; the median below falls)
            // pre-grasp: backed off along the approach by one of the candidates' distances, same
            // orientation, and its approach record follows the rule
            let back =
                g.object_from_wrist.translation.vector - g.pregrasp_object_from_wrist.translation.vector;
            assert!(
                settings
                    .approach
                    .backoff_m
                    .iter()
                    .any(|b| (back.norm() - b).abs() < 1e-9),
                "{name} #{}: backed off {}",
                g.index,
                back.norm()
            );
            assert!((back.normalize() - g.object_from_wrist.rotation * hand.approach_wrist).norm() < 1e-9);
            assert_eq!(
                g.pregrasp_object_from_wrist.rotation,
                g.object_from_wrist.rotation
            );
            let a = &g.approach;
            assert_eq!(
                a.clear,
                a.pregrasp_clearance_m >= 0.002 && a.min_clearance_m >= -0.001 && a.self_overlap_m <= 0.001,
                "{name} #{}: {a:?}",
                g.index
            );
            assert!(!g.valid || a.clear);
            let (lo, hi) = hand.tree.limits();
            assert!(
                g.squeeze_q
                    .iter()
                    .enumerate()
                    .all(|(k, q)| *q >= lo[k] && *q <= hi[k])
            );
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let e0 = median(a.iter().map(|g| g.initial_energy).collect());
        let e1 = median(a.iter().map(|g| g.energy).collect());
        println!("{name}: median energy {e0:.2} → {e1:.2} in 150 iterations");
        assert!(e1 < e0, "{name}: median energy {e0} → {e1}");
    }
}

pub(crate) const PINCH_URDF: &str = r#"<robot name="pinch">
  <link name="palm"><collision><origin xyz="0 0 -0.05"/><geometry><box size="0.04 0.08 0.02"/></geometry></collision></link>
  <link name="left"><collision><geometry><box size="0.02 0.01 0.04"/></geometry></collision></link>
  <link name="right"><collision><geometry><box size="0.02 0.01 0.04"/></geometry></collision></link>
  <joint name="jl" type="prismatic"><parent link="palm"/><child link="left"/><origin xyz="0 0.03 0"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.02" effort="10" velocity="1"/></joint>
  <joint name="jr" type="prismatic"><parent link="palm"/><child link="right"/><origin xyz="0 -0.03 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.02" effort="10" velocity="1"/></joint>
</robot>"#;

const PINCH_SIDECAR: &str = r#"name = "pinch"
urdf = "pinch.urdf"
palm_link = "palm"
approach = [0, 0, 1]
[[fingers]]
role = "thumb"
links = ["left"]
tip_link = "left"
tip_point = [0, 0, 0.02]
palmar = [0, -1, 0]
[[fingers]]
role = "index"
links = ["right"]
tip_link = "right"
tip_point = [0, 0, 0.02]
palmar = [0, 1, 0]
"#;

/// A pinch grasp of the 4 cm cube (fingers on its ±y faces at q = 0.005, their inner faces at
/// |y| = 0.03 − 0.005 − 0.005), squeezed `squeeze_m` further, reached from 5 cm below with the
/// fingers open.
fn pinch_grasp(
    hand: &dexfarm::hand::HandModel,
    cube: &PreparedObject,
    at: dexfarm::math::Pose,
    q: [f64; 2],
    squeeze: [f64; 2],
    s: &dexfarm::quality::Q1Settings,
) -> dexfarm::quality::Q1Result {
    use dexfarm::quality::executed::ExecutedGrasp;
    let pre = at * pose_from_xyz_rpy([0.0, 0.0, -0.05], [0.0; 3]);
    let g = ExecutedGrasp {
        pregrasp_world_from_wrist: &pre,
        pregrasp_q: &[0.0, 0.0],
        world_from_wrist: &at,
        q: &q,
        squeeze_q: &squeeze,
    };
    dexfarm::quality::q1(cube, hand, &g, s)
}

#[test]
fn q1_box_between_two_fingers_passes_all_six_trials_and_a_far_hand_none() {
    use dexfarm::quality::Q1Settings;
    let tmp = tempfile::tempdir().expect("tmp");
    let (hand, cube) = pinch_and_cube(tmp.path());
    let id = dexfarm::math::Pose::identity();
    let far_pose = pose_from_xyz_rpy([2.0, 0.0, 0.0], [0.0; 3]);
    // executed (Q1 v2): the fingers close from open at 500 N/m; squeezed 4 mm past the faces
    // they press with about 2 N each, against a 1 N load (0.1 kg at 10 m/s²) and friction 0.6
    let s = Q1Settings::default();
    let held = pinch_grasp(&hand, &cube, id, [0.005, 0.005], [0.009, 0.009], &s);
    println!("executed, held: {held:?}");
    assert_eq!(held.q1, 1.0, "{held:?}");
    assert!(
        held.execution_displacement_m < 0.002,
        "closing straight onto the faces barely moves the cube: {held:?}"
    );
    let far = pinch_grasp(&hand, &cube, far_pose, [0.005, 0.005], [0.009, 0.009], &s);
    println!("executed, far: {far:?}");
    assert_eq!(far.q1, 0.0, "{far:?}");
    assert_eq!(far.trials_run, 4, "the trials stop once four failed: {far:?}");
    // the kinematic protocol, kept for comparison
    let k = Q1Settings::kinematic();
    let held = pinch_grasp(&hand, &cube, id, [0.005, 0.005], [0.007, 0.007], &k);
    assert_eq!(held.q1, 1.0, "kinematic: {held:?}");
    let far = pinch_grasp(&hand, &cube, far_pose, [0.005, 0.005], [0.007, 0.007], &k);
    assert_eq!(far.q1, 0.0, "kinematic: {far:?}");
    assert!(
        far.displacement_m.iter().all(|d| *d > 0.5),
        "a free object falls 0.5·9.81·0.5² ≈ 1.2 m"
    );
}

#[test]
fn a_hand_without_motor_torque_holds_nothing() {
    use dexfarm::quality::Q1Settings;
    let tmp = tempfile::tempdir().expect("tmp");
    let (mut hand, cube) = pinch_and_cube(tmp.path());
    // no torque, and travel outwards too: an open finger at its joint limit would be a wall that
    // holds the cube against a push along y, whatever the motor
    for j in &mut hand.tree.joints {
        j.effort = Some(0.0);
        j.lower = -0.05;
    }
    let r = pinch_grasp(
        &hand,
        &cube,
        dexfarm::math::Pose::identity(),
        [0.005, 0.005],
        [0.009, 0.009],
        &Q1Settings::default(),
    );
    println!("no torque: {r:?}");
    assert_eq!(r.q1, 0.0, "{r:?}");
}

#[test]
fn a_squeeze_that_shoves_the_object_3_cm_fails_q1() {
    use dexfarm::quality::Q1Settings;
    let tmp = tempfile::tempdir().expect("tmp");
    // one finger with 5 cm of travel, the other 5 cm further out than the pinch hand's
    let urdf = PINCH_URDF
        .replace(r#"<origin xyz="0 -0.03 0"/>"#, r#"<origin xyz="0 -0.08 0"/>"#)
        .replace(r#"upper="0.02""#, r#"upper="0.05""#);
    let (hand, cube) = hand_and_cube(tmp.path(), &urdf);
    // the left finger touches the +y face at q = 0.005 and the squeeze drives it 3 cm on
    let r = pinch_grasp(
        &hand,
        &cube,
        dexfarm::math::Pose::identity(),
        [0.005, 0.0],
        [0.035, 0.0],
        &Q1Settings::default(),
    );
    println!("shove: {r:?}");
    assert_eq!(r.q1, 0.0, "{r:?}");
    assert_eq!(
        r.trials_run, 0,
        "the execution itself moved the cube too far: {r:?}"
    );
    assert!(r.execution_displacement_m >= 0.02, "{r:?}");
}

/// The pinch hand of [`PINCH_URDF`] and a 4 cm cube, in `dir`.
fn pinch_and_cube(dir: &std::path::Path) -> (dexfarm::hand::HandModel, PreparedObject) {
    hand_and_cube(dir, PINCH_URDF)
}

/// A hand with [`PINCH_SIDECAR`] and the given URDF, and a 4 cm cube, in `dir`.
pub(crate) fn hand_and_cube(dir: &std::path::Path, urdf: &str) -> (dexfarm::hand::HandModel, PreparedObject) {
    std::fs::write(dir.join("pinch.urdf"), urdf).expect("urdf");
    std::fs::write(dir.join("pinch.toml"), PINCH_SIDECAR).expect("sidecar");
    let hand = dexfarm::hand::HandModel::load(&dir.join("pinch.toml")).expect("pinch hand");
    let db = dir.join("db");
    std::fs::create_dir_all(&db).expect("dir");
    dexfarm::geometry::primitives::box_mesh(
        V3::new(0.04, 0.04, 0.04),
        dexfarm::geometry::mesh::Part::Unknown,
    )
    .write_obj(&db.join("cube.obj"))
    .expect("obj");
    let mut set = dexfarm::assets::object_db::prepare_all(
        &ObjectDbSettings {
            builtin: false,
            user_dirs: vec![db],
            ..Default::default()
        },
        None,
        &|| {},
    );
    (hand, (*set.objects.remove(0)).clone())
}

#[test]
fn an_approach_that_sweeps_through_the_object_is_not_clear_and_a_straight_one_is() {
    use dexfarm::grasp::approach::{ApproachCheck, ApproachSettings};
    use dexfarm::math::Pose;
    let tmp = tempfile::tempdir().expect("tmp");
    let (hand, cube) = pinch_and_cube(tmp.path());
    let sdf = ObjectSdf::new(&cube);
    let mut energy = GraspEnergy::new(&hand, &sdf, &cube.cloud.points, EnergyWeights::default());
    let settings = ApproachSettings::default();
    let check = ApproachCheck::new(
        &hand,
        &sdf,
        (P3::new(-0.02, -0.02, -0.02), P3::new(0.02, 0.02, 0.02)),
        &settings,
    );
    // the grasp: fingers on the ±y faces of the cube (their inner faces at |y| = 0.025 − q)
    let (grasp, q) = (Pose::identity(), [0.005, 0.005]);
    // from 5 cm below with the fingers open, the fingers rise past the cube's sides: clear
    let below = pose_from_xyz_rpy([0.0, 0.0, -0.05], [0.0; 3]);
    let a = check.check(&mut energy, &below, &[0.0, 0.0], &grasp, &q, 0);
    println!("straight: {a:?}");
    assert!(
        a.clear && a.pregrasp_clearance_m > 0.005 && a.min_clearance_m >= 0.0,
        "{a:?}"
    );
    // from 6 cm to the side, the pregrasp is clear but one finger sweeps through the cube
    let side = pose_from_xyz_rpy([0.0, 0.06, 0.0], [0.0; 3]);
    let b = check.check(&mut energy, &side, &[0.0, 0.0], &grasp, &q, 0);
    println!("sideways: {b:?}");
    assert!(b.pregrasp_clearance_m >= 0.002, "{b:?}");
    assert!(
        !b.clear && b.min_clearance_m < -0.01 && b.min_at > 0.0 && b.min_at < 1.0,
        "{b:?}"
    );
    // the pregrasp chosen for the grasp (its contacts: the two finger faces, outward normals ±y)
    let contacts = [
        (1, P3::new(0.0, -0.005, 0.0), V3::new(0.0, 1.0, 0.0)),
        (2, P3::new(0.0, 0.005, 0.0), V3::new(0.0, -1.0, 0.0)),
    ];
    let c = check.choose(&mut energy, &grasp, &q, &contacts);
    println!("chosen: {c:?}");
    assert!(c.clear && c.candidate == 0, "{c:?}");
    assert_eq!(
        c.pregrasp_q,
        vec![0.0, 0.0],
        "the fingers retreat from the faces (to their limit)"
    );
}

/// The six trials of the kinematic protocol start from copies of one squeezed world; each must
/// give the same bits as a trial that squeezes in a world of its own.
#[test]
fn q1_from_one_squeeze_equals_six_rebuilt_worlds() {
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    use dexfarm::quality::{Q1Model, Q1Settings};
    for (obj, hname) in [("mug_000", "dlr_hit2"), ("box_000", "leap")] {
        let o = object(obj);
        let hand = builtin::load(hname).expect("hand");
        let model = Q1Model::new(&o, &hand, Q1Settings::kinematic().for_object(&o));
        for g in synthesize(
            &o,
            &hand,
            &SynthSettings {
                iterations: 300,
                q1: None,
                ..Default::default()
            },
            2,
        ) {
            let shared = model.q1(&g.executed());
            let rebuilt = model.trials_rebuilt(&g.object_from_wrist, &g.q, &g.squeeze_q);
            for k in 0..6 {
                assert_eq!(
                    (
                        shared.displacement_m[k].to_bits(),
                        shared.rotation_rad[k].to_bits()
                    ),
                    (rebuilt[k].0.to_bits(), rebuilt[k].1.to_bits()),
                    "{obj} {hname} trial {k}: {shared:?} vs {rebuilt:?}"
                );
            }
            println!("{obj} {hname}: Q1 {} {:?}", shared.q1, shared.displacement_m);
        }
    }
}

#[test]
fn type_requests_restrict_contacts_to_the_type_fingers() {
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    use dexfarm::labels::GraspType;
    let o = object("can_000");
    let hand = builtin::load("dlr_hit2").expect("hand");
    for (t, fingers) in [
        (GraspType::Pinch, 2usize),
        (GraspType::Tripod, 3),
        (GraspType::Lateral, 2),
    ] {
        let settings = SynthSettings {
            iterations: 60,
            q1: None,
            type_mix: vec![(t, 1.0)],
            ..Default::default()
        };
        for g in synthesize(&o, &hand, &settings, 4) {
            assert_eq!(g.requested_type, Some(t));
            let classes: std::collections::BTreeSet<u8> = g
                .contacts
                .iter()
                .map(|&c| hand.contact_candidates[c as usize].class)
                .collect();
            assert_eq!(
                classes.len(),
                fingers,
                "{t:?}: each type finger carries a contact, {classes:?}"
            );
            assert_eq!(
                classes.contains(&1),
                t != GraspType::Lateral,
                "{t:?}: thumb use {classes:?}"
            );
        }
    }
    // without a mix nothing is requested
    let plain = synthesize(
        &o,
        &hand,
        &SynthSettings {
            iterations: 20,
            q1: None,
            ..Default::default()
        },
        2,
    );
    assert!(plain.iter().all(|g| g.requested_type.is_none()));
}

/// Moves `[δt, δθ, δq]` as the point Jacobians read them: translation, rotation about the
/// object frame's axes (left), joints.
fn moved(x: &[f64], step: &[f64]) -> Vec<f64> {
    use dexfarm::math::{Translation3, UnitQuaternion};
    let w = pose_from_x(x);
    let rot = UnitQuaternion::from_scaled_axis(V3::new(step[3], step[4], step[5])) * w.rotation;
    let w2 = dexfarm::math::Pose::from_parts(
        Translation3::from(w.translation.vector + V3::new(step[0], step[1], step[2])),
        rot,
    );
    let q: Vec<f64> = x[9..].iter().zip(&step[6..]).map(|(a, b)| a + b).collect();
    x_from_pose(&w2, &q)
}

/// The polish's residual rows: the contacts' signed distances and the depths of object points
/// inside the hand, against central differences of the energy's own values.
#[test]
fn contact_and_penetration_rows_match_central_differences() {
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    let o = object("mug_000");
    for name in builtin::names() {
        let hand = builtin::load(name).expect("hand");
        let sdf = ObjectSdf::new(&o);
        let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, EnergyWeights::default());
        let n = 6 + hand.dof();
        let (mut checked_contacts, mut checked_points, mut kinks) = (0, 0, 0);
        for g in synthesize(
            &o,
            &hand,
            &SynthSettings {
                iterations: 300,
                q1: None,
                polish: None,
                seed: 11,
                ..Default::default()
            },
            4,
        ) {
            let contacts: Vec<usize> = g.contacts.iter().map(|&c| c as usize).collect();
            // pushed 3 mm along the approach, so that the hand penetrates
            let push = g.object_from_wrist.rotation * hand.approach_wrist * 0.003;
            let mut step0 = vec![0.0; n];
            step0[..3].copy_from_slice(push.as_slice());
            let x = moved(&x_from_pose(&g.object_from_wrist, &g.q), &step0);
            energy.evaluate(&x, &contacts, None);
            let contact_rows = energy.contact_rows();
            let pen_rows = energy.penetration_rows();
            let h = 1e-6;
            for k in 0..n {
                let mut s = vec![0.0; n];
                s[k] = h;
                energy.evaluate(&moved(&x, &s), &contacts, None);
                let (cp, pp) = (energy.contact_rows(), energy.penetration_rows());
                s[k] = -h;
                energy.evaluate(&moved(&x, &s), &contacts, None);
                let (cm, pm) = (energy.contact_rows(), energy.penetration_rows());
                for (i, (_, row)) in contact_rows.iter().enumerate() {
                    let fd = (cp[i].0 - cm[i].0) / (2.0 * h);
                    assert!(
                        (fd - row[k]).abs() <= 1e-4 * row.amax().max(1e-3),
                        "{name} #{} contact {i} coordinate {k}: row {} vs differences {fd}",
                        g.index,
                        row[k]
                    );
                    checked_contacts += 1;
                }
                for (pi, _, row) in &pen_rows {
                    let (Some(a), Some(b)) = (pp.iter().find(|r| r.0 == *pi), pm.iter().find(|r| r.0 == *pi))
                    else {
                        continue;
                    };
                    let fd = (a.1 - b.1) / (2.0 * h);
                    if (fd - row[k]).abs() <= 1e-4 * row.amax().max(1e-3) {
                        checked_points += 1;
                    } else {
                        // a kink: the deepest primitive, or a box's nearest face, changes
                        // within ±h
                        kinks += 1;
                    }
                }
            }
        }
        println!(
            "{name}: {checked_contacts} contact and {checked_points} penetration derivatives checked, {kinks} at kinks"
        );
        assert!(
            checked_contacts > 0 && checked_points > 0,
            "{name}: nothing checked"
        );
        assert!(
            kinks * 100 <= checked_points,
            "{name}: {kinks} mismatches against {checked_points} matches"
        );
    }
}

/// Grasps that penetrate no deeper than the polish's target come out bit for bit as without
/// it; deeper ones come out shallower (or as they were, where the polish cannot help), most of
/// them within the target.
#[test]
fn the_polish_lifts_penetrating_grasps_and_leaves_the_others_alone() {
    use dexfarm::grasp::polish::PolishSettings;
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    let o = object("mug_000");
    let target = PolishSettings::default().target_depth_m;
    for name in builtin::names() {
        let hand = builtin::load(name).expect("hand");
        let plain = SynthSettings {
            iterations: 2000,
            q1: None,
            polish: None,
            seed: 5,
            ..Default::default()
        };
        let a = synthesize(&o, &hand, &plain, 8);
        let b = synthesize(
            &o,
            &hand,
            &SynthSettings {
                polish: Some(PolishSettings::default()),
                ..plain
            },
            8,
        );
        let (mut deep, mut lifted) = (0, 0);
        for (ga, gb) in a.iter().zip(&b) {
            if ga.max_penetration_m <= target {
                assert_eq!(ga, gb, "{name} #{}: untouched by the polish", ga.index);
                continue;
            }
            deep += 1;
            // a polish that cannot make the grasp shallower leaves it as it was
            assert!(
                gb.max_penetration_m < ga.max_penetration_m || ga == gb,
                "{name} #{}: {} → {}",
                ga.index,
                ga.max_penetration_m,
                gb.max_penetration_m
            );
            lifted += usize::from(gb.max_penetration_m <= target * 1.0001);
            let moved_m =
                (gb.object_from_wrist.translation.vector - ga.object_from_wrist.translation.vector).norm();
            println!(
                "{name} #{}: penetration {:.2} → {:.2} mm, wrist moved {:.2} mm",
                ga.index,
                ga.max_penetration_m * 1e3,
                gb.max_penetration_m * 1e3,
                moved_m * 1e3
            );
        }
        println!(
            "{name}: {deep} of {} grasps deeper than {} mm, {lifted} lifted within it",
            a.len(),
            target * 1e3
        );
        assert!(deep > 0, "{name}: no grasp to polish");
        assert!(
            2 * lifted >= deep,
            "{name}: only {lifted} of {deep} lifted within the target"
        );
    }
}

/// The official LEAP URDF (dex-urdf's, box collisions plus mesh fingertips, read from
/// `../shared/refdata`) with the sidecar of `tests/fixtures/leap_official`: it loads with the
/// URDF's efforts, and its synthesized grasps are executed by Q1 v2 like any hand's.
#[test]
fn the_official_leap_urdf_with_our_sidecar_synthesizes_and_executes_grasps() {
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    let Some(_) =
        crate::util::refdata("hands/leap_hand/dex-urdf/robots/hands/leap_hand/leap_hand_right.urdf")
    else {
        return;
    };
    let sidecar = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/leap_official/leap_official.toml");
    let hand = dexfarm::hand::HandModel::load(&sidecar).expect("official LEAP with our sidecar");
    assert_eq!((hand.dof(), hand.fingers.len()), (16, 4));
    assert!(
        hand.tree
            .actuated
            .iter()
            .all(|&j| hand.tree.joints[j].effort == Some(0.95)),
        "the URDF's effort is every drive's cap"
    );
    assert!(
        hand.tree.links.iter().any(|l| l
            .colliders
            .iter()
            .any(|c| matches!(c.shape, dexfarm::hand::Shape::Mesh(_)))),
        "the fingertips are meshes"
    );
    let o = object("box_000");
    let grasps = synthesize(
        &o,
        &hand,
        &SynthSettings {
            iterations: 400,
            seed: 5,
            ..Default::default()
        },
        3,
    );
    for g in &grasps {
        // the cascade simulates what passes the cheaper rules
        let Some(r) = g.q1 else {
            println!(
                "official leap grasp {}: not simulated (penetration {:.1} mm, self {:.1} mm, approach clear {})",
                g.index,
                1e3 * g.max_penetration_m,
                1e3 * g.self_penetration_m,
                g.approach.clear
            );
            assert!(!g.valid);
            continue;
        };
        println!(
            "official leap grasp {}: Q1 {} trials {} execution {:.1} mm {:.1}°, valid {}",
            g.index,
            r.q1,
            r.trials_run,
            1e3 * r.execution_displacement_m,
            r.execution_rotation_rad.to_degrees(),
            g.valid
        );
        assert!((0.0..=1.0).contains(&r.q1) && r.trials_run <= 6);
        assert!(r.q1 * 6.0 <= f64::from(r.trials_run) + 1e-9);
    }
}

/// A trial of the executed Q1 stops once its object is at rest (`rest_window_steps`); on
/// synthesized grasps of both hands, every trial must pass or fail as it does over the whole
/// 2 s.
#[test]
fn q1_trials_stopped_at_rest_pass_and_fail_as_whole_trials() {
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    use dexfarm::quality::{ExecutionSettings, Q1Model, Q1Settings};
    let mut compared = (0, 0);
    for (obj, hname) in [("mug_000", "dlr_hit2"), ("box_000", "leap"), ("can_000", "leap")] {
        let o = object(obj);
        let hand = builtin::load(hname).expect("hand");
        let at_rest = Q1Settings {
            execution: ExecutionSettings {
                stop_when_decided: false,
                ..Default::default()
            },
            ..Default::default()
        };
        let whole = Q1Settings {
            execution: ExecutionSettings {
                rest_window_steps: 0,
                ..at_rest.execution
            },
            ..at_rest
        };
        let (rest_model, whole_model) = (Q1Model::new(&o, &hand, at_rest), Q1Model::new(&o, &hand, whole));
        for g in synthesize(
            &o,
            &hand,
            &SynthSettings {
                iterations: 1500,
                q1: None,
                seed: 7,
                ..Default::default()
            },
            4,
        ) {
            let (a, b) = (rest_model.q1(&g.executed()), whole_model.q1(&g.executed()));
            println!(
                "{obj} {hname} grasp {}: at rest {:?} {:?}, whole {:?} {:?}",
                g.index, a.passed, a.displacement_m, b.passed, b.displacement_m
            );
            assert_eq!(a.passed, b.passed, "{obj} {hname} grasp {}", g.index);
            compared.0 += 1;
            compared.1 += b.passed.iter().filter(|&&p| p).count();
        }
    }
    println!("{} grasps, {} passed trials compared", compared.0, compared.1);
    assert!(compared.1 >= 6, "the sample holds passing trials: {compared:?}");
}

/// The cascade (issue #44): Q1 is simulated only for grasps that pass the cheaper rules, and
/// `valid` is bit for bit what simulating every grasp gives; the grasps it left out say so.
#[test]
fn the_cascade_leaves_valid_unchanged_and_marks_the_grasps_it_did_not_simulate() {
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    let (mut skipped, mut simulated) = (0, 0);
    for (obj, hname, attempts) in [
        ("box_000", "dlr_hit2", 1),
        ("mug_000", "leap", 1),
        ("plate_000", "dlr_hit2", 3),
    ] {
        let o = object(obj);
        let hand = builtin::load(hname).expect("hand");
        let on = SynthSettings {
            iterations: 800,
            seed: 5,
            attempts,
            cascade: true,
            ..Default::default()
        };
        let off = SynthSettings {
            cascade: false,
            ..on.clone()
        };
        let (a, b) = (synthesize(&o, &hand, &on, 8), synthesize(&o, &hand, &off, 8));
        for (x, y) in a.iter().zip(&b) {
            let what = format!("{obj} {hname} grasp {}", x.index);
            // the same configuration and the same validity
            assert_eq!(
                format!("{:?}", (x.object_from_wrist, &x.q, &x.squeeze_q, x.attempts)),
                format!("{:?}", (y.object_from_wrist, &y.q, &y.squeeze_q, y.attempts)),
                "{what}"
            );
            assert_eq!(x.valid, y.valid, "{what}");
            let executable = on.is_executable(x.max_penetration_m, x.self_penetration_m, x.approach.clear);
            match x.q1 {
                // simulated: exactly the Q1 of the run that simulates everything
                Some(r) => {
                    assert!(
                        executable,
                        "{what}: the cascade simulated a grasp that fails a cheaper rule"
                    );
                    assert_eq!(
                        format!("{r:?}"),
                        format!("{:?}", y.q1.expect("simulated")),
                        "{what}"
                    );
                    simulated += 1;
                }
                // not simulated: only grasps a cheaper rule already fails, and they are not valid
                None => {
                    assert!(!executable && !x.valid, "{what}");
                    assert!(
                        y.q1.is_some(),
                        "{what}: without the cascade every grasp is simulated"
                    );
                    skipped += 1;
                }
            }
        }
    }
    println!("{simulated} grasps simulated, {skipped} left out by the cascade");
    assert!(
        skipped > 0 && simulated > 0,
        "the sample exercises both: {simulated} simulated, {skipped} skipped"
    );
}

/// Attempts (issue #44): a grasp is the first valid attempt, or the last; attempt 0 is the grasp
/// a single-attempt synthesis makes.
#[test]
fn a_grasp_is_its_first_valid_attempt_and_attempt_zero_is_the_single_attempt_grasp() {
    use dexfarm::grasp::synth::{SynthSettings, synthesize};
    let o = object("can_000");
    let hand = builtin::load("leap").expect("hand");
    let one = SynthSettings {
        iterations: 800,
        seed: 11,
        attempts: 1,
        ..Default::default()
    };
    let four = SynthSettings {
        attempts: 4,
        ..one.clone()
    };
    let (a, b) = (synthesize(&o, &hand, &one, 8), synthesize(&o, &hand, &four, 8));
    let mut retried = 0;
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.attempts, 1);
        assert!((1..=4).contains(&y.attempts), "{}", y.attempts);
        assert!(
            y.valid || y.attempts == 4,
            "grasp {}: invalid after {} attempts",
            y.index,
            y.attempts
        );
        if y.attempts == 1 {
            // a first attempt that was kept is the single-attempt grasp, bit for bit
            assert_eq!(format!("{x:?}"), format!("{y:?}"), "grasp {}", y.index);
        } else {
            retried += 1;
        }
    }
    let valid = |v: &[dexfarm::grasp::synth::Grasp]| v.iter().filter(|g| g.valid).count();
    println!(
        "valid: {} of 8 with one attempt, {} with four ({retried} retried)",
        valid(&a),
        valid(&b)
    );
    assert!(valid(&b) >= valid(&a));
}
