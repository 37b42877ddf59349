//! A comparison fixed in the experiment file before its runs: the figure each seed gives (the
//! mean of its evaluations over a window of env steps), which variant is expected to beat which,
//! and the two tests of `stats`. `summarize` reports it first, per seed and over seeds, in
//! table.md and preregistered.json; everything else it shows is exploratory.
//!
//! ```toml
//! [[preregistered]]
//! metric = "eval_return"    # or "visited_cells" (the maze)
//! from = 150000             # each seed's figure: the mean of its evaluations at env steps
//! to = 200000               #   from..=to; a seed counts once its run has reached `to`
//! variant = "dac"
//! against = "sac"
//! alternative = "greater"   # variant greater than against (the default), "less", "two-sided"
//! task = "SparseHopper-v5"  # optional: by default the comparison is made on every task
//! ```

use super::stats::{self, Alternative, MannWhitney, Welch};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Preregistered {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<String>,
    pub metric: Metric,
    pub from: u64,
    pub to: u64,
    pub variant: String,
    pub against: String,
    #[serde(default)]
    pub alternative: Alternative,
}

/// The evaluation figure a comparison is made on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    EvalReturn,
    VisitedCells,
}

impl Metric {
    fn label(self) -> &'static str {
        match self {
            Metric::EvalReturn => "evaluation return",
            Metric::VisitedCells => "distinct cells visited",
        }
    }
}

/// One seed's evaluations of the comparison's metric: (env steps, value).
pub struct SeedEvaluations {
    pub seed: u64,
    pub evaluations: Vec<(u64, f64)>,
}

/// One side of a comparison: the seeds that count and their figures.
#[derive(Debug, Clone, Serialize)]
pub struct Side {
    pub variant: String,
    /// (seed, its mean over the window), for each seed whose run reached the window's end.
    pub seeds: Vec<(u64, f64)>,
    /// Started seeds that have not reached the window's end yet, left out.
    pub incomplete: Vec<u64>,
    pub mean: Option<f64>,
    /// Sample standard deviation (ddof 1), as the tests use.
    pub std: Option<f64>,
}

/// A comparison made on one task.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    pub task: String,
    pub plan: Preregistered,
    pub variant: Side,
    pub against: Side,
    /// None below two seeds a side, or where neither side varies.
    pub welch: Option<Welch>,
    pub mann_whitney: Option<MannWhitney>,
}

impl Preregistered {
    /// Whether the comparison is made on `task`.
    pub fn applies_to(&self, task: &str) -> bool {
        self.task.as_deref().is_none_or(|t| t == task)
    }

    /// "steps 150000-200000", or "at step 50000" for a window of one step.
    fn window(&self) -> String {
        if self.from == self.to {
            format!("at step {}", self.to)
        } else {
            format!("steps {}-{}", self.from, self.to)
        }
    }

    /// The comparison on `task`, from the started seeds of its two variants.
    pub fn evaluate(
        &self,
        task: &str,
        variant: &[SeedEvaluations],
        against: &[SeedEvaluations],
    ) -> Outcome {
        let (variant, against) = (
            self.side(&self.variant, variant),
            self.side(&self.against, against),
        );
        let values = |side: &Side| side.seeds.iter().map(|(_, v)| *v).collect::<Vec<f64>>();
        let (a, b) = (values(&variant), values(&against));
        Outcome {
            task: task.to_owned(),
            plan: self.clone(),
            welch: stats::welch(&a, &b, self.alternative),
            mann_whitney: stats::mann_whitney_exact(&a, &b, self.alternative),
            variant,
            against,
        }
    }

    fn side(&self, name: &str, seeds: &[SeedEvaluations]) -> Side {
        let (mut counted, mut incomplete) = (Vec::new(), Vec::new());
        for seed in seeds {
            let reached_end = seed.evaluations.iter().any(|(step, _)| *step >= self.to);
            let window: Vec<f64> = seed
                .evaluations
                .iter()
                .filter(|(step, _)| (self.from..=self.to).contains(step))
                .map(|(_, v)| *v)
                .collect();
            if reached_end && !window.is_empty() {
                counted.push((seed.seed, window.iter().sum::<f64>() / window.len() as f64));
            } else {
                incomplete.push(seed.seed);
            }
        }
        let values: Vec<f64> = counted.iter().map(|(_, v)| *v).collect();
        let spread = stats::mean_and_variance(&values, 1);
        Side {
            variant: name.to_owned(),
            mean: spread
                .map(|(mean, _)| mean)
                .or_else(|| values.first().copied()),
            std: spread.map(|(_, var)| var.sqrt()),
            seeds: counted,
            incomplete,
        }
    }
}

impl Outcome {
    fn comparison(&self) -> String {
        let sign = match self.plan.alternative {
            Alternative::Greater => ">",
            Alternative::Less => "<",
            Alternative::TwoSided => "≠",
        };
        format!("{} {sign} {}", self.variant.variant, self.against.variant)
    }
}

/// The preregistered comparisons as markdown: one row each, then each seed's figure.
pub fn table(outcomes: &[Outcome]) -> String {
    let mut text = String::from(
        "| task | metric (each seed's mean over the window) | hypothesis | seeds | mean ± sd | \
         Welch's t (df), p | Mann-Whitney U, exact p |\n|---|---|---|---|---|---|---|\n",
    );
    let spread = |side: &Side| match (side.mean, side.std) {
        (Some(mean), Some(std)) => format!("{mean:.1} ± {std:.1}"),
        (Some(mean), None) => format!("{mean:.1}"),
        _ => "-".into(),
    };
    for o in outcomes {
        let welch = o.welch.map_or("-".into(), |w| {
            format!("{:.2} ({:.1}), p = {:.3}", w.t, w.df, w.p)
        });
        let mwu = o
            .mann_whitney
            .map_or("-".into(), |m| format!("{}, p = {:.3}", m.u, m.p));
        writeln!(
            text,
            "| {} | {}, {} | {} | {} / {} | {} / {} | {welch} | {mwu} |",
            o.task,
            o.plan.metric.label(),
            o.plan.window(),
            o.comparison(),
            o.variant.seeds.len(),
            o.against.seeds.len(),
            spread(&o.variant),
            spread(&o.against),
        )
        .expect("writing to a String");
    }
    text += "\nEach seed's figure:\n\n| task | hypothesis | window | variant | per seed |\n|---|---|---|---|---|\n";
    for o in outcomes {
        for side in [&o.variant, &o.against] {
            let mut seeds: Vec<String> = side
                .seeds
                .iter()
                .map(|(seed, v)| format!("{seed}: {v:.1}"))
                .collect();
            seeds.extend(
                side.incomplete
                    .iter()
                    .map(|seed| format!("{seed}: not yet at {}", o.plan.to)),
            );
            writeln!(
                text,
                "| {} | {} | {} | {} | {} |",
                o.task,
                o.comparison(),
                o.plan.window(),
                side.variant,
                seeds.join(", ")
            )
            .expect("writing to a String");
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seed(seed: u64, evaluations: &[(u64, f64)]) -> SeedEvaluations {
        SeedEvaluations {
            seed,
            evaluations: evaluations.to_vec(),
        }
    }

    #[test]
    fn each_seed_gives_its_window_mean_once_it_has_reached_the_window_end() {
        let plan: Preregistered = toml::from_str(
            "metric = \"eval_return\"\nfrom = 20\nto = 30\nvariant = \"dac\"\nagainst = \"sac\"",
        )
        .unwrap();
        assert_eq!(plan.alternative, Alternative::Greater);
        let dac = [
            seed(0, &[(10, 100.0), (20, 4.0), (30, 6.0)]),
            seed(1, &[(10, 0.0), (20, 8.0), (30, 10.0), (40, 1000.0)]),
            seed(2, &[(10, 0.0), (20, 50.0)]),
        ];
        let sac = [
            seed(0, &[(20, 1.0), (30, 1.0)]),
            seed(1, &[(20, 2.0), (30, 4.0)]),
        ];
        let outcome = plan.evaluate("Task", &dac, &sac);
        assert_eq!(outcome.variant.seeds, [(0, 5.0), (1, 9.0)]);
        assert_eq!(outcome.variant.incomplete, [2]);
        assert_eq!(outcome.against.seeds, [(0, 1.0), (1, 3.0)]);
        assert_eq!(outcome.variant.mean, Some(7.0));
        let welch = outcome.welch.unwrap();
        assert!(welch.t > 0.0 && welch.p < 0.5, "{welch:?}");
        assert_eq!(outcome.mann_whitney.unwrap().u, 4.0);
        let table = table(&[outcome]);
        assert!(table.contains("| Task | evaluation return, steps 20-30 | dac > sac | 2 / 2 |"));
        assert!(
            table.contains(
                "| Task | dac > sac | steps 20-30 | dac | 0: 5.0, 1: 9.0, 2: not yet at 30 |"
            ),
            "{table}"
        );
    }

    #[test]
    fn an_unknown_metric_or_key_is_refused() {
        let bad = "metric = \"return\"\nfrom = 1\nto = 2\nvariant = \"a\"\nagainst = \"b\"";
        assert!(toml::from_str::<Preregistered>(bad).is_err());
        let extra = "metric = \"eval_return\"\nfrom = 1\nto = 2\nvariant = \"a\"\nagainst = \"b\"\ntest = \"t\"";
        assert!(toml::from_str::<Preregistered>(extra).is_err());
    }
}
