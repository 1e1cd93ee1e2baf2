//! Probe of issue #9's recovery (not the detector): how wide is the basin of the map IoU around
//! the grasp that made a map? Every grasp of the detect bench's set (one object per built-in
//! category, 2000 annealing steps, no Q1, ≤ 1 mm deep, two fingers or more) is moved `--offset-m`
//! along its wrist x axis, with its own joints (`--open`: the open pose), and a pattern
//! search climbs the IoU of its Ω against the true Ω (less 100 × the penetration beyond 1 mm):
//! ±4 mm, ±4° and ±0.08 rad per coordinate (wrist frame, then each joint), halved when a sweep
//! finds nothing better, down to 0.5 mm. No refit by the detector's cost. `--coarse`
//! climbs first with τ = contact threshold = 15 mm against the true Ω dilated by 10 mm, then
//! 10 mm against 5 mm, then the map's own 5 mm. Prints how many climbs end within 1 cm and 10°, and within 1 mm and 1°.
//! `cargo run --release --example detect_climb -- [--grasps-per-object 2] [--offset-m 0.02]`.
use clap::Parser;
use dexfarm::assets::object_db::{ObjectDbSettings, prepare_all};
use dexfarm::grasp::energy::{GraspEnergy, x_from_pose};
use dexfarm::grasp::sdf::ObjectSdf;
use dexfarm::grasp::synth::{SynthSettings, synthesize};
use dexfarm::hand::builtin;
use dexfarm::labels::{LabelledHandPoints, MapSettings, contact_semantic_map, fingers_in_map, map_iou};
use dexfarm::math::{P3, Pose, Translation3, UnitQuaternion, V3};

/// Ω with every unlabelled object point within `r` of a labelled one given the nearest one's class.
fn dilate(points: &[P3], omega: &[u8], r: f64) -> Vec<u8> {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if omega[i] != 0 {
                return omega[i];
            }
            let mut best = (r, 0u8);
            for (j, q) in points.iter().enumerate() {
                if omega[j] != 0 {
                    let d = (p - q).norm();
                    if d < best.0 {
                        best = (d, omega[j]);
                    }
                }
            }
            best.1
        })
        .collect()
}

/// How wide the basin of the map IoU is around the grasp that made a map.
#[derive(Parser, Debug)]
#[command(name = "detect_climb")]
struct Args {
    /// Grasps synthesized per object and hand.
    #[arg(long, default_value_t = 2)]
    grasps_per_object: u32,
    /// How far each grasp's wrist is moved along its x axis before the climb, m.
    #[arg(long, default_value_t = 0.02)]
    offset_m: f64,
    /// Start the climb with the joints at the open pose instead of the grasp's own.
    #[arg(long)]
    open: bool,
    /// Climb first with coarse maps (τ = contact threshold = 15 mm against the true Ω dilated by
    /// 10 mm, then 10 mm against 5 mm), then the map's own 5 mm.
    #[arg(long)]
    coarse: bool,
    /// Print every climb.
    #[arg(long)]
    verbose: bool,
}

fn main() {
    let args = Args::parse();
    let per_object = args.grasps_per_object;
    let offset = args.offset_m;
    let keep_joints = !args.open;
    let objs = prepare_all(
        &ObjectDbSettings {
            per_category: 1,
            ..Default::default()
        },
        None,
        &|| {},
    )
    .objects;
    for hname in builtin::names() {
        let hand = builtin::load(hname).expect("hand");
        let sp = &hand.surface_points;
        let classes: Vec<u8> = sp.iter().map(|h| h.class).collect();
        let palms: Vec<bool> = sp.iter().map(|h| h.palm).collect();
        let (lo, hi) = hand.tree.limits();
        let (mut n, mut rec, mut closer, mut exact) = (0, 0, 0, 0);
        let mut errs = Vec::new();
        for o in &objs {
            let sdf = ObjectSdf::new(o);
            let synth = SynthSettings {
                iterations: 2000,
                q1: None,
                seed: 5,
                ..Default::default()
            };
            let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, synth.weights);
            for g in synthesize(o, &hand, &synth, per_object)
                .iter()
                .filter(|g| g.max_penetration_m <= 0.001 && fingers_in_map(&g.contact_semantic).len() >= 2)
            {
                let fingers = fingers_in_map(&g.contact_semantic);
                let score =
                    |w: &Pose, q: &[f64], energy: &mut GraspEnergy, ms: &MapSettings, target: &[u8]| -> f64 {
                        let fk = hand.forward(q);
                        let pts: Vec<P3> = sp.iter().map(|h| w * (fk[h.link] * h.p_link)).collect();
                        let om = contact_semantic_map(
                            &o.cloud.points,
                            &o.cloud.normals,
                            &LabelledHandPoints {
                                points: &pts,
                                class: &classes,
                                palm: &palms,
                            },
                            ms,
                        )
                        .0;
                        energy.evaluate(&x_from_pose(w, q), &[], None);
                        map_iou(&om, target, fingers) - 100.0 * (energy.max_point_depth() - 0.001).max(0.0)
                    };
                // coarse to fine: (contact threshold = τ, target dilation), metres
                let stages: Vec<(f64, f64)> = if args.coarse {
                    vec![(0.015, 0.010), (0.010, 0.005), (0.005, 0.0)]
                } else {
                    vec![(0.005, 0.0)]
                };
                let w0 = g.object_from_wrist;
                let side = w0.rotation * V3::x() * offset;
                let mut w = Pose::from_parts(Translation3::from(w0.translation.vector + side), w0.rotation);
                let mut q = if keep_joints {
                    g.q.clone()
                } else {
                    hand.open_pose.clone()
                };
                let mut best = f64::NAN;
                for &(c, dil) in &stages {
                    let ms = MapSettings {
                        contact_threshold_m: c,
                        tau_m: c,
                        ..Default::default()
                    };
                    let target = if dil > 0.0 {
                        dilate(&o.cloud.points, &g.contact_semantic, dil)
                    } else {
                        g.contact_semantic.clone()
                    };
                    best = score(&w, &q, &mut energy, &ms, &target);
                    let (mut st, mut sr, mut sq) = (0.004, 4f64.to_radians(), 0.08);
                    while st > 0.0005 {
                        let mut improved = false;
                        for k in 0..(6 + q.len()) {
                            for sign in [-1.0, 1.0] {
                                let (mut w2, mut q2) = (w, q.clone());
                                if k < 3 {
                                    let mut d = V3::zeros();
                                    d[k] = sign * st;
                                    w2 = Pose::from_parts(
                                        Translation3::from(w.translation.vector + w.rotation * d),
                                        w.rotation,
                                    );
                                } else if k < 6 {
                                    let mut a = V3::zeros();
                                    a[k - 3] = sign * sr;
                                    w2 = Pose::from_parts(
                                        w.translation,
                                        w.rotation * UnitQuaternion::from_scaled_axis(a),
                                    );
                                } else {
                                    let j = k - 6;
                                    q2[j] = (q[j] + sign * sq).clamp(lo[j], hi[j]);
                                }
                                let s = score(&w2, &q2, &mut energy, &ms, &target);
                                if s > best + 1e-12 {
                                    best = s;
                                    w = w2;
                                    q = q2;
                                    improved = true;
                                }
                            }
                        }
                        if !improved {
                            st *= 0.5;
                            sr *= 0.5;
                            sq *= 0.5;
                        }
                    }
                }
                let dt = (w.translation.vector - w0.translation.vector).norm();
                let dr = w.rotation.angle_to(&w0.rotation).to_degrees();
                n += 1;
                rec += usize::from(dt < 0.01 && dr < 10.0);
                closer += usize::from(dt < offset);
                exact += usize::from(dt < 0.001 && dr < 1.0);
                errs.push(dt * 1e3);
                if args.verbose {
                    println!(
                        "  {} #{}: score {best:.2}, {:.1} mm {dr:.1}°",
                        o.entry.name,
                        g.index,
                        dt * 1e3
                    );
                }
            }
        }
        errs.sort_by(f64::total_cmp);
        println!(
            "{hname}: offset {:.0} mm, joints {}: {rec}/{n} within 1 cm and 10°, {exact} within 1 mm and 1°, {closer} closer than the start, median {:.1} mm",
            offset * 1e3,
            if keep_joints { "true" } else { "open" },
            errs.get(errs.len() / 2).copied().unwrap_or(f64::NAN)
        );
    }
}
