//! # dexfarm — a dataset farm for multi-fingered grasping in clutter
//!
//! Follows ContactDexNet (`../shared/reference/paper/`). The modules form layers, each using
//! only those below it (`docs/ARCHITECTURE.md` has the page with what each owns and the data
//! between them), bottom to top:
//!
//! - [`math`], [`rng`]: units, frames and poses; seeded random streams;
//! - [`geometry`]: meshes with part labels, primitives, sampling, point grids, Kabsch;
//! - [`assets`]: the object database — procedural household objects with part labels and user
//!   meshes (OBJ/STL/PLY, URDF, YCB, DexGraspNet) — and object preparation;
//!   [`labels`]: Ω, Ω_d, grasp types, finger sets;
//! - [`hand`]: hands from URDF + sidecar, kinematics, collision, surface points;
//! - [`quality`]: ε and Q1 (the executed hand of Q1 v2 in rapier);
//! - [`grasp`]: the object SDF, the DexGraspNet energy, synthesis, polish, the approach;
//! - [`scene`]: piles, cameras, Q2, the lift check; [`detect`]: grasps from contact maps;
//! - [`plot`]: labelled charts (plotters) and shaded pictures of meshes and points;
//! - [`io`]: the dataset schema, Parquet columns and rows, the MCAP view;
//! - [`farm`]: the write side — units, resume, shards, merge;
//! - [`dataset`]: the read side — reader, validate, report;
//! - [`cli`]: the `synth` command line.
#![warn(missing_docs)]

pub mod assets;
pub mod cli;
pub mod dataset;
pub mod detect;
pub mod farm;
pub mod geometry;
pub mod grasp;
pub mod hand;
pub mod io;
pub mod labels;
pub mod math;
pub mod plot;
pub mod quality;
pub mod rng;
pub mod scene;
