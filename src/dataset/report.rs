//! `synth report DIR`: `DIR/report/index.html` (self-contained: its pictures lie beside it, no
//! network) and the same content as Markdown (`report.md`): the dataset summary, tables per
//! category and per hand (objects, grasps, valid fraction, Q1 and ε, grasp types,
//! affordances), the class balance of scene grasps and the lift check, settle statistics, time
//! per stage, labelled charts of each ([`crate::plot`]), the run's settings and failures, and a
//! gallery of rendered grasps and scenes ([`super::gallery`]).
//!
//! (Over 600 lines: one page: each section reads its tables and writes its part of the HTML and the
//! Markdown (the gallery is `gallery.rs`).)

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use super::gallery::gallery;
use super::reader::Dataset;
use crate::io::col;
use crate::io::columns::{Cols, read_parquet};
use crate::plot::page::{Block, Page, table};
use crate::plot::{Axis, BarSeries, Chart, Data, Format, wilson};

/// The median of the finite values (NaN when there is none).
fn median(v: &[f64]) -> f64 {
    let mut f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if f.is_empty() {
        return f64::NAN;
    }
    f.sort_by(f64::total_cmp);
    let n = f.len();
    if n % 2 == 1 {
        f[n / 2]
    } else {
        0.5 * (f[n / 2 - 1] + f[n / 2])
    }
}

fn histogram(v: &[f64], edges: &[f64]) -> Vec<f64> {
    let bins = edges.len() - 1;
    let (lo, hi) = (edges[0], edges[bins]);
    let mut h = vec![0.0; bins];
    for &x in v.iter().filter(|x| x.is_finite()) {
        // values beyond the last edge count in the last bin (its label says so)
        let k = (((x - lo) / (hi - lo)) * bins as f64)
            .floor()
            .clamp(0.0, bins as f64 - 1.0) as usize;
        h[k] += 1.0;
    }
    h
}

fn edges(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..=n).map(|i| lo + (hi - lo) * i as f64 / n as f64).collect()
}

fn frac(k: usize, n: usize) -> String {
    if n == 0 {
        "–".into()
    } else {
        format!("{:.2}", k as f64 / n as f64)
    }
}

fn num(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "–".into()
    }
}

/// "pinch 3, tripod 2" from counts, largest first.
fn tally(m: &BTreeMap<String, usize>) -> String {
    let mut v: Vec<(&String, &usize)> = m.iter().collect();
    v.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    v.iter()
        .map(|(k, n)| format!("{k} {n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[derive(Default)]
struct GraspStats {
    grasps: usize,
    valid: usize,
    q1: Vec<f64>,
    eps: Vec<f64>,
    types: BTreeMap<String, usize>,
    affordances: BTreeMap<String, usize>,
    objects: std::collections::BTreeSet<String>,
}

impl GraspStats {
    fn add(&mut self, object: &str, q1: f64, eps: f64, ty: &str, aff: &str, valid: bool) {
        self.grasps += 1;
        self.valid += usize::from(valid);
        self.q1.push(q1);
        self.eps.push(eps);
        *self.types.entry(ty.to_string()).or_default() += 1;
        *self.affordances.entry(aff.to_string()).or_default() += 1;
        self.objects.insert(object.to_string());
    }
}

/// Scene-grasp counts of one hand: per class, grasps, lifted, rejected and held.
#[derive(Default, Clone, Copy)]
struct ClassStats {
    grasps: [usize; 3],
    lifted: [usize; 3],
    /// Lifts not executed (the pregrasp inside the table or an instance).
    rejected: [usize; 3],
    held: [usize; 3],
}

/// Write `DIR/report/` (index.html, report.md, the charts and the gallery); returns the path
/// of `index.html`.
pub fn report(dir: &Path) -> Result<PathBuf> {
    let ds = Dataset::open(dir)?;
    let m = &ds.manifest;
    let out = dir.join("report");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;

    // objects and grasps
    let mut obj_cat = BTreeMap::<String, String>::new();
    let mut objects_per_cat = BTreeMap::<String, usize>::new();
    for f in ds.files("objects") {
        let b = read_parquet(&f, Some(&[col::objects::OBJECT_ID, col::objects::CATEGORY]))?;
        let c = Cols(&b);
        for (i, k) in c
            .str(col::objects::OBJECT_ID)?
            .into_iter()
            .zip(c.str(col::objects::CATEGORY)?)
        {
            *objects_per_cat.entry(k.clone()).or_default() += 1;
            obj_cat.insert(i, k);
        }
    }
    let (mut per_cat, mut per_hand) = (
        BTreeMap::<String, GraspStats>::new(),
        BTreeMap::<String, GraspStats>::new(),
    );
    let mut cat_hand = BTreeMap::<(String, String), (usize, usize)>::new();
    let (mut all_q1, mut all_eps) = (Vec::new(), Vec::new());
    for f in ds.files("grasps") {
        let b = read_parquet(
            &f,
            Some(&[
                col::grasps::OBJECT_ID,
                col::grasps::HAND,
                col::grasps::Q1,
                col::grasps::EPSILON,
                col::grasps::GRASP_TYPE,
                col::grasps::AFFORDANCE,
                col::grasps::VALID,
            ]),
        )?;
        let c = Cols(&b);
        let (oid, hand, qq, ee, tt, aa, vv) = (
            c.str(col::grasps::OBJECT_ID)?,
            c.str(col::grasps::HAND)?,
            c.f64(col::grasps::Q1)?,
            c.f64(col::grasps::EPSILON)?,
            c.str(col::grasps::GRASP_TYPE)?,
            c.str(col::grasps::AFFORDANCE)?,
            c.bool(col::grasps::VALID)?,
        );
        for r in 0..b.num_rows() {
            let cat = obj_cat.get(&oid[r]).cloned().unwrap_or_default();
            per_cat
                .entry(cat.clone())
                .or_default()
                .add(&oid[r], qq[r], ee[r], &tt[r], &aa[r], vv[r]);
            per_hand
                .entry(hand[r].clone())
                .or_default()
                .add(&oid[r], qq[r], ee[r], &tt[r], &aa[r], vv[r]);
            let e = cat_hand.entry((cat, hand[r].clone())).or_default();
            e.0 += 1;
            e.1 += usize::from(vv[r]);
            all_q1.push(qq[r]);
            all_eps.push(ee[r]);
        }
    }
    // scene grasps
    let mut classes = BTreeMap::<String, ClassStats>::new();
    let mut cat_classes = BTreeMap::<String, [usize; 3]>::new();
    // positives per (hand, scene, instance)
    let mut positives = BTreeMap::<(String, u64, u16), usize>::new();
    // scene grasps per class, per (hand, scene)
    let mut per_scene = BTreeMap::<(String, u64), [usize; 3]>::new();
    let mut pen_mm = Vec::new();
    for f in ds.files("scene_grasps") {
        let b = read_parquet(
            &f,
            Some(&[
                col::scene_grasps::SCENE_ID,
                col::scene_grasps::INSTANCE,
                col::scene_grasps::OBJECT_ID,
                col::scene_grasps::HAND,
                col::scene_grasps::CLASS,
                col::scene_grasps::APPROACH_PENETRATION_M,
                col::scene_grasps::SQUEEZE_PENETRATION_M,
                col::scene_grasps::LIFT_CHECKED,
                col::scene_grasps::LIFT_SUCCESS,
                col::scene_grasps::LIFT_REJECTED,
            ]),
        )?;
        let c = Cols(&b);
        let (hand, cls, apen, spen, chk, ok) = (
            c.str(col::scene_grasps::HAND)?,
            c.u8(col::scene_grasps::CLASS)?,
            c.f64(col::scene_grasps::APPROACH_PENETRATION_M)?,
            c.f64(col::scene_grasps::SQUEEZE_PENETRATION_M)?,
            c.bool(col::scene_grasps::LIFT_CHECKED)?,
            c.bool(col::scene_grasps::LIFT_SUCCESS)?,
        );
        let rej = c.bool(col::scene_grasps::LIFT_REJECTED)?;
        let (sid, inst, oid) = (
            c.u64(col::scene_grasps::SCENE_ID)?,
            c.u16(col::scene_grasps::INSTANCE)?,
            c.str(col::scene_grasps::OBJECT_ID)?,
        );
        for r in 0..b.num_rows() {
            let k = usize::from(cls[r].min(2));
            let cat = obj_cat.get(&oid[r]).cloned().unwrap_or_default();
            cat_classes.entry(cat).or_default()[k] += 1;
            per_scene.entry((hand[r].clone(), sid[r])).or_default()[k] += 1;
            if k == 2 {
                *positives.entry((hand[r].clone(), sid[r], inst[r])).or_default() += 1;
            }
            let s = classes.entry(hand[r].clone()).or_default();
            s.grasps[k] += 1;
            s.lifted[k] += usize::from(chk[r]);
            s.held[k] += usize::from(chk[r] && ok[r]);
            s.rejected[k] += usize::from(chk[r] && rej[r]);
            pen_mm.push(apen[r].max(spen[r]) * 1000.0);
        }
    }
    // scenes
    let (mut steps, mut drift_mm, mut rest_pen_mm, mut hit_cap, mut respawns) =
        (Vec::new(), Vec::new(), Vec::new(), 0u64, 0u64);
    // visible instances (some points in the kept cloud), by scene
    let mut visible = Vec::<(u64, u16)>::new();
    let mut scene_count = 0usize;
    for f in ds.files("scenes") {
        let b = read_parquet(
            &f,
            Some(&[
                col::scenes::SCENE_ID,
                col::scenes::INSTANCE_POINTS,
                col::scenes::SETTLE_STEPS,
                col::scenes::SETTLE_HIT_CAP,
                col::scenes::SETTLE_RESPAWNS,
                col::scenes::REST_DRIFT_M,
                col::scenes::REST_PENETRATION_M,
            ]),
        )?;
        let c = Cols(&b);
        scene_count += b.num_rows();
        for (sid, pts) in c
            .u64(col::scenes::SCENE_ID)?
            .iter()
            .zip(c.list_u32(col::scenes::INSTANCE_POINTS)?)
        {
            visible.extend(
                (1..=pts.len() as u16)
                    .filter(|&k| pts[k as usize - 1] > 0)
                    .map(|k| (*sid, k)),
            );
        }
        steps.extend(c.u32(col::scenes::SETTLE_STEPS)?.iter().map(|&s| f64::from(s)));
        hit_cap += c
            .u32(col::scenes::SETTLE_HIT_CAP)?
            .iter()
            .map(|&s| u64::from(s))
            .sum::<u64>();
        respawns += c
            .u32(col::scenes::SETTLE_RESPAWNS)?
            .iter()
            .map(|&s| u64::from(s))
            .sum::<u64>();
        drift_mm.extend(c.f64(col::scenes::REST_DRIFT_M)?.iter().map(|d| d * 1000.0));
        rest_pen_mm.extend(c.f64(col::scenes::REST_PENETRATION_M)?.iter().map(|d| d * 1000.0));
    }
    let failures: Vec<crate::assets::ItemFailure> = match std::fs::read_to_string(dir.join("failures.jsonl"))
    {
        Ok(t) => t
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                serde_json::from_str(l).with_context(|| {
                    format!(
                        "{}: a line is not a failure record",
                        dir.join("failures.jsonl").display()
                    )
                })
            })
            .collect::<Result<_>>()?,
        Err(_) => Vec::new(),
    };

    let hands: Vec<String> = per_hand.keys().cloned().collect();
    let cats: Vec<String> = per_cat.keys().cloned().collect();
    let mut doc = Vec::new();
    doc.push(Block::Text(format!(
        "Dataset <code>{}</code>: schema {}, master seed {}, run key <code>{}</code>, built by {}.",
        dir.display(),
        m.schema_version,
        m.settings.seed,
        &m.run_key[..12.min(m.run_key.len())],
        m.settings.versions.build
    )));
    doc.push(Block::Heading("Summary".into()));
    let mut rows: Vec<[String; 2]> = m
        .rows
        .iter()
        .map(|(t, r)| [format!("{t} rows"), r.to_string()])
        .collect();
    rows.push(["failures (failures.jsonl)".into(), failures.len().to_string()]);
    doc.push(table(["table", "count"], rows));

    doc.push(Block::Heading("Objects and grasps per category".into()));
    doc.push(table(
        [
            "category",
            "objects",
            "grasps",
            "valid",
            "valid fraction",
            "Q1 median",
            "ε median",
            "grasp types",
            "affordances",
        ],
        cats.iter()
            .map(|k| {
                let s = per_cat.get_mut(k).expect("category");
                [
                    k.clone(),
                    objects_per_cat.get(k).copied().unwrap_or(0).to_string(),
                    s.grasps.to_string(),
                    s.valid.to_string(),
                    frac(s.valid, s.grasps),
                    num(median(&s.q1), 2),
                    num(median(&s.eps), 3),
                    tally(&s.types),
                    tally(&s.affordances),
                ]
            })
            .collect(),
    ));
    let yield_chart = Chart {
        title: "Yield per category: fraction of grasps that are valid (95 % Wilson intervals)".into(),
        x: Axis::new("valid fraction of the category's grasps", Format::Fraction),
        y: Axis::new("category", Format::Count),
        data: Data::Bars {
            categories: cats.clone(),
            series: hands
                .iter()
                .map(|h| {
                    let kn: Vec<(usize, usize)> = cats
                        .iter()
                        .map(|c| {
                            cat_hand
                                .get(&(c.clone(), h.clone()))
                                .map_or((0, 0), |e| (e.1, e.0))
                        })
                        .collect();
                    BarSeries {
                        name: h.clone(),
                        values: kn
                            .iter()
                            .map(|&(k, n)| if n > 0 { k as f64 / n as f64 } else { 0.0 })
                            .collect(),
                        intervals: Some(
                            kn.iter()
                                .map(|&(k, n)| wilson(k, n))
                                .map(|(a, b)| [a, b])
                                .collect(),
                        ),
                    }
                })
                .collect(),
        },
    };
    doc.push(Block::Figure {
        file: "yield.png".into(),
        chart: yield_chart,
    });

    doc.push(Block::Heading("Grasps per hand".into()));
    doc.push(table(
        [
            "hand",
            "objects",
            "grasps",
            "valid",
            "valid fraction",
            "Q1 median",
            "ε median",
            "grasp types",
            "affordances",
        ],
        hands
            .iter()
            .map(|h| {
                let s = per_hand.get_mut(h).expect("hand");
                [
                    h.clone(),
                    s.objects.len().to_string(),
                    s.grasps.to_string(),
                    s.valid.to_string(),
                    frac(s.valid, s.grasps),
                    num(median(&s.q1), 2),
                    num(median(&s.eps), 3),
                    tally(&s.types),
                    tally(&s.affordances),
                ]
            })
            .collect(),
    ));
    let type_names: Vec<String> = {
        let mut t: Vec<String> = per_hand.values().flat_map(|s| s.types.keys().cloned()).collect();
        t.sort();
        t.dedup();
        t
    };
    doc.push(Block::Figure {
        file: "types.png".into(),
        chart: Chart {
            title: "Grasp types per hand".into(),
            x: Axis::new("object grasps", Format::Count),
            y: Axis::new("grasp type", Format::Count),
            data: Data::Bars {
                categories: type_names.clone(),
                series: hands
                    .iter()
                    .map(|h| BarSeries {
                        name: h.clone(),
                        values: type_names
                            .iter()
                            .map(|t| per_hand[h].types.get(t).copied().unwrap_or(0) as f64)
                            .collect(),
                        intervals: None,
                    })
                    .collect(),
            },
        },
    });
    let q1_edges = edges(-1.0 / 12.0, 13.0 / 12.0, 7);
    doc.push(Block::Figure {
        file: "q1.png".into(),
        chart: Chart {
            title: "Q1 of object grasps".into(),
            x: Axis::new(
                "Q1 (fraction of the six shake trials passed)",
                Format::Decimals(2),
            ),
            y: Axis::new("object grasps", Format::Count),
            data: Data::Histogram {
                counts: histogram(&all_q1, &q1_edges),
                edges: q1_edges,
            },
        },
    });
    let max_eps = all_eps
        .iter()
        .copied()
        .filter(|e| e.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let eps_edges = edges(0.0, max_eps, 12);
    doc.push(Block::Figure {
        file: "epsilon.png".into(),
        chart: Chart {
            title: "ε (Ferrari–Canny L1) of object grasps".into(),
            x: Axis::new("ε (0: not force closure)", Format::Decimals(3)),
            y: Axis::new("object grasps", Format::Count).log(),
            data: Data::Histogram {
                counts: histogram(&all_eps, &eps_edges),
                edges: eps_edges,
            },
        },
    });

    doc.push(Block::Heading(
        "Scene grasps: class balance and the lift check".into(),
    ));
    let class_names = ["0 collision", "1 negative", "2 positive"];
    let mut rows = Vec::new();
    for h in &hands {
        let s = classes.get(h).copied().unwrap_or_default();
        let n: usize = s.grasps.iter().sum();
        for k in 0..3 {
            let (lo, hi) = wilson(s.held[k], s.lifted[k]);
            rows.push([
                h.clone(),
                class_names[k].to_string(),
                s.grasps[k].to_string(),
                frac(s.grasps[k], n),
                s.lifted[k].to_string(),
                s.rejected[k].to_string(),
                s.held[k].to_string(),
                if s.lifted[k] > 0 {
                    format!("{} [{lo:.2}, {hi:.2}]", frac(s.held[k], s.lifted[k]))
                } else {
                    "–".into()
                },
            ]);
        }
    }
    doc.push(table(
        [
            "hand",
            "class",
            "scene grasps",
            "fraction",
            "lifted",
            "of which rejected (pregrasp inside the pile)",
            "held",
            "held fraction [95 % interval]",
        ],
        rows,
    ));
    let mut rows = Vec::new();
    for (cat, n) in &cat_classes {
        let t: usize = n.iter().sum();
        rows.push([
            cat.clone(),
            t.to_string(),
            frac(n[0], t),
            frac(n[1], t),
            frac(n[2], t),
        ]);
    }
    doc.push(table(
        ["category", "scene grasps", "collision", "negative", "positive"],
        rows,
    ));
    let rows = hands
        .iter()
        .map(|h| {
            let with = |k: usize| {
                visible
                    .iter()
                    .filter(|(s, i)| positives.get(&(h.clone(), *s, *i)).copied().unwrap_or(0) >= k)
                    .count()
            };
            [
                h.clone(),
                visible.len().to_string(),
                frac(with(1), visible.len()),
                frac(with(2), visible.len()),
            ]
        })
        .collect();
    doc.push(table(
        [
            "hand",
            "visible instances",
            "with ≥ 1 positive",
            "with ≥ 2 positives",
        ],
        rows,
    ));
    // the class balance per scene: how a scene's grasps split, and how many positives it has
    let rows = hands
        .iter()
        .map(|h| {
            let mine: Vec<[usize; 3]> = per_scene
                .iter()
                .filter(|((hh, _), _)| hh == h)
                .map(|(_, n)| *n)
                .collect();
            let share = |k: usize| {
                let f: Vec<f64> = mine
                    .iter()
                    .map(|n| n[k] as f64 / n.iter().sum::<usize>() as f64)
                    .collect();
                format!("{:.2}", median(&f))
            };
            let with = |lo: usize, hi: usize| mine.iter().filter(|n| (lo..=hi).contains(&n[2])).count();
            let with_none = scene_count.saturating_sub(mine.len()) + with(0, 0);
            [
                h.clone(),
                scene_count.to_string(),
                scene_count.saturating_sub(mine.len()).to_string(),
                share(0),
                share(1),
                share(2),
                with_none.to_string(),
                with(1, 1).to_string(),
                with(2, 4).to_string(),
                with(5, usize::MAX).to_string(),
            ]
        })
        .collect();
    doc.push(table(
        [
            "hand",
            "scenes",
            "without scene grasps",
            "median share of collisions per scene",
            "… of negatives",
            "… of positives",
            "scenes with 0 positives",
            "1",
            "2–4",
            "≥ 5",
        ],
        rows,
    ));
    let share_edges = edges(0.0, 1.0, 10);
    let shares: Vec<f64> = per_scene
        .values()
        .map(|n| n[2] as f64 / n.iter().sum::<usize>() as f64)
        .collect();
    doc.push(Block::Figure {
        file: "scene_positives.png".into(),
        chart: Chart {
            title: "Share of positives among a scene's grasps (scenes with scene grasps, every hand)".into(),
            x: Axis::new("class-2 share of the scene's grasps", Format::Fraction),
            y: Axis::new("scenes", Format::Count),
            data: Data::Histogram {
                counts: histogram(&shares, &share_edges),
                edges: share_edges,
            },
        },
    });
    doc.push(Block::Figure {
        file: "classes.png".into(),
        chart: Chart {
            title: "Class balance of scene grasps".into(),
            x: Axis::new("scene grasps", Format::Count),
            y: Axis::new("class", Format::Count),
            data: Data::Bars {
                categories: class_names.iter().map(|s| s.to_string()).collect(),
                series: hands
                    .iter()
                    .map(|h| BarSeries {
                        name: h.clone(),
                        values: (0..3)
                            .map(|k| classes.get(h).map_or(0.0, |s| s.grasps[k] as f64))
                            .collect(),
                        intervals: None,
                    })
                    .collect(),
            },
        },
    });
    doc.push(Block::Figure {
        file: "lift.png".into(),
        chart: Chart {
            title: "Lift check in the pile: fraction of lifted grasps that held (95 % Wilson intervals)"
                .into(),
            x: Axis::new("held fraction", Format::Fraction),
            y: Axis::new("class", Format::Count),
            data: Data::Bars {
                categories: class_names.iter().map(|s| s.to_string()).collect(),
                series: hands
                    .iter()
                    .map(|h| {
                        let s = classes.get(h).copied().unwrap_or_default();
                        BarSeries {
                            name: h.clone(),
                            values: (0..3)
                                .map(|k| {
                                    if s.lifted[k] > 0 {
                                        s.held[k] as f64 / s.lifted[k] as f64
                                    } else {
                                        0.0
                                    }
                                })
                                .collect(),
                            intervals: Some(
                                (0..3)
                                    .map(|k| wilson(s.held[k], s.lifted[k]))
                                    .map(|(a, b)| [a, b])
                                    .collect(),
                            ),
                        }
                    })
                    .collect(),
            },
        },
    });
    let pen_edges = edges(0.0, 20.0, 20);
    doc.push(Block::Figure {
        file: "q2.png".into(),
        chart: Chart {
            title: "Q2: deepest penetration into the pile along the approach and at the squeeze".into(),
            x: Axis::new("penetration (mm; the last bin holds all deeper)", Format::Count),
            y: Axis::new("scene grasps", Format::Count).log(),
            data: Data::Histogram {
                counts: histogram(&pen_mm, &pen_edges),
                edges: pen_edges,
            },
        },
    });

    doc.push(Block::Heading("Settling".into()));
    let n_scenes = steps.len();
    let max = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(f64::NAN, f64::max)
    };
    doc.push(table(
        [
            "scenes",
            "physics steps (median)",
            "steps (max)",
            "drops that hit the step cap",
            "piles re-drawn",
            "rest drift median (mm)",
            "rest drift max (mm)",
            "deepest inter-object penetration at rest (mm)",
        ],
        vec![[
            n_scenes.to_string(),
            num(median(&steps), 0),
            num(max(&steps), 0),
            hit_cap.to_string(),
            respawns.to_string(),
            num(median(&drift_mm), 2),
            num(max(&drift_mm), 2),
            num(max(&rest_pen_mm), 2),
        ]],
    ));
    let max_steps = max(&steps).max(1.0);
    let step_edges = edges(0.0, max_steps * 1.000001, 10);
    doc.push(Block::Figure {
        file: "settle.png".into(),
        chart: Chart {
            title: "Physics steps per scene (drops, settling and the rest check)".into(),
            x: Axis::new("steps", Format::Count),
            y: Axis::new("scenes", Format::Count),
            data: Data::Histogram {
                counts: histogram(&steps, &step_edges),
                edges: step_edges,
            },
        },
    });

    doc.push(Block::Heading("Time per stage".into()));
    doc.push(table(
        ["stage part", "seconds (summed over units)"],
        m.seconds
            .iter()
            .map(|(k, v)| [k.clone(), format!("{v:.1}")])
            .collect(),
    ));
    doc.push(Block::Figure {
        file: "time.png".into(),
        chart: Chart {
            title: "Time per stage part, summed over units".into(),
            x: Axis::new("time (s)", Format::Decimals(1)),
            y: Axis::new("stage part", Format::Count),
            data: Data::Bars {
                categories: m.seconds.keys().cloned().collect(),
                series: vec![BarSeries {
                    name: "seconds".into(),
                    values: m.seconds.values().copied().collect(),
                    intervals: None,
                }],
            },
        },
    });

    doc.push(Block::Heading("Gallery".into()));
    doc.push(Block::Text(
        "Per hand, grasps chosen by grasp id (valid and invalid in turn, across categories), each from two views: along the approach (over the back of the hand) and from the side. The object is grey with its contact semantic map Ω as coloured points; the hand's collision shapes are drawn half transparent, fingers in their Ω colours and the palm in tan. Then one scene per hand with its partial cloud and grasps coloured by class.".into(),
    ));
    doc.push(Block::Gallery(gallery(&ds, &out)?));

    doc.push(Block::Heading("Failures".into()));
    if failures.is_empty() {
        doc.push(Block::Text("None.".into()));
    } else {
        doc.push(table(
            ["item", "stage", "reason"],
            failures
                .iter()
                .take(200)
                .map(|f| [f.item.clone(), f.stage.clone(), f.reason.clone()])
                .collect(),
        ));
        if failures.len() > 200 {
            doc.push(Block::Text(format!(
                "… and {} more in failures.jsonl.",
                failures.len() - 200
            )));
        }
    }
    doc.push(Block::Heading("Settings of the run".into()));
    doc.push(Block::Pre(serde_json::to_string_pretty(&m.settings)?));

    Page {
        title: "dexfarm dataset report".into(),
        blocks: doc,
    }
    .write(&out)
}
