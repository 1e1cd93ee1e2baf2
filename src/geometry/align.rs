//! Rigid alignment of corresponding point sets.

use crate::math::{P3, Pose, Translation3, UnitQuaternion, V3};

/// Rigid transform `T` minimising `Σ ‖T a_i − b_i‖²` (Kabsch, reflection-corrected); a pure
/// translation of the centroids when the covariance has no SVD.
pub fn kabsch(a: &[P3], b: &[P3]) -> Pose {
    let n = a.len().max(1) as f64;
    let ca = a.iter().map(|p| p.coords).sum::<V3>() / n;
    let cb = b.iter().map(|p| p.coords).sum::<V3>() / n;
    let mut h = nalgebra::Matrix3::<f64>::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p.coords - ca) * (q.coords - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Pose::translation(cb.x - ca.x, cb.y - ca.y, cb.z - ca.z);
    };
    let mut d = nalgebra::Matrix3::<f64>::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    let rot = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
    let t = cb - rot * ca;
    Pose::from_parts(Translation3::from(t), rot)
}
