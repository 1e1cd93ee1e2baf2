//! PointNet++ layers, the CoSe-CVAE, the loader, training, resume and inference.
//!
//! (Over 600 lines: the tests of one area (the CoSe-CVAE: layers, loader, training, resume,
//! inference) in one binary.)
mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use dexfarm_learn::data::{Batch, DataConfig, MapData, Split, learn_rng, normals};
use dexfarm_learn::model::cvae::{CLASSES, Cvae, CvaeConfig, class_weights, loss};
use dexfarm_learn::model::geom::BatchGeom;
use dexfarm_learn::model::pointnet::{BackboneConfig, Encoder, FeaturePropagation, SaConfig};
use dexfarm_learn::train::{self, cvae::TrainConfig, cvae::targets};

/// A tiny network for tests: 128 points, two levels.
fn tiny() -> CvaeConfig {
    CvaeConfig {
        backbone: BackboneConfig {
            points: 128,
            sa: vec![
                SaConfig {
                    centres: 32,
                    radius_m: 0.04,
                    samples: 8,
                    mlp: vec![16, 32],
                },
                SaConfig {
                    centres: 8,
                    radius_m: 0.08,
                    samples: 8,
                    mlp: vec![32, 48],
                },
            ],
            global_mlp: vec![48, 64],
        },
        fp_mlp: vec![vec![48], vec![32], vec![32]],
        latent: 8,
        fourier_octaves: 0,
        anchors: 0,
        class_pooling: false,
        direct_anchors: false,
    }
}

/// [`tiny`] with the structured latent: Fourier features, class-moment pooling and the finger
/// anchors as the first 15 latent dimensions.
fn tiny_anchored() -> CvaeConfig {
    CvaeConfig {
        latent: 16,
        fourier_octaves: 2,
        anchors: 5,
        class_pooling: true,
        direct_anchors: true,
        ..tiny()
    }
}

/// `b` clouds on spheres of radius 4–6 cm with maps labelled by octant-like regions.
fn synthetic(b: usize, n: usize, seed: u64) -> Batch {
    synthetic_on(b, n, seed, false)
}

/// As [`synthetic`]; with `same_cloud` every sample is the same 5 cm sphere (same points), so
/// only the latent code can tell the maps apart.
fn synthetic_on(b: usize, n: usize, seed: u64, same_cloud: bool) -> Batch {
    let mut xyz = Vec::new();
    let mut labels = Vec::new();
    for s in 0..b {
        let mut r = learn_rng(seed, if same_cloud { 0 } else { s as u64 }, 0);
        let rad = if same_cloud { 0.05 } else { 0.04 + 0.01 * s as f32 };
        let v = normals(&mut r, n * 3);
        for i in 0..n {
            let p = [v[3 * i], v[3 * i + 1], v[3 * i + 2]];
            let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt().max(1e-6);
            let q = [rad * p[0] / l, rad * p[1] / l, rad * p[2] / l];
            xyz.extend(q);
            // sample-dependent contact regions: thumb on one side, fingers on the other
            // thumb on one side, another finger opposite; the axis turns with the sample
            let (sa, ca) = (s as f32 * 0.8).sin_cos();
            let u = ca * q[0] + sa * q[1];
            let c = if u > 0.6 * rad {
                1
            } else if u < -0.6 * rad {
                2 + (s as u8 + (q[2] > 0.0) as u8) % 4
            } else {
                0
            };
            labels.push(c);
        }
    }
    Batch {
        b,
        n,
        xyz,
        labels,
        grasp_ids: (0..b as u64).collect(),
        objects: (0..b).collect(),
    }
}

fn ad() -> Device {
    Device::flex().autodiff()
}

#[test]
fn layer_shapes() {
    let device = Device::flex();
    let cfg = tiny();
    let b = synthetic(3, 128, 1);
    let g = BatchGeom::new(&b.xyz, 3, 128, &cfg.backbone.level_specs());
    let enc = Encoder::new(5, &cfg.backbone, &device);
    let feats = Tensor::<3>::zeros([3, 128, 5], &device);
    let (levels, global) = enc.forward(feats.clone(), &g);
    assert_eq!(
        levels.iter().map(|l| l.dims()).collect::<Vec<_>>(),
        vec![[3, 128, 5], [3, 32, 32], [3, 8, 48]]
    );
    assert_eq!(global.dims(), [3, 64]);
    // feature propagation from level 1 (32 centres) back onto the 128 input points
    let fp = FeaturePropagation::new(32, 5, &[7], &device);
    assert_eq!(
        fp.forward(levels[1].clone(), levels[0].clone(), &g.interps[0])
            .dims(),
        [3, 128, 7]
    );
    assert_eq!(
        fp.forward_global(Tensor::zeros([3, 32], &device), levels[0].clone())
            .dims(),
        [3, 128, 7]
    );
    let m = Cvae::new(&cfg, &device);
    let oh = Tensor::<3>::zeros([3, 128, CLASSES], &device);
    let (mu, lv) = m.encode(&g, oh);
    assert_eq!((mu.dims(), lv.dims()), ([3, 8], [3, 8]));
    assert_eq!(m.decode(&g, mu).dims(), [3, 128, CLASSES]);
    // the presets are consistent
    CvaeConfig::small().validate().expect("small");
    CvaeConfig::paper().validate().expect("paper");
    let small = CvaeConfig::small();
    let bs = synthetic(2, small.backbone.points, 2);
    let gs = BatchGeom::new(&bs.xyz, 2, small.backbone.points, &small.backbone.level_specs());
    let ms = Cvae::new(&small, &device);
    assert_eq!(
        ms.decode(&gs, Tensor::zeros([2, small.latent], &device)).dims(),
        [2, 512, CLASSES]
    );
}

/// The Fourier encoding is the scaled coordinates, then sin and cos of 2^k·π·x/0.1 m per axis.
#[test]
fn fourier_coordinate_encoding_follows_its_definition() {
    use dexfarm_learn::model::pointnet::{COORD_SCALE_M, coord_encoding, coord_features};
    let device = Device::flex();
    let b = synthetic(2, 128, 3);
    let g = BatchGeom::new(&b.xyz, 2, 128, &tiny().backbone.level_specs());
    let plain = coord_features(&g, &device)
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32");
    assert_eq!(
        coord_encoding(&g, 0, &device)
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32"),
        plain
    );
    let e = coord_encoding(&g, 3, &device);
    assert_eq!(e.dims(), [2, 128, 21]);
    let v = e.into_data().try_to_vec::<f32>().expect("f32");
    for (i, p) in b.xyz.chunks_exact(3).enumerate() {
        let row = &v[i * 21..(i + 1) * 21];
        for a in 0..3 {
            let x = p[a] / COORD_SCALE_M;
            assert!((row[a] - x).abs() < 1e-6);
            for k in 0..3 {
                let t = std::f32::consts::PI * (1 << k) as f32 * x;
                assert!(
                    (row[3 + k * 6 + 2 * a] - t.sin()).abs() < 1e-5
                        && (row[3 + k * 6 + 2 * a + 1] - t.cos()).abs() < 1e-5,
                    "point {i} axis {a} octave {k}"
                );
            }
        }
    }
    // a model with the encoding has the right shapes and is sensitive to it
    let mut cfg = tiny();
    cfg.fourier_octaves = 3;
    let m = Cvae::new(&cfg, &device);
    let (mu, _) = m.encode(&g, Tensor::zeros([2, 128, CLASSES], &device));
    assert_eq!(m.decode(&g, mu).dims(), [2, 128, CLASSES]);
}

/// Class moments are the class fraction and the mean coordinates and products of the class's
/// points; a direct-anchor encoder's μ starts at the class centroids (absent classes 30 cm out).
#[test]
fn class_moments_and_anchored_latent_follow_their_definitions() {
    use dexfarm_learn::model::cvae::{ABSENT_ANCHOR, ANCHOR_UNIT_M, CLASS_MOMENTS, class_moments};
    let device = Device::flex();
    let b = synthetic(3, 128, 4);
    let g = BatchGeom::new(&b.xyz, 3, 128, &tiny().backbone.level_specs());
    let (oh, _) = targets(&b, &[1.0; CLASSES], &device);
    let m = class_moments(&g, oh.clone(), &device)
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32");
    assert_eq!(m.len(), 3 * 5 * CLASS_MOMENTS);
    for s in 0..3 {
        for c in 1..CLASSES {
            let pts: Vec<[f32; 3]> = (0..128)
                .filter(|&i| b.labels[s * 128 + i] as usize == c)
                .map(|i| std::array::from_fn(|d| b.xyz[(s * 128 + i) * 3 + d] / 0.1))
                .collect();
            let row = &m[(s * 5 + c - 1) * CLASS_MOMENTS..(s * 5 + c) * CLASS_MOMENTS];
            assert!(
                (row[0] - pts.len() as f32 / 128.0).abs() < 1e-6,
                "fraction of class {c}"
            );
            let k = pts.len().max(1) as f32;
            let mut want = vec![0f32; 9];
            for p in &pts {
                for d in 0..3 {
                    want[d] += p[d] / k;
                }
                let mut j = 3;
                for a in 0..3 {
                    for bb in a..3 {
                        want[j] += p[a] * p[bb] / k;
                        j += 1;
                    }
                }
            }
            for (got, w) in row[1..].iter().zip(&want) {
                assert!((got - w).abs() < 1e-4, "sample {s} class {c}: {got} vs {w}");
            }
        }
    }
    // the anchored encoder's μ: centroid (or the absent anchor) + a small learnt part
    let cfg = tiny_anchored();
    cfg.validate().expect("valid");
    let model = Cvae::new(&cfg, &device);
    let (mu, _) = model.encode(&g, oh);
    let mu = mu.into_data().try_to_vec::<f32>().expect("f32");
    let mut worst = 0f32;
    for s in 0..3 {
        for c in 1..CLASSES {
            let row = &m[(s * 5 + c - 1) * CLASS_MOMENTS..(s * 5 + c) * CLASS_MOMENTS];
            for d in 0..3 {
                let want = row[1 + d] * 0.1 / ANCHOR_UNIT_M
                    + if row[0] == 0.0 && d == 0 {
                        ABSENT_ANCHOR
                    } else {
                        0.0
                    };
                worst = worst.max((mu[s * 16 + (c - 1) * 3 + d] - want).abs());
            }
        }
    }
    assert!(worst < 0.3, "μ is {worst} anchor units from the centroids");
    // snapping moves every drawn anchor onto its nearest cloud point and leaves the rest of z
    let cloud = &b.xyz[..128 * 3];
    let mut z = normals(&mut learn_rng(2, 3, 4), 2 * 16);
    let before = z.clone();
    model.snap_anchors(&mut z, 16, cloud);
    for r in 0..2 {
        assert_eq!(z[r * 16 + 15], before[r * 16 + 15]);
        for k in 0..5 {
            let a: Vec<f32> = (0..3)
                .map(|d| before[r * 16 + 3 * k + d] * ANCHOR_UNIT_M)
                .collect();
            let d2 = |p: &[f32]| (0..3).map(|d| (p[d] - a[d]).powi(2)).sum::<f32>();
            let nearest = cloud
                .chunks_exact(3)
                .min_by(|p, q| d2(p).total_cmp(&d2(q)))
                .expect("points");
            for d in 0..3 {
                assert_eq!(z[r * 16 + 3 * k + d], nearest[d] / ANCHOR_UNIT_M);
            }
        }
    }
    let mut bad = tiny_anchored();
    bad.class_pooling = false;
    assert!(bad.validate().is_err(), "direct anchors need class pooling");
}

/// The anchored model learns four maps of one cloud as the plain one does.
#[test]
fn anchored_model_overfits_four_maps() {
    let (first, last) = overfit_four_maps(&tiny_anchored(), 200);
    println!("anchored overfit: loss {first:.4} → {last:.4}");
    assert!(last < 0.1 * first, "loss fell only from {first} to {last}");
}

struct ParamCollector(Vec<(burn::module::ParamId, Vec<usize>)>);
impl ModuleVisitor for ParamCollector {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        self.0.push((p.id, p.val().dims().to_vec()));
    }
}

#[test]
fn gradients_reach_every_parameter() {
    for cfg in [tiny(), tiny_anchored()] {
        gradients_reach_every_parameter_of(&cfg);
    }
}

fn gradients_reach_every_parameter_of(cfg: &CvaeConfig) {
    let device = ad();
    let m = Cvae::new(cfg, &device);
    let b = synthetic(2, 128, 3);
    let g = BatchGeom::new(&b.xyz, 2, 128, &cfg.backbone.level_specs());
    let w = [1.0f32; CLASSES];
    let (oh, tw) = targets(&b, &w, &device);
    let eps = Tensor::from_data(
        TensorData::new(normals(&mut learn_rng(1, 2, 3), 2 * cfg.latent), [2, cfg.latent]),
        &device,
    );
    let out = m.forward(&g, oh, eps);
    let l = loss(&out, tw, 0.1);
    let grads = l.total.backward();
    let gp = GradientsParams::from_grads(grads, &m);
    let mut pc = ParamCollector(Vec::new());
    m.visit(&mut pc);
    assert!(pc.0.len() > 20, "{} parameters", pc.0.len());
    for (id, dims) in &pc.0 {
        let norm = match dims.len() {
            1 => gp.get::<1>(*id).map(|t| t.abs().sum().into_scalar::<f32>()),
            2 => gp.get::<2>(*id).map(|t| t.abs().sum().into_scalar::<f32>()),
            d => panic!("rank {d} parameter"),
        };
        let norm = norm.unwrap_or_else(|| panic!("parameter {id:?} {dims:?} got no gradient"));
        assert!(
            norm > 0.0 && norm.is_finite(),
            "parameter {id:?} {dims:?}: |grad| = {norm}"
        );
    }
}

/// Four different maps on one cloud: the decoder must use z to reconstruct them.
#[test]
fn tiny_model_overfits_four_maps() {
    let (first, last) = overfit_four_maps(&tiny(), 300);
    println!("overfit: loss {first:.4} → {last:.4}");
    assert!(last < 0.1 * first, "loss fell only from {first} to {last}");
}

/// Train `cfg` with β = 0 on four different maps of one cloud for `steps`; the first and last loss.
fn overfit_four_maps(cfg: &CvaeConfig, steps: u64) -> (f64, f64) {
    let device = ad();
    device.seed(7);
    let mut m = Cvae::new(cfg, &device);
    let mut opt = AdamConfig::new().init();
    let b = synthetic_on(4, 128, 5, true);
    assert!(b.xyz[..128 * 3] == b.xyz[128 * 3..256 * 3], "one cloud");
    assert!(b.labels[..128] != b.labels[128..256], "different maps");
    let g = BatchGeom::new(&b.xyz, 4, 128, &cfg.backbone.level_specs());
    let mut counts = [0u64; CLASSES];
    b.labels.iter().for_each(|&l| counts[l as usize] += 1);
    let w = class_weights(&counts, 0.5);
    let (mut first, mut last) = (None, 0.0);
    for step in 0..steps {
        let (oh, tw) = targets(&b, &w, &device);
        let eps = Tensor::from_data(
            TensorData::new(
                normals(&mut learn_rng(9, 0, step), 4 * cfg.latent),
                [4, cfg.latent],
            ),
            &device,
        );
        let l = loss(&m.forward(&g, oh, eps), tw, 0.0);
        let v = train::scalar(l.total.clone());
        first.get_or_insert(v);
        last = v;
        let gp = GradientsParams::from_grads(l.total.backward(), &m);
        m = opt.step(3e-3, m, gp);
    }
    (first.expect("ran"), last)
}

#[test]
fn save_then_load_gives_identical_outputs() {
    let device = Device::flex();
    let cfg = tiny();
    let m = Cvae::new(&cfg, &device);
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("m.safetensors");
    train::save_safetensors(&m, &p).expect("save");
    let m2 = train::cvae::load_safetensors(&cfg, &p, &device).expect("load");
    let b = synthetic(2, 128, 8);
    let g = BatchGeom::new(&b.xyz, 2, 128, &cfg.backbone.level_specs());
    let z = Tensor::<2>::from_data(
        TensorData::new(normals(&mut learn_rng(3, 3, 3), 16), [2, 8]),
        &device,
    );
    let a = m.decode(&g, z.clone()).into_data();
    let c = m2.decode(&g, z).into_data();
    assert_eq!(
        a.as_slice::<f32>().expect("f32"),
        c.as_slice::<f32>().expect("f32")
    );
    // a model of other sizes is refused with the file named
    let mut other = tiny();
    other.latent = 9;
    let e = train::cvae::load_safetensors(&other, &p, &device).expect_err("refused");
    assert!(format!("{e:#}").contains("m.safetensors"), "{e:#}");
}

/// A small dataset made by the farm once per test run: 12 built-in objects, 4 grasps each.
fn dataset() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| common::farm_dataset("learn", true))
}

fn data_cfg() -> DataConfig {
    DataConfig {
        only_valid: false,
        val_fraction: 0.3,
        ..DataConfig::default()
    }
}

#[test]
fn loader_splits_by_object_and_streams_every_map() {
    let d = dataset();
    let data = MapData::open(d, &data_cfg(), 11).expect("open");
    let mut seen = std::collections::HashMap::new();
    let mut total = 0;
    for split in [Split::Train, Split::Val] {
        for epoch in 0..2 {
            let mut ids = Vec::new();
            for b in data.batches(split, epoch, 5, 64) {
                let b = b.expect("batch");
                assert_eq!(b.xyz.len(), b.b * 64 * 3);
                assert_eq!(b.labels.len(), b.b * 64);
                for (&o, &g) in b.objects.iter().zip(&b.grasp_ids) {
                    let prev = seen.insert(data.objects[o].object_id.clone(), split);
                    assert!(
                        prev.is_none() || prev == Some(split),
                        "object {} in both splits",
                        data.objects[o].object_id
                    );
                    ids.push(g);
                }
            }
            assert_eq!(ids.len(), data.maps[split as usize], "every map once per epoch");
            let mut u = ids.clone();
            u.sort_unstable();
            u.dedup();
            assert_eq!(u.len(), ids.len(), "no map twice in an epoch");
            if epoch == 0 {
                total += ids.len();
            }
        }
    }
    assert!(
        data.maps[0] > 0 && data.maps[1] > 0,
        "both splits have maps: {:?}",
        data.maps
    );
    // the test objects' maps are counted, never streamed into training or validation
    for (o, split) in data.objects.iter().zip(&data.split) {
        assert_eq!(
            *split == Split::Test,
            data_cfg().test_split.holds(&o.object_id, &o.category),
            "{}: the test split is the id's alone",
            o.object_id
        );
        if let Some(s) = seen.get(&o.object_id) {
            assert_ne!(*s, Split::Test);
        }
    }
    assert!(
        data.split.contains(&Split::Test) && data.maps[2] > 0,
        "the CI dataset has test objects with maps: {:?}",
        data.maps
    );
    assert!(
        seen.keys().all(|id| data
            .objects
            .iter()
            .any(|o| &o.object_id == id && !data_cfg().test_split.holds(id, &o.category))),
        "a test object streamed"
    );
    // the category split: a whole category is left out, whatever its ids draw; a misspelt
    // category is refused, naming the dataset
    let cat = data.objects[0].category.clone();
    let by_category = DataConfig {
        test_split: dexfarm_learn::data::TestSplit {
            categories: vec![cat.clone()],
            ..Default::default()
        },
        ..data_cfg()
    };
    let c = MapData::open(d, &by_category, 11).expect("open with a category split");
    for (o, split) in c.objects.iter().zip(&c.split) {
        if o.category == cat {
            assert_eq!(
                *split,
                Split::Test,
                "{} is of the held-out category {cat}",
                o.object_id
            );
        }
    }
    let typo = DataConfig {
        test_split: dexfarm_learn::data::TestSplit {
            categories: vec!["mgu".into()],
            ..Default::default()
        },
        ..data_cfg()
    };
    let e = MapData::open(d, &typo, 11)
        .err()
        .expect("an unknown category is refused")
        .to_string();
    assert!(e.contains("`mgu`") && e.contains(&d.display().to_string()), "{e}");
    assert!(
        dexfarm_learn::data::TestSplit::from_options(Some(1.5), None, None).is_err(),
        "a fraction above 1 is refused"
    );
    assert_eq!(total, data.maps[0] + data.maps[1]);
    // the split depends on the seed and the object id only
    let again = MapData::open(d, &data_cfg(), 11).expect("open");
    assert_eq!(again.split, data.split);
    // augmentation keeps points on their object (rotation about z keeps z and the radius)
    let b = data
        .batches(Split::Train, 0, 1, 2048)
        .next()
        .expect("one")
        .expect("batch");
    let o = &data.objects[b.objects[0]];
    for (i, p) in o.points.iter().enumerate() {
        let q = &b.xyz[i * 3..i * 3 + 3];
        assert!((q[2] - p[2]).abs() < 0.006, "jitter is about 1 mm");
        let (rp, rq) = (
            (p[0] * p[0] + p[1] * p[1]).sqrt(),
            (q[0] * q[0] + q[1] * q[1]).sqrt(),
        );
        assert!((rp - rq).abs() < 0.008);
    }
}

fn short_cfg() -> TrainConfig {
    let mut cfg = TrainConfig::for_preset("small").expect("preset");
    cfg.model = tiny();
    cfg.data = data_cfg();
    cfg.epochs = 2;
    cfg.batch = 6;
    cfg.eval_samples = 4;
    cfg.seed = 3;
    cfg.kl_warmup_epochs = 2;
    cfg
}

/// The tensors of a safetensors file by name (the header's key order is not fixed, so files
/// with equal weights need not be equal bytes).
fn tensors(p: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let b = std::fs::read(p).expect("model");
    let n = u64::from_le_bytes(b[..8].try_into().expect("8 bytes")) as usize;
    let h: serde_json::Map<String, serde_json::Value> = serde_json::from_slice(&b[8..8 + n]).expect("header");
    let data = &b[8 + n..];
    h.iter()
        .filter(|(k, _)| *k != "__metadata__")
        .map(|(k, v)| {
            let o = v["data_offsets"].as_array().expect("offsets");
            let (s, e) = (
                o[0].as_u64().expect("s") as usize,
                o[1].as_u64().expect("e") as usize,
            );
            (k.clone(), data[s..e].to_vec())
        })
        .collect()
}

fn weights(run: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    tensors(&run.join("model.safetensors"))
}

#[test]
fn training_is_deterministic_and_resume_continues_exactly() {
    let d = dataset();
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short_cfg();
    let tmpp = std::env::var("DBG_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| tmp.path().to_path_buf());
    let _ = std::fs::remove_dir_all(tmpp.join("a"));
    let _ = std::fs::remove_dir_all(tmpp.join("b"));
    let _ = std::fs::remove_dir_all(tmpp.join("c"));
    let a = tmpp.join("a");
    let ha = train::cvae::train(&cfg, d, &a, false, &train::Quiet).expect("train a");
    assert_eq!(ha.len(), 2);
    assert!(
        a.join("loss.png").exists()
            && a.join("state.json").exists()
            && a.join("checkpoints/epoch-0002/model.safetensors").exists()
    );
    let page = std::fs::read_to_string(a.join("index.html")).expect("the run's page");
    assert!(
        page.contains("CoSe-CVAE loss per epoch")
            && page.contains("<img src=\"loss.png\"")
            && page.contains("<th>validation reconstruction</th>"),
        "{page}"
    );
    // the page once training has ended: maps sampled on validation objects, drawn beside it
    let (rcfg, model) = train::cvae::load_run(&a, &train::compute_device()).expect("load run");
    let data = dexfarm_learn::data::MapData::open(d, &rcfg.data, rcfg.seed).expect("data");
    let pics =
        dexfarm_learn::infer::pictures::sampled_maps(&a, &model, &rcfg, &data, 2).expect("sampled maps");
    assert!(!pics.is_empty());
    train::cvae::write_page(&a, &rcfg, &ha, &pics).expect("page");
    let page = std::fs::read_to_string(a.join("index.html")).expect("the run's page");
    for p in &pics {
        assert_eq!(
            &std::fs::read(a.join(&p.file)).expect("map picture")[1..4],
            b"PNG"
        );
        assert!(page.contains(&format!("<img src=\"{}\"", p.file)), "{page}");
    }
    // same seed, same result
    let b = tmpp.join("b");
    train::cvae::train(&cfg, d, &b, false, &train::Quiet).expect("train b");
    assert!(weights(&a) == weights(&b), "two runs with one seed differ");
    // and on one thread
    let one_thread = tmpp.join("d");
    let _ = std::fs::remove_dir_all(&one_thread);
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(|| train::cvae::train(&cfg, d, &one_thread, false, &train::Quiet))
        .expect("train d");
    assert!(
        weights(&a) == weights(&one_thread),
        "one thread and all threads differ"
    );
    // one epoch, then resume for the second
    let c = tmpp.join("c");
    let mut one = cfg.clone();
    one.epochs = 1;
    train::cvae::train(&one, d, &c, false, &train::Quiet).expect("train c");
    let e = train::cvae::train(&one, d, &c, false, &train::Quiet).expect_err("refuses to overwrite");
    assert!(format!("{e:#}").contains("--resume"), "{e:#}");
    let hc = train::cvae::train(&cfg, d, &c, true, &train::Quiet).expect("resume c");
    assert_eq!(hc.len(), 2);
    assert!(
        weights(&a) == weights(&c),
        "resumed run differs from the uninterrupted one"
    );
    assert_eq!(hc[1].train_loss, ha[1].train_loss);
    // resume with other settings is refused
    let mut other = cfg.clone();
    other.seed = 4;
    assert!(train::cvae::train(&other, d, &c, true, &train::Quiet).is_err());
}

#[test]
fn metrics_and_inference_outputs() {
    let d = dataset();
    let tmp = tempfile::tempdir().expect("tmp");
    let mut cfg = short_cfg();
    cfg.epochs = 1;
    let run = tmp.path().join("run");
    train::cvae::train(&cfg, d, &run, false, &train::Quiet).expect("train");
    let device = Device::flex();
    let (cfg2, model) = train::cvae::load_run(&run, &device).expect("load run");
    assert_eq!(cfg2, cfg);
    let data = MapData::open(d, &cfg.data, cfg.seed).expect("open");
    let m = dexfarm_learn::infer::metrics::evaluate(&model, &data, &cfg, Split::Val, 4).expect("metrics");
    for s in [&m.cvae, &m.prior] {
        assert_eq!(s.maps, data.maps[1]);
        assert!(s.iou.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
        assert!((0.0..=1.0).contains(&s.diversity) && (0.0..=1.0).contains(&s.plausible_opposition));
    }
    assert!(m.prior.diversity > 0.01, "independent per-point draws disagree");
    // metrics against their definition: a method that returns the ground truth scores IoU 1
    let gt: Vec<Vec<u8>> = vec![vec![0, 1, 1, 2, 0, 0, 3, 3]];
    let s = dexfarm_learn::infer::metrics::score(
        &[(gt.clone(), vec![gt[0].clone(), vec![0; 8]])],
        &Default::default(),
    );
    assert_eq!(s.iou[0], Some(1.0));
    assert_eq!(s.iou[1], Some(1.0));
    assert_eq!(s.iou[3], None);
    assert!((s.diversity - 5.0 / 8.0).abs() < 1e-12);
    assert!((s.plausible_opposition - 0.5).abs() < 1e-12);
    // inference on a dataset object writes Parquet and MCAP
    let obj = dexfarm_learn::infer::resolve_object(&data.objects[0].object_id, Some(d)).expect("object");
    let g = dexfarm_learn::infer::generate(&model, &cfg, &obj, 3, 1);
    assert_eq!(g.labels.len(), 3);
    assert!(g.labels.iter().all(|l| l.len() == 128));
    let (pq, mc) = dexfarm_learn::infer::write(&g, &tmp.path().join("out/maps")).expect("write");
    let b = dexfarm::io::read_parquet(&pq, None).expect("parquet");
    assert_eq!(b.num_rows(), 3);
    // the crate's tables are versioned like the farm's (issue #47)
    let version = dexfarm_learn::infer::TABLES_VERSION.to_string();
    assert_eq!(
        b.schema().metadata().get("dexfarm_learn.table_version"),
        Some(&version)
    );
    assert_eq!(
        b.schema().metadata().get("dexfarm.table").map(String::as_str),
        Some("generated_maps")
    );
    let c = dexfarm::io::Cols(&b);
    assert_eq!(
        c.fixed_u8(
            dexfarm_learn::infer::maps_table(128)
                .column_name("contact_semantic")
                .expect("column"),
        )
        .expect("col"),
        g.labels.concat().as_slice()
    );
    let bytes = std::fs::read(&mc).expect("mcap");
    let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
        .expect("mcap")
        .collect::<Result<_, _>>()
        .expect("messages");
    assert_eq!(msgs.len(), 3);
    assert_eq!(msgs[0].channel.topic, "/contact_map");
    // real clients: pyarrow and the mcap Python library (scripts/test.sh sets DEXFARM_PYTHON)
    match std::env::var("DEXFARM_PYTHON") {
        Ok(py) if Path::new(&py).exists() => {
            let script = r#"
import sys, json, pyarrow.parquet as pq
from mcap.reader import make_reader
t = pq.read_table(sys.argv[1])
assert t.num_rows == 3, t.num_rows
assert t.schema.field("points").type.list_size == 128
labels = t.column("contact_semantic").to_pylist()
assert all(len(l) == 128 and max(l) <= 5 for l in labels)
n = 0
with open(sys.argv[2], "rb") as f:
    r = make_reader(f)
    for schema, channel, message in r.iter_messages():
        assert schema.name == "foxglove.PointCloud" and channel.topic == "/contact_map"
        m = json.loads(message.data)
        assert m["point_stride"] == 17 and [x["name"] for x in m["fields"]][:4] == ["x", "y", "z", "red"]
        n += 1
assert n == 3, n
print("ok")
"#;
            let out = std::process::Command::new(py)
                .arg("-c")
                .arg(script)
                .arg(&pq)
                .arg(&mc)
                .output()
                .expect("python runs");
            assert!(
                out.status.success(),
                "python: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        _ => {
            println!("SKIP: DEXFARM_PYTHON is not set (scripts/test.sh sets it); pyarrow/mcap checks not run")
        }
    }
    // the same seed gives the same maps
    let g2 = dexfarm_learn::infer::generate(&model, &cfg, &obj, 3, 1);
    assert_eq!(g.labels, g2.labels);
    // grasp detection from the generated maps (the dataset's objects are built-in ids)
    let prepared = dexfarm_learn::infer::resolve_prepared(&obj.object_id).expect("built-in object");
    let cloud: Vec<[f32; 3]> = prepared
        .cloud
        .points
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    let labels: Vec<u8> = (0..cloud.len()).map(|i| (i % 6) as u8).collect();
    assert_eq!(
        dexfarm_learn::infer::lift_map(&cloud, &labels, &prepared.cloud.points),
        labels,
        "lifting a map given on the cloud itself changes nothing"
    );
    let hand = dexfarm::hand::HandModel::resolve("dlr_hit2").expect("hand");
    let settings = dexfarm::detect::DetectSettings {
        iterations: 40,
        label: dexfarm::grasp::SynthSettings {
            q1: None,
            ..Default::default()
        },
        ..Default::default()
    };
    let det = dexfarm_learn::infer::detect_grasps(&g, &prepared, &hand, settings, false, None);
    let with_fingers = g
        .labels
        .iter()
        .filter(|l| {
            !dexfarm::labels::fingers_in_map(&dexfarm_learn::infer::lift_map(
                &g.points,
                l,
                &prepared.cloud.points,
            ))
            .is_empty()
        })
        .count();
    assert_eq!(
        det.grasps.len(),
        with_fingers,
        "one grasp per map that labels a finger"
    );
    assert!(
        with_fingers > 0,
        "the class-weighted model labels fingers after one epoch"
    );
    let gp = dexfarm_learn::infer::write_grasps(
        &obj.object_id,
        &det,
        None,
        &tmp.path().join("out/maps_grasps.parquet"),
    )
    .expect("write grasps");
    let b = dexfarm::io::read_parquet(&gp, None).expect("parquet");
    assert_eq!(b.num_rows(), det.grasps.len());
    let c = dexfarm::io::Cols(&b);
    for (k, (s, d)) in det.grasps.iter().enumerate() {
        assert_eq!(
            c.u32(
                dexfarm_learn::infer::grasps_table()
                    .column_name("sample")
                    .expect("column")
            )
            .expect("col")[k],
            *s
        );
        assert_eq!(d.grasp.q.len(), hand.dof());
        let lifted =
            dexfarm_learn::infer::lift_map(&g.points, &g.labels[*s as usize], &prepared.cloud.points);
        assert_eq!(d.map_fingers, dexfarm::labels::fingers_in_map(&lifted));
    }
}

#[test]
fn the_contact_target_labels_points_where_the_contact_distance_map_exceeds_one_half() {
    use dexfarm_learn::data::{CONTACT_THRESHOLD, MapTarget};
    let d = dataset();
    let cfg = DataConfig {
        target: MapTarget::Contact,
        ..data_cfg()
    };
    let data = MapData::open(d, &cfg, 0).expect("open");
    let ds = dexfarm::dataset::Dataset::open(d).expect("dataset");
    let rows = ds.read_contact_maps(&ds.files("grasps")[0]).expect("rows");
    let samples = data.read_shard(0).expect("shard");
    assert!(!samples.is_empty());
    for s in &samples {
        let r = rows.iter().find(|r| r.grasp_id == s.grasp_id).expect("row");
        let want: Vec<u8> = r
            .contact_distance
            .iter()
            .map(|&v| u8::from(v > CONTACT_THRESHOLD))
            .collect();
        assert_eq!(s.omega, want);
    }
    assert!(
        data.train_counts[2..].iter().all(|&c| c == 0),
        "only classes 0 and 1: {:?}",
        data.train_counts
    );
    assert!(data.train_counts[1] > 0);
}
