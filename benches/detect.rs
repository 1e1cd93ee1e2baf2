//! Grasp detection from contact maps: for one object per built-in category and both hands,
//! synthesize grasps (2000 annealing steps, no Q1), keep the valid-penetration ones (≤ 1 mm)
//! that touch with two fingers or more, detect a grasp from each one's own Ω and print how
//! close it lands. `cargo bench --bench detect [-- GRASPS_PER_OBJECT]` (default 4).
use std::time::Instant;

use dexfarm::assets::object_db::{prepare_all, ObjectDbSettings};
use dexfarm::grasp::detect::{DetectSettings, Detector};
use dexfarm::grasp::energy::GraspEnergy;
use dexfarm::grasp::sdf::ObjectSdf;
use dexfarm::grasp::synth::{synthesize, SynthSettings};
use dexfarm::hand::builtin;
use dexfarm::labels::fingers_in_map;

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let per_object: u32 = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(4);
    let objs = prepare_all(&ObjectDbSettings { per_category: 1, ..Default::default() }, None, &|| {}).objects;
    println!("| hand | maps | recovered (1 cm, 10°, same fingers) | same fingers | median wrist error | median rotation error | median map IoU | median coverage RMS | median time per map |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for hname in builtin::names() {
        let hand = builtin::load(hname).expect("hand");
        let (mut n, mut rec, mut same) = (0usize, 0usize, 0usize);
        let (mut dts, mut drs, mut ious, mut covs, mut ms) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for o in &objs {
            let sdf = ObjectSdf::new(o);
            let synth = SynthSettings { iterations: 2000, q1: None, seed: 5, ..Default::default() };
            let grasps = synthesize(o, &hand, &synth, per_object);
            let det = Detector::new(o, &hand, &sdf, DetectSettings { label: SynthSettings { q1: None, ..Default::default() }, ..Default::default() });
            let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, synth.weights);
            for g in grasps.iter().filter(|g| g.max_penetration_m <= 0.001 && fingers_in_map(&g.contact_semantic).count_ones() >= 2) {
                let t0 = Instant::now();
                let Ok(d) = det.detect(&mut energy, &g.contact_semantic, g.index) else { continue };
                ms.push(t0.elapsed().as_secs_f64() * 1e3);
                let dt = (d.grasp.object_from_wrist.translation.vector - g.object_from_wrist.translation.vector).norm();
                let dr = d.grasp.object_from_wrist.rotation.angle_to(&g.object_from_wrist.rotation).to_degrees();
                let s = fingers_in_map(&d.grasp.contact_semantic) == fingers_in_map(&g.contact_semantic);
                n += 1;
                same += usize::from(s);
                rec += usize::from(s && dt < 0.01 && dr < 10.0);
                dts.push(dt * 1e3);
                drs.push(dr);
                ious.push(d.map_iou);
                covs.push(d.coverage_rms_m * 1e3);
            }
        }
        println!(
            "| {hname} | {n} | {rec} ({:.0} %) | {same} ({:.0} %) | {:.1} mm | {:.1}° | {:.2} | {:.1} mm | {:.0} ms |",
            100.0 * rec as f64 / n.max(1) as f64,
            100.0 * same as f64 / n.max(1) as f64,
            median(dts),
            median(drs),
            median(ious),
            median(covs),
            median(ms)
        );
    }
}
