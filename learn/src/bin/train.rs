//! `train cvae --data DIR --out RUN`: train the CoSe-CVAE on a dexfarm dataset (CPU, burn flex).
//! `train gpd --data DIR --out RUN`: train the PointNetGPD++ evaluator on its scene grasps.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use dexfarm::farm::{install_threads, set_if};
use dexfarm_learn::infer::metrics::{evaluate, table};
use dexfarm_learn::train::cvae::{TrainConfig, train_on};
use dexfarm_learn::train::{Progress, Quiet};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Parser)]
#[command(
    name = "train",
    about = "Train the learning models on a dexfarm dataset (CPU)."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// The contact semantic CVAE (contact maps Ω from object clouds).
    Cvae(CvaeArgs),
    /// The PointNetGPD++ grasp evaluator (hand cloud + scene crop → collision/negative/positive).
    Gpd(GpdArgs),
}

/// Flags every model's training takes.
#[derive(clap::Args)]
struct RunArgs {
    /// Dataset folder written by `synth` (the evaluator needs its scene stage).
    #[arg(long)]
    data: PathBuf,
    /// Run folder (config, checkpoints, history, index.html with its curves, metrics).
    #[arg(long)]
    out: PathBuf,
    /// Model sizes: `small` (trains on 2 CPU cores: 512 points for the CVAE, 256 per cloud for
    /// the evaluator) or `paper` (2048 / 1024 points).
    #[arg(long, default_value = "small")]
    preset: String,
    /// Epochs (default: 30 for the CVAE, 20 for the evaluator).
    #[arg(long)]
    epochs: Option<u64>,
    /// Batch size (default: 8 maps for the CVAE, 16 grasps for the evaluator).
    #[arg(long)]
    batch: Option<usize>,
    /// Adam learning rate (default: CVAE 1e-3 for small, 1e-4 for paper; evaluator 1e-3, as the paper).
    #[arg(long)]
    lr: Option<f64>,
    /// Hand whose maps (or scene grasps) are learnt.
    #[arg(long)]
    hand: Option<String>,
    /// Fraction held out: of the objects (CVAE), of the scenes and the objects (evaluator).
    #[arg(long)]
    val_fraction: Option<f64>,
    /// The test split (`infer eval` must be given the same).
    #[command(flatten)]
    test: dexfarm_learn::data::TestSplitArgs,
    /// Master seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    resume: bool,
    /// Worker threads (default: all cores, or SLURM_CPUS_PER_TASK).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args)]
struct GpdArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Class-balanced draws per epoch (default: as many as training rows).
    #[arg(long)]
    epoch_samples: Option<usize>,
}

#[derive(clap::Args)]
struct CvaeArgs {
    #[command(flatten)]
    run: RunArgs,
    /// KL weight after annealing.
    #[arg(long)]
    beta: Option<f32>,
    /// Epochs of linear KL annealing.
    #[arg(long)]
    kl_warmup: Option<u64>,
    /// Class weights ω_c ∝ f_c^(−p).
    #[arg(long)]
    class_weight_power: Option<f64>,
    /// Use every grasp, not only the valid ones.
    #[arg(long)]
    all_grasps: bool,
    /// No random rotation about the vertical axis in training.
    #[arg(long)]
    no_rotate: bool,
    /// The map to learn: `semantic` (Ω, default) or `contact` (finger-agnostic contact from
    /// Ω_d > 0.5, the GenDexGrasp-style baseline of `infer eval`).
    #[arg(long, default_value = "semantic")]
    target: String,
    /// Training point jitter σ, m (default 0.001).
    #[arg(long)]
    jitter_m: Option<f32>,
    /// Samples per validation object for the metrics.
    #[arg(long)]
    eval_samples: Option<usize>,
    /// Fourier octaves of the point coordinates (model input; default from the preset).
    #[arg(long)]
    fourier_octaves: Option<usize>,
    /// Latent anchors of the decoder (default from the preset).
    #[arg(long)]
    anchors: Option<usize>,
    /// Class-wise moment pooling in the encoder (see `CvaeConfig::class_pooling`).
    #[arg(long)]
    class_pooling: Option<bool>,
    /// Anchors are the first latent dimensions (see `CvaeConfig::direct_anchors`).
    #[arg(long)]
    direct_anchors: Option<bool>,
}

struct Bar(ProgressBar);
impl Progress for Bar {
    fn step(&self, epoch: u64, k: u64, n: u64, loss: f64, rate: f64) {
        self.0.set_length(n);
        self.0.set_position(k);
        self.0
            .set_message(format!("epoch {} loss {loss:.4} {rate:.1} samples/s", epoch + 1));
    }
    fn line(&self, text: &str) {
        self.0.println(text);
    }
}

fn bar() -> anyhow::Result<Bar> {
    let bar = Bar(ProgressBar::new(1));
    bar.0.set_style(ProgressStyle::with_template(
        "{bar:30} {pos}/{len} steps {msg} [{elapsed}]",
    )?);
    Ok(bar)
}

fn run_gpd(g: GpdArgs) -> anyhow::Result<()> {
    let a = g.run;
    let epoch_samples = g.epoch_samples;
    use dexfarm_learn::data::evaluator::GpdData;
    use dexfarm_learn::train::evaluator::{GpdTrainConfig, metrics_table, predict, score, train_gpd};
    install_threads(a.threads);
    let mut cfg = GpdTrainConfig::for_preset(&a.preset)?;
    cfg.seed = a.seed;
    set_if(&mut cfg.epochs, a.epochs);
    set_if(&mut cfg.batch, a.batch);
    set_if(&mut cfg.lr, a.lr);
    set_if(&mut cfg.epoch_samples, epoch_samples);
    set_if(&mut cfg.data.hand, a.hand);
    set_if(&mut cfg.data.val_fraction, a.val_fraction);
    cfg.data.test_split = a.test.split()?;
    let data = GpdData::open(&a.data, &cfg.data, &cfg.model, cfg.seed)?;
    println!(
        "scene grasps: train {:?} (per class 0/1/2), validation {:?}, dropped (held-out objects in training scenes) {}, left out for the test split {}",
        data.counts(dexfarm_learn::data::Split::Train),
        data.counts(dexfarm_learn::data::Split::Val),
        data.dropped,
        data.test_rows
    );
    let bar = bar()?;
    let progress: &dyn Progress = if a.quiet { &Quiet } else { &bar };
    let (history, model) = train_gpd(&cfg, &data, &a.out, a.resume, progress)?;
    bar.0.finish_and_clear();
    let m = score(&data.val, &predict(&model, &cfg.model, &data.val, cfg.batch));
    std::fs::write(a.out.join("metrics.json"), serde_json::to_vec_pretty(&m)?)?;
    let t = metrics_table(&m);
    std::fs::write(a.out.join("metrics.md"), &t)?;
    dexfarm_learn::train::evaluator::write_page(&a.out, &cfg, &history)?;
    println!("{} epochs", history.len());
    println!("{t}");
    println!(
        "run: {} (index.html, model.safetensors, loss.png, metrics.json)",
        a.out.display()
    );
    Ok(())
}

fn run(a: CvaeArgs) -> anyhow::Result<()> {
    install_threads(a.run.threads);
    let mut cfg = TrainConfig::for_preset(&a.run.preset)?;
    cfg.seed = a.run.seed;
    set_if(&mut cfg.epochs, a.run.epochs);
    set_if(&mut cfg.batch, a.run.batch);
    set_if(&mut cfg.lr, a.run.lr);
    set_if(&mut cfg.beta, a.beta);
    set_if(&mut cfg.kl_warmup_epochs, a.kl_warmup);
    set_if(&mut cfg.class_weight_power, a.class_weight_power);
    set_if(&mut cfg.eval_samples, a.eval_samples);
    set_if(&mut cfg.model.fourier_octaves, a.fourier_octaves);
    set_if(&mut cfg.model.anchors, a.anchors);
    set_if(&mut cfg.model.class_pooling, a.class_pooling);
    set_if(&mut cfg.model.direct_anchors, a.direct_anchors);
    set_if(&mut cfg.data.hand, a.run.hand);
    set_if(&mut cfg.data.val_fraction, a.run.val_fraction);
    cfg.data.test_split = a.run.test.split()?;
    cfg.data.only_valid = !a.all_grasps;
    cfg.data.rotate = !a.no_rotate;
    cfg.data.target = match a.target.as_str() {
        "semantic" => dexfarm_learn::data::MapTarget::Semantic,
        "contact" => dexfarm_learn::data::MapTarget::Contact,
        other => anyhow::bail!("--target: unknown map `{other}` (semantic, contact)"),
    };
    set_if(&mut cfg.data.jitter_m, a.jitter_m);
    let bar = bar()?;
    let progress: &dyn Progress = if a.run.quiet { &Quiet } else { &bar };
    let data = dexfarm_learn::data::MapData::open(&a.run.data, &cfg.data, cfg.seed)?;
    let (history, model) = train_on(&cfg, &data, &a.run.out, a.run.resume, progress)?;
    bar.0.finish_and_clear();
    let m = evaluate(
        &model,
        &data,
        &cfg,
        dexfarm_learn::data::Split::Val,
        cfg.eval_samples,
    )?;
    std::fs::write(a.run.out.join("metrics.json"), serde_json::to_vec_pretty(&m)?)?;
    let t = table(&m);
    std::fs::write(a.run.out.join("metrics.md"), &t)?;
    let maps = dexfarm_learn::infer::pictures::sampled_maps(&a.run.out, &model, &cfg, &data, 4)?;
    dexfarm_learn::train::cvae::write_page(&a.run.out, &cfg, &history, &maps)?;
    println!(
        "{} epochs; train maps {}, validation maps {}, test maps left out {}",
        history.len(),
        data.maps[0],
        data.maps[1],
        data.maps[2]
    );
    println!("{t}");
    println!(
        "run: {} (index.html, model.safetensors, loss.png, metrics.json)",
        a.run.out.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Cvae(a) => run(a),
        Cmd::Gpd(a) => run_gpd(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
