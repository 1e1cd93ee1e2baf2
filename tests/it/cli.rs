//! The `synth` binary: help, inspect commands, the farm entry on a small database, bad input.
use std::process::Command;

fn synth(args: &[&str], cwd: &std::path::Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_synth")).args(args).current_dir(cwd).output().expect("runs");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn help_documents_the_farm_flags_with_units_and_defaults() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, out, _) = synth(&["--help"], tmp.path());
    assert_eq!(code, 0);
    for flag in ["--spec", "--scenes", "--objects", "--hands", "--grasps-per-object", "--object-db", "--seed", "--out", "--threads", "--resume", "--stage", "--shard-index", "--shard-count", "--quiet", "--json", "kg/m³", "[default: dlr_hit2]", "[default: output]"] {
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
    assert!(out.contains("DOF 15") && out.contains("index_dip") && out.contains("1·index_pip+0"), "{out}");
    let (code, out, _) = synth(&["hands", "show", "leap", "--json"], tmp.path());
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["dof"], 16);
    let (code, _, err) = synth(&["hands", "show", "shadow"], tmp.path());
    assert_eq!(code, 1);
    assert!(err.contains("no such sidecar") && err.contains("dlr_hit2"), "{err}");
}

#[test]
fn objects_list_counts_categories_and_the_farm_reports_bad_meshes_and_goes_on() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, out, _) = synth(&["objects", "list", "--per-category", "1", "--json", "--no-cache"], tmp.path());
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["objects"].as_array().map(|a| a.len()), Some(13));
    // a user folder with one good and one broken mesh
    let db = tmp.path().join("db");
    std::fs::create_dir_all(&db).expect("dir");
    dexfarm::geometry::primitives::box_mesh(dexfarm::math::V3::new(0.05, 0.05, 0.05), dexfarm::geometry::mesh::Part::Unknown).write_obj(&db.join("ok.obj")).expect("obj");
    std::fs::write(db.join("broken.stl"), b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n").expect("w");
    let (code, out, err) = synth(&["--categories", "mug,box", "--per-category", "1", "--object-db", "db", "--out", "run", "--json"], tmp.path());
    assert_eq!(code, 3, "finished with failures: {err}");
    assert!(err.contains("broken.stl"), "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap_or("")).expect("json summary");
    assert_eq!(v["objects"], 3);
    assert_eq!(v["failures"], 1);
    for f in ["run/meshes/mug_000.obj", "run/meshes/box_000.obj", "run/meshes/ok.obj", "run/objects_summary.json"] {
        assert!(tmp.path().join(f).is_file(), "{f} missing");
    }
    // a second run reads the prepared objects from the cache
    let (_, out, _) = synth(&["--categories", "mug,box", "--per-category", "1", "--object-db", "db", "--out", "run", "--json", "--quiet"], tmp.path());
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("json summary");
    assert_eq!(v["cache_hits"], 3);
    // bad flag values name the flag
    let (code, _, err) = synth(&["--categories", "mugg"], tmp.path());
    assert_eq!(code, 1);
    assert!(err.contains("--categories") && err.contains("mugg"), "{err}");
}

/// The Python of the test venv (scripts/test.sh exports it), if any.
fn python() -> Option<String> {
    match std::env::var("DEXFARM_PYTHON") {
        Ok(p) if std::path::Path::new(&p).exists() => Some(p),
        _ => {
            println!("SKIP: DEXFARM_PYTHON is not set (scripts/test.sh sets it); pyarrow round trip not checked");
            None
        }
    }
}

#[test]
fn grasp_stage_writes_a_parquet_table_that_pyarrow_reads() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, _, err) = synth(&["--categories", "box", "--per-category", "1", "--hands", "dlr_hit2,leap", "--grasps-per-object", "3", "--iterations", "40", "--out", "run", "--quiet"], tmp.path());
    assert_eq!(code, 0, "{err}");
    let path = tmp.path().join("run/grasps.parquet");
    assert!(path.is_file());
    let Some(py) = python() else { return };
    let script = r#"
import sys, pyarrow.parquet as pq, math
t = pq.read_table(sys.argv[1])
assert t.num_rows == 6, t.num_rows
d = t.to_pydict()
assert d["hand"] == ["dlr_hit2"] * 3 + ["leap"] * 3, d["hand"]
assert d["grasp_index"] == [0, 1, 2, 0, 1, 2]
for q, h in zip(d["joints_rad"], d["hand"]):
    assert len(q) == (15 if h == "dlr_hit2" else 16)
for w in d["wrist_quat_wxyz"]:
    assert abs(sum(x * x for x in w) - 1) < 1e-9
assert all(e >= 0 for e in d["epsilon"]) and all(p >= 0 for p in d["max_penetration_m"])
assert all(0 <= f < 32 for f in d["contact_fingers"])
assert all(q is not None and 0 <= q <= 1 for q in d["q1"]), d["q1"]
assert all(len(t) == 6 for t in d["q1_trials_passed"])
for m, h in zip(d["contact_semantic"], d["hand"]):
    assert len(m) == 2048 and all(0 <= c <= (5 if h == "dlr_hit2" else 4) for c in m)
for c in d["contact_distance"]:
    assert len(c) == 2048 and all(0 <= v <= 1 for v in c)
assert set(d["grasp_type"]) <= {"pinch", "tripod", "precision", "power", "lateral", "other"}
assert set(d["affordance"]) <= {"body", "unknown"}, d["affordance"]
for v, q, p in zip(d["valid"], d["q1"], d["max_penetration_m"]):
    assert v == (q >= 0.5 and p <= 0.001)
for q, trials in zip(d["q1"], d["q1_trials_passed"]):
    assert abs(q - sum(trials) / 6) < 1e-12
print("ok", t.schema.metadata[b"dexfarm.table"].decode())
"#;
    let out = Command::new(py).arg("-c").arg(script).arg(&path).output().expect("python runs");
    assert!(out.status.success(), "pyarrow check failed: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("ok grasps-interim"));
}
