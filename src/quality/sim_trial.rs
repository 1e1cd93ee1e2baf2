//! Q1: grasp quality by trial and error in simulation (rapier, f64): the model of one (object,
//! hand) pair and the two protocols; the settings and the result are in
//! [`crate::quality::protocol`], the executed grasp in [`crate::quality::executed`].
//!
//! - **`executed`** (the default, Q1 v2): the grasp executed by a force-limited articulated hand,
//!   pregrasp → grasp → squeeze, then the six trials, every step checked against the object's
//!   pose before the hand moved. See [`crate::quality::executed`].
//! - **`kinematic`** (the first protocol, kept for comparison; [`Q1Settings::kinematic`]): every
//!   hand link is a kinematic body with infinite force; the links move from the grasp joints `q`
//!   to the squeeze targets over `squeeze_time_s` and hold there; an external acceleration acts
//!   on the object for `trial_time_s`; a trial passes when the object moved less than
//!   `max_displacement_m` and turned less than `max_rotation_rad` relative to its pose at the end
//!   of the squeeze. The squeeze does not depend on the direction, so it runs once in a fresh
//!   world and each trial continues from a copy of it (the same bits as six worlds squeezed on
//!   their own; tested).
//!
//! Both: the world frame is the object frame; the object is a dynamic body made of its convex
//! parts; Q1 is the fraction of the six trials (±x, ±y, ±z of the object frame) passed (0..1);
//! the result is deterministic and independent of other grasps and threads. `docs/Q1.md` gives
//! the protocols and their measured agreement with MuJoCo.

use rapier3d_f64::parry::shape::SharedShape;
use rapier3d_f64::prelude as rp;

use crate::assets::object_db::PreparedObject;
use crate::hand::{HandModel, parry_shape};
use crate::math::{Pose, V3, to_glam};
use crate::quality::executed::{ExecutedGrasp, ExecutionModel, executed_q1};
use crate::quality::protocol::{DIRECTIONS, Q1Protocol, Q1Result, Q1Settings, copy_world, rotation_angle};

fn rapier_pose(p: &Pose) -> rp::Pose {
    let q = p.rotation;
    rp::Pose::from_parts(
        to_glam(&p.translation.vector.into()),
        rapier3d_f64::glamx::DQuat::from_xyzw(q.i, q.j, q.k, q.w).normalize(),
    )
}

/// The shapes of one (object, hand) pair, built once and reused by every trial.
pub struct Q1Model {
    settings: Q1Settings,
    object: SharedShape,
    /// The object's mass properties at the settings' density (what rapier would compute from
    /// the density in every world), computed once.
    object_mass: rp::MassProperties,
    /// (link index, [(link_from_shape, shape)])
    links: Vec<(usize, Vec<(rp::Pose, SharedShape)>)>,
    hand: HandModel,
    /// The articulated hand of the executed protocol (None for the kinematic one).
    execution: Option<ExecutionModel>,
}

impl Q1Model {
    /// Build the object's compound and the hand's link shapes.
    pub fn new(obj: &PreparedObject, hand: &HandModel, settings: Q1Settings) -> Self {
        let parts: Vec<(rp::Pose, SharedShape)> = obj
            .convex_parts
            .iter()
            .filter_map(|p| {
                SharedShape::convex_hull(&p.vertices.iter().map(to_glam).collect::<Vec<_>>())
                    .map(|sh| (rp::Pose::IDENTITY, sh))
            })
            .collect();
        let links = hand
            .tree
            .links
            .iter()
            .enumerate()
            .filter(|(_, l)| !l.colliders.is_empty())
            .map(|(i, l)| {
                (
                    i,
                    l.colliders
                        .iter()
                        .filter_map(|c| parry_shape(c).map(|(pose, sh)| (rapier_pose(&pose), sh)))
                        .collect(),
                )
            })
            .collect();
        let object = SharedShape::compound(parts);
        let executed = settings.protocol == Q1Protocol::Executed;
        let density = if executed && settings.execution.object_mass_kg > 0.0 {
            // the object weighs object_mass_kg whatever its volume (inertia scales with it)
            settings.execution.object_mass_kg / object.mass_properties(1.0).mass().max(1e-12)
        } else {
            settings.density_kg_m3
        };
        let object_mass = if density != 0.0 {
            object.mass_properties(density)
        } else {
            rp::MassProperties::default()
        };
        let execution = executed.then(|| ExecutionModel::new(hand, &settings));
        Self {
            settings,
            object,
            object_mass,
            links,
            hand: hand.clone(),
            execution,
        }
    }

    /// The world after the squeeze (step 1 of the protocol), with the object's body handle.
    /// Nothing in it depends on the trial direction (no gravity yet), so the six trials start
    /// from copies of one squeeze.
    fn squeezed(
        &self,
        object_from_wrist: &Pose,
        q: &[f64],
        squeeze_q: &[f64],
    ) -> (rp::PhysicsWorld, rp::RigidBodyHandle) {
        let s = &self.settings;
        let hand = &self.hand;
        let mut world = rp::PhysicsWorld {
            gravity: rp::Vector::ZERO,
            ..Default::default()
        };
        world.integration_parameters.dt = s.dt_s;
        world.integration_parameters.normalized_allowed_linear_error = s.allowed_penetration_m;
        world.integration_parameters.normalized_prediction_distance = s.prediction_distance_m;
        // rapier would reuse contacts until a pair drifts 5 cm (× length unit) — more than a
        // trial's whole pass threshold — and merge a compound's manifolds; both off for
        // finger-scale contacts (see also scene building)
        world.integration_parameters.contact_recycling = false;
        world.integration_parameters.contact_clustering = false;
        // rapier's automatic CCD sweeps fast dynamic bodies against *fixed* colliders only, and
        // this world has none (the links are kinematic): off, it saves the sweeps' set-up
        world.integration_parameters.max_ccd_substeps = 0;
        let object = world.insert_body(rp::RigidBodyBuilder::dynamic().can_sleep(false));
        world.insert_collider(
            rp::ColliderBuilder::new(self.object.clone())
                .mass_properties(self.object_mass)
                .friction(s.friction),
            Some(object),
        );
        let fk0 = hand.forward(q);
        let mut links = Vec::new();
        for (l, shapes) in &self.links {
            let body = world.insert_body(
                rp::RigidBodyBuilder::kinematic_position_based()
                    .pose(rapier_pose(&(object_from_wrist * fk0[*l]))),
            );
            for (pose, sh) in shapes {
                world.insert_collider(
                    rp::ColliderBuilder::new(sh.clone())
                        .position(*pose)
                        .friction(s.friction),
                    Some(body),
                );
            }
            links.push((*l, body));
        }
        let n_sq = (s.squeeze_time_s / s.dt_s).round().max(1.0) as usize;
        for k in 0..n_sq {
            let a = (k + 1) as f64 / n_sq as f64;
            let qk: Vec<f64> = q.iter().zip(squeeze_q).map(|(x, y)| x + (y - x) * a).collect();
            let fk = hand.forward(&qk);
            for &(l, b) in &links {
                world.bodies[b].set_next_kinematic_position(rapier_pose(&(object_from_wrist * fk[l])));
            }
            world.step();
        }
        (world, object)
    }

    /// Run one trial from a copy of the squeezed world; returns (displacement m, rotation rad).
    fn trial(&self, squeezed: &rp::PhysicsWorld, object: rp::RigidBodyHandle, dir: V3) -> (f64, f64) {
        self.run_trial(copy_world(squeezed), object, dir)
    }

    /// Steps 2 and 3 of the protocol in a squeezed world.
    fn run_trial(&self, mut world: rp::PhysicsWorld, object: rp::RigidBodyHandle, dir: V3) -> (f64, f64) {
        let s = &self.settings;
        let n_tr = (s.trial_time_s / s.dt_s).round().max(1.0) as usize;
        let start = *world.bodies[object].position();
        world.gravity = to_glam(&(dir * s.acceleration_m_s2).into());
        for _ in 0..n_tr {
            world.step();
        }
        let end = *world.bodies[object].position();
        let disp = (end.translation - start.translation).length();
        let rot = rotation_angle(&(start.rotation.inverse() * end.rotation));
        (disp, rot)
    }

    /// Q1 of a grasp under the settings' protocol (the kinematic one starts at the grasp and
    /// ignores the pregrasp).
    pub fn q1(&self, g: &ExecutedGrasp) -> Q1Result {
        match &self.execution {
            Some(e) => executed_q1(e, &self.object, &self.object_mass, &self.hand, &self.settings, g),
            None => self.kinematic_q1(g.world_from_wrist, g.q, g.squeeze_q),
        }
    }

    /// Q1 by the kinematic protocol: six trials with the hand at `object_from_wrist`, joints `q`
    /// squeezed to `squeeze_q`.
    fn kinematic_q1(&self, object_from_wrist: &Pose, q: &[f64], squeeze_q: &[f64]) -> Q1Result {
        let s = &self.settings;
        let mut r = Q1Result {
            q1: 0.0,
            passed: [false; 6],
            displacement_m: [0.0; 6],
            rotation_rad: [0.0; 6],
            execution_displacement_m: 0.0,
            execution_rotation_rad: 0.0,
            trials_run: 6,
        };
        let (squeezed, object) = self.squeezed(object_from_wrist, q, squeeze_q);
        for (k, d) in DIRECTIONS.iter().enumerate() {
            let (disp, rot) = self.trial(&squeezed, object, V3::from(*d));
            r.displacement_m[k] = disp;
            r.rotation_rad[k] = rot;
            r.passed[k] = disp.is_finite()
                && rot.is_finite()
                && disp < s.max_displacement_m
                && rot < s.max_rotation_rad;
        }
        r.q1 = r.passed.iter().filter(|&&p| p).count() as f64 / 6.0;
        r
    }

    /// Per trial (displacement m, rotation rad) of the kinematic protocol with every trial
    /// squeezing in a world of its own, as before the squeeze was shared: the reference
    /// [`Q1Model::q1`] is tested against.
    pub fn trials_rebuilt(&self, object_from_wrist: &Pose, q: &[f64], squeeze_q: &[f64]) -> [(f64, f64); 6] {
        DIRECTIONS.map(|d| {
            let (world, object) = self.squeezed(object_from_wrist, q, squeeze_q);
            self.run_trial(world, object, V3::from(d))
        })
    }
}

/// Q1 of one grasp (builds a [`Q1Model`]; reuse a model for many grasps of one pair).
pub fn q1(obj: &PreparedObject, hand: &HandModel, grasp: &ExecutedGrasp, settings: &Q1Settings) -> Q1Result {
    Q1Model::new(obj, hand, *settings).q1(grasp)
}
