//! Grasp detection from a contact semantic map Ω (ContactDexNet, "Grasping Detection from
//! Contact Semantic Maps"): given an object, a hand with a sidecar and a map that labels object
//! points with finger classes, find a wrist pose and joints whose fingers touch the labelled
//! patches, then label the result like a synthesized grasp (pre-grasp, squeeze, Ω, Q1 …).
//!
//! # Method
//! 1. **Correspondences.** For every finger class `c` in the map that the hand has (a map made
//!    with a five-finger hand given to a four-finger hand loses class 5): the patch `P_c` of
//!    object points labelled `c` (object frame), its centroid `o_c` and mean outward normal `n_c`;
//!    on the hand, the centroid `h_c` of finger `c`'s contact candidates and their mean pad
//!    normal `m_c` (wrist frame, at the initial joints).
//! 2. **Initial wrist pose** by rigid alignment (Kabsch): `h_c ↔ o_c` and
//!    `h_c + s·m_c ↔ o_c − s·n_c` (`s` = 2 cm), so a pad faces its patch; with one finger the
//!    hand centre is pulled to the object centroid as a third pair. Starts: the joints at the
//!    open pose and half-way to the middle of their limits, each aligned and then spun about
//!    the mean patch normal at `spins` evenly spaced angles. Every start gets
//!    `screen_iterations`, the best `finish` of them run to `iterations`.
//! 3. **Fit** by damped least squares (Levenberg–Marquardt, adaptive damping) over the wrist
//!    twist and the joints, with the hand's point Jacobians (the kinematics of grasp synthesis).
//!    Residuals, all in metres:
//!    - coverage: for up to `patch_points` points `o` of every patch (farthest-point subset),
//!      the nearest surface point `h` of finger `c`, re-picked every step (ICP-style), must lie
//!      within `cover_normal_m` of `o` along the object normal and within `cover_tangent_m`
//!      along the surface (hinges, just inside the map's own 5 mm thresholds, so a grasp that
//!      produced the map costs nothing); each finger weighs the same;
//!    - penetration: `w_pen · d(h)` for every hand surface point inside the object (`d` < 0, the
//!      object SDF);
//!    - clearance: `w_clear · (d(h) − clearance_m)` for surface points of fingers *not* in the
//!      map, and `w_clear · (d(h) − 5 mm)` for points of a map finger that touch the object
//!      where no point of its class lies within `τ + 2 mm`;
//!    - optionally `w_open · (q − q_open)` (off by default), and a plane to stay above (a
//!      table under the object in a scene, `plane`);
//!    - joint limits by projection after each step.
//!
//!    Two options, off by default: coverage may match only finger points that face the patch
//!    point (`facing_cos`), and each start may move only its joints for its first
//!    `joints_first_iterations` (closing the fingers before the wrist moves).
//! 4. The lowest final cost wins; its grasp is labelled by the synthesizer's own labelling
//!    (pre-grasp, squeeze targets, ε, Q1 when switched on, Ω, Ω_d), and the result says how
//!    well it matches the map (per-finger IoU of its Ω against the input, coverage RMS).
//!
//! # Limits (measured, see `tests/it/detect.rs` and `benches/detect.rs`)
//! A map constrains the contact patches, not the wrist: a finger with three joints can reach a
//! patch from many wrist poses. Refined from the pose that made the map, a valid grasp stays
//! within a few mm and degrees with the same fingers; from the map alone the fit lands within
//! 1 cm and 10° of that pose only in a minority of cases (1 of 6 on `box_002`), usually with the
//! map's fingers but a different wrist. Started 2 cm to the side of that wrist, the fit does
//! not come back (it stays about 2 cm away): this cost is nearly flat along such moves, though
//! the fits it ends in reproduce the map poorly and have a higher synthesis energy than the
//! true grasp (`docs/PIPELINE.md`).
//!
//! Everything is deterministic: no random draws (the subsets are farthest-point samples from a
//! fixed start).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::assets::object_db::PreparedObject;
use crate::grasp::energy::{x_from_pose, GraspEnergy};
use crate::grasp::sdf::ObjectSdf;
use crate::grasp::synth::{Grasp, SynthSettings, Synthesizer};
use crate::hand::HandModel;
use crate::math::{Pose, Translation3, Unit, UnitQuaternion, P3, V3};

/// Detection settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectSettings {
    /// Levenberg–Marquardt iterations per start (default: `150`).
    pub iterations: usize,
    /// Iterations every start gets before the best `finish` starts go on (default: `25`).
    pub screen_iterations: usize,
    /// Starts that run all iterations (default: `2`).
    pub finish: usize,
    /// Spins of the starts about the mean patch normal (default: `6`, every 60°).
    pub spins: usize,
    /// Each start is also tried backed off along the mean patch normal by these distances, m
    /// (default: `[0]`; `[0, 0.03]` closes onto the patches from outside, which did not recover
    /// more grasps in `tests/it/detect.rs`).
    pub backoffs_m: Vec<f64>,
    /// Patch points per finger in the coverage residual (default: `24`).
    pub patch_points: usize,
    /// Weight of the coverage residual (default: `1`).
    pub w_cover: f64,
    /// A patch point is covered by a finger point within this distance along the object's
    /// normal, m (default: `0.002`) …
    pub cover_normal_m: f64,
    /// … and within this distance along the surface, m (default: `0.003`).
    pub cover_tangent_m: f64,
    /// Coverage matches a patch point only to finger points whose outward normal has a cosine
    /// of at most this with the object normal (facing it), when any does (the normal
    /// compatibility of Rusinkiewicz & Levoy's ICP; default: none, every finger point).
    #[serde(default)]
    pub facing_cos: Option<f64>,
    /// Iterations at the beginning of every start that move only the joints, closing the
    /// fingers onto their patches before the wrist moves (default: `0`; the phase ends early
    /// when the joints stall).
    #[serde(default)]
    pub joints_first_iterations: usize,
    /// Weight of the pull of the joints toward the open pose, m per rad (default: `0.003`).
    pub w_open: f64,
    /// Weight of the penetration residual (default: `3`).
    pub w_pen: f64,
    /// Weight of the clearance residual (default: `1`).
    pub w_clear: f64,
    /// Fingers not in the map keep this far from the object, m (default: `0.006`, beyond the
    /// map's 5 mm contact threshold).
    pub clearance_m: f64,
    /// Largest wrist translation per step, m (default: `0.01`), and rotation, rad (`0.1`).
    pub max_step_m: f64,
    /// Largest wrist rotation per step, rad (default: `0.1`).
    pub max_step_rad: f64,
    /// A plane the hand must stay above, e.g. the table under an object in a scene (none by
    /// default): hand points closer to it than its clearance get a clearance residual.
    pub plane: Option<Plane>,
    /// Synthesis settings used to label the result (contact threshold, pre-grasp, squeeze,
    /// ε, Q1 …); their optimiser fields are unused.
    pub label: SynthSettings,
}

impl DetectSettings {
    /// These settings with the two options that detection from a [`WristPrior`] was measured
    /// with (`docs/PIPELINE.md`): patch points matched only to finger points facing them
    /// (`facing_cos = −0.3`) and the joints alone for the first 15 iterations.
    pub fn for_prior(mut self) -> Self {
        self.facing_cos = Some(-0.3);
        self.joints_first_iterations = 15;
        self
    }
}

impl Default for DetectSettings {
    fn default() -> Self {
        Self {
            iterations: 150,
            screen_iterations: 25,
            finish: 2,
            spins: 6,
            backoffs_m: vec![0.0],
            patch_points: 24,
            w_cover: 1.0,
            cover_normal_m: 0.004,
            cover_tangent_m: 0.004,
            w_open: 0.0,
            joints_first_iterations: 0,
            facing_cos: None,
            w_pen: 3.0,
            w_clear: 1.0,
            clearance_m: 0.006,
            max_step_m: 0.01,
            max_step_rad: 0.1,
            label: SynthSettings::default(),
            plane: None,
        }
    }
}

/// A plane in the object frame: the allowed side has `normal · x + offset_m ≥ clearance_m`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// Unit normal, object frame, pointing to the allowed side.
    pub normal: [f64; 3],
    /// Offset, m: `normal · x + offset_m` is the signed height of `x` above the plane.
    pub offset_m: f64,
    /// Clearance kept from the plane, m.
    pub clearance_m: f64,
}

impl Plane {
    /// The table top z = 0 of a scene under an object at `scene_from_object`.
    pub fn table(scene_from_object: &Pose, clearance_m: f64) -> Self {
        let n = scene_from_object.rotation.inverse() * V3::z();
        Self { normal: [n.x, n.y, n.z], offset_m: scene_from_object.translation.vector.z, clearance_m }
    }
}

/// A detected grasp and how well it matches the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// The grasp with all the labels of a synthesized one (`index` is the caller's).
    pub grasp: Grasp,
    /// Finger classes of the map the hand has (bit `c − 1`; 0 for an [`ANY_FINGER`] map).
    pub map_fingers: u8,
    /// Finger classes of the map the hand lacks, ignored (bit `c − 1`).
    pub ignored_fingers: u8,
    /// Root mean square of the coverage residual (patch point → nearest finger point), m.
    pub coverage_rms_m: f64,
    /// Mean over the map's fingers of the IoU between the detected grasp's Ω and the map.
    pub map_iou: f64,
    /// Final least-squares cost of the winning start.
    pub cost: f64,
    /// Which start won.
    pub start: usize,
}

/// Why a map cannot be detected.
#[derive(Debug, Clone, PartialEq)]
pub enum DetectError {
    /// The map's length differs from the object's cloud.
    MapLength {
        /// Map length.
        map: usize,
        /// Cloud length.
        cloud: usize,
    },
    /// No finger class of the map exists on the hand.
    NoFingers,
}

impl std::fmt::Display for DetectError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DetectError::MapLength { map, cloud } => write!(f, "contact map has {map} points but the object cloud has {cloud}"),
            DetectError::NoFingers => write!(f, "the contact map labels no finger this hand has"),
        }
    }
}

impl std::error::Error for DetectError {}

/// Per-(object, hand) detection context, built once and reused for many maps.
pub struct Detector<'a> {
    obj: &'a PreparedObject,
    hand: &'a HandModel,
    sdf: &'a ObjectSdf,
    settings: DetectSettings,
    synth: Synthesizer<'a>,
    /// Surface point indices per class 0..=5, slot 6 every finger's ([`ANY_FINGER`]), slot 7
    /// the palm's palmar side ([`PALM_PATCH`]).
    finger_points: Vec<Vec<usize>>,
    /// Contact candidate indices per class 0..=5, slot 6 every finger's (slot 7 unused).
    finger_candidates: Vec<Vec<usize>>,
    /// Grid over the object cloud.
    grid: crate::geometry::grid::PointGrid,
}

/// Signed distances of the hand surface points at the positions they were last queried at:
/// the SDF is 1-Lipschitz, so a point that moved by `δ` since has `d ≥ d_cached − δ`, and a
/// point still beyond the clearance by that bound needs no new (exact, BVH) query.
struct SdfCache {
    pos: Vec<P3>,
    d: Vec<f64>,
}

struct Fit {
    wrist: Pose,
    q: Vec<f64>,
    cost: f64,
    coverage_rms_m: f64,
}

/// Farthest-point subset of `idx` (by position), starting from the point nearest the centroid.
fn fps_subset(points: &[P3], idx: &[usize], k: usize) -> Vec<usize> {
    if idx.len() <= k {
        return idx.to_vec();
    }
    let c = idx.iter().map(|&i| points[i].coords).sum::<V3>() / idx.len() as f64;
    let first = idx.iter().copied().min_by(|&a, &b| (points[a].coords - c).norm_squared().total_cmp(&(points[b].coords - c).norm_squared())).unwrap_or(idx[0]);
    let mut out = vec![first];
    let mut dist: Vec<f64> = idx.iter().map(|&i| (points[i] - points[first]).norm_squared()).collect();
    while out.len() < k {
        let (j, _) = dist.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0))).unwrap_or((0, &0.0));
        let pick = idx[j];
        out.push(pick);
        for (d, &i) in dist.iter_mut().zip(idx) {
            *d = d.min((points[i] - points[pick]).norm_squared());
        }
    }
    out
}

/// Rigid transform `T` minimising `Σ ‖T a_i − b_i‖²` (Kabsch, reflection-corrected).
pub fn kabsch(a: &[P3], b: &[P3]) -> Pose {
    let n = a.len().max(1) as f64;
    let ca = a.iter().map(|p| p.coords).sum::<V3>() / n;
    let cb = b.iter().map(|p| p.coords).sum::<V3>() / n;
    let mut h = nalgebra::Matrix3::<f64>::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p.coords - ca) * (q.coords - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else { return Pose::translation(cb.x - ca.x, cb.y - ca.y, cb.z - ca.z) };
    let mut d = nalgebra::Matrix3::<f64>::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    let rot = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
    let t = cb - rot * ca;
    Pose::from_parts(Translation3::from(t), rot)
}

/// The value of a finger-agnostic contact map's contact points ("some finger touches here"):
/// give [`Detector::detect`] a map of `0` and `ANY_FINGER` to fit a contact map without finger
/// identities (the GenDexGrasp-style baseline).
pub const ANY_FINGER: u8 = 255;

fn slot(c: u8) -> usize {
    match c {
        ANY_FINGER => 6,
        PALM_PATCH => 7,
        c => c.min(5) as usize,
    }
}

/// The patch of a palm contact map ([`Detector::detect_with_palm`]): covered by the palm's
/// palmar surface points.
const PALM_PATCH: u8 = 254;

fn iou_of_class(a: &[u8], b: &[u8], c: u8) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x == c && **y == c).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x == c || **y == c).count();
    if union == 0 { 1.0 } else { inter as f64 / union as f64 }
}

/// Mean over the classes in `bits` of the IoU of the class between two maps.
pub fn map_iou(a: &[u8], b: &[u8], bits: u8) -> f64 {
    let mut sum = 0.0;
    let mut n = 0;
    for c in 1..=5u8 {
        if bits & (1 << (c - 1)) == 0 {
            continue;
        }
        sum += iou_of_class(a, b, c);
        n += 1;
    }
    if n == 0 { 0.0 } else { sum / n as f64 }
}

impl<'a> Detector<'a> {
    /// Prepare detection for one object and hand (the SDF is the object's, see
    /// [`ObjectSdf::new`]).
    pub fn new(obj: &'a PreparedObject, hand: &'a HandModel, sdf: &'a ObjectSdf, settings: DetectSettings) -> Self {
        let synth = Synthesizer::new(obj, hand, sdf, settings.label.clone());
        // per class 0..=5, and slot 6 for ANY_FINGER: every finger's
        // slot 7: the palm's surface points that face along the approach (its palmar side)
        let mut finger_points = vec![Vec::new(); 8];
        let fk0 = hand.forward(&hand.open_pose);
        for (i, p) in hand.surface_points.iter().enumerate() {
            finger_points[p.class.min(5) as usize].push(i);
            if p.class > 0 {
                finger_points[6].push(i);
            }
            if p.palm && p.class == 0 && (fk0[p.link].rotation * p.n_link).dot(&hand.approach_wrist) > 0.5 {
                finger_points[7].push(i);
            }
        }
        let mut finger_candidates = vec![Vec::new(); 8];
        for (i, p) in hand.contact_candidates.iter().enumerate() {
            finger_candidates[p.class.min(5) as usize].push(i);
            if p.class > 0 {
                finger_candidates[6].push(i);
            }
        }
        let grid = crate::geometry::grid::PointGrid::new(&obj.cloud.points, 0.01);
        Self { obj, hand, sdf, settings, synth, finger_points, finger_candidates, grid }
    }

    /// Detect a grasp for the map `omega` (one class per point of the object's canonical cloud);
    /// `index` becomes the grasp's index.
    pub fn detect(&self, energy: &mut GraspEnergy, omega: &[u8], index: u32) -> Result<Detection, DetectError> {
        self.detect_from(energy, omega, index, None)
    }

    /// [`Detector::detect`] started from known grasps: up to `k` of `prior`'s grasps with the
    /// map's fingers, placed on the map's patches ([`WristPrior::starts`]), are each fitted on
    /// their own, and the fit of lowest synthesis energy (DexGraspNet's energy, with the
    /// contacts the fit chose) is kept; ties keep the better-aligned start. This is the
    /// selection `cargo bench --bench detect` measured best with a dataset's grasps
    /// (`docs/PIPELINE.md`), with the detector's settings made by [`DetectSettings::for_prior`].
    /// A map the prior has no grasp for (other fingers, fewer than two patches, an
    /// [`ANY_FINGER`] map) gets the plain [`Detector::detect`].
    pub fn detect_with_prior(&self, energy: &mut GraspEnergy, omega: &[u8], index: u32, prior: &WristPrior, k: usize) -> Result<Detection, DetectError> {
        if omega.len() != self.obj.cloud.points.len() {
            return Err(DetectError::MapLength { map: omega.len(), cloud: self.obj.cloud.points.len() });
        }
        let hand_fingers = (1..=5u8).filter(|&c| !self.finger_points[c as usize].is_empty()).fold(0u8, |m, c| m | (1 << (c - 1)));
        let starts = prior.starts(&self.obj.cloud.points, &self.obj.cloud.normals, omega, hand_fingers, k);
        let mut best: Option<Detection> = None;
        for (i, (w, q, _)) in starts.into_iter().enumerate() {
            let Ok(mut d) = self.detect_from(energy, omega, index, Some(vec![(w, q)])) else { continue };
            d.start = i;
            if best.as_ref().is_none_or(|b| d.grasp.energy < b.grasp.energy) {
                best = Some(d);
            }
        }
        match best {
            Some(d) => Ok(d),
            None => self.detect(energy, omega, index),
        }
    }

    /// [`Detector::detect`] from the given starts (wrist pose, joints) instead of the
    /// correspondence-based ones, e.g. to refine a known grasp to a map.
    pub fn detect_from(&self, energy: &mut GraspEnergy, omega: &[u8], index: u32, starts: Option<Vec<(Pose, Vec<f64>)>>) -> Result<Detection, DetectError> {
        self.detect_with_palm(energy, omega, None, index, starts)
    }

    /// [`Detector::detect_from`] with the map's palm contacts too (one flag per cloud point, as
    /// [`crate::labels::contact_semantic_map`] gives them): the palm's palmar surface points
    /// must then cover that patch as a finger covers its own. On power grasps' maps this
    /// brings the detected wrist somewhat closer to the grasp that made the map
    /// (`docs/PIPELINE.md`); an empty palm map changes nothing.
    pub fn detect_with_palm(&self, energy: &mut GraspEnergy, omega: &[u8], palm: Option<&[bool]>, index: u32, starts: Option<Vec<(Pose, Vec<f64>)>>) -> Result<Detection, DetectError> {
        let cloud = &self.obj.cloud;
        if omega.len() != cloud.points.len() {
            return Err(DetectError::MapLength { map: omega.len(), cloud: cloud.points.len() });
        }
        if let Some(p) = palm.filter(|p| p.len() != cloud.points.len()) {
            return Err(DetectError::MapLength { map: p.len(), cloud: cloud.points.len() });
        }
        let (any, present, map_fingers, mut patches) = self.patches(omega);
        if let Some(p) = palm.filter(|_| !patches.is_empty() && !self.finger_points[7].is_empty()) {
            let idx: Vec<usize> = (0..p.len()).filter(|&i| p[i]).collect();
            if !idx.is_empty() {
                patches.push((PALM_PATCH, fps_subset(&cloud.points, &idx, self.settings.patch_points)));
            }
        }
        if patches.is_empty() {
            return Err(DetectError::NoFingers);
        }
        let ignored = if any { 0 } else { present & !map_fingers };
        // clearance points: surface points of the hand's fingers that are not in the map
        let clear: Vec<bool> = self.hand.surface_points.iter().map(|h| !any && h.class > 0 && map_fingers & (1 << (h.class - 1)) == 0).collect();

        // every start gets a short fit; the best `finish` of them run to the end
        let starts = starts.unwrap_or_else(|| self.starts(&patches));
        let short = self.settings.screen_iterations.min(self.settings.iterations);
        let mut screened: Vec<(Fit, usize)> = starts.into_iter().enumerate().map(|(k, (w, q))| (self.fit(w, q, &patches, omega, &clear, short, true), k)).collect();
        screened.sort_by(|a, b| a.0.cost.total_cmp(&b.0.cost).then(a.1.cmp(&b.1)));
        if std::env::var_os("DEXFARM_DETECT_DEBUG").is_some() {
            for (f, k) in &screened {
                eprintln!("start {k}: cost {:.3e}", f.cost);
            }
        }
        let mut best: Option<(Fit, usize)> = None;
        for (f, k) in screened.into_iter().take(self.settings.finish.max(1)) {
            let fit = self.fit(f.wrist, f.q, &patches, omega, &clear, self.settings.iterations - short, false);
            if best.as_ref().is_none_or(|b| fit.cost < b.0.cost) {
                best = Some((fit, k));
            }
        }
        let (fit, start) = best.expect("at least one start");
        // the energy's contact points: per map finger, its candidate nearest the patch centroid
        let fk = self.hand.forward(&fit.q);
        let contacts: Vec<usize> = patches
            .iter()
            .filter(|(c, _)| *c != PALM_PATCH)
            .map(|(c, idx)| {
                let oc = centroid(&cloud.points, idx);
                self.finger_candidates[slot(*c)]
                    .iter()
                    .copied()
                    .min_by(|&a, &b| {
                        let pa = fit.wrist * (fk[self.hand.contact_candidates[a].link] * self.hand.contact_candidates[a].p_link);
                        let pb = fit.wrist * (fk[self.hand.contact_candidates[b].link] * self.hand.contact_candidates[b].p_link);
                        (pa - oc).norm_squared().total_cmp(&(pb - oc).norm_squared())
                    })
                    .expect("finger has candidates")
            })
            .collect();
        let x = x_from_pose(&fit.wrist, &fit.q);
        let e = energy.evaluate(&x, &contacts, None).total(&self.settings.label.weights);
        let grasp = self.synth.label_config(energy, index, &x, &contacts, e);
        let map_iou = if any {
            let touched: Vec<u8> = grasp.contact_semantic.iter().map(|&c| if c > 0 { ANY_FINGER } else { 0 }).collect();
            iou_of_class(&touched, omega, ANY_FINGER)
        } else {
            map_iou(&grasp.contact_semantic, omega, map_fingers)
        };
        Ok(Detection { grasp, map_fingers, ignored_fingers: ignored, coverage_rms_m: fit.coverage_rms_m, map_iou, cost: fit.cost, start })
    }

    /// The starts (wrist pose, joints) detection would use for `omega` (for diagnostics).
    pub fn start_poses(&self, omega: &[u8]) -> Vec<(Pose, Vec<f64>)> {
        if omega.len() != self.obj.cloud.points.len() {
            return Vec::new();
        }
        let (.., patches) = self.patches(omega);
        if patches.is_empty() {
            return Vec::new();
        }
        self.starts(&patches)
    }

    /// The map's patches: whether it is finger-agnostic, the classes present, those the hand
    /// has, and per such class its farthest-point subset of object points.
    #[allow(clippy::type_complexity)]
    fn patches(&self, omega: &[u8]) -> (bool, u8, u8, Vec<(u8, Vec<usize>)>) {
        let cloud = &self.obj.cloud;
        // a finger-agnostic contact map (GenDexGrasp-style): one patch any finger may cover
        let any = omega.contains(&ANY_FINGER);
        let present = omega.iter().filter(|c| (1..=5).contains(*c)).fold(0u8, |m, &c| m | (1 << (c - 1)));
        let mut map_fingers = 0u8;
        let mut patches: Vec<(u8, Vec<usize>)> = Vec::new();
        if any {
            let idx: Vec<usize> = (0..omega.len()).filter(|&i| omega[i] == ANY_FINGER).collect();
            if !self.finger_points[6].is_empty() && !self.finger_candidates[6].is_empty() {
                patches.push((ANY_FINGER, fps_subset(&cloud.points, &idx, self.settings.patch_points)));
            }
        } else {
            for c in 1..=5u8 {
                if present & (1 << (c - 1)) == 0 {
                    continue;
                }
                if self.finger_points[c as usize].is_empty() || self.finger_candidates[c as usize].is_empty() {
                    continue;
                }
                map_fingers |= 1 << (c - 1);
                let idx: Vec<usize> = (0..omega.len()).filter(|&i| omega[i] == c).collect();
                patches.push((c, fps_subset(&cloud.points, &idx, self.settings.patch_points)));
            }
        }
        (any, present, map_fingers, patches)
    }

    /// Initial (wrist, joints) of every start.
    fn starts(&self, patches: &[(u8, Vec<usize>)]) -> Vec<(Pose, Vec<f64>)> {
        let cloud = &self.obj.cloud;
        let (lo, hi) = self.hand.tree.limits();
        let open = self.hand.open_pose.clone();
        let half: Vec<f64> = open.iter().enumerate().map(|(k, o)| o + 0.5 * (0.5 * (lo[k] + hi[k]) - o)).collect();
        let s = 0.02;
        let mut n_mean = V3::zeros();
        let mut out = Vec::new();
        for q in [open, half] {
            let fk = self.hand.forward(&q);
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for (c, idx) in patches {
                // a finger's contact candidates, or the palm's palmar surface points
                let pts: Vec<&crate::hand::HandPoint> = if *c == PALM_PATCH {
                    self.finger_points[7].iter().map(|&i| &self.hand.surface_points[i]).collect()
                } else {
                    self.finger_candidates[slot(*c)].iter().map(|&i| &self.hand.contact_candidates[i]).collect()
                };
                let h = P3::from(pts.iter().map(|p| (fk[p.link] * p.p_link).coords).sum::<V3>() / pts.len() as f64);
                let m = pts.iter().map(|p| fk[p.link].rotation * p.n_link).sum::<V3>().try_normalize(1e-9).unwrap_or(self.hand.approach_wrist);
                let o = centroid(&cloud.points, idx);
                let n = idx.iter().map(|&i| cloud.normals[i]).sum::<V3>().try_normalize(1e-9).unwrap_or(V3::z());
                n_mean += n;
                a.push(h);
                b.push(o);
                // the pad's outward normal points into the object: a point in front of the pad
                // lies inside the object, behind its patch
                a.push(h + m * s);
                b.push(o - n * s);
            }
            if patches.len() == 1 {
                let all = &self.hand.contact_candidates;
                a.push(P3::from(all.iter().map(|p| (fk[p.link] * p.p_link).coords).sum::<V3>() / all.len().max(1) as f64));
                b.push(P3::from(cloud.points.iter().map(|p| p.coords).sum::<V3>() / cloud.points.len().max(1) as f64));
            }
            let w = kabsch(&a, &b);
            let axis = Unit::new_normalize(n_mean.try_normalize(1e-9).unwrap_or(V3::z()));
            let pivot = P3::from(b.iter().map(|p| p.coords).sum::<V3>() / b.len() as f64);
            for k in 0..self.settings.spins.max(1) {
                let r = UnitQuaternion::from_axis_angle(&axis, std::f64::consts::TAU * k as f64 / self.settings.spins.max(1) as f64);
                let spin = Pose::from_parts(Translation3::from(pivot.coords - r * pivot.coords), r);
                for &back in &self.settings.backoffs_m {
                    out.push((Pose::from_parts(Translation3::from(axis.into_inner() * back), UnitQuaternion::identity()) * spin * w, q.clone()));
                }
            }
        }
        out
    }

    /// Levenberg–Marquardt from one start.
    #[allow(clippy::too_many_arguments)]
    fn fit(&self, mut wrist: Pose, mut q: Vec<f64>, patches: &[(u8, Vec<usize>)], omega: &[u8], clear: &[bool], iterations: usize, joints_first: bool) -> Fit {
        let n = 6 + self.hand.dof();
        let mut lambda = 1e-3;
        let mut cache = SdfCache { pos: vec![P3::origin(); self.hand.surface_points.len()], d: vec![f64::NEG_INFINITY; self.hand.surface_points.len()] };
        let (mut cost, mut jtj, mut jtr, mut cov) = self.normal_equations(&wrist, &q, patches, omega, clear, true, &mut cache);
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
                let (w2, q2) = self.hand.apply_step(&wrist, &q, &step, self.settings.max_step_m, self.settings.max_step_rad);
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
            (cost, jtj, jtr, cov) = self.normal_equations(&wrist, &q, patches, omega, clear, true, &mut cache);
            if prev - cost < 1e-12 * prev.max(1e-12) {
                if hold {
                    holding = false;
                    continue;
                }
                break;
            }
        }
        Fit { wrist, q, cost, coverage_rms_m: cov }
    }

    /// Cost `Σ r²` and, when `jac`, the normal equations `JᵀJ`, `Jᵀr` and the coverage RMS.
    #[allow(clippy::type_complexity)]
    #[allow(clippy::too_many_arguments)]
    fn normal_equations(&self, wrist: &Pose, q: &[f64], patches: &[(u8, Vec<usize>)], omega: &[u8], clear: &[bool], jac: bool, cache: &mut SdfCache) -> (f64, DMatrix<f64>, DVector<f64>, f64) {
        let s = &self.settings;
        let n = 6 + self.hand.dof();
        let cloud = &self.obj.cloud;
        let fk = self.hand.forward(q);
        let sp = &self.hand.surface_points;
        let world: Vec<P3> = sp.iter().map(|h| wrist * (fk[h.link] * h.p_link)).collect();
        // outward normals in the object frame, only for the facing test
        let world_n: Vec<V3> = if s.facing_cos.is_some() { sp.iter().map(|h| wrist.rotation * (fk[h.link].rotation * h.n_link)).collect() } else { Vec::new() };
        let m = if jac { n } else { 0 };
        let mut jtj = DMatrix::<f64>::zeros(m, m);
        let mut jtr = DVector::<f64>::zeros(m);
        let mut cost = 0.0;
        // one residual r with gradient direction `dir` (object frame) at hand surface point `i`
        let mut add = |r: f64, dir: &V3, i: usize, cost: &mut f64| {
            *cost += r * r;
            if jac {
                let (_, j) = self.hand.object_point_jacobian(wrist, &fk, sp[i].link, &sp[i].p_link);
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
                let h = fingers.iter().copied().filter(facing).min_by(|a, b| dist(a).total_cmp(&dist(b))).or_else(|| fingers.iter().copied().min_by(|a, b| dist(a).total_cmp(&dist(b)))).expect("finger points");
                let w = world[h] - o;
                cov_sum += w.norm_squared();
                cov_n += 1;
                let a = w.dot(&no);
                let t = w - no * a;
                if a.abs() > s.cover_normal_m {
                    add(scale * (a.abs() - s.cover_normal_m), &(no * (scale * a.signum())), h, &mut cost);
                }
                let tn = t.norm();
                if tn > s.cover_tangent_m {
                    add(scale * (tn - s.cover_tangent_m), &(t * (scale / tn)), h, &mut cost);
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
                self.grid.for_each_near(&world[i], reach, |pi| near |= omega[pi] == h.class || omega[pi] == ANY_FINGER);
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
        (cost, jtj, jtr, if cov_n > 0 { (cov_sum / cov_n as f64).sqrt() } else { 0.0 })
    }
}

fn centroid(points: &[P3], idx: &[usize]) -> P3 {
    P3::from(idx.iter().map(|&i| points[i].coords).sum::<V3>() / idx.len().max(1) as f64)
}

/// One grasp of a [`WristPrior`]: its map's patches in its own wrist frame, and its joints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PriorEntry {
    /// Finger classes of its map (bit `c − 1`).
    pub fingers: u8,
    /// Per finger class of the map, in class order: the patch centroid (wrist frame, m) and the
    /// patch's mean outward normal (wrist frame).
    pub patches: Vec<(u8, P3, V3)>,
    /// Joints, rad (m for prismatic).
    pub q: Vec<f64>,
    /// The object the known grasp is of, when known (e.g. from a dataset), so that a prior can
    /// leave an object out.
    #[serde(default)]
    pub object_id: Option<String>,
}

/// A prior over wrist poses given a map's patches, from known (map, grasp) pairs of one hand,
/// e.g. a dataset's grasps of other objects: for a new map, every known grasp with the same
/// fingers is placed by rigid alignment of its patches (centroids, and points 2 cm along their
/// normals) onto the new map's patches, and the best-aligned ones become detection starts
/// with their joints ([`Detector::detect_from`]). The alignment needs no object model, so the
/// known grasps may come from any objects.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WristPrior {
    /// The known grasps.
    pub entries: Vec<PriorEntry>,
}

/// The finger classes of patch summaries (bit `c − 1`).
fn patch_bits(s: &[(u8, P3, V3)]) -> u8 {
    s.iter().fold(0u8, |m, (c, ..)| m | (1 << (c - 1)))
}

/// Per finger class 1..=5 present in `omega`: (class, centroid, mean normal), object frame.
fn patch_summary(points: &[P3], normals: &[V3], omega: &[u8]) -> Vec<(u8, P3, V3)> {
    (1..=5u8)
        .filter_map(|c| {
            let idx: Vec<usize> = (0..omega.len().min(points.len()).min(normals.len())).filter(|&i| omega[i] == c).collect();
            (!idx.is_empty()).then(|| (c, centroid(points, &idx), idx.iter().map(|&i| normals[i]).sum::<V3>().try_normalize(1e-9).unwrap_or(V3::z())))
        })
        .collect()
}

impl WristPrior {
    /// Add a known grasp: its map `omega` on the object cloud (`points`, m, and outward unit
    /// `normals`, object frame), wrist pose and joints. A map with fewer than two fingers adds
    /// nothing (one patch cannot place a wrist).
    pub fn add(&mut self, points: &[P3], normals: &[V3], omega: &[u8], object_from_wrist: &Pose, q: &[f64]) {
        self.add_of(points, normals, omega, object_from_wrist, q, None);
    }

    /// [`WristPrior::add`], with the entry tagged with the object it is of.
    fn add_of(&mut self, points: &[P3], normals: &[V3], omega: &[u8], object_from_wrist: &Pose, q: &[f64], object_id: Option<String>) {
        let s = patch_summary(points, normals, omega);
        if s.len() < 2 {
            return;
        }
        let wo = object_from_wrist.inverse();
        let fingers = patch_bits(&s);
        self.entries.push(PriorEntry { fingers, patches: s.iter().map(|(c, o, n)| (*c, wo * o, wo.rotation * n)).collect(), q: q.to_vec(), object_id });
    }

    /// The valid grasps (Q1 ≥ 0.5, at most 1 mm deep: the dataset's `valid`) of the hand
    /// `hand` in a farm dataset, on the objects `keep` accepts (by object id; e.g. a model's
    /// training objects), each tagged with its object id.
    pub fn from_dataset(ds: &crate::dataset::Dataset, hand: &str, keep: &dyn Fn(&str) -> bool) -> anyhow::Result<Self> {
        let clouds: std::collections::HashMap<String, (Vec<P3>, Vec<V3>)> = ds
            .objects()?
            .into_iter()
            .filter(|o| keep(&o.object_id))
            .map(|o| {
                let p = o.points.iter().map(|p| P3::new(p[0].into(), p[1].into(), p[2].into())).collect();
                let n = o.normals.iter().map(|n| V3::new(n[0].into(), n[1].into(), n[2].into())).collect();
                (o.object_id, (p, n))
            })
            .collect();
        let grasps = ds.object_grasps()?;
        let mut prior = Self::default();
        for f in ds.files("grasps") {
            for m in ds.read_contact_maps(&f)? {
                let (Some(g), Some((p, n))) = (grasps.get(&m.grasp_id), clouds.get(&m.object_id)) else { continue };
                if m.hand == hand && m.valid {
                    prior.add_of(p, n, &m.contact_semantic, &g.object_from_wrist, &g.q, Some(m.object_id.clone()));
                }
            }
        }
        Ok(prior)
    }

    /// Up to `k` starts (wrist pose in the object frame, joints) for the map `omega` on the cloud
    /// (`points`, `normals`, object frame),
    /// from the known grasps whose map has the same fingers among those of `hand_fingers` (bit
    /// `c − 1`; classes the hand lacks are left out of the comparison), best aligned first
    /// (root mean square distance of the aligned centroids, m, also returned). Ties keep the
    /// order of the entries, so the result is deterministic.
    pub fn starts(&self, points: &[P3], normals: &[V3], omega: &[u8], hand_fingers: u8, k: usize) -> Vec<(Pose, Vec<f64>, f64)> {
        let s: Vec<_> = patch_summary(points, normals, omega).into_iter().filter(|(c, ..)| hand_fingers & (1 << (c - 1)) != 0).collect();
        if s.len() < 2 {
            return Vec::new();
        }
        let fingers = patch_bits(&s);
        let off = 0.02;
        let mut out: Vec<(Pose, Vec<f64>, f64)> = self
            .entries
            .iter()
            .filter(|e| e.fingers & hand_fingers == fingers)
            .map(|e| {
                let (mut a, mut b) = (Vec::new(), Vec::new());
                for ((_, o, n), (_, ow, nw)) in s.iter().zip(e.patches.iter().filter(|(c, ..)| hand_fingers & (1 << (c - 1)) != 0)) {
                    a.push(*ow);
                    b.push(*o);
                    a.push(ow + nw * off);
                    b.push(o + n * off);
                }
                let w = kabsch(&a, &b);
                let rms = (a.iter().zip(&b).step_by(2).map(|(p, q)| (w * p - q).norm_squared()).sum::<f64>() / s.len() as f64).sqrt();
                (w, e.q.clone(), rms)
            })
            .collect();
        out.sort_by(|x, y| x.2.total_cmp(&y.2));
        out.truncate(k);
        out
    }
}
