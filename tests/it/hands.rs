//! Hands: loading, DOF, FK against published numbers, Jacobians against finite differences,
//! the LEAP cross-check against the official URDFs, URDF and sidecar errors.
//!
//! (Over 600 lines: the integration tests of one area (hands), one module per area as in the rest
//! of `tests/it/`.)
use dexfarm::hand::{HandModel, KinematicTree, builtin};
use dexfarm::math::{P3, Pose, V3, pose_from_xyz_rpy};
use dexfarm::rng::{RngExt, Stage, stream};

fn random_q(h: &HandModel, seed: u64) -> Vec<f64> {
    let mut r = stream(seed, Stage::Grasp, 99);
    let (lo, hi) = h.tree.limits();
    lo.iter()
        .zip(&hi)
        .map(|(l, u)| l + (u - l) * r.random::<f64>())
        .collect()
}

#[test]
fn builtin_hands_have_the_published_structure() {
    let d = builtin::load("dlr_hit2").expect("dlr_hit2 loads");
    assert_eq!(d.tree.joints.len(), 20);
    assert_eq!(d.dof(), 15);
    assert_eq!(d.fingers.len(), 5);
    let classes: Vec<u8> = d.fingers.iter().map(|f| f.role.class()).collect();
    assert_eq!(classes, vec![1, 2, 3, 4, 5]);
    let l = builtin::load("leap").expect("leap loads");
    assert_eq!(l.dof(), 16);
    assert_eq!(l.fingers.len(), 4);
    assert!(
        l.fingers.iter().all(|f| f.role.class() != 5),
        "LEAP has no little finger"
    );
    assert_eq!(l.joint_names()[..4], ["1", "0", "2", "3"].map(String::from));
    for h in [&d, &l] {
        assert_eq!(h.surface_points.len(), 2048, "{}", h.name);
        assert!(
            h.surface_points
                .iter()
                .all(|p| (p.n_link.norm() - 1.0).abs() < 1e-9)
        );
        assert!(h.surface_points.iter().any(|p| p.palm));
        // every contact link carries candidates, all on finger links
        let n_links: usize = h.fingers.iter().map(|f| f.contact_links.len()).sum();
        assert_eq!(h.contact_candidates.len(), n_links * 6, "{}", h.name);
        assert!(h.contact_candidates.iter().all(|c| c.class > 0 && !c.palm));
    }
}

#[test]
fn dlr_mimic_joint_follows_the_medial_joint() {
    let d = builtin::load("dlr_hit2").expect("loads");
    let q = random_q(&d, 3);
    let full = d.tree.full_positions(&q);
    for f in ["thumb", "index", "middle", "ring", "little"] {
        let pip = d.tree.joint_index(&format!("{f}_pip")).expect("pip");
        let dip = d.tree.joint_index(&format!("{f}_dip")).expect("dip");
        assert_eq!(full[pip], full[dip]);
    }
}

#[test]
fn dlr_zero_pose_fingertips_match_the_dh_sheet() {
    // hands.md §1.3: at zero pose the non-thumb DH tips sit at base xyz + (0, 0, 0.105);
    // the thumb DH tip is at (0.107, 0.064, 0.172) (HR, 2007 base: allow the 1.5 mm sheet gap).
    let d = builtin::load("dlr_hit2").expect("loads");
    let fk = d.forward(&vec![0.0; d.dof()]);
    let tips = d.fingertips(&fk);
    let bases = [
        (-0.002529881, 0.036800135, 0.108743545),
        (-0.0037, 0.01, 0.119043545),
        (-0.002529881, -0.016800135, 0.114043545),
        (0.000971571, -0.043396306, 0.095043545),
    ];
    for (i, b) in bases.iter().enumerate() {
        let want = P3::new(b.0, b.1, b.2 + 0.105);
        assert!(
            (tips[i + 1].1 - want).norm() < 1e-6,
            "{:?} {} vs {}",
            tips[i + 1].0,
            tips[i + 1].1,
            want
        );
    }
    assert!(
        (tips[0].1 - P3::new(0.107, 0.064, 0.172)).norm() < 3e-3,
        "thumb tip {}",
        tips[0].1
    );
    // flexion curls toward the palm normal +x
    let mut q = vec![0.0; d.dof()];
    let mcp = d
        .tree
        .actuated
        .iter()
        .position(|&j| d.tree.joints[j].name == "middle_mcp")
        .expect("mcp");
    q[mcp] = 0.5;
    let tip = d.fingertips(&d.forward(&q))[2].1;
    assert!(tip.x > tips[2].1.x + 0.03, "middle flexes toward +x: {tip}");
}

#[test]
fn jacobians_match_central_finite_differences_for_both_hands() {
    for name in builtin::names() {
        let h = builtin::load(name).expect("loads");
        for trial in 0..10u64 {
            let q = random_q(&h, trial);
            let mut r = stream(trial, Stage::Grasp, 7);
            let wrist = pose_from_xyz_rpy(
                [r.random::<f64>() * 0.2 - 0.1, 0.05, -0.02],
                [
                    r.random::<f64>() * 3.0,
                    r.random::<f64>() - 0.5,
                    r.random::<f64>() * 2.0,
                ],
            );
            let fk = h.forward(&q);
            for c in h.contact_candidates.iter().step_by(5) {
                let (x, jac) = h.object_point_jacobian(&wrist, &fk, c.link, &c.p_link);
                let eps = 1e-6;
                let eval = |dq: &[f64], dt: V3, dth: V3| -> P3 {
                    let qq: Vec<f64> = q.iter().zip(dq).map(|(a, b)| a + b).collect();
                    let w = Pose::from_parts(
                        (wrist.translation.vector + dt).into(),
                        nalgebra::UnitQuaternion::from_scaled_axis(dth) * wrist.rotation,
                    );
                    w * (h.forward(&qq)[c.link] * c.p_link)
                };
                let zero = vec![0.0; h.dof()];
                assert!((eval(&zero, V3::zeros(), V3::zeros()) - x).norm() < 1e-12);
                for k in 0..6 + h.dof() {
                    let (mut dq_p, mut dq_m) = (zero.clone(), zero.clone());
                    let (mut dt, mut dth) = (V3::zeros(), V3::zeros());
                    if k < 3 {
                        dt[k] = eps;
                    } else if k < 6 {
                        dth[k - 3] = eps;
                    } else {
                        dq_p[k - 6] = eps;
                        dq_m[k - 6] = -eps;
                    }
                    let fd = (eval(&dq_p, dt, dth) - eval(&dq_m, -dt, -dth)) / (2.0 * eps);
                    let an = jac.column(k).into_owned();
                    let err = (fd - an).norm();
                    assert!(
                        err <= 1e-6 * an.norm().max(1e-3),
                        "{name} col {k}: fd {fd:?} vs {an:?}"
                    );
                }
            }
        }
    }
}

/// Fingertip positions of the official URDF for our joint vector (joints mapped by name).
fn official_tips(
    tree: &KinematicTree,
    ours: &HandModel,
    q: &[f64],
    tips: &[(&str, [f64; 3])],
    base_from_root: &Pose,
) -> Vec<P3> {
    let names = ours.joint_names();
    let qo: Vec<f64> = tree
        .actuated
        .iter()
        .map(|&j| {
            q[names
                .iter()
                .position(|n| n == &tree.joints[j].name)
                .expect("joint in ours")]
        })
        .collect();
    let fk = tree.forward(&qo);
    tips.iter()
        .map(|(l, p)| base_from_root * (fk[tree.link_index(l).expect("tip link")] * P3::from(*p)))
        .collect()
}

#[test]
fn leap_fingertips_agree_with_the_official_urdfs_within_1mm() {
    let Some(dir) = crate::util::refdata("hands/leap_hand") else {
        return;
    };
    let ours = builtin::load("leap").expect("loads");
    // dex-urdf: same root frame (`base`), tip frames *_tip_head
    let du = KinematicTree::from_urdf_file(&dir.join("dex-urdf/robots/hands/leap_hand/leap_hand_right.urdf"))
        .expect("dex-urdf loads");
    // LEAP_Hand_Sim: root palm_lower, placed by dex-urdf's base joint; tip points as dex-urdf's
    let ls = KinematicTree::kinematics_from_urdf_file(&dir.join("LEAP_Hand_Sim/assets/leap_hand/robot.urdf"))
        .expect("LEAP_Hand_Sim loads");
    #[allow(clippy::approx_constant)] // dex-urdf's own rpy literal, not π/2
    let base_from_palm = pose_from_xyz_rpy([0.0, 0.038, 0.098], [0.0, -1.57079, 0.0]);
    let du_tips = [
        ("index_tip_head", [0.0; 3]),
        ("middle_tip_head", [0.0; 3]),
        ("ring_tip_head", [0.0; 3]),
        ("thumb_tip_head", [0.0; 3]),
    ];
    let ls_tips = [
        ("fingertip", [0.0, -0.048, 0.015]),
        ("fingertip_2", [0.0, -0.048, 0.015]),
        ("fingertip_3", [0.0, -0.048, 0.015]),
        ("thumb_fingertip", [0.0, -0.06, -0.015]),
    ];
    let mut worst: f64 = 0.0;
    for trial in 0..50 {
        let q = random_q(&ours, 1000 + trial);
        let mine: Vec<P3> = ours
            .fingertips(&ours.forward(&q))
            .into_iter()
            .map(|t| t.1)
            .collect();
        for (tree, tips, root) in [(&du, &du_tips, Pose::identity()), (&ls, &ls_tips, base_from_palm)] {
            for (a, b) in mine.iter().zip(official_tips(tree, &ours, &q, tips, &root)) {
                worst = worst.max((a - b).norm());
            }
        }
    }
    println!(
        "LEAP fingertip worst deviation over 50 configurations: {:.4} mm",
        worst * 1e3
    );
    assert!(worst < 1e-3, "worst fingertip deviation {worst} m");
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

const TWO_LINK: &str = r#"<robot name="t">
  <link name="base"><collision><geometry><box size="0.05 0.05 0.02"/></geometry></collision></link>
  <link name="f1"><collision><origin xyz="0 0 0.02"/><geometry><capsule radius="0.008" length="0.03"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="f1"/><origin xyz="0 0 0.01"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
</robot>"#;

const SIDECAR: &str = r#"name = "t"
urdf = "t.urdf"
palm_link = "base"
approach = [0, 0, 1]
[[fingers]]
role = "index"
links = ["f1"]
tip_link = "f1"
tip_point = [0, 0, 0.035]
"#;

#[test]
fn urdf_and_sidecar_errors_name_the_file_and_element() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    let check = |urdf: &str, sidecar: &str, want: &[&str]| {
        write(d, "t.urdf", urdf);
        let sc = write(d, "t.toml", sidecar);
        let err = HandModel::load(&sc).expect_err("must fail").to_string();
        for w in want {
            assert!(err.contains(w), "error {err:?} lacks {w:?}");
        }
    };
    assert!(
        HandModel::load(&write(d, "t.toml", SIDECAR)).is_ok() || {
            write(d, "t.urdf", TWO_LINK);
            HandModel::load(&d.join("t.toml")).is_ok()
        }
    );
    check(
        &TWO_LINK.replace("<child link=\"f1\"/>", "<child link=\"f9\"/>"),
        SIDECAR,
        &["t.urdf", "joint 'j1'", "child link 'f9' does not exist"],
    );
    let cycle = TWO_LINK.replace(
        "</robot>",
        r#"<joint name="back" type="fixed"><parent link="f1"/><child link="base"/></joint></robot>"#,
    );
    check(&cycle, SIDECAR, &["t.urdf", "cycle"]);
    let mimic = TWO_LINK.replace("</joint>", r#"<mimic joint="nope" multiplier="1"/></joint>"#);
    check(
        &mimic,
        SIDECAR,
        &["t.urdf", "joint 'j1'", "unknown joint", "nope"],
    );
    check(
        TWO_LINK,
        &SIDECAR.replace("tip_link = \"f1\"", "tip_link = \"f7\""),
        &["t.toml", "fingers[0].tip_link", "unknown link 'f7'"],
    );
    check(
        TWO_LINK,
        &SIDECAR.replace("palm_link", "plam_link"),
        &["t.toml", "line 3", "plam_link"],
    );
    check(
        TWO_LINK,
        &SIDECAR.replace("t.urdf", "missing.urdf"),
        &["missing.urdf", "cannot read"],
    );
    // issue #32's corpus: a joint without limits, a mimic of itself, a mesh that is not there, a
    // finger link that does not exist
    check(
        &TWO_LINK.replace(r#"<limit lower="0" upper="1.5" effort="1" velocity="1"/>"#, ""),
        SIDECAR,
        &["t.urdf", "joint 'j1'", "needs <limit"],
    );
    check(
        &TWO_LINK.replace("</joint>", r#"<mimic joint="j1" multiplier="1"/></joint>"#),
        SIDECAR,
        &["t.urdf", "joint 'j1'", "mimic"],
    );
    check(
        &TWO_LINK.replace(
            r#"<capsule radius="0.008" length="0.03"/>"#,
            r#"<mesh filename="gone.obj"/>"#,
        ),
        SIDECAR,
        &["t.urdf", "link 'f1'", "gone.obj", "does not exist"],
    );
    check(
        TWO_LINK,
        &SIDECAR.replace(r#"links = ["f1"]"#, r#"links = ["f1", "f2"]"#),
        &["t.toml", "fingers[0].links", "unknown link 'f2'"],
    );
    let no_fingers = SIDECAR.split("[[fingers]]").next().unwrap_or("").to_string() + "fingers = []\n";
    check(
        TWO_LINK,
        &no_fingers,
        &["t.toml", "fingers", "at least one finger"],
    );
}

#[test]
fn a_user_urdf_with_mesh_geometry_loads() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    let mut m = dexfarm::geometry::primitives::box_mesh(
        V3::new(0.02, 0.02, 0.04),
        dexfarm::geometry::mesh::Part::Unknown,
    );
    m.transform(&pose_from_xyz_rpy([0.0, 0.0, 0.02], [0.0; 3]));
    m.write_obj(&d.join("finger.obj")).expect("obj");
    let urdf = TWO_LINK.replace(
        r#"<capsule radius="0.008" length="0.03"/>"#,
        r#"<mesh filename="finger.obj" scale="1 1 1"/>"#,
    );
    write(d, "t.urdf", &urdf);
    let h = HandModel::load(&write(d, "t.toml", SIDECAR)).expect("mesh hand loads");
    assert_eq!(h.dof(), 1);
    assert!(matches!(
        h.tree.links[1].colliders[0].shape,
        dexfarm::hand::Shape::Mesh(_)
    ));
    assert!(h.contact_candidates.iter().all(|c| c.link == 1));
    // a missing mesh file is named
    write(d, "t.urdf", &urdf.replace("finger.obj", "gone.obj"));
    let err = HandModel::load(&d.join("t.toml"))
        .expect_err("missing mesh")
        .to_string();
    assert!(err.contains("gone.obj") && err.contains("link 'f1'"), "{err}");
}

#[test]
fn contact_candidates_face_the_grasp_side_of_each_finger() {
    // At the open pose, finger pads face the palm side (positive along the approach direction)
    // and thumb pads face the finger pads (opposition).
    for name in builtin::names() {
        let h = builtin::load(name).expect("loads");
        let fk = h.forward(&h.open_pose);
        let world = |c: &dexfarm::hand::HandPoint| (fk[c.link] * c.p_link, fk[c.link].rotation * c.n_link);
        let fingers: Vec<P3> = h
            .contact_candidates
            .iter()
            .filter(|c| c.class != 1)
            .map(|c| world(c).0)
            .collect();
        let centroid = P3::from(fingers.iter().map(|p| p.coords).sum::<V3>() / fingers.len() as f64);
        let (mut worst_f, mut worst_t): (f64, f64) = (1.0, 1.0);
        for c in &h.contact_candidates {
            let (p, n) = world(c);
            if c.class == 1 {
                worst_t = worst_t.min(n.dot(&(centroid - p).normalize()));
            } else {
                worst_f = worst_f.min(n.dot(&h.approach_wrist));
            }
        }
        println!(
            "{name}: min cos(finger pad normal, approach) = {worst_f:.3}; min cos(thumb pad normal, toward finger pads) = {worst_t:.3}"
        );
        assert!(
            worst_f > 0.3,
            "{name}: a finger candidate does not face the palm side"
        );
        assert!(
            worst_t > 0.0,
            "{name}: a thumb candidate faces away from the fingers"
        );
    }
}

/// A hand with one collider of each kind the URDF allows (box palm, cylinder, capsule, sphere,
/// and a mesh), whose two fingers swing towards each other about y so that their links meet.
const EVERY_SHAPE: &str = r#"<robot name="shapes">
  <link name="base"><collision><geometry><box size="0.09 0.03 0.02"/></geometry></collision></link>
  <link name="a1"><collision><origin xyz="0 0 0.03"/><geometry><cylinder radius="0.008" length="0.04"/></geometry></collision></link>
  <link name="a2"><collision><origin xyz="0 0 0.012"/><geometry><mesh filename="tipbox.obj"/></geometry></collision></link>
  <link name="b1"><collision><origin xyz="0 0 0.03"/><geometry><capsule radius="0.007" length="0.04"/></geometry></collision></link>
  <link name="b2"><collision><origin xyz="0 0 0.01"/><geometry><sphere radius="0.009"/></geometry></collision></link>
  <joint name="ja1" type="revolute"><parent link="base"/><child link="a1"/><origin xyz="-0.03 0 0.01"/><axis xyz="0 1 0"/><limit lower="-0.3" upper="1.4" effort="1" velocity="1"/></joint>
  <joint name="ja2" type="revolute"><parent link="a1"/><child link="a2"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="jb1" type="revolute"><parent link="base"/><child link="b1"/><origin xyz="0.03 0 0.01"/><axis xyz="0 -1 0"/><limit lower="-0.3" upper="1.4" effort="1" velocity="1"/></joint>
  <joint name="jb2" type="revolute"><parent link="b1"/><child link="b2"/><origin xyz="0 0 0.05"/><axis xyz="0 -1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
</robot>"#;

const EVERY_SHAPE_SIDECAR: &str = r#"name = "shapes"
urdf = "shapes.urdf"
palm_link = "base"
approach = [0, 0, 1]
[open_pose]
ja1 = 0.0
jb1 = 0.0
[[fingers]]
role = "thumb"
links = ["a1", "a2"]
tip_link = "a2"
tip_point = [0, 0, 0.024]
[[fingers]]
role = "index"
links = ["b1", "b2"]
tip_link = "b2"
tip_point = [0, 0, 0.019]
"#;

/// The hand of [`EVERY_SHAPE`] in `dir`; its mesh is a 14 × 14 × 24 mm box.
fn every_shape_hand(dir: &std::path::Path) -> HandModel {
    dexfarm::geometry::primitives::box_mesh(
        V3::new(0.014, 0.014, 0.024),
        dexfarm::geometry::mesh::Part::Unknown,
    )
    .write_obj(&dir.join("tipbox.obj"))
    .expect("obj");
    write(dir, "shapes.urdf", EVERY_SHAPE);
    HandModel::load(&write(dir, "shapes.toml", EVERY_SHAPE_SIDECAR)).expect("hand loads")
}

/// A reference signed distance between two colliders (wrist frame poses), independent of parry:
/// a sphere against anything is exact through the other shape's analytic signed distance; other
/// pairs are the smallest signed distance to one shape over samples of the other's surface
/// (both ways, 0.4 mm apart): an upper bound on a gap, and minus a lower bound on an overlap's
/// depth. The mesh is the box it was made of.
fn reference_distance(
    a: (&Pose, &dexfarm::hand::Collider),
    b: (&Pose, &dexfarm::hand::Collider),
) -> (f64, bool) {
    use dexfarm::hand::{Collider, Shape, shape_signed_distance};
    let analytic = |s: &Shape| match s {
        Shape::Mesh(_) => Shape::Box {
            half: V3::new(0.007, 0.007, 0.012),
        },
        other => other.clone(),
    };
    let sdf = |pose: &Pose, c: &Collider, p: &P3| {
        shape_signed_distance(&analytic(&c.shape), &((pose * c.link_from_shape).inverse() * p))
    };
    if let Shape::Sphere { radius } = b.1.shape {
        return (
            sdf(a.0, a.1, &(b.0 * b.1.link_from_shape * P3::origin())) - radius,
            true,
        );
    }
    if let Shape::Sphere { radius } = a.1.shape {
        return (
            sdf(b.0, b.1, &(a.0 * a.1.link_from_shape * P3::origin())) - radius,
            true,
        );
    }
    let one_way = |a: (&Pose, &Collider), b: (&Pose, &Collider)| {
        let mesh = dexfarm::hand::collider_mesh(a.1);
        let mut best = f64::INFINITY;
        for t in &mesh.triangles {
            let [p, q, r] = t.map(|i| a.0 * mesh.vertices[i as usize]);
            let n = (((q - p).norm().max((r - p).norm()).max((r - q).norm())) / 4e-4).ceil() as usize;
            for i in 0..=n {
                for j in 0..=n - i {
                    let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                    best = best.min(sdf(
                        b.0,
                        b.1,
                        &P3::from(p.coords * (1.0 - u - v) + q.coords * u + r.coords * v),
                    ));
                }
            }
        }
        best
    };
    (one_way(a, b).min(one_way(b, a)), false)
}

#[test]
fn self_collision_distances_match_an_independent_reference_for_every_collider_kind() {
    let tmp = tempfile::tempdir().expect("tmp");
    let hand = every_shape_hand(tmp.path());
    let sc = dexfarm::hand::SelfCollision::new(&hand);
    let names: Vec<&str> = hand.tree.links.iter().map(|l| l.name.as_str()).collect();
    // parent-child pairs never count; nothing touches at the open pose (fingers straight up)
    assert!(
        sc.excluded_link_pairs().is_empty(),
        "{:?}",
        sc.excluded_link_pairs()
    );
    assert_eq!(sc.pair_count(), 6, "a1–b1, a1–b2, a2–b1, a2–b2, base–a2, base–b2");
    let (mut checked, mut overlaps, mut epa_stuck) = (0, 0, 0);
    for k in 0..150u64 {
        let q = random_q(&hand, 1000 + k);
        let fk = hand.forward(&q);
        for c in sc.contacts(&fk, 0.02) {
            let (la, lb) = c.links;
            let (ca, cb) = (
                &hand.tree.links[la].colliders[0],
                &hand.tree.links[lb].colliders[0],
            );
            let (want, exact) = reference_distance((&fk[la], ca), (&fk[lb], cb));
            let pair = format!("{} – {} at q = {q:?}", names[la], names[lb]);
            // the reported points are `distance` apart along the normal
            assert!(
                ((c.point_b - c.point_a).dot(&c.normal) - c.distance_m).abs() < 1e-9,
                "{pair}: {c:?}"
            );
            if exact {
                assert!(
                    (c.distance_m - want).abs() < 2e-5,
                    "{pair}: ours {} vs exact {want}",
                    c.distance_m
                );
            } else if want > 0.0 {
                // GJK against an upper bound within the samples' spacing (parry's GJK stops within
                // about 0.5 % of a gap between curved shapes)
                assert!(
                    c.distance_m <= want + 2e-5f64.max(0.005 * want) && want - c.distance_m < 2e-4,
                    "{pair}: ours {} vs sampled {want}",
                    c.distance_m
                );
            } else {
                // at least as deep as the deepest sample, and no deeper than parry's EPA
                assert!(
                    c.distance_m <= want + 1e-9,
                    "{pair}: ours {} vs sampled {want}",
                    c.distance_m
                );
            }
            if c.distance_m < 0.0 {
                overlaps += 1;
                // where parry's EPA converges ours is its depth; where it is stuck ours is not 0
                let shape =
                    |l: usize| dexfarm::hand::parry_shape(&hand.tree.links[l].colliders[0]).expect("shape");
                let ((pa, sa), (pb, sb)) = (shape(la), shape(lb));
                let epa = parry3d_f64::query::contact(
                    &dexfarm::math::to_parry_pose(&(fk[la] * pa)),
                    sa.as_ref(),
                    &dexfarm::math::to_parry_pose(&(fk[lb] * pb)),
                    sb.as_ref(),
                    0.0,
                )
                .expect("supported")
                .map(|e| e.dist)
                .unwrap_or(0.0);
                if epa > -1e-9 {
                    epa_stuck += 1;
                    assert!(
                        c.distance_m < -1e-6 || want > -1e-6,
                        "{pair}: ours {} where the samples reach {want}",
                        c.distance_m
                    );
                } else {
                    assert!(
                        (c.distance_m - epa).abs() < 1e-12,
                        "{pair}: ours {} is EPA's {epa} where EPA converges",
                        c.distance_m
                    );
                }
            }
            checked += 1;
        }
    }
    println!("{checked} pairs checked, {overlaps} overlapping, parry's EPA stuck on {epa_stuck}");
    assert!(
        checked > 150 && overlaps > 30,
        "{checked} pairs checked, {overlaps} overlapping"
    );
    // the fingers folded onto each other overlap; straight up they do not
    let up = hand.forward(&[0.0; 4]);
    assert_eq!(sc.deepest_overlap_m(&up), 0.0);
    let crossed = hand.forward(&[0.9, 0.0, 0.9, 0.0]);
    assert!(
        sc.deepest_overlap_m(&crossed) > 0.005,
        "{}",
        sc.deepest_overlap_m(&crossed)
    );
}

/// A finger as published URDFs draw it: an abduction joint (about the approach axis) into a
/// knuckle link whose geometry sits on that axis, a flexion joint into the proximal link, and a
/// tip link that is a bare frame.
const PUBLISHED_FINGER: &str = r#"<robot name="p">
  <link name="base"><collision><geometry><box size="0.05 0.05 0.02"/></geometry></collision></link>
  <link name="knuckle"><collision><geometry><sphere radius="0.008"/></geometry></collision></link>
  <link name="proximal"><collision><origin xyz="0 0 0.02"/><geometry><capsule radius="0.008" length="0.03"/></geometry></collision></link>
  <link name="tip"/>
  <joint name="abd" type="revolute"><parent link="base"/><child link="knuckle"/><origin xyz="0 0 0.02"/><axis xyz="0 0 1"/><limit lower="-0.3" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="flex" type="revolute"><parent link="knuckle"/><child link="proximal"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="tipj" type="fixed"><parent link="proximal"/><child link="tip"/><origin xyz="0 0 0.045"/></joint>
</robot>"#;

/// Issue #32: the sidecar defaults fit such a finger. Without `contact_links` the candidates go
/// on the finger's links that have geometry (not the bare tip, which an explicit list naming it
/// still refuses); without `palmar`, the knuckle, whose own joint cannot tell, takes the palmar
/// direction of the next joint that flexes, as the proximal link does.
#[test]
fn issue_32_default_contact_links_skip_bare_links_and_palmar_comes_from_the_next_flexing_joint() {
    let tmp = tempfile::tempdir().expect("tmp");
    write(tmp.path(), "p.urdf", PUBLISHED_FINGER);
    let sidecar = "name = \"p\"\nurdf = \"p.urdf\"\npalm_link = \"base\"\napproach = [0, 0, 1]\n[[fingers]]\nrole = \"index\"\nlinks = [\"knuckle\", \"proximal\", \"tip\"]\ntip_link = \"tip\"\ntip_point = [0, 0, 0]\n";
    let h = HandModel::load(&write(tmp.path(), "p.toml", sidecar)).unwrap_or_else(|e| panic!("{e}"));
    let link = |n: &str| h.tree.link_index(n).expect("link");
    let on = |l: usize| {
        h.contact_candidates
            .iter()
            .filter(|c| c.link == l)
            .collect::<Vec<_>>()
    };
    assert!(on(link("tip")).is_empty());
    let fk = h.forward(&vec![0.0; h.dof()]);
    let mean_normal = |l: usize| {
        on(l)
            .iter()
            .map(|c| fk[l].rotation * c.n_link)
            .sum::<V3>()
            .normalize()
    };
    assert!(!on(link("knuckle")).is_empty() && !on(link("proximal")).is_empty());
    // the flexion about +y moves the proximal link's centre towards +x: both pads face +x
    let (k, p) = (mean_normal(link("knuckle")), mean_normal(link("proximal")));
    println!("knuckle pad normal {k:?}, proximal {p:?}");
    assert!(k.x > 0.5 && p.x > 0.5, "knuckle {k:?}, proximal {p:?}");
    let explicit = sidecar.replace(
        "tip_link = \"tip\"",
        "contact_links = [\"proximal\", \"tip\"]\ntip_link = \"tip\"",
    );
    let e = HandModel::load(&write(tmp.path(), "p2.toml", &explicit))
        .expect_err("an explicit bare link is refused")
        .to_string();
    assert!(
        e.contains("p2.toml")
            && e.contains("fingers[0].contact_links")
            && e.contains("'tip' has no collision geometry"),
        "{e}"
    );
}
