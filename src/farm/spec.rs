//! A run as its spec file and the command line describe it, for the CLI and library callers
//! alike: [`RunSpec`] (the master seed and the spec file's values: scenes, physics, labels,
//! `[grasps]`, `[output]`, …), [`RunOverrides`] (the one place where a flag goes over a spec
//! field) and [`FarmSettings::from_spec`] (the settings of the run, with the grasp synthesis the
//! spec asks for). [`set_if`] and [`install_threads`] are the small helpers every binary of the
//! workspace uses for flags and the thread pool.
//!
//! ```no_run
//! use dexfarm::farm::{FarmSettings, RunOverrides, RunSpec};
//! let run = RunSpec::load(Some(std::path::Path::new("scene_specs/ci.toml")))?
//!     .with(&RunOverrides { scenes: Some(4), ..Default::default() })?;
//! let db = dexfarm::assets::ObjectDbSettings::default();
//! let settings = FarmSettings::from_spec(&run, db, vec!["dlr_hit2".into()])?;
//! # let _ = settings;
//! # anyhow::Ok(())
//! ```

use std::path::{Path, PathBuf};

use super::settings::FarmSettings;
use crate::assets::object_db::ObjectDbSettings;
use crate::grasp::synth::SynthSettings;
use crate::scene::spec::{SceneSpec, SpecError};

/// Override `field` with a flag's value when the flag was given (`Some`).
pub fn set_if<T>(field: &mut T, flag: Option<T>) {
    if let Some(v) = flag {
        *field = v;
    }
}

/// Size rayon's global pool: `threads`, else the CPUs a SLURM task was given
/// (`SLURM_CPUS_PER_TASK`), else all cores. The pool can be set once per process; a second call
/// changes nothing.
pub fn install_threads(threads: Option<usize>) {
    let env_threads = std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|v| v.parse::<usize>().ok());
    if let Some(t) = threads.or(env_threads) {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build_global();
    }
}

/// What a run is made from besides its objects and hands: the master seed and the spec file.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// Master seed: every random draw of the run (the object database, the synthesis, the
    /// scenes) flows from it and an item's identity (default 0; `--seed`).
    pub seed: u64,
    /// The spec file's values, `[grasps]` and `[output]` included.
    pub spec: SceneSpec,
}

/// The flags a command line can put over a [`RunSpec`]; `None` (or empty) leaves the spec's
/// value. Each names the spec field it overrides.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunOverrides {
    /// `--seed`: [`RunSpec::seed`].
    pub seed: Option<u64>,
    /// `--scenes`: `scenes`.
    pub scenes: Option<u64>,
    /// `--objects`: `objects.count_min` and `objects.count_max`.
    pub objects: Option<u32>,
    /// `--grasps-per-object`: `grasps.per_object`.
    pub grasps_per_object: Option<u32>,
    /// `--iterations`: `grasps.iterations`.
    pub iterations: Option<u32>,
    /// `--polish`: `grasps.polish`.
    pub polish: Option<bool>,
    /// `--grasp-types`: `grasps.types`.
    pub grasp_types: Option<Vec<String>>,
}

impl RunSpec {
    /// The spec file at `path` (unknown keys and bad values are errors naming the file and
    /// key), or without one `scene_specs/default.toml` when it is there, else the built-in
    /// defaults; seed 0.
    pub fn load(path: Option<&Path>) -> Result<Self, SpecError> {
        let spec = match path {
            Some(p) => SceneSpec::load(p)?,
            None => {
                let p = PathBuf::from("scene_specs/default.toml");
                if p.is_file() {
                    SceneSpec::load(&p)?
                } else {
                    SceneSpec::default()
                }
            }
        };
        Ok(Self { seed: 0, spec })
    }

    /// This run with the flags `o` over it, checked again (a bad flag value is an error naming
    /// `<command line>` and the spec key).
    pub fn with(mut self, o: &RunOverrides) -> Result<Self, SpecError> {
        let s = &mut self.spec;
        set_if(&mut self.seed, o.seed);
        set_if(&mut s.scenes, o.scenes);
        set_if(&mut s.objects.count_min, o.objects);
        set_if(&mut s.objects.count_max, o.objects);
        set_if(&mut s.grasps.per_object, o.grasps_per_object);
        set_if(&mut s.grasps.iterations, o.iterations);
        set_if(&mut s.grasps.polish, o.polish);
        set_if(&mut s.grasps.types, o.grasp_types.clone());
        s.validate(Path::new("<command line>"))?;
        Ok(self)
    }

    /// The grasp synthesis the spec asks for, on objects of density `density_kg_m3` (Q1's
    /// object mass); its seed is set by [`FarmSettings::new`].
    pub fn synth_settings(&self, density_kg_m3: f64) -> Result<SynthSettings, SpecError> {
        let g = &self.spec.grasps;
        let type_mix = g.type_mix().map_err(|(_, message)| SpecError {
            file: PathBuf::from("<spec>"),
            key: "grasps.types".into(),
            message,
        })?;
        Ok(SynthSettings {
            iterations: g.iterations as usize,
            type_mix,
            polish: g.polish.then(crate::grasp::polish::PolishSettings::default),
            weights: crate::grasp::energy::EnergyWeights {
                self_pen: g.self_collision_weight,
                ..Default::default()
            },
            valid_max_self_penetration_m: g.valid_max_self_penetration_m,
            attempts: g.attempts,
            attempt_needs_closure: g.attempt_needs_closure,
            cascade: g.cascade,
            squeeze: crate::grasp::squeeze::SqueezeSettings {
                rule: g.squeeze,
                ..Default::default()
            },
            q1: Some(crate::quality::Q1Settings {
                density_kg_m3,
                ..crate::quality::Q1Settings::for_protocol(g.q1_protocol)
            }),
            ..Default::default()
        })
    }
}

impl FarmSettings {
    /// The settings of the run `run` over the object database `db` with `hands` (built-in names
    /// or sidecar paths): the master seed set once for the database, the synthesis and the
    /// scenes, the synthesis from the spec's `[grasps]`.
    pub fn from_spec(run: &RunSpec, db: ObjectDbSettings, hands: Vec<String>) -> Result<Self, SpecError> {
        let synth = run.synth_settings(db.density_kg_m3)?;
        Ok(Self::new(run.seed, db, hands, run.spec.clone(), synth))
    }
}
