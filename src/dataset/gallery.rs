//! The report's gallery: rendered grasps and scenes, so a person sees what a label means.
//!
//! Per hand, up to [`PER_HAND`] grasps chosen without randomness from the dataset (ordered by
//! `grasp_id`, which is a hash: valid and invalid alternately, each time from the next
//! category), each drawn from two views: the object in grey with its contact semantic map Ω as
//! coloured points ([`CLASS_RGB`]: thumb red, index blue, middle green, ring purple, little
//! orange) and the hand's collision shapes at the grasp, its fingers in the same colours and the
//! palm in tan, half transparent so the contacts under the fingers show. View 1 looks along the
//! approach (over the back of the hand), view 2 from the side, so a finger through the object
//! or a palm far from it is plain. Per hand one scene: the table, the instances, the partial
//! cloud (dark points) and up to eight of the hand's grasps coloured by class as the MCAP view
//! colours them (red collision, orange negative, green positive).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use anyhow::{Context, Result};

use super::reader::{Dataset, ObjectGrasp};
use crate::geometry::mesh::{Mesh, Part};
use crate::hand::HandModel;
use crate::io::col;
use crate::io::columns::{Cols, read_parquet};
use crate::math::{P3, Pose, V3};
use crate::plot::page::Picture;
use crate::plot::picture::{CLASS_RGB, Dot, Layer, Solid, View, panels};

/// Grasps drawn per hand.
pub const PER_HAND: usize = 16;
/// Size of one view, px.
const VIEW: (u32, u32) = (320, 300);
const PALM_RGB: [u8; 3] = [222, 184, 135];
const OBJECT_RGB: [u8; 3] = [205, 205, 205];
/// Class colours of scene grasps (0 collision, 1 negative, 2 positive), as in the MCAP view.
const SCENE_CLASS_RGB: [[u8; 3]; 3] = [[214, 39, 40], [255, 127, 14], [44, 160, 44]];

struct ObjectLook {
    category: String,
    mesh: Mesh,
    points: Vec<P3>,
    dot_m: f64,
}

/// Render the gallery into `out` (the report folder) and return its pictures, hand by hand.
pub fn gallery(ds: &Dataset, out: &Path) -> Result<Vec<Picture>> {
    let dir = out.join("gallery");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let objects = object_looks(ds)?;
    let grasps = ds.object_grasps()?;
    // Ω of every grasp of the dataset, by id
    let mut omega: HashMap<u64, Vec<u8>> = HashMap::new();
    for f in ds.files("grasps") {
        for r in ds.read_contact_maps(&f)? {
            omega.insert(r.grasp_id, r.contact_semantic);
        }
    }
    let mut pictures = Vec::new();
    for hand in ds.hands() {
        let mut mine: Vec<&ObjectGrasp> = grasps
            .values()
            .filter(|g| g.hand == hand.name && objects.contains_key(&g.object_id))
            .collect();
        mine.sort_by_key(|g| g.grasp_id);
        for (k, g) in choose(&mine, &objects, PER_HAND).into_iter().enumerate() {
            let o = &objects[&g.object_id];
            let file = format!("gallery/{}_{:02}.png", hand.name, k + 1);
            let caption = format!(
                "{} ({}), {}: Q1 {:.2}, {}, {}",
                g.object_id,
                o.category,
                hand.name,
                g.q1,
                if g.valid { "valid" } else { "invalid" },
                g.grasp_type
            );
            let png = grasp_picture(hand, g, o, omega.get(&g.grasp_id).map(Vec::as_slice), &caption)?;
            std::fs::write(out.join(&file), png)
                .with_context(|| format!("writing {}", out.join(&file).display()))?;
            pictures.push(Picture { file, caption });
        }
        if let Some(p) = scene_picture(ds, hand, &objects, out)? {
            pictures.push(p);
        }
    }
    Ok(pictures)
}

fn object_looks(ds: &Dataset) -> Result<BTreeMap<String, ObjectLook>> {
    let mut out = BTreeMap::new();
    let rows: HashMap<String, super::reader::ObjectRow> = ds
        .objects()?
        .into_iter()
        .map(|o| (o.object_id.clone(), o))
        .collect();
    for f in ds.files("objects") {
        let b = read_parquet(&f, Some(&[col::objects::OBJECT_ID, col::objects::MESH_PATH]))?;
        let c = Cols(&b);
        for (id, mp) in c
            .str(col::objects::OBJECT_ID)?
            .into_iter()
            .zip(c.str(col::objects::MESH_PATH)?)
        {
            let path = ds.dir.join(&mp);
            let mesh = crate::assets::loaders::load_obj(&path)
                .with_context(|| format!("reading the mesh of {id} for the gallery"))?;
            let Some(row) = rows.get(&id) else { continue };
            let points: Vec<P3> = row
                .points
                .iter()
                .map(|p| P3::new(p[0].into(), p[1].into(), p[2].into()))
                .collect();
            // the cloud's spacing: √(area / points), so the contact points tile the surface
            let area: f64 = mesh
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
                    (b - a).cross(&(c - a)).norm() * 0.5
                })
                .sum();
            let dot_m = 0.6 * (area / points.len().max(1) as f64).sqrt();
            out.insert(
                id,
                ObjectLook {
                    category: row.category.clone(),
                    mesh,
                    points,
                    dot_m,
                },
            );
        }
    }
    Ok(out)
}

/// Up to `n` grasps: valid and invalid alternately, each from the next category in turn.
fn choose<'a>(
    grasps: &[&'a ObjectGrasp],
    objects: &BTreeMap<String, ObjectLook>,
    n: usize,
) -> Vec<&'a ObjectGrasp> {
    // queues per (validity, category), in grasp-id order
    let mut queues: [BTreeMap<&str, std::collections::VecDeque<&ObjectGrasp>>; 2] =
        [BTreeMap::new(), BTreeMap::new()];
    for g in grasps {
        queues[usize::from(g.valid)]
            .entry(objects[&g.object_id].category.as_str())
            .or_default()
            .push_back(g);
    }
    let mut turn = [0usize; 2];
    let mut out = Vec::new();
    let mut want_valid = true;
    while out.len() < n && queues.iter().any(|q| q.values().any(|v| !v.is_empty())) {
        let v = if queues[usize::from(want_valid)].values().any(|q| !q.is_empty()) {
            usize::from(want_valid)
        } else {
            usize::from(!want_valid)
        };
        let cats: Vec<&str> = queues[v]
            .iter()
            .filter(|(_, q)| !q.is_empty())
            .map(|(c, _)| *c)
            .collect();
        let c = cats[turn[v] % cats.len()];
        turn[v] += 1;
        if let Some(g) = queues[v].get_mut(c).and_then(|q| q.pop_front()) {
            out.push(g);
        }
        want_valid = !want_valid;
    }
    out
}

/// The hand's collision shapes at (pose, q) as meshes, each with its link's finger class.
fn hand_meshes(hand: &HandModel, world_from_wrist: &Pose, q: &[f64]) -> Vec<(Mesh, Pose, u8)> {
    let fk = hand.forward(q);
    let mut out = Vec::new();
    for (l, link) in hand.tree.links.iter().enumerate() {
        for c in &link.colliders {
            out.push((
                crate::hand::shapes::collider_mesh(c),
                world_from_wrist * fk[l],
                hand.link_class.get(l).copied().unwrap_or(0),
            ));
        }
    }
    out
}

/// The eye's direction as a view: `toward_eye` in the world frame.
fn view_from(toward_eye: V3) -> View {
    let d = toward_eye.try_normalize(1e-12).unwrap_or(V3::x());
    View {
        azimuth_rad: d.y.atan2(d.x),
        elevation_rad: d.z.clamp(-1.0, 1.0).asin(),
    }
}

fn grasp_picture(
    hand: &HandModel,
    g: &ObjectGrasp,
    o: &ObjectLook,
    omega: Option<&[u8]>,
    caption: &str,
) -> Result<Vec<u8>> {
    let parts = hand_meshes(hand, &g.object_from_wrist, &g.q);
    let hand_layer = Layer {
        solids: parts
            .iter()
            .map(|(m, p, c)| Solid {
                mesh: m,
                world_from_mesh: *p,
                rgb: if *c == 0 {
                    PALM_RGB
                } else {
                    CLASS_RGB[usize::from(*c).min(5)]
                },
            })
            .collect(),
        dots: vec![],
        opacity: 0.55,
    };
    let dots = omega.map_or_else(Vec::new, |om| {
        o.points
            .iter()
            .zip(om)
            .filter(|(_, c)| **c > 0)
            .map(|(p, &c)| Dot {
                p: *p,
                rgb: CLASS_RGB[usize::from(c).min(5)],
                radius_m: o.dot_m,
            })
            .collect()
    });
    let object_layer = Layer {
        solids: vec![Solid {
            mesh: &o.mesh,
            world_from_mesh: Pose::identity(),
            rgb: OBJECT_RGB,
        }],
        dots,
        opacity: 1.0,
    };
    // the approach direction (palm normal) in the object frame; view 1 from behind the hand
    let a = g.object_from_wrist.rotation * hand.approach_wrist;
    let side = a.cross(&V3::z()).try_normalize(1e-6).unwrap_or(V3::y());
    let views = [view_from(-a + V3::z() * 0.3), view_from(side + V3::z() * 0.35)];
    let legend = [
        "Ω on the grey object, and the fingers: thumb red, index blue,".to_string(),
        "middle green, ring purple, little orange; the palm tan".to_string(),
    ];
    let layers = [object_layer, hand_layer];
    panels(
        &[(&layers, views[0]), (&layers, views[1])],
        VIEW,
        &[caption.to_string(), legend[0].clone(), legend[1].clone()],
    )
}

fn scene_picture(
    ds: &Dataset,
    hand: &HandModel,
    objects: &BTreeMap<String, ObjectLook>,
    out: &Path,
) -> Result<Option<Picture>> {
    // the first scene with grasps of this hand, preferring one with a positive
    let mut pick = None;
    for s in ds.scenes() {
        let s = s?;
        let gs: Vec<_> = ds
            .scene_grasps_of(&s)?
            .into_iter()
            .filter(|g| g.grasp.hand == hand.name)
            .collect();
        if gs.is_empty() {
            continue;
        }
        let positive = gs.iter().any(|g| g.class == 2);
        if pick.is_none() || positive {
            pick = Some((s, gs));
        }
        if positive {
            break;
        }
    }
    let Some((scene, mut gs)) = pick else {
        return Ok(None);
    };
    // up to eight grasps, positives first, then by grasp id
    gs.sort_by_key(|g| (std::cmp::Reverse(g.class), g.grasp.grasp_id));
    gs.truncate(8);
    let meshes: Vec<Vec<(Mesh, Pose, u8)>> = gs
        .iter()
        .map(|g| hand_meshes(hand, &g.scene_from_wrist, &g.grasp.q))
        .collect();
    // the part of the table under the pile and the hands (5 cm around them, within the table)
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let mut grow = |p: P3| {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    };
    for (id, pose) in scene
        .instance_object_id
        .iter()
        .zip(&scene.instance_scene_from_object)
    {
        objects
            .get(id)
            .into_iter()
            .flat_map(|o| o.mesh.vertices.iter())
            .for_each(|v| grow(pose * v));
    }
    meshes
        .iter()
        .flatten()
        .for_each(|(m, p, _)| m.vertices.iter().for_each(|v| grow(p * v)));
    let half = [scene.table_size_m[0] * 0.5, scene.table_size_m[1] * 0.5];
    let [x0, y0] = [0, 1].map(|k| (lo[k] - 0.05).max(-half[k]));
    let [x1, y1] = [0, 1].map(|k| (hi[k] + 0.05).min(half[k]));
    let (x1, y1) = (x1.max(x0 + 0.01), y1.max(y0 + 0.01));
    let table = crate::geometry::primitives::box_mesh(V3::new(x1 - x0, y1 - y0, 0.01), Part::Unknown);
    let mut base = Layer {
        solids: vec![Solid {
            mesh: &table,
            world_from_mesh: Pose::translation((x0 + x1) * 0.5, (y0 + y1) * 0.5, -0.005),
            rgb: [235, 225, 205],
        }],
        dots: vec![],
        opacity: 1.0,
    };
    for (id, pose) in scene
        .instance_object_id
        .iter()
        .zip(&scene.instance_scene_from_object)
    {
        if let Some(o) = objects.get(id) {
            base.solids.push(Solid {
                mesh: &o.mesh,
                world_from_mesh: *pose,
                rgb: OBJECT_RGB,
            });
        }
    }
    base.dots = scene
        .cloud_points
        .iter()
        .map(|p| P3::new(p[0].into(), p[1].into(), p[2].into()))
        .filter(|p| (x0..=x1).contains(&p.x) && (y0..=y1).contains(&p.y))
        .map(|p| Dot {
            p,
            rgb: [40, 60, 90],
            radius_m: 0.0012,
        })
        .collect();
    let mut layers = vec![base];
    for (g, parts) in gs.iter().zip(&meshes) {
        layers.push(Layer {
            solids: parts
                .iter()
                .map(|(m, p, _)| Solid {
                    mesh: m,
                    world_from_mesh: *p,
                    rgb: SCENE_CLASS_RGB[usize::from(g.class.min(2))],
                })
                .collect(),
            dots: vec![],
            opacity: 0.5,
        });
    }
    let counts = [0u8, 1, 2].map(|c| gs.iter().filter(|g| g.class == c).count());
    let caption = format!(
        "scene {} ({} instances), {}: {} grasps drawn: {} positive (green), {} negative (orange), {} collision (red)",
        scene.scene_id,
        scene.instance_object_id.len(),
        hand.name,
        gs.len(),
        counts[2],
        counts[1],
        counts[0]
    );
    let png = panels(
        &[
            (
                &layers,
                View {
                    azimuth_rad: 0.6,
                    elevation_rad: 0.75,
                },
            ),
            (
                &layers,
                View {
                    azimuth_rad: 2.4,
                    elevation_rad: 0.35,
                },
            ),
        ],
        VIEW,
        &[
            caption.clone(),
            "dark points: the fused partial cloud of the scene's cameras".to_string(),
        ],
    )?;
    let file = format!("gallery/{}_scene.png", hand.name);
    std::fs::write(out.join(&file), png).with_context(|| format!("writing {}", out.join(&file).display()))?;
    Ok(Some(Picture { file, caption }))
}
