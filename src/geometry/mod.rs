//! Geometry: meshes with part labels, primitive solids, surface sampling, point grids and
//! rigid alignment.
mod align;
pub mod grid;
pub mod mesh;
pub mod primitives;
pub mod sampling;

pub use align::kabsch;
pub use grid::PointGrid;
pub use mesh::{Aabb, MassProps, Mesh, MeshError, Part, SizeLimits};
pub use sampling::{SurfaceSample, farthest_point_sampling, sample_surface};
