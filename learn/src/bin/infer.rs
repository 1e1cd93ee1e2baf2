//! `infer cvae --model RUN --object MESH_OR_ID -n 16 --out PREFIX`: contact maps for an object.
//! `infer metrics --model RUN --data DIR`: the validation metrics of a run against the prior.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use dexfarm_learn::data::{MapData, Split};
use dexfarm_learn::infer::{generate, resolve_object, write};
use dexfarm_learn::metrics::{evaluate, table};
use dexfarm_learn::train::load_run;

#[derive(Parser)]
#[command(name = "infer", about = "Run trained models.")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// N contact semantic maps for one object (Parquet + MCAP).
    Cvae {
        /// Run folder written by `train cvae`.
        #[arg(long)]
        model: PathBuf,
        /// A mesh file (OBJ/STL/PLY), an object id of --data, or a built-in object id.
        #[arg(long)]
        object: String,
        /// Dataset to look the object id up in.
        #[arg(long)]
        data: Option<PathBuf>,
        /// Maps to generate.
        #[arg(short = 'n', long, default_value_t = 16)]
        n: usize,
        /// Output prefix: writes PREFIX.parquet and PREFIX.mcap.
        #[arg(long, default_value = "maps")]
        out: PathBuf,
        /// Seed of the latent draws.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Validation metrics of a run against the class-prior baseline.
    Metrics {
        /// Run folder.
        #[arg(long)]
        model: PathBuf,
        /// Dataset the run was trained on.
        #[arg(long)]
        data: PathBuf,
        /// Samples per object.
        #[arg(short = 'n', long, default_value_t = 16)]
        n: usize,
    },
}

fn main() -> ExitCode {
    let device = dexfarm_learn::train::compute_device();
    let r = (|| -> anyhow::Result<()> {
        match Cli::parse().cmd {
            Cmd::Cvae { model, object, data, n, out, seed } => {
                let (cfg, m) = load_run(&model, &device)?;
                let obj = resolve_object(&object, data.as_deref())?;
                let g = generate(&m, &cfg, &obj, n, seed);
                let (pq, mc) = write(&g, &out)?;
                println!("{} maps of {} on {} points: {} and {}", n, g.object_id, g.points.len(), pq.display(), mc.display());
            }
            Cmd::Metrics { model, data, n } => {
                let (cfg, m) = load_run(&model, &device)?;
                let d = MapData::open(&data, &cfg.data, cfg.seed)?;
                let met = evaluate(&m, &d, &cfg, Split::Val, n)?;
                println!("{}", table(&met));
            }
        }
        Ok(())
    })();
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
