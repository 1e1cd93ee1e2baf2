//! PointNet++ layers (single-scale grouping) on burn: shared MLPs with layer normalisation,
//! set abstraction (grouping by [`BatchGeom`]'s ball queries, max-pooling), a global
//! set abstraction, and feature propagation (inverse-distance interpolation) for per-point
//! outputs. Index work (sampling, grouping indices, weights) is done on the CPU in
//! [`crate::model::geom`]; the tensors here only gather with those indices, so gradients flow through
//! the features.
//!
//! Tensors are channels-last: a level's features are `[B, M, C]`.

use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;
use serde::{Deserialize, Serialize};

use crate::model::geom::{BatchGeom, Interp, Level, LevelSpec};

/// Coordinates are fed to the MLPs divided by this length (m), so they are O(1).
pub const COORD_SCALE_M: f32 = 0.1;

/// One set-abstraction level.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SaConfig {
    /// Centres (farthest point sampled from the previous level).
    pub centres: usize,
    /// Ball-query radius, m.
    pub radius_m: f32,
    /// Points per group.
    pub samples: usize,
    /// Widths of the shared MLP.
    pub mlp: Vec<usize>,
}

/// A PointNet++ backbone's sizes.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BackboneConfig {
    /// Points per input cloud.
    pub points: usize,
    /// Set-abstraction levels, finest first.
    pub sa: Vec<SaConfig>,
    /// MLP of the global (group-all) abstraction; its last width is the global feature size.
    pub global_mlp: Vec<usize>,
}

impl BackboneConfig {
    /// The level specs for [`BatchGeom::new`].
    pub fn level_specs(&self) -> Vec<LevelSpec> {
        self.sa
            .iter()
            .map(|s| (s.centres, s.radius_m, s.samples))
            .collect()
    }

    /// Global feature width.
    pub fn global_width(&self) -> usize {
        *self.global_mlp.last().expect("global_mlp is not empty")
    }
}

/// A shared (per-point) MLP: Linear → LayerNorm → ReLU per layer.
#[derive(Module, Debug)]
pub struct SharedMlp {
    linears: Vec<Linear>,
    norms: Vec<LayerNorm>,
}

impl SharedMlp {
    /// `input` channels → `widths`.
    pub fn new(input: usize, widths: &[usize], device: &Device) -> Self {
        let mut linears = Vec::new();
        let mut norms = Vec::new();
        let mut c = input;
        for &w in widths {
            linears.push(LinearConfig::new(c, w).init(device));
            norms.push(LayerNormConfig::new(w).init(device));
            c = w;
        }
        Self { linears, norms }
    }

    /// Apply to the last dimension.
    pub fn forward<const D: usize>(&self, mut x: Tensor<D>) -> Tensor<D> {
        for (l, n) in self.linears.iter().zip(&self.norms) {
            x = relu(n.forward(l.forward(x)));
        }
        x
    }
}

fn int_tensor(v: &[i64], device: &Device) -> Tensor<1, Int> {
    Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), device)
}

fn float_tensor<const D: usize>(v: &[f32], shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v.to_vec(), shape), device)
}

/// Set abstraction: group the previous level's features around each centre, append the
/// centre-relative offsets (in radii), run the shared MLP and max-pool over the group.
#[derive(Module, Debug)]
pub struct SetAbstraction {
    mlp: SharedMlp,
}

impl SetAbstraction {
    /// `input` feature channels of the previous level.
    pub fn new(input: usize, cfg: &SaConfig, device: &Device) -> Self {
        Self {
            mlp: SharedMlp::new(input + 3, &cfg.mlp, device),
        }
    }

    /// `feats` `[B, N_prev, C]` → `[B, M, C_out]`.
    pub fn forward(&self, feats: Tensor<3>, lv: &Level, batch: usize) -> Tensor<3> {
        let device = feats.device();
        let [_, n_prev, c] = feats.dims();
        let (m, k) = (lv.centres, lv.samples);
        let grouped = feats
            .reshape([batch * n_prev, c])
            .select(0, int_tensor(&lv.group, &device))
            .reshape([batch, m, k, c]);
        let rel = float_tensor(&lv.rel, [batch, m, k, 3], &device);
        let x = self.mlp.forward(Tensor::cat(vec![rel, grouped], 3));
        x.max_dim(2).squeeze_dim::<3>(2)
    }
}

/// Global set abstraction (group all): MLP over (coordinates, features) of every point, max-pooled.
#[derive(Module, Debug)]
pub struct GlobalAbstraction {
    mlp: SharedMlp,
}

impl GlobalAbstraction {
    /// `input` feature channels.
    pub fn new(input: usize, widths: &[usize], device: &Device) -> Self {
        Self {
            mlp: SharedMlp::new(input + 3, widths, device),
        }
    }

    /// `feats` `[B, M, C]` at centres `xyz` (`[B·M·3]`, m) → `[B, C_out]`.
    pub fn forward(&self, feats: Tensor<3>, xyz: &[f32]) -> Tensor<2> {
        let [b, m, _] = feats.dims();
        let pos = float_tensor(xyz, [b, m, 3], &feats.device()).div_scalar(COORD_SCALE_M);
        let x = self.mlp.forward(Tensor::cat(vec![pos, feats], 2));
        x.max_dim(1).squeeze_dim::<2>(1)
    }
}

/// Feature propagation: interpolate coarse features onto the finer level (three nearest,
/// inverse distance), concatenate the finer level's own features, shared MLP.
#[derive(Module, Debug)]
pub struct FeaturePropagation {
    mlp: SharedMlp,
}

impl FeaturePropagation {
    /// `coarse` + `skip` input channels.
    pub fn new(coarse: usize, skip: usize, widths: &[usize], device: &Device) -> Self {
        Self {
            mlp: SharedMlp::new(coarse + skip, widths, device),
        }
    }

    /// `coarse` `[B, M, C]`, `skip` `[B, N, S]` → `[B, N, C_out]`.
    pub fn forward(&self, coarse: Tensor<3>, skip: Tensor<3>, it: &Interp) -> Tensor<3> {
        let device = coarse.device();
        let [b, m, c] = coarse.dims();
        let n = skip.dims()[1];
        let gathered = coarse
            .reshape([b * m, c])
            .select(0, int_tensor(&it.idx, &device))
            .reshape([b, n, 3, c]);
        let w = float_tensor(&it.w, [b, n, 3, 1], &device);
        let interp = (gathered * w).sum_dim(2).reshape([b, n, c]);
        self.mlp.forward(Tensor::cat(vec![interp, skip], 2))
    }

    /// From a global feature `[B, G]` broadcast to every point of `skip` `[B, N, S]`.
    pub fn forward_global(&self, global: Tensor<2>, skip: Tensor<3>) -> Tensor<3> {
        let [b, n, _] = skip.dims();
        let g = global.dims()[1];
        let bc = global.unsqueeze_dim::<3>(1).expand([b, n, g]);
        self.mlp.forward(Tensor::cat(vec![bc, skip], 2))
    }
}

/// The input coordinates of a batch as `[B, N, 3]` features (divided by [`COORD_SCALE_M`]).
pub fn coord_features(g: &BatchGeom, device: &Device) -> Tensor<3> {
    float_tensor(&g.xyz, [g.batch, g.points, 3], device).div_scalar(COORD_SCALE_M)
}

/// The input coordinates of a batch with `octaves` Fourier features per axis: `[B, N, 3 + 6·octaves]`,
/// the coordinates divided by [`COORD_SCALE_M`] followed by sin and cos of 2^k·π·x/[`COORD_SCALE_M`]
/// for k = 0 … octaves − 1 (wavelengths 0.2 m, 0.1 m, … ; Tancik et al. 2020). Localised outputs
/// (a finger's patch of a few centimetres) are far easier for a per-point MLP to fit on these.
pub fn coord_encoding(g: &BatchGeom, octaves: usize, device: &Device) -> Tensor<3> {
    if octaves == 0 {
        return coord_features(g, device);
    }
    let w = 3 + 6 * octaves;
    let mut v = Vec::with_capacity(g.batch * g.points * w);
    for p in g.xyz.chunks_exact(3) {
        let x = [p[0] / COORD_SCALE_M, p[1] / COORD_SCALE_M, p[2] / COORD_SCALE_M];
        v.extend(x);
        for k in 0..octaves {
            let f = std::f32::consts::PI * (1u32 << k) as f32;
            for a in x {
                let (s, c) = (f * a).sin_cos();
                v.push(s);
                v.push(c);
            }
        }
    }
    float_tensor(&v, [g.batch, g.points, w], device)
}

/// A PointNet++ encoder: levels of set abstraction, then the global one. Returns the per-level
/// features (finest first, level 0 = the input features) and the global feature.
#[derive(Module, Debug)]
pub struct Encoder {
    sa: Vec<SetAbstraction>,
    global: GlobalAbstraction,
}

impl Encoder {
    /// `input` feature channels per point (coordinates are appended by the caller).
    pub fn new(input: usize, cfg: &BackboneConfig, device: &Device) -> Self {
        let mut sa = Vec::new();
        let mut c = input;
        for s in &cfg.sa {
            sa.push(SetAbstraction::new(c, s, device));
            c = *s.mlp.last().expect("sa mlp is not empty");
        }
        Self {
            sa,
            global: GlobalAbstraction::new(c, &cfg.global_mlp, device),
        }
    }

    /// `feats` `[B, N, C]` → (features per level, finest first, `[B, G]` global).
    pub fn forward(&self, feats: Tensor<3>, g: &BatchGeom) -> (Vec<Tensor<3>>, Tensor<2>) {
        let mut levels = vec![feats];
        for (sa, lv) in self.sa.iter().zip(&g.levels) {
            let x = sa.forward(levels.last().expect("level").clone(), lv, g.batch);
            levels.push(x);
        }
        let last_xyz = g.levels.last().map_or(&g.xyz, |l| &l.xyz);
        let global = self
            .global
            .forward(levels.last().expect("level").clone(), last_xyz);
        (levels, global)
    }
}
