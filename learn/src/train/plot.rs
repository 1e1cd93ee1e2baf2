//! A training run's page: labelled curves of its epochs (drawn by the farm's plot module,
//! `dexfarm::plot`) and `RUN/index.html` (with `RUN/report.md`) holding the curves, the table of
//! epochs and the run's config. The CVAE's and the evaluator's runs choose their curves.

use std::path::Path;

use anyhow::Result;
use dexfarm::plot::page::{Block, Page, Picture, Table};
use dexfarm::plot::{Axis, Chart, Data, Format, LineSeries};

/// A chart of per-epoch values (epoch 1, 2, … on x), one line per named series.
pub fn epoch_curves(title: &str, y: Axis, series: &[(&str, Vec<f64>)]) -> Chart {
    Chart {
        title: title.into(),
        x: Axis::new("epoch", Format::Count),
        y,
        data: Data::Lines(
            series
                .iter()
                .map(|(name, v)| LineSeries {
                    name: (*name).into(),
                    points: v.iter().enumerate().map(|(i, y)| ((i + 1) as f64, *y)).collect(),
                })
                .collect(),
        ),
    }
}

/// Write the run's page into `run`: each chart as `file` beside it, the validation metrics
/// against the baselines (`RUN/metrics.md`, once training has ended), pictures already written
/// beside it (sampled maps), the epochs' table and the config (JSON).
pub fn write_run_page(
    run: &Path,
    title: &str,
    charts: Vec<(&str, Chart)>,
    pictures: &[Picture],
    epochs: Table,
    config_json: &str,
) -> Result<()> {
    let mut blocks = vec![
        Block::Text(format!("Run folder <code>{}</code>.", run.display())),
        Block::Heading("Curves".into()),
    ];
    blocks.extend(charts.into_iter().map(|(file, chart)| Block::Figure {
        file: file.into(),
        chart,
    }));
    if !pictures.is_empty() {
        blocks.push(Block::Heading("Maps sampled on validation objects".into()));
        blocks.push(Block::Gallery(pictures.to_vec()));
    }
    // the validation metrics against the baselines, which the binary writes when training ends
    if let Ok(md) = std::fs::read_to_string(run.join("metrics.md")) {
        blocks.push(Block::Heading("Validation metrics against the baselines".into()));
        blocks.extend(markdown_blocks(&md));
    }
    blocks.push(Block::Heading("Epochs".into()));
    blocks.push(Block::Table(epochs));
    blocks.push(Block::Heading("Config".into()));
    blocks.push(Block::Pre(config_json.into()));
    Page {
        title: title.into(),
        blocks,
    }
    .write(run)?;
    Ok(())
}

/// A Markdown table (`| a | b |` lines, a `|---|` rule) as a table block; other lines as text.
fn markdown_blocks(md: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut rows: Vec<Vec<String>> = Vec::new();
    let flush = |rows: &mut Vec<Vec<String>>, out: &mut Vec<Block>| {
        if !rows.is_empty() {
            let headers = rows.remove(0);
            out.push(Block::Table(Table {
                headers,
                rows: std::mem::take(rows),
            }));
        }
    };
    for l in md.lines().map(str::trim) {
        if l.starts_with('|') {
            let cells: Vec<String> = l
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect();
            if !cells.iter().all(|c| c.chars().all(|ch| ch == '-' || ch == ':')) {
                rows.push(cells);
            }
        } else {
            flush(&mut rows, &mut out);
            if !l.is_empty() {
                out.push(Block::Text(l.to_string()));
            }
        }
    }
    flush(&mut rows, &mut out);
    out
}
