//! Learning on dexfarm datasets (ContactDexNet's models), on burn with the pure-Rust `flex` CPU
//! backend.
//!
//! * [`geom`]: farthest point sampling, ball query and interpolation indices (CPU, outside autodiff);
//! * [`pointnet`]: PointNet++ layers (set abstraction, global abstraction, feature propagation);
//! * [`cvae`]: the contact semantic CVAE (CoSe-CVAE) and its loss;
//! * [`data`]: contact-map batches streamed from a dataset's Parquet shards, split by object;
//! * [`train`]: the training loop, checkpoints and resume; [`metrics`]: IoU, plausibility and
//!   diversity against a class-prior baseline; [`infer`]: maps for a new object (and grasps
//!   detected from them);
//! * [`gpd`]: the PointNetGPD++ grasp evaluator (hand cloud + scene crop → collision /
//!   negative / positive), its data, training and metrics.
//!
//! This crate is a separate workspace member so the farm never compiles burn:
//! `cargo build --release -p dexfarm-learn`.

pub mod cvae;
pub mod data;
pub mod geom;
pub mod gpd;
pub mod infer;
pub mod judge;
pub mod metrics;
pub mod plan;
pub mod plot;
pub mod pointnet;
pub mod table;
pub mod train;
