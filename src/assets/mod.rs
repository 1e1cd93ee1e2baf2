//! Assets: the object database (built-in procedural objects and user meshes) and loaders.
pub mod loaders;
pub mod object_db;
pub mod procedural;

pub use loaders::{LoadError, MeshFormat, load_mesh_file};
pub use object_db::{
    ItemFailure, Layout, MeshUnits, ObjectDbSettings, ObjectEntry, ObjectSet, ObjectSource,
    PREPARATION_VERSION, PrepCache, PrepError, PreparedObject, discover, prepare, prepare_all,
    prepare_cached,
};
pub use procedural::{CATEGORIES, Category, Recipe};
