//! The inspect commands: `synth hands list|show` and `synth objects list|show`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};

use super::args::DbArgs;
use super::progress::Progress;
use crate::assets::object_db::{ObjectSet, PreparedObject, discover, prepare_all};
use crate::farm::Progress as _;
use crate::geometry::mesh::Part;
use crate::hand::{CLASS_NAMES, HandModel, JointKind, builtin};

fn load_set(db: &DbArgs, seed: u64, out: &Path, quiet: bool) -> Result<ObjectSet> {
    db.install_threads();
    let settings = db.settings(seed)?;
    let (entries, _) = discover(&settings);
    let progress = Progress::new(quiet);
    progress.start("objects", entries.len() as u64);
    let cache = db.cache(out);
    let set = prepare_all(&settings, cache.as_ref(), &|| progress.tick(false));
    progress.finish();
    Ok(set)
}

pub(super) fn hands_list() -> Result<ExitCode> {
    println!("{:<10} {:>4} {:>7}  fingers (class)", "hand", "DOF", "joints");
    for name in builtin::names() {
        let h = builtin::load(name).with_context(|| format!("loading built-in hand {name}"))?;
        let fingers: Vec<String> = h
            .fingers
            .iter()
            .map(|f| format!("{} ({})", f.role.name(), f.role.class()))
            .collect();
        println!(
            "{:<10} {:>4} {:>7}  {}",
            h.name,
            h.dof(),
            h.tree.joints.len(),
            fingers.join(", ")
        );
    }
    println!("\nA user hand is a URDF plus a sidecar .toml: `synth hands show path/to/hand.toml`.");
    Ok(ExitCode::SUCCESS)
}

pub(super) fn hands_show(spec: &str, json: bool) -> Result<ExitCode> {
    let h = builtin::resolve(spec)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&hand_json(&h))?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "hand {}  (sidecar {}, URDF {})",
        h.name,
        h.sidecar_path.display(),
        h.urdf_path.display()
    );
    println!(
        "DOF {} (actuated joints), {} joints, {} links",
        h.dof(),
        h.tree.joints.len(),
        h.tree.links.len()
    );
    println!(
        "palm link {}; approach (palm normal, wrist frame) [{:.3}, {:.3}, {:.3}]",
        h.tree.links[h.palm_link].name, h.approach_wrist.x, h.approach_wrist.y, h.approach_wrist.z
    );
    println!(
        "\n{:>3} {:<14} {:<10} {:<18} {:<18} {:>9} {:>9} {:>8}  {:<12} finger",
        "#", "joint", "type", "parent", "child", "lower", "upper", "open", "drive"
    );
    for j in &h.tree.joints {
        let kind = match j.kind {
            JointKind::Fixed => "fixed",
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
        };
        let (act, drive) = match j.drive {
            None => (String::from("-"), String::from("-")),
            Some((a, m, o)) => {
                let is_own = h.tree.actuated[a] == h.tree.joint_index(&j.name).unwrap_or(usize::MAX);
                (
                    a.to_string(),
                    if is_own {
                        "actuated".into()
                    } else {
                        format!("{m}·{}+{o}", h.tree.joints[h.tree.actuated[a]].name)
                    },
                )
            }
        };
        let unit = if j.kind == JointKind::Prismatic {
            "m"
        } else {
            "rad"
        };
        let open = j.drive.map(|(a, m, o)| m * h.open_pose[a] + o).unwrap_or(0.0);
        println!(
            "{:>3} {:<14} {:<10} {:<18} {:<18} {:>9.4} {:>9.4} {:>8.3}  {:<12} {}  [{unit}]",
            act,
            j.name,
            kind,
            h.tree.links[j.parent].name,
            h.tree.links[j.child].name,
            j.lower,
            j.upper,
            open,
            drive,
            CLASS_NAMES[h.link_class[j.child] as usize]
        );
    }
    println!("\nfingers:");
    let fk = h.forward(&h.open_pose);
    for (f, (_, tip)) in h.fingers.iter().zip(h.fingertips(&fk)) {
        let links: Vec<&str> = f.links.iter().map(|&l| h.tree.links[l].name.as_str()).collect();
        let n_cand = h
            .contact_candidates
            .iter()
            .filter(|c| c.class == f.role.class())
            .count();
        println!(
            "  {:<7} class {}  links [{}]  tip {} @ ({:.4}, {:.4}, {:.4})  tip at open pose (wrist) ({:.4}, {:.4}, {:.4}) m  {} contact candidates",
            f.role.name(),
            f.role.class(),
            links.join(", "),
            h.tree.links[f.tip_link].name,
            f.tip_point.x,
            f.tip_point.y,
            f.tip_point.z,
            tip.x,
            tip.y,
            tip.z,
            n_cand
        );
    }
    let palm_pts = h.surface_points.iter().filter(|p| p.palm).count();
    println!(
        "\nsurface points: {} ({} on the palm); contact candidates: {}",
        h.surface_points.len(),
        palm_pts,
        h.contact_candidates.len()
    );
    Ok(ExitCode::SUCCESS)
}

fn hand_json(h: &HandModel) -> serde_json::Value {
    serde_json::json!({
        "name": h.name,
        "dof": h.dof(),
        "joint_names": h.joint_names(),
        "limits_rad": h.tree.limits(),
        "open_pose_rad": h.open_pose,
        "palm_link": h.tree.links[h.palm_link].name,
        "approach_wrist": [h.approach_wrist.x, h.approach_wrist.y, h.approach_wrist.z],
        "fingers": h.fingers.iter().map(|f| serde_json::json!({
            "role": f.role.name(), "class": f.role.class(),
            "links": f.links.iter().map(|&l| h.tree.links[l].name.clone()).collect::<Vec<_>>(),
            "tip_link": h.tree.links[f.tip_link].name, "tip_point": [f.tip_point.x, f.tip_point.y, f.tip_point.z],
        })).collect::<Vec<_>>(),
        "surface_points": h.surface_points.len(),
        "contact_candidates": h.contact_candidates.len(),
    })
}

fn object_row(o: &PreparedObject) -> serde_json::Value {
    let e = o.aabb.extents();
    serde_json::json!({
        "name": o.entry.name, "category": o.entry.category, "source": o.entry.source_description(),
        "triangles": o.mesh.triangles.len(), "watertight": o.watertight, "convex_parts": o.convex_parts.len(),
        "mass_kg": o.mass.mass_kg, "extents_m": [e.x, e.y, e.z], "key": o.key,
    })
}

pub(super) fn objects_list(db: &DbArgs, seed: u64, json: bool) -> Result<ExitCode> {
    let set = load_set(db, seed, Path::new("output"), json)?;
    if json {
        let v = serde_json::json!({
            "objects": set.objects.iter().map(|o| object_row(o)).collect::<Vec<_>>(),
            "failures": set.failures,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{:<24} {:<13} {:>6} {:>5} {:>6} {:>8}  {:<20}",
            "object", "category", "tris", "water", "parts", "mass g", "extents cm"
        );
        for o in &set.objects {
            let e = o.aabb.extents() * 100.0;
            println!(
                "{:<24} {:<13} {:>6} {:>5} {:>6} {:>8.1}  {:.1} × {:.1} × {:.1}",
                o.entry.name,
                o.entry.category,
                o.mesh.triangles.len(),
                if o.watertight { "yes" } else { "no" },
                o.convex_parts.len(),
                o.mass.mass_kg * 1000.0,
                e.x,
                e.y,
                e.z
            );
        }
        let mut counts = std::collections::BTreeMap::<&str, usize>::new();
        for o in &set.objects {
            *counts.entry(o.entry.category.as_str()).or_default() += 1;
        }
        println!("\n{} objects ({} from cache):", set.objects.len(), set.cache_hits);
        for (c, n) in counts {
            println!("  {c:<14} {n}");
        }
        print_failures(&set);
    }
    Ok(if set.failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

fn print_failures(set: &ObjectSet) {
    if set.failures.is_empty() {
        println!("failures: none");
    } else {
        println!("failures: {}", set.failures.len());
        for f in &set.failures {
            println!("  [{}] {}: {}", f.stage, f.item, f.reason);
        }
    }
}

pub(super) fn objects_show(name: &str, db: &DbArgs, seed: u64, export: Option<&Path>) -> Result<ExitCode> {
    db.install_threads();
    let settings = db.settings(seed)?;
    let (entries, _) = discover(&settings);
    let e = entries
        .iter()
        .find(|e| e.name == name)
        .with_context(|| format!("no object named '{name}' (see `synth objects list`)"))?;
    let cache = db.cache(Path::new("output"));
    let (o, _) = crate::assets::object_db::prepare_cached(e, &settings, cache.as_ref())?;
    println!("{}", serde_json::to_string_pretty(&object_row(&o))?);
    println!("topology: {:?}; repairs: {:?}", o.topology, o.repairs);
    println!(
        "centre of mass (object frame, m): ({:.4}, {:.4}, {:.4}); volume {:.3e} m³",
        o.mass.com.x, o.mass.com.y, o.mass.com.z, o.mass.volume_m3
    );
    let mut parts = std::collections::BTreeMap::<&str, usize>::new();
    for p in &o.cloud.parts {
        *parts.entry(p.name()).or_default() += 1;
    }
    println!(
        "canonical cloud: {} points; by part: {parts:?}",
        o.cloud.points.len()
    );
    if let Some(dir) = export {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let p = dir.join(format!("{}.obj", o.entry.name));
        o.mesh
            .write_obj(&p)
            .with_context(|| format!("writing {}", p.display()))?;
        let mut parts_mesh = crate::geometry::mesh::Mesh::default();
        for c in &o.convex_parts {
            parts_mesh.append(&crate::geometry::mesh::Mesh::new(
                c.vertices.clone(),
                c.triangles.clone(),
                Part::Unknown,
            ));
        }
        let q = dir.join(format!("{}_convex.obj", o.entry.name));
        parts_mesh
            .write_obj(&q)
            .with_context(|| format!("writing {}", q.display()))?;
        println!("wrote {} and {}", p.display(), q.display());
    }
    Ok(ExitCode::SUCCESS)
}
