//! The squeeze of a grasp: the joint targets past the grasp that the position motors are given,
//! so that the fingers, blocked by the object, press on it.
//!
//! A position motor of stiffness `k` held at `q` with target `q + Δq` exerts `τ = k Δq`; with
//! the finger blocked, that torque is the contact force `f` the finger presses with, through its
//! point Jacobian: `τ = J_qᵀ f`. So `Δq = gain · Σ_i J_qᵢᵀ f_i` asks contact `i` to press with
//! `f_i` (in units of `k · gain`). Two rules choose the `f_i` (`SqueezeRule`):
//! - **first order** (DexGraspNet's): every contact presses with a unit force along its inward
//!   normal, `f_i = −n_i`. The net force on the object is `−Σ n_i`, which shoves a free object
//!   until the contacts balance — an execution that moves the object more than the thresholds
//!   fails Q1 v2 (on the built-in objects most executed failures happen there, `docs/bench.md`);
//! - **balanced**: the forces are chosen so that together they exert as little net wrench on the
//!   object as the contacts allow: each `f_i` lies in a friction cone of half-angle `atan μ`
//!   (μ below the simulation's, so the grip does not rely on all of its friction), the contacts
//!   a joint moves press with a mean normal force of 1, each pulled towards 1, and contacts on
//!   links no joint moves (the palm) push back as much as needed without being commanded. This
//!   is the squeeze a force-closure optimiser such as BODex gives its grasps (contact forces
//!   that balance, turned into joint targets through the controller's gain).
//!
//! The balanced forces solve a small non-negative least-squares problem over the cone edges
//! (Lawson and Hanson's active-set method; deterministic).

use nalgebra::{DMatrix, DVector, Matrix3xX};
use serde::{Deserialize, Serialize};

use crate::math::Portable as _;
use crate::math::{P3, V3};

/// How the squeeze forces are chosen (see the module's documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SqueezeRule {
    /// A unit force along every contact's inward normal (DexGraspNet's first-order push; what
    /// an older manifest without the setting made).
    #[default]
    FirstOrder,
    /// Forces with the least net wrench on the object.
    Balanced,
}

/// Settings of the squeeze.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SqueezeSettings {
    /// The rule.
    pub rule: SqueezeRule,
    /// Friction coefficient of the balanced rule's cones (default: 0.3, half the simulation's
    /// 0.6).
    pub mu: f64,
    /// Weight of each commanded contact's pull towards a unit normal force, against the net
    /// wrench (default: 0.1).
    pub spread_weight: f64,
}

impl Default for SqueezeSettings {
    fn default() -> Self {
        Self {
            rule: SqueezeRule::Balanced,
            mu: 0.3,
            spread_weight: 0.1,
        }
    }
}

impl SqueezeSettings {
    /// The first-order rule (DexGraspNet's).
    pub fn first_order() -> Self {
        Self {
            rule: SqueezeRule::FirstOrder,
            ..Self::default()
        }
    }
}

/// One contact of a grasp, object frame.
pub struct SqueezeContact {
    /// Contact point on the object's surface, m.
    pub point: P3,
    /// Outward unit normal of the object there.
    pub normal: V3,
    /// The point's Jacobian with respect to the actuated joints (3 × dof; m/rad).
    pub jq: Matrix3xX<f64>,
}

impl SqueezeContact {
    /// Whether some joint moves this contact (a palm contact has no commanded force).
    fn commanded(&self) -> bool {
        self.jq.iter().any(|v| v.abs() > 1e-9)
    }
}

/// Edges per friction cone of the balanced rule.
const EDGES: usize = 8;

/// The contact forces of a rule (units of `k · gain`, object frame), one per contact; `centre`
/// is the object's centre of mass and `torque_scale_m` divides the torques (the object radius).
pub fn squeeze_forces(
    contacts: &[SqueezeContact],
    centre: &P3,
    torque_scale_m: f64,
    s: &SqueezeSettings,
) -> Vec<V3> {
    if s.rule == SqueezeRule::FirstOrder || contacts.is_empty() {
        return contacts.iter().map(|c| -c.normal).collect();
    }
    let rho = torque_scale_m.max(1e-6);
    let commanded: Vec<bool> = contacts.iter().map(SqueezeContact::commanded).collect();
    let n_cmd = commanded.iter().filter(|&&c| c).count();
    if n_cmd == 0 {
        return contacts.iter().map(|_| V3::zeros()).collect();
    }
    // columns: the cone edges e_ij = −n_i + μ (cos a t1 + sin a t2), each with a unit normal part
    let mut edges: Vec<(usize, V3)> = Vec::with_capacity(contacts.len() * EDGES);
    for (i, c) in contacts.iter().enumerate() {
        let (t1, t2) = crate::quality::epsilon::tangents(&c.normal);
        for j in 0..EDGES {
            let a = std::f64::consts::TAU * j as f64 / EDGES as f64;
            edges.push((i, -c.normal + (t1 * a.cos_p() + t2 * a.sin_p()) * s.mu));
        }
    }
    // rows: the net wrench (6), the commanded contacts' mean normal force = 1 (one row, heavy),
    // each commanded contact's normal force pulled towards 1
    let rows = 7 + n_cmd;
    let mut a = DMatrix::<f64>::zeros(rows, edges.len());
    let mut b = DVector::<f64>::zeros(rows);
    let sum_w = 10.0;
    let spread = s.spread_weight.max(0.0).sqrt();
    let cmd_row: Vec<Option<usize>> = {
        let mut k = 7;
        commanded
            .iter()
            .map(|&c| {
                c.then(|| {
                    k += 1;
                    k - 1
                })
            })
            .collect()
    };
    for (col, (i, e)) in edges.iter().enumerate() {
        let r = contacts[*i].point - centre;
        let tau = r.cross(e) / rho;
        for k in 0..3 {
            a[(k, col)] = e[k];
            a[(3 + k, col)] = tau[k];
        }
        if let Some(row) = cmd_row[*i] {
            a[(6, col)] = sum_w / n_cmd as f64;
            a[(row, col)] = spread;
        }
    }
    b[6] = sum_w;
    for row in cmd_row.iter().flatten() {
        b[*row] = spread;
    }
    let alpha = nnls(&a, &b);
    let mut f = vec![V3::zeros(); contacts.len()];
    for (col, (i, e)) in edges.iter().enumerate() {
        f[*i] += e * alpha[col];
    }
    f
}

/// The joint offsets of the squeeze, `Δq = gain · Σ_i J_qᵢᵀ f_i` over the commanded contacts.
pub fn squeeze_delta(
    contacts: &[SqueezeContact],
    centre: &P3,
    torque_scale_m: f64,
    gain: f64,
    dof: usize,
    s: &SqueezeSettings,
) -> Vec<f64> {
    let f = squeeze_forces(contacts, centre, torque_scale_m, s);
    let mut dq = vec![0.0; dof];
    for (c, fi) in contacts.iter().zip(&f) {
        for (k, d) in dq.iter_mut().enumerate() {
            *d += gain * c.jq.column(k).dot(fi);
        }
    }
    dq
}

/// The net wrench `[Σ f; Σ (p − c) × f / ρ]` that forces `f` at the contacts exert on the object.
pub fn net_wrench(contacts: &[SqueezeContact], forces: &[V3], centre: &P3, torque_scale_m: f64) -> [f64; 6] {
    let mut w = [0.0; 6];
    for (c, f) in contacts.iter().zip(forces) {
        let t = (c.point - centre).cross(f) / torque_scale_m;
        for k in 0..3 {
            w[k] += f[k];
            w[3 + k] += t[k];
        }
    }
    w
}

/// `argmin ‖A x − b‖² over x ≥ 0` by Lawson and Hanson's active-set method (the passive set's
/// least-squares problems solved on the normal equations with a tiny ridge; the problems here
/// have a few dozen columns). Deterministic: ties go to the lowest index.
fn nnls(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let h = a.transpose() * a;
    let g = a.transpose() * b;
    let n = g.len();
    let scale = (0..n).map(|j| h[(j, j)]).fold(0.0f64, f64::max).max(1e-300);
    let tol = 1e-12 * scale;
    let mut x = DVector::<f64>::zeros(n);
    let mut passive = vec![false; n];
    // the least-squares solution on the passive set (zero elsewhere)
    let solve = |passive: &[bool]| -> DVector<f64> {
        let idx: Vec<usize> = (0..n).filter(|&j| passive[j]).collect();
        let k = idx.len();
        let mut hp = DMatrix::<f64>::zeros(k, k);
        let mut gp = DVector::<f64>::zeros(k);
        for (r, &i) in idx.iter().enumerate() {
            gp[r] = g[i];
            for (c, &j) in idx.iter().enumerate() {
                hp[(r, c)] = h[(i, j)];
            }
            hp[(r, r)] += 1e-12 * scale;
        }
        let zp = hp.lu().solve(&gp).unwrap_or_else(|| DVector::zeros(k));
        let mut z = DVector::<f64>::zeros(n);
        for (r, &i) in idx.iter().enumerate() {
            z[i] = zp[r];
        }
        z
    };
    for _ in 0..3 * n + 10 {
        let w = &g - &h * &x;
        let Some(j) = (0..n)
            .filter(|&j| !passive[j] && w[j] > tol)
            .max_by(|&p, &q| w[p].total_cmp(&w[q]).then(q.cmp(&p)))
        else {
            break;
        };
        passive[j] = true;
        for _ in 0..3 * n + 10 {
            let z = solve(&passive);
            if (0..n).all(|i| !passive[i] || z[i] > 0.0) {
                x = z;
                break;
            }
            // step from x towards z until the first passive variable reaches zero
            let alpha = (0..n)
                .filter(|&i| passive[i] && z[i] <= 0.0)
                .map(|i| x[i] / (x[i] - z[i]))
                .fold(f64::INFINITY, f64::min);
            x += (z - &x) * alpha.clamp(0.0, 1.0);
            for i in 0..n {
                if passive[i] && x[i] <= tol.sqrt() * 1e-6 {
                    passive[i] = false;
                    x[i] = 0.0;
                }
            }
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact(p: [f64; 3], n: [f64; 3], dof: usize, col: usize) -> SqueezeContact {
        let normal = V3::from(n).normalize();
        let mut jq = Matrix3xX::zeros(dof);
        // a joint that moves the point along its inward normal
        jq.set_column(col, &(-normal * 0.05));
        SqueezeContact {
            point: P3::from(p),
            normal,
            jq,
        }
    }

    #[test]
    fn an_antipodal_pinch_is_balanced_by_both_rules_and_a_lopsided_grasp_only_by_the_balanced_one() {
        let s = SqueezeSettings::default();
        let pinch = [
            contact([0.03, 0.0, 0.0], [1.0, 0.0, 0.0], 2, 0),
            contact([-0.03, 0.0, 0.0], [-1.0, 0.0, 0.0], 2, 1),
        ];
        for rule in [SqueezeSettings::first_order(), s] {
            let f = squeeze_forces(&pinch, &P3::origin(), 0.03, &rule);
            let w = net_wrench(&pinch, &f, &P3::origin(), 0.03);
            assert!(
                w.iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-6,
                "{rule:?}: {w:?}"
            );
        }
        // three fingers on one side of a sphere and one opposite: the first-order push has a net
        // force of twice a contact's; the balanced one presses the lone finger harder
        let lopsided = [
            contact([0.0, 0.0, 0.03], [0.0, 0.0, 1.0], 4, 0),
            contact([0.0, 0.02, 0.0224], [0.0, 0.02, 0.0224], 4, 1),
            contact([0.0, -0.02, 0.0224], [0.0, -0.02, 0.0224], 4, 2),
            contact([0.0, 0.0, -0.03], [0.0, 0.0, -1.0], 4, 3),
        ];
        let norm = |f: &[V3]| {
            let w = net_wrench(&lopsided, f, &P3::origin(), 0.03);
            w.iter().map(|v| v * v).sum::<f64>().sqrt()
        };
        let first = norm(&squeeze_forces(
            &lopsided,
            &P3::origin(),
            0.03,
            &SqueezeSettings::first_order(),
        ));
        let fb = squeeze_forces(&lopsided, &P3::origin(), 0.03, &s);
        let balanced = norm(&fb);
        assert!(first > 1.0, "{first}");
        assert!(balanced < 0.05 * first, "{balanced} vs {first}");
        // every force lies in its cone (μ = 0.3) and presses into the object
        for (c, f) in lopsided.iter().zip(&fb) {
            let normal = -f.dot(&c.normal);
            assert!(normal >= 0.0);
            assert!((f + c.normal * normal).norm() <= s.mu * normal + 1e-9);
        }
        // the commanded contacts press with a mean normal force of about 1
        let mean: f64 = lopsided
            .iter()
            .zip(&fb)
            .map(|(c, f)| -f.dot(&c.normal))
            .sum::<f64>()
            / 4.0;
        assert!((mean - 1.0).abs() < 0.05, "{mean}");
    }

    #[test]
    fn a_palm_contact_pushes_back_without_being_commanded() {
        // one finger pressing the object onto the palm: the palm (no joint moves it) takes the
        // reaction, the finger keeps its unit force, and the squeeze moves only the finger's joint
        let finger = contact([0.0, 0.0, 0.03], [0.0, 0.0, 1.0], 1, 0);
        let palm = SqueezeContact {
            point: P3::new(0.0, 0.0, -0.03),
            normal: -V3::z(),
            jq: Matrix3xX::zeros(1),
        };
        let cs = [finger, palm];
        let f = squeeze_forces(&cs, &P3::origin(), 0.03, &SqueezeSettings::default());
        let w = net_wrench(&cs, &f, &P3::origin(), 0.03);
        assert!(w.iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-3, "{w:?}");
        assert!((-f[0].dot(&cs[0].normal) - 1.0).abs() < 1e-3);
        let dq = squeeze_delta(&cs, &P3::origin(), 0.03, 1.0, 1, &SqueezeSettings::default());
        assert!(dq[0] > 0.0);
    }
}
