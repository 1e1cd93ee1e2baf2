//! `infer table --spec FILE --data DIR --out DIR`: the whole success table (issue #45) by one
//! resumable command — every model of the table trained for each seed, every cell evaluated,
//! and the table written with its spread over the seeds.
//!
//! The work is cut into units, each kept in `OUT` as it finishes:
//! - per seed `S`, the run folders `OUT/seed-S/cvae` (CoSe-CVAE), `OUT/seed-S/cvae_contact`
//!   (the contact-map baseline, when `baseline`) and `OUT/seed-S/gpd` (the evaluator), each
//!   checkpointed every epoch by [`crate::train`] and resumed from its last checkpoint;
//! - every target of every seed's evaluation in `OUT/cache` ([`crate::infer::cache`]), under the
//!   key of the models that planned it;
//! - per seed `OUT/seed-S/eval.{md,json}`, and the table `OUT/table.{md,json,png}`, written
//!   atomically from the units.
//!
//! A killed run started again with the same spec resumes where it stopped: a finished epoch or
//! target is never redone, and the table's bytes are those of a run that was never killed
//! (training resumes exactly, targets are read back). The same spec and dataset give the same
//! bytes whatever the thread count.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::data::MapTarget;
use crate::data::evaluator::GpdData;
use crate::infer::plan::{EvalConfig, EvalTable, Row, evaluate_cached};
use crate::model::cvae::CvaeConfig;
use crate::model::evaluator::GpdConfig;
use crate::train::Quiet;
use crate::train::cvae::{TrainConfig, load_run, train_on};
use crate::train::evaluator::{GpdTrainConfig, load_gpd_run, train_gpd};

/// What `infer table` runs (`learn/table.toml`; every key optional).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableSpec {
    /// Master seeds: every model is trained and every cell evaluated once per seed (default
    /// `[0, 1, 2]`).
    pub seeds: Vec<u64>,
    /// Model sizes (`small`, `paper`; default `small`).
    pub preset: String,
    /// CVAE epochs (default 30, `train cvae`'s).
    pub cvae_epochs: u64,
    /// Evaluator epochs (default 20, `train gpd`'s).
    pub gpd_epochs: u64,
    /// Class-balanced draws per evaluator epoch (default 0: as many as training rows).
    pub gpd_epoch_samples: usize,
    /// Train the contact-map CVAE and run the baseline row (default true).
    pub baseline: bool,
    /// The CVAE's sizes instead of the preset's.
    pub cvae_model: Option<CvaeConfig>,
    /// The evaluator's sizes instead of the preset's.
    pub gpd_model: Option<GpdConfig>,
    /// The evaluation (targets, maps, detection, test split); its seed is each run's.
    pub eval: EvalConfig,
}

impl Default for TableSpec {
    fn default() -> Self {
        Self {
            seeds: vec![0, 1, 2],
            preset: "small".into(),
            cvae_epochs: 30,
            gpd_epochs: 20,
            gpd_epoch_samples: 0,
            baseline: true,
            cvae_model: None,
            gpd_model: None,
            eval: EvalConfig::default(),
        }
    }
}

impl TableSpec {
    /// Read a spec file (TOML); an unknown key is an error naming it and the file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read the table spec", path.display()))?;
        let spec: Self = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        anyhow::ensure!(
            !spec.seeds.is_empty(),
            "{}: seeds: give at least one seed",
            path.display()
        );
        Ok(spec)
    }

    /// The CVAE's run config for `seed` (`target`: Ω or the contact map).
    fn cvae(&self, seed: u64, target: MapTarget) -> Result<TrainConfig> {
        let mut c = TrainConfig::for_preset(&self.preset)?;
        if let Some(m) = &self.cvae_model {
            c.model = m.clone();
        }
        c.seed = seed;
        c.epochs = self.cvae_epochs;
        c.data.hand = self.eval.known_hand.clone();
        c.data.test_split = self.eval.test_split.clone();
        c.data.target = target;
        Ok(c)
    }

    /// The evaluator's run config for `seed`.
    fn gpd(&self, seed: u64) -> Result<GpdTrainConfig> {
        let mut c = GpdTrainConfig::for_preset(&self.preset)?;
        if let Some(m) = &self.gpd_model {
            c.model = m.clone();
        }
        c.seed = seed;
        c.epochs = self.gpd_epochs;
        c.epoch_samples = self.gpd_epoch_samples;
        c.data.hand = self.eval.known_hand.clone();
        c.data.test_split = self.eval.test_split.clone();
        Ok(c)
    }
}

/// Write `bytes` to `path` through a scratch file renamed into place.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot rename into place", tmp.display()))
}

/// Whether `run` has a checkpoint to resume from (a run folder without one starts afresh).
fn resume_of(run: &Path) -> bool {
    run.join("state.json").exists()
}

/// Train (or resume) the CVAE run `run` with `cfg` and load it for inference.
fn cvae_run(
    cfg: &TrainConfig,
    data: &Path,
    run: &Path,
    device: &burn::prelude::Device,
) -> Result<(TrainConfig, crate::model::cvae::Cvae)> {
    let d = crate::data::MapData::open(data, &cfg.data, cfg.seed)?;
    train_on(cfg, &d, run, resume_of(run), &Quiet).with_context(|| format!("{}: training", run.display()))?;
    load_run(run, device)
}

/// Run the whole table of `spec` on `data` into `out` (see the module doc); `progress` gets a
/// line per unit. Returns the pooled table.
pub fn run_table(
    spec: &TableSpec,
    data: &Path,
    out: &Path,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<EvalTable> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    write_atomic(&out.join("spec.toml"), toml::to_string(spec)?.as_bytes())?;
    let device = crate::train::compute_device();
    let mut per_seed: Vec<(u64, EvalTable)> = Vec::new();
    for &seed in &spec.seeds {
        let dir = out.join(format!("seed-{seed}"));
        let t0 = std::time::Instant::now();
        let cvae_cfg = spec.cvae(seed, MapTarget::Semantic)?;
        let (ccfg, cvae) = cvae_run(&cvae_cfg, data, &dir.join("cvae"), &device)?;
        progress(&format!(
            "seed {seed}: CoSe-CVAE trained ({:.0} s)",
            t0.elapsed().as_secs_f64()
        ));
        let contact = if spec.baseline {
            let t = std::time::Instant::now();
            let c = cvae_run(
                &spec.cvae(seed, MapTarget::Contact)?,
                data,
                &dir.join("cvae_contact"),
                &device,
            )?;
            progress(&format!(
                "seed {seed}: contact-map CVAE trained ({:.0} s)",
                t.elapsed().as_secs_f64()
            ));
            Some(c)
        } else {
            None
        };
        let t = std::time::Instant::now();
        let gcfg = spec.gpd(seed)?;
        let gd = GpdData::open(data, &gcfg.data, &gcfg.model, gcfg.seed)?;
        let grun = dir.join("gpd");
        train_gpd(&gcfg, &gd, &grun, resume_of(&grun), &Quiet)
            .with_context(|| format!("{}: training", grun.display()))?;
        let (gcfg, gpd) = load_gpd_run(&grun, &device)?;
        progress(&format!(
            "seed {seed}: evaluator trained ({:.0} s)",
            t.elapsed().as_secs_f64()
        ));
        let t = std::time::Instant::now();
        let cfg = EvalConfig {
            seed,
            ..spec.eval.clone()
        };
        let table = evaluate_cached(
            data,
            (&cvae, &ccfg),
            (&gpd, &gcfg),
            contact.as_ref().map(|(c, m)| (m, c)),
            &cfg,
            Some(&out.join("cache")),
            &|l| {
                if l.ends_with("planned and judged") || l.starts_with("eval cache") {
                    progress(&format!("seed {seed}: {l}"));
                }
            },
        )?;
        progress(&format!(
            "seed {seed}: evaluated ({:.0} s)",
            t.elapsed().as_secs_f64()
        ));
        write_atomic(&dir.join("eval.md"), table.markdown(&cfg).as_bytes())?;
        write_atomic(&dir.join("eval.json"), &serde_json::to_vec_pretty(&table)?)?;
        per_seed.push((seed, table));
    }
    let pooled = pool(&per_seed);
    let md = format!(
        "{}\n{}\nHow the trials ended, every seed (the judge's failure causes):\n\n{}",
        pooled.markdown(&spec.eval),
        spread_markdown(&per_seed, &spec.eval),
        pooled.causes_markdown(&spec.eval)
    );
    write_atomic(&out.join("table.md"), md.as_bytes())?;
    write_atomic(
        &out.join("table.json"),
        &serde_json::to_vec_pretty(&(&per_seed, &pooled))?,
    )?;
    write_atomic(
        &out.join("table.png"),
        &pooled.chart(&spec.eval).png((1000, 420))?,
    )?;
    Ok(pooled)
}

/// Every seed's trials in one table: a target of seed `S` is named `seed S: TARGET`, so that
/// McNemar's pairs stay within a seed.
fn pool(per_seed: &[(u64, EvalTable)]) -> EvalTable {
    let mut all = EvalTable::default();
    for (seed, t) in per_seed {
        for (row, cell, name, o) in &t.trials {
            let row = Row::SHOWN
                .iter()
                .copied()
                .find(|r| *r as usize == *row)
                .expect("a row of the table");
            all.record(row, *cell, format!("seed {seed}: {name}"), *o);
        }
        for c in 0..3 {
            all.all_collide[c] += t.all_collide[c];
            all.expected_random[c].sum += t.expected_random[c].sum;
            all.expected_random[c].trials += t.expected_random[c].trials;
        }
    }
    all
}

/// Each seed's rate per row and cell, and their spread (largest − smallest, percentage points).
fn spread_markdown(per_seed: &[(u64, EvalTable)], cfg: &EvalConfig) -> String {
    let names = [
        format!("single object, known hand ({})", cfg.known_hand),
        format!("single object, unknown hand ({})", cfg.unknown_hand),
        format!("clutter, known hand ({})", cfg.known_hand),
    ];
    let mut s = format!(
        "Per seed ({}), rate in % and the spread (largest − smallest, points):\n\n| method | {} |\n|---|---|---|---|\n",
        per_seed
            .iter()
            .map(|(s, _)| s.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        names.join(" | ")
    );
    for row in Row::SHOWN {
        let cells: Vec<String> = (0..3)
            .map(|c| {
                let rates: Vec<f64> = per_seed
                    .iter()
                    .filter(|(_, t)| t.cells[row as usize][c].trials > 0)
                    .map(|(_, t)| {
                        let x = &t.cells[row as usize][c];
                        100.0 * x.successes as f64 / x.trials as f64
                    })
                    .collect();
                if rates.is_empty() {
                    return "–".into();
                }
                let (lo, hi) = rates
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &r| {
                        (a.min(r), b.max(r))
                    });
                format!(
                    "{} (spread {:.0})",
                    rates
                        .iter()
                        .map(|r| format!("{r:.0}"))
                        .collect::<Vec<_>>()
                        .join(" / "),
                    hi - lo
                )
            })
            .collect();
        s.push_str(&format!("| {} | {} |\n", row.name(), cells.join(" | ")));
    }
    s
}

/// The output folder's files a finished run leaves (for the command's last line).
pub fn outputs(out: &Path) -> Vec<PathBuf> {
    ["table.md", "table.json", "table.png"]
        .iter()
        .map(|f| out.join(f))
        .collect()
}
