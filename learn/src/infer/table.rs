//! The simulated success table (the paper's Table II) and the statistics it is read with.
//!
//! Rows ([`Row`]): ours (the evaluator's choice), ours without the evaluator choosing by the
//! best map fit, ours without the evaluator choosing a detected grasp at random (one draw, and
//! the **expected** success of a random candidate: every candidate judged), the contact-map
//! baseline, and the **oracle** (some candidate of ours succeeds: the ceiling any choice among
//! ours' candidates can reach). Columns: single object with the known hand, single object with
//! the unknown hand, clutter with the known hand. Every cell gives the rate, the count and a
//! 95 % Wilson interval; "ours" is compared with each ablation on the same targets by McNemar's
//! exact test ([`mcnemar`]).

use serde::{Deserialize, Serialize};

use crate::infer::judge::{Failure, Outcome};
use crate::infer::plan::EvalConfig;

/// The 95 % Wilson score interval (the farm's report draws the same).
pub use dexfarm::plot::{wilson, wilson_rate};

/// A row of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Row {
    /// CoSe-CVAE + detection + PointNetGPD++: the evaluator's best.
    Ours = 0,
    /// Ours' candidates, one drawn at random from the seed (no evaluator).
    Random = 1,
    /// The contact-map CVAE (Ω_d > 0.5, no fingers) fitted by any fingers, the best fit chosen.
    Baseline = 2,
    /// Ours' candidates, the one whose contacts match its map best (no evaluator).
    BestFit = 3,
    /// Some candidate of ours succeeds (the ceiling of any choice among them).
    Oracle = 4,
}

impl Row {
    /// Every row, in the table's order of display.
    pub const SHOWN: [Row; 5] = [Row::Ours, Row::BestFit, Row::Random, Row::Baseline, Row::Oracle];

    /// The row's name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Row::Ours => "ours (CoSe-CVAE + detection + PointNetGPD++)",
            Row::Random => "ours without the evaluator (random detected grasp)",
            Row::Baseline => "contact-map CVAE (Ω_d > 0.5, no fingers) + fit, best fit (GenDexGrasp-style)",
            Row::BestFit => "ours without the evaluator (best map fit)",
            Row::Oracle => "oracle: some candidate of ours succeeds",
        }
    }
}

/// Rows in the table's storage.
pub const ROWS: usize = 5;

/// One cell of the table.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Cell {
    /// Successful trials.
    pub successes: usize,
    /// Trials (targets planned; a plan without a grasp counts as a failure).
    pub trials: usize,
}

impl Cell {
    fn text(&self) -> String {
        if self.trials == 0 {
            return "–".into();
        }
        let (lo, hi) = wilson(self.successes, self.trials);
        format!(
            "{:.0} % ({}/{}, 95 % CI {:.0}–{:.0} %)",
            100.0 * self.successes as f64 / self.trials as f64,
            self.successes,
            self.trials,
            100.0 * lo,
            100.0 * hi
        )
    }
}

/// The expected success of a candidate drawn at random: per target, the fraction of its
/// candidates that succeed (0 for a target without any), summed.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Expected {
    /// Sum over the targets of the fraction of candidates that succeed.
    pub sum: f64,
    /// Targets.
    pub trials: usize,
}

impl Expected {
    fn text(&self) -> String {
        if self.trials == 0 {
            return "–".into();
        }
        let p = self.sum / self.trials as f64;
        let (lo, hi) = wilson_rate(p, self.trials);
        format!(
            "{:.0} % ({:.1}/{}, 95 % CI {:.0}–{:.0} %)",
            100.0 * p,
            self.sum,
            self.trials,
            100.0 * lo,
            100.0 * hi
        )
    }
}

/// McNemar's exact test of two methods judged on the same targets: `b` targets only the first
/// method succeeded on, `c` only the second. Returns the two-sided p-value of "both succeed
/// equally often": twice the binomial tail P(X ≤ min(b, c)) of X ~ Bin(b + c, ½), at most 1.
pub fn mcnemar(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    // P(X = k) by the recurrence C(n, k+1) = C(n, k) (n − k) / (k + 1), in logs for large n
    let ln_half_n = n as f64 * 0.5f64.ln();
    let mut ln_c = 0.0f64;
    let mut tail = 0.0;
    for k in 0..=b.min(c) {
        if k > 0 {
            ln_c += ((n - k + 1) as f64).ln() - (k as f64).ln();
        }
        tail += (ln_c + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// The table: `[row][cell]` for the rows of [`Row`] (by their number), the expected random
/// candidate, and every trial.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct EvalTable {
    /// `[row][cell]`, rows by [`Row`]'s number.
    pub cells: [[Cell; 3]; ROWS],
    /// The expected success of a random candidate of ours, per cell.
    pub expected_random: [Expected; 3],
    /// Per cell: targets with candidates that all collide with the surroundings
    /// ([`Failure::Collision`]): no choice among them could succeed.
    pub all_collide: [usize; 3],
    /// Every trial: (row, cell, target, outcome; None: no map gave a grasp).
    pub trials: Vec<(usize, usize, String, Option<Outcome>)>,
}

/// The cells' names.
fn cell_names(cfg: &EvalConfig) -> [String; 3] {
    [
        format!("single object, known hand ({})", cfg.known_hand),
        format!("single object, unknown hand ({})", cfg.unknown_hand),
        format!("clutter, known hand ({})", cfg.known_hand),
    ]
}

impl EvalTable {
    /// Count one trial.
    pub fn record(&mut self, row: Row, cell: usize, target: String, o: Option<Outcome>) {
        let c = &mut self.cells[row as usize][cell];
        c.trials += 1;
        c.successes += usize::from(o.is_some_and(|o| o.success));
        self.trials.push((row as usize, cell, target, o));
    }

    /// Whether a row has trials.
    fn ran(&self, row: Row) -> bool {
        self.cells[row as usize].iter().any(|c| c.trials > 0)
    }

    /// McNemar's test of ours against `other` in `cell`, on the targets both were judged on:
    /// (ours only, the other only, p).
    pub fn mcnemar(&self, other: Row, cell: usize) -> (usize, usize, f64) {
        let of = |row: Row| -> std::collections::BTreeMap<&str, bool> {
            self.trials
                .iter()
                .filter(|t| t.0 == row as usize && t.1 == cell)
                .map(|t| (t.2.as_str(), t.3.is_some_and(|o| o.success)))
                .collect()
        };
        let (ours, theirs) = (of(Row::Ours), of(other));
        let (mut b, mut c) = (0, 0);
        for (name, &a) in &ours {
            if let Some(&o) = theirs.get(name) {
                b += usize::from(a && !o);
                c += usize::from(!a && o);
            }
        }
        (b, c, mcnemar(b, c))
    }

    /// How the trials of one row and cell ended: successes, then each failure cause (in
    /// [`Failure::ALL`]'s order), then "no detection" (no map gave a grasp).
    pub fn causes(&self, row: Row, cell: usize) -> (usize, [usize; Failure::ALL.len()], usize) {
        let (mut ok, mut causes, mut none) = (0, [0; Failure::ALL.len()], 0);
        for (_, _, _, o) in self.trials.iter().filter(|t| t.0 == row as usize && t.1 == cell) {
            match o {
                None => none += 1,
                Some(o) => match o.failure {
                    None => ok += 1,
                    Some(f) => {
                        causes[Failure::ALL.iter().position(|&x| x == f).expect("a listed cause")] += 1
                    }
                },
            }
        }
        (ok, causes, none)
    }

    /// The table as a bar chart: success per cell and row with its 95 % Wilson interval (rows
    /// without trials left out).
    pub fn chart(&self, cfg: &EvalConfig) -> dexfarm::plot::Chart {
        use dexfarm::plot::{Axis, BarSeries, Chart, Data, Format};
        let series = Row::SHOWN
            .iter()
            .filter(|r| self.ran(**r))
            .map(|&r| {
                let row = &self.cells[r as usize];
                BarSeries {
                    name: r.name().into(),
                    values: row
                        .iter()
                        .map(|c| {
                            if c.trials > 0 {
                                c.successes as f64 / c.trials as f64
                            } else {
                                0.0
                            }
                        })
                        .collect(),
                    intervals: Some(
                        row.iter()
                            .map(|c| wilson(c.successes, c.trials))
                            .map(|(a, b)| [a, b])
                            .collect(),
                    ),
                }
            })
            .collect();
        Chart {
            title: "Simulated grasp success (95 % Wilson intervals)".into(),
            x: Axis::new("success (fraction of targets)", Format::Fraction),
            y: Axis::new("cell", Format::Count),
            data: Data::Bars {
                categories: cell_names(cfg).to_vec(),
                series,
            },
        }
    }

    /// Markdown, like the paper's Table II, then McNemar's tests of ours against each ablation.
    pub fn markdown(&self, cfg: &EvalConfig) -> String {
        let [a, b, c] = cell_names(cfg);
        let mut t = format!("| method | {a} | {b} | {c} |\n|---|---|---|---|\n");
        for r in Row::SHOWN {
            if r == Row::Baseline && !self.ran(r) {
                t += &format!("| {} | not run (no `--cvae-contact`) | | |\n", r.name());
                continue;
            }
            let row = &self.cells[r as usize];
            t += &format!(
                "| {} | {} | {} | {} |\n",
                r.name(),
                row[0].text(),
                row[1].text(),
                row[2].text()
            );
            if r == Row::Random {
                let e = &self.expected_random;
                t += &format!(
                    "| ours without the evaluator (a random candidate, expected: every candidate judged) | {} | {} | {} |\n",
                    e[0].text(),
                    e[1].text(),
                    e[2].text()
                );
            }
        }
        t += "\nMcNemar's exact test, ours against each ablation on the same targets (targets only ours / only the other succeeded on, two-sided p):\n\n";
        t += &format!("| ours against | {a} | {b} | {c} |\n|---|---|---|---|\n");
        for r in [Row::BestFit, Row::Random, Row::Baseline] {
            if !self.ran(r) {
                continue;
            }
            let cells: Vec<String> = (0..3)
                .map(|cell| {
                    if self.cells[r as usize][cell].trials == 0 {
                        "–".into()
                    } else {
                        let (b, c, p) = self.mcnemar(r, cell);
                        format!("{b} / {c}, p = {p:.3}")
                    }
                })
                .collect();
            t += &format!("| {} | {} | {} | {} |\n", r.name(), cells[0], cells[1], cells[2]);
        }
        t
    }

    /// Markdown: the failure causes per row and cell (the rows that ran; the oracle's trial is
    /// its first successful candidate, else the evaluator's choice).
    pub fn causes_markdown(&self, cfg: &EvalConfig) -> String {
        let names = cell_names(cfg);
        let mut t = String::from("| method | cell | success |");
        for f in Failure::ALL {
            t += &format!(" {} |", f.name());
        }
        t += " no detection |\n|---|---|---|";
        t += &"---|".repeat(Failure::ALL.len() + 1);
        t += "\n";
        for r in Row::SHOWN {
            for (c, cell) in names.iter().enumerate() {
                if self.cells[r as usize][c].trials == 0 {
                    continue;
                }
                let (ok, causes, none) = self.causes(r, c);
                t += &format!("| {} | {cell} | {ok} |", r.name());
                for n in causes {
                    t += &format!(" {n} |");
                }
                t += &format!(" {none} |\n");
            }
        }
        for (c, cell) in names.iter().enumerate() {
            if self.all_collide[c] > 0 {
                t += &format!(
                    "\n{cell}: {} of {} targets have candidates that all collide with the surroundings.\n",
                    self.all_collide[c],
                    self.cells[Row::Ours as usize][c].trials
                );
            }
        }
        t
    }
}
