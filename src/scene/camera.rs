//! The virtual depth camera: pose sampling, a z-buffer rasteriser, an exact ray-casting oracle,
//! and the partial point cloud.
//!
//! Camera frame (OpenCV): x right, y down, z forward; the depth of a pixel is the z coordinate of
//! the surface point it sees (m), 0 where nothing is seen. The centre of pixel (u, v) looks along
//! `((u − cx)/fx, (v − cy)/fy, 1)`. The rasteriser interpolates 1/z linearly in screen space
//! (exact for planar triangles under perspective) and samples pixel centres, so its depth equals
//! ray casting through the pixel centre up to rounding; triangles are clipped at the near plane.
//! Segmentation: 0 = table, k = object instance k (1-based), `u16::MAX` = nothing.

use serde::{Deserialize, Serialize};

use super::spec::{CameraSpec, Intrinsics};
use crate::geometry::mesh::Mesh;
use crate::math::Portable as _;
use crate::math::{P3, Pose, V3};
use crate::rng::{RngExt, StreamRng};

/// Segmentation value of pixels that see nothing.
pub const NOTHING: u16 = u16::MAX;

/// A camera: intrinsics and pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Intrinsics, px.
    pub intrinsics: Intrinsics,
    /// Camera frame → scene frame (the extrinsics).
    pub scene_from_camera: Pose,
}

/// A camera at `position` looking at `target` (scene frame), image y pointing down the scene's
/// vertical as far as possible.
pub fn look_at(intrinsics: Intrinsics, position: P3, target: P3) -> Camera {
    let f = (target - position).normalize();
    let up = if f.cross(&V3::z()).norm() < 1e-6 {
        V3::y()
    } else {
        V3::z()
    };
    let r = f.cross(&up).normalize();
    let d = f.cross(&r);
    let m = nalgebra::Matrix3::from_columns(&[r, d, f]);
    let rot = nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m));
    Camera {
        intrinsics,
        scene_from_camera: Pose::from_parts(nalgebra::Translation3::from(position.coords), rot),
    }
}

/// Draw a camera pose from the spec's distance, elevation and azimuth ranges around the table
/// centre (plus look-at jitter).
pub fn sample_camera(spec: &CameraSpec, rng: &mut StreamRng) -> Camera {
    let u = |rng: &mut StreamRng, r: [f64; 2]| r[0] + rng.random::<f64>() * (r[1] - r[0]);
    let d = u(rng, spec.distance_m);
    let e = u(rng, spec.elevation_deg).to_radians();
    let a = u(rng, spec.azimuth_deg).to_radians();
    let j = spec.look_at_jitter_m;
    let target = P3::new(
        (rng.random::<f64>() * 2.0 - 1.0) * j,
        (rng.random::<f64>() * 2.0 - 1.0) * j,
        0.0,
    );
    let pos = target + V3::new(e.cos_p() * a.cos_p(), e.cos_p() * a.sin_p(), e.sin_p()) * d;
    look_at(spec.intrinsics(), pos, target)
}

/// Something to draw: a mesh (its own frame), its pose in the scene and its segmentation id.
pub struct Drawable<'a> {
    /// Mesh, own frame.
    pub mesh: &'a Mesh,
    /// Own frame → scene frame.
    pub scene_from_mesh: Pose,
    /// Segmentation id (0 table, k instance).
    pub id: u16,
    /// Skip triangles facing away from the camera: only for closed, outward-oriented meshes.
    pub cull_back: bool,
}

/// A rendered view.
#[derive(Clone, Debug)]
pub struct DepthImage {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Depth (camera z), m, row-major; 0 = nothing.
    pub depth: Vec<f32>,
    /// Segmentation id per pixel.
    pub segmentation: Vec<u16>,
    /// Unit normal of the surface seen, camera frame, facing the camera.
    pub normal: Vec<[f32; 3]>,
}

/// Rasterise the drawables with a z-buffer (see the module docs for conventions).
pub fn render(camera: &Camera, items: &[Drawable], clip_m: [f64; 2]) -> DepthImage {
    let k = camera.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let mut zbuf = vec![f64::INFINITY; w * h];
    let mut seg = vec![NOTHING; w * h];
    let mut nrm = vec![[0.0f32; 3]; w * h];
    let camera_from_scene = camera.scene_from_camera.inverse();
    let near = clip_m[0];
    let mut cam_pts: Vec<P3> = Vec::new();
    for it in items {
        let camera_from_mesh = camera_from_scene * it.scene_from_mesh;
        cam_pts.clear();
        cam_pts.extend(it.mesh.vertices.iter().map(|v| camera_from_mesh * v));
        for t in &it.mesh.triangles {
            let tri = [
                cam_pts[t[0] as usize],
                cam_pts[t[1] as usize],
                cam_pts[t[2] as usize],
            ];
            let n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0]));
            let Some(mut n) = n.try_normalize(1e-18) else {
                continue;
            };
            if n.dot(&tri[0].coords) > 0.0 {
                if it.cull_back {
                    continue;
                }
                n = -n;
            }
            let nf = [n.x as f32, n.y as f32, n.z as f32];
            // clip against the near plane (Sutherland–Hodgman), then fan
            let mut poly: [P3; 4] = [P3::origin(); 4];
            let mut np = 0;
            for i in 0..3 {
                let (a, b) = (tri[i], tri[(i + 1) % 3]);
                let (ina, inb) = (a.z >= near, b.z >= near);
                if ina {
                    poly[np] = a;
                    np += 1;
                }
                if ina != inb {
                    let s = (near - a.z) / (b.z - a.z);
                    poly[np] = a + (b - a) * s;
                    np += 1;
                }
            }
            for f in 1..np.saturating_sub(1) {
                raster_triangle(
                    &k,
                    [poly[0], poly[f], poly[f + 1]],
                    &mut zbuf,
                    &mut seg,
                    &mut nrm,
                    nf,
                    it.id,
                    (w, h),
                );
            }
        }
    }
    let far = clip_m[1];
    let depth = zbuf
        .iter()
        .zip(seg.iter_mut())
        .map(|(z, s)| {
            if z.is_finite() && *z <= far {
                *z as f32
            } else {
                *s = NOTHING;
                0.0
            }
        })
        .collect();
    DepthImage {
        width: w,
        height: h,
        depth,
        segmentation: seg,
        normal: nrm,
    }
}

#[allow(clippy::too_many_arguments)]
fn raster_triangle(
    k: &Intrinsics,
    t: [P3; 3],
    zbuf: &mut [f64],
    seg: &mut [u16],
    nrm: &mut [[f32; 3]],
    n: [f32; 3],
    id: u16,
    (w, h): (usize, usize),
) {
    let proj = |p: &P3| (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
    let s = [proj(&t[0]), proj(&t[1]), proj(&t[2])];
    let area = (s[1].0 - s[0].0) * (s[2].1 - s[0].1) - (s[1].1 - s[0].1) * (s[2].0 - s[0].0);
    if area.abs() < 1e-12 || !area.is_finite() {
        return;
    }
    let minx = s
        .iter()
        .map(|p| p.0)
        .fold(f64::INFINITY, f64::min)
        .ceil()
        .max(0.0);
    let maxx = s
        .iter()
        .map(|p| p.0)
        .fold(f64::NEG_INFINITY, f64::max)
        .floor()
        .min(w as f64 - 1.0);
    let miny = s
        .iter()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .ceil()
        .max(0.0);
    let maxy = s
        .iter()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max)
        .floor()
        .min(h as f64 - 1.0);
    if minx > maxx || miny > maxy {
        return;
    }
    let inv = [1.0 / t[0].z, 1.0 / t[1].z, 1.0 / t[2].z];
    let inv_area = 1.0 / area;
    // edge function of the edge opposite vertex i, as a·x + b·y + c
    let edge = |i: usize| {
        let (p, q) = (s[(i + 1) % 3], s[(i + 2) % 3]);
        let a = (p.1 - q.1) * inv_area;
        let b = (q.0 - p.0) * inv_area;
        let c = (p.0 * q.1 - p.1 * q.0) * inv_area;
        (a, b, c)
    };
    let e = [edge(0), edge(1), edge(2)];
    for y in miny as usize..=maxy as usize {
        let yf = y as f64;
        for x in minx as usize..=maxx as usize {
            let xf = x as f64;
            let l0 = e[0].0 * xf + e[0].1 * yf + e[0].2;
            let l1 = e[1].0 * xf + e[1].1 * yf + e[1].2;
            let l2 = 1.0 - l0 - l1;
            if l0 < 0.0 || l1 < 0.0 || l2 < 0.0 {
                continue;
            }
            let z = 1.0 / (l0 * inv[0] + l1 * inv[1] + l2 * inv[2]);
            let i = y * w + x;
            if z < zbuf[i] {
                zbuf[i] = z;
                seg[i] = id;
                nrm[i] = n;
            }
        }
    }
}

/// The exact depth through the centre of pixel (u, v) by ray casting every drawable's mesh with
/// parry (the oracle of the rasteriser). Returns (depth m, id), or None.
pub fn ray_cast_pixel(
    camera: &Camera,
    items: &[(Drawable, rapier3d_f64::parry::shape::TriMesh)],
    u: usize,
    v: usize,
    clip_m: [f64; 2],
) -> Option<(f64, u16)> {
    use rapier3d_f64::parry::query::{Ray, RayCast};
    let k = camera.intrinsics;
    let d_cam = V3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
    let mut best: Option<(f64, u16)> = None;
    for (it, tm) in items {
        let mesh_from_camera = it.scene_from_mesh.inverse() * camera.scene_from_camera;
        let o = mesh_from_camera * P3::origin();
        let d = mesh_from_camera * d_cam;
        let ray = Ray::new(crate::math::to_glam(&o), crate::math::to_glam(&P3::from(d)));
        if let Some(t) = tm.cast_local_ray(&ray, 100.0, false) {
            // d_cam has unit z, so the ray parameter is the camera z
            if t >= clip_m[0] && t <= clip_m[1] && best.is_none_or(|b| t < b.0) {
                best = Some((t, it.id));
            }
        }
    }
    best
}

/// A parry triangle mesh of a [`Mesh`] (for ray casting).
pub fn trimesh(mesh: &Mesh) -> Option<rapier3d_f64::parry::shape::TriMesh> {
    rapier3d_f64::parry::shape::TriMesh::new(
        mesh.vertices.iter().map(crate::math::to_glam).collect(),
        mesh.triangles.clone(),
    )
    .ok()
}

/// A partial point cloud in the scene frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PartialCloud {
    /// Points, scene frame, m.
    pub points: Vec<[f32; 3]>,
    /// Unit normals, scene frame, facing the camera that saw the point.
    pub normals: Vec<[f32; 3]>,
    /// Segmentation id (0 table, k instance).
    pub instance: Vec<u16>,
    /// Index of the view the point comes from.
    pub view: Vec<u8>,
}

/// Back-project a depth image into the scene frame (with optional Gaussian depth noise σ, m),
/// appending to `cloud`.
pub fn back_project(
    camera: &Camera,
    img: &DepthImage,
    view: u8,
    noise_m: f64,
    rng: &mut StreamRng,
    cloud: &mut PartialCloud,
) {
    let k = camera.intrinsics;
    let rot = camera.scene_from_camera.rotation;
    for v in 0..img.height {
        for u in 0..img.width {
            let i = v * img.width + u;
            if img.segmentation[i] == NOTHING {
                continue;
            }
            let mut z = img.depth[i] as f64;
            if noise_m > 0.0 {
                let (u1, u2) = (rng.random::<f64>().max(1e-300), rng.random::<f64>());
                z += noise_m * (-2.0 * u1.ln_p()).sqrt() * (std::f64::consts::TAU * u2).cos_p();
            }
            let p_cam = P3::new((u as f64 - k.cx) / k.fx * z, (v as f64 - k.cy) / k.fy * z, z);
            let p = camera.scene_from_camera * p_cam;
            let n = rot
                * V3::new(
                    img.normal[i][0] as f64,
                    img.normal[i][1] as f64,
                    img.normal[i][2] as f64,
                );
            cloud.points.push([p.x as f32, p.y as f32, p.z as f32]);
            cloud.normals.push([n.x as f32, n.y as f32, n.z as f32]);
            cloud.instance.push(img.segmentation[i]);
            cloud.view.push(view);
        }
    }
}

/// Keep `n` points by a seeded subset (partial Fisher–Yates), in their original order.
pub fn downsample(cloud: &PartialCloud, n: usize, rng: &mut StreamRng) -> PartialCloud {
    if cloud.points.len() <= n {
        return cloud.clone();
    }
    let mut keep = crate::rng::sample_indices(cloud.points.len(), n, rng);
    keep.sort_unstable();
    PartialCloud {
        points: keep.iter().map(|&i| cloud.points[i]).collect(),
        normals: keep.iter().map(|&i| cloud.normals[i]).collect(),
        instance: keep.iter().map(|&i| cloud.instance[i]).collect(),
        view: keep.iter().map(|&i| cloud.view[i]).collect(),
    }
}

/// Which of an object's surface points (object frame, with outward normals) a view sees: inside
/// the image, facing the camera, and not hidden (depth within `tol_m` of the z-buffer at a pixel
/// of the same instance).
#[allow(clippy::too_many_arguments)] // the view, its image and the object's instance and points
pub fn visible_points(
    camera: &Camera,
    img: &DepthImage,
    id: u16,
    scene_from_object: &Pose,
    points: &[P3],
    normals: &[V3],
    tol_m: f64,
    seen: &mut [bool],
) {
    let k = camera.intrinsics;
    let camera_from_object = camera.scene_from_camera.inverse() * scene_from_object;
    for (j, (p, n)) in points.iter().zip(normals).enumerate() {
        let pc = camera_from_object * p;
        if pc.z <= 0.0 {
            continue;
        }
        let nc = camera_from_object.rotation * n;
        if nc.dot(&pc.coords) >= 0.0 {
            continue;
        }
        let (u, v) = (
            (k.fx * pc.x / pc.z + k.cx).round(),
            (k.fy * pc.y / pc.z + k.cy).round(),
        );
        if u < 0.0 || v < 0.0 || u >= img.width as f64 || v >= img.height as f64 {
            continue;
        }
        let i = v as usize * img.width + u as usize;
        if img.segmentation[i] == id && pc.z <= img.depth[i] as f64 + tol_m {
            seen[j] = true;
        }
    }
}
