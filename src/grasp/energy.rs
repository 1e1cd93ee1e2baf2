//! The grasp energy of DexGraspNet (`../shared/reference/methods.md` §1.2) and its exact gradient.
//! One file (about 780 lines) on purpose: each term sits beside its exact gradient, so that a
//! change to one is read with the other (the finite-difference tests in `tests/it/grasp.rs`
//! check them).
//!
//! # Variables
//! `x = [t (3, m), r6 (6), q (dof, rad)]`: the wrist pose in the object frame (`object_from_wrist`,
//! translation `t` and the continuous 6-D rotation `r6` = the first two columns of R before
//! Gram–Schmidt) and the actuated joints.
//!
//! # Terms
//! With contact points `x_i` (chosen hand contact candidates, object frame) and the object's
//! signed distance `d(x)` with gradient `n(x)`:
//! - `E_fc = ‖Σ n_i‖² + ‖Σ x_i × n_i‖²` (frictionless force closure, torque about the object origin);
//! - `E_dis = Σ |d(x_i)|`;
//! - `E_pen = Σ_p max(0, depth_hand(p))` over the object cloud points `p`, where `depth_hand` is the
//!   deepest penetration of `p` into any hand collision primitive (boxes, capsules, cylinders,
//!   spheres; mesh colliders are not counted);
//! - `E_spen = Σ max(0, m − ‖k_a − k_b‖)` over pairs of hand keypoints on different fingers
//!   (margin `m`, default 2 cm as DexGraspNet);
//! - `E_self = Σ_p max(0, δ − d_other(p))` over the hand's surface points `p` of each link pair
//!   that may collide ([`crate::hand::SelfCollision`]'s pairs): `d_other` is the signed distance
//!   of a point of one link to the nearest primitive of the other (E_pen's view, turned on the
//!   hand itself), `δ` a margin (default 1 mm). The label `self_penetration_m` is the exact
//!   depth of the deepest shape overlap instead ([`crate::hand::SelfCollision`]);
//! - `E_joints = Σ max(0, q − q_max) + max(0, q_min − q)`.
//!
//! `E = E_fc + w_dis·E_dis + w_pen·E_pen + w_spen·E_spen + w_self·E_self + w_joints·E_joints`
//! with DexGraspNet's weights 100, 100, 10, 1 and w_self = 100 (per metre, as E_pen's). The
//! gradient of `E_fc` includes the change of the normals `n_i` through the SDF Hessian, so it
//! matches finite differences wherever the energy is smooth.

use nalgebra::{DVector, Matrix3xX};

use crate::geometry::grid::PointGrid;
use crate::grasp::sdf::ObjectSdf;
use crate::hand::{HandModel, Shape, shape_sdf_grad};
use crate::math::{Matrix3, P3, Pose, Translation3, UnitQuaternion, V3, skew};

/// Term weights (defaults: DexGraspNet's).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyWeights {
    /// w_dis (default: `100`).
    pub dis: f64,
    /// w_pen (default: `100`), per metre of penetration.
    pub pen: f64,
    /// w_spen (default: `10`).
    pub spen: f64,
    /// w_joints (default: `1`), per radian outside the limits.
    pub joints: f64,
    /// w_self (default: `100`), per metre of self-overlap (within the margin) of the hand's
    /// collision shapes.
    #[serde(default = "default_self_weight")]
    pub self_pen: f64,
}

fn default_self_weight() -> f64 {
    100.0
}

impl Default for EnergyWeights {
    fn default() -> Self {
        Self {
            dis: 100.0,
            pen: 100.0,
            spen: 10.0,
            joints: 1.0,
            self_pen: default_self_weight(),
        }
    }
}

/// The energy terms at one configuration (unweighted).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Terms {
    /// E_fc
    pub fc: f64,
    /// E_dis, m
    pub dis: f64,
    /// E_pen, m (summed depths)
    pub pen: f64,
    /// E_spen, m
    pub spen: f64,
    /// E_joints, rad
    pub joints: f64,
    /// E_self, m (summed self-overlaps of the hand's collision shapes within the margin)
    #[serde(default)]
    pub self_pen: f64,
}

impl Terms {
    /// The weighted total.
    pub fn total(&self, w: &EnergyWeights) -> f64 {
        self.fc
            + w.dis * self.dis
            + w.pen * self.pen
            + w.spen * self.spen
            + w.self_pen * self.self_pen
            + w.joints * self.joints
    }
}

/// Rotation matrix from the 6-D representation (columns `a1 = r6[0..3]`, `a2 = r6[3..6]`,
/// Gram–Schmidt), and for each of the 6 coordinates the rotation-vector rate `ω_k` with
/// `∂R/∂r6_k = [ω_k]× R`.
pub fn rot6d(r6: &[f64]) -> (Matrix3<f64>, [V3; 6]) {
    let a1 = V3::new(r6[0], r6[1], r6[2]);
    let a2 = V3::new(r6[3], r6[4], r6[5]);
    let n1 = a1.norm().max(1e-12);
    let b1 = a1 / n1;
    let u = a2 - b1 * b1.dot(&a2);
    let nu = u.norm().max(1e-12);
    let b2 = u / nu;
    let b3 = b1.cross(&b2);
    let r = Matrix3::from_columns(&[b1, b2, b3]);
    let mut om = [V3::zeros(); 6];
    for (k, w) in om.iter_mut().enumerate() {
        let (mut da1, mut da2) = (V3::zeros(), V3::zeros());
        if k < 3 {
            da1[k] = 1.0;
        } else {
            da2[k - 3] = 1.0;
        }
        let db1 = (da1 - b1 * b1.dot(&da1)) / n1;
        let du = da2 - b1 * (db1.dot(&a2) + b1.dot(&da2)) - db1 * b1.dot(&a2);
        let db2 = (du - b2 * b2.dot(&du)) / nu;
        let db3 = db1.cross(&b2) + b1.cross(&db2);
        let dr = Matrix3::from_columns(&[db1, db2, db3]);
        let a = dr * r.transpose();
        *w = V3::new(
            a[(2, 1)] - a[(1, 2)],
            a[(0, 2)] - a[(2, 0)],
            a[(1, 0)] - a[(0, 1)],
        ) * 0.5;
    }
    (r, om)
}

/// The 6-D representation of a rotation matrix (its first two columns).
pub fn matrix_to_rot6d(r: &Matrix3<f64>) -> [f64; 6] {
    [r[(0, 0)], r[(1, 0)], r[(2, 0)], r[(0, 1)], r[(1, 1)], r[(2, 1)]]
}

/// `object_from_wrist` from the parameter vector.
pub fn pose_from_x(x: &[f64]) -> Pose {
    let (r, _) = rot6d(&x[3..9]);
    let rot = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
    Pose::from_parts(Translation3::new(x[0], x[1], x[2]), rot)
}

/// Parameter vector from a pose and joints.
pub fn x_from_pose(object_from_wrist: &Pose, q: &[f64]) -> Vec<f64> {
    let t = object_from_wrist.translation.vector;
    let r6 = matrix_to_rot6d(object_from_wrist.rotation.to_rotation_matrix().matrix());
    let mut x = vec![t.x, t.y, t.z];
    x.extend_from_slice(&r6);
    x.extend_from_slice(q);
    x
}

/// A hand keypoint for self-penetration.
#[derive(Clone, Copy, Debug)]
pub struct Keypoint {
    /// Link index.
    pub link: usize,
    /// Position in the link frame, m.
    pub p_link: P3,
    /// Finger class of the link.
    pub finger: u8,
}

/// Self-penetration keypoints: on every finger link, the two points at a quarter of each capsule
/// or cylinder from its ends, and the centre of every other primitive.
pub fn keypoints(hand: &HandModel) -> Vec<Keypoint> {
    let mut out = Vec::new();
    for (l, link) in hand.tree.links.iter().enumerate() {
        let finger = hand.link_class[l];
        if finger == 0 {
            continue;
        }
        for c in &link.colliders {
            match &c.shape {
                Shape::Capsule { half_length, .. } | Shape::Cylinder { half_length, .. } => {
                    for s in [-0.5, 0.5] {
                        out.push(Keypoint {
                            link: l,
                            p_link: c.link_from_shape * P3::new(0.0, 0.0, s * half_length),
                            finger,
                        });
                    }
                }
                Shape::Mesh(_) => {}
                _ => out.push(Keypoint {
                    link: l,
                    p_link: c.link_from_shape * P3::origin(),
                    finger,
                }),
            }
        }
    }
    out
}

/// Extra terms for type-aware synthesis (all off by default).
///
/// - `palm`: `w_palm · |d(p_palm)|` pulls a palm point (link, point in the link frame) onto the
///   object surface (power grasps);
/// - `avoid`: `w_avoid · Σ max(0, m − d(p_k))` keeps the listed points (fingertips of fingers that
///   should not touch) at least `m` from the object.
#[derive(Clone, Debug, Default)]
pub struct Steering {
    /// Palm point and weight.
    pub palm: Option<(usize, P3, f64)>,
    /// Points to keep away, the margin (m) and the weight.
    pub avoid: Vec<(usize, P3)>,
    /// Margin for `avoid`, m.
    pub avoid_margin_m: f64,
    /// Weight for `avoid`.
    pub avoid_weight: f64,
}

/// Signed distance (m, negative) of a point inside a primitive, shape frame; `None` when it is
/// not inside. One expression per shape, so E_pen's depths do not depend on how a point was
/// found.
#[inline]
fn inside_distance(shape: &Shape, y: &V3) -> Option<f64> {
    let s = match *shape {
        Shape::Capsule { radius, half_length } => {
            let dz = y.z - y.z.clamp(-half_length, half_length);
            (y.x * y.x + y.y * y.y + dz * dz).sqrt() - radius
        }
        // inside exactly when every |y_i| < half_i; the signed distance is then the largest
        // |y_i| − half_i
        Shape::Box { half } => (y.x.abs() - half.x)
            .max(y.y.abs() - half.y)
            .max(y.z.abs() - half.z),
        Shape::Sphere { radius } => y.norm() - radius,
        _ => crate::hand::shape_signed_distance(shape, &P3::from(*y)),
    };
    (s < 0.0).then_some(s)
}

/// What an evaluation keeps for [`GraspEnergy::gradient_at_last`] (object frame).
#[derive(Default)]
struct EvalCache {
    valid: bool,
    x: Vec<f64>,
    contacts: Vec<usize>,
    wrist: Pose,
    fk: Vec<Pose>,
    object_from_link: Vec<Pose>,
    /// Contact points, SDF gradients, Hessians and signed distances.
    xs: Vec<P3>,
    ns: Vec<V3>,
    hs: Vec<Matrix3<f64>>,
    ds: Vec<f64>,
    /// Sum of the normals and of their moments (E_fc).
    f: V3,
    m: V3,
    /// Keypoint pairs within the self-penetration margin, with the unit direction a − b.
    spen: Vec<(usize, usize, V3)>,
    /// E_self's hand surface points within the margin of another link: (surface point, the
    /// other link, its collider).
    selfc: Vec<(u32, usize, usize)>,
    /// The palm term's signed distance and gradient.
    palm: Option<(f64, V3)>,
    /// Avoided points within their margin: index in `Steering::avoid`, gradient.
    avoid: Vec<(usize, V3)>,
}

/// The energy of one (object, hand) pair: holds the object SDF, the object cloud (object frame)
/// and scratch buffers. Not `Sync`-shared: each worker makes its own.
pub struct GraspEnergy<'a> {
    /// The hand.
    pub hand: &'a HandModel,
    /// The object's signed distance.
    pub sdf: &'a ObjectSdf,
    /// Object cloud points, object frame, m.
    pub points: &'a [P3],
    /// Weights.
    pub weights: EnergyWeights,
    /// Self-penetration margin, m (default: `0.02`).
    pub spen_margin_m: f64,
    /// E_self's margin δ, m (default: `0.001`): shape pairs of the hand closer than this cost.
    pub self_margin_m: f64,
    /// The hand's self-collision check (E_self's link pairs, and the exact label).
    pub self_collision: crate::hand::SelfCollision,
    /// Per link: its primitives (collider index) with their bounding radius about the
    /// primitive's origin, m.
    link_colliders: Vec<Vec<(usize, f64)>>,
    /// Per link: a tree of spheres over its surface points (see [`SphereNode`]), root first.
    link_trees: Vec<Vec<SphereNode>>,
    /// Per link: a sphere holding its surface points and primitives.
    link_spheres: Vec<Option<(P3, f64)>>,
    /// E_self's scratch: (surface point, d, other link, collider).
    self_scratch: Vec<(u32, f64, usize, usize)>,
    /// Type steering (optional extra terms, off by default): see [`Steering`].
    pub steering: Steering,
    /// Margin of E_pen's neighbour lists, m (default: `0.004`): a collider's list of nearby
    /// object points is reused until the collider has moved this far. It changes only the
    /// speed: the energy is the same function of `x` whatever the lists hold (`0` rebuilds
    /// every time).
    pub pen_list_margin_m: f64,
    keypoints: Vec<Keypoint>,
    /// Keypoint pairs `a < b` on different fingers (E_spen's candidates).
    spen_pairs: Vec<(u16, u16)>,
    grid: PointGrid,
    lower: Vec<f64>,
    upper: Vec<f64>,
    depth: Vec<(f64, u32)>,
    /// Indices of the points with a recorded depth at the last evaluation, ascending.
    touched: Vec<u32>,
    /// Per collider: the primitive's pose (object frame) when its neighbour list was made, and
    /// the list (object points within [`GraspEnergy::pen_list_margin_m`] of it then).
    pen_lists: Vec<(Option<Pose>, Vec<u32>)>,
    cache: EvalCache,
    /// Per contact candidate: its nearest object surface point at its last evaluation (a
    /// search bound for the next; results do not depend on it).
    sdf_hints: Vec<Option<P3>>,
    colliders: Vec<(usize, usize, f64)>,
}

/// A node of a link's tree of spheres over its surface points (link frame, m): a leaf holds at
/// most 8 points; an inner node's two children split its points at the median of their widest
/// axis.
#[derive(Clone, Debug)]
struct SphereNode {
    centre: P3,
    radius: f64,
    children: Option<(usize, usize)>,
    points: Vec<u32>,
}

/// A sphere about the centroid of `pts` and of the centres of `balls` holding all of them
/// (points, and balls given as centre and radius), m.
fn bounding_sphere(pts: &[P3], balls: &[(P3, f64)]) -> (P3, f64) {
    let n = (pts.len() + balls.len()).max(1) as f64;
    let centre = P3::from(
        (pts.iter().map(|p| p.coords).sum::<V3>() + balls.iter().map(|b| b.0.coords).sum::<V3>()) / n,
    );
    let radius = pts
        .iter()
        .map(|p| (p - centre).norm())
        .chain(balls.iter().map(|(c, r)| (c - centre).norm() + r))
        .fold(0.0, f64::max);
    (centre, radius)
}

/// Appends the tree over the surface points `idx` to `tree`; returns the root's index.
fn build_sphere_tree(hand: &HandModel, mut idx: Vec<u32>, tree: &mut Vec<SphereNode>) -> usize {
    let pts: Vec<P3> = idx
        .iter()
        .map(|&i| hand.surface_points[i as usize].p_link)
        .collect();
    let (centre, radius) = bounding_sphere(&pts, &[]);
    let me = tree.len();
    tree.push(SphereNode {
        centre,
        radius,
        children: None,
        points: Vec::new(),
    });
    if idx.len() <= 8 {
        tree[me].points = idx;
        return me;
    }
    let lo = pts
        .iter()
        .fold(V3::repeat(f64::INFINITY), |m, p| m.inf(&p.coords));
    let hi = pts
        .iter()
        .fold(V3::repeat(f64::NEG_INFINITY), |m, p| m.sup(&p.coords));
    let axis = (hi - lo).imax();
    idx.sort_by(|&x, &y| {
        hand.surface_points[x as usize].p_link[axis]
            .total_cmp(&hand.surface_points[y as usize].p_link[axis])
            .then(x.cmp(&y))
    });
    let rest = idx.split_off(idx.len() / 2);
    let x = build_sphere_tree(hand, idx, tree);
    let y = build_sphere_tree(hand, rest, tree);
    tree[me].children = Some((x, y));
    me
}

impl<'a> GraspEnergy<'a> {
    /// Set up the energy for a hand, an object SDF and the object's cloud.
    pub fn new(hand: &'a HandModel, sdf: &'a ObjectSdf, points: &'a [P3], weights: EnergyWeights) -> Self {
        let (lower, upper) = hand.tree.limits();
        let kp = keypoints(hand);
        // (link, collider index, bounding radius about the collider origin)
        let mut colliders = Vec::new();
        for (l, link) in hand.tree.links.iter().enumerate() {
            for (ci, c) in link.colliders.iter().enumerate() {
                let r = match &c.shape {
                    Shape::Box { half } => half.norm(),
                    Shape::Capsule { radius, half_length } | Shape::Cylinder { radius, half_length } => {
                        radius + half_length
                    }
                    Shape::Sphere { radius } => *radius,
                    Shape::Mesh(_) => continue,
                };
                colliders.push((l, ci, r));
            }
        }
        let self_collision = crate::hand::SelfCollision::new(hand);
        let mut link_colliders = vec![Vec::new(); hand.tree.links.len()];
        for &(l, ci, r) in &colliders {
            link_colliders[l].push((ci, r));
        }
        let mut link_trees = Vec::new();
        let mut link_spheres = Vec::new();
        for (l, link) in hand.tree.links.iter().enumerate() {
            let idx: Vec<u32> = (0..hand.surface_points.len() as u32)
                .filter(|&i| hand.surface_points[i as usize].link == l)
                .collect();
            let pts: Vec<P3> = idx
                .iter()
                .map(|&i| hand.surface_points[i as usize].p_link)
                .collect();
            let cols: Vec<(P3, f64)> = link_colliders[l]
                .iter()
                .map(|&(ci, r)| (link.colliders[ci].link_from_shape * P3::origin(), r))
                .collect();
            link_spheres.push((!pts.is_empty() || !cols.is_empty()).then(|| bounding_sphere(&pts, &cols)));
            let mut tree = Vec::new();
            if !idx.is_empty() {
                build_sphere_tree(hand, idx, &mut tree);
            }
            link_trees.push(tree);
        }
        Self {
            hand,
            sdf,
            points,
            weights,
            spen_margin_m: 0.02,
            self_margin_m: 0.001,
            self_collision,
            link_colliders,
            link_trees,
            link_spheres,
            self_scratch: Vec::new(),
            steering: Steering::default(),
            spen_pairs: (0..kp.len())
                .flat_map(|a| (a + 1..kp.len()).map(move |b| (a, b)))
                .filter(|&(a, b)| kp[a].finger != kp[b].finger)
                .map(|(a, b)| (a as u16, b as u16))
                .collect(),
            keypoints: kp,
            grid: PointGrid::new(points, 0.01),
            lower,
            upper,
            depth: vec![(0.0, u32::MAX); points.len()],
            touched: Vec::new(),
            pen_lists: vec![(None, Vec::new()); colliders.len()],
            pen_list_margin_m: 0.004,
            cache: EvalCache::default(),
            sdf_hints: vec![None; hand.contact_candidates.len()],
            colliders,
        }
    }

    /// Deepest penetration of an object cloud point into the hand at the last evaluation, m.
    pub fn max_point_depth(&self) -> f64 {
        self.touched
            .iter()
            .map(|&i| self.depth[i as usize].0)
            .fold(0.0, f64::max)
    }

    /// Dimension of the parameter vector: 9 + dof.
    pub fn dim(&self) -> usize {
        9 + self.hand.dof()
    }

    /// Evaluate the terms at `x` for the contact candidates `contacts`; when `grad` is given, it
    /// receives the gradient of the weighted total (length [`GraspEnergy::dim`]).
    pub fn evaluate(&mut self, x: &[f64], contacts: &[usize], grad: Option<&mut [f64]>) -> Terms {
        let terms = self.values(x, contacts);
        if let Some(out) = grad {
            self.gradient_at_last(out);
        }
        terms
    }

    /// The gradient of the weighted total at the last evaluated `x` and contacts (what
    /// [`GraspEnergy::evaluate`] with a gradient would give there, bit for bit), from what that
    /// evaluation kept: the optimiser asks for it only when it accepts a step.
    pub fn gradient_at_last(&mut self, out: &mut [f64]) {
        let dof = self.hand.dof();
        let w = self.weights;
        let c = &self.cache;
        assert!(c.valid, "gradient_at_last before any evaluation");
        let (wrist, fk) = (&c.wrist, &c.fk);
        // gradient in twist coordinates [δt, δθ, q]
        let mut g = DVector::<f64>::zeros(6 + dof);
        let add = |g: &mut DVector<f64>, row: &nalgebra::RowVector3<f64>, jac: &Matrix3xX<f64>| {
            *g += (row * jac).transpose();
        };
        // E_dis, then E_fc: ∂E_fc/∂x_i = 2Fᵀ H_i + 2Mᵀ(−[n_i]× + [x_i]× H_i)
        let js: Vec<Matrix3xX<f64>> = c
            .contacts
            .iter()
            .map(|&ci| {
                let cc = &self.hand.contact_candidates[ci];
                self.hand.object_point_jacobian(wrist, fk, cc.link, &cc.p_link).1
            })
            .collect();
        for i in 0..js.len() {
            add(
                &mut g,
                &(c.ns[i].transpose() * (w.dis * c.ds[i].signum())),
                &js[i],
            );
        }
        for i in 0..js.len() {
            let row = (c.f.transpose() * c.hs[i]) * 2.0
                + (c.m.transpose() * (-skew(&c.ns[i]) + skew(&c.xs[i].coords) * c.hs[i])) * 2.0;
            add(&mut g, &row, &js[i]);
        }
        // E_pen over the penetrating points, ascending
        for &pi in &self.touched {
            let pi = pi as usize;
            let (_, k) = self.depth[pi];
            let (l, ci, _) = self.colliders[k as usize];
            let col = &self.hand.tree.links[l].colliders[ci];
            let object_from_shape = c.object_from_link[l] * col.link_from_shape;
            let y = object_from_shape.inverse() * self.points[pi];
            let (_, gy) = shape_sdf_grad(&col.shape, &y);
            let gw = object_from_shape.rotation * gy;
            let p_link = c.object_from_link[l].inverse() * self.points[pi];
            let (_, jac) = self.hand.object_point_jacobian(wrist, fk, l, &p_link);
            // d(depth) = ∇s_w · (velocity of the link's material point at p)
            add(&mut g, &(gw.transpose() * w.pen), &jac);
        }
        // E_spen over the pairs within the margin
        for &(a, b, u) in &c.spen {
            let (ka, kb) = (&self.keypoints[a], &self.keypoints[b]);
            let (_, ja) = self.hand.object_point_jacobian(wrist, fk, ka.link, &ka.p_link);
            let (_, jb) = self.hand.object_point_jacobian(wrist, fk, kb.link, &kb.p_link);
            let row = u.transpose() * (-w.spen);
            add(&mut g, &row, &ja);
            add(&mut g, &(-row), &jb);
        }
        // E_self: a point p of link a near link l's primitive S: d(δ − s_S(p)) = −∇s·(v_a(p) − v_l(p))
        for &(pi, l, ci) in &c.selfc {
            let hp = &self.hand.surface_points[pi as usize];
            let col = &self.hand.tree.links[l].colliders[ci];
            let object_from_shape = c.object_from_link[l] * col.link_from_shape;
            let x = c.object_from_link[hp.link] * hp.p_link;
            let (_, gy) = shape_sdf_grad(&col.shape, &(object_from_shape.inverse() * x));
            let row = (object_from_shape.rotation * gy).transpose() * w.self_pen;
            let (_, ja) = self.hand.object_point_jacobian(wrist, fk, hp.link, &hp.p_link);
            let (_, jl) =
                self.hand
                    .object_point_jacobian(wrist, fk, l, &(c.object_from_link[l].inverse() * x));
            add(&mut g, &(-row), &ja);
            add(&mut g, &row, &jl);
        }
        // steering
        if let (Some((l, p, wp)), Some((d, n))) = (self.steering.palm, c.palm) {
            let (_, jp) = self.hand.object_point_jacobian(wrist, fk, l, &p);
            add(&mut g, &(n.transpose() * (wp * d.signum())), &jp);
        }
        for &(k, n) in &c.avoid {
            let (l, p) = self.steering.avoid[k];
            let (_, ja) = self.hand.object_point_jacobian(wrist, fk, l, &p);
            add(&mut g, &(n.transpose() * (-self.steering.avoid_weight)), &ja);
        }
        // E_joints
        for (k, &qk) in c.x[9..].iter().enumerate() {
            if qk > self.upper[k] {
                g[6 + k] += w.joints;
            } else if qk < self.lower[k] {
                g[6 + k] -= w.joints;
            }
        }
        let (_, om) = rot6d(&c.x[3..9]);
        out[..3].copy_from_slice(g.rows(0, 3).as_slice());
        let gth = V3::new(g[3], g[4], g[5]);
        for k in 0..6 {
            out[3 + k] = gth.dot(&om[k]);
        }
        out[9..].copy_from_slice(g.rows(6, dof).as_slice());
    }

    /// The object cloud points inside a hand primitive at the last evaluation, in ascending
    /// point order: each point's index, its depth (m) and the depth's derivative over
    /// `[δt, δθ, q]` (the convention of [`HandModel::object_point_jacobian`]; object frame).
    pub fn penetration_rows(&self) -> Vec<(usize, f64, nalgebra::RowDVector<f64>)> {
        let c = &self.cache;
        assert!(c.valid, "penetration_rows before any evaluation");
        self.touched
            .iter()
            .map(|&pi| {
                let pi = pi as usize;
                let (depth, k) = self.depth[pi];
                let (l, ci, _) = self.colliders[k as usize];
                let col = &self.hand.tree.links[l].colliders[ci];
                let object_from_shape = c.object_from_link[l] * col.link_from_shape;
                let (_, gy) = shape_sdf_grad(&col.shape, &(object_from_shape.inverse() * self.points[pi]));
                let gw = object_from_shape.rotation * gy;
                let (_, jac) = self.hand.object_point_jacobian(
                    &c.wrist,
                    &c.fk,
                    l,
                    &(c.object_from_link[l].inverse() * self.points[pi]),
                );
                (pi, depth, gw.transpose() * jac)
            })
            .collect()
    }

    /// The depths (m) of the object cloud points inside a hand primitive at the last
    /// evaluation, with the points' indices, in ascending point order (what
    /// [`GraspEnergy::penetration_rows`] gives, without the derivatives).
    pub fn penetration_depths(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.touched
            .iter()
            .map(|&pi| (pi as usize, self.depth[pi as usize].0))
    }

    /// The contact points at the last evaluation: each one's signed distance to the object (m)
    /// and its derivative over `[δt, δθ, q]`.
    pub fn contact_rows(&self) -> Vec<(f64, nalgebra::RowDVector<f64>)> {
        let c = &self.cache;
        assert!(c.valid, "contact_rows before any evaluation");
        c.contacts
            .iter()
            .enumerate()
            .map(|(i, &ci)| {
                let cc = &self.hand.contact_candidates[ci];
                let (_, jac) = self
                    .hand
                    .object_point_jacobian(&c.wrist, &c.fk, cc.link, &cc.p_link);
                (c.ds[i], c.ns[i].transpose() * jac)
            })
            .collect()
    }

    /// The terms at `x`, keeping in the cache what [`GraspEnergy::gradient_at_last`] needs.
    fn values(&mut self, x: &[f64], contacts: &[usize]) -> Terms {
        let wrist = pose_from_x(x);
        let q = &x[9..];
        let fk = self.hand.forward(q);
        let mut terms = Terms::default();
        let mut cache = std::mem::take(&mut self.cache);
        cache.valid = false;
        cache.x.clear();
        cache.x.extend_from_slice(x);
        cache.contacts.clear();
        cache.contacts.extend_from_slice(contacts);
        cache.xs.clear();
        cache.ns.clear();
        cache.hs.clear();
        cache.ds.clear();
        cache.spen.clear();
        cache.selfc.clear();
        cache.avoid.clear();
        cache.palm = None;

        // --- contacts: E_fc and E_dis
        for &c in contacts {
            let cc = &self.hand.contact_candidates[c];
            let xi = wrist * (fk[cc.link] * cc.p_link);
            // the candidate's nearest surface point at the last evaluation bounds the search
            let (d, n, h, q) = self
                .sdf
                .distance_gradient_hessian_near(&xi, self.sdf_hints[c].as_ref());
            self.sdf_hints[c] = q;
            terms.dis += d.abs();
            cache.xs.push(xi);
            cache.ns.push(n);
            cache.hs.push(h);
            cache.ds.push(d);
        }
        let f: V3 = cache.ns.iter().sum();
        let m: V3 = cache
            .xs
            .iter()
            .zip(&cache.ns)
            .map(|(x, n)| x.coords.cross(n))
            .sum();
        terms.fc = f.norm_squared() + m.norm_squared();
        (cache.f, cache.m) = (f, m);

        // --- E_pen: deepest penetration of each object point into the hand's primitives
        // reset only the entries the last evaluation wrote
        for &i in &self.touched {
            self.depth[i as usize] = (0.0, u32::MAX);
        }
        self.touched.clear();
        let object_from_link: Vec<Pose> = fk.iter().map(|t| wrist * t).collect();
        for (k, &(l, ci, rad)) in self.colliders.iter().enumerate() {
            let col = &self.hand.tree.links[l].colliders[ci];
            let object_from_shape = object_from_link[l] * col.link_from_shape;
            let centre = object_from_shape * P3::origin();
            let (points, depth, touched) = (self.points, &mut self.depth, &mut self.touched);
            let rot = object_from_shape.rotation.to_rotation_matrix();
            // shape frame: y = Rᵀ (p − centre)
            let rt = rot.matrix().transpose();
            let shape = &col.shape;
            let mut visit = |pi: usize| {
                if let Some(s) = inside_distance(shape, &(rt * (points[pi] - centre)))
                    && -s > depth[pi].0
                {
                    if depth[pi].1 == u32::MAX {
                        touched.push(pi as u32);
                    }
                    depth[pi] = (-s, k as u32);
                }
            };
            // the neighbour list holds every point within `margin` of the primitive where the
            // list was made; while no point of the primitive has moved `margin` since, every
            // point inside it now is on the list (a point inside is within the move of the old
            // primitive). The move is bounded by |Δcentre| + 2 sin(Δθ/2)·(bounding radius).
            let margin = self.pen_list_margin_m;
            let (built, list) = &mut self.pen_lists[k];
            let moved = built.map(|b: Pose| {
                let rel = b.rotation.inverse() * object_from_shape.rotation;
                (centre - b.translation.vector).coords.norm() + 2.0 * rel.imag().norm() * rad
            });
            if moved.is_some_and(|m| m < margin) {
                for &pi in list.iter() {
                    visit(pi as usize);
                }
                continue;
            }
            // rebuild: the points of the grid cells over the primitive's object-frame box,
            // dilated by the margin, that lie within the margin of it
            list.clear();
            *built = (margin > 0.0).then_some(object_from_shape);
            let ext = crate::hand::shape_aabb_half_extents(shape, rot.matrix())
                .unwrap_or(V3::repeat(rad))
                .inf(&V3::repeat(rad))
                + V3::repeat(margin);
            let (lo, hi) = (centre - ext, centre + ext);
            self.grid.for_each_in_box(&lo, &hi, |pi| {
                let p = &points[pi];
                if p.x < lo.x || p.y < lo.y || p.z < lo.z || p.x > hi.x || p.y > hi.y || p.z > hi.z {
                    return;
                }
                if crate::hand::shape_signed_distance(shape, &(rt * (p - centre)).into()) < margin {
                    list.push(pi as u32);
                    visit(pi);
                }
            });
        }
        // ascending point order, as a scan of all points would sum them
        self.touched.sort_unstable();
        for &pi in &self.touched {
            terms.pen += self.depth[pi as usize].0;
        }

        // --- E_spen: keypoints of different fingers closer than the margin
        let kp: Vec<P3> = self
            .keypoints
            .iter()
            .map(|k| object_from_link[k.link] * k.p_link)
            .collect();
        // the pairs of different fingers, in (a, b) order; the square test only skips the
        // square root for pairs certainly beyond the margin
        let far2 = self.spen_margin_m * self.spen_margin_m * (1.0 + 1e-9);
        for &(a, b) in &self.spen_pairs {
            let (a, b) = (a as usize, b as usize);
            let v = kp[a] - kp[b];
            if v.norm_squared() >= far2 {
                continue;
            }
            let dist = v.norm();
            if dist < self.spen_margin_m && dist > 1e-9 {
                terms.spen += self.spen_margin_m - dist;
                cache.spen.push((a, b, v / dist));
            }
        }

        // --- E_self: surface points of one link of a counted pair near the other's primitives
        // (a point cluster is tested against a primitive only when their spheres come within
        // the margin; a point counts once, at its nearest primitive of the other link)
        let margin = self.self_margin_m;
        let mut scratch = std::mem::take(&mut self.self_scratch);
        let rot: Vec<Matrix3<f64>> = fk
            .iter()
            .map(|t| *t.rotation.to_rotation_matrix().matrix())
            .collect();
        let at = |l: usize, p: &P3| P3::from(rot[l] * p.coords + fk[l].translation.vector);
        let link_c: Vec<Option<(P3, f64)>> = self
            .link_spheres
            .iter()
            .enumerate()
            .map(|(l, s)| s.map(|(c, r)| (at(l, &c), r)))
            .collect();
        // each primitive's centre and Rᵀ (shape frame: y = Rᵀ (p − centre)), wrist frame
        let prims: Vec<Vec<(usize, f64, P3, Matrix3<f64>)>> = self
            .link_colliders
            .iter()
            .enumerate()
            .map(|(l, cs)| {
                cs.iter()
                    .map(|&(ci, r)| {
                        let lfs = &self.hand.tree.links[l].colliders[ci].link_from_shape;
                        (
                            ci,
                            r,
                            at(l, &P3::from(lfs.translation.vector)),
                            (rot[l] * lfs.rotation.to_rotation_matrix().matrix()).transpose(),
                        )
                    })
                    .collect()
            })
            .collect();
        let mut stack = Vec::new();
        for (a, b) in self.self_collision.link_pairs() {
            let (Some((ca, ra)), Some((cb, rb))) = (link_c[a], link_c[b]) else {
                continue;
            };
            if (ca - cb).norm() - ra - rb >= margin {
                continue;
            }
            for (pl, other) in [(a, b), (b, a)] {
                scratch.clear();
                let tree = &self.link_trees[pl];
                for &(ci, r, centre, rt) in &prims[other] {
                    let shape = &self.hand.tree.links[other].colliders[ci].shape;
                    stack.clear();
                    if !tree.is_empty() {
                        stack.push(0usize);
                    }
                    // down the tree of `pl`'s points: the signed distance is 1-Lipschitz, so
                    // no point of a sphere comes within the margin when its centre is farther
                    // than that plus its radius
                    while let Some(k) = stack.pop() {
                        let node = &tree[k];
                        let g = at(pl, &node.centre);
                        if (g - centre).norm() - node.radius - r >= margin
                            || crate::hand::shape_signed_distance(shape, &P3::from(rt * (g - centre)))
                                - node.radius
                                >= margin
                        {
                            continue;
                        }
                        match node.children {
                            Some((x, y)) => stack.extend([x, y]),
                            None => {
                                for &pi in &node.points {
                                    let p = at(pl, &self.hand.surface_points[pi as usize].p_link);
                                    let d = crate::hand::shape_signed_distance(
                                        shape,
                                        &P3::from(rt * (p - centre)),
                                    );
                                    if d < margin {
                                        scratch.push((pi, d, other, ci));
                                    }
                                }
                            }
                        }
                    }
                }
                // the nearest primitive per point, points ascending
                scratch.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)).then(x.3.cmp(&y.3)));
                let mut last = u32::MAX;
                for &(pi, d, other, ci) in &scratch {
                    if pi != last {
                        terms.self_pen += margin - d;
                        cache.selfc.push((pi, other, ci));
                        last = pi;
                    }
                }
            }
        }
        self.self_scratch = scratch;

        // --- steering terms (type-aware synthesis), added to E_fc's slot of the total
        if let Some((l, p, wp)) = self.steering.palm {
            let xp = wrist * (fk[l] * p);
            let (d, n) = self.sdf.distance_and_gradient(&xp);
            terms.fc += wp * d.abs();
            cache.palm = Some((d, n));
        }
        for (k, &(l, p)) in self.steering.avoid.iter().enumerate() {
            let xa = wrist * (fk[l] * p);
            let (d, n) = self.sdf.distance_and_gradient(&xa);
            if d < self.steering.avoid_margin_m {
                terms.fc += self.steering.avoid_weight * (self.steering.avoid_margin_m - d);
                cache.avoid.push((k, n));
            }
        }

        // --- E_joints
        for (k, &qk) in q.iter().enumerate() {
            if qk > self.upper[k] {
                terms.joints += qk - self.upper[k];
            } else if qk < self.lower[k] {
                terms.joints += self.lower[k] - qk;
            }
        }

        cache.wrist = wrist;
        cache.fk = fk;
        cache.object_from_link = object_from_link;
        cache.valid = true;
        self.cache = cache;
        terms
    }
}
