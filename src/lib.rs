//! # dexfarm — a dataset farm for multi-fingered grasping in clutter
//!
//! Follows ContactDexNet (`../shared/reference/paper/`). The data flows
//! `assets → hand → grasp → labels → scene → io → farm`; this crate currently holds the first
//! two layers:
//!
//! - [`assets`]: the object database — built-in procedural household objects with part labels
//!   and user meshes (OBJ/STL/PLY, URDF, YCB and DexGraspNet layouts) — and object preparation
//!   (validation, repair, convex decomposition, mass, canonical 2048-point cloud, disk cache).
//! - [`hand`]: hands from URDF + sidecar, forward kinematics, Jacobians, surface points and
//!   contact candidates; the built-in `dlr_hit2` and `leap`.
//!
//! Units and frames are defined once in [`math`]; random streams in [`rng`].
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
pub mod quality;
pub mod rng;
pub mod scene;
