//! What decides a run and what it leaves behind: the stages, the settings (with the input files
//! and the build, [`super::inputs`]), the versions, the run key, and the manifest of a merged
//! dataset.

use serde::{Deserialize, Serialize};

use super::inputs;
use super::spec::{OutputSpec, RunSpec};
use crate::assets::object_db::{ObjectDbSettings, discover};
use crate::grasp::synth::SynthSettings;
use crate::hand::HandModel;
use crate::io::columns::{FileRecord, sha256_hex};
use crate::io::schema::SCHEMA_VERSION;
use crate::scene::spec::{SceneSpec, SpecError};

/// Which stages a run does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stages {
    /// Object jobs only.
    Objects,
    /// Scene jobs only (the object stage must be complete).
    Scenes,
    /// Both.
    All,
}

/// Everything that decides a dataset's content: the settings, the contents of the input files
/// and the build ([`inputs`]), each value once. Its sha256 is the run key: a folder holds one run
/// key, and resume and `merge` refuse units of another.
///
/// The master seed is written once (`seed`): the database's and the synthesis' copies
/// ([`ObjectDbSettings::seed`], [`SynthSettings::seed`]) are not serialised, and reading
/// settings sets them from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(remote = "Self")]
pub struct FarmSettings {
    /// Master seed.
    pub seed: u64,
    /// Object database.
    pub db: ObjectDbSettings,
    /// Hands as given (built-in names or sidecar paths) and their resolved names.
    pub hands: Vec<String>,
    /// Scene spec (with CLI overrides applied).
    pub spec: SceneSpec,
    /// Grasps per object and hand (the spec's `grasps.per_object`).
    pub grasps_per_object: u32,
    /// Grasp synthesis settings (from the spec's other `[grasps]` values).
    pub synth: SynthSettings,
    /// Sharding and visualisation (the spec's `[output]`).
    pub output: OutputSpec,
    /// Versions that change outputs.
    pub versions: Versions,
    /// The input files and their sha256 ([`inputs::collect`]; empty until
    /// [`FarmSettings::with_inputs`]).
    #[serde(default)]
    pub inputs: Vec<inputs::InputFile>,
}

/// Versions recorded with a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Versions {
    /// dexfarm crate version.
    pub dexfarm: String,
    /// Dataset schema version.
    pub schema: u32,
    /// Object preparation version.
    pub preparation: u32,
    /// The build: crate version + a hash of the sources (`build.rs`).
    #[serde(default)]
    pub build: String,
}

impl Versions {
    /// This build's versions.
    pub fn current() -> Self {
        Self {
            dexfarm: env!("CARGO_PKG_VERSION").into(),
            schema: SCHEMA_VERSION,
            preparation: crate::assets::object_db::PREPARATION_VERSION,
            build: env!("DEXFARM_BUILD_ID").into(),
        }
    }
}

impl Serialize for FarmSettings {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        Self::serialize(self, s)
    }
}

impl<'de> Deserialize<'de> for FarmSettings {
    /// The stored settings with the master seed set into the database and the synthesis.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let mut s = Self::deserialize(d)?;
        s.db.seed = s.seed;
        s.synth.seed = s.seed;
        Ok(s)
    }
}

impl FarmSettings {
    /// Settings of one master `seed`, which is also the object database's and the synthesis'
    /// seed (the three fields are set here, from one value), made by this build, with no
    /// input files yet ([`Self::with_inputs`]).
    pub fn new(
        seed: u64,
        mut db: ObjectDbSettings,
        hands: Vec<String>,
        spec: SceneSpec,
        grasps_per_object: u32,
        mut synth: SynthSettings,
        output: OutputSpec,
    ) -> Self {
        db.seed = seed;
        synth.seed = seed;
        Self {
            seed,
            db,
            hands,
            spec,
            grasps_per_object,
            synth,
            output,
            versions: Versions::current(),
            inputs: Vec::new(),
        }
    }

    /// The settings of the run `run` over the object database `db` with `hands` (built-in names
    /// or sidecar paths): the master seed set once for the database, the synthesis and the
    /// scenes, the synthesis from the spec's `[grasps]`.
    pub fn from_spec(run: &RunSpec, db: ObjectDbSettings, hands: Vec<String>) -> Result<Self, SpecError> {
        let synth = run.synth_settings(db.density_kg_m3)?;
        Ok(Self::new(
            run.seed,
            db,
            hands,
            run.scene.clone(),
            run.grasps.per_object,
            synth,
            run.output.clone(),
        ))
    }

    /// Hex sha256 of the canonical JSON of the settings (inputs and build included): the key of
    /// the whole dataset (its manifest) and of every scene unit (a scene may hold any object).
    pub fn run_key(&self) -> String {
        sha256_hex(serde_json::to_string(self).unwrap_or_default().as_bytes())
    }

    /// The run key without the object files: settings, hands (with their files) and build. A
    /// folder holds one folder key; objects may come and go under it (their units are made or
    /// dropped, [`super::plan`]), an object file may not change (resume refuses).
    pub fn folder_key(&self) -> String {
        let mut s = self.clone();
        s.inputs.retain(|f| !inputs::is_object_role(&f.role));
        s.run_key()
    }

    /// The key of an object unit of the objects `names` under the folder key `folder`: the
    /// folder key, then each object's name and the sha256 of its input files.
    pub fn object_unit_key(&self, folder: &str, names: &[&str]) -> String {
        let mut text = String::from(folder);
        for n in names {
            text.push('\n');
            text.push_str(n);
            for f in self
                .inputs
                .iter()
                .filter(|f| inputs::is_role_of_object(&f.role, n))
            {
                text.push_str(&format!(" {}={}", f.role, f.sha256));
            }
        }
        sha256_hex(text.as_bytes())
    }

    /// These settings with [`Self::inputs`] read from the files now on disk: the user hands'
    /// (`hands`, as loaded) and the user objects' of the database.
    pub fn with_inputs(mut self, hands: &[HandModel]) -> Self {
        let (entries, _) = discover(&self.db);
        self.inputs = inputs::collect(hands, &entries);
        self
    }
}

/// The manifest.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// Dataset schema version.
    pub schema_version: u32,
    /// Run key (sha256 of the settings).
    pub run_key: String,
    /// Full resolved settings.
    pub settings: FarmSettings,
    /// Every file (units in order, then hands), with rows and checksums.
    pub files: Vec<FileRecord>,
    /// Rows per table.
    pub rows: std::collections::BTreeMap<String, u64>,
    /// Counts: objects planned, scenes planned, failures.
    pub counts: std::collections::BTreeMap<String, u64>,
    /// Summed wall time per stage part, s (over all units; not part of the content).
    pub seconds: std::collections::BTreeMap<String, f64>,
}
