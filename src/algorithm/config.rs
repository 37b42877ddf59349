//! DAC's hyperparameters, with the defaults of the authors' implementation (paper section 6 and
//! its appendix). Where the paper and the authors' code differ, the choice is an option here.

use serde::{Deserialize, Serialize};

/// How the weighting factor alpha between policy entropy and buffer diversity is set.
/// In TOML: a number, or the string "adaptive".
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "AlphaRepr", into = "AlphaRepr")]
pub enum Alpha {
    /// A constant in [0, 1]. 1 is SAC (with a V network), 0 is off-policy RL without entropy.
    Fixed(f64),
    /// alpha(s) in (0.5, 0.99), learned (paper section 5; [`Weighting::Learned`]).
    Adaptive,
}

#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum AlphaRepr {
    Fixed(f64),
    Named(String),
}

impl TryFrom<AlphaRepr> for Alpha {
    type Error = String;
    fn try_from(repr: AlphaRepr) -> Result<Self, String> {
        match repr {
            AlphaRepr::Fixed(a) => Ok(Alpha::Fixed(a)),
            AlphaRepr::Named(name) => name.parse(),
        }
    }
}

impl From<Alpha> for AlphaRepr {
    fn from(alpha: Alpha) -> Self {
        match alpha {
            Alpha::Fixed(a) => AlphaRepr::Fixed(a),
            Alpha::Adaptive => AlphaRepr::Named("adaptive".into()),
        }
    }
}

impl Alpha {
    /// alpha = 1: SAC (with a V network).
    pub const SAC: Alpha = Alpha::Fixed(1.0);

    /// How this alpha enters the losses: the one place that decides it, for both backends and
    /// for which networks exist.
    pub fn regime(self) -> Regime {
        match self {
            Alpha::Fixed(a) if a >= 1.0 => Regime::Sac,
            Alpha::Fixed(a) if a <= 0.0 => Regime::NoEntropy,
            Alpha::Fixed(a) => Regime::Diverse(Weighting::Constant(a as f32)),
            Alpha::Adaptive => Regime::Diverse(Weighting::Learned),
        }
    }

    /// Whether the losses need the ratio network R.
    pub fn uses_ratio(self) -> bool {
        matches!(self.regime(), Regime::Diverse(_))
    }

    /// Whether alpha is a network of its own.
    pub fn is_learned(self) -> bool {
        self.regime() == Regime::Diverse(Weighting::Learned)
    }
}

/// How alpha enters the losses; alpha = 0 and 1 are taken as limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Regime {
    /// alpha = 1, SAC with a V network: log R = 0, so no ratio network.
    Sac,
    /// alpha = 0: no entropy terms, no ratio network.
    NoEntropy,
    /// 0 < alpha < 1, or adaptive: the ratio network R, and alpha per row.
    Diverse(Weighting),
}

/// Where a diverse regime's alpha comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Weighting {
    Constant(f32),
    /// alpha(s) = [`ADAPTIVE_ALPHA_SPAN`] sigmoid(z(s)) + [`ADAPTIVE_ALPHA_MIN`] (section 5).
    Learned,
}

/// The adaptive alpha's range: alpha(s) = 0.49 sigmoid(z) + 0.5, in (0.5, 0.99).
pub const ADAPTIVE_ALPHA_SPAN: f32 = 0.49;
pub const ADAPTIVE_ALPHA_MIN: f32 = 0.5;

impl std::fmt::Display for Alpha {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Alpha::Fixed(a) => write!(f, "{a}"),
            Alpha::Adaptive => write!(f, "adaptive"),
        }
    }
}

impl std::str::FromStr for Alpha {
    type Err = String;
    /// "adaptive" or a number.
    fn from_str(text: &str) -> Result<Self, String> {
        if text == "adaptive" {
            return Ok(Alpha::Adaptive);
        }
        text.parse()
            .map(Alpha::Fixed)
            .map_err(|_| format!("alpha must be a number in [0, 1] or \"adaptive\", got '{text}'"))
    }
}

/// Which Q the policy maximises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyQ {
    /// min(Q1, Q2), as the paper's section 4.4 writes it.
    Min,
    /// Q1 alone, as the authors' code does.
    Q1,
}

/// Where Adam adds epsilon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdamEpsilon {
    /// TensorFlow 1 (the authors' code): lr_t = lr * sqrt(1 - b2^t) / (1 - b1^t),
    /// step = lr_t * m / (sqrt(v) + eps).
    Tf1,
    /// PyTorch: step = lr * m_hat / (sqrt(v_hat) + eps).
    Pytorch,
}

/// Which implementation computes the updates. Both train the same networks with the same
/// losses and optimiser, and read and write the same checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// The update written out on gemm, gradients in closed form (the fastest on a CPU).
    #[default]
    Native,
    /// The update as candle ops, gradients from candle's autograd (on a GPU where the build
    /// has candle's `cuda` or `metal` feature).
    Candle,
}

impl std::str::FromStr for Backend {
    type Err = String;
    /// "native" or "candle".
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "native" => Ok(Backend::Native),
            "candle" => Ok(Backend::Candle),
            _ => Err(format!(
                "the backend is \"native\" or \"candle\", got '{text}'"
            )),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DacConfig {
    pub alpha: Alpha,
    /// 1/beta: rewards are multiplied by this in the Q target.
    pub reward_scale: f64,
    pub gamma: f64,
    /// EMA rate of the target value network.
    pub tau: f64,
    pub hidden: Vec<usize>,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub adam_epsilon: AdamEpsilon,
    pub policy_q: PolicyQ,
    /// c = -alpha_control * |A| is the target the adaptive alpha's loss trades against.
    pub alpha_control: f64,
    /// L2 weight penalty of the alpha network: coefficient * sum(w^2) / 2.
    pub alpha_l2: f64,
    pub backend: Backend,
}

impl Default for DacConfig {
    fn default() -> Self {
        Self {
            alpha: Alpha::Fixed(0.5),
            reward_scale: 5.0,
            gamma: 0.99,
            tau: 0.005,
            hidden: vec![256, 256],
            batch_size: 256,
            learning_rate: 3e-4,
            adam_epsilon: AdamEpsilon::Tf1,
            policy_q: PolicyQ::Min,
            alpha_control: 2.0,
            alpha_l2: 1e-3,
            backend: Backend::Native,
        }
    }
}

impl DacConfig {
    /// Checks the values a TOML file or flag could get wrong; names the key.
    pub fn validate(&self) -> Result<(), String> {
        if let Alpha::Fixed(a) = self.alpha
            && !(0.0..=1.0).contains(&a)
        {
            return Err(format!(
                "dac.alpha must be in [0, 1] or \"adaptive\", got {a}"
            ));
        }
        let positive = [
            ("dac.reward_scale", self.reward_scale),
            ("dac.learning_rate", self.learning_rate),
        ];
        for (key, value) in positive {
            if !(value > 0.0 && value.is_finite()) {
                return Err(format!("{key} must be positive, got {value}"));
            }
        }
        let unit = [("dac.gamma", self.gamma), ("dac.tau", self.tau)];
        for (key, value) in unit {
            if !(0.0..=1.0).contains(&value) {
                return Err(format!("{key} must be in [0, 1], got {value}"));
            }
        }
        if self.batch_size == 0 {
            return Err("dac.batch_size must be at least 1".into());
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(format!(
                "dac.hidden must list positive layer widths, got {:?}",
                self.hidden
            ));
        }
        Ok(())
    }
}
