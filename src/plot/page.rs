//! A page of headings, text, tables, charts and pictures, written as a self-contained
//! `index.html` (its PNGs beside it, no network, no script) and as Markdown (`report.md`) from
//! the same blocks: the farm's dataset report and each training run's page.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use super::{Chart, Data};

/// A table: headers and rows of text.
#[derive(Clone, Debug)]
pub struct Table {
    /// Column headers.
    pub headers: Vec<String>,
    /// Rows, one text per column.
    pub rows: Vec<Vec<String>>,
}

/// A picture already written beside the page.
#[derive(Clone, Debug)]
pub struct Picture {
    /// File name, relative to the page's folder.
    pub file: String,
    /// What it shows, one line.
    pub caption: String,
}

/// A piece of a page.
#[derive(Clone, Debug)]
pub enum Block {
    /// A section title.
    Heading(String),
    /// A paragraph; `<code>…</code>` marks are kept, everything else is escaped.
    Text(String),
    /// A table.
    Table(Table),
    /// A chart, drawn into `file` (PNG) beside the page when the page is written.
    Figure {
        /// File name, relative to the page's folder.
        file: String,
        /// The chart.
        chart: Chart,
    },
    /// Preformatted text (settings as JSON).
    Pre(String),
    /// Pictures in a grid with their captions.
    Gallery(Vec<Picture>),
}

/// A table block from fixed-width rows.
pub fn table<const N: usize>(headers: [&str; N], rows: Vec<[String; N]>) -> Block {
    Block::Table(Table {
        headers: headers.iter().map(|h| h.to_string()).collect(),
        rows: rows.into_iter().map(|r| r.to_vec()).collect(),
    })
}

/// A page: its title and blocks.
#[derive(Clone, Debug)]
pub struct Page {
    /// Title (the HTML title and the first heading).
    pub title: String,
    /// Blocks, in order.
    pub blocks: Vec<Block>,
}

impl Page {
    /// Draw the figures into `dir` and write `dir/index.html` and `dir/report.md`; returns the
    /// path of `index.html`.
    pub fn write(&self, dir: &Path) -> Result<PathBuf> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for b in &self.blocks {
            if let Block::Figure { file, chart } = b {
                let p = dir.join(file);
                std::fs::write(&p, chart.png((900, chart_height(chart)))?)
                    .with_context(|| format!("writing {}", p.display()))?;
            }
        }
        let md = dir.join("report.md");
        std::fs::write(&md, self.markdown()).with_context(|| format!("writing {}", md.display()))?;
        let html = dir.join("index.html");
        std::fs::write(&html, self.html()).with_context(|| format!("writing {}", html.display()))?;
        Ok(html)
    }

    /// The page as HTML.
    pub fn html(&self) -> String {
        let mut h = String::new();
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title>\n<style>\nbody{{font-family:sans-serif;margin:2em auto;max-width:1100px;color:#222}}\ntable{{border-collapse:collapse;margin:0.5em 0 1em}}\nth,td{{border:1px solid #bbb;padding:3px 8px;text-align:left;font-size:14px}}\nth{{background:#eee}}\nimg{{max-width:100%;display:block;margin:0.5em 0}}\nfigure{{margin:0.5em 0 1.5em}}\n.gallery{{display:grid;grid-template-columns:repeat(2,1fr);gap:10px}}\n.gallery figure{{margin:0}}\nfigcaption{{font-size:13px;color:#444}}\npre{{background:#f6f6f6;padding:8px;overflow:auto;max-height:30em;font-size:12px}}\n</style></head><body>\n<h1>{t}</h1>\n",
            t = esc(&self.title)
        );
        for b in &self.blocks {
            match b {
                Block::Heading(t) => {
                    let _ = writeln!(h, "<h2>{}</h2>", esc(t));
                }
                Block::Text(t) => {
                    let _ = writeln!(
                        h,
                        "<p>{}</p>",
                        esc(t)
                            .replace("&lt;code&gt;", "<code>")
                            .replace("&lt;/code&gt;", "</code>")
                    );
                }
                Block::Table(t) => {
                    h.push_str("<table><thead><tr>");
                    for c in &t.headers {
                        let _ = write!(h, "<th>{}</th>", esc(c));
                    }
                    h.push_str("</tr></thead><tbody>\n");
                    for r in &t.rows {
                        h.push_str("<tr>");
                        for c in r {
                            let _ = write!(h, "<td>{}</td>", esc(c));
                        }
                        h.push_str("</tr>\n");
                    }
                    h.push_str("</tbody></table>\n");
                }
                Block::Figure { file, chart } => {
                    let _ = writeln!(
                        h,
                        "<figure><img src=\"{}\" alt=\"{}\"></figure>",
                        esc(file),
                        esc(&chart.title)
                    );
                }
                Block::Pre(t) => {
                    let _ = writeln!(h, "<pre>{}</pre>", esc(t));
                }
                Block::Gallery(ps) => {
                    h.push_str("<div class=\"gallery\">\n");
                    for p in ps {
                        let _ = writeln!(
                            h,
                            "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>",
                            esc(&p.file),
                            esc(&p.caption),
                            esc(&p.caption)
                        );
                    }
                    h.push_str("</div>\n");
                }
            }
        }
        h.push_str("</body></html>\n");
        h
    }

    /// The page as Markdown.
    pub fn markdown(&self) -> String {
        let cell = |s: &str| s.replace('|', "\\|");
        let mut md = format!("# {}\n\n", self.title);
        for b in &self.blocks {
            match b {
                Block::Heading(t) => {
                    let _ = writeln!(md, "## {t}\n");
                }
                Block::Text(t) => {
                    let _ = writeln!(md, "{}\n", t.replace("<code>", "`").replace("</code>", "`"));
                }
                Block::Table(t) => {
                    let _ = writeln!(
                        md,
                        "| {} |",
                        t.headers.iter().map(|c| cell(c)).collect::<Vec<_>>().join(" | ")
                    );
                    let _ = writeln!(md, "|{}", "---|".repeat(t.headers.len()));
                    for r in &t.rows {
                        let _ = writeln!(
                            md,
                            "| {} |",
                            r.iter().map(|c| cell(c)).collect::<Vec<_>>().join(" | ")
                        );
                    }
                    md.push('\n');
                }
                Block::Figure { file, chart } => {
                    let _ = writeln!(md, "![{}]({file})\n", chart.title);
                }
                Block::Pre(t) => {
                    let _ = writeln!(md, "```json\n{t}\n```\n");
                }
                Block::Gallery(ps) => {
                    for p in ps {
                        let _ = writeln!(md, "![{}]({})\n", p.caption, p.file);
                    }
                }
            }
        }
        md
    }
}

/// Taller bar charts for many categories.
fn chart_height(c: &Chart) -> u32 {
    match &c.data {
        Data::Bars { categories, series } => {
            (120 + categories.len() * series.len().max(1) * 22).clamp(300, 900) as u32
        }
        _ => 420,
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
