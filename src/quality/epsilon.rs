//! The Ferrari–Canny L1 grasp quality ε (the "epsilon metric").
//!
//! Each contact `i` at point `p_i` (object frame, m) with outward unit normal `n_i` and tangents
//! `t1_i, t2_i` gets a friction cone linearised with `edges` forces
//! `f_ij = −n_i + μ (cos a_j t1_i + sin a_j t2_i)`, `a_j = 2πj/edges` (not normalised, pushing into
//! the object), and the wrenches `w_ij = [f_ij, (p_i − c) × f_ij / ρ]` with the torque scale `ρ`
//! (m; default: the object's radius). ε is the distance from the origin of wrench space to the
//! boundary of the convex hull of all `w_ij` when the origin lies strictly inside it, else 0.
//! The hull comes from our D-dimensional beneath–beyond hull ([`crate::quality::hull`]); the
//! reference cases `../shared/refdata/epsilon_cases.json` were made with scipy's Qhull.

use crate::math::Portable as _;
use crate::math::{P3, V3};

/// Settings of the epsilon metric.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpsilonSettings {
    /// Friction coefficient μ (default: `0.5`).
    pub mu: f64,
    /// Edges of the linearised friction cone (default: `8`).
    pub edges: usize,
    /// Torque scale ρ, m; `None` uses the object radius (default: `None`).
    pub torque_scale_m: Option<f64>,
}

impl Default for EpsilonSettings {
    fn default() -> Self {
        Self {
            mu: 0.5,
            edges: 8,
            torque_scale_m: None,
        }
    }
}

/// An orthonormal tangent pair for a unit normal (deterministic).
pub fn tangents(n: &V3) -> (V3, V3) {
    let helper = if n.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let t1 = n.cross(&helper).normalize();
    (t1, n.cross(&t1))
}

/// The contact wrenches `[f; (p − c) × f / ρ]` of point contacts with linearised friction cones.
/// `tangents` gives `(t1, t2)` per contact (use [`tangents`] when free to choose).
pub fn contact_wrenches(
    points: &[P3],
    normals: &[V3],
    tangent_pairs: &[(V3, V3)],
    center: &P3,
    mu: f64,
    edges: usize,
    torque_scale_m: f64,
) -> Vec<[f64; 6]> {
    let mut out = Vec::with_capacity(points.len() * edges);
    for ((p, n), (t1, t2)) in points.iter().zip(normals).zip(tangent_pairs) {
        let r = p - center;
        for j in 0..edges {
            let a = std::f64::consts::TAU * j as f64 / edges as f64;
            let f = -n + (t1 * a.cos_p() + t2 * a.sin_p()) * mu;
            let tau = r.cross(&f) / torque_scale_m;
            out.push([f.x, f.y, f.z, tau.x, tau.y, tau.z]);
        }
    }
    out
}

/// ε of a set of 6-D wrenches: the smallest distance from the origin to a facet of their convex
/// hull if the origin is strictly inside, else 0 (also 0 when the hull is not full-dimensional).
pub fn epsilon_from_wrenches(wrenches: &[[f64; 6]]) -> f64 {
    let Some(facets) = crate::quality::hull::hull_facets(wrenches) else {
        return 0.0;
    };
    // the origin is strictly inside iff every offset is negative; ε is the nearest facet
    let eps = facets.iter().map(|f| -f.offset).fold(f64::INFINITY, f64::min);
    if eps.is_finite() && eps > 1e-12 { eps } else { 0.0 }
}

/// ε for contacts on an object with centre `center` and radius (torque scale default).
pub fn epsilon(
    points: &[P3],
    normals: &[V3],
    center: &P3,
    object_radius_m: f64,
    settings: &EpsilonSettings,
) -> f64 {
    let t: Vec<(V3, V3)> = normals.iter().map(tangents).collect();
    let rho = settings.torque_scale_m.unwrap_or(object_radius_m);
    epsilon_from_wrenches(&contact_wrenches(
        points,
        normals,
        &t,
        center,
        settings.mu,
        settings.edges,
        rho,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn antipodal_pair_has_no_torsional_closure_and_six_cube_faces_do() {
        // two opposite point contacts cannot resist torsion about their axis: ε = 0
        let p = [P3::new(0.05, 0.0, 0.0), P3::new(-0.05, 0.0, 0.0)];
        let n = [V3::x(), -V3::x()];
        assert_eq!(
            epsilon(&p, &n, &P3::origin(), 0.05, &EpsilonSettings::default()),
            0.0
        );
        // contacts at the centres of all six faces of a cube, off-centre to resist torsion
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for k in 0..3 {
            for s in [-1.0, 1.0] {
                let mut nn = V3::zeros();
                nn[k] = s;
                let mut off = V3::zeros();
                off[(k + 1) % 3] = 0.02;
                pts.push(P3::from(nn * 0.05 + off));
                nrm.push(nn);
                pts.push(P3::from(nn * 0.05 - off));
                nrm.push(nn);
            }
        }
        let e = epsilon(&pts, &nrm, &P3::origin(), 0.05, &EpsilonSettings::default());
        assert!(e > 0.1, "{e}");
    }
}
