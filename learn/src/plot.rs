//! Loss curve PNGs of given curves (the CVAE's and the evaluator's runs choose theirs): linear
//! axes from 0 to the largest value, a tick every epoch on x and every tenth of the range on y.

use std::path::Path;

use anyhow::{Context, Result};

const W: usize = 720;
const H: usize = 420;
const M: usize = 40;

struct Canvas(Vec<u8>);

impl Canvas {
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < W && (y as usize) < H {
            let i = (y as usize * W + x as usize) * 3;
            self.0[i..i + 3].copy_from_slice(&c);
        }
    }
    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: [u8; 3], thick: i64) {
        let steps = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as i64).max(1);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (x, y) = ((x0 + t * (x1 - x0)).round() as i64, (y0 + t * (y1 - y0)).round() as i64);
            for dx in -thick / 2..=thick / 2 {
                for dy in -thick / 2..=thick / 2 {
                    self.put(x + dx, y + dy, c);
                }
            }
        }
    }
}

/// Write curves (one value per epoch, with an RGB colour each) to `path`.
pub fn curves_png(series: &[(Vec<f64>, [u8; 3])], path: &Path) -> Result<()> {
    let mut cv = Canvas(vec![255; W * H * 3]);
    let epochs = series.iter().map(|s| s.0.len()).max().unwrap_or(0);
    let ymax = series.iter().flat_map(|s| s.0.iter().copied()).filter(|v| v.is_finite()).fold(1e-9, f64::max) * 1.05;
    let n = epochs.max(2) as f64 - 1.0;
    let px = |i: f64| M as f64 + i / n * (W - 2 * M) as f64;
    let py = |v: f64| (H - M) as f64 - v / ymax * (H - 2 * M) as f64;
    let axis = [90, 90, 90];
    cv.line((M as f64, (H - M) as f64), ((W - M) as f64, (H - M) as f64), axis, 1);
    cv.line((M as f64, M as f64), (M as f64, (H - M) as f64), axis, 1);
    for i in 0..epochs {
        cv.line((px(i as f64), (H - M) as f64), (px(i as f64), (H - M + 5) as f64), axis, 1);
    }
    for k in 0..=10 {
        let y = py(ymax / 1.05 * k as f64 / 10.0);
        cv.line(((M - 5) as f64, y), (M as f64, y), axis, 1);
        cv.line(((M + 1) as f64, y), ((W - M) as f64, y), [235, 235, 235], 1);
    }
    for (vals, c) in series {
        let pts: Vec<(f64, f64)> = vals.iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(i, v)| (px(i as f64), py(*v))).collect();
        for w in pts.windows(2) {
            cv.line(w[0], w[1], *c, 3);
        }
        for p in &pts {
            cv.line(*p, *p, *c, 7);
        }
    }
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, W as u32, H as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        w.write_image_data(&cv.0)?;
    }
    let tmp = path.with_extension("png.tmp");
    std::fs::write(&tmp, &bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {}", tmp.display()))?;
    Ok(())
}
