//! The job plan: the database entries in discovery order, cut into object and scene units, and
//! the grasp id of each (object, hand, grasp).

use super::FarmSettings;
use crate::assets::object_db::{discover, ItemFailure, ObjectEntry};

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

/// The grasp id of grasp `g` of (object index, hand index).
pub fn grasp_id(object_index: u32, hand: usize, hands: usize, per_object: u32, g: u32) -> u64 {
    (u64::from(object_index) * hands as u64 + hand as u64) * u64::from(per_object) + u64::from(g)
}
