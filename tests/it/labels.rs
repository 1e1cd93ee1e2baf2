//! Contact maps: Ω_d against GenDexGrasp reference cases (numpy, float64); Ω on constructed
//! fingertip contacts against its definition.
use dexfarm::labels::{
    Isa, LabelledHandPoints, MapSettings, contact_distance_map, contact_semantic_map, fingers_in_map,
    min_aligned_distances, min_aligned_distances_brute_force, min_aligned_distances_with,
};
use dexfarm::math::{P3, V3};

#[test]
fn contact_distance_map_matches_the_numpy_reference_cases() {
    let Some(path) = crate::util::refdata("contact_distance_cases.json") else {
        return;
    };
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("json");
    let pts = |a: &serde_json::Value| {
        a.as_array()
            .expect("array")
            .iter()
            .map(|p| {
                P3::new(
                    p[0].as_f64().unwrap_or(0.0),
                    p[1].as_f64().unwrap_or(0.0),
                    p[2].as_f64().unwrap_or(0.0),
                )
            })
            .collect::<Vec<_>>()
    };
    let mut worst: f64 = 0.0;
    for c in v["cases"].as_array().expect("cases") {
        let o = pts(&c["object_points"]);
        let n: Vec<V3> = pts(&c["object_normals"]).into_iter().map(|p| p.coords).collect();
        let h = pts(&c["hand_points"]);
        let dmin = min_aligned_distances(&o, &n, &h, 2.0);
        let cmap = contact_distance_map(&o, &n, &h, &MapSettings::default());
        for i in 0..o.len() {
            let want_d = c["aligned_distance_min"][i].as_f64().expect("d");
            let want_c = c["contact"][i].as_f64().expect("c");
            assert!(
                (dmin[i] - want_d).abs() < 1e-12,
                "D_min {i}: {} vs {want_d}",
                dmin[i]
            );
            worst = worst.max((f64::from(cmap[i]) - want_c).abs());
        }
    }
    println!("Ω_d: worst |C − C_numpy| = {worst:.2e}");
    assert!(worst < 1e-5);
}

/// A sphere of radius `r` (object) as a dense cloud with outward normals (Fibonacci lattice).
fn sphere_cloud(r: f64, n: usize) -> (Vec<P3>, Vec<V3>) {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rr = (1.0 - z * z).sqrt();
            let a = golden * i as f64;
            let d = V3::new(rr * a.cos(), rr * a.sin(), z);
            (P3::from(d * r), d)
        })
        .unzip()
}

/// A fingertip pad: points on a sphere of radius `pad` centred at `c`.
fn pad(c: P3, pad: f64, n: usize) -> Vec<P3> {
    sphere_cloud(pad, n).0.into_iter().map(|p| c + p.coords).collect()
}

#[test]
fn a_fingertip_pressed_on_a_sphere_labels_one_patch_of_the_expected_radius() {
    let (r, rp) = (0.04, 0.01);
    let (o, n) = sphere_cloud(r, 2048);
    // pad pressed 1 mm into the sphere at the top
    let centre = P3::new(0.0, 0.0, r + rp - 0.001);
    let hand = pad(centre, rp, 400);
    let class = vec![2u8; hand.len()];
    let palm = vec![false; hand.len()];
    let s = MapSettings::default();
    let (map, palm_map) = contact_semantic_map(
        &o,
        &n,
        &LabelledHandPoints {
            points: &hand,
            class: &class,
            palm: &palm,
        },
        &s,
    );
    assert!(palm_map.iter().all(|p| !p));
    assert_eq!(fingers_in_map(&map).bits(), 0b10, "only the index class");
    // expected: touching pad points are those within 5 mm of the sphere (|h| − r, and D ≈ d
    // near the normal); their surface points spread to lateral radius ρ_t, plus τ
    let rho_t = hand
        .iter()
        .filter(|h| h.coords.norm() - r < s.contact_threshold_m)
        .map(|h| (h.x * h.x + h.y * h.y).sqrt() * r / h.coords.norm())
        .fold(0.0f64, f64::max);
    let labelled: Vec<&P3> = o
        .iter()
        .zip(&map)
        .filter(|(_, c)| **c == 2)
        .map(|(p, _)| p)
        .collect();
    let rho = labelled
        .iter()
        .map(|p| (p.x * p.x + p.y * p.y).sqrt())
        .fold(0.0f64, f64::max);
    println!(
        "patch: {} points, lateral radius {:.1} mm (expected about {:.1} mm)",
        labelled.len(),
        rho * 1e3,
        (rho_t + s.tau_m) * 1e3
    );
    assert!(
        labelled.iter().all(|p| p.z > 0.0),
        "the patch is on the touched side"
    );
    assert!(
        (rho - (rho_t + s.tau_m)).abs() < 0.003,
        "patch radius {rho} vs expected {}",
        rho_t + s.tau_m
    );
}

#[test]
fn a_hand_3cm_away_labels_nothing_and_two_opposite_fingers_make_two_patches() {
    let (r, rp) = (0.04, 0.01);
    let (o, n) = sphere_cloud(r, 2048);
    let s = MapSettings::default();
    let far = pad(P3::new(0.0, 0.0, r + rp + 0.03), rp, 400);
    let (map, _) = contact_semantic_map(
        &o,
        &n,
        &LabelledHandPoints {
            points: &far,
            class: &vec![2; far.len()],
            palm: &vec![false; far.len()],
        },
        &s,
    );
    assert!(map.iter().all(|&c| c == 0), "3 cm away: nothing");
    let mut hand = pad(P3::new(r + rp - 0.001, 0.0, 0.0), rp, 400);
    let mut class = vec![1u8; hand.len()];
    hand.extend(pad(P3::new(-(r + rp - 0.001), 0.0, 0.0), rp, 400));
    class.extend(vec![2u8; 400]);
    let (map, _) = contact_semantic_map(
        &o,
        &n,
        &LabelledHandPoints {
            points: &hand,
            class: &class,
            palm: &vec![false; hand.len()],
        },
        &s,
    );
    assert_eq!(fingers_in_map(&map).bits(), 0b11);
    for (p, c) in o.iter().zip(&map) {
        match c {
            1 => assert!(p.x > 0.03, "thumb patch on +x: {p}"),
            2 => assert!(p.x < -0.03, "index patch on −x: {p}"),
            _ => {}
        }
    }
    // Ω_d is high under the contacts and low on the far side
    let cd = contact_distance_map(&o, &n, &hand, &s);
    let top = o
        .iter()
        .zip(&cd)
        .filter(|(p, _)| p.z > 0.035)
        .map(|(_, c)| *c)
        .fold(0.0f32, f32::max);
    let under = o
        .iter()
        .zip(&cd)
        .filter(|(p, _)| p.x > 0.039)
        .map(|(_, c)| *c)
        .fold(0.0f32, f32::max);
    // pressed 1 mm in: the nearest pad points lie inside the object (cos = −1), so with 2–3 mm
    // point spacing the peak is about 0.85
    assert!(
        under > 0.8 && top < 0.1,
        "peak under the thumb {under}, far side {top}"
    );
}

/// The pruned search on the widest vectors the CPU has, on AVX2 at most, and on the portable
/// code: all must agree bit for bit (the search only ever takes `D` with one scalar
/// expression).
fn pruned(o: &[P3], n: &[V3], h: &[P3], gamma: f64) -> Vec<f64> {
    let best = min_aligned_distances(o, n, h, gamma);
    for isa in [Isa::Avx2, Isa::Portable] {
        let other = min_aligned_distances_with(o, n, h, gamma, isa);
        assert!(
            best.iter().zip(&other).all(|(a, b)| a.to_bits() == b.to_bits()),
            "the best and the {isa:?} paths differ"
        );
    }
    best
}

#[test]
fn pruned_min_aligned_distance_equals_brute_force_on_real_grasps() {
    use dexfarm::assets::object_db::{ObjectDbSettings, discover, prepare};
    use dexfarm::rng::{RngExt, Stage, stream};
    let s = ObjectDbSettings::default();
    let (e, _) = discover(&s);
    let o = prepare(e.iter().find(|e| e.name == "mug_000").expect("mug"), &s).expect("prepares");
    for name in dexfarm::hand::builtin::names() {
        let hand = dexfarm::hand::builtin::load(name).expect("hand");
        let mut r = stream(9, Stage::Grasp, 3);
        for _ in 0..3 {
            // the hand somewhere around the object, touching or not
            let wrist = dexfarm::math::pose_from_xyz_rpy(
                [
                    r.random::<f64>() * 0.2 - 0.1,
                    r.random::<f64>() * 0.2 - 0.1,
                    r.random::<f64>() * 0.2 - 0.15,
                ],
                [
                    r.random::<f64>() * 6.0,
                    r.random::<f64>() * 3.0,
                    r.random::<f64>() * 6.0,
                ],
            );
            let fk = hand.forward(&hand.open_pose);
            let h: Vec<P3> = hand
                .surface_points
                .iter()
                .map(|p| wrist * (fk[p.link] * p.p_link))
                .collect();
            let fast = pruned(&o.cloud.points, &o.cloud.normals, &h, 2.0);
            let slow = min_aligned_distances_brute_force(&o.cloud.points, &o.cloud.normals, &h, 2.0);
            for (a, b) in fast.iter().zip(&slow) {
                assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0), "{name}: {a} vs {b}");
            }
        }
    }
}

/// Ω by its definition over all pairs (no grid, no bounds): for each classed or palm hand point,
/// `o* = argmin_o D(o, v)` (lowest index on ties), and when `D < threshold` every object point
/// within τ of `p = v − D·n_{o*}` is labelled, the nearest finger winning.
fn semantic_map_brute_force(
    o: &[P3],
    n: &[V3],
    h: &LabelledHandPoints,
    s: &MapSettings,
) -> (Vec<u8>, Vec<bool>) {
    use dexfarm::labels::aligned_distance;
    let mut best = vec![(f64::INFINITY, 0u8); o.len()];
    let mut palm = vec![false; o.len()];
    for (k, v) in h.points.iter().enumerate() {
        if h.class[k] == 0 && !h.palm[k] {
            continue;
        }
        let (mut eps, mut arg) = (f64::INFINITY, usize::MAX);
        for i in 0..o.len() {
            let d = aligned_distance(&o[i], &n[i], v, s.gamma);
            if d < eps {
                (eps, arg) = (d, i);
            }
        }
        if eps >= s.contact_threshold_m {
            continue;
        }
        let p = v - n[arg] * eps;
        for i in 0..o.len() {
            let d = (o[i] - p).norm();
            if d <= s.tau_m {
                if h.palm[k] {
                    palm[i] = true;
                } else if d < best[i].0 {
                    best[i] = (d, h.class[k]);
                }
            }
        }
    }
    (best.into_iter().map(|b| b.1).collect(), palm)
}

#[test]
fn contact_semantic_map_equals_its_all_pairs_definition() {
    use dexfarm::assets::object_db::{ObjectDbSettings, discover, prepare};
    use dexfarm::rng::{RngExt, Stage, stream};
    let s = ObjectDbSettings::default();
    let (e, _) = discover(&s);
    let ms = MapSettings::default();
    for obj in ["mug_000", "box_000"] {
        let o = prepare(e.iter().find(|e| e.name == obj).expect("object"), &s).expect("prepares");
        let (op, on) = (&o.cloud.points, &o.cloud.normals);
        let mut r = stream(11, Stage::Grasp, 5);
        for case in 0..4 {
            // a hand cloud hugging the surface: object points pushed 0–8 mm off along (or into)
            // the normal and jittered sideways, with random classes and palm flags
            let mut pts = Vec::new();
            let (mut class, mut palm) = (Vec::new(), Vec::new());
            for i in (case..op.len()).step_by(3) {
                let off = r.random::<f64>() * 0.012 - 0.004;
                let j = V3::new(
                    r.random::<f64>() - 0.5,
                    r.random::<f64>() - 0.5,
                    r.random::<f64>() - 0.5,
                ) * 0.004;
                pts.push(op[i] + on[i] * off + j);
                class.push((r.random::<f64>() * 6.0) as u8);
                palm.push(r.random::<f64>() < 0.15);
            }
            let hp = LabelledHandPoints {
                points: &pts,
                class: &class,
                palm: &palm,
            };
            let (fast, slow) = (
                contact_semantic_map(op, on, &hp, &ms),
                semantic_map_brute_force(op, on, &hp, &ms),
            );
            assert!(
                fast.0.iter().any(|&c| c != 0) && fast.1.iter().any(|&p| p),
                "{obj} case {case}: the case touches"
            );
            assert_eq!(fast, slow, "{obj} case {case}");
        }
    }
}

/// The search's balls around the region `D < U` are checked here against the brute force where
/// they are tightest: hand points right at, just above and just under the object's surface (down
/// to 0.1 µm, where the `1e-5` of the cosine matters), on random clouds with random normals,
/// and for other values of γ.
#[test]
fn pruned_min_aligned_distance_equals_brute_force_at_the_surface_and_for_any_gamma() {
    use dexfarm::assets::object_db::{ObjectDbSettings, discover, prepare};
    use dexfarm::rng::{RngExt, Stage, stream};
    let same = |fast: &[f64], slow: &[f64], what: &str| {
        for (i, (a, b)) in fast.iter().zip(slow).enumerate() {
            assert!(
                (a - b).abs() <= 1e-15 * b.abs().max(1.0),
                "{what}, point {i}: {a} vs {b}"
            );
        }
    };
    let s = ObjectDbSettings::default();
    let (e, _) = discover(&s);
    let o = prepare(e.iter().find(|e| e.name == "mug_000").expect("mug"), &s).expect("prepares");
    let (op, on) = (&o.cloud.points, &o.cloud.normals);
    let mut r = stream(4, Stage::Grasp, 11);
    // hand points at object points, pushed along ± the normal by 0 … 3 mm (log-uniform from 0.1 µm)
    let h: Vec<P3> = (0..op.len())
        .step_by(3)
        .map(|i| {
            let off = if i % 7 == 0 {
                0.0
            } else {
                10f64.powf(-7.0 + 4.5 * r.random::<f64>()) * if r.random::<bool>() { 1.0 } else { -1.0 }
            };
            let t = V3::new(
                r.random::<f64>() - 0.5,
                r.random::<f64>() - 0.5,
                r.random::<f64>() - 0.5,
            ) * 1e-4;
            op[i] + on[i] * off + t * f64::from(u8::from(i % 5 == 0))
        })
        .collect();
    for gamma in [2.0, 0.0, 0.5, 5.0] {
        same(
            &pruned(op, on, &h, gamma),
            &min_aligned_distances_brute_force(op, on, &h, gamma),
            &format!("surface, γ {gamma}"),
        );
    }
    // random clouds: object points in a 10 cm cube with random unit normals, hand points in clusters
    for case in 0..4 {
        let op: Vec<P3> = (0..400)
            .map(|_| P3::new(r.random::<f64>(), r.random::<f64>(), r.random::<f64>()) * 0.1)
            .collect();
        let on: Vec<V3> = (0..400)
            .map(|_| {
                V3::new(
                    r.random::<f64>() - 0.5,
                    r.random::<f64>() - 0.5,
                    r.random::<f64>() - 0.5,
                )
                .normalize()
            })
            .collect();
        let centres: Vec<P3> = (0..6)
            .map(|_| P3::new(r.random::<f64>(), r.random::<f64>(), r.random::<f64>()) * 0.3 - V3::repeat(0.1))
            .collect();
        let h: Vec<P3> = (0..600)
            .map(|k| {
                centres[k % 6]
                    + V3::new(
                        r.random::<f64>() - 0.5,
                        r.random::<f64>() - 0.5,
                        r.random::<f64>() - 0.5,
                    ) * 0.04
            })
            .collect();
        for gamma in [2.0, 1.0, 3.0] {
            same(
                &pruned(&op, &on, &h, gamma),
                &min_aligned_distances_brute_force(&op, &on, &h, gamma),
                &format!("random case {case}, γ {gamma}"),
            );
        }
    }
}

#[test]
fn one_hot_rows_have_a_single_one_at_the_class() {
    let oh = dexfarm::labels::one_hot(&[0, 1, 5, 3]);
    assert_eq!(oh.len(), 4);
    for (row, c) in oh.iter().zip([0usize, 1, 5, 3]) {
        assert_eq!(row.iter().sum::<f32>(), 1.0);
        assert_eq!(row[c], 1.0);
    }
}
