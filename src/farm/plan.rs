//! The job plan: the database entries in discovery order, cut into object units by the objects'
//! split and names, the scene units by the scenes' split, the key each unit is made under, and
//! the grasp id of each (object, hand, grasp).
//!
//! # Units by identity
//! The entries are first grouped by their side of the dataset's two splits
//! ([`crate::io::split::unit_group`]: train / validation / test of the default split and of the
//! category split, both from the object's name and category alone), so every unit's files hold
//! one side of each and the dataset card can list a split's files. Within a group, an object
//! unit is a run of consecutive entries (discovery order) that starts at an entry whose name
//! hashes to 0 modulo `output.objects_per_shard` (or at the group's first entry): its members
//! depend on the names alone, its id is the name of its first object, and its key covers the
//! settings, the hands, the build and the files of its own objects
//! ([`FarmSettings::object_unit_key`]). An object added to (or removed from) the database changes
//! the one unit it lands in (which may split in two); every other unit keeps its id, its key and
//! so its files. Units hold `objects_per_shard` objects on average (a geometric spread: about one
//! in seven holds more than twice as many). Scene units are `output.scenes_per_shard` scenes of
//! one side of the default scene split, in scene order.

use std::ops::Range;

use super::FarmSettings;
use crate::assets::object_db::{ItemFailure, ObjectEntry, PreparedObject, discover};
use crate::io::split::{DatasetSplit, unit_group};

/// One unit of the plan.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Unit {
    /// `objects` or `scenes`.
    pub kind: &'static str,
    /// Its id in file and record names: the first object's name, or the scene unit's index as
    /// five digits.
    pub id: String,
    /// The items it covers, ascending: indices into [`Plan::entries`], or scene indices.
    pub items: Vec<usize>,
    /// The key it must be made under.
    pub key: String,
}

/// The job plan: database entries and units.
pub struct Plan {
    /// Database entries in discovery order.
    pub entries: Vec<ObjectEntry>,
    /// Discovery failures (unrecognised folders).
    pub discovery_failures: Vec<ItemFailure>,
    /// Object units: by split group, then in discovery order.
    pub object_units: Vec<Unit>,
    /// Scene units: by split (train, validation, test), then in scene order.
    pub scene_units: Vec<Unit>,
}

/// Plan a run.
pub fn plan(settings: &FarmSettings) -> Plan {
    let (entries, discovery_failures) = discover(&settings.db);
    let per = settings.output.objects_per_shard.max(1) as usize;
    let folder = settings.folder_key();
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (i, e) in entries.iter().enumerate() {
        groups
            .entry(unit_group(&e.name, &e.category))
            .or_default()
            .push(i);
    }
    let mut object_units = Vec::new();
    for members in groups.values() {
        let names: Vec<&str> = members.iter().map(|&i| entries[i].name.as_str()).collect();
        for r in cut_by_name(&names, per) {
            object_units.push(Unit {
                kind: "objects",
                id: names[r.start].to_string(),
                key: settings.object_unit_key(&folder, &names[r.clone()]),
                items: members[r].to_vec(),
            });
        }
    }
    let sper = settings.output.scenes_per_shard.max(1) as usize;
    let split = DatasetSplit::default();
    let mut by_split = [Vec::new(), Vec::new(), Vec::new()];
    for i in 0..settings.spec.scenes as usize {
        by_split[split.scene(i as u64) as usize].push(i);
    }
    let key = settings.run_key();
    let scene_units = by_split
        .iter()
        .flat_map(|s| s.chunks(sper))
        .enumerate()
        .map(|(u, items)| Unit {
            kind: "scenes",
            id: format!("{u:05}"),
            items: items.to_vec(),
            key: key.clone(),
        })
        .collect();
    Plan {
        entries,
        discovery_failures,
        object_units,
        scene_units,
    }
}

/// Cut `names` (in order) into runs: a run starts at the first name and at every name whose
/// hash ([`name_hash`]) is 0 modulo `per`.
pub fn cut_by_name(names: &[&str], per: usize) -> Vec<Range<usize>> {
    let mut runs: Vec<Range<usize>> = Vec::new();
    for (i, n) in names.iter().enumerate() {
        match runs.last_mut() {
            Some(r) if !name_hash(n).is_multiple_of(per.max(1) as u64) => r.end = i + 1,
            _ => runs.push(i..i + 1),
        }
    }
    runs
}

/// The first 8 bytes (little-endian) of sha256 of a name.
fn name_hash(name: &str) -> u64 {
    use sha2::{Digest, Sha256};
    let d = Sha256::digest(name.as_bytes());
    u64::from_le_bytes(std::array::from_fn(|k| d[k]))
}

/// The grasp id of grasp `g` of an object and a hand: the first 8 bytes of
/// sha256(object name, content key, hand name, `g`), top bit cleared (so it fits a signed
/// 64-bit integer too). It depends on the object's identity, not on its place in the discovery
/// order: adding or removing other objects (or hands) changes no id. `validate` checks that
/// the ids of a dataset are unique.
pub fn grasp_id(object: &PreparedObject, hand: &str, g: u32) -> u64 {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for part in [
        object.entry.name.as_bytes(),
        object.key.as_bytes(),
        hand.as_bytes(),
    ] {
        h.update((part.len() as u64).to_le_bytes());
        h.update(part);
    }
    h.update(g.to_le_bytes());
    let d = h.finalize();
    u64::from_le_bytes(std::array::from_fn(|k| d[k])) & (u64::MAX >> 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Units as (id, members).
    fn units(names: &[String], per: usize) -> Vec<(String, Vec<String>)> {
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        cut_by_name(&refs, per)
            .into_iter()
            .map(|r| (names[r.start].clone(), names[r].to_vec()))
            .collect()
    }

    #[test]
    fn adding_a_name_changes_only_the_unit_it_lands_in() {
        for per in [1usize, 4, 8] {
            let all: Vec<String> = (0..400).map(|i| format!("obj_{i:04}")).collect();
            let mut sizes = Vec::new();
            for skip in (0..400).step_by(7) {
                let before: Vec<String> = all
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i != skip)
                    .map(|(_, n)| n.clone())
                    .collect();
                let (a, b) = (units(&before, per), units(&all, per));
                let gone: Vec<_> = a.iter().filter(|u| !b.contains(u)).collect();
                let new: Vec<_> = b.iter().filter(|u| !a.contains(u)).collect();
                assert!(
                    gone.len() <= 1,
                    "per {per}, adding {}: {} units changed",
                    all[skip],
                    gone.len()
                );
                assert!(
                    new.len() <= 2 && new.iter().any(|u| u.1.contains(&all[skip])),
                    "per {per}, adding {}: {new:?}",
                    all[skip]
                );
                // every name in exactly one unit, in order
                assert_eq!(b.iter().flat_map(|u| u.1.clone()).collect::<Vec<_>>(), all);
                sizes.push(b.len());
            }
            // about per names a unit
            let mean = 400.0 / (sizes.iter().sum::<usize>() as f64 / sizes.len() as f64);
            assert!(
                (mean - per as f64).abs() <= 0.35 * per as f64 + 0.01,
                "per {per}: mean unit size {mean}"
            );
        }
    }
}
