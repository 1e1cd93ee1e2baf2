//! Output files: the dataset schema (one definition for writer, reader, validation and docs),
//! column builders and atomic Parquet files (`columns`), the rows of each table built from the
//! stages' outputs (`rows`), the Foxglove MCAP view (`mcap_view`), and the train / validation / test split of
//! objects and scenes (`split`).
pub mod card;
pub mod columns;
pub mod mcap_view;
pub mod rows;
pub mod schema;
pub mod split;

pub use columns::{
    Col, Cols, FileRecord, Rows, parquet_bytes, read_parquet, sha256_hex, write_atomic, write_parquet,
};
pub use mcap_view::write_mcap;
pub use schema::{Column, Kind, Name, SCHEMA_VERSION, Table, col};
