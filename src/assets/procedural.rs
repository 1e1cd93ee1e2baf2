//! Built-in procedural household objects with part labels.
//!
//! Each category draws its dimensions from realistic ranges (metres, noted per category) using
//! the stream `rng::stream(seed, Stage::Procedural, category_index << 32 | instance)`, so
//! instance `k` of a category is the same mesh on every machine for the same seed. Meshes are
//! built with +z up and the base at z = 0; preparation then moves the origin to the centre of
//! the bounding box. Multi-part objects (a mug's body and handle) are unions of closed,
//! outward-oriented components that touch or overlap; surface sampling drops points that lie
//! inside another component, so the point cloud sees only the outer surface.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::geometry::mesh::{Mesh, Part};
use crate::geometry::primitives::{box_mesh, lathe, superquadric, tube};
use crate::math::Portable as _;
use crate::math::{P3, V3, pose_from_xyz_rpy};
use crate::rng::{RngExt, Stage, StreamRng, stream};

/// The built-in categories, in their fixed order (the order is part of the seed derivation).
pub const CATEGORIES: [Category; 13] = [
    Category::Box,
    Category::Can,
    Category::Bottle,
    Category::Mug,
    Category::Bowl,
    Category::Cup,
    Category::Plate,
    Category::Fruit,
    Category::Banana,
    Category::Hammer,
    Category::Pan,
    Category::SprayBottle,
    Category::Screwdriver,
];

/// A built-in object category.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    /// Rectangular box (cereal, tea, gelatin boxes): edges 4–16 cm.
    Box,
    /// Cylindrical can: radius 2.6–4.2 cm, height 6–14 cm; top is the lid.
    Can,
    /// Bottle: radius 2.5–4 cm, total height 15–26 cm; neck and cap (lid).
    Bottle,
    /// Mug: height 7–10 cm, radius 3.5–4.5 cm, wall 3–5 mm; body and handle.
    Mug,
    /// Bowl: rim radius 6–9 cm, height 4–7 cm.
    Bowl,
    /// Cup or tumbler without handle: height 8–12 cm, tapered.
    Cup,
    /// Plate: radius 9–13 cm, height 1.5–2.5 cm.
    Plate,
    /// Fruit (apple, orange, lemon): superquadric semi-axes 3–5 cm, with a stem.
    Fruit,
    /// Banana: bent capsule, arc length 15–22 cm, radius 1.5–2 cm; stem ends.
    Banana,
    /// Hammer: handle 20–30 cm long, head 8–12 cm.
    Hammer,
    /// Pan: body radius 8–12 cm, height 3–5 cm, handle 12–18 cm.
    Pan,
    /// Spray bottle: body radius 3.5–4.5 cm, height 15–22 cm; neck, head and trigger.
    SprayBottle,
    /// Screwdriver: handle 8–12 cm, shaft 7–13 cm.
    Screwdriver,
}

impl Category {
    /// The category's file and CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Category::Box => "box",
            Category::Can => "can",
            Category::Bottle => "bottle",
            Category::Mug => "mug",
            Category::Bowl => "bowl",
            Category::Cup => "cup",
            Category::Plate => "plate",
            Category::Fruit => "fruit",
            Category::Banana => "banana",
            Category::Hammer => "hammer",
            Category::Pan => "pan",
            Category::SprayBottle => "spray_bottle",
            Category::Screwdriver => "screwdriver",
        }
    }

    /// Parse a category name as printed by [`Category::name`].
    pub fn from_name(s: &str) -> Option<Category> {
        CATEGORIES.iter().copied().find(|c| c.name() == s)
    }

    /// Position in [`CATEGORIES`].
    pub fn index(self) -> usize {
        CATEGORIES.iter().position(|c| *c == self).unwrap_or(0)
    }
}

/// The recipe of a procedural object: enough to rebuild it exactly.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Recipe {
    /// Category.
    pub category: Category,
    /// Instance number within the category.
    pub instance: u32,
    /// Master seed of the object database.
    pub seed: u64,
}

impl Recipe {
    /// A human-readable description, e.g. `procedural:mug#3@seed=0`.
    pub fn describe(&self) -> String {
        format!(
            "procedural:{}#{}@seed={}",
            self.category.name(),
            self.instance,
            self.seed
        )
    }
}

/// Angular resolution of lathed and swept bodies.
const SEG: usize = 40;

fn u(rng: &mut StreamRng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// Build the mesh of a recipe (source frame: +z up, base at z = 0, metres).
pub fn build(recipe: &Recipe) -> Mesh {
    let idx = ((recipe.category.index() as u64) << 32) | u64::from(recipe.instance);
    let mut rng = stream(recipe.seed, Stage::Procedural, idx);
    let r = &mut rng;
    match recipe.category {
        Category::Box => {
            let mut s = [u(r, 0.04, 0.16), u(r, 0.04, 0.16), u(r, 0.04, 0.16)];
            s.sort_by(f64::total_cmp);
            let mut m = box_mesh(V3::new(s[1], s[0], s[2]), Part::Body);
            m.transform(&pose_from_xyz_rpy([0.0, 0.0, s[2] / 2.0], [0.0, 0.0, 0.0]));
            m
        }
        Category::Can => {
            let (rad, h) = (u(r, 0.026, 0.042), u(r, 0.06, 0.14));
            let rim = 0.003;
            lathe(
                &[
                    (0.0, 0.0),
                    (rad - rim, 0.0),
                    (rad, rim),
                    (rad, h - rim),
                    (rad - rim, h),
                    (0.0, h),
                ],
                &[Part::Body, Part::Body, Part::Body, Part::Lid, Part::Lid],
                SEG,
            )
        }
        Category::Bottle => {
            let rad = u(r, 0.025, 0.04);
            let h = u(r, 0.15, 0.26);
            let neck_r = u(r, 0.011, 0.015).min(rad * 0.6);
            let body_h = h * u(r, 0.55, 0.68);
            let shoulder = h * 0.12;
            let cap_h = u(r, 0.015, 0.025);
            let cap_r = neck_r + 0.002;
            let neck_top = h - cap_h;
            lathe(
                &[
                    (0.0, 0.0),
                    (rad - 0.004, 0.0),
                    (rad, 0.004),
                    (rad, body_h),
                    ((rad + neck_r) * 0.5 + 0.004, body_h + shoulder * 0.6),
                    (neck_r, body_h + shoulder),
                    (neck_r, neck_top),
                    (cap_r, neck_top),
                    (cap_r, h - 0.002),
                    (cap_r - 0.002, h),
                    (0.0, h),
                ],
                &[
                    Part::Body,
                    Part::Body,
                    Part::Body,
                    Part::Body,
                    Part::Neck,
                    Part::Neck,
                    Part::Lid,
                    Part::Lid,
                    Part::Lid,
                    Part::Lid,
                ],
                SEG,
            )
        }
        Category::Mug => {
            let (rad, h, wall) = (u(r, 0.035, 0.045), u(r, 0.07, 0.10), u(r, 0.003, 0.005));
            let base = 0.006;
            let mut m = cavity_vessel(&[(rad, 0.0), (rad, h)], wall, base, Part::Body);
            // handle: a bent tube on the +x side, both ends embedded in the wall
            let hr = u(r, 0.005, 0.007);
            let span = h * u(r, 0.55, 0.75);
            let reach = u(r, 0.025, 0.035);
            let zc = h * 0.52;
            let x0 = rad - wall * 0.5;
            let pts: Vec<P3> = (0..=16)
                .map(|i| {
                    let t = PI * i as f64 / 16.0;
                    P3::new(x0 + reach * t.sin_p(), 0.0, zc + span * 0.5 * t.cos_p())
                })
                .collect();
            let n = pts.len();
            m.append(&tube(&pts, &vec![hr; n], &vec![Part::Handle; n + 1], 16));
            m
        }
        Category::Bowl => {
            let (rim_r, h) = (u(r, 0.06, 0.09), u(r, 0.04, 0.07));
            let foot = rim_r * u(r, 0.4, 0.55);
            let wall = 0.004;
            let outer: Vec<(f64, f64)> = (0..=8)
                .map(|i| {
                    let t = i as f64 / 8.0;
                    (foot + (rim_r - foot) * (t * PI / 2.0).sin_p(), h * t)
                })
                .collect();
            cavity_vessel(&outer, wall, 0.005, Part::Body)
        }
        Category::Cup => {
            let h = u(r, 0.08, 0.12);
            let top = u(r, 0.035, 0.045);
            let bottom = top * u(r, 0.65, 0.85);
            cavity_vessel(&[(bottom, 0.0), (top, h)], 0.003, 0.006, Part::Body)
        }
        Category::Plate => {
            let rad = u(r, 0.09, 0.13);
            let h = u(r, 0.015, 0.025);
            let flat = rad * u(r, 0.55, 0.7);
            cavity_vessel(
                &[(flat, 0.0), (flat + (rad - flat) * 0.6, h * 0.6), (rad, h)],
                0.003,
                0.004,
                Part::Body,
            )
        }
        Category::Fruit => {
            let base = u(r, 0.03, 0.05);
            let a = V3::new(
                base * u(r, 0.92, 1.08),
                base * u(r, 0.92, 1.08),
                base * u(r, 0.8, 1.25),
            );
            let e = u(r, 0.8, 1.05);
            let mut m = superquadric(a, e, u(r, 0.9, 1.05), Part::Body, 24, SEG);
            m.transform(&pose_from_xyz_rpy([0.0, 0.0, a.z], [0.0, 0.0, 0.0]));
            let sl = u(r, 0.008, 0.015);
            let stem = [
                P3::new(0.0, 0.0, 2.0 * a.z - 0.004),
                P3::new(0.001, 0.0, 2.0 * a.z + sl * 0.5),
                P3::new(0.003, 0.0, 2.0 * a.z + sl),
            ];
            m.append(&tube(&stem, &[0.002; 3], &[Part::Stem; 4], 10));
            m
        }
        Category::Banana => {
            let len = u(r, 0.15, 0.22);
            let rad = u(r, 0.015, 0.02);
            let bend = u(r, 0.5, 0.9); // total bend angle, rad
            let big_r = len / bend;
            let n = 25;
            let pts: Vec<P3> = (0..n)
                .map(|i| {
                    let a = -bend / 2.0 + bend * i as f64 / (n - 1) as f64;
                    P3::new(big_r * a.sin_p(), 0.0, big_r * (1.0 - a.cos_p()))
                })
                .collect();
            let radii: Vec<f64> = (0..n)
                .map(|i| {
                    let t = i as f64 / (n - 1) as f64;
                    rad * (0.25 + 0.75 * (PI * t).sin_p().powf_p(0.5))
                })
                .collect();
            let parts: Vec<Part> = (0..=n)
                .map(|i| {
                    if i <= 2 || i >= n - 2 {
                        Part::Stem
                    } else {
                        Part::Body
                    }
                })
                .collect();
            let mut m = tube(&pts, &radii, &parts, 20);
            m.transform(&pose_from_xyz_rpy([0.0, 0.0, rad], [0.0, 0.0, 0.0]));
            m
        }
        Category::Hammer => {
            let hl = u(r, 0.20, 0.30);
            let hr = u(r, 0.012, 0.016);
            let head = V3::new(u(r, 0.08, 0.12), u(r, 0.022, 0.03), u(r, 0.022, 0.03));
            let n = 6;
            let pts: Vec<P3> = (0..n)
                .map(|i| P3::new(0.0, 0.0, hl * i as f64 / (n - 1) as f64))
                .collect();
            let mut m = tube(&pts, &vec![hr; n], &vec![Part::Handle; n + 1], 20);
            let mut hm = box_mesh(head, Part::Head);
            hm.transform(&pose_from_xyz_rpy(
                [head.x * 0.15, 0.0, hl - head.z * 0.3],
                [0.0, 0.0, 0.0],
            ));
            m.append(&hm);
            m
        }
        Category::Pan => {
            let rad = u(r, 0.08, 0.12);
            let h = u(r, 0.03, 0.05);
            let mut m = cavity_vessel(&[(rad * 0.85, 0.0), (rad, h)], 0.004, 0.005, Part::Body);
            let hl = u(r, 0.12, 0.18);
            let hr = u(r, 0.008, 0.011);
            let tilt = u(r, 0.1, 0.3);
            let n = 6;
            let z0 = h * 0.7;
            let pts: Vec<P3> = (0..n)
                .map(|i| {
                    let s = (rad - 0.006) + hl * i as f64 / (n - 1) as f64;
                    P3::new(s, 0.0, z0 + (s - rad).max(0.0) * tilt.tan_p())
                })
                .collect();
            m.append(&tube(&pts, &vec![hr; n], &vec![Part::Handle; n + 1], 16));
            m
        }
        Category::SprayBottle => {
            let rad = u(r, 0.035, 0.045);
            let h = u(r, 0.15, 0.22);
            let neck_r = 0.014;
            let body_h = h * 0.72;
            let neck_top = h * 0.84;
            let mut m = lathe(
                &[
                    (0.0, 0.0),
                    (rad - 0.004, 0.0),
                    (rad, 0.004),
                    (rad, body_h),
                    (neck_r + 0.006, body_h + 0.012),
                    (neck_r, body_h + 0.018),
                    (neck_r, neck_top),
                    (0.0, neck_top),
                ],
                &[
                    Part::Body,
                    Part::Body,
                    Part::Body,
                    Part::Body,
                    Part::Neck,
                    Part::Neck,
                    Part::Neck,
                ],
                SEG,
            );
            let head = V3::new(u(r, 0.05, 0.07), 0.026, h - neck_top + 0.004);
            let mut hm = box_mesh(head, Part::Head);
            hm.transform(&pose_from_xyz_rpy(
                [head.x * 0.3, 0.0, neck_top - 0.004 + head.z / 2.0],
                [0.0, 0.0, 0.0],
            ));
            m.append(&hm);
            let trig = V3::new(0.008, 0.012, u(r, 0.025, 0.035));
            let mut tm = box_mesh(trig, Part::Trigger);
            tm.transform(&pose_from_xyz_rpy(
                [head.x * 0.55, 0.0, neck_top - trig.z / 2.0 + 0.002],
                [0.0, 0.25, 0.0],
            ));
            m.append(&tm);
            m
        }
        Category::Screwdriver => {
            let hl = u(r, 0.08, 0.12);
            let hr = u(r, 0.012, 0.017);
            let sl = u(r, 0.07, 0.13);
            let sr = u(r, 0.0025, 0.004);
            let mut m = lathe(
                &[
                    (0.0, 0.0),
                    (hr * 0.8, 0.0),
                    (hr, hl * 0.1),
                    (hr, hl * 0.85),
                    (hr * 0.6, hl),
                    (0.0, hl),
                ],
                &[Part::Handle; 5],
                24,
            );
            let n = 4;
            let pts: Vec<P3> = (0..n)
                .map(|i| P3::new(0.0, 0.0, hl - 0.005 + (sl + 0.005) * i as f64 / (n - 1) as f64))
                .collect();
            m.append(&tube(&pts, &vec![sr; n], &vec![Part::Shaft; n + 1], 12));
            // lie it down: long axis along +x, so it rests like a real screwdriver
            m.transform(&pose_from_xyz_rpy([0.0, 0.0, hr], [0.0, PI / 2.0, 0.0]));
            m
        }
    }
}

/// A vessel with a cavity open at the top: `outer` is the outer wall profile `(radius, z)` from
/// the bottom edge to the rim; the inner wall is offset by `wall` (m) inward and the floor is
/// `base` (m) thick. One closed surface (outer bottom → outer wall → rim → inner wall → floor).
fn cavity_vessel(outer: &[(f64, f64)], wall: f64, base: f64, part: Part) -> Mesh {
    let mut prof = vec![(0.0, 0.0)];
    prof.extend_from_slice(outer);
    let &(rim_r, rim_z) = outer.last().unwrap_or(&(0.05, 0.05));
    let inner: Vec<(f64, f64)> = outer
        .iter()
        .rev()
        .map(|&(rr, z)| ((rr - wall).max(0.002), z.max(base)))
        .collect();
    // rim: flat top across the wall thickness
    prof.push(((rim_r - wall).max(0.002), rim_z));
    prof.extend(inner.into_iter().skip(1));
    prof.push((0.0, base));
    // drop consecutive duplicates (a z clamped to the floor can repeat)
    prof.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
    let parts = vec![part; prof.len() - 1];
    lathe(&prof, &parts, SEG)
}

/// The recipes of the default database: `per_category` instances of every category, in order.
pub fn default_recipes(seed: u64, per_category: u32) -> Vec<Recipe> {
    CATEGORIES
        .iter()
        .flat_map(|&category| {
            (0..per_category).map(move |instance| Recipe {
                category,
                instance,
                seed,
            })
        })
        .collect()
}
