//! Area-weighted surface sampling and farthest-point sampling.

use crate::geometry::mesh::{Mesh, Part};
use crate::math::{P3, V3};
use crate::rng::{RngExt, StreamRng};

/// A point on a mesh surface with its outward unit normal and part label.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceSample {
    /// Position, m (mesh frame).
    pub p: P3,
    /// Outward unit normal (the face normal).
    pub n: V3,
    /// Part label of the face.
    pub part: Part,
    /// Index of the triangle the sample lies on.
    pub face: u32,
}

/// `count` points uniformly distributed over the surface area of `mesh`, with face normals.
/// Zero-area faces are never chosen. Deterministic for a given RNG state.
pub fn sample_surface(mesh: &Mesh, count: usize, rng: &mut StreamRng) -> Vec<SurfaceSample> {
    let mut cdf = Vec::with_capacity(mesh.triangles.len());
    let mut acc = 0.0;
    for t in 0..mesh.triangles.len() {
        acc += mesh.area_vector(t).norm();
        cdf.push(acc);
    }
    if acc <= 0.0 {
        return Vec::new();
    }
    (0..count)
        .map(|_| {
            let u = rng.random::<f64>() * acc;
            let t = cdf.partition_point(|&c| c <= u).min(cdf.len() - 1);
            let [a, b, c] = mesh.corners(t);
            let (r1, r2): (f64, f64) = (rng.random(), rng.random());
            let s = r1.sqrt();
            let p = P3::from(a.coords * (1.0 - s) + b.coords * (s * (1.0 - r2)) + c.coords * (s * r2));
            let n = mesh.area_vector(t).normalize();
            SurfaceSample {
                p,
                n,
                part: mesh.parts[t],
                face: t as u32,
            }
        })
        .collect()
}

/// Farthest-point sampling: `k` indices into `points`, starting from `first`, each next point the
/// one farthest from those already chosen (ties broken by the lower index). O(N·k).
pub fn farthest_point_sampling(points: &[P3], k: usize, first: usize) -> Vec<usize> {
    let n = points.len();
    if n == 0 || k == 0 {
        return Vec::new();
    }
    let k = k.min(n);
    let mut chosen = Vec::with_capacity(k);
    let mut dist = vec![f64::INFINITY; n];
    let mut cur = first.min(n - 1);
    for _ in 0..k {
        chosen.push(cur);
        let c = points[cur];
        let mut best = (f64::NEG_INFINITY, 0usize);
        for (i, p) in points.iter().enumerate() {
            let d = (p - c).norm_squared();
            if d < dist[i] {
                dist[i] = d;
            }
            if dist[i] > best.0 {
                best = (dist[i], i);
            }
        }
        cur = best.1;
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::box_mesh;
    use crate::math::Portable as _;
    use crate::rng::{Stage, stream};

    #[test]
    fn samples_lie_on_the_surface_with_unit_normals() {
        let m = box_mesh(V3::new(0.1, 0.2, 0.3), Part::Body);
        let s = sample_surface(&m, 2000, &mut stream(1, Stage::ObjectCloud, 0));
        for x in &s {
            let on_face = (x.p.x.abs() - 0.05).abs() < 1e-12
                || (x.p.y.abs() - 0.1).abs() < 1e-12
                || (x.p.z.abs() - 0.15).abs() < 1e-12;
            assert!(on_face, "{:?}", x.p);
            assert!((x.n.norm() - 1.0).abs() < 1e-12);
            assert!(x.n.dot(&x.p.coords) > 0.0, "normal points outward");
        }
        // area weighting: the two z faces have 0.04 m² of 0.22 m² total
        let zf = s.iter().filter(|x| x.n.z.abs() > 0.5).count() as f64 / s.len() as f64;
        assert!((zf - 0.04 / 0.22).abs() < 0.03, "{zf}");
    }

    #[test]
    fn fps_spreads_points_and_matches_brute_force_order() {
        let pts: Vec<P3> = (0..200)
            .map(|i| {
                P3::new(
                    (i as f64 * 0.37).sin_p(),
                    (i as f64 * 0.91).cos_p(),
                    i as f64 * 0.001,
                )
            })
            .collect();
        let idx = farthest_point_sampling(&pts, 20, 0);
        // brute force re-derivation of each choice
        for j in 1..idx.len() {
            let d = |i: usize| {
                idx[..j]
                    .iter()
                    .map(|&c| (pts[i] - pts[c]).norm_squared())
                    .fold(f64::INFINITY, f64::min)
            };
            let best = (0..pts.len())
                .max_by(|&a, &b| d(a).total_cmp(&d(b)).then(b.cmp(&a)))
                .unwrap_or(0);
            assert_eq!(idx[j], best);
        }
    }
}
