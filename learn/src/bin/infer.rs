//! `infer cvae --model RUN --object MESH_OR_ID -n 16 --out PREFIX [--hand HAND]`: contact maps for
//! an object, and with `--hand` a grasp detected from each.
//! `infer metrics --model RUN --data DIR`: the validation metrics of a run against the prior.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use dexfarm_learn::data::{MapData, Split};
use dexfarm_learn::infer::{detect_grasps, generate, resolve_object, resolve_prepared, write, write_grasps};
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
        /// Also detect a grasp of this hand (built-in name or sidecar file) from every map and
        /// write PREFIX_grasps.parquet; needs --object to be a mesh file or a built-in id.
        #[arg(long)]
        hand: Option<String>,
        /// With --hand: skip the Q1 simulation of the detected grasps.
        #[arg(long)]
        no_q1: bool,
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
            Cmd::Cvae { model, object, data, n, out, seed, hand, no_q1 } => {
                let (cfg, m) = load_run(&model, &device)?;
                // refuse a bad hand or object before generating anything
                let detect = match &hand {
                    Some(h) => Some((dexfarm::hand::builtin::resolve(h).map_err(|e| anyhow::anyhow!("--hand: {e}"))?, resolve_prepared(&object)?)),
                    None => None,
                };
                let obj = resolve_object(&object, data.as_deref())?;
                let g = generate(&m, &cfg, &obj, n, seed);
                let (pq, mc) = write(&g, &out)?;
                println!("{} maps of {} on {} points: {} and {}", n, g.object_id, g.points.len(), pq.display(), mc.display());
                if let Some((hand, prepared)) = detect {
                    let mut settings = dexfarm::grasp::detect::DetectSettings::default();
                    if no_q1 {
                        settings.label.q1 = None;
                    }
                    let d = detect_grasps(&g, &prepared, &hand, settings);
                    let mut path = out.clone().into_os_string();
                    path.push("_grasps.parquet");
                    let p = write_grasps(&g.object_id, &d, std::path::Path::new(&path))?;
                    println!("{} grasps of {} detected from {} maps: {}", d.grasps.len(), d.hand, n, p.display());
                }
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
