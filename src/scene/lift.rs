//! Grasp and lift in the settled scene (issue #29): a scene grasp executed in the pile itself.
//!
//! # Protocol (documented in `docs/LABELS.md`)
//! The world is the scene frame with gravity on (`physics.gravity_m_s2`): the table fixed, every
//! instance a dynamic body at its settled pose, made of its convex parts, with friction
//! `physics.friction` and no damping (the rest check's world, which stays put); the grasped
//! instance weighs `lift.object_mass_kg` (default 0.1 kg, as Q1 v2), the others keep the scene's
//! density. The hand is Q1 v2's articulated, force-limited hand
//! ([`crate::quality::executed`]: a rapier multibody welded to a kinematic mocap body, position
//! motors capped at the URDF's `effort`), its links colliding with the instances and the table
//! but not with each other, at Q1 v2's time step and solver substeps, with `lift.pgs_iterations`
//! (default 4) Gauss–Seidel iterations per substep: with Q1's one, friction lets a pinched cube
//! creep out while the wrist rises (measured: 3 cm behind after 0.6 s, then dropped; with 4 it
//! rides 6–7 mm below its squeezed place all the way).
//! 0. **rejection**, as Q1 v2's: a pregrasp whose hand already penetrates the table, the grasped
//!    instance or another instance by more than `execution.max_pregrasp_penetration_m` (1 mm,
//!    exact distances of the collision shapes) is not executed — a robot cannot start there, and
//!    a hand started inside the fixed table, its wrist welded in place, makes the solver diverge.
//!    A rejected lift fails with the values of a hand that passes through everything: rise 0,
//!    carry error `lift.height_m` (the instance stays where it was while the wrist rises),
//!    others 0;
//! 1. pregrasp → grasp → squeeze exactly as Q1 v2 executes it;
//! 2. the wrist rises `lift.height_m` (0.2 m) straight up in `lift.lift_time_s` (1 s), the motors
//!    holding the squeeze targets;
//! 3. the wrist holds still for `lift.hold_time_s` (1 s).
//!
//! **Success**: the grasped instance ends at least `lift.min_rise_m` (0.15 m) higher than it
//! started, within `lift.max_carry_error_m` (2 cm) of where the wrist would have carried it
//! rigidly from the end of the squeeze, and no other instance moved more than
//! `lift.max_other_displacement_m` (2 cm) from its settled pose at any step.
//!
//! The check stops at the first step at which another instance has moved too far (the lift has
//! failed whatever follows); the rise and carry error are then those of that step. It also stops
//! in the hold **at rest**, as Q1 v2's trials do: at the end of every window of
//! `lift.rest_window_steps` hold steps (default 25, 0.1 s; 0: never), when no instance moved more
//! than `lift.rest_tolerance_m` (1e-4 m) over the window, and moving on at that pace for the rest
//! of the hold could not change the verdict (the rule gives the same answer with the target's
//! rise and carry error pushed either way, and the others' displacement grown, by that pace times
//! the windows left). The rise and carry error are then those of that step.
//!
//! A scene lifts every lift candidate ([`crate::scene::LabelSpec::lift_candidate`]: class 2 is
//! a candidate whose lift held) and `lift.sample_per_class[c]` of its other grasps of class `c`
//! (chosen evenly in the scene's grasp order), each in a fresh world: deterministic, whatever
//! the thread count.

use rapier3d_f64::prelude as rp;
use serde::{Deserialize, Serialize};

use super::build::DropObject;
use super::spec::SceneSpec;
use crate::hand::HandModel;
use crate::math::{Pose, from_parry_pose, to_parry_pose};
use crate::quality::Q1Settings;
use crate::quality::executed::{
    ExecutedGrasp, ExecutionModel, drive_execution, execution_world, world_is_sane,
};

/// The lift check of one scene grasp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiftResult {
    /// Every condition of the protocol held.
    pub success: bool,
    /// The pregrasp already penetrated the table or an instance: not executed (the protocol's
    /// rejection; the values are then those of a hand that passes through everything).
    pub rejected: bool,
    /// How much higher the grasped instance ended, m (negative: lower).
    pub rise_m: f64,
    /// Distance of its final position from where the wrist would have carried it rigidly, m.
    pub carry_error_m: f64,
    /// The largest displacement of any other instance from its settled pose, over every step, m.
    pub other_displacement_m: f64,
    /// Steps simulated (execution, rise and hold; fewer when the lift stopped early, 0 when
    /// rejected).
    #[serde(default)]
    pub steps_run: u32,
}

/// Collision groups: the hand meets the scene (instances and table), not itself.
fn hand_groups() -> rp::InteractionGroups {
    rp::InteractionGroups::new(
        rp::Group::GROUP_1,
        rp::Group::GROUP_2,
        rp::InteractionTestMode::And,
    )
}

fn scene_groups() -> rp::InteractionGroups {
    rp::InteractionGroups::new(
        rp::Group::GROUP_2,
        rp::Group::GROUP_1 | rp::Group::GROUP_2,
        rp::InteractionTestMode::And,
    )
}

/// Lift grasp `g` of instance `target` in the scene `instances` (drop shapes and settled
/// `scene_from_object` poses); `g`'s world frame is the scene frame (its poses are
/// `scene_from_wrist`), with `hand` prepared for execution as `model` under `q1`'s
/// execution settings (see the module's protocol).
#[allow(clippy::too_many_arguments)]
pub fn lift(
    spec: &SceneSpec,
    instances: &[(&DropObject, Pose)],
    target: usize,
    hand: &HandModel,
    model: &ExecutionModel,
    q1: &Q1Settings,
    g: &ExecutedGrasp,
) -> LiftResult {
    let l = &spec.lift;
    let ph = &spec.physics;
    let [sx, sy] = spec.table.size_m;
    // the rejection: the hand at the pregrasp against the table and every instance
    let fk = hand.forward(g.pregrasp_q);
    let table_shape =
        rapier3d_f64::parry::shape::SharedShape::cuboid(sx / 2.0, sy / 2.0, spec.table.thickness_m / 2.0);
    let scene_from_table = Pose::translation(0.0, 0.0, -spec.table.thickness_m / 2.0);
    let penetration = |shape: &rapier3d_f64::parry::shape::SharedShape, scene_from_shape: &Pose| {
        model.object_penetration_m(
            shape,
            &(scene_from_shape.inverse() * g.pregrasp_world_from_wrist),
            &fk,
        )
    };
    let deepest = instances
        .iter()
        .map(|(d, pose)| penetration(&d.shape, pose))
        .fold(penetration(&table_shape, &scene_from_table), f64::max);
    if deepest > q1.execution.max_pregrasp_penetration_m {
        return LiftResult::rejected(l.height_m);
    }
    let mut world = execution_world(q1);
    world.gravity = rp::Vector::new(0.0, 0.0, -ph.gravity_m_s2);
    // one Gauss–Seidel iteration per substep (Q1's setting, where nothing moves fast) lets a
    // carried object creep out of a pinch at centimetres per second: more here
    world.integration_parameters.num_internal_pgs_iterations = l.pgs_iterations.max(1);
    world.integration_parameters.num_solver_iterations = l.solver_substeps.max(1);
    let table = world.insert_body(rp::RigidBodyBuilder::fixed().translation(rp::Vector::new(
        0.0,
        0.0,
        -spec.table.thickness_m / 2.0,
    )));
    world.insert_collider(
        rp::ColliderBuilder::new(table_shape)
            .friction(ph.friction)
            .collision_groups(scene_groups()),
        Some(table),
    );
    let bodies: Vec<rp::RigidBodyHandle> = instances
        .iter()
        .enumerate()
        .map(|(k, (d, pose))| {
            let b = world.insert_body(
                rp::RigidBodyBuilder::dynamic()
                    .pose(to_parry_pose(pose))
                    .can_sleep(false),
            );
            let c = rp::ColliderBuilder::new(d.shape.clone())
                .friction(ph.friction)
                .collision_groups(scene_groups());
            let c = if k == target && l.object_mass_kg > 0.0 {
                c.mass(l.object_mass_kg)
            } else {
                c.mass_properties(d.mass_properties(ph.density_kg_m3))
            };
            world.insert_collider(c, Some(b));
            b
        })
        .collect();
    let h = model.insert_hand(
        &mut world,
        hand,
        q1,
        g.pregrasp_world_from_wrist,
        g.pregrasp_q,
        hand_groups(),
    );
    let start: Vec<Pose> = instances.iter().map(|(_, p)| *p).collect();
    // the largest displacement of another instance so far
    let mut other = 0.0f64;
    let mut track = |w: &rp::PhysicsWorld| {
        for (k, (b, p0)) in bodies.iter().zip(&start).enumerate() {
            if k != target {
                other = other.max(
                    (from_parry_pose(w.bodies[*b].position()).translation.vector - p0.translation.vector)
                        .norm(),
                );
            }
        }
        other
    };
    // once another instance has moved too far the lift has failed, whatever follows: stop there
    // the target's pose after the last step whose state was sane (a diverged simulation stops
    // there: `world_is_sane`), and the largest displacement of the others until then
    let mut last = (from_parry_pose(world.bodies[bodies[target]].position()), 0.0f64);
    // (false also when the simulation diverged: it then stopped at the last sane step)
    let mut steps_run = 0u32;
    let mut going = drive_execution(&mut world, &h, hand, q1, g, |w| {
        steps_run += 1;
        let o = track(w);
        last = (from_parry_pose(w.bodies[bodies[target]].position()), o);
        o <= l.max_other_displacement_m
    });
    // the instance in the wrist frame at the end of the squeeze: where a rigid carry keeps it
    let wrist_from_target = g.world_from_wrist.inverse() * last.0;
    let lift_steps = (l.lift_time_s / q1.dt_s).round().max(1.0) as usize;
    let hold_steps = (l.hold_time_s / q1.dt_s).round() as usize;
    let mut wrist = *g.world_from_wrist;
    let rise_of = |end: &Pose| end.translation.vector.z - start[target].translation.vector.z;
    let carry_of = |wrist: &Pose, end: &Pose| {
        ((wrist * wrist_from_target).translation.vector - end.translation.vector).norm()
    };
    let positions = |w: &rp::PhysicsWorld| -> Vec<crate::math::V3> {
        bodies
            .iter()
            .map(|b| from_parry_pose(w.bodies[*b].position()).translation.vector)
            .collect()
    };
    let mut window_start: Vec<crate::math::V3> = Vec::new();
    for i in 0..lift_steps + hold_steps {
        if !going {
            break;
        }
        let up = l.height_m * ((i + 1).min(lift_steps) as f64 / lift_steps as f64);
        let next = Pose::translation(0.0, 0.0, up) * g.world_from_wrist;
        h.move_wrist(&mut world, &next);
        world.step();
        steps_run += 1;
        if !world_is_sane(&world) {
            break;
        }
        wrist = next;
        let o = track(&world);
        last = (from_parry_pose(world.bodies[bodies[target]].position()), o);
        going = o <= l.max_other_displacement_m;
        // the hold at rest: decided when moving on at the last window's pace could not change it
        // (hold steps done: 0 at the top of the rise)
        let Some(held) = (i + 1).checked_sub(lift_steps) else {
            continue;
        };
        if l.rest_window_steps == 0 || held % l.rest_window_steps != 0 {
            continue;
        }
        let now = positions(&world);
        if !window_start.is_empty() && held < hold_steps {
            let pace = |k: usize| (now[k] - window_start[k]).norm();
            let target_pace = pace(target);
            let other_pace = (0..now.len())
                .filter(|&k| k != target)
                .map(pace)
                .fold(0.0, f64::max);
            if target_pace.max(other_pace) <= l.rest_tolerance_m {
                let windows_left = (hold_steps - held) as f64 / l.rest_window_steps as f64;
                let (t, o) = (target_pace * windows_left, other_pace * windows_left);
                let (rise, carry) = (rise_of(&last.0), carry_of(&wrist, &last.0));
                let best = l.success(rise + t, (carry - t).max(0.0), last.1);
                let worst = l.success(rise - t, carry + t, last.1 + o);
                if best == worst {
                    break;
                }
            }
        }
        window_start = now;
    }
    let (end, other) = last;
    let rise_m = rise_of(&end);
    let carry_error_m = carry_of(&wrist, &end);
    let success = l.success(rise_m, carry_error_m, other);
    LiftResult {
        success,
        rejected: false,
        rise_m,
        carry_error_m,
        other_displacement_m: other,
        steps_run,
    }
}

impl LiftResult {
    /// The result of a rejected lift (see the protocol): the instance stays while the wrist
    /// rises `height_m`.
    pub fn rejected(height_m: f64) -> Self {
        Self {
            success: false,
            rejected: true,
            rise_m: 0.0,
            carry_error_m: height_m,
            other_displacement_m: 0.0,
            steps_run: 0,
        }
    }
}
