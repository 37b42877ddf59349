//! Progress shown where it can be seen: on a terminal, indicatif's bar; anywhere else (a log
//! file, `nohup`, CI, a launch file), where indicatif draws nothing, the same figures as a plain
//! line every few seconds, which the owner prints its own way (`dac train` on stderr, a node
//! through its logger); with `quiet`, neither.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// The environment variable that sets the seconds between plain lines.
pub const PERIOD_VARIABLE: &str = "DAC_PROGRESS_SECONDS";
/// The seconds between plain lines unless [`PERIOD_VARIABLE`] says otherwise.
pub const DEFAULT_PERIOD: Duration = Duration::from_secs(5);

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Display {
    /// indicatif's bar (it draws on a terminal only).
    Bar,
    /// A plain line this often.
    Lines(Duration),
    /// Nothing.
    Quiet,
}

impl Display {
    /// A bar when stderr is a terminal, plain lines when it is not (every
    /// `DAC_PROGRESS_SECONDS`, default 5), nothing when `quiet`.
    pub fn for_stderr(quiet: bool) -> Result<Self> {
        Ok(if quiet {
            Display::Quiet
        } else if std::io::stderr().is_terminal() {
            Display::Bar
        } else {
            Display::Lines(period()?)
        })
    }
}

fn period() -> Result<Duration> {
    let Ok(text) = std::env::var(PERIOD_VARIABLE) else {
        return Ok(DEFAULT_PERIOD);
    };
    text.parse::<f64>()
        .ok()
        .and_then(|s| Duration::try_from_secs_f64(s).ok())
        .with_context(|| format!("{PERIOD_VARIABLE}={text}: not a number of seconds (0 or more)"))
}

/// A count towards a length (or open-ended), with a message beside it.
pub struct Progress {
    bar: ProgressBar,
    /// What is counted ("steps", "transitions").
    unit: &'static str,
    /// When the next plain line is due, and the period; `None` unless the display is
    /// [`Display::Lines`].
    lines: Option<(Instant, Duration)>,
}

impl Progress {
    /// Counting `unit` towards `length`, if there is one, shown as `display` says.
    pub fn new(length: Option<u64>, unit: &'static str, display: Display) -> Self {
        let bar = match (display, length) {
            (Display::Bar, Some(n)) => ProgressBar::new(n).with_style(style(&format!(
                "{{bar:30}} {{pos}}/{{len}} {unit}  {{per_sec}}  eta {{eta}}  {{msg}}"
            ))),
            (Display::Bar, None) => ProgressBar::new_spinner()
                .with_style(style(&format!("{{spinner}} {{pos}} {unit}  {{msg}}"))),
            // Hidden, it still counts: the plain line reads its position, rate and eta.
            (_, Some(n)) => ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::hidden()),
            (_, None) => ProgressBar::hidden(),
        };
        let lines = match display {
            Display::Lines(period) => Some((Instant::now() + period, period)),
            _ => None,
        };
        Self { bar, unit, lines }
    }

    pub fn set_position(&self, position: u64) {
        self.bar.set_position(position);
    }

    pub fn set_message(&self, message: String) {
        self.bar.set_message(message);
    }

    /// The plain line, when one is due (never on a terminal or when quiet).
    pub fn due_line(&mut self) -> Option<String> {
        let (due, period) = self.lines?;
        let now = Instant::now();
        if now < due {
            return None;
        }
        self.lines = Some((now + period, period));
        Some(self.line())
    }

    /// What the bar shows, as one line: `1200/24000 steps (5%), 340/s, eta 1m 7s  <message>`.
    pub fn line(&self) -> String {
        let position = self.bar.position();
        let mut line = match self.bar.length() {
            Some(length) => format!(
                "{position}/{length} {} ({:.0}%), {:.0}/s, eta {}",
                self.unit,
                100.0 * position as f64 / length.max(1) as f64,
                self.bar.per_sec(),
                indicatif::HumanDuration(self.bar.eta())
            ),
            None => format!("{position} {}, {:.0}/s", self.unit, self.bar.per_sec()),
        };
        let message = self.bar.message();
        if !message.is_empty() {
            line += "  ";
            line += &message;
        }
        line
    }

    /// Clears the bar (a terminal's line is left empty).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template).expect("a valid template")
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINES: Display = Display::Lines(DEFAULT_PERIOD);

    #[test]
    fn the_plain_line_carries_what_the_bar_shows() {
        let progress = Progress::new(Some(200), "steps", LINES);
        progress.set_position(50);
        progress.set_message("return 12.5".into());
        let line = progress.line();
        assert!(line.starts_with("50/200 steps (25%), "), "{line}");
        assert!(line.contains(", eta "), "{line}");
        assert!(line.ends_with("  return 12.5"), "{line}");
        let open = Progress::new(None, "transitions", LINES);
        open.set_position(7);
        assert!(
            open.line().starts_with("7 transitions, "),
            "{}",
            open.line()
        );
    }

    #[test]
    fn a_line_is_due_once_a_period_and_only_away_from_a_terminal() {
        let mut lines = Progress::new(Some(10), "steps", LINES);
        assert_eq!(lines.due_line(), None, "none before the first period");
        lines.lines = Some((Instant::now(), DEFAULT_PERIOD));
        assert!(lines.due_line().is_some());
        assert_eq!(lines.due_line(), None, "the next one a period later");
        let mut every_call = Progress::new(Some(10), "steps", Display::Lines(Duration::ZERO));
        assert!(every_call.due_line().is_some() && every_call.due_line().is_some());
        for display in [Display::Bar, Display::Quiet] {
            let mut progress = Progress::new(Some(10), "steps", display);
            assert_eq!(progress.due_line(), None, "{display:?}");
        }
    }
}
