//! Closed triangle meshes of simple solids, used by the procedural object database.
//!
//! Every builder returns a closed, 2-manifold mesh with outward (counter-clockwise) triangles.
//! Dimensions are in metres; the building frame is documented per function.

use std::f64::consts::{PI, TAU};

use crate::geometry::mesh::{Mesh, Part};
use crate::math::Portable as _;
use crate::math::{P3, V3};

/// Build a closed mesh from a sequence of vertex rings between two pole vertices:
/// `pole0 – ring[0] – … – ring[n-1] – pole1`. All rings have the same length. `band_parts[i]`
/// labels the band between element `i` and `i + 1` of the sequence (pole0, rings…, pole1), so
/// it has `rings.len() + 1` entries. Orientation is fixed afterwards to point outward.
pub fn rings_between_poles(pole0: P3, rings: &[Vec<P3>], pole1: P3, band_parts: &[Part]) -> Mesh {
    assert!(!rings.is_empty() && band_parts.len() == rings.len() + 1);
    let seg = rings[0].len() as u32;
    let mut m = Mesh::default();
    m.vertices.push(pole0);
    for r in rings {
        assert_eq!(r.len() as u32, seg);
        m.vertices.extend_from_slice(r);
    }
    m.vertices.push(pole1);
    let p1 = m.vertices.len() as u32 - 1;
    let ring = |i: u32, j: u32| 1 + i * seg + (j % seg);
    for j in 0..seg {
        m.triangles.push([0, ring(0, j + 1), ring(0, j)]);
        m.parts.push(band_parts[0]);
    }
    for i in 0..rings.len() as u32 - 1 {
        for j in 0..seg {
            let (a, b, c, d) = (ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j));
            m.triangles.push([a, b, c]);
            m.triangles.push([a, c, d]);
            m.parts.push(band_parts[i as usize + 1]);
            m.parts.push(band_parts[i as usize + 1]);
        }
    }
    let last = rings.len() as u32 - 1;
    for j in 0..seg {
        m.triangles.push([p1, ring(last, j), ring(last, j + 1)]);
        m.parts.push(band_parts[rings.len()]);
    }
    m.repair_orientation();
    m
}

/// A solid of revolution about +z. `profile` is a polyline of `(radius_m, z_m)` from the bottom
/// pole (radius 0) to the top pole (radius 0), possibly going down again inside (cavities);
/// `parts[i]` labels the band between profile points `i` and `i + 1`.
pub fn lathe(profile: &[(f64, f64)], parts: &[Part], segments: usize) -> Mesh {
    assert!(profile.len() >= 3 && parts.len() == profile.len() - 1);
    let n = profile.len();
    let rings: Vec<Vec<P3>> = profile[1..n - 1]
        .iter()
        .map(|&(r, z)| {
            (0..segments)
                .map(|j| {
                    let a = TAU * j as f64 / segments as f64;
                    P3::new(r * a.cos_p(), r * a.sin_p(), z)
                })
                .collect()
        })
        .collect();
    rings_between_poles(
        P3::new(0.0, 0.0, profile[0].1),
        &rings,
        P3::new(0.0, 0.0, profile[n - 1].1),
        parts,
    )
}

/// A tube of circular cross-section along a centreline with flat end caps. `centre[i]` and
/// `radius_m[i]` give the axis points and radii; `parts[i]` labels the band after element `i`
/// of (start cap, rings…, end cap), i.e. `centre.len() + 1` entries. Ring frames follow the curve
/// by parallel transport, so the tube does not twist.
pub fn tube(centre: &[P3], radius_m: &[f64], parts: &[Part], segments: usize) -> Mesh {
    assert!(centre.len() >= 2 && radius_m.len() == centre.len() && parts.len() == centre.len() + 1);
    let n = centre.len();
    let tangent = |i: usize| -> V3 {
        let d = if i == 0 {
            centre[1] - centre[0]
        } else if i == n - 1 {
            centre[n - 1] - centre[n - 2]
        } else {
            centre[i + 1] - centre[i - 1]
        };
        d.normalize()
    };
    let t0 = tangent(0);
    let helper = if t0.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let mut u = t0.cross(&helper).normalize();
    let mut prev_t = t0;
    let mut rings = Vec::with_capacity(n);
    for i in 0..n {
        let t = tangent(i);
        // parallel transport: rotate u by the rotation taking prev_t to t (nalgebra's
        // `Rotation3::rotation_between`, but with the cosine clamped: for two nearly equal
        // tangents it can round above 1, and its `acos` made pan_007 of seed 3 non-finite)
        let (na, nb) = (prev_t.normalize(), t.normalize());
        if let Some(axis) = nalgebra::Unit::try_new(na.cross(&nb), f64::EPSILON) {
            u = (nalgebra::Rotation3::from_axis_angle(&axis, na.dot(&nb).clamp(-1.0, 1.0).acos_p()) * u)
                .normalize();
        } else if na.dot(&nb) >= 0.0 {
            u = u.normalize();
        }
        u = (u - t * u.dot(&t)).normalize();
        let v = t.cross(&u);
        prev_t = t;
        rings.push(
            (0..segments)
                .map(|j| {
                    let a = TAU * j as f64 / segments as f64;
                    centre[i] + (u * a.cos_p() + v * a.sin_p()) * radius_m[i]
                })
                .collect::<Vec<_>>(),
        );
    }
    rings_between_poles(centre[0], &rings, centre[n - 1], parts)
}

/// A superquadric (superellipsoid) centred at the origin with semi-axes `a` (m) and exponents
/// `e1` (north–south) and `e2` (east–west); `e = 1` is an ellipsoid, smaller is boxier.
pub fn superquadric(a: V3, e1: f64, e2: f64, part: Part, lat: usize, lon: usize) -> Mesh {
    let spow = |x: f64, e: f64| x.signum() * x.abs().powf_p(e);
    let rings: Vec<Vec<P3>> = (1..lat)
        .map(|i| {
            let eta = -PI / 2.0 + PI * i as f64 / lat as f64;
            (0..lon)
                .map(|j| {
                    let w = -PI + TAU * j as f64 / lon as f64;
                    P3::new(
                        a.x * spow(eta.cos_p(), e1) * spow(w.cos_p(), e2),
                        a.y * spow(eta.cos_p(), e1) * spow(w.sin_p(), e2),
                        a.z * spow(eta.sin_p(), e1),
                    )
                })
                .collect()
        })
        .collect();
    rings_between_poles(
        P3::new(0.0, 0.0, -a.z),
        &rings,
        P3::new(0.0, 0.0, a.z),
        &vec![part; lat],
    )
}

/// A cylinder along z centred at the origin (radius, half-length in m), flat caps.
pub fn cylinder(radius: f64, half_length: f64, part: Part, segments: usize) -> Mesh {
    lathe(
        &[
            (0.0, -half_length),
            (radius, -half_length),
            (radius, half_length),
            (0.0, half_length),
        ],
        &[part; 3],
        segments,
    )
}

/// A capsule along z centred at the origin: the segment from −half_length to +half_length swept
/// by a ball of `radius` (m).
pub fn capsule(radius: f64, half_length: f64, part: Part, segments: usize) -> Mesh {
    let n = 8;
    let mut pts = Vec::new();
    let mut rad = Vec::new();
    for (z0, a0, a1) in [(-half_length, -PI / 2.0, 0.0), (half_length, 0.0, PI / 2.0)] {
        for i in 0..=n {
            let a = a0 + (a1 - a0) * i as f64 / n as f64;
            pts.push(P3::new(0.0, 0.0, z0 + radius * a.sin_p()));
            rad.push((radius * a.cos_p()).max(radius * 1e-3));
        }
    }
    let k = pts.len();
    tube(&pts, &rad, &vec![part; k + 1], segments)
}

/// An axis-aligned box centred at the origin with edge lengths `size` (m): 8 vertices, 12 triangles.
pub fn box_mesh(size: V3, part: Part) -> Mesh {
    let h = size * 0.5;
    let v: Vec<P3> = (0..8)
        .map(|i| {
            P3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            )
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut m = Mesh {
        vertices: v,
        ..Default::default()
    };
    for q in quads {
        m.triangles.push([q[0], q[1], q[2]]);
        m.triangles.push([q[0], q[2], q[3]]);
        m.parts.push(part);
        m.parts.push(part);
    }
    m.repair_orientation();
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builders_make_closed_outward_meshes() {
        let cyl = lathe(
            &[(0.0, 0.0), (0.03, 0.0), (0.03, 0.1), (0.0, 0.1)],
            &[Part::Body; 3],
            48,
        );
        assert!(cyl.topology().watertight());
        let exact = PI * 0.03f64.powi(2) * 0.1;
        assert!((cyl.signed_volume() - exact).abs() / exact < 0.01);
        let t = tube(
            &[P3::origin(), P3::new(0.0, 0.05, 0.05), P3::new(0.0, 0.1, 0.0)],
            &[0.01; 3],
            &[Part::Handle; 4],
            16,
        );
        assert!(t.topology().watertight() && t.signed_volume() > 0.0);
        let s = superquadric(V3::new(0.03, 0.04, 0.05), 1.0, 1.0, Part::Body, 24, 32);
        let ell = 4.0 / 3.0 * PI * 0.03 * 0.04 * 0.05;
        assert!(s.topology().watertight() && (s.signed_volume() - ell).abs() / ell < 0.02);
        let b = box_mesh(V3::new(0.1, 0.2, 0.3), Part::Body);
        assert!(b.topology().watertight() && (b.signed_volume() - 0.006).abs() < 1e-12);
    }
}
