//! The MuJoCo cross-check (`scripts/crosscheck_mujoco.py`, DexGraspBench's execution protocol):
//! its implementation against the reference execution cases of `../shared/refdata`, and a run on
//! a small sample of a fresh dataset (it must run without an error; its figures are not judged
//! here, they are in docs/Q1.md).
use std::path::{Path, PathBuf};
use std::process::Command;

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/crosscheck_mujoco.py")
}

/// The venv of scripts/test.sh, when it has mujoco.
fn python_with_mujoco() -> Option<String> {
    let Ok(py) = std::env::var("DEXFARM_PYTHON") else {
        println!(
            "SKIP: DEXFARM_PYTHON is not set (scripts/test.sh sets it); the MuJoCo cross-check is not run"
        );
        return None;
    };
    let ok = Command::new(&py)
        .args(["-c", "import mujoco"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        println!("SKIP: {py} has no mujoco (scripts/test.sh installs it); the MuJoCo cross-check is not run");
        return None;
    }
    Some(py)
}

/// Runs the cross-check on `dir/ds` with `args`, its summary written to `dir/summary`, checks
/// that it succeeded and returns the summary.
fn run_crosscheck(py: &str, dir: &Path, summary: &str, args: &[&str]) -> serde_json::Value {
    let summary = dir.join(summary);
    let out = Command::new(py)
        .arg(script())
        .arg(dir.join("ds"))
        .args(args)
        .arg("--summary")
        .arg(&summary)
        .output()
        .expect("python runs");
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert!(
        out.status.success(),
        "cross-check {args:?} failed:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(&summary).expect("summary")).expect("json")
}

#[test]
fn the_mujoco_crosscheck_gives_the_reference_outcomes_of_the_execution_cases() {
    let cases = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/refdata/execution_cases.jsonl");
    if !cases.exists() {
        println!("SKIP: {} is absent", cases.display());
        return;
    }
    let Some(py) = python_with_mujoco() else { return };
    let text = crate::util::python_output(
        Command::new(py).arg(script()).arg("--cases").arg(&cases),
        "cross-check disagrees with the reference cases",
    );
    assert!(text.contains("8 passed, 0 failed"), "{text}");
}

#[test]
fn the_mujoco_crosscheck_runs_on_a_fresh_dataset_of_both_hands() {
    let Some(py) = python_with_mujoco() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("scene_specs/ci.toml");
    let spec = spec.display().to_string();
    let out = Command::new(env!("CARGO_BIN_EXE_synth"))
        .args([
            "--spec",
            &spec,
            "--stage",
            "objects",
            "--categories",
            "box,can,mug",
            "--per-category",
            "1",
        ])
        .args(["--hands", "dlr_hit2,leap", "--out", "ds", "--quiet"])
        .current_dir(tmp.path())
        .output()
        .expect("synth runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines = tmp.path().join("grasps.jsonl");
    let out_arg = ["--out", lines.to_str().expect("utf8")];
    let s = run_crosscheck(
        &py,
        tmp.path(),
        "summary.json",
        &[&["--per-hand", "4"], &out_arg[..]].concat(),
    );
    for hand in ["dlr_hit2", "leap"] {
        assert_eq!(s[hand]["grasps"], 4, "{hand}: {s}");
        let agreement = s[hand]["q1"]["agreement"].as_f64().expect("agreement");
        assert!((0.0..=1.0).contains(&agreement), "{hand}: {s}");
    }
    // one line per grasp, each with six direction results and a stage
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(&lines)
        .expect("lines")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(rows.len(), 8);
    for r in &rows {
        assert_eq!(r["passed"].as_array().map(|a| a.len()), Some(6), "{r}");
        let n = r["passed"]
            .as_array()
            .expect("passed")
            .iter()
            .filter(|v| v.as_bool() == Some(true))
            .count();
        assert_eq!(r["directions"].as_u64(), Some(n as u64), "{r}");
        assert!(
            ["none", "rejected", "approach", "squeeze", "trial"].contains(&r["stage"].as_str().unwrap_or("")),
            "{r}"
        );
    }
    // the stress settings (issue #44): the same sample under each, and each MuJoCo model really
    // has the settings it claims (read back from the compiled model)
    let s = run_crosscheck(&py, tmp.path(), "stress.json", &["--per-hand", "2", "--stress"]);
    let want: [(&str, &[(&str, f64)]); 4] = [
        (
            "nominal",
            &[("armature", 0.001), ("kp", 5.0), ("kv", 0.0), ("friction", 0.6)],
        ),
        ("armature 0", &[("armature", 0.0), ("kp", 5.0), ("friction", 0.6)]),
        (
            "menagerie LEAP drive",
            &[
                ("armature", 0.0),
                ("kp", 3.0),
                ("kv", 0.01),
                ("damping", 0.03),
                ("frictionloss", 0.001),
            ],
        ),
        ("friction 0.5", &[("armature", 0.001), ("friction", 0.5)]),
    ];
    for hand in ["dlr_hit2", "leap"] {
        for (setting, values) in want {
            let m = &s[hand][setting]["model"];
            for (k, v) in values {
                assert_eq!(
                    m[k].as_array()
                        .map(|a| a.iter().filter_map(|x| x.as_f64()).collect::<Vec<_>>()),
                    Some(vec![*v]),
                    "{hand} / {setting}: {k} in {m}"
                );
            }
            assert_eq!(s[hand][setting]["grasps"], 2, "{hand} / {setting}");
        }
    }
}

/// Issue 46: the pile cross-check. Its implementation on hand-made piles with known outcomes
/// (a pinched lone cube is lifted; with open fingers it stays; a neighbour under a finger's
/// path makes the approach collide; every pile stays within 2 mm for 1 s without the hand),
/// then a run on two small scenes of both hands: it must run without an error and report
/// every sampled grasp (its figures are in docs/LABELS.md, not judged here).
#[test]
fn the_mujoco_pile_crosscheck_passes_its_cases_and_runs_on_two_scenes() {
    let Some(py) = python_with_mujoco() else { return };
    let text = crate::util::python_output(
        Command::new(&py).arg(script()).arg("--pile-cases"),
        "the pile cross-check disagrees with its hand-made cases",
    );
    assert!(text.contains("pile cases: all passed"), "{text}");
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("scene_specs/ci.toml");
    let spec = spec.display().to_string();
    let out = Command::new(env!("CARGO_BIN_EXE_synth"))
        .args(["--spec", &spec, "--scenes", "2", "--categories", "box,can,mug"])
        .args([
            "--per-category",
            "1",
            "--hands",
            "dlr_hit2,leap",
            "--out",
            "ds",
            "--quiet",
        ])
        .current_dir(tmp.path())
        .output()
        .expect("synth runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines = tmp.path().join("pile.jsonl");
    let s = run_crosscheck(
        &py,
        tmp.path(),
        "pile.json",
        &[
            "--scenes",
            "--per-hand",
            "3",
            "--out",
            lines.to_str().expect("utf8"),
        ],
    );
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(&lines)
        .expect("lines")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    let mut total = 0;
    for hand in ["dlr_hit2", "leap"] {
        let n = s[hand]["grasps"].as_u64().expect("grasps");
        assert!(n <= 6, "{hand}: {s}");
        assert!(
            s[hand]["rest_drift_max_m"].as_f64().is_some() || n == 0,
            "{hand}: {s}"
        );
        total += n as usize;
    }
    assert_eq!(rows.len(), total);
    for r in &rows {
        let stage = r["stage"].as_str().unwrap_or("");
        assert!(
            [
                "none",
                "rejected",
                "approach",
                "approach contact",
                "squeeze",
                "squeeze contact",
                "lift"
            ]
            .contains(&stage),
            "{r}"
        );
        assert_eq!(r["success"].as_bool(), Some(stage == "none"), "{r}");
    }
}
