//! The hand sidecar: a small TOML file beside the URDF that gives the semantics the URDF lacks.
//!
//! ```toml
//! name = "dlr_hit2"                  # hand name used in datasets and on the CLI
//! urdf = "dlr_hit2.urdf"             # relative to the sidecar
//! palm_link = "palm"
//! approach = [1.0, 0.0, 0.0]         # palm normal (approach direction), wrist frame, unit
//! surface_points = 2048              # hand surface points over all links (default 2048)
//! contacts_per_link = 6              # default contact candidates per contact link
//!
//! [open_pose]                        # actuated joint → rad (m for prismatic); missing = 0,
//! index_mcp = 0.2                    # clamped into the limits
//!
//! [[fingers]]
//! role = "thumb"                     # thumb | index | middle | ring | little
//! links = ["thumb_base", "thumb_proximal", "thumb_medial", "thumb_distal"]
//! contact_links = ["thumb_proximal", "thumb_medial", "thumb_distal"]
//! tip_link = "thumb_distal"
//! tip_point = [0.0, 0.025, 0.0]      # fingertip reference point, tip_link frame, m
//! palmar = [1.0, 0.0, 0.0]           # optional: palmar direction, wrist frame, at zero pose;
//!                                    # default: the direction each contact link moves when its
//!                                    # own joint flexes positively (where that joint cannot tell,
//!                                    # e.g. a knuckle behind an abduction joint: the next joint
//!                                    # of the finger that does)
//! [[fingers.contacts]]               # optional: explicit candidates instead of generated ones
//! link = "thumb_distal"
//! points = [[0.0, 0.02, 0.0105]]     # link frame, m
//! ```
//!
//! Unknown keys are errors (a typo must not be silently ignored).

use serde::Deserialize;

/// Canonical finger roles and their semantic classes (`0` is "none").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FingerRole {
    /// class 1
    Thumb,
    /// class 2
    Index,
    /// class 3
    Middle,
    /// class 4
    Ring,
    /// class 5
    Little,
}

impl FingerRole {
    /// Semantic class of the role: thumb 1, index 2, middle 3, ring 4, little 5 (0 = none).
    pub fn class(self) -> u8 {
        match self {
            FingerRole::Thumb => 1,
            FingerRole::Index => 2,
            FingerRole::Middle => 3,
            FingerRole::Ring => 4,
            FingerRole::Little => 5,
        }
    }
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            FingerRole::Thumb => "thumb",
            FingerRole::Index => "index",
            FingerRole::Middle => "middle",
            FingerRole::Ring => "ring",
            FingerRole::Little => "little",
        }
    }
}

/// Names of the semantic classes by class number.
pub const CLASS_NAMES: [&str; 6] = ["none", "thumb", "index", "middle", "ring", "little"];

/// Explicit contact candidates on one link.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// Link name.
    pub link: String,
    /// Points in the link frame, m.
    pub points: Vec<[f64; 3]>,
}

/// One finger of the sidecar.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FingerSpec {
    /// Canonical role.
    pub role: FingerRole,
    /// All links of the finger (they get the finger's class).
    pub links: Vec<String>,
    /// Links that carry contact candidates (default: the `links` that have collision geometry;
    /// a link named here without any is an error).
    #[serde(default)]
    pub contact_links: Option<Vec<String>>,
    /// Link of the fingertip.
    pub tip_link: String,
    /// Fingertip reference point in `tip_link`'s frame, m.
    pub tip_point: [f64; 3],
    /// Palmar direction in the wrist frame at the zero pose (optional).
    #[serde(default)]
    pub palmar: Option<[f64; 3]>,
    /// Contact candidates per contact link (default: the hand's `contacts_per_link`).
    #[serde(default)]
    pub contacts_per_link: Option<usize>,
    /// Explicit candidates (replace the generated ones on those links).
    #[serde(default)]
    pub contacts: Vec<ContactSpec>,
}

/// The sidecar file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// Hand name.
    pub name: String,
    /// URDF path, relative to the sidecar.
    pub urdf: String,
    /// Palm link name.
    pub palm_link: String,
    /// Approach direction (palm normal), wrist frame.
    pub approach: [f64; 3],
    /// Hand surface points over all links (default: 2048).
    #[serde(default = "default_surface_points")]
    pub surface_points: usize,
    /// Contact candidates per contact link (default: 6).
    #[serde(default = "default_contacts_per_link")]
    pub contacts_per_link: usize,
    /// Open pose: actuated joint name → position.
    #[serde(default)]
    pub open_pose: std::collections::BTreeMap<String, f64>,
    /// The most torque (N m; N for a prismatic joint) a joint's drive exerts where the URDF gives
    /// no `<limit effort>` (default: Q1's `execution.default_effort`).
    #[serde(default)]
    pub default_effort: Option<f64>,
    /// Fingers.
    pub fingers: Vec<FingerSpec>,
}

fn default_surface_points() -> usize {
    2048
}
fn default_contacts_per_link() -> usize {
    6
}
