//! Grasp detection from contact maps: for one object per built-in category and both hands,
//! synthesize grasps (2000 annealing steps, no Q1), keep the valid-penetration ones (≤ 1 mm)
//! that touch with two fingers or more, detect a grasp from each one's own Ω and print how
//! close it lands, per hand and per grasp type of the synthesized grasp.
//! `cargo bench --bench detect [-- GRASPS_PER_OBJECT [TYPE=WEIGHT ...]]` (default 4 grasps,
//! plain synthesis; e.g. `-- 4 power=1` asks type-aware synthesis for power grasps).
//! `DETECT_FACING_COS`, `DETECT_JOINTS_FIRST`, `DETECT_W_PEN`, `DETECT_COVER_NORMAL_M` and
//! `DETECT_COVER_TANGENT_M` set those detection settings,
//! `DETECT_PALM=1` gives the detector each grasp's palm contact map besides Ω;
//! `DETECT_VERBOSE=1` prints every detection with probes of the cost landscape around the grasp
//! that made the map: the cost there, the fit from its wrist with the joints at the open pose,
//! from that wrist moved 2 cm along its x axis or turned 15° about its y axis, and the nearest
//! of the detector's starts.
use std::time::Instant;

use dexfarm::assets::object_db::{prepare_all, ObjectDbSettings};
use dexfarm::grasp::detect::{DetectSettings, Detector};
use dexfarm::grasp::energy::GraspEnergy;
use dexfarm::grasp::sdf::ObjectSdf;
use dexfarm::grasp::synth::{synthesize, SynthSettings};
use dexfarm::hand::builtin;
use dexfarm::labels::{fingers_in_map, grasp_type, GraspType};

/// One detection: (hand, type of the synthesized grasp, wrist error m, rotation error °, same
/// fingers, map IoU, coverage RMS m, time ms).
type Row = (&'static str, GraspType, f64, f64, bool, f64, f64, f64);

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let per_object: u32 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(4);
    let type_mix: Vec<(GraspType, f64)> = args
        .iter()
        .filter_map(|a| a.split_once('='))
        .map(|(t, w)| {
            let t = GraspType::requestable(t).unwrap_or_else(|| panic!("unknown grasp type {t:?}"));
            (t, w.parse().expect("weight"))
        })
        .collect();
    let objs = prepare_all(&ObjectDbSettings { per_category: 1, ..Default::default() }, None, &|| {}).objects;
    let verbose = std::env::var_os("DETECT_VERBOSE").is_some();
    // give the detector the grasp's palm contact map too
    let use_palm = std::env::var_os("DETECT_PALM").is_some();
    // detection settings other than the defaults, for experiments
    let env = |k: &str| std::env::var(k).ok().map(|v| v.parse::<f64>().unwrap_or_else(|_| panic!("{k}: not a number")));
    let d = DetectSettings::default();
    let settings = DetectSettings { facing_cos: env("DETECT_FACING_COS"), joints_first_iterations: env("DETECT_JOINTS_FIRST").map_or(0, |v| v as usize), w_pen: env("DETECT_W_PEN").unwrap_or(d.w_pen), cover_normal_m: env("DETECT_COVER_NORMAL_M").unwrap_or(d.cover_normal_m), cover_tangent_m: env("DETECT_COVER_TANGENT_M").unwrap_or(d.cover_tangent_m), ..d };
    let mut rows: Vec<Row> = Vec::new();
    for hname in builtin::names() {
        let hand = builtin::load(hname).expect("hand");
        for o in &objs {
            let sdf = ObjectSdf::new(o);
            let synth = SynthSettings { iterations: 2000, q1: None, seed: 5, type_mix: type_mix.clone(), ..Default::default() };
            let grasps = synthesize(o, &hand, &synth, per_object);
            let det = Detector::new(o, &hand, &sdf, DetectSettings { label: SynthSettings { q1: None, ..Default::default() }, ..settings.clone() });
            let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, synth.weights);
            for g in grasps.iter().filter(|g| g.max_penetration_m <= 0.001 && fingers_in_map(&g.contact_semantic).count_ones() >= 2) {
                let t0 = Instant::now();
                let palm_map = use_palm.then_some(&g.palm_map[..]);
                let Ok(d) = det.detect_with_palm(&mut energy, &g.contact_semantic, palm_map, g.index, None) else { continue };
                let ms = t0.elapsed().as_secs_f64() * 1e3;
                let dt = (d.grasp.object_from_wrist.translation.vector - g.object_from_wrist.translation.vector).norm();
                let dr = d.grasp.object_from_wrist.rotation.angle_to(&g.object_from_wrist.rotation).to_degrees();
                let fingers = fingers_in_map(&g.contact_semantic);
                let s = fingers_in_map(&d.grasp.contact_semantic) == fingers;
                let palm = g.palm_map.iter().any(|&p| p);
                let t = grasp_type(fingers, palm);
                if verbose {
                    // the detector's cost at the grasp that made the map (no iterations)
                    let probe = Detector::new(o, &hand, &sdf, DetectSettings { iterations: 0, screen_iterations: 0, label: SynthSettings { q1: None, ..Default::default() }, ..settings.clone() });
                    let own = probe.detect_from(&mut energy, &g.contact_semantic, g.index, Some(vec![(g.object_from_wrist, g.q.clone())])).expect("detects");
                    // refined from the true wrist with the joints at the open pose
                    // (mm, °) from the grasp that made the map
                    let err = |w: &dexfarm::math::Pose| ((w.translation.vector - g.object_from_wrist.translation.vector).norm() * 1e3, w.rotation.angle_to(&g.object_from_wrist.rotation).to_degrees());
                    let open = det.detect_from(&mut energy, &g.contact_semantic, g.index, Some(vec![(g.object_from_wrist, hand.open_pose.clone())])).expect("detects");
                    let (e2_mm, r2) = err(&open.grasp.object_from_wrist);
                    let best_start = det.start_poses(&g.contact_semantic).iter().map(|(w, _)| err(w)).min_by(|a, b| (a.0 / 10.0 + a.1 / 10.0).total_cmp(&(b.0 / 10.0 + b.1 / 10.0))).unwrap_or((f64::NAN, f64::NAN));
                    // the basin: the true wrist moved 2 cm sideways or turned 15°, open joints
                    let side = g.object_from_wrist.rotation * dexfarm::math::V3::x() * 0.02;
                    let moved = dexfarm::math::Pose::from_parts(dexfarm::math::Translation3::from(g.object_from_wrist.translation.vector + side), g.object_from_wrist.rotation);
                    let turn = dexfarm::math::UnitQuaternion::from_axis_angle(&dexfarm::math::V3::y_axis(), 15f64.to_radians());
                    let turned = dexfarm::math::Pose::from_parts(g.object_from_wrist.translation, g.object_from_wrist.rotation * turn);
                    let fits: Vec<_> = [moved, turned].iter().map(|w| det.detect_from(&mut energy, &g.contact_semantic, g.index, Some(vec![(*w, hand.open_pose.clone())])).expect("detects")).collect();
                    let basin: Vec<(f64, f64)> = fits.iter().map(|f| err(&f.grasp.object_from_wrist)).collect();
                    println!("  best start {:.1} mm {:.1}°; from 2 cm aside {:.1} mm {:.1}°; from 15° turned {:.1} mm {:.1}°", best_start.0, best_start.1, basin[0].0, basin[0].1, basin[1].0, basin[1].1);
                    // the synthesis energy (its own weights, contacts chosen by the detector) at
                    // the grasp that made the map and at the fit from 2 cm aside
                    println!("  synthesis energy: at the grasp {:.4}, the fit from 2 cm aside {:.4} (map IoU {:.2}, max penetration {:.1} mm)", own.grasp.energy, fits[0].grasp.energy, fits[0].map_iou, fits[0].grasp.max_penetration_m * 1e3);
                    println!("{hname} {} #{}: {} fingers {fingers:05b} palm {palm}: {:.1} mm {dr:.1}° IoU {:.2} cost {:.2e} (at the truth {:.2e}; from the true wrist, open joints: {e2_mm:.1} mm {r2:.1}° IoU {:.2} cost {:.2e})", o.entry.name, g.index, t.name(), dt * 1e3, d.map_iou, d.cost, own.cost, open.map_iou, open.cost);
                }
                rows.push((hname, t, dt, dr, s, d.map_iou, d.coverage_rms_m, ms));
            }
        }
    }
    println!("| hand | grasp type | maps | recovered (1 cm, 10°, same fingers) | same fingers | median wrist error | median rotation error | median map IoU | median coverage RMS | median time per map |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for hname in builtin::names() {
        let types: Vec<Option<GraspType>> = std::iter::once(None).chain(GraspType::ALL.into_iter().map(Some)).collect();
        for t in types {
            let sel: Vec<_> = rows.iter().filter(|r| r.0 == hname && t.is_none_or(|t| r.1 == t)).collect();
            if sel.is_empty() {
                continue;
            }
            let n = sel.len();
            let same = sel.iter().filter(|r| r.4).count();
            let rec = sel.iter().filter(|r| r.4 && r.2 < 0.01 && r.3 < 10.0).count();
            let med = |f: &dyn Fn(&&Row) -> f64| median(sel.iter().map(f).collect());
            println!(
                "| {hname} | {} | {n} | {rec} ({:.0} %) | {same} ({:.0} %) | {:.1} mm | {:.1}° | {:.2} | {:.1} mm | {:.0} ms |",
                t.map_or("all", |t| t.name()),
                100.0 * rec as f64 / n as f64,
                100.0 * same as f64 / n as f64,
                med(&|r| r.2 * 1e3),
                med(&|r| r.3),
                med(&|r| r.5),
                med(&|r| r.6 * 1e3),
                med(&|r| r.7)
            );
        }
    }
}
