//! The fit: damped least squares (Levenberg–Marquardt with adaptive damping) over the wrist
//! twist and the joints, with the residuals of the module's documentation (coverage,
//! penetration, clearance, the plane, self-collision, the pull toward the open pose).

use nalgebra::{DMatrix, DVector};

use super::starts::slot;
use super::{ANY_FINGER, Detector};
use crate::math::{P3, Pose, V3};

/// Signed distances of the hand surface points at the positions they were last queried at:
/// the SDF is 1-Lipschitz, so a point that moved by `δ` since has `d ≥ d_cached − δ`, and a
/// point still beyond the clearance by that bound needs no new (exact, BVH) query.
struct SdfCache {
    pos: Vec<P3>,
    d: Vec<f64>,
}

/// The end of one fit.
pub(super) struct Fit {
    pub wrist: Pose,
    pub q: Vec<f64>,
    pub cost: f64,
    pub coverage_rms_m: f64,
}

impl Detector<'_> {
    /// Levenberg–Marquardt from one start.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn fit(
        &self,
        mut wrist: Pose,
        mut q: Vec<f64>,
        patches: &[(u8, Vec<usize>)],
        omega: &[u8],
        clear: &[bool],
        iterations: usize,
        joints_first: bool,
    ) -> Fit {
        let n = 6 + self.hand.dof();
        let mut lambda = 1e-3;
        let mut cache = SdfCache {
            pos: vec![P3::origin(); self.hand.surface_points.len()],
            d: vec![f64::NEG_INFINITY; self.hand.surface_points.len()],
        };
        let (mut cost, mut jtj, mut jtr, mut cov) =
            self.normal_equations(&wrist, &q, patches, omega, clear, true, &mut cache);
        // the first `joints_first_iterations` of a start move only the joints (until they stall)
        let mut holding = joints_first && self.settings.joints_first_iterations > 0;
        for it in 0..iterations {
            let mut improved = false;
            holding &= it < self.settings.joints_first_iterations;
            let hold = holding;
            for _ in 0..8 {
                let mut a = jtj.clone();
                for k in 0..n {
                    a[(k, k)] += lambda * (1.0 + jtj[(k, k)]);
                }
                if hold {
                    for k in 0..6 {
                        a[(k, k)] += 1e12;
                    }
                }
                let Some(mut step) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
                    lambda *= 10.0;
                    continue;
                };
                if hold {
                    // the damping made the wrist part of the step negligible; make it exact
                    step.rows_mut(0, 6).fill(0.0);
                }
                let (w2, q2) = self.hand.apply_step(
                    &wrist,
                    &q,
                    &step,
                    self.settings.max_step_m,
                    self.settings.max_step_rad,
                );
                let (c2, ..) = self.normal_equations(&w2, &q2, patches, omega, clear, false, &mut cache);
                if c2 < cost {
                    wrist = w2;
                    q = q2;
                    lambda = (lambda * 0.3).max(1e-7);
                    improved = true;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                if hold {
                    holding = false;
                    lambda = 1e-3;
                    continue;
                }
                break;
            }
            let prev = cost;
            (cost, jtj, jtr, cov) =
                self.normal_equations(&wrist, &q, patches, omega, clear, true, &mut cache);
            if prev - cost < 1e-12 * prev.max(1e-12) {
                if hold {
                    holding = false;
                    continue;
                }
                break;
            }
        }
        Fit {
            wrist,
            q,
            cost,
            coverage_rms_m: cov,
        }
    }

    /// Cost `Σ r²` and, when `jac`, the normal equations `JᵀJ`, `Jᵀr` and the coverage RMS.
    #[allow(clippy::type_complexity)]
    #[allow(clippy::too_many_arguments)]
    fn normal_equations(
        &self,
        wrist: &Pose,
        q: &[f64],
        patches: &[(u8, Vec<usize>)],
        omega: &[u8],
        clear: &[bool],
        jac: bool,
        cache: &mut SdfCache,
    ) -> (f64, DMatrix<f64>, DVector<f64>, f64) {
        let s = &self.settings;
        let n = 6 + self.hand.dof();
        let cloud = &self.obj.cloud;
        let fk = self.hand.forward(q);
        let sp = &self.hand.surface_points;
        let world: Vec<P3> = sp.iter().map(|h| wrist * (fk[h.link] * h.p_link)).collect();
        // outward normals in the object frame, only for the facing test
        let world_n: Vec<V3> = if s.facing_cos.is_some() {
            sp.iter()
                .map(|h| wrist.rotation * (fk[h.link].rotation * h.n_link))
                .collect()
        } else {
            Vec::new()
        };
        let m = if jac { n } else { 0 };
        let mut jtj = DMatrix::<f64>::zeros(m, m);
        let mut jtr = DVector::<f64>::zeros(m);
        let mut cost = 0.0;
        // one residual r with gradient direction `dir` (object frame) at hand surface point `i`
        let mut add = |r: f64, dir: &V3, i: usize, cost: &mut f64| {
            *cost += r * r;
            if jac {
                let (_, j) = self
                    .hand
                    .object_point_jacobian(wrist, &fk, sp[i].link, &sp[i].p_link);
                let row = dir.transpose() * j;
                for a in 0..n {
                    jtr[a] += row[a] * r;
                    for b in a..n {
                        jtj[(a, b)] += row[a] * row[b];
                    }
                }
            }
        };
        // coverage: each sampled patch point has a finger point within `cover_tangent_m` along
        // the surface and `cover_normal_m` off it (hinges, so a covered point costs nothing)
        let (mut cov_sum, mut cov_n) = (0.0, 0usize);
        for (c, idx) in patches {
            let fingers = &self.finger_points[slot(*c)];
            let scale = s.w_cover / (idx.len() as f64).sqrt();
            for &pi in idx {
                let (o, no) = (cloud.points[pi], cloud.normals[pi]);
                // the nearest finger point, among those facing the patch point when
                // `facing_cos` is set (Rusinkiewicz & Levoy's normal compatibility), else any
                let dist = |a: &usize| (world[*a] - o).norm_squared();
                let facing = |a: &usize| s.facing_cos.is_none_or(|c| world_n[*a].dot(&no) <= c);
                let h = fingers
                    .iter()
                    .copied()
                    .filter(facing)
                    .min_by(|a, b| dist(a).total_cmp(&dist(b)))
                    .or_else(|| fingers.iter().copied().min_by(|a, b| dist(a).total_cmp(&dist(b))))
                    .expect("finger points");
                let w = world[h] - o;
                cov_sum += w.norm_squared();
                cov_n += 1;
                let a = w.dot(&no);
                let t = w - no * a;
                if a.abs() > s.cover_normal_m {
                    add(
                        scale * (a.abs() - s.cover_normal_m),
                        &(no * (scale * a.signum())),
                        h,
                        &mut cost,
                    );
                }
                let tn = t.norm();
                if tn > s.cover_tangent_m {
                    add(
                        scale * (tn - s.cover_tangent_m),
                        &(t * (scale / tn)),
                        h,
                        &mut cost,
                    );
                }
            }
        }
        // penetration and clearance over the hand surface points
        let reach = crate::labels::MapSettings::default().tau_m + 0.002;
        let thr = crate::labels::MapSettings::default().contact_threshold_m;
        // no residual is active beyond the clearance and the contact threshold
        let active = s.clearance_m.max(thr);
        for (i, h) in sp.iter().enumerate() {
            if cache.d[i] - (world[i] - cache.pos[i]).norm() > active {
                continue;
            }
            let (d, g) = self.sdf.distance_and_gradient(&world[i]);
            cache.pos[i] = world[i];
            cache.d[i] = d;
            if d > active {
                continue;
            }
            // r = Σ w·(d − offset) over the active terms, so ∂r/∂d = Σ w
            let (mut r, mut dr) = (0.0, 0.0);
            if d < 0.0 {
                r += s.w_pen * d;
                dr += s.w_pen;
            }
            if clear[i] {
                r += s.w_clear * (d - s.clearance_m);
                dr += s.w_clear;
            } else if h.class > 0 && d < thr {
                // a map finger touching where its class is not
                let mut near = false;
                self.grid.for_each_near(&world[i], reach, |pi| {
                    near |= omega[pi] == h.class || omega[pi] == ANY_FINGER
                });
                if !near {
                    r += s.w_clear * (d - thr);
                    dr += s.w_clear;
                }
            }
            if dr != 0.0 {
                add(r, &(g * dr), i, &mut cost);
            }
        }
        // the plane (a table): every hand point stays on its side, with the clearance
        if let Some(pl) = &s.plane {
            let nrm = V3::from(pl.normal);
            for (i, w) in world.iter().enumerate() {
                let h = nrm.dot(&w.coords) + pl.offset_m;
                if h < pl.clearance_m {
                    add(s.w_clear * (h - pl.clearance_m), &(nrm * s.w_clear), i, &mut cost);
                }
            }
        }
        // self-collision: every counted pair of the hand's shapes closer than the margin; the
        // wrist moves both shapes alike, so only the joints change their distance
        // (∂d/∂q = nᵀ(J_b − J_a) at the two nearest points, wrist frame)
        if s.w_self > 0.0 {
            let dof = self.hand.dof();
            for c in self.self_collision.contacts(&fk, s.self_margin_m) {
                let r = s.w_self * (c.distance_m - s.self_margin_m);
                cost += r * r;
                if jac {
                    let (la, lb) = c.links;
                    let (_, ja) = self
                        .hand
                        .tree
                        .point_jacobian(&fk, la, &(fk[la].inverse() * c.point_a));
                    let (_, jb) = self
                        .hand
                        .tree
                        .point_jacobian(&fk, lb, &(fk[lb].inverse() * c.point_b));
                    let row = c.normal.transpose() * (jb - ja) * s.w_self;
                    for a in 0..dof {
                        jtr[6 + a] += row[a] * r;
                        for b in a..dof {
                            jtj[(6 + a, 6 + b)] += row[a] * row[b];
                        }
                    }
                }
            }
        }
        // a weak pull of the joints toward the open pose, the synthesis prior, to choose among
        // the many joint configurations that touch the same patches
        if s.w_open > 0.0 {
            for (k, (qk, ok)) in q.iter().zip(&self.hand.open_pose).enumerate() {
                let r = s.w_open * (qk - ok);
                cost += r * r;
                if jac {
                    jtr[6 + k] += s.w_open * r;
                    jtj[(6 + k, 6 + k)] += s.w_open * s.w_open;
                }
            }
        }
        if jac {
            for a in 0..n {
                for b in 0..a {
                    jtj[(a, b)] = jtj[(b, a)];
                }
            }
        }
        (
            cost,
            jtj,
            jtr,
            if cov_n > 0 {
                (cov_sum / cov_n as f64).sqrt()
            } else {
                0.0
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use crate::rng::RngExt;

    use super::{P3, SdfCache};
    use crate::assets::object_db::{ObjectDbSettings, discover, prepare};
    use crate::detect::{DetectSettings, Detector};
    use crate::grasp::sdf::ObjectSdf;
    use crate::grasp::synth::SynthSettings;
    use crate::hand::{SelfCollision, builtin};
    use crate::math::{Pose, Translation3};

    /// Far from the object, with no map, the fit's only residuals are the self-collision ones:
    /// their Gauss–Newton gradient `Jᵀr` is half the finite-difference gradient of the cost
    /// over the joints (and zero over the wrist), and a fit from a configuration whose fingers
    /// overlap each other ends with the overlap gone.
    #[test]
    fn the_self_collision_residual_has_the_gradient_of_its_cost_and_removes_overlaps() {
        let s = ObjectDbSettings::default();
        let (entries, _) = discover(&s);
        let o = prepare(&entries[0], &s).expect("prepares");
        let sdf = ObjectSdf::new(&o);
        for hname in ["leap", "dlr_hit2"] {
            let hand = builtin::load(hname).expect("hand");
            let det = Detector::new(
                &o,
                &hand,
                &sdf,
                DetectSettings {
                    label: SynthSettings {
                        q1: None,
                        ..Default::default()
                    },
                    ..Default::default()
                },
            );
            let selfc = SelfCollision::new(&hand);
            let far = Pose::from_parts(
                Translation3::new(1.0, 0.0, 0.0),
                crate::math::UnitQuaternion::identity(),
            );
            let (lo, hi) = hand.tree.limits();
            let mut rng = crate::rng::stream(3, crate::rng::Stage::Learn, 0);
            // a configuration whose fingers overlap each other by more than 2 mm
            let q = (0..10_000)
                .map(|_| {
                    (0..hand.dof())
                        .map(|k| lo[k] + (hi[k] - lo[k]) * rng.random::<f64>())
                        .collect::<Vec<f64>>()
                })
                .find(|q| selfc.deepest_overlap_m(&hand.forward(q)) > 0.002)
                .expect("a self-colliding configuration");
            let omega = vec![0u8; o.cloud.points.len()];
            let clear = vec![false; hand.surface_points.len()];
            let cost_at = |q: &[f64]| {
                let mut cache = SdfCache {
                    pos: vec![P3::origin(); hand.surface_points.len()],
                    d: vec![f64::NEG_INFINITY; hand.surface_points.len()],
                };
                det.normal_equations(&far, q, &[], &omega, &clear, true, &mut cache)
            };
            let (c0, _, jtr, _) = cost_at(&q);
            assert!(c0 > 0.0);
            for a in 0..6 {
                assert_eq!(
                    jtr[a], 0.0,
                    "{hname}: the wrist does not move the hand's shapes against each other"
                );
            }
            let fd: Vec<f64> = (0..hand.dof())
                .map(|k| {
                    let h = 1e-6;
                    let (mut qp, mut qm) = (q.clone(), q.clone());
                    qp[k] += h;
                    qm[k] -= h;
                    (cost_at(&qp).0 - cost_at(&qm).0) / (2.0 * h)
                })
                .collect();
            // within 3 % of the gradient's norm (EPA's penetration depths converge to a tolerance)
            let norm = fd.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!(norm > 0.0);
            for (k, fd) in fd.iter().enumerate() {
                assert!(
                    (2.0 * jtr[6 + k] - fd).abs() <= 0.03 * norm,
                    "{hname} joint {k}: Gauss–Newton {} vs finite differences {fd} (gradient norm {norm})",
                    2.0 * jtr[6 + k]
                );
            }
            let fit = det.fit(far, q, &[], &omega, &clear, 100, false);
            let left = selfc.deepest_overlap_m(&hand.forward(&fit.q));
            assert!(
                left <= 1e-4,
                "{hname}: {:.2} mm of self-overlap left after the fit",
                left * 1e3
            );
        }
    }
}
