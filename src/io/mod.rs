//! Output files: the dataset schema (one definition for writer, reader, validation and docs),
//! column builders and atomic Parquet files, and the Foxglove MCAP view.
pub mod columns;
pub mod mcap_view;
pub mod schema;
