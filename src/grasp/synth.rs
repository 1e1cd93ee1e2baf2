//! Grasp synthesis for one (object, hand): DexGraspNet's initialisation and annealing optimiser
//! (`../shared/reference/methods.md` §1.3–1.5), then the pre-grasp, the squeeze targets and
//! the analytic labels of each grasp.
//!
//! Every random draw of grasp `k` comes from `rng::stream(seed, Stage::Grasp, index)` with
//! `index = fnv(object key, hand name) ⊕ k`, so a grasp is the same whatever the thread count
//! and whatever other grasps are made.
//!
//! (Over 600 lines: one stage, the synthesiser of one (object, hand) pair: its settings, the
//! annealing loop, the attempts and the labelling of a grasp share one scratch state and one set of
//! settings.)

use serde::{Deserialize, Serialize};

use crate::assets::object_db::PreparedObject;
use crate::grasp::energy::{EnergyWeights, GraspEnergy, Terms, pose_from_x, x_from_pose};
use crate::grasp::sdf::ObjectSdf;
use crate::hand::HandModel;
use crate::math::Portable as _;
use crate::math::{P3, Pose, Unit, UnitQuaternion, V3};
use crate::quality::epsilon::{EpsilonSettings, epsilon};
use crate::quality::{Q1Model, Q1Result, Q1Settings};
use crate::rng::{RngExt, Stage, StreamRng, fnv1a64, mix64, stream};

/// Initialisation settings (DexGraspNet's recipe; our defaults put the hand closer because we
/// run fewer iterations, see the field docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InitSettings {
    /// Radial inflation of the object's convex hull, m (default: `0.03`; DexGraspNet: 0.2 on
    /// unit-scaled objects).
    pub hull_inflation_m: f64,
    /// Distance from the anchor on the inflated hull back to the hand centre (centroid of the
    /// contact candidates at the open pose), m: uniform in `[min, max]` (default: `[0.0, 0.04]`;
    /// DexGraspNet: 0.2–0.3 m to the wrist).
    pub distance_m: (f64, f64),
    /// Largest deviation of the approach from the inward hull normal, rad (default: π/6).
    pub deviate_rad: f64,
    /// Joint jitter: σ = strength · (upper − lower) around the open pose, truncated to the limits
    /// (default: `0.1`).
    pub jitter_strength: f64,
}

impl Default for InitSettings {
    fn default() -> Self {
        Self {
            hull_inflation_m: 0.03,
            distance_m: (0.0, 0.04),
            deviate_rad: std::f64::consts::PI / 6.0,
            jitter_strength: 0.1,
        }
    }
}

/// Optimiser and labelling settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SynthSettings {
    /// Master seed (default: `0`). Not serialised: a run's settings write the master seed once
    /// (`farm::FarmSettings`).
    #[serde(skip)]
    pub seed: u64,
    /// Annealing iterations per grasp (default: `2000`; DexGraspNet: 6000, with the same schedule,
    /// which converges the contact points further but, with attempts, fills no more slots with
    /// valid grasps: `docs/bench.md`, session 30).
    pub iterations: usize,
    /// Initial step size (default: `0.005`), decayed by `step_decay` every `step_every` steps.
    pub step_size: f64,
    /// Step decay (default: `0.95`).
    pub step_decay: f64,
    /// Steps per step decay (default: `50`).
    pub step_every: usize,
    /// Initial temperature (default: `18`).
    pub temperature: f64,
    /// Temperature decay (default: `0.95`).
    pub temperature_decay: f64,
    /// Steps per temperature decay (default: `30`).
    pub temperature_every: usize,
    /// Probability of re-drawing each contact index per step (default: `0.5`).
    pub switch_probability: f64,
    /// Weight of the new squared gradient in the RMS average (default: `0.98`, as DexGraspNet).
    pub rms_mu: f64,
    /// Contact points per grasp (default: `4`).
    pub n_contacts: usize,
    /// Energy weights.
    pub weights: EnergyWeights,
    /// Initialisation.
    pub init: InitSettings,
    /// A hand point within this distance of the object touches it, m (default: `0.002`).
    pub contact_threshold_m: f64,
    /// The pregrasp and the check of its approach (see [`crate::grasp::approach`]).
    #[serde(default)]
    pub approach: crate::grasp::approach::ApproachSettings,
    /// Squeeze gain: `Δq = gain · Σ J_qᵀ f` over contacting links, `f` a unit force per contact
    /// (default: `1.0`, DexGraspNet's effective value).
    pub squeeze_gain: f64,
    /// How the squeeze's contact forces are chosen ([`crate::grasp::squeeze`]; default: balanced;
    /// missing from an older manifest: DexGraspNet's first-order push, which made that data).
    #[serde(default = "crate::grasp::squeeze::SqueezeSettings::first_order")]
    pub squeeze: crate::grasp::squeeze::SqueezeSettings,
    /// A grasp is valid when Q1 ≥ 0.5 and its max penetration is at most this, m (default:
    /// `0.001`, DexGraspNet's validity threshold).
    pub valid_max_penetration_m: f64,
    /// … and when the deepest overlap of the hand's own collision shapes
    /// ([`crate::hand::SelfCollision`]) is at most this, m (default: `0.001`).
    #[serde(default = "default_valid_self")]
    pub valid_max_self_penetration_m: f64,
    /// Epsilon settings.
    pub epsilon: EpsilonSettings,
    /// Q1 trial settings; `None` skips the simulation (default: on).
    pub q1: Option<Q1Settings>,
    /// Type-aware synthesis: the requested mix of grasp types (weights, normalised); empty
    /// means plain DexGraspNet synthesis (default: empty). Each grasp draws its target type from
    /// its own stream; see [`TypeRequest`] for how a type steers the optimiser.
    pub type_mix: Vec<(crate::labels::GraspType, f64)>,
    /// Attempts per grasp: fresh starts annealed until one is valid, the last kept when none is
    /// ([`Synthesizer::grasp`]; default: `6`; missing from an older manifest: 1, which made that
    /// data).
    #[serde(default = "one")]
    pub attempts: u32,
    /// An attempt before the last is given up on, without simulating it, when its contacts have
    /// no force closure (ε = 0) (default: false: on the built-in objects a fifth of the executable
    /// grasps without closure pass Q1 v2, and simulating them gave more valid grasps per second
    /// than starting afresh, `docs/bench.md`; missing from an older manifest: false).
    #[serde(default)]
    pub attempt_needs_closure: bool,
    /// The cascade: Q1 is simulated only for grasps that pass every cheaper rule of validity
    /// (penetration, self-overlap, approach); the others are not valid whatever their Q1, and
    /// their Q1 columns say it was not simulated (default: true; missing from an older manifest:
    /// false).
    #[serde(default)]
    pub cascade: bool,
    /// The penetration polish after the annealing (see [`crate::grasp::polish`]); `None` keeps
    /// DexGraspNet's annealed grasp as it is (default: on; a setting missing from an older
    /// manifest reads as `None`, which is what made that data).
    #[serde(default)]
    pub polish: Option<crate::grasp::polish::PolishSettings>,
}

/// How a requested grasp type steers synthesis:
/// - the contact points are drawn only from the candidates of the type's fingers — pinch: thumb
///   and one other finger (drawn), tripod: thumb and two adjacent fingers, precision and power:
///   all fingers, lateral: two adjacent non-thumb fingers;
/// - power adds a palm term pulling the palm centre onto the object (weight 100, as E_dis);
/// - pinch, tripod and lateral keep the fingertips of the other fingers at least 1 cm from the
///   object (weight 100).
pub struct TypeRequest;

impl SynthSettings {
    /// The validity rule of docs/Q1.md (the one definition, which `validate` applies to written
    /// datasets too): Q1 (None without the simulation) ≥ 0.5, penetration and self-penetration
    /// (m) within their thresholds, and a clear approach.
    pub fn is_valid(
        &self,
        q1: Option<f64>,
        penetration_m: f64,
        self_penetration_m: f64,
        approach_clear: bool,
    ) -> bool {
        q1.is_some_and(|q| q >= 0.5) && self.is_executable(penetration_m, self_penetration_m, approach_clear)
    }

    /// The validity rule without Q1: penetration and self-penetration (m) within their
    /// thresholds, and a clear approach (what grasp detection checks before any simulation).
    pub fn is_executable(&self, penetration_m: f64, self_penetration_m: f64, approach_clear: bool) -> bool {
        penetration_m <= self.valid_max_penetration_m
            && self_penetration_m <= self.valid_max_self_penetration_m
            && approach_clear
    }
}

fn default_valid_self() -> f64 {
    0.001
}

fn one() -> u32 {
    1
}

impl Default for SynthSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            iterations: 2000,
            step_size: 0.005,
            step_decay: 0.95,
            step_every: 50,
            temperature: 18.0,
            temperature_decay: 0.95,
            temperature_every: 30,
            switch_probability: 0.5,
            rms_mu: 0.98,
            n_contacts: 4,
            weights: EnergyWeights::default(),
            init: InitSettings::default(),
            contact_threshold_m: 0.002,
            approach: Default::default(),
            squeeze_gain: 1.0,
            squeeze: Default::default(),
            valid_max_penetration_m: 0.001,
            valid_max_self_penetration_m: default_valid_self(),
            epsilon: EpsilonSettings::default(),
            q1: Some(Q1Settings::default()),
            type_mix: Vec::new(),
            polish: Some(crate::grasp::polish::PolishSettings::default()),
            attempts: 6,
            attempt_needs_closure: false,
            cascade: true,
        }
    }
}

/// One synthesized grasp with its analytic labels. Poses are `object_from_wrist`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// Index of the grasp for this (object, hand).
    pub index: u32,
    /// Wrist pose in the object frame.
    pub object_from_wrist: Pose,
    /// Actuated joints, rad.
    pub q: Vec<f64>,
    /// Pre-grasp wrist pose (backed off along the approach).
    pub pregrasp_object_from_wrist: Pose,
    /// Pre-grasp joints (opened), rad.
    pub pregrasp_q: Vec<f64>,
    /// Squeeze joint targets, rad.
    pub squeeze_q: Vec<f64>,
    /// The approach from the pregrasp to the grasp (its clearance, where it is closest).
    pub approach: crate::grasp::approach::Approach,
    /// Contact candidate indices used by the energy.
    pub contacts: Vec<u32>,
    /// Final energy terms (unweighted) and total.
    pub terms: Terms,
    /// Final weighted energy.
    pub energy: f64,
    /// Deepest penetration between hand and object (object points in the hand or hand surface
    /// points in the object), m.
    pub max_penetration_m: f64,
    /// Deepest overlap of two of the hand's own collision shapes at the grasp
    /// ([`crate::hand::SelfCollision`]), m (0 when none overlap).
    pub self_penetration_m: f64,
    /// Bit `c − 1` set when a link of finger class `c` touches the object.
    pub contact_fingers: u8,
    /// Whether a palm link touches the object.
    pub palm_contact: bool,
    /// Ferrari–Canny ε of the squeezed grasp's contacts (0 if not force closure).
    pub epsilon: f64,
    /// Accepted optimiser steps.
    pub accepted_steps: u32,
    /// Weighted energy at the initial configuration.
    pub initial_energy: f64,
    /// Q1 by simulation (None when switched off).
    pub q1: Option<Q1Result>,
    /// Contact semantic map Ω: class per object cloud point (0 none, 1 thumb … 5 little).
    pub contact_semantic: Vec<u8>,
    /// Palm contact per object cloud point.
    pub palm_map: Vec<bool>,
    /// Contact distance map Ω_d per object cloud point.
    pub contact_distance: Vec<f32>,
    /// Q1 ≥ 0.5, max penetration within `valid_max_penetration_m`, self-penetration within
    /// `valid_max_self_penetration_m` and a clear approach (false without Q1).
    pub valid: bool,
    /// Grasp type from the touching fingers and palm.
    pub grasp_type: crate::labels::GraspType,
    /// The type requested by type-aware synthesis (None without a type mix).
    pub requested_type: Option<crate::labels::GraspType>,
    /// Affordance: the object part most of the contacted cloud points lie on (`unknown` when
    /// the object has no part labels or nothing is touched).
    pub affordance: crate::geometry::mesh::Part,
    /// Synthesis attempts this grasp took: the first valid one, or the last
    /// ([`SynthSettings::attempts`]).
    pub attempts: u32,
}

impl Grasp {
    /// The grasp as Q1 v2 executes it: pregrasp, grasp and squeeze.
    pub fn executed(&self) -> crate::quality::executed::ExecutedGrasp<'_> {
        crate::quality::executed::ExecutedGrasp {
            pregrasp_world_from_wrist: &self.pregrasp_object_from_wrist,
            pregrasp_q: &self.pregrasp_q,
            world_from_wrist: &self.object_from_wrist,
            q: &self.q,
            squeeze_q: &self.squeeze_q,
        }
    }
}

/// The stages of one grasp's synthesis and labelling, in the order they run (the clock's slots).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GraspStage {
    /// The annealing of the DexGraspNet energy.
    Anneal,
    /// The penetration polish.
    Polish,
    /// The hand scan, penetration, self-overlap, the squeeze targets and ε.
    Contacts,
    /// The pregrasp choice and its approach check.
    Approach,
    /// Q1 by simulation.
    Q1,
    /// Ω, Ω_d and the part vote.
    Maps,
}

impl GraspStage {
    /// Every stage, in order.
    pub const ALL: [GraspStage; 6] = [
        GraspStage::Anneal,
        GraspStage::Polish,
        GraspStage::Contacts,
        GraspStage::Approach,
        GraspStage::Q1,
        GraspStage::Maps,
    ];

    /// The stage's name in the manifest's timings (`objects.grasp_NAME`).
    pub fn name(self) -> &'static str {
        match self {
            GraspStage::Anneal => "anneal",
            GraspStage::Polish => "polish",
            GraspStage::Contacts => "contacts",
            GraspStage::Approach => "approach",
            GraspStage::Q1 => "q1",
            GraspStage::Maps => "maps",
        }
    }
}

/// CPU time spent in each [`GraspStage`] by the grasps of one synthesizer, summed over the
/// threads that made them. Timings only: nothing a grasp contains depends on them.
#[derive(Debug, Default)]
pub struct StageClock {
    nanos: [std::sync::atomic::AtomicU64; 6],
}

impl StageClock {
    /// Run `f`, adding its wall time to `stage`.
    pub fn time<T>(&self, stage: GraspStage, f: impl FnOnce() -> T) -> T {
        let t0 = std::time::Instant::now();
        let r = f();
        self.nanos[stage as usize].fetch_add(
            t0.elapsed().as_nanos() as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
        r
    }

    /// Add the time since `t0` to `stage`.
    pub fn add(&self, stage: GraspStage, t0: std::time::Instant) {
        self.nanos[stage as usize].fetch_add(
            t0.elapsed().as_nanos() as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
    }

    /// Seconds spent in `stage` so far.
    pub fn seconds(&self, stage: GraspStage) -> f64 {
        self.nanos[stage as usize].load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9
    }
}

/// A configuration's labels that need no simulation (see [`Synthesizer::grasp`]).
struct Screened {
    wrist: Pose,
    q: Vec<f64>,
    squeeze_q: Vec<f64>,
    terms: Terms,
    max_pen: f64,
    self_pen: f64,
    fingers: crate::labels::FingerSet,
    palm: bool,
    epsilon: f64,
    approach: crate::grasp::approach::Approach,
    scan: crate::grasp::polish::HandScan,
}

impl Screened {
    /// Penetration, self-overlap and approach within the validity rule (Q1 aside).
    fn executable(&self, s: &SynthSettings) -> bool {
        s.is_executable(self.max_pen, self.self_pen, self.approach.clear)
    }
}

/// Per-(object, hand) synthesis context: SDF, energy and hull, built once and reused.
pub struct Synthesizer<'a> {
    obj: &'a PreparedObject,
    hand: &'a HandModel,
    sdf: &'a ObjectSdf,
    settings: SynthSettings,
    hull_pts: Vec<P3>,
    hand_centre_w: V3,
    object_radius_m: f64,
    stream_base: u64,
    q1_model: Option<Q1Model>,
    /// Corners of a box holding the object's mesh, object frame, m.
    object_box: (P3, P3),
    /// Time per stage of the grasps made so far.
    clock: StageClock,
}

impl<'a> Synthesizer<'a> {
    /// Prepare synthesis for one object and hand.
    pub fn new(
        obj: &'a PreparedObject,
        hand: &'a HandModel,
        sdf: &'a ObjectSdf,
        settings: SynthSettings,
    ) -> Self {
        let mut all: Vec<P3> = obj
            .convex_parts
            .iter()
            .flat_map(|p| p.vertices.iter().copied())
            .collect();
        if all.len() < 4 {
            all = obj.cloud.points.clone();
        }
        let fk = hand.forward(&hand.open_pose);
        let hand_centre_w = hand
            .contact_candidates
            .iter()
            .map(|c| (fk[c.link] * c.p_link).coords)
            .sum::<V3>()
            / hand.contact_candidates.len().max(1) as f64;
        let object_radius_m = obj
            .cloud
            .points
            .iter()
            .map(|p| p.coords.norm())
            .fold(0.0, f64::max);
        let stream_base = fnv1a64(format!("{}|{}", obj.key, hand.name).as_bytes());
        let q1_model = settings
            .q1
            .as_ref()
            .map(|qs| Q1Model::new(obj, hand, qs.for_object(obj)));
        let lo = obj
            .mesh
            .vertices
            .iter()
            .fold(V3::repeat(f64::INFINITY), |m, p| m.inf(&p.coords));
        let hi = obj
            .mesh
            .vertices
            .iter()
            .fold(V3::repeat(f64::NEG_INFINITY), |m, p| m.sup(&p.coords));
        let object_box = (P3::from(lo), P3::from(hi));
        Self {
            obj,
            hand,
            sdf,
            settings,
            hull_pts: all,
            hand_centre_w,
            object_radius_m,
            stream_base,
            q1_model,
            object_box,
            clock: StageClock::default(),
        }
    }

    fn initial(&self, rng: &mut StreamRng) -> (Vec<f64>, Vec<usize>) {
        let s = &self.settings.init;
        // an anchor on the inflated convex hull: a random hull point pushed out radially
        let i = (rng.random::<f64>() * self.hull_pts.len() as f64) as usize % self.hull_pts.len();
        let j = (rng.random::<f64>() * self.hull_pts.len() as f64) as usize % self.hull_pts.len();
        let w = rng.random::<f64>();
        let base = P3::from(self.hull_pts[i].coords * w + self.hull_pts[j].coords * (1.0 - w));
        let dir = base.coords.try_normalize(1e-9).unwrap_or(V3::z());
        let surface = self.sdf.distance_and_gradient(&base);
        let anchor = base + dir * (s.hull_inflation_m + surface.0.max(0.0));
        // inward direction: toward the nearest object surface point
        let (d_anchor, g_anchor) = self.sdf.distance_and_gradient(&anchor);
        let inward = if d_anchor > 0.0 { -g_anchor } else { -dir };
        // approach: the inward direction tilted by up to `deviate`, spun about itself
        let tilt = s.deviate_rad * (2.0 * rng.random::<f64>() - 1.0);
        let spin = std::f64::consts::TAU * rng.random::<f64>();
        let perp = inward
            .cross(&if inward.x.abs() < 0.9 { V3::x() } else { V3::y() })
            .normalize();
        let axis = UnitQuaternion::from_axis_angle(
            &Unit::new_normalize(inward),
            rng.random::<f64>() * std::f64::consts::TAU,
        ) * perp;
        let approach = UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), tilt) * inward;
        let align =
            UnitQuaternion::rotation_between(&self.hand.approach_wrist, &approach).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Unit::new_normalize(perp), std::f64::consts::PI)
            });
        let rot = UnitQuaternion::from_axis_angle(&Unit::new_normalize(approach), spin) * align;
        let dist = s.distance_m.0 + (s.distance_m.1 - s.distance_m.0) * rng.random::<f64>();
        let centre = anchor - approach * dist;
        let t = centre.coords - rot * self.hand_centre_w;
        let wrist = Pose::from_parts(t.into(), rot);
        let (lo, hi) = self.hand.tree.limits();
        let q: Vec<f64> = self
            .hand
            .open_pose
            .iter()
            .enumerate()
            .map(|(k, &m)| {
                let sigma = s.jitter_strength * (hi[k] - lo[k]);
                let mut v = m + sigma * crate::rng::standard_normal(rng);
                for _ in 0..8 {
                    if v >= lo[k] && v <= hi[k] {
                        break;
                    }
                    v = m + sigma * crate::rng::standard_normal(rng);
                }
                v.clamp(lo[k], hi[k])
            })
            .collect();
        let n = self.hand.contact_candidates.len();
        let contacts = (0..self.settings.n_contacts)
            .map(|_| (rng.random::<f64>() * n as f64) as usize % n)
            .collect();
        (x_from_pose(&wrist, &q), contacts)
    }

    /// Synthesize grasp number `index` (deterministic for the seed, object, hand and index).
    ///
    /// Up to [`SynthSettings::attempts`] attempts, each annealed from a start of its own (attempt
    /// `a` draws from `stream(seed, Grasp, mix64(base) ⊕ index ⊕ a·2³²)`; attempt 0 is the one
    /// grasp of a single-attempt synthesis). An attempt is given up on as soon as it cannot be
    /// valid: it is not executable (penetration, self-overlap or approach), or it has no force
    /// closure (ε = 0, with [`SynthSettings::attempt_needs_closure`]), or Q1 v2 fails it. The first
    /// valid attempt is the grasp; when none is, the last one is, labelled in full (`attempts`
    /// says how many ran). Attempts given up on leave nothing in the dataset.
    pub fn grasp(&self, energy: &mut GraspEnergy, index: u32) -> Grasp {
        let s = &self.settings;
        let n = s.attempts.max(1);
        let mut requested = None;
        for a in 0..n {
            let mut rng = stream(
                s.seed,
                Stage::Grasp,
                mix64(self.stream_base) ^ u64::from(index) ^ (u64::from(a) << 32),
            );
            let drawn = self.draw_type(&mut rng);
            if a == 0 {
                requested = drawn;
            }
            let (x, contacts, e, e0, accepted) = self.anneal(energy, requested, &mut rng);
            let (x, e, scan) = self.polished(energy, x, &contacts, e);
            energy.steering = crate::grasp::energy::Steering::default();
            let last = a + 1 == n;
            let screened = self.screen(energy, &x, &contacts, scan);
            let executable = screened.executable(s);
            if !last && (!executable || (s.attempt_needs_closure && screened.epsilon <= 0.0)) {
                continue;
            }
            let q1 = if executable || !s.cascade {
                self.simulate(&screened)
            } else {
                None
            };
            let valid = s.is_valid(
                q1.map(|r| r.q1),
                screened.max_pen,
                screened.self_pen,
                screened.approach.clear,
            );
            if !valid && !last {
                continue;
            }
            let mut g = self.finish(screened, q1, index, &contacts, e, accepted);
            g.initial_energy = e0;
            g.requested_type = requested;
            g.attempts = a + 1;
            return g;
        }
        unreachable!("the last attempt always returns")
    }

    /// One attempt's start and annealing: `(x, contacts, energy, initial energy, accepted steps)`.
    fn anneal(
        &self,
        energy: &mut GraspEnergy,
        requested: Option<crate::labels::GraspType>,
        rng: &mut StreamRng,
    ) -> (Vec<f64>, Vec<usize>, f64, f64, u32) {
        let s = &self.settings;
        let slots = self.steer(energy, requested, rng);
        let (mut x, mut contacts) = self.initial(rng);
        for (k, c) in contacts.iter_mut().enumerate() {
            let allowed = &slots[k % slots.len()];
            *c = allowed[*c % allowed.len()];
        }
        let t_anneal = std::time::Instant::now();
        let dim = x.len();
        let w = s.weights;
        let mut g = vec![0.0; dim];
        let mut e = energy.evaluate(&x, &contacts, Some(&mut g)).total(&w);
        let e0 = e;
        let mut v = vec![0.0; dim];
        let mut x_new = vec![0.0; dim];
        let mut g_new = vec![0.0; dim];
        let mut accepted = 0u32;
        for step in 0..s.iterations {
            let step_size = s.step_size * s.step_decay.powi((step / s.step_every.max(1)) as i32);
            let temp = s.temperature
                * s.temperature_decay
                    .powi((step / s.temperature_every.max(1)) as i32);
            for k in 0..dim {
                v[k] = s.rms_mu * g[k] * g[k] + (1.0 - s.rms_mu) * v[k];
                x_new[k] = x[k] - step_size * g[k] / (v[k].sqrt() + 1e-6);
            }
            let mut c_new = contacts.clone();
            for (k, c) in c_new.iter_mut().enumerate() {
                if rng.random::<f64>() < s.switch_probability {
                    let allowed = &slots[k % slots.len()];
                    *c = allowed[(rng.random::<f64>() * allowed.len() as f64) as usize % allowed.len()];
                }
            }
            // the energy decides acceptance; the gradient is only needed for accepted states,
            // and comes from what the evaluation kept
            let e_new = energy.evaluate(&x_new, &c_new, None).total(&w);
            let u: f64 = rng.random();
            if e_new.is_finite() && u < ((e - e_new) / temp).exp_p() {
                energy.gradient_at_last(&mut g_new);
                std::mem::swap(&mut x, &mut x_new);
                std::mem::swap(&mut g, &mut g_new);
                contacts = c_new;
                e = e_new;
                accepted += 1;
            }
        }
        self.clock.add(GraspStage::Anneal, t_anneal);
        (x, contacts, e, e0, accepted)
    }

    /// The penetration polish of an annealed configuration (when the settings have it):
    /// `(x, energy, the hand scan at x when one was made and is still current)`.
    fn polished(
        &self,
        energy: &mut GraspEnergy,
        mut x: Vec<f64>,
        contacts: &[usize],
        mut e: f64,
    ) -> (Vec<f64>, f64, Option<crate::grasp::polish::HandScan>) {
        let s = &self.settings;
        let t_polish = std::time::Instant::now();
        let mut scan = None;
        if let Some(ps) = &s.polish {
            let wrist = pose_from_x(&x);
            scan = Some(crate::grasp::polish::HandScan::new(
                self.hand,
                self.sdf,
                &wrist,
                &self.hand.forward(&x[9..]),
            ));
            if let Some(p) =
                crate::grasp::polish::polish(self.hand, self.sdf, energy, &x, contacts, scan.as_ref(), ps)
            {
                x = p.x;
                scan = None;
                e = energy.evaluate(&x, contacts, None).total(&s.weights);
            }
        }
        self.clock.add(GraspStage::Polish, t_polish);
        (x, e, scan)
    }

    /// The requested type of this grasp (None without a type mix).
    fn draw_type(&self, rng: &mut StreamRng) -> Option<crate::labels::GraspType> {
        let mix = &self.settings.type_mix;
        let total: f64 = mix.iter().map(|m| m.1.max(0.0)).sum();
        if mix.is_empty() || total <= 0.0 {
            return None;
        }
        let mut u = rng.random::<f64>() * total;
        for (t, w) in mix {
            u -= w.max(0.0);
            if u < 0.0 {
                return Some(*t);
            }
        }
        mix.last().map(|m| m.0)
    }

    /// Set the energy's steering terms for a requested type; returns, per contact slot, the
    /// candidates it may use (slots go round-robin over the type's fingers, so each of them
    /// carries a contact point; all candidates for every slot without a request).
    fn steer(
        &self,
        energy: &mut GraspEnergy,
        requested: Option<crate::labels::GraspType>,
        rng: &mut StreamRng,
    ) -> Vec<Vec<usize>> {
        use crate::labels::GraspType as T;
        let all: Vec<usize> = (0..self.hand.contact_candidates.len()).collect();
        energy.steering = crate::grasp::energy::Steering::default();
        let Some(t) = requested else { return vec![all] };
        let thumb = self
            .hand
            .fingers
            .iter()
            .find(|f| f.role.class() == 1)
            .map(|f| f.role.class());
        let mut others: Vec<u8> = self
            .hand
            .fingers
            .iter()
            .map(|f| f.role.class())
            .filter(|&c| c != 1)
            .collect();
        others.sort_unstable();
        let pick_adjacent = |k: usize, rng: &mut StreamRng| -> Vec<u8> {
            if others.len() <= k {
                return others.clone();
            }
            let start =
                (rng.random::<f64>() * (others.len() - k + 1) as f64) as usize % (others.len() - k + 1);
            others[start..start + k].to_vec()
        };
        let classes: Vec<u8> = match t {
            T::Pinch => thumb.into_iter().chain(pick_adjacent(1, rng)).collect(),
            T::Tripod => thumb.into_iter().chain(pick_adjacent(2, rng)).collect(),
            T::Lateral => pick_adjacent(2, rng),
            T::Precision | T::Power | T::Other => self.hand.fingers.iter().map(|f| f.role.class()).collect(),
        };
        if matches!(t, T::Pinch | T::Tripod | T::Lateral) {
            energy.steering.avoid = self
                .hand
                .fingers
                .iter()
                .filter(|f| !classes.contains(&f.role.class()))
                .map(|f| (f.tip_link, f.tip_point))
                .collect();
            energy.steering.avoid_margin_m = 0.01;
            energy.steering.avoid_weight = 100.0;
        }
        if t == T::Power {
            let fk = self.hand.forward(&self.hand.open_pose);
            // the centroid of the palm link's surface points that face the approach direction
            let front: Vec<P3> = self
                .hand
                .surface_points
                .iter()
                .filter(|p| {
                    p.link == self.hand.palm_link
                        && (fk[p.link].rotation * p.n_link).dot(&self.hand.approach_wrist) > 0.9
                })
                .map(|p| p.p_link)
                .collect();
            if !front.is_empty() {
                let c = P3::from(front.iter().map(|p| p.coords).sum::<V3>() / front.len() as f64);
                energy.steering.palm = Some((self.hand.palm_link, c, 100.0));
            }
        }
        if matches!(t, T::Precision | T::Power | T::Other) {
            return vec![all];
        }
        let per_finger: Vec<Vec<usize>> = classes
            .iter()
            .map(|&c| {
                all.iter()
                    .copied()
                    .filter(|&i| self.hand.contact_candidates[i].class == c)
                    .collect::<Vec<_>>()
            })
            .filter(|v| !v.is_empty())
            .collect();
        if per_finger.is_empty() {
            vec![all]
        } else {
            per_finger
        }
    }

    /// Label a configuration found elsewhere (e.g. by detection from a contact map): pre-grasp,
    /// squeeze, ε, Q1 (when the settings have it, and the configuration is executable where the
    /// settings' cascade is on), Ω, Ω_d, type and affordance. `x` is the energy's parameter
    /// vector, `energy` its weighted total at `x`.
    pub fn label_config(
        &self,
        energy_fn: &mut GraspEnergy,
        index: u32,
        x: &[f64],
        contacts: &[usize],
        energy: f64,
    ) -> Grasp {
        energy_fn.steering = crate::grasp::energy::Steering::default();
        let sc = self.screen(energy_fn, x, contacts, None);
        let q1 = if sc.executable(&self.settings) || !self.settings.cascade {
            self.simulate(&sc)
        } else {
            None
        };
        let mut g = self.finish(sc, q1, index, contacts, energy, 0);
        g.initial_energy = energy;
        g
    }

    /// The labels of a configuration that need no simulation (the cascade's cheap checks):
    /// contacts, penetration, self-overlap, the squeeze, ε and the pregrasp with its approach.
    /// `scan` is the hand scan at `x` when the caller made one.
    fn screen(
        &self,
        energy_fn: &mut GraspEnergy,
        x: &[f64],
        contacts: &[usize],
        scan: Option<crate::grasp::polish::HandScan>,
    ) -> Screened {
        let s = &self.settings;
        let t_contacts = std::time::Instant::now();
        let terms = energy_fn.evaluate(x, contacts, None);
        let wrist = pose_from_x(x);
        let q = x[9..].to_vec();
        let (lo, hi) = self.hand.tree.limits();
        let fk = self.hand.forward(&q);
        // hand surface points: contact and penetration
        let mut max_pen = 0.0f64;
        let mut fingers = crate::labels::FingerSet::EMPTY;
        let mut palm = false;
        // per link: the surface point nearest to (or deepest in) the object
        let mut per_link: Vec<Option<(f64, P3, V3, usize)>> = vec![None; self.hand.tree.links.len()];
        let scan =
            scan.unwrap_or_else(|| crate::grasp::polish::HandScan::new(self.hand, self.sdf, &wrist, &fk));
        for (pi, hp) in self.hand.surface_points.iter().enumerate() {
            let (p, d, n) = (scan.points[pi], scan.d[pi], scan.n[pi]);
            max_pen = max_pen.max(-d);
            if d < s.contact_threshold_m {
                if hp.class > 0 {
                    fingers.insert(hp.class);
                }
                palm |= hp.palm;
            }
            if per_link[hp.link].is_none_or(|b| d < b.0) {
                per_link[hp.link] = Some((d, p, n, pi));
            }
        }
        // object points inside the hand (E_pen's view)
        max_pen = max_pen.max(energy_fn.max_point_depth());
        let self_pen = energy_fn.self_collision.deepest_overlap_m(&fk);
        // squeeze: the contact forces of the squeeze rule through each contacting link's nearest
        // point's Jacobian
        let mut contact_pts = Vec::new();
        let mut contact_nrm = Vec::new();
        let mut link_contacts = Vec::new();
        let mut squeeze_contacts = Vec::new();
        for (link, best) in per_link.iter().enumerate() {
            let Some((d, p, n, pi)) = best else { continue };
            if *d >= s.contact_threshold_m {
                continue;
            }
            let hp = &self.hand.surface_points[*pi];
            let (_, jac) = self.hand.object_point_jacobian(&wrist, &fk, link, &hp.p_link);
            let point = p - n * *d;
            squeeze_contacts.push(crate::grasp::squeeze::SqueezeContact {
                point,
                normal: *n,
                jq: jac.columns(6, q.len()).into_owned(),
            });
            contact_pts.push(point);
            contact_nrm.push(*n);
            link_contacts.push((link, hp.p_link, *n));
        }
        let dq = crate::grasp::squeeze::squeeze_delta(
            &squeeze_contacts,
            &self.obj.mass.com,
            self.object_radius_m,
            s.squeeze_gain,
            q.len(),
            &s.squeeze,
        );
        let squeeze_q: Vec<f64> = q
            .iter()
            .zip(&dq)
            .enumerate()
            .map(|(k, (a, b))| (a + b).clamp(lo[k], hi[k]))
            .collect();
        let epsilon = if contact_pts.len() >= 2 {
            epsilon(
                &contact_pts,
                &contact_nrm,
                &P3::origin(),
                self.object_radius_m,
                &s.epsilon,
            )
        } else {
            0.0
        };
        self.clock.add(GraspStage::Contacts, t_contacts);
        let t_approach = std::time::Instant::now();
        let approach =
            crate::grasp::approach::ApproachCheck::new(self.hand, self.sdf, self.object_box, &s.approach)
                .choose(energy_fn, &wrist, &q, &link_contacts);
        self.clock.add(GraspStage::Approach, t_approach);
        Screened {
            wrist,
            q,
            squeeze_q,
            terms,
            max_pen,
            self_pen,
            fingers,
            palm,
            epsilon,
            approach,
            scan,
        }
    }

    /// Q1 of a screened configuration (None when the settings have no simulation).
    fn simulate(&self, sc: &Screened) -> Option<Q1Result> {
        let executed = crate::quality::executed::ExecutedGrasp {
            pregrasp_world_from_wrist: &sc.approach.pregrasp_object_from_wrist,
            pregrasp_q: &sc.approach.pregrasp_q,
            world_from_wrist: &sc.wrist,
            q: &sc.q,
            squeeze_q: &sc.squeeze_q,
        };
        self.clock
            .time(GraspStage::Q1, || self.q1_model.as_ref().map(|m| m.q1(&executed)))
    }

    /// The grasp of a screened configuration with its Q1 (None: not simulated), Ω, Ω_d, type and
    /// affordance.
    fn finish(
        &self,
        sc: Screened,
        q1_result: Option<Q1Result>,
        index: u32,
        contacts: &[usize],
        energy: f64,
        accepted: u32,
    ) -> Grasp {
        let s = &self.settings;
        let t_maps = std::time::Instant::now();
        // contact maps on the canonical cloud, and the part vote
        let ms = crate::labels::MapSettings::default();
        let cloud = &self.obj.cloud;
        let hand_obj = &sc.scan.points;
        let classes: Vec<u8> = self.hand.surface_points.iter().map(|h| h.class).collect();
        let palms: Vec<bool> = self.hand.surface_points.iter().map(|h| h.palm).collect();
        let (contact_semantic, palm_map) = crate::labels::contact_semantic_map(
            &cloud.points,
            &cloud.normals,
            &crate::labels::LabelledHandPoints {
                points: hand_obj,
                class: &classes,
                palm: &palms,
            },
            &ms,
        );
        let contact_distance =
            crate::labels::contact_distance_map(&cloud.points, &cloud.normals, hand_obj, &ms);
        let mut votes = std::collections::BTreeMap::<crate::geometry::mesh::Part, usize>::new();
        for (i, part) in cloud.parts.iter().enumerate() {
            if (contact_semantic[i] > 0 || palm_map[i]) && *part != crate::geometry::mesh::Part::Unknown {
                *votes.entry(*part).or_default() += 1;
            }
        }
        let affordance = votes
            .iter()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
            .map(|(p, _)| *p)
            .unwrap_or(crate::geometry::mesh::Part::Unknown);
        self.clock.add(GraspStage::Maps, t_maps);
        Grasp {
            index,
            object_from_wrist: sc.wrist,
            q: sc.q,
            pregrasp_object_from_wrist: sc.approach.pregrasp_object_from_wrist,
            pregrasp_q: sc.approach.pregrasp_q.clone(),
            squeeze_q: sc.squeeze_q,
            valid: s.is_valid(
                q1_result.map(|r| r.q1),
                sc.max_pen,
                sc.self_pen,
                sc.approach.clear,
            ),
            approach: sc.approach,
            contacts: contacts.iter().map(|&c| c as u32).collect(),
            terms: sc.terms,
            energy,
            max_penetration_m: sc.max_pen,
            self_penetration_m: sc.self_pen,
            contact_fingers: sc.fingers.bits(),
            palm_contact: sc.palm,
            epsilon: sc.epsilon,
            accepted_steps: accepted,
            initial_energy: f64::NAN,
            q1: q1_result,
            contact_semantic,
            palm_map,
            contact_distance,
            grasp_type: crate::labels::grasp_type(sc.fingers, sc.palm),
            requested_type: None,
            affordance,
            attempts: 1,
        }
    }

    /// The object this synthesizer works on.
    pub fn object(&self) -> &PreparedObject {
        self.obj
    }

    /// The time spent per stage by the grasps made so far.
    pub fn clock(&self) -> &StageClock {
        &self.clock
    }
}

/// Synthesize `count` grasps for one (object, hand) on the rayon pool; grasp `k` is independent
/// of the others, so the result is the same for any thread count. Output is in index order.
pub fn synthesize(
    obj: &PreparedObject,
    hand: &HandModel,
    settings: &SynthSettings,
    count: u32,
) -> Vec<Grasp> {
    use rayon::prelude::*;
    let sdf = ObjectSdf::new(obj);
    let syn = Synthesizer::new(obj, hand, &sdf, settings.clone());
    (0..count)
        .into_par_iter()
        .map_init(
            || GraspEnergy::new(hand, &sdf, &obj.cloud.points, settings.weights),
            |energy, k| syn.grasp(energy, k),
        )
        .collect()
}
