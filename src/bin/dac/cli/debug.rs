//! `dac debug ...`'s arguments.

use clap::Subcommand;
use std::path::PathBuf;

/// `dac debug trace`'s settings.
#[derive(clap::Args)]
pub struct TraceArgs {
    #[arg(long)]
    pub out: PathBuf,
    /// A number in [0, 1] or "adaptive".
    #[arg(long, default_value = "0.5")]
    pub alpha: dac::algorithm::Alpha,
    /// Which Q the policy loss reads.
    #[arg(long, value_enum, default_value_t = PolicyQArg::Min)]
    pub policy_q: PolicyQArg,
    #[arg(long, default_value_t = 5)]
    pub updates: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// What computes the updates, "native" or "candle".
    #[arg(long, default_value = "native")]
    pub backend: dac::algorithm::Backend,
}

/// `dac debug probe`'s settings.
#[derive(clap::Args)]
pub struct ProbeArgs {
    /// A run folder (`dac train --out`, a learner's out folder) or a checkpoint folder.
    pub run: PathBuf,
    /// The CSV to write, one row per state.
    #[arg(long)]
    pub out: PathBuf,
    /// States to probe instead of the replay buffer's: one observation per line,
    /// comma-separated, no header. Their buffer columns are left empty.
    #[arg(long)]
    pub states: Option<PathBuf>,
    /// Samples of the policy each state's figures average over.
    #[arg(long, default_value_t = 16)]
    pub samples: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum PolicyQArg {
    /// The smaller of the two Qs.
    Min,
    /// The first Q.
    Q1,
}

impl From<PolicyQArg> for dac::algorithm::PolicyQ {
    fn from(arg: PolicyQArg) -> Self {
        match arg {
            PolicyQArg::Min => Self::Min,
            PolicyQArg::Q1 => Self::Q1,
        }
    }
}

#[derive(Subcommand)]
pub enum DebugCommand {
    /// Write a few updates' weights, batches, noise, losses, gradients and parameters, for
    /// cross-checking against another implementation (tests/python/test_dac_crosscheck.py).
    Trace(TraceArgs),
    /// Write what a checkpoint's networks say at each state of its replay buffer (or of a
    /// file): V, the policy's entropy and mean action, and the intrinsic terms of DAC's V
    /// target, as the update computes them.
    Probe(ProbeArgs),
}
