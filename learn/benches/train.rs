//! Training throughput of the CoSe-CVAE (maps per second: forward, backward and Adam step) for
//! the small preset at batch 8, and sampling throughput (maps generated per second), on
//! synthetic clouds (the compute does not depend on the data). `cargo bench -p dexfarm-learn`.
use burn::optim::AdamConfig;
use burn::prelude::*;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dexfarm_learn::data::{Batch, learn_rng, normals};
use dexfarm_learn::model::cvae::{CLASSES, Cvae, CvaeConfig};
use dexfarm_learn::train::cvae::{TrainConfig, train_step};

fn batch(b: usize, n: usize) -> Batch {
    let v = normals(&mut learn_rng(1, 2, 3), b * n * 3);
    let xyz: Vec<f32> = v
        .chunks(3)
        .flat_map(|p| {
            let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt().max(1e-6);
            [0.05 * p[0] / l, 0.05 * p[1] / l, 0.05 * p[2] / l]
        })
        .collect();
    let labels = (0..b * n).map(|i| (i % 7 % CLASSES) as u8).collect();
    Batch {
        b,
        n,
        xyz,
        labels,
        grasp_ids: (0..b as u64).collect(),
        objects: (0..b).collect(),
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("cvae");
    g.sample_size(10);
    let preset = std::env::var("DEXFARM_BENCH_PRESET").unwrap_or_else(|_| "small".into());
    let cfg = TrainConfig::for_preset(&preset).expect("preset");
    let device = Device::flex().autodiff();
    let b = batch(cfg.batch, cfg.model.backbone.points);
    let mut model = Some(Cvae::new(&cfg.model, &device));
    let mut opt = AdamConfig::new().init();
    let w = [1.0f32; CLASSES];
    let mut step = 0u64;
    g.throughput(Throughput::Elements(cfg.batch as u64));
    g.bench_function(format!("train_step_{preset}_b{}", cfg.batch), |bn| {
        bn.iter(|| {
            let (m, v) = train_step(
                model.take().expect("model"),
                &mut opt,
                &cfg,
                &b,
                &w,
                0,
                step,
                &device,
            );
            model = Some(m);
            step += 1;
            v
        })
    });
    let inf = Device::flex();
    let m = Cvae::new(&CvaeConfig::preset(&preset).expect("preset"), &inf);
    let xyz: Vec<f32> = b.xyz[..cfg.model.backbone.points * 3].to_vec();
    g.throughput(Throughput::Elements(16));
    g.bench_function(format!("sample_16_maps_{preset}"), |bn| {
        bn.iter(|| dexfarm_learn::infer::metrics::sample_maps(&m, &cfg, &xyz, 16, 0, &inf))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
