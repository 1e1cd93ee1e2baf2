//! Grasp synthesis: the object signed distance, the DexGraspNet energy and its gradient.
//! (Initialisation, the annealing optimiser and the grasp records come next, issue #3.)
pub mod energy;
pub mod sdf;
pub mod synth;
