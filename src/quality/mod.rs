//! Grasp quality: the analytic epsilon metric (Q1 by simulation comes with issue #3).
pub mod epsilon;
pub mod hull;
pub mod sim_trial;
