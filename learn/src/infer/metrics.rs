//! Validation metrics of generated contact maps.
//!
//! For every validation object, N maps are generated (z ~ N(0, I)) on the object's fixed
//! evaluation subset of points, and every ground-truth map of that object is compared with them:
//! * **best-of-N IoU** per finger class c (1 thumb … 5 little): the sample with the highest mean
//!   IoU over the classes in the ground truth is chosen, and IoU_c = |GT_c ∩ S_c| / |GT_c ∪ S_c|
//!   is averaged over the maps where class c occurs in the ground truth or in that sample;
//! * **plausible**: the fraction of samples whose labelled fingers (a class counts with ≥ 4 of
//!   2048 points, scaled to the cloud size) include the thumb and at least one other finger
//!   (an opposition grasp), and the fraction whose finger set occurs among the training maps;
//! * **diversity**: the mean, over pairs of the N samples of one object, of the fraction of
//!   points labelled differently.
//!
//! The **prior baseline** draws every point's class independently from the training class
//! frequencies; it is scored the same way.

use anyhow::Result;
use burn::prelude::*;
use burn::tensor::activation::softmax;
use serde::{Deserialize, Serialize};

use crate::data::{MapData, Sample, Split, eval_subset, finger_set, learn_rng, min_finger_points, normals};
use crate::model::cvae::{CLASSES, Cvae};
use crate::model::geom::BatchGeom;
use crate::train::cvae::TrainConfig;
use dexfarm::rng::RngExt;

/// Scores of one method.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct MapScores {
    /// Ground-truth maps scored.
    pub maps: usize,
    /// Objects.
    pub objects: usize,
    /// Samples per object.
    pub samples: usize,
    /// Best-of-N IoU per class 1..=5 (None where no map had the class).
    pub iou: [Option<f64>; 5],
    /// Mean of the defined per-class IoUs.
    pub mean_iou: f64,
    /// Fraction of samples with thumb + at least one other finger.
    pub plausible_opposition: f64,
    /// Fraction of samples whose finger set occurs among the training maps.
    pub plausible_seen: f64,
    /// Mean pairwise disagreement among the samples of an object.
    pub diversity: f64,
}

/// The CVAE's and the prior's scores.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Metrics {
    /// The model.
    pub cvae: MapScores,
    /// The class-prior baseline.
    pub prior: MapScores,
}

/// Sample `n` maps (labels per point, argmax) for one cloud `xyz` (`[P·3]`, m).
pub fn sample_maps(
    model: &Cvae,
    cfg: &TrainConfig,
    xyz: &[f32],
    n: usize,
    seed: u64,
    device: &Device,
) -> (Vec<Vec<u8>>, Vec<Vec<f32>>) {
    let p = xyz.len() / 3;
    let rep: Vec<f32> = (0..n).flat_map(|_| xyz.iter().copied()).collect();
    let g = BatchGeom::new(&rep, n, p, &cfg.model.backbone.level_specs());
    let mut z = normals(&mut learn_rng(seed, 0x5a5a, p as u64), n * cfg.model.latent);
    if cfg.snap_anchors {
        model.snap_anchors(&mut z, cfg.model.latent, xyz);
    }
    let z = Tensor::from_data(TensorData::new(z, [n, cfg.model.latent]), device);
    let probs = softmax(model.decode(&g, z), 2).into_data();
    let v: &[f32] = probs.as_slice::<f32>().expect("f32 probabilities");
    let mut labels = Vec::with_capacity(n);
    let mut pr = Vec::with_capacity(n);
    for s in 0..n {
        let chunk = &v[s * p * CLASSES..(s + 1) * p * CLASSES];
        labels.push(
            chunk
                .chunks(CLASSES)
                .map(|c| (0..CLASSES).max_by(|&a, &b| c[a].total_cmp(&c[b])).unwrap_or(0) as u8)
                .collect(),
        );
        pr.push(chunk.to_vec());
    }
    (labels, pr)
}

fn iou_of(gt: &[u8], s: &[u8], c: u8) -> Option<f64> {
    let (mut i, mut u) = (0usize, 0usize);
    for (a, b) in gt.iter().zip(s) {
        let (x, y) = (*a == c, *b == c);
        i += usize::from(x && y);
        u += usize::from(x || y);
    }
    (u > 0).then(|| i as f64 / u as f64)
}

/// Score sample sets against ground-truth maps: `per_object` holds (ground-truth maps, samples)
/// on the same points.
pub fn score(
    per_object: &[(Vec<Vec<u8>>, Vec<Vec<u8>>)],
    seen: &std::collections::BTreeSet<u8>,
) -> MapScores {
    let mut sums = [0.0f64; 5];
    let mut counts = [0usize; 5];
    let (mut maps, mut samples_total, mut opp, mut seen_n, mut div_sum, mut div_n) =
        (0usize, 0usize, 0usize, 0usize, 0.0f64, 0usize);
    for (gts, samples) in per_object {
        let p = samples.first().map_or(0, Vec::len);
        let mp = min_finger_points(p);
        for s in samples {
            let fs = finger_set(s, mp);
            samples_total += 1;
            opp += usize::from(fs & 1 != 0 && fs & !1 != 0);
            seen_n += usize::from(seen.contains(&fs));
        }
        for a in 0..samples.len() {
            for b in a + 1..samples.len() {
                let d = samples[a].iter().zip(&samples[b]).filter(|(x, y)| x != y).count();
                div_sum += d as f64 / p.max(1) as f64;
                div_n += 1;
            }
        }
        for gt in gts {
            maps += 1;
            let present: Vec<u8> = (1..CLASSES as u8).filter(|c| gt.contains(c)).collect();
            let best = samples
                .iter()
                .map(|s| {
                    let v: Vec<f64> = present.iter().map(|&c| iou_of(gt, s, c).unwrap_or(0.0)).collect();
                    (
                        if v.is_empty() {
                            0.0
                        } else {
                            v.iter().sum::<f64>() / v.len() as f64
                        },
                        s,
                    )
                })
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, s)) = best {
                for c in 1..CLASSES as u8 {
                    if let Some(v) = iou_of(gt, s, c) {
                        sums[c as usize - 1] += v;
                        counts[c as usize - 1] += 1;
                    }
                }
            }
        }
    }
    let iou: [Option<f64>; 5] = std::array::from_fn(|c| (counts[c] > 0).then(|| sums[c] / counts[c] as f64));
    let defined: Vec<f64> = iou.iter().flatten().copied().collect();
    MapScores {
        maps,
        objects: per_object.len(),
        samples: per_object.first().map_or(0, |o| o.1.len()),
        iou,
        mean_iou: if defined.is_empty() {
            0.0
        } else {
            defined.iter().sum::<f64>() / defined.len() as f64
        },
        plausible_opposition: opp as f64 / samples_total.max(1) as f64,
        plausible_seen: seen_n as f64 / samples_total.max(1) as f64,
        diversity: if div_n == 0 { 0.0 } else { div_sum / div_n as f64 },
    }
}

/// Metrics of `model` on a split, with `n` samples per object.
pub fn evaluate(model: &Cvae, data: &MapData, cfg: &TrainConfig, split: Split, n: usize) -> Result<Metrics> {
    let device = crate::train::compute_device();
    let model = model.valid().to_device(&device);
    let points = cfg.model.backbone.points;
    // ground-truth maps per object, streamed shard by shard
    let objects = data.objects_of(split);
    let mut gts: Vec<Vec<Sample>> = vec![Vec::new(); data.objects.len()];
    for s in 0..data.shard_count() {
        for m in data.read_shard(s)? {
            if data.split[m.object] == split {
                let o = m.object;
                gts[o].push(m);
            }
        }
    }
    let total: u64 = data.train_counts.iter().sum::<u64>().max(1);
    let cdf: Vec<f64> = data
        .train_counts
        .iter()
        .scan(0.0, |a, &c| {
            *a += c as f64 / total as f64;
            Some(*a)
        })
        .collect();
    let mut ours = Vec::new();
    let mut prior = Vec::new();
    for &o in &objects {
        if gts[o].is_empty() {
            continue;
        }
        let obj = &data.objects[o];
        let idx = eval_subset(cfg.seed, &obj.object_id, obj.points.len(), points);
        let xyz: Vec<f32> = idx.iter().flat_map(|&i| obj.points[i]).collect();
        let gt: Vec<Vec<u8>> = gts[o]
            .iter()
            .map(|m| idx.iter().map(|&i| m.omega[i]).collect())
            .collect();
        let seed = cfg.seed ^ dexfarm::rng::fnv1a64(obj.object_id.as_bytes());
        let (samples, _) = sample_maps(&model, cfg, &xyz, n, seed, &device);
        let mut r = learn_rng(seed, 0x0050_5249_4f52, 0);
        let ps: Vec<Vec<u8>> = (0..n)
            .map(|_| {
                (0..idx.len())
                    .map(|_| {
                        let u: f64 = r.random_range(0.0..1.0);
                        cdf.iter().position(|&c| u < c).unwrap_or(CLASSES - 1) as u8
                    })
                    .collect()
            })
            .collect();
        ours.push((gt.clone(), samples));
        prior.push((gt, ps));
    }
    Ok(Metrics {
        cvae: score(&ours, &data.train_finger_sets),
        prior: score(&prior, &data.train_finger_sets),
    })
}

/// A markdown table of the metrics.
pub fn table(m: &Metrics) -> String {
    let f = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.3}"));
    let row = |name: &str, s: &MapScores| {
        format!(
            "| {name} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
            f(s.iou[0]),
            f(s.iou[1]),
            f(s.iou[2]),
            f(s.iou[3]),
            f(s.iou[4]),
            s.mean_iou,
            s.plausible_opposition,
            s.plausible_seen,
            s.diversity
        )
    };
    let mut t = format!(
        "{} validation maps on {} objects, best of {} samples each\n\n| method | IoU thumb | IoU index | IoU middle | IoU ring | IoU little | mean IoU | plausible (opposition) | plausible (seen set) | diversity |\n|---|---|---|---|---|---|---|---|---|---|\n",
        m.cvae.maps, m.cvae.objects, m.cvae.samples
    );
    t += &row("CoSe-CVAE", &m.cvae);
    t += &row("class prior", &m.prior);
    t
}
