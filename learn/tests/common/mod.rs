//! Shared test helpers: small farm datasets made in-process by `synth`.
use std::path::{Path, PathBuf};

/// Run `synth` on the CI spec (12 built-in objects, 4 grasps each) into a fresh temporary
/// folder named by `tag`; `objects_only` stops after the object stage (no scenes).
pub fn farm_dataset(tag: &str, objects_only: bool) -> PathBuf {
    farm_dataset_with(
        tag,
        objects_only,
        &[
            "--categories",
            "box,can,mug,banana,plate,bottle",
            "--per-category",
            "2",
            "--grasps-per-object",
            "4",
        ],
    )
}

/// [`farm_dataset`] with other object and grasp options (`synth`'s arguments).
#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn farm_dataset_with(tag: &str, objects_only: bool, options: &[&str]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dexfarm-{tag}-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scene_specs/ci.toml");
    let out = dir.join("ds");
    let mut args = vec!["synth", "--spec", spec.to_str().expect("utf8")];
    args.extend(options);
    if objects_only {
        args.extend(["--stage", "objects"]);
    }
    args.extend(["--out", out.to_str().expect("utf8"), "--quiet"]);
    let code = dexfarm::cli::run_args(args).expect("synth runs");
    assert!(
        code == std::process::ExitCode::SUCCESS || out.join("manifest.json").exists(),
        "synth failed"
    );
    out
}
