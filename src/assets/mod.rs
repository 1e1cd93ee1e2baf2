//! Assets: the object database (built-in procedural objects and user meshes) and loaders.
pub mod loaders;
pub mod object_db;
pub mod procedural;
