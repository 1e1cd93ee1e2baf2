//! Triangle meshes with per-face part labels: validation, welding, orientation repair,
//! watertightness, volume and mass properties, OBJ export.
//!
//! Vertices are in metres, in whatever frame the owner says (source or object frame).
//! Triangles are counter-clockwise seen from outside (right-hand rule gives the outward normal).
//! One file (about 600 lines and its unit tests): validation, welding, repair and the mass
//! properties all work on the same indexed triangle arrays.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::math::{Matrix3, P3, V3};

/// Semantic part of an object surface, one per triangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[repr(u8)]
pub enum Part {
    /// No part label (user meshes).
    Unknown = 0,
    /// The main body.
    Body = 1,
    /// A handle (mug, pan, hammer).
    Handle = 2,
    /// A tool head (hammer head, spray nozzle head).
    Head = 3,
    /// A lid or cap (bottle cap, can lid).
    Lid = 4,
    /// A neck (bottle neck).
    Neck = 5,
    /// A trigger (spray bottle).
    Trigger = 6,
    /// A stem or tip (banana, fruit).
    Stem = 7,
    /// A shaft or blade (screwdriver shaft, spatula blade).
    Shaft = 8,
}

impl Part {
    /// All parts in label order.
    pub const ALL: [Part; 9] = [
        Part::Unknown,
        Part::Body,
        Part::Handle,
        Part::Head,
        Part::Lid,
        Part::Neck,
        Part::Trigger,
        Part::Stem,
        Part::Shaft,
    ];
    /// Lower-case name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Part::Unknown => "unknown",
            Part::Body => "body",
            Part::Handle => "handle",
            Part::Head => "head",
            Part::Lid => "lid",
            Part::Neck => "neck",
            Part::Trigger => "trigger",
            Part::Stem => "stem",
            Part::Shaft => "shaft",
        }
    }
    /// The part for a stored label byte (unknown bytes map to `Unknown`).
    pub fn from_u8(v: u8) -> Part {
        Part::ALL.get(v as usize).copied().unwrap_or(Part::Unknown)
    }
}

/// Why a mesh was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// No triangles (or no vertices).
    #[error("mesh is empty ({vertices} vertices, {triangles} triangles)")]
    Empty {
        /// vertex count
        vertices: usize,
        /// triangle count
        triangles: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {index} has a non-finite coordinate")]
    NonFinite {
        /// vertex index
        index: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {vertex}, but there are only {count} vertices")]
    IndexOutOfRange {
        /// triangle index
        triangle: usize,
        /// bad vertex index
        vertex: u32,
        /// vertex count
        count: usize,
    },
    /// Every triangle has (almost) zero area.
    #[error("mesh is degenerate: total surface area {area_m2:.3e} m² after removing zero-area triangles")]
    Degenerate {
        /// remaining area
        area_m2: f64,
    },
    /// The bounding box has no thickness: a single sheet (or a file cut off after its first
    /// faces) encloses no volume to grasp.
    #[error("mesh is flat: bounding box {:.4} × {:.4} × {:.4} m, its thinnest side below 0.1 % of its diagonal (a single sheet, or a file cut off after its first faces?)", extents_m[0], extents_m[1], extents_m[2])]
    Flat {
        /// bounding-box size, m
        extents_m: [f64; 3],
    },
    /// Bounding box larger than allowed (wrong units?).
    #[error(
        "mesh is absurdly large: bounding-box diagonal {diagonal_m:.3} m exceeds {max_m} m (wrong units?)"
    )]
    TooLarge {
        /// diagonal
        diagonal_m: f64,
        /// limit
        max_m: f64,
    },
    /// Bounding box smaller than allowed (wrong units?).
    #[error(
        "mesh is absurdly small: bounding-box diagonal {diagonal_m:.3e} m is below {min_m} m (wrong units?)"
    )]
    TooSmall {
        /// diagonal
        diagonal_m: f64,
        /// limit
        min_m: f64,
    },
}

/// Size limits used by [`Mesh::validate`].
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct SizeLimits {
    /// Smallest accepted bounding-box diagonal, m (default: `0.005`).
    pub min_diagonal_m: f64,
    /// Largest accepted bounding-box diagonal, m (default: `2.0`).
    pub max_diagonal_m: f64,
}

impl Default for SizeLimits {
    fn default() -> Self {
        Self {
            min_diagonal_m: 0.005,
            max_diagonal_m: 2.0,
        }
    }
}

/// Topology summary of a mesh.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Topology {
    /// Undirected edges used by exactly one triangle.
    pub boundary_edges: usize,
    /// Undirected edges used by more than two triangles.
    pub nonmanifold_edges: usize,
    /// Edges shared by two triangles that traverse them in the same direction.
    pub inconsistent_edges: usize,
    /// Connected components (triangles sharing vertices).
    pub components: usize,
}

impl Topology {
    /// Closed, 2-manifold and consistently oriented.
    pub fn watertight(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0 && self.inconsistent_edges == 0
    }
}

/// An indexed triangle mesh with one part label per triangle. Units: metres.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Mesh {
    /// Vertex positions, m.
    pub vertices: Vec<P3>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// One part label per triangle.
    pub parts: Vec<Part>,
}

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// minimum corner, m
    pub min: P3,
    /// maximum corner, m
    pub max: P3,
}

impl Aabb {
    /// Centre of the box.
    pub fn center(&self) -> P3 {
        nalgebra::center(&self.min, &self.max)
    }
    /// Edge lengths, m.
    pub fn extents(&self) -> V3 {
        self.max - self.min
    }
    /// Diagonal length, m.
    pub fn diagonal(&self) -> f64 {
        self.extents().norm()
    }
    /// Whether `p` lies inside the box grown by `margin` (m).
    pub fn contains(&self, p: &P3, margin: f64) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] - margin && p[i] <= self.max[i] + margin)
    }
}

impl Mesh {
    /// A mesh whose faces all carry `part`.
    pub fn new(vertices: Vec<P3>, triangles: Vec<[u32; 3]>, part: Part) -> Self {
        let parts = vec![part; triangles.len()];
        Self {
            vertices,
            triangles,
            parts,
        }
    }

    /// Append another mesh (its own vertices and labels).
    pub fn append(&mut self, other: &Mesh) {
        let off = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + off, t[1] + off, t[2] + off]),
        );
        self.parts.extend_from_slice(&other.parts);
    }

    /// Bounding box of the vertices used by triangles (or of all vertices if there are none).
    pub fn aabb(&self) -> Aabb {
        let mut min = P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut max = P3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for v in &self.vertices {
            for i in 0..3 {
                min[i] = min[i].min(v[i]);
                max[i] = max[i].max(v[i]);
            }
        }
        Aabb { min, max }
    }

    /// The three corners of triangle `t`.
    pub fn corners(&self, t: usize) -> [P3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Area-weighted normal (cross product / 2) of triangle `t`; its norm is the area, m².
    pub fn area_vector(&self, t: usize) -> V3 {
        let [a, b, c] = self.corners(t);
        (b - a).cross(&(c - a)) * 0.5
    }

    /// Total surface area, m².
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| self.area_vector(t).norm())
            .sum()
    }

    /// Signed enclosed volume, m³ (positive for a closed mesh with outward normals).
    pub fn signed_volume(&self) -> f64 {
        self.triangles_volume(0..self.triangles.len())
    }

    fn triangles_volume(&self, faces: impl Iterator<Item = usize>) -> f64 {
        faces
            .map(|t| {
                let [a, b, c] = self.corners(t);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    /// Check for emptiness, bad indices, non-finite coordinates, zero area, no thickness and
    /// absurd size.
    pub fn validate(&self, limits: &SizeLimits) -> Result<(), MeshError> {
        if self.vertices.is_empty() || self.triangles.is_empty() {
            return Err(MeshError::Empty {
                vertices: self.vertices.len(),
                triangles: self.triangles.len(),
            });
        }
        if let Some(index) = self
            .vertices
            .iter()
            .position(|v| !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite()))
        {
            return Err(MeshError::NonFinite { index });
        }
        let n = self.vertices.len();
        for (ti, t) in self.triangles.iter().enumerate() {
            if let Some(&v) = t.iter().find(|&&v| v as usize >= n) {
                return Err(MeshError::IndexOutOfRange {
                    triangle: ti,
                    vertex: v,
                    count: n,
                });
            }
        }
        let diag = self.aabb().diagonal();
        let area = self.area();
        if area <= (1e-6 * diag).powi(2) || !area.is_finite() {
            return Err(MeshError::Degenerate { area_m2: area });
        }
        let e = self.aabb().extents();
        if e.min() <= 1e-3 * diag {
            return Err(MeshError::Flat {
                extents_m: [e.x, e.y, e.z],
            });
        }
        if diag > limits.max_diagonal_m {
            return Err(MeshError::TooLarge {
                diagonal_m: diag,
                max_m: limits.max_diagonal_m,
            });
        }
        if diag < limits.min_diagonal_m {
            return Err(MeshError::TooSmall {
                diagonal_m: diag,
                min_m: limits.min_diagonal_m,
            });
        }
        Ok(())
    }

    /// Merge vertices closer than `tol_m`, drop unused vertices, triangles with repeated
    /// vertices or zero area, and duplicate triangles. Returns how many triangles were removed.
    ///
    /// Vertices are snapped to a grid of cell `tol_m`; a vertex joins the first earlier vertex
    /// within `tol_m` in its own or a neighbouring cell. Deterministic (input order).
    pub fn weld(&mut self, tol_m: f64) -> usize {
        let tol = tol_m.max(1e-12);
        let key = |p: &P3| {
            [
                (p.x / tol).floor() as i64,
                (p.y / tol).floor() as i64,
                (p.z / tol).floor() as i64,
            ]
        };
        let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        let mut new_pos: Vec<P3> = Vec::new();
        let mut remap = vec![0u32; self.vertices.len()];
        for (i, p) in self.vertices.iter().enumerate() {
            let k = key(p);
            let mut found = None;
            'search: for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(c) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                            for &j in c {
                                if (new_pos[j as usize] - p).norm() <= tol {
                                    found = Some(j);
                                    break 'search;
                                }
                            }
                        }
                    }
                }
            }
            let j = found.unwrap_or_else(|| {
                let j = new_pos.len() as u32;
                new_pos.push(*p);
                grid.entry(k).or_default().push(j);
                j
            });
            remap[i] = j;
        }
        let before = self.triangles.len();
        let mut seen: HashMap<[u32; 3], ()> = HashMap::new();
        let mut tris = Vec::with_capacity(before);
        let mut parts = Vec::with_capacity(before);
        let area_eps = (1e-9_f64).max(tol * tol * 1e-6);
        for (t, part) in self.triangles.iter().zip(&self.parts) {
            let m = [remap[t[0] as usize], remap[t[1] as usize], remap[t[2] as usize]];
            if m[0] == m[1] || m[1] == m[2] || m[0] == m[2] {
                continue;
            }
            let (a, b, c) = (
                new_pos[m[0] as usize],
                new_pos[m[1] as usize],
                new_pos[m[2] as usize],
            );
            if (b - a).cross(&(c - a)).norm() * 0.5 <= area_eps * 1e-6 {
                continue;
            }
            let mut s = m;
            s.sort_unstable();
            if seen.insert(s, ()).is_some() {
                continue;
            }
            tris.push(m);
            parts.push(*part);
        }
        // drop unused vertices, keeping order
        let mut used = vec![u32::MAX; new_pos.len()];
        let mut verts = Vec::new();
        for t in &mut tris {
            for v in t.iter_mut() {
                if used[*v as usize] == u32::MAX {
                    used[*v as usize] = verts.len() as u32;
                    verts.push(new_pos[*v as usize]);
                }
                *v = used[*v as usize];
            }
        }
        self.vertices = verts;
        self.triangles = tris;
        self.parts = parts;
        before - self.triangles.len()
    }

    /// Connected components: a component id per triangle (triangles sharing a vertex are connected),
    /// numbered in order of first appearance, and the number of components.
    pub fn components(&self) -> (Vec<u32>, usize) {
        let mut uf: Vec<u32> = (0..self.vertices.len() as u32).collect();
        fn find(uf: &mut [u32], mut x: u32) -> u32 {
            while uf[x as usize] != x {
                uf[x as usize] = uf[uf[x as usize] as usize];
                x = uf[x as usize];
            }
            x
        }
        for t in &self.triangles {
            let a = find(&mut uf, t[0]);
            for &v in &t[1..] {
                let b = find(&mut uf, v);
                if a != b {
                    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                    uf[hi as usize] = lo;
                }
            }
        }
        let mut ids: HashMap<u32, u32> = HashMap::new();
        let mut comp = Vec::with_capacity(self.triangles.len());
        for t in &self.triangles {
            let r = find(&mut uf, t[0]);
            let n = ids.len() as u32;
            comp.push(*ids.entry(r).or_insert(n));
        }
        let n = ids.len();
        (comp, n)
    }

    /// Per undirected edge: the triangles using it and the direction each traverses it.
    fn edge_map(&self) -> HashMap<(u32, u32), Vec<(u32, bool)>> {
        let mut m: HashMap<(u32, u32), Vec<(u32, bool)>> = HashMap::new();
        for (ti, t) in self.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let (key, fwd) = if a < b { ((a, b), true) } else { ((b, a), false) };
                m.entry(key).or_default().push((ti as u32, fwd));
            }
        }
        m
    }

    /// Boundary, non-manifold and inconsistently oriented edges, and the component count.
    #[allow(clippy::iter_over_hash_type)] // counts: the order of the edges does not matter
    pub fn topology(&self) -> Topology {
        let mut topo = Topology {
            components: self.components().1,
            ..Default::default()
        };
        for uses in self.edge_map().values() {
            match uses.len() {
                1 => topo.boundary_edges += 1,
                2 => {
                    if uses[0].1 == uses[1].1 {
                        topo.inconsistent_edges += 1;
                    }
                }
                _ => topo.nonmanifold_edges += 1,
            }
        }
        topo
    }

    /// Make the triangle orientation consistent within each connected component (by flood fill
    /// across manifold edges), then flip every closed component whose signed volume is negative
    /// so that normals point outward. Returns the number of flipped triangles.
    ///
    /// Only done where safe: a component with non-manifold edges, or one whose orientation cannot
    /// be made consistent (a Möbius-like surface), is left as it was.
    #[allow(clippy::iter_over_hash_type)] // per-component flags: the order of the edges does not matter
    pub fn repair_orientation(&mut self) -> usize {
        let edges = self.edge_map();
        let (comp, ncomp) = self.components();
        let nt = self.triangles.len();
        // adjacency across manifold edges
        let mut adj: Vec<Vec<(u32, (u32, u32))>> = vec![Vec::new(); nt];
        let mut unsafe_comp = vec![false; ncomp];
        let mut sorted_edges: Vec<_> = edges.iter().collect();
        sorted_edges.sort_unstable_by_key(|(k, _)| **k);
        for (key, uses) in sorted_edges {
            if uses.len() == 2 {
                let (a, b) = (uses[0].0, uses[1].0);
                adj[a as usize].push((b, *key));
                adj[b as usize].push((a, *key));
            } else if uses.len() > 2 {
                unsafe_comp[comp[uses[0].0 as usize] as usize] = true;
            }
        }
        let directed = |t: &[u32; 3], a: u32, b: u32| (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b);
        let mut flip = vec![false; nt];
        let mut visited = vec![false; nt];
        for start in 0..nt {
            if visited[start] || unsafe_comp[comp[start] as usize] {
                continue;
            }
            visited[start] = true;
            let mut stack = vec![start];
            while let Some(f) = stack.pop() {
                let tf = self.oriented(f, flip[f]);
                for &(g, (a, b)) in &adj[f] {
                    let g = g as usize;
                    // f traverses the edge as (x, y); a consistent g must traverse (y, x)
                    let (x, y) = if directed(&tf, a, b) { (a, b) } else { (b, a) };
                    let tg = self.triangles[g];
                    let g_needs_flip = directed(&tg, x, y);
                    if visited[g] {
                        // already oriented: it must agree, else the surface is not orientable
                        if directed(&self.oriented(g, flip[g]), x, y) {
                            unsafe_comp[comp[g] as usize] = true;
                        }
                        continue;
                    }
                    visited[g] = true;
                    flip[g] = g_needs_flip;
                    stack.push(g);
                }
            }
        }
        let mut flipped = 0;
        for t in 0..nt {
            if flip[t] && !unsafe_comp[comp[t] as usize] {
                self.triangles[t].swap(1, 2);
                flipped += 1;
            }
        }
        // outward: flip closed components with negative volume
        let topo_edges = self.edge_map();
        let mut closed = vec![true; ncomp];
        for uses in topo_edges.values() {
            if uses.len() != 2 || uses[0].1 == uses[1].1 {
                closed[comp[uses[0].0 as usize] as usize] = false;
            }
        }
        for c in 0..ncomp {
            if !closed[c] || unsafe_comp[c] {
                continue;
            }
            let vol = self.triangles_volume((0..nt).filter(|&t| comp[t] as usize == c));
            if vol < 0.0 {
                for t in (0..nt).filter(|&t| comp[t] as usize == c) {
                    self.triangles[t].swap(1, 2);
                    flipped += 1;
                }
            }
        }
        flipped
    }

    fn oriented(&self, t: usize, flip: bool) -> [u32; 3] {
        let mut tri = self.triangles[t];
        if flip {
            tri.swap(1, 2);
        }
        tri
    }

    /// Apply a transform `new_from_old` to every vertex.
    pub fn transform(&mut self, new_from_old: &crate::math::Pose) {
        for v in &mut self.vertices {
            *v = new_from_old * *v;
        }
    }

    /// Scale every vertex about the origin.
    pub fn scale(&mut self, s: f64) {
        for v in &mut self.vertices {
            v.coords *= s;
        }
    }

    /// Mass properties for a uniform density (kg/m³), integrating over the closed surface
    /// (divergence theorem, via parry). Meaningful for closed, outward-oriented meshes.
    pub fn mass_properties(&self, density_kg_m3: f64) -> MassProps {
        let verts: Vec<_> = self.vertices.iter().map(crate::math::to_glam).collect();
        let mp = parry3d_f64::mass_properties::MassProperties::from_trimesh(
            density_kg_m3,
            &verts,
            &self.triangles,
        );
        MassProps::from_parry(&mp)
    }

    /// The vertices and triangles of component `c` (ids from [`Mesh::components`]).
    pub fn component_mesh(&self, comp: &[u32], c: u32) -> Mesh {
        let mut m = Mesh::default();
        let mut map: HashMap<u32, u32> = HashMap::new();
        for (t, tri) in self.triangles.iter().enumerate() {
            if comp[t] != c {
                continue;
            }
            let mut nt = [0u32; 3];
            for k in 0..3 {
                let n = m.vertices.len() as u32;
                nt[k] = *map.entry(tri[k]).or_insert_with(|| {
                    m.vertices.push(self.vertices[tri[k] as usize]);
                    n
                });
            }
            m.triangles.push(nt);
            m.parts.push(self.parts[t]);
        }
        m
    }

    /// Write as Wavefront OBJ (metres), one `g` group per part label.
    pub fn write_obj(&self, path: &Path) -> std::io::Result<()> {
        let mut f = std::fs::File::create(path)?;
        f.write_all(self.to_obj().as_bytes())
    }

    /// The mesh as OBJ text (metres; one group per part label, in face order).
    pub fn to_obj(&self) -> String {
        let mut s = String::with_capacity(self.vertices.len() * 40 + self.triangles.len() * 24);
        let _ = writeln!(s, "# dexfarm mesh, metres");
        for v in &self.vertices {
            let _ = writeln!(s, "v {:.9} {:.9} {:.9}", v.x, v.y, v.z);
        }
        let mut current: Option<Part> = None;
        for (t, p) in self.triangles.iter().zip(&self.parts) {
            if current != Some(*p) {
                let _ = writeln!(s, "g {}", p.name());
                current = Some(*p);
            }
            let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        s
    }
}

/// Mass, centre of mass and inertia of a rigid body.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MassProps {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Volume, m³ (mass / density).
    pub volume_m3: f64,
    /// Centre of mass in the mesh's frame, m.
    pub com: P3,
    /// Inertia tensor about the centre of mass, in the mesh's axes, kg·m².
    pub inertia_kg_m2: Matrix3<f64>,
}

impl MassProps {
    fn from_parry(mp: &parry3d_f64::mass_properties::MassProperties) -> Self {
        let mass = mp.mass();
        let i = mp.reconstruct_inertia_matrix();
        let inertia = Matrix3::new(
            i.x_axis.x, i.y_axis.x, i.z_axis.x, i.x_axis.y, i.y_axis.y, i.z_axis.y, i.x_axis.z, i.y_axis.z,
            i.z_axis.z,
        );
        Self {
            mass_kg: mass,
            volume_m3: 0.0,
            com: crate::math::from_glam(mp.local_com),
            inertia_kg_m2: inertia,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::box_mesh;

    #[test]
    fn box_volume_mass_and_inertia_match_closed_form() {
        let m = box_mesh(V3::new(0.1, 0.2, 0.3), Part::Body);
        assert!(m.topology().watertight());
        assert!((m.signed_volume() - 0.006).abs() < 1e-12);
        let mp = m.mass_properties(500.0);
        assert!((mp.mass_kg - 3.0).abs() < 1e-9);
        let ixx = 3.0 / 12.0 * (0.2f64.powi(2) + 0.3f64.powi(2));
        assert!(
            (mp.inertia_kg_m2[(0, 0)] - ixx).abs() < 1e-9,
            "{}",
            mp.inertia_kg_m2
        );
        assert!(mp.com.coords.norm() < 1e-12);
    }

    #[test]
    fn weld_merges_split_vertices_and_repair_fixes_flipped_faces() {
        let m = box_mesh(V3::new(0.1, 0.1, 0.1), Part::Body);
        // unshare all vertices and flip every other triangle
        let mut soup = Mesh::default();
        for t in 0..m.triangles.len() {
            let [a, b, c] = m.corners(t);
            let n = soup.vertices.len() as u32;
            soup.vertices.extend([a, b, c]);
            soup.triangles.push(if t % 2 == 0 {
                [n, n + 1, n + 2]
            } else {
                [n, n + 2, n + 1]
            });
            soup.parts.push(Part::Body);
        }
        assert!(!soup.topology().watertight());
        soup.weld(1e-7);
        assert_eq!(soup.vertices.len(), m.vertices.len());
        assert!(soup.topology().inconsistent_edges > 0);
        soup.repair_orientation();
        assert!(soup.topology().watertight());
        assert!(soup.signed_volume() > 0.0);
        // a fully inverted mesh is turned outward
        let mut inv = m.clone();
        for t in &mut inv.triangles {
            t.swap(1, 2);
        }
        assert!(inv.signed_volume() < 0.0);
        inv.repair_orientation();
        assert!((inv.signed_volume() - 0.001).abs() < 1e-12);
    }

    #[test]
    fn validation_rejects_bad_meshes_with_reasons() {
        let lim = SizeLimits::default();
        assert!(matches!(
            Mesh::default().validate(&lim),
            Err(MeshError::Empty { .. })
        ));
        let mut m = box_mesh(V3::new(0.1, 0.1, 0.1), Part::Body);
        assert!(m.validate(&lim).is_ok());
        m.vertices[0].x = f64::NAN;
        assert!(matches!(m.validate(&lim), Err(MeshError::NonFinite { index: 0 })));
        let mut big = box_mesh(V3::new(10.0, 10.0, 10.0), Part::Body);
        assert!(matches!(big.validate(&lim), Err(MeshError::TooLarge { .. })));
        big.triangles[0][0] = 999;
        assert!(matches!(
            big.validate(&lim),
            Err(MeshError::IndexOutOfRange {
                triangle: 0,
                vertex: 999,
                ..
            })
        ));
        let flat = Mesh::new(
            vec![P3::origin(), P3::new(0.1, 0.0, 0.0), P3::new(0.2, 0.0, 0.0)],
            vec![[0, 1, 2]],
            Part::Body,
        );
        assert!(matches!(flat.validate(&lim), Err(MeshError::Degenerate { .. })));
        // one triangle has area but no thickness
        let sheet = Mesh::new(
            vec![
                P3::new(0.0, 0.0, 0.0),
                P3::new(0.0, 0.05, 0.0),
                P3::new(0.0, 0.0, 0.04),
            ],
            vec![[0, 1, 2]],
            Part::Unknown,
        );
        assert!(matches!(sheet.validate(&lim), Err(MeshError::Flat { .. })));
    }
}
