//! Benchmarks of the asset layer: forward kinematics and Jacobians of the built-in hands, and
//! object preparation. Inputs are seeded and built outside the timed loops.
//! Run: `cargo bench --bench assets` (figures go in docs/bench.md).
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use dexfarm::assets::object_db::{ObjectDbSettings, discover, prepare};
use dexfarm::hand::builtin;
use dexfarm::math::pose_from_xyz_rpy;
use dexfarm::rng::{RngExt, Stage, stream};
use std::hint::black_box;

fn kinematics(c: &mut Criterion) {
    let mut g = c.benchmark_group("hand");
    for name in builtin::names() {
        let h = builtin::load(name).expect("hand");
        let (lo, hi) = h.tree.limits();
        let mut r = stream(0, Stage::Grasp, 0);
        let qs: Vec<Vec<f64>> = (0..64)
            .map(|_| {
                lo.iter()
                    .zip(&hi)
                    .map(|(l, u)| l + (u - l) * r.random::<f64>())
                    .collect()
            })
            .collect();
        let wrist = pose_from_xyz_rpy([0.05, -0.02, 0.1], [0.3, -0.2, 1.0]);
        let mut i = 0;
        g.bench_function(BenchmarkId::new("fk", name), |b| {
            b.iter(|| {
                i = (i + 1) % qs.len();
                black_box(h.forward(&qs[i]))
            })
        });
        g.bench_function(
            BenchmarkId::new("fk+jacobians_all_contact_candidates", name),
            |b| {
                b.iter(|| {
                    i = (i + 1) % qs.len();
                    let fk = h.forward(&qs[i]);
                    let mut s = 0.0;
                    for cc in &h.contact_candidates {
                        let (x, j) = h.object_point_jacobian(&wrist, &fk, cc.link, &cc.p_link);
                        s += x.x + j[(0, 0)];
                    }
                    black_box(s)
                })
            },
        );
    }
    g.finish();
}

fn preparation(c: &mut Criterion) {
    let settings = ObjectDbSettings::default();
    let (entries, _) = discover(&settings);
    let mut g = c.benchmark_group("prepare");
    g.sample_size(10);
    for name in ["box_000", "mug_000", "bottle_000", "spray_bottle_000"] {
        let e = entries.iter().find(|e| e.name == name).expect("entry").clone();
        g.bench_function(name, |b| {
            b.iter(|| black_box(prepare(&e, &settings).expect("prepares")))
        });
    }
    g.finish();
}

criterion_group!(benches, kinematics, preparation);
criterion_main!(benches);
