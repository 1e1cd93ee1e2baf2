//! The dataset schema: one definition of every table and column (name, type, unit, meaning),
//! shared by the writer, the reader, `synth validate` and `docs/SCHEMA.md` (generated from here
//! by `synth schema`; a test keeps the file in step).
//!
//! Conventions: poses are 7 numbers `[x, y, z, qw, qx, qy, qz]` (translation m, unit quaternion)
//! named `<target>_from_<source>`; joint vectors are rad (m for prismatic joints) in the hand's
//! actuated-joint order (the `hands` table's `joint_names`); point lists are fixed-size lists of
//! `[x, y, z]` float32 in metres.

use std::sync::Arc;

use arrow::datatypes::{DataType, Field, Schema};

/// Version of the dataset layout; written into every Parquet file's metadata
/// (`dexfarm.schema_version`) and the manifest. Bump on any change of a table.
pub const SCHEMA_VERSION: u32 = 11;

/// A column's type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// bool
    Bool,
    /// u8
    U8,
    /// u16
    U16,
    /// u32
    U32,
    /// u64
    U64,
    /// f32
    F32,
    /// f64
    F64,
    /// UTF-8 string
    Str,
    /// UTF-8 string or null
    OptStr,
    /// fixed-size list of f64
    FixedF64(i32),
    /// fixed-size list of bool
    FixedBool(i32),
    /// fixed-size list of u8
    FixedU8(i32),
    /// fixed-size list of f32
    FixedF32(i32),
    /// fixed-size list (n) of fixed-size lists (3) of f32: a point set
    Points(i32),
    /// variable list of f64
    ListF64,
    /// variable list of f32
    ListF32,
    /// variable list of u8
    ListU8,
    /// variable list of u16
    ListU16,
    /// variable list of u32
    ListU32,
    /// variable list of strings
    ListStr,
    /// variable list of fixed-size lists of f64 (e.g. poses)
    ListFixedF64(i32),
    /// variable list of [x, y, z] f32
    ListPoints,
}

fn item(dt: DataType) -> Arc<Field> {
    Arc::new(Field::new("item", dt, false))
}

impl Kind {
    /// The Arrow type.
    pub fn data_type(self) -> DataType {
        use DataType as D;
        match self {
            Kind::Bool => D::Boolean,
            Kind::U8 => D::UInt8,
            Kind::U16 => D::UInt16,
            Kind::U32 => D::UInt32,
            Kind::U64 => D::UInt64,
            Kind::F32 => D::Float32,
            Kind::F64 => D::Float64,
            Kind::Str | Kind::OptStr => D::Utf8,
            Kind::FixedF64(n) => D::FixedSizeList(item(D::Float64), n),
            Kind::FixedBool(n) => D::FixedSizeList(item(D::Boolean), n),
            Kind::FixedU8(n) => D::FixedSizeList(item(D::UInt8), n),
            Kind::FixedF32(n) => D::FixedSizeList(item(D::Float32), n),
            Kind::Points(n) => D::FixedSizeList(item(D::FixedSizeList(item(D::Float32), 3)), n),
            Kind::ListF64 => D::List(item(D::Float64)),
            Kind::ListF32 => D::List(item(D::Float32)),
            Kind::ListU8 => D::List(item(D::UInt8)),
            Kind::ListU16 => D::List(item(D::UInt16)),
            Kind::ListU32 => D::List(item(D::UInt32)),
            Kind::ListStr => D::List(item(D::Utf8)),
            Kind::ListFixedF64(n) => D::List(item(D::FixedSizeList(item(D::Float64), n))),
            Kind::ListPoints => D::List(item(D::FixedSizeList(item(D::Float32), 3))),
        }
    }

    /// How the docs name the type.
    pub fn describe(self) -> String {
        match self {
            Kind::Bool => "bool".into(),
            Kind::U8 => "uint8".into(),
            Kind::U16 => "uint16".into(),
            Kind::U32 => "uint32".into(),
            Kind::U64 => "uint64".into(),
            Kind::F32 => "float32".into(),
            Kind::F64 => "float64".into(),
            Kind::Str => "string".into(),
            Kind::OptStr => "string (nullable)".into(),
            Kind::FixedF64(n) => format!("float64[{n}]"),
            Kind::FixedBool(n) => format!("bool[{n}]"),
            Kind::FixedU8(n) => format!("uint8[{n}]"),
            Kind::FixedF32(n) => format!("float32[{n}]"),
            Kind::Points(n) => format!("float32[{n}][3]"),
            Kind::ListF64 => "list<float64>".into(),
            Kind::ListF32 => "list<float32>".into(),
            Kind::ListU8 => "list<uint8>".into(),
            Kind::ListU16 => "list<uint16>".into(),
            Kind::ListU32 => "list<uint32>".into(),
            Kind::ListStr => "list<string>".into(),
            Kind::ListFixedF64(n) => format!("list<float64[{n}]>"),
            Kind::ListPoints => "list<float32[3]>".into(),
        }
    }
}

/// A column definition.
#[derive(Clone, Debug)]
pub struct Column {
    /// Name.
    pub name: &'static str,
    /// Type.
    pub kind: Kind,
    /// Unit and meaning.
    pub doc: &'static str,
}

/// A table definition.
#[derive(Clone, Debug)]
pub struct Table {
    /// Table (and folder) name.
    pub name: &'static str,
    /// What a row is.
    pub doc: &'static str,
    /// Columns in order.
    pub columns: Vec<Column>,
}

impl Table {
    /// The Arrow schema. (The schema version and table name go into the Parquet file's
    /// key-value metadata, `dexfarm.schema_version` and `dexfarm.table`.)
    pub fn schema(&self) -> Arc<Schema> {
        let fields: Vec<Field> = self
            .columns
            .iter()
            .map(|c| Field::new(c.name, c.kind.data_type(), c.kind == Kind::OptStr))
            .collect();
        Arc::new(Schema::new(fields))
    }

    /// The name of this table's column `name` for a read ([`crate::io::Cols`]): how a table
    /// defined outside this schema (the learning crate's outputs) is read by its own definition.
    /// `None` when the table has no such column.
    pub fn column_name(&self, name: &str) -> Option<Name> {
        self.columns.iter().find(|c| c.name == name).map(|c| Name(c.name))
    }

    /// Index of a column by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }
}

/// A column's name, as only the schema makes them ([`col`]): what a read of a dataset column
/// takes, so that no code outside `io` names a column by a string of its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Name(&'static str);

impl Name {
    /// The column's name in the Parquet files.
    pub const fn as_str(self) -> &'static str {
        self.0
    }
}

impl std::fmt::Display for Name {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

/// Declares every table once: the `col` module of column names (one constant per column, the
/// only way to name a column outside `io`) and [`tables`], the definitions the writer, the
/// reader, `validate` and `docs/SCHEMA.md` follow. `$n` is the object cloud size in the kinds.
macro_rules! schema {
    ($n:ident; $( $table:ident $tdoc:literal {
        $( $cid:ident $cname:literal : $kind:expr => $cdoc:literal ),* $(,)?
    } )*) => {
        /// The columns of every table: `col::grasps::GRASP_ID` is the `grasps` table's
        /// `grasp_id`. Reads of a dataset column go through these ([`crate::io::Cols`],
        /// [`crate::io::read_parquet`]): a column is named only here.
        pub mod col {
            $(
                #[doc = concat!("The `", stringify!($table), "` table's columns.")]
                pub mod $table {
                    use super::super::Name;
                    $(
                        #[doc = concat!("`", $cname, "`: ", $cdoc)]
                        pub const $cid: Name = Name($cname);
                    )*
                }
            )*
        }

        /// Every table of a dataset whose object clouds have `n` points (default 2048).
        pub fn tables($n: i32) -> Vec<Table> {
            use Kind::*;
            vec![$(
                Table {
                    name: stringify!($table),
                    doc: $tdoc,
                    columns: vec![$( Column { name: $cname, kind: $kind, doc: $cdoc } ),*],
                }
            ),*]
        }
    };
}

schema! {
    n;
    objects "One row per prepared object (object frame: bounding-box centre at the origin, metres)." {
        OBJECT_ID "object_id": Str => "database name, e.g. `mug_003`; the join key of `grasps` and `scene_grasps`",
        OBJECT_KEY "object_key": Str => "content key of the prepared object: hex sha256 of its source (recipe or file bytes), the preparation settings and version; the scene stage checks that the objects it re-prepares have it",
        CATEGORY "category": Str => "procedural category, or the user layout (`mesh`, `ycb`, `urdf`, `dexgraspnet`)",
        SPLIT "split": Str => "`train`, `validation` or `test`: the learning crate's default split of the object, from its id and category alone (`io::split::DatasetSplit::default`: test 0.2, validation 0.2 of the rest under seed 0); since schema 9",
        CATEGORY_SPLIT "category_split": Str => "`train`, `validation` or `test`: the object's side of the category split (`io::split::DatasetSplit::category`: the categories `cup`, `spray_bottle`, `screwdriver` are the test ones, validation 0.2 of the rest under seed 0); since schema 10",
        SOURCE "source": Str => "procedural recipe or source file path",
        SCALE "scale": F64 => "scale applied to the source after unit conversion",
        OBJECT_FROM_SOURCE "object_from_source": FixedF64(7) => "source-file frame (metres, scaled) → object frame",
        MASS_KG "mass_kg": F64 => "mass at the database density, kg",
        DENSITY_KG_M3 "density_kg_m3": F64 => "density used, kg/m³",
        COM_M "com_m": FixedF64(3) => "centre of mass, object frame, m",
        EXTENTS_M "extents_m": FixedF64(3) => "bounding-box size, m",
        WATERTIGHT "watertight": Bool => "closed, manifold and consistently oriented",
        CONVEX_PARTS "convex_parts": U32 => "number of convex parts of the decomposition",
        POINTS "points": Points(n) => "canonical surface cloud, object frame, m (farthest-point sampled)",
        NORMALS "normals": Points(n) => "outward unit normals of `points`",
        PART_LABELS "part_labels": FixedU8(n) => "part of each point: 0 unknown, 1 body, 2 handle, 3 head, 4 lid, 5 neck, 6 trigger, 7 stem, 8 shaft",
        MESH_PATH "mesh_path": Str => "prepared surface mesh, OBJ, object frame, m (relative to the dataset)",
        CONVEX_PATH "convex_path": Str => "convex parts, OBJ (one group per part), object frame, m",
    }
    hands "One row per hand of the run." {
        HAND "hand": Str => "hand name",
        DOF "dof": U32 => "actuated joints",
        JOINT_NAMES "joint_names": ListStr => "actuated joints in order (the order of every joint vector)",
        JOINT_LOWER "joint_lower": ListF64 => "lower limits, rad (m for prismatic)",
        JOINT_UPPER "joint_upper": ListF64 => "upper limits, rad (m for prismatic)",
        OPEN_POSE "open_pose": ListF64 => "open pose, rad",
        FINGER_ROLES "finger_roles": ListStr => "fingers in sidecar order: thumb, index, middle, ring, little",
        FINGER_CLASSES "finger_classes": ListU8 => "semantic class of each finger (1 thumb … 5 little)",
        APPROACH_WRIST "approach_wrist": FixedF64(3) => "palm normal (approach direction), wrist frame",
        URDF_PATH "urdf_path": Str => "URDF (relative to the dataset)",
        SIDECAR_PATH "sidecar_path": Str => "sidecar TOML (relative to the dataset)",
    }
    grasps "One row per synthesized grasp (object level). Poses are object_from_wrist." {
        GRASP_ID "grasp_id": U64 => "unique in the dataset and stable: the first 8 bytes of sha256(object_id, object_key, hand, grasp index), top bit cleared (adding or removing other objects or hands changes no id)",
        OBJECT_ID "object_id": Str => "joins `objects.object_id`",
        HAND "hand": Str => "joins `hands.hand`",
        GRASP_INDEX "grasp_index": U32 => "index of the grasp for this (object, hand)",
        OBJECT_FROM_WRIST "object_from_wrist": FixedF64(7) => "grasp wrist pose in the object frame",
        Q "q": ListF64 => "grasp joints, rad",
        PREGRASP_OBJECT_FROM_WRIST "pregrasp_object_from_wrist": FixedF64(7) => "pre-grasp wrist pose (backed off along the approach), object frame",
        PREGRASP_Q "pregrasp_q": ListF64 => "pre-grasp joints (opened), rad",
        SQUEEZE_Q "squeeze_q": ListF64 => "squeeze joint targets, rad",
        APPROACH_CLEAR "approach_clear": Bool => "the pregrasp keeps 2 mm from the object, the straight approach to the grasp penetrates at most 1 mm, and the hand's own shapes overlap at most 1 mm on it (docs/Q1.md)",
        PREGRASP_CLEARANCE_M "pregrasp_clearance_m": F64 => "smallest signed distance of the hand to the object at the pregrasp, m",
        APPROACH_MIN_CLEARANCE_M "approach_min_clearance_m": F64 => "smallest signed distance on the approach after the pregrasp, m (negative: deepest penetration)",
        APPROACH_MIN_AT "approach_min_at": F64 => "where on the approach that is, fraction pregrasp (0) → grasp (1)",
        APPROACH_SELF_PENETRATION_M "approach_self_penetration_m": F64 => "deepest overlap of the hand's own shapes from the pregrasp up to the grasp, m",
        PREGRASP_CANDIDATE "pregrasp_candidate": U32 => "which pregrasp candidate was taken (0 = contacts retreat 2 cm, wrist backs off 1 cm; docs/Q1.md)",
        Q1_SIMULATED "q1_simulated": Bool => "Q1 was simulated: false where the cascade left it out because a cheaper rule of validity (penetration, self-penetration, approach) already fails the grasp, or the run has no Q1; then `q1` and the per-trial columns are NaN, `q1_passed` all false and `q1_trials_run` 0 (docs/Q1.md)",
        Q1 "q1": F64 => "Q1: fraction of the six simulated shake trials passed, [0, 1] (protocol: the manifest's grasps.q1_protocol; docs/Q1.md); NaN where `q1_simulated` is false",
        Q1_PASSED "q1_passed": FixedBool(6) => "trial results for +x, −x, +y, −y, +z, −z (object frame)",
        Q1_DISPLACEMENT_M "q1_displacement_m": FixedF64(6) => "object displacement per trial, m",
        Q1_ROTATION_RAD "q1_rotation_rad": FixedF64(6) => "object rotation per trial, rad",
        Q1_EXECUTION_DISPLACEMENT_M "q1_execution_displacement_m": F64 => "executed Q1: the object's largest displacement during pregrasp → grasp → squeeze, from its pose before the hand moved, m (0: kinematic protocol, or a pregrasp rejected for overlapping the object or the hand by more than 1 mm)",
        Q1_EXECUTION_ROTATION_RAD "q1_execution_rotation_rad": F64 => "executed Q1: the object's largest rotation then, rad (0: kinematic protocol)",
        Q1_TRIALS_RUN "q1_trials_run": U8 => "trials that ran: 6; fewer where they stopped once four had failed (Q1 ≥ 0.5 out of reach); 0 where the pregrasp was rejected or the execution already moved the object too far. Trials not run count as failed",
        EPSILON "epsilon": F64 => "Ferrari–Canny L1 ε of the squeezed contacts (0: not force closure)",
        PENETRATION_M "penetration_m": F64 => "deepest hand–object penetration, m",
        SELF_PENETRATION_M "self_penetration_m": F64 => "deepest overlap of two of the hand's own collision shapes at the grasp, m (docs/Q1.md)",
        ENERGY "energy": F64 => "final weighted energy",
        E_FC "e_fc": F64 => "E_fc (unweighted)",
        E_DIS "e_dis": F64 => "E_dis, m",
        E_PEN "e_pen": F64 => "E_pen, m",
        E_SPEN "e_spen": F64 => "E_spen (keypoints), m",
        E_SELF "e_self": F64 => "E_self: self-overlaps of the collision shapes within the 1 mm margin, summed, m",
        E_JOINTS "e_joints": F64 => "E_joints, rad",
        CONTACT_FINGERS "contact_fingers": U8 => "bit c−1 set when finger class c touches the object",
        PALM_CONTACT "palm_contact": Bool => "a palm link touches the object",
        GRASP_TYPE "grasp_type": Str => "pinch, tripod, precision, power, lateral or other (docs/LABELS.md)",
        REQUESTED_TYPE "requested_type": OptStr => "type asked for by type-aware synthesis, or null",
        AFFORDANCE "affordance": Str => "object part with most contact votes (unknown without part labels)",
        VALID "valid": Bool => "Q1 ≥ 0.5, penetration and self-penetration within the synthesis thresholds, and a clear approach",
        ATTEMPTS "attempts": U32 => "synthesis attempts this grasp took: fresh starts until one was valid, the last kept when none was (grasps.attempts; docs/Q1.md)",
        CONTACT_SEMANTIC "contact_semantic": FixedU8(n) => "Ω: class per object point (0 none, 1 thumb … 5 little)",
        CONTACT_PALM "contact_palm": FixedBool(n) => "palm contact per object point",
        CONTACT_DISTANCE "contact_distance": FixedF32(n) => "Ω_d: GenDexGrasp contact value per object point, [0, 1]",
    }
    scenes "One row per cluttered scene (scene frame: table top z = 0, table centre at the origin)." {
        SCENE_ID "scene_id": U64 => "scene index in the run",
        SEED "seed": U64 => "master seed",
        SPLIT "split": Str => "`train`, `validation` or `test`: the learning crate's default split of the scene, from its id alone (`io::split::DatasetSplit::default`); since schema 9",
        TABLE_SIZE_M "table_size_m": FixedF64(2) => "table top size x, y, m",
        INSTANCE_OBJECT_ID "instance_object_id": ListStr => "object of each instance (instance k+1 is element k)",
        INSTANCE_SCENE_FROM_OBJECT "instance_scene_from_object": ListFixedF64(7) => "final pose of each instance",
        INSTANCE_VISIBLE_FRACTION "instance_visible_fraction": ListF32 => "fraction of the instance's canonical points seen by some view",
        INSTANCE_POINTS "instance_points": ListU32 => "points of each instance in the kept cloud",
        CAMERA_INTRINSICS "camera_intrinsics": ListFixedF64(6) => "per view: fx, fy, cx, cy (px), width, height",
        CAMERA_SCENE_FROM_CAMERA "camera_scene_from_camera": ListFixedF64(7) => "per view: camera pose (OpenCV axes: x right, y down, z forward)",
        CLOUD_POINTS "cloud_points": ListPoints => "fused partial point cloud, scene frame, m",
        CLOUD_NORMALS "cloud_normals": ListPoints => "unit normals of the cloud, facing the camera",
        CLOUD_INSTANCE "cloud_instance": ListU16 => "segmentation per point: 0 table, k instance",
        CLOUD_VIEW "cloud_view": ListU8 => "view each point comes from",
        RAW_POINTS "raw_points": U32 => "points seen before downsampling",
        SETTLE_STEPS "settle_steps": U32 => "physics steps in total",
        SETTLE_FINAL_STEPS "settle_final_steps": U32 => "steps of the final settle",
        SETTLE_HIT_CAP "settle_hit_cap": U32 => "drops that hit the step cap",
        SETTLE_REPLACED "settle_replaced": U32 => "objects removed and replaced",
        SETTLE_REJECTED_POSES "settle_rejected_poses": U32 => "spawn poses rejected for collision",
        SETTLE_FINAL_MAX_SPEED_M_S "settle_final_max_speed_m_s": F64 => "largest object speed at the end, m/s",
        REST_DRIFT_M "rest_drift_m": F64 => "the last rest check (settle.rest_s without damping): largest displacement of an instance, m",
        REST_DRIFT_RAD "rest_drift_rad": F64 => "the same: largest rotation of an instance, rad",
        REST_RESETTLES "rest_resettles": U32 => "rest checks that failed and sent the pile back to settling",
        SETTLE_RESPAWNS "settle_respawns": U32 => "piles drawn before this one that never came to rest (spawn.respawns)",
        REST_PENETRATION_M "rest_penetration_m": F64 => "deepest penetration between two instances at the recorded poses (convex parts, parry), m",
        REST_TABLE_PENETRATION_M "rest_table_penetration_m": F64 => "deepest penetration of an instance into the table at the recorded poses, m",
    }
    scene_grasps "One row per object grasp placed on an instance of a scene (with labels.place_only_executable, the default: the grasps valid at object level whose execution clears the table)." {
        SCENE_ID "scene_id": U64 => "joins `scenes.scene_id`",
        INSTANCE "instance": U16 => "instance (1-based, as in `cloud_instance`)",
        OBJECT_ID "object_id": Str => "object of the instance",
        GRASP_ID "grasp_id": U64 => "joins `grasps.grasp_id`",
        HAND "hand": Str => "hand",
        SCENE_FROM_WRIST "scene_from_wrist": FixedF64(7) => "wrist pose in the scene frame (scene_from_object · object_from_wrist)",
        Q2_PENETRATION_M "q2_penetration_m": F64 => "Q2 at the grasp: deepest penetration into other objects or the table, m",
        Q2_CLEARANCE_M "q2_clearance_m": F64 => "Q2 at the grasp: smallest signed distance, m (clipped at the cap)",
        PREGRASP_PENETRATION_M "pregrasp_penetration_m": F64 => "the same at the pre-grasp, m",
        PREGRASP_CLEARANCE_M "pregrasp_clearance_m": F64 => "the same at the pre-grasp, m",
        APPROACH_PENETRATION_M "approach_penetration_m": F64 => "Q2 along the approach: deepest penetration over the configurations t = 0, 1/n, …, 1 from the pre-grasp to the grasp (both included), m",
        APPROACH_MIN_CLEARANCE_M "approach_min_clearance_m": F64 => "Q2 along the approach: smallest signed distance over the same configurations, m (clipped at the cap)",
        APPROACH_MIN_AT "approach_min_at": F64 => "where on the approach that smallest distance is: t, 0 pre-grasp … 1 grasp",
        SQUEEZE_PENETRATION_M "squeeze_penetration_m": F64 => "Q2 at the squeeze (grasp wrist pose, squeeze joints): deepest penetration, m",
        HOLDS_AGAINST_GRAVITY "holds_against_gravity": Bool => "every Q1 trial (object frame) within labels.gravity_trials_within_rad of the scene's gravity passed",
        NEIGHBOUR_CONTACT_UP "neighbour_contact_up": F64 => "largest upward component of the contact normals from the grasped instance to the instances within labels.contact_margin_m of it (1: one rests on top; NaN: none touches)",
        COLLIDES "collides": Bool => "max(approach_penetration_m, squeeze_penetration_m) above labels.penetration_threshold_m, or pregrasp_clearance_m below labels.clearance_m",
        CLASS "class": U8 => "0 collision; 2 positive: a lift candidate (no collision, Q1 ≥ 0.5, valid, holds_against_gravity, neighbour_contact_up < labels.max_neighbour_contact_up or NaN) executed and lifted in the pile with lift_success; 1 negative: any other grasp",
        LIFT_CHECKED "lift_checked": Bool => "executed and lifted in the settled pile: every lift candidate, and the scene's sample of the other classes (lift.sample_per_class)",
        LIFT_SUCCESS "lift_success": Bool => "the lift held: rise ≥ lift.min_rise_m, carry error ≤ lift.max_carry_error_m, every other instance within lift.max_other_displacement_m (false when not checked)",
        LIFT_REJECTED "lift_rejected": Bool => "the lift was not executed: its pregrasp already penetrated the table or an instance by more than execution.max_pregrasp_penetration_m (it then fails with rise 0, carry error lift.height_m, others 0; false when not checked)",
        LIFT_RISE_M "lift_rise_m": F64 => "how much higher the grasped instance ended, m (NaN: not checked)",
        LIFT_CARRY_ERROR_M "lift_carry_error_m": F64 => "distance of its final position from where the wrist would have carried it rigidly from the squeeze, m (NaN: not checked)",
        LIFT_OTHER_DISPLACEMENT_M "lift_other_displacement_m": F64 => "largest displacement of any other instance from its settled pose during the check, m (NaN: not checked)",
    }
}

/// One table by name.
pub fn table(name: &str, n: i32) -> Table {
    tables(n)
        .into_iter()
        .find(|t| t.name == name)
        .unwrap_or_else(|| panic!("no table {name}"))
}

/// `docs/SCHEMA.md`, generated.
pub fn markdown() -> String {
    let mut s = String::new();
    s.push_str("# Dataset schema\n\n");
    s.push_str("Generated by `synth schema` from `src/io/schema.rs` (the definition the writer, the reader and `synth validate` use); do not edit by hand.\n\n");
    s.push_str(&format!("Schema version **{SCHEMA_VERSION}** (Parquet metadata `dexfarm.schema_version`, and `manifest.json`). `N` is the object cloud size (default 2048).\n\n"));
    s.push_str("Poses are `[x, y, z, qw, qx, qy, qz]` (metres, unit quaternion) named `target_from_source`; joint vectors are rad in the order of `hands.joint_names`.\n\n");
    s.push_str("## Layout\n\n```\nDIR/\n  manifest.json            settings (the master seed among them), versions, every file with rows and sha256, counts, timings\n  README.md                dataset card: Hugging Face YAML (a config per table, the files of each split), counts, settings, licence, this schema\n  failures.jsonl           one JSON object per failed item: item, stage, reason\n  hands/hands.parquet      the hands table\n  hands/NAME/              URDF + sidecar of every hand (and the mesh files they name)\n  meshes/ID.obj            prepared surface mesh, object frame, m\n  meshes/ID_convex.obj     convex parts (one group each)\n  objects/objects-ID.parquet             object shards, ID the shard's first object; each holds one side of `split` and of `category_split`\n  grasps/grasps-ID.parquet               (same shards as objects)\n  scenes/scenes-SSSSS.parquet            scene shards, each of one `split`\n  scene_grasps/scene_grasps-SSSSS.parquet\n  mcap/scenes-SSSSS.mcap   Foxglove view of the shard's scenes\n```\n\n");
    for t in tables(2048) {
        s.push_str(&format!(
            "## `{}`\n\n{}\n\n| column | type | meaning |\n|---|---|---|\n",
            t.name, t.doc
        ));
        for c in &t.columns {
            s.push_str(&format!(
                "| `{}` | {} | {} |\n",
                c.name,
                c.kind.describe().replace("2048", "N"),
                c.doc
            ));
        }
        s.push('\n');
    }
    s
}
