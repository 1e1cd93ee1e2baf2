//! Grasp synthesis: the object signed distance, the DexGraspNet energy and its gradient.
//! `synth` is the DexGraspNet-style optimiser and labelling, `detect` finds a grasp from a
//! contact semantic map.
pub mod approach;
pub mod detect;
pub mod energy;
pub mod polish;
pub mod sdf;
pub mod synth;
