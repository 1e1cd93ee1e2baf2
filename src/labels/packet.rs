//! The search of [`super::min_aligned_distances`] for packets of [`LANES`] object points at
//! once (one frame, metres). The points of a packet are consecutive in the coherent order, so
//! their search regions overlap: the packet walks the hand-point tree once, a node is entered
//! when any lane's ball meets its box, and a leaf's 8 hand points are tested against all lanes
//! together. The per-lane tests are straight-line loops over `[f64; LANES]`, which the compiler
//! turns into vector instructions (AVX-512 or AVX2 where the CPU has them, chosen at run time;
//! plain code elsewhere). Every test is a rigorous lower bound of `D`, and `D` itself is only
//! ever taken with the scalar expression of [`super::aligned_below`], so the result is the same
//! exact minimum on every path.

use super::tree::BoxTree;
use super::{HAND_LEAF, exp_lower};
use crate::math::{P3, V3};

/// Object points per packet.
pub(super) const LANES: usize = 8;
type Lanes = [f64; LANES];

/// The hand points of every leaf, coordinates apart, padded to [`HAND_LEAF`] by repeating the
/// leaf's last point (a repeated point cannot change a minimum).
struct LeafPoints {
    x: Vec<[f64; HAND_LEAF]>,
    y: Vec<[f64; HAND_LEAF]>,
    z: Vec<[f64; HAND_LEAF]>,
    /// Tree-order index of each padded hand point.
    id: Vec<[u32; HAND_LEAF]>,
}

/// An upper bound of `eˣ` for `x ≥ 0`: with `y = x/8`, `eʸ ≤ T₅(y)/(1 − y⁶/720)` (Taylor's
/// remainder is at most `eʸ·y⁶/720`), raised to the 8th power and enlarged by 1e-12 relative
/// against rounding; infinite where the denominator is not positive. Within 3e-4 of `eˣ` for
/// `x ≤ 4` (γ = 2).
#[inline(always)]
fn exp_upper(x: f64) -> f64 {
    let y = 0.125 * x.max(0.0);
    let t = 1.0 + y * (1.0 + y * (0.5 + y * (1.0 / 6.0 + y * (1.0 / 24.0 + y * (1.0 / 120.0)))));
    let y3 = y * y * y;
    let den = 1.0 - y3 * y3 * (1.0 / 720.0);
    let e = t / den;
    let e2 = e * e;
    let e4 = e2 * e2;
    if den > 0.0 {
        e4 * e4 * (1.0 + 1e-12)
    } else {
        f64::INFINITY
    }
}

/// What the packet search needs besides the points: the egg's ball constants of
/// [`super::egg_ball`] and the growth for the `1e-5` of the cosine.
#[derive(Clone, Copy)]
pub(super) struct Egg {
    pub gamma: f64,
    pub a: f64,
    pub b: f64,
    pub grow: f64,
}

impl Egg {
    /// The ball that every hand point with `D(o, h) < u` lies in, as (centre, squared radius):
    /// the egg's ball (its dilation for the `1e-5` of the cosine taken with [`exp_upper`], a
    /// little larger than with the exponential), or `B(o, u)` where that is not defined (see
    /// `min_aligned_distances`).
    #[inline(always)]
    fn ball(&self, o: [f64; 3], n: [f64; 3], u: f64) -> ([f64; 3], f64) {
        let x = self.grow / u;
        if !u.is_finite() || u < 1e-3 || x > 5.0 {
            return (o, u * u);
        }
        let r = self.b * u + self.gamma * 1e-5 * exp_upper(x);
        (
            [
                o[0] + self.a * u * n[0],
                o[1] + self.a * u * n[1],
                o[2] + self.a * u * n[2],
            ],
            r * r,
        )
    }
}

/// The state of one packet: its object points and normals, the best `D` so far (`u`), the
/// tree-order index of the hand point that gave it, and each lane's ball.
struct Packet {
    o: [Lanes; 3],
    n: [Lanes; 3],
    u: Lanes,
    arg: [u32; LANES],
    c: [Lanes; 3],
    r2: Lanes,
}

impl Packet {
    #[inline(always)]
    fn lane_o(&self, l: usize) -> [f64; 3] {
        [self.o[0][l], self.o[1][l], self.o[2][l]]
    }
    #[inline(always)]
    fn lane_n(&self, l: usize) -> [f64; 3] {
        [self.n[0][l], self.n[1][l], self.n[2][l]]
    }
    /// Lower `u` of lane `l` to `v` and shrink its ball.
    #[inline(always)]
    fn lower(&mut self, l: usize, v: f64, arg: u32, egg: &Egg) {
        self.u[l] = v;
        self.arg[l] = arg;
        self.set_ball(l, egg);
    }
    /// Lane `l`'s ball for its `u`.
    #[inline(always)]
    fn set_ball(&mut self, l: usize, egg: &Egg) {
        let (c, r2) = egg.ball(self.lane_o(l), self.lane_n(l), self.u[l]);
        (self.c[0][l], self.c[1][l], self.c[2][l], self.r2[l]) = (c[0], c[1], c[2], r2);
    }
    /// Does any lane's ball meet the box?
    #[inline(always)]
    fn meets(&self, (lo, hi): &([f64; 3], [f64; 3])) -> bool {
        let mut hit = 0u32;
        for l in 0..LANES {
            let mut a = 0.0;
            for d in 0..3 {
                let t = self.c[d][l].max(lo[d]).min(hi[d]) - self.c[d][l];
                a += t * t;
            }
            hit |= ((a < self.r2[l]) as u32) << l;
        }
        hit != 0
    }
    /// The lanes whose lower bound of `D` over the box is at most `u`, as bits. With `d` the
    /// distance from `o` to the box, `s` the box's support along `n_o` (the largest
    /// `(h − o)·n_o`) and `d_max` the farthest corner, `cos ≤ s/d` when `s > 0`, and
    /// `cos ≤ s/(d_max + 1e-5)` otherwise (the `1e-5` can only raise a negative cosine as far as
    /// that), so `D ≥ d·e^{γ(1 − cos)}`, bounded below by [`exp_lower`] and shaved by 1e-12.
    #[inline(always)]
    fn box_lanes(&self, (lo, hi): &([f64; 3], [f64; 3]), gamma: f64) -> u32 {
        let mut bits = 0u32;
        for l in 0..LANES {
            let (mut d2, mut f2, mut sup) = (0.0, 0.0, 0.0);
            for k in 0..3 {
                let (a, b) = (lo[k] - self.o[k][l], hi[k] - self.o[k][l]);
                let t = a.max(0.0) + b.min(0.0);
                d2 += t * t;
                let f = a.abs().max(b.abs());
                f2 += f * f;
                sup += (a * self.n[k][l]).max(b * self.n[k][l]);
            }
            let d = d2.sqrt();
            let cos_ub = if sup > 0.0 {
                (sup / d).min(1.0)
            } else {
                sup / (f2.sqrt() + 1e-5)
            };
            let bound = d * exp_lower(gamma * (1.0 - cos_ub)) * (1.0 - 1e-12);
            // d = 0 (the point in the box) gives NaN or 0 here: the lane passes either way
            bits |= ((!(bound > self.u[l])) as u32) << l;
        }
        bits
    }
    /// For hand point `h` and lane `l`: `h − o`, its squared length, its length and the
    /// exponent `x = γ(1 − cos)` of `D` (the expressions of [`super::aligned_below`]).
    #[inline(always)]
    fn pair(&self, h: [f64; 3], l: usize, gamma: f64) -> (f64, f64, f64) {
        let v = [h[0] - self.o[0][l], h[1] - self.o[1][l], h[2] - self.o[2][l]];
        let d2o = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        let d = d2o.sqrt();
        let x =
            gamma * (1.0 - (v[0] * self.n[0][l] + v[1] * self.n[1][l] + v[2] * self.n[2][l]) / (d + 1e-5));
        (d2o, d, x)
    }
    /// The lanes where the hand point `h` passes the balls and the polynomial lower bound of
    /// `D`, among `lanes`, as bits.
    #[inline(always)]
    fn point_lanes(&self, h: [f64; 3], gamma: f64, lanes: u32) -> u32 {
        let mut bits = 0u32;
        for l in 0..LANES {
            let (d2o, d, x) = self.pair(h, l, gamma);
            let w = [h[0] - self.c[0][l], h[1] - self.c[1][l], h[2] - self.c[2][l]];
            let d2c = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
            let u = self.u[l];
            let pass = d2o < u * u && d2c < self.r2[l] && d * exp_lower(x) <= u;
            bits |= (pass as u32) << l;
        }
        bits & lanes
    }
    /// An upper bound of `D` from `h` for every lane ([`exp_upper`]) lowers `u` where it is
    /// smaller, without the balls ([`Packet::refresh`] then). A seeded `u` exceeds the exact `D`
    /// of its pair, so the search still finds the exact minimum, which is below it.
    #[inline(always)]
    fn seed(&mut self, h: [f64; 3], arg: u32, gamma: f64) {
        for l in 0..LANES {
            let (_, d, x) = self.pair(h, l, gamma);
            let ub = d * exp_upper(x) * (1.0 + 1e-12);
            let lower = ub < self.u[l];
            self.u[l] = if lower { ub } else { self.u[l] };
            self.arg[l] = if lower { arg } else { self.arg[l] };
        }
    }
    /// Every lane's ball for its `u`.
    #[inline(always)]
    fn refresh(&mut self, egg: &Egg) {
        for l in 0..LANES {
            self.set_ball(l, egg);
        }
    }
}

/// The search over all object points, in packets of [`LANES`] consecutive points of `order`.
/// `out[i]` = `min_h D(o_i, h)`.
#[inline(always)]
fn search(obj_pts: &[P3], obj_nrm: &[V3], order: &[u32], ht: &BoxTree, egg: Egg, out: &mut [f64]) {
    let gamma = egg.gamma;
    // leaf slots (node → leaf number), the padded leaf points, and each hand point's leaf
    let mut slot = vec![u32::MAX; ht.nodes.len()];
    let mut leaf_of = vec![0u32; ht.pts.len()];
    let mut lp = LeafPoints {
        x: Vec::new(),
        y: Vec::new(),
        z: Vec::new(),
        id: Vec::new(),
    };
    for (i, &[s0, s1, l, _]) in ht.nodes.iter().enumerate() {
        if l == 0 {
            slot[i] = lp.x.len() as u32;
            let ids: [u32; HAND_LEAF] =
                std::array::from_fn(|j| (s0 as usize + j).min(s1 as usize - 1) as u32);
            lp.x.push(ids.map(|k| ht.pts[k as usize][0]));
            lp.y.push(ids.map(|k| ht.pts[k as usize][1]));
            lp.z.push(ids.map(|k| ht.pts[k as usize][2]));
            lp.id.push(ids);
            leaf_of[s0 as usize..s1 as usize].fill(slot[i]);
        }
    }
    let mut stack: Vec<u32> = Vec::with_capacity(64);
    let mut prev_args = [u32::MAX; LANES];
    for chunk in order.chunks(LANES) {
        let idx: [usize; LANES] = std::array::from_fn(|l| chunk[l.min(chunk.len() - 1)] as usize);
        let o = [0, 1, 2].map(|d| idx.map(|i| obj_pts[i][d]));
        let n = [0, 1, 2].map(|d| idx.map(|i| obj_nrm[i][d]));
        let mut pk = Packet {
            c: o,
            o,
            n,
            u: [f64::INFINITY; LANES],
            arg: [u32::MAX; LANES],
            r2: [f64::INFINITY; LANES],
        };
        // seeds: upper bounds from the leaves that held the previous packet's nearest points
        let mut seen = [u32::MAX; LANES];
        for (k, &a) in prev_args.iter().enumerate() {
            if a == u32::MAX {
                continue;
            }
            let s = leaf_of[a as usize];
            if seen[..k].contains(&s) {
                continue;
            }
            seen[k] = s;
            let s = s as usize;
            for j in 0..HAND_LEAF {
                pk.seed([lp.x[s][j], lp.y[s][j], lp.z[s][j]], lp.id[s][j], gamma);
            }
        }
        pk.refresh(&egg);
        stack.clear();
        stack.push(0);
        while let Some(ni) = stack.pop() {
            let bx = &ht.boxes[ni as usize];
            if !pk.meets(bx) {
                continue;
            }
            let [_, _, l, r] = ht.nodes[ni as usize];
            if l == 0 {
                let lanes = pk.box_lanes(bx, gamma);
                if lanes == 0 {
                    continue;
                }
                let s = slot[ni as usize] as usize;
                for j in 0..HAND_LEAF {
                    let h = [lp.x[s][j], lp.y[s][j], lp.z[s][j]];
                    let mut bits = pk.point_lanes(h, gamma, lanes);
                    while bits != 0 {
                        let ln = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        if let Some(dd) =
                            super::aligned_below(&h, &pk.lane_o(ln), &pk.lane_n(ln), gamma, pk.u[ln])
                            && dd < pk.u[ln]
                        {
                            pk.lower(ln, dd, lp.id[s][j], &egg);
                        }
                    }
                }
            } else {
                // the nearer child (to the lanes' mean ball centre) on top of the stack
                let m = [0, 1, 2].map(|d| pk.c[d].iter().sum::<f64>() / LANES as f64);
                let (dl, dr) = (super::d2(&ht.centre(l), &m), super::d2(&ht.centre(r), &m));
                let (near, far) = if dl <= dr { (l, r) } else { (r, l) };
                if pk.meets(&ht.boxes[far as usize]) {
                    stack.push(far);
                }
                if pk.meets(&ht.boxes[near as usize]) {
                    stack.push(near);
                }
            }
        }
        for (l, &i) in chunk.iter().enumerate() {
            out[i as usize] = pk.u[l];
        }
        prev_args = pk.arg;
    }
}

/// [`search`] compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn search_avx512(obj_pts: &[P3], obj_nrm: &[V3], order: &[u32], ht: &BoxTree, egg: Egg, out: &mut [f64]) {
    search(obj_pts, obj_nrm, order, ht, egg, out)
}

/// [`search`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn search_avx2(obj_pts: &[P3], obj_nrm: &[V3], order: &[u32], ht: &BoxTree, egg: Egg, out: &mut [f64]) {
    search(obj_pts, obj_nrm, order, ht, egg, out)
}

/// Which instructions [`run`] uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// The best the CPU has.
    Best,
    /// AVX2 at most (for tests of that path on CPUs with AVX-512).
    Avx2,
    /// Plain code (the build's baseline).
    Portable,
}

/// [`search`] with the widest vectors the CPU has, up to `isa`.
pub(super) fn run(
    obj_pts: &[P3],
    obj_nrm: &[V3],
    order: &[u32],
    ht: &BoxTree,
    egg: Egg,
    out: &mut [f64],
    isa: Isa,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Best && std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked above)
            return unsafe { search_avx512(obj_pts, obj_nrm, order, ht, egg, out) };
        }
        if isa != Isa::Portable && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked above)
            return unsafe { search_avx2(obj_pts, obj_nrm, order, ht, egg, out) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = isa; // one path only
    search(obj_pts, obj_nrm, order, ht, egg, out)
}

#[cfg(test)]
mod tests {
    use super::exp_upper;
    use crate::math::Portable as _;

    #[test]
    fn exp_upper_bounds_exp_from_above_and_is_tight_for_gamma_2() {
        for i in 0..=4000 {
            let x = i as f64 * 1e-3;
            let (e, u) = (x.exp_p(), exp_upper(x));
            assert!(u >= e && u <= e * (1.0 + 3e-4), "x {x}: {u} vs {e}");
        }
        assert!(exp_upper(40.0) >= 40f64.exp_p());
        assert_eq!(exp_upper(200.0), f64::INFINITY);
    }
}
