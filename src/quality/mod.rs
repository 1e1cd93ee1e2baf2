//! Grasp quality: the analytic epsilon metric and Q1 by trial in simulation (two protocols:
//! the executed grasp of Q1 v2, and the first, kinematic one).
pub mod epsilon;
pub mod executed;
pub mod hull;
pub mod protocol;
pub mod sim_trial;

pub use epsilon::{EpsilonSettings, epsilon};
pub use executed::{ExecutedGrasp, ExecutionModel};
pub use protocol::{DIRECTIONS, ExecutionSettings, Q1Protocol, Q1Result, Q1Settings};
pub use sim_trial::{Q1Model, q1};
