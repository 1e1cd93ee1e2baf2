//! What both Q1 protocols share, below both (issue #47: `executed` and `sim_trial` used each
//! other): which protocol, its settings ([`Q1Settings`], [`ExecutionSettings`]), the six trial
//! directions, the result of the trials, and the copy of a world a trial continues from. The
//! protocols themselves are in [`crate::quality::sim_trial`] (the kinematic one and the model
//! that dispatches) and [`crate::quality::executed`] (Q1 v2); `docs/Q1.md` describes them.

use rapier3d_f64::prelude as rp;
use serde::{Deserialize, Serialize};

use crate::assets::object_db::PreparedObject;
use crate::math::Portable as _;

/// Which protocol Q1 follows (see the module's documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Q1Protocol {
    /// Q1 v2: pregrasp → grasp → squeeze by a force-limited articulated hand, then the trials.
    Executed,
    /// The first protocol: kinematic links from the grasp to the squeeze, then the trials.
    Kinematic,
}

/// The hand's drives and the execution's schedule (protocol `executed`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExecutionSettings {
    /// Position-motor stiffness of a revolute joint, N m/rad (default: 5, DexGraspBench's `kp`).
    pub stiffness_nm_per_rad: f64,
    /// Position-motor stiffness of a prismatic joint, N/m (default: 500).
    pub stiffness_n_per_m: f64,
    /// The motor's own damping, N m s/rad (default: 0: a position actuator, as MuJoCo's).
    pub motor_damping: f64,
    /// Joint damping, N m s/rad (N s/m prismatic) (default: 0.1, the cross-check's).
    pub joint_damping: f64,
    /// Armature (reflected rotor inertia) per joint, kg m² (default: 0.001, the cross-check's).
    pub armature_kg_m2: f64,
    /// Torque cap of a joint whose URDF gives no `effort` and whose sidecar no `default_effort`,
    /// N m (N prismatic) (default: 1).
    pub default_effort: f64,
    /// Object mass, kg; 0 takes it from the object's density (default: 0.1, DexGraspBench's).
    pub object_mass_kg: f64,
    /// Mass of a link whose URDF gives none, kg (default: 0.01).
    pub default_link_mass_kg: f64,
    /// Interpolated targets per phase (approach, squeeze) (default: 10).
    pub targets_per_phase: usize,
    /// Steps each target is held (default: 10).
    pub steps_per_target: usize,
    /// A pregrasp whose hand penetrates the object, or overlaps itself, by more than this is not
    /// executed and fails every trial, m (default: 0.001, the approach's own rule; DexGraspBench
    /// rejects at 1 cm, but an overlap that rapier pushes out gently MuJoCo's soft contacts turn
    /// into a kick of about 1 m/s: `docs/Q1.md`).
    pub max_pregrasp_penetration_m: f64,
    /// rapier's solver substeps per step (default: 4, rapier's own). A multibody's mass matrix
    /// is rebuilt at every substep: 1 substep with 4 Gauss–Seidel iterations makes the grasp
    /// stage 1.7× faster and changed 11 of 624 labels Q1 ≥ 0.5, but agreed less with MuJoCo
    /// (`docs/Q1.md`).
    pub solver_substeps: usize,
    /// Gauss–Seidel iterations per substep (default: 1, rapier's own).
    pub pgs_iterations: usize,
    /// A trial is checked for rest every this many steps (default: 25, 0.1 s; 0: never). 50
    /// steps (the earlier default) end a passing trial after 100 steps in most cases, 25 after
    /// 50: on 1248 trials of 208 built-in grasps, 2 trials pass at rest that a whole trial fails
    /// (1 with 50), no label `valid` changes, and Q1 costs half (`docs/bench.md`, session 30).
    pub rest_window_steps: usize,
    /// At rest: the object moved at most this over the last window, m (default: 1e-4), and
    /// moving on at that pace for the rest of the trial keeps it within the thresholds.
    pub rest_tolerance_m: f64,
    /// Stop a grasp's trials once four have failed (Q1 ≥ 0.5 out of reach); the result's
    /// `trials_run` says how many ran (default: true).
    pub stop_when_decided: bool,
}

impl ExecutionSettings {
    /// The position motor's stiffness of a prismatic (N/m) or revolute (N m/rad) joint.
    pub fn stiffness(&self, prismatic: bool) -> f64 {
        if prismatic {
            self.stiffness_n_per_m
        } else {
            self.stiffness_nm_per_rad
        }
    }
}

/// The angle of a rotation, rad (0..π).
pub(crate) fn rotation_angle(q: &rp::Rotation) -> f64 {
    2.0 * q.w.abs().min(1.0).acos_p()
}

impl Default for ExecutionSettings {
    fn default() -> Self {
        Self {
            stiffness_nm_per_rad: 5.0,
            stiffness_n_per_m: 500.0,
            motor_damping: 0.0,
            joint_damping: 0.1,
            armature_kg_m2: 0.001,
            default_effort: 1.0,
            object_mass_kg: 0.1,
            default_link_mass_kg: 0.01,
            targets_per_phase: 10,
            steps_per_target: 10,
            max_pregrasp_penetration_m: 0.001,
            solver_substeps: 4,
            pgs_iterations: 1,
            rest_window_steps: 25,
            rest_tolerance_m: 1e-4,
            stop_when_decided: true,
        }
    }
}

/// Settings of the Q1 trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Q1Settings {
    /// The protocol (default: `executed`).
    pub protocol: Q1Protocol,
    /// The executed protocol's drives and schedule.
    pub execution: ExecutionSettings,
    /// Time step, s (default: 0.004, DexGraspBench's; kinematic: `1/120`).
    pub dt_s: f64,
    /// Squeeze duration of the kinematic protocol, s (default: `0.2`).
    pub squeeze_time_s: f64,
    /// Duration of each trial's external acceleration, s (default: 2; kinematic: `0.5`).
    pub trial_time_s: f64,
    /// External acceleration, m/s² (default: 10; kinematic: `9.81`).
    pub acceleration_m_s2: f64,
    /// Friction coefficient of object and hand (default: 0.6; kinematic: `1.0`).
    pub friction: f64,
    /// Object density, kg/m³ (default: `500`; the executed protocol uses it only with
    /// `execution.object_mass_kg` 0).
    pub density_kg_m3: f64,
    /// Penetration the contact solver leaves uncorrected, m (default: `1e-4`; rapier's default
    /// is 5 mm at metre scale, which lets a millimetre squeeze exert no force at all).
    pub allowed_penetration_m: f64,
    /// Contact prediction distance, m (default: `0.002`).
    pub prediction_distance_m: f64,
    /// A trial fails when the object moves more than this, m (default: `0.02`).
    pub max_displacement_m: f64,
    /// A trial fails when the object turns more than this, rad (default: 15°).
    pub max_rotation_rad: f64,
}

impl Q1Settings {
    /// These settings with the density of a prepared object (its mass over its volume), as the
    /// trials of its grasps use.
    pub fn for_object(&self, obj: &PreparedObject) -> Self {
        Self {
            density_kg_m3: obj.mass.mass_kg / obj.mass.volume_m3.max(1e-12),
            ..*self
        }
    }
}

impl Q1Settings {
    /// The first, kinematic protocol with its own defaults (for comparison).
    pub fn kinematic() -> Self {
        Self {
            protocol: Q1Protocol::Kinematic,
            execution: ExecutionSettings::default(),
            dt_s: 1.0 / 120.0,
            squeeze_time_s: 0.2,
            trial_time_s: 0.5,
            acceleration_m_s2: 9.81,
            friction: 1.0,
            density_kg_m3: 500.0,
            allowed_penetration_m: 1e-4,
            prediction_distance_m: 0.002,
            max_displacement_m: 0.02,
            max_rotation_rad: 15f64.to_radians(),
        }
    }
}

impl Q1Settings {
    /// The defaults of a protocol: [`Q1Settings::default`] or [`Q1Settings::kinematic`].
    pub fn for_protocol(protocol: Q1Protocol) -> Self {
        match protocol {
            Q1Protocol::Executed => Self::default(),
            Q1Protocol::Kinematic => Self::kinematic(),
        }
    }
}

impl Default for Q1Settings {
    fn default() -> Self {
        Self {
            protocol: Q1Protocol::Executed,
            dt_s: 0.004,
            trial_time_s: 2.0,
            acceleration_m_s2: 10.0,
            friction: 0.6,
            ..Self::kinematic()
        }
    }
}

/// The six trial directions, object frame: +x, −x, +y, −y, +z, −z.
pub const DIRECTIONS: [[f64; 3]; 6] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
];

/// Outcome of the six trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Q1Result {
    /// Fraction of trials passed, 0..1.
    pub q1: f64,
    /// Pass/fail per direction (order of [`DIRECTIONS`]).
    pub passed: [bool; 6],
    /// Object displacement per trial, m: at the trial's end (kinematic protocol, from the pose
    /// after the squeeze), or the largest from the pose before the hand moved (executed; NaN for
    /// a trial that did not run).
    pub displacement_m: [f64; 6],
    /// Object rotation per trial, rad (measured as the displacement).
    pub rotation_rad: [f64; 6],
    /// Executed protocol: the object's largest displacement during pregrasp → grasp → squeeze,
    /// m, from its pose before the hand moved (0 for the kinematic protocol and a rejected
    /// pregrasp).
    pub execution_displacement_m: f64,
    /// Executed protocol: its largest rotation then, rad (0 for the kinematic protocol).
    pub execution_rotation_rad: f64,
    /// Trials that ran (6, or fewer where they stopped once Q1 ≥ 0.5 was out of reach, or 0
    /// where the pregrasp was rejected or the execution already moved the object too far).
    pub trials_run: u8,
}

/// A copy of a world's state: bodies, colliders, joints, islands, broad and narrow phase (with
/// the contacts and their warm-start impulses). The pipelines and the CCD solver hold only
/// workspace (rapier's own note), so fresh ones are given; the test
/// `q1_from_one_squeeze_equals_six_rebuilt_worlds` checks that a trial gives the same bits as in
/// the world it was copied from.
pub(crate) fn copy_world(w: &rp::PhysicsWorld) -> rp::PhysicsWorld {
    rp::PhysicsWorld {
        gravity: w.gravity,
        integration_parameters: w.integration_parameters,
        physics_pipeline: rp::PhysicsPipeline::new(),
        collision_pipeline: rp::CollisionPipeline::new(),
        islands: w.islands.clone(),
        broad_phase: w.broad_phase.clone(),
        narrow_phase: w.narrow_phase.clone(),
        bodies: w.bodies.clone(),
        colliders: w.colliders.clone(),
        impulse_joints: w.impulse_joints.clone(),
        multibody_joints: w.multibody_joints.clone(),
        soft_bodies: w.soft_bodies.clone(),
        ccd_solver: rp::CCDSolver::new(),
    }
}
