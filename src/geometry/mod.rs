//! Geometry: meshes with part labels, primitive solids, surface sampling.
pub mod grid;
pub mod mesh;
pub mod primitives;
pub mod sampling;
