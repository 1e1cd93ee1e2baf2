//! The Python package (`python/`, issue #48) on a CI-spec dataset of both hands, through
//! `python/tests/check_package.py`: the splits against the split columns, the joins against the
//! composition of the poses, Hugging Face's `load_dataset` by split, the PyTorch datasets in a
//! DataLoader with two workers, and the example training loop. `scripts/test.sh` installs the
//! package's dependencies (`pip install './python[torch,hf]'`) into the `.venv` it names in
//! `DEXFARM_PYTHON`; the test imports the package from the source tree.
use std::path::Path;
use std::process::Command;

#[test]
fn the_python_package_reads_the_splits_joins_and_feeds_a_two_worker_dataloader() {
    let Ok(py) = std::env::var("DEXFARM_PYTHON") else {
        println!(
            "SKIP: DEXFARM_PYTHON is not set (scripts/test.sh sets it); the Python package was not checked"
        );
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().expect("tmp");
    let out = Command::new(env!("CARGO_BIN_EXE_synth"))
        .args(["--spec", root.join("scene_specs/ci.toml").to_str().expect("utf8")])
        .args([
            "--categories",
            "box,can,mug,banana,plate,cup",
            "--per-category",
            "2",
        ])
        .args(["--out", "ds", "--quiet"])
        .current_dir(tmp.path())
        .output()
        .expect("synth runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let dir = tmp.path().join("ds");
    let card = std::fs::read_to_string(dir.join("README.md")).expect("a dataset card");
    assert!(card.starts_with("---\n") && card.contains("config_name: grasps\n  default: true"));
    let text = crate::util::python_output(
        Command::new(&py)
            .arg(root.join("python/tests/check_package.py"))
            .arg(&dir)
            .arg("--example")
            .arg(root.join("python/examples/train_scene_grasps.py"))
            .env("PYTHONPATH", root.join("python"))
            .env("HF_HOME", tmp.path().join("hf"))
            .env("HF_DATASETS_OFFLINE", "1")
            .env("HF_HUB_OFFLINE", "1"),
        "check_package.py failed",
    );
    assert!(text.contains("check_package: all checks passed"), "{text}");
}
