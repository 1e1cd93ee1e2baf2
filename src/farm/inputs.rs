//! What decides a run besides its settings (issue #32): the contents of the input files and the
//! build of the code. Both are part of [`super::FarmSettings`], so of the run key: editing a
//! user hand's sidecar, URDF or meshes, or building other sources, gives another folder key,
//! and resume and merge refuse the units made under the old one — [`explain_change`] says which
//! input changed. An object file is part of its unit's key only: an object may be added or
//! removed (its unit is made or dropped, the others are kept), but an edited object file is
//! refused too ([`edited`]).
//!
//! Built-in hands and procedural objects have no files: they are part of the build
//! ([`super::Versions::build`], a hash of `src/`, `hands/` and `Cargo.lock`: `build.rs`).

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::assets::loaders::urdf_referenced_files;
use crate::assets::object_db::{Layout, ObjectEntry, ObjectSource};
use crate::hand::HandModel;
use crate::io::columns::sha256_hex;

/// One input file and its content hash.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    /// What it is, e.g. `hand leap: sidecar`, `object mug_a: mesh`.
    pub role: String,
    /// The path as found.
    pub path: String,
    /// Hex sha256 of its bytes (`unreadable` when it could not be read).
    pub sha256: String,
}

fn file(role: String, path: &Path) -> InputFile {
    let sha256 = std::fs::read(path)
        .map(|b| sha256_hex(&b))
        .unwrap_or_else(|_| "unreadable".into());
    InputFile {
        role,
        path: path.display().to_string(),
        sha256,
    }
}

/// The kinds of file an object has (the `WHAT` of its role `object NAME: WHAT`).
const OBJECT_FILES: [&str; 3] = ["mesh", "urdf", "collision"];

/// Whether `role` is an object file's (`object NAME: WHAT`).
pub fn is_object_role(role: &str) -> bool {
    role.starts_with("object ")
        && OBJECT_FILES
            .iter()
            .any(|w| role.strip_suffix(w).is_some_and(|r| r.ends_with(": ")))
}

/// Whether `role` is a file of the object `name`.
pub fn is_role_of_object(role: &str, name: &str) -> bool {
    role.strip_prefix("object ")
        .and_then(|r| r.strip_prefix(name))
        .and_then(|r| r.strip_prefix(": "))
        .is_some_and(|w| OBJECT_FILES.contains(&w))
}

/// The input files of a run, in a fixed order: each user hand's sidecar, URDF and the files its
/// URDF names, then each user object's files in discovery order.
pub fn collect(hands: &[HandModel], entries: &[ObjectEntry]) -> Vec<InputFile> {
    let mut v = Vec::new();
    for h in hands {
        if h.sidecar_path.to_string_lossy().starts_with("builtin:") {
            continue;
        }
        v.push(InputFile {
            role: format!("hand {}: sidecar", h.name),
            path: h.sidecar_path.display().to_string(),
            sha256: sha256_hex(h.sidecar_text.as_bytes()),
        });
        v.push(InputFile {
            role: format!("hand {}: urdf", h.name),
            path: h.urdf_path.display().to_string(),
            sha256: sha256_hex(h.urdf_text.as_bytes()),
        });
        for m in urdf_referenced_files(&h.urdf_path) {
            v.push(file(format!("hand {}: mesh", h.name), &m));
        }
    }
    for e in entries {
        if let ObjectSource::File {
            path,
            collision,
            layout,
        } = &e.source
        {
            v.push(file(
                format!(
                    "object {}: {}",
                    e.name,
                    if *layout == Layout::Urdf { "urdf" } else { "mesh" }
                ),
                path,
            ));
            if let Some(c) = collision {
                v.push(file(format!("object {}: collision", e.name), c));
            }
            if *layout == Layout::Urdf {
                for m in urdf_referenced_files(path) {
                    v.push(file(format!("object {}: mesh", e.name), &m));
                }
            }
        }
    }
    v
}

/// The input files of settings as JSON (none when it has no readable list).
fn files(settings: &Value) -> Vec<InputFile> {
    serde_json::from_value(settings["inputs"].clone()).unwrap_or_default()
}

/// The input files of `new` (settings as JSON) that `old` has under the same path and role with
/// other contents: `PATH (ROLE)`.
pub fn edited(old: &Value, new: &Value) -> Vec<String> {
    let a = files(old);
    files(new)
        .into_iter()
        .filter(|f| {
            a.iter()
                .any(|o| o.path == f.path && o.role == f.role && o.sha256 != f.sha256)
        })
        .map(|f| format!("{} ({})", f.path, f.role))
        .collect()
}

/// The object files in one of `old` and `new` (settings as JSON) but not the other, as notes
/// for a resume: `PATH (ROLE) was added` or `… is no longer an input`.
pub fn objects_added_or_removed(old: &Value, new: &Value) -> Vec<String> {
    let (a, b) = (files(old), files(new));
    let has = |v: &[InputFile], f: &InputFile| v.iter().any(|o| o.path == f.path && o.role == f.role);
    let mut notes: Vec<String> = b
        .iter()
        .filter(|f| is_object_role(&f.role) && !has(&a, f))
        .map(|f| format!("{} ({}) was added", f.path, f.role))
        .collect();
    notes.extend(
        a.iter()
            .filter(|f| is_object_role(&f.role) && !has(&b, f))
            .map(|f| format!("{} ({}) is no longer an input", f.path, f.role)),
    );
    notes
}

/// Why two runs' settings (as JSON, `FarmSettings` of any build) have different keys, for a
/// refusal: the input files that changed, appeared or went, a change of build, then the
/// settings that differ (dotted keys). At most `max` reasons, then a count.
pub fn explain_change(old: &Value, new: &Value, max: usize) -> String {
    let mut why = Vec::new();
    let (a, b) = (files(old), files(new));
    for f in &b {
        match a.iter().find(|o| o.path == f.path && o.role == f.role) {
            Some(o) if o.sha256 != f.sha256 => {
                why.push(format!("{} ({}) changed since the run was made", f.path, f.role))
            }
            None => why.push(format!("{} ({}) was added", f.path, f.role)),
            _ => {}
        }
    }
    for o in &a {
        if !b.iter().any(|f| f.path == o.path && f.role == o.role) {
            why.push(format!("{} ({}) is no longer an input", o.path, o.role));
        }
    }
    if why.is_empty() && a != b {
        why.push("the object files come in another order".into());
    }
    let (ob, nb) = (&old["versions"]["build"], &new["versions"]["build"]);
    if ob != nb {
        why.push(format!(
            "the run was made by another build of dexfarm ({} ≠ {})",
            ob.as_str().unwrap_or("unrecorded"),
            nb.as_str().unwrap_or("?")
        ));
    }
    let mut keys = Vec::new();
    settings_diff(old, new, "", &mut keys);
    keys.retain(|k| !k.starts_with("inputs") && k != "versions.build");
    if !keys.is_empty() {
        why.push(format!("settings differ: {}", keys.join(", ")));
    }
    if why.is_empty() {
        why.push("the settings differ".into());
    }
    let n = why.len();
    if n > max {
        why.truncate(max);
        why.push(format!("and {} more", n - max));
    }
    why.join("; ")
}

/// Dotted keys at which two JSON values differ (objects recursed, anything else compared whole).
fn settings_diff(a: &Value, b: &Value, at: &str, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                settings_diff(
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                    &p,
                    out,
                );
            }
        }
        _ if a != b => out.push(at.to_string()),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_file_a_new_build_and_a_setting_are_named() {
        let f = |p: &str, h: &str| serde_json::json!({ "role": "hand x: sidecar", "path": p, "sha256": h });
        let old = serde_json::json!({ "seed": 0, "spec": { "scenes": 5 }, "versions": { "build": "0.1.0+aaa" }, "inputs": [f("hands/x.toml", "11"), f("gone.urdf", "22")] });
        let new = serde_json::json!({ "seed": 0, "spec": { "scenes": 6 }, "versions": { "build": "0.1.0+bbb" }, "inputs": [f("hands/x.toml", "12")] });
        let why = explain_change(&old, &new, 10);
        assert!(
            why.contains("hands/x.toml (hand x: sidecar) changed since the run was made"),
            "{why}"
        );
        assert!(
            why.contains("gone.urdf (hand x: sidecar) is no longer an input"),
            "{why}"
        );
        assert!(
            why.contains("another build of dexfarm (0.1.0+aaa ≠ 0.1.0+bbb)"),
            "{why}"
        );
        assert!(why.contains("settings differ: spec.scenes"), "{why}");
        assert_eq!(explain_change(&old, &old, 10), "the settings differ");
    }
}
