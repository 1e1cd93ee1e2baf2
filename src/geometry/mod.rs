//! Geometry: meshes with part labels, primitive solids, surface sampling, point grids and
//! rigid alignment.
mod align;
pub mod grid;
pub mod mesh;
pub mod primitives;
pub mod sampling;

pub use align::kabsch;
