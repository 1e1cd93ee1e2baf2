//! Assets: the object database (built-in procedural objects and user meshes) and loaders.
pub mod loaders;
pub mod object_db;
pub mod procedural;

pub use loaders::{load_mesh_file, LoadError, MeshFormat};
pub use object_db::{discover, prepare, prepare_all, prepare_cached, ItemFailure, Layout, MeshUnits, ObjectDbSettings, ObjectEntry, ObjectSet, ObjectSource, PrepCache, PrepError, PreparedObject, PREPARATION_VERSION};
pub use procedural::{Category, Recipe, CATEGORIES};
