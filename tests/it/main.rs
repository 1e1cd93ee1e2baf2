//! Integration tests, one binary. Modules: hands (kinematics, LEAP cross-check, URDF errors,
//! self-collision), objects (procedural database, preparation, cache, determinism), loaders
//! (file layouts, broken meshes), grasp (SDF, energy gradients, ε, Q1, synthesis, polish),
//! labels (contact maps, types), scenes (specs, settling, depth, Q2), farm (the dataset end to
//! end), crosscheck (Q1 against MuJoCo), cli (the `synth` binary), detect (grasp detection
//! from contact maps), python (the Python package on a dataset).
mod cli;
mod crosscheck;
mod detect;
mod farm;
mod grasp;
mod hands;
mod labels;
mod loaders;
mod objects;
mod python;
mod scenes;
mod util;

/// Distance between a parry point and ours.
fn util_dist(a: parry3d_f64::glamx::DVec3, b: &dexfarm::math::P3) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt()
}
