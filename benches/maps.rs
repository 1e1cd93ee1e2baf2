//! Speed of the contact maps (issue #4): Ω (with the palm map) and Ω_d on the 2048-point object
//! cloud against all of the hand's surface points, for real grasps. One object per built-in
//! category and both hands; the grasps are synthesized once (1500 annealing steps, no Q1), then
//! every map is computed `REPEATS` times on one thread. Prints a Markdown table of the median
//! time per map and maps per second per core.
//! `cargo bench --bench maps [-- GRASPS_PER_OBJECT [REPEATS]]` (defaults 2 and 7).
//!
//! `MAPS_NN_BASELINE=1` adds a second table: the time per map of only finding, for every object
//! point, its *Euclidean* nearest hand point, against the exact Ω_d of this crate on the same
//! grasps (Ω_d's aligned distance is `D ≥ ‖h − o‖`, so its search solves at least this one). The
//! hand points get a tree per grasp (an rstar R-tree, bulk-loaded, and a kiddo k-d tree; the
//! build column includes copying the points), then 2048 nearest-neighbour queries.
use std::hint::black_box;
use std::time::Instant;

use dexfarm::assets::object_db::{ObjectDbSettings, prepare_all};
use dexfarm::grasp::synth::{SynthSettings, synthesize};
use dexfarm::hand::builtin;
use dexfarm::labels::{LabelledHandPoints, MapSettings, contact_distance_map, contact_semantic_map};
use dexfarm::math::P3;

/// (object index, hand points in the object frame)
type Case = (usize, Vec<P3>);

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let args: Vec<u32> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let per_object = args.first().copied().unwrap_or(2);
    let repeats = args.get(1).copied().unwrap_or(7).max(1);
    let objs = prepare_all(
        &ObjectDbSettings {
            per_category: 1,
            ..Default::default()
        },
        None,
        &|| {},
    )
    .objects;
    let ms = MapSettings::default();
    println!(
        "| hand | hand points | maps | Ω (+ palm) per map | Ω_d per map | both per map | maps/s per core (both) |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut baseline = Vec::new();
    for hname in builtin::names() {
        let hand = builtin::load(hname).expect("hand");
        let classes: Vec<u8> = hand.surface_points.iter().map(|h| h.class).collect();
        let palms: Vec<bool> = hand.surface_points.iter().map(|h| h.palm).collect();
        // (object index, hand points in the object frame)
        let mut cases: Vec<(usize, Vec<P3>)> = Vec::new();
        for (oi, o) in objs.iter().enumerate() {
            for g in synthesize(
                o,
                &hand,
                &SynthSettings {
                    iterations: 1500,
                    q1: None,
                    seed: 3,
                    ..Default::default()
                },
                per_object,
            ) {
                let fk = hand.forward(&g.q);
                cases.push((
                    oi,
                    hand.surface_points
                        .iter()
                        .map(|h| g.object_from_wrist * (fk[h.link] * h.p_link))
                        .collect(),
                ));
            }
        }
        let omega = |(oi, h): &(usize, Vec<P3>)| {
            let c = &objs[*oi].cloud;
            black_box(contact_semantic_map(
                &c.points,
                &c.normals,
                &LabelledHandPoints {
                    points: h,
                    class: &classes,
                    palm: &palms,
                },
                &ms,
            ));
        };
        let omega_d = |(oi, h): &(usize, Vec<P3>)| {
            let c = &objs[*oi].cloud;
            black_box(contact_distance_map(&c.points, &c.normals, h, &ms));
        };
        let time = |f: &dyn Fn(&Case)| -> f64 {
            median(
                (0..repeats)
                    .map(|_| {
                        let t0 = Instant::now();
                        cases.iter().for_each(f);
                        t0.elapsed().as_secs_f64() / cases.len() as f64
                    })
                    .collect(),
            )
        };
        let (t_o, t_d) = (time(&omega), time(&omega_d));
        let t_b = time(&|c| {
            omega(c);
            omega_d(c)
        });
        println!(
            "| {hname} | {} | {} | {:.3} ms | {:.3} ms | {:.3} ms | {:.0} |",
            hand.surface_points.len(),
            cases.len(),
            t_o * 1e3,
            t_d * 1e3,
            t_b * 1e3,
            1.0 / t_b
        );
        if std::env::var_os("MAPS_NN_BASELINE").is_some() {
            let nn = |(oi, h): &(usize, Vec<P3>)| {
                let tree = rstar::RTree::bulk_load(h.iter().map(|p| [p.x, p.y, p.z]).collect());
                let s: f64 = objs[*oi]
                    .cloud
                    .points
                    .iter()
                    .map(|o| tree.nearest_neighbor([o.x, o.y, o.z]).map_or(0.0, |q| q[0]))
                    .sum();
                black_box(s);
            };
            let kiddo_tree = |h: &[P3]| {
                let pts: Vec<[f64; 3]> = h.iter().map(|p| [p.x, p.y, p.z]).collect();
                kiddo::ImmutableKdTree::<f64, 3>::new_from_slice(&pts).expect("a k-d tree of the hand points")
            };
            let nn_kiddo = |(oi, h): &(usize, Vec<P3>)| {
                let tree = kiddo_tree(h);
                let s: f64 = objs[*oi]
                    .cloud
                    .points
                    .iter()
                    .map(|o| {
                        tree.query(&[o.x, o.y, o.z])
                            .nearest_one::<kiddo::SquaredEuclidean<f64>>()
                            .execute()
                            .distance
                    })
                    .sum();
                black_box(s);
            };
            let kiddo_build = |(_, h): &(usize, Vec<P3>)| {
                black_box(kiddo_tree(h));
            };
            baseline.push((hname, time(&nn), time(&nn_kiddo), time(&kiddo_build), t_d));
        }
    }
    if !baseline.is_empty() {
        println!();
        println!(
            "| hand | Euclidean nearest hand point of every object point, per map: rstar R-tree | kiddo k-d tree (of which the build) | exact Ω_d per map |"
        );
        println!("|---|---|---|---|");
        for (h, t_r, t_k, t_kb, t_d) in baseline {
            println!(
                "| {h} | {:.3} ms | {:.3} ms ({:.3} ms) | {:.3} ms |",
                t_r * 1e3,
                t_k * 1e3,
                t_kb * 1e3,
                t_d * 1e3
            );
        }
    }
}
