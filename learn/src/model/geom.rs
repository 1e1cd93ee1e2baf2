//! Point-cloud index work for PointNet++ (outside autodiff): farthest point sampling, ball
//! query and three-nearest-neighbour interpolation weights, and the per-batch [`BatchGeom`]
//! the network layers consume. Coordinates are metres in the object frame.

/// Farthest point sampling: `k` indices into `pts`, starting from index `first` (dexfarm's
/// sampler, in f64; ties go to the lowest index, so the result is deterministic).
pub fn farthest_point_sampling(pts: &[[f32; 3]], k: usize, first: usize) -> Vec<u32> {
    let p: Vec<dexfarm::math::P3> = pts
        .iter()
        .map(|q| dexfarm::math::P3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2])))
        .collect();
    dexfarm::geometry::farthest_point_sampling(&p, k, first)
        .into_iter()
        .map(|i| i as u32)
        .collect()
}

#[inline]
fn dist2(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let (x, y, z) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    x * x + y * y + z * z
}

/// Ball query: for each centre, the first `k` point indices (in index order) within `radius`;
/// groups with fewer are padded with their first member (PointNet++'s convention). A centre
/// with no point in range (not possible when centres are drawn from `pts`) gets its nearest point.
pub fn ball_query(pts: &[[f32; 3]], centres: &[[f32; 3]], radius: f32, k: usize) -> Vec<u32> {
    let r2 = radius * radius;
    let mut out = Vec::with_capacity(centres.len() * k);
    for c in centres {
        let start = out.len();
        for (i, p) in pts.iter().enumerate() {
            if dist2(p, c) <= r2 {
                out.push(i as u32);
                if out.len() - start == k {
                    break;
                }
            }
        }
        if out.len() == start {
            let nearest = (0..pts.len())
                .min_by(|&a, &b| dist2(&pts[a], c).total_cmp(&dist2(&pts[b], c)))
                .unwrap_or(0);
            out.push(nearest as u32);
        }
        let first = out[start];
        while out.len() - start < k {
            out.push(first);
        }
    }
    out
}

/// The three nearest `coarse` points of every `fine` point and their inverse-distance weights
/// (normalised to sum 1). Returns (indices `[fine × 3]`, weights `[fine × 3]`).
pub fn three_nn(fine: &[[f32; 3]], coarse: &[[f32; 3]]) -> (Vec<u32>, Vec<f32>) {
    let mut idx = Vec::with_capacity(fine.len() * 3);
    let mut w = Vec::with_capacity(fine.len() * 3);
    for p in fine {
        let mut best = [(f32::INFINITY, 0u32); 3];
        for (j, c) in coarse.iter().enumerate() {
            let e = dist2(p, c);
            if e < best[2].0 {
                best[2] = (e, j as u32);
                if best[2].0 < best[1].0 {
                    best.swap(1, 2);
                    if best[1].0 < best[0].0 {
                        best.swap(0, 1);
                    }
                }
            }
        }
        // fewer than three coarse points: repeat the nearest
        for s in 1..3 {
            if !best[s].0.is_finite() {
                best[s] = best[0];
            }
        }
        let inv: Vec<f32> = best.iter().map(|b| 1.0 / (b.0.sqrt() + 1e-8)).collect();
        let sum: f32 = inv.iter().sum();
        for s in 0..3 {
            idx.push(best[s].1);
            w.push(inv[s] / sum);
        }
    }
    (idx, w)
}

/// One set-abstraction level of a batch.
#[derive(Clone, Debug)]
pub struct Level {
    /// Centres per sample.
    pub centres: usize,
    /// Samples per group.
    pub samples: usize,
    /// Group members as flat row indices into the previous level's `[B · N_prev]` rows, `[B·M·K]`.
    pub group: Vec<i64>,
    /// Member offsets from their centre divided by the radius, `[B·M·K·3]`.
    pub rel: Vec<f32>,
    /// Centre coordinates, m, `[B·M·3]`.
    pub xyz: Vec<f32>,
}

/// Interpolation from a coarse level back to the finer one before it.
#[derive(Clone, Debug)]
pub struct Interp {
    /// Flat row indices into the coarse level's `[B · M]` rows, `[B·N_fine·3]`.
    pub idx: Vec<i64>,
    /// Weights, `[B·N_fine·3]`.
    pub w: Vec<f32>,
}

/// The index structures of one batch of clouds for a network's levels.
#[derive(Clone, Debug)]
pub struct BatchGeom {
    /// Batch size.
    pub batch: usize,
    /// Points per cloud.
    pub points: usize,
    /// Input coordinates, m, `[B·N·3]`.
    pub xyz: Vec<f32>,
    /// Set-abstraction levels, finest first.
    pub levels: Vec<Level>,
    /// `interps[l]` maps level `l+1` (coarser) onto level `l` (level 0 = the input points).
    pub interps: Vec<Interp>,
}

/// Level sizes: (centres, radius m, samples per group).
pub type LevelSpec = (usize, f32, usize);

impl BatchGeom {
    /// Build the levels of `batch` clouds of `points` points each (`xyz` is `[B·N·3]`, m).
    pub fn new(xyz: &[f32], batch: usize, points: usize, specs: &[LevelSpec]) -> Self {
        assert_eq!(xyz.len(), batch * points * 3, "xyz must be [B·N·3]");
        let mut levels: Vec<Level> = specs
            .iter()
            .map(|&(m, _, k)| Level {
                centres: m,
                samples: k,
                group: Vec::new(),
                rel: Vec::new(),
                xyz: Vec::new(),
            })
            .collect();
        let mut interps: Vec<Interp> = specs
            .iter()
            .map(|_| Interp {
                idx: Vec::new(),
                w: Vec::new(),
            })
            .collect();
        for b in 0..batch {
            let mut prev: Vec<[f32; 3]> = xyz[b * points * 3..(b + 1) * points * 3]
                .chunks(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect();
            for (l, &(m, r, k)) in specs.iter().enumerate() {
                let n_prev = prev.len();
                let cidx = farthest_point_sampling(&prev, m, 0);
                assert_eq!(cidx.len(), m, "level {l}: {m} centres from {n_prev} points");
                let centres: Vec<[f32; 3]> = cidx.iter().map(|&i| prev[i as usize]).collect();
                let g = ball_query(&prev, &centres, r, k);
                let lv = &mut levels[l];
                for (ci, c) in centres.iter().enumerate() {
                    for &gi in &g[ci * k..(ci + 1) * k] {
                        let p = prev[gi as usize];
                        lv.group.push((b * n_prev + gi as usize) as i64);
                        lv.rel
                            .extend([(p[0] - c[0]) / r, (p[1] - c[1]) / r, (p[2] - c[2]) / r]);
                    }
                    lv.xyz.extend(c);
                }
                let (ii, ww) = three_nn(&prev, &centres);
                interps[l]
                    .idx
                    .extend(ii.iter().map(|&i| (b * m + i as usize) as i64));
                interps[l].w.extend(ww);
                prev = centres;
            }
        }
        Self {
            batch,
            points,
            xyz: xyz.to_vec(),
            levels,
            interps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dexfarm::rng::{RngExt, Stage, stream};

    fn cloud(n: usize, seed: u64) -> Vec<[f32; 3]> {
        let mut r = stream(seed, Stage::Learn, 0);
        (0..n)
            .map(|_| {
                [
                    r.random_range(-0.05f32..0.05),
                    r.random_range(-0.05f32..0.05),
                    r.random_range(-0.05f32..0.05),
                ]
            })
            .collect()
    }

    #[test]
    fn fps_matches_brute_force() {
        let p = cloud(300, 1);
        let got = farthest_point_sampling(&p, 40, 0);
        // brute force: each next point maximises the distance to the chosen set
        let mut chosen = vec![0usize];
        while chosen.len() < 40 {
            let mut best = (-1.0f32, 0usize);
            for i in 0..p.len() {
                let d = chosen
                    .iter()
                    .map(|&c| dist2(&p[i], &p[c]))
                    .fold(f32::INFINITY, f32::min);
                if d > best.0 {
                    best = (d, i);
                }
            }
            chosen.push(best.1);
        }
        assert_eq!(got.iter().map(|&i| i as usize).collect::<Vec<_>>(), chosen);
    }

    #[test]
    fn ball_query_matches_brute_force() {
        let p = cloud(500, 2);
        let c: Vec<[f32; 3]> = p.iter().step_by(25).copied().collect();
        let k = 12;
        let r = 0.02f32;
        let got = ball_query(&p, &c, r, k);
        for (ci, cc) in c.iter().enumerate() {
            let all: Vec<u32> = (0..p.len() as u32)
                .filter(|&i| dist2(&p[i as usize], cc) <= r * r)
                .collect();
            let g = &got[ci * k..(ci + 1) * k];
            let take = all.len().min(k);
            assert_eq!(&g[..take], &all[..take], "centre {ci}");
            assert!(
                g[take..].iter().all(|&x| x == all[0]),
                "padding repeats the first member"
            );
        }
    }

    #[test]
    fn three_nn_matches_brute_force_and_weights_sum_to_one() {
        let f = cloud(200, 3);
        let c = cloud(30, 4);
        let (idx, w) = three_nn(&f, &c);
        for (i, p) in f.iter().enumerate() {
            let mut order: Vec<usize> = (0..c.len()).collect();
            order.sort_by(|&a, &b| dist2(p, &c[a]).total_cmp(&dist2(p, &c[b])));
            let got: Vec<usize> = idx[i * 3..i * 3 + 3].iter().map(|&x| x as usize).collect();
            assert_eq!(got, order[..3].to_vec());
            let s: f32 = w[i * 3..i * 3 + 3].iter().sum();
            assert!((s - 1.0).abs() < 1e-5);
            assert!(w[i * 3] >= w[i * 3 + 1] && w[i * 3 + 1] >= w[i * 3 + 2]);
        }
    }

    #[test]
    fn batch_geom_indices_stay_in_their_sample() {
        let (b, n) = (3, 128);
        let xyz: Vec<f32> = (0..b).flat_map(|s| cloud(n, 10 + s as u64)).flatten().collect();
        let g = BatchGeom::new(&xyz, b, n, &[(32, 0.03, 8), (8, 0.06, 8)]);
        let l0 = &g.levels[0];
        assert_eq!(l0.group.len(), b * 32 * 8);
        for (j, &gi) in l0.group.iter().enumerate() {
            let sample = j / (32 * 8);
            assert_eq!(gi as usize / n, sample);
        }
        for (j, &gi) in g.levels[1].group.iter().enumerate() {
            assert_eq!(gi as usize / 32, j / (8 * 8));
        }
        assert!(
            l0.rel.iter().all(|v| v.abs() <= 1.0 + 1e-5),
            "offsets are within the radius"
        );
        assert_eq!(g.interps[0].idx.len(), b * n * 3);
        for (j, &ii) in g.interps[0].idx.iter().enumerate() {
            assert_eq!(ii as usize / 32, j / (n * 3));
        }
    }
}
