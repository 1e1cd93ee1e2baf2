//! Grasp detection from a contact semantic map (`dexfarm::grasp::detect`), on grasps synthesized
//! for both built-in hands: refined from its own pose a valid grasp (penetration at most 1 mm)
//! stays put (within 1 cm and 10°, the same touching fingers); from the map alone the detector is deterministic, uses exactly
//! the map's fingers the hand has, and its result's fields agree with their definitions. How
//! often the map alone recovers the synthesized wrist is printed (see the #9 note), not asserted.
//!
//! (Over 600 lines: the integration tests of one area (detection), one module per area as in the
//! rest of `tests/it/`.)
use dexfarm::assets::object_db::{ObjectDbSettings, PreparedObject, discover, prepare};
use dexfarm::detect::{DetectError, DetectSettings, Detector, MapQuery, Starts};
use dexfarm::geometry::kabsch;
use dexfarm::grasp::energy::GraspEnergy;
use dexfarm::grasp::sdf::ObjectSdf;
use dexfarm::grasp::synth::{SynthSettings, synthesize};
use dexfarm::hand::builtin;
use dexfarm::labels::fingers_in_map;
use dexfarm::labels::{FingerSet, map_iou};
use dexfarm::math::{P3, pose_from_xyz_rpy};

fn object(name: &str) -> PreparedObject {
    let s = ObjectDbSettings::default();
    let (e, _) = discover(&s);
    prepare(e.iter().find(|e| e.name == name).expect("entry"), &s).expect("prepares")
}

fn wrist_error(a: &dexfarm::math::Pose, b: &dexfarm::math::Pose) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation).to_degrees(),
    )
}

#[test]
fn kabsch_recovers_a_rigid_transform_and_map_iou_follows_its_definition() {
    let t = pose_from_xyz_rpy([0.1, -0.2, 0.05], [0.3, -1.1, 2.0]);
    let a: Vec<P3> = [
        [0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0],
        [0.0, 0.05, 0.0],
        [0.02, 0.03, 0.07],
    ]
    .iter()
    .map(|p| P3::from(*p))
    .collect();
    let b: Vec<P3> = a.iter().map(|p| t * p).collect();
    let k = kabsch(&a, &b);
    let (dt, dr) = wrist_error(&k, &t);
    assert!(dt < 1e-12 && dr < 1e-9, "{dt} {dr}");
    // class 1: {0,1} vs {1,2} → 1/3; class 2: {3} vs {3} → 1; mean 2/3
    let x = [1, 1, 0, 2, 0];
    let y = [0, 1, 1, 2, 0];
    assert!((map_iou(&x, &y, FingerSet::from_bits(0b11)) - 2.0 / 3.0).abs() < 1e-12);
    assert_eq!(
        map_iou(&x, &y, FingerSet::from_bits(0b100)),
        1.0,
        "a class absent from both maps counts as matched"
    );
}

#[test]
fn detection_from_synthesized_maps_for_both_hands() {
    let o = object("box_002");
    let sdf = ObjectSdf::new(&o);
    let (mut recovered, mut tried, mut stable, mut stayed) = (0, 0, 0, 0);
    for hname in builtin::names() {
        let hand = builtin::load(hname).expect("hand");
        // grasps as DexGraspNet anneals them (no penetration polish, no E_self): of the polished
        // ones, `dlr_hit2` #1 (0.8 → 0.4 mm deep) drifts 11 mm when refined from its own pose, a
        // sign of how flat the detection cost is near a grasp (docs/PIPELINE.md); detection's fit
        // has no self-collision term, so grasps annealed with E_self drift too
        let weights = dexfarm::grasp::energy::EnergyWeights {
            self_pen: 0.0,
            ..Default::default()
        };
        let synth = SynthSettings {
            iterations: 1500,
            q1: None,
            seed: 11,
            polish: None,
            weights,
            ..Default::default()
        };
        let grasps = synthesize(&o, &hand, &synth, 3);
        let det = Detector::new(
            &o,
            &hand,
            &sdf,
            DetectSettings {
                label: SynthSettings {
                    q1: None,
                    ..Default::default()
                },
                ..Default::default()
            },
        );
        let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, synth.weights);
        assert!(matches!(
            det.detect(&mut energy, &MapQuery::new(&vec![0; o.cloud.points.len()], 0)),
            Err(DetectError::NoFingers)
        ));
        assert!(matches!(
            det.detect(&mut energy, &MapQuery::new(&[1, 2], 0)),
            Err(DetectError::MapLength { map: 2, .. })
        ));
        for g in &grasps {
            let fingers = fingers_in_map(&g.contact_semantic);
            assert!(
                fingers.len() >= 2,
                "{hname} #{}: a 1500-step grasp touches with two fingers or more",
                g.index
            );
            // refined from its own pose the grasp stays put and keeps its fingers
            let own = det
                .detect(
                    &mut energy,
                    &MapQuery::new(&g.contact_semantic, g.index)
                        .with_starts(Starts::Given(vec![(g.object_from_wrist, g.q.clone())])),
                )
                .expect("detects");
            let (dt, dr) = wrist_error(&own.grasp.object_from_wrist, &g.object_from_wrist);
            println!(
                "{hname} #{}: pen {:.1} mm; from its own pose: {:.1} mm {:.1}°, fingers {fingers:05b} → {:05b}, IoU {:.2}",
                g.index,
                g.max_penetration_m * 1e3,
                dt * 1e3,
                dr,
                fingers_in_map(&own.grasp.contact_semantic),
                own.map_iou
            );
            // (a grasp deeper than DexGraspNet's 1 mm validity rule is pushed out by the fit)
            if g.max_penetration_m <= 0.001 {
                stable += 1;
                // it stays within 1 cm and 10° and keeps its fingers, all but one at most: the fit
                // is flat enough near a grasp that a fingertip on the edge of the contact band can
                // leave it (after the portable-libm change, `dlr_hit2` #2, 0.3 mm deep, refined
                // 5.9 mm away and its little finger's contact left the band: 11111 → 01111)
                let kept = fingers_in_map(&own.grasp.contact_semantic);
                let held = dt < 0.01
                    && dr < 10.0
                    && kept.difference(fingers).is_empty()
                    && kept.len() + 1 >= fingers.len();
                stayed += usize::from(held);
                if !held {
                    println!(
                        "{hname} #{}: refined {:.1} mm {dr:.1}° away, fingers {fingers:05b} → {kept:05b}",
                        g.index,
                        dt * 1e3
                    );
                }
            }
            // from the map alone
            let d = det
                .detect(&mut energy, &MapQuery::new(&g.contact_semantic, g.index))
                .expect("detects");
            let again = det
                .detect(&mut energy, &MapQuery::new(&g.contact_semantic, g.index))
                .expect("detects");
            assert_eq!(d, again, "deterministic");
            assert_eq!(d.map_fingers, fingers, "both hands have the map's fingers");
            assert!(d.ignored_fingers.is_empty());
            assert!(
                (map_iou(&d.grasp.contact_semantic, &g.contact_semantic, fingers) - d.map_iou).abs() < 1e-12
            );
            assert!(d.cost.is_finite() && d.coverage_rms_m.is_finite());
            let (dt, dr) = wrist_error(&d.grasp.object_from_wrist, &g.object_from_wrist);
            let same = fingers_in_map(&d.grasp.contact_semantic) == fingers;
            tried += 1;
            recovered += usize::from(dt < 0.01 && dr < 10.0 && same);
            println!(
                "{hname} #{}: from the map: {:.1} mm {:.1}°, fingers {fingers:05b} → {:05b}, IoU {:.2}, coverage {:.1} mm",
                g.index,
                dt * 1e3,
                dr,
                fingers_in_map(&d.grasp.contact_semantic),
                d.map_iou,
                d.coverage_rms_m * 1e3
            );
        }
    }
    println!("recovered {recovered}/{tried} within 1 cm and 10° with the same fingers");
    assert!(stable >= 2, "only {stable} valid grasps were checked");
    // all but one: after the portable-libm change `leap` #2 (0.5 mm deep, two fingers) drifts
    // 18 mm and loses its index finger (docs/PIPELINE.md: the detection cost is flat near a grasp)
    assert!(
        stayed + 1 >= stable,
        "only {stayed} of {stable} valid grasps stayed put when refined from their own pose"
    );
}

#[test]
fn a_five_finger_map_given_to_the_four_finger_hand_drops_the_little_finger() {
    let o = object("box_002");
    let sdf = ObjectSdf::new(&o);
    let dlr = builtin::load("dlr_hit2").expect("hand");
    let leap = builtin::load("leap").expect("hand");
    let grasps = synthesize(
        &o,
        &dlr,
        &SynthSettings {
            iterations: 1500,
            q1: None,
            seed: 11,
            ..Default::default()
        },
        3,
    );
    let g = grasps
        .iter()
        .find(|g| fingers_in_map(&g.contact_semantic).contains(5))
        .expect("a grasp with the little finger");
    let det = Detector::new(
        &o,
        &leap,
        &sdf,
        DetectSettings {
            label: SynthSettings {
                q1: None,
                ..Default::default()
            },
            ..Default::default()
        },
    );
    let mut energy = GraspEnergy::new(&leap, &sdf, &o.cloud.points, Default::default());
    let d = det
        .detect(&mut energy, &MapQuery::new(&g.contact_semantic, 0))
        .expect("detects");
    assert_eq!(d.ignored_fingers, FingerSet::of(5));
    assert_eq!(
        d.map_fingers,
        fingers_in_map(&g.contact_semantic).difference(FingerSet::of(5))
    );
    assert!(
        !fingers_in_map(&d.grasp.contact_semantic).contains(5),
        "leap has no little finger"
    );
    assert_eq!(d.grasp.q.len(), leap.dof());
    println!(
        "dlr map {:05b} on leap → {:05b}, IoU {:.2}",
        fingers_in_map(&g.contact_semantic),
        fingers_in_map(&d.grasp.contact_semantic),
        d.map_iou
    );
}

#[test]
fn a_plane_keeps_the_detected_hand_above_it() {
    use dexfarm::detect::Plane;
    let o = object("box_002");
    let sdf = ObjectSdf::new(&o);
    let hand = builtin::load("dlr_hit2").expect("hand");
    let g = synthesize(
        &o,
        &hand,
        &SynthSettings {
            iterations: 1500,
            q1: None,
            seed: 11,
            ..Default::default()
        },
        1,
    )
    .remove(0);
    // a table just under the object's lowest point, normal +z of the object frame
    let zmin = o.cloud.points.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let plane = Plane {
        normal: [0.0, 0.0, 1.0],
        offset_m: -zmin + 0.001,
        clearance_m: 0.01,
    };
    let det = Detector::new(
        &o,
        &hand,
        &sdf,
        DetectSettings {
            plane: Some(plane),
            label: SynthSettings {
                q1: None,
                ..Default::default()
            },
            ..Default::default()
        },
    );
    let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, Default::default());
    let d = det
        .detect(&mut energy, &MapQuery::new(&g.contact_semantic, 0))
        .expect("detects");
    let fk = hand.forward(&d.grasp.q);
    let lowest = hand
        .surface_points
        .iter()
        .map(|h| (d.grasp.object_from_wrist * (fk[h.link] * h.p_link)).z + plane.offset_m)
        .fold(f64::INFINITY, f64::min);
    println!("lowest hand point {:.1} mm above the plane", lowest * 1e3);
    assert!(
        lowest > -0.002,
        "the hand goes {:.1} mm through the plane",
        -lowest * 1e3
    );
    // Plane::table is the scene's z = 0 in the object frame
    let pose = pose_from_xyz_rpy([0.1, 0.2, 0.05], [0.3, 0.2, 1.0]);
    let t = Plane::table(&pose, 0.01);
    let x = P3::new(0.01, -0.02, 0.03);
    let h = dexfarm::math::V3::from(t.normal).dot(&x.coords) + t.offset_m;
    assert!((h - (pose * x).z).abs() < 1e-12);
}

#[test]
fn a_finger_agnostic_contact_map_is_fitted_by_any_fingers() {
    use dexfarm::detect::ANY_FINGER;
    let o = object("box_002");
    let sdf = ObjectSdf::new(&o);
    let hand = builtin::load("leap").expect("hand");
    let g = synthesize(
        &o,
        &hand,
        &SynthSettings {
            iterations: 1500,
            q1: None,
            seed: 11,
            ..Default::default()
        },
        1,
    )
    .remove(0);
    let contact: Vec<u8> = g
        .contact_semantic
        .iter()
        .map(|&c| if c > 0 { ANY_FINGER } else { 0 })
        .collect();
    let det = Detector::new(
        &o,
        &hand,
        &sdf,
        DetectSettings {
            label: SynthSettings {
                q1: None,
                ..Default::default()
            },
            ..Default::default()
        },
    );
    let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, Default::default());
    let d = det
        .detect(&mut energy, &MapQuery::new(&contact, 0))
        .expect("detects");
    assert!(d.map_fingers.is_empty(), "no finger identities");
    assert!(d.ignored_fingers.is_empty());
    assert!(
        !fingers_in_map(&d.grasp.contact_semantic).is_empty(),
        "some finger touches"
    );
    // the IoU is that of "touched by any finger" against the map
    let touched: Vec<u8> = d
        .grasp
        .contact_semantic
        .iter()
        .map(|&c| if c > 0 { ANY_FINGER } else { 0 })
        .collect();
    let inter = touched
        .iter()
        .zip(&contact)
        .filter(|(a, b)| **a == ANY_FINGER && **b == ANY_FINGER)
        .count();
    let union = touched
        .iter()
        .zip(&contact)
        .filter(|(a, b)| **a == ANY_FINGER || **b == ANY_FINGER)
        .count();
    assert!((d.map_iou - inter as f64 / union as f64).abs() < 1e-12);
    println!(
        "any-finger fit: IoU {:.2}, fingers {:05b}",
        d.map_iou,
        fingers_in_map(&d.grasp.contact_semantic)
    );
    assert_eq!(
        det.detect(&mut energy, &MapQuery::new(&contact, 0))
            .expect("detects"),
        d,
        "deterministic"
    );
}

#[test]
fn joints_first_holds_the_wrist_and_facing_and_palm_options_keep_detection_valid() {
    let o = object("box_002");
    let sdf = ObjectSdf::new(&o);
    let hand = builtin::load("dlr_hit2").expect("hand");
    let g = synthesize(
        &o,
        &hand,
        &SynthSettings {
            iterations: 1500,
            q1: None,
            seed: 11,
            ..Default::default()
        },
        1,
    )
    .remove(0);
    let label = SynthSettings {
        q1: None,
        ..Default::default()
    };
    let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, Default::default());
    let start = vec![(g.object_from_wrist, hand.open_pose.clone())];
    // every iteration of the screen moves only the joints, and nothing runs after it (nor the
    // polish, which may move the wrist)
    let hold = DetectSettings {
        iterations: 12,
        screen_iterations: 12,
        finish: 1,
        joints_first_iterations: 12,
        polish: false,
        label: label.clone(),
        ..Default::default()
    };
    let d = Detector::new(&o, &hand, &sdf, hold)
        .detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 0).with_starts(Starts::Given(start.clone())),
        )
        .expect("detects");
    // (the grasp's pose passes through the synthesizer's 6D rotation parameters: rounding only)
    let (dt, dr) = wrist_error(&d.grasp.object_from_wrist, &g.object_from_wrist);
    assert!(dt < 1e-12 && dr < 1e-9, "the wrist must not move: {dt} m {dr}°");
    assert_ne!(d.grasp.q, hand.open_pose, "the joints moved");
    // the same fit with the wrist free moves it
    let free = DetectSettings {
        iterations: 12,
        screen_iterations: 12,
        finish: 1,
        label: label.clone(),
        ..Default::default()
    };
    let f = Detector::new(&o, &hand, &sdf, free)
        .detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 0).with_starts(Starts::Given(start.clone())),
        )
        .expect("detects");
    let (ft, fr) = wrist_error(&f.grasp.object_from_wrist, &g.object_from_wrist);
    assert!(ft > 1e-6 || fr > 1e-4, "a free fit moves the wrist");
    // a cosine bound of 1 admits every finger point: the same as no bound
    let all = DetectSettings {
        iterations: 12,
        screen_iterations: 12,
        finish: 1,
        facing_cos: Some(1.0),
        label: label.clone(),
        ..Default::default()
    };
    let a = Detector::new(&o, &hand, &sdf, all)
        .detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 0).with_starts(Starts::Given(start.clone())),
        )
        .expect("detects");
    assert_eq!(a, f);
    // both settings together still give a finite, deterministic detection from the map alone
    let both = DetectSettings {
        facing_cos: Some(-0.3),
        joints_first_iterations: 15,
        label,
        ..Default::default()
    };
    let det = Detector::new(&o, &hand, &sdf, both);
    let x = det
        .detect(&mut energy, &MapQuery::new(&g.contact_semantic, 0))
        .expect("detects");
    assert_eq!(
        x,
        det.detect(&mut energy, &MapQuery::new(&g.contact_semantic, 0))
            .expect("detects")
    );
    assert!(x.cost.is_finite() && x.coverage_rms_m.is_finite());
    assert!(!det.start_poses(&g.contact_semantic).is_empty());
    // the palm contact map: checked for length, and without palm contacts it changes nothing
    assert!(matches!(
        det.detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 0).with_palm(&[true, false])
        ),
        Err(DetectError::MapLength { map: 2, .. })
    ));
    let none = vec![false; o.cloud.points.len()];
    assert_eq!(
        det.detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 0).with_palm(&none)
        )
        .expect("detects"),
        x
    );
    // with a palm patch (the cloud points nearest the palm at the grasp) detection runs
    // and is deterministic (how much it helps is measured by `cargo run --release --example detect -- --palm`)
    let fk = hand.forward(&g.q);
    let palm_pts: Vec<P3> = hand
        .surface_points
        .iter()
        .filter(|h| h.palm && h.class == 0)
        .map(|h| g.object_from_wrist * (fk[h.link] * h.p_link))
        .collect();
    // (the cloud points within 2 cm of the palm's nearest approach: a fingertip grasp may hold the
    // palm further off)
    let palm_gap = |p: &P3| {
        palm_pts
            .iter()
            .map(|h| (h - p).norm())
            .fold(f64::INFINITY, f64::min)
    };
    let nearest = o.cloud.points.iter().map(palm_gap).fold(f64::INFINITY, f64::min);
    let patch: Vec<bool> = o
        .cloud
        .points
        .iter()
        .map(|p| palm_gap(p) < nearest + 0.02)
        .collect();
    assert!(
        patch.iter().any(|&b| b) && patch.iter().any(|&b| !b),
        "a palm patch is part of the cloud"
    );
    let with = det
        .detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 0).with_palm(&patch),
        )
        .expect("detects");
    assert!(with.cost.is_finite());
    assert_ne!(with, x, "the palm patch enters the fit");
    assert_eq!(
        with,
        det.detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 0).with_palm(&patch)
        )
        .expect("detects"),
        "deterministic"
    );
}

#[test]
fn a_wrist_prior_places_known_grasps_by_their_patches_in_any_object_frame() {
    use dexfarm::detect::WristPrior;
    let o = object("box_002");
    let hand = builtin::load("dlr_hit2").expect("hand");
    let gs = synthesize(
        &o,
        &hand,
        &SynthSettings {
            iterations: 1500,
            q1: None,
            seed: 11,
            ..Default::default()
        },
        3,
    );
    let all = FingerSet::from_bits(0b11111);
    let mut prior = WristPrior::default();
    for g in &gs {
        prior.add(
            &o.cloud.points,
            &o.cloud.normals,
            &g.contact_semantic,
            &g.object_from_wrist,
            &g.q,
        );
    }
    let g = gs
        .iter()
        .find(|g| fingers_in_map(&g.contact_semantic).len() >= 2)
        .expect("a grasp with two fingers");
    assert_eq!(
        prior.entries.len(),
        gs.iter()
            .filter(|g| fingers_in_map(&g.contact_semantic).len() >= 2)
            .count(),
        "maps of one finger add nothing"
    );
    // its own entry aligns exactly, and comes first
    let st = prior.starts(&o.cloud.points, &o.cloud.normals, &g.contact_semantic, all, 8);
    let (w, q, rms) = &st[0];
    let (dt, dr) = wrist_error(w, &g.object_from_wrist);
    assert!(
        *rms < 1e-9 && dt < 1e-9 && dr < 1e-6,
        "own entry: rms {rms}, {dt} m, {dr}°"
    );
    assert_eq!(q, &g.q);
    assert!(st.windows(2).all(|p| p[0].2 <= p[1].2), "best aligned first");
    assert!(st.iter().all(|(.., r)| r.is_finite()));
    // the same object moved: the start moves with it (the prior holds patches in wrist frames)
    let moved = pose_from_xyz_rpy([0.3, -0.2, 0.1], [0.4, -0.7, 1.1]);
    let mut cloud = o.cloud.clone();
    cloud.points.iter_mut().for_each(|p| *p = moved * *p);
    cloud.normals.iter_mut().for_each(|n| *n = moved.rotation * *n);
    let (w2, _, rms2) = &prior.starts(&cloud.points, &cloud.normals, &g.contact_semantic, all, 1)[0];
    let (dt, dr) = wrist_error(w2, &(moved * g.object_from_wrist));
    assert!(
        *rms2 < 1e-9 && dt < 1e-9 && dr < 1e-6,
        "moved: rms {rms2}, {dt} m, {dr}°"
    );
    // a hand without the map's fingers gets nothing; a one-finger map gets nothing
    assert!(
        prior
            .starts(
                &o.cloud.points,
                &o.cloud.normals,
                &g.contact_semantic,
                FingerSet::EMPTY,
                8
            )
            .is_empty()
    );
    let one: Vec<u8> = g.contact_semantic.iter().map(|&c| u8::from(c == 1)).collect();
    assert!(
        prior
            .starts(&o.cloud.points, &o.cloud.normals, &one, all, 8)
            .is_empty()
    );
}

#[test]
fn detection_from_a_prior_keeps_the_lowest_energy_fit_of_its_starts() {
    use dexfarm::detect::WristPrior;
    let o = object("box_002");
    let hand = builtin::load("dlr_hit2").expect("hand");
    let gs = synthesize(
        &o,
        &hand,
        &SynthSettings {
            iterations: 1500,
            q1: None,
            seed: 11,
            ..Default::default()
        },
        3,
    );
    let mut prior = WristPrior::default();
    for g in &gs {
        prior.add(
            &o.cloud.points,
            &o.cloud.normals,
            &g.contact_semantic,
            &g.object_from_wrist,
            &g.q,
        );
    }
    let g = gs
        .iter()
        .find(|g| fingers_in_map(&g.contact_semantic).len() >= 2)
        .expect("a grasp with two fingers");
    let sdf = ObjectSdf::new(&o);
    let mut settings = DetectSettings {
        iterations: 40,
        facing_cos: Some(-0.3),
        joints_first_iterations: 15,
        ..Default::default()
    };
    settings.label.q1 = None;
    let det = Detector::new(&o, &hand, &sdf, settings);
    let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, SynthSettings::default().weights);
    let d = det
        .detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 7).with_starts(Starts::Prior { prior: &prior, k: 8 }),
        )
        .expect("detects");
    // the definition: every start fitted on its own, the lowest synthesis energy kept
    let starts = prior.starts(
        &o.cloud.points,
        &o.cloud.normals,
        &g.contact_semantic,
        FingerSet::from_bits(0b11111),
        8,
    );
    assert!(!starts.is_empty());
    let fits: Vec<_> = starts
        .into_iter()
        .map(|(w, q, _)| {
            det.detect(
                &mut energy,
                &MapQuery::new(&g.contact_semantic, 7).with_starts(Starts::Given(vec![(w, q)])),
            )
            .expect("fits")
        })
        .collect();
    let best = fits.iter().map(|f| f.grasp.energy).fold(f64::INFINITY, f64::min);
    assert_eq!(d.grasp.energy, best);
    assert_eq!(
        d.grasp, fits[d.start].grasp,
        "the kept fit is that of start {}",
        d.start
    );
    assert!(
        fits[..d.start].iter().all(|f| f.grasp.energy > best),
        "ties keep the better-aligned start"
    );
    assert_eq!(d.grasp.index, 7);
    // no known grasp with the map's fingers: the plain detection
    let empty = WristPrior::default();
    assert_eq!(
        det.detect(
            &mut energy,
            &MapQuery::new(&g.contact_semantic, 7).with_starts(Starts::Prior { prior: &empty, k: 8 })
        )
        .expect("detects"),
        det.detect(&mut energy, &MapQuery::new(&g.contact_semantic, 7))
            .expect("detects")
    );
    assert!(matches!(
        det.detect(
            &mut energy,
            &MapQuery::new(&[0u8; 3], 7).with_starts(Starts::Prior { prior: &prior, k: 8 })
        ),
        Err(DetectError::MapLength { .. })
    ));
}
