//! The networks: PointNet++ layers ([`pointnet`]) over the CPU index work of [`geom`] (farthest
//! point sampling, ball query, interpolation), the contact semantic CVAE ([`cvae`], CoSe-CVAE)
//! and the grasp evaluator ([`evaluator`], PointNetGPD++).

pub mod cvae;
pub mod evaluator;
pub mod geom;
pub mod pointnet;
