//! Mesh file loaders: OBJ (tobj), STL (stl_io), PLY (ply-rs-bw), and URDFs with mesh or
//! primitive geometry (urdf-rs). Every loader returns vertices in the file's own units and
//! frame (the "source" frame); unit conversion and scaling happen in preparation.
//!
//! OBJ groups or objects named after a [`Part`] (`g handle`) carry that part label, so our own
//! exported meshes load back with their labels; everything else is `Part::Unknown`.
//! Limitations: materials, textures, UVs and normals in files are ignored; PLY faces with more
//! than three vertices are fan-triangulated; URDF joints are taken at zero position.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::geometry::mesh::{Mesh, Part};
use crate::geometry::primitives::{box_mesh, capsule, cylinder, superquadric};
use crate::math::{P3, Pose, V3, pose_from_xyz_rpy};

/// A file could not be read as a mesh. Displays as `reason: path`.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{reason}: {}", path.display())]
pub struct LoadError {
    /// The file at fault.
    pub path: PathBuf,
    /// What went wrong (names the element or field where known).
    pub reason: String,
}

impl LoadError {
    /// A load error for `path`.
    pub fn new(path: &Path, reason: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            reason: reason.into(),
        }
    }
}

/// Supported mesh file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ
    Obj,
    /// STL, ASCII or binary
    Stl,
    /// PLY, ASCII or binary
    Ply,
}

impl MeshFormat {
    /// The format for a file name, by extension (case-insensitive).
    pub fn from_path(p: &Path) -> Option<MeshFormat> {
        match p.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "obj" => Some(MeshFormat::Obj),
            "stl" => Some(MeshFormat::Stl),
            "ply" => Some(MeshFormat::Ply),
            _ => None,
        }
    }
}

/// Load a mesh file by extension.
pub fn load_mesh_file(path: &Path) -> Result<Mesh, LoadError> {
    match MeshFormat::from_path(path) {
        Some(MeshFormat::Obj) => load_obj(path),
        Some(MeshFormat::Stl) => load_stl(path),
        Some(MeshFormat::Ply) => load_ply(path),
        None => Err(LoadError::new(
            path,
            "unsupported mesh format (expected .obj, .stl or .ply)",
        )),
    }
}

/// Load an OBJ file; all objects/groups are merged, polygons triangulated.
pub fn load_obj(path: &Path) -> Result<Mesh, LoadError> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_lines: true,
        ignore_points: true,
    };
    let (models, _materials) =
        tobj::load_obj(path, &opts).map_err(|e| LoadError::new(path, format!("OBJ parse error ({e})")))?;
    let mut mesh = Mesh::default();
    for m in &models {
        let part = Part::ALL
            .iter()
            .copied()
            .find(|p| *p != Part::Unknown && p.name() == m.name)
            .unwrap_or(Part::Unknown);
        let pos = &m.mesh.positions;
        let off = mesh.vertices.len() as u32;
        mesh.vertices.extend(
            pos.chunks_exact(3)
                .map(|c| P3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2]))),
        );
        for t in m.mesh.indices.chunks_exact(3) {
            mesh.triangles.push([t[0] + off, t[1] + off, t[2] + off]);
            mesh.parts.push(part);
        }
    }
    Ok(mesh)
}

/// Load the convex pieces of a decomposition file: one piece per OBJ object/group (`o`/`g`),
/// or per connected component for STL/PLY (and for an OBJ with a single group).
pub fn load_pieces(path: &Path) -> Result<Vec<Mesh>, LoadError> {
    if MeshFormat::from_path(path) == Some(MeshFormat::Obj) {
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ignore_lines: true,
            ignore_points: true,
        };
        let (models, _) = tobj::load_obj(path, &opts)
            .map_err(|e| LoadError::new(path, format!("OBJ parse error ({e})")))?;
        if models.len() > 1 {
            return Ok(models
                .iter()
                .map(|m| {
                    let v = m
                        .mesh
                        .positions
                        .chunks_exact(3)
                        .map(|c| P3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])))
                        .collect();
                    let t = m
                        .mesh
                        .indices
                        .chunks_exact(3)
                        .map(|t| [t[0], t[1], t[2]])
                        .collect();
                    Mesh::new(v, t, Part::Unknown)
                })
                .filter(|m| !m.triangles.is_empty())
                .collect());
        }
    }
    let mut m = load_mesh_file(path)?;
    // readers duplicate vertices per normal/texture index: weld exact duplicates before
    // splitting into connected components
    m.weld(1e-9);
    let (comp, n) = m.components();
    Ok((0..n as u32).map(|k| m.component_mesh(&comp, k)).collect())
}

/// Load an STL file (ASCII or binary).
pub fn load_stl(path: &Path) -> Result<Mesh, LoadError> {
    let mut f = std::fs::File::open(path).map_err(|e| LoadError::new(path, format!("cannot open ({e})")))?;
    let stl = stl_io::read_stl(&mut f).map_err(|e| LoadError::new(path, format!("STL parse error ({e})")))?;
    let vertices = stl
        .vertices
        .iter()
        .map(|v| P3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])))
        .collect();
    let triangles = stl
        .faces
        .iter()
        .map(|f| [f.vertices[0] as u32, f.vertices[1] as u32, f.vertices[2] as u32])
        .collect();
    Ok(Mesh::new(vertices, triangles, Part::Unknown))
}

/// Load a PLY file (ASCII or binary): element `vertex` with `x y z`, element `face` with a list
/// property `vertex_indices` (or `vertex_index`).
pub fn load_ply(path: &Path) -> Result<Mesh, LoadError> {
    use ply_rs_bw::ply::Property;
    let mut f = std::fs::File::open(path).map_err(|e| LoadError::new(path, format!("cannot open ({e})")))?;
    let parser = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
    let ply = parser
        .read_ply(&mut f)
        .map_err(|e| LoadError::new(path, format!("PLY parse error ({e})")))?;
    let scalar = |p: &Property| -> Option<f64> {
        Some(match p {
            Property::Float(v) => f64::from(*v),
            Property::Double(v) => *v,
            Property::Char(v) => f64::from(*v),
            Property::UChar(v) => f64::from(*v),
            Property::Short(v) => f64::from(*v),
            Property::UShort(v) => f64::from(*v),
            Property::Int(v) => f64::from(*v),
            Property::UInt(v) => f64::from(*v),
            _ => return None,
        })
    };
    let list = |p: &Property| -> Option<Vec<i64>> {
        Some(match p {
            Property::ListChar(v) => v.iter().map(|&x| i64::from(x)).collect(),
            Property::ListUChar(v) => v.iter().map(|&x| i64::from(x)).collect(),
            Property::ListShort(v) => v.iter().map(|&x| i64::from(x)).collect(),
            Property::ListUShort(v) => v.iter().map(|&x| i64::from(x)).collect(),
            Property::ListInt(v) => v.iter().map(|&x| i64::from(x)).collect(),
            Property::ListUInt(v) => v.iter().map(|&x| i64::from(x)).collect(),
            _ => return None,
        })
    };
    let verts = ply
        .payload
        .get("vertex")
        .ok_or_else(|| LoadError::new(path, "PLY has no element 'vertex'"))?;
    let mut vertices = Vec::with_capacity(verts.len());
    for (i, v) in verts.iter().enumerate() {
        let c = |k: &str| {
            v.get(k)
                .and_then(scalar)
                .ok_or_else(|| LoadError::new(path, format!("PLY vertex {i} lacks a numeric property '{k}'")))
        };
        vertices.push(P3::new(c("x")?, c("y")?, c("z")?));
    }
    let faces = ply
        .payload
        .get("face")
        .ok_or_else(|| LoadError::new(path, "PLY has no element 'face'"))?;
    let mut triangles = Vec::with_capacity(faces.len());
    for (i, fc) in faces.iter().enumerate() {
        let idx = fc
            .get("vertex_indices")
            .or_else(|| fc.get("vertex_index"))
            .and_then(list)
            .ok_or_else(|| {
                LoadError::new(
                    path,
                    format!("PLY face {i} lacks a list property 'vertex_indices'"),
                )
            })?;
        if idx.len() < 3 || idx.iter().any(|&x| x < 0 || x > i64::from(u32::MAX)) {
            return Err(LoadError::new(
                path,
                format!("PLY face {i} has bad vertex indices {idx:?}"),
            ));
        }
        for k in 1..idx.len() - 1 {
            triangles.push([idx[0] as u32, idx[k] as u32, idx[k + 1] as u32]);
        }
    }
    Ok(Mesh::new(vertices, triangles, Part::Unknown))
}

/// An object described by a URDF: the surface mesh (visual geometry, or collision geometry when
/// there is no visual) and, if the collision geometry is made of meshes, those meshes as the
/// precomputed convex decomposition. Both in the URDF root link's frame, file units.
pub struct UrdfObject {
    /// Surface mesh.
    pub surface: Mesh,
    /// Precomputed convex pieces (from mesh collision geometry), if any.
    pub collision: Option<Vec<Mesh>>,
}

/// Load an object URDF: every link's visual/collision geometry, posed by the fixed-joint tree at
/// zero joint positions. Mesh file names are resolved relative to the URDF's folder
/// (`package://pkg/` prefixes are stripped to a relative path).
pub fn load_urdf_object(path: &Path) -> Result<UrdfObject, LoadError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| LoadError::new(path, format!("cannot read ({e})")))?;
    let robot = urdf_rs::read_from_string(&text)
        .map_err(|e| LoadError::new(path, format!("URDF parse error ({e})")))?;
    if robot.links.is_empty() {
        return Err(LoadError::new(path, "URDF has no <link>"));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    // link poses at q = 0 (root: the link that is nobody's child)
    let children: HashMap<&str, &urdf_rs::Joint> =
        robot.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
    let mut pose_cache: HashMap<String, Pose> = HashMap::new();
    fn link_pose<'a>(
        name: &'a str,
        children: &HashMap<&str, &'a urdf_rs::Joint>,
        cache: &mut HashMap<String, Pose>,
        depth: usize,
    ) -> Option<Pose> {
        if let Some(p) = cache.get(name) {
            return Some(*p);
        }
        if depth > 10_000 {
            return None;
        }
        let p = match children.get(name) {
            None => Pose::identity(),
            Some(j) => {
                link_pose(&j.parent.link, children, cache, depth + 1)?
                    * pose_from_xyz_rpy(*j.origin.xyz, *j.origin.rpy)
            }
        };
        cache.insert(name.to_string(), p);
        Some(p)
    }
    let mut surface = Mesh::default();
    let mut collision: Vec<Mesh> = Vec::new();
    let mut collision_all_meshes = true;
    for link in &robot.links {
        let root_from_link = link_pose(&link.name, &children, &mut pose_cache, 0)
            .ok_or_else(|| LoadError::new(path, format!("joint cycle reaches link '{}'", link.name)))?;
        for v in &link.visual {
            let mut m = geometry_mesh(&v.geometry, dir, path)?;
            m.transform(&(root_from_link * pose_from_xyz_rpy(*v.origin.xyz, *v.origin.rpy)));
            surface.append(&m);
        }
        for c in &link.collision {
            let link_from_geom = root_from_link * pose_from_xyz_rpy(*c.origin.xyz, *c.origin.rpy);
            let pieces = match &c.geometry {
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let p = resolve_urdf_path(filename, dir);
                    if !p.exists() {
                        return Err(LoadError::new(
                            path,
                            format!(
                                "<mesh filename=\"{filename}\"> does not exist (looked for {})",
                                p.display()
                            ),
                        ));
                    }
                    let mut pieces = load_pieces(&p)?;
                    if let Some(s) = scale {
                        for m in &mut pieces {
                            apply_scale(m, [s[0], s[1], s[2]]);
                        }
                    }
                    pieces
                }
                g => {
                    collision_all_meshes = false;
                    vec![geometry_mesh(g, dir, path)?]
                }
            };
            for mut m in pieces {
                m.transform(&link_from_geom);
                collision.push(m);
            }
        }
    }
    if surface.triangles.is_empty() {
        if collision.is_empty() {
            return Err(LoadError::new(
                path,
                "URDF has no <visual> or <collision> geometry",
            ));
        }
        for c in &collision {
            surface.append(c);
        }
    }
    let collision = (collision_all_meshes && !collision.is_empty()).then_some(collision);
    Ok(UrdfObject { surface, collision })
}

/// Resolve a URDF mesh file name against the URDF's folder.
pub fn resolve_urdf_path(filename: &str, dir: &Path) -> PathBuf {
    let f = filename.strip_prefix("file://").unwrap_or(filename);
    if let Some(rest) = f.strip_prefix("package://") {
        // package://pkg/sub/file → try dir/sub/file, then dir/../sub/file
        let sub = rest.split_once('/').map(|x| x.1).unwrap_or(rest);
        let a = dir.join(sub);
        if a.exists() {
            return a;
        }
        return dir.join("..").join(sub);
    }
    let p = Path::new(f);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        dir.join(p)
    }
}

/// Triangle mesh of a URDF geometry element (in its own frame).
pub fn geometry_mesh(g: &urdf_rs::Geometry, dir: &Path, urdf_path: &Path) -> Result<Mesh, LoadError> {
    Ok(match g {
        urdf_rs::Geometry::Box { size } => box_mesh(V3::new(size[0], size[1], size[2]), Part::Unknown),
        urdf_rs::Geometry::Cylinder { radius, length } => cylinder(*radius, length / 2.0, Part::Unknown, 32),
        urdf_rs::Geometry::Capsule { radius, length } => capsule(*radius, length / 2.0, Part::Unknown, 24),
        urdf_rs::Geometry::Sphere { radius } => superquadric(
            V3::new(*radius, *radius, *radius),
            1.0,
            1.0,
            Part::Unknown,
            16,
            24,
        ),
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let p = resolve_urdf_path(filename, dir);
            if !p.exists() {
                return Err(LoadError::new(
                    urdf_path,
                    format!(
                        "<mesh filename=\"{filename}\"> does not exist (looked for {})",
                        p.display()
                    ),
                ));
            }
            let mut m = load_mesh_file(&p)?;
            if let Some(s) = scale {
                apply_scale(&mut m, [s[0], s[1], s[2]]);
            }
            m
        }
    })
}

/// Scale a mesh per axis (a mirroring scale flips the triangles to keep them outward).
fn apply_scale(m: &mut Mesh, s: [f64; 3]) {
    for v in &mut m.vertices {
        v.x *= s[0];
        v.y *= s[1];
        v.z *= s[2];
    }
    if s[0] * s[1] * s[2] < 0.0 {
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
    }
}

/// Files named by `filename="…"` attributes of a URDF (resolved), to tell mesh folders that
/// belong to a URDF from object folders.
pub fn urdf_referenced_files(urdf: &Path) -> Vec<PathBuf> {
    let Ok(text) = std::fs::read_to_string(urdf) else {
        return Vec::new();
    };
    let dir = urdf.parent().unwrap_or(Path::new("."));
    text.split("filename=\"")
        .skip(1)
        .filter_map(|r| r.split('"').next())
        .map(|f| resolve_urdf_path(f, dir))
        .collect()
}
