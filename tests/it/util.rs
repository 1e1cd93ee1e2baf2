//! Test helpers.
use std::path::PathBuf;

/// `../shared` beside the repository, if present.
pub fn shared_dir() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared");
    p.is_dir().then_some(p)
}

/// A reference-data path under `../shared/refdata`, or None with a printed reason.
pub fn refdata(rel: &str) -> Option<PathBuf> {
    match shared_dir() {
        Some(s) if s.join("refdata").join(rel).exists() => Some(s.join("refdata").join(rel)),
        _ => {
            println!("SKIP: ../shared/refdata/{rel} is absent; this check needs the shared reference data");
            None
        }
    }
}
