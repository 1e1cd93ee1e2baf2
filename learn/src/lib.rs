//! Learning on dexfarm datasets (ContactDexNet's models), on burn with the pure-Rust `flex` CPU
//! backend, laid out as burn's guide does — four floors, each using only those before it:
//!
//! * [`model`]: the networks — [`model::geom`] (farthest point sampling, ball query and
//!   interpolation indices, CPU, outside autodiff), [`model::pointnet`] (PointNet++ layers),
//!   [`model::cvae`] (the contact semantic CVAE, CoSe-CVAE, and its loss),
//!   [`model::evaluator`] (PointNetGPD++: hand cloud + scene crop → collision / negative /
//!   positive);
//! * [`data`]: contact-map batches streamed from a dataset's Parquet shards, the splits by
//!   object ([`data::TestSplit`]); [`data::evaluator`]: the evaluator's samples from the
//!   `scene_grasps` table;
//! * [`train`]: the run folder both trainings share (device, checkpoints, resume, history,
//!   progress); [`train::cvae`] and [`train::evaluator`]: the two trainings and their metrics;
//!   [`train::plot`]: a run's page (epoch curves, the table of epochs, the config);
//! * [`infer`]: maps for a new object (and grasps detected from them); [`infer::metrics`]: IoU,
//!   plausibility and diversity against a class-prior baseline; [`infer::pictures`]: the
//!   pictures of sampled maps on a run's page; [`infer::plan`]: the paper's pipeline for one
//!   target (maps → detected grasps → evaluator) and `infer eval`; [`infer::judge`]: a planned
//!   grasp judged by the farm's own labels; [`infer::table`]: the success table's rows,
//!   intervals and McNemar's test.
//!
//! No module uses one that uses it back (`python3 scripts/check_imports.py`, run by
//! `scripts/test.sh`).
//!
//! This crate is a separate workspace member so the farm never compiles burn:
//! `cargo build --release -p dexfarm-learn`.

pub mod data;
pub mod infer;
pub mod model;
pub mod train;
