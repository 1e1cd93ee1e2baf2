//! Benchmarks of the grasp stage: energy (with and without gradient), the contact maps Ω + Ω_d,
//! the labelling of a final configuration (everything but Q1), Q1, and one whole synthesis, for
//! one synthesized grasp of `dlr_hit2` on `mug_000`. Inputs are built once, outside the timed
//! loops. Run: `cargo bench --bench grasp`.
use criterion::{Criterion, criterion_group, criterion_main};
use dexfarm::assets::object_db::{ObjectDbSettings, discover, prepare};
use dexfarm::grasp::energy::{EnergyWeights, GraspEnergy, x_from_pose};
use dexfarm::grasp::sdf::ObjectSdf;
use dexfarm::grasp::synth::{SynthSettings, Synthesizer, synthesize};
use dexfarm::hand::builtin;
use dexfarm::labels::{LabelledHandPoints, MapSettings, contact_distance_map, contact_semantic_map};
use dexfarm::math::P3;
use dexfarm::quality::{Q1Model, Q1Settings};
use std::hint::black_box;

fn grasp(c: &mut Criterion) {
    let s = ObjectDbSettings::default();
    let (e, _) = discover(&s);
    let obj = prepare(e.iter().find(|e| e.name == "mug_000").expect("mug"), &s).expect("prepares");
    let hand = builtin::load("dlr_hit2").expect("hand");
    let g = synthesize(
        &obj,
        &hand,
        &SynthSettings {
            iterations: 3000,
            q1: None,
            ..Default::default()
        },
        1,
    )
    .remove(0);
    let sdf = ObjectSdf::new(&obj);
    let mut en = GraspEnergy::new(&hand, &sdf, &obj.cloud.points, EnergyWeights::default());
    let x = x_from_pose(&g.object_from_wrist, &g.q);
    let contacts: Vec<usize> = g.contacts.iter().map(|&c| c as usize).collect();
    let mut grad = vec![0.0; en.dim()];
    let mut grp = c.benchmark_group("grasp");
    grp.bench_function("energy", |b| {
        b.iter(|| black_box(en.evaluate(&x, &contacts, None)))
    });
    grp.bench_function("energy+gradient", |b| {
        b.iter(|| black_box(en.evaluate(&x, &contacts, Some(&mut grad))))
    });
    let fk = hand.forward(&g.q);
    let hand_obj: Vec<P3> = hand
        .surface_points
        .iter()
        .map(|h| g.object_from_wrist * (fk[h.link] * h.p_link))
        .collect();
    let classes: Vec<u8> = hand.surface_points.iter().map(|h| h.class).collect();
    let palms: Vec<bool> = hand.surface_points.iter().map(|h| h.palm).collect();
    let ms = MapSettings::default();
    grp.bench_function("maps_omega+omega_d_2048x2048", |b| {
        b.iter(|| {
            let lh = LabelledHandPoints {
                points: &hand_obj,
                class: &classes,
                palm: &palms,
            };
            black_box((
                contact_semantic_map(&obj.cloud.points, &obj.cloud.normals, &lh, &ms),
                contact_distance_map(&obj.cloud.points, &obj.cloud.normals, &hand_obj, &ms),
            ))
        })
    });
    // the labelling of a final configuration without Q1: pre-grasp, squeeze, ε, penetration
    // and contacts over the hand's surface points, Ω, Ω_d
    let syn = Synthesizer::new(
        &obj,
        &hand,
        &sdf,
        SynthSettings {
            q1: None,
            ..Default::default()
        },
    );
    grp.bench_function("label_without_q1", |b| {
        b.iter(|| black_box(syn.label_config(&mut en, 0, &x, &contacts, 0.0)))
    });
    let q1m = Q1Model::new(&obj, &hand, Q1Settings::default());
    let q1k = Q1Model::new(&obj, &hand, Q1Settings::kinematic());
    let eg = g.executed();
    grp.sample_size(10);
    grp.bench_function("q1_executed", |b| b.iter(|| black_box(q1m.q1(&eg))));
    grp.bench_function("q1_kinematic_six_trials", |b| b.iter(|| black_box(q1k.q1(&eg))));
    grp.bench_function("synthesize_one_grasp_6000_iterations_with_q1", |b| {
        b.iter(|| black_box(synthesize(&obj, &hand, &SynthSettings::default(), 1)))
    });
    grp.finish();
}

criterion_group!(benches, grasp);
criterion_main!(benches);
