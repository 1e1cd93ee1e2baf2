//! The dataset card: `README.md` in every dataset folder, with Hugging Face's YAML header (one
//! config per table, the data files of each split) followed by what the dataset is, its counts,
//! how to load it, its settings, its schema and its licence (issue #48).
//!
//! **Concepts.** The farm cuts its units by split (`farm::plan`), so every object and grasp shard
//! holds one side of the default split and of the category split, and every scene and scene
//! grasp shard one side of the scene split. A shard's side is read from the `split` (and
//! `category_split`) column of its `objects` or `scenes` shard, which `synth validate` checks
//! against their one definition (`io::split`); `datasets.load_dataset(DIR, "grasps",
//! split="test")` then reads exactly the test objects' grasps. The card is a function of the
//! dataset's files and manifest alone (no clock, no host), so it is the same bytes wherever the
//! dataset is made, and `synth validate` renders it again and compares.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use super::columns::{Cols, read_parquet};
use super::schema::{Name, col};
use super::split::Split;

/// What the card is made of, besides the shards' own `split` columns.
pub struct CardInput<'a> {
    /// The dataset folder.
    pub dir: &'a Path,
    /// Every file of the manifest, relative to `dir`, in the manifest's order.
    pub files: Vec<&'a str>,
    /// Rows per table (the manifest's `rows`).
    pub rows: &'a BTreeMap<String, u64>,
    /// The master seed.
    pub seed: u64,
    /// The hands' names.
    pub hands: Vec<String>,
    /// The run's settings as JSON (the manifest's `settings`).
    pub settings: serde_json::Value,
    /// Whether the database holds user meshes (their licences are theirs).
    pub user_meshes: bool,
}

/// The tables of the card's configs: (config, table folder, the split column that sides it).
const CONFIGS: [(&str, &str, SideOf); 7] = [
    ("grasps", "grasps", SideOf::Objects(col::objects::SPLIT)),
    (
        "grasps_by_category",
        "grasps",
        SideOf::Objects(col::objects::CATEGORY_SPLIT),
    ),
    ("objects", "objects", SideOf::Objects(col::objects::SPLIT)),
    (
        "objects_by_category",
        "objects",
        SideOf::Objects(col::objects::CATEGORY_SPLIT),
    ),
    ("scenes", "scenes", SideOf::Scenes),
    ("scene_grasps", "scene_grasps", SideOf::Scenes),
    ("hands", "hands", SideOf::None),
];

/// Where a shard's side is read.
#[derive(Clone, Copy)]
enum SideOf {
    /// From the column of the unit's `objects` shard.
    Objects(Name),
    /// From the `split` column of the unit's `scenes` shard.
    Scenes,
    /// Not split (the hands table): one `train` split, as Hugging Face names unsplit data.
    None,
}

/// The unit id of a shard path `TABLE/TABLE-ID.parquet`.
fn unit_of<'a>(path: &'a str, table: &str) -> Option<&'a str> {
    path.strip_prefix(&format!("{table}/{table}-"))?
        .strip_suffix(".parquet")
}

/// The side of a unit from its shard's column (`None` for a shard without rows).
fn side(dir: &Path, rel: &str, column: Name) -> Result<Option<Split>> {
    let b = read_parquet(&dir.join(rel), Some(&[column]))?;
    let Some(name) = Cols(&b).str(column)?.into_iter().next() else {
        return Ok(None);
    };
    Split::from_name(&name)
        .map(Some)
        .with_context(|| format!("{}: {column} {name:?} is none of train, validation, test", rel))
}

/// The data files of every config, by split (`train`, `validation`, `test` in this order;
/// splits without files left out).
pub fn config_files(input: &CardInput) -> Result<Vec<(&'static str, Vec<(Split, Vec<String>)>)>> {
    let mut memo: BTreeMap<(String, &str), Option<Split>> = BTreeMap::new();
    let mut out = Vec::new();
    for (config, table, of) in CONFIGS {
        let mut by: BTreeMap<usize, (Split, Vec<String>)> = BTreeMap::new();
        for path in input.files.iter().copied() {
            let s = match of {
                SideOf::None if path == "hands/hands.parquet" => Some(Split::Train),
                SideOf::None => None,
                SideOf::Objects(_) | SideOf::Scenes => {
                    let Some(id) = unit_of(path, table) else { continue };
                    let (owner, column) = match of {
                        SideOf::Objects(c) => (format!("objects/objects-{id}.parquet"), c),
                        _ => (format!("scenes/scenes-{id}.parquet"), col::scenes::SPLIT),
                    };
                    match memo.get(&(owner.clone(), column.as_str())) {
                        Some(s) => *s,
                        None => {
                            let s = side(input.dir, &owner, column)?;
                            memo.insert((owner, column.as_str()), s);
                            s
                        }
                    }
                }
            };
            if let Some(s) = s {
                by.entry(s as usize)
                    .or_insert((s, Vec::new()))
                    .1
                    .push(path.to_string());
            }
        }
        if !by.is_empty() {
            out.push((config, by.into_values().collect()));
        }
    }
    Ok(out)
}

/// Hugging Face's size category of a row count.
fn size_category(n: u64) -> &'static str {
    match n {
        0..1_000 => "n<1K",
        1_000..10_000 => "1K<n<10K",
        10_000..100_000 => "10K<n<100K",
        100_000..1_000_000 => "100K<n<1M",
        _ => "1M<n<10M",
    }
}

/// The card's text.
///
/// # Errors
/// A shard whose split column cannot be read, naming it.
pub fn render(input: &CardInput) -> Result<String> {
    let configs = config_files(input)?;
    let rows = |t: &str| input.rows.get(t).copied().unwrap_or(0);
    let mut s = String::from("---\n");
    if input.user_meshes {
        s.push_str("license: other\nlicense_name: mixed\nlicense_details: the farm's output is MIT OR Apache-2.0; user meshes keep their own licences (objects.source names each file)\n");
    } else {
        s.push_str("license:\n- mit\n- apache-2.0\n");
    }
    s.push_str("pretty_name: dexfarm multi-fingered grasps in clutter\n");
    s.push_str("task_categories:\n- robotics\n");
    s.push_str("tags:\n- robotics\n- grasping\n- dexterous-manipulation\n- point-cloud\n- synthetic\n");
    let _ = writeln!(s, "size_categories:\n- {}", size_category(rows("grasps")));
    s.push_str("configs:\n");
    for (config, splits) in &configs {
        let _ = writeln!(s, "- config_name: {config}");
        if *config == "grasps" {
            s.push_str("  default: true\n");
        }
        s.push_str("  data_files:\n");
        for (split, files) in splits {
            let _ = writeln!(s, "  - split: {}\n    path:", split.name());
            for f in files {
                let _ = writeln!(s, "    - {f}");
            }
        }
    }
    s.push_str("---\n\n# dexfarm dataset\n\n");
    let _ = writeln!(
        s,
        "Grasps of the multi-fingered hands {} on {} objects and in {} cluttered scenes, made by \
         dexfarm's `synth` with master seed {} (the paper \
         ContactDexNet's dataset: grasps with their pregrasp and squeeze, Q1 by execution in \
         simulation, the contact semantic map Ω and distance map Ω_d, partial point clouds of \
         piles and the collision classes 0 collision / 1 negative / 2 positive). Units: metres, \
         radians, kilograms; frames are in the column names (`object_from_wrist`, \
         `scene_from_wrist`).\n",
        input.hands.join(", "),
        rows("objects"),
        rows("scenes"),
        input.seed
    );
    s.push_str("## Counts\n\nRows per table, and the Parquet files of each split.\n\n| config | rows | train files | validation files | test files |\n|---|---|---|---|---|\n");
    for (config, splits) in &configs {
        let count = |side: Split| {
            splits
                .iter()
                .find(|(s, _)| *s == side)
                .map_or(0, |(_, f)| f.len())
        };
        let table = CONFIGS.iter().find(|c| c.0 == *config).map_or("", |c| c.1);
        let _ = writeln!(
            s,
            "| `{config}` | {} | {} | {} | {} |",
            rows(table),
            count(Split::Train),
            count(Split::Val),
            count(Split::Test)
        );
    }
    let _ = write!(
        s,
        "\nThe splits are the learning crate's (`io::split` of dexfarm): an object is a test one \
         when its id hashes below 0.2 (the `split` column, configs `grasps` and `objects`) or, for \
         the category split (`category_split`, configs `*_by_category`), when its category is one \
         of {}; of the others 0.2 are validation ones (seed 0). A scene's split is drawn from its \
         id the same way. The hands table is not split (Hugging Face calls its one split \
         `train`).\n\n",
        super::split::CATEGORY_TEST.map(|c| format!("`{c}`")).join(", ")
    );
    let _ = write!(
        s,
        "## Loading\n\n```python\nimport datasets\ntest = datasets.load_dataset(\"DIR\", \"grasps\", split=\"test\")\n\nimport dexfarm, dexfarm.torch, torch   # pip install './python[torch]' from the dexfarm repository\nds = dexfarm.open(\"DIR\")\ntrain = dexfarm.torch.IterableGraspDataset(ds, \"train\", hand=\"{}\")\nloader = torch.utils.data.DataLoader(train, batch_size=32, num_workers=2)\n```\n\n",
        input.hands.first().map_or("HAND", String::as_str)
    );
    s.push_str("The shards are plain Parquet (pyarrow, polars, DuckDB read them as they are); `mcap/` holds a Foxglove view of each scene shard. `manifest.json` lists every file with its rows and sha256; `synth validate DIR` checks them.\n\n");
    s.push_str("## Settings\n\nThe whole run's settings are `manifest.json`'s `settings`; the main ones:\n\n```json\n");
    let pick = |path: &[&str]| {
        let mut v = &input.settings;
        for p in path {
            v = &v[*p];
        }
        v.clone()
    };
    let main = serde_json::json!({
        "seed": input.seed,
        "hands": input.hands,
        "objects": pick(&["db", "categories"]),
        "per_category": pick(&["db", "per_category"]),
        "user_dirs": pick(&["db", "user_dirs"]),
        "cloud_points": pick(&["db", "cloud_points"]),
        "scenes": pick(&["spec", "scenes"]),
        "grasps_per_object": pick(&["grasps_per_object"]),
        "iterations": pick(&["synth", "iterations"]),
        "attempts": pick(&["synth", "attempts"]),
    });
    s.push_str(&serde_json::to_string_pretty(&main)?);
    s.push_str("\n```\n\n## Licence\n\n");
    if input.user_meshes {
        s.push_str("The farm's output is MIT OR Apache-2.0. This dataset was made from user meshes: each object's licence is that of its source file (`objects.source`).\n\n");
    } else {
        s.push_str("MIT OR Apache-2.0, like dexfarm: the objects are its built-in procedural ones and the hands its built-in models.\n\n");
    }
    s.push_str("## Schema\n\n");
    let schema = super::schema::markdown();
    // the tables of the generated schema, one heading level down
    let body = schema.split_once("\n## ").map_or("", |(_, b)| b);
    s.push_str("### ");
    s.push_str(&body.replace("\n## ", "\n### "));
    Ok(s)
}
