//! Hands: a URDF (kinematics and primitive collision geometry) plus a sidecar (finger roles,
//! fingertips, palm, approach direction, contact candidates, open pose).
//!
//! # Concepts
//! - **Wrist frame**: the URDF root link's frame. A grasp places it in the object frame as
//!   `object_from_wrist`.
//! - **Semantic classes**: `0 none, 1 thumb, 2 index, 3 middle, 4 ring, 5 little` for every hand;
//!   a link belongs to at most one finger. Palm links are flagged separately.
//! - **Actuated joints** `q` (rad): movable non-mimic joints in URDF order; mimic joints follow.
//! - **Surface points**: area-weighted samples of every link's collision primitives (link frame,
//!   with outward normals and class), for contact maps and the hand point cloud.
//! - **Contact candidates**: points on the palmar faces of the finger phalanges, from which grasp
//!   synthesis picks its contact points (DexGraspNet style).

pub mod builtin;
mod collision;
mod model;
pub mod shapes;
pub mod sidecar;

use std::path::{Path, PathBuf};

pub use collision::{SelfCollision, SelfContact, parry_shape};
pub use model::{Collider, HandError, Joint, JointKind, KinematicTree, Link, Shape};
pub use shapes::{
    collider_mesh, collider_signed_distance, shape_aabb_half_extents, shape_sdf_grad, shape_signed_distance,
};
pub use sidecar::{CLASS_NAMES, FingerRole, Sidecar};

use crate::geometry::sampling::{farthest_point_sampling, sample_surface};
use crate::math::Portable as _;
use crate::math::{P3, Pose, V3, skew};
use crate::rng::{Stage, fnv1a64, stream};

/// A link's colliders as one mesh, link frame, with the collider index of every face.
struct LinkMesh {
    mesh: crate::geometry::mesh::Mesh,
    face_collider: Vec<usize>,
}

/// A finger resolved against the tree.
#[derive(Clone, Debug)]
pub struct Finger {
    /// Canonical role.
    pub role: FingerRole,
    /// Link indices of the finger.
    pub links: Vec<usize>,
    /// Link indices that carry contact candidates.
    pub contact_links: Vec<usize>,
    /// Fingertip link index.
    pub tip_link: usize,
    /// Fingertip point in the tip link's frame, m.
    pub tip_point: P3,
}

/// A point on the hand surface (link frame) with its outward normal and labels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandPoint {
    /// Link index.
    pub link: usize,
    /// Position, link frame, m.
    pub p_link: P3,
    /// Outward unit normal, link frame.
    pub n_link: V3,
    /// Semantic class of the link's finger (0 if none).
    pub class: u8,
    /// On a palm link.
    pub palm: bool,
}

/// A complete hand model.
#[derive(Clone, Debug)]
pub struct HandModel {
    /// Hand name.
    pub name: String,
    /// The kinematic tree.
    pub tree: KinematicTree,
    /// Fingers in sidecar order.
    pub fingers: Vec<Finger>,
    /// Palm link index.
    pub palm_link: usize,
    /// Approach direction (palm normal), wrist frame, unit.
    pub approach_wrist: V3,
    /// Open pose, actuated joints, rad.
    pub open_pose: Vec<f64>,
    /// Semantic class per link.
    pub link_class: Vec<u8>,
    /// Contact candidates (points on palmar faces), with their class.
    pub contact_candidates: Vec<HandPoint>,
    /// Surface points of all links.
    pub surface_points: Vec<HandPoint>,
    /// The sidecar file (or `builtin:NAME/…`).
    pub sidecar_path: PathBuf,
    /// The URDF file.
    pub urdf_path: PathBuf,
    /// URDF text as read.
    pub urdf_text: String,
    /// Sidecar text as read.
    pub sidecar_text: String,
    /// The sidecar's `default_effort`: a joint drive's torque cap (N m; N prismatic) where the
    /// URDF gives none; `None` leaves it to Q1's settings.
    pub default_effort: Option<f64>,
}

impl HandModel {
    /// Load a hand from its sidecar file (the URDF path is read from it).
    pub fn load(sidecar_path: &Path) -> Result<Self, HandError> {
        let text = std::fs::read_to_string(sidecar_path)
            .map_err(|e| HandError::new(sidecar_path, "file", format!("cannot read ({e})")))?;
        let sc: Sidecar = toml::from_str(&text).map_err(|e| toml_error(sidecar_path, &text, &e))?;
        let urdf_path = sidecar_path.parent().unwrap_or(Path::new(".")).join(&sc.urdf);
        let urdf_text = std::fs::read_to_string(&urdf_path).map_err(|e| {
            HandError::new(
                &urdf_path,
                "file",
                format!("cannot read ({e}); named by 'urdf' in {}", sidecar_path.display()),
            )
        })?;
        Self::from_parts(sc, text, urdf_text, sidecar_path.to_path_buf(), urdf_path)
    }

    /// Build from sidecar and URDF texts; the paths name them in errors.
    pub fn from_texts(
        sidecar_text: &str,
        sidecar_path: &Path,
        urdf_text: &str,
        urdf_path: &Path,
    ) -> Result<Self, HandError> {
        let sc: Sidecar =
            toml::from_str(sidecar_text).map_err(|e| toml_error(sidecar_path, sidecar_text, &e))?;
        Self::from_parts(
            sc,
            sidecar_text.into(),
            urdf_text.into(),
            sidecar_path.into(),
            urdf_path.into(),
        )
    }

    fn from_parts(
        sc: Sidecar,
        sidecar_text: String,
        urdf_text: String,
        sidecar_path: PathBuf,
        urdf_path: PathBuf,
    ) -> Result<Self, HandError> {
        let tree = KinematicTree::from_urdf_str(&urdf_text, &urdf_path)?;
        let sp = &sidecar_path;
        let link = |field: &str, name: &str| {
            tree.link_index(name).ok_or_else(|| {
                HandError::new(
                    sp,
                    field,
                    format!("unknown link '{name}' (not in {})", urdf_path.display()),
                )
            })
        };
        let palm_link = link("palm_link", &sc.palm_link)?;
        let a = V3::from(sc.approach);
        if !(a.norm() > 1e-9) {
            return Err(HandError::new(sp, "approach", "must be a non-zero vector"));
        }
        if sc.fingers.is_empty() {
            return Err(HandError::new(
                sp,
                "fingers",
                "the sidecar lists no [[fingers]]: a hand needs at least one finger with contact candidates",
            ));
        }
        let mut link_class = vec![0u8; tree.links.len()];
        let mut fingers = Vec::new();
        let mut seen_roles = std::collections::BTreeSet::new();
        for (fi, f) in sc.fingers.iter().enumerate() {
            if !seen_roles.insert(f.role) {
                return Err(HandError::new(
                    sp,
                    format!("fingers[{fi}].role"),
                    format!("role '{}' is used twice", f.role.name()),
                ));
            }
            let links = f
                .links
                .iter()
                .map(|n| link(&format!("fingers[{fi}].links"), n))
                .collect::<Result<Vec<_>, _>>()?;
            for &l in &links {
                if link_class[l] != 0 {
                    return Err(HandError::new(
                        sp,
                        format!("fingers[{fi}].links"),
                        format!("link '{}' already belongs to another finger", tree.links[l].name),
                    ));
                }
                link_class[l] = f.role.class();
            }
            let contact_links = match &f.contact_links {
                Some(c) => c
                    .iter()
                    .map(|n| link(&format!("fingers[{fi}].contact_links"), n))
                    .collect::<Result<Vec<_>, _>>()?,
                // the finger's links that have collision geometry (a published URDF's tip link
                // is often a bare frame); an explicit list naming such a link stays an error
                None => {
                    let with: Vec<usize> = links
                        .iter()
                        .copied()
                        .filter(|&l| !tree.links[l].colliders.is_empty())
                        .collect();
                    if with.is_empty() {
                        return Err(HandError::new(
                            sp,
                            format!("fingers[{fi}].links"),
                            "none of the finger's links has collision geometry to place contact candidates on",
                        ));
                    }
                    with
                }
            };
            let tip_link = link(&format!("fingers[{fi}].tip_link"), &f.tip_link)?;
            fingers.push(Finger {
                role: f.role,
                links,
                contact_links,
                tip_link,
                tip_point: P3::from(f.tip_point),
            });
        }
        if let Some(e) = sc.default_effort
            && !(e > 0.0 && e.is_finite())
        {
            return Err(HandError::new(
                sp,
                "default_effort",
                format!("must be a positive torque in N m, not {e}"),
            ));
        }
        let (lo, hi) = tree.limits();
        let mut open_pose = vec![0.0; tree.dof()];
        for (name, v) in &sc.open_pose {
            let j = tree
                .joint_index(name)
                .ok_or_else(|| HandError::new(sp, format!("open_pose.{name}"), "unknown joint"))?;
            let a = tree.actuated.iter().position(|&x| x == j).ok_or_else(|| {
                HandError::new(
                    sp,
                    format!("open_pose.{name}"),
                    "joint is not actuated (fixed or mimic)",
                )
            })?;
            open_pose[a] = *v;
        }
        for (k, q) in open_pose.iter_mut().enumerate() {
            *q = q.clamp(lo[k], hi[k]);
        }
        let mut hand = HandModel {
            name: sc.name.clone(),
            tree,
            fingers,
            palm_link,
            approach_wrist: a.normalize(),
            open_pose,
            link_class,
            contact_candidates: Vec::new(),
            surface_points: Vec::new(),
            sidecar_path,
            urdf_path,
            urdf_text,
            sidecar_text,
            default_effort: sc.default_effort,
        };
        hand.surface_points = hand.sample_surface_points(sc.surface_points);
        hand.contact_candidates = hand.make_contact_candidates(&sc)?;
        Ok(hand)
    }

    /// Number of actuated joints.
    pub fn dof(&self) -> usize {
        self.tree.dof()
    }

    /// Names of the actuated joints, in order.
    pub fn joint_names(&self) -> Vec<String> {
        self.tree
            .actuated
            .iter()
            .map(|&j| self.tree.joints[j].name.clone())
            .collect()
    }

    /// `wrist_from_link` for every link.
    pub fn forward(&self, q: &[f64]) -> Vec<Pose> {
        self.tree.forward(q)
    }

    /// Fingertip reference points in the wrist frame, in finger order.
    pub fn fingertips(&self, fk: &[Pose]) -> Vec<(FingerRole, P3)> {
        self.fingers
            .iter()
            .map(|f| (f.role, fk[f.tip_link] * f.tip_point))
            .collect()
    }

    /// A point on a link in the object frame and its Jacobian (3 × (6 + dof)) with respect to
    /// `[δt (m), δθ (rad), q]`: the wrist pose perturbed as `object_from_wrist' =
    /// (exp(δθ×)·R, t + δt)` (rotation about object-frame axes through the wrist origin), then
    /// the actuated joints.
    pub fn object_point_jacobian(
        &self,
        object_from_wrist: &Pose,
        fk: &[Pose],
        link: usize,
        p_link: &P3,
    ) -> (P3, nalgebra::Matrix3xX<f64>) {
        let (p_w, jq) = self.tree.point_jacobian(fk, link, p_link);
        let x = object_from_wrist * p_w;
        let r = object_from_wrist.rotation.to_rotation_matrix();
        let mut j = nalgebra::Matrix3xX::zeros(6 + self.dof());
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&nalgebra::Matrix3::identity());
        let rel = x - object_from_wrist.translation.vector;
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&rel.coords)));
        j.view_mut((0, 6), (3, self.dof())).copy_from(&(r.matrix() * jq));
        (x, j)
    }

    /// Apply a step `[δt, δθ, δq]` in the convention of [`HandModel::object_point_jacobian`]
    /// (wrist translation, wrist rotation about the object frame's axes, joints) to a wrist pose
    /// and joints: the translation and the rotation clamped to `max_step_m` and `max_step_rad`,
    /// the joints to their limits.
    pub fn apply_step(
        &self,
        object_from_wrist: &Pose,
        q: &[f64],
        step: &nalgebra::DVector<f64>,
        max_step_m: f64,
        max_step_rad: f64,
    ) -> (Pose, Vec<f64>) {
        let (lo, hi) = self.tree.limits();
        let mut dt = V3::new(step[0], step[1], step[2]);
        if dt.norm() > max_step_m {
            dt *= max_step_m / dt.norm();
        }
        let mut dth = V3::new(step[3], step[4], step[5]);
        if dth.norm() > max_step_rad {
            dth *= max_step_rad / dth.norm();
        }
        let rot = if dth == V3::zeros() {
            object_from_wrist.rotation
        } else {
            nalgebra::UnitQuaternion::from_scaled_axis(dth) * object_from_wrist.rotation
        };
        let w = Pose::from_parts(
            nalgebra::Translation3::from(object_from_wrist.translation.vector + dt),
            rot,
        );
        let q2 = q
            .iter()
            .enumerate()
            .map(|(k, v)| (v + step[6 + k]).clamp(lo[k], hi[k]))
            .collect();
        (w, q2)
    }

    fn sample_surface_points(&self, total: usize) -> Vec<HandPoint> {
        let mut rng = stream(0, Stage::HandPoints, fnv1a64(self.name.as_bytes()));
        let meshes: Vec<(usize, LinkMesh)> = (0..self.tree.links.len())
            .filter(|&l| !self.tree.links[l].colliders.is_empty())
            .map(|l| (l, self.link_mesh(l)))
            .collect();
        let areas: Vec<f64> = meshes.iter().map(|(_, m)| m.mesh.area()).collect();
        let sum: f64 = areas.iter().sum();
        if sum <= 0.0 {
            return Vec::new();
        }
        // largest-remainder allocation, at least one point per link
        let raw: Vec<f64> = areas.iter().map(|a| a / sum * total as f64).collect();
        let mut alloc: Vec<usize> = raw.iter().map(|r| (r.floor() as usize).max(1)).collect();
        let mut order: Vec<usize> = (0..raw.len()).collect();
        order.sort_by(|&a, &b| {
            (raw[b] - raw[b].floor())
                .total_cmp(&(raw[a] - raw[a].floor()))
                .then(a.cmp(&b))
        });
        let mut k = 0;
        while alloc.iter().sum::<usize>() < total && !order.is_empty() {
            alloc[order[k % order.len()]] += 1;
            k += 1;
        }
        let mut out = Vec::with_capacity(total);
        for ((link, mesh), n) in meshes.iter().zip(alloc) {
            let pts = self.link_surface_samples(*link, mesh, n * 8, &mut rng);
            let pos: Vec<P3> = pts.iter().map(|x| x.0).collect();
            for i in farthest_point_sampling(&pos, n, 0) {
                out.push(self.hand_point(*link, pts[i].0, pts[i].1));
            }
        }
        out
    }

    fn hand_point(&self, link: usize, p: P3, n: V3) -> HandPoint {
        HandPoint {
            link,
            p_link: p,
            n_link: n,
            class: self.link_class[link],
            palm: link == self.palm_link,
        }
    }

    /// All colliders of a link as one mesh (link frame), with the collider of each face.
    fn link_mesh(&self, link: usize) -> LinkMesh {
        let mut mesh = crate::geometry::mesh::Mesh::default();
        let mut face_collider = Vec::new();
        for (ci, c) in self.tree.links[link].colliders.iter().enumerate() {
            let cm = collider_mesh(c);
            face_collider.extend(std::iter::repeat_n(ci, cm.triangles.len()));
            mesh.append(&cm);
        }
        LinkMesh { mesh, face_collider }
    }

    /// Dense samples on a link's colliders, projected onto the exact primitive surfaces, minus
    /// those inside another collider of the same link.
    fn link_surface_samples(
        &self,
        link: usize,
        lm: &LinkMesh,
        n: usize,
        rng: &mut crate::rng::StreamRng,
    ) -> Vec<(P3, V3)> {
        let cols = &self.tree.links[link].colliders;
        sample_surface(&lm.mesh, n, rng)
            .into_iter()
            .filter_map(|s| {
                let ci = lm.face_collider[s.face as usize];
                let (p, nrm) = shapes::project_to_surface(&cols[ci], s.p, s.n);
                let inside_other = cols
                    .iter()
                    .enumerate()
                    .any(|(cj, c)| cj != ci && shapes::collider_signed_distance(c, &p) < -1e-4);
                (!inside_other).then_some((p, nrm))
            })
            .collect()
    }

    fn make_contact_candidates(&self, sc: &Sidecar) -> Result<Vec<HandPoint>, HandError> {
        let fk0 = self.forward(&vec![0.0; self.dof()]);
        let mut rng = stream(1, Stage::HandPoints, fnv1a64(self.name.as_bytes()));
        let mut out = Vec::new();
        for (fi, (f, spec)) in self.fingers.iter().zip(&sc.fingers).enumerate() {
            let per_link = spec.contacts_per_link.unwrap_or(sc.contacts_per_link);
            for &l in &f.contact_links {
                let lname = &self.tree.links[l].name;
                if let Some(explicit) = spec.contacts.iter().find(|c| &c.link == lname) {
                    for p in &explicit.points {
                        let p = P3::from(*p);
                        let n = shapes::link_normal_at(&self.tree.links[l].colliders, &p);
                        out.push(self.hand_point(l, p, n));
                    }
                    continue;
                }
                if self.tree.links[l].colliders.is_empty() {
                    return Err(HandError::new(
                        &self.sidecar_path,
                        format!("fingers[{fi}].contact_links"),
                        format!("link '{lname}' has no collision geometry to place contact candidates on"),
                    ));
                }
                let palmar_w = match spec.palmar {
                    Some(p) => V3::from(p).normalize(),
                    None => self.auto_palmar_along(&fk0, l, &f.links).ok_or_else(|| HandError::new(&self.sidecar_path, format!("fingers[{fi}].palmar"), format!("cannot infer the palmar direction of link '{lname}' from its joint or the joints after it in the finger; give 'palmar'")))?,
                };
                let palmar_l = fk0[l].rotation.inverse() * palmar_w;
                let dense = self.link_surface_samples(l, &self.link_mesh(l), 400, &mut rng);
                let cos_max = (45f64).to_radians().cos_p();
                let mut facing: Vec<(P3, V3)> = dense
                    .iter()
                    .copied()
                    .filter(|(_, n)| n.dot(&palmar_l) >= cos_max)
                    .collect();
                if facing.len() < per_link {
                    facing = dense.clone();
                    facing.sort_by(|a, b| b.1.dot(&palmar_l).total_cmp(&a.1.dot(&palmar_l)));
                    facing.truncate(per_link.max(1) * 4);
                }
                let pos: Vec<P3> = facing.iter().map(|x| x.0).collect();
                for i in farthest_point_sampling(&pos, per_link, 0) {
                    out.push(self.hand_point(l, facing[i].0, facing[i].1));
                }
            }
        }
        Ok(out)
    }

    /// The direction a link's collider centroid moves when its own joint turns positively,
    /// wrist frame, at pose `fk`.
    /// [`Self::auto_palmar`] of `link`, or where its joint does not tell (a joint that is not
    /// revolute, such as a slide, or the geometry on its axis, as on a knuckle link behind an
    /// abduction joint) that of the next link of the finger (`finger_links`) whose joint does:
    /// the next joint that flexes.
    fn auto_palmar_along(&self, fk: &[Pose], link: usize, finger_links: &[usize]) -> Option<V3> {
        let mut l = link;
        loop {
            if let Some(p) = self.auto_palmar(fk, l) {
                return Some(p);
            }
            // the finger link whose parent joint hangs from l
            l = *finger_links.iter().find(|&&c| {
                self.tree.links[c]
                    .parent_joint
                    .is_some_and(|j| self.tree.joints[j].parent == l)
            })?;
        }
    }

    fn auto_palmar(&self, fk: &[Pose], link: usize) -> Option<V3> {
        let j = &self.tree.joints[self.tree.links[link].parent_joint?];
        if !matches!(j.kind, JointKind::Revolute | JointKind::Continuous) {
            return None;
        }
        let cols = &self.tree.links[link].colliders;
        let c_l = cols
            .iter()
            .map(|c| c.link_from_shape.translation.vector)
            .sum::<V3>()
            / cols.len().max(1) as f64;
        let c_w = fk[link] * P3::from(c_l);
        let axis_w = fk[j.child].rotation * j.axis.into_inner();
        let v = axis_w.cross(&(c_w - fk[j.child].translation.vector).coords);
        (v.norm() > 1e-6).then(|| v.normalize())
    }
}

impl HandModel {
    /// A hand by built-in name (`dlr_hit2`, `leap`) or path to a sidecar `.toml`
    /// ([`builtin::resolve`]).
    pub fn resolve(spec: &str) -> Result<Self, HandError> {
        builtin::resolve(spec)
    }
}

/// A TOML error as a [`HandError`]: the element is the line (and key, for unknown keys).
pub fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> HandError {
    let line = e
        .span()
        .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
    let msg = e.message().to_string();
    let key = msg
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next())
        .map(|k| format!(" key '{k}'"));
    let element = match line {
        Some(l) => format!("line {l}{}", key.unwrap_or_default()),
        None => key.map(|k| k.trim().to_string()).unwrap_or_else(|| "file".into()),
    };
    HandError::new(path, element, msg)
}
