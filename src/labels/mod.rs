//! Labels of a grasp on the object's canonical cloud (object frame): the contact semantic map Ω
//! (ContactDexNet, Eq. 2), the contact distance map Ω_d (GenDexGrasp's aligned distance), and the
//! grasp type. The exact rules are in `docs/LABELS.md`.
//!
//! # Aligned distance
//! For object point `o` (outward unit normal `n_o`) and hand point `h`:
//! `D(o, h) = ‖h − o‖ · exp(γ (1 − cos))`, `cos = ((h − o)·n_o) / (‖h − o‖ + 1e-5)`, γ = 2.
//! `D ≥ ‖h − o‖`, which lets a grid over the points prune the searches exactly.
//!
//! # Ω (u8 per object point: 0 none, 1 thumb … 5 little)
//! For each hand point `v` of a finger: `o* = argmin_o D(o, v)`, `ε = D(o*, v)`; if `ε` is below
//! the contact threshold (default 5 mm) the hand point touches, at the coarse surface point
//! `p = v − ε·n_{o*}`. Every object point within `τ` (default 5 mm) of such a `p` gets the finger's
//! class; when several fingers claim a point, the finger whose `p` is nearest wins. Palm points
//! follow the same rule into a separate boolean map.
//!
//! # Ω_d (f32 per object point)
//! `C(o) = 1 − 2 (σ(10 √(min_h D(o, h))) − 0.5)` over all hand surface points.

use crate::geometry::grid::PointGrid;
use crate::math::{P3, V3};

/// Settings of the maps.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MapSettings {
    /// γ of the aligned distance (default: `2`).
    pub gamma: f64,
    /// Sigmoid scale of Ω_d (default: `10`).
    pub scale: f64,
    /// A hand point touches when its smallest aligned distance is below this, m (default: `0.005`).
    pub contact_threshold_m: f64,
    /// Object points within τ of a touching hand point's surface point are labelled, m (default: `0.005`).
    pub tau_m: f64,
}

impl Default for MapSettings {
    fn default() -> Self {
        Self { gamma: 2.0, scale: 10.0, contact_threshold_m: 0.005, tau_m: 0.005 }
    }
}

/// The aligned distance `D(o, h)`, m.
pub fn aligned_distance(o: &P3, n_o: &V3, h: &P3, gamma: f64) -> f64 {
    let v = h - o;
    let d = v.norm();
    let cos = v.dot(n_o) / (d + 1e-5);
    d * (gamma * (1.0 - cos)).exp()
}

/// Contact value from a smallest aligned distance.
pub fn contact_value(d_min: f64, scale: f64) -> f64 {
    let s = 1.0 / (1.0 + (-scale * d_min.max(0.0).sqrt()).exp());
    1.0 - 2.0 * (s - 0.5)
}

/// Hand points grouped into k-d leaves (median splits, at most 16 points each) with boxes.
struct Leaves {
    pts: Vec<[f64; 3]>,
    /// (start, end, box min, box max)
    leaves: Vec<(usize, usize, [f64; 3], [f64; 3])>,
}

impl Leaves {
    fn new(hand_pts: &[P3]) -> Self {
        let mut pts: Vec<[f64; 3]> = hand_pts.iter().map(|h| [h.x, h.y, h.z]).collect();
        let mut leaves = Vec::new();
        fn split(pts: &mut [[f64; 3]], offset: usize, leaves: &mut Vec<(usize, usize, [f64; 3], [f64; 3])>) {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for p in pts.iter() {
                for i in 0..3 {
                    lo[i] = lo[i].min(p[i]);
                    hi[i] = hi[i].max(p[i]);
                }
            }
            if pts.len() <= 16 {
                leaves.push((offset, offset + pts.len(), lo, hi));
                return;
            }
            let axis = (0..3).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap_or(0);
            pts.sort_by(|a, b| a[axis].total_cmp(&b[axis]));
            let mid = pts.len() / 2;
            let (a, b) = pts.split_at_mut(mid);
            split(a, offset, leaves);
            split(b, offset + mid, leaves);
        }
        split(&mut pts, 0, &mut leaves);
        Self { pts, leaves }
    }
}

/// `min_h D(o, h)` for every object point, exact. Hand points sit in k-d leaves; a leaf is
/// skipped when a lower bound of `D` over its box cannot beat the best so far: with `d_min`,
/// `d_max` the nearest and farthest box distances and `s` the box's support along the normal,
/// `cos ≤ s / d_max` when `s ≤ 0`, else `cos ≤ min(1, s / d_min)`, and `D ≥ d_min·e^{γ(1 − cos)}`.
/// Inside a leaf, a pair is skipped without the exponential when `‖h − o‖` or
/// `‖h − o‖·(1 + γ(1 − cos))` (from `eˣ ≥ 1 + x`) already reaches the best.
pub fn min_aligned_distances(obj_pts: &[P3], obj_nrm: &[V3], hand_pts: &[P3], gamma: f64) -> Vec<f64> {
    if hand_pts.is_empty() {
        return vec![f64::INFINITY; obj_pts.len()];
    }
    let t = Leaves::new(hand_pts);
    let mut bounds: Vec<(f64, usize)> = Vec::with_capacity(t.leaves.len());
    obj_pts
        .iter()
        .zip(obj_nrm)
        .map(|(o, n)| {
            let o3 = [o.x, o.y, o.z];
            let n3 = [n.x, n.y, n.z];
            bounds.clear();
            for (li, &(_, _, lo, hi)) in t.leaves.iter().enumerate() {
                let (mut dmin2, mut dmax2, mut sup) = (0.0, 0.0, 0.0);
                for i in 0..3 {
                    let (a, b) = (lo[i] - o3[i], hi[i] - o3[i]);
                    let near = if a > 0.0 { a } else if b < 0.0 { b } else { 0.0 };
                    dmin2 += near * near;
                    dmax2 += a.abs().max(b.abs()).powi(2);
                    sup += (a * n3[i]).max(b * n3[i]);
                }
                let (dmin, dmax) = (dmin2.sqrt(), dmax2.sqrt());
                let cos_ub = if sup <= 0.0 { sup / (dmax + 1e-5) } else if dmin > 0.0 { (sup / dmin).min(1.0) } else { 1.0 };
                bounds.push((dmin * (gamma * (1.0 - cos_ub)).exp(), li));
            }
            bounds.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut best = f64::INFINITY;
            let mut best2 = f64::INFINITY;
            for &(lb, li) in &bounds {
                if lb >= best {
                    break;
                }
                let (s0, s1, _, _) = t.leaves[li];
                for h in &t.pts[s0..s1] {
                    let v = [h[0] - o3[0], h[1] - o3[1], h[2] - o3[2]];
                    let d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                    if d2 >= best2 {
                        continue;
                    }
                    let d = d2.sqrt();
                    let cos = (v[0] * n3[0] + v[1] * n3[1] + v[2] * n3[2]) / (d + 1e-5);
                    if d * (1.0 + gamma * (1.0 - cos)) >= best {
                        continue;
                    }
                    let dd = d * (gamma * (1.0 - cos)).exp();
                    if dd < best {
                        best = dd;
                        best2 = dd * dd;
                    }
                }
            }
            best
        })
        .collect()
}

/// Brute-force `min_h D(o, h)` (all pairs), the oracle for tests.
pub fn min_aligned_distances_brute_force(obj_pts: &[P3], obj_nrm: &[V3], hand_pts: &[P3], gamma: f64) -> Vec<f64> {
    obj_pts.iter().zip(obj_nrm).map(|(o, n)| hand_pts.iter().map(|h| aligned_distance(o, n, h, gamma)).fold(f64::INFINITY, f64::min)).collect()
}

/// The contact distance map Ω_d over the object cloud.
pub fn contact_distance_map(obj_pts: &[P3], obj_nrm: &[V3], hand_pts: &[P3], s: &MapSettings) -> Vec<f32> {
    min_aligned_distances(obj_pts, obj_nrm, hand_pts, s.gamma).into_iter().map(|d| contact_value(d, s.scale) as f32).collect()
}

/// Hand surface points with their class (0 for none) and palm flag, object frame.
pub struct LabelledHandPoints<'a> {
    /// Positions, object frame, m.
    pub points: &'a [P3],
    /// Finger class of each point.
    pub class: &'a [u8],
    /// Palm flag of each point.
    pub palm: &'a [bool],
}

/// The contact semantic map Ω (class per object point) and the palm contact map.
pub fn contact_semantic_map(obj_pts: &[P3], obj_nrm: &[V3], hand: &LabelledHandPoints, s: &MapSettings) -> (Vec<u8>, Vec<bool>) {
    let n = obj_pts.len();
    let grid = PointGrid::new(obj_pts, 0.01);
    let mut best: Vec<(f64, u8)> = vec![(f64::INFINITY, 0); n];
    let mut palm = vec![false; n];
    for (k, v) in hand.points.iter().enumerate() {
        let (class, is_palm) = (hand.class[k], hand.palm[k]);
        if class == 0 && !is_palm {
            continue;
        }
        // o* = argmin D(o, v): only object points within the threshold can have D below it
        let mut eps = f64::INFINITY;
        let mut arg = usize::MAX;
        grid.for_each_near(v, s.contact_threshold_m, |i| {
            let d = aligned_distance(&obj_pts[i], &obj_nrm[i], v, s.gamma);
            if d < eps || (d == eps && i < arg) {
                eps = d;
                arg = i;
            }
        });
        if arg == usize::MAX || eps >= s.contact_threshold_m {
            continue;
        }
        let p = v - obj_nrm[arg] * eps;
        grid.for_each_near(&p, s.tau_m, |i| {
            let d = (obj_pts[i] - p).norm();
            if d <= s.tau_m {
                if is_palm {
                    palm[i] = true;
                } else if d < best[i].0 {
                    best[i] = (d, class);
                }
            }
        });
    }
    (best.into_iter().map(|b| b.1).collect(), palm)
}

/// Grasp type from the touching fingers and palm (rules in `docs/LABELS.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspType {
    /// Thumb and one other finger, no palm.
    Pinch,
    /// Thumb and two other fingers, no palm.
    Tripod,
    /// Thumb and three or more fingers, no palm.
    Precision,
    /// Palm and at least three fingers.
    Power,
    /// No thumb: two or more fingers (against each other or the palm), e.g. a key grip's side.
    Lateral,
    /// Anything else (one finger, palm with fewer than three fingers, nothing).
    Other,
}

impl GraspType {
    /// Name used in files.
    pub fn name(self) -> &'static str {
        match self {
            GraspType::Pinch => "pinch",
            GraspType::Tripod => "tripod",
            GraspType::Precision => "precision",
            GraspType::Power => "power",
            GraspType::Lateral => "lateral",
            GraspType::Other => "other",
        }
    }
}

/// Classify a grasp from its finger bitmask (bit `c − 1` for class `c`) and palm contact.
pub fn grasp_type(fingers: u8, palm: bool) -> GraspType {
    let thumb = fingers & 1 != 0;
    let others = (fingers >> 1).count_ones();
    let total = fingers.count_ones();
    if palm && total >= 3 {
        GraspType::Power
    } else if palm {
        GraspType::Other
    } else if thumb && others == 1 {
        GraspType::Pinch
    } else if thumb && others == 2 {
        GraspType::Tripod
    } else if thumb && others >= 3 {
        GraspType::Precision
    } else if !thumb && others >= 2 {
        GraspType::Lateral
    } else {
        GraspType::Other
    }
}

/// Fingers present in a semantic map (bit `c − 1` for class `c`).
pub fn fingers_in_map(map: &[u8]) -> u8 {
    map.iter().filter(|&&c| c > 0).fold(0u8, |m, &c| m | (1 << (c - 1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grasp_type_rules() {
        assert_eq!(grasp_type(0b00011, false), GraspType::Pinch);
        assert_eq!(grasp_type(0b00111, false), GraspType::Tripod);
        assert_eq!(grasp_type(0b01111, false), GraspType::Precision);
        assert_eq!(grasp_type(0b11111, false), GraspType::Precision);
        assert_eq!(grasp_type(0b00111, true), GraspType::Power);
        assert_eq!(grasp_type(0b01110, true), GraspType::Power);
        assert_eq!(grasp_type(0b00011, true), GraspType::Other);
        assert_eq!(grasp_type(0b00110, false), GraspType::Lateral);
        assert_eq!(grasp_type(0b00010, false), GraspType::Other);
        assert_eq!(grasp_type(0, false), GraspType::Other);
    }
}

/// Ω as one-hot rows (classes 0 none … 5 little): how a trainer reads the contact semantic map.
pub fn one_hot(contact_semantic: &[u8]) -> Vec<[f32; 6]> {
    contact_semantic
        .iter()
        .map(|&c| {
            let mut r = [0.0; 6];
            r[(c as usize).min(5)] = 1.0;
            r
        })
        .collect()
}
