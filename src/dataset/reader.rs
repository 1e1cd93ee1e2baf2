//! Reading a dataset back: the API the training binaries use.
//!
//! ```no_run
//! let ds = dexfarm::dataset::Dataset::open(std::path::Path::new("output"))?;
//! for scene in ds.scenes() {
//!     let scene = scene?;
//!     for sg in ds.scene_grasps_of(&scene)? {
//!         let hand_cloud = ds.hand_cloud(&sg)?;              // H at the grasp, scene frame
//!         let crop = ds.crop(&scene, &sg)?;                   // partial scene points around it
//!         let _ = (hand_cloud, crop, sg.class, sg.grasp.q1);
//!     }
//! }
//! # anyhow::Ok(())
//! ```
//! Scenes are streamed shard by shard (one shard in memory at a time); object grasps are indexed
//! once (without their contact maps) for the join.
//!
//! (Over 600 lines: the one read path of every table — objects, grasps, contact maps, scenes,
//! scene grasps — with their row types, so that validate, report and the learning crate read
//! the files through it rather than beside it.)

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::farm::Manifest;
use crate::hand::HandModel;
use crate::io::col;
use crate::io::columns::{Cols, read_parquet};
use crate::math::{P3, Pose, V3, pose_from7};

/// An object row (without its meshes).
#[derive(Clone, Debug)]
pub struct ObjectRow {
    /// Object id.
    pub object_id: String,
    /// Category.
    pub category: String,
    /// The default split of the object (`objects.split`; [`crate::io::split`]).
    pub split: crate::io::split::Split,
    /// Its side of the category split (`objects.category_split`; [`crate::io::split`]).
    pub category_split: crate::io::split::Split,
    /// Canonical cloud, object frame, m.
    pub points: Vec<[f32; 3]>,
    /// Normals.
    pub normals: Vec<[f32; 3]>,
    /// Part labels.
    pub part_labels: Vec<u8>,
}

/// The object-level grasp a scene grasp joins to (without maps).
#[derive(Clone, Debug)]
pub struct ObjectGrasp {
    /// Grasp id.
    pub grasp_id: u64,
    /// Object id.
    pub object_id: String,
    /// Hand.
    pub hand: String,
    /// Wrist pose, object frame.
    pub object_from_wrist: Pose,
    /// Joints, rad.
    pub q: Vec<f64>,
    /// Q1.
    pub q1: f64,
    /// Grasp type.
    pub grasp_type: String,
    /// Valid at object level.
    pub valid: bool,
    /// Pre-grasp wrist pose, object frame.
    pub pregrasp_object_from_wrist: Pose,
    /// Pre-grasp joints, rad.
    pub pregrasp_q: Vec<f64>,
    /// Squeeze joint targets, rad.
    pub squeeze_q: Vec<f64>,
}

/// A grasp with its contact maps, as the learning loaders read it.
#[derive(Clone, Debug)]
pub struct ContactMapRow {
    /// Grasp id.
    pub grasp_id: u64,
    /// Object id.
    pub object_id: String,
    /// Hand.
    pub hand: String,
    /// Q1.
    pub q1: f64,
    /// Valid at object level (Q1 ≥ 0.5 and penetration within the synthesis threshold).
    pub valid: bool,
    /// Ω: class per object point (0 none, 1 thumb … 5 little), in `objects.points` order.
    pub contact_semantic: Vec<u8>,
    /// Ω_d: GenDexGrasp contact value per object point, [0, 1].
    pub contact_distance: Vec<f32>,
}

/// An object's canonical cloud, object frame.
#[derive(Clone, Debug)]
pub struct ObjectCloud {
    /// Points, m.
    pub points: Vec<P3>,
    /// Outward unit normals.
    pub normals: Vec<V3>,
}

/// A valid grasp's map with its wrist and joints ([`Dataset::valid_maps`]).
#[derive(Clone, Debug)]
pub struct ValidMap {
    /// Grasp id.
    pub grasp_id: u64,
    /// Object id (a key of [`ValidMaps::clouds`]).
    pub object_id: String,
    /// Ω on the object's cloud.
    pub contact_semantic: Vec<u8>,
    /// Wrist pose, object frame.
    pub object_from_wrist: Pose,
    /// Joints, rad.
    pub q: Vec<f64>,
}

/// The valid grasps of one hand with their maps, and the clouds of their objects.
#[derive(Clone, Debug, Default)]
pub struct ValidMaps {
    /// Cloud per object id.
    pub clouds: HashMap<String, ObjectCloud>,
    /// The grasps, in file and row order.
    pub maps: Vec<ValidMap>,
}

impl ValidMaps {
    /// The grasps as known grasps of a wrist prior
    /// ([`crate::detect::WristPrior::from_known`]), each tagged with its object id.
    pub fn known_grasps(&self) -> impl Iterator<Item = crate::detect::KnownGrasp<'_>> {
        self.maps.iter().filter_map(|m| {
            let c = self.clouds.get(&m.object_id)?;
            Some(crate::detect::KnownGrasp {
                points: &c.points,
                normals: &c.normals,
                omega: &m.contact_semantic,
                object_from_wrist: m.object_from_wrist,
                q: &m.q,
                object_id: Some(&m.object_id),
            })
        })
    }
}

/// A scene row.
#[derive(Clone, Debug)]
pub struct SceneRow {
    /// Scene id.
    pub scene_id: u64,
    /// Object id per instance (instance k+1 = element k).
    pub instance_object_id: Vec<String>,
    /// Pose per instance.
    pub instance_scene_from_object: Vec<Pose>,
    /// Partial cloud, scene frame, m.
    pub cloud_points: Vec<[f32; 3]>,
    /// Segmentation per point.
    pub cloud_instance: Vec<u16>,
    /// Table top size x, y, m (the top is the plane z = 0, centred at the origin).
    pub table_size_m: [f64; 2],
    /// Shard the scene is in.
    pub shard: usize,
}

/// One row of `scene_grasps` as the file holds it, every label column typed (not joined to its
/// object grasp): what [`Dataset::read_scene_grasps`] joins and `validate` checks, read once.
#[derive(Clone, Debug)]
pub struct SceneGraspLabels {
    /// Scene id.
    pub scene_id: u64,
    /// Instance (1-based).
    pub instance: u16,
    /// The object grasp's id (joins `grasps.grasp_id`).
    pub grasp_id: u64,
    /// Hand name.
    pub hand: String,
    /// Wrist pose, scene frame.
    pub scene_from_wrist: Pose,
    /// Q2 penetration at the grasp, m.
    pub q2_penetration_m: f64,
    /// Q2's deepest penetration over the approach pregrasp → grasp, m.
    pub approach_penetration_m: f64,
    /// Q2's penetration at the squeeze, m.
    pub squeeze_penetration_m: f64,
    /// Q2 clearance at the pre-grasp, m.
    pub pregrasp_clearance_m: f64,
    /// Every Q1 trial within the gravity cone of the instance's pose.
    pub holds_against_gravity: bool,
    /// Largest upward component of the neighbours' contact normals on the instance.
    pub neighbour_contact_up: f64,
    /// Collides.
    pub collides: bool,
    /// 0 collision, 1 negative, 2 positive.
    pub class: u8,
    /// Executed and lifted in the pile (every lift candidate, and the scene's sample of the
    /// others).
    pub lift_checked: bool,
    /// The lift held.
    pub lift_success: bool,
    /// The lift was not executed (its pregrasp already penetrated).
    pub lift_rejected: bool,
    /// How much higher the grasped instance ended, m (NaN: not checked).
    pub lift_rise_m: f64,
    /// Distance of its final position from where the wrist carried it, m.
    pub lift_carry_error_m: f64,
    /// Largest displacement of any other instance, m.
    pub lift_other_displacement_m: f64,
}

/// Every row of one `scene_grasps` shard file, typed, in file order.
pub fn read_scene_grasp_labels(f: &Path) -> Result<Vec<SceneGraspLabels>> {
    use col::scene_grasps as sg;
    let b = read_parquet(
        f,
        Some(&[
            sg::SCENE_ID,
            sg::INSTANCE,
            sg::GRASP_ID,
            sg::HAND,
            sg::SCENE_FROM_WRIST,
            sg::Q2_PENETRATION_M,
            sg::APPROACH_PENETRATION_M,
            sg::SQUEEZE_PENETRATION_M,
            sg::PREGRASP_CLEARANCE_M,
            sg::HOLDS_AGAINST_GRAVITY,
            sg::NEIGHBOUR_CONTACT_UP,
            sg::COLLIDES,
            sg::CLASS,
            sg::LIFT_CHECKED,
            sg::LIFT_SUCCESS,
            sg::LIFT_REJECTED,
            sg::LIFT_RISE_M,
            sg::LIFT_CARRY_ERROR_M,
            sg::LIFT_OTHER_DISPLACEMENT_M,
        ]),
    )?;
    let c = Cols(&b);
    let (sid, inst, gid, hand, pose) = (
        c.u64(sg::SCENE_ID)?,
        c.u16(sg::INSTANCE)?,
        c.u64(sg::GRASP_ID)?,
        c.str(sg::HAND)?,
        c.fixed_f64(sg::SCENE_FROM_WRIST)?,
    );
    let (pen, apen, spen, clr, hold, nup, collides, class) = (
        c.f64(sg::Q2_PENETRATION_M)?,
        c.f64(sg::APPROACH_PENETRATION_M)?,
        c.f64(sg::SQUEEZE_PENETRATION_M)?,
        c.f64(sg::PREGRASP_CLEARANCE_M)?,
        c.bool(sg::HOLDS_AGAINST_GRAVITY)?,
        c.f64(sg::NEIGHBOUR_CONTACT_UP)?,
        c.bool(sg::COLLIDES)?,
        c.u8(sg::CLASS)?,
    );
    let (lchk, lok, lrej, lrise, lcarry, lother) = (
        c.bool(sg::LIFT_CHECKED)?,
        c.bool(sg::LIFT_SUCCESS)?,
        c.bool(sg::LIFT_REJECTED)?,
        c.f64(sg::LIFT_RISE_M)?,
        c.f64(sg::LIFT_CARRY_ERROR_M)?,
        c.f64(sg::LIFT_OTHER_DISPLACEMENT_M)?,
    );
    Ok((0..b.num_rows())
        .map(|r| SceneGraspLabels {
            scene_id: sid[r],
            instance: inst[r],
            grasp_id: gid[r],
            hand: hand[r].clone(),
            scene_from_wrist: pose_from7(&pose[r * 7..r * 7 + 7]),
            q2_penetration_m: pen[r],
            approach_penetration_m: apen[r],
            squeeze_penetration_m: spen[r],
            pregrasp_clearance_m: clr[r],
            holds_against_gravity: hold[r],
            neighbour_contact_up: nup[r],
            collides: collides[r],
            class: class[r],
            lift_checked: lchk[r],
            lift_success: lok[r],
            lift_rejected: lrej[r],
            lift_rise_m: lrise[r],
            lift_carry_error_m: lcarry[r],
            lift_other_displacement_m: lother[r],
        })
        .collect())
}

/// A scene grasp joined to its object grasp; its label columns read as
/// [`SceneGraspLabels`] fields (`row.class`, `row.scene_from_wrist`, …).
#[derive(Clone, Debug)]
pub struct SceneGraspRow {
    /// The row's columns.
    pub labels: SceneGraspLabels,
    /// The object grasp.
    pub grasp: ObjectGrasp,
}

impl std::ops::Deref for SceneGraspRow {
    type Target = SceneGraspLabels;
    fn deref(&self) -> &SceneGraspLabels {
        &self.labels
    }
}

/// An opened dataset.
pub struct Dataset {
    /// Folder.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
    hands: Vec<HandModel>,
    grasps: std::sync::OnceLock<HashMap<u64, ObjectGrasp>>,
}

impl Dataset {
    /// Open a dataset folder (reads the manifest and the hands).
    pub fn open(dir: &Path) -> Result<Self> {
        let mp = dir.join("manifest.json");
        let text = std::fs::read_to_string(&mp).with_context(|| {
            format!(
                "{}: no manifest (is the run complete? `synth merge`)",
                mp.display()
            )
        })?;
        let manifest: Manifest = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a dexfarm manifest", mp.display()))?;
        if manifest.schema_version != crate::io::schema::SCHEMA_VERSION {
            anyhow::bail!(
                "{}: schema version {} (this build reads {})",
                mp.display(),
                manifest.schema_version,
                crate::io::schema::SCHEMA_VERSION
            );
        }
        let hb = read_parquet(&dir.join("hands/hands.parquet"), None)?;
        let mut hands = Vec::new();
        for sc in Cols(&hb).str(col::hands::SIDECAR_PATH)? {
            hands.push(
                HandModel::load(&dir.join(&sc))
                    .with_context(|| format!("loading hand {sc} of the dataset"))?,
            );
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
            hands,
            grasps: std::sync::OnceLock::new(),
        })
    }

    /// Shard files of a table, in order.
    pub fn files(&self, table: &str) -> Vec<PathBuf> {
        self.manifest
            .files
            .iter()
            .filter(|f| f.path.starts_with(&format!("{table}/{table}-")) && f.path.ends_with(".parquet"))
            .map(|f| self.dir.join(&f.path))
            .collect()
    }

    /// The hands of the dataset.
    pub fn hands(&self) -> &[HandModel] {
        &self.hands
    }

    /// A hand by name.
    pub fn hand(&self, name: &str) -> Result<&HandModel> {
        self.hands
            .iter()
            .find(|h| h.name == name)
            .with_context(|| format!("no hand {name} in the dataset"))
    }

    /// Every object row.
    pub fn objects(&self) -> Result<Vec<ObjectRow>> {
        let mut out = Vec::new();
        for f in self.files("objects") {
            let b = read_parquet(
                &f,
                Some(&[
                    col::objects::OBJECT_ID,
                    col::objects::CATEGORY,
                    col::objects::SPLIT,
                    col::objects::CATEGORY_SPLIT,
                    col::objects::POINTS,
                    col::objects::NORMALS,
                    col::objects::PART_LABELS,
                ]),
            )?;
            let c = Cols(&b);
            let splits = c.str(col::objects::SPLIT)?;
            let category_splits = c.str(col::objects::CATEGORY_SPLIT)?;
            let (ids, cats, p, n, l) = (
                c.str(col::objects::OBJECT_ID)?,
                c.str(col::objects::CATEGORY)?,
                c.fixed_f32(col::objects::POINTS)?,
                c.fixed_f32(col::objects::NORMALS)?,
                c.fixed_u8(col::objects::PART_LABELS)?,
            );
            let k = if ids.is_empty() { 0 } else { l.len() / ids.len() };
            for i in 0..ids.len() {
                let pts = |v: &[f32]| {
                    v[i * k * 3..(i + 1) * k * 3]
                        .chunks(3)
                        .map(|c| [c[0], c[1], c[2]])
                        .collect()
                };
                let side = |column: &str, name: &str| {
                    crate::io::split::Split::from_name(name).with_context(|| {
                        format!(
                            "{}: object {}: {column} {name:?} is none of train, validation, test",
                            f.display(),
                            ids[i],
                        )
                    })
                };
                let split = side("split", &splits[i])?;
                let category_split = side("category_split", &category_splits[i])?;
                out.push(ObjectRow {
                    object_id: ids[i].clone(),
                    category: cats[i].clone(),
                    split,
                    category_split,
                    points: pts(p),
                    normals: pts(n),
                    part_labels: l[i * k..(i + 1) * k].to_vec(),
                });
            }
        }
        Ok(out)
    }

    /// Object grasps by id (built once, without their maps).
    pub fn object_grasps(&self) -> Result<&HashMap<u64, ObjectGrasp>> {
        if let Some(g) = self.grasps.get() {
            return Ok(g);
        }
        let mut m = HashMap::new();
        for f in self.files("grasps") {
            let b = read_parquet(
                &f,
                Some(&[
                    col::grasps::GRASP_ID,
                    col::grasps::OBJECT_ID,
                    col::grasps::HAND,
                    col::grasps::OBJECT_FROM_WRIST,
                    col::grasps::Q,
                    col::grasps::Q1,
                    col::grasps::GRASP_TYPE,
                    col::grasps::VALID,
                    col::grasps::PREGRASP_OBJECT_FROM_WRIST,
                    col::grasps::PREGRASP_Q,
                    col::grasps::SQUEEZE_Q,
                ]),
            )?;
            let c = Cols(&b);
            let (pre, pre_q, squeeze) = (
                c.fixed_f64(col::grasps::PREGRASP_OBJECT_FROM_WRIST)?,
                c.list_f64(col::grasps::PREGRASP_Q)?,
                c.list_f64(col::grasps::SQUEEZE_Q)?,
            );
            let (id, oid, hand, pose, q, q1, ty, valid) = (
                c.u64(col::grasps::GRASP_ID)?,
                c.str(col::grasps::OBJECT_ID)?,
                c.str(col::grasps::HAND)?,
                c.fixed_f64(col::grasps::OBJECT_FROM_WRIST)?,
                c.list_f64(col::grasps::Q)?,
                c.f64(col::grasps::Q1)?,
                c.str(col::grasps::GRASP_TYPE)?,
                c.bool(col::grasps::VALID)?,
            );
            for r in 0..b.num_rows() {
                m.insert(
                    id[r],
                    ObjectGrasp {
                        grasp_id: id[r],
                        object_id: oid[r].clone(),
                        hand: hand[r].clone(),
                        object_from_wrist: pose_from7(&pose[r * 7..r * 7 + 7]),
                        q: q[r].clone(),
                        q1: q1[r],
                        grasp_type: ty[r].clone(),
                        valid: valid[r],
                        pregrasp_object_from_wrist: pose_from7(&pre[r * 7..r * 7 + 7]),
                        pregrasp_q: pre_q[r].clone(),
                        squeeze_q: squeeze[r].clone(),
                    },
                );
            }
        }
        Ok(self.grasps.get_or_init(|| m))
    }

    /// The valid grasps (Q1 ≥ 0.5, at most 1 mm deep: the dataset's `valid`) of the hand
    /// `hand` with their maps, on the objects `keep` accepts (by object id; e.g. a model's
    /// training objects), in file and row order, and those objects' clouds.
    pub fn valid_maps(&self, hand: &str, keep: &dyn Fn(&str) -> bool) -> Result<ValidMaps> {
        let clouds: HashMap<String, ObjectCloud> = self
            .objects()?
            .into_iter()
            .filter(|o| keep(&o.object_id))
            .map(|o| {
                let points = o
                    .points
                    .iter()
                    .map(|p| P3::new(p[0].into(), p[1].into(), p[2].into()))
                    .collect();
                let normals = o
                    .normals
                    .iter()
                    .map(|n| V3::new(n[0].into(), n[1].into(), n[2].into()))
                    .collect();
                (o.object_id, ObjectCloud { points, normals })
            })
            .collect();
        let grasps = self.object_grasps()?;
        let mut maps = Vec::new();
        for f in self.files("grasps") {
            for m in self.read_contact_maps(&f)? {
                let Some(g) = grasps.get(&m.grasp_id) else {
                    continue;
                };
                if m.hand == hand && m.valid && clouds.contains_key(&m.object_id) {
                    maps.push(ValidMap {
                        grasp_id: m.grasp_id,
                        object_id: m.object_id,
                        contact_semantic: m.contact_semantic,
                        object_from_wrist: g.object_from_wrist,
                        q: g.q.clone(),
                    });
                }
            }
        }
        Ok(ValidMaps { clouds, maps })
    }

    /// The grasps of one `grasps` shard file with their contact maps (one shard in memory at a
    /// time: iterate over [`Dataset::files`]`("grasps")`).
    pub fn read_contact_maps(&self, f: &Path) -> Result<Vec<ContactMapRow>> {
        let b = read_parquet(
            f,
            Some(&[
                col::grasps::GRASP_ID,
                col::grasps::OBJECT_ID,
                col::grasps::HAND,
                col::grasps::Q1,
                col::grasps::VALID,
                col::grasps::CONTACT_SEMANTIC,
                col::grasps::CONTACT_DISTANCE,
            ]),
        )?;
        let c = Cols(&b);
        let (id, oid, hand, q1, valid) = (
            c.u64(col::grasps::GRASP_ID)?,
            c.str(col::grasps::OBJECT_ID)?,
            c.str(col::grasps::HAND)?,
            c.f64(col::grasps::Q1)?,
            c.bool(col::grasps::VALID)?,
        );
        let (sem, dist) = (
            c.fixed_u8(col::grasps::CONTACT_SEMANTIC)?,
            c.fixed_f32(col::grasps::CONTACT_DISTANCE)?,
        );
        let n = b.num_rows();
        let k = sem.len().checked_div(n).unwrap_or(0);
        anyhow::ensure!(
            dist.len() == n * k,
            "{}: contact_distance and contact_semantic sizes differ",
            f.display()
        );
        Ok((0..n)
            .map(|r| ContactMapRow {
                grasp_id: id[r],
                object_id: oid[r].clone(),
                hand: hand[r].clone(),
                q1: q1[r],
                valid: valid[r],
                contact_semantic: sem[r * k..(r + 1) * k].to_vec(),
                contact_distance: dist[r * k..(r + 1) * k].to_vec(),
            })
            .collect())
    }

    /// Scenes, streamed shard by shard.
    pub fn scenes(&self) -> impl Iterator<Item = Result<SceneRow>> + '_ {
        self.files("scenes")
            .into_iter()
            .enumerate()
            .flat_map(move |(shard, f)| match read_scene_shard(&f, shard) {
                Ok(v) => v.into_iter().map(Ok).collect::<Vec<_>>(),
                Err(e) => vec![Err(e)],
            })
    }

    /// The grasps of one scene, joined to their object grasps.
    pub fn scene_grasps_of(&self, scene: &SceneRow) -> Result<Vec<SceneGraspRow>> {
        let f = self
            .files("scene_grasps")
            .into_iter()
            .nth(scene.shard)
            .context("scene shard without scene_grasps")?;
        Ok(self
            .read_scene_grasps(&f)?
            .into_iter()
            .filter(|g| g.scene_id == scene.scene_id)
            .collect())
    }

    /// Every scene grasp of one shard file, joined.
    pub fn read_scene_grasps(&self, f: &Path) -> Result<Vec<SceneGraspRow>> {
        let og = self.object_grasps()?;
        read_scene_grasp_labels(f)?
            .into_iter()
            .enumerate()
            .map(|(r, labels)| {
                let grasp = og
                    .get(&labels.grasp_id)
                    .with_context(|| {
                        format!(
                            "{}: scene grasp row {r}: grasp_id {} is not in the grasps table",
                            f.display(),
                            labels.grasp_id
                        )
                    })?
                    .clone();
                Ok(SceneGraspRow { labels, grasp })
            })
            .collect()
    }

    /// The hand point cloud H at a scene grasp, scene frame (m).
    pub fn hand_cloud(&self, sg: &SceneGraspRow) -> Result<Vec<P3>> {
        let h = self.hand(&sg.grasp.hand)?;
        Ok(crate::scene::q2::hand_cloud(h, &sg.scene_from_wrist, &sg.grasp.q).0)
    }

    /// The partial scene points inside the hand's crop cylinder (the run's crop settings).
    pub fn crop(&self, scene: &SceneRow, sg: &SceneGraspRow) -> Result<Vec<[f32; 3]>> {
        let h = self.hand(&sg.grasp.hand)?;
        let crop = self.manifest.settings.spec.labels.crop_for(&h.name);
        let idx = crate::scene::q2::crop_indices(
            &scene.cloud_points,
            &sg.scene_from_wrist,
            &h.approach_wrist,
            &crop,
        );
        Ok(idx.iter().map(|&i| scene.cloud_points[i as usize]).collect())
    }
}

fn read_scene_shard(f: &Path, shard: usize) -> Result<Vec<SceneRow>> {
    let b = read_parquet(
        f,
        Some(&[
            col::scenes::SCENE_ID,
            col::scenes::INSTANCE_OBJECT_ID,
            col::scenes::INSTANCE_SCENE_FROM_OBJECT,
            col::scenes::CLOUD_POINTS,
            col::scenes::CLOUD_INSTANCE,
            col::scenes::TABLE_SIZE_M,
        ]),
    )?;
    let c = Cols(&b);
    let (id, objs, poses, pts, inst, table) = (
        c.u64(col::scene_grasps::SCENE_ID)?,
        c.list_str(col::scenes::INSTANCE_OBJECT_ID)?,
        c.list_fixed_f64(col::scenes::INSTANCE_SCENE_FROM_OBJECT)?,
        c.list_points(col::scenes::CLOUD_POINTS)?,
        c.list_u16(col::scenes::CLOUD_INSTANCE)?,
        c.fixed_f64(col::scenes::TABLE_SIZE_M)?,
    );
    Ok((0..b.num_rows())
        .map(|r| SceneRow {
            scene_id: id[r],
            instance_object_id: objs[r].clone(),
            instance_scene_from_object: poses[r].chunks(7).map(pose_from7).collect(),
            cloud_points: pts[r].chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
            cloud_instance: inst[r].clone(),
            table_size_m: [table[r * 2], table[r * 2 + 1]],
            shard,
        })
        .collect())
}
