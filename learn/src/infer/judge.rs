//! The judge of a planned grasp: the farm's own labels, applied to the chosen grasp (issue #30).
//!
//! **Alone** a grasp succeeds when it is valid by the farm's rule
//! ([`dexfarm::grasp::SynthSettings::is_valid`], the one definition `validate` also applies):
//! Q1 v2 (the executed, force-limited hand: pregrasp → grasp → squeeze, then the six trials)
//! ≥ 0.5, the hand sunk into the object by at most `valid_max_penetration_m`, overlapping
//! itself by at most `valid_max_self_penetration_m`, and a clear approach from its pregrasp.
//! The penetration, self-overlap and approach are those the farm's labelling measured on the
//! detected configuration ([`dexfarm::grasp::Grasp`]'s fields); Q1 is simulated here, for the
//! chosen grasp only.
//!
//! **In a scene** it succeeds when its class by the farm's rule is 2
//! ([`dexfarm::scene::LabelSpec::class`]: Q2 along the execution against the other instances
//! and the table, valid at object level, the trials along the scene's gravity passed, no
//! neighbour resting on the target) **and** the grasp-and-lift check in the settled pile
//! succeeds ([`dexfarm::scene::lift`]: every instance dynamic, the hand executes the grasp and
//! lifts the object 20 cm without moving another instance more than 2 cm).
//!
//! Every threshold is the dataset's own (its manifest's synthesis and scene settings), so a
//! grasp the farm would label valid (alone) or class 2 with a successful lift (in the pile) is a
//! success here, and nothing else is.
//!
//! A failure names its cause, the first that applies in this order (the paper's causes):
//! [`Failure::Collision`] (the surroundings), [`Failure::Penetration`], [`Failure::SelfOverlap`],
//! [`Failure::Approach`] (the target), [`Failure::NoContact`], [`Failure::Slip`]; a target
//! without any detected grasp is "no detection" (an [`Outcome`] of `None` in the table).

use dexfarm::assets::PreparedObject;
use dexfarm::grasp::{Grasp, SynthSettings};
use dexfarm::hand::HandModel;
use dexfarm::math::Pose;
use dexfarm::quality::Q1Settings;
use dexfarm::quality::executed::ExecutionModel;
use dexfarm::scene::{DropObject, LiftResult, SceneGeometry, SceneSpec};
use serde::{Deserialize, Serialize};

/// Why a chosen grasp failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// The hand hits the surroundings (in a scene): Q2 along the execution (the approach from the
    /// pregrasp, the grasp, the squeeze) penetrates another instance or the table, or the
    /// pregrasp is too close to them; a neighbour rests on the target; or the lift moved another
    /// instance too far (or could not start: its pregrasp penetrates the pile).
    Collision,
    /// The hand sinks into the target at the grasp by more than the validity threshold.
    Penetration,
    /// The hand overlaps itself at the grasp by more than the validity threshold.
    SelfOverlap,
    /// The approach from the pregrasp is not clear of the target (it sweeps into it, or the
    /// pregrasp is too close to it).
    Approach,
    /// Nothing of the hand touches the target, or its contacts are not in force closure (ε = 0)
    /// and the trials fail.
    NoContact,
    /// The hand touches the target but does not hold it: Q1 v2's trials fail (fewer than three
    /// of six pass), in a scene a trial along gravity fails, or the lifted object slips out.
    Slip,
}

impl Failure {
    /// Every cause, in the judge's order.
    pub const ALL: [Failure; 6] = [
        Failure::Collision,
        Failure::Penetration,
        Failure::SelfOverlap,
        Failure::Approach,
        Failure::NoContact,
        Failure::Slip,
    ];

    /// A short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Failure::Collision => "collision",
            Failure::Penetration => "penetration",
            Failure::SelfOverlap => "self-overlap",
            Failure::Approach => "approach",
            Failure::NoContact => "no contact",
            Failure::Slip => "slip",
        }
    }
}

/// How the chosen grasp fared.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Q1 v2 of the grasp (None when an earlier check already failed it: not simulated).
    pub q1: Option<f64>,
    /// Collides with the scene by Q2 along the execution (false when alone).
    pub collides: bool,
    /// The grasp-and-lift check (in a scene, when every other check passed).
    pub lift: Option<LiftResult>,
    /// Why it failed; None: it succeeded.
    pub failure: Option<Failure>,
    /// Every check passed.
    pub success: bool,
}

/// The dataset's settings the judge applies.
pub struct Judge {
    /// Synthesis settings: the validity thresholds and Q1 v2's settings.
    pub synth: SynthSettings,
    /// Scene settings: the labels' thresholds (Q2, the class rule) and the lift.
    pub spec: SceneSpec,
}

/// The pile a target sits in.
pub struct SceneJudge<'a> {
    /// Geometry of every instance and the table (Q2).
    pub geometry: &'a SceneGeometry,
    /// Every instance's drop shape and settled `scene_from_object` pose (the lift).
    pub piles: &'a [(&'a DropObject, Pose)],
    /// The target's instance index (0-based).
    pub instance: usize,
}

impl Judge {
    /// The judge of a dataset: its manifest's settings.
    pub fn of(ds: &dexfarm::dataset::Dataset) -> Self {
        Self {
            synth: ds.manifest.settings.synth.clone(),
            spec: ds.manifest.settings.spec.clone(),
        }
    }

    /// Q1's settings (the dataset's, or the defaults where it was made without Q1).
    fn q1_settings(&self) -> Q1Settings {
        self.synth.q1.unwrap_or_default()
    }

    /// The settings the lift executes its grasps with: the farm's, Q1 v2's whichever protocol
    /// labelled Q1.
    fn lift_settings(&self) -> Q1Settings {
        self.synth
            .q1
            .filter(|q| q.protocol == dexfarm::quality::Q1Protocol::Executed)
            .unwrap_or_default()
    }

    /// Judge grasp `g` of `hand` on `obj` (object frame), placed at `scene_from_wrist` in
    /// `scene` when there is one (see the module doc).
    pub fn judge(
        &self,
        obj: &PreparedObject,
        hand: &HandModel,
        g: &Grasp,
        scene_from_wrist: &Pose,
        scene: Option<&SceneJudge>,
    ) -> Outcome {
        let labels = &self.spec.labels;
        let fail = |q1: Option<f64>, collides: bool, lift: Option<LiftResult>, f: Failure| Outcome {
            q1,
            collides,
            lift,
            failure: Some(f),
            success: false,
        };
        // the pregrasp wrist where the grasp's wrist is scene_from_wrist
        let pre = *scene_from_wrist * (g.object_from_wrist.inverse() * g.pregrasp_object_from_wrist);
        // Q2 along the execution (the approach from the pregrasp, the grasp and the squeeze)
        let mut collides = false;
        let mut neighbour_up = f64::NAN;
        if let Some(s) = scene {
            let checker = dexfarm::scene::HandChecker::new(hand);
            let e = checker.check_execution(
                s.geometry,
                &pre,
                &g.pregrasp_q,
                scene_from_wrist,
                &g.q,
                &g.squeeze_q,
                s.instance,
                labels.clearance_cap_m,
                labels.approach_configs,
            );
            collides = labels.collides(e.deepest_penetration_m(), e.pregrasp.clearance_m);
            let (a, pa) = s.piles[s.instance];
            neighbour_up = s
                .piles
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != s.instance)
                .filter_map(|(_, (b, pb))| {
                    dexfarm::scene::build::contact_up(a, &pa, b, pb, labels.contact_margin_m)
                })
                .fold(f64::NAN, f64::max);
            if collides || neighbour_up >= labels.max_neighbour_contact_up {
                return fail(None, collides, None, Failure::Collision);
            }
        }
        // the target: the labels the farm's labelling measured on this configuration
        let s = &self.synth;
        if g.max_penetration_m > s.valid_max_penetration_m {
            return fail(None, collides, None, Failure::Penetration);
        }
        if g.self_penetration_m > s.valid_max_self_penetration_m {
            return fail(None, collides, None, Failure::SelfOverlap);
        }
        if !g.approach.clear {
            return fail(None, collides, None, Failure::Approach);
        }
        if g.contact_fingers == 0 && !g.palm_contact {
            return fail(None, collides, None, Failure::NoContact);
        }
        // Q1 v2: the executed grasp and its six trials
        let q1s = self.q1_settings().for_object(obj);
        let r = dexfarm::quality::q1(obj, hand, &g.executed(), &q1s);
        let valid = s.is_valid(
            Some(r.q1),
            g.max_penetration_m,
            g.self_penetration_m,
            g.approach.clear,
        );
        if !valid {
            return fail(
                Some(r.q1),
                collides,
                None,
                if g.epsilon > 0.0 {
                    Failure::Slip
                } else {
                    Failure::NoContact
                },
            );
        }
        let Some(sc) = scene else {
            return Outcome {
                q1: Some(r.q1),
                collides,
                lift: None,
                failure: None,
                success: true,
            };
        };
        let scene_from_object = sc.piles[sc.instance].1;
        let holds = labels.holds_against_gravity(&scene_from_object, &r.passed);
        // the farm's class 2: a lift candidate that does not collide, then the lift in the pile
        if collides || !labels.lift_candidate(r.q1, valid, holds, neighbour_up) {
            return fail(Some(r.q1), collides, None, Failure::Slip);
        }
        // the grasp and lift in the settled pile
        let lg = dexfarm::quality::ExecutedGrasp {
            pregrasp_world_from_wrist: &pre,
            pregrasp_q: &g.pregrasp_q,
            world_from_wrist: scene_from_wrist,
            q: &g.q,
            squeeze_q: &g.squeeze_q,
        };
        let q1_scene = self.lift_settings();
        let model = ExecutionModel::new(hand, &q1_scene);
        let l = dexfarm::scene::lift(&self.spec, sc.piles, sc.instance, hand, &model, &q1_scene, &lg);
        if l.success {
            return Outcome {
                q1: Some(r.q1),
                collides,
                lift: Some(l),
                failure: None,
                success: true,
            };
        }
        let disturbed = l.rejected || l.other_displacement_m > self.spec.lift.max_other_displacement_m;
        fail(
            Some(r.q1),
            collides,
            Some(l),
            if disturbed {
                Failure::Collision
            } else {
                Failure::Slip
            },
        )
    }
}
