//! A hand's kinematic tree read from URDF: links in topological order, joints with axes, limits
//! (rad or m) and mimic couplings, and primitive collision geometry per link.
//!
//! The root link's frame is the **wrist frame**. Each link's frame is its URDF frame, which is
//! also the frame of the joint that moves it. Actuated joints are the movable, non-mimic joints,
//! in URDF declaration order; every joint's position is `q_full[j] = mult · q_act[k] + offset`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::assets::loaders::{LoadError, geometry_mesh};
use crate::geometry::mesh::Mesh;
use crate::math::{Matrix3, P3, Pose, Unit, V3, pose_from_xyz_rpy};

/// A hand description error, naming the file and the element. Displays as
/// `element: reason: path`.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{element}: {reason}: {}", path.display())]
pub struct HandError {
    /// The URDF or sidecar file.
    pub path: PathBuf,
    /// The element at fault, e.g. `joint 'X_3'`, `link 'palm'`, `fingers[2].tip_link`.
    pub element: String,
    /// What is wrong.
    pub reason: String,
}

impl HandError {
    /// An error about `element` in `path`.
    pub fn new(path: &Path, element: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            element: element.into(),
            reason: reason.into(),
        }
    }
}

/// Joint type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// No motion.
    Fixed,
    /// Rotation about the axis, rad, limited.
    Revolute,
    /// Rotation about the axis, rad, unlimited.
    Continuous,
    /// Translation along the axis, m.
    Prismatic,
}

/// Collision geometry of a link, in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Box with half-extents, m.
    Box {
        /// half-extents
        half: V3,
    },
    /// Capsule along local z: segment from −half_length to +half_length, radius, m.
    Capsule {
        /// radius
        radius: f64,
        /// half-length of the segment
        half_length: f64,
    },
    /// Cylinder along local z, m.
    Cylinder {
        /// radius
        radius: f64,
        /// half-length
        half_length: f64,
    },
    /// Sphere, m.
    Sphere {
        /// radius
        radius: f64,
    },
    /// A triangle mesh (from a URDF mesh file), m.
    Mesh(Mesh),
}

/// One collision element: shape and its pose in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Collider {
    /// `link_from_shape`.
    pub link_from_shape: Pose,
    /// The shape.
    pub shape: Shape,
}

/// A link of the tree.
#[derive(Clone, Debug)]
pub struct Link {
    /// URDF name.
    pub name: String,
    /// Index of the joint whose child this link is (None for the root).
    pub parent_joint: Option<usize>,
    /// Collision geometry.
    pub colliders: Vec<Collider>,
    /// Mass, kg (0 when the URDF gives none).
    pub mass_kg: f64,
    /// Centre of mass in the link frame, m (the URDF's `<inertial><origin>`).
    pub com_link: P3,
    /// Inertia about the centre of mass, in the link frame's axes, kg m² (the URDF's
    /// `<inertia>` turned by its `<origin rpy>`; zero when the URDF gives none).
    pub inertia_kg_m2: Matrix3<f64>,
}

/// A joint of the tree.
#[derive(Clone, Debug)]
pub struct Joint {
    /// URDF name.
    pub name: String,
    /// Type.
    pub kind: JointKind,
    /// Parent link index.
    pub parent: usize,
    /// Child link index.
    pub child: usize,
    /// `parent_from_joint` at zero position (the URDF origin).
    pub parent_from_joint: Pose,
    /// Unit axis in the joint (= child link) frame.
    pub axis: Unit<V3>,
    /// Lower limit, rad or m.
    pub lower: f64,
    /// Upper limit, rad or m.
    pub upper: f64,
    /// `(actuated index, multiplier, offset)` giving this joint's position; None for fixed joints.
    pub drive: Option<(usize, f64, f64)>,
    /// The URDF's `<limit effort>`: the most torque (N m, revolute) or force (N, prismatic) the
    /// joint's drive exerts; `None` where the URDF gives none or 0.
    pub effort: Option<f64>,
}

/// The kinematic tree of a hand.
#[derive(Clone, Debug)]
pub struct KinematicTree {
    /// Robot name from the URDF.
    pub robot_name: String,
    /// Links in topological order (parents before children); `links[0]` is the root (wrist).
    pub links: Vec<Link>,
    /// Joints, ordered like their child links (`joints[i]` moves a link after its parent).
    pub joints: Vec<Joint>,
    /// Indices into `joints` of the actuated joints, in URDF declaration order.
    pub actuated: Vec<usize>,
    /// For each link, the movable joints from the root to it (root first).
    pub chains: Vec<Vec<usize>>,
}

impl KinematicTree {
    /// Number of actuated degrees of freedom.
    pub fn dof(&self) -> usize {
        self.actuated.len()
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Lower and upper limits of the actuated joints.
    pub fn limits(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.actuated.iter().map(|&j| self.joints[j].lower).collect(),
            self.actuated.iter().map(|&j| self.joints[j].upper).collect(),
        )
    }

    /// Read a URDF file.
    pub fn from_urdf_file(path: &Path) -> Result<Self, HandError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| HandError::new(path, "file", format!("cannot read ({e})")))?;
        Self::from_urdf_str(&text, path)
    }

    /// Parse URDF text; `path` names the file in errors and resolves mesh file names.
    pub fn from_urdf_str(text: &str, path: &Path) -> Result<Self, HandError> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| HandError::new(path, "robot", format!("URDF parse error ({e})")))?;
        Self::from_robot(&robot, path)
    }

    /// Read only the kinematics of a URDF file: mesh collision geometry is skipped (not loaded),
    /// so a URDF whose mesh files are absent still gives its joint tree.
    pub fn kinematics_from_urdf_file(path: &Path) -> Result<Self, HandError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| HandError::new(path, "file", format!("cannot read ({e})")))?;
        let robot = urdf_rs::read_from_string(&text)
            .map_err(|e| HandError::new(path, "robot", format!("URDF parse error ({e})")))?;
        Self::build(&robot, path, false)
    }

    /// Build from a parsed URDF. Checks: joints name existing links, every link has at most one
    /// parent, exactly one root, no cycles, mimic joints name existing joints without cycles.
    pub fn from_robot(robot: &urdf_rs::Robot, path: &Path) -> Result<Self, HandError> {
        Self::build(robot, path, true)
    }

    fn build(robot: &urdf_rs::Robot, path: &Path, load_meshes: bool) -> Result<Self, HandError> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let link_idx: HashMap<&str, usize> = robot
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        if link_idx.len() != robot.links.len() {
            let mut seen = std::collections::BTreeSet::new();
            let dup = robot
                .links
                .iter()
                .find(|l| !seen.insert(l.name.as_str()))
                .map(|l| l.name.clone())
                .unwrap_or_default();
            return Err(HandError::new(path, format!("link '{dup}'"), "defined twice"));
        }
        let mut parent_of: Vec<Option<usize>> = vec![None; robot.links.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            let p = *link_idx.get(j.parent.link.as_str()).ok_or_else(|| {
                HandError::new(
                    path,
                    format!("joint '{}'", j.name),
                    format!("parent link '{}' does not exist", j.parent.link),
                )
            })?;
            let c = *link_idx.get(j.child.link.as_str()).ok_or_else(|| {
                HandError::new(
                    path,
                    format!("joint '{}'", j.name),
                    format!("child link '{}' does not exist", j.child.link),
                )
            })?;
            if let Some(other) = parent_of[c] {
                return Err(HandError::new(
                    path,
                    format!("joint '{}'", j.name),
                    format!(
                        "link '{}' already has parent joint '{}' (a link can have only one parent)",
                        j.child.link, robot.joints[other].name
                    ),
                ));
            }
            if p == c {
                return Err(HandError::new(
                    path,
                    format!("joint '{}'", j.name),
                    "joint cycle: parent and child are the same link",
                ));
            }
            parent_of[c] = Some(ji);
        }
        let roots: Vec<usize> = (0..robot.links.len())
            .filter(|&l| parent_of[l].is_none())
            .collect();
        if roots.is_empty() {
            return Err(HandError::new(
                path,
                "robot",
                "joint cycle: every link has a parent, so there is no root link",
            ));
        }
        if roots.len() > 1 {
            let names: Vec<&str> = roots.iter().map(|&r| robot.links[r].name.as_str()).collect();
            return Err(HandError::new(
                path,
                "robot",
                format!("several root links {names:?}: the links must form one tree"),
            ));
        }
        // breadth-first from the root, children in joint declaration order
        let mut order = vec![roots[0]];
        let mut k = 0;
        while k < order.len() {
            let l = order[k];
            for (ji, j) in robot.joints.iter().enumerate() {
                if link_idx[j.parent.link.as_str()] == l {
                    let c = link_idx[j.child.link.as_str()];
                    debug_assert_eq!(parent_of[c], Some(ji));
                    order.push(c);
                }
            }
            k += 1;
        }
        if order.len() != robot.links.len() {
            let unreached = (0..robot.links.len())
                .find(|l| !order.contains(l))
                .map(|l| robot.links[l].name.clone())
                .unwrap_or_default();
            return Err(HandError::new(
                path,
                format!("link '{unreached}'"),
                "joint cycle: link is not reachable from the root",
            ));
        }
        let new_of_old: HashMap<usize, usize> = order.iter().enumerate().map(|(n, &o)| (o, n)).collect();
        // actuated joints: movable, non-mimic, declaration order
        let movable = |j: &urdf_rs::Joint| !matches!(j.joint_type, urdf_rs::JointType::Fixed);
        for j in &robot.joints {
            if matches!(
                j.joint_type,
                urdf_rs::JointType::Floating | urdf_rs::JointType::Planar | urdf_rs::JointType::Spherical
            ) {
                return Err(HandError::new(
                    path,
                    format!("joint '{}'", j.name),
                    "joint type is not supported (use revolute, continuous, prismatic or fixed)",
                ));
            }
        }
        let decl_actuated: Vec<usize> = robot
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| movable(j) && j.mimic.is_none())
            .map(|(i, _)| i)
            .collect();
        let joint_by_name: HashMap<&str, usize> = robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.as_str(), i))
            .collect();
        // resolve mimic chains to (actuated, mult, offset)
        let resolve = |start: usize| -> Result<Option<(usize, f64, f64)>, HandError> {
            let (mut mult, mut off) = (1.0, 0.0);
            let mut cur = start;
            for _ in 0..=robot.joints.len() {
                let j = &robot.joints[cur];
                if !movable(j) {
                    return if cur == start {
                        Ok(None)
                    } else {
                        Err(HandError::new(
                            path,
                            format!("joint '{}'", robot.joints[start].name),
                            format!("mimics fixed joint '{}'", j.name),
                        ))
                    };
                }
                match &j.mimic {
                    None => {
                        let a = decl_actuated.iter().position(|&x| x == cur).unwrap_or(0);
                        return Ok(Some((a, mult, off)));
                    }
                    Some(m) => {
                        let target = *joint_by_name.get(m.joint.as_str()).ok_or_else(|| {
                            HandError::new(
                                path,
                                format!("joint '{}'", j.name),
                                format!("<mimic joint=\"{}\"> names an unknown joint", m.joint),
                            )
                        })?;
                        let (mm, mo) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
                        // q_cur = mm·q_target + mo
                        off += mult * mo;
                        mult *= mm;
                        cur = target;
                    }
                }
            }
            Err(HandError::new(
                path,
                format!("joint '{}'", robot.joints[start].name),
                "mimic cycle",
            ))
        };
        let mut links: Vec<Link> = Vec::with_capacity(order.len());
        let mut joints: Vec<Joint> = Vec::new();
        let mut joint_new_index: HashMap<usize, usize> = HashMap::new();
        for &old in &order {
            let ul = &robot.links[old];
            let parent_joint = match parent_of[old] {
                None => None,
                Some(ji) => {
                    let j = &robot.joints[ji];
                    let kind = match j.joint_type {
                        urdf_rs::JointType::Revolute => JointKind::Revolute,
                        urdf_rs::JointType::Continuous => JointKind::Continuous,
                        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                        _ => JointKind::Fixed,
                    };
                    let a = V3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                    if kind != JointKind::Fixed && !(a.norm() > 1e-9) {
                        return Err(HandError::new(
                            path,
                            format!("joint '{}'", j.name),
                            "axis has zero length",
                        ));
                    }
                    let (lower, upper) = match kind {
                        JointKind::Continuous => (-std::f64::consts::PI, std::f64::consts::PI),
                        JointKind::Fixed => (0.0, 0.0),
                        _ => (j.limit.lower, j.limit.upper),
                    };
                    if lower > upper {
                        return Err(HandError::new(
                            path,
                            format!("joint '{}'", j.name),
                            format!("limit lower {lower} > upper {upper}"),
                        ));
                    }
                    // urdf-rs reads a missing <limit> as all zeros: a joint that could never move
                    let l = &j.limit;
                    if matches!(kind, JointKind::Revolute | JointKind::Prismatic)
                        && l.lower == 0.0
                        && l.upper == 0.0
                        && l.effort == 0.0
                        && l.velocity == 0.0
                    {
                        return Err(HandError::new(
                            path,
                            format!("joint '{}'", j.name),
                            "a revolute or prismatic joint needs <limit lower=… upper=… effort=… velocity=…> (none given)",
                        ));
                    }
                    joints.push(Joint {
                        name: j.name.clone(),
                        kind,
                        parent: new_of_old[&link_idx[j.parent.link.as_str()]],
                        child: links.len(),
                        parent_from_joint: pose_from_xyz_rpy(*j.origin.xyz, *j.origin.rpy),
                        axis: Unit::new_normalize(if kind == JointKind::Fixed { V3::z() } else { a }),
                        lower,
                        upper,
                        drive: resolve(ji)?,
                        effort: (j.limit.effort > 0.0 && j.limit.effort.is_finite())
                            .then_some(j.limit.effort),
                    });
                    joint_new_index.insert(ji, joints.len() - 1);
                    Some(joints.len() - 1)
                }
            };
            let mut colliders = Vec::new();
            for c in &ul.collision {
                let link_from_shape = pose_from_xyz_rpy(*c.origin.xyz, *c.origin.rpy);
                let shape = match &c.geometry {
                    urdf_rs::Geometry::Box { size } => Shape::Box {
                        half: V3::new(size[0], size[1], size[2]) * 0.5,
                    },
                    urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
                        radius: *radius,
                        half_length: length / 2.0,
                    },
                    urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                        radius: *radius,
                        half_length: length / 2.0,
                    },
                    urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
                    urdf_rs::Geometry::Mesh { .. } if !load_meshes => continue,
                    g @ urdf_rs::Geometry::Mesh { .. } => {
                        let m = geometry_mesh(g, dir, path).map_err(|e: LoadError| {
                            HandError::new(path, format!("link '{}' collision mesh", ul.name), e.to_string())
                        })?;
                        Shape::Mesh(m)
                    }
                };
                colliders.push(Collider {
                    link_from_shape,
                    shape,
                });
            }
            let (ine, io) = (&ul.inertial.inertia, &ul.inertial.origin);
            let inertia = Matrix3::new(
                ine.ixx, ine.ixy, ine.ixz, ine.ixy, ine.iyy, ine.iyz, ine.ixz, ine.iyz, ine.izz,
            );
            let r = pose_from_xyz_rpy(*io.xyz, *io.rpy);
            let rm = r.rotation.to_rotation_matrix().into_inner();
            links.push(Link {
                name: ul.name.clone(),
                parent_joint,
                colliders,
                mass_kg: ul.inertial.mass.value,
                com_link: P3::from(r.translation.vector),
                inertia_kg_m2: rm * inertia * rm.transpose(),
            });
        }
        let actuated: Vec<usize> = decl_actuated.iter().map(|ji| joint_new_index[ji]).collect();
        let mut chains: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        for l in 1..links.len() {
            let j = links[l].parent_joint.unwrap_or(0);
            let mut c = chains[joints[j].parent].clone();
            if joints[j].kind != JointKind::Fixed {
                c.push(j);
            }
            chains[l] = c;
        }
        Ok(Self {
            robot_name: robot.name.clone(),
            links,
            joints,
            actuated,
            chains,
        })
    }

    /// Positions of all joints from the actuated ones.
    pub fn full_positions(&self, q_act: &[f64]) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| j.drive.map_or(0.0, |(a, m, o)| m * q_act[a] + o))
            .collect()
    }

    /// Forward kinematics: `wrist_from_link` for every link, for actuated positions `q_act`
    /// (rad / m, length [`KinematicTree::dof`]).
    pub fn forward(&self, q_act: &[f64]) -> Vec<Pose> {
        assert_eq!(q_act.len(), self.dof(), "joint vector length");
        let mut out = Vec::with_capacity(self.links.len());
        out.push(Pose::identity());
        for l in 1..self.links.len() {
            let j = &self.joints[self.links[l].parent_joint.unwrap_or(0)];
            let q = j.drive.map_or(0.0, |(a, m, o)| m * q_act[a] + o);
            let motion = match j.kind {
                JointKind::Fixed => Pose::identity(),
                JointKind::Revolute | JointKind::Continuous => Pose::from_parts(
                    Default::default(),
                    nalgebra::UnitQuaternion::from_axis_angle(&j.axis, q),
                ),
                JointKind::Prismatic => {
                    Pose::from_parts((j.axis.into_inner() * q).into(), Default::default())
                }
            };
            out.push(out[j.parent] * j.parent_from_joint * motion);
        }
        out
    }

    /// Position (wrist frame) of `p_link` on `link` and its Jacobian with respect to the actuated
    /// joints (3 × dof, m/rad or m/m), given `wrist_from_link` poses from [`KinematicTree::forward`].
    pub fn point_jacobian(&self, fk: &[Pose], link: usize, p_link: &P3) -> (P3, nalgebra::Matrix3xX<f64>) {
        let p = fk[link] * p_link;
        let mut jac = nalgebra::Matrix3xX::zeros(self.dof());
        for &ji in &self.chains[link] {
            let j = &self.joints[ji];
            let Some((a, mult, _)) = j.drive else { continue };
            let frame = &fk[j.child];
            let axis_w = frame.rotation * j.axis.into_inner();
            let col = match j.kind {
                JointKind::Prismatic => axis_w,
                _ => axis_w.cross(&(p - frame.translation.vector).coords),
            };
            let mut c = jac.column_mut(a);
            c += col * mult;
        }
        (p, jac)
    }
}
