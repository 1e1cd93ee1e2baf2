//! Analytic geometry of the hand's collision primitives: signed distance (negative inside, m),
//! surface projection, and triangle meshes for sampling and export.

use crate::geometry::mesh::{Mesh, Part};
use crate::geometry::primitives::{box_mesh, capsule, cylinder, superquadric};
use crate::hand::model::{Collider, Shape};
use crate::math::{P3, V3};

/// Signed distance from `p` (shape frame) to the shape's surface, m: negative inside.
/// Meshes report +∞ (they are not used for inside tests).
pub fn shape_signed_distance(shape: &Shape, p: &P3) -> f64 {
    match shape {
        Shape::Box { half } => {
            let q = p.coords.abs() - half;
            let outside = q.map(|x| x.max(0.0)).norm();
            outside + q.max().min(0.0)
        }
        Shape::Capsule { radius, half_length } => {
            let z = p.z.clamp(-half_length, *half_length);
            (p - P3::new(0.0, 0.0, z)).norm() - radius
        }
        Shape::Cylinder { radius, half_length } => {
            let d = V3::new(
                (p.x * p.x + p.y * p.y).sqrt() - radius,
                p.z.abs() - half_length,
                0.0,
            );
            d.x.max(d.y).min(0.0) + V3::new(d.x.max(0.0), d.y.max(0.0), 0.0).norm()
        }
        Shape::Sphere { radius } => p.coords.norm() - radius,
        Shape::Mesh(_) => f64::INFINITY,
    }
}

/// Half-extents of an axis-aligned box, in the frame `rotation` maps the shape frame into, that
/// holds the whole shape about its origin, m (`None` for meshes). Exact for boxes and spheres; a
/// cylinder gets its capsule's box. Every point with [`shape_signed_distance`] `< 0` lies inside.
pub fn shape_aabb_half_extents(shape: &Shape, rotation: &crate::math::Matrix3<f64>) -> Option<V3> {
    let r = rotation.abs();
    match shape {
        Shape::Box { half } => Some(r * half),
        Shape::Capsule { radius, half_length } | Shape::Cylinder { radius, half_length } => {
            Some(r.column(2) * *half_length + V3::repeat(*radius))
        }
        Shape::Sphere { radius } => Some(V3::repeat(*radius)),
        Shape::Mesh(_) => None,
    }
}

/// Signed distance (m, negative inside) and its gradient (unit, shape frame) at `p`.
/// Meshes report `(+∞, 0)`.
pub fn shape_sdf_grad(shape: &Shape, p: &P3) -> (f64, V3) {
    let unit = |v: V3, fallback: V3| v.try_normalize(1e-15).unwrap_or(fallback);
    match shape {
        Shape::Box { half } => {
            let q = p.coords.abs() - half;
            let sgn = p.coords.map(|x| if x < 0.0 { -1.0 } else { 1.0 });
            if q.iter().any(|&x| x > 0.0) {
                let w = q.map(|x| x.max(0.0));
                let n = w.norm();
                (n, sgn.component_mul(&w) / n)
            } else {
                let k = q.imax();
                let mut g = V3::zeros();
                g[k] = sgn[k];
                (q[k], g)
            }
        }
        Shape::Capsule { radius, half_length } => {
            let v = p - P3::new(0.0, 0.0, p.z.clamp(-half_length, *half_length));
            (v.norm() - radius, unit(v, V3::x()))
        }
        Shape::Cylinder { radius, half_length } => {
            let rho = (p.x * p.x + p.y * p.y).sqrt();
            let radial = unit(V3::new(p.x, p.y, 0.0), V3::x());
            let axial = V3::new(0.0, 0.0, if p.z < 0.0 { -1.0 } else { 1.0 });
            let (dr, dz) = (rho - radius, p.z.abs() - half_length);
            if dr > 0.0 || dz > 0.0 {
                let (wr, wz) = (dr.max(0.0), dz.max(0.0));
                let n = (wr * wr + wz * wz).sqrt();
                (n, (radial * wr + axial * wz) / n)
            } else if dr > dz {
                (dr, radial)
            } else {
                (dz, axial)
            }
        }
        Shape::Sphere { radius } => (p.coords.norm() - radius, unit(p.coords, V3::z())),
        Shape::Mesh(_) => (f64::INFINITY, V3::zeros()),
    }
}

/// Signed distance from `p_link` (link frame) to a collider, m.
pub fn collider_signed_distance(c: &Collider, p_link: &P3) -> f64 {
    shape_signed_distance(&c.shape, &(c.link_from_shape.inverse() * p_link))
}

/// Move a sample taken on a collider's tessellation onto the exact primitive surface, with the
/// exact outward normal (link frame). Boxes and meshes are already exact.
pub fn project_to_surface(c: &Collider, p_link: P3, n_link: V3) -> (P3, V3) {
    let inv = c.link_from_shape.inverse();
    let q = inv * p_link;
    let (q2, n2) = match &c.shape {
        Shape::Capsule { radius, half_length } => {
            let a = P3::new(0.0, 0.0, q.z.clamp(-half_length, *half_length));
            let n = (q - a).try_normalize(1e-12).unwrap_or(V3::x());
            (a + n * *radius, n)
        }
        Shape::Sphere { radius } => {
            let n = q.coords.try_normalize(1e-12).unwrap_or(V3::z());
            (P3::from(n * *radius), n)
        }
        Shape::Cylinder { radius, half_length } => {
            if (q.z.abs() - half_length).abs() < 1e-9 {
                (q, V3::new(0.0, 0.0, q.z.signum()))
            } else {
                let r = V3::new(q.x, q.y, 0.0).try_normalize(1e-12).unwrap_or(V3::x());
                (P3::new(r.x * radius, r.y * radius, q.z), r)
            }
        }
        Shape::Box { .. } | Shape::Mesh(_) => return (p_link, n_link),
    };
    (c.link_from_shape * q2, c.link_from_shape.rotation * n2)
}

/// Outward normal at a point near the surface of a link (from the nearest primitive, by
/// finite differences of its signed distance).
pub fn link_normal_at(colliders: &[Collider], p: &P3) -> V3 {
    let best = colliders.iter().min_by(|a, b| {
        collider_signed_distance(a, p)
            .abs()
            .total_cmp(&collider_signed_distance(b, p).abs())
    });
    let Some(c) = best else { return V3::z() };
    let h = 1e-6;
    let g = V3::new(
        collider_signed_distance(c, &(p + V3::x() * h)) - collider_signed_distance(c, &(p - V3::x() * h)),
        collider_signed_distance(c, &(p + V3::y() * h)) - collider_signed_distance(c, &(p - V3::y() * h)),
        collider_signed_distance(c, &(p + V3::z() * h)) - collider_signed_distance(c, &(p - V3::z() * h)),
    );
    g.try_normalize(1e-12).unwrap_or(V3::z())
}

/// A closed triangle mesh of a collider, in the link frame.
pub fn collider_mesh(c: &Collider) -> Mesh {
    let mut m = match &c.shape {
        Shape::Box { half } => box_mesh(half * 2.0, Part::Unknown),
        Shape::Cylinder { radius, half_length } => cylinder(*radius, *half_length, Part::Unknown, 32),
        Shape::Capsule { radius, half_length } => capsule(*radius, *half_length, Part::Unknown, 32),
        Shape::Sphere { radius } => superquadric(
            V3::new(*radius, *radius, *radius),
            1.0,
            1.0,
            Part::Unknown,
            16,
            32,
        ),
        Shape::Mesh(mesh) => mesh.clone(),
    };
    m.transform(&c.link_from_shape);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sdf_gradients_match_finite_differences_and_values_match() {
        let shapes = [
            Shape::Box {
                half: V3::new(0.01, 0.02, 0.03),
            },
            Shape::Capsule {
                radius: 0.01,
                half_length: 0.02,
            },
            Shape::Cylinder {
                radius: 0.01,
                half_length: 0.02,
            },
            Shape::Sphere { radius: 0.015 },
        ];
        let mut r = crate::rng::stream(5, crate::rng::Stage::Grasp, 0);
        use crate::rng::RngExt;
        for sh in &shapes {
            for _ in 0..200 {
                let p = P3::new(
                    r.random::<f64>() * 0.08 - 0.04,
                    r.random::<f64>() * 0.08 - 0.04,
                    r.random::<f64>() * 0.1 - 0.05,
                );
                let (s, g) = shape_sdf_grad(sh, &p);
                assert!((s - shape_signed_distance(sh, &p)).abs() < 1e-12);
                let h = 1e-7;
                let fd = V3::new(
                    shape_signed_distance(sh, &(p + V3::x() * h))
                        - shape_signed_distance(sh, &(p - V3::x() * h)),
                    shape_signed_distance(sh, &(p + V3::y() * h))
                        - shape_signed_distance(sh, &(p - V3::y() * h)),
                    shape_signed_distance(sh, &(p + V3::z() * h))
                        - shape_signed_distance(sh, &(p - V3::z() * h)),
                ) / (2.0 * h);
                // away from the non-smooth set (medial axis), the two agree
                if (fd.norm() - 1.0).abs() < 1e-4 {
                    assert!((fd - g).norm() < 1e-5, "{sh:?} at {p}: {fd} vs {g}");
                }
            }
        }
    }

    #[test]
    fn signed_distances_match_simple_cases() {
        let b = Shape::Box {
            half: V3::new(0.01, 0.02, 0.03),
        };
        assert!((shape_signed_distance(&b, &P3::new(0.02, 0.0, 0.0)) - 0.01).abs() < 1e-12);
        assert!((shape_signed_distance(&b, &P3::origin()) + 0.01).abs() < 1e-12);
        assert!((shape_signed_distance(&b, &P3::new(0.02, 0.03, 0.0)) - 2f64.sqrt() * 0.01).abs() < 1e-12);
        let c = Shape::Capsule {
            radius: 0.01,
            half_length: 0.02,
        };
        assert!((shape_signed_distance(&c, &P3::new(0.0, 0.0, 0.04)) - 0.01).abs() < 1e-12);
        assert!((shape_signed_distance(&c, &P3::new(0.005, 0.0, 0.0)) + 0.005).abs() < 1e-12);
        let y = Shape::Cylinder {
            radius: 0.01,
            half_length: 0.02,
        };
        assert!((shape_signed_distance(&y, &P3::new(0.0, 0.0, 0.025)) - 0.005).abs() < 1e-12);
        assert!((shape_signed_distance(&y, &P3::new(0.013, 0.0, 0.024)) - 0.005).abs() < 1e-12);
        let s = Shape::Sphere { radius: 0.01 };
        assert!((shape_signed_distance(&s, &P3::new(0.0, 0.03, 0.0)) - 0.02).abs() < 1e-12);
    }
}
