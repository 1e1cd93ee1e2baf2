//! The train / validation / test split of objects and scenes: one definition for the dataset's
//! `split` columns (issue #48) and for the learning crate (`dexfarm-learn` re-exports it), so a
//! Python trainer reading the columns and `infer eval` leave out the same objects bit for bit.
//!
//! **Concepts.** An object is a **test** one when its category is one of
//! [`TestSplit::categories`] (the category split: whole categories never seen in training) or
//! when its id hashes below [`TestSplit::fraction`] under a fixed tag (the instance split); a
//! scene is a test one when `scene:ID` hashes below [`TestSplit::scene_fraction`]. These draws
//! do not depend on any seed, so every model of every run with the same split leaves out the
//! same objects and scenes. Of the others, **validation** takes `val_fraction` of the ids, drawn
//! from (seed, id); the rest is **training**. Nothing depends on the dataset's order or size.
//!
//! The dataset's columns ([`DatasetSplit::default`]) are the learning crate's defaults: test
//! fraction 0.2 of the objects and of the scenes, no test categories, validation 0.2 under seed
//! 0 (scenes under the evaluator's seed tag). Its `category_split` column is
//! [`DatasetSplit::category`]: the built-in categories [`CATEGORY_TEST`] are the test ones
//! (shapes whose relatives are trained on: a cup beside cans and mugs, a spray bottle beside
//! bottles, a screwdriver beside hammers), the instance draw is off. A trainer that wants
//! another split computes it with the same functions.
//!
//! The farm cuts its object and scene units by these two splits ([`unit_group`]), so every
//! shard holds one side of each and a dataset card can name the files of a split.

use crate::rng::{fnv1a64, mix64};

/// Which side of the split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Split {
    /// Training objects (or scenes).
    Train,
    /// Validation objects (or scenes).
    Val,
    /// Test objects ([`TestSplit`]): never trained or validated on; the success table is
    /// reported on them only.
    Test,
}

impl Split {
    /// The name in the dataset's `split` columns: `train`, `validation` or `test` (Hugging
    /// Face's split names).
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "validation",
            Split::Test => "test",
        }
    }

    /// The split a `split` column's value names.
    pub fn from_name(name: &str) -> Option<Self> {
        [Split::Train, Split::Val, Split::Test]
            .into_iter()
            .find(|s| s.name() == name)
    }
}

/// The test split, fixed before any further design work (issue #30, session 28); see the
/// module's documentation. A learning run records the split it was trained with; the
/// evaluation refuses models trained with another.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TestSplit {
    /// Fraction of the object ids that are test ones (default: `0.2`; `0` with `categories`: a
    /// pure category split).
    pub fraction: f64,
    /// Fraction of the scene ids that are test ones (default: `0.2`).
    #[serde(default = "default_test_fraction")]
    pub scene_fraction: f64,
    /// Categories whose every object is a test one (default: none).
    #[serde(default)]
    pub categories: Vec<String>,
}

fn default_test_fraction() -> f64 {
    0.2
}

impl Default for TestSplit {
    fn default() -> Self {
        Self {
            fraction: default_test_fraction(),
            scene_fraction: default_test_fraction(),
            categories: Vec::new(),
        }
    }
}

const TEST_TAG: u64 = 0x5445_5354_0000_0001;
const SPLIT_TAG: u64 = 0x5350_4c49_5400_0001;
/// The evaluator's tag ("GPD++"), under which scenes are drawn for validation.
const SCENE_VAL_TAG: u64 = 0x0047_5044_2b2b;

/// A hash as a number in [0, 1).
fn unit_interval(h: u64) -> f64 {
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// The fixed draw of an id for the test split, in [0, 1).
fn test_draw(id: &str) -> f64 {
    unit_interval(mix64(TEST_TAG ^ fnv1a64(id.as_bytes())))
}

impl TestSplit {
    /// No test split: what a learning run config made before it reads as.
    pub fn none() -> Self {
        Self {
            fraction: 0.0,
            scene_fraction: 0.0,
            categories: Vec::new(),
        }
    }

    /// The split of command-line options (each `None` keeps the default; `categories` comma
    /// separated), checked.
    ///
    /// # Errors
    /// A fraction outside [0, 1) or an empty category name, naming the option.
    pub fn from_options(
        fraction: Option<f64>,
        scene_fraction: Option<f64>,
        categories: Option<&str>,
    ) -> anyhow::Result<Self> {
        let d = Self::default();
        let t = Self {
            fraction: fraction.unwrap_or(d.fraction),
            scene_fraction: scene_fraction.unwrap_or(d.scene_fraction),
            categories: categories
                .map(|c| c.split(',').map(|x| x.trim().to_string()).collect())
                .unwrap_or_default(),
        };
        for (name, v) in [
            ("--test-fraction", t.fraction),
            ("--test-scene-fraction", t.scene_fraction),
        ] {
            anyhow::ensure!((0.0..1.0).contains(&v), "{name}: {v} is not a fraction in [0, 1)");
        }
        anyhow::ensure!(
            t.categories.iter().all(|c| !c.is_empty()),
            "--test-categories: an empty category name in {:?}",
            categories.unwrap_or_default()
        );
        Ok(t)
    }

    /// Check that every category of the split is one of the dataset's (`known`), so a typo does
    /// not silently leave nothing out.
    ///
    /// # Errors
    /// The first unknown category, with the dataset's categories and its folder.
    pub fn check_categories<'a>(
        &self,
        known: impl IntoIterator<Item = &'a str>,
        dataset: &std::path::Path,
    ) -> anyhow::Result<()> {
        let known: std::collections::BTreeSet<&str> = known.into_iter().collect();
        for c in &self.categories {
            anyhow::ensure!(
                known.contains(c.as_str()),
                "test split: category `{c}` is not a category of {} (it has: {})",
                dataset.display(),
                known.iter().copied().collect::<Vec<_>>().join(", ")
            );
        }
        Ok(())
    }

    /// Whether an object (its id and category) is a test one.
    pub fn holds(&self, object_id: &str, category: &str) -> bool {
        self.categories.iter().any(|c| c == category) || test_draw(object_id) < self.fraction
    }

    /// Whether a scene is a test one.
    pub fn holds_scene(&self, scene_id: u64) -> bool {
        test_draw(&format!("scene:{scene_id}")) < self.scene_fraction
    }
}

/// The split of an object (its id and category) under a seed: [`Split::Test`] when `test` holds
/// it, else validation for `val_fraction` of the ids (drawn from the seed), else training.
pub fn split_of(seed: u64, object_id: &str, category: &str, val_fraction: f64, test: &TestSplit) -> Split {
    if test.holds(object_id, category) {
        return Split::Test;
    }
    val_or_train(seed, object_id, val_fraction)
}

/// Validation for `val_fraction` of the ids (drawn from the seed and the id), else training.
pub fn val_or_train(seed: u64, id: &str, val_fraction: f64) -> Split {
    let u = unit_interval(mix64(mix64(seed ^ SPLIT_TAG) ^ fnv1a64(id.as_bytes())));
    if u < val_fraction {
        Split::Val
    } else {
        Split::Train
    }
}

/// The split of a scene under the evaluator's seed: [`Split::Test`] when `test` holds it, else
/// validation for `val_fraction` of the scenes, else training.
pub fn scene_split(seed: u64, scene_id: u64, val_fraction: f64, test: &TestSplit) -> Split {
    if test.holds_scene(scene_id) {
        return Split::Test;
    }
    val_or_train(seed ^ SCENE_VAL_TAG, &format!("scene:{scene_id}"), val_fraction)
}

/// The test categories of the category split ([`DatasetSplit::category`]): built-in category
/// names; a database without them (user meshes) has no category test objects.
pub const CATEGORY_TEST: [&str; 3] = ["cup", "spray_bottle", "screwdriver"];

/// The group an object's unit belongs to: its side of the default split and of the category
/// split, as a number that orders train, validation, test (default split first).
pub fn unit_group(object_id: &str, category: &str) -> usize {
    let d = DatasetSplit::default().object(object_id, category) as usize;
    let c = DatasetSplit::category().object(object_id, category) as usize;
    3 * d + c
}

/// The split the dataset's `split` columns give: the learning crate's defaults.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DatasetSplit {
    /// The seed of the validation draw (default: 0, `train`'s default seed).
    pub seed: u64,
    /// Fraction of the non-test objects and scenes for validation (default: 0.2).
    pub val_fraction: f64,
    /// The test split (default: [`TestSplit::default`]).
    pub test: TestSplit,
}

impl Default for DatasetSplit {
    fn default() -> Self {
        Self {
            seed: 0,
            val_fraction: 0.2,
            test: TestSplit::default(),
        }
    }
}

impl DatasetSplit {
    /// The category split of the dataset's `category_split` column: whole categories
    /// ([`CATEGORY_TEST`]) are the test objects, validation as in the default split.
    pub fn category() -> Self {
        Self {
            test: TestSplit {
                fraction: 0.0,
                categories: CATEGORY_TEST.iter().map(|c| c.to_string()).collect(),
                ..TestSplit::default()
            },
            ..Self::default()
        }
    }

    /// An object's side.
    pub fn object(&self, object_id: &str, category: &str) -> Split {
        split_of(self.seed, object_id, category, self.val_fraction, &self.test)
    }

    /// A scene's side.
    pub fn scene(&self, scene_id: u64) -> Split {
        scene_split(self.seed, scene_id, self.val_fraction, &self.test)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_the_default_split_has_every_side_in_about_its_share() {
        for s in [Split::Train, Split::Val, Split::Test] {
            assert_eq!(Split::from_name(s.name()), Some(s));
        }
        assert_eq!(Split::from_name("valid"), None);
        let d = DatasetSplit::default();
        let mut n = [0usize; 3];
        for i in 0..4000 {
            n[d.object(&format!("obj_{i:04}"), "mug") as usize] += 1;
        }
        // test 0.2, validation 0.2 of the rest (0.16), training 0.64
        let f = |k: usize| n[k] as f64 / 4000.0;
        assert!((f(2) - 0.2).abs() < 0.03, "{n:?}");
        assert!((f(1) - 0.16).abs() < 0.03, "{n:?}");
        let cat = DatasetSplit {
            test: TestSplit {
                fraction: 0.0,
                categories: vec!["mug".into()],
                ..TestSplit::default()
            },
            ..DatasetSplit::default()
        };
        assert_eq!(cat.object("obj_0001", "mug"), Split::Test);
        assert_ne!(cat.object("obj_0001", "box"), Split::Test);
        // the category split: whole built-in categories, nothing else
        let c = DatasetSplit::category();
        for name in CATEGORY_TEST {
            assert!(crate::assets::Category::from_name(name).is_some(), "{name}");
            assert_eq!(c.object("obj_0001", name), Split::Test);
        }
        assert!((0..400).all(|i| c.object(&format!("obj_{i:04}"), "mug") != Split::Test));
    }
}
