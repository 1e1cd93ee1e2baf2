//! The object database: built-in procedural objects plus user meshes, discovered from folders,
//! and their preparation into [`PreparedObject`]s (validated, repaired, decomposed, weighed and
//! sampled), cached on disk.
//!
//! # Folder layouts recognised by [`discover`]
//! In each `--object-db DIR`, entries are taken in name order:
//! - `DIR/NAME.obj|stl|ply` — a plain mesh file;
//! - `DIR/NAME.urdf` — an object URDF (visual geometry is the surface; mesh collision geometry is
//!   taken as the convex decomposition);
//! - `DIR/NAME/google_16k/textured.obj`, else `DIR/NAME/poisson/textured.obj` — the YCB layout;
//! - `DIR/NAME/coacd/decomposed.obj` and `DIR/meshdata/NAME/coacd/decomposed.obj` — DexGraspNet's
//!   layout (the CoACD parts are used as the convex decomposition);
//! - `DIR/NAME/*.urdf`, else `DIR/NAME/*.obj|stl|ply` — a per-object folder (a file named
//!   `*collision*`/`*vhacd*`/`*coacd*` is taken as the convex decomposition, not the surface).
//!
//! A folder or file that matches none of these is reported, not fatal.
//!
//! One file (about 670 lines): discovery, preparation and the cache share the entry types and
//! the content key that ties a cached preparation to its source; the file formats are in
//! `loaders.rs` and the procedural recipes in `procedural.rs`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::assets::loaders::{
    LoadError, MeshFormat, load_mesh_file, load_pieces, load_urdf_object, urdf_referenced_files,
};
use crate::assets::procedural::{self, Category, Recipe};
use crate::geometry::mesh::{Aabb, MassProps, Mesh, MeshError, Part, SizeLimits, Topology};
use crate::geometry::sampling::{farthest_point_sampling, sample_surface};
use crate::math::{P3, Pose, Translation3, V3, to_glam};
use crate::rng::{Stage, fnv1a64, stream};

/// Bump when preparation changes its output, so old cache entries are not reused.
pub const PREPARATION_VERSION: u32 = 2;

/// Length unit of user mesh files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum MeshUnits {
    /// metres
    M,
    /// centimetres
    Cm,
    /// millimetres
    Mm,
}

impl MeshUnits {
    /// Metres per file unit.
    pub fn to_metres(self) -> f64 {
        match self {
            MeshUnits::M => 1.0,
            MeshUnits::Cm => 0.01,
            MeshUnits::Mm => 0.001,
        }
    }
}

/// Settings of the object database and of object preparation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectDbSettings {
    /// Master seed of procedural generation and point sampling (default: `0`). Not serialised:
    /// a run's settings write the master seed once (`farm::FarmSettings`).
    #[serde(skip)]
    pub seed: u64,
    /// Include the built-in procedural objects (default: `true`).
    pub builtin: bool,
    /// Built-in instances per category (default: `8`, i.e. 104 objects over 13 categories).
    pub per_category: u32,
    /// Built-in categories to include; empty means all (default: all).
    pub categories: Vec<Category>,
    /// Folders of user meshes (default: none; the CLI adds `object_db/` when it holds files).
    pub user_dirs: Vec<PathBuf>,
    /// Length unit of user mesh files (default: `m`).
    pub mesh_units: MeshUnits,
    /// Scales applied to user meshes after unit conversion; each scale makes its own object,
    /// as DexGraspNet's scale choices `0.06,0.08,0.1,0.12,0.15` for unit-sphere meshes
    /// (default: `[1.0]`).
    pub scales: Vec<f64>,
    /// Density for mass and inertia, kg/m³ (default: `500`, as DexGraspNet's validator).
    pub density_kg_m3: f64,
    /// Accepted mesh sizes.
    pub size_limits: SizeLimits,
    /// Vertices closer than this are merged, m (default: `1e-6`).
    pub weld_tolerance_m: f64,
    /// VHACD voxel resolution (default: `32`).
    pub vhacd_resolution: u32,
    /// VHACD concavity threshold (default: `0.01`).
    pub vhacd_concavity: f64,
    /// Most convex parts per object (default: `16`).
    pub vhacd_max_hulls: u32,
    /// Points of the canonical object cloud (default: `2048`).
    pub cloud_points: usize,
    /// Dense samples per cloud point before farthest-point sampling (default: `10`).
    pub cloud_oversample: usize,
}

impl Default for ObjectDbSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            builtin: true,
            per_category: 8,
            categories: Vec::new(),
            user_dirs: Vec::new(),
            mesh_units: MeshUnits::M,
            scales: vec![1.0],
            density_kg_m3: 500.0,
            size_limits: SizeLimits::default(),
            weld_tolerance_m: 1e-6,
            vhacd_resolution: 32,
            vhacd_concavity: 0.01,
            vhacd_max_hulls: 16,
            cloud_points: 2048,
            cloud_oversample: 10,
        }
    }
}

/// Which folder layout an object came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// Built-in procedural object.
    Procedural,
    /// A plain mesh file.
    MeshFile,
    /// An object URDF.
    Urdf,
    /// YCB (`google_16k`/`poisson`/per-object folder).
    Ycb,
    /// DexGraspNet (`coacd/decomposed.obj`).
    DexGraspNet,
}

/// Where an object's geometry comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ObjectSource {
    /// A procedural recipe.
    Procedural(Recipe),
    /// A file on disk.
    File {
        /// The surface mesh (or URDF) file.
        path: PathBuf,
        /// A file holding the convex decomposition (one closed piece per connected component).
        collision: Option<PathBuf>,
        /// The layout it was found in.
        layout: Layout,
    },
}

/// An object of the database before preparation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectEntry {
    /// Unique name, e.g. `mug_003`, `011_banana`, `core-bottle-1a7b@0.08`.
    pub name: String,
    /// Category: the built-in category name, or the folder layout for user meshes.
    pub category: String,
    /// Geometry source.
    pub source: ObjectSource,
    /// Scale applied after unit conversion.
    pub scale: f64,
}

impl ObjectEntry {
    /// `procedural:…` or the source path, for tables and messages.
    pub fn source_description(&self) -> String {
        match &self.source {
            ObjectSource::Procedural(r) => r.describe(),
            ObjectSource::File { path, .. } => path.display().to_string(),
        }
    }
}

/// A reported problem with one item (file or object) that did not stop the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ItemFailure {
    /// The item: object name or file path.
    pub item: String,
    /// The stage: `discover` or `prepare`.
    pub stage: String,
    /// Why, naming the file and field where known.
    pub reason: String,
}

/// Why an object could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum PrepError {
    /// The file could not be read.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The mesh was rejected.
    #[error("{source}: {}", path.display())]
    Invalid {
        /// the mesh problem
        source: MeshError,
        /// the file (or recipe)
        path: PathBuf,
    },
    /// Convex decomposition produced nothing usable.
    #[error("convex decomposition produced no part: {}", path.display())]
    NoConvexParts {
        /// the file (or recipe)
        path: PathBuf,
    },
}

/// The canonical object point cloud, object frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectCloud {
    /// Surface points, m.
    pub points: Vec<P3>,
    /// Outward unit normals.
    pub normals: Vec<V3>,
    /// Part label of each point.
    pub parts: Vec<Part>,
}

/// A convex part of the decomposition (object frame, m): hull vertices and triangles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvexPart {
    /// Hull vertices.
    pub vertices: Vec<P3>,
    /// Hull triangles (outward).
    pub triangles: Vec<[u32; 3]>,
}

/// Counts of what preparation changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RepairStats {
    /// Vertices in the file.
    pub input_vertices: usize,
    /// Triangles in the file.
    pub input_triangles: usize,
    /// Triangles removed by welding (degenerate or duplicate).
    pub removed_triangles: usize,
    /// Triangles whose orientation was flipped.
    pub flipped_triangles: usize,
}

/// An object ready for grasp synthesis and simulation. Everything is in the object frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PreparedObject {
    /// The database entry it came from.
    pub entry: ObjectEntry,
    /// Content key (hex sha256 of source, settings and preparation version).
    pub key: String,
    /// Maps source-frame points (file units × unit factor × scale, metres) to the object frame:
    /// a pure translation that puts the bounding-box centre at the origin.
    pub object_from_source: Pose,
    /// Surface mesh, welded and oriented, object frame.
    pub mesh: Mesh,
    /// Topology after repair.
    pub topology: Topology,
    /// Closed, manifold and consistently oriented.
    pub watertight: bool,
    /// What repair changed.
    pub repairs: RepairStats,
    /// Convex decomposition for dynamics.
    pub convex_parts: Vec<ConvexPart>,
    /// Mass properties at the database density (from the mesh if watertight, else from the
    /// convex parts).
    pub mass: MassProps,
    /// Bounding box, object frame.
    pub aabb: Aabb,
    /// Canonical point cloud.
    pub cloud: ObjectCloud,
}

fn source_name(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "object".into())
}

fn is_collision_name(p: &Path) -> bool {
    let n = p
        .file_name()
        .map(|s| s.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    n.contains("collision") || n.contains("vhacd") || n.contains("coacd") || n.contains("decomposed")
}

fn sorted_dir(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    Ok(v)
}

fn is_hidden(p: &Path) -> bool {
    p.file_name()
        .map(|n| n.to_string_lossy().starts_with('.'))
        .unwrap_or(false)
}

/// Recognise one folder entry; `Ok(None)` for files that are not objects (textures, notes).
fn recognise(path: &Path) -> Result<Option<(String, String, ObjectSource)>, String> {
    let file = |p: &Path, collision: Option<PathBuf>, layout: Layout| ObjectSource::File {
        path: p.to_path_buf(),
        collision,
        layout,
    };
    if path.is_file() {
        if MeshFormat::from_path(path).is_some() {
            return Ok(Some((
                source_name(path),
                "mesh".into(),
                file(path, None, Layout::MeshFile),
            )));
        }
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf")) {
            return Ok(Some((
                source_name(path),
                "urdf".into(),
                file(path, None, Layout::Urdf),
            )));
        }
        return Ok(None);
    }
    if !path.is_dir() {
        return Ok(None);
    }
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    for sub in ["google_16k/textured.obj", "poisson/textured.obj"] {
        let p = path.join(sub);
        if p.is_file() {
            return Ok(Some((name, "ycb".into(), file(&p, None, Layout::Ycb))));
        }
    }
    let coacd = path.join("coacd/decomposed.obj");
    if coacd.is_file() {
        return Ok(Some((
            name,
            "dexgraspnet".into(),
            file(&coacd, Some(coacd.clone()), Layout::DexGraspNet),
        )));
    }
    let entries = sorted_dir(path).map_err(|e| format!("cannot list folder ({e})"))?;
    if let Some(u) = entries
        .iter()
        .find(|p| p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf")))
    {
        return Ok(Some((name, "ycb".into(), file(u, None, Layout::Urdf))));
    }
    let meshes: Vec<&PathBuf> = entries
        .iter()
        .filter(|p| p.is_file() && MeshFormat::from_path(p).is_some())
        .collect();
    let surface = meshes.iter().find(|p| !is_collision_name(p));
    let collision = meshes.iter().find(|p| is_collision_name(p)).map(|p| (*p).clone());
    match surface {
        Some(s) => Ok(Some((name, "ycb".into(), file(s, collision, Layout::Ycb)))),
        None => Err("folder holds no recognised object layout (google_16k/textured.obj, poisson/textured.obj, coacd/decomposed.obj, *.urdf or a mesh file)".into()),
    }
}

/// List the objects of the database: the built-in recipes, then each user folder's objects
/// (one per scale). Unrecognised folders are returned as failures.
pub fn discover(settings: &ObjectDbSettings) -> (Vec<ObjectEntry>, Vec<ItemFailure>) {
    let mut entries = Vec::new();
    let mut failures = Vec::new();
    if settings.builtin {
        for r in procedural::default_recipes(settings.seed, settings.per_category) {
            if !settings.categories.is_empty() && !settings.categories.contains(&r.category) {
                continue;
            }
            entries.push(ObjectEntry {
                name: format!("{}_{:03}", r.category.name(), r.instance),
                category: r.category.name().into(),
                source: ObjectSource::Procedural(r),
                scale: 1.0,
            });
        }
    }
    for dir in &settings.user_dirs {
        let list = match sorted_dir(dir) {
            Ok(l) => l,
            Err(e) => {
                failures.push(ItemFailure {
                    item: dir.display().to_string(),
                    stage: "discover".into(),
                    reason: format!("cannot list object folder ({e}): {}", dir.display()),
                });
                continue;
            }
        };
        let mut found = Vec::new();
        // folders that hold a sibling URDF's meshes are part of that object, not objects
        let referenced: Vec<PathBuf> = list
            .iter()
            .filter(|p| p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf")))
            .flat_map(|u| urdf_referenced_files(u))
            .collect();
        let owned_by_urdf = |dirp: &Path| {
            referenced.iter().any(|f| {
                f.starts_with(dirp)
                    || f.canonicalize()
                        .ok()
                        .zip(dirp.canonicalize().ok())
                        .is_some_and(|(f, d)| f.starts_with(d))
            })
        };
        for p in list.into_iter().filter(|p| !is_hidden(p)) {
            if p.is_dir() && owned_by_urdf(&p) {
                continue;
            }
            if p.file_name().is_some_and(|n| n == "meshdata") && p.is_dir() {
                // DexGraspNet: DIR/meshdata/CODE/coacd/decomposed.obj
                for code in sorted_dir(&p)
                    .unwrap_or_default()
                    .into_iter()
                    .filter(|p| !is_hidden(p))
                {
                    match recognise(&code) {
                        Ok(Some(x)) => found.push(x),
                        Ok(None) => {}
                        Err(reason) => failures.push(ItemFailure {
                            item: code.display().to_string(),
                            stage: "discover".into(),
                            reason: format!("{reason}: {}", code.display()),
                        }),
                    }
                }
                continue;
            }
            match recognise(&p) {
                Ok(Some(x)) => found.push(x),
                Ok(None) => {}
                Err(reason) => failures.push(ItemFailure {
                    item: p.display().to_string(),
                    stage: "discover".into(),
                    reason: format!("{reason}: {}", p.display()),
                }),
            }
        }
        for (name, category, source) in found {
            for &s in &settings.scales {
                let n = if settings.scales.len() > 1 {
                    format!("{name}@{s}")
                } else {
                    name.clone()
                };
                entries.push(ObjectEntry {
                    name: n,
                    category: category.clone(),
                    source: source.clone(),
                    scale: s,
                });
            }
        }
    }
    // unique names: later duplicates get a numeric suffix
    let mut seen = std::collections::BTreeMap::<String, u32>::new();
    for e in &mut entries {
        let c = seen.entry(e.name.clone()).or_insert(0);
        *c += 1;
        if *c > 1 {
            e.name = format!("{}_{}", e.name, *c);
        }
    }
    (entries, failures)
}

/// Hex sha256 over the source content, the settings that affect preparation and the version.
pub fn content_key(entry: &ObjectEntry, settings: &ObjectDbSettings) -> Result<String, LoadError> {
    let mut h = Sha256::new();
    h.update(PREPARATION_VERSION.to_le_bytes());
    h.update(entry.scale.to_le_bytes());
    match &entry.source {
        ObjectSource::Procedural(r) => h.update(r.describe().as_bytes()),
        ObjectSource::File { path, collision, .. } => {
            let bytes =
                std::fs::read(path).map_err(|e| LoadError::new(path, format!("cannot read ({e})")))?;
            h.update(&bytes);
            if let Some(c) = collision {
                h.update(std::fs::read(c).map_err(|e| LoadError::new(c, format!("cannot read ({e})")))?);
            }
            h.update(format!("{:?}", settings.mesh_units).as_bytes());
        }
    }
    let s = settings;
    let knobs = format!(
        "{:?}|{}|{}|{}|{}|{}|{}|{}|{}",
        s.size_limits,
        s.density_kg_m3,
        s.weld_tolerance_m,
        s.vhacd_resolution,
        s.vhacd_concavity,
        s.vhacd_max_hulls,
        s.cloud_points,
        s.cloud_oversample,
        s.seed
    );
    h.update(knobs.as_bytes());
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

fn source_path(entry: &ObjectEntry) -> PathBuf {
    match &entry.source {
        ObjectSource::Procedural(r) => PathBuf::from(r.describe()),
        ObjectSource::File { path, .. } => path.clone(),
    }
}

/// Load the raw surface (source frame, metres, scaled) and optional precomputed convex pieces.
fn load_source(
    entry: &ObjectEntry,
    settings: &ObjectDbSettings,
) -> Result<(Mesh, Option<Vec<Mesh>>), LoadError> {
    let (mut surface, mut collision) = match &entry.source {
        ObjectSource::Procedural(r) => (procedural::build(r), None),
        ObjectSource::File {
            path,
            collision,
            layout,
        } => {
            if *layout == Layout::Urdf {
                let u = load_urdf_object(path)?;
                (u.surface, u.collision)
            } else {
                let s = load_mesh_file(path)?;
                let c = match collision {
                    Some(c) => Some(load_pieces(c)?),
                    None => None,
                };
                (s, c)
            }
        }
    };
    let f = match entry.source {
        ObjectSource::Procedural(_) => 1.0,
        _ => settings.mesh_units.to_metres(),
    } * entry.scale;
    if f != 1.0 {
        surface.scale(f);
        for c in collision.iter_mut().flatten() {
            c.scale(f);
        }
    }
    Ok((surface, collision))
}

/// Convex hull of a point set as a [`ConvexPart`] (None if degenerate).
fn hull(points: &[P3]) -> Option<ConvexPart> {
    if points.len() < 4 {
        return None;
    }
    let pts: Vec<_> = points.iter().map(to_glam).collect();
    let (v, t) = parry3d_f64::transformation::try_convex_hull(&pts).ok()?;
    if t.len() < 4 {
        return None;
    }
    Some(ConvexPart {
        vertices: v.into_iter().map(crate::math::from_glam).collect(),
        triangles: t,
    })
}

/// A watertight mesh whose volume is at least this fraction of its convex hull's is treated as
/// convex (one part).
pub const CONVEX_VOLUME_RATIO: f64 = 0.97;

fn convex_decomposition(
    mesh: &Mesh,
    pieces: Option<&[Mesh]>,
    settings: &ObjectDbSettings,
) -> Vec<ConvexPart> {
    if let Some(pieces) = pieces {
        // precomputed pieces (CoACD / V-HACD files): one hull each
        return pieces.iter().filter_map(|p| hull(&p.vertices)).collect();
    }
    // a convex object (a box, a can, a fruit without stem) is its own hull: one part, not the
    // handful of slivers V-HACD would cut it into (fewer parts, faster and steadier dynamics)
    if let Some(h) = hull(&mesh.vertices) {
        let hull_volume = Mesh::new(
            h.vertices.clone(),
            h.triangles.clone(),
            crate::geometry::mesh::Part::Unknown,
        )
        .signed_volume();
        let volume = mesh.signed_volume();
        if mesh.topology().watertight() && volume > 0.0 && volume >= CONVEX_VOLUME_RATIO * hull_volume {
            return vec![h];
        }
    }
    let verts: Vec<_> = mesh.vertices.iter().map(to_glam).collect();
    let params = parry3d_f64::transformation::vhacd::VHACDParameters {
        resolution: settings.vhacd_resolution,
        concavity: settings.vhacd_concavity,
        max_convex_hulls: settings.vhacd_max_hulls,
        ..Default::default()
    };
    let dec = parry3d_f64::transformation::vhacd::VHACD::decompose(&params, &verts, &mesh.triangles, true);
    dec.compute_exact_convex_hulls(&verts, &mesh.triangles)
        .into_iter()
        .filter_map(|(v, _)| hull(&v.into_iter().map(crate::math::from_glam).collect::<Vec<_>>()))
        .collect()
}

/// Sample the canonical cloud: dense area-weighted samples, minus those inside another closed
/// component of the mesh, then farthest-point sampling down to `settings.cloud_points`.
fn canonical_cloud(mesh: &Mesh, key: &str, settings: &ObjectDbSettings) -> ObjectCloud {
    let mut rng = stream(settings.seed, Stage::ObjectCloud, fnv1a64(key.as_bytes()));
    let dense = sample_surface(
        mesh,
        settings.cloud_points * settings.cloud_oversample.max(1),
        &mut rng,
    );
    let (comp, ncomp) = mesh.components();
    let dense = if ncomp > 1 {
        // containment tests against every other closed component (parry, oriented trimesh)
        let shapes: Vec<Option<(Aabb, parry3d_f64::shape::TriMesh)>> = (0..ncomp as u32)
            .map(|c| {
                let cm = mesh.component_mesh(&comp, c);
                if !cm.topology().watertight() {
                    return None;
                }
                let v: Vec<_> = cm.vertices.iter().map(to_glam).collect();
                let tm = parry3d_f64::shape::TriMesh::with_flags(
                    v,
                    cm.triangles.clone(),
                    parry3d_f64::shape::TriMeshFlags::ORIENTED,
                )
                .ok()?;
                Some((cm.aabb(), tm))
            })
            .collect();
        use parry3d_f64::query::PointQuery;
        dense
            .into_iter()
            .filter(|s| {
                let own = comp[s.face as usize] as usize;
                !shapes.iter().enumerate().any(|(c, sh)| {
                    c != own
                        && sh.as_ref().is_some_and(|(bb, tm)| {
                            bb.contains(&s.p, 0.0) && tm.contains_local_point(to_glam(&s.p))
                        })
                })
            })
            .collect()
    } else {
        dense
    };
    let pts: Vec<P3> = dense.iter().map(|s| s.p).collect();
    let idx = farthest_point_sampling(&pts, settings.cloud_points, 0);
    ObjectCloud {
        points: idx.iter().map(|&i| dense[i].p).collect(),
        normals: idx.iter().map(|&i| dense[i].n).collect(),
        parts: idx.iter().map(|&i| dense[i].part).collect(),
    }
}

/// Prepare one object: load, validate, weld, repair orientation, centre, decompose, weigh, sample.
pub fn prepare(entry: &ObjectEntry, settings: &ObjectDbSettings) -> Result<PreparedObject, PrepError> {
    let key = content_key(entry, settings)?;
    let path = source_path(entry);
    let (mut mesh, collision) = load_source(entry, settings)?;
    let mut repairs = RepairStats {
        input_vertices: mesh.vertices.len(),
        input_triangles: mesh.triangles.len(),
        ..Default::default()
    };
    mesh.validate(&settings.size_limits)
        .map_err(|source| PrepError::Invalid {
            source,
            path: path.clone(),
        })?;
    repairs.removed_triangles = mesh.weld(settings.weld_tolerance_m);
    mesh.validate(&settings.size_limits)
        .map_err(|source| PrepError::Invalid {
            source,
            path: path.clone(),
        })?;
    repairs.flipped_triangles = mesh.repair_orientation();
    let topology = mesh.topology();
    let watertight = topology.watertight();
    let center = mesh.aabb().center();
    let object_from_source = Pose::from_parts(Translation3::from(-center.coords), Default::default());
    mesh.transform(&object_from_source);
    let collision = collision.map(|mut pieces| {
        for c in &mut pieces {
            c.transform(&object_from_source);
        }
        pieces
    });
    let convex_parts = convex_decomposition(&mesh, collision.as_deref(), settings);
    if convex_parts.is_empty() {
        return Err(PrepError::NoConvexParts { path });
    }
    let mut mass = if watertight {
        mesh.mass_properties(settings.density_kg_m3)
    } else {
        let mut all = Mesh::default();
        for p in &convex_parts {
            all.append(&Mesh::new(p.vertices.clone(), p.triangles.clone(), Part::Unknown));
        }
        all.mass_properties(settings.density_kg_m3)
    };
    mass.volume_m3 = mass.mass_kg / settings.density_kg_m3;
    let cloud = canonical_cloud(&mesh, &key, settings);
    let aabb = mesh.aabb();
    Ok(PreparedObject {
        entry: entry.clone(),
        key,
        object_from_source,
        mesh,
        topology,
        watertight,
        repairs,
        convex_parts,
        mass,
        aabb,
        cloud,
    })
}

/// An on-disk cache of prepared objects: `DIR/<key>.bin` (postcard), written atomically.
#[derive(Clone, Debug)]
pub struct PrepCache {
    dir: PathBuf,
}

impl PrepCache {
    /// A cache in `dir` (created on first write).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    fn path(&self, key: &str) -> PathBuf {
        self.dir.join(format!("{key}.bin"))
    }

    /// A cached object, if present and readable.
    pub fn get(&self, key: &str) -> Option<PreparedObject> {
        let bytes = std::fs::read(self.path(key)).ok()?;
        let obj: PreparedObject = postcard::from_bytes(&bytes).ok()?;
        (obj.key == key).then_some(obj)
    }

    /// Store an object (write to a temporary file, then rename).
    pub fn put(&self, obj: &PreparedObject) -> std::io::Result<()> {
        std::fs::create_dir_all(&self.dir)?;
        let bytes = postcard::to_stdvec(obj).map_err(std::io::Error::other)?;
        let tmp = self.dir.join(format!(".{}.{}.tmp", obj.key, std::process::id()));
        std::fs::write(&tmp, bytes)?;
        std::fs::rename(&tmp, self.path(&obj.key))
    }
}

/// Prepare one object through the cache: returns the object and whether it came from the cache.
/// A cache that cannot be written only costs time later, so write errors are ignored.
pub fn prepare_cached(
    entry: &ObjectEntry,
    settings: &ObjectDbSettings,
    cache: Option<&PrepCache>,
) -> Result<(PreparedObject, bool), PrepError> {
    if let Some(c) = cache
        && let Some(mut o) = c.get(&content_key(entry, settings)?)
    {
        // the cache holds content: two objects of the same bytes share it, each keeps its name
        o.entry = entry.clone();
        return Ok((o, true));
    }
    let o = prepare(entry, settings)?;
    if let Some(c) = cache {
        let _ = c.put(&o);
    }
    Ok((o, false))
}

/// The result of preparing a database: objects in database order and the failures.
#[derive(Debug, Default)]
pub struct ObjectSet {
    /// Prepared objects, in discovery order (failed ones left out).
    pub objects: Vec<Arc<PreparedObject>>,
    /// Failures of discovery and preparation.
    pub failures: Vec<ItemFailure>,
    /// How many objects came from the cache.
    pub cache_hits: usize,
}

/// Discover and prepare the database in parallel (rayon), using `cache` when given.
/// Output order is the discovery order whatever the thread count.
pub fn prepare_all(
    settings: &ObjectDbSettings,
    cache: Option<&PrepCache>,
    progress: &(dyn Fn() + Sync),
) -> ObjectSet {
    let (entries, mut failures) = discover(settings);
    let results: Vec<(Result<PreparedObject, PrepError>, bool)> = entries
        .par_iter()
        .map(|e| {
            let r = prepare_cached(e, settings, cache);
            progress();
            match r {
                Ok((o, hit)) => (Ok(o), hit),
                Err(err) => (Err(err), false),
            }
        })
        .collect();
    let mut set = ObjectSet::default();
    for (e, (r, hit)) in entries.iter().zip(results) {
        match r {
            Ok(o) => {
                set.cache_hits += usize::from(hit);
                set.objects.push(Arc::new(o));
            }
            Err(err) => failures.push(ItemFailure {
                item: e.name.clone(),
                stage: "prepare".into(),
                reason: err.to_string(),
            }),
        }
    }
    set.failures = failures;
    set
}
