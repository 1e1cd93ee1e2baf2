//! Signed distance of the prepared object, object frame: negative inside, metres, with its
//! gradient (the outward surface normal direction).
//!
//! The distance is exact: parry's BVH point projection on each connected component of the
//! object mesh (f64). The sign comes from the component itself when it is watertight (oriented
//! trimesh, pseudo-normals), otherwise from the object's convex decomposition (inside any part).
//! The object is the union of its components, so the signed distance is the minimum over them.
//! Tests compare it with a brute-force oracle (all triangles, winding number).

use parry3d_f64::query::{PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::TrianglePointLocation;
use parry3d_f64::shape::{ConvexPolyhedron, TriMesh, TriMeshFlags};

use crate::assets::object_db::PreparedObject;
use crate::geometry::mesh::Mesh;
use crate::math::{Matrix3, P3, V3, from_glam, to_glam};

struct Component {
    tri: TriMesh,
    oriented: bool,
}

/// The object's signed distance field.
pub struct ObjectSdf {
    comps: Vec<Component>,
    parts: Vec<ConvexPolyhedron>,
}

impl ObjectSdf {
    /// Build from a prepared object (object frame).
    pub fn new(obj: &PreparedObject) -> Self {
        let parts = obj
            .convex_parts
            .iter()
            .filter_map(|p| {
                ConvexPolyhedron::from_convex_mesh(p.vertices.iter().map(to_glam).collect(), &p.triangles)
            })
            .collect();
        Self::from_mesh(&obj.mesh, parts)
    }

    fn from_mesh(mesh: &Mesh, parts: Vec<ConvexPolyhedron>) -> Self {
        let (comp, n) = mesh.components();
        let comps = (0..n as u32)
            .filter_map(|k| {
                let cm = mesh.component_mesh(&comp, k);
                let oriented = cm.topology().watertight();
                let v: Vec<_> = cm.vertices.iter().map(to_glam).collect();
                let flags = if oriented {
                    TriMeshFlags::ORIENTED
                } else {
                    TriMeshFlags::empty()
                };
                TriMesh::with_flags(v, cm.triangles, flags)
                    .ok()
                    .map(|tri| Component { tri, oriented })
            })
            .collect();
        Self { comps, parts }
    }

    /// Whether `p` is inside the object: inside a watertight component, or, when some component
    /// is not watertight, inside a convex part of the decomposition.
    pub fn contains(&self, p: &P3) -> bool {
        let g = to_glam(p);
        if self
            .comps
            .iter()
            .any(|c| c.oriented && c.tri.contains_local_point(g))
        {
            return true;
        }
        self.comps.iter().any(|c| !c.oriented) && self.parts.iter().any(|h| h.contains_local_point(g))
    }

    /// The nearest surface point over the components, with its distance, component, triangle
    /// and location, and whether `p` is inside the object (as [`ObjectSdf::contains`]). The
    /// projection onto an oriented component already tells, through its pseudo-normals, whether
    /// `p` is inside it (exactly what `contains_local_point` computes with a second projection),
    /// so the parts are consulted only when some component is not watertight.
    ///
    /// `near` (any point of the surface, e.g. the nearest point of a previous query close by)
    /// bounds the search of a one-component object: the nearest point is at most `|p − near|`
    /// away, so the BVH skips everything farther from the start. The result is the same as
    /// without the bound.
    fn project_near(
        &self,
        p: &P3,
        near: Option<&P3>,
    ) -> (Option<(f64, P3, usize, u32, TrianglePointLocation)>, bool) {
        let g = to_glam(p);
        let in_parts = || self.parts.iter().any(|h| h.contains_local_point(g));
        if let (Some(q0), [c]) = (near, self.comps.as_slice()) {
            let bound = (p - q0).norm() * (1.0 + 1e-9) + 1e-12;
            if let Some((proj, (tid, loc))) = c
                .tri
                .project_local_point_and_get_location_with_max_dist(g, false, bound)
            {
                let q = from_glam(proj.point);
                let inside = if c.oriented { proj.is_inside } else { in_parts() };
                return (Some(((p - q).norm(), q, 0, tid, loc)), inside);
            }
        }
        let mut best: Option<(f64, P3, usize, u32, TrianglePointLocation)> = None;
        let (mut inside, mut open) = (false, false);
        for (ci, c) in self.comps.iter().enumerate() {
            let (proj, (tid, loc)) = c.tri.project_local_point_and_get_location(g, false);
            if c.oriented {
                inside |= proj.is_inside;
            } else {
                open = true;
            }
            let q = from_glam(proj.point);
            let d = (p - q).norm();
            if best.as_ref().is_none_or(|b| d < b.0) {
                best = Some((d, q, ci, tid, loc));
            }
        }
        if !inside && open {
            inside = in_parts();
        }
        (best, inside)
    }

    fn unsigned_signed(&self, p: &P3) -> (f64, P3, bool) {
        match self.project_near(p, None) {
            (Some((d, q, ..)), inside) => (d, q, inside),
            (None, inside) => (f64::INFINITY, *p, inside),
        }
    }

    /// Signed distance (m, negative inside) and its gradient: the unit direction from the
    /// nearest surface point to `p`, flipped inside, i.e. the outward normal there.
    pub fn distance_and_gradient(&self, p: &P3) -> (f64, V3) {
        let (d, g, _) = self.distance_and_gradient_near(p, None);
        (d, g)
    }

    /// [`ObjectSdf::distance_and_gradient`] with a search bound (see `project_near`: the same
    /// result), also returning the nearest surface point, to bound the next query.
    pub fn distance_and_gradient_near(&self, p: &P3, near: Option<&P3>) -> (f64, V3, Option<P3>) {
        let (best, inside) = self.project_near(p, near);
        let (d, q) = best.map_or((f64::INFINITY, None), |(d, q, ..)| (d, Some(q)));
        let dir = match q.and_then(|q| (p - q).try_normalize(1e-12)) {
            Some(v) => {
                if inside {
                    -v
                } else {
                    v
                }
            }
            None => self.normal_by_differences(p),
        };
        (if inside { -d } else { d }, dir, q)
    }

    /// Signed distance `d` (m), gradient `g` (unit) and Hessian `H` (1/m) of the signed distance.
    ///
    /// The mesh SDF is piecewise smooth: where the nearest point lies inside a triangle the
    /// gradient is constant (H = 0); on an edge with direction `e`, `H = s(I − ggᵀ − eeᵀ)/|d|`;
    /// at a vertex, `H = s(I − ggᵀ)/|d|`, with `s = +1` outside and `−1` inside.
    pub fn distance_gradient_hessian(&self, p: &P3) -> (f64, V3, Matrix3<f64>) {
        let (d, g, h, _) = self.distance_gradient_hessian_near(p, None);
        (d, g, h)
    }

    /// [`ObjectSdf::distance_gradient_hessian`] with a search bound (see `project_near`: the
    /// same result), also returning the nearest surface point, to bound the next query.
    pub fn distance_gradient_hessian_near(
        &self,
        p: &P3,
        near: Option<&P3>,
    ) -> (f64, V3, Matrix3<f64>, Option<P3>) {
        let (best, inside) = self.project_near(p, near);
        let Some((d, q, ci, tid, loc)) = best else {
            return (f64::INFINITY, V3::z(), Matrix3::zeros(), None);
        };
        let s = if inside { -1.0 } else { 1.0 };
        let Some(v) = (p - q).try_normalize(1e-12) else {
            return (0.0, self.normal_by_differences(p), Matrix3::zeros(), Some(q));
        };
        let grad = v * s;
        let i3 = Matrix3::identity();
        let hess = match loc {
            TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => Matrix3::zeros(),
            TrianglePointLocation::OnVertex(_) => (i3 - grad * grad.transpose()) * (s / d),
            TrianglePointLocation::OnEdge(e, _) => {
                let t = self.comps[ci].tri.triangle(tid);
                let (a, b) = match e {
                    0 => (t.a, t.b),
                    1 => (t.b, t.c),
                    _ => (t.c, t.a),
                };
                let ed = (from_glam(b) - from_glam(a)).normalize();
                (i3 - grad * grad.transpose() - ed * ed.transpose()) * (s / d)
            }
        };
        (s * d, grad, hess, Some(q))
    }

    /// Signed distance only, m.
    pub fn distance(&self, p: &P3) -> f64 {
        let (d, _, inside) = self.unsigned_signed(p);
        if inside { -d } else { d }
    }

    /// Gradient by central differences (for points exactly on the surface).
    fn normal_by_differences(&self, p: &P3) -> V3 {
        let h = 1e-6;
        let g = V3::new(
            self.distance(&(p + V3::x() * h)) - self.distance(&(p - V3::x() * h)),
            self.distance(&(p + V3::y() * h)) - self.distance(&(p - V3::y() * h)),
            self.distance(&(p + V3::z() * h)) - self.distance(&(p - V3::z() * h)),
        );
        g.try_normalize(1e-12).unwrap_or(V3::z())
    }
}
