//! Convex hull facets in D dimensions (beneath–beyond), for the 6-D grasp wrench space.
//!
//! Points are added one at a time to an initial simplex; the facets a new point sees are
//! replaced by the cone from the point to their horizon. Every facet is a simplex of `D`
//! points with a unit outward normal `n` and offset `o` (`n·x + o ≤ 0` inside). Meant for the
//! few dozen points of a grasp's linearised friction cones, not for large inputs.

use rustc_hash::FxHashMap as HashMap;

/// A hull facet: vertex indices, unit outward normal and offset (`n·x + offset = 0`).
#[derive(Clone, Debug)]
pub struct Facet<const D: usize> {
    /// Indices of the facet's vertices.
    pub vertices: [usize; D],
    /// Unit outward normal.
    pub normal: [f64; D],
    /// Offset: the plane is `normal·x + offset = 0`, the hull is where it is `≤ 0`.
    pub offset: f64,
}

fn sub<const D: usize>(a: &[f64; D], b: &[f64; D]) -> [f64; D] {
    std::array::from_fn(|i| a[i] - b[i])
}

fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    (0..D).map(|i| a[i] * b[i]).sum()
}

/// Remove from `v` its components along the orthonormal `basis`, one vector after the other
/// (modified Gram–Schmidt).
fn reject<const D: usize>(v: &mut [f64; D], basis: &[[f64; D]]) {
    for b in basis {
        let c = dot(v, b);
        for i in 0..D {
            v[i] -= c * b[i];
        }
    }
}

/// The unit normal of the hyperplane through `D` points (generalised cross product via the
/// null space of the difference vectors), or None when they are affinely dependent.
fn plane<const D: usize>(pts: &[[f64; D]], idx: &[usize; D], scale: f64) -> Option<([f64; D], f64)> {
    // Gram–Schmidt on the D−1 differences, then the normal is the component of a coordinate
    // axis orthogonal to them (the axis that keeps most of its length)
    let base = pts[idx[0]];
    let mut basis: Vec<[f64; D]> = Vec::with_capacity(D - 1);
    for &k in &idx[1..] {
        let mut v = sub(&pts[k], &base);
        reject(&mut v, &basis);
        let n = dot(&v, &v).sqrt();
        if n <= 1e-12 * scale {
            return None;
        }
        basis.push(std::array::from_fn(|i| v[i] / n));
    }
    // the orthogonal complement of the D−1 basis vectors is a line: the projection of the axis
    // e_k onto it keeps the squared length 1 − Σ_b b_k², so the axis with the smallest Σ_b b_k²
    // keeps the most (the first of equals); it alone is projected (twice, for accuracy)
    let axis = (0..D)
        .map(|k| basis.iter().map(|b| b[k] * b[k]).sum::<f64>())
        .enumerate()
        .fold((0, f64::INFINITY), |m, (k, s)| if s < m.1 { (k, s) } else { m })
        .0;
    let mut v = [0.0; D];
    v[axis] = 1.0;
    for _ in 0..2 {
        reject(&mut v, &basis);
    }
    let len = dot(&v, &v).sqrt();
    if len <= 0.0 {
        return None;
    }
    let n: [f64; D] = std::array::from_fn(|i| v[i] / len);
    Some((n, -dot(&n, &base)))
}

/// Facets of the convex hull of `points`, or None when the points do not span D dimensions.
pub fn hull_facets<const D: usize>(points: &[[f64; D]]) -> Option<Vec<Facet<D>>> {
    if points.len() <= D {
        return None;
    }
    let scale = points
        .iter()
        .flat_map(|p| p.iter())
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-300);
    let tol = 1e-10 * scale;
    // initial simplex: greedily the point farthest from the affine span so far
    let centroid: [f64; D] =
        std::array::from_fn(|i| points.iter().map(|p| p[i]).sum::<f64>() / points.len() as f64);
    let first = (0..points.len()).max_by(|&a, &b| {
        dot(&sub(&points[a], &centroid), &sub(&points[a], &centroid))
            .total_cmp(&dot(&sub(&points[b], &centroid), &sub(&points[b], &centroid)))
    })?;
    let mut simplex = vec![first];
    let mut basis: Vec<[f64; D]> = Vec::new();
    while simplex.len() < D + 1 {
        let mut best = (0.0, usize::MAX, [0.0; D]);
        for (k, p) in points.iter().enumerate() {
            let mut v = sub(p, &points[first]);
            reject(&mut v, &basis);
            let n = dot(&v, &v).sqrt();
            if n > best.0 {
                best = (n, k, v);
            }
        }
        if best.0 <= 1e-9 * scale {
            return None;
        }
        basis.push(std::array::from_fn(|i| best.2[i] / best.0));
        simplex.push(best.1);
    }
    let interior: [f64; D] =
        std::array::from_fn(|i| simplex.iter().map(|&k| points[k][i]).sum::<f64>() / (D + 1) as f64);
    let make = |idx: [usize; D]| -> Option<Facet<D>> {
        let (mut n, mut o) = plane(points, &idx, scale)?;
        if dot(&n, &interior) + o > 0.0 {
            n = n.map(|x| -x);
            o = -o;
        }
        Some(Facet {
            vertices: idx,
            normal: n,
            offset: o,
        })
    };
    let mut facets: Vec<Facet<D>> = Vec::new();
    for skip in 0..=D {
        let idx: Vec<usize> = simplex
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != skip)
            .map(|(_, &k)| k)
            .collect();
        facets.push(make(idx.try_into().ok()?)?);
    }
    let in_simplex: std::collections::HashSet<usize> = simplex.iter().copied().collect();
    // add the others, farthest from the interior first (fewer temporary facets)
    let mut order: Vec<usize> = (0..points.len()).filter(|k| !in_simplex.contains(k)).collect();
    order.sort_by(|&a, &b| {
        dot(&sub(&points[b], &interior), &sub(&points[b], &interior))
            .total_cmp(&dot(&sub(&points[a], &interior), &sub(&points[a], &interior)))
    });
    for p in order {
        let visible: Vec<bool> = facets
            .iter()
            .map(|f| dot(&f.normal, &points[p]) + f.offset > tol)
            .collect();
        if !visible.iter().any(|&v| v) {
            continue;
        }
        let mut ridges: HashMap<[usize; D], (u32, usize)> = HashMap::default();
        for (fi, f) in facets.iter().enumerate() {
            if !visible[fi] {
                continue;
            }
            for skip in 0..D {
                let mut r = [usize::MAX; D];
                let mut k = 0;
                for (i, &v) in f.vertices.iter().enumerate() {
                    if i != skip {
                        r[k] = v;
                        k += 1;
                    }
                }
                r[..D - 1].sort_unstable();
                let e = ridges.entry(r).or_insert((0, skip));
                e.0 += 1;
            }
        }
        let mut new_facets: Vec<Facet<D>> = facets
            .iter()
            .zip(&visible)
            .filter(|(_, v)| !**v)
            .map(|(f, _)| f.clone())
            .collect();
        let mut horizon: Vec<[usize; D]> = ridges
            .into_iter()
            .filter(|(_, (c, _))| *c == 1)
            .map(|(r, _)| r)
            .collect();
        horizon.sort_unstable();
        for mut r in horizon {
            r[D - 1] = p;
            if let Some(f) = make(r) {
                new_facets.push(f);
            }
        }
        facets = new_facets;
    }
    Some(facets)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cube_hull_in_3d_and_hypercube_in_4d() {
        let mut pts: Vec<[f64; 3]> = (0..8)
            .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
            .collect();
        pts.push([0.5, 0.5, 0.5]);
        let f = hull_facets(&pts).expect("hull");
        assert_eq!(f.len(), 12, "a cube triangulates into 12 facets");
        for p in &pts {
            for fa in &f {
                assert!(dot(&fa.normal, p) + fa.offset <= 1e-9);
            }
        }
        let c: [f64; 3] = [0.5; 3];
        let dmin = f
            .iter()
            .map(|fa| -(dot(&fa.normal, &c) + fa.offset))
            .fold(f64::INFINITY, f64::min);
        assert!((dmin - 0.5).abs() < 1e-12);
        let pts4: Vec<[f64; 4]> = (0..16)
            .map(|i| std::array::from_fn(|k| ((i >> k) & 1) as f64 * 2.0 - 1.0))
            .collect();
        let f4 = hull_facets(&pts4).expect("hull");
        let d4 = f4.iter().map(|fa| -fa.offset).fold(f64::INFINITY, f64::min);
        assert!((d4 - 1.0).abs() < 1e-12);
        assert!(
            hull_facets(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]).is_none(),
            "flat set"
        );
    }
}
