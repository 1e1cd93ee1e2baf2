//! The hand's collision primitives as parry shapes, and the hand's **self-collision**: the signed
//! distance between the collision shapes of two links of the same hand.
//!
//! # Which pairs count
//! Every pair of links with collision geometry, except
//! - a link and its parent (they meet at their joint by construction), and
//! - pairs whose shapes already touch or overlap at the hand's open pose (a palm box that holds a
//!   finger's base, say): an overlap that the hand's own design has cannot be avoided by a grasp.
//!
//! This is the rule of MuJoCo's default contact filter plus the `exclude`s of the hand models
//! MuJoCo's menagerie ships, and the one the cross-check (`scripts/crosscheck_mujoco.py`) uses.
//!
//! # Distances
//! Every shape is convex: boxes, spheres, capsules, cylinders and the convex hulls of mesh
//! colliders. After a bounding-sphere test, a pair's signed distance is
//! - for separated shapes, parry's GJK distance between them (f64; `query::closest_points`);
//! - for overlapping shapes, minus the exact penetration depth: the smallest, over unit
//!   directions `u`, of the overlap of the two shapes' projections on `u`,
//!   `h_A(u) + h_B(−u)` with `h` the support function (moving B by that much along the best `u`
//!   makes the two just touch): parry's EPA gives it where it converges; where EPA gets stuck
//!   (on overlapping capsules and cylinders a deep overlap comes back as a distance of about 0;
//!   dimforge/parry#378) a compass search on the sphere of directions finds it.
//!
//! Frames: link poses are `wrist_from_link` ([`crate::hand::KinematicTree::forward`]); contact
//! points and normals are in the wrist frame.

use parry3d_f64::query::{self, ClosestPoints};
use parry3d_f64::shape::{SharedShape, SupportMap};

use crate::hand::{Collider, HandModel, Shape};
use crate::math::Portable as _;
use crate::math::{P3, Pose, UnitQuaternion, V3, from_glam, to_glam, to_parry_pose};

/// A collider as a parry shape with the pose of that shape in the link frame
/// (`link_from_parry_shape`). Our cylinders and capsules run along their local z; parry's
/// cylinder runs along y, so its pose carries a quarter turn about x. `None` for a mesh whose
/// convex hull cannot be built (fewer than four points not in a plane).
pub fn parry_shape(c: &Collider) -> Option<(Pose, SharedShape)> {
    let quarter = || {
        Pose::from_parts(
            Default::default(),
            UnitQuaternion::from_axis_angle(&V3::x_axis(), std::f64::consts::FRAC_PI_2),
        )
    };
    Some(match &c.shape {
        Shape::Box { half } => (c.link_from_shape, SharedShape::cuboid(half.x, half.y, half.z)),
        Shape::Capsule { radius, half_length } => {
            (c.link_from_shape, SharedShape::capsule_z(*half_length, *radius))
        }
        // parry's y axis → our z axis
        Shape::Cylinder { radius, half_length } => (
            c.link_from_shape * quarter(),
            SharedShape::cylinder(*half_length, *radius),
        ),
        Shape::Sphere { radius } => (c.link_from_shape, SharedShape::ball(*radius)),
        Shape::Mesh(m) => (
            c.link_from_shape,
            SharedShape::convex_hull(&m.vertices.iter().map(to_glam).collect::<Vec<_>>())?,
        ),
    })
}

/// One shape of the hand: its link, `link_from_shape` (parry's shape frame) and a bounding radius
/// about that frame's origin, m.
#[derive(Clone)]
struct HandShape {
    link: usize,
    link_from_shape: Pose,
    shape: SharedShape,
    radius: f64,
}

/// The distance between two shapes of the hand at one configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelfContact {
    /// The two links, `a < b` in the tree's order.
    pub links: (usize, usize),
    /// Signed distance, m: negative when the shapes overlap.
    pub distance_m: f64,
    /// The point of link `a`'s shape nearest to (or deepest in) `b`'s, wrist frame.
    pub point_a: P3,
    /// The point of link `b`'s shape nearest to (or deepest in) `a`'s, wrist frame.
    pub point_b: P3,
    /// Unit normal from `a` towards `b`, wrist frame: moving `point_b` along it by `h` (or
    /// `point_a` against it) increases the distance by `h`.
    pub normal: V3,
}

/// The self-collision check of one hand: its shapes and the shape pairs that count, grouped by
/// link pair with a bounding sphere per link for a cheap first test.
#[derive(Clone)]
pub struct SelfCollision {
    shapes: Vec<HandShape>,
    /// Per link: a sphere (centre in the link frame, radius, m) holding all its shapes.
    link_spheres: Vec<Option<(P3, f64)>>,
    /// Counted link pairs `(a, b)`, `a < b`, each with its shape index pairs.
    pairs: Vec<((usize, usize), Vec<(u32, u32)>)>,
    /// The link pairs left out because they touch at the open pose.
    excluded: Vec<(usize, usize)>,
}

impl SelfCollision {
    /// The shapes of `hand` and the pairs that count (see the module doc).
    pub fn new(hand: &HandModel) -> Self {
        let tree = &hand.tree;
        let mut shapes = Vec::new();
        for (l, link) in tree.links.iter().enumerate() {
            for c in &link.colliders {
                let Some((link_from_shape, shape)) = parry_shape(c) else {
                    continue;
                };
                let aabb = shape.compute_local_aabb();
                let radius = aabb.mins.length().max(aabb.maxs.length());
                shapes.push(HandShape {
                    link: l,
                    link_from_shape,
                    shape,
                    radius,
                });
            }
        }
        let mut link_spheres = vec![None; tree.links.len()];
        for (l, sphere) in link_spheres.iter_mut().enumerate() {
            let mine: Vec<&HandShape> = shapes.iter().filter(|s| s.link == l).collect();
            if mine.is_empty() {
                continue;
            }
            let centre = P3::from(
                mine.iter()
                    .map(|s| s.link_from_shape.translation.vector)
                    .sum::<V3>()
                    / mine.len() as f64,
            );
            let radius = mine
                .iter()
                .map(|s| (s.link_from_shape.translation.vector - centre.coords).norm() + s.radius)
                .fold(0.0, f64::max);
            *sphere = Some((centre, radius));
        }
        let parent = |l: usize| tree.links[l].parent_joint.map(|j| tree.joints[j].parent);
        let mut pairs = Vec::new();
        for a in 0..tree.links.len() {
            for b in a + 1..tree.links.len() {
                if link_spheres[a].is_none()
                    || link_spheres[b].is_none()
                    || parent(a) == Some(b)
                    || parent(b) == Some(a)
                {
                    continue;
                }
                let sp: Vec<(u32, u32)> = (0..shapes.len())
                    .filter(|&i| shapes[i].link == a)
                    .flat_map(|i| {
                        (0..shapes.len())
                            .filter(|&j| shapes[j].link == b)
                            .map(move |j| (i as u32, j as u32))
                    })
                    .collect();
                pairs.push(((a, b), sp));
            }
        }
        let mut this = Self {
            shapes,
            link_spheres,
            pairs,
            excluded: Vec::new(),
        };
        let fk = hand.forward(&hand.open_pose);
        let mut excluded: Vec<(usize, usize)> = this
            .contacts(&fk, 0.0)
            .iter()
            .filter(|c| c.distance_m <= 0.0)
            .map(|c| c.links)
            .collect();
        excluded.sort_unstable();
        excluded.dedup();
        this.pairs
            .retain(|(links, _)| excluded.binary_search(links).is_err());
        this.excluded = excluded;
        this
    }

    /// The link pairs left out because they already touch at the open pose.
    pub fn excluded_link_pairs(&self) -> &[(usize, usize)] {
        &self.excluded
    }

    /// The counted link pairs `(a, b)`, `a < b`.
    pub fn link_pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.pairs.iter().map(|(l, _)| *l)
    }

    /// Number of shape pairs checked.
    pub fn pair_count(&self) -> usize {
        self.pairs.iter().map(|(_, sp)| sp.len()).sum()
    }

    /// Every counted shape pair closer than `margin_m` (overlaps included), in pair order, at the
    /// link poses `fk` (`wrist_from_link`).
    pub fn contacts(&self, fk: &[Pose], margin_m: f64) -> Vec<SelfContact> {
        let mut out = Vec::new();
        let centre = |l: usize| self.link_spheres[l].map(|(c, r)| (fk[l] * c, r));
        for ((a, b), shape_pairs) in &self.pairs {
            let (Some((ca, ra)), Some((cb, rb))) = (centre(*a), centre(*b)) else {
                continue;
            };
            if (ca - cb).norm() - ra - rb >= margin_m {
                continue;
            }
            for &(i, j) in shape_pairs {
                let (si, sj) = (&self.shapes[i as usize], &self.shapes[j as usize]);
                let (wi, wj) = (fk[si.link] * si.link_from_shape, fk[sj.link] * sj.link_from_shape);
                if (wi.translation.vector - wj.translation.vector).norm() - si.radius - sj.radius >= margin_m
                {
                    continue;
                }
                if let Some(c) = signed_distance(&wi, si, &wj, sj, margin_m) {
                    out.push(SelfContact { links: (*a, *b), ..c });
                }
            }
        }
        out
    }

    /// The deepest overlap of any counted pair at `fk`, m (0 when nothing overlaps).
    pub fn deepest_overlap_m(&self, fk: &[Pose]) -> f64 {
        self.contacts(fk, 0.0)
            .iter()
            .map(|c| -c.distance_m)
            .fold(0.0, f64::max)
    }
}

/// The signed distance of two hand shapes posed at `wa`, `wb` (wrist frame), when it is below
/// `margin_m` (with `margin_m <= 0`, only overlaps and touches). `links` is left `(0, 0)`.
fn signed_distance(wa: &Pose, a: &HandShape, wb: &Pose, b: &HandShape, margin_m: f64) -> Option<SelfContact> {
    let (pa, pb) = (to_parry_pose(wa), to_parry_pose(wb));
    match query::closest_points(&pa, a.shape.as_ref(), &pb, b.shape.as_ref(), margin_m.max(0.0)).ok()? {
        ClosestPoints::Disjoint => None,
        ClosestPoints::WithinMargin(p1, p2) => {
            let (p1, p2) = (from_glam(p1), from_glam(p2));
            let d = (p2 - p1).norm();
            (d < margin_m).then(|| SelfContact {
                links: (0, 0),
                distance_m: d,
                point_a: p1,
                point_b: p2,
                normal: (p2 - p1) / d.max(1e-300),
            })
        }
        ClosestPoints::Intersecting => {
            // EPA's depth where it converges; the compass search where it is stuck (it then
            // reports a distance of about 0 for a deep overlap)
            let epa = query::contact(&pa, a.shape.as_ref(), &pb, b.shape.as_ref(), 0.0)
                .ok()
                .flatten();
            if let Some(c) = epa.filter(|c| c.dist < -1e-9) {
                return Some(SelfContact {
                    links: (0, 0),
                    distance_m: c.dist,
                    point_a: from_glam(c.point1),
                    point_b: from_glam(c.point2),
                    normal: from_glam(c.normal1).coords,
                });
            }
            let (sa, sb) = (a.shape.as_support_map()?, b.shape.as_support_map()?);
            let mut seeds = vec![wb.translation.vector - wa.translation.vector];
            if let Some(c) = epa {
                seeds.push(from_glam(c.normal1).coords);
            }
            for r in [wa.rotation, wb.rotation] {
                for k in 0..3 {
                    let mut e = V3::zeros();
                    e[k] = 1.0;
                    seeds.push(r * e);
                    seeds.push(-(r * e));
                }
            }
            let (depth, u) = overlap_depth(&pa, sa, &pb, sb, &seeds);
            let point_a = from_glam(sa.support_point(&pa, to_glam(&P3::from(u))));
            let point_b = from_glam(sb.support_point(&pb, to_glam(&P3::from(-u))));
            Some(SelfContact {
                links: (0, 0),
                distance_m: -depth,
                point_a,
                point_b,
                normal: u,
            })
        }
    }
}

/// The exact penetration depth of two overlapping convex shapes and its direction `u` (from A
/// towards B): the minimum over unit `u` of `h_A(u) + h_B(−u)`. A compass search on the sphere
/// of directions from the two best of `seeds` and a fixed set of 26 directions, down to steps
/// of 1e-8 rad (a depth error below 1e-16 m where the minimum is smooth).
fn overlap_depth(
    pa: &parry3d_f64::math::Pose,
    a: &dyn SupportMap,
    pb: &parry3d_f64::math::Pose,
    b: &dyn SupportMap,
    seeds: &[V3],
) -> (f64, V3) {
    let f = |u: &V3| {
        let g = to_glam(&P3::from(*u));
        let (ha, hb) = (a.support_point(pa, g), b.support_point(pb, -g));
        u.dot(&(from_glam(ha) - from_glam(hb)))
    };
    let mut starts: Vec<(f64, V3)> = Vec::new();
    let lattice = (-1i32..=1).flat_map(|x| {
        (-1i32..=1).flat_map(move |y| (-1i32..=1).map(move |z| V3::new(x as f64, y as f64, z as f64)))
    });
    for u in seeds.iter().copied().chain(lattice) {
        let Some(u) = u.try_normalize(1e-12) else { continue };
        starts.push((f(&u), u));
    }
    starts.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut best = starts[0];
    for &(v0, u0) in starts.iter().take(2) {
        let (mut v, mut u) = (v0, u0);
        let mut step: f64 = 0.25;
        while step > 1e-8 {
            let t1 = u
                .cross(&if u.x.abs() < 0.9 { V3::x() } else { V3::y() })
                .normalize();
            let t2 = u.cross(&t1);
            let mut moved = false;
            for t in [t1, -t1, t2, -t2] {
                let w = (u * step.cos_p() + t * step.sin_p()).normalize();
                let fw = f(&w);
                if fw < v {
                    (v, u, moved) = (fw, w, true);
                    break;
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        if v < best.0 {
            best = (v, u);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cylinder_runs_along_its_local_z_in_parry_too() {
        let c = Collider {
            link_from_shape: Pose::identity(),
            shape: Shape::Cylinder {
                radius: 0.01,
                half_length: 0.05,
            },
        };
        let (pose, sh) = parry_shape(&c).expect("shape");
        let p = to_parry_pose(&pose);
        // a point 4 cm up the z axis is inside, 4 cm along y is outside
        assert!(sh.contains_point(&p, to_glam(&P3::new(0.0, 0.0, 0.04))));
        assert!(!sh.contains_point(&p, to_glam(&P3::new(0.0, 0.04, 0.0))));
    }
}
