//! The approach of a grasp: the straight interpolation from the pregrasp to the grasp, as a
//! robot executes it (wrist translation linear, rotation by slerp, joints linear, all together),
//! and the choice of a pregrasp whose approach is clear.
//!
//! # The check
//! At `configs` configurations `t = k / configs`, `k = 0 … configs − 1` (the pregrasp is
//! `k = 0`; the grasp itself, `t = 1`, is judged by the grasp's own penetration label):
//! - the hand's penetration into the object is the deeper of two views, as the grasp's own
//!   penetration label: the hand's surface points inside the object (exact signed distance) and
//!   the object's cloud points inside the hand's primitives (E_pen's view);
//! - the pregrasp must keep `pregrasp_clearance_m` from the object (surface points, and no cloud
//!   point inside a primitive);
//! - no later configuration may penetrate deeper than `max_penetration_m`.
//!
//! The smallest signed distance over the approach (negative: the deepest penetration) and where
//! it happens (`t`) are recorded. Surface point queries are pruned exactly: the signed distance
//! is 1-Lipschitz, so a point whose last exact distance minus how far it has moved since cannot
//! reach the current minimum or the threshold is not queried again.
//!
//! # The choice
//! Candidates are tried in a fixed order, and the first clear one is the grasp's pregrasp:
//! 1. each contacting link retreats `retreat_m` along its contact normal (damped least squares
//!    over the joints) and the wrist backs off `backoff_m[0]` along the approach;
//! 2. the same with each further back-off of `backoff_m`;
//! 3. the joints opened `open_fractions` of the way to the open pose, with each back-off.
//!
//! Every configuration from the pregrasp on must also keep the hand's own shapes from
//! overlapping by more than `max_self_penetration_m` (the self-collision of
//! [`crate::hand::SelfCollision`]). When no candidate is clear, the first is kept (and its
//! approach recorded in full) and the grasp is not valid.

use serde::{Deserialize, Serialize};

use crate::grasp::energy::{GraspEnergy, x_from_pose};
use crate::grasp::sdf::ObjectSdf;
use crate::hand::HandModel;
use crate::math::{P3, Pose, V3, joints_lerp, pose_lerp};

/// Settings of the approach check and of the pregrasp choice.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ApproachSettings {
    /// Configurations checked from the pregrasp up to (not including) the grasp (default: `10`).
    pub configs: usize,
    /// Clearance the pregrasp keeps from the object, m (default: `0.002`).
    pub pregrasp_clearance_m: f64,
    /// Deepest penetration allowed on the way, m (default: `0.001`).
    pub max_penetration_m: f64,
    /// Deepest overlap of the hand's own shapes allowed from the pregrasp on, m (default:
    /// `0.001`).
    pub max_self_penetration_m: f64,
    /// Wrist back-offs along the approach tried, in order, m (default: `[0.01, 0.03, 0.05, 0.08]`).
    pub backoff_m: Vec<f64>,
    /// How far each contacting link retreats along its contact normal, m (default: `0.02`).
    pub retreat_m: f64,
    /// Fractions of the way from the grasp joints to the open pose tried after the retreats
    /// (default: `[1.0, 0.5]`).
    pub open_fractions: Vec<f64>,
}

impl ApproachSettings {
    /// The approach rule: the pregrasp's clearance, the smallest signed distance on the way and
    /// the deepest self-overlap (m) against the thresholds (the one definition, which `validate`
    /// applies to written datasets too).
    pub fn is_clear(&self, pregrasp_clearance_m: f64, min_clearance_m: f64, self_overlap_m: f64) -> bool {
        pregrasp_clearance_m >= self.pregrasp_clearance_m
            && min_clearance_m >= -self.max_penetration_m
            && self_overlap_m <= self.max_self_penetration_m
    }
}

impl Default for ApproachSettings {
    fn default() -> Self {
        Self {
            configs: 10,
            pregrasp_clearance_m: 0.002,
            max_penetration_m: 0.001,
            max_self_penetration_m: 0.001,
            backoff_m: vec![0.01, 0.03, 0.05, 0.08],
            retreat_m: 0.02,
            open_fractions: vec![1.0, 0.5],
        }
    }
}

/// The approach of one pregrasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Approach {
    /// Pregrasp wrist pose, object frame.
    pub pregrasp_object_from_wrist: Pose,
    /// Pregrasp joints, rad.
    pub pregrasp_q: Vec<f64>,
    /// Smallest signed distance of the hand to the object at the pregrasp, m.
    pub pregrasp_clearance_m: f64,
    /// Smallest signed distance over the configurations after the pregrasp, m (negative: the
    /// deepest penetration on the way).
    pub min_clearance_m: f64,
    /// Where on the way that happens, `t` in [0, 1).
    pub min_at: f64,
    /// Deepest overlap of the hand's own shapes from the pregrasp up to the grasp, m.
    pub self_overlap_m: f64,
    /// Which candidate this is (0 = the first of the order in the module doc).
    pub candidate: u32,
    /// The pregrasp keeps its clearance and nothing on the way penetrates too deep.
    pub clear: bool,
}

/// A contacting link of the grasp: link, the contact point (link frame) and the object's
/// outward normal there (object frame).
pub type LinkContact = (usize, P3, V3);

/// Checks approaches from pregrasps to one grasp.
pub struct ApproachCheck<'a> {
    hand: &'a HandModel,
    sdf: &'a ObjectSdf,
    settings: &'a ApproachSettings,
    /// Corners of a box holding the object, object frame, m.
    object_box: (P3, P3),
}

impl<'a> ApproachCheck<'a> {
    /// A checker for a hand, an object (its signed distance and a box holding it: the corners
    /// `lo`, `hi` in the object frame) and settings.
    pub fn new(
        hand: &'a HandModel,
        sdf: &'a ObjectSdf,
        object_box: (P3, P3),
        settings: &'a ApproachSettings,
    ) -> Self {
        Self {
            hand,
            sdf,
            settings,
            object_box,
        }
    }

    /// The approach from `(pre, pre_q)` to `(grasp, q)`; `energy` supplies E_pen's view (its
    /// state is left at the last configuration).
    pub fn check(
        &self,
        energy: &mut GraspEnergy,
        pre: &Pose,
        pre_q: &[f64],
        grasp: &Pose,
        q: &[f64],
        candidate: u32,
    ) -> Approach {
        self.run(energy, pre, pre_q, grasp, q, candidate, false)
    }

    /// [`ApproachCheck::check`]; with `stop_early`, it returns as soon as a condition fails
    /// (the record then holds only what was measured up to there).
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        energy: &mut GraspEnergy,
        pre: &Pose,
        pre_q: &[f64],
        grasp: &Pose,
        q: &[f64],
        candidate: u32,
        stop_early: bool,
    ) -> Approach {
        let s = self.settings;
        let n = s.configs.max(1);
        let hp = &self.hand.surface_points;
        // per surface point: its last exact distance and where it was taken, and a search hint
        let mut last: Vec<Option<(f64, P3)>> = vec![None; hp.len()];
        let mut hints: Vec<Option<P3>> = vec![None; hp.len()];
        let (mut pre_clear, mut min_d, mut min_at) = (f64::INFINITY, f64::INFINITY, 0.0);
        let mut self_overlap = 0.0f64;
        for k in 0..n {
            let t = k as f64 / n as f64;
            let (wrist, qt) = (pose_lerp(pre, grasp, t), joints_lerp(pre_q, q, t));
            // E_pen's view first (object cloud points inside the hand's primitives): it bounds
            // what the surface points must beat
            energy.evaluate(&x_from_pose(&wrist, &qt), &[], None);
            let depth = energy.max_point_depth();
            let mut here = if depth > 0.0 { -depth } else { f64::INFINITY };
            let fk = self.hand.forward(&qt);
            self_overlap = self_overlap.max(energy.self_collision.deepest_overlap_m(&fk));
            // the pregrasp's minimum is wanted exactly; after it, only the minimum over all
            // later configurations
            let floor = if k == 0 { f64::INFINITY } else { min_d };
            for (i, h) in hp.iter().enumerate() {
                let p = wrist * (fk[h.link] * h.p_link);
                // lower bounds of the signed distance (1-Lipschitz): from the box holding the
                // object, and from the point's last exact distance
                let mut lb = self.box_distance(&p);
                if let Some((d, at)) = last[i] {
                    lb = lb.max(d - (p - at).norm());
                }
                if lb >= here.min(floor) {
                    continue;
                }
                let (d, _, near) = self.sdf.distance_and_gradient_near(&p, hints[i].as_ref());
                hints[i] = near;
                last[i] = Some((d, p));
                here = here.min(d);
            }
            if k == 0 {
                pre_clear = here;
            } else if here < min_d {
                (min_d, min_at) = (here, t);
            }
            if stop_early && !s.is_clear(pre_clear, min_d, self_overlap) {
                break;
            }
        }
        let clear = s.is_clear(pre_clear, min_d, self_overlap);
        Approach {
            pregrasp_object_from_wrist: *pre,
            pregrasp_q: pre_q.to_vec(),
            pregrasp_clearance_m: pre_clear,
            min_clearance_m: min_d,
            min_at,
            self_overlap_m: self_overlap,
            candidate,
            clear,
        }
    }

    /// Distance from `p` to the box holding the object (0 inside it), m: a lower bound of the
    /// object's signed distance wherever it is positive.
    fn box_distance(&self, p: &P3) -> f64 {
        let (lo, hi) = self.object_box;
        let v = (lo.coords - p.coords)
            .sup(&(p.coords - hi.coords))
            .sup(&V3::zeros());
        if v == V3::zeros() {
            f64::NEG_INFINITY
        } else {
            v.norm()
        }
    }

    /// The pregrasp candidates of the module doc for a grasp with its contacting links, in order.
    pub fn candidates(&self, grasp: &Pose, q: &[f64], contacts: &[LinkContact]) -> Vec<(Pose, Vec<f64>)> {
        let s = self.settings;
        let (lo, hi) = self.hand.tree.limits();
        let clamp =
            |v: Vec<f64>| -> Vec<f64> { v.iter().enumerate().map(|(k, x)| x.clamp(lo[k], hi[k])).collect() };
        let back = |b: f64| {
            let d = grasp.rotation * self.hand.approach_wrist * b;
            Pose::from_parts((grasp.translation.vector - d).into(), grasp.rotation)
        };
        let retreat = clamp(self.retreat(grasp, q, contacts));
        let mut out = Vec::new();
        for &b in &s.backoff_m {
            out.push((back(b), retreat.clone()));
        }
        for &f in &s.open_fractions {
            let opened = clamp(
                q.iter()
                    .zip(&self.hand.open_pose)
                    .map(|(a, o)| a + (o - a) * f)
                    .collect(),
            );
            for &b in &s.backoff_m {
                out.push((back(b), opened.clone()));
            }
        }
        out
    }

    /// Joints that move each contacting link's contact point `retreat_m` out along its normal:
    /// damped least squares over the joints (λ = 1e-4 m²).
    fn retreat(&self, grasp: &Pose, q: &[f64], contacts: &[LinkContact]) -> Vec<f64> {
        let dof = q.len();
        if contacts.is_empty() {
            return q.to_vec();
        }
        let fk = self.hand.forward(q);
        let mut jtj = nalgebra::DMatrix::<f64>::identity(dof, dof) * 1e-4;
        let mut jtr = nalgebra::DVector::<f64>::zeros(dof);
        for (link, p, n) in contacts {
            let (_, j) = self.hand.object_point_jacobian(grasp, &fk, *link, p);
            let jq = j.columns(6, dof).into_owned();
            jtj += jq.transpose() * &jq;
            jtr += jq.transpose() * (n * self.settings.retreat_m);
        }
        let dq = jtj
            .lu()
            .solve(&jtr)
            .unwrap_or_else(|| nalgebra::DVector::zeros(dof));
        q.iter().zip(dq.iter()).map(|(a, d)| a + d).collect()
    }

    /// The first clear candidate (each is checked until a condition fails); when none is
    /// clear, the first candidate, checked in full.
    pub fn choose(
        &self,
        energy: &mut GraspEnergy,
        grasp: &Pose,
        q: &[f64],
        contacts: &[LinkContact],
    ) -> Approach {
        let candidates = self.candidates(grasp, q, contacts);
        for (k, (pose, pq)) in candidates.iter().enumerate() {
            let a = self.run(energy, pose, pq, grasp, q, k as u32, true);
            if a.clear {
                return a;
            }
        }
        match candidates.first() {
            Some((pose, pq)) => self.check(energy, pose, pq, grasp, q, 0),
            None => self.check(energy, grasp, q, grasp, q, 0),
        }
    }
}
