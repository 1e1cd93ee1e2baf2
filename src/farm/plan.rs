//! The job plan: the database entries in discovery order, cut into object and scene units, and
//! the grasp id of each (object, hand, grasp).

use super::FarmSettings;
use crate::assets::object_db::{discover, ItemFailure, ObjectEntry, PreparedObject};

/// The job plan: database entries and unit counts.
pub struct Plan {
    /// Database entries in discovery order.
    pub entries: Vec<ObjectEntry>,
    /// Discovery failures (unrecognised folders).
    pub discovery_failures: Vec<ItemFailure>,
    /// Object units.
    pub object_units: u32,
    /// Scene units.
    pub scene_units: u32,
}

/// Plan a run.
pub fn plan(settings: &FarmSettings) -> Plan {
    let (entries, discovery_failures) = discover(&settings.db);
    let per = settings.spec.output.objects_per_shard.max(1) as usize;
    let object_units = entries.len().div_ceil(per) as u32;
    let scene_units = (settings.spec.scenes.div_ceil(settings.spec.output.scenes_per_shard.max(1) as u64)) as u32;
    Plan { entries, discovery_failures, object_units, scene_units }
}

/// The grasp id of grasp `g` of an object and a hand: the first 8 bytes of
/// sha256(object name, content key, hand name, `g`), top bit cleared (so it fits a signed
/// 64-bit integer too). It depends on the object's identity, not on its place in the discovery
/// order: adding or removing other objects (or hands) changes no id. `validate` checks that
/// the ids of a dataset are unique.
pub fn grasp_id(object: &PreparedObject, hand: &str, g: u32) -> u64 {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for part in [object.entry.name.as_bytes(), object.key.as_bytes(), hand.as_bytes()] {
        h.update((part.len() as u64).to_le_bytes());
        h.update(part);
    }
    h.update(g.to_le_bytes());
    let d = h.finalize();
    u64::from_le_bytes(std::array::from_fn(|k| d[k])) & (u64::MAX >> 1)
}
