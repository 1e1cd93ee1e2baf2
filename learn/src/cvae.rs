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

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use serde::{Deserialize, Serialize};

use crate::geom::BatchGeom;
use crate::pointnet::{coord_features, BackboneConfig, Encoder, FeaturePropagation, SaConfig};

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
}

impl CvaeConfig {
    /// The preset that trains on 2 CPU cores: 512 points, two levels, latent 16.
    pub fn small() -> Self {
        Self {
            backbone: BackboneConfig {
                points: 512,
                sa: vec![
                    SaConfig { centres: 128, radius_m: 0.03, samples: 16, mlp: vec![32, 32, 64] },
                    SaConfig { centres: 32, radius_m: 0.08, samples: 16, mlp: vec![64, 64, 128] },
                ],
                global_mlp: vec![128, 256],
            },
            fp_mlp: vec![vec![128, 128], vec![128, 64], vec![64, 64]],
            latent: 16,
        }
    }

    /// Paper-sized: the full 2048-point cloud, PointNet++ SSG widths, latent 64.
    pub fn paper() -> Self {
        Self {
            backbone: BackboneConfig {
                points: 2048,
                sa: vec![
                    SaConfig { centres: 512, radius_m: 0.02, samples: 32, mlp: vec![64, 64, 128] },
                    SaConfig { centres: 128, radius_m: 0.05, samples: 64, mlp: vec![128, 128, 256] },
                ],
                global_mlp: vec![256, 512, 1024],
            },
            fp_mlp: vec![vec![256, 256], vec![256, 128], vec![128, 128, 128]],
            latent: 64,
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
        anyhow::ensure!(self.fp_mlp.len() == b.sa.len() + 1, "fp_mlp: {} stages for {} levels (needs levels + 1)", self.fp_mlp.len(), b.sa.len());
        let mut n = b.points;
        for (i, s) in b.sa.iter().enumerate() {
            anyhow::ensure!(s.centres <= n && s.centres > 0, "backbone.sa[{i}].centres: {} of {} points", s.centres, n);
            anyhow::ensure!(s.radius_m > 0.0, "backbone.sa[{i}].radius_m must be > 0");
            anyhow::ensure!(!s.mlp.is_empty() && s.samples > 0, "backbone.sa[{i}]: empty mlp or samples");
            n = s.centres;
        }
        anyhow::ensure!(!b.global_mlp.is_empty() && self.fp_mlp.iter().all(|m| !m.is_empty()) && self.latent > 0, "empty global_mlp, fp_mlp stage or latent");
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
}

/// Reads every parameter once, so burn's lazy initialisation happens in module order (see
/// [`Cvae::new`]).
pub(crate) struct Touch;
impl burn::module::ModuleVisitor for Touch {
    fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
        let _ = p.val();
    }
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
        let enc = Encoder::new(3 + CLASSES, b, device);
        let gw = b.global_width();
        let dec = Encoder::new(3 + cfg.latent, b, device);
        // decoder feature propagation: global → level L → … → level 0 (the input features)
        let level_widths: Vec<usize> = std::iter::once(3 + cfg.latent).chain(b.sa.iter().map(|s| *s.mlp.last().expect("mlp"))).collect();
        let mut fp = Vec::new();
        // the first stage sees the global feature and z (a direct route for the latent code)
        let mut coarse = gw + cfg.latent;
        for (stage, widths) in cfg.fp_mlp.iter().enumerate() {
            let skip = level_widths[level_widths.len() - 1 - stage];
            fp.push(FeaturePropagation::new(coarse, skip, widths, device));
            coarse = *widths.last().expect("fp mlp");
        }
        let m = Self { enc, mu: LinearConfig::new(gw, cfg.latent).init(device), logvar: LinearConfig::new(gw, cfg.latent).init(device), dec, fp, head: LinearConfig::new(coarse, CLASSES).init(device) };
        // burn initialises parameters lazily, on first use, from the RNG of whichever thread
        // touches them first; touch them all here, in module order, so the weights depend only
        // on the device seed
        m.visit(&mut Touch);
        m
    }

    /// Posterior (μ, log σ²) of maps `onehot` `[B, N, 6]` on the clouds of `g`.
    pub fn encode(&self, g: &BatchGeom, onehot: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::cat(vec![coord_features(g, &onehot.device()), onehot], 2);
        let (_, global) = self.enc.forward(x, g);
        (self.mu.forward(global.clone()), self.logvar.forward(global).clamp(-10.0, 10.0))
    }

    /// Logits `[B, N, 6]` for latent codes `z` `[B, Z]` on the clouds of `g`.
    pub fn decode(&self, g: &BatchGeom, z: Tensor<2>) -> Tensor<3> {
        let device = z.device();
        let [b, zd] = z.dims();
        let zb = z.clone().unsqueeze_dim::<3>(1).expand([b, g.points, zd]);
        let x0 = Tensor::cat(vec![coord_features(g, &device), zb], 2);
        let (levels, global) = self.dec.forward(x0, g);
        let top = levels.len() - 1;
        let mut x = self.fp[0].forward_global(Tensor::cat(vec![global, z], 1), levels[top].clone());
        for stage in 1..self.fp.len() {
            let fine = top - stage;
            x = self.fp[stage].forward(x, levels[fine].clone(), &g.interps[fine]);
        }
        self.head.forward(x)
    }

    /// Training pass with reparameterisation noise `eps` `[B, Z]` (drawn by the caller from the seed).
    pub fn forward(&self, g: &BatchGeom, onehot: Tensor<3>, eps: Tensor<2>) -> CvaeOut {
        let (mu, logvar) = self.encode(g, onehot);
        let z = mu.clone() + logvar.clone().mul_scalar(0.5).exp() * eps;
        CvaeOut { logits: self.decode(g, z), mu, logvar }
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
    let kl = (out.logvar.clone().add_scalar(1.0) - out.mu.clone().powi_scalar(2) - out.logvar.clone().exp()).sum().mul_scalar(-0.5 / b as f32);
    Loss { total: recon.clone() + kl.clone().mul_scalar(beta), recon, kl }
}

/// Class weights ω_c ∝ f_c^(−power), normalised so that Σ_c f_c ω_c = 1 (a class never seen gets
/// the largest weight of the seen ones). `power` 0 gives plain cross-entropy, 1 inverse frequency.
pub fn class_weights(counts: &[u64; CLASSES], power: f64) -> [f32; CLASSES] {
    let total: u64 = counts.iter().sum::<u64>().max(1);
    let f: Vec<f64> = counts.iter().map(|&c| c as f64 / total as f64).collect();
    let mut w: Vec<f64> = f.iter().map(|&x| if x > 0.0 { x.powf(-power) } else { f64::NAN }).collect();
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
