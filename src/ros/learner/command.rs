//! What robot-stack mode sends a robot, and the rules that keep it safe whatever came in: the
//! command interface the robot's controller takes, the safe command (what goes out when the
//! policy must not act), and the limiter every command passes through. Pure: no ROS, no clock.
//!
//! The invariant, for any input (NaN or infinite actions, measured positions or commands seen on
//! the network): every command [`Commander`] returns is finite, within [action_low,
//! action_high], and, unless it is the exit command ([`Commander::exit_command`]), within
//! `max_action_change` of the previous one.

use crate::env::{self, CommandInterface};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// What is sent when the policy must not act: by the watchdog, from the tick that ends an
/// episode until the next episode's first action, while commands are disabled, and on every
/// exit path.
#[derive(Debug, Clone, PartialEq)]
pub enum SafeCommand {
    /// The measured positions of the commanded joints: stay where the robot is (position).
    HoldMeasured,
    /// The last command sent (position; never effort or velocity, which would keep pushing).
    HoldLast,
    /// Zeros: stop (velocity), no force (effort).
    Zero,
    /// Nothing: for robots that stop and reset themselves.
    None,
    /// These values, one per action dimension (a brake pose, gravity compensation).
    Values(Vec<f64>),
}

/// Where the first command ramps from (within `max_action_change`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandStart {
    /// The measured positions of the commanded joints (position interface).
    Measured,
    /// Zeros (velocity and effort interfaces).
    Zero,
    /// The last command seen on the command topic (taking over from another controller).
    CommandTopic,
}

impl CommandStart {
    /// The start that suits an interface.
    pub fn default_for(interface: CommandInterface) -> Self {
        if interface == CommandInterface::Position {
            CommandStart::Measured
        } else {
            CommandStart::Zero
        }
    }
}

/// The choices of `safe_command`, and which suit which interface (for error messages).
pub const SAFE_COMMAND_CHOICES: &str = "hold_measured (position: stay where the robot is), hold_last (position), zero (velocity: stop; effort: no force), \
none (the robot stops and resets itself), or a list of values, one per action dimension, within the bounds";

impl SafeCommand {
    fn name(&self) -> &'static str {
        match self {
            SafeCommand::HoldMeasured => "hold_measured",
            SafeCommand::HoldLast => "hold_last",
            SafeCommand::Zero => "zero",
            SafeCommand::None => "none",
            SafeCommand::Values(_) => "values",
        }
    }
}

impl Serialize for SafeCommand {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            SafeCommand::Values(values) => values.serialize(serializer),
            named => serializer.serialize_str(named.name()),
        }
    }
}

impl<'de> Deserialize<'de> for SafeCommand {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Given {
            Name(String),
            Values(Vec<f64>),
        }
        match Given::deserialize(deserializer)? {
            Given::Values(values) => Ok(SafeCommand::Values(values)),
            Given::Name(name) => match name.as_str() {
                "hold_measured" => Ok(SafeCommand::HoldMeasured),
                "hold_last" => Ok(SafeCommand::HoldLast),
                "zero" => Ok(SafeCommand::Zero),
                "none" => Ok(SafeCommand::None),
                other => Err(serde::de::Error::custom(format!(
                    "safe_command '{other}': expected {SAFE_COMMAND_CHOICES}"
                ))),
            },
        }
    }
}

/// The limits every command is held to.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    pub low: Vec<f64>,
    pub high: Vec<f64>,
    /// Largest change between ticks (0: none).
    pub max_change: f64,
}

impl Limits {
    /// Checks the bounds (finite, low < high, as many of each) and the rate limit.
    pub fn new(low: Vec<f64>, high: Vec<f64>, max_change: f64) -> Result<Self, String> {
        if low.is_empty() || low.len() != high.len() {
            return Err(
                "action_low and action_high must give the same number (> 0) of bounds".into(),
            );
        }
        if !low
            .iter()
            .zip(&high)
            .all(|(l, h)| l.is_finite() && h.is_finite() && l < h)
        {
            return Err("every action_low must be finite and below its action_high".into());
        }
        if max_change.is_nan() || max_change < 0.0 {
            return Err("max_action_change must be >= 0".into());
        }
        Ok(Self {
            low,
            high,
            max_change,
        })
    }

    pub fn size(&self) -> usize {
        self.low.len()
    }

    /// A command in native units from an action in [-1, 1].
    pub fn to_native(&self, action: &[f32]) -> Vec<f64> {
        action
            .iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(&a, (&l, &h))| f64::from(env::to_native(a, l as f32, h as f32)))
            .collect()
    }

    /// The action in [-1, 1] a native command corresponds to.
    pub fn to_normalised(&self, command: &[f64]) -> Vec<f32> {
        command
            .iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(c, (l, h))| (2.0 * (c - l) / (h - l) - 1.0) as f32)
            .collect()
    }

    /// `desired` within `max_change` of `last` (when given), then within the bounds, which
    /// always hold. A value that is not finite, or missing, is taken as `last`'s (or, with no
    /// last command, the bound nearest zero): the result is finite whatever came in.
    pub fn limit(&self, desired: &[f64], last: Option<&[f64]>) -> Vec<f64> {
        (0..self.size())
            .map(|i| {
                let (low, high) = (self.low[i], self.high[i]);
                let last = last
                    .and_then(|l| l.get(i))
                    .copied()
                    .filter(|v| v.is_finite());
                let fallback = last.unwrap_or(0.0);
                let mut d = desired
                    .get(i)
                    .copied()
                    .filter(|v| v.is_finite())
                    .unwrap_or(fallback);
                if let (Some(last), true) = (last, self.max_change > 0.0) {
                    d = d.max(last - self.max_change).min(last + self.max_change);
                }
                // max/min rather than clamp: no panic, whatever the operands.
                d.max(low).min(high)
            })
            .collect()
    }
}

/// Refuses a safe command that does not suit the interface, or that the bounds do not allow;
/// `measured`: whether the measured positions of the commanded joints are known.
pub fn check_safe_command(
    interface: CommandInterface,
    safe: &SafeCommand,
    limits: &Limits,
    measured: bool,
) -> Result<(), String> {
    use CommandInterface::*;
    let refuse = |why: &str| {
        Err(format!("safe_command {} with command_interface {interface:?}: {why}; choose {SAFE_COMMAND_CHOICES}", safe.name()).to_lowercase())
    };
    match (interface, safe) {
        (Velocity | Effort, SafeCommand::HoldMeasured) => {
            refuse("a measured position is not a velocity or an effort")
        }
        (Effort, SafeCommand::HoldLast) => refuse("a held effort keeps pushing"),
        (Velocity, SafeCommand::HoldLast) => refuse("a held velocity keeps the joints moving"),
        (Position, SafeCommand::HoldMeasured) if !measured => refuse(
            "the measured positions of the commanded joints are not known (the joint_state interface with command_joints, or joint_names, one per action dimension)",
        ),
        (_, SafeCommand::Zero)
            if !limits
                .low
                .iter()
                .zip(&limits.high)
                .all(|(l, h)| *l <= 0.0 && 0.0 <= *h) =>
        {
            refuse("0 lies outside [action_low, action_high]")
        }
        (_, SafeCommand::Values(values)) if values.len() != limits.size() => refuse(&format!(
            "{} values for {} action dimensions",
            values.len(),
            limits.size()
        )),
        (_, SafeCommand::Values(values))
            if !values
                .iter()
                .zip(limits.low.iter().zip(&limits.high))
                .all(|(v, (l, h))| l <= v && v <= h) =>
        {
            refuse("a value lies outside [action_low, action_high]")
        }
        _ => Ok(()),
    }
}

/// The commands of one robot: the policy's actions and the safe command, each through the
/// limiter, from a start point on.
#[derive(Debug, Clone)]
pub struct Commander {
    pub limits: Limits,
    safe: SafeCommand,
    start: CommandStart,
    /// The last command sent (None before the first).
    last: Option<Vec<f64>>,
    /// The latest measured positions of the commanded joints.
    measured: Option<Vec<f64>>,
    /// The latest command seen on the command topic from elsewhere.
    seen: Option<Vec<f64>>,
    /// The policy's action the last command was made from, where the limits left it as it was.
    last_action: Option<Vec<f32>>,
}

impl Commander {
    pub fn new(limits: Limits, safe: SafeCommand, start: CommandStart) -> Self {
        Self {
            limits,
            safe,
            start,
            last: None,
            measured: None,
            seen: None,
            last_action: None,
        }
    }

    /// The latest measured positions of the commanded joints (ignored unless all finite and of
    /// the command's size).
    pub fn measured(&mut self, positions: Vec<f64>) {
        if self.usable(&positions) {
            self.measured = Some(positions);
        }
    }

    /// A command seen on the command topic (likewise ignored unless usable).
    pub fn seen(&mut self, command: Vec<f64>) {
        if self.usable(&command) {
            self.seen = Some(command);
        }
    }

    fn usable(&self, values: &[f64]) -> bool {
        values.len() == self.limits.size() && values.iter().all(|v| v.is_finite())
    }

    /// Where the next command ramps from: the last one sent, or before any, the start point
    /// (None while it is not known yet).
    fn from(&self) -> Option<Vec<f64>> {
        self.last.clone().or_else(|| match self.start {
            CommandStart::Measured => self.measured.clone(),
            CommandStart::Zero => Some(vec![0.0; self.limits.size()]),
            CommandStart::CommandTopic => self.seen.clone(),
        })
    }

    /// The command for the policy's action in [-1, 1]; None while the start point is not
    /// known. An action that is not finite is replaced by the safe command.
    pub fn act(&mut self, action: &[f32]) -> Option<Vec<f64>> {
        if action.len() != self.limits.size() || !action.iter().all(|a| a.is_finite()) {
            return self.safe();
        }
        let from = self.from()?;
        let native = self.limits.to_native(action);
        let command = self.limits.limit(&native, Some(&from));
        self.last_action = (command == native).then(|| action.to_vec());
        self.last = Some(command.clone());
        Some(command)
    }

    /// The safe command's target: None for `none`, or while what it holds is not known.
    fn safe_target(&self) -> Option<Vec<f64>> {
        match &self.safe {
            SafeCommand::HoldMeasured => self.measured.clone().or_else(|| self.last.clone()),
            SafeCommand::HoldLast => self.last.clone(),
            SafeCommand::Zero => Some(vec![0.0; self.limits.size()]),
            SafeCommand::None => None,
            SafeCommand::Values(values) => Some(values.clone()),
        }
    }

    /// The safe command for this tick, approached within the rate limit.
    pub fn safe(&mut self) -> Option<Vec<f64>> {
        let target = self.safe_target()?;
        let command = self.limits.limit(&target, self.from().as_deref());
        self.last_action = None;
        self.last = Some(command.clone());
        Some(command)
    }

    /// The safe command at once, within the bounds but not rate-limited: the last command a
    /// stopping node sends.
    pub fn exit_command(&self) -> Option<Vec<f64>> {
        self.safe_target()
            .map(|target| self.limits.limit(&target, None))
    }

    /// The action in [-1, 1] that the last command sent corresponds to (what is stored): the
    /// policy's own where the limits left it as it was (a round trip through native units would
    /// round it), else the limited command's.
    pub fn last_as_action(&self) -> Option<Vec<f32>> {
        self.last_action
            .clone()
            .or_else(|| self.last.as_ref().map(|c| self.limits.to_normalised(c)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn limits() -> Limits {
        Limits::new(vec![-2.0, 0.0], vec![2.0, 10.0], 1.0).unwrap()
    }

    #[test]
    fn commands_are_native_clipped_and_rate_limited() {
        let s = limits();
        assert_eq!(s.to_native(&[-1.0, 1.0]), vec![-2.0, 10.0]);
        assert_eq!(s.to_native(&[0.0, 0.0]), vec![0.0, 5.0]);
        assert_eq!(s.to_normalised(&[1.0, 2.5]), vec![0.5, -0.5]);
        // From (0, 5), at most 1 unit a tick.
        assert_eq!(s.limit(&[2.0, 0.0], Some(&[0.0, 5.0])), vec![1.0, 4.0]);
        // Bounds hold even when the last command was outside them.
        assert_eq!(s.limit(&[3.0, 12.0], Some(&[2.5, 11.5])), vec![2.0, 10.0]);
        assert_eq!(s.limit(&[3.0, -1.0], None), vec![2.0, 0.0]);
    }

    #[test]
    fn the_limiter_never_lets_a_non_finite_value_through() {
        let s = limits();
        // NaN used to pass `clamp` (NaN.clamp(lo, hi) is NaN) and panic it with NaN bounds.
        assert_eq!(
            s.limit(&[f64::NAN, f64::INFINITY], Some(&[0.5, 7.0])),
            vec![0.5, 7.0]
        );
        assert_eq!(
            s.limit(&[f64::NAN, f64::NEG_INFINITY], None),
            vec![0.0, 0.0]
        );
        assert_eq!(s.limit(&[1.0], Some(&[f64::NAN, 3.0])), vec![1.0, 3.0]);
        assert_eq!(s.limit(&[], Some(&[1.5])), vec![1.5, 0.0]);
    }

    #[test]
    fn bad_limits_are_refused() {
        assert!(Limits::new(vec![], vec![], 0.0).is_err());
        assert!(Limits::new(vec![0.0], vec![1.0, 2.0], 0.0).is_err());
        assert!(Limits::new(vec![1.0], vec![1.0], 0.0).is_err());
        assert!(Limits::new(vec![f64::NAN], vec![1.0], 0.0).is_err());
        assert!(Limits::new(vec![0.0], vec![f64::INFINITY], 0.0).is_err());
        assert!(Limits::new(vec![0.0], vec![1.0], f64::NAN).is_err());
        assert!(Limits::new(vec![0.0], vec![1.0], -1.0).is_err());
    }

    /// Every interface with every safe command: which are refused, and why.
    #[test]
    fn every_interface_and_safe_command_pair() {
        use CommandInterface::*;
        let around_zero = Limits::new(vec![-1.0, -2.0], vec![1.0, 2.0], 0.0).unwrap();
        let above_zero = Limits::new(vec![0.5, -2.0], vec![1.0, 2.0], 0.0).unwrap();
        let options = [
            SafeCommand::HoldMeasured,
            SafeCommand::HoldLast,
            SafeCommand::Zero,
            SafeCommand::None,
            SafeCommand::Values(vec![0.5, 1.0]),
            SafeCommand::Values(vec![0.5]),
            SafeCommand::Values(vec![0.5, 3.0]),
        ];
        // Some(reason) where refused, for limits around zero, with measured positions known.
        let table: [(CommandInterface, [Option<&str>; 7]); 3] = [
            (
                Position,
                [
                    None,
                    None,
                    None,
                    None,
                    None,
                    Some("1 values for 2"),
                    Some("outside"),
                ],
            ),
            (
                Velocity,
                [
                    Some("not a velocity"),
                    Some("keeps the joints moving"),
                    None,
                    None,
                    None,
                    Some("1 values for 2"),
                    Some("outside"),
                ],
            ),
            (
                Effort,
                [
                    Some("not a velocity or an effort"),
                    Some("keeps pushing"),
                    None,
                    None,
                    None,
                    Some("1 values for 2"),
                    Some("outside"),
                ],
            ),
        ];
        for (interface, expected) in table {
            for (safe, want) in options.iter().zip(expected) {
                let got = check_safe_command(interface, safe, &around_zero, true);
                match want {
                    None => assert_eq!(got, Ok(()), "{interface:?} {safe:?}"),
                    Some(why) => assert!(
                        got.as_ref()
                            .is_err_and(|e| e.contains(why) && e.contains("choose hold_measured")),
                        "{interface:?} {safe:?}: {got:?}"
                    ),
                }
            }
            // Zero where 0 is out of bounds, and hold_measured without measured positions.
            let zero = check_safe_command(interface, &SafeCommand::Zero, &above_zero, true);
            assert!(
                zero.is_err_and(|e| e.contains("0 lies outside")),
                "{interface:?}"
            );
            let unmeasured =
                check_safe_command(interface, &SafeCommand::HoldMeasured, &around_zero, false);
            assert!(unmeasured.is_err(), "{interface:?}");
        }
    }

    #[test]
    fn safe_commands_parse_from_names_and_lists() {
        let parse = |text: &str| {
            toml::from_str::<toml::Table>(&format!("v = {text}")).unwrap()["v"]
                .clone()
                .try_into::<SafeCommand>()
        };
        assert_eq!(parse("'hold_measured'").unwrap(), SafeCommand::HoldMeasured);
        assert_eq!(parse("'none'").unwrap(), SafeCommand::None);
        assert_eq!(
            parse("[0.5, -1.0]").unwrap(),
            SafeCommand::Values(vec![0.5, -1.0])
        );
        assert!(
            parse("'brake'")
                .unwrap_err()
                .to_string()
                .contains("expected hold_measured")
        );
    }

    #[test]
    fn the_first_command_ramps_from_the_start_point() {
        let limits = Limits::new(vec![-3.0], vec![3.0], 0.5).unwrap();
        let mut measured = Commander::new(
            limits.clone(),
            SafeCommand::HoldMeasured,
            CommandStart::Measured,
        );
        assert_eq!(
            measured.act(&[1.0]),
            None,
            "no command before the position is known"
        );
        measured.measured(vec![-2.0]);
        assert_eq!(measured.act(&[1.0]), Some(vec![-1.5]));
        assert_eq!(measured.act(&[1.0]), Some(vec![-1.0]));
        let mut zero = Commander::new(limits.clone(), SafeCommand::Zero, CommandStart::Zero);
        assert_eq!(zero.act(&[-1.0]), Some(vec![-0.5]));
        let mut taken_over = Commander::new(limits, SafeCommand::Zero, CommandStart::CommandTopic);
        assert_eq!(taken_over.act(&[0.0]), None);
        taken_over.seen(vec![f64::NAN]);
        assert_eq!(
            taken_over.act(&[0.0]),
            None,
            "an unusable command is not a start point"
        );
        taken_over.seen(vec![2.8]);
        assert_eq!(taken_over.act(&[0.0]), Some(vec![2.3]));
    }

    #[test]
    fn the_safe_command_ramps_but_the_exit_command_does_not() {
        let limits = Limits::new(vec![-3.0], vec![3.0], 0.5).unwrap();
        let mut c = Commander::new(limits.clone(), SafeCommand::Zero, CommandStart::Zero);
        c.act(&[1.0]);
        c.act(&[1.0]);
        assert_eq!(c.safe(), Some(vec![0.5]));
        assert_eq!(c.exit_command(), Some(vec![0.0]));
        assert_eq!(
            c.act(&[f32::NAN]),
            Some(vec![0.0]),
            "a NaN action gets the safe command"
        );
        let mut hold = Commander::new(
            limits.clone(),
            SafeCommand::HoldMeasured,
            CommandStart::Measured,
        );
        hold.measured(vec![1.0]);
        hold.act(&[-1.0]);
        hold.measured(vec![2.0]);
        assert_eq!(hold.safe(), Some(vec![1.0]));
        assert_eq!(hold.exit_command(), Some(vec![2.0]));
        let mut none = Commander::new(limits, SafeCommand::None, CommandStart::Zero);
        none.act(&[0.2]);
        assert_eq!((none.safe(), none.exit_command()), (None, None));
    }

    /// Random actions, measurements and seen commands, NaN and infinities among them: every
    /// command is finite, in bounds, and (but for the exit command) within the rate limit.
    #[test]
    fn every_command_is_finite_in_bounds_and_rate_limited_whatever_comes_in() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let value = |rng: &mut _| crate::protocol::hostile::value(rng, 0.3, 20.0);
        for safe in [
            SafeCommand::HoldMeasured,
            SafeCommand::HoldLast,
            SafeCommand::Zero,
            SafeCommand::None,
            SafeCommand::Values(vec![0.5, 1.0]),
        ] {
            for start in [
                CommandStart::Measured,
                CommandStart::Zero,
                CommandStart::CommandTopic,
            ] {
                let limits = Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0], 0.25).unwrap();
                let mut c = Commander::new(limits.clone(), safe.clone(), start);
                let mut last: Option<Vec<f64>> = None;
                for _ in 0..2000 {
                    let size = if rng.random_bool(0.05) {
                        rng.random_range(0..4)
                    } else {
                        2
                    };
                    let values: Vec<f64> = (0..size).map(|_| value(&mut rng)).collect();
                    let command = match rng.random_range(0..5) {
                        0 => {
                            c.measured(values);
                            continue;
                        }
                        1 => {
                            c.seen(values);
                            continue;
                        }
                        2 => c.safe(),
                        3 => {
                            let exit = c.exit_command();
                            if let Some(exit) = &exit {
                                assert!(
                                    exit.iter()
                                        .zip(limits.low.iter().zip(&limits.high))
                                        .all(|(v, (l, h))| v.is_finite() && l <= v && v <= h),
                                    "{exit:?}"
                                );
                            }
                            continue;
                        }
                        _ => c.act(&values.iter().map(|&v| v as f32).collect::<Vec<_>>()),
                    };
                    let Some(command) = command else { continue };
                    assert_eq!(command.len(), 2);
                    for (i, v) in command.iter().enumerate() {
                        assert!(
                            v.is_finite() && limits.low[i] <= *v && *v <= limits.high[i],
                            "{safe:?} {start:?}: {command:?}"
                        );
                        if let Some(last) = &last {
                            assert!(
                                (v - last[i]).abs() <= 0.25 + 1e-12,
                                "{safe:?} {start:?}: {last:?} -> {command:?}"
                            );
                        }
                    }
                    last = Some(command);
                }
            }
        }
    }
}
