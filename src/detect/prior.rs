//! The wrist prior: known (map, grasp) pairs of one hand, placed on a new map's patches by rigid
//! alignment to start detection from them.

use serde::{Deserialize, Serialize};

use super::starts::centroid;
use crate::geometry::kabsch;
use crate::labels::FingerSet;
use crate::math::{P3, Pose, V3};

/// One known grasp to build a [`WristPrior`] from: its map on its object's cloud, its wrist pose
/// and joints.
#[derive(Clone, Copy, Debug)]
pub struct KnownGrasp<'a> {
    /// The object's cloud points, object frame, m.
    pub points: &'a [P3],
    /// Their outward unit normals, object frame.
    pub normals: &'a [V3],
    /// The grasp's contact semantic map Ω on that cloud.
    pub omega: &'a [u8],
    /// The wrist pose, object frame.
    pub object_from_wrist: Pose,
    /// Joints, rad (m for prismatic).
    pub q: &'a [f64],
    /// The object's id, when known (a prior can then leave an object out).
    pub object_id: Option<&'a str>,
}

/// One grasp of a [`WristPrior`]: its map's patches in its own wrist frame, and its joints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PriorEntry {
    /// Finger classes of its map.
    pub fingers: FingerSet,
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
/// with their joints ([`super::Starts::Prior`]). The alignment needs no object model, so the
/// known grasps may come from any objects.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WristPrior {
    /// The known grasps.
    pub entries: Vec<PriorEntry>,
}

/// The finger classes of patch summaries.
fn patch_fingers(s: &[(u8, P3, V3)]) -> FingerSet {
    s.iter().map(|(c, ..)| *c).collect()
}

/// Per finger class 1..=5 present in `omega`: (class, centroid, mean normal), object frame.
fn patch_summary(points: &[P3], normals: &[V3], omega: &[u8]) -> Vec<(u8, P3, V3)> {
    (1..=5u8)
        .filter_map(|c| {
            let idx: Vec<usize> = (0..omega.len().min(points.len()).min(normals.len()))
                .filter(|&i| omega[i] == c)
                .collect();
            (!idx.is_empty()).then(|| {
                (
                    c,
                    centroid(points, &idx),
                    idx.iter()
                        .map(|&i| normals[i])
                        .sum::<V3>()
                        .try_normalize(1e-9)
                        .unwrap_or(V3::z()),
                )
            })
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
    pub fn add_of(
        &mut self,
        points: &[P3],
        normals: &[V3],
        omega: &[u8],
        object_from_wrist: &Pose,
        q: &[f64],
        object_id: Option<String>,
    ) {
        let s = patch_summary(points, normals, omega);
        if s.len() < 2 {
            return;
        }
        let wo = object_from_wrist.inverse();
        let fingers = patch_fingers(&s);
        self.entries.push(PriorEntry {
            fingers,
            patches: s.iter().map(|(c, o, n)| (*c, wo * o, wo.rotation * n)).collect(),
            q: q.to_vec(),
            object_id,
        });
    }

    /// A prior of known grasps, in their order (e.g. a dataset's valid grasps of one hand:
    /// `dexfarm::dataset::ValidMaps::known_grasps`, on the read side above this module).
    pub fn from_known<'k>(known: impl IntoIterator<Item = KnownGrasp<'k>>) -> Self {
        let mut prior = Self::default();
        for k in known {
            prior.add_of(
                k.points,
                k.normals,
                k.omega,
                &k.object_from_wrist,
                k.q,
                k.object_id.map(str::to_string),
            );
        }
        prior
    }

    /// Up to `k` starts (wrist pose in the object frame, joints) for the map `omega` on the cloud
    /// (`points`, `normals`, object frame),
    /// from the known grasps whose map has the same fingers among `hand_fingers` (classes the
    /// hand lacks are left out of the comparison), best aligned first
    /// (root mean square distance of the aligned centroids, m, also returned). Ties keep the
    /// order of the entries, so the result is deterministic.
    pub fn starts(
        &self,
        points: &[P3],
        normals: &[V3],
        omega: &[u8],
        hand_fingers: FingerSet,
        k: usize,
    ) -> Vec<(Pose, Vec<f64>, f64)> {
        let s: Vec<_> = patch_summary(points, normals, omega)
            .into_iter()
            .filter(|(c, ..)| hand_fingers.contains(*c))
            .collect();
        if s.len() < 2 {
            return Vec::new();
        }
        let fingers = patch_fingers(&s);
        let off = 0.02;
        let mut out: Vec<(Pose, Vec<f64>, f64)> = self
            .entries
            .iter()
            .filter(|e| e.fingers.intersection(hand_fingers) == fingers)
            .map(|e| {
                let (mut a, mut b) = (Vec::new(), Vec::new());
                for ((_, o, n), (_, ow, nw)) in s
                    .iter()
                    .zip(e.patches.iter().filter(|(c, ..)| hand_fingers.contains(*c)))
                {
                    a.push(*ow);
                    b.push(*o);
                    a.push(ow + nw * off);
                    b.push(o + n * off);
                }
                let w = kabsch(&a, &b);
                let rms = (a
                    .iter()
                    .zip(&b)
                    .step_by(2)
                    .map(|(p, q)| (w * p - q).norm_squared())
                    .sum::<f64>()
                    / s.len() as f64)
                    .sqrt();
                (w, e.q.clone(), rms)
            })
            .collect();
        out.sort_by(|x, y| x.2.total_cmp(&y.2));
        out.truncate(k);
        out
    }
}
