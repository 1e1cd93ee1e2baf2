//! One math convention for the whole crate, written once.
//!
//! # Units
//! Lengths are metres (m), angles radians (rad), masses kilograms (kg), densities kg/m³.
//! Every field or argument that carries a unit says so in its name (`_m`, `_rad`, `_kg`) or its doc.
//!
//! # Frames and transforms
//! A transform is named `b_from_a`: it maps coordinates expressed in frame `a` into frame `b`,
//! so `p_b = b_from_a * p_a` and `c_from_a = c_from_b * b_from_a`. The frames used in the crate:
//!
//! | frame    | origin and axes |
//! |----------|-----------------|
//! | `source` | the coordinates of a mesh file as read, after unit conversion to metres |
//! | `object` | the prepared object: origin at the centre of the axis-aligned bounding box of the source mesh, axes parallel to the source axes (for built-in objects +z is up) |
//! | `wrist`  | the root link of a hand's URDF (for the built-in hands: fingers extend along +z, the palm faces +x) |
//! | `link`   | a hand link's URDF frame |
//! | `scene`  | a cluttered scene: table top at z = 0, +z up |
//!
//! Points carry their frame as a suffix (`p_obj`, `p_wrist`, `p_link`). All geometry is f64: parry's
//! f32 distance queries lose millimetres at finger scale in metre units.

pub use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// A rigid transform (rotation + translation), f64, metres. Name instances `b_from_a`.
pub type Pose = Isometry3<f64>;
/// A point in some frame, metres.
pub type P3 = Point3<f64>;
/// A vector (direction or displacement) in some frame.
pub type V3 = Vector3<f64>;

/// Pose from a URDF-style `xyz` (m) and `rpy` (rad; roll about x, then pitch about y, then yaw
/// about z, all fixed axes: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// Skew-symmetric cross-product matrix: `skew(a) * b == a × b`.
pub fn skew(a: &V3) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Convert to parry/rapier's glam vector.
pub fn to_glam(p: &P3) -> glamx::DVec3 {
    glamx::DVec3::new(p.x, p.y, p.z)
}

/// Convert a glam vector from parry/rapier.
pub fn from_glam(v: glamx::DVec3) -> P3 {
    P3::new(v.x, v.y, v.z)
}

/// Re-export of parry's glam flavour.
pub use parry3d_f64::glamx;

/// A pose as parry/rapier's glam pose type (same frames, same meaning).
pub fn to_parry_pose(p: &Pose) -> parry3d_f64::math::Pose {
    let q = p.rotation;
    parry3d_f64::math::Pose::from_parts(to_glam(&p.translation.vector.into()), glamx::DQuat::from_xyzw(q.i, q.j, q.k, q.w).normalize())
}

/// A parry/rapier pose as an nalgebra [`Pose`].
pub fn from_parry_pose(p: &parry3d_f64::math::Pose) -> Pose {
    let t = p.translation;
    let r = p.rotation;
    Pose::from_parts(Translation3::new(t.x, t.y, t.z), UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)))
}

/// A pose as 7 numbers `[x, y, z, qw, qx, qy, qz]` (m, unit quaternion): the dataset layout.
pub fn pose7(p: &Pose) -> [f64; 7] {
    let t = p.translation.vector;
    let q = p.rotation;
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

/// The inverse of [`pose7`] (the quaternion is normalised).
pub fn pose_from7(v: &[f64]) -> Pose {
    Pose::from_parts(Translation3::new(v[0], v[1], v[2]), UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[3], v[4], v[5], v[6])))
}

/// The pose a fraction `t` (0 → `a`, 1 → `b`) along the straight path from `a` to `b`, as a
/// robot executes it: translation linear, rotation by slerp (the approach of a grasp, its
/// execution and the scene checks all move the wrist this way).
pub fn pose_lerp(a: &Pose, b: &Pose, t: f64) -> Pose {
    Pose::from_parts((a.translation.vector * (1.0 - t) + b.translation.vector * t).into(), a.rotation.slerp(&b.rotation, t))
}

/// Joint vectors a fraction `t` along the straight path from `a` to `b` (rad or m per joint).
pub fn joints_lerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + (y - x) * t).collect()
}
