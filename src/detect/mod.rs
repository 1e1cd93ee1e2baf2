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
//!    - self-collision: `w_self · (d − self_margin_m)` for every counted pair of the hand's own
//!      shapes closer than the margin (`d` their signed distance; the joints alone move it);
//!    - optionally `w_open · (q − q_open)` (off by default), and a plane to stay above (a
//!      table under the object in a scene, `plane`);
//!    - joint limits by projection after each step.
//!
//!    Two options, off by default: coverage may match only finger points that face the patch
//!    point (`facing_cos`), and each start may move only its joints for its first
//!    `joints_first_iterations` (closing the fingers before the wrist moves).
//! 4. The lowest final cost wins, unless it is not executable and another finished fit is
//!    (`prefer_executable`: penetration and self-overlap within the label's thresholds and a
//!    clear approach, labelled without Q1, fits tried by cost); its grasp is labelled by the synthesizer's own labelling
//!    (pre-grasp, squeeze targets, ε, Q1 when switched on, Ω, Ω_d), and the result says how
//!    well it matches the map (per-finger IoU of its Ω against the input, coverage RMS).
//!
//! # Limits (measured, see `tests/it/detect.rs` and `examples/detect.rs`)
//! A map constrains the contact patches, not the wrist: a finger with three joints can reach a
//! patch from many wrist poses. Refined from the pose that made the map, a valid grasp stays
//! within a few mm and degrees with the same fingers; from the map alone the fit lands within
//! 1 cm and 10° of that pose only in a minority of cases (1 of 6 on `box_002`), usually with the
//! map's fingers but a different wrist. Started 2 cm to the side of that wrist, the fit does
//! not come back (it stays about 2 cm away): this cost is nearly flat along such moves, though
//! the fits it ends in reproduce the map poorly and have a higher synthesis energy than the
//! true grasp (`docs/PIPELINE.md`).
//!
//! # Layout
//! Here the API ([`Detector`], [`MapQuery`], [`DetectSettings`], [`Detection`]) and the labelling
//! of the winner; `starts` the patches and the aligned starts; `fit` the least-squares fit;
//! `prior` the [`WristPrior`] of known grasps.
//!
//! Everything is deterministic: no random draws (the subsets are farthest-point samples from a
//! fixed start).
//!
//! (Over 600 lines: the detector's settings (each documented with its default), its input and
//! output types and the `Detector` that runs the starts, the fits and the choice, which share one
//! borrowed state; the fit, the starts and the wrist prior are submodules.)

mod fit;
mod prior;
mod starts;

use serde::{Deserialize, Serialize};

use crate::assets::object_db::PreparedObject;
use crate::grasp::energy::{GraspEnergy, x_from_pose};
use crate::grasp::sdf::ObjectSdf;
use crate::grasp::synth::{Grasp, SynthSettings, Synthesizer};
use crate::hand::HandModel;
use crate::labels::{FingerSet, class_iou, map_iou};
use crate::math::{Pose, V3};
use fit::Fit;
pub use prior::{KnownGrasp, PriorEntry, WristPrior};
use starts::{Patches, centroid, fps_subset, slot};

/// Detection settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectSettings {
    /// Levenberg–Marquardt iterations per start (default: `150`).
    pub iterations: usize,
    /// Iterations every start gets before the best `finish` starts go on (default: `25`).
    pub screen_iterations: usize,
    /// Starts that run all iterations (default: `4`).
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
    /// normal, m (default: `0.004`) …
    pub cover_normal_m: f64,
    /// … and within this distance along the surface, m (default: `0.004`).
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
    /// Weight of the self-collision residual (default: `3`): every counted pair of the hand's
    /// own shapes ([`crate::hand::SelfCollision`]) closer than `self_margin_m` adds
    /// `w_self · (d − self_margin_m)`, `d` their signed distance (m).
    #[serde(default = "default_w_self")]
    pub w_self: f64,
    /// The hand's shapes keep this far from each other, m (default: `0.001`).
    #[serde(default = "default_self_margin_m")]
    pub self_margin_m: f64,
    /// Choose among the finished fits by the labels a robot's execution needs (default: on):
    /// each of the `finish` fits is labelled without Q1 and the lowest-cost fit whose
    /// penetration and self-overlap are within the label's thresholds and whose approach is
    /// clear wins; only when none is, the lowest cost alone decides.
    #[serde(default = "default_true")]
    pub prefer_executable: bool,
    /// Steps of greedy descent on the synthesis energy (DexGraspNet's, with E_fc) from each
    /// finished fit, before the polish (default: `0`, off).
    #[serde(default)]
    pub refine_steps: usize,
    /// The descent's first step (RMSprop-scaled, per coordinate; default: `0.001`).
    #[serde(default = "default_refine_step")]
    pub refine_step: f64,
    /// With `prefer_executable`: of the executable fits, the one of largest Ferrari–Canny ε
    /// wins (rather than the cheapest; default: off).
    #[serde(default)]
    pub executable_by_epsilon: bool,
    /// Largest wrist translation per step, m (default: `0.01`), and rotation, rad (`0.1`).
    pub max_step_m: f64,
    /// Largest wrist rotation per step, rad (default: `0.1`).
    pub max_step_rad: f64,
    /// A plane the hand must stay above, e.g. the table under an object in a scene (none by
    /// default): hand points closer to it than its clearance get a clearance residual.
    pub plane: Option<Plane>,
    /// Run the synthesis' penetration polish ([`crate::grasp::polish`], `label.polish`'s
    /// settings) on every finished fit before it is labelled (default: on). Measured on the
    /// ground-truth maps of valid grasps (`cargo run --release --example detect -- --executed
    /// --grasps-per-object 8`, with the self-collision residual and `prefer_executable`,
    /// session 29): detections deeper than 1 mm in the object fall from 13 of 25 to 2
    /// (`dlr_hit2`) and 25 of 40 to 5 (`leap`), valid detections rise from 9 to 14 and 7 to 18.
    #[serde(default = "default_true")]
    pub polish: bool,
    /// Print every start's screening cost to stderr (default: off; a diagnostic).
    #[serde(default)]
    pub debug: bool,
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
            finish: 4,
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
            w_self: default_w_self(),
            self_margin_m: default_self_margin_m(),
            prefer_executable: true,
            executable_by_epsilon: false,
            refine_steps: 0,
            refine_step: default_refine_step(),
            max_step_m: 0.01,
            max_step_rad: 0.1,
            label: SynthSettings::default(),
            plane: None,
            polish: true,
            debug: false,
        }
    }
}

fn default_w_self() -> f64 {
    3.0
}

fn default_self_margin_m() -> f64 {
    0.001
}

fn default_refine_step() -> f64 {
    0.001
}

fn default_true() -> bool {
    true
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
        Self {
            normal: [n.x, n.y, n.z],
            offset_m: scene_from_object.translation.vector.z,
            clearance_m,
        }
    }
}

/// A detected grasp and how well it matches the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// The grasp with all the labels of a synthesized one (`index` is the caller's).
    pub grasp: Grasp,
    /// Finger classes of the map the hand has (empty for an [`ANY_FINGER`] map).
    pub map_fingers: FingerSet,
    /// Finger classes of the map the hand lacks, ignored.
    pub ignored_fingers: FingerSet,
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
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    /// The map's length (or the palm map's) differs from the object's cloud.
    #[error("contact map has {map} points but the object cloud has {cloud}")]
    MapLength {
        /// Map length.
        map: usize,
        /// Cloud length.
        cloud: usize,
    },
    /// No finger class of the map exists on the hand.
    #[error("the contact map labels no finger this hand has")]
    NoFingers,
}

/// The value of a finger-agnostic contact map's contact points ("some finger touches here"):
/// give [`Detector::detect`] a map of `0` and `ANY_FINGER` to fit a contact map without finger
/// identities (the GenDexGrasp-style baseline).
pub const ANY_FINGER: u8 = 255;

/// The patch of a palm contact map ([`MapQuery::palm`]): covered by the palm's palmar surface
/// points.
const PALM_PATCH: u8 = 254;

/// Where the fits of a detection start.
#[derive(Clone, Debug, Default)]
pub enum Starts<'m> {
    /// From the map's patches: the hand's contact candidates aligned onto them (Kabsch) at two
    /// joint sets, spun about the mean patch normal; every start screened, the best `finish`
    /// run to the end.
    #[default]
    Patches,
    /// From these (wrist pose in the object frame, joints), e.g. to refine a known grasp to a map.
    Given(Vec<(Pose, Vec<f64>)>),
    /// From up to `k` of the prior's grasps with the map's fingers, placed on the map's patches
    /// ([`WristPrior::starts`]), each fitted on its own; the fit of lowest synthesis energy
    /// (DexGraspNet's energy, with the contacts the fit chose) is kept, ties keeping the
    /// better-aligned start. This is the selection `cargo run --release --example detect` measured best
    /// with a dataset's grasps (`docs/PIPELINE.md`), with the settings made by
    /// [`DetectSettings::for_prior`]. A map the prior has no grasp for (other fingers, fewer
    /// than two patches, an [`ANY_FINGER`] map) gets [`Starts::Patches`].
    Prior {
        /// The known grasps.
        prior: &'m WristPrior,
        /// How many of them to fit.
        k: usize,
    },
}

/// One map to detect a grasp for.
#[derive(Clone, Debug)]
pub struct MapQuery<'m> {
    /// The contact semantic map Ω: one class per point of the object's canonical cloud (0 none,
    /// 1 thumb … 5 little, or [`ANY_FINGER`] for a finger-agnostic map).
    pub omega: &'m [u8],
    /// The map's palm contacts (one flag per cloud point, as
    /// [`crate::labels::contact_semantic_map`] gives them), or none: the palm's palmar surface
    /// points must then cover that patch as a finger covers its own. On power grasps' maps this
    /// brings the detected wrist somewhat closer to the grasp that made the map
    /// (`docs/PIPELINE.md`); an empty palm map changes nothing.
    pub palm: Option<&'m [bool]>,
    /// Where the fits start.
    pub starts: Starts<'m>,
    /// The detected grasp's `index`.
    pub index: u32,
}

impl<'m> MapQuery<'m> {
    /// The map `omega`, started from its patches, without a palm map; `index` becomes the
    /// grasp's index.
    pub fn new(omega: &'m [u8], index: u32) -> Self {
        Self {
            omega,
            palm: None,
            starts: Starts::Patches,
            index,
        }
    }

    /// This query with the map's palm contacts.
    pub fn with_palm(mut self, palm: &'m [bool]) -> Self {
        self.palm = Some(palm);
        self
    }

    /// This query started from `starts`.
    pub fn with_starts(mut self, starts: Starts<'m>) -> Self {
        self.starts = starts;
        self
    }
}

/// Per-(object, hand) detection context, built once and reused for many maps.
pub struct Detector<'a> {
    obj: &'a PreparedObject,
    hand: &'a HandModel,
    sdf: &'a ObjectSdf,
    settings: DetectSettings,
    synth: Synthesizer<'a>,
    /// The labelling without Q1, to screen the finished fits ([`DetectSettings::prefer_executable`]).
    screen: Synthesizer<'a>,
    /// The hand's own shape pairs, for the self-collision residual.
    self_collision: crate::hand::SelfCollision,
    /// Surface point indices per class 0..=5, slot 6 every finger's ([`ANY_FINGER`]), slot 7
    /// the palm's palmar side ([`PALM_PATCH`]).
    finger_points: Vec<Vec<usize>>,
    /// Contact candidate indices per class 0..=5, slot 6 every finger's (slot 7 unused).
    finger_candidates: Vec<Vec<usize>>,
    /// Grid over the object cloud.
    grid: crate::geometry::grid::PointGrid,
}

impl<'a> Detector<'a> {
    /// Prepare detection for one object and hand (the SDF is the object's, see
    /// [`ObjectSdf::new`]).
    pub fn new(
        obj: &'a PreparedObject,
        hand: &'a HandModel,
        sdf: &'a ObjectSdf,
        settings: DetectSettings,
    ) -> Self {
        let synth = Synthesizer::new(obj, hand, sdf, settings.label.clone());
        let screen = Synthesizer::new(
            obj,
            hand,
            sdf,
            SynthSettings {
                q1: None,
                ..settings.label.clone()
            },
        );
        let self_collision = crate::hand::SelfCollision::new(hand);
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
        Self {
            obj,
            hand,
            sdf,
            settings,
            synth,
            screen,
            self_collision,
            finger_points,
            finger_candidates,
            grid,
        }
    }

    /// Detect a grasp for the map of `query`.
    pub fn detect(&self, energy: &mut GraspEnergy, query: &MapQuery) -> Result<Detection, DetectError> {
        let MapQuery {
            omega, palm, index, ..
        } = *query;
        match &query.starts {
            Starts::Patches => self.detect_from(energy, omega, palm, index, None),
            Starts::Given(v) => self.detect_from(energy, omega, palm, index, Some(v.clone())),
            Starts::Prior { prior, k } => {
                if omega.len() != self.obj.cloud.points.len() {
                    return Err(DetectError::MapLength {
                        map: omega.len(),
                        cloud: self.obj.cloud.points.len(),
                    });
                }
                let hand_fingers: FingerSet = (1..=5u8)
                    .filter(|&c| !self.finger_points[c as usize].is_empty())
                    .collect();
                let starts = prior.starts(
                    &self.obj.cloud.points,
                    &self.obj.cloud.normals,
                    omega,
                    hand_fingers,
                    *k,
                );
                let mut best: Option<Detection> = None;
                for (i, (w, q, _)) in starts.into_iter().enumerate() {
                    let Ok(mut d) = self.detect_from(energy, omega, palm, index, Some(vec![(w, q)])) else {
                        continue;
                    };
                    d.start = i;
                    if best.as_ref().is_none_or(|b| d.grasp.energy < b.grasp.energy) {
                        best = Some(d);
                    }
                }
                match best {
                    Some(d) => Ok(d),
                    None => self.detect_from(energy, omega, palm, index, None),
                }
            }
        }
    }

    /// One detection from `starts` (none: the patches' own), the fit of lowest cost kept.
    fn detect_from(
        &self,
        energy: &mut GraspEnergy,
        omega: &[u8],
        palm: Option<&[bool]>,
        index: u32,
        starts: Option<Vec<(Pose, Vec<f64>)>>,
    ) -> Result<Detection, DetectError> {
        let cloud = &self.obj.cloud;
        if omega.len() != cloud.points.len() {
            return Err(DetectError::MapLength {
                map: omega.len(),
                cloud: cloud.points.len(),
            });
        }
        if let Some(p) = palm.filter(|p| p.len() != cloud.points.len()) {
            return Err(DetectError::MapLength {
                map: p.len(),
                cloud: cloud.points.len(),
            });
        }
        let Patches {
            any,
            present,
            fitted: map_fingers,
            list: mut patches,
        } = self.patches(omega);
        if let Some(p) = palm.filter(|_| !patches.is_empty() && !self.finger_points[7].is_empty()) {
            let idx: Vec<usize> = (0..p.len()).filter(|&i| p[i]).collect();
            if !idx.is_empty() {
                patches.push((
                    PALM_PATCH,
                    fps_subset(&cloud.points, &idx, self.settings.patch_points),
                ));
            }
        }
        if patches.is_empty() {
            return Err(DetectError::NoFingers);
        }
        let ignored = if any {
            FingerSet::EMPTY
        } else {
            present.difference(map_fingers)
        };
        // clearance points: surface points of the hand's fingers that are not in the map
        let clear: Vec<bool> = self
            .hand
            .surface_points
            .iter()
            .map(|h| !any && h.class > 0 && !map_fingers.contains(h.class))
            .collect();

        // every start gets a short fit; the best `finish` of them run to the end
        let starts = starts.unwrap_or_else(|| self.starts(&patches));
        let short = self.settings.screen_iterations.min(self.settings.iterations);
        let mut screened: Vec<(Fit, usize)> = starts
            .into_iter()
            .enumerate()
            .map(|(k, (w, q))| (self.fit(w, q, &patches, omega, &clear, short, true), k))
            .collect();
        screened.sort_by(|a, b| a.0.cost.total_cmp(&b.0.cost).then(a.1.cmp(&b.1)));
        if self.settings.debug {
            for (f, k) in &screened {
                eprintln!("start {k}: cost {:.3e}", f.cost);
            }
        }
        let mut finished: Vec<(Fit, usize)> = screened
            .into_iter()
            .take(self.settings.finish.max(1))
            .map(|(f, k)| {
                (
                    self.fit(
                        f.wrist,
                        f.q,
                        &patches,
                        omega,
                        &clear,
                        self.settings.iterations - short,
                        false,
                    ),
                    k,
                )
            })
            .collect();
        finished.sort_by(|a, b| a.0.cost.total_cmp(&b.0.cost).then(a.1.cmp(&b.1)));
        // the lowest cost wins, unless it is not executable and a costlier fit is
        // (with `executable_by_epsilon`, the executable fit of largest ε)
        let mut chosen: Option<(usize, f64, _)> = None;
        // the cheapest fit's configuration, kept for when no fit is executable
        let mut cheapest = None;
        if self.settings.prefer_executable && finished.len() > 1 {
            for (k, (f, _)) in finished.iter().enumerate() {
                let c = self.configure(energy, f, &patches);
                let g = self.screen.label_config(energy, index, &c.0, &c.1, c.2);
                if self.settings.label.is_executable(
                    g.max_penetration_m,
                    g.self_penetration_m,
                    g.approach.clear,
                ) {
                    if chosen.as_ref().is_none_or(|b| g.epsilon > b.1) {
                        chosen = Some((k, g.epsilon, c));
                    }
                    if !self.settings.executable_by_epsilon {
                        break;
                    }
                } else if k == 0 {
                    cheapest = Some(c);
                }
            }
        }
        let (k, (x, contacts, e)) = match chosen {
            Some((k, _, c)) => (k, c),
            None => (
                0,
                cheapest.unwrap_or_else(|| self.configure(energy, &finished[0].0, &patches)),
            ),
        };
        let (fit, start) = finished.swap_remove(k);
        let grasp = self.synth.label_config(energy, index, &x, &contacts, e);
        let map_iou = if any {
            let touched: Vec<u8> = grasp
                .contact_semantic
                .iter()
                .map(|&c| if c > 0 { ANY_FINGER } else { 0 })
                .collect();
            class_iou(&touched, omega, ANY_FINGER)
        } else {
            map_iou(&grasp.contact_semantic, omega, map_fingers)
        };
        Ok(Detection {
            grasp,
            map_fingers,
            ignored_fingers: ignored,
            coverage_rms_m: fit.coverage_rms_m,
            map_iou,
            cost: fit.cost,
            start,
        })
    }

    /// A finished fit as a configuration to label: the configuration vector `x` (after the
    /// polish when it is on), the energy's contact points (per map finger, its contact candidate
    /// nearest the patch centroid) and the synthesis energy there.
    fn configure(
        &self,
        energy: &mut GraspEnergy,
        fit: &Fit,
        patches: &[(u8, Vec<usize>)],
    ) -> (Vec<f64>, Vec<usize>, f64) {
        let cloud = &self.obj.cloud;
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
                        let pa = fit.wrist
                            * (fk[self.hand.contact_candidates[a].link]
                                * self.hand.contact_candidates[a].p_link);
                        let pb = fit.wrist
                            * (fk[self.hand.contact_candidates[b].link]
                                * self.hand.contact_candidates[b].p_link);
                        (pa - oc).norm_squared().total_cmp(&(pb - oc).norm_squared())
                    })
                    .expect("finger has candidates")
            })
            .collect();
        let mut x = x_from_pose(&fit.wrist, &fit.q);
        if self.settings.refine_steps > 0 {
            x = self.refine(energy, x, &contacts);
        }
        if self.settings.polish
            && let Some(ps) = &self.settings.label.polish
            && let Some(p) =
                crate::grasp::polish::polish(self.hand, self.sdf, energy, &x, &contacts, None, ps)
        {
            x = p.x;
        }
        let e = energy
            .evaluate(&x, &contacts, None)
            .total(&self.settings.label.weights);
        (x, contacts, e)
    }

    /// `refine_steps` of greedy descent on the synthesis energy (its weights, the fit's
    /// contacts; RMSprop steps of `refine_step` as the annealing takes them, a step kept only
    /// when the energy falls, else the step halved).
    fn refine(&self, energy: &mut GraspEnergy, mut x: Vec<f64>, contacts: &[usize]) -> Vec<f64> {
        let w = self.settings.label.weights;
        let mu = self.settings.label.rms_mu;
        let dim = x.len();
        let (mut g, mut v, mut xn, mut gn) = (vec![0.0; dim], vec![0.0; dim], vec![0.0; dim], vec![0.0; dim]);
        let mut e = energy.evaluate(&x, contacts, Some(&mut g)).total(&w);
        let mut step = self.settings.refine_step;
        for _ in 0..self.settings.refine_steps {
            for k in 0..dim {
                v[k] = mu * g[k] * g[k] + (1.0 - mu) * v[k];
                xn[k] = x[k] - step * g[k] / (v[k].sqrt() + 1e-6);
            }
            let en = energy.evaluate(&xn, contacts, None).total(&w);
            if en.is_finite() && en < e {
                energy.gradient_at_last(&mut gn);
                std::mem::swap(&mut x, &mut xn);
                std::mem::swap(&mut g, &mut gn);
                e = en;
            } else {
                step *= 0.5;
            }
        }
        x
    }

    /// The starts (wrist pose, joints) detection would use for `omega` (for diagnostics).
    pub fn start_poses(&self, omega: &[u8]) -> Vec<(Pose, Vec<f64>)> {
        if omega.len() != self.obj.cloud.points.len() {
            return Vec::new();
        }
        let patches = self.patches(omega);
        if patches.list.is_empty() {
            return Vec::new();
        }
        self.starts(&patches.list)
    }
}
