//! The read side of a dataset: [`Dataset`] opens a merged dataset and streams its tables
//! (`reader`), [`validate`] checks it against its manifest and the label definitions, and
//! [`report`] writes its Markdown report with plots. The learning crate reads datasets only
//! through this module; the write side is [`crate::farm`].

mod reader;
mod report;
mod validate;

pub use reader::{ContactMapRow, Dataset, ObjectCloud, ObjectGrasp, ObjectRow, SceneGraspRow, SceneRow, ValidMap, ValidMaps};
pub use report::{bar_chart_png, report};
pub use validate::{validate, validate_manifest, Validation};
