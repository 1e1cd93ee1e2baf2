//! The PointNetGPD++ evaluator: its data against the definitions (split by scene and object,
//! clouds in the wrist frame, inside the crop cylinder), a tiny model overfitting a few grasps,
//! the metrics on constructed predictions, and training that resumes exactly.
//!
//! (Over 600 lines: the tests of one area (the evaluator and the pipeline's evaluation) in one
//! binary.)
mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use burn::optim::AdamConfig;
use burn::prelude::*;
use dexfarm_learn::data::evaluator::{GpdData, GpdDataConfig, GpdSample, make_batch};
use dexfarm_learn::data::{Split, split_of};
use dexfarm_learn::model::evaluator::{Gpd, GpdConfig};
use dexfarm_learn::model::pointnet::{BackboneConfig, SaConfig};
use dexfarm_learn::train::Quiet;
use dexfarm_learn::train::evaluator::{GpdTrainConfig, score, train_gpd, train_step};

/// A small farm dataset with scenes (the CI spec: 6 scenes of 3 objects), made once per run.
fn dataset() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| common::farm_dataset("gpd", false))
}

fn tiny() -> GpdConfig {
    let b = BackboneConfig {
        points: 64,
        sa: vec![SaConfig {
            centres: 16,
            radius_m: 0.05,
            samples: 8,
            mlp: vec![16, 32],
        }],
        global_mlp: vec![32, 64],
    };
    GpdConfig {
        hand: b.clone(),
        scene: b,
        head: vec![32],
    }
}

/// A tiny CVAE run config (128 points, one level, latent 16: the 15 finger-anchor dimensions of
/// the presets' structured latent and one more).
fn tiny_cvae() -> dexfarm_learn::train::cvae::TrainConfig {
    let mut c = dexfarm_learn::train::cvae::TrainConfig::for_preset("small").expect("preset");
    c.model.backbone = BackboneConfig {
        points: 128,
        sa: vec![SaConfig {
            centres: 32,
            radius_m: 0.04,
            samples: 8,
            mlp: vec![16, 32],
        }],
        global_mlp: vec![32, 64],
    };
    c.model.fp_mlp = vec![vec![32], vec![32]];
    c.model.latent = 16;
    c
}

/// A tiny evaluation: 2 maps per target, one test object, one test scene, a short detection
/// without Q1 in its labels.
fn tiny_eval() -> dexfarm_learn::infer::plan::EvalConfig {
    let mut detect = dexfarm::detect::DetectSettings {
        iterations: 15,
        screen_iterations: 5,
        spins: 2,
        ..Default::default()
    };
    detect.label.q1 = None;
    dexfarm_learn::infer::plan::EvalConfig {
        maps: 2,
        objects: 1,
        scenes: 1,
        detect,
        ..Default::default()
    }
}

fn data_cfg() -> GpdDataConfig {
    GpdDataConfig {
        val_fraction: 0.3,
        ..Default::default()
    }
}

#[test]
fn data_splits_by_scene_and_object_and_clouds_are_in_the_wrist_frame() {
    let ds = dexfarm::dataset::Dataset::open(dataset()).expect("open");
    let cfg = tiny();
    let d = GpdData::open(dataset(), &data_cfg(), &cfg, 7).expect("open gpd data");
    assert!(
        !d.train.is_empty() && !d.val.is_empty(),
        "train {} val {}",
        d.train.len(),
        d.val.len()
    );
    // every scene grasp of the hand is in exactly one place
    let mut total = 0;
    for scene in ds.scenes() {
        total += ds
            .scene_grasps_of(&scene.expect("scene"))
            .expect("grasps")
            .iter()
            .filter(|g| g.grasp.hand == "dlr_hit2")
            .count();
    }
    assert_eq!(d.train.len() + d.val.len() + d.dropped + d.test_rows, total);
    assert!(d.test_rows > 0, "the test split leaves rows out");
    let val_scenes: std::collections::BTreeSet<u64> = d.val.iter().map(|s| s.scene_id).collect();
    let test = data_cfg().test_split;
    let category: std::collections::HashMap<String, String> = ds
        .objects()
        .expect("objects")
        .into_iter()
        .map(|o| (o.object_id, o.category))
        .collect();
    for s in d.train.iter().chain(&d.val) {
        assert!(
            !test.holds(&s.object_id, &category[&s.object_id]) && !test.holds_scene(s.scene_id),
            "a test object or scene in the data: scene {} object {}",
            s.scene_id,
            s.object_id
        );
    }
    for s in &d.train {
        assert!(
            !val_scenes.contains(&s.scene_id),
            "scene {} in both splits",
            s.scene_id
        );
        assert_eq!(
            split_of(7, &s.object_id, &category[&s.object_id], 0.3, &test),
            Split::Train,
            "held-out object {} trained on",
            s.object_id
        );
        assert_eq!(s.hand_xyz.len(), 64 * 3);
        assert_eq!(s.scene_xyz.len(), 64 * 3);
    }
    // the crop points, in the wrist frame, lie in the crop cylinder along the approach
    let hand = ds.hand("dlr_hit2").expect("hand");
    let crop = ds.manifest.settings.spec.labels.crop_for("dlr_hit2");
    let a = hand.approach_wrist;
    for s in d.train.iter().chain(&d.val).filter(|s| s.crop_points > 0) {
        for p in s.scene_xyz.chunks(3) {
            let v = dexfarm::math::V3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let axial = v.dot(&a);
            assert!(
                axial >= crop.start_m - 1e-5 && axial <= crop.start_m + crop.height_m + 1e-5,
                "axial {axial}"
            );
            assert!((v - a * axial).norm() <= crop.radius_m + 1e-5);
        }
    }
    // the hand cloud is the hand's surface at the grasp joints, wrist frame: every point is one
    // of the forward-kinematics points of its object grasp
    let grasps = ds.object_grasps().expect("grasps");
    for s in d.train.iter().take(5) {
        let g = &grasps[&s.grasp_id];
        let (fk, _) = dexfarm::scene::hand_cloud(hand, &dexfarm::math::Pose::identity(), &g.q);
        for p in s.hand_xyz.chunks(3) {
            let best = fk
                .iter()
                .map(|q| {
                    ((q.x - f64::from(p[0])).powi(2)
                        + (q.y - f64::from(p[1])).powi(2)
                        + (q.z - f64::from(p[2])).powi(2))
                    .sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(best < 1e-6, "hand point {p:?} is {best} m from the hand surface");
        }
    }
    // the same data opens identically (deterministic subsets)
    let again = GpdData::open(dataset(), &data_cfg(), &cfg, 7).expect("open");
    assert_eq!(again.train, d.train);
    // class-balanced order: every present class is drawn
    let order = d.balanced_order(7, 0, 0);
    assert_eq!(order.len(), d.train.len());
    // a fixed-length epoch: its own number of draws, the default's order its first draws
    let fixed = d.balanced_order(7, 0, 3 * d.train.len());
    assert_eq!(fixed.len(), 3 * d.train.len());
    assert_eq!(fixed[..order.len()], order[..]);
    let present: std::collections::BTreeSet<u8> = d.train.iter().map(|s| s.class).collect();
    let drawn: std::collections::BTreeSet<u8> = order.iter().map(|&i| d.train[i].class).collect();
    assert_eq!(present, drawn);
}

#[test]
fn a_tiny_evaluator_overfits_a_few_grasps() {
    let cfg = tiny();
    let d = GpdData::open(dataset(), &data_cfg(), &cfg, 7).expect("open");
    // up to 8 grasps covering every class present
    let mut pick: Vec<&GpdSample> = Vec::new();
    for c in 0..3u8 {
        pick.extend(d.train.iter().chain(&d.val).filter(|s| s.class == c).take(3));
    }
    pick.truncate(8);
    assert!(
        pick.iter()
            .map(|s| s.class)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            >= 2,
        "needs two classes"
    );
    let device = Device::flex().autodiff();
    device.seed(3);
    let mut model = Gpd::new(&cfg, &device);
    let mut optim = AdamConfig::new().init();
    let b = make_batch(&cfg, &pick, None);
    let mut first = f64::NAN;
    let mut last = f64::NAN;
    for step in 0..150 {
        let (m, v) = train_step(model, &mut optim, 3e-3, &b);
        model = m;
        if step == 0 {
            first = v;
        }
        last = v;
    }
    println!("evaluator overfit: CE {first:.4} → {last:.4}");
    assert!(last < 0.1 * first, "loss {first} → {last}");
    let probs = dexfarm_learn::train::evaluator::predict(
        &model,
        &cfg,
        &pick.iter().map(|s| (*s).clone()).collect::<Vec<_>>(),
        8,
    );
    let m = score(&pick.iter().map(|s| (*s).clone()).collect::<Vec<_>>(), &probs);
    assert_eq!(m.accuracy, 1.0, "{m:?}");
}

#[test]
fn metrics_follow_their_definitions() {
    let s = |scene: u64, instance: u16, class: u8| GpdSample {
        scene_id: scene,
        instance,
        object_id: "o".into(),
        grasp_id: 0,
        class,
        hand_xyz: vec![],
        scene_xyz: vec![],
        crop_points: 0,
    };
    let samples = vec![s(1, 1, 2), s(1, 1, 0), s(1, 2, 1), s(1, 2, 2), s(2, 1, 0)];
    // predictions: argmax 2, 0, 2, 1, 0; p(positive) ranks the first grasp of (1,1) and the
    // first grasp of (1,2) on top
    let probs = vec![
        [0.1, 0.1, 0.8],
        [0.8, 0.1, 0.1],
        [0.2, 0.2, 0.6],
        [0.1, 0.5, 0.4],
        [0.9, 0.05, 0.05],
    ];
    let m = score(&samples, &probs);
    assert_eq!(m.rows, 5);
    assert!((m.accuracy - 3.0 / 5.0).abs() < 1e-12);
    assert_eq!(m.precision[2], Some(0.5), "2 predicted positive, 1 right");
    assert_eq!(m.recall[2], Some(0.5), "2 positives, 1 found");
    assert_eq!(m.recall[0], Some(1.0));
    assert_eq!(m.precision[1], Some(0.0));
    assert_eq!(m.objects, 3);
    assert!(
        (m.top1_precision - 1.0 / 3.0).abs() < 1e-12,
        "top-1 of (1,1) positive, of (1,2) negative, of (2,1) collision"
    );
    assert!((m.top1_ceiling - 2.0 / 3.0).abs() < 1e-12);
}

#[test]
fn training_resumes_exactly() {
    let mut cfg = GpdTrainConfig::for_preset("small").expect("preset");
    cfg.model = tiny();
    cfg.data = data_cfg();
    cfg.epochs = 2;
    cfg.batch = 8;
    cfg.seed = 7;
    let d = GpdData::open(dataset(), &cfg.data, &cfg.model, cfg.seed).expect("open");
    let tmp = tempfile::tempdir().expect("tmp");
    let (h2, _) = train_gpd(&cfg, &d, &tmp.path().join("a"), false, &Quiet).expect("train");
    let mut one = cfg.clone();
    one.epochs = 1;
    train_gpd(&one, &d, &tmp.path().join("b"), false, &Quiet).expect("train 1");
    let (hb, _) = train_gpd(&cfg, &d, &tmp.path().join("b"), true, &Quiet).expect("resume");
    assert_eq!(h2.len(), 2);
    assert_eq!(hb.len(), 2);
    assert_eq!(h2[1].train_loss, hb[1].train_loss, "resumed epoch 2 matches");
    let device = Device::flex();
    let (_, ma) =
        dexfarm_learn::train::evaluator::load_gpd_run(&tmp.path().join("a"), &device).expect("load a");
    let (_, mb) =
        dexfarm_learn::train::evaluator::load_gpd_run(&tmp.path().join("b"), &device).expect("load b");
    let pa = dexfarm_learn::train::evaluator::predict(&ma, &cfg.model, &d.val, 8);
    let pb = dexfarm_learn::train::evaluator::predict(&mb, &cfg.model, &d.val, 8);
    assert_eq!(pa, pb, "identical weights give identical predictions");
    assert!(tmp.path().join("a/loss.png").exists());
    assert!(
        std::fs::read_to_string(tmp.path().join("a/index.html"))
            .expect("the run's page")
            .contains("<img src=\"accuracy.png\"")
    );
    // a run is not overwritten without --resume
    assert!(train_gpd(&cfg, &d, &tmp.path().join("a"), false, &Quiet).is_err());
}

#[test]
fn the_pipeline_runs_end_to_end_and_eval_is_deterministic() {
    use dexfarm_learn::infer::plan::{EvalConfig, evaluate, evaluate_cached, wilson};
    // untrained tiny models: the pipeline, not the models, is under test here
    let device = Device::flex();
    let mut ccfg = tiny_cvae();
    ccfg.data.val_fraction = 0.5;
    device.seed(1);
    let cvae = dexfarm_learn::model::cvae::Cvae::new(&ccfg.model, &device);
    let mut gcfg = GpdTrainConfig::for_preset("small").expect("preset");
    gcfg.model = tiny();
    gcfg.data = GpdDataConfig {
        val_fraction: 0.5,
        ..Default::default()
    };
    let gpd = Gpd::new(&gcfg.model, &device);
    let cfg = tiny_eval();
    let mut kcfg = ccfg.clone();
    kcfg.data.target = dexfarm_learn::data::MapTarget::Contact;
    let ours_and_baseline = |progress: &(dyn Fn(&str) + Sync)| {
        evaluate(
            dataset(),
            (&cvae, &ccfg),
            (&gpd, &gcfg),
            Some((&cvae, &kcfg)),
            &cfg,
            progress,
        )
    };
    let a = ours_and_baseline(&|l| println!("{l}")).expect("eval");
    let b = ours_and_baseline(&|_| {}).expect("eval again");
    assert_eq!(a, b, "eval is deterministic for a seed");
    // the targets are planned in parallel: one thread gives the same table
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool")
        .install(|| ours_and_baseline(&|_| {}))
        .expect("eval on one thread");
    assert_eq!(a, one, "eval does not depend on the thread count");
    // the eval cache (issue #45): a run kept in a folder is read back target by target, a run
    // killed midway resumes to the same table, and another model finds nothing of its own
    let cache = tempfile::tempdir().expect("tmp");
    let from_cache = std::sync::atomic::AtomicUsize::new(0);
    let counting = |l: &str| {
        if l.ends_with(": from the cache") {
            from_cache.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    };
    let cached = |cvae: &dexfarm_learn::model::cvae::Cvae| {
        from_cache.store(0, std::sync::atomic::Ordering::Relaxed);
        let t = evaluate_cached(
            dataset(),
            (cvae, &ccfg),
            (&gpd, &gcfg),
            Some((cvae, &kcfg)),
            &cfg,
            Some(cache.path()),
            &counting,
        )
        .expect("eval with a cache");
        (t, from_cache.load(std::sync::atomic::Ordering::Relaxed))
    };
    let (first, read) = cached(&cvae);
    assert_eq!((&first, read), (&a, 0), "a fresh cache plans every target");
    let dirs: Vec<_> = std::fs::read_dir(cache.path())
        .expect("cache")
        .map(|e| e.expect("entry").path())
        .collect();
    assert_eq!(dirs.len(), 1, "one key");
    let mut kept: Vec<_> = std::fs::read_dir(&dirs[0])
        .expect("key folder")
        .map(|e| e.expect("entry").path())
        .collect();
    kept.sort();
    let targets = kept.len();

    let (again, read) = cached(&cvae);
    assert_eq!((&again, read), (&a, targets), "every target read back");
    // killed midway: the first target's file never written, another's left half-written
    std::fs::remove_file(&kept[0]).expect("remove");
    std::fs::write(&kept[1], "{\"trunc").expect("truncate");
    let (resumed, read) = cached(&cvae);
    assert_eq!((&resumed, read), (&a, targets - 2), "resumed to the same table");
    device.seed(2);
    let other = dexfarm_learn::model::cvae::Cvae::new(&ccfg.model, &device);
    let (_, read) = cached(&other);
    assert_eq!(read, 0, "another CVAE's weights: nothing of its own in the cache");
    assert_eq!(std::fs::read_dir(cache.path()).expect("cache").count(), 2);
    // models trained with another test split (here: the evaluation's has none) are refused
    let other = EvalConfig {
        test_split: dexfarm_learn::data::TestSplit::none(),
        ..cfg.clone()
    };
    let e = evaluate(dataset(), (&cvae, &ccfg), (&gpd, &gcfg), None, &other, &|_| {})
        .expect_err("another test split is refused")
        .to_string();
    assert!(
        e.contains("the CVAE run was trained with test split") && e.contains("retrain"),
        "{e}"
    );
    // with starts from the known hand's training grasps: the unknown hand's cell and the
    // baseline's row (which never get a prior) are unchanged
    let with_prior = EvalConfig {
        prior_starts: 2,
        ..cfg.clone()
    };
    let c = evaluate(
        dataset(),
        (&cvae, &ccfg),
        (&gpd, &gcfg),
        Some((&cvae, &kcfg)),
        &with_prior,
        &|l| println!("{l}"),
    )
    .expect("eval with a prior");
    let of = |t: &dexfarm_learn::infer::plan::EvalTable, m: usize, cell: usize| {
        t.trials
            .iter()
            .filter(|x| x.0 == m && x.1 == cell)
            .cloned()
            .collect::<Vec<_>>()
    };
    for m in 0..2 {
        assert_eq!(of(&c, m, 1), of(&a, m, 1), "the unknown hand has no prior");
    }
    for cell in 0..3 {
        assert_eq!(of(&c, 2, cell), of(&a, 2, cell), "the baseline has no prior");
        assert_eq!(c.cells[0][cell].trials, a.cells[0][cell].trials);
    }
    // every cell that had targets counted both methods the same number of times
    for cell in 0..3 {
        assert_eq!(a.cells[0][cell].trials, a.cells[1][cell].trials);
        assert_eq!(
            a.cells[0][cell].trials, a.cells[2][cell].trials,
            "the baseline plans the same targets"
        );
        assert!(a.cells[0][cell].successes <= a.cells[0][cell].trials);
    }
    assert!(
        a.cells[0][0].trials == 1 && a.cells[0][1].trials == 1,
        "one held-out object, both hands"
    );
    assert!(a.cells[0][2].trials >= 1, "a held-out scene's instances");
    // per target: ours, the random draw, the best fit, the oracle (the same candidates) and the baseline
    assert_eq!(
        a.trials.len(),
        5 * (a.cells[0][0].trials + a.cells[0][1].trials + a.cells[0][2].trials)
    );
    use dexfarm_learn::infer::plan::Row;
    for cell in 0..3 {
        let n = a.cells[0][cell].trials;
        let oracle = a.cells[Row::Oracle as usize][cell].successes;
        for r in [Row::Ours, Row::Random, Row::BestFit] {
            assert_eq!(a.cells[r as usize][cell].trials, n);
            assert!(
                a.cells[r as usize][cell].successes <= oracle,
                "no choice among the candidates beats the oracle"
            );
        }
        let e = &a.expected_random[cell];
        assert_eq!(e.trials, n);
        assert!(
            e.sum >= 0.0 && e.sum <= oracle as f64 + 1e-12,
            "the expected random candidate is at most the oracle"
        );
        // every trial's cause is counted once
        for r in Row::SHOWN {
            let (ok, causes, none) = a.causes(r, cell);
            assert_eq!(ok, a.cells[r as usize][cell].successes);
            assert_eq!(
                ok + causes.iter().sum::<usize>() + none,
                a.cells[r as usize][cell].trials
            );
        }
    }
    // McNemar's exact test against hand-computed values: b = 0, c = 6 → 2/64; b = 1, c = 5 → 2·7/64
    assert!((dexfarm_learn::infer::plan::mcnemar(0, 6) - 2.0 / 64.0).abs() < 1e-12);
    assert!((dexfarm_learn::infer::plan::mcnemar(1, 5) - 14.0 / 64.0).abs() < 1e-12);
    assert_eq!(dexfarm_learn::infer::plan::mcnemar(3, 3), 1.0);
    assert_eq!(dexfarm_learn::infer::plan::mcnemar(0, 0), 1.0);
    let md = a.markdown(&cfg);
    assert!(
        md.contains("oracle")
            && md.contains("best map fit")
            && md.contains("expected")
            && md.contains("McNemar"),
        "{md}"
    );
    let causes = a.causes_markdown(&cfg);
    assert!(
        causes.contains("no detection") && causes.contains("slip"),
        "{causes}"
    );
    println!("{md}\n{causes}");
    // the table as a chart: its cells and methods are named, the title drawn
    let svg = a.chart(&cfg).svg((1000, 420)).expect("svg");
    for want in [
        "Simulated grasp success",
        "single object, unknown hand",
        "clutter, known hand",
        "ours without the evaluator",
    ] {
        assert!(svg.contains(want), "the success chart lacks {want:?}");
    }
    // the Wilson interval: contains the rate, and matches a known value (k = 5, n = 10)
    let (lo, hi) = wilson(5, 10);
    assert!(
        (lo - 0.2366).abs() < 1e-3 && (hi - 0.7634).abs() < 1e-3,
        "{lo} {hi}"
    );
    assert_eq!(wilson(0, 0), (0.0, 1.0));
}

#[test]
fn infer_plan_writes_its_candidates_for_a_scene_target_and_refuses_a_bad_one() {
    // untrained tiny models saved as run folders (config.json + model.safetensors)
    let tmp = tempfile::tempdir().expect("tmp");
    let device = Device::flex();
    let ccfg = tiny_cvae();
    let crun = tmp.path().join("cvae");
    std::fs::create_dir_all(&crun).expect("dir");
    std::fs::write(crun.join("config.json"), serde_json::to_vec(&ccfg).expect("json")).expect("config");
    dexfarm_learn::train::save_safetensors(
        &dexfarm_learn::model::cvae::Cvae::new(&ccfg.model, &device),
        &crun.join("model.safetensors"),
    )
    .expect("save");
    let mut gcfg = GpdTrainConfig::for_preset("small").expect("preset");
    gcfg.model = tiny();
    let grun = tmp.path().join("gpd");
    std::fs::create_dir_all(&grun).expect("dir");
    std::fs::write(grun.join("config.json"), serde_json::to_vec(&gcfg).expect("json")).expect("config");
    dexfarm_learn::train::save_safetensors(&Gpd::new(&gcfg.model, &device), &grun.join("model.safetensors"))
        .expect("save");
    let ds = dexfarm::dataset::Dataset::open(dataset()).expect("open");
    let scene = ds.scenes().next().expect("a scene").expect("scene");
    let out = tmp.path().join("plan");
    let run = |extra: &[&str]| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_infer"));
        c.args([
            "plan",
            "--cvae",
            crun.to_str().expect("utf8"),
            "--gpd",
            grun.to_str().expect("utf8"),
            "--data",
            dataset().to_str().expect("utf8"),
            "-n",
            "2",
            "--out",
            out.to_str().expect("utf8"),
        ]);
        c.args(extra);
        c.output().expect("infer runs")
    };
    let sid = scene.scene_id.to_string();
    let o = run(&["--scene", &sid, "--target", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let b = dexfarm::io::read_parquet(&tmp.path().join("plan.parquet"), None).expect("plan parquet");
    let c = dexfarm::io::Cols(&b);
    // the learning crate's own table, read by its definition
    let plan_col = |n: &str| {
        dexfarm_learn::infer::grasps_table()
            .column_name(n)
            .expect("a column of the table")
    };
    let chosen = c.bool(plan_col("chosen")).expect("col");
    assert_eq!(
        chosen.iter().filter(|x| **x).count(),
        usize::from(b.num_rows() > 0),
        "one chosen grasp when there are candidates"
    );
    let p2 = c.f64(plan_col("p_positive")).expect("col");
    assert!(p2.iter().all(|p| (0.0..=1.0).contains(p)), "{p2:?}");
    // a scene-frame wrist pose is the object-frame one moved by the instance pose
    let sw = c.fixed_f64(plan_col("scene_from_wrist")).expect("col");
    let ow = c.fixed_f64(plan_col("object_from_wrist")).expect("col");
    for r in 0..b.num_rows() {
        let a = scene.instance_scene_from_object[0] * dexfarm::math::pose_from7(&ow[r * 7..r * 7 + 7]);
        assert!(
            (a.translation.vector
                - dexfarm::math::pose_from7(&sw[r * 7..r * 7 + 7])
                    .translation
                    .vector)
                .norm()
                < 1e-9
        );
    }
    // detection from the dataset's grasps (the target object's own left out)
    let o = run(&["--scene", &sid, "--target", "1", "--prior-starts", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("wrist prior: "),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // a bad target is refused with a message naming the flag
    let bad = run(&["--scene", &sid, "--target", "99"]);
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("--target"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
}

#[test]
fn a_lone_object_is_seen_like_a_scene_object_only_from_the_cameras_side() {
    use dexfarm_learn::infer::plan::{dataset_object, lone_object_view};
    let ds = dexfarm::dataset::Dataset::open(dataset()).expect("dataset");
    let camera = ds.manifest.settings.spec.camera.clone();
    let id = ds.objects().expect("objects")[0].object_id.clone();
    let obj = dataset_object(dataset(), &id).expect("object");
    let view = lone_object_view(&obj, &camera, 3);
    assert_eq!(view, lone_object_view(&obj, &camera, 3), "deterministic");
    assert_ne!(
        view,
        lone_object_view(&obj, &camera, 4),
        "the seed draws the cameras"
    );
    assert!(!view.is_empty() && view.len() <= camera.points as usize);
    // every point lies on the object's surface (depth is exact with the CI spec's zero noise)
    let sdf = dexfarm::grasp::ObjectSdf::new(&obj);
    let worst = view
        .iter()
        .map(|p| {
            sdf.distance_and_gradient(&dexfarm::math::P3::new(p[0].into(), p[1].into(), p[2].into()))
                .0
                .abs()
        })
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-3,
        "a view point is {:.2} mm off the surface",
        worst * 1e3
    );
    // the cameras look down from 45° or more: the view covers a part of the object (not its
    // underside), unlike the whole canonical cloud the evaluator was given before
    let near = |o: &dexfarm::math::P3| {
        view.iter().any(|p| {
            (f64::from(p[0]) - o.x).powi(2)
                + (f64::from(p[1]) - o.y).powi(2)
                + (f64::from(p[2]) - o.z).powi(2)
                < 0.004f64.powi(2)
        })
    };
    let covered = obj.cloud.points.iter().filter(|o| near(o)).count() as f64 / obj.cloud.points.len() as f64;
    assert!(
        covered > 0.1 && covered < 0.85,
        "the view covers {:.0} % of the canonical cloud",
        covered * 100.0
    );
    let zmin = obj.cloud.points.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let (bottom, seen) = obj
        .cloud
        .points
        .iter()
        .zip(&obj.cloud.normals)
        .filter(|(p, n)| p.z < zmin + 1e-3 && n.z < -0.9)
        .fold((0, 0), |(b, s), (p, _)| (b + 1, s + usize::from(near(p))));
    assert!(
        bottom == 0 || seen * 5 < bottom,
        "{seen} of the {bottom} underside points are seen"
    );
    println!(
        "{id}: {} view points cover {:.0} % of the canonical cloud",
        view.len(),
        covered * 100.0
    );
}

#[test]
fn a_wrist_prior_from_a_dataset_holds_its_valid_grasps_of_kept_objects() {
    use dexfarm::detect::WristPrior;
    use dexfarm::labels::fingers_in_map;
    let ds = dexfarm::dataset::Dataset::open(dataset()).expect("open");
    let hand = &ds.manifest.settings.hands[0];
    let ids: Vec<String> = ds
        .objects()
        .expect("objects")
        .into_iter()
        .map(|o| o.object_id)
        .collect();
    let kept = |id: &str| ids.iter().position(|x| x == id).is_some_and(|i| i % 2 == 0);
    let prior = WristPrior::from_known(ds.valid_maps(hand, &kept).expect("valid maps").known_grasps());
    // what it should hold: every valid map of two fingers or more of a kept object
    let mut expect: Vec<String> = Vec::new();
    for f in ds.files("grasps") {
        for m in ds.read_contact_maps(&f).expect("maps") {
            if m.hand == *hand
                && m.valid
                && kept(&m.object_id)
                && fingers_in_map(&m.contact_semantic).len() >= 2
            {
                expect.push(m.object_id.clone());
            }
        }
    }
    let got: Vec<String> = prior
        .entries
        .iter()
        .map(|e| e.object_id.clone().expect("tagged"))
        .collect();
    assert_eq!(got, expect);
    assert!(
        !got.is_empty(),
        "the test dataset has valid grasps of two fingers"
    );
    println!("{} of the dataset's valid grasps in the prior", got.len());
    assert!(
        WristPrior::from_known(
            ds.valid_maps("no_such_hand", &kept)
                .expect("valid maps")
                .known_grasps()
        )
        .entries
        .is_empty()
    );
}

/// The farm's labelling of a configuration (wrist pose in the object frame, joints): what a
/// detection returns for it, with the dataset's synthesis settings.
fn relabel(
    ds: &dexfarm::dataset::Dataset,
    obj: &dexfarm::assets::PreparedObject,
    hand: &dexfarm::hand::HandModel,
    object_from_wrist: &dexfarm::math::Pose,
    q: &[f64],
) -> dexfarm::grasp::Grasp {
    let settings = dexfarm::grasp::SynthSettings {
        q1: None,
        ..ds.manifest.settings.synth.clone()
    };
    let sdf = dexfarm::grasp::ObjectSdf::new(obj);
    let mut energy = dexfarm::grasp::GraspEnergy::new(hand, &sdf, &obj.cloud.points, settings.weights);
    let synth = dexfarm::grasp::Synthesizer::new(obj, hand, &sdf, settings);
    synth.label_config(
        &mut energy,
        0,
        &dexfarm::grasp::x_from_pose(object_from_wrist, q),
        &[],
        0.0,
    )
}

/// A farm dataset with positives that the farm lifted in their piles (the CI spec on one object
/// of every built-in category, 8 grasps each: 4 class-2 scene grasps lifted, 3 of them held).
fn judge_dataset() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        common::farm_dataset_with(
            "judge",
            false,
            &["--per-category", "1", "--grasps-per-object", "8"],
        )
    })
}

#[test]
fn the_judge_gives_the_farms_own_labels_and_names_the_cause() {
    use dexfarm::io::{Cols, read_parquet};
    use dexfarm::math::Pose;
    use dexfarm_learn::infer::judge::{Failure, Judge, SceneJudge};
    use dexfarm_learn::infer::plan::dataset_object;
    let data = judge_dataset();
    let ds = dexfarm::dataset::Dataset::open(data).expect("dataset");
    let judge = Judge::of(&ds);
    let hand = ds.hand("dlr_hit2").expect("hand").clone();
    let object = |id: &str| dataset_object(data, id).expect("object");
    // alone: the farm's labelling of a dataset grasp's configuration, judged, is the dataset's
    // `valid`, and Q1 v2 of the same execution is the dataset's, bit for bit
    let mut grasps: Vec<_> = ds
        .object_grasps()
        .expect("grasps")
        .values()
        .filter(|g| g.hand == hand.name)
        .cloned()
        .collect();
    grasps.sort_by_key(|g| g.grasp_id);
    let (mut agree, mut valid_seen) = (0, None);
    for og in grasps.iter().take(24) {
        let obj = object(&og.object_id);
        let g = relabel(&ds, &obj, &hand, &og.object_from_wrist, &og.q);
        let o = judge.judge(&obj, &hand, &g, &g.object_from_wrist, None);
        assert_eq!(
            o.success, og.valid,
            "grasp {}: judged {o:?}, the dataset says valid = {}",
            og.grasp_id, og.valid
        );
        assert_eq!(o.success, o.failure.is_none());
        if let Some(q1) = o.q1 {
            assert_eq!(q1, og.q1, "grasp {}: Q1 v2 of the same execution", og.grasp_id);
        }
        agree += 1;
        if og.valid && valid_seen.is_none() {
            valid_seen = Some((og.clone(), obj, g));
        }
    }
    assert_eq!(agree, 24);
    let (_, obj, g) = valid_seen.expect("a valid grasp among the first 24");
    // in the pile: every class-2 grasp the farm lifted is judged as the farm's lift went, and
    // grasps the farm classed as collisions fail as such before any simulation
    let scenes: Vec<_> = ds.scenes().collect::<Result<_, _>>().expect("scenes");
    let (mut lifted, mut collided) = (0, 0);
    for (shard, f) in ds.files("scene_grasps").iter().enumerate() {
        let rows = ds.read_scene_grasps(f).expect("scene grasps");
        let b = read_parquet(
            f,
            Some(&[
                dexfarm::io::col::scene_grasps::LIFT_CHECKED,
                dexfarm::io::col::scene_grasps::LIFT_SUCCESS,
            ]),
        )
        .expect("lift columns");
        let c = Cols(&b);
        let (checked, held) = (
            c.bool(dexfarm::io::col::scene_grasps::LIFT_CHECKED).expect("col"),
            c.bool(dexfarm::io::col::scene_grasps::LIFT_SUCCESS).expect("col"),
        );
        for (r, row) in rows.iter().enumerate() {
            let want_lift = row.class == 2 && checked[r];
            if row.grasp.hand != hand.name || !(want_lift || (row.class == 0 && collided < 3)) {
                continue;
            }
            let scene = scenes
                .iter()
                .find(|s| s.shard == shard && s.scene_id == row.scene_id)
                .expect("the grasp's scene");
            let prepared: Vec<_> = scene.instance_object_id.iter().map(|id| object(id)).collect();
            let drops: Vec<_> = prepared.iter().map(dexfarm::scene::DropObject::new).collect();
            let geo_in: Vec<_> = prepared
                .iter()
                .zip(&drops)
                .zip(&scene.instance_scene_from_object)
                .map(|((o, d), p)| (o, d, *p))
                .collect();
            let geometry = dexfarm::scene::SceneGeometry::new(&geo_in);
            let piles: Vec<(&dexfarm::scene::DropObject, Pose)> = drops
                .iter()
                .zip(&scene.instance_scene_from_object)
                .map(|(d, p)| (d, *p))
                .collect();
            let k = row.instance as usize - 1;
            let sj = SceneJudge {
                geometry: &geometry,
                piles: &piles,
                instance: k,
            };
            let gk = relabel(
                &ds,
                &prepared[k],
                &hand,
                &row.grasp.object_from_wrist,
                &row.grasp.q,
            );
            let o = judge.judge(&prepared[k], &hand, &gk, &row.scene_from_wrist, Some(&sj));
            if want_lift {
                assert_eq!(
                    o.success, held[r],
                    "scene {} grasp {}: judged {o:?}, the farm's lift held = {}",
                    row.scene_id, row.grasp.grasp_id, held[r]
                );
                assert!(o.lift.is_some(), "a class-2 grasp is lifted");
                lifted += 1;
            } else {
                assert!(
                    !o.success && o.collides && o.failure == Some(Failure::Collision) && o.q1.is_none(),
                    "a collision grasp: {o:?}"
                );
                collided += 1;
            }
        }
    }
    assert!(
        lifted >= 2 && collided == 3,
        "lifted {lifted}, collided {collided}"
    );
    // the valid grasp's wrist 30 cm further from the object: nothing touches
    let t = g.object_from_wrist.translation.vector;
    let far = Pose::from_parts((t + t.normalize() * 0.3).into(), g.object_from_wrist.rotation);
    let gf = relabel(&ds, &obj, &hand, &far, &g.q);
    let o = judge.judge(&obj, &hand, &gf, &gf.object_from_wrist, None);
    assert!(
        gf.contact_fingers == 0 && !gf.palm_contact,
        "a hand 30 cm away touches nothing"
    );
    assert_eq!(
        (o.success, o.failure, o.q1),
        (false, Some(Failure::NoContact), None),
        "{o:?}"
    );
    // and 3 cm closer: it sinks into the object
    let near = Pose::from_parts((t - t.normalize() * 0.03).into(), g.object_from_wrist.rotation);
    let gn = relabel(&ds, &obj, &hand, &near, &g.q);
    let o = judge.judge(&obj, &hand, &gn, &gn.object_from_wrist, None);
    assert!(
        gn.max_penetration_m > 0.001,
        "3 cm closer, the hand is inside the object"
    );
    assert_eq!(
        (o.success, o.failure),
        (false, Some(Failure::Penetration)),
        "{o:?}"
    );
}

/// In a pile the plan sees only the scene cloud: a grasp whose execution hits what the cameras
/// saw of another instance truly collides (checked against the farm's own Q2 labels, made with
/// the instances' whole clouds and convex parts), and the choice passes such grasps over before
/// the evaluator's ranking.
#[test]
fn the_pile_as_seen_passes_over_grasps_that_hit_what_the_cameras_saw() {
    use dexfarm_learn::infer::plan::{Candidate, Observed, Select, choose, dataset_object, seen_pile};
    let data = judge_dataset();
    let ds = dexfarm::dataset::Dataset::open(data).expect("dataset");
    let hand = ds.hand("dlr_hit2").expect("hand").clone();
    let labels = ds.manifest.settings.spec.labels.clone();
    let scenes: Vec<_> = ds.scenes().collect::<Result<_, _>>().expect("scenes");
    // per truth (collides or not), up to 30 grasps: how often the seen points agree
    let (mut seen_hit, mut seen_clear) = ([0usize; 2], [0usize; 2]);
    let mut example = None;
    for (shard, f) in ds.files("scene_grasps").iter().enumerate() {
        for row in ds.read_scene_grasps(f).expect("scene grasps") {
            let truth = row.class == 0;
            if row.grasp.hand != hand.name || seen_hit[truth as usize] + seen_clear[truth as usize] >= 30 {
                continue;
            }
            let scene = scenes
                .iter()
                .find(|s| s.shard == shard && s.scene_id == row.scene_id)
                .expect("the grasp's scene");
            let k = row.instance as usize - 1;
            let obj = dataset_object(data, &scene.instance_object_id[k]).expect("object");
            let g = relabel(&ds, &obj, &hand, &row.grasp.object_from_wrist, &row.grasp.q);
            let seen = seen_pile(
                &scene.cloud_points,
                &scene.cloud_instance,
                scene.instance_object_id.len(),
            );
            let observed = Observed {
                geometry: &seen,
                instance: k,
                labels: &labels,
            };
            if observed.collides(&hand, &g, &scene.instance_scene_from_object[k]) {
                seen_hit[truth as usize] += 1;
            } else {
                seen_clear[truth as usize] += 1;
            }
            example.get_or_insert(g);
        }
    }
    eprintln!(
        "seen points call a collision: {} of {} colliding grasps, {} of {} clear ones",
        seen_hit[1],
        seen_hit[1] + seen_clear[1],
        seen_hit[0],
        seen_hit[0] + seen_clear[0]
    );
    assert!(
        seen_hit[1] + seen_clear[1] >= 10 && seen_hit[0] + seen_clear[0] >= 10,
        "both kinds of grasps are in the dataset"
    );
    assert!(
        seen_hit[1] * 10 >= 8 * (seen_hit[1] + seen_clear[1]),
        "the seen points find at least 80 % of the collisions"
    );
    assert!(
        seen_hit[0] * 10 <= seen_hit[0] + seen_clear[0],
        "at most one clear grasp in ten is called a collision"
    );
    // the choice: clear of what is seen first, then the evaluator's best class, then p(positive)
    let g = example.expect("a grasp");
    let det = dexfarm::detect::Detection {
        grasp: g,
        map_fingers: dexfarm::labels::FingerSet::EMPTY,
        ignored_fingers: dexfarm::labels::FingerSet::EMPTY,
        coverage_rms_m: 0.0,
        map_iou: 0.0,
        cost: 0.0,
        start: 0,
    };
    let cand = |probs: [f32; 3], hit: Option<bool>| Candidate {
        sample: 0,
        detection: det.clone(),
        scene_from_wrist: dexfarm::math::Pose::identity(),
        probs: Some(probs),
        observed_collides: hit,
    };
    let pick = |c: &[Candidate]| choose(c, Select::Evaluator, 0).expect("chooses");
    let three = |a, b, c| {
        vec![
            cand([0.1, 0.1, 0.8], a),
            cand([0.2, 0.5, 0.3], b),
            cand([0.6, 0.1, 0.3], c),
        ]
    };
    assert_eq!(
        pick(&three(Some(true), Some(false), Some(false))),
        Some(1),
        "the evaluator's positive hits what is seen: its best non-collision among the clear ones"
    );
    assert_eq!(
        pick(&three(None, None, None)),
        Some(0),
        "alone: the evaluator's positive"
    );
    assert_eq!(
        pick(&three(Some(true), Some(true), Some(true))),
        Some(0),
        "every one hits: the evaluator decides among all"
    );
    assert_eq!(
        pick(&three(Some(true), Some(true), Some(false))),
        Some(2),
        "only one is clear"
    );
}

/// Issue #48: the dataset's `split` columns (objects and scenes) are exactly the split the
/// learning crate trains and evaluates with at its defaults, so a trainer reading the columns
/// (pyarrow, Hugging Face) and `infer eval` leave out the same objects and scenes.
#[test]
fn the_datasets_split_columns_are_the_learning_crates_default_split() {
    use dexfarm_learn::data::DataConfig;
    use dexfarm_learn::data::evaluator::{GpdDataConfig, scene_split};
    use dexfarm_learn::train::cvae::TrainConfig;
    use dexfarm_learn::train::evaluator::GpdTrainConfig;
    let ds = dexfarm::dataset::Dataset::open(dataset()).expect("open");
    let (tc, dc) = (
        TrainConfig::for_preset("small").expect("preset"),
        DataConfig::default(),
    );
    let objects = ds.objects().expect("objects");
    assert!(objects.len() >= 10);
    let mut seen = std::collections::BTreeSet::new();
    for o in &objects {
        let want = split_of(
            tc.seed,
            &o.object_id,
            &o.category,
            dc.val_fraction,
            &dc.test_split,
        );
        assert_eq!(o.split, want, "object {}", o.object_id);
        seen.insert(o.split.name());
        // the category split's column: this crate's split under `--test-fraction 0
        // --test-categories cup,spray_bottle,screwdriver`
        let by_category = dexfarm_learn::data::TestSplitArgs {
            test_fraction: Some(0.0),
            test_categories: Some(dexfarm::io::split::CATEGORY_TEST.join(",")),
            ..Default::default()
        }
        .split()
        .expect("split");
        let want = split_of(tc.seed, &o.object_id, &o.category, dc.val_fraction, &by_category);
        assert_eq!(o.category_split, want, "object {} (category split)", o.object_id);
    }
    let gt = GpdTrainConfig::for_preset("small").expect("preset");
    let gd = GpdDataConfig::default();
    let mut scenes = 0;
    for f in ds.files("scenes") {
        let b = dexfarm::io::read_parquet(
            &f,
            Some(&[
                dexfarm::io::col::scenes::SCENE_ID,
                dexfarm::io::col::scenes::SPLIT,
            ]),
        )
        .expect("scenes");
        let c = dexfarm::io::Cols(&b);
        for (id, s) in c
            .u64(dexfarm::io::col::scenes::SCENE_ID)
            .expect("scene_id")
            .iter()
            .zip(c.str(dexfarm::io::col::scenes::SPLIT).expect("split"))
        {
            let want = scene_split(gt.seed, *id, gd.val_fraction, &gd.test_split);
            assert_eq!(s, want.name(), "scene {id}");
            scenes += 1;
        }
    }
    assert!(scenes > 0);
    // the default split of the CI dataset's 12 objects has a training and a test side at least
    assert!(seen.contains("train") && seen.contains("test"), "{seen:?}");
    // a Python reader sees the same column
    let Ok(py) = std::env::var("DEXFARM_PYTHON") else {
        println!("SKIP: the pyarrow read (DEXFARM_PYTHON unset)");
        return;
    };
    let script = "import sys, glob, pyarrow.parquet as pq\nfor f in sorted(glob.glob(sys.argv[1] + '/objects/*.parquet')):\n    t = pq.read_table(f, columns=['object_id', 'split'])\n    for i, s in zip(t['object_id'].to_pylist(), t['split'].to_pylist()):\n        print(i, s)\n";
    let out = std::process::Command::new(&py)
        .args(["-c", script, dataset().to_str().expect("utf8")])
        .output()
        .expect("python runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut py_rows: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(String::from)
        .collect();
    let mut rust_rows: Vec<String> = objects
        .iter()
        .map(|o| format!("{} {}", o.object_id, o.split.name()))
        .collect();
    py_rows.sort();
    rust_rows.sort();
    assert_eq!(py_rows, rust_rows);
    // Hugging Face's loader, from the dataset card, gives the grasps of the learning crate's
    // test objects, split by split
    let probe = std::process::Command::new(&py)
        .args(["-c", "import datasets"])
        .output()
        .expect("python runs");
    if !probe.status.success() {
        println!("SKIP: Hugging Face datasets is not installed in DEXFARM_PYTHON; the card was not loaded");
        return;
    }
    let grasps: Vec<&dexfarm::dataset::ObjectGrasp> = ds.object_grasps().expect("grasps").values().collect();
    let side: std::collections::HashMap<&str, Split> =
        objects.iter().map(|o| (o.object_id.as_str(), o.split)).collect();
    let tmp = tempfile::tempdir().expect("tmp");
    for split in [Split::Train, Split::Val, Split::Test] {
        let mut want: Vec<u64> = grasps
            .iter()
            .filter(|g| {
                let o = objects
                    .iter()
                    .find(|o| o.object_id == g.object_id)
                    .expect("object");
                split_of(
                    tc.seed,
                    &o.object_id,
                    &o.category,
                    dc.val_fraction,
                    &dc.test_split,
                ) == split
                    && side[g.object_id.as_str()] == split
            })
            .map(|g| g.grasp_id)
            .collect();
        want.sort_unstable();
        let script = "import sys, datasets\ndatasets.disable_progress_bars()\ntry:\n    d = datasets.load_dataset(sys.argv[1], 'grasps', split=sys.argv[2])\n    print(' '.join(str(i) for i in sorted(d['grasp_id'])))\nexcept ValueError as e:\n    print('NOSPLIT', e)\n";
        let out = std::process::Command::new(&py)
            .args(["-c", script, dataset().to_str().expect("utf8"), split.name()])
            .env("HF_HOME", tmp.path())
            .env("HF_DATASETS_OFFLINE", "1")
            .env("HF_HUB_OFFLINE", "1")
            .output()
            .expect("python runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        let got: Vec<u64> = if text.starts_with("NOSPLIT") {
            Vec::new()
        } else {
            text.split_whitespace()
                .map(|x| x.parse().expect("an id"))
                .collect()
        };
        assert_eq!(got, want, "load_dataset(DIR, 'grasps', split={:?})", split.name());
        if split == Split::Test {
            assert!(!got.is_empty(), "the CI dataset has test grasps");
        }
        println!(
            "hugging face: split {}: {} grasps, the learning crate's",
            split.name(),
            got.len()
        );
    }
}

/// Issue 45: `infer table` on a tiny spec (two seeds, one epoch, untrained-size models): the
/// table of a run killed midway and started again is byte for byte that of a run never killed,
/// and a finished run started again redoes nothing.
#[test]
fn the_table_command_resumes_a_killed_run_to_the_same_bytes() {
    use dexfarm_learn::infer::suite::TableSpec;
    let spec = TableSpec {
        seeds: vec![0, 1],
        cvae_epochs: 1,
        gpd_epochs: 1,
        cvae_model: Some(tiny_cvae().model),
        gpd_model: Some(tiny()),
        eval: tiny_eval(),
        ..Default::default()
    };
    let tmp = tempfile::tempdir().expect("tmp");
    let spec_path = tmp.path().join("table.toml");
    std::fs::write(&spec_path, toml::to_string(&spec).expect("toml")).expect("spec");
    assert_eq!(TableSpec::read(&spec_path).expect("read back"), spec);
    let table = |out: &Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_infer"))
            .args(["table", "--spec"])
            .arg(&spec_path)
            .arg("--data")
            .arg(dataset())
            .arg("--out")
            .arg(out)
            .output()
            .expect("infer table runs")
    };
    let whole = tmp.path().join("whole");
    let r = table(&whole);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let bytes = |out: &Path| {
        ["table.md", "table.json", "table.png"]
            .map(|f| std::fs::read(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
    };
    // killed once the first seed's evaluator has a checkpoint (its evaluation not yet done)
    let killed = tmp.path().join("killed");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_infer"))
        .args(["table", "--spec"])
        .arg(&spec_path)
        .arg("--data")
        .arg(dataset())
        .arg("--out")
        .arg(&killed)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("infer table starts");
    let t0 = std::time::Instant::now();
    while !killed.join("seed-0/gpd/state.json").exists() && t0.elapsed().as_secs() < 300 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.kill().expect("kill");
    let _ = child.wait();
    assert!(
        !killed.join("table.md").exists(),
        "killed before the table was written"
    );
    let r = table(&killed);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(
        bytes(&killed) == bytes(&whole),
        "the resumed table is the whole run's"
    );
    // started again when finished: every target read back, no epoch trained again
    let r = table(&whole);
    let log = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success() && !log.contains("planned and judged"), "{log}");
    assert!(bytes(&whole) == bytes(&killed));
    // a spec with a typo names the key and the file
    std::fs::write(&spec_path, "seeds = [0]\ncvae_epoch = 1\n").expect("spec");
    let e = TableSpec::read(&spec_path).expect_err("a typo").to_string();
    assert!(e.contains("cvae_epoch") && e.contains("table.toml"), "{e}");
}
