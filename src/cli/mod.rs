//! The `synth` command line, split at the line between what the user typed and what the program
//! runs: [`args`] (clap types only), `resolve` (flags + spec → settings), `progress`, `inspect`
//! (hands and objects), and here the dispatch and the farm, merge and validate commands.

pub mod args;
mod inspect;
mod progress;
mod resolve;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;

pub use args::{Cli, Command, DbArgs, HandsCmd, ObjectsCmd, RunArgs, StageArg};
use inspect::{hands_list, hands_show, objects_list, objects_show};
use progress::Progress;
use resolve::{farm_settings, load_hands, shard_from_env};

/// Entry point of the `synth` binary.
pub fn main() -> ExitCode {
    // `synth … | head` should end quietly like any Unix tool, not panic on a closed pipe
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread or I/O exists
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("synth: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Run `synth` with these arguments (the first is the program name) in this process, as the
/// binary would; for tools and tests that build datasets without the `synth` executable.
pub fn run_args<I, T>(args: I) -> Result<ExitCode>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    run(Cli::try_parse_from(args)?)
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Some(Command::Hands { what: HandsCmd::List }) => hands_list(),
        Some(Command::Hands {
            what: HandsCmd::Show { hand, json },
        }) => hands_show(&hand, json),
        Some(Command::Objects {
            what: ObjectsCmd::List { db, json, seed },
        }) => objects_list(&db, seed, json),
        Some(Command::Objects {
            what:
                ObjectsCmd::Show {
                    name,
                    db,
                    export,
                    seed,
                },
        }) => objects_show(&name, &db, seed, export.as_deref()),
        Some(Command::Merge { out, stage }) => merge_cmd(&out, stage),
        Some(Command::Validate { dir, json }) => validate_cmd(&dir, json),
        Some(Command::Report { dir }) => {
            let p = crate::dataset::report(&dir)?;
            println!("wrote {}", p.display());
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Schema) => {
            print!("{}", crate::io::schema::markdown());
            Ok(ExitCode::SUCCESS)
        }
        None => farm(&cli.run),
    }
}

fn farm(args: &RunArgs) -> Result<ExitCode> {
    args.db.install_threads();
    let settings = farm_settings(args)?;
    let hands = load_hands(&args.hands)?;
    let settings = settings.with_inputs(&hands);
    let default_out = args.out.is_none();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("output").join(&settings.folder_key()[..12]));
    let say = |s: String| {
        if !args.quiet {
            eprintln!("{s}");
        }
    };
    for h in &hands {
        say(format!(
            "hand {}: {} DOF, {} fingers",
            h.name,
            h.dof(),
            h.fingers.len()
        ));
    }
    let shard = shard_from_env(args)?;
    let sp = &settings.spec;
    say(format!(
        "farm: {} scenes of {}–{} objects, {} grasps per object and hand ({} iterations), seed {}, shard {}/{}, {} threads → {}",
        sp.scenes,
        sp.objects.count_min,
        sp.objects.count_max,
        settings.grasps_per_object,
        settings.synth.iterations,
        settings.seed,
        shard.0,
        shard.1,
        rayon::current_num_threads(),
        out.display()
    ));
    if default_out {
        point_latest_at(&out)?;
    }
    let progress = Progress::new(args.quiet);
    // the merge's validation, kept for --check's report (a single run merges itself)
    let merged_check = std::sync::Mutex::new(None);
    let check = |dir: &Path, m: &crate::farm::Manifest| -> Result<Vec<String>> {
        let v = crate::dataset::validate_manifest(dir, m)?;
        let errors = v.errors.clone();
        if let Ok(mut slot) = merged_check.lock() {
            *slot = Some(v);
        }
        Ok(errors)
    };
    let job = crate::farm::FarmJob {
        settings,
        hands,
        out: out.clone(),
        stages: args.stage.stages(),
        shard,
        overwrite: args.overwrite,
        // the default folders of different settings share one preparation cache
        cache: args
            .db
            .cache(if default_out { Path::new("output") } else { &out }),
        progress: &progress,
        check: Some(&check),
    };
    let summary = crate::farm::run(&job)?;
    for n in &summary.notes {
        say(format!("note: {n}"));
    }
    if summary.merged {
        say(format!(
            "dataset complete in {}: {} ({} bytes) in {:.1} s; units run {}, kept {}; failures {} (failures.jsonl)",
            out.display(),
            summary
                .rows
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", "),
            summary.bytes,
            summary.seconds,
            summary.units_run,
            summary.units_skipped,
            summary.failures
        ));
    } else {
        say(format!(
            "shard {}/{} done in {:.1} s: units run {}, kept {}; failures {}; run `synth merge --out {}` when every shard is done",
            shard.0,
            shard.1,
            summary.seconds,
            summary.units_run,
            summary.units_skipped,
            summary.failures,
            out.display()
        ));
    }
    let mut invalid = false;
    if args.check && summary.merged {
        let done = merged_check.lock().ok().and_then(|mut s| s.take());
        let v = match done {
            Some(v) => v,
            None => crate::dataset::validate(&out)?,
        };
        for e in &v.errors {
            eprintln!("invalid: {e}");
        }
        invalid = !v.errors.is_empty();
        say(format!(
            "check: {} ({:?})",
            if invalid { "INVALID" } else { "valid" },
            v.checked
        ));
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    }
    Ok(if invalid {
        ExitCode::from(1)
    } else if summary.failures > 0 {
        ExitCode::from(3)
    } else {
        ExitCode::SUCCESS
    })
}

/// `output/latest` → the run folder `out` (a relative symbolic link; replaced when it exists).
fn point_latest_at(out: &Path) -> Result<()> {
    let latest = Path::new("output/latest");
    std::fs::create_dir_all("output").context("output: cannot create the folder")?;
    if latest.is_symlink() {
        std::fs::remove_file(latest)
            .with_context(|| format!("{}: cannot replace the link", latest.display()))?;
    } else if latest.exists() {
        anyhow::bail!("{}: exists and is not a link; move it away", latest.display());
    }
    let target = out
        .file_name()
        .map(PathBuf::from)
        .unwrap_or_else(|| out.to_path_buf());
    #[cfg(unix)]
    std::os::unix::fs::symlink(&target, latest)
        .with_context(|| format!("{}: cannot create the link", latest.display()))?;
    Ok(())
}

fn merge_cmd(out: &Path, stage: StageArg) -> Result<ExitCode> {
    let run = out.join(".dexfarm/run.json");
    let text = std::fs::read_to_string(&run).with_context(|| {
        format!(
            "{}: no run state (was a farm run made into {}?)",
            run.display(),
            out.display()
        )
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not a run file", run.display()))?;
    let settings: crate::farm::FarmSettings = serde_json::from_value(v["settings"].clone())
        .with_context(|| format!("{}: settings of another dexfarm version", run.display()))?;
    let hands = load_hands(&settings.hands)?;
    // the files as they are now and this build: units made under anything else are refused
    let settings = crate::farm::FarmSettings {
        versions: crate::farm::Versions::current(),
        ..settings
    }
    .with_inputs(&hands);
    if let Some(why) = crate::farm::refusal(&v, &settings)? {
        anyhow::bail!(
            "cannot merge {}: its units ({}) were made under other inputs ({why}); run the farm again with the same files and build, or with --overwrite",
            out.display(),
            crate::farm::made_units(out),
        );
    }
    let plan = crate::farm::plan(&settings);
    let job = crate::farm::FarmJob {
        settings,
        hands,
        out: out.to_path_buf(),
        stages: stage.stages(),
        shard: (0, 1),
        overwrite: false,
        cache: None,
        progress: &crate::farm::Silent,
        check: Some(&check_dataset),
    };
    let (m, _) = crate::farm::merge(&job, &plan, stage.stages())?;
    println!(
        "merged {}: {}; {} failures",
        out.display(),
        m.rows
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", "),
        m.counts.get("failures").copied().unwrap_or(0)
    );
    Ok(ExitCode::SUCCESS)
}

/// The check `merge` runs before it writes a manifest: `synth validate`'s.
fn check_dataset(dir: &Path, m: &crate::farm::Manifest) -> Result<Vec<String>> {
    Ok(crate::dataset::validate_manifest(dir, m)?.errors)
}

fn validate_cmd(dir: &Path, json: bool) -> Result<ExitCode> {
    let v = crate::dataset::validate(dir)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for e in &v.errors {
            println!("invalid: {e}");
        }
        println!(
            "{}: {} ({})",
            dir.display(),
            if v.errors.is_empty() { "valid" } else { "INVALID" },
            v.checked
                .iter()
                .map(|(k, n)| format!("{k} {n}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(if v.errors.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
