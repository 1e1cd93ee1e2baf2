//! The read side of a dataset: [`Dataset`] opens a merged dataset and streams its tables
//! (`reader`), [`validate`] checks it against its manifest and the label definitions, and
//! [`report`] writes its HTML and Markdown report with labelled charts and a gallery of rendered
//! grasps ([`gallery`]). The learning crate reads datasets only
//! through this module; the write side is [`crate::farm`].

pub mod gallery;
mod reader;
mod report;
mod validate;

pub use gallery::gallery;
pub use reader::{
    ContactMapRow, Dataset, ObjectCloud, ObjectGrasp, ObjectRow, SceneGraspLabels, SceneGraspRow, SceneRow,
    ValidMap, ValidMaps, read_scene_grasp_labels,
};
pub use report::report;
pub use validate::{Validation, validate, validate_manifest};
