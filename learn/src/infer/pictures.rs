//! Pictures of the maps a trained CoSe-CVAE samples, for its run page (`train cvae` puts them on
//! `RUN/index.html`, drawn by [`crate::train::plot`]). Above both [`crate::infer`] (which samples the
//! maps) and [`crate::train::plot`] (which draws pages and knows no model), so neither needs the other.

use std::path::Path;

use anyhow::{Context, Result};
use dexfarm::math::P3;
use dexfarm::plot::page::Picture;
use dexfarm::plot::picture::{CLASS_RGB, Dot, Layer, View, panels};

use crate::data::{MapData, Split};
use crate::infer::{ObjectCloud, generate};
use crate::model::cvae::Cvae;
use crate::train::cvae::TrainConfig;

/// Pictures of maps the model samples on the first `objects` validation objects, written as
/// `RUN/maps/OBJECT.png`: the object's points coloured by class (no contact grey, thumb red,
/// index blue, middle green, ring purple, little orange), two samples side by side.
pub fn sampled_maps(
    run: &Path,
    model: &Cvae,
    cfg: &TrainConfig,
    data: &MapData,
    objects: usize,
) -> Result<Vec<Picture>> {
    let dir = run.join("maps");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut out = Vec::new();
    for (o, _) in data
        .objects
        .iter()
        .zip(&data.split)
        .filter(|(_, s)| **s == Split::Val)
        .take(objects)
    {
        let cloud = ObjectCloud {
            object_id: o.object_id.clone(),
            points: o.points.clone(),
        };
        let g = generate(model, cfg, &cloud, 2, cfg.seed);
        let pts: Vec<P3> = g
            .points
            .iter()
            .map(|p| P3::new(p[0].into(), p[1].into(), p[2].into()))
            .collect();
        let (lo, hi) = pts.iter().fold(
            (
                P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
                P3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
            ),
            |(a, b), p| (a.inf(p), b.sup(p)),
        );
        // a third of the cloud's spacing: √(box surface / points)
        let e = hi - lo;
        let radius_m = 0.35 * (2.0 * (e.x * e.y + e.y * e.z + e.z * e.x) / pts.len().max(1) as f64).sqrt();
        let layers: Vec<[Layer; 1]> = g
            .labels
            .iter()
            .map(|l| {
                [Layer {
                    solids: vec![],
                    dots: pts
                        .iter()
                        .zip(l)
                        .map(|(p, c)| Dot {
                            p: *p,
                            rgb: CLASS_RGB[usize::from(*c).min(5)],
                            radius_m,
                        })
                        .collect(),
                    opacity: 1.0,
                }]
            })
            .collect();
        let view = View {
            azimuth_rad: 0.8,
            elevation_rad: 0.5,
        };
        let caption = vec![
            format!("{} ({}): two maps sampled by the model", o.object_id, o.category),
            "no contact grey; thumb red, index blue, middle green, ring purple, little orange".to_string(),
        ];
        let png = panels(
            &layers.iter().map(|l| (l.as_slice(), view)).collect::<Vec<_>>(),
            (320, 300),
            &caption,
        )?;
        let file = format!("maps/{}.png", o.object_id);
        std::fs::write(run.join(&file), png)
            .with_context(|| format!("writing {}", run.join(&file).display()))?;
        out.push(Picture {
            file,
            caption: caption[0].clone(),
        });
    }
    Ok(out)
}
