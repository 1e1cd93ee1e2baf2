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

mod tree;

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

/// A lower bound of `eˣ` for `x ≥ 0` without the exponential: `(1 + y + y²/2 + y³/6)⁴` with
/// `y = x/4` (the cubic Taylor polynomial bounds `eʸ` below for `y ≥ 0`; within 8 % of `eˣ` at
/// `x = 4`, the largest value with γ = 2), shaved by 1e-12 relative against rounding.
#[inline]
fn exp_lower(x: f64) -> f64 {
    let y = 0.25 * x.max(0.0);
    let p = 1.0 + y * (1.0 + y * (0.5 + y * (1.0 / 6.0)));
    let p2 = p * p;
    p2 * p2 * (1.0 - 1e-12)
}

/// A lower bound of `D(o, h)` over a box of hand points: with `d` the distance from `o` to the
/// box, `s` the box's support along `n_o` (the largest `(h − o)·n_o`) and `d_max` the farthest
/// corner, `cos ≤ s/d` when `s > 0`, and `cos ≤ s/(d_max + 1e-5)` otherwise (the `1e-5` can only
/// raise a negative cosine as far as that), so `D ≥ d·e^{γ(1 − cos)}`, bounded below by
/// [`exp_lower`].
#[inline]
fn box_bound((lo, hi): &([f64; 3], [f64; 3]), o: &[f64; 3], n: &[f64; 3], gamma: f64) -> f64 {
    let (mut d2, mut f2, mut sup) = (0.0, 0.0, 0.0);
    for k in 0..3 {
        let (a, b) = (lo[k] - o[k], hi[k] - o[k]);
        let t = a.max(0.0) + b.min(0.0);
        d2 += t * t;
        let f = a.abs().max(b.abs());
        f2 += f * f;
        sup += (a * n[k]).max(b * n[k]);
    }
    let d = d2.sqrt();
    if d <= 0.0 {
        return 0.0;
    }
    let cos_ub = if sup > 0.0 { (sup / d).min(1.0) } else { sup / (f2.sqrt() + 1e-5) };
    d * exp_lower(gamma * (1.0 - cos_ub)) * (1.0 - 1e-12)
}

/// Squared distance, m².
#[inline]
fn d2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2])
}

/// `D(o, h)` (the same expression as [`aligned_distance`]), or `None` when its polynomial lower
/// bound `‖h − o‖·exp_lower(x)` already exceeds `u` (no exponential then).
#[inline]
fn aligned_below(h: &[f64; 3], o: &[f64; 3], n: &[f64; 3], gamma: f64, u: f64) -> Option<f64> {
    let v = [h[0] - o[0], h[1] - o[1], h[2] - o[2]];
    let d = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let x = gamma * (1.0 - (v[0] * n[0] + v[1] * n[1] + v[2] * n[2]) / (d + 1e-5));
    (d * exp_lower(x) <= u).then(|| d * x.exp())
}

/// Leaf size of the hand-point tree of [`min_aligned_distances`].
const HAND_LEAF: usize = 8;
/// Metres per unit of normal when the object points are ordered by position and normal.
const NORMAL_WEIGHT_M: f64 = 0.03;

/// The ball that holds the region `D(o, ·) < U` (the "egg": along the normal it reaches `U`,
/// sideways `U·e^{−γ}`, behind `U·e^{−2γ}`), ignoring the `1e-5` of the cosine: centre
/// `o + a·U·n_o`, radius `b·U`. Returns `(a, b)`, the `a` in 0, 0.02 … 0.5 with the smallest
/// `b`. The region's boundary in a direction of cosine `c` to the normal is at distance
/// `r(c) = e^{−γ(1 − c)}·U`; the squared distance from the centre, `r² − 2·a·r·c + a²`, is
/// maximised over 8193 values of `c`; between two samples it can exceed the larger one by at
/// most `|d/dc| · Δc/2 ≤ (2γ + 2a(1 + γ))·Δc/2`, which is added, and the radius enlarged by a
/// further 1e-4·U. Cached for the last γ.
fn egg_ball(gamma: f64) -> (f64, f64) {
    static LAST: std::sync::Mutex<Option<(u64, (f64, f64))>> = std::sync::Mutex::new(None);
    if let Some((_, ab)) = LAST.lock().ok().and_then(|g| *g).filter(|(bits, _)| *bits == gamma.to_bits()) {
        return ab;
    }
    const SAMPLES: usize = 8192;
    let dc = 2.0 / SAMPLES as f64;
    let cs: Vec<(f64, f64)> = (0..=SAMPLES).map(|i| -1.0 + dc * i as f64).map(|c| (c, (-gamma * (1.0 - c)).exp())).collect();
    let ab = (0..=25)
        .map(|k| {
            let a = 0.02 * k as f64;
            let m2 = cs.iter().map(|&(c, r)| r * r - 2.0 * a * r * c + a * a).fold(a * a, f64::max);
            let slack = (2.0 * gamma + 2.0 * a * (1.0 + gamma)) * dc / 2.0;
            (a, (m2 + slack).sqrt() + 1e-4)
        })
        .fold((0.0, f64::INFINITY), |best, ab| if ab.1 < best.1 { ab } else { best });
    if let Ok(mut g) = LAST.lock() {
        *g = Some((gamma.to_bits(), ab));
    }
    ab
}

/// `min_h D(o, h)` for every object point, exact (the same pair values as the brute force).
///
/// Every `h` with `D(o, h) < U` lies in `B(o, U)` (as `D ≥ ‖h − o‖`) and in the ball of
/// [`egg_ball`] around `o + a·U·n_o`, dilated by `m = γ·1e-5·exp(γ·1e-5·e^{2γ}/U)` for the
/// `1e-5` of the cosine (which only lets the region grow behind the point, by at most `m`; for
/// `U < 1 mm` only the first ball is used). The hand points sit in a k-d tree with bounding
/// boxes (leaves of 8); each object point walks it, nearer child first, skipping
/// every node whose box misses the egg's ball for the best `U` so far (`B(o, U)` below 1 mm),
/// and evaluates the hand points inside both balls: a leaf first has to pass [`box_bound`], and
/// the exponential is taken only where the polynomial lower bound of `D` is below `U`.
/// Only `U` is returned, so which of several equal hand points is kept does not matter.
/// The object points are visited in an order coherent in position and normal, and each starts
/// from `U` = the best over the previous point's nearest hand point and its leaf-mates, so the
/// balls are small from the start.
pub fn min_aligned_distances(obj_pts: &[P3], obj_nrm: &[V3], hand_pts: &[P3], gamma: f64) -> Vec<f64> {
    if hand_pts.is_empty() {
        return vec![f64::INFINITY; obj_pts.len()];
    }
    if !(0.0..f64::INFINITY).contains(&gamma) {
        // the balls assume D ≥ ‖h − o‖ and a bounded region
        return min_aligned_distances_brute_force(obj_pts, obj_nrm, hand_pts, gamma);
    }
    let (ea, eb) = egg_ball(gamma);
    let eps_grow = gamma * 1e-5 * (2.0 * gamma).exp();
    let ht = tree::BoxTree::new(hand_pts, HAND_LEAF);
    let order = tree::coherent_order(obj_pts, obj_nrm, NORMAL_WEIGHT_M);
    let mut out = vec![f64::INFINITY; obj_pts.len()];
    let mut stack: Vec<u32> = Vec::with_capacity(64);
    let mut prev: Option<usize> = None;
    // the leaf that holds each hand point (tree order)
    let mut leaf_of = vec![0u32; ht.pts.len()];
    for (i, &[s0, s1, l, _]) in ht.nodes.iter().enumerate() {
        if l == 0 {
            leaf_of[s0 as usize..s1 as usize].fill(i as u32);
        }
    }
    for &oi in &order {
        let (o, n) = (obj_pts[oi as usize], obj_nrm[oi as usize]);
        let (o3, n3) = ([o.x, o.y, o.z], [n.x, n.y, n.z]);
        // seed: the best of the previous point's nearest hand point and its leaf-mates
        let (mut u, mut arg) = (f64::INFINITY, usize::MAX);
        if let Some(k) = prev {
            let [s0, s1, _, _] = ht.nodes[leaf_of[k] as usize];
            for j in s0 as usize..s1 as usize {
                let Some(dd) = aligned_below(&ht.pts[j], &o3, &n3, gamma, u) else { continue };
                if dd < u {
                    u = dd;
                    arg = j;
                }
            }
        }
        // the egg's ball for the current u: centre q, radius rq (infinite where only B(o, u) holds)
        let ball_for = |u: f64| -> ([f64; 3], f64) {
            let x = eps_grow / u;
            if !u.is_finite() || u < 1e-3 || x > 5.0 {
                return (o3, f64::INFINITY);
            }
            ([o3[0] + ea * u * n3[0], o3[1] + ea * u * n3[1], o3[2] + ea * u * n3[2]], eb * u + gamma * 1e-5 * x.exp())
        };
        let (mut q, mut rq) = ball_for(u);
        // does node i's box meet the egg's ball? (B(o, u) adds little there: with γ = 2 the egg's
        // ball is nearly inside it; an infinite radius, for small u, falls back to B(o, u))
        let meets = |i: u32, q: &[f64; 3], rq: f64, u: f64| {
            let (lo, hi) = &ht.boxes[i as usize];
            let (c, r) = if rq.is_finite() { (q, rq) } else { (&o3, u) };
            let mut a = 0.0;
            for d in 0..3 {
                let t = c[d].clamp(lo[d], hi[d]) - c[d];
                a += t * t;
            }
            a < r * r
        };
        stack.clear();
        stack.push(0);
        while let Some(ni) = stack.pop() {
            if !meets(ni, &q, rq, u) {
                continue;
            }
            let [s0, s1, l, r] = ht.nodes[ni as usize];
            if l == 0 {
                if box_bound(&ht.boxes[ni as usize], &o3, &n3, gamma) > u {
                    continue;
                }
                for k in s0 as usize..s1 as usize {
                    let h = &ht.pts[k];
                    if d2(h, &o3) >= u * u || d2(h, &q) >= rq * rq {
                        continue;
                    }
                    let Some(dd) = aligned_below(h, &o3, &n3, gamma, u) else { continue };
                    if dd < u {
                        u = dd;
                        arg = k;
                        (q, rq) = ball_for(u);
                    }
                }
            } else {
                // the nearer child (to the egg's ball) on top of the stack
                let (dl, dr) = (d2(&ht.centre(l), &q), d2(&ht.centre(r), &q));
                let (near, far) = if dl <= dr { (l, r) } else { (r, l) };
                if meets(far, &q, rq, u) {
                    stack.push(far);
                }
                if meets(near, &q, rq, u) {
                    stack.push(near);
                }
            }
        }
        out[oi as usize] = u;
        prev = (arg != usize::MAX).then_some(arg);
    }
    out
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
        // o* = argmin D(o, v): only object points within the threshold can have D below it.
        // Object points are skipped (no exponential) where a lower bound of D already exceeds
        // the best so far or the threshold: `‖v − o‖`, then `‖v − o‖·exp_lower(x)` (both lower
        // bounds for γ ≥ 0; a hair of slack against rounding).
        let mut eps = f64::INFINITY;
        let mut arg = usize::MAX;
        let v3 = [v.x, v.y, v.z];
        grid.for_each_near(v, s.contact_threshold_m, |i| {
            let bound = if s.gamma >= 0.0 { eps.min(s.contact_threshold_m) * (1.0 + 1e-12) } else { f64::INFINITY };
            let (o, n) = (&obj_pts[i], &obj_nrm[i]);
            let w = [v3[0] - o.x, v3[1] - o.y, v3[2] - o.z];
            let r2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
            if r2 > bound * bound {
                return;
            }
            let r = r2.sqrt();
            if r * exp_lower(s.gamma * (1.0 - (w[0] * n.x + w[1] * n.y + w[2] * n.z) / (r + 1e-5))) > bound {
                return;
            }
            let d = aligned_distance(o, n, v, s.gamma);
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
    /// Every type, in the order of the enum.
    pub const ALL: [GraspType; 6] = [GraspType::Pinch, GraspType::Tripod, GraspType::Precision, GraspType::Power, GraspType::Lateral, GraspType::Other];

    /// The type type-aware synthesis can be asked for under this name (every type but
    /// `other`).
    pub fn requestable(name: &str) -> Option<GraspType> {
        Self::ALL.into_iter().filter(|t| *t != GraspType::Other).find(|t| t.name() == name)
    }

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
