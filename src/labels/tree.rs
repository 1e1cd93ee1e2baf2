//! Trees over a few thousand points (the hand's surface points, the object cloud; one frame,
//! metres), built per call: k-d median splits along the key of largest spread, in place.
//! [`BoxTree`] gives every node the box of its points for the contact distance map's search;
//! [`coherent_order`] only returns the leaf order, which keeps points of similar position and
//! normal together.

use crate::math::{P3, V3};

/// Median k-d splits of `items` (key, original index) in place until a node holds at most
/// `leaf` items. Appends the nodes in preorder as (start, end, left, right); a leaf has
/// `left == right == 0` (the root is node 0 and never a child).
fn kd_split<const D: usize>(
    items: &mut [([f64; D], u32)],
    offset: usize,
    leaf: usize,
    nodes: &mut Vec<[u32; 4]>,
) -> u32 {
    let me = nodes.len() as u32;
    nodes.push([offset as u32, (offset + items.len()) as u32, 0, 0]);
    if items.len() > leaf {
        let (mut lo, mut hi) = ([f64::INFINITY; D], [f64::NEG_INFINITY; D]);
        for (k, _) in items.iter() {
            for d in 0..D {
                lo[d] = lo[d].min(k[d]);
                hi[d] = hi[d].max(k[d]);
            }
        }
        let axis = (0..D)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])).then(b.cmp(&a)))
            .unwrap_or(0);
        let mid = items.len() / 2;
        items.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]).then(a.1.cmp(&b.1)));
        let (a, b) = items.split_at_mut(mid);
        let l = kd_split(a, offset, leaf, nodes);
        let r = kd_split(b, offset + mid, leaf, nodes);
        nodes[me as usize][2] = l;
        nodes[me as usize][3] = r;
    }
    me
}

/// A binary tree of boxes over points, for radius-style searches.
pub(crate) struct BoxTree {
    /// Points in tree order (the points of a node are contiguous), m.
    pub pts: Vec<[f64; 3]>,
    /// Per node: (start, end, left, right); `left == 0` for a leaf.
    pub nodes: Vec<[u32; 4]>,
    /// Per node: the box of its points (min corner, max corner), m.
    pub boxes: Vec<([f64; 3], [f64; 3])>,
}

impl BoxTree {
    /// Leaves of at most `leaf` points.
    pub fn new(points: &[P3], leaf: usize) -> Self {
        let mut items: Vec<([f64; 3], u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| ([p.x, p.y, p.z], i as u32))
            .collect();
        let mut nodes = Vec::with_capacity(4 * points.len() / leaf.max(1) + 2);
        if !items.is_empty() {
            kd_split(&mut items, 0, leaf.max(1), &mut nodes);
        }
        let pts: Vec<[f64; 3]> = items.iter().map(|x| x.0).collect();
        let mut boxes = vec![([0.0; 3], [0.0; 3]); nodes.len()];
        // children come after their parent in preorder: fill from the back
        for i in (0..nodes.len()).rev() {
            let [s, e, l, r] = nodes[i];
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            let mut grow = |a: &[f64; 3], b: &[f64; 3]| {
                for d in 0..3 {
                    lo[d] = lo[d].min(a[d]);
                    hi[d] = hi[d].max(b[d]);
                }
            };
            if l == 0 {
                pts[s as usize..e as usize].iter().for_each(|p| grow(p, p));
            } else {
                [l, r]
                    .iter()
                    .for_each(|&c| grow(&boxes[c as usize].0, &boxes[c as usize].1));
            }
            boxes[i] = (lo, hi);
        }
        Self { pts, nodes, boxes }
    }

    /// The centre of node `i`'s box, m.
    pub fn centre(&self, i: u32) -> [f64; 3] {
        let (lo, hi) = &self.boxes[i as usize];
        [0, 1, 2].map(|d| 0.5 * (lo[d] + hi[d]))
    }
}

/// The indices of `points` in the leaf order of a k-d tree (leaves of 16) over position and
/// `weight_m`·normal (metres per unit of normal): consecutive points are near in both.
pub(crate) fn coherent_order(points: &[P3], normals: &[V3], weight_m: f64) -> Vec<u32> {
    let mut items: Vec<([f64; 6], u32)> = points
        .iter()
        .zip(normals)
        .enumerate()
        .map(|(i, (p, n))| {
            (
                [p.x, p.y, p.z, weight_m * n.x, weight_m * n.y, weight_m * n.z],
                i as u32,
            )
        })
        .collect();
    if !items.is_empty() {
        kd_split(&mut items, 0, 16, &mut Vec::new());
    }
    items.into_iter().map(|x| x.1).collect()
}
