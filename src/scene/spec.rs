//! The scene specification: the part of a farm run's spec file (`scene_specs/*.toml`, read by
//! [`crate::farm::RunSpec`]) that sets how a scene is made and labelled — how many scenes, what
//! goes on the table, physics, settling, cameras, labels and the in-pile lift. The file's
//! `seed`, `[grasps]` and `[output]` belong to the run, not to a scene ([`crate::farm::spec`]).
//! Every field has a default (the values below), a unit in its name and an allowed range; an
//! unknown key or a value out of range is an error that names the file, the key and the range.
//! `scene_specs/default.toml` lists every field with its documentation.
//!
//! Over 600 lines on purpose: every section's defaults, ranges and validation sit together so
//! that it reads side by side with `scene_specs/default.toml`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::math::Portable as _;
use serde::{Deserialize, Serialize};

/// An error in a scene specification: the file, the key (dotted path) and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{}: {key}: {message}", file.display())]
pub struct SpecError {
    /// The spec file (or `<built-in>`).
    pub file: PathBuf,
    /// Dotted key, e.g. `physics.dt_s`, or `line N` for a syntax error.
    pub key: String,
    /// What is wrong, with the allowed range.
    pub message: String,
}

/// The whole specification.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneSpec {
    /// Number of cluttered scenes (default 100; `--scenes` overrides).
    pub scenes: u64,
    /// Table.
    pub table: TableSpec,
    /// Which objects go into a scene.
    pub objects: ObjectsSpec,
    /// Where new objects appear.
    pub spawn: SpawnSpec,
    /// Physics of the drop.
    pub physics: PhysicsSpec,
    /// When a pile counts as settled.
    pub settle: SettleSpec,
    /// Virtual depth cameras.
    pub camera: CameraSpec,
    /// Labels of scene grasps (Q2, classes) and the evaluator crop.
    pub labels: LabelSpec,
    /// Grasp-and-lift checks in the settled scene.
    pub lift: LiftSpec,
}

/// The grasp-and-lift check in the settled scene ([`crate::scene::lift`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiftSpec {
    /// Every scene grasp that passes the cheap checks of a positive
    /// ([`LabelSpec::lift_candidate`]) is lifted: class 2 is the lift's success. Besides them, this
    /// many grasps per scene of the other grasps, per class `[0 collision, 1 negative]`, chosen
    /// evenly within each class, are lifted to measure the other side of the label (default
    /// `[0, 0]`; the CI spec lifts two collisions per scene).
    pub sample_per_class: [u32; 2],
    /// Mass of the grasped instance, kg; 0 keeps the scene's density (default 0.1, Q1 v2's).
    pub object_mass_kg: f64,
    /// How far the wrist rises, m (default 0.2) …
    pub height_m: f64,
    /// … in this time, s (default 1.0) …
    pub lift_time_s: f64,
    /// … then holds still this long, s (default 1.0).
    pub hold_time_s: f64,
    /// Success: the grasped instance ends at least this much higher, m (default 0.15) …
    pub min_rise_m: f64,
    /// … within this distance of where the wrist would have carried it rigidly, m (default 0.02)
    /// …
    pub max_carry_error_m: f64,
    /// … and no other instance moved more than this, m (default 0.02).
    pub max_other_displacement_m: f64,
    /// rapier's Gauss–Seidel iterations per solver substep in the lift world (default 4).
    pub pgs_iterations: usize,
    /// rapier's solver substeps per step in the lift world (default 2; Q1 v2 uses 4). The
    /// hand's mass matrix is rebuilt at each: 2 make a lift 2.6× cheaper than 4 and changed 9 of
    /// 300 lifts of the default job; 1 changed 38 (`docs/bench.md`, session 36).
    pub solver_substeps: usize,
    /// The hold stops at rest, decided, checked every this many hold steps (default 25, 0.1 s at
    /// Q1 v2's 4 ms; 0: the whole hold always runs; see [`crate::scene::lift`]).
    pub rest_window_steps: usize,
    /// At rest: no instance moved more than this over the last window, m (default 1e-4, Q1 v2's).
    pub rest_tolerance_m: f64,
}

impl Default for LiftSpec {
    fn default() -> Self {
        Self {
            sample_per_class: [0, 0],
            object_mass_kg: 0.1,
            height_m: 0.2,
            lift_time_s: 1.0,
            hold_time_s: 1.0,
            min_rise_m: 0.15,
            max_carry_error_m: 0.02,
            max_other_displacement_m: 0.02,
            pgs_iterations: 4,
            solver_substeps: 2,
            rest_window_steps: 25,
            rest_tolerance_m: 1e-4,
        }
    }
}

impl LiftSpec {
    /// The success rule, written once (the lift and `validate` both apply it): rise, carry
    /// error and the other instances' largest displacement, m.
    pub fn success(&self, rise_m: f64, carry_error_m: f64, other_displacement_m: f64) -> bool {
        rise_m >= self.min_rise_m
            && carry_error_m <= self.max_carry_error_m
            && other_displacement_m <= self.max_other_displacement_m
    }
}

/// Table: a box whose top face is the plane z = 0 of the scene frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableSpec {
    /// Table top size along x and y, m (default [1.0, 0.8]).
    pub size_m: [f64; 2],
    /// Table thickness below z = 0, m (default 0.05).
    pub thickness_m: f64,
    /// Height of the table top above the floor, m (default 0.75); recorded for re-simulation
    /// (the floor is not simulated: an object falling off the table is removed).
    pub height_m: f64,
}

/// Which objects a scene holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectsSpec {
    /// Objects per scene, smallest (default 5; `--objects M` sets both bounds).
    pub count_min: u32,
    /// Objects per scene, largest (default 5).
    pub count_max: u32,
    /// Categories to draw from (empty: every category of the database).
    pub categories: Vec<String>,
    /// Relative weight of each category (missing: 1).
    pub weights: BTreeMap<String, f64>,
    /// Object ids (names) to draw from instead of categories (empty: use categories).
    pub ids: Vec<String>,
    /// Allow the same object twice in one scene (default false).
    pub allow_repeats: bool,
}

/// Spawn area and drop height.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpawnSpec {
    /// Half-extents of the spawn rectangle around the table centre, m (default [0.15, 0.12]).
    pub half_extent_m: [f64; 2],
    /// Drop height of the object's lowest point above the pile, m: [min, max] (default
    /// [0.01, 0.05]).
    pub drop_height_m: [f64; 2],
    /// Pose samples per object before giving up on a collision-free one (default 50).
    pub max_tries: u32,
    /// Objects replaced (fell off, never settled) before the scene fails (default 20).
    pub max_replacements: u32,
    /// Times a pile that does not come to rest (`settle.rest_*`) is drawn again from scratch
    /// before the scene fails (default 3).
    pub respawns: u32,
}

/// Physics (rapier).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSpec {
    /// Time step, s (default 1/60).
    pub dt_s: f64,
    /// Friction coefficient of objects and table (default 0.6).
    pub friction: f64,
    /// Restitution (default 0.0).
    pub restitution: f64,
    /// Object density, kg/m³ (default 500).
    pub density_kg_m3: f64,
    /// Gravity, m/s² (default 9.81).
    pub gravity_m_s2: f64,
    /// Linear velocity damping, 1/s (default 0.2).
    pub linear_damping: f64,
    /// Angular velocity damping, 1/s (default 2.0): stands in for rolling resistance, which
    /// rapier's contacts do not model, so cans and bottles on their side come to rest.
    pub angular_damping: f64,
    /// Stiffness of contacts between objects: the natural frequency of rapier's soft contact
    /// constraint, Hz (default 120). rapier's own default, 30 Hz, lets a pile sink into itself
    /// under its weight (median 0.35 mm, 11 % of scenes above 1 mm, up to 4 mm: docs/bench.md);
    /// contacts with the table keep rapier's 60 Hz.
    pub contact_stiffness_hz: f64,
    /// rapier's continuous collision detection in the drop (default true): a body that moves
    /// more than half its thinnest extent in a step is swept against the table. Off, settling
    /// ran 1.19× faster on `cargo bench --bench scenes` (13.1 against 11.0 scenes/s, medians of
    /// 3 interleaved runs, `docs/bench.md` session 35) with the same rest check; the piles differ.
    pub ccd: bool,
}

/// Settle criteria.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettleSpec {
    /// Every object slower than this, m/s (default 0.01) …
    pub linear_speed_m_s: f64,
    /// … and turning slower than this, rad/s (default 0.1) …
    pub angular_speed_rad_s: f64,
    /// … for this many consecutive steps counts as settled (default 5).
    pub quiet_steps: u32,
    /// Step cap per drop; an object still moving then is removed (default 400).
    pub max_steps: u32,
    /// The rest check after the final settle: simulated time without the damping of
    /// `physics`, s (default 1.0; 0 turns the check off).
    pub rest_s: f64,
    /// An instance at rest moves at most this far during the rest check, m (default 0.002) …
    pub rest_max_drift_m: f64,
    /// … and turns at most this much, rad (default 0.0349, 2°).
    pub rest_max_drift_rad: f64,
    /// At the start of a passing rest check no two instances interpenetrate more than this, m
    /// (default 0.001; parry contact between their convex parts), nor any instance the table.
    pub rest_max_penetration_m: f64,
    /// Times a scene that moved (or interpenetrates) in the rest check is settled again (with damping) and checked
    /// again before it counts as a failure (default 3).
    pub rest_retries: u32,
}

/// A camera model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraPreset {
    /// Intel RealSense D435-like: 640×480, fx = fy = 615 px.
    Realsense,
    /// Photoneo PhoXi M-like: 1032×772 (the 1/2 resolution mode), fx = fy = 1100 px.
    PhoxiM,
    /// `width`, `height`, `fx_px`, `fy_px`, `cx_px`, `cy_px` as given.
    Custom,
}

/// Cameras: intrinsics and pose sampling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Intrinsics preset (default realsense).
    pub preset: CameraPreset,
    /// Image width, px (custom only; default 640).
    pub width: u32,
    /// Image height, px (custom only; default 480).
    pub height: u32,
    /// Focal length x, px (custom only; default 615).
    pub fx_px: f64,
    /// Focal length y, px (custom only; default 615).
    pub fy_px: f64,
    /// Principal point x, px (custom only; default 319.5).
    pub cx_px: f64,
    /// Principal point y, px (custom only; default 239.5).
    pub cy_px: f64,
    /// Views per scene (default 1); their clouds are fused.
    pub views: u32,
    /// Camera distance to the look-at point, m: [min, max] (default [0.6, 0.9]).
    pub distance_m: [f64; 2],
    /// Elevation above the table plane, degrees: [min, max] (default [45, 80]).
    pub elevation_deg: [f64; 2],
    /// Azimuth about the vertical, degrees: [min, max] (default [-180, 180]).
    pub azimuth_deg: [f64; 2],
    /// Look-at point: the table centre plus a uniform jitter in x and y of this half-width, m
    /// (default 0.05).
    pub look_at_jitter_m: f64,
    /// Near and far clip, m (default [0.1, 3.0]).
    pub clip_m: [f64; 2],
    /// Gaussian depth noise σ, m (default 0: exact depth).
    pub depth_noise_m: f64,
    /// Points kept of the fused partial cloud, by a seeded subset (default 4096).
    pub points: u32,
}

/// Labels of scene grasps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LabelSpec {
    /// A grasp collides when the hand penetrates another object or the table deeper than this
    /// anywhere on its execution (approach and squeeze), m (default 0.001).
    pub penetration_threshold_m: f64,
    /// … or its pre-grasp is closer than this to another object or the table, m (default 0.0025,
    /// DexGraspNet 2.0's scene threshold).
    pub clearance_m: f64,
    /// Steps of the approach checked: configurations t = 0, 1/n, …, 1 from the pregrasp to the
    /// grasp (default 10, so 11 configurations, then the squeeze).
    pub approach_configs: usize,
    /// A positive also needs every Q1 trial whose push is within this angle of the scene's
    /// gravity (in the object frame) to have passed, rad (default π/3, 60°: at least one of the
    /// six axis trials always is).
    pub gravity_trials_within_rad: f64,
    /// Two instances closer than this touch, m (default 0.002) …
    pub contact_margin_m: f64,
    /// … and a positive needs every instance touching the grasped one to do so with a contact
    /// normal (from the grasped instance to it) whose upward component is below this (default −0.2,
    /// 12° below the horizontal: only what the grasped instance rests on may touch it, nothing
    /// beside it or on top, which a lift drags along; 2: no limit).
    pub max_neighbour_contact_up: f64,
    /// Clearance is reported up to this distance (larger is clipped), m (default 0.01).
    pub clearance_cap_m: f64,
    /// Place in a pile only the grasps a robot could possibly execute there (default true):
    /// valid at object level, and whose execution (approach and squeeze) clears the table, Q2
    /// against the table alone ([`LabelSpec::collides`]). false: every grasp of every instance,
    /// most of them through the table.
    pub place_only_executable: bool,
    /// Evaluator crop: cylinder along the hand's approach, per hand (missing: `default_crop`).
    pub crop: BTreeMap<String, CropSpec>,
    /// Crop of hands not listed in `crop`.
    pub default_crop: CropSpec,
}

/// A cylinder in the hand (wrist) frame: axis along the approach direction through the wrist
/// origin, from `start_m` to `start_m + height_m` along the axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CropSpec {
    /// Radius, m (default 0.1).
    pub radius_m: f64,
    /// Height, m (default 0.3).
    pub height_m: f64,
    /// Axial start relative to the wrist origin, m (default -0.05: a little behind the palm).
    pub start_m: f64,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            scenes: 100,
            table: TableSpec::default(),
            objects: ObjectsSpec::default(),
            spawn: SpawnSpec::default(),
            physics: PhysicsSpec::default(),
            settle: SettleSpec::default(),
            camera: CameraSpec::default(),
            labels: LabelSpec::default(),
            lift: LiftSpec::default(),
        }
    }
}
impl Default for TableSpec {
    fn default() -> Self {
        Self {
            size_m: [1.0, 0.8],
            thickness_m: 0.05,
            height_m: 0.75,
        }
    }
}
impl Default for ObjectsSpec {
    fn default() -> Self {
        Self {
            count_min: 5,
            count_max: 5,
            categories: Vec::new(),
            weights: BTreeMap::new(),
            ids: Vec::new(),
            allow_repeats: false,
        }
    }
}
impl Default for SpawnSpec {
    fn default() -> Self {
        Self {
            half_extent_m: [0.15, 0.12],
            drop_height_m: [0.01, 0.05],
            max_tries: 50,
            max_replacements: 20,
            respawns: 3,
        }
    }
}
impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            dt_s: 1.0 / 60.0,
            friction: 0.6,
            restitution: 0.0,
            density_kg_m3: 500.0,
            gravity_m_s2: 9.81,
            linear_damping: 0.2,
            angular_damping: 2.0,
            contact_stiffness_hz: 120.0,
            ccd: true,
        }
    }
}
impl Default for SettleSpec {
    fn default() -> Self {
        Self {
            linear_speed_m_s: 0.01,
            angular_speed_rad_s: 0.1,
            quiet_steps: 5,
            max_steps: 400,
            rest_s: 1.0,
            rest_max_drift_m: 0.002,
            rest_max_drift_rad: 2f64.to_radians(),
            rest_max_penetration_m: 0.001,
            rest_retries: 3,
        }
    }
}
impl Default for CameraSpec {
    fn default() -> Self {
        Self {
            preset: CameraPreset::Realsense,
            width: 640,
            height: 480,
            fx_px: 615.0,
            fy_px: 615.0,
            cx_px: 319.5,
            cy_px: 239.5,
            views: 1,
            distance_m: [0.6, 0.9],
            elevation_deg: [45.0, 80.0],
            azimuth_deg: [-180.0, 180.0],
            look_at_jitter_m: 0.05,
            clip_m: [0.1, 3.0],
            depth_noise_m: 0.0,
            points: 4096,
        }
    }
}
impl Default for LabelSpec {
    fn default() -> Self {
        Self {
            penetration_threshold_m: 0.001,
            clearance_m: 0.0025,
            approach_configs: 10,
            gravity_trials_within_rad: std::f64::consts::FRAC_PI_3,
            contact_margin_m: 0.002,
            max_neighbour_contact_up: -0.2,
            clearance_cap_m: 0.01,
            place_only_executable: true,
            crop: BTreeMap::new(),
            default_crop: CropSpec::default(),
        }
    }
}
impl Default for CropSpec {
    fn default() -> Self {
        Self {
            radius_m: 0.1,
            height_m: 0.3,
            start_m: -0.05,
        }
    }
}
/// Pinhole intrinsics, px. The centre of pixel (u, v) (integer column and row) looks along
/// `((u − cx)/fx, (v − cy)/fy, 1)` in the camera frame (x right, y down, z forward: OpenCV).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Focal length x, px.
    pub fx: f64,
    /// Focal length y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

impl CameraSpec {
    /// The intrinsics of the preset (or the custom values).
    pub fn intrinsics(&self) -> Intrinsics {
        match self.preset {
            CameraPreset::Realsense => Intrinsics {
                width: 640,
                height: 480,
                fx: 615.0,
                fy: 615.0,
                cx: 319.5,
                cy: 239.5,
            },
            CameraPreset::PhoxiM => Intrinsics {
                width: 1032,
                height: 772,
                fx: 1100.0,
                fy: 1100.0,
                cx: 515.5,
                cy: 385.5,
            },
            CameraPreset::Custom => Intrinsics {
                width: self.width,
                height: self.height,
                fx: self.fx_px,
                fy: self.fy_px,
                cx: self.cx_px,
                cy: self.cy_px,
            },
        }
    }
}

impl LabelSpec {
    /// The collision rule, written once (the labeller and `validate` both apply it): the
    /// deepest penetration into other objects or the table along the execution, and the
    /// pregrasp's clearance, m.
    pub fn collides(&self, deepest_penetration_m: f64, pregrasp_clearance_m: f64) -> bool {
        deepest_penetration_m > self.penetration_threshold_m || pregrasp_clearance_m < self.clearance_m
    }

    /// The cheap checks of a positive, before the lift: Q1 ≥ 0.5, valid at object level, every
    /// trial along the scene's gravity passed, and no neighbour touches the grasped instance from
    /// above `max_neighbour_contact_up` (NaN: none touches). A grasp that also does not collide
    /// is executed and lifted in the pile.
    pub fn lift_candidate(
        &self,
        q1: f64,
        valid: bool,
        holds_against_gravity: bool,
        neighbour_contact_up: f64,
    ) -> bool {
        q1 >= 0.5
            && valid
            && holds_against_gravity
            && (neighbour_contact_up.is_nan() || neighbour_contact_up < self.max_neighbour_contact_up)
    }

    /// The class rule: 0 collides; 2 positive: a lift candidate ([`Self::lift_candidate`]) that
    /// was executed and lifted in the pile with success ([`LiftSpec::success`]); 1 negative: any
    /// other grasp.
    #[allow(clippy::too_many_arguments)]
    pub fn class(
        &self,
        collides: bool,
        q1: f64,
        valid: bool,
        holds_against_gravity: bool,
        neighbour_contact_up: f64,
        lift_success: bool,
    ) -> u8 {
        if collides {
            0
        } else if self.lift_candidate(q1, valid, holds_against_gravity, neighbour_contact_up) && lift_success
        {
            2
        } else {
            1
        }
    }

    /// Whether the object-level Q1 trials that push the object the way the scene's gravity does
    /// all passed: every trial of [`crate::quality::DIRECTIONS`] (object frame) within
    /// `gravity_trials_within_rad` of gravity, `scene_from_object⁻¹ · (0, 0, −1)`. Q1 ≥ 0.5 needs
    /// only three of the six; in a pile the load that matters is gravity.
    pub fn holds_against_gravity(
        &self,
        scene_from_object: &crate::math::Pose,
        q1_passed: &[bool; 6],
    ) -> bool {
        let down = scene_from_object.inverse_transform_vector(&-crate::math::V3::z());
        let cos = self.gravity_trials_within_rad.cos_p();
        crate::quality::DIRECTIONS
            .iter()
            .zip(q1_passed)
            .all(|(d, &ok)| ok || crate::math::V3::from(*d).dot(&down) < cos)
    }

    /// The crop cylinder of a hand.
    pub fn crop_for(&self, hand: &str) -> CropSpec {
        self.crop.get(hand).copied().unwrap_or(self.default_crop)
    }
}

/// Range checks that name the file and the key (also used by `farm::spec` for `[grasps]` and
/// `[output]`).
pub(crate) struct Check<'a> {
    pub(crate) file: &'a Path,
}

impl Check<'_> {
    pub(crate) fn err(&self, key: &str, message: String) -> SpecError {
        SpecError {
            file: self.file.to_path_buf(),
            key: key.into(),
            message,
        }
    }
    /// `lo <(=) v <(=) hi`
    pub(crate) fn range(&self, key: &str, v: f64, lo: f64, lo_open: bool, hi: f64) -> Result<(), SpecError> {
        let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
        if ok {
            Ok(())
        } else {
            Err(self.err(
                key,
                format!(
                    "{v} is out of range {}{lo}, {hi}]",
                    if lo_open { "(" } else { "[" }
                ),
            ))
        }
    }
    pub(crate) fn pair(&self, key: &str, v: [f64; 2], lo: f64, hi: f64) -> Result<(), SpecError> {
        self.range(&format!("{key}[0]"), v[0], lo, false, hi)?;
        self.range(&format!("{key}[1]"), v[1], lo, false, hi)?;
        if v[0] > v[1] {
            return Err(self.err(
                key,
                format!("[min, max] must have min ≤ max, got [{}, {}]", v[0], v[1]),
            ));
        }
        Ok(())
    }
    pub(crate) fn count(&self, key: &str, v: u64, lo: u64, hi: u64) -> Result<(), SpecError> {
        if v < lo || v > hi {
            return Err(self.err(key, format!("{v} is out of range [{lo}, {hi}]")));
        }
        Ok(())
    }
}

impl SceneSpec {
    /// Check every value against its range.
    pub fn validate(&self, file: &Path) -> Result<(), SpecError> {
        let c = Check { file };
        c.count("scenes", self.scenes, 0, 100_000_000)?;
        c.range("table.size_m[0]", self.table.size_m[0], 0.1, false, 10.0)?;
        c.range("table.size_m[1]", self.table.size_m[1], 0.1, false, 10.0)?;
        c.range("table.thickness_m", self.table.thickness_m, 0.0, true, 1.0)?;
        c.range("table.height_m", self.table.height_m, 0.0, false, 3.0)?;
        c.count("objects.count_min", self.objects.count_min.into(), 1, 64)?;
        c.count(
            "objects.count_max",
            self.objects.count_max.into(),
            self.objects.count_min.into(),
            64,
        )?;
        for (k, w) in &self.objects.weights {
            c.range(&format!("objects.weights.{k}"), *w, 0.0, false, 1e9)?;
        }
        c.range(
            "spawn.half_extent_m[0]",
            self.spawn.half_extent_m[0],
            0.0,
            false,
            self.table.size_m[0] / 2.0,
        )?;
        c.range(
            "spawn.half_extent_m[1]",
            self.spawn.half_extent_m[1],
            0.0,
            false,
            self.table.size_m[1] / 2.0,
        )?;
        c.pair("spawn.drop_height_m", self.spawn.drop_height_m, 0.0, 2.0)?;
        c.count("spawn.max_tries", self.spawn.max_tries.into(), 1, 100_000)?;
        c.count(
            "spawn.max_replacements",
            self.spawn.max_replacements.into(),
            0,
            100_000,
        )?;
        c.count("spawn.respawns", self.spawn.respawns.into(), 0, 1000)?;
        c.range("physics.dt_s", self.physics.dt_s, 0.0, true, 0.05)?;
        c.range("physics.friction", self.physics.friction, 0.0, false, 10.0)?;
        c.range("physics.restitution", self.physics.restitution, 0.0, false, 1.0)?;
        c.range(
            "physics.density_kg_m3",
            self.physics.density_kg_m3,
            0.0,
            true,
            1e5,
        )?;
        c.range(
            "physics.gravity_m_s2",
            self.physics.gravity_m_s2,
            0.0,
            true,
            100.0,
        )?;
        c.range(
            "physics.linear_damping",
            self.physics.linear_damping,
            0.0,
            false,
            100.0,
        )?;
        c.range(
            "physics.angular_damping",
            self.physics.angular_damping,
            0.0,
            false,
            100.0,
        )?;
        c.range(
            "physics.contact_stiffness_hz",
            self.physics.contact_stiffness_hz,
            0.0,
            true,
            1e4,
        )?;
        c.range(
            "settle.linear_speed_m_s",
            self.settle.linear_speed_m_s,
            0.0,
            true,
            10.0,
        )?;
        c.range(
            "settle.angular_speed_rad_s",
            self.settle.angular_speed_rad_s,
            0.0,
            true,
            100.0,
        )?;
        c.count("settle.quiet_steps", self.settle.quiet_steps.into(), 1, 10_000)?;
        c.count("settle.max_steps", self.settle.max_steps.into(), 1, 1_000_000)?;
        c.range("settle.rest_s", self.settle.rest_s, 0.0, false, 100.0)?;
        c.range(
            "settle.rest_max_drift_m",
            self.settle.rest_max_drift_m,
            0.0,
            true,
            1.0,
        )?;
        c.range(
            "settle.rest_max_drift_rad",
            self.settle.rest_max_drift_rad,
            0.0,
            true,
            std::f64::consts::PI,
        )?;
        c.range(
            "settle.rest_max_penetration_m",
            self.settle.rest_max_penetration_m,
            0.0,
            true,
            1.0,
        )?;
        c.count("settle.rest_retries", self.settle.rest_retries.into(), 0, 1000)?;
        let lf = &self.lift;
        for (k, n) in lf.sample_per_class.iter().enumerate() {
            c.count(&format!("lift.sample_per_class[{k}]"), (*n).into(), 0, 100_000)?;
        }
        c.range("lift.object_mass_kg", lf.object_mass_kg, 0.0, false, 100.0)?;
        c.range("lift.height_m", lf.height_m, 0.0, true, 2.0)?;
        c.range("lift.lift_time_s", lf.lift_time_s, 0.0, true, 60.0)?;
        c.range("lift.hold_time_s", lf.hold_time_s, 0.0, false, 60.0)?;
        c.range("lift.min_rise_m", lf.min_rise_m, 0.0, false, lf.height_m)?;
        c.range("lift.max_carry_error_m", lf.max_carry_error_m, 0.0, true, 1.0)?;
        c.range(
            "lift.max_other_displacement_m",
            lf.max_other_displacement_m,
            0.0,
            true,
            1.0,
        )?;
        c.count("lift.pgs_iterations", lf.pgs_iterations as u64, 1, 100)?;
        c.count("lift.solver_substeps", lf.solver_substeps as u64, 1, 100)?;
        c.count("lift.rest_window_steps", lf.rest_window_steps as u64, 0, 100_000)?;
        c.range("lift.rest_tolerance_m", lf.rest_tolerance_m, 0.0, false, 0.1)?;
        let cam = &self.camera;
        if cam.preset == CameraPreset::Custom {
            c.count("camera.width", cam.width.into(), 1, 8192)?;
            c.count("camera.height", cam.height.into(), 1, 8192)?;
            c.range("camera.fx_px", cam.fx_px, 0.0, true, 1e5)?;
            c.range("camera.fy_px", cam.fy_px, 0.0, true, 1e5)?;
            c.range("camera.cx_px", cam.cx_px, 0.0, false, cam.width as f64)?;
            c.range("camera.cy_px", cam.cy_px, 0.0, false, cam.height as f64)?;
        }
        c.count("camera.views", cam.views.into(), 1, 256)?;
        c.pair("camera.distance_m", cam.distance_m, 0.05, 10.0)?;
        c.pair("camera.elevation_deg", cam.elevation_deg, 1.0, 90.0)?;
        c.pair("camera.azimuth_deg", cam.azimuth_deg, -360.0, 360.0)?;
        c.range("camera.look_at_jitter_m", cam.look_at_jitter_m, 0.0, false, 1.0)?;
        c.pair("camera.clip_m", cam.clip_m, 0.001, 100.0)?;
        c.range("camera.depth_noise_m", cam.depth_noise_m, 0.0, false, 0.1)?;
        c.count("camera.points", cam.points.into(), 1, 10_000_000)?;
        let l = &self.labels;
        c.range(
            "labels.penetration_threshold_m",
            l.penetration_threshold_m,
            0.0,
            false,
            0.1,
        )?;
        c.range("labels.clearance_m", l.clearance_m, 0.0, false, 0.1)?;
        c.count("labels.approach_configs", l.approach_configs as u64, 1, 1000)?;
        c.range(
            "labels.gravity_trials_within_rad",
            l.gravity_trials_within_rad,
            0.0,
            false,
            std::f64::consts::PI,
        )?;
        c.range("labels.contact_margin_m", l.contact_margin_m, 0.0, false, 0.1)?;
        c.range(
            "labels.max_neighbour_contact_up",
            l.max_neighbour_contact_up,
            -1.0,
            false,
            2.0,
        )?;
        c.range(
            "labels.clearance_cap_m",
            l.clearance_cap_m,
            l.clearance_m,
            true,
            1.0,
        )?;
        for (name, crop) in
            l.crop
                .iter()
                .map(|(k, v)| (format!("labels.crop.{k}"), v))
                .chain(std::iter::once((
                    "labels.default_crop".to_string(),
                    &l.default_crop,
                )))
        {
            c.range(&format!("{name}.radius_m"), crop.radius_m, 0.0, true, 2.0)?;
            c.range(&format!("{name}.height_m"), crop.height_m, 0.0, true, 2.0)?;
            c.range(&format!("{name}.start_m"), crop.start_m, -2.0, false, 2.0)?;
        }
        Ok(())
    }
}
