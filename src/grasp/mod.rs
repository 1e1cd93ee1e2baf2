//! Grasp synthesis: the object signed distance, the DexGraspNet energy and its gradient.
//! `synth` is the DexGraspNet-style optimiser and labelling, `polish` the penetration polish,
//! `approach` the pregrasp and its clear straight approach. Finding a grasp from a contact
//! map is the `detect` module, a layer above.
pub mod approach;
pub mod energy;
pub mod polish;
pub mod sdf;
pub mod squeeze;
pub mod synth;

pub use approach::{ApproachCheck, ApproachSettings};
pub use energy::{EnergyWeights, GraspEnergy, pose_from_x, rot6d, x_from_pose};
pub use polish::PolishSettings;
pub use sdf::ObjectSdf;
pub use synth::{Grasp, InitSettings, SynthSettings, Synthesizer, TypeRequest, synthesize};
