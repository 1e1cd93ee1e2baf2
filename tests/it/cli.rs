//! The `synth` binary: help, inspect commands, the farm entry on a small database, bad input.
use std::process::Command;

fn synth(args: &[&str], cwd: &std::path::Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_synth"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn help_documents_the_farm_flags_with_units_and_defaults() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, out, _) = synth(&["--help"], tmp.path());
    assert_eq!(code, 0);
    for flag in [
        "--spec",
        "--scenes",
        "--objects",
        "--hands",
        "--grasps-per-object",
        "--object-db",
        "--seed",
        "--out",
        "--threads",
        "--resume",
        "--stage",
        "--shard-index",
        "--shard-count",
        "--quiet",
        "--json",
        "kg/m³",
        "[default: dlr_hit2]",
        "output/KEY",
        "output/latest",
    ] {
        assert!(out.contains(flag), "--help lacks {flag}");
    }
}

#[test]
fn hands_list_and_show_print_the_joint_tables() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, out, _) = synth(&["hands", "list"], tmp.path());
    assert_eq!(code, 0);
    assert!(out.contains("dlr_hit2") && out.contains("leap"));
    let (code, out, _) = synth(&["hands", "show", "dlr_hit2"], tmp.path());
    assert_eq!(code, 0);
    assert!(
        out.contains("DOF 15") && out.contains("index_dip") && out.contains("1·index_pip+0"),
        "{out}"
    );
    let (code, out, _) = synth(&["hands", "show", "leap", "--json"], tmp.path());
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["dof"], 16);
    let (code, _, err) = synth(&["hands", "show", "shadow"], tmp.path());
    assert_eq!(code, 1);
    assert!(
        err.contains("no such sidecar") && err.contains("dlr_hit2"),
        "{err}"
    );
}

#[test]
fn objects_list_counts_categories_and_bad_flags_name_the_flag() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, out, _) = synth(
        &["objects", "list", "--per-category", "1", "--json", "--no-cache"],
        tmp.path(),
    );
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["objects"].as_array().map(|a| a.len()), Some(13));
    // a user folder with one good and one broken mesh: listed, the broken one as a failure
    let db = tmp.path().join("db");
    std::fs::create_dir_all(&db).expect("dir");
    dexfarm::geometry::primitives::box_mesh(
        dexfarm::math::V3::new(0.05, 0.05, 0.05),
        dexfarm::geometry::mesh::Part::Unknown,
    )
    .write_obj(&db.join("ok.obj"))
    .expect("obj");
    std::fs::write(
        db.join("broken.stl"),
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n",
    )
    .expect("w");
    let (code, out, _) = synth(
        &[
            "objects",
            "list",
            "--no-builtin",
            "--object-db",
            "db",
            "--json",
            "--no-cache",
        ],
        tmp.path(),
    );
    assert_eq!(code, 3);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["objects"].as_array().map(|a| a.len()), Some(1));
    assert!(v["failures"].to_string().contains("broken.stl"), "{v}");
    // bad flag values name the flag
    let (code, _, err) = synth(&["--categories", "mugg"], tmp.path());
    assert_eq!(code, 1);
    assert!(err.contains("--categories") && err.contains("mugg"), "{err}");
    let (code, _, err) = synth(&["--objects", "0", "--out", "x"], tmp.path());
    assert_eq!(code, 1);
    assert!(
        err.contains("objects.count_min") && err.contains("<command line>"),
        "{err}"
    );
    let (code, _, err) = synth(
        &["--shard-index", "2", "--shard-count", "2", "--out", "x"],
        tmp.path(),
    );
    assert_eq!(code, 1);
    assert!(err.contains("--shard-index 2"), "{err}");
    std::fs::write(
        tmp.path().join("typo.toml"),
        "scenes = 2\n[camera]\npionts = 10\n",
    )
    .expect("w");
    let (code, _, err) = synth(&["--spec", "typo.toml", "--out", "x"], tmp.path());
    assert_eq!(code, 1);
    assert!(err.contains("typo.toml") && err.contains("pionts"), "{err}");
}

/// Issue #32: the README's commands in order, on a small spec. Without `--out` each set of
/// settings gets its own folder `output/KEY`: the default job, then the job with other settings
/// (which once stopped with "holds a dataset made with other settings"), both succeed;
/// `output/latest` points at the last; validate and report read it; the first job again finds
/// its folder and resumes it whole.
#[test]
fn issue_32_the_readme_commands_run_in_order_each_settings_in_its_own_folder() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scene_specs/ci.toml")
        .display()
        .to_string();
    let job = |extra: &[&str]| {
        let mut a = vec![
            "--spec",
            spec.as_str(),
            "--categories",
            "box,can,mug",
            "--per-category",
            "1",
            "--quiet",
            "--json",
        ];
        a.extend_from_slice(extra);
        let (code, out, err) = synth(&a, tmp.path());
        assert!(code == 0 || code == 3, "{code}: {err}");
        serde_json::from_str::<serde_json::Value>(out.trim()).expect("summary json")
    };
    let folders = || -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(tmp.path().join("output"))
            .expect("output/")
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.len() == 12)
            .collect();
        v.sort();
        v
    };
    let first = job(&[]);
    assert!(first["units_run"].as_u64().unwrap_or(0) > 0, "{first}");
    let a = folders();
    assert_eq!(a.len(), 1, "{a:?}");
    let second = job(&["--scenes", "2"]);
    assert!(second["units_run"].as_u64().unwrap_or(0) > 0, "{second}");
    let b = folders();
    assert_eq!(b.len(), 2, "other settings, another folder: {b:?}");
    let newest = b.iter().find(|f| !a.contains(f)).expect("the new folder");
    assert_eq!(
        std::fs::read_link(tmp.path().join("output/latest")).expect("output/latest is a link"),
        std::path::PathBuf::from(newest)
    );
    let (code, out, _) = synth(&["validate", "output/latest"], tmp.path());
    assert_eq!(code, 0, "{out}");
    let (code, _, err) = synth(&["report", "output/latest"], tmp.path());
    assert_eq!(code, 0, "{err}");
    let again = job(&[]);
    assert_eq!(
        again["units_run"], 0,
        "the first settings find their folder: {again}"
    );
    assert_eq!(folders(), b);
    assert_eq!(
        std::fs::read_link(tmp.path().join("output/latest")).expect("link"),
        std::path::PathBuf::from(&a[0])
    );
}
