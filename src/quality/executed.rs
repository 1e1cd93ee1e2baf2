//! Q1 v2: the grasp **executed** by a force-limited articulated hand (rapier multibody, f64).
//! (Over 600 lines: the hand's world, the execution's schedule and the trials share the
//! multibody handles and the settings of one protocol.)
//!
//! # Protocol (documented in `docs/Q1.md`)
//! The world frame is the object frame; gravity is off.
//! - The object is a free dynamic body made of its convex parts, `object_mass_kg` (default
//!   0.1 kg, DexGraspBench's; 0 takes the mass from the object's density).
//! - The hand is one rapier multibody: the wrist (the URDF's root link) is its free root, welded
//!   by a fixed joint to a kinematic body that the execution moves (DexGraspBench's mocap weld);
//!   every other link a dynamic link with the URDF's mass and inertia, joined to its parent by
//!   the URDF joint (revolute, prismatic or fixed) with the URDF's limits, a joint damping and an
//!   armature. Every movable joint has a position motor of finite stiffness whose torque (force
//!   for a prismatic joint) is capped at the URDF's `effort` (the hand's `default_effort` where
//!   the URDF gives none). A mimic joint has a motor of its own that follows its master's target.
//!   Hand links do not collide with each other here: a grasp whose links overlap is not valid
//!   anyway (`self_penetration_m`, [`crate::hand::SelfCollision`]).
//! - **Rejection**: a pregrasp whose hand already penetrates the object, or overlaps itself, by
//!   more than `max_pregrasp_penetration_m` (default 1 mm, exact distances of the collision
//!   shapes) is not executed.
//! - **Execution**: from the pregrasp (wrist pose and joints), the wrist moves to the grasp pose
//!   while the joint targets go from `pregrasp_q` to `q` (`targets_per_phase` targets, each held
//!   `steps_per_target` steps; the wrist moves smoothly, one step at a time); then, the wrist
//!   still, the joint targets go from `q` to `squeeze_q` the same way.
//! - **Trials**: from a copy of the squeezed world, a force of `acceleration_m_s2` × the object's
//!   mass acts on the object along each of ±x, ±y, ±z for `trial_time_s`, the motors holding the
//!   squeeze targets.
//! - A trial passes when at **every step** from the moment the hand started to move (the
//!   execution included) the object stays within `max_displacement_m` and `max_rotation_rad` of
//!   its pose before the hand moved. An execution that already moved it more fails all six.
//!
//! A trial whose object has come to rest stops early: when over a window of `rest_window_steps`
//! the object moved at most `rest_tolerance_m`, and moving on at that pace for the rest of the
//! trial would keep it within the thresholds, it passes there.
//!
//! Q1 is the fraction of the six trials passed. With `stop_when_decided`, the trials stop once
//! four have failed (Q1 ≥ 0.5 can no longer be reached); the result says how many ran.
//! Everything is deterministic: one fresh world per grasp, the trials from bit-exact copies.

use rapier3d_f64::glamx::DMat3;
use rapier3d_f64::parry::shape::SharedShape;
use rapier3d_f64::prelude as rp;

use crate::hand::{HandModel, JointKind, SelfCollision, parry_shape};
use crate::math::{Pose, UnitQuaternion, V3, pose_lerp, to_glam, to_parry_pose};
use crate::quality::protocol::{DIRECTIONS, Q1Result, Q1Settings, copy_world, rotation_angle};

/// One grasp as a robot executes it: pregrasp, grasp, squeeze; the one executed-grasp type of
/// Q1 v2 ([`crate::quality::Q1Model::q1`]) and the lift in a pile (`scene::lift`).
///
/// Poses are `world_from_wrist` (m) in the fixed frame of the world the grasp is executed in:
/// the object frame for Q1 v2 (the object starts at the origin; the grasp's
/// `object_from_wrist`), the scene frame for the lift (the grasp's `scene_from_wrist`, the
/// object at its settled pose). Joints are the actuated joints (rad or m).
#[derive(Clone, Copy, Debug)]
pub struct ExecutedGrasp<'a> {
    /// Wrist pose before the approach, world frame.
    pub pregrasp_world_from_wrist: &'a Pose,
    /// Joints before the approach.
    pub pregrasp_q: &'a [f64],
    /// Wrist pose of the grasp, world frame.
    pub world_from_wrist: &'a Pose,
    /// Joints of the grasp.
    pub q: &'a [f64],
    /// Joint targets of the squeeze.
    pub squeeze_q: &'a [f64],
}

/// A hand link as the executed world builds it.
struct LinkBody {
    /// `(link_from_shape, shape)` of its colliders.
    shapes: Vec<(rp::Pose, SharedShape)>,
    /// Mass properties in the link frame.
    mass: rp::MassProperties,
}

/// The parts of an executed world that stay the same for every grasp of one (object, hand).
pub struct ExecutionModel {
    links: Vec<LinkBody>,
    /// The hand's own collision pairs, for the pregrasp's rejection rule.
    self_collision: SelfCollision,
    /// Per joint (index into the tree's joints): its motor's torque or force cap.
    effort: Vec<f64>,
}

/// Collision groups: the hand's links meet the object, not each other.
fn hand_groups() -> rp::InteractionGroups {
    rp::InteractionGroups::new(
        rp::Group::GROUP_1,
        rp::Group::GROUP_2,
        rp::InteractionTestMode::And,
    )
}

fn object_groups() -> rp::InteractionGroups {
    rp::InteractionGroups::new(
        rp::Group::GROUP_2,
        rp::Group::GROUP_1,
        rp::InteractionTestMode::And,
    )
}

/// A rotation taking the x axis to `axis`.
fn x_to(axis: &V3) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&V3::x(), axis)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&V3::z_axis(), std::f64::consts::PI))
}

impl ExecutionModel {
    /// Prepare a hand for execution: its links' shapes and masses, its self-collision pairs and
    /// its motors' torque caps.
    pub fn new(hand: &HandModel, s: &Q1Settings) -> Self {
        let e = &s.execution;
        let links = hand
            .tree
            .links
            .iter()
            .map(|l| {
                let shapes: Vec<(rp::Pose, SharedShape)> = l
                    .colliders
                    .iter()
                    .filter_map(|c| parry_shape(c).map(|(p, sh)| (to_parry_pose(&p), sh)))
                    .collect();
                let mass_kg = if l.mass_kg > 0.0 {
                    l.mass_kg
                } else {
                    e.default_link_mass_kg
                };
                let i = &l.inertia_kg_m2;
                let mass = if l.mass_kg > 0.0 && i.trace() > 0.0 {
                    let m = DMat3::from_cols_array(&[
                        i[(0, 0)],
                        i[(1, 0)],
                        i[(2, 0)],
                        i[(0, 1)],
                        i[(1, 1)],
                        i[(2, 1)],
                        i[(0, 2)],
                        i[(1, 2)],
                        i[(2, 2)],
                    ]);
                    rp::MassProperties::with_inertia_matrix(to_glam(&l.com_link), mass_kg, m)
                } else {
                    // no inertia in the URDF: the colliders' shape at the link's mass, or a
                    // 1 cm ball where the link has no collider
                    let vol: f64 = shapes.iter().map(|(_, sh)| sh.mass_properties(1.0).mass()).sum();
                    if vol > 0.0 {
                        shapes
                            .iter()
                            .map(|(p, sh)| sh.mass_properties(mass_kg / vol).transform_by(p))
                            .fold(rp::MassProperties::default(), |a, b| a + b)
                    } else {
                        rp::MassProperties::from_ball(
                            mass_kg / (4.0 / 3.0 * std::f64::consts::PI * 1e-6),
                            0.01,
                        )
                    }
                };
                LinkBody { shapes, mass }
            })
            .collect();
        let effort = hand
            .tree
            .joints
            .iter()
            .map(|j| {
                let master = j.drive.map(|(a, _, _)| &hand.tree.joints[hand.tree.actuated[a]]);
                j.effort
                    .or(master.and_then(|m| m.effort))
                    .unwrap_or(hand.default_effort.unwrap_or(e.default_effort))
            })
            .collect();
        Self {
            links,
            self_collision: SelfCollision::new(hand),
            effort,
        }
    }

    /// Deepest penetration of the hand's shapes into the object (m, 0 when apart) at a wrist pose
    /// and link poses `wrist_from_link`.
    pub(crate) fn object_penetration_m(
        &self,
        object_shape: &SharedShape,
        object_from_wrist: &Pose,
        fk: &[Pose],
    ) -> f64 {
        let mut deepest = 0.0f64;
        for (lb, wl) in self.links.iter().zip(fk) {
            let link_pose = to_parry_pose(&(object_from_wrist * wl));
            for (p, sh) in &lb.shapes {
                if let Ok(Some(c)) = rapier3d_f64::parry::query::contact(
                    &rp::Pose::IDENTITY,
                    object_shape.as_ref(),
                    &(link_pose * *p),
                    sh.as_ref(),
                    0.0,
                ) {
                    deepest = deepest.max(-c.dist);
                }
            }
        }
        deepest
    }
}

/// A force-limited hand inserted into a rapier world: the handles the execution drives.
pub(crate) struct HandInWorld {
    /// The kinematic body the wrist is welded to (MuJoCo's mocap body).
    pub(crate) mocap: rp::RigidBodyHandle,
    /// Per movable joint: (tree joint index, multibody joint handle, its position at the start
    /// (the joint's zero in rapier), the motor's axis).
    motors: Vec<(usize, rp::MultibodyJointHandle, f64, rp::JointAxis)>,
}

impl HandInWorld {
    /// Move the wrist to `world_from_wrist` by the end of the next step.
    pub(crate) fn move_wrist(&self, world: &mut rp::PhysicsWorld, world_from_wrist: &Pose) {
        world.bodies[self.mocap].set_next_kinematic_position(to_parry_pose(world_from_wrist));
    }
}

/// A world built for one grasp, and the handles the execution drives.
struct World {
    world: rp::PhysicsWorld,
    object: rp::RigidBodyHandle,
    hand: HandInWorld,
}

/// The object's displacement (m) and rotation (rad) from the identity pose (its pose before the
/// hand moved).
fn object_motion(world: &rp::PhysicsWorld, object: rp::RigidBodyHandle) -> (f64, f64) {
    let p = world.bodies[object].position();
    (p.translation.length(), rotation_angle(&p.rotation))
}

/// The executed Q1 of one grasp (see the module's protocol).
pub(crate) fn executed_q1(
    model: &ExecutionModel,
    object_shape: &SharedShape,
    object_mass: &rp::MassProperties,
    hand: &HandModel,
    s: &Q1Settings,
    g: &ExecutedGrasp,
) -> Q1Result {
    let e = &s.execution;
    // DexGraspBench's rejection (at its own 1 cm, or ours): a pregrasp that already penetrates
    // the object or the hand itself by more than max_pregrasp_penetration_m is not executed (all
    // six trials fail)
    let fk_pre = hand.forward(g.pregrasp_q);
    if model.object_penetration_m(object_shape, g.pregrasp_world_from_wrist, &fk_pre)
        > e.max_pregrasp_penetration_m
        || model.self_collision.deepest_overlap_m(&fk_pre) > e.max_pregrasp_penetration_m
    {
        return Q1Result {
            q1: 0.0,
            passed: [false; 6],
            displacement_m: [f64::NAN; 6],
            rotation_rad: [f64::NAN; 6],
            execution_displacement_m: 0.0,
            execution_rotation_rad: 0.0,
            trials_run: 0,
        };
    }
    let mut w = build(model, object_shape, object_mass, hand, s, g);
    let (mut max_d, mut max_r) = (0.0f64, 0.0f64);
    let too_far = |d: f64, r: f64| !(d < s.max_displacement_m && r < s.max_rotation_rad);
    let object = w.object;
    let ran = drive_execution(&mut w.world, &w.hand, hand, s, g, |world| {
        let (d, r) = object_motion(world, object);
        (max_d, max_r) = (max_d.max(d), max_r.max(r));
        !too_far(d, r)
    });
    // a trial that does not run keeps NaN; with a failed execution (moved too far, or diverged),
    // every trial reads its motion
    let failed_execution = !ran || too_far(max_d, max_r);
    let unrun = if failed_execution {
        (max_d, max_r)
    } else {
        (f64::NAN, f64::NAN)
    };
    let mut r = Q1Result {
        q1: 0.0,
        passed: [false; 6],
        displacement_m: [unrun.0; 6],
        rotation_rad: [unrun.1; 6],
        execution_displacement_m: max_d,
        execution_rotation_rad: max_r,
        trials_run: 0,
    };
    if failed_execution {
        return r;
    }
    let n_tr = (s.trial_time_s / s.dt_s).round().max(1.0) as usize;
    let mass = object_mass.mass();
    let mut failed = 0;
    for (i, d) in DIRECTIONS.iter().enumerate() {
        if e.stop_when_decided && failed >= 4 {
            break;
        }
        let mut tw = copy_world(&w.world);
        let f = V3::from(*d) * (s.acceleration_m_s2 * mass);
        tw.bodies[w.object].add_force(to_glam(&f.into()), true);
        let (mut td, mut trr) = (max_d, max_r);
        let window = e.rest_window_steps;
        let mut window_start = *tw.bodies[w.object].position();
        let mut diverged = false;
        for step in 1..=n_tr {
            tw.step();
            if !world_is_sane(&tw) {
                diverged = true;
                break;
            }
            let (dd, rr) = object_motion(&tw, w.object);
            (td, trr) = (td.max(dd), trr.max(rr));
            if too_far(dd, rr) {
                break;
            }
            // at rest: over the last window the object moved so little that, moving on at that
            // pace for the rest of the trial, it would still pass
            if window > 0 && step % window == 0 && step < n_tr {
                let now = *tw.bodies[w.object].position();
                let moved = (now.translation - window_start.translation).length();
                let turned = rotation_angle(&(window_start.rotation.inverse() * now.rotation));
                let windows_left = (n_tr - step) as f64 / window as f64;
                if moved <= e.rest_tolerance_m
                    && !too_far(td + moved * windows_left, trr + turned * windows_left)
                {
                    break;
                }
                window_start = now;
            }
        }
        r.trials_run += 1;
        r.displacement_m[i] = td;
        r.rotation_rad[i] = trr;
        r.passed[i] = !diverged && !too_far(td, trr);
        failed += usize::from(!r.passed[i]);
    }
    r.q1 = r.passed.iter().filter(|&&p| p).count() as f64 / 6.0;
    r
}

/// The fastest a body may move before a simulation counts as diverged, m/s: a hand link or an
/// object at 100 m/s is not physics but a solver blowing up (seen in the lift of a collision
/// grasp, where the welded wrist drives links into the fixed table: 3 m/s of chatter, then
/// 6e2, 5e4 and 6e29 m/s over three steps, then NaN inside the next step, which rapier's motor
/// clamp panics on).
pub(crate) const DIVERGED_SPEED_M_S: f64 = 100.0;

/// The fastest a body may turn, rad/s (as [`DIVERGED_SPEED_M_S`]: a 2 cm link at 10⁴ rad/s
/// moves its tip at 200 m/s).
pub(crate) const DIVERGED_TURN_RAD_S: f64 = 1.0e4;

/// Whether `world` still holds physics: every body has a finite pose and moves slower than
/// [`DIVERGED_SPEED_M_S`] and [`DIVERGED_TURN_RAD_S`]. A simulation that diverges grows its
/// velocities by orders of magnitude per step before it turns NaN (and rapier's next step
/// panics on a NaN joint coordinate); the executions, trials and lifts stop, as failed, at the
/// first step after which this is false.
pub(crate) fn world_is_sane(world: &rp::PhysicsWorld) -> bool {
    world.bodies.iter().all(|(_, b)| {
        let p = b.position();
        p.translation.is_finite()
            && p.rotation.is_finite()
            && b.linvel().length() < DIVERGED_SPEED_M_S
            && b.angvel().length() < DIVERGED_TURN_RAD_S
    })
}

/// Execute a grasp with a hand in `world` (its poses are `world_from_wrist` here, whatever the
/// world's frame): the wrist moves pregrasp → grasp one step at a time while the joint targets
/// step `pregrasp_q` → `q` (`targets_per_phase` targets × `steps_per_target` steps), then the
/// joint targets step `q` → `squeeze_q`, the wrist still. `after_step` runs after every step and
/// stops the execution by returning false. Returns whether it ran to the end (false also when the
/// simulation diverged, [`world_is_sane`]).
pub(crate) fn drive_execution(
    world: &mut rp::PhysicsWorld,
    h: &HandInWorld,
    hand: &HandModel,
    s: &Q1Settings,
    g: &ExecutedGrasp,
    mut after_step: impl FnMut(&rp::PhysicsWorld) -> bool,
) -> bool {
    let e = &s.execution;
    let full = |q: &[f64]| hand.tree.full_positions(q);
    let (q_pre, q_grasp, q_squeeze) = (full(g.pregrasp_q), full(g.q), full(g.squeeze_q));
    let n = e.targets_per_phase.max(1);
    let k = e.steps_per_target.max(1);
    for (phase, (from, to)) in [(&q_pre, &q_grasp), (&q_grasp, &q_squeeze)]
        .into_iter()
        .enumerate()
    {
        for t in 0..n {
            set_targets(world, h, s, from, to, (t + 1) as f64 / n as f64);
            for step in 0..k {
                if phase == 0 {
                    let b = (t * k + step + 1) as f64 / (n * k) as f64;
                    h.move_wrist(
                        world,
                        &pose_lerp(g.pregrasp_world_from_wrist, g.world_from_wrist, b),
                    );
                }
                world.step();
                if !world_is_sane(world) || !after_step(world) {
                    return false;
                }
            }
        }
    }
    true
}

/// Motor targets at fraction `a` of the way `from` → `to` (full joint positions).
pub(crate) fn set_targets(
    world: &mut rp::PhysicsWorld,
    h: &HandInWorld,
    s: &Q1Settings,
    from: &[f64],
    to: &[f64],
    a: f64,
) {
    let e = &s.execution;
    for &(j, jh, zero, axis) in &h.motors {
        let target = from[j] + (to[j] - from[j]) * a - zero;
        let stiffness = e.stiffness(axis == rp::JointAxis::LinX);
        if let Some((mb, link)) = world.multibody_joints.get_mut(jh)
            && let Some(l) = mb.link_mut(link)
        {
            l.joint
                .data
                .set_motor_position(axis, target, stiffness, e.motor_damping);
        }
    }
}

/// An empty world with the execution's integration settings (gravity off).
pub(crate) fn execution_world(s: &Q1Settings) -> rp::PhysicsWorld {
    let e = &s.execution;
    let mut world = rp::PhysicsWorld {
        gravity: rp::Vector::ZERO,
        ..Default::default()
    };
    let ip = &mut world.integration_parameters;
    ip.dt = s.dt_s;
    ip.normalized_allowed_linear_error = s.allowed_penetration_m;
    ip.normalized_prediction_distance = s.prediction_distance_m;
    // as in the kinematic protocol (sim_trial.rs): no contact reuse over centimetres, no merged
    // manifolds, and no CCD (nothing is fixed)
    ip.contact_recycling = false;
    ip.contact_clustering = false;
    ip.max_ccd_substeps = 0;
    // the multibody's mass matrix is rebuilt at every solver substep (half the cost of a step):
    // the substeps are a setting (docs/Q1.md)
    ip.num_solver_iterations = e.solver_substeps.max(1);
    ip.num_internal_pgs_iterations = e.pgs_iterations.max(1);
    world
}

/// The world at the pregrasp: object at the origin, hand multibody at the pregrasp pose with its
/// joints at `pregrasp_q` (each joint's rapier zero is its pregrasp position).
fn build(
    model: &ExecutionModel,
    object_shape: &SharedShape,
    object_mass: &rp::MassProperties,
    hand: &HandModel,
    s: &Q1Settings,
    g: &ExecutedGrasp,
) -> World {
    let mut world = execution_world(s);
    let object = world.insert_body(rp::RigidBodyBuilder::dynamic().can_sleep(false));
    world.insert_collider(
        rp::ColliderBuilder::new(object_shape.clone())
            .mass_properties(*object_mass)
            .friction(s.friction)
            .collision_groups(object_groups()),
        Some(object),
    );
    let h = model.insert_hand(
        &mut world,
        hand,
        s,
        g.pregrasp_world_from_wrist,
        g.pregrasp_q,
        hand_groups(),
    );
    World {
        world,
        object,
        hand: h,
    }
}

impl ExecutionModel {
    /// Insert the hand into `world`: its multibody at `world_from_wrist` with the actuated
    /// joints at `q` (each joint's rapier zero is its position there), its colliders in
    /// `groups`, its root welded to a new kinematic mocap body.
    pub(crate) fn insert_hand(
        &self,
        world: &mut rp::PhysicsWorld,
        hand: &HandModel,
        s: &Q1Settings,
        world_from_wrist: &Pose,
        q: &[f64],
        groups: rp::InteractionGroups,
    ) -> HandInWorld {
        let e = &s.execution;
        let q_pre = hand.tree.full_positions(q);
        let fk = hand.forward(q);
        let bodies: Vec<rp::RigidBodyHandle> = self
            .links
            .iter()
            .enumerate()
            .map(|(i, lb)| {
                let pose = to_parry_pose(&(world_from_wrist * fk[i]));
                let builder = rp::RigidBodyBuilder::dynamic().additional_mass_properties(lb.mass);
                let b = world.insert_body(builder.pose(pose).can_sleep(false));
                for (p, sh) in &lb.shapes {
                    world.insert_collider(
                        rp::ColliderBuilder::new(sh.clone())
                            .position(*p)
                            .density(0.0)
                            .friction(s.friction)
                            .collision_groups(groups),
                        Some(b),
                    );
                }
                b
            })
            .collect();
        let mut motors = Vec::new();
        for (ji, j) in hand.tree.joints.iter().enumerate() {
            let zero = q_pre[ji];
            let to_axis = x_to(&j.axis);
            let (mask, axis, motion) = match j.kind {
                JointKind::Fixed => (rp::JointAxesMask::LOCKED_FIXED_AXES, None, Pose::identity()),
                JointKind::Prismatic => (
                    rp::JointAxesMask::LOCKED_PRISMATIC_AXES,
                    Some(rp::JointAxis::LinX),
                    Pose::from_parts((j.axis.into_inner() * zero).into(), UnitQuaternion::identity()),
                ),
                JointKind::Revolute | JointKind::Continuous => (
                    rp::JointAxesMask::LOCKED_REVOLUTE_AXES,
                    Some(rp::JointAxis::AngX),
                    Pose::from_parts(Default::default(), UnitQuaternion::from_axis_angle(&j.axis, zero)),
                ),
            };
            let frame2 = Pose::from_parts(Default::default(), to_axis);
            let frame1 = j.parent_from_joint * motion * frame2;
            let mut b = rp::GenericJointBuilder::new(mask)
                .local_frame1(to_parry_pose(&frame1))
                .local_frame2(to_parry_pose(&frame2))
                .contacts_enabled(false);
            if let Some(ax) = axis {
                if j.kind != JointKind::Continuous {
                    b = b.limits(ax, [j.lower - zero, j.upper - zero]);
                }
                let stiffness = e.stiffness(ax == rp::JointAxis::LinX);
                b = b
                    .motor_model(ax, rp::MotorModel::ForceBased)
                    .motor_position(ax, 0.0, stiffness, e.motor_damping)
                    .motor_max_force(ax, self.effort[ji]);
            }
            let h = world
                .insert_multibody_joint(bodies[j.parent], bodies[j.child], b)
                .expect("a URDF tree has no cycles");
            if let Some(ax) = axis {
                motors.push((ji, h, zero, ax));
            }
        }
        // the wrist (the multibody's free root) is welded to a kinematic body that the execution
        // moves, as DexGraspBench welds it to a mocap body: a kinematic body has the velocity of its
        // motion, so the hand pushes what it meets, and a multibody root would not keep a kinematic
        // target (it reads its root's pose at the start of each step)
        let mocap = world.insert_body(
            rp::RigidBodyBuilder::kinematic_position_based().pose(to_parry_pose(world_from_wrist)),
        );
        world.insert_impulse_joint(
            mocap,
            bodies[0],
            rp::FixedJointBuilder::new().contacts_enabled(false),
        );
        // the per-DoF armature and damping apply to the joints, not to the free root's six DoFs
        // (the multibody is that of any link: the last one's; none for a hand without joints)
        let root = bodies
            .last()
            .and_then(|b| world.multibody_joints.rigid_body_link(*b))
            .map(|l| l.multibody);
        if let Some(mi) = root {
            let mb = world.multibody_joints.get_multibody_mut(mi).expect("multibody");
            mb.forward_kinematics(&world.bodies, true);
            let root_dofs = mb
                .root()
                .joint()
                .data
                .locked_axes
                .complement()
                .bits()
                .count_ones() as usize;
            mb.armature_mut().fill(e.armature_kg_m2);
            mb.damping_mut().fill(e.joint_damping);
            for k in 0..root_dofs.min(mb.ndofs()) {
                mb.armature_mut()[k] = 0.0;
                mb.damping_mut()[k] = 0.0;
            }
        }
        HandInWorld { mocap, motors }
    }
}
