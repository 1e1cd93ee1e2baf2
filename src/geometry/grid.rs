//! A uniform grid over a fixed point set for radius queries (used by the grasp energy and the
//! contact maps). Cells are stored as sorted index ranges; a query visits the cells overlapping
//! the query cube, clamped to the grid, so its cost never exceeds the number of cells.

use crate::math::P3;

/// A uniform grid over points for radius queries (cell size in metres).
pub struct PointGrid {
    cell: f64,
    min: P3,
    dims: [usize; 3],
    starts: Vec<u32>,
    ids: Vec<u32>,
}

impl PointGrid {
    /// Index `points` in cubic cells of `cell` metres.
    pub fn new(points: &[P3], cell: f64) -> Self {
        let mut min = P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut max = P3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in points {
            for i in 0..3 {
                min[i] = min[i].min(p[i]);
                max[i] = max[i].max(p[i]);
            }
        }
        let dims = [0, 1, 2].map(|i| (((max[i] - min[i]) / cell).floor() as usize + 1).max(1));
        let n = dims[0] * dims[1] * dims[2];
        let idx = |p: &P3| -> usize {
            let c = [0, 1, 2].map(|i| (((p[i] - min[i]) / cell) as usize).min(dims[i] - 1));
            (c[2] * dims[1] + c[1]) * dims[0] + c[0]
        };
        let mut counts = vec![0u32; n + 1];
        for p in points {
            counts[idx(p) + 1] += 1;
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut ids = vec![0u32; points.len()];
        for (k, p) in points.iter().enumerate() {
            let c = idx(p);
            ids[fill[c] as usize] = k as u32;
            fill[c] += 1;
        }
        Self {
            cell,
            min,
            dims,
            starts: counts,
            ids,
        }
    }

    /// Point indices in cell order (points of one cell together, cells row by row): reorder
    /// the points by this and rebuild for a grid whose queries read memory in sequence.
    pub fn cell_order(&self) -> &[u32] {
        &self.ids
    }

    /// Call `f` with every point index whose cell overlaps the ball (centre, radius).
    pub fn for_each_near(&self, c: &P3, r: f64, f: impl FnMut(usize)) {
        self.for_each_in_box(
            &P3::new(c.x - r, c.y - r, c.z - r),
            &P3::new(c.x + r, c.y + r, c.z + r),
            f,
        );
    }

    /// Call `f` with every point index whose cell overlaps the box [lo, hi].
    pub fn for_each_in_box(&self, lo: &P3, hi: &P3, mut f: impl FnMut(usize)) {
        let lo = [0, 1, 2].map(|i| ((lo[i] - self.min[i]) / self.cell).floor());
        let hi = [0, 1, 2].map(|i| ((hi[i] - self.min[i]) / self.cell).floor());
        if (0..3).any(|i| hi[i] < 0.0 || lo[i] > (self.dims[i] - 1) as f64) {
            return;
        }
        let lo = [0, 1, 2].map(|i| lo[i].max(0.0) as usize);
        let hi = [0, 1, 2].map(|i| (hi[i] as usize).min(self.dims[i] - 1));
        // the cells of one x-row are adjacent in storage: one contiguous range per row (same
        // visiting order as cell by cell)
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let row = (z * self.dims[1] + y) * self.dims[0];
                let (a, b) = (
                    self.starts[row + lo[0]] as usize,
                    self.starts[row + hi[0] + 1] as usize,
                );
                for &id in &self.ids[a..b] {
                    f(id as usize);
                }
            }
        }
    }
}
