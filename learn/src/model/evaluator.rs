//! PointNetGPD++, the grasp evaluator's network (ContactDexNet, "Grasp Evaluation Model"): two
//! PointNet++ encoders — the hand point cloud H at the grasp and the partial scene points P inside
//! the crop cylinder around the grasp, both in the hand (wrist) frame — whose global features are
//! concatenated and classified into 3 classes (0 collision, 1 negative, 2 positive) with
//! cross-entropy ([`gpd_loss`]). Its samples are [`crate::data::evaluator`], its training
//! [`crate::train::evaluator`] (Adam; paper: lr 1e-3).

use anyhow::Result;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{log_softmax, relu};
use serde::{Deserialize, Serialize};

use crate::model::geom::BatchGeom;
use crate::model::pointnet::{BackboneConfig, Encoder, SaConfig, coord_features};

/// Classes of a scene grasp: 0 collision, 1 negative, 2 positive.
pub const GPD_CLASSES: usize = 3;

/// Model sizes.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GpdConfig {
    /// Encoder of the hand cloud H.
    pub hand: BackboneConfig,
    /// Encoder of the cropped scene points P.
    pub scene: BackboneConfig,
    /// Hidden widths of the classifier on the concatenated global features.
    pub head: Vec<usize>,
}

fn backbone(
    points: usize,
    centres: [usize; 2],
    radii_m: [f32; 2],
    samples: usize,
    widths: [[usize; 3]; 2],
    global: Vec<usize>,
) -> BackboneConfig {
    BackboneConfig {
        points,
        sa: (0..2)
            .map(|i| SaConfig {
                centres: centres[i],
                radius_m: radii_m[i],
                samples,
                mlp: widths[i].to_vec(),
            })
            .collect(),
        global_mlp: global,
    }
}

impl GpdConfig {
    /// Trains on 2 CPU cores: 256 points per cloud.
    pub fn small() -> Self {
        let b = || {
            backbone(
                256,
                [64, 16],
                [0.03, 0.08],
                16,
                [[32, 32, 64], [64, 64, 128]],
                vec![128, 256],
            )
        };
        Self {
            hand: b(),
            scene: b(),
            head: vec![256, 128],
        }
    }

    /// Paper-sized: 1024 points per cloud, PointNet++ SSG widths.
    pub fn paper() -> Self {
        let b = || {
            backbone(
                1024,
                [256, 64],
                [0.02, 0.06],
                32,
                [[64, 64, 128], [128, 128, 256]],
                vec![256, 512, 1024],
            )
        };
        Self {
            hand: b(),
            scene: b(),
            head: vec![512, 256],
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "small" => Ok(Self::small()),
            "paper" => Ok(Self::paper()),
            other => anyhow::bail!("preset: unknown preset `{other}` (small, paper)"),
        }
    }

    /// Check the sizes fit together.
    pub fn validate(&self) -> Result<()> {
        for (name, b) in [("hand", &self.hand), ("scene", &self.scene)] {
            anyhow::ensure!(
                !b.sa.is_empty() && !b.global_mlp.is_empty(),
                "{name}: needs set abstraction levels and a global mlp"
            );
            let mut n = b.points;
            for (i, s) in b.sa.iter().enumerate() {
                anyhow::ensure!(
                    s.centres > 0 && s.centres <= n,
                    "{name}.sa[{i}].centres: {} of {n} points",
                    s.centres
                );
                anyhow::ensure!(
                    s.radius_m > 0.0 && s.samples > 0 && !s.mlp.is_empty(),
                    "{name}.sa[{i}]: radius, samples and mlp must be positive / non-empty"
                );
                n = s.centres;
            }
        }
        Ok(())
    }
}

/// The evaluator.
#[derive(Module, Debug)]
pub struct Gpd {
    hand: Encoder,
    scene: Encoder,
    head: Vec<Linear>,
    out: Linear,
}

impl Gpd {
    /// A fresh model (parameters drawn from the device seed, in module order).
    pub fn new(cfg: &GpdConfig, device: &Device) -> Self {
        let mut c = cfg.hand.global_width() + cfg.scene.global_width();
        let mut head = Vec::new();
        for &w in &cfg.head {
            head.push(LinearConfig::new(c, w).init(device));
            c = w;
        }
        let m = Self {
            hand: Encoder::new(3, &cfg.hand, device),
            scene: Encoder::new(3, &cfg.scene, device),
            head,
            out: LinearConfig::new(c, GPD_CLASSES).init(device),
        };
        m.visit(&mut crate::model::cvae::Touch);
        m
    }

    /// Logits `[B, 3]` from the hand clouds `gh` and the scene crops `gs` (wrist frame).
    pub fn forward(&self, gh: &BatchGeom, gs: &BatchGeom) -> Tensor<2> {
        let device = self.out.weight.device();
        let (_, fh) = self.hand.forward(coord_features(gh, &device), gh);
        let (_, fs) = self.scene.forward(coord_features(gs, &device), gs);
        let mut x = Tensor::cat(vec![fh, fs], 1);
        for l in &self.head {
            x = relu(l.forward(x));
        }
        self.out.forward(x)
    }
}

/// Mean cross-entropy of logits `[B, 3]` against `class`.
pub fn gpd_loss(logits: Tensor<2>, class: &[u8]) -> Tensor<1> {
    let device = logits.device();
    let b = class.len();
    let mut oh = vec![0f32; b * GPD_CLASSES];
    for (i, &c) in class.iter().enumerate() {
        oh[i * GPD_CLASSES + c as usize] = 1.0;
    }
    let oh = Tensor::<2>::from_data(TensorData::new(oh, [b, GPD_CLASSES]), &device);
    (log_softmax(logits, 1) * oh).sum().neg().div_scalar(b as f32)
}
