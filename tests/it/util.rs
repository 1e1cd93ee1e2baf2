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

/// Run a Python command, print its standard output and fail with it and the standard error
/// (under `what`) unless it succeeds; its standard output.
pub fn python_output(cmd: &mut std::process::Command, what: &str) -> String {
    let out = cmd.output().expect("python runs");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{text}");
    assert!(
        out.status.success(),
        "{what}:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}
