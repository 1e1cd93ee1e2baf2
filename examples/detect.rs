//! Grasp detection from contact maps, an experiment harness (not a timing bench): for one object
//! per built-in category and both hands, synthesize grasps (2000 annealing steps, no Q1), keep
//! the valid-penetration ones (≤ 1 mm) that touch with two fingers or more, detect a grasp from
//! each one's own Ω and print how close it lands, per hand and per grasp type of the
//! synthesized grasp (`docs/PIPELINE.md`).
//!
//! `cargo run --release --example detect -- [--grasps-per-object 4] [--types power=1] …`;
//! `--executed` measures issue #30's detection figures (maps of valid grasps, the detections'
//! validity by Q1 v2 and the approach);
//! `--help` lists the detection settings and experiments it can switch.
//!
//! (Over 600 lines: an experiment harness: each measurement of `docs/bench.md`'s detection sections
//! is a flag of this one program.)
use std::time::Instant;

use clap::Parser;

use dexfarm::assets::object_db::{ObjectDbSettings, prepare_all};
use dexfarm::detect::{DetectSettings, Detector, MapQuery, Starts};
use dexfarm::grasp::energy::GraspEnergy;
use dexfarm::grasp::sdf::ObjectSdf;
use dexfarm::grasp::synth::{SynthSettings, synthesize};
use dexfarm::hand::builtin;
use dexfarm::labels::{GraspType, fingers_in_map, grasp_type};

/// One detection: (hand, type of the synthesized grasp, wrist error m, rotation error °, same
/// fingers, map IoU, coverage RMS m, time ms, valid: None without `--executed`, the map's
/// fingers each within 1 cm of its patch: `dexfarm::labels::fingers_on_patches`).
type Row = (
    &'static str,
    GraspType,
    f64,
    f64,
    bool,
    f64,
    f64,
    f64,
    Option<bool>,
    bool,
);

/// Distance (m) and rotation angle (°) between two wrist poses.
fn wrist_error(a: &dexfarm::math::Pose, b: &dexfarm::math::Pose) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation).to_degrees(),
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Detection from each synthesized grasp's own map: how close the detected grasp lands.
#[derive(Parser, Debug)]
#[command(name = "detect")]
struct Args {
    /// Grasps synthesized per object and hand.
    #[arg(long, default_value_t = 4)]
    grasps_per_object: u32,
    /// Type-aware synthesis: TYPE=WEIGHT, repeatable (pinch, tripod, precision, power, lateral);
    /// default plain synthesis.
    #[arg(long = "types", value_parser = parse_type)]
    types: Vec<(GraspType, f64)>,
    /// Detection setting `facing_cos` (coverage matches only finger points facing the patch).
    #[arg(long)]
    facing_cos: Option<f64>,
    /// Detection setting `joints_first_iterations`.
    #[arg(long, default_value_t = 0)]
    joints_first: usize,
    /// Detection setting `w_pen` [default: the detector's].
    #[arg(long)]
    w_pen: Option<f64>,
    /// Detection setting `cover_normal_m`, m [default: the detector's].
    #[arg(long)]
    cover_normal_m: Option<f64>,
    /// Detection setting `cover_tangent_m`, m [default: the detector's].
    #[arg(long)]
    cover_tangent_m: Option<f64>,
    /// Give the detector each grasp's palm contact map besides Ω.
    #[arg(long)]
    palm: bool,
    /// Print every detection with probes of the cost landscape around the grasp that made the
    /// map: the cost there, the fit from its wrist with the joints at the open pose, from that
    /// wrist moved 2 cm along its x axis or turned 15° about its y axis, and the nearest of the
    /// detector's starts.
    #[arg(long)]
    verbose: bool,
    /// Experiment (with --verbose): also print the map IoU of the grasp with its wrist moved
    /// 1 cm or turned 10° and its joints re-solved to keep the touching hand points in place.
    #[arg(long)]
    compensate: bool,
    /// Experiment: follow each detection by K random wrist hops, each refitted, kept when the
    /// map IoU less a penetration penalty rises.
    #[arg(long, value_name = "K")]
    hops: Option<usize>,
    /// σ of a hop's translation, m.
    #[arg(long, default_value_t = 0.006)]
    hop_m: f64,
    /// σ of a hop's rotation, degrees.
    #[arg(long, default_value_t = 6.0)]
    hop_deg: f64,
    /// Iterations of a hop's refit.
    #[arg(long, default_value_t = 30)]
    hop_iterations: usize,
    /// Experiment: start detection from the true wrist moved 2 cm along its x axis, open joints.
    #[arg(long)]
    start_aside: bool,
    /// Start from the K best-aligned grasps of a wrist prior made of --prior-grasps synthesized
    /// grasps of every other object.
    #[arg(long, value_name = "K")]
    prior: Option<usize>,
    /// Grasps per object synthesized for the prior.
    #[arg(long, default_value_t = 12)]
    prior_grasps: u32,
    /// Add a farm dataset's valid grasps of the hand to the prior (those of the map's object
    /// left out).
    #[arg(long, value_name = "DIR")]
    prior_data: Option<std::path::PathBuf>,
    /// Make the prior of the map's own object's grasps only (synthesized with another seed).
    #[arg(long)]
    prior_self: bool,
    /// Add the detector's own starts to the prior's.
    #[arg(long)]
    prior_plus: bool,
    /// Fit each start alone and keep the highest map IoU.
    #[arg(long)]
    pick_iou: bool,
    /// Fit each start alone and keep the lowest synthesis energy.
    #[arg(long)]
    pick_energy: bool,
    /// Issue #30's detection figures: maps only from valid grasps (synthesized with Q1 v2: Q1 ≥
    /// 0.5, penetration and self-overlap ≤ 1 mm, a clear approach), and every detected grasp
    /// labelled the same way; the table adds the valid fraction of the detections.
    #[arg(long)]
    executed: bool,
    /// Detection setting `polish` off (the synthesis' penetration polish on every finished fit).
    #[arg(long)]
    no_polish: bool,
    /// Detection setting `w_self` (the self-collision residual's weight; 0 switches it off)
    /// [default: the detector's].
    #[arg(long)]
    w_self: Option<f64>,
    /// Detection setting `finish` (starts run to the end) [default: the detector's].
    #[arg(long)]
    finish: Option<usize>,
    /// Detection setting `prefer_executable` off: the lowest cost alone picks the fit.
    #[arg(long)]
    by_cost: bool,
    /// Detection setting `executable_by_epsilon`: of the executable fits, the largest ε wins.
    #[arg(long)]
    by_epsilon: bool,
    /// Detection setting `refine_steps` (descent on the synthesis energy from each fit).
    #[arg(long, default_value_t = 0)]
    refine: usize,
    /// Detection setting `refine_step`.
    #[arg(long)]
    refine_step: Option<f64>,
}

fn parse_type(s: &str) -> Result<(GraspType, f64), String> {
    let (t, w) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?} is not TYPE=WEIGHT"))?;
    let t = GraspType::requestable(t).ok_or_else(|| format!("unknown grasp type {t:?}"))?;
    Ok((
        t,
        w.parse()
            .map_err(|_| format!("weight of {s:?} is not a number"))?,
    ))
}

fn main() {
    let args = Args::parse();
    let per_object = args.grasps_per_object;
    let type_mix = args.types.clone();
    let objs = prepare_all(
        &ObjectDbSettings {
            per_category: 1,
            ..Default::default()
        },
        None,
        &|| {},
    )
    .objects;
    let verbose = args.verbose;
    let use_palm = args.palm;
    let d = DetectSettings::default();
    let settings = DetectSettings {
        facing_cos: args.facing_cos,
        joints_first_iterations: args.joints_first,
        w_pen: args.w_pen.unwrap_or(d.w_pen),
        cover_normal_m: args.cover_normal_m.unwrap_or(d.cover_normal_m),
        cover_tangent_m: args.cover_tangent_m.unwrap_or(d.cover_tangent_m),
        polish: d.polish && !args.no_polish,
        w_self: args.w_self.unwrap_or(d.w_self),
        finish: args.finish.unwrap_or(d.finish),
        prefer_executable: d.prefer_executable && !args.by_cost,
        executable_by_epsilon: args.by_epsilon,
        refine_steps: args.refine,
        refine_step: args.refine_step.unwrap_or(d.refine_step),
        ..d
    };
    let mut rows: Vec<Row> = Vec::new();
    // with --executed, per detection: (hand, penetration > 1 mm, self-overlap > 1 mm, approach
    // not clear, Q1 v2 < 0.5)
    let mut why: Vec<(&'static str, [bool; 4])> = Vec::new();
    let prior_k = args.prior;
    let prior_per_object = args.prior_grasps;
    let own_only = args.prior_self;
    let hops = args.hops;
    // fit every start on its own and keep the highest map IoU, or the lowest synthesis energy
    let by_energy = args.pick_energy;
    let pick_each = by_energy || args.pick_iou;
    for hname in builtin::names() {
        let hand = builtin::load(hname).expect("hand");
        let hand_fingers: dexfarm::labels::FingerSet = hand.surface_points.iter().map(|h| h.class).collect();
        // per object: (object index, its prior grasps' maps, wrists and joints), another seed
        let known: Vec<(usize, dexfarm::grasp::synth::Grasp)> = if prior_k.is_some() {
            objs.iter()
                .enumerate()
                .flat_map(|(oi, o)| {
                    synthesize(
                        o,
                        &hand,
                        &SynthSettings {
                            iterations: 2000,
                            q1: None,
                            seed: 11,
                            type_mix: type_mix.clone(),
                            ..Default::default()
                        },
                        prior_per_object,
                    )
                    .into_iter()
                    .filter(|g| g.max_penetration_m <= 0.001)
                    .map(move |g| (oi, g))
                })
                .collect()
        } else {
            Vec::new()
        };
        // --prior-data DIR: the valid grasps of this hand in a farm dataset join the prior
        // (those of an object with the query object's id are left out)
        let from_data = args
            .prior_data
            .as_ref()
            .map_or_else(dexfarm::detect::WristPrior::default, |d| {
                let ds = dexfarm::dataset::Dataset::open(d).expect("--prior-data: a farm dataset");
                let p = dexfarm::detect::WristPrior::from_known(
                    ds.valid_maps(hname, &|_| true)
                        .expect("the dataset's grasps")
                        .known_grasps(),
                );
                println!(
                    "{hname}: {} valid grasps of {} in the prior",
                    p.entries.len(),
                    ds.dir.display()
                );
                p
            });
        for (oi, o) in objs.iter().enumerate() {
            // leave this object out: the prior knows only grasps of the other objects (with
            // --prior-self, only this object's own grasps, synthesized with another seed)
            let mut prior = dexfarm::detect::WristPrior::default();
            for (k, g) in known.iter().filter(|(k, _)| (*k == oi) == own_only) {
                prior.add(
                    &objs[*k].cloud.points,
                    &objs[*k].cloud.normals,
                    &g.contact_semantic,
                    &g.object_from_wrist,
                    &g.q,
                );
            }
            prior.entries.extend(
                from_data
                    .entries
                    .iter()
                    .filter(|e| e.object_id.as_deref() != Some(o.entry.name.as_str()))
                    .cloned(),
            );
            let sdf = ObjectSdf::new(o);
            // with --executed, Q1 v2 labels the synthesized grasps and the detected ones
            let q1 = if args.executed {
                SynthSettings::default().q1
            } else {
                None
            };
            let synth = SynthSettings {
                iterations: 2000,
                q1,
                seed: 5,
                type_mix: type_mix.clone(),
                ..Default::default()
            };
            let grasps = synthesize(o, &hand, &synth, per_object);
            let det = Detector::new(
                o,
                &hand,
                &sdf,
                DetectSettings {
                    label: SynthSettings {
                        q1,
                        ..Default::default()
                    },
                    ..settings.clone()
                },
            );
            let mut energy = GraspEnergy::new(&hand, &sdf, &o.cloud.points, synth.weights);
            let hop_det = hops.map(|_| hopper(o, &hand, &sdf, &settings, args.hop_iterations));
            for g in grasps.iter().filter(|g| {
                g.max_penetration_m <= 0.001
                    && fingers_in_map(&g.contact_semantic).len() >= 2
                    && (!args.executed || g.valid)
            }) {
                let t0 = Instant::now();
                let palm_map = use_palm.then_some(&g.palm_map[..]);
                // experiment: start from the true wrist moved 2 cm along its x axis, open joints
                let aside = args.start_aside.then(|| {
                    let side = g.object_from_wrist.rotation * dexfarm::math::V3::x() * 0.02;
                    vec![(
                        dexfarm::math::Pose::from_parts(
                            dexfarm::math::Translation3::from(g.object_from_wrist.translation.vector + side),
                            g.object_from_wrist.rotation,
                        ),
                        hand.open_pose.clone(),
                    )]
                });
                let from_prior = prior_k.map(|k| {
                    let st = prior.starts(
                        &o.cloud.points,
                        &o.cloud.normals,
                        &g.contact_semantic,
                        hand_fingers,
                        k,
                    );
                    if verbose {
                        let e: Vec<String> = st
                            .iter()
                            .take(4)
                            .map(|(w, _, rms)| {
                                let (dt, dr) = wrist_error(w, &g.object_from_wrist);
                                format!("{:.0} mm {dr:.0}° (rms {:.1} mm)", dt * 1e3, rms * 1e3)
                            })
                            .collect();
                        let near = st
                            .iter()
                            .filter(|(w, ..)| {
                                let (dt, dr) = wrist_error(w, &g.object_from_wrist);
                                dt < 0.01 && dr < 10.0
                            })
                            .count();
                        println!(
                            "  prior starts ({} of {} known grasps, {near} within 1 cm and 10°): {}",
                            st.len(),
                            prior.entries.len(),
                            e.join(", ")
                        );
                    }
                    let mut v: Vec<_> = st.into_iter().map(|(w, q, _)| (w, q)).collect();
                    if args.prior_plus {
                        v.extend(det.start_poses(&g.contact_semantic));
                    }
                    v
                });
                let starts = aside.or(from_prior.filter(|v| !v.is_empty()));
                let d = if pick_each && starts.is_some() {
                    let fits: Vec<_> = starts
                        .unwrap_or_default()
                        .into_iter()
                        .filter_map(|st| {
                            det.detect(
                                &mut energy,
                                &MapQuery {
                                    palm: palm_map,
                                    ..MapQuery::new(&g.contact_semantic, g.index)
                                        .with_starts(Starts::Given(vec![st]))
                                },
                            )
                            .ok()
                        })
                        .collect();
                    let Some(d) = fits.into_iter().reduce(|a, b| {
                        if (by_energy && b.grasp.energy < a.grasp.energy)
                            || (!by_energy && b.map_iou > a.map_iou)
                        {
                            b
                        } else {
                            a
                        }
                    }) else {
                        continue;
                    };
                    d
                } else {
                    let Ok(d) = det.detect(
                        &mut energy,
                        &MapQuery {
                            palm: palm_map,
                            ..MapQuery::new(&g.contact_semantic, g.index)
                                .with_starts(starts.map_or(Starts::Patches, Starts::Given))
                        },
                    ) else {
                        continue;
                    };
                    d
                };
                // experiment: hill-climb on the map IoU by random wrist hops, each refit
                let d = match (hops, &hop_det) {
                    (Some(k), Some(h)) => hop(
                        h,
                        &mut energy,
                        &g.contact_semantic,
                        g.index,
                        d,
                        k,
                        (args.hop_m, args.hop_deg.to_radians()),
                    ),
                    _ => d,
                };
                let ms = t0.elapsed().as_secs_f64() * 1e3;
                let (dt, dr) = wrist_error(&d.grasp.object_from_wrist, &g.object_from_wrist);
                let fingers = fingers_in_map(&g.contact_semantic);
                let s = fingers_in_map(&d.grasp.contact_semantic) == fingers;
                let palm = g.palm_map.iter().any(|&p| p);
                let t = grasp_type(fingers, palm);
                if verbose {
                    // the detector's cost at the grasp that made the map (no iterations)
                    let probe = Detector::new(
                        o,
                        &hand,
                        &sdf,
                        DetectSettings {
                            iterations: 0,
                            screen_iterations: 0,
                            label: SynthSettings {
                                q1: None,
                                ..Default::default()
                            },
                            ..settings.clone()
                        },
                    );
                    let own = probe
                        .detect(
                            &mut energy,
                            &MapQuery::new(&g.contact_semantic, g.index)
                                .with_starts(Starts::Given(vec![(g.object_from_wrist, g.q.clone())])),
                        )
                        .expect("detects");
                    // refined from the true wrist with the joints at the open pose
                    // (mm, °) from the grasp that made the map
                    let err = |w: &dexfarm::math::Pose| {
                        let (dt, dr) = wrist_error(w, &g.object_from_wrist);
                        (dt * 1e3, dr)
                    };
                    let open = det
                        .detect(
                            &mut energy,
                            &MapQuery::new(&g.contact_semantic, g.index).with_starts(Starts::Given(vec![(
                                g.object_from_wrist,
                                hand.open_pose.clone(),
                            )])),
                        )
                        .expect("detects");
                    let (e2_mm, r2) = err(&open.grasp.object_from_wrist);
                    let best_start = det
                        .start_poses(&g.contact_semantic)
                        .iter()
                        .map(|(w, _)| err(w))
                        .min_by(|a, b| (a.0 / 10.0 + a.1 / 10.0).total_cmp(&(b.0 / 10.0 + b.1 / 10.0)))
                        .unwrap_or((f64::NAN, f64::NAN));
                    // the basin: the true wrist moved 2 cm sideways or turned 15°, open joints
                    let side = g.object_from_wrist.rotation * dexfarm::math::V3::x() * 0.02;
                    let moved = dexfarm::math::Pose::from_parts(
                        dexfarm::math::Translation3::from(g.object_from_wrist.translation.vector + side),
                        g.object_from_wrist.rotation,
                    );
                    let turn = dexfarm::math::UnitQuaternion::from_axis_angle(
                        &dexfarm::math::V3::y_axis(),
                        15f64.to_radians(),
                    );
                    let turned = dexfarm::math::Pose::from_parts(
                        g.object_from_wrist.translation,
                        g.object_from_wrist.rotation * turn,
                    );
                    let fits: Vec<_> = [moved, turned]
                        .iter()
                        .map(|w| {
                            det.detect(
                                &mut energy,
                                &MapQuery::new(&g.contact_semantic, g.index)
                                    .with_starts(Starts::Given(vec![(*w, hand.open_pose.clone())])),
                            )
                            .expect("detects")
                        })
                        .collect();
                    let basin: Vec<(f64, f64)> =
                        fits.iter().map(|f| err(&f.grasp.object_from_wrist)).collect();
                    println!(
                        "  best start {:.1} mm {:.1}°; from 2 cm aside {:.1} mm {:.1}°; from 15° turned {:.1} mm {:.1}°",
                        best_start.0, best_start.1, basin[0].0, basin[0].1, basin[1].0, basin[1].1
                    );
                    // the synthesis energy (its own weights, contacts chosen by the detector) at
                    // the grasp that made the map and at the fit from 2 cm aside
                    println!(
                        "  synthesis energy: at the grasp {:.4}, the fit from 2 cm aside {:.4} (map IoU {:.2}, max penetration {:.1} mm)",
                        own.grasp.energy,
                        fits[0].grasp.energy,
                        fits[0].map_iou,
                        fits[0].grasp.max_penetration_m * 1e3
                    );
                    if args.compensate {
                        let (best, all) = compensated_iou(&hand, &sdf, o, g);
                        println!(
                            "  compensated wrist moves (1 cm along ±x, ±y, ±z; 10° about ±x, ±y, ±z): best map IoU {best:.2}; all {all:?}"
                        );
                    }
                    println!(
                        "{hname} {} #{}: {} fingers {fingers:05b} palm {palm}: {:.1} mm {dr:.1}° IoU {:.2} cost {:.2e} (at the truth {:.2e}; from the true wrist, open joints: {e2_mm:.1} mm {r2:.1}° IoU {:.2} cost {:.2e})",
                        o.entry.name,
                        g.index,
                        t.name(),
                        dt * 1e3,
                        d.map_iou,
                        d.cost,
                        own.cost,
                        open.map_iou,
                        open.cost
                    );
                }
                rows.push((
                    hname,
                    t,
                    dt,
                    dr,
                    s,
                    d.map_iou,
                    d.coverage_rms_m,
                    ms,
                    args.executed.then_some(d.grasp.valid),
                    dexfarm::labels::fingers_on_patches(
                        &o.cloud.points,
                        &g.contact_semantic,
                        &d.grasp.contact_semantic,
                        0.01,
                    ),
                ));
                if args.executed {
                    let q1 = d.grasp.q1.map_or(0.0, |r| r.q1);
                    why.push((
                        hname,
                        [
                            d.grasp.max_penetration_m > synth.valid_max_penetration_m,
                            d.grasp.self_penetration_m > synth.valid_max_self_penetration_m,
                            !d.grasp.approach.clear,
                            q1 < 0.5,
                        ],
                    ));
                }
            }
        }
    }
    println!(
        "| hand | grasp type | maps | recovered (1 cm, 10°, same fingers) | same fingers | same fingers, each within 1 cm of its patch | median wrist error | median rotation error | median map IoU | median coverage RMS | median time per map | valid (Q1 v2, clear approach) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for hname in builtin::names() {
        let types: Vec<Option<GraspType>> = std::iter::once(None)
            .chain(GraspType::ALL.into_iter().map(Some))
            .collect();
        for t in types {
            let sel: Vec<_> = rows
                .iter()
                .filter(|r| r.0 == hname && t.is_none_or(|t| r.1 == t))
                .collect();
            if sel.is_empty() {
                continue;
            }
            let n = sel.len();
            let same = sel.iter().filter(|r| r.4).count();
            let on = sel.iter().filter(|r| r.9).count();
            let rec = sel.iter().filter(|r| r.4 && r.2 < 0.01 && r.3 < 10.0).count();
            let med = |f: &dyn Fn(&&Row) -> f64| median(sel.iter().map(f).collect());
            let valid = if args.executed {
                let v = sel.iter().filter(|r| r.8 == Some(true)).count();
                format!("{v} ({:.0} %)", 100.0 * v as f64 / n as f64)
            } else {
                "– (`--executed`)".into()
            };
            println!(
                "| {hname} | {} | {n} | {rec} ({:.0} %) | {same} ({:.0} %) | {on} ({:.0} %) | {:.1} mm | {:.1}° | {:.2} | {:.1} mm | {:.0} ms | {valid} |",
                t.map_or("all", |t| t.name()),
                100.0 * rec as f64 / n as f64,
                100.0 * same as f64 / n as f64,
                100.0 * on as f64 / n as f64,
                med(&|r| r.2 * 1e3),
                med(&|r| r.3),
                med(&|r| r.5),
                med(&|r| r.6 * 1e3),
                med(&|r| r.7)
            );
        }
    }
    print_why(&why);
}

/// With `--executed`: why the detections are not valid, per hand (each detection may fail
/// several rules).
fn print_why(why: &[(&'static str, [bool; 4])]) {
    if why.is_empty() {
        return;
    }
    println!();
    println!(
        "| hand | detections | penetration > 1 mm | self-overlap > 1 mm | approach not clear | Q1 v2 < 0.5 | valid |"
    );
    println!("|---|---|---|---|---|---|---|");
    for hname in builtin::names() {
        let sel: Vec<&[bool; 4]> = why.iter().filter(|w| w.0 == hname).map(|w| &w.1).collect();
        let count = |k: usize| sel.iter().filter(|f| f[k]).count();
        let valid = sel.iter().filter(|f| f.iter().all(|x| !x)).count();
        println!(
            "| {hname} | {} | {} | {} | {} | {} | {valid} |",
            sel.len(),
            count(0),
            count(1),
            count(2),
            count(3)
        );
    }
}

/// A detector for short refits from a given start (the hops).
fn hopper<'a>(
    o: &'a dexfarm::assets::object_db::PreparedObject,
    hand: &'a dexfarm::hand::HandModel,
    sdf: &'a ObjectSdf,
    s: &DetectSettings,
    it: usize,
) -> Detector<'a> {
    Detector::new(
        o,
        hand,
        sdf,
        DetectSettings {
            iterations: it,
            screen_iterations: it,
            finish: 1,
            joints_first_iterations: it / 2,
            label: SynthSettings {
                q1: None,
                ..Default::default()
            },
            ..s.clone()
        },
    )
}

/// Greedy hops: perturb the wrist (σ `st` m, `sr` rad), refit, keep when the score (map IoU
/// minus a penetration penalty) rises.
fn hop(
    det: &Detector,
    energy: &mut GraspEnergy,
    omega: &[u8],
    index: u32,
    mut best: dexfarm::detect::Detection,
    k: usize,
    (st, sr): (f64, f64),
) -> dexfarm::detect::Detection {
    use dexfarm::math::{Pose, Translation3, UnitQuaternion, V3};
    let score =
        |d: &dexfarm::detect::Detection| d.map_iou - 100.0 * (d.grasp.max_penetration_m - 0.001).max(0.0);
    let mut rng = dexfarm::rng::stream(7, dexfarm::rng::Stage::Learn, index as u64);
    let mut n = || dexfarm::rng::standard_normal(&mut rng);
    let mut s0 = score(&best);
    for _ in 0..k {
        let w = best.grasp.object_from_wrist;
        let dt = V3::new(n(), n(), n()) * st;
        let dr = UnitQuaternion::from_scaled_axis(V3::new(n(), n(), n()) * sr);
        let start = Pose::from_parts(Translation3::from(w.translation.vector + dt), dr * w.rotation);
        let Ok(d) = det.detect(
            energy,
            &MapQuery::new(omega, index).with_starts(Starts::Given(vec![(start, best.grasp.q.clone())])),
        ) else {
            continue;
        };
        let s = score(&d);
        if s > s0 {
            s0 = s;
            best = d;
        }
    }
    best
}

/// How much the map pins the wrist: the grasp's wrist moved 1 cm along ±x, ±y, ±z of the wrist
/// frame or turned 10° about those axes, the joints re-solved (Gauss–Newton, numeric Jacobian)
/// so that the hand points touching the object (SDF < 5 mm at the grasp) stay where they were;
/// the map IoU of each such compensated grasp against the grasp's own Ω. Returns the best and
/// all twelve.
fn compensated_iou(
    hand: &dexfarm::hand::HandModel,
    sdf: &ObjectSdf,
    o: &dexfarm::assets::object_db::PreparedObject,
    g: &dexfarm::grasp::synth::Grasp,
) -> (f64, Vec<f64>) {
    use dexfarm::labels::{LabelledHandPoints, MapSettings, contact_semantic_map};
    use dexfarm::math::{P3, Pose, Translation3, UnitQuaternion, V3};
    let sp = &hand.surface_points;
    let place = |w: &Pose, q: &[f64]| -> Vec<P3> {
        let fk = hand.forward(q);
        sp.iter().map(|h| w * (fk[h.link] * h.p_link)).collect()
    };
    let truth = place(&g.object_from_wrist, &g.q);
    let touching: Vec<usize> = (0..sp.len())
        .filter(|&i| sdf.distance_and_gradient(&truth[i]).0 < 0.005)
        .collect();
    let classes: Vec<u8> = sp.iter().map(|h| h.class).collect();
    let palms: Vec<bool> = sp.iter().map(|h| h.palm).collect();
    let omega = |pts: &[P3]| {
        contact_semantic_map(
            &o.cloud.points,
            &o.cloud.normals,
            &LabelledHandPoints {
                points: pts,
                class: &classes,
                palm: &palms,
            },
            &MapSettings::default(),
        )
        .0
    };
    let fingers = fingers_in_map(&g.contact_semantic);
    let (lo, hi) = hand.tree.limits();
    let mut moves: Vec<Pose> = Vec::new();
    for axis in [V3::x(), V3::y(), V3::z()] {
        for sign in [-1.0, 1.0] {
            let w = g.object_from_wrist;
            moves.push(Pose::from_parts(
                Translation3::from(w.translation.vector + w.rotation * axis * (0.01 * sign)),
                w.rotation,
            ));
            let r = UnitQuaternion::from_scaled_axis(axis * (sign * 10f64.to_radians()));
            // turned about the wrist origin in its own frame
            moves.push(Pose::from_parts(w.translation, w.rotation * r));
        }
    }
    let ious: Vec<f64> = moves
        .iter()
        .map(|w| {
            let mut q = g.q.clone();
            let resid = |q: &[f64]| -> Vec<f64> {
                let p = place(w, q);
                touching
                    .iter()
                    .flat_map(|&i| (p[i] - truth[i]).iter().copied().collect::<Vec<_>>())
                    .collect()
            };
            let mut lambda = 1e-4;
            for _ in 0..40 {
                let r0 = resid(&q);
                let c0: f64 = r0.iter().map(|x| x * x).sum();
                let m = q.len();
                let mut j = nalgebra::DMatrix::<f64>::zeros(r0.len(), m);
                for k in 0..m {
                    let mut qk = q.clone();
                    qk[k] += 1e-6;
                    let rk = resid(&qk);
                    for (row, (a, b)) in rk.iter().zip(&r0).enumerate() {
                        j[(row, k)] = (a - b) / 1e-6;
                    }
                }
                let jtj = j.transpose() * &j;
                let jtr = j.transpose() * nalgebra::DVector::from_vec(r0.clone());
                let mut done = true;
                for _ in 0..6 {
                    let mut a = jtj.clone();
                    for k in 0..m {
                        a[(k, k)] += lambda * (1.0 + jtj[(k, k)]);
                    }
                    let Some(step) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
                        lambda *= 10.0;
                        continue;
                    };
                    let q2: Vec<f64> = q
                        .iter()
                        .enumerate()
                        .map(|(k, v)| (v + step[k]).clamp(lo[k], hi[k]))
                        .collect();
                    let c2: f64 = resid(&q2).iter().map(|x| x * x).sum();
                    if c2 < c0 {
                        q = q2;
                        lambda = (lambda * 0.3).max(1e-9);
                        done = false;
                        break;
                    }
                    lambda *= 10.0;
                }
                if done {
                    break;
                }
            }
            dexfarm::labels::map_iou(&omega(&place(w, &q)), &g.contact_semantic, fingers)
        })
        .collect();
    let own = dexfarm::labels::map_iou(&omega(&truth), &g.contact_semantic, fingers);
    assert!(
        (own - 1.0).abs() < 1e-12,
        "the grasp's own Ω from its pose: IoU {own}"
    );
    (
        ious.iter().copied().fold(0.0, f64::max),
        ious.iter().map(|x| (x * 100.0).round() / 100.0).collect(),
    )
}
