//! The built-in hands, embedded in the binary (the same files live in `hands/`).
//!
//! - `dlr_hit2`: DLR/HIT Hand II, five identical fingers, 20 joints, 15 DOF (distal = medial, 1:1).
//! - `leap`: LEAP hand, four fingers, 16 joints, 16 DOF.

use std::path::{Path, PathBuf};

use super::{HandError, HandModel};

/// Name, sidecar text and URDF text of each built-in hand.
pub const BUILTIN: [(&str, &str, &str); 2] = [
    (
        "dlr_hit2",
        include_str!("../../hands/dlr_hit2/dlr_hit2.toml"),
        include_str!("../../hands/dlr_hit2/dlr_hit2.urdf"),
    ),
    (
        "leap",
        include_str!("../../hands/leap/leap.toml"),
        include_str!("../../hands/leap/leap.urdf"),
    ),
];

/// Names of the built-in hands.
pub fn names() -> Vec<&'static str> {
    BUILTIN.iter().map(|b| b.0).collect()
}

/// Load a built-in hand by name.
pub fn load(name: &str) -> Result<HandModel, HandError> {
    let (_, sc, urdf) = BUILTIN.iter().find(|b| b.0 == name).ok_or_else(|| {
        HandError::new(
            Path::new(name),
            "hand",
            format!(
                "no built-in hand named '{name}' (built-in: {})",
                names().join(", ")
            ),
        )
    })?;
    HandModel::from_texts(
        sc,
        &PathBuf::from(format!("builtin:{name}/{name}.toml")),
        urdf,
        &PathBuf::from(format!("builtin:{name}/{name}.urdf")),
    )
}

/// Resolve a `--hands` item: a built-in name, or a path to a sidecar `.toml`.
pub fn resolve(spec: &str) -> Result<HandModel, HandError> {
    if BUILTIN.iter().any(|b| b.0 == spec) {
        return load(spec);
    }
    let p = Path::new(spec);
    if p.exists() {
        return HandModel::load(p);
    }
    Err(HandError::new(
        p,
        "hand",
        format!(
            "not a built-in hand ({}) and no such sidecar file",
            names().join(", ")
        ),
    ))
}
