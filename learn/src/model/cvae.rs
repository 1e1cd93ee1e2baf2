//! The contact semantic CVAE (CoSe-CVAE, ContactDexNet §"Contact Semantic CVAE").
//!
//! * Encoder: PointNet++ over the object cloud O with the one-hot map Ω (N × 6) and the point
//!   coordinates as point features → global feature → μ, log σ².
//! * Decoder: PointNet++ over O with z broadcast to every point (and the coordinates) as point
//!   features → set abstraction down to a global feature, to which z is appended again →
//!   feature propagation back to every point → logits over the 6 classes (0 none, 1 thumb …
//!   5 little).
//! * Loss: class-weighted cross-entropy (mean over points and batch) + β · KL(q(z | Ω, O) ‖ N(0, I))
//!   (summed over latent dimensions, mean over the batch).
//!
//! **Structured latent** (the presets' default; each part is a [`CvaeConfig`] setting, off in
//! runs made before it existed). The plain model above never left the class prior on our data:
//! its decoder did not learn to use z before the KL removed it. Three changes make z carry
//! where the fingers are:
//! * the coordinates enter both networks with Fourier features (`fourier_octaves`);
//! * the encoder also pools, per finger class, the class's fraction and the first and second
//!   moments of its points' coordinates (`class_pooling`, [`class_moments`]);
//! * the first 15 dimensions of z *are* the five fingers' anchor points in the object frame
//!   (`direct_anchors`, units of [`ANCHOR_UNIT_M`]), μ there starts at each class's centroid,
//!   and every decoder point sees its distance to each anchor and a 2 cm bump of it
//!   (`anchors`). Sampling z ~ N(0, I) draws the fingers' places; `snap_anchors` (on by default
//!   in training runs) moves each onto the nearest cloud point before decoding.
//!
//! log σ² starts at [`LOGVAR_START`] so that the noise of z does not hide μ at the start.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use serde::{Deserialize, Serialize};

use crate::model::geom::BatchGeom;
use crate::model::pointnet::{
    BackboneConfig, COORD_SCALE_M, Encoder, FeaturePropagation, SaConfig, coord_encoding, coord_features,
};

/// Semantic classes of Ω: 0 none, 1 thumb, 2 index, 3 middle, 4 ring, 5 little.
pub const CLASSES: usize = 6;

/// Network sizes of the CVAE.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CvaeConfig {
    /// The PointNet++ backbone (used by the encoder and by the decoder's abstraction path).
    pub backbone: BackboneConfig,
    /// Feature-propagation MLPs of the decoder, coarsest first: global → last level, …, level 1 → points.
    pub fp_mlp: Vec<Vec<usize>>,
    /// Latent size.
    pub latent: usize,
    /// Fourier octaves of the point coordinates fed to the encoder and decoder (0: the
    /// coordinates alone, as in runs made before this setting existed).
    #[serde(default)]
    pub fourier_octaves: usize,
    /// Latent anchors of the decoder (0: none, as in runs made before this setting existed): a
    /// linear map of z gives this many points `a_k(z)` in the object frame, and every point's
    /// decoder input gets its distance to each, `‖x − a_k‖` and `exp(−(‖x − a_k‖ / 2 cm)²)`. A
    /// finger's patch is a few centimetres around one place, which these features make easy to
    /// draw from z.
    #[serde(default)]
    pub anchors: usize,
    /// Class-wise moment pooling in the encoder (off in runs made before this setting existed):
    /// besides the PointNet++ global feature, μ and log σ² see, for every finger class, the
    /// fraction of points with that class and the mean and second moments of their coordinates,
    /// i.e. where each finger's patch is and how it extends.
    #[serde(default)]
    pub class_pooling: bool,
    /// With `class_pooling` and 5 `anchors`: the anchors are the first 15 latent dimensions
    /// themselves (finger c's at dimensions 3(c−1) … 3c−1, in units of [`ANCHOR_UNIT_M`] in the object frame),
    /// and the encoder's μ there starts from the centroid of class c's points. The prior
    /// z ~ N(0, I) then draws each finger's place with σ = [`ANCHOR_UNIT_M`] about the object
    /// frame's origin.
    #[serde(default)]
    pub direct_anchors: bool,
}

impl CvaeConfig {
    /// The preset that trains on 2 CPU cores: 512 points, two levels, latent 16 with the
    /// structured latent (4 Fourier octaves, class pooling, the finger anchors in z).
    pub fn small() -> Self {
        Self {
            backbone: BackboneConfig {
                points: 512,
                sa: vec![
                    SaConfig {
                        centres: 128,
                        radius_m: 0.03,
                        samples: 16,
                        mlp: vec![32, 32, 64],
                    },
                    SaConfig {
                        centres: 32,
                        radius_m: 0.08,
                        samples: 16,
                        mlp: vec![64, 64, 128],
                    },
                ],
                global_mlp: vec![128, 256],
            },
            fp_mlp: vec![vec![128, 128], vec![128, 64], vec![64, 64]],
            latent: 16,
            fourier_octaves: 4,
            anchors: CLASSES - 1,
            class_pooling: true,
            direct_anchors: true,
        }
    }

    /// Paper-sized: the full 2048-point cloud, PointNet++ SSG widths, latent 64, with the same
    /// structured latent as [`CvaeConfig::small`].
    pub fn paper() -> Self {
        Self {
            backbone: BackboneConfig {
                points: 2048,
                sa: vec![
                    SaConfig {
                        centres: 512,
                        radius_m: 0.02,
                        samples: 32,
                        mlp: vec![64, 64, 128],
                    },
                    SaConfig {
                        centres: 128,
                        radius_m: 0.05,
                        samples: 64,
                        mlp: vec![128, 128, 256],
                    },
                ],
                global_mlp: vec![256, 512, 1024],
            },
            fp_mlp: vec![vec![256, 256], vec![256, 128], vec![128, 128, 128]],
            latent: 64,
            fourier_octaves: 4,
            anchors: CLASSES - 1,
            class_pooling: true,
            direct_anchors: true,
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> anyhow::Result<Self> {
        match name {
            "small" => Ok(Self::small()),
            "paper" => Ok(Self::paper()),
            other => anyhow::bail!("preset: unknown preset `{other}` (small, paper)"),
        }
    }

    /// Check the sizes fit together.
    pub fn validate(&self) -> anyhow::Result<()> {
        let b = &self.backbone;
        anyhow::ensure!(!b.sa.is_empty(), "backbone.sa: at least one level");
        anyhow::ensure!(
            self.fp_mlp.len() == b.sa.len() + 1,
            "fp_mlp: {} stages for {} levels (needs levels + 1)",
            self.fp_mlp.len(),
            b.sa.len()
        );
        let mut n = b.points;
        for (i, s) in b.sa.iter().enumerate() {
            anyhow::ensure!(
                s.centres <= n && s.centres > 0,
                "backbone.sa[{i}].centres: {} of {} points",
                s.centres,
                n
            );
            anyhow::ensure!(s.radius_m > 0.0, "backbone.sa[{i}].radius_m must be > 0");
            anyhow::ensure!(
                !s.mlp.is_empty() && s.samples > 0,
                "backbone.sa[{i}]: empty mlp or samples"
            );
            n = s.centres;
        }
        anyhow::ensure!(
            !self.direct_anchors
                || (self.class_pooling && self.anchors == CLASSES - 1 && self.latent >= 3 * self.anchors),
            "direct_anchors needs class_pooling, 5 anchors and a latent of at least 15"
        );
        anyhow::ensure!(
            !b.global_mlp.is_empty() && self.fp_mlp.iter().all(|m| !m.is_empty()) && self.latent > 0,
            "empty global_mlp, fp_mlp stage or latent"
        );
        Ok(())
    }
}

/// The CoSe-CVAE.
#[derive(Module, Debug)]
pub struct Cvae {
    enc: Encoder,
    mu: Linear,
    logvar: Linear,
    dec: Encoder,
    fp: Vec<FeaturePropagation>,
    head: Linear,
    anchor: Option<Linear>,
    fourier_octaves: usize,
    anchors: usize,
    class_pooling: bool,
    direct_anchors: bool,
}

/// Reads every parameter once, so burn's lazy initialisation happens in module order (see
/// [`Cvae::new`]).
pub(crate) struct Touch;
impl burn::module::ModuleVisitor for Touch {
    fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
        let _ = p.val();
    }
}

/// The posterior's log σ² starts here (σ ≈ 0.05): with the default start near σ = 1 the noise
/// of z swamps the encoder's μ, the decoder learns to ignore z, and the KL then removes what is
/// left (posterior collapse, measured on the `dlr_hit2` maps of a 24-grasp farm).
pub const LOGVAR_START: f32 = -6.0;

/// The log σ² layer: see [`small_layer`], bias [`LOGVAR_START`].
fn logvar_layer(input: usize, latent: usize, device: &Device) -> Linear {
    small_layer(input, latent, LOGVAR_START, device)
}

/// A linear layer with the default weights scaled by 0.1 and a constant bias, so its output
/// starts near `bias` whatever the input.
fn small_layer(input: usize, output: usize, bias: f32, device: &Device) -> Linear {
    let mut l = LinearConfig::new(input, output).init(device);
    l.weight = burn::module::Param::from_tensor(l.weight.val().mul_scalar(0.1).detach());
    l.bias = Some(burn::module::Param::from_tensor(Tensor::full(
        [output],
        bias,
        device,
    )));
    l
}

/// The length unit of the anchor dimensions of z (`direct_anchors`), m: the prior N(0, I) puts a
/// finger within about ±10 cm (2σ) of the object frame's origin, the centre of the object's cloud,
/// where the patch centroids of the training maps lie.
pub const ANCHOR_UNIT_M: f32 = 0.05;

/// Where the anchor of a finger absent from a map starts, in units of [`ANCHOR_UNIT_M`]: 20 cm
/// out along x, beyond the reach of its 2 cm bumps on the built-in objects.
pub const ABSENT_ANCHOR: f32 = 4.0;

fn dist2(p: &[f32], a: &[f32; 3]) -> f32 {
    (p[0] - a[0]).powi(2) + (p[1] - a[1]).powi(2) + (p[2] - a[2]).powi(2)
}

/// Moments per finger class of [`class_moments`]: the fraction, 3 means, 6 second moments.
pub const CLASS_MOMENTS: usize = 10;

/// `[B, 5·CLASS_MOMENTS]`: for every finger class c = 1 … 5 of the one-hot maps `[B, N, 6]`, the
/// fraction of points with class c, then the mean of their coordinates and of the products
/// x_i·x_j (i ≤ j), in units of [`COORD_SCALE_M`] (zeros when the class is absent).
pub fn class_moments(g: &BatchGeom, onehot: Tensor<3>, device: &Device) -> Tensor<2> {
    let (b, n) = (g.batch, g.points);
    let x = coord_features(g, device);
    let cols = |i: usize| x.clone().narrow(2, i, 1);
    let mut f = vec![Tensor::ones([b, n, 1], device), x.clone()];
    for i in 0..3 {
        for j in i..3 {
            f.push(cols(i) * cols(j));
        }
    }
    let f = Tensor::cat(f, 2); // [B, N, 10]
    let w = onehot.narrow(2, 1, CLASSES - 1); // [B, N, 5]
    let sums = w.clone().swap_dims(1, 2).matmul(f); // [B, 5, 10]
    let count = w.sum_dim(1).swap_dims(1, 2); // [B, 5, 1]
    let means = sums / count.clone().add_scalar(1e-6);
    let frac = count.div_scalar(n as f32);
    let out = Tensor::cat(vec![frac, means.narrow(2, 1, CLASS_MOMENTS - 1)], 2);
    out.reshape([b, (CLASSES - 1) * CLASS_MOMENTS])
}

/// Output of a training forward pass.
pub struct CvaeOut {
    /// Logits `[B, N, 6]`.
    pub logits: Tensor<3>,
    /// Posterior mean `[B, Z]`.
    pub mu: Tensor<2>,
    /// Posterior log-variance `[B, Z]`.
    pub logvar: Tensor<2>,
}

impl Cvae {
    /// A freshly initialised model.
    pub fn new(cfg: &CvaeConfig, device: &Device) -> Self {
        let b = &cfg.backbone;
        let cw = 3 + 6 * cfg.fourier_octaves;
        let enc = Encoder::new(cw + CLASSES, b, device);
        let gw = b.global_width();
        let dw = cw + cfg.latent + 2 * cfg.anchors;
        let dec = Encoder::new(dw, b, device);
        // decoder feature propagation: global → level L → … → level 0 (the input features)
        let level_widths: Vec<usize> = std::iter::once(dw)
            .chain(b.sa.iter().map(|s| *s.mlp.last().expect("mlp")))
            .collect();
        let mut fp = Vec::new();
        // the first stage sees the global feature and z (a direct route for the latent code)
        let mut coarse = gw + cfg.latent;
        for (stage, widths) in cfg.fp_mlp.iter().enumerate() {
            let skip = level_widths[level_widths.len() - 1 - stage];
            fp.push(FeaturePropagation::new(coarse, skip, widths, device));
            coarse = *widths.last().expect("fp mlp");
        }
        let ew = gw
            + if cfg.class_pooling {
                CLASS_MOMENTS * (CLASSES - 1)
            } else {
                0
            };
        let m = Self {
            enc,
            mu: if cfg.direct_anchors {
                small_layer(ew, cfg.latent, 0.0, device)
            } else {
                LinearConfig::new(ew, cfg.latent).init(device)
            },
            logvar: logvar_layer(ew, cfg.latent, device),
            dec,
            fp,
            head: LinearConfig::new(coarse, CLASSES).init(device),
            anchor: (cfg.anchors > 0 && !cfg.direct_anchors)
                .then(|| LinearConfig::new(cfg.latent, 3 * cfg.anchors).init(device)),
            fourier_octaves: cfg.fourier_octaves,
            anchors: cfg.anchors,
            class_pooling: cfg.class_pooling,
            direct_anchors: cfg.direct_anchors,
        };
        // burn initialises parameters lazily, on first use, from the RNG of whichever thread
        // touches them first; touch them all here, in module order, so the weights depend only
        // on the device seed
        m.visit(&mut Touch);
        m
    }

    /// Posterior (μ, log σ²) of maps `onehot` `[B, N, 6]` on the clouds of `g`.
    pub fn encode(&self, g: &BatchGeom, onehot: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        let device = onehot.device();
        let moments = self
            .class_pooling
            .then(|| class_moments(g, onehot.clone(), &device));
        let x = Tensor::cat(vec![coord_encoding(g, self.fourier_octaves, &device), onehot], 2);
        let (_, mut global) = self.enc.forward(x, g);
        let mut centroids = None;
        if let Some(m) = moments {
            if self.direct_anchors {
                let [b, _] = m.dims();
                let m3 = m.clone().reshape([b, CLASSES - 1, CLASS_MOMENTS]);
                let absent = m3
                    .clone()
                    .narrow(2, 0, 1)
                    .equal_elem(0.0)
                    .float()
                    .mul_scalar(ABSENT_ANCHOR); // [B, 5, 1]
                let shift = Tensor::cat(vec![absent, Tensor::zeros([b, CLASSES - 1, 2], &device)], 2);
                centroids = Some(
                    (m3.narrow(2, 1, 3).mul_scalar(COORD_SCALE_M / ANCHOR_UNIT_M) + shift)
                        .reshape([b, 3 * (CLASSES - 1)]),
                );
            }
            global = Tensor::cat(vec![global, m], 1);
        }
        let mut mu = self.mu.forward(global.clone());
        if let Some(c) = centroids {
            // the anchor dimensions of μ start at the class centroids
            let [b, zd] = mu.dims();
            mu = mu + Tensor::cat(vec![c, Tensor::zeros([b, zd - 3 * (CLASSES - 1)], &device)], 1);
        }
        (mu, self.logvar.forward(global).clamp(-10.0, 10.0))
    }

    /// Logits `[B, N, 6]` for latent codes `z` `[B, Z]` on the clouds of `g`.
    pub fn decode(&self, g: &BatchGeom, z: Tensor<2>) -> Tensor<3> {
        let a = if self.direct_anchors {
            Some(
                z.clone()
                    .narrow(1, 0, 3 * self.anchors)
                    .mul_scalar(ANCHOR_UNIT_M / COORD_SCALE_M),
            )
        } else {
            self.anchor.as_ref().map(|lin| lin.forward(z.clone()))
        };
        self.decode_anchored(g, z, a)
    }

    /// [`Cvae::decode`] with given anchors.
    pub fn decode_anchored(&self, g: &BatchGeom, z: Tensor<2>, anchors: Option<Tensor<2>>) -> Tensor<3> {
        let device = z.device();
        let [b, zd] = z.dims();
        let zb = z.clone().unsqueeze_dim::<3>(1).expand([b, g.points, zd]);
        let mut parts = vec![coord_encoding(g, self.fourier_octaves, &device), zb];
        if let Some(a) = anchors {
            parts.push(self.anchor_features(g, a));
        }
        let x0 = Tensor::cat(parts, 2);
        let (levels, global) = self.dec.forward(x0, g);
        let top = levels.len() - 1;
        let mut x = self.fp[0].forward_global(Tensor::cat(vec![global, z], 1), levels[top].clone());
        for stage in 1..self.fp.len() {
            let fine = top - stage;
            x = self.fp[stage].forward(x, levels[fine].clone(), &g.interps[fine]);
        }
        self.head.forward(x)
    }

    /// `[B, N, 2A]`: per point, the distances to the anchors `a` (`[B, 3A]`, in units of
    /// [`COORD_SCALE_M`] like the coordinate features) and their 2 cm Gaussian bumps.
    fn anchor_features(&self, g: &BatchGeom, a: Tensor<2>) -> Tensor<3> {
        let device = a.device();
        let (b, n, k) = (g.batch, g.points, self.anchors);
        let x = coord_features(g, &device)
            .unsqueeze_dim::<4>(2)
            .expand([b, n, k, 3]);
        let a = a.reshape([b, 1, k, 3]).expand([b, n, k, 3]);
        let d2 = (x - a).powi_scalar(2).sum_dim(3).reshape([b, n, k]);
        let d = d2.clone().add_scalar(1e-6).sqrt();
        let s = 0.02 / COORD_SCALE_M;
        let bump = d2.div_scalar(-s * s).exp();
        Tensor::cat(vec![d, bump], 2)
    }

    /// For `direct_anchors` models: latent codes `z` (`[n·Z]`, row-major) with each finger anchor
    /// moved onto the nearest point of the cloud `xyz` (`[P·3]`, m, object frame). A prior draw
    /// puts a finger anywhere within about ±10 cm; the decoder has only learnt anchors at patch
    /// centroids, on or just under the surface. Other models: `z` unchanged.
    pub fn snap_anchors(&self, z: &mut [f32], latent: usize, xyz: &[f32]) {
        if !self.direct_anchors {
            return;
        }
        for row in z.chunks_exact_mut(latent) {
            for k in 0..self.anchors {
                let a: [f32; 3] = std::array::from_fn(|d| row[3 * k + d] * ANCHOR_UNIT_M);
                let best = xyz
                    .chunks_exact(3)
                    .min_by(|p, q| dist2(p, &a).total_cmp(&dist2(q, &a)));
                if let Some(p) = best {
                    for d in 0..3 {
                        row[3 * k + d] = p[d] / ANCHOR_UNIT_M;
                    }
                }
            }
        }
    }

    /// Training pass with reparameterisation noise `eps` `[B, Z]` (drawn by the caller from the seed).
    pub fn forward(&self, g: &BatchGeom, onehot: Tensor<3>, eps: Tensor<2>) -> CvaeOut {
        let (mu, logvar) = self.encode(g, onehot);
        let z = mu.clone() + logvar.clone().mul_scalar(0.5).exp() * eps;
        CvaeOut {
            logits: self.decode(g, z),
            mu,
            logvar,
        }
    }
}

/// The loss terms of one batch.
pub struct Loss {
    /// recon + β·kl.
    pub total: Tensor<1>,
    /// Class-weighted cross-entropy, mean over points and batch.
    pub recon: Tensor<1>,
    /// KL to N(0, I), summed over latent dimensions, mean over the batch.
    pub kl: Tensor<1>,
}

/// `target_weighted` is `[B, N, 6]`: ω_c at the true class of each point, 0 elsewhere.
pub fn loss(out: &CvaeOut, target_weighted: Tensor<3>, beta: f32) -> Loss {
    let [b, n, _] = out.logits.dims();
    let logp = log_softmax(out.logits.clone(), 2);
    let recon = (logp * target_weighted).sum().neg().div_scalar((b * n) as f32);
    let kl = (out.logvar.clone().add_scalar(1.0) - out.mu.clone().powi_scalar(2) - out.logvar.clone().exp())
        .sum()
        .mul_scalar(-0.5 / b as f32);
    Loss {
        total: recon.clone() + kl.clone().mul_scalar(beta),
        recon,
        kl,
    }
}

/// Class weights ω_c ∝ f_c^(−power), normalised so that Σ_c f_c ω_c = 1 (a class never seen gets
/// the largest weight of the seen ones). `power` 0 gives plain cross-entropy, 1 inverse frequency.
pub fn class_weights(counts: &[u64; CLASSES], power: f64) -> [f32; CLASSES] {
    let total: u64 = counts.iter().sum::<u64>().max(1);
    let f: Vec<f64> = counts.iter().map(|&c| c as f64 / total as f64).collect();
    let mut w: Vec<f64> = f
        .iter()
        .map(|&x| if x > 0.0 { x.powf(-power) } else { f64::NAN })
        .collect();
    let maxw = w.iter().copied().filter(|x| x.is_finite()).fold(1.0, f64::max);
    for x in &mut w {
        if !x.is_finite() {
            *x = maxw;
        }
    }
    let norm: f64 = f.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>().max(1e-12);
    let mut out = [0f32; CLASSES];
    for c in 0..CLASSES {
        out[c] = (w[c] / norm) as f32;
    }
    out
}
