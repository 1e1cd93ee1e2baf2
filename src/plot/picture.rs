//! Shaded pictures of meshes and points (the report's gallery): an orthographic z-buffer
//! rasteriser with Lambert shading, dark outlines where depth jumps, and translucent layers.
//!
//! A picture is drawn in layers ([`Layer`]): each is rasterised alone (meshes with per-mesh
//! colour, points as discs), then the layers are composited front to back at each pixel, a
//! layer with `opacity` < 1 letting what is behind it show through (the hand over the contact
//! map it covers). The view looks at the centre of everything drawn from a direction given by
//! azimuth and elevation (radians, world frame, z up) and scales it to fill the picture.

use crate::geometry::mesh::Mesh;
use crate::math::{P3, Pose, V3};

/// Colour of each class of Ω in every picture: 0 no contact (grey), 1 thumb (red), 2 index
/// (blue), 3 middle (green), 4 ring (purple), 5 little (orange).
pub const CLASS_RGB: [[u8; 3]; 6] = [
    [190, 190, 190],
    [214, 39, 40],
    [31, 119, 180],
    [44, 160, 44],
    [148, 103, 189],
    [255, 127, 14],
];

/// A mesh to draw: its own frame, its pose in the picture's world frame, one colour.
pub struct Solid<'a> {
    /// Mesh, own frame.
    pub mesh: &'a Mesh,
    /// Own frame → world frame.
    pub world_from_mesh: Pose,
    /// Colour.
    pub rgb: [u8; 3],
}

/// A point to draw as a disc facing the viewer.
#[derive(Clone, Copy, Debug)]
pub struct Dot {
    /// Position, world frame, m.
    pub p: P3,
    /// Colour.
    pub rgb: [u8; 3],
    /// Radius, m.
    pub radius_m: f64,
}

/// One layer of a picture.
pub struct Layer<'a> {
    /// Meshes.
    pub solids: Vec<Solid<'a>>,
    /// Points.
    pub dots: Vec<Dot>,
    /// 1 opaque; less lets the layers behind show through.
    pub opacity: f64,
}

/// The direction the picture is seen from.
#[derive(Clone, Copy, Debug)]
pub struct View {
    /// Azimuth of the eye about world z, rad (0: the eye on +x).
    pub azimuth_rad: f64,
    /// Elevation of the eye above the world xy plane, rad (within ±85°).
    pub elevation_rad: f64,
}

struct Frame {
    right: V3,
    up: V3,
    toward_eye: V3,
    centre: P3,
    scale: f64,
    w: usize,
    h: usize,
}

impl Frame {
    /// (x px, y px, depth m; larger depth = nearer the eye).
    fn project(&self, p: &P3) -> (f64, f64, f64) {
        let d = p - self.centre;
        (
            self.w as f64 * 0.5 + d.dot(&self.right) * self.scale,
            self.h as f64 * 0.5 - d.dot(&self.up) * self.scale,
            d.dot(&self.toward_eye),
        )
    }
}

struct Buffer {
    depth: Vec<f64>,
    rgb: Vec<[f64; 3]>,
}

/// Render the layers as RGB pixels (row-major, 3 bytes each) of `size` = (width, height), on
/// white.
pub fn render(layers: &[Layer], view: View, size: (u32, u32)) -> Vec<u8> {
    let (w, h) = (size.0 as usize, size.1 as usize);
    let el = view.elevation_rad.clamp(-85f64.to_radians(), 85f64.to_radians());
    let toward_eye = V3::new(
        el.cos() * view.azimuth_rad.cos(),
        el.cos() * view.azimuth_rad.sin(),
        el.sin(),
    );
    let right = V3::z().cross(&toward_eye).normalize();
    let up = toward_eye.cross(&right);
    // fit: the bounding box of everything drawn, in view coordinates
    let mut pts: Vec<P3> = Vec::new();
    for l in layers {
        for s in &l.solids {
            pts.extend(s.mesh.vertices.iter().map(|v| s.world_from_mesh * v));
        }
        pts.extend(l.dots.iter().map(|d| d.p));
    }
    let (mut lo, mut hi) = (
        P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
        P3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for p in pts.iter().filter(|p| p.coords.iter().all(|c| c.is_finite())) {
        let v = P3::new(p.coords.dot(&right), p.coords.dot(&up), p.coords.dot(&toward_eye));
        lo = lo.inf(&v);
        hi = hi.sup(&v);
    }
    if !lo.x.is_finite() {
        return vec![255; w * h * 3];
    }
    let mid = nalgebra::center(&lo, &hi);
    let centre = P3::from(right * mid.x + up * mid.y + toward_eye * mid.z);
    let span = ((hi.x - lo.x) / w as f64).max((hi.y - lo.y) / h as f64).max(1e-9);
    let frame = Frame {
        right,
        up,
        toward_eye,
        centre,
        scale: 0.9 / span,
        w,
        h,
    };
    // light from the viewer's upper left
    let light = (toward_eye * 0.8 + up * 0.5 - right * 0.3).normalize();
    let bufs: Vec<Buffer> = layers.iter().map(|l| raster(l, &frame, &light)).collect();
    let mut out = vec![255u8; w * h * 3];
    for i in 0..w * h {
        // front to back over the layers that drew this pixel
        let mut hits: Vec<(f64, [f64; 3], f64)> = bufs
            .iter()
            .zip(layers)
            .filter(|(b, _)| b.depth[i].is_finite())
            .map(|(b, l)| (b.depth[i], b.rgb[i], l.opacity.clamp(0.0, 1.0)))
            .collect();
        hits.sort_by(|a, b| b.0.total_cmp(&a.0));
        let (mut c, mut left) = ([0.0f64; 3], 1.0f64);
        for (_, rgb, a) in hits {
            for k in 0..3 {
                c[k] += left * a * rgb[k];
            }
            left *= 1.0 - a;
        }
        for k in 0..3 {
            out[i * 3 + k] = (c[k] + left * 255.0).round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// Pictures side by side (each its layers seen from its view, `size` px) under a band of
/// caption lines, as PNG bytes.
pub fn panels(panels: &[(&[Layer], View)], size: (u32, u32), caption: &[String]) -> anyhow::Result<Vec<u8>> {
    let band = 6 + 17 * caption.len() as u32 + 4;
    let n = panels.len().max(1) as u32;
    let (w, h) = (size.0 * n, size.1 + band);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    for (k, (layers, view)) in panels.iter().enumerate() {
        let img = render(layers, *view, size);
        for y in 0..size.1 as usize {
            let src = &img[y * size.0 as usize * 3..(y + 1) * size.0 as usize * 3];
            let dst = ((y + band as usize) * w as usize + k * size.0 as usize) * 3;
            rgb[dst..dst + src.len()].copy_from_slice(src);
        }
        // a thin rule between the panels
        if k > 0 {
            for y in band as usize..h as usize {
                let i = (y * w as usize + k * size.0 as usize) * 3;
                rgb[i..i + 3].copy_from_slice(&[160, 160, 160]);
            }
        }
    }
    super::caption(&mut rgb, (w, h), (8, 5), 14, caption)?;
    super::encode_png(&rgb, (w, h))
}

fn raster(l: &Layer, f: &Frame, light: &V3) -> Buffer {
    let (w, h) = (f.w, f.h);
    let mut depth = vec![f64::NEG_INFINITY; w * h];
    let mut rgb = vec![[0.0f64; 3]; w * h];
    for s in &l.solids {
        let p: Vec<(f64, f64, f64)> = s
            .mesh
            .vertices
            .iter()
            .map(|v| f.project(&(s.world_from_mesh * v)))
            .collect();
        let world: Vec<P3> = s.mesh.vertices.iter().map(|v| s.world_from_mesh * v).collect();
        for t in &s.mesh.triangles {
            let [a, b, c] = t.map(|i| i as usize);
            let Some(n) = (world[b] - world[a])
                .cross(&(world[c] - world[a]))
                .try_normalize(1e-20)
            else {
                continue;
            };
            // two-sided: the face lit as seen from the viewer's side
            let n = if n.dot(&f.toward_eye) < 0.0 { -n } else { n };
            let shade = 0.35 + 0.65 * n.dot(light).max(0.0);
            let col = s.rgb.map(|x| f64::from(x) * shade);
            tri(&[p[a], p[b], p[c]], col, &mut depth, &mut rgb, (w, h));
        }
    }
    for d in &l.dots {
        let (x, y, z) = f.project(&d.p);
        let r = (d.radius_m * f.scale).max(1.0);
        let z = z + d.radius_m; // in front of the surface the point lies on
        let col = d.rgb.map(f64::from);
        for yy in ((y - r).floor().max(0.0) as usize)..=((y + r).ceil().min(h as f64 - 1.0).max(0.0) as usize)
        {
            for xx in
                ((x - r).floor().max(0.0) as usize)..=((x + r).ceil().min(w as f64 - 1.0).max(0.0) as usize)
            {
                let (dx, dy) = (xx as f64 - x, yy as f64 - y);
                let i = yy * w + xx;
                if dx * dx + dy * dy <= r * r && z > depth[i] {
                    depth[i] = z;
                    rgb[i] = col;
                }
            }
        }
    }
    // outlines: darken where the depth jumps by more than 1 % of the picture's depth of view
    let jump = 0.01 * (w.max(h) as f64) / f.scale;
    let mut out = rgb.clone();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !depth[i].is_finite() {
                continue;
            }
            let edge = [
                (x.wrapping_sub(1), y),
                (x + 1, y),
                (x, y.wrapping_sub(1)),
                (x, y + 1),
            ]
            .iter()
            .any(|&(u, v)| {
                u < w && v < h && (!depth[v * w + u].is_finite() || depth[v * w + u] > depth[i] + jump)
            });
            if edge {
                out[i] = rgb[i].map(|c| c * 0.35);
            }
        }
    }
    Buffer { depth, rgb: out }
}

fn tri(
    p: &[(f64, f64, f64); 3],
    col: [f64; 3],
    depth: &mut [f64],
    rgb: &mut [[f64; 3]],
    (w, h): (usize, usize),
) {
    let area = (p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[1].1 - p[0].1) * (p[2].0 - p[0].0);
    if area.abs() < 1e-12 || !area.is_finite() {
        return;
    }
    let minx = p
        .iter()
        .map(|q| q.0)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0) as usize;
    let maxx = p
        .iter()
        .map(|q| q.0)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .min(w as f64 - 1.0);
    let miny = p
        .iter()
        .map(|q| q.1)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0) as usize;
    let maxy = p
        .iter()
        .map(|q| q.1)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .min(h as f64 - 1.0);
    if maxx < 0.0 || maxy < 0.0 {
        return;
    }
    for y in miny..=maxy as usize {
        for x in minx..=maxx as usize {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            let l0 = ((p[1].0 - px) * (p[2].1 - py) - (p[1].1 - py) * (p[2].0 - px)) / area;
            let l1 = ((p[2].0 - px) * (p[0].1 - py) - (p[2].1 - py) * (p[0].0 - px)) / area;
            let l2 = 1.0 - l0 - l1;
            if l0 < 0.0 || l1 < 0.0 || l2 < 0.0 {
                continue;
            }
            let z = l0 * p[0].2 + l1 * p[1].2 + l2 * p[2].2;
            let i = y * w + x;
            if z > depth[i] {
                depth[i] = z;
                rgb[i] = col;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mesh::Part;
    use crate::geometry::primitives::box_mesh;

    #[test]
    fn a_box_in_front_hides_the_box_behind_and_a_translucent_layer_shows_it() {
        // a red cube at the origin, a blue one 10 cm behind it (seen from +x)
        let cube = box_mesh(V3::new(0.05, 0.05, 0.05), Part::Unknown);
        let red = Solid {
            mesh: &cube,
            world_from_mesh: Pose::identity(),
            rgb: [255, 0, 0],
        };
        let blue = Solid {
            mesh: &cube,
            world_from_mesh: Pose::translation(-0.1, 0.0, 0.0),
            rgb: [0, 0, 255],
        };
        let view = View {
            azimuth_rad: 0.0,
            elevation_rad: 0.0,
        };
        let size = (64, 64);
        let px = |img: &[u8]| {
            let i = (32 * 64 + 32) * 3;
            [img[i], img[i + 1], img[i + 2]]
        };
        let opaque = render(
            &[Layer {
                solids: vec![blue, red],
                dots: vec![],
                opacity: 1.0,
            }],
            view,
            size,
        );
        let c = px(&opaque);
        assert!(
            c[0] > 100 && c[2] < 30,
            "the front (red) cube is not what the centre shows: {c:?}"
        );
        let blue = Solid {
            mesh: &cube,
            world_from_mesh: Pose::translation(-0.1, 0.0, 0.0),
            rgb: [0, 0, 255],
        };
        let red = Solid {
            mesh: &cube,
            world_from_mesh: Pose::identity(),
            rgb: [255, 0, 0],
        };
        let glass = render(
            &[
                Layer {
                    solids: vec![blue],
                    dots: vec![],
                    opacity: 1.0,
                },
                Layer {
                    solids: vec![red],
                    dots: vec![],
                    opacity: 0.5,
                },
            ],
            view,
            size,
        );
        let c = px(&glass);
        assert!(
            c[0] > 60 && c[2] > 60,
            "a half-opaque front cube does not let the blue one show: {c:?}"
        );
        // nothing drawn in a corner: white
        assert_eq!(&glass[..3], &[255, 255, 255]);
    }
}
