//! A penetration polish after the annealing (setting [`crate::grasp::synth::SynthSettings::polish`]).
//!
//! DexGraspNet's E_pen counts only object cloud points inside the hand's primitives, so an
//! annealed grasp can keep a fingertip a millimetre or two inside the object between cloud
//! points, and the grasp then fails the validity rule (max penetration ≤ 1 mm). The polish is a
//! short Levenberg–Marquardt fit over the wrist twist and the joints (object frame, the
//! convention of [`HandModel::object_point_jacobian`]) with residuals in metres:
//! - every hand surface point in the object (exact signed distance) and every object cloud point
//!   in a hand primitive (E_pen's depths), by how much it is deeper than 0.6 × `target_depth_m`
//!   (aiming below the target lets the fit cross it in a few steps);
//! - each of the grasp's contact points keeps its signed distance (`contact_weight`; a contact
//!   inside the object is held at `−target_depth_m`);
//! - the wrist and the joints stay near the annealed grasp (`anchor_weight`; joints scaled by
//!   5 cm, rotations by 10 cm).
//!
//! It runs only when the annealed grasp penetrates deeper than `target_depth_m`; any other grasp
//! is returned unchanged, bit for bit. It stops as soon as nothing is deeper than the target, and
//! keeps the result only when the deepest penetration fell.

use nalgebra::{DMatrix, DVector, RowDVector};
use serde::{Deserialize, Serialize};

use crate::grasp::energy::{GraspEnergy, pose_from_x, x_from_pose};
use crate::grasp::sdf::ObjectSdf;
use crate::hand::HandModel;
use crate::math::{P3, Pose, V3};

/// Settings of the penetration polish.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolishSettings {
    /// Levenberg–Marquardt iterations at most (default: `20`).
    pub iterations: usize,
    /// Penetration the polish aims to stay within, m (default: `0.0005`, half of the validity
    /// threshold).
    pub target_depth_m: f64,
    /// Weight of the contact points' distance residuals (default: `0.3`).
    pub contact_weight: f64,
    /// Weight of the pull back to the annealed grasp (default: `0.1`).
    pub anchor_weight: f64,
    /// Largest wrist translation per step, m (default: `0.002`).
    pub max_step_m: f64,
    /// Largest wrist rotation per step, rad (default: `0.03`).
    pub max_step_rad: f64,
}

impl Default for PolishSettings {
    fn default() -> Self {
        Self {
            iterations: 20,
            target_depth_m: 0.0005,
            contact_weight: 0.3,
            anchor_weight: 0.1,
            max_step_m: 0.002,
            max_step_rad: 0.03,
        }
    }
}

/// The exact signed distance of every hand surface point at one grasp (object frame), in the
/// order of [`HandModel::surface_points`]; each query's search is bounded by the previous
/// point's nearest surface point (consecutive points are close: they come link by link).
pub struct HandScan {
    /// The points, m.
    pub points: Vec<P3>,
    /// Their signed distances to the object, m (negative inside).
    pub d: Vec<f64>,
    /// The distances' gradients (outward normals).
    pub n: Vec<V3>,
}

impl HandScan {
    /// Scan the hand at `object_from_wrist` with the link poses `fk` (wrist frame).
    pub fn new(hand: &HandModel, sdf: &ObjectSdf, object_from_wrist: &Pose, fk: &[Pose]) -> Self {
        let points: Vec<P3> = hand
            .surface_points
            .iter()
            .map(|hp| object_from_wrist * (fk[hp.link] * hp.p_link))
            .collect();
        let mut d = Vec::with_capacity(points.len());
        let mut n = Vec::with_capacity(points.len());
        let mut near: Option<P3> = None;
        for p in &points {
            let (di, ni, q) = sdf.distance_and_gradient_near(p, near.as_ref());
            near = q;
            d.push(di);
            n.push(ni);
        }
        Self { points, d, n }
    }
}

/// The residuals aim this fraction of `target_depth_m` deep at most, so that the fit crosses
/// the target in a few steps instead of approaching it from below.
const AIM_FRACTION: f64 = 0.6;
/// Joint residuals are scaled by this length (m per rad).
const JOINT_SCALE_M: f64 = 0.05;
/// Wrist rotation residuals are scaled by this length (m per rad).
const ROTATION_SCALE_M: f64 = 0.1;

/// What a polish did.
#[derive(Clone, Debug, PartialEq)]
pub struct Polished {
    /// The polished parameter vector (the energy's `x`).
    pub x: Vec<f64>,
    /// Deepest penetration before and after (hand points in the object, object points in the
    /// hand), m.
    pub depth_before_m: f64,
    /// See `depth_before_m`.
    pub depth_after_m: f64,
    /// Accepted steps.
    pub steps: usize,
}

struct Polisher<'a, 'e> {
    hand: &'a HandModel,
    sdf: &'a ObjectSdf,
    energy: &'a mut GraspEnergy<'e>,
    contacts: &'a [usize],
    s: PolishSettings,
    wrist0: Pose,
    q0: Vec<f64>,
    contact_targets: Vec<f64>,
    /// Per hand surface point: where its distance was last computed (object frame) and the
    /// distance (m); a point whose bound `d − |moved|` stays above `−target` needs no query.
    pos: Vec<P3>,
    d: Vec<f64>,
}

struct Eval {
    cost: f64,
    jtj: DMatrix<f64>,
    jtr: DVector<f64>,
    /// Deepest penetration (m) among the points the bound could not clear.
    depth: f64,
    /// Whether some point is deeper than the target.
    violated: bool,
}

impl Polisher<'_, '_> {
    fn eval(&mut self, wrist: &Pose, q: &[f64], jac: bool) -> Eval {
        let n = 6 + self.hand.dof();
        let m = if jac { n } else { 0 };
        let mut e = Eval {
            cost: 0.0,
            jtj: DMatrix::zeros(m, m),
            jtr: DVector::zeros(m),
            depth: 0.0,
            violated: false,
        };
        let add = |e: &mut Eval, r: f64, row: Option<RowDVector<f64>>| {
            e.cost += r * r;
            if let Some(row) = row {
                e.jtj += row.transpose() * &row;
                e.jtr += row.transpose() * r;
            }
        };
        let t = self.s.target_depth_m;
        let aim = AIM_FRACTION * t;
        let x = x_from_pose(wrist, q);
        self.energy.evaluate(&x, self.contacts, None);
        // object points inside the hand's primitives
        let depths: Vec<(f64, Option<RowDVector<f64>>)> = if jac {
            self.energy
                .penetration_rows()
                .into_iter()
                .map(|(_, depth, row)| (depth, Some(row)))
                .collect()
        } else {
            self.energy
                .penetration_depths()
                .map(|(_, depth)| (depth, None))
                .collect()
        };
        for (depth, row) in depths {
            e.depth = e.depth.max(depth);
            e.violated |= depth > t;
            if depth > aim {
                add(&mut e, depth - aim, row);
            }
        }
        // hand surface points inside the object
        let fk = self.hand.forward(q);
        let mut near: Option<P3> = None;
        for (i, hp) in self.hand.surface_points.iter().enumerate() {
            let p = wrist * (fk[hp.link] * hp.p_link);
            if self.d[i] - (p - self.pos[i]).norm() >= -aim {
                continue;
            }
            let (d, grad, hint) = self.sdf.distance_and_gradient_near(&p, near.as_ref());
            near = hint;
            self.pos[i] = p;
            self.d[i] = d;
            e.depth = e.depth.max(-d);
            e.violated |= d < -t;
            if d < -aim {
                let row = jac.then(|| {
                    -(grad.transpose() * self.hand.object_point_jacobian(wrist, &fk, hp.link, &hp.p_link).1)
                });
                add(&mut e, -aim - d, row);
            }
        }
        // the contacts keep their distances
        let w = self.s.contact_weight;
        for ((d, row), target) in self.energy.contact_rows().into_iter().zip(&self.contact_targets) {
            add(&mut e, w * (d - target), jac.then(|| row * w));
        }
        // the pull back to the annealed grasp
        let a = self.s.anchor_weight;
        let dt = wrist.translation.vector - self.wrist0.translation.vector;
        let dth = (wrist.rotation * self.wrist0.rotation.inverse()).scaled_axis();
        for k in 0..3 {
            let mut row = RowDVector::zeros(m);
            if jac {
                row[k] = a;
            }
            add(&mut e, a * dt[k], jac.then(|| row.clone()));
            if jac {
                row[k] = 0.0;
                row[3 + k] = a * ROTATION_SCALE_M;
            }
            add(&mut e, a * ROTATION_SCALE_M * dth[k], jac.then_some(row));
        }
        for (k, (qk, q0k)) in q.iter().zip(&self.q0).enumerate() {
            let mut row = RowDVector::zeros(m);
            if jac {
                row[6 + k] = a * JOINT_SCALE_M;
            }
            add(&mut e, a * JOINT_SCALE_M * (qk - q0k), jac.then_some(row));
        }
        e
    }
}

/// Polish the annealed grasp `x` with its contact candidates `contacts` (see the module docs).
/// `scan` is the hand scan at `x` when the caller has it (it saves the first pass over the
/// hand's points). Returns `None` when it penetrates no deeper than `target_depth_m`, or when the
/// polish could not make its deepest penetration smaller. Leaves `energy` evaluated somewhere on
/// the way: the caller evaluates it again at the grasp it keeps.
pub fn polish(
    hand: &HandModel,
    sdf: &ObjectSdf,
    energy: &mut GraspEnergy,
    x: &[f64],
    contacts: &[usize],
    scan: Option<&HandScan>,
    s: &PolishSettings,
) -> Option<Polished> {
    let wrist0 = pose_from_x(x);
    let q0 = x[9..].to_vec();
    energy.evaluate(x, contacts, None);
    let contact_targets = energy
        .contact_rows()
        .iter()
        .map(|(d, _)| d.max(-s.target_depth_m))
        .collect();
    let np = hand.surface_points.len();
    let (pos, d) = match scan {
        Some(sc) => (sc.points.clone(), sc.d.clone()),
        None => (vec![P3::origin(); np], vec![f64::NEG_INFINITY; np]),
    };
    let scan_depth = scan.map_or(0.0, |sc| sc.d.iter().fold(0.0, |m: f64, d| m.max(-d)));
    let mut p = Polisher {
        hand,
        sdf,
        energy,
        contacts,
        s: *s,
        wrist0,
        q0: q0.clone(),
        contact_targets,
        pos,
        d,
    };
    let mut e = p.eval(&wrist0, &q0, true);
    if !e.violated {
        return None;
    }
    let depth_before = e.depth.max(scan_depth);
    let n = 6 + hand.dof();
    let (mut wrist, mut q) = (wrist0, q0);
    let mut lambda = 1e-3;
    let mut steps = 0;
    for _ in 0..s.iterations {
        let mut improved = false;
        for _ in 0..8 {
            let mut a = e.jtj.clone();
            for k in 0..n {
                a[(k, k)] += lambda * (1.0 + e.jtj[(k, k)]);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-&e.jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let (w2, q2) = hand.apply_step(&wrist, &q, &step, s.max_step_m, s.max_step_rad);
            let e2 = p.eval(&w2, &q2, false);
            if e2.cost < e.cost {
                (wrist, q) = (w2, q2);
                lambda = (lambda * 0.3).max(1e-7);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
        steps += 1;
        e = p.eval(&wrist, &q, true);
        if !e.violated {
            break;
        }
    }
    (steps > 0 && e.depth < depth_before).then(|| Polished {
        x: x_from_pose(&wrist, &q),
        depth_before_m: depth_before,
        depth_after_m: e.depth,
        steps,
    })
}
