//! The farm end to end through the `synth` binary: dataset files read back by pyarrow, the mcap
//! library and our reader; validation; resume after kill -9; thread counts; cluster shards and
//! merge; corruption; bad meshes; refusing other settings.
//!
//! (Over 600 lines: the end-to-end tests of the farm (one area: a dataset written, read back,
//! resumed, merged), one module per area as in the rest of `tests/it/`.)
use std::path::{Path, PathBuf};
use std::process::Command;

fn synth(args: &[&str], cwd: &Path) -> (i32, String, String) {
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

fn ci_spec() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scene_specs/ci.toml")
        .display()
        .to_string()
}

/// A small run: 5 built-in objects (5 categories, 2 object units), the CI spec (6 scenes of 3 objects, 2 grasps
/// per object, 300 iterations), into `out`, sharing a preparation cache.
fn small_run(cwd: &Path, out: &str, extra: &[&str]) -> (i32, String, String) {
    small_run_of(cwd, &ci_spec(), out, extra)
}

/// [`small_run`] with another spec file.
fn small_run_of(cwd: &Path, spec: &str, out: &str, extra: &[&str]) -> (i32, String, String) {
    let cache = cwd.join("prep-cache").display().to_string();
    let mut args = vec![
        "--spec",
        spec,
        "--categories",
        "box,can,mug,banana,plate",
        "--per-category",
        "1",
        "--out",
        out,
        "--quiet",
        "--cache-dir",
        &cache,
    ];
    args.extend_from_slice(extra);
    synth(&args, cwd)
}

/// The first shard of `table` in a dataset's manifest (its path relative to the dataset).
fn first_shard(dir: &Path, table: &str) -> String {
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).expect("manifest"))
            .expect("json");
    let files = m["files"].as_array().expect("files");
    let prefix = format!("{table}/{table}-");
    files
        .iter()
        .filter_map(|f| f["path"].as_str())
        .find(|p| p.starts_with(&prefix))
        .expect("a shard")
        .to_string()
}

/// Every data file of a dataset (relative path → bytes), without run state, cache and manifest.
fn data_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for top in [
        "objects",
        "grasps",
        "scenes",
        "scene_grasps",
        "mcap",
        "meshes",
        "hands",
    ] {
        let mut stack = vec![dir.join(top)];
        while let Some(d) = stack.pop() {
            let Ok(rd) = std::fs::read_dir(&d) else { continue };
            for e in rd.filter_map(|e| e.ok()) {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    out.push((
                        p.strip_prefix(dir).expect("prefix").display().to_string(),
                        std::fs::read(&p).expect("read"),
                    ));
                }
            }
        }
    }
    out.push((
        "failures.jsonl".into(),
        std::fs::read(dir.join("failures.jsonl")).unwrap_or_default(),
    ));
    out.sort();
    out
}

fn manifest_files(dir: &Path) -> serde_json::Value {
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).expect("manifest"))
            .expect("json");
    m["files"].clone()
}

fn python() -> Option<String> {
    match std::env::var("DEXFARM_PYTHON") {
        Ok(p) if Path::new(&p).exists() => Some(p),
        _ => {
            println!(
                "SKIP: DEXFARM_PYTHON is not set (scripts/test.sh sets it); pyarrow/mcap checks not run"
            );
            None
        }
    }
}

const PY_CHECK: &str = r#"
import sys, json, glob, os, math
import numpy as np, pyarrow.parquet as pq
from mcap.reader import make_reader
d = sys.argv[1]
m = json.load(open(os.path.join(d, "manifest.json")))
def table(name):
    files = sorted(glob.glob(os.path.join(d, name, name + "-*.parquet")))
    assert files, name
    for f in files:
        md = pq.ParquetFile(f).metadata.metadata
        assert md[b"dexfarm.schema_version"] == str(m["schema_version"]).encode() and md[b"dexfarm.table"] == name.encode(), md
    import pyarrow as pa
    return pa.concat_tables([pq.read_table(f) for f in files])
objects, grasps, scenes, sg = table("objects"), table("grasps"), table("scenes"), table("scene_grasps")
hands = pq.read_table(os.path.join(d, "hands", "hands.parquet"))
for name, t in [("objects", objects), ("grasps", grasps), ("scenes", scenes), ("scene_grasps", sg), ("hands", hands)]:
    assert t.num_rows == m["rows"][name], (name, t.num_rows, m["rows"][name])
n = m["settings"]["db"]["cloud_points"]
pts = objects.column("points").combine_chunks().flatten().flatten().to_numpy().reshape(-1, n, 3)
assert pts.shape[0] == objects.num_rows and np.isfinite(pts).all()
assert np.abs(pts).max() < 0.5
sem = grasps.column("contact_semantic").combine_chunks().flatten().to_numpy().reshape(-1, n)
dist = grasps.column("contact_distance").combine_chunks().flatten().to_numpy().reshape(-1, n)
assert sem.max() <= 5 and ((dist >= 0) & (dist <= 1)).all()
q1 = grasps.column("q1").to_numpy()
sim = grasps.column("q1_simulated").to_numpy(zero_copy_only=False)
# the cascade left out only grasps that are not valid; theirs read NaN
assert ((q1[sim] >= 0) & (q1[sim] <= 1)).all() and np.isnan(q1[~sim]).all()
assert not grasps.column("valid").to_numpy(zero_copy_only=False)[~sim].any()
poses = grasps.column("object_from_wrist").combine_chunks().flatten().to_numpy().reshape(-1, 7)
assert np.allclose(np.linalg.norm(poses[:, 3:], axis=1), 1, atol=1e-9)
dof = dict(zip(hands.column("hand").to_pylist(), hands.column("dof").to_pylist()))
for q, h in zip(grasps.column("q").to_pylist(), grasps.column("hand").to_pylist()):
    assert len(q) == dof[h]
ids = set(grasps.column("grasp_id").to_pylist())
assert len(ids) == grasps.num_rows
assert set(sg.column("grasp_id").to_pylist()) <= ids
assert set(sg.column("scene_id").to_pylist()) <= set(scenes.column("scene_id").to_pylist())
cls = sg.column("class").to_numpy()
assert set(np.unique(cls)) <= {0, 1, 2}
for row in scenes.to_pylist():
    k = len(row["instance_object_id"])
    assert k == len(row["instance_scene_from_object"]) == len(row["instance_visible_fraction"])
    assert len(row["cloud_points"]) == len(row["cloud_instance"]) > 0
    assert max(row["cloud_instance"]) <= k
    z = min(p[2] for p in row["cloud_points"])
    assert z > -0.01, z
mcaps = sorted(glob.glob(os.path.join(d, "mcap", "*.mcap")))
assert mcaps
topics = {}
every = m["settings"]["output"]["mcap_every"]
sids, scls = sg.column("scene_id").to_pylist(), sg.column("class").to_pylist()
drawn_pos = sum(1 for s, c in zip(sids, scls) if c == 2 and s % every == 0)
approach_entities = 0
for f in mcaps:
    with open(f, "rb") as fh:
        r = make_reader(fh)
        for schema, channel, message in r.iter_messages():
            topics.setdefault(channel.topic, set()).add(schema.name)
            if channel.topic == "/scene":
                body = json.loads(message.data)
                ids = {e["id"] for e in body["entities"]}
                assert "table" in ids
                for i in ids:
                    if "_approach_" in i:
                        approach_entities += 1
                        assert i.split("_approach_")[0] in ids, i  # drawn beside its grasp
            if channel.topic == "/cloud":
                body = json.loads(message.data)
                assert body["point_stride"] == 16 and len(body["data"]) > 0
# the positives drawn come with their approach
assert (approach_entities > 0) == (drawn_pos > 0), (approach_entities, drawn_pos)
assert topics == {"/scene": {"foxglove.SceneUpdate"}, "/cloud": {"foxglove.PointCloud"}, "/tf": {"foxglove.FrameTransforms"}}, topics
print("ok", objects.num_rows, grasps.num_rows, scenes.num_rows, sg.num_rows)
"#;

/// Issue 46: a pile holds only the grasps a robot could execute there. The CI job (its spec
/// places every grasp of every instance: 40 scenes × 3 instances × 2 grasps × 2 hands) against
/// the same job with the default `labels.place_only_executable = true`: the rows of the default
/// are exactly a subset of those, with the same labels, every one valid at object level, and
/// every valid grasp that collides with nothing (so not with the table either) among them.
#[test]
fn issue_46_only_grasps_that_can_be_executed_in_the_pile_are_placed() {
    use std::collections::BTreeMap;
    let tmp = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(ci_spec()).expect("ci spec");
    let text = text.replace("scenes = 6", "scenes = 40");
    let all = tmp.path().join("all.toml");
    std::fs::write(&all, &text).expect("spec");
    let placed = tmp.path().join("placed.toml");
    let executable = text.replace("place_only_executable = false", "place_only_executable = true");
    assert_ne!(executable, text, "the CI spec sets place_only_executable");
    std::fs::write(&placed, executable).expect("spec");
    for (spec, out) in [(&all, "all"), (&placed, "placed")] {
        let spec = spec.display().to_string();
        let extra = ["--hands", "dlr_hit2,leap", "--check"];
        let (code, _, err) = small_run_of(tmp.path(), &spec, out, &extra);
        assert_eq!(code, 0, "{out}: {err}");
    }
    let rows = |name: &str| {
        let ds = dexfarm::dataset::Dataset::open(&tmp.path().join(name)).expect("open");
        let mut out = BTreeMap::new();
        for f in ds.files("scene_grasps") {
            for r in dexfarm::dataset::read_scene_grasp_labels(&f).expect("rows") {
                out.insert((r.scene_id, r.instance, r.grasp_id), r);
            }
        }
        let valid: BTreeMap<u64, bool> = ds
            .object_grasps()
            .expect("grasps")
            .iter()
            .map(|(id, g)| (*id, g.valid))
            .collect();
        (out, valid)
    };
    let (placed, valid) = rows("placed");
    let (all, valid_all) = rows("all");
    assert_eq!(valid, valid_all, "the object stage is the same");
    assert_eq!(all.len(), 40 * 3 * 2 * 2, "every grasp of every instance");
    assert!(
        !placed.is_empty() && placed.len() < all.len(),
        "{} of {}",
        placed.len(),
        all.len()
    );
    for (key, r) in &placed {
        let a = all.get(key).expect("a placed grasp is one of all the grasps");
        assert!(valid[&r.grasp_id], "{key:?} is not valid");
        assert_eq!(
            (
                r.class,
                r.collides,
                r.approach_penetration_m,
                r.pregrasp_clearance_m
            ),
            (
                a.class,
                a.collides,
                a.approach_penetration_m,
                a.pregrasp_clearance_m
            ),
            "{key:?}: the same labels either way"
        );
    }
    for (key, a) in &all {
        if valid[&a.grasp_id] && !a.collides {
            assert!(
                placed.contains_key(key),
                "{key:?}: valid and free of everything, yet not placed"
            );
        }
    }
    println!(
        "placed {} of {} ({} valid)",
        placed.len(),
        all.len(),
        all.values().filter(|a| valid[&a.grasp_id]).count()
    );
}

#[test]
fn a_small_run_is_valid_and_pyarrow_mcap_and_our_reader_read_it() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, out, err) = small_run(
        tmp.path(),
        "ds",
        &["--hands", "dlr_hit2,leap", "--check", "--json"],
    );
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(out.trim().lines().last().unwrap_or("")).expect("json summary");
    assert_eq!(summary["merged"], true);
    assert_eq!(summary["rows"]["objects"], 5);
    assert_eq!(summary["rows"]["grasps"], 5 * 2 * 2);
    assert_eq!(summary["rows"]["scenes"], 6);
    // the CI spec places every instance's grasps for both hands (the default, only those a
    // robot could execute there: the test below)
    let placed = summary["rows"]["scene_grasps"].as_u64().expect("rows");
    assert_eq!(placed, 6 * 3 * 2 * 2, "every instance's grasps for both hands");
    let dir = tmp.path().join("ds");
    // our reader: scenes joined to grasps, hand clouds and crops
    let ds = dexfarm::dataset::Dataset::open(&dir).expect("open");
    assert_eq!(ds.objects().expect("objects").len(), 5);
    let mut n = 0;
    for scene in ds.scenes() {
        let scene = scene.expect("scene");
        for sg in ds.scene_grasps_of(&scene).expect("scene grasps") {
            assert_eq!(sg.scene_id, scene.scene_id);
            assert_eq!(
                scene.instance_object_id[sg.instance as usize - 1],
                sg.grasp.object_id
            );
            // the scene pose is the instance pose times the object-level grasp
            let want =
                scene.instance_scene_from_object[sg.instance as usize - 1] * sg.grasp.object_from_wrist;
            assert!((want.translation.vector - sg.scene_from_wrist.translation.vector).norm() < 1e-9);
            let h = ds.hand_cloud(&sg).expect("hand cloud");
            assert_eq!(
                h.len(),
                ds.hand(&sg.grasp.hand).expect("hand").surface_points.len()
            );
            let crop = ds.crop(&scene, &sg).expect("crop");
            assert!(crop.len() <= scene.cloud_points.len());
            assert_eq!(sg.class == 0, sg.collides);
            n += 1;
        }
    }
    assert_eq!(n, placed);
    // the report
    let (code, _, err) = synth(&["report", "ds"], tmp.path());
    assert_eq!(code, 0, "{err}");
    let md = std::fs::read_to_string(dir.join("report/report.md")).expect("report");
    assert!(md.contains("Class balance") && md.contains("classes.png"));
    let html = std::fs::read_to_string(dir.join("report/index.html")).expect("index.html");
    // every picture the page names is a PNG beside it; the gallery has 16 grasps per hand (or all,
    // here 5 objects × 2) and a scene per hand
    let srcs: Vec<&str> = html
        .split("<img src=\"")
        .skip(1)
        .filter_map(|t| t.split('"').next())
        .collect();
    for s in &srcs {
        let png = std::fs::read(dir.join("report").join(s)).unwrap_or_else(|e| panic!("{s}: {e}"));
        assert_eq!(&png[1..4], b"PNG", "{s}");
    }
    for h in ["dlr_hit2", "leap"] {
        assert_eq!(
            srcs.iter()
                .filter(|s| s.starts_with(&format!("gallery/{h}_")) && !s.ends_with("_scene.png"))
                .count(),
            (5 * 2).min(dexfarm::dataset::gallery::PER_HAND),
            "gallery of {h}: {srcs:?}"
        );
        assert!(
            srcs.contains(&format!("gallery/{h}_scene.png").as_str()),
            "no scene picture of {h}"
        );
    }
    let Some(py) = python() else { return };
    // the page in a real browser: every image loads, the titles and table headers are there
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_report_browser.py");
    let shot = tmp.path().join("report.png");
    let expect = [
        "Summary",
        "Objects and grasps per category",
        "Grasps per hand",
        "Scene grasps: class balance and the lift check",
        "Settling",
        "Time per stage",
        "Gallery",
        "Failures",
        "Settings of the run",
        "valid fraction",
        "Q1 median",
        "ε median",
        "grasp types",
        "affordances",
        "held fraction [95 % interval]",
    ];
    let out = Command::new(&py)
        .arg(&script)
        .arg(&dir)
        .arg(&shot)
        .arg("--expect")
        .args(expect)
        .output()
        .expect("browser check runs");
    match out.status.code() {
        Some(0) => {
            println!("{}", String::from_utf8_lossy(&out.stdout));
            assert_eq!(&std::fs::read(&shot).expect("screenshot")[1..4], b"PNG");
            // the check sees a broken image: remove one picture and it fails, naming it
            std::fs::remove_file(dir.join("report/q1.png")).expect("remove");
            let out = Command::new(&py)
                .arg(&script)
                .arg(&dir)
                .arg(&shot)
                .output()
                .expect("browser check runs");
            assert_eq!(
                out.status.code(),
                Some(1),
                "a missing picture passed: {}",
                String::from_utf8_lossy(&out.stdout)
            );
            assert!(
                String::from_utf8_lossy(&out.stderr).contains("q1.png"),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        Some(2) => println!("{}", String::from_utf8_lossy(&out.stdout)),
        _ => panic!(
            "the report fails in Chromium: {}\n{}",
            String::from_utf8_lossy(&out.stderr),
            String::from_utf8_lossy(&out.stdout)
        ),
    }
    let out = Command::new(py)
        .arg("-c")
        .arg(PY_CHECK)
        .arg(&dir)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "pyarrow/mcap check failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    println!("{}", String::from_utf8_lossy(&out.stdout));
    // the loader script
    let py = std::env::var("DEXFARM_PYTHON").expect("python");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/load_dataset.py");
    let out = Command::new(py)
        .arg(&script)
        .arg(&dir)
        .output()
        .expect("loader runs");
    assert!(
        out.status.success(),
        "load_dataset.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("72 scene grasps"), "{text}");
}

/// Issue #32: the same bytes on a machine whose libm is another. glibc picks its `sin`, `exp`,
/// `log`, … by the CPU (FMA versions where the CPU has FMA) and their last bits differ; with
/// `GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA` it takes the code of a CPU without them. The
/// farm's float functions come from the `libm` crate (`math::Portable`, rapier's and parry's
/// `enhanced-determinism`), so both runs, each preparing its objects afresh, write the same
/// files. Before, 23 of 49 files of the CI-spec job differed (grasps, labels, classes, the
/// convex parts).
#[test]
fn issue_32_the_same_bytes_whichever_code_glibc_picks_for_its_libm() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = ci_spec();
    let run = |out: &str, tunables: Option<&str>| {
        let cache = tmp.path().join(format!("cache-{out}")).display().to_string();
        let mut c = Command::new(env!("CARGO_BIN_EXE_synth"));
        c.args([
            "--spec",
            &spec,
            "--categories",
            "box,can,mug,banana,plate",
            "--per-category",
            "1",
            "--hands",
            "dlr_hit2,leap",
            "--out",
            out,
            "--quiet",
            "--cache-dir",
            &cache,
        ])
        .current_dir(tmp.path());
        if let Some(t) = tunables {
            c.env("GLIBC_TUNABLES", t);
        }
        let o = c.output().expect("runs");
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run("plain", None);
    run("no-fma", Some("glibc.cpu.hwcaps=-AVX2,-FMA"));
    let (a, b) = (
        data_files(&tmp.path().join("plain")),
        data_files(&tmp.path().join("no-fma")),
    );
    let differ: Vec<&String> = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| x != y)
        .map(|(x, _)| &x.0)
        .collect();
    assert!(
        a.len() == b.len() && differ.is_empty(),
        "files that differ when glibc takes its non-FMA code: {differ:?}"
    );
}

#[test]
fn kill_9_then_resume_gives_the_bytes_of_an_uninterrupted_run_and_threads_do_not_matter() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, _, err) = small_run(tmp.path(), "whole", &["--threads", "2"]);
    assert_eq!(code, 0, "{err}");
    let whole = data_files(&tmp.path().join("whole"));
    // one thread, same bytes
    let (code, _, err) = small_run(tmp.path(), "one", &["--threads", "1"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        whole == data_files(&tmp.path().join("one")),
        "1 and 2 threads must give the same bytes"
    );
    // kill -9 at several moments, resume each time until complete
    let spec = ci_spec();
    let cache = tmp.path().join("prep-cache").display().to_string();
    let mut kills = 0;
    for delay_ms in [150u64, 400, 900] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_synth"))
            .args([
                "--spec",
                &spec,
                "--categories",
                "box,can,mug,banana,plate",
                "--per-category",
                "1",
                "--out",
                "killed",
                "--quiet",
                "--cache-dir",
                &cache,
                "--threads",
                "2",
            ])
            .current_dir(tmp.path())
            .spawn()
            .expect("spawn");
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        if child.try_wait().expect("wait").is_none() {
            child.kill().expect("kill -9");
            kills += 1;
        }
        let _ = child.wait();
    }
    println!("killed {kills} runs");
    let (code, _, err) = small_run(tmp.path(), "killed", &["--resume"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        whole == data_files(&tmp.path().join("killed")),
        "resumed dataset differs from the uninterrupted one"
    );
    assert_eq!(
        manifest_files(&tmp.path().join("whole")),
        manifest_files(&tmp.path().join("killed"))
    );
    // nothing half-written is left visible
    let leftovers: Vec<_> = data_files(&tmp.path().join("killed"))
        .into_iter()
        .filter(|(p, _)| p.contains(".tmp-"))
        .map(|(p, _)| p)
        .collect();
    assert!(
        leftovers.is_empty()
            || leftovers
                .iter()
                .all(|p| !manifest_files(&tmp.path().join("killed"))
                    .to_string()
                    .contains(p.as_str())),
        "{leftovers:?}"
    );
}

#[test]
fn shards_made_separately_and_merged_equal_a_single_run() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, _, err) = small_run(tmp.path(), "single", &[]);
    assert_eq!(code, 0, "{err}");
    // the object stage as 2 shards, then the scene stage as 2 shards, then merge
    for stage in ["objects", "scenes"] {
        for i in ["0", "1"] {
            let (code, _, err) = small_run(
                tmp.path(),
                "sharded",
                &["--stage", stage, "--shard-index", i, "--shard-count", "2"],
            );
            assert_eq!(code, 0, "{stage} shard {i}: {err}");
        }
    }
    assert!(
        !tmp.path().join("sharded/manifest.json").exists(),
        "no manifest before merge"
    );
    let (code, out, err) = synth(&["merge", "--out", "sharded"], tmp.path());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("merged"), "{out}");
    assert!(data_files(&tmp.path().join("single")) == data_files(&tmp.path().join("sharded")));
    assert_eq!(
        manifest_files(&tmp.path().join("single")),
        manifest_files(&tmp.path().join("sharded"))
    );
    // an incomplete set is refused, naming what is missing
    {
        let i = "0";
        let (code, _, err) = small_run(
            tmp.path(),
            "partial",
            &["--stage", "objects", "--shard-index", i, "--shard-count", "2"],
        );
        assert_eq!(code, 0, "{err}");
    }
    let (code, _, err) = synth(&["merge", "--out", "partial", "--stage", "objects"], tmp.path());
    assert_eq!(code, 1);
    // task 1 of 2 has the second unit of the plan (mug_000 heads it: units are cut by name)
    assert!(err.contains("objects unit mug_000 (missing)"), "{err}");
    // the scene stage before the object stage is complete is refused
    let (code, _, err) = small_run(
        tmp.path(),
        "partial",
        &["--stage", "scenes", "--shard-index", "0", "--shard-count", "2"],
    );
    assert_eq!(code, 1);
    assert!(err.contains("object stage is incomplete"), "{err}");
    // SLURM variables pick the shard
    let spec = ci_spec();
    let cache = tmp.path().join("prep-cache").display().to_string();
    let out = Command::new(env!("CARGO_BIN_EXE_synth"))
        .args([
            "--spec",
            &spec,
            "--categories",
            "box,can,mug,banana,plate",
            "--per-category",
            "1",
            "--out",
            "partial",
            "--quiet",
            "--cache-dir",
            &cache,
            "--stage",
            "objects",
        ])
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .current_dir(tmp.path())
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (code, _, err) = synth(&["merge", "--out", "partial", "--stage", "objects"], tmp.path());
    assert_eq!(code, 0, "array task 1 of 2 is shard 1: {err}");
}

#[test]
fn validation_detects_a_corrupted_shard_and_other_settings_are_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, _, err) = small_run(tmp.path(), "ds", &[]);
    assert_eq!(code, 0, "{err}");
    let (code, out, _) = synth(&["validate", "ds"], tmp.path());
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("valid"), "{out}");
    // flip one byte in the middle of a grasps shard
    let first = first_shard(&tmp.path().join("ds"), "grasps");
    let p = tmp.path().join("ds").join(&first);
    let mut b = std::fs::read(&p).expect("read");
    let k = b.len() / 2;
    b[k] ^= 0x55;
    std::fs::write(&p, &b).expect("write");
    let (code, out, _) = synth(&["validate", "ds"], tmp.path());
    assert_eq!(code, 1, "{out}");
    assert!(out.contains(&first) && out.contains("checksum"), "{out}");
    // a run with other settings into the folder is refused …
    let (code, _, err) = small_run(tmp.path(), "ds", &["--seed", "5"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("other settings") && err.contains("--overwrite"),
        "{err}"
    );
    // … and the same settings repair the corrupted unit (its checksum no longer matches)
    let (code, _, err) = small_run(tmp.path(), "ds", &[]);
    assert_eq!(code, 0, "{err}");
    let (code, out, _) = synth(&["validate", "ds"], tmp.path());
    assert_eq!(code, 0, "{out}");
    // issue #32's corpus: a truncated shard and a manifest with a wrong checksum are named
    let shard = tmp.path().join("ds/scene_grasps/scene_grasps-00000.parquet");
    assert_eq!(
        first_shard(&tmp.path().join("ds"), "scene_grasps"),
        "scene_grasps/scene_grasps-00000.parquet",
        "scene units are numbered"
    );
    let whole = std::fs::read(&shard).expect("read");
    std::fs::write(&shard, &whole[..whole.len() / 2]).expect("truncate");
    let (code, out, _) = synth(&["validate", "ds"], tmp.path());
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("scene_grasps/scene_grasps-00000.parquet"), "{out}");
    std::fs::write(&shard, &whole).expect("restore");
    let mp = tmp.path().join("ds/manifest.json");
    let manifest = std::fs::read_to_string(&mp).expect("manifest");
    let mut m: serde_json::Value = serde_json::from_str(&manifest).expect("json");
    m["files"][0]["sha256"] = serde_json::json!("00".repeat(32));
    let named = m["files"][0]["path"].as_str().expect("path").to_string();
    std::fs::write(&mp, serde_json::to_string_pretty(&m).expect("json")).expect("write");
    let (code, out, _) = synth(&["validate", "ds"], tmp.path());
    assert_eq!(code, 1, "{out}");
    assert!(out.contains(&named) && out.contains("checksum"), "{out}");
    std::fs::write(&mp, manifest).expect("restore");
    // --overwrite replaces it (exit 3: complete, with items in failures.jsonl, such as a scene
    // whose pile would not come to rest)
    let (code, _, err) = small_run(tmp.path(), "ds", &["--seed", "5", "--overwrite"]);
    assert!(code == 0 || code == 3, "{code}: {err}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("ds/manifest.json")).expect("m"))
            .expect("json");
    assert_eq!(m["settings"]["seed"], 5);
}

#[test]
fn a_bad_mesh_in_the_object_database_is_listed_in_failures_while_the_run_completes() {
    let tmp = tempfile::tempdir().expect("tmp");
    let db: PathBuf = tmp.path().join("db");
    std::fs::create_dir_all(&db).expect("dir");
    dexfarm::geometry::primitives::box_mesh(
        dexfarm::math::V3::new(0.05, 0.06, 0.07),
        dexfarm::geometry::mesh::Part::Unknown,
    )
    .write_obj(&db.join("ok_box.obj"))
    .expect("obj");
    std::fs::write(
        db.join("broken.stl"),
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n",
    )
    .expect("w");
    let (code, _, err) = small_run(tmp.path(), "ds", &["--object-db", "db", "--check"]);
    assert_eq!(code, 3, "finished, with failures: {err}");
    let failures = std::fs::read_to_string(tmp.path().join("ds/failures.jsonl")).expect("failures");
    let lines: Vec<serde_json::Value> = failures
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(lines.len(), 1, "{failures}");
    assert_eq!(lines[0]["stage"], "objects");
    assert!(
        lines[0]["reason"].as_str().unwrap_or("").contains("broken.stl"),
        "{failures}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("ds/manifest.json")).expect("m"))
            .expect("json");
    assert_eq!(m["rows"]["objects"], 6, "5 built-in objects and the good box");
    assert_eq!(m["rows"]["scenes"], 6);
}

#[test]
fn docs_schema_md_is_the_generated_schema() {
    let want = dexfarm::io::schema::markdown();
    let have = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/SCHEMA.md"))
        .expect("docs/SCHEMA.md");
    assert!(
        have == want,
        "docs/SCHEMA.md is stale: regenerate with `cargo run -- schema > docs/SCHEMA.md`"
    );
}

/// Issue #32: the keys cover the contents of the input files and the build. Editing a user
/// hand's sidecar or URDF or a user object file between two runs, or a run file left by another
/// build, makes the second run (and `merge`) refuse, naming the file or the build; with the files
/// restored the run resumes and keeps every unit.
#[test]
fn issue_32_an_edited_sidecar_or_object_file_makes_resume_refuse_naming_it() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (hand, db) = (tmp.path().join("hand"), tmp.path().join("db"));
    std::fs::create_dir_all(&hand).expect("dir");
    std::fs::create_dir_all(&db).expect("dir");
    let leap = Path::new(env!("CARGO_MANIFEST_DIR")).join("hands/leap");
    for f in ["leap.toml", "leap.urdf"] {
        std::fs::copy(leap.join(f), hand.join(f)).expect("copy");
    }
    let obj = db.join("ok_box.obj");
    dexfarm::geometry::primitives::box_mesh(
        dexfarm::math::V3::new(0.05, 0.06, 0.07),
        dexfarm::geometry::mesh::Part::Unknown,
    )
    .write_obj(&obj)
    .expect("obj");
    let spec = ci_spec();
    let run = || {
        synth(
            &[
                "--spec",
                &spec,
                "--no-builtin",
                "--object-db",
                "db",
                "--hands",
                "hand/leap.toml",
                "--stage",
                "objects",
                "--out",
                "ds",
                "--quiet",
            ],
            tmp.path(),
        )
    };
    let (code, _, err) = run();
    assert_eq!(code, 0, "{err}");
    let sidecar = std::fs::read(hand.join("leap.toml")).expect("read");
    let mut edited = sidecar.clone();
    edited.extend_from_slice(b"\n# an edit\n");
    std::fs::write(hand.join("leap.toml"), &edited).expect("write");
    let (code, _, err) = run();
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("other settings")
            && err.contains("leap.toml (hand leap: sidecar) changed since the run was made"),
        "{err}"
    );
    assert!(
        err.contains("units made under the old key: objects 1 (ok_box)"),
        "the refusal lists the units made: {err}"
    );
    std::fs::write(hand.join("leap.toml"), &sidecar).expect("write");
    let mesh = std::fs::read(&obj).expect("read");
    std::fs::write(&obj, [mesh.as_slice(), b"# an edit\n"].concat()).expect("write");
    let (code, _, err) = run();
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("ok_box.obj (object ok_box: mesh) changed since the run was made"),
        "{err}"
    );
    std::fs::write(&obj, &mesh).expect("write");
    // the URDF, likewise
    let urdf = std::fs::read(hand.join("leap.urdf")).expect("read");
    std::fs::write(
        hand.join("leap.urdf"),
        [urdf.as_slice(), b"<!-- an edit -->\n"].concat(),
    )
    .expect("write");
    let (code, _, err) = run();
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("leap.urdf (hand leap: urdf) changed since the run was made"),
        "{err}"
    );
    std::fs::write(hand.join("leap.urdf"), &urdf).expect("write");
    // another build: the run file as another commit's binary would have left it
    let run_path = tmp.path().join("ds/.dexfarm/run.json");
    let run_text = std::fs::read_to_string(&run_path).expect("run.json");
    let mut other: serde_json::Value = serde_json::from_str(&run_text).expect("json");
    other["settings"]["versions"]["build"] = serde_json::json!("0.1.0+0123456789ab");
    other["folder_key"] = serde_json::json!("f".repeat(64));
    std::fs::write(&run_path, serde_json::to_string(&other).expect("json")).expect("write");
    let (code, _, err) = run();
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("the run was made by another build of dexfarm (0.1.0+0123456789ab ≠"),
        "{err}"
    );
    let (code, _, err) = synth(&["merge", "--out", "ds", "--stage", "objects"], tmp.path());
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("cannot merge") && err.contains("another build of dexfarm"),
        "merge refuses the same way: {err}"
    );
    std::fs::write(&run_path, &run_text).expect("write");
    let (code, out, err) = synth(
        &[
            "--spec",
            &spec,
            "--no-builtin",
            "--object-db",
            "db",
            "--hands",
            "hand/leap.toml",
            "--stage",
            "objects",
            "--out",
            "ds",
            "--json",
            "--quiet",
        ],
        tmp.path(),
    );
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).expect("summary json");
    assert_eq!(
        summary["units_run"], 0,
        "the restored files resume the finished run: {out}"
    );
    // the build is part of the key: the run state records it
    let run_json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("ds/.dexfarm/run.json")).expect("run.json"),
    )
    .expect("json");
    assert_eq!(
        run_json["settings"]["versions"]["build"],
        dexfarm::farm::Versions::current().build
    );
    assert!(
        dexfarm::farm::Versions::current()
            .build
            .starts_with(env!("CARGO_PKG_VERSION"))
    );
}

/// Issue #32: a disk that fills up mid-run. The run goes into a 600 kB tmpfs (the dataset takes
/// about 1.2 MB): it stops with an error naming the file and the full disk, every data file it
/// left in place is whole (byte-identical to an uninterrupted run's), and once the space is
/// there a resume completes the same bytes. Needs root to mount the tmpfs; skipped otherwise.
#[test]
fn issue_32_a_disk_that_fills_up_stops_cleanly_and_a_resume_completes_the_same_bytes() {
    let tmp = tempfile::tempdir().expect("tmp");
    let full = tmp.path().join("full");
    std::fs::create_dir_all(&full).expect("dir");
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=600k", "tmpfs"])
        .arg(&full)
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !mounted {
        println!("SKIP: cannot mount a tmpfs here (needs root)");
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _guard = Unmount(full.clone());
    let (code, _, err) = small_run(tmp.path(), "ref", &[]);
    assert_eq!(code, 0, "{err}");
    let want = data_files(&tmp.path().join("ref"));
    let (code, _, err) = small_run(tmp.path(), "full/ds", &[]);
    println!("on the full disk: exit {code}: {err}");
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("No space left on device") && err.contains("full/ds/"),
        "{err}"
    );
    let left = data_files(&full.join("ds"));
    for (path, bytes) in &left {
        let w = want
            .iter()
            .find(|(p, _)| p == path)
            .unwrap_or_else(|| panic!("{path} is not a file of the dataset"));
        assert!(&w.1 == bytes, "{path} was left half-written");
    }
    assert!(
        left.len() < want.len(),
        "the disk filled up before the end: {} of {} files",
        left.len(),
        want.len()
    );
    assert!(
        Command::new("mount")
            .args(["-o", "remount,size=64m"])
            .arg(&full)
            .status()
            .map(|s| s.success())
            .unwrap_or(false),
        "remount"
    );
    let (code, _, err) = small_run(tmp.path(), "full/ds", &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        data_files(&full.join("ds")) == want,
        "the resumed run differs from the uninterrupted one"
    );
}

/// Issue #32, point 2: object units, grasp ids and every row come from each object's identity
/// (its name and content), not from its place in the discovery order. Objects added to the
/// database mid-run make their own unit (or remake the one they land in) when the run is
/// resumed: the other units are kept, and the folder ends byte-identical to a fresh run of the
/// larger database; removed again, the folder returns to the first run's bytes. One added object
/// is a byte copy of another under another name: each keeps its own name and grasp ids (the
/// preparation cache holds content, not names).
#[test]
fn issue_32_adding_an_object_keeps_the_other_units_and_their_bytes() {
    use dexfarm::geometry::{Part, primitives::box_mesh};
    let tmp = tempfile::tempdir().expect("tmp");
    let db = tmp.path().join("db");
    std::fs::create_dir_all(&db).expect("dir");
    let make = |name: &str, x: f64| {
        box_mesh(dexfarm::math::V3::new(x, 0.06, 0.07), Part::Unknown)
            .write_obj(&db.join(name))
            .expect("obj")
    };
    for (name, x) in [("a_box.obj", 0.05), ("e_box.obj", 0.045), ("f_box.obj", 0.052)] {
        make(name, x);
    }
    let spec = ci_spec();
    let run = |out: &str| {
        synth(
            &[
                "--spec",
                &spec,
                "--no-builtin",
                "--object-db",
                "db",
                "--hands",
                "leap",
                "--stage",
                "objects",
                "--out",
                out,
                "--quiet",
                "--json",
            ],
            tmp.path(),
        )
    };
    let summary =
        |out: &str| -> serde_json::Value { serde_json::from_str(out.trim()).expect("summary json") };
    let (code, _, err) = run("ds1");
    assert_eq!(code, 0, "{err}");
    let first = data_files(&tmp.path().join("ds1"));
    // b_box and c_box sort between a_box and e_box; c_box has a_box's bytes
    make("b_box.obj", 0.055);
    std::fs::copy(db.join("a_box.obj"), db.join("c_box.obj")).expect("copy");
    let names = ["a_box", "b_box", "c_box", "e_box", "f_box"];
    let units: Vec<Vec<&str>> = dexfarm::farm::cut_by_name(&names, 4)
        .into_iter()
        .map(|r| names[r].to_vec())
        .collect();
    assert_eq!(
        units,
        [
            vec!["a_box"],
            vec!["b_box", "c_box"],
            vec!["e_box"],
            vec!["f_box"]
        ],
        "the CI spec's 4 objects per shard cut these names so"
    );
    let (code, out, err) = run("ds2");
    assert_eq!(code, 0, "{err}");
    let (code, out1, err) = run("ds1");
    assert_eq!(code, 0, "{err}");
    let resumed = summary(&out1);
    assert_eq!(
        (resumed["units_run"].as_u64(), resumed["units_skipped"].as_u64()),
        (Some(1), Some(3)),
        "one new unit, three kept: {out1}"
    );
    assert!(
        resumed["notes"]
            .to_string()
            .contains("db/b_box.obj (object b_box: mesh) was added"),
        "{out1}"
    );
    assert!(
        data_files(&tmp.path().join("ds1")) == data_files(&tmp.path().join("ds2")),
        "the resumed folder differs from a fresh run of the larger database: {out}"
    );
    let rows = |ds: &str, table: &str, keep: &dyn Fn(&str) -> bool| {
        let mut files: Vec<PathBuf> = std::fs::read_dir(tmp.path().join(ds).join(table))
            .expect("table folder")
            .map(|e| e.expect("entry").path())
            .collect();
        files.sort();
        let batches: Vec<arrow::record_batch::RecordBatch> = files
            .iter()
            .map(|f| {
                let b = dexfarm::io::read_parquet(f, None).expect("shard");
                let ids = dexfarm::io::Cols(&b)
                    .str(dexfarm::io::col::grasps::OBJECT_ID)
                    .expect("object_id");
                let mask =
                    arrow::array::BooleanArray::from(ids.iter().map(|id| keep(id)).collect::<Vec<bool>>());
                arrow::compute::filter_record_batch(&b, &mask).expect("filter")
            })
            .collect();
        arrow::compute::concat_batches(&batches[0].schema(), &batches).expect("concat")
    };
    let copy = rows("ds2", "grasps", &|id| id == "c_box");
    assert!(copy.num_rows() > 0, "c_box has its rows under its own name");
    let ids = |b: &arrow::record_batch::RecordBatch| {
        dexfarm::io::Cols(b)
            .u64(dexfarm::io::col::grasps::GRASP_ID)
            .expect("grasp_id")
            .to_vec()
    };
    let original = rows("ds2", "grasps", &|id| id == "a_box");
    assert!(
        ids(&copy).iter().all(|g| !ids(&original).contains(g)),
        "a byte copy under another name has other grasp ids"
    );
    let (code, out, err) = synth(&["validate", "ds1"], tmp.path());
    assert_eq!(code, 0, "{out}{err}");
    // removed again: the unit goes, records and files, and the folder is the first run's
    std::fs::remove_file(db.join("b_box.obj")).expect("rm");
    std::fs::remove_file(db.join("c_box.obj")).expect("rm");
    let (code, out1, err) = run("ds1");
    assert_eq!(code, 0, "{err}");
    let back = summary(&out1);
    assert_eq!(
        (back["units_run"].as_u64(), back["units_skipped"].as_u64()),
        (Some(0), Some(3)),
        "{out1}"
    );
    assert!(
        back["notes"]
            .to_string()
            .contains("dropped 1 unit no longer in the plan"),
        "{out1}"
    );
    assert!(
        data_files(&tmp.path().join("ds1")) == first,
        "removing the objects again does not give the first run's files back"
    );
    assert!(
        !tmp.path().join("ds1/.dexfarm/units/objects-b_box.json").exists(),
        "the stale unit's record is gone"
    );
}

/// Issue #32, point 1: `merge` validates the dataset before it writes the manifest. A shard
/// whose unit record matches its bytes but whose labels break their definitions (Q1 above the
/// fraction of trials run, as a bug or a hand edit would leave it) is refused, and no manifest
/// is written.
#[test]
fn issue_32_merge_validates_before_it_writes_the_manifest() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    for i in ["0", "1"] {
        let (code, _, err) = small_run(
            tmp.path(),
            "sharded",
            &["--stage", "objects", "--shard-index", i, "--shard-count", "2"],
        );
        assert_eq!(code, 0, "shard {i}: {err}");
    }
    // Q1 = 1.5 in the first grasp of the first object unit, the unit record updated to the new bytes
    let script = r#"
import glob, hashlib, json, sys
import pyarrow as pa, pyarrow.parquet as pq
d = sys.argv[1]
rec_path = sorted(glob.glob(d + "/.dexfarm/units/objects-*.json"))[0]
rel = [f["path"] for f in json.load(open(rec_path))["files"] if f["path"].startswith("grasps/")][0]
print(rel)
path = d + "/" + rel
orig = pq.read_table(path)
q1 = orig.column("q1").to_pylist()
q1[0] = 1.5
t = orig.set_column(orig.schema.get_field_index("q1"), orig.schema.field("q1"), pa.array(q1, pa.float64()))
t = t.replace_schema_metadata({k: v for k, v in pq.ParquetFile(path).metadata.metadata.items() if k != b"ARROW:schema"})
pq.write_table(t, path, compression="zstd", use_compliant_nested_type=False)
rec = json.load(open(rec_path))
b = open(path, "rb").read()
for f in rec["files"]:
    if f["path"] == rel:
        f["bytes"], f["sha256"] = len(b), hashlib.sha256(b).hexdigest()
json.dump(rec, open(rec_path, "w"))
"#;
    let out = Command::new(&py)
        .args(["-c", script, &tmp.path().join("sharded").display().to_string()])
        .output()
        .expect("python");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rel = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let (code, _, err) = synth(&["merge", "--out", "sharded", "--stage", "objects"], tmp.path());
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("does not validate") && err.contains(&rel) && err.contains("q1 = 1.5"),
        "{err}"
    );
    assert!(
        !tmp.path().join("sharded/manifest.json").exists(),
        "no manifest for an invalid dataset"
    );
}

/// Issue #32, point 7: every mesh of the bad-input corpus (`tests/data/bad/meshes/`, see its
/// README) in one object database beside a good box. Each bad file is a failure whose reason
/// names the file, the inverted box is repaired and prepared, the run ends with exit code 3
/// (finished with failures), and what it wrote is complete and valid.
#[test]
fn issue_32_every_file_of_the_bad_mesh_corpus_is_a_named_failure_and_the_run_completes() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad/meshes");
    let tmp = tempfile::tempdir().expect("tmp");
    let db = tmp.path().join("db");
    std::fs::create_dir_all(&db).expect("dir");
    let mut bad = Vec::new();
    for e in std::fs::read_dir(&corpus).expect("corpus") {
        let p = e.expect("entry").path();
        let name = p.file_name().expect("name").to_string_lossy().into_owned();
        std::fs::copy(&p, db.join(&name)).expect("copy");
        if name != "inverted.obj" {
            bad.push(name);
        }
    }
    bad.sort();
    assert!(bad.len() >= 7, "{bad:?}");
    dexfarm::geometry::primitives::box_mesh(
        dexfarm::math::V3::new(0.05, 0.06, 0.07),
        dexfarm::geometry::Part::Unknown,
    )
    .write_obj(&db.join("ok_box.obj"))
    .expect("obj");
    let spec = ci_spec();
    let (code, _, err) = synth(
        &[
            "--spec",
            &spec,
            "--no-builtin",
            "--object-db",
            "db",
            "--hands",
            "leap",
            "--stage",
            "objects",
            "--out",
            "ds",
            "--check",
            "--quiet",
        ],
        tmp.path(),
    );
    assert_eq!(code, 3, "finished, with failures: {err}");
    let failures = std::fs::read_to_string(tmp.path().join("ds/failures.jsonl")).expect("failures");
    let lines: Vec<serde_json::Value> = failures
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    for name in &bad {
        let hit = lines
            .iter()
            .find(|l| l["reason"].as_str().unwrap_or("").contains(name.as_str()));
        println!(
            "{name}: {}",
            hit.map_or("NOT A FAILURE".to_string(), |l| l["reason"].to_string())
        );
        assert!(
            hit.is_some_and(|l| l["stage"] == "objects"),
            "{name} is a failure naming the file: {failures}"
        );
    }
    assert_eq!(lines.len(), bad.len(), "one failure per bad file: {failures}");
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("ds/manifest.json")).expect("manifest"),
    )
    .expect("json");
    assert_eq!(
        m["rows"]["objects"], 2,
        "the good box and the repaired inverted box"
    );
    let (code, out, err) = synth(&["validate", "ds"], tmp.path());
    assert_eq!(code, 0, "{out}{err}");
}

/// Issue #47: a run built from a spec by the library (`RunSpec`, `RunOverrides`,
/// `FarmSettings::from_spec`): a flag goes over its spec field in one place, the grasp-type mix
/// is a spec field like the others (the spec's `grasps.types` and the flag give the same
/// synthesis), the seed reaches the database and the synthesis, and bad values name the key.
#[test]
fn a_run_from_a_spec_takes_the_flags_over_its_fields_in_one_place() {
    use dexfarm::farm::{FarmSettings, RunOverrides, RunSpec};
    let p = std::path::Path::new("specs/run.toml");
    let text = "seed = 3\nscenes = 3\n[grasps]\nper_object = 4\ntypes = [\"pinch=0.3\", \"power=0.7\"]\n";
    let spec = RunSpec::from_toml(text, p).expect("spec");
    let db = dexfarm::assets::ObjectDbSettings::default();
    let from_file = FarmSettings::from_spec(&spec, db.clone(), vec!["dlr_hit2".into()]).expect("settings");
    assert_eq!(from_file.spec.scenes, 3);
    assert_eq!(from_file.grasps_per_object, 4);
    assert_eq!(
        (from_file.seed, from_file.db.seed, from_file.synth.seed),
        (3, 3, 3)
    );
    // the seed is written once, and reading the settings sets it everywhere again
    let json = serde_json::to_value(&from_file).expect("json");
    assert!(
        json["db"].get("seed").is_none() && json["synth"].get("seed").is_none(),
        "{json}"
    );
    let back: FarmSettings = serde_json::from_value(json).expect("read back");
    assert_eq!(back, from_file);
    let names: Vec<String> = from_file
        .synth
        .type_mix
        .iter()
        .map(|(t, w)| format!("{t:?}={w}"))
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    // the same mix and a seed from the flags over a spec without them
    let plain = RunSpec::from_toml("scenes = 3\n[grasps]\nper_object = 4\n", p).expect("spec");
    let flags = RunOverrides {
        seed: Some(11),
        grasp_types: Some(vec!["pinch=0.3".into(), "power=0.7".into()]),
        iterations: Some(500),
        ..Default::default()
    };
    let run = plain.with(&flags).expect("flags");
    let from_flags = FarmSettings::from_spec(&run, db.clone(), vec!["dlr_hit2".into()]).expect("settings");
    assert_eq!(from_flags.synth.type_mix, from_file.synth.type_mix);
    assert_eq!(from_flags.synth.iterations, 500);
    assert_eq!(
        (from_flags.seed, from_flags.db.seed, from_flags.synth.seed),
        (11, 11, 11)
    );
    // a flag not given leaves the spec's value
    let kept = RunSpec::load(None)
        .expect("default")
        .with(&RunOverrides::default())
        .expect("none");
    assert_eq!(kept, RunSpec::load(None).expect("default"));
    // bad values name the place and the key
    let e = RunSpec::from_toml("[grasps]\ntypes = [\"pnch=1\"]\n", p).expect_err("type");
    assert!(
        e.to_string().contains("specs/run.toml")
            && e.to_string().contains("grasps.types")
            && e.to_string().contains("pnch"),
        "{e}"
    );
    let bad = RunOverrides {
        grasp_types: Some(vec!["power".into()]),
        ..Default::default()
    };
    let e = RunSpec::load(None)
        .expect("default")
        .with(&bad)
        .expect_err("flag");
    assert!(
        e.to_string().contains("<command line>") && e.to_string().contains("grasps.types"),
        "{e}"
    );
}
