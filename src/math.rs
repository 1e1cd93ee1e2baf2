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
//!
//! # The same bits on every machine
//! The platform's `sin`, `exp`, `ln`, … (glibc's libm) pick other code on CPUs with and without
//! FMA, and their last bits differ: the same binary made other grasps and labels on a machine
//! without FMA. Every transcendental function whose result reaches the data goes through
//! [`Portable`] (the `libm` crate, pure Rust, the same everywhere); nalgebra, parry and rapier
//! use `libm` too (their `enhanced-determinism` features). `sqrt` and the arithmetic operators
//! are IEEE-exact and stay as they are. A test (`tests/it/objects.rs`) finds any platform call
//! left in the data path.

pub use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// Transcendental functions that give the same bits on every machine (the `libm` crate): use
/// `x.sin_p()` where the result can reach the data, never the platform's `x.sin()`.
pub trait Portable: Copy {
    /// sin.
    fn sin_p(self) -> Self;
    /// cos.
    fn cos_p(self) -> Self;
    /// tan.
    fn tan_p(self) -> Self;
    /// arcsin.
    fn asin_p(self) -> Self;
    /// arccos.
    fn acos_p(self) -> Self;
    /// arctan.
    fn atan_p(self) -> Self;
    /// atan2(self, x).
    fn atan2_p(self, x: Self) -> Self;
    /// e^self.
    fn exp_p(self) -> Self;
    /// Natural logarithm.
    fn ln_p(self) -> Self;
    /// self^e.
    fn powf_p(self, e: Self) -> Self;
}

impl Portable for f64 {
    fn sin_p(self) -> f64 {
        libm::sin(self)
    }
    fn cos_p(self) -> f64 {
        libm::cos(self)
    }
    fn tan_p(self) -> f64 {
        libm::tan(self)
    }
    fn asin_p(self) -> f64 {
        libm::asin(self)
    }
    fn acos_p(self) -> f64 {
        libm::acos(self)
    }
    fn atan_p(self) -> f64 {
        libm::atan(self)
    }
    fn atan2_p(self, x: f64) -> f64 {
        libm::atan2(self, x)
    }
    fn exp_p(self) -> f64 {
        libm::exp(self)
    }
    fn ln_p(self) -> f64 {
        libm::log(self)
    }
    fn powf_p(self, e: f64) -> f64 {
        libm::pow(self, e)
    }
}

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
    parry3d_f64::math::Pose::from_parts(
        to_glam(&p.translation.vector.into()),
        glamx::DQuat::from_xyzw(q.i, q.j, q.k, q.w).normalize(),
    )
}

/// A parry/rapier pose as an nalgebra [`Pose`].
pub fn from_parry_pose(p: &parry3d_f64::math::Pose) -> Pose {
    let t = p.translation;
    let r = p.rotation;
    Pose::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

/// A pose as 7 numbers `[x, y, z, qw, qx, qy, qz]` (m, unit quaternion): the dataset layout.
pub fn pose7(p: &Pose) -> [f64; 7] {
    let t = p.translation.vector;
    let q = p.rotation;
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

/// The inverse of [`pose7`] (the quaternion is normalised).
pub fn pose_from7(v: &[f64]) -> Pose {
    Pose::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[3], v[4], v[5], v[6])),
    )
}

/// The pose a fraction `t` (0 → `a`, 1 → `b`) along the straight path from `a` to `b`, as a
/// robot executes it: translation linear, rotation by slerp (the approach of a grasp, its
/// execution and the scene checks all move the wrist this way).
pub fn pose_lerp(a: &Pose, b: &Pose, t: f64) -> Pose {
    Pose::from_parts(
        (a.translation.vector * (1.0 - t) + b.translation.vector * t).into(),
        a.rotation.slerp(&b.rotation, t),
    )
}

/// Joint vectors a fraction `t` along the straight path from `a` to `b` (rad or m per joint).
pub fn joints_lerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + (y - x) * t).collect()
}

#[cfg(test)]
mod tests {
    use super::Portable as _;

    /// Issue #32: no platform transcendental function is called where results reach the data
    /// (everything under `src/` but the pictures); each must be a [`super::Portable`] call.
    #[test]
    fn the_data_path_calls_no_platform_libm() {
        let names = [
            "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "ln", "powf", "sin_cos", "log10",
            "log2", "exp2", "hypot", "cbrt", "sinh", "cosh", "tanh", "exp_m1", "ln_1p",
        ];
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut stack = vec![root.clone()];
        let mut found = Vec::new();
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).expect("src").flatten() {
                let p = e.path();
                let rel = p
                    .strip_prefix(&root)
                    .expect("under src")
                    .to_string_lossy()
                    .replace('\\', "/");
                if p.is_dir() {
                    if rel != "plot" {
                        stack.push(p);
                    }
                    continue;
                }
                if rel == "math.rs" || rel == "dataset/gallery.rs" || p.extension().is_none_or(|x| x != "rs")
                {
                    continue;
                }
                for (k, line) in std::fs::read_to_string(&p).expect("read").lines().enumerate() {
                    let code = line.split("//").next().unwrap_or("");
                    for n in names {
                        if code.contains(&format!(".{n}(")) || code.contains(&format!("f64::{n}(")) {
                            found.push(format!("src/{rel}:{}: {}", k + 1, line.trim()));
                        }
                    }
                }
            }
        }
        assert!(
            found.is_empty(),
            "platform libm calls in the data path (use math::Portable):\n{}",
            found.join("\n")
        );
        // and Portable is libm's, bit for bit
        assert_eq!(0.7f64.sin_p().to_bits(), libm::sin(0.7).to_bits());
    }
}
