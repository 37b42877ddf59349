//! What each subcommand does, one function each, grouped by area; `main.rs` dispatches to them.

pub mod bag;
pub mod bench;
pub mod debug;
pub mod env;
pub mod experiment;
pub mod nodes;
pub mod probe;
#[cfg(feature = "security")]
pub mod security;
pub mod train;

/// A command's result: with `json`, one JSON object of `summary`; else what `text` prints.
fn print_summary<S: serde::Serialize>(
    json: bool,
    summary: &S,
    text: impl FnOnce(&S),
) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(summary)?);
    } else {
        text(summary);
    }
    Ok(())
}

/// A return for the human summaries ("-" before there is one).
fn fmt_return(value: Option<f64>) -> String {
    value.map_or_else(|| "-".into(), |r| format!("{r:.1}"))
}
