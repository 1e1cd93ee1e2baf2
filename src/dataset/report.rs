//! `synth report DIR`: a Markdown report (`DIR/report/report.md`) with PNG bar charts of the
//! class balance, Q1 / Q2 / ε histograms, grasp types, per-category yield, settle statistics and
//! time per stage. Every chart's numbers are also in a table beside it (the PNGs carry no text).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use crate::farm::Manifest;
use crate::io::columns::{read_parquet, Cols};

/// Draw a bar chart (values ≥ 0) as PNG bytes: 480 × 240, grey axes, one colour per bar.
pub fn bar_chart_png(values: &[f64]) -> Result<Vec<u8>> {
    let (w, h) = (480usize, 240usize);
    let mut px = vec![0u8; w * h]; // palette index 0 = white
    let (x0, y0, x1, y1) = (30usize, 10usize, w - 10, h - 20);
    for x in x0..=x1 {
        px[y1 * w + x] = 1;
    }
    for y in y0..=y1 {
        px[y * w + x0] = 1;
    }
    let max = values.iter().copied().fold(0.0f64, f64::max);
    let n = values.len().max(1);
    let slot = (x1 - x0 - 2) as f64 / n as f64;
    for (i, v) in values.iter().enumerate() {
        let frac = if max > 0.0 { (v / max).clamp(0.0, 1.0) } else { 0.0 };
        let top = y1 as f64 - frac * (y1 - y0) as f64;
        let a = x0 + 2 + (i as f64 * slot + slot * 0.1) as usize;
        let b = x0 + 2 + ((i + 1) as f64 * slot - slot * 0.1) as usize;
        for y in top.round() as usize..y1 {
            for x in a..b.max(a + 1).min(x1) {
                px[y * w + x] = 2 + (i % 6) as u8;
            }
        }
    }
    let palette: [u8; 24] = [255, 255, 255, 90, 90, 90, 31, 119, 180, 255, 127, 14, 44, 160, 44, 214, 39, 40, 148, 103, 189, 140, 86, 75];
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(png::ColorType::Indexed);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_palette(palette.to_vec());
        let mut wr = enc.write_header()?;
        wr.write_image_data(&px)?;
    }
    Ok(out)
}

fn histogram(v: &[f64], lo: f64, hi: f64, bins: usize) -> Vec<f64> {
    let mut h = vec![0.0; bins];
    for &x in v.iter().filter(|x| x.is_finite()) {
        let k = (((x - lo) / (hi - lo)) * bins as f64).floor().clamp(0.0, bins as f64 - 1.0) as usize;
        h[k] += 1.0;
    }
    h
}

struct Section<'a> {
    title: &'a str,
    file: &'a str,
    labels: Vec<String>,
    values: Vec<f64>,
}

/// Write `DIR/report/report.md` and its PNGs; returns the report's path.
pub fn report(dir: &Path) -> Result<std::path::PathBuf> {
    let mp = dir.join("manifest.json");
    let m: Manifest = serde_json::from_str(&std::fs::read_to_string(&mp).with_context(|| format!("reading {}", mp.display()))?)?;
    let (mut q1, mut eps, mut types, mut cat_total, mut cat_valid) = (Vec::new(), Vec::new(), BTreeMap::<String, f64>::new(), BTreeMap::<String, f64>::new(), BTreeMap::<String, f64>::new());
    let mut obj_cat = BTreeMap::<String, String>::new();
    for f in m.files.iter().filter(|f| f.path.starts_with("objects/")) {
        let b = read_parquet(&dir.join(&f.path), Some(&["object_id", "category"]))?;
        let c = Cols(&b);
        for (i, k) in c.str("object_id")?.into_iter().zip(c.str("category")?) {
            obj_cat.insert(i, k);
        }
    }
    for f in m.files.iter().filter(|f| f.path.starts_with("grasps/")) {
        let b = read_parquet(&dir.join(&f.path), Some(&["object_id", "q1", "epsilon", "grasp_type", "valid"]))?;
        let c = Cols(&b);
        let (oid, qq, ee, tt, vv) = (c.str("object_id")?, c.f64("q1")?, c.f64("epsilon")?, c.str("grasp_type")?, c.bool("valid")?);
        for r in 0..b.num_rows() {
            q1.push(qq[r]);
            eps.push(ee[r]);
            *types.entry(tt[r].clone()).or_default() += 1.0;
            let cat = obj_cat.get(&oid[r]).cloned().unwrap_or_default();
            *cat_total.entry(cat.clone()).or_default() += 1.0;
            *cat_valid.entry(cat).or_default() += if vv[r] { 1.0 } else { 0.0 };
        }
    }
    let (mut classes, mut pen, mut steps) = ([0.0f64; 3], Vec::new(), Vec::new());
    // per class: grasps lifted, lifts that held
    let (mut lifted, mut held) = ([0.0f64; 3], [0.0f64; 3]);
    for f in m.files.iter().filter(|f| f.path.starts_with("scene_grasps/")) {
        let b = read_parquet(&dir.join(&f.path), Some(&["class", "approach_penetration_m", "squeeze_penetration_m", "lift_checked", "lift_success"]))?;
        let c = Cols(&b);
        let (cls, apen, spen, chk, ok) = (c.u8("class")?, c.f64("approach_penetration_m")?, c.f64("squeeze_penetration_m")?, c.bool("lift_checked")?, c.bool("lift_success")?);
        for r in 0..b.num_rows() {
            let k = cls[r].min(2) as usize;
            classes[k] += 1.0;
            pen.push(apen[r].max(spen[r]));
            lifted[k] += f64::from(u8::from(chk[r]));
            held[k] += f64::from(u8::from(ok[r]));
        }
    }
    for f in m.files.iter().filter(|f| f.path.starts_with("scenes/")) {
        let b = read_parquet(&dir.join(&f.path), Some(&["settle_steps"]))?;
        steps.extend(Cols(&b).u32("settle_steps")?.iter().map(|&s| f64::from(s)));
    }
    let bins = |lo: f64, hi: f64, n: usize, unit: &str| (0..n).map(|i| format!("{:.3}–{:.3}{unit}", lo + (hi - lo) * i as f64 / n as f64, lo + (hi - lo) * (i + 1) as f64 / n as f64)).collect::<Vec<_>>();
    let max_eps = eps.iter().copied().fold(0.0f64, f64::max).max(1e-6);
    let max_steps = steps.iter().copied().fold(0.0f64, f64::max).max(1.0);
    let sections = vec![
        Section { title: "Class balance of scene grasps", file: "classes.png", labels: vec!["0 collision".into(), "1 negative".into(), "2 positive".into()], values: classes.to_vec() },
        Section { title: "Q1 of object grasps", file: "q1.png", labels: (0..=6).map(|k| format!("{k}/6")).collect(), values: histogram(&q1, -1.0 / 12.0, 13.0 / 12.0, 7) },
        Section {
            title: "Lift check: fraction of the lifted scene grasps that held, per class",
            file: "lift.png",
            labels: ["0 collision", "1 negative", "2 positive"].iter().zip(lifted).map(|(n, k)| format!("{n} ({k} lifted)")).collect(),
            values: (0..3).map(|k| if lifted[k] > 0.0 { held[k] / lifted[k] } else { 0.0 }).collect(),
        },
        Section { title: "Q2 deepest penetration along the execution (approach and squeeze) of scene grasps (m)", file: "q2.png", labels: bins(0.0, 0.02, 10, " m"), values: histogram(&pen, 0.0, 0.02, 10) },
        Section { title: "Epsilon (Ferrari–Canny L1)", file: "epsilon.png", labels: bins(0.0, max_eps, 10, ""), values: histogram(&eps, 0.0, max_eps * 1.0000001, 10) },
        Section { title: "Grasp types", file: "types.png", labels: types.keys().cloned().collect(), values: types.values().copied().collect() },
        Section {
            title: "Yield per category (fraction of valid grasps)",
            file: "yield.png",
            labels: cat_total.keys().cloned().collect(),
            values: cat_total.iter().map(|(k, t)| cat_valid.get(k).copied().unwrap_or(0.0) / t.max(1.0)).collect(),
        },
        Section { title: "Settle steps per scene", file: "settle.png", labels: bins(0.0, max_steps, 10, ""), values: histogram(&steps, 0.0, max_steps * 1.0000001, 10) },
        Section { title: "Time per stage part (s, summed over units)", file: "time.png", labels: m.seconds.keys().cloned().collect(), values: m.seconds.values().copied().collect() },
    ];
    let out = dir.join("report");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut md = String::new();
    writeln!(md, "# dexfarm dataset report\n")?;
    writeln!(md, "Dataset `{}`, schema {}, seed {}, run key `{}`.\n", dir.display(), m.schema_version, m.seed, &m.run_key[..12.min(m.run_key.len())])?;
    writeln!(md, "| table | rows |\n|---|---|")?;
    for (t, r) in &m.rows {
        writeln!(md, "| {t} | {r} |")?;
    }
    writeln!(md, "\nFailures: {} (see `failures.jsonl`).\n", m.counts.get("failures").copied().unwrap_or(0))?;
    for s in &sections {
        std::fs::write(out.join(s.file), bar_chart_png(&s.values)?).with_context(|| format!("writing {}", out.join(s.file).display()))?;
        writeln!(md, "## {}\n\n![{}]({})\n\n| bar | value |\n|---|---|", s.title, s.title, s.file)?;
        for (l, v) in s.labels.iter().zip(&s.values) {
            writeln!(md, "| {l} | {v:.4} |")?;
        }
        writeln!(md)?;
    }
    let p = out.join("report.md");
    std::fs::write(&p, md).with_context(|| format!("writing {}", p.display()))?;
    Ok(p)
}
