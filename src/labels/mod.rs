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

/// `min_h D(o, h)` for every object point, exact. Hand points are scanned in a fixed order
/// (nearest hand point to the object's centroid first, so a small bound is found early); a pair
/// is skipped without the exponential when `‖h − o‖` or the bound `‖h − o‖·(1 + γ(1 − cos))`
/// (from `eˣ ≥ 1 + x`) already reaches the best aligned distance, since both bound `D` below.
pub fn min_aligned_distances(obj_pts: &[P3], obj_nrm: &[V3], hand_pts: &[P3], gamma: f64) -> Vec<f64> {
    if hand_pts.is_empty() {
        return vec![f64::INFINITY; obj_pts.len()];
    }
    let centroid = obj_pts.iter().map(|p| p.coords).sum::<V3>() / obj_pts.len().max(1) as f64;
    let mut order: Vec<(f64, [f64; 3])> = hand_pts.iter().map(|h| ((h.coords - centroid).norm_squared(), [h.x, h.y, h.z])).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let hs: Vec<[f64; 3]> = order.into_iter().map(|x| x.1).collect();
    obj_pts
        .iter()
        .zip(obj_nrm)
        .map(|(o, n)| {
            let mut best = f64::INFINITY;
            let mut best2 = f64::INFINITY;
            for h in &hs {
                let v = [h[0] - o.x, h[1] - o.y, h[2] - o.z];
                let d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                if d2 >= best2 {
                    continue;
                }
                let d = d2.sqrt();
                let cos = (v[0] * n.x + v[1] * n.y + v[2] * n.z) / (d + 1e-5);
                // exp(x) ≥ 1 + x gives D ≥ d·(1 + γ(1 − cos)): skip the exponential when that
                // bound cannot beat the best
                if d * (1.0 + gamma * (1.0 - cos)) >= best {
                    continue;
                }
                let dd = d * (gamma * (1.0 - cos)).exp();
                if dd < best {
                    best = dd;
                    best2 = dd * dd;
                }
            }
            best
        })
        .collect()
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
