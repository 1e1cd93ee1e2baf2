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
//!   negative / positive), its data, training and metrics;
//! * [`plan`]: the paper's pipeline for one target (maps → detected grasps → evaluator) and
//!   `infer eval`; [`judge`]: a planned grasp judged by the farm's own labels; [`table`]: the
//!   success table's rows, intervals and McNemar's test;
//! * [`plot`]: a run's page (epoch curves, the table of epochs, the config); [`pictures`]: the
//!   pictures of sampled maps on it.
//!
//! No module uses one that uses it back (`python3 scripts/check_imports.py`, run by
//! `scripts/test.sh`).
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
pub mod pictures;
pub mod plan;
pub mod plot;
pub mod pointnet;
pub mod table;
pub mod train;
