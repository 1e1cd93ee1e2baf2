//! Finished targets of an evaluation kept on disk (issue #45), so that a killed `infer eval`
//! resumes where it stopped and a finished target is never planned or judged again.
//!
//! `DIR/KEY/TARGET.json`, one file per target (a single object with one hand, or one instance
//! of a test scene), written atomically (a scratch file renamed into place). `KEY` is the hash
//! of everything a target's verdicts depend on: every model's weights
//! ([`crate::train::weights_key`]) and run config, the evaluation's settings, the dataset's run
//! key, and [`CACHE_VERSION`]. A changed model or setting therefore finds no file of its own
//! and plans afresh; the other keys' folders stay as they were. Code that changes what a target
//! records bumps [`CACHE_VERSION`].

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Bumped whenever planning or judging a target changes its record.
pub const CACHE_VERSION: &str = "dexfarm-learn eval cache 1";

/// The hash of a cache's inputs, in order (FNV-1a of their bytes, each behind its length).
pub fn key_of(parts: &[&[u8]]) -> u64 {
    let mut all = CACHE_VERSION.as_bytes().to_vec();
    for p in parts {
        all.extend((p.len() as u64).to_le_bytes());
        all.extend_from_slice(p);
    }
    dexfarm::rng::fnv1a64(&all)
}

/// The finished targets of one evaluation (one key) in a cache folder.
#[derive(Clone, Debug)]
pub struct EvalCache {
    /// `DIR/KEY`.
    dir: PathBuf,
}

impl EvalCache {
    /// The cache of the evaluation whose inputs hash to `key` under `root`.
    pub fn new(root: &Path, key: u64) -> Self {
        Self {
            dir: root.join(format!("{key:016x}")),
        }
    }

    /// The folder this evaluation's targets are kept in.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path(&self, target: &str) -> PathBuf {
        self.dir
            .join(format!("{:016x}.json", dexfarm::rng::fnv1a64(target.as_bytes())))
    }

    /// The record of `target` if it finished before (a file that does not parse as the record of
    /// `target` counts as absent: it is planned again and the file replaced).
    pub fn load<T: DeserializeOwned>(&self, target: &str) -> Option<T> {
        let text = std::fs::read_to_string(self.path(target)).ok()?;
        let (name, record): (String, T) = serde_json::from_str(&text).ok()?;
        (name == target).then_some(record)
    }

    /// Keep `record` as `target`'s.
    pub fn store<T: Serialize>(&self, target: &str, record: &T) -> Result<()> {
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("{}: cannot create the eval cache", self.dir.display()))?;
        let path = self.path(target);
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, serde_json::to_vec(&(target, record))?)
            .with_context(|| format!("{}: cannot write the eval cache", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("{}: cannot rename into place", tmp.display()))
    }

    /// How many targets are kept.
    pub fn len(&self) -> usize {
        std::fs::read_dir(&self.dir).map_or(0, |d| {
            d.filter_map(|e| e.ok())
                .filter(|e| e.path().extension().is_some_and(|x| x == "json"))
                .count()
        })
    }

    /// Whether no target is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
