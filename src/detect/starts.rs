//! The map's patches and the starts of a fit made from them: for each finger class the map
//! labels and the hand has, a farthest-point subset of its object points; the starts align
//! the hand's contact candidates of those fingers onto the patches by rigid alignment
//! ([`kabsch`]) and spin the result about the mean patch normal.

use super::{ANY_FINGER, Detector, PALM_PATCH};
use crate::geometry::kabsch;
use crate::labels::{FingerSet, fingers_in_map};
use crate::math::{P3, Pose, Translation3, Unit, UnitQuaternion, V3};

/// What detection fits of a map: its patches, and which fingers they belong to.
pub(super) struct Patches {
    /// A finger-agnostic map ([`ANY_FINGER`]): one patch any finger may cover.
    pub any: bool,
    /// The finger classes the map labels.
    pub present: FingerSet,
    /// Of them, those the hand has: the fingers fitted (empty for a finger-agnostic map).
    pub fitted: FingerSet,
    /// Per fitted class (or [`ANY_FINGER`], or the palm's [`PALM_PATCH`]) its farthest-point
    /// subset of object points, in class order.
    pub list: Vec<(u8, Vec<usize>)>,
}

/// The slot of a class in the detector's per-class point lists.
pub(super) fn slot(c: u8) -> usize {
    match c {
        ANY_FINGER => 6,
        PALM_PATCH => 7,
        c => c.min(5) as usize,
    }
}

/// Farthest-point subset of `idx` (by position), starting from the point nearest the centroid.
pub(super) fn fps_subset(points: &[P3], idx: &[usize], k: usize) -> Vec<usize> {
    if idx.len() <= k {
        return idx.to_vec();
    }
    let c = idx.iter().map(|&i| points[i].coords).sum::<V3>() / idx.len() as f64;
    let first = idx
        .iter()
        .copied()
        .min_by(|&a, &b| {
            (points[a].coords - c)
                .norm_squared()
                .total_cmp(&(points[b].coords - c).norm_squared())
        })
        .unwrap_or(idx[0]);
    let mut out = vec![first];
    let mut dist: Vec<f64> = idx
        .iter()
        .map(|&i| (points[i] - points[first]).norm_squared())
        .collect();
    while out.len() < k {
        let (j, _) = dist
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
            .unwrap_or((0, &0.0));
        let pick = idx[j];
        out.push(pick);
        for (d, &i) in dist.iter_mut().zip(idx) {
            *d = d.min((points[i] - points[pick]).norm_squared());
        }
    }
    out
}

/// Centroid of the points `idx` of `points`.
pub(super) fn centroid(points: &[P3], idx: &[usize]) -> P3 {
    P3::from(idx.iter().map(|&i| points[i].coords).sum::<V3>() / idx.len().max(1) as f64)
}

impl Detector<'_> {
    /// The map's patches (see [`Patches`]).
    pub(super) fn patches(&self, omega: &[u8]) -> Patches {
        let cloud = &self.obj.cloud;
        // a finger-agnostic contact map (GenDexGrasp-style): one patch any finger may cover
        let any = omega.contains(&ANY_FINGER);
        let present = fingers_in_map(omega);
        let mut fitted = FingerSet::EMPTY;
        let mut patches: Vec<(u8, Vec<usize>)> = Vec::new();
        if any {
            let idx: Vec<usize> = (0..omega.len()).filter(|&i| omega[i] == ANY_FINGER).collect();
            if !self.finger_points[6].is_empty() && !self.finger_candidates[6].is_empty() {
                patches.push((
                    ANY_FINGER,
                    fps_subset(&cloud.points, &idx, self.settings.patch_points),
                ));
            }
        } else {
            for c in present.classes() {
                if self.finger_points[c as usize].is_empty() || self.finger_candidates[c as usize].is_empty()
                {
                    continue;
                }
                fitted.insert(c);
                let idx: Vec<usize> = (0..omega.len()).filter(|&i| omega[i] == c).collect();
                patches.push((c, fps_subset(&cloud.points, &idx, self.settings.patch_points)));
            }
        }
        Patches {
            any,
            present,
            fitted,
            list: patches,
        }
    }

    /// Initial (wrist, joints) of every start: per joint set (the open pose, and half-way to
    /// the middle of the limits) the Kabsch alignment of the hand's patch points onto the
    /// map's, spun about the mean patch normal and backed off as the settings say.
    pub(super) fn starts(&self, patches: &[(u8, Vec<usize>)]) -> Vec<(Pose, Vec<f64>)> {
        let cloud = &self.obj.cloud;
        let (lo, hi) = self.hand.tree.limits();
        let open = self.hand.open_pose.clone();
        let half: Vec<f64> = open
            .iter()
            .enumerate()
            .map(|(k, o)| o + 0.5 * (0.5 * (lo[k] + hi[k]) - o))
            .collect();
        let s = 0.02;
        let mut n_mean = V3::zeros();
        let mut out = Vec::new();
        for q in [open, half] {
            let fk = self.hand.forward(&q);
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for (c, idx) in patches {
                // a finger's contact candidates, or the palm's palmar surface points
                let pts: Vec<&crate::hand::HandPoint> = if *c == PALM_PATCH {
                    self.finger_points[7]
                        .iter()
                        .map(|&i| &self.hand.surface_points[i])
                        .collect()
                } else {
                    self.finger_candidates[slot(*c)]
                        .iter()
                        .map(|&i| &self.hand.contact_candidates[i])
                        .collect()
                };
                let h = P3::from(
                    pts.iter().map(|p| (fk[p.link] * p.p_link).coords).sum::<V3>() / pts.len() as f64,
                );
                let m = pts
                    .iter()
                    .map(|p| fk[p.link].rotation * p.n_link)
                    .sum::<V3>()
                    .try_normalize(1e-9)
                    .unwrap_or(self.hand.approach_wrist);
                let o = centroid(&cloud.points, idx);
                let n = idx
                    .iter()
                    .map(|&i| cloud.normals[i])
                    .sum::<V3>()
                    .try_normalize(1e-9)
                    .unwrap_or(V3::z());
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
                a.push(P3::from(
                    all.iter().map(|p| (fk[p.link] * p.p_link).coords).sum::<V3>() / all.len().max(1) as f64,
                ));
                b.push(P3::from(
                    cloud.points.iter().map(|p| p.coords).sum::<V3>() / cloud.points.len().max(1) as f64,
                ));
            }
            let w = kabsch(&a, &b);
            let axis = Unit::new_normalize(n_mean.try_normalize(1e-9).unwrap_or(V3::z()));
            let pivot = P3::from(b.iter().map(|p| p.coords).sum::<V3>() / b.len() as f64);
            for k in 0..self.settings.spins.max(1) {
                let r = UnitQuaternion::from_axis_angle(
                    &axis,
                    std::f64::consts::TAU * k as f64 / self.settings.spins.max(1) as f64,
                );
                let spin = Pose::from_parts(Translation3::from(pivot.coords - r * pivot.coords), r);
                for &back in &self.settings.backoffs_m {
                    out.push((
                        Pose::from_parts(
                            Translation3::from(axis.into_inner() * back),
                            UnitQuaternion::identity(),
                        ) * spin
                            * w,
                        q.clone(),
                    ));
                }
            }
        }
        out
    }
}
