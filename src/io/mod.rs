//! Output files. For now: the interim grasp table of the grasp stage (the dataset schema of
//! issue #6 will replace it).
pub mod grasp_table;
