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

mod packet;
mod tree;

pub use packet::Isa;

use crate::geometry::grid::PointGrid;
use crate::math::Portable as _;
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
        Self {
            gamma: 2.0,
            scale: 10.0,
            contact_threshold_m: 0.005,
            tau_m: 0.005,
        }
    }
}

/// The aligned distance `D(o, h)`, m.
pub fn aligned_distance(o: &P3, n_o: &V3, h: &P3, gamma: f64) -> f64 {
    let v = h - o;
    let d = v.norm();
    let cos = v.dot(n_o) / (d + 1e-5);
    d * (gamma * (1.0 - cos)).exp_p()
}

/// Contact value from a smallest aligned distance.
pub fn contact_value(d_min: f64, scale: f64) -> f64 {
    let s = 1.0 / (1.0 + (-scale * d_min.max(0.0).sqrt()).exp_p());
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
    (d * exp_lower(x) <= u).then(|| d * x.exp_p())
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
    if let Some((_, ab)) = LAST
        .lock()
        .ok()
        .and_then(|g| *g)
        .filter(|(bits, _)| *bits == gamma.to_bits())
    {
        return ab;
    }
    const SAMPLES: usize = 8192;
    let dc = 2.0 / SAMPLES as f64;
    let cs: Vec<(f64, f64)> = (0..=SAMPLES)
        .map(|i| -1.0 + dc * i as f64)
        .map(|c| (c, (-gamma * (1.0 - c)).exp_p()))
        .collect();
    let ab = (0..=25)
        .map(|k| {
            let a = 0.02 * k as f64;
            let m2 = cs
                .iter()
                .map(|&(c, r)| r * r - 2.0 * a * r * c + a * a)
                .fold(a * a, f64::max);
            let slack = (2.0 * gamma + 2.0 * a * (1.0 + gamma)) * dc / 2.0;
            (a, (m2 + slack).sqrt() + 1e-4)
        })
        .fold(
            (0.0, f64::INFINITY),
            |best, ab| if ab.1 < best.1 { ab } else { best },
        );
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
/// boxes (leaves of 8). The object points are taken in an order coherent in position and
/// normal, in packets of 8 consecutive points that walk the tree together, nearer child first
/// (`packet.rs`, vector instructions across the packet): a node is skipped when its box misses
/// the egg's ball of every point of the packet for its best `U` so far (`B(o, U)` below 1 mm).
/// At a leaf, a point of the packet goes on only if a lower bound of `D` over the leaf's box is
/// below its `U`; then the hand points inside both its balls are tested, and the exponential is
/// taken only where the polynomial lower bound of `D` ([`exp_lower`]) is below `U`. Only `U` is
/// returned, so which of several equal hand points is kept does not matter. Each packet starts
/// from upper bounds of `D` over the leaves that held the previous packet's nearest hand
/// points, so the balls are small from the start.
pub fn min_aligned_distances(obj_pts: &[P3], obj_nrm: &[V3], hand_pts: &[P3], gamma: f64) -> Vec<f64> {
    min_aligned_distances_with(obj_pts, obj_nrm, hand_pts, gamma, Isa::Best)
}

/// [`min_aligned_distances`] on the chosen instruction set (for tests: every path gives the
/// same values).
#[doc(hidden)]
pub fn min_aligned_distances_with(
    obj_pts: &[P3],
    obj_nrm: &[V3],
    hand_pts: &[P3],
    gamma: f64,
    isa: Isa,
) -> Vec<f64> {
    if hand_pts.is_empty() {
        return vec![f64::INFINITY; obj_pts.len()];
    }
    if !(0.0..f64::INFINITY).contains(&gamma) {
        // the balls assume D ≥ ‖h − o‖ and a bounded region
        return min_aligned_distances_brute_force(obj_pts, obj_nrm, hand_pts, gamma);
    }
    let (a, b) = egg_ball(gamma);
    let egg = packet::Egg {
        gamma,
        a,
        b,
        grow: gamma * 1e-5 * (2.0 * gamma).exp_p(),
    };
    let ht = tree::BoxTree::new(hand_pts, HAND_LEAF);
    let order = tree::coherent_order(obj_pts, obj_nrm, NORMAL_WEIGHT_M);
    let mut out = vec![f64::INFINITY; obj_pts.len()];
    packet::run(obj_pts, obj_nrm, &order, &ht, egg, &mut out, isa);
    out
}

/// Brute-force `min_h D(o, h)` (all pairs), the oracle for tests.
pub fn min_aligned_distances_brute_force(
    obj_pts: &[P3],
    obj_nrm: &[V3],
    hand_pts: &[P3],
    gamma: f64,
) -> Vec<f64> {
    obj_pts
        .iter()
        .zip(obj_nrm)
        .map(|(o, n)| {
            hand_pts
                .iter()
                .map(|h| aligned_distance(o, n, h, gamma))
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// The contact distance map Ω_d over the object cloud.
pub fn contact_distance_map(obj_pts: &[P3], obj_nrm: &[V3], hand_pts: &[P3], s: &MapSettings) -> Vec<f32> {
    min_aligned_distances(obj_pts, obj_nrm, hand_pts, s.gamma)
        .into_iter()
        .map(|d| contact_value(d, s.scale) as f32)
        .collect()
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
pub fn contact_semantic_map(
    obj_pts: &[P3],
    obj_nrm: &[V3],
    hand: &LabelledHandPoints,
    s: &MapSettings,
) -> (Vec<u8>, Vec<bool>) {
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
            let bound = if s.gamma >= 0.0 {
                eps.min(s.contact_threshold_m) * (1.0 + 1e-12)
            } else {
                f64::INFINITY
            };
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
    pub const ALL: [GraspType; 6] = [
        GraspType::Pinch,
        GraspType::Tripod,
        GraspType::Precision,
        GraspType::Power,
        GraspType::Lateral,
        GraspType::Other,
    ];

    /// The type type-aware synthesis can be asked for under this name (every type but
    /// `other`).
    pub fn requestable(name: &str) -> Option<GraspType> {
        Self::ALL
            .into_iter()
            .filter(|t| *t != GraspType::Other)
            .find(|t| t.name() == name)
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

/// Classify a grasp from the fingers that touch and its palm contact.
pub fn grasp_type(fingers: FingerSet, palm: bool) -> GraspType {
    let thumb = fingers.contains(1);
    let total = fingers.len();
    let others = total - u32::from(thumb);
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

/// A set of finger classes 1 (thumb) … 5 (little), stored as a bitmask with bit `c − 1` for
/// class `c` (the `contact_fingers` column's encoding): the fingers a map labels, a hand has,
/// a grasp touches with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct FingerSet(u8);

impl FingerSet {
    /// No finger.
    pub const EMPTY: Self = Self(0);

    /// The set of a bitmask (bit `c − 1` for class `c`; bits above class 5 are dropped).
    pub fn from_bits(bits: u8) -> Self {
        Self(bits & 0b1_1111)
    }

    /// The bitmask (bit `c − 1` for class `c`).
    pub fn bits(self) -> u8 {
        self.0
    }

    /// The set of one class; empty for a value that is not a finger class (0, the palm, 6+).
    pub fn of(class: u8) -> Self {
        if (1..=5).contains(&class) {
            Self(1 << (class - 1))
        } else {
            Self::EMPTY
        }
    }

    /// Whether finger class `class` is in the set.
    pub fn contains(self, class: u8) -> bool {
        self.0 & Self::of(class).0 != 0
    }

    /// Add class `class` (a value that is not a finger class adds nothing).
    pub fn insert(&mut self, class: u8) {
        self.0 |= Self::of(class).0;
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Number of fingers in the set.
    pub fn len(self) -> u32 {
        self.0.count_ones()
    }

    /// The classes in the set, ascending.
    pub fn classes(self) -> impl Iterator<Item = u8> {
        (1..=5u8).filter(move |&c| self.contains(c))
    }

    /// Fingers in both sets.
    pub fn intersection(self, other: Self) -> Self {
        Self(self.0 & other.0)
    }

    /// Fingers of `self` not in `other`.
    pub fn difference(self, other: Self) -> Self {
        Self(self.0 & !other.0)
    }
}

impl FromIterator<u8> for FingerSet {
    /// The finger classes among the values (others — 0, palm markers — are skipped).
    fn from_iter<I: IntoIterator<Item = u8>>(iter: I) -> Self {
        let mut s = Self::EMPTY;
        for c in iter {
            s.insert(c);
        }
        s
    }
}

impl std::fmt::Binary for FingerSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Binary::fmt(&self.0, f)
    }
}

/// Fingers present in a semantic map (values 1..=5; others are not fingers).
pub fn fingers_in_map(map: &[u8]) -> FingerSet {
    map.iter().copied().collect()
}

/// IoU of class `c` between two maps: the points both label `c` over the points either does
/// (1 when neither does).
pub fn class_iou(a: &[u8], b: &[u8], c: u8) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x == c && **y == c).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x == c || **y == c).count();
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// Mean over the fingers in `fingers` of the per-class IoU between two maps ([`class_iou`]);
/// 0 for an empty set.
pub fn map_iou(a: &[u8], b: &[u8], fingers: FingerSet) -> f64 {
    if fingers.is_empty() {
        return 0.0;
    }
    fingers.classes().map(|c| class_iou(a, b, c)).sum::<f64>() / f64::from(fingers.len())
}

/// How far finger class `c` of `got` lands from its patch in `truth`, m: the smallest distance
/// between a point `got` labels `c` and a point `truth` labels `c` (`points` is the cloud both
/// maps label; 0 where they share a point, infinite when either has no point of class `c`).
pub fn patch_distance_m(points: &[P3], truth: &[u8], got: &[u8], c: u8) -> f64 {
    let of = |m: &[u8]| -> Vec<P3> {
        points
            .iter()
            .zip(m)
            .filter(|(_, k)| **k == c)
            .map(|(p, _)| *p)
            .collect()
    };
    let (want, have) = (of(truth), of(got));
    want.iter()
        .flat_map(|a| have.iter().map(move |b| (a - b).norm()))
        .fold(f64::INFINITY, f64::min)
}

/// Issue #45's detection criterion: `got` touches with exactly the fingers of `truth`, and each
/// of them within `tol_m` of its patch in `truth` ([`patch_distance_m`]; the 1 cm).
pub fn fingers_on_patches(points: &[P3], truth: &[u8], got: &[u8], tol_m: f64) -> bool {
    let fingers = fingers_in_map(truth);
    fingers_in_map(got) == fingers
        && fingers
            .classes()
            .all(|c| patch_distance_m(points, truth, got, c) <= tol_m)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grasp_type_rules() {
        assert_eq!(grasp_type(FingerSet::from_bits(0b00011), false), GraspType::Pinch);
        assert_eq!(
            grasp_type(FingerSet::from_bits(0b00111), false),
            GraspType::Tripod
        );
        assert_eq!(
            grasp_type(FingerSet::from_bits(0b01111), false),
            GraspType::Precision
        );
        assert_eq!(
            grasp_type(FingerSet::from_bits(0b11111), false),
            GraspType::Precision
        );
        assert_eq!(grasp_type(FingerSet::from_bits(0b00111), true), GraspType::Power);
        assert_eq!(grasp_type(FingerSet::from_bits(0b01110), true), GraspType::Power);
        assert_eq!(grasp_type(FingerSet::from_bits(0b00011), true), GraspType::Other);
        assert_eq!(
            grasp_type(FingerSet::from_bits(0b00110), false),
            GraspType::Lateral
        );
        assert_eq!(grasp_type(FingerSet::from_bits(0b00010), false), GraspType::Other);
        assert_eq!(grasp_type(FingerSet::from_bits(0), false), GraspType::Other);
    }

    /// Points 1 cm apart on a line: a thumb patch at 0–1 cm and an index patch at 5 cm. A map
    /// with its thumb at 3 cm (2 cm from the patch) is off it at 1 cm and on it at 2.1 cm; a
    /// missing or an extra finger is never on the patches.
    #[test]
    fn fingers_on_patches_follows_its_definition() {
        let points: Vec<P3> = (0..8).map(|i| P3::new(0.01 * i as f64, 0.0, 0.0)).collect();
        let truth = [1, 1, 0, 0, 0, 2, 0, 0];
        assert_eq!(patch_distance_m(&points, &truth, &truth, 1), 0.0);
        assert!(fingers_on_patches(&points, &truth, &truth, 0.0));
        // the thumb at 3 cm: 2 cm from the patch's nearer end
        let moved = [0, 0, 0, 1, 0, 2, 0, 0];
        assert!((patch_distance_m(&points, &truth, &moved, 1) - 0.02).abs() < 1e-12);
        assert!(!fingers_on_patches(&points, &truth, &moved, 0.01));
        assert!(fingers_on_patches(&points, &truth, &moved, 0.021));
        let missing = [1, 1, 0, 0, 0, 0, 0, 0];
        assert_eq!(patch_distance_m(&points, &truth, &missing, 2), f64::INFINITY);
        assert!(!fingers_on_patches(&points, &truth, &missing, 1.0));
        let extra = [1, 1, 0, 0, 0, 2, 3, 0];
        assert!(
            !fingers_on_patches(&points, &truth, &extra, 1.0),
            "a finger the map has not"
        );
    }
}
