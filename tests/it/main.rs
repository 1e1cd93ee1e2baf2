//! Integration tests, one binary. Modules: hands (kinematics, LEAP cross-check, URDF errors),
//! objects (procedural database, preparation, cache, determinism), loaders (file layouts,
//! broken meshes), cli (the `synth` binary).
mod cli;
mod hands;
mod loaders;
mod objects;
mod util;
