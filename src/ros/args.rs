//! The standard ROS 2 command-line section, read as rcl reads it (rcl/src/rcl/arguments.c,
//! remap.c, lexer.c): everything after `--ros-args` up to a lone `--` (several sections may
//! appear; a `--ros-args` inside one is ignored), with
//! - `-r` / `--remap [node:]from:=to`: `__ns:=/ns` sets the namespace, `__node:=name` (or
//!   `__name:=name`) the node name, anything else renames a topic. As in rcl, `from` and `to`
//!   are expanded to fully qualified names with the node's (remapped) namespace and name
//!   (`foo` -> `/ns/foo`, `~/foo` -> `/ns/node/foo`) and `from` is compared with the topic's
//!   fully qualified name; the first matching rule wins and rules do not chain. A `node:`
//!   prefix limits a rule to the node of that name (its name before `__node` rules, for
//!   `__node` and `__ns` rules; after them, for topic rules). `rostopic://from:=to` applies to
//!   topics only, `rosservice://from:=to` to services only;
//! - `-p` / `--param [node:]name:=value`, the value read as YAML, so typed (`3` an integer,
//!   `0.5` a double, `true` a bool, `[1, 2]` an integer array, anything else a string);
//! - `--params-file FILE`: the ROS 2 parameters YAML (`<node>: {ros__parameters: {...}}`, node
//!   keys fully qualified or with `*` / `**` wildcards, nested keys joined with `.`);
//! - `--log-level [logger:=]level` (`debug`, `info`, `warn`, `error`, `fatal` or `unset`, any
//!   case; several allowed, the last for a logger wins), `--enable-` / `--disable-rosout-logs`
//!   and `--enable-` / `--disable-stdout-logs` (applied by [`super::logging`]).
//!
//! Rules are checked with rcl's own grammar (its lexer, ported), so what rcl refuses is an
//! error here too, and so is any argument rcl does not know (as rclcpp refuses those).
//! Parameters apply in command-line order, later ones winning, files included.
//!
//! What differs from rcl, and why:
//! - `--log-file-name`, `--log-config-file` and `--enable-` / `--disable-external-lib-logs`
//!   configure rcl's log files (spdlog); these nodes write no log files, so the flags are
//!   accepted (with their operands checked as rcl does) and change nothing: [`RosArgs::ignored`]
//!   lists them for the node to say so.
//! - A node-name prefix on `-p` (`-p dac_learner:seed:=3`) applies to the node of that name in
//!   any namespace. rclcpp matches it as the node `/dac_learner` in the root namespace only, so
//!   that it never reaches a namespaced node (ros2/rcl#1306, open); the nodes here always live
//!   in a namespace, where rclcpp's reading would make the prefix useless.
//! - Remap rules outside `--ros-args` (`dac sim foo:=bar`, deprecated since ROS 2 Foxy) are
//!   the program's own arguments here, so an error from its command line.
//! - `{node}` / `{ns}` substitutions: rcl's remap grammar refuses braces in rules, and the
//!   nodes' own topic names hold none, so there is nothing to substitute.
//! - Parameter values are typed by YAML 1.2 (yaml-rust2) rather than by rcl's own reading of
//!   YAML 1.1 scalars: `yes`, `no`, `on` and `off`, booleans to rcl, are strings here.

use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use yaml_rust2::{Yaml, YamlLoader};

/// A typed ROS parameter value.
#[derive(Debug, Clone, PartialEq)]
pub enum Param {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl Param {
    /// The same value in the config's TOML tree.
    pub fn to_toml(&self) -> toml::Value {
        use toml::Value;
        let array = |items: Vec<Value>| Value::Array(items);
        match self {
            Param::Bool(b) => Value::Boolean(*b),
            Param::Integer(i) => Value::Integer(*i),
            Param::Double(d) => Value::Float(*d),
            Param::String(s) => Value::String(s.clone()),
            Param::BoolArray(v) => array(v.iter().map(|&b| Value::Boolean(b)).collect()),
            Param::IntegerArray(v) => array(v.iter().map(|&i| Value::Integer(i)).collect()),
            Param::DoubleArray(v) => array(v.iter().map(|&d| Value::Float(d)).collect()),
            Param::StringArray(v) => array(v.iter().map(|s| Value::String(s.clone())).collect()),
        }
    }
}

impl Param {
    /// A TOML value as a parameter (None for tables, dates and mixed or empty arrays).
    pub fn from_toml(value: &toml::Value) -> Option<Param> {
        use toml::Value;
        fn all<T>(items: &[Value], f: impl Fn(&Value) -> Option<T>) -> Option<Vec<T>> {
            items.iter().map(f).collect()
        }
        Some(match value {
            Value::Boolean(b) => Param::Bool(*b),
            Value::Integer(i) => Param::Integer(*i),
            Value::Float(d) => Param::Double(*d),
            Value::String(s) => Param::String(s.clone()),
            Value::Array(items) => match items.first()? {
                Value::Boolean(_) => Param::BoolArray(all(items, Value::as_bool)?),
                Value::Integer(_) => Param::IntegerArray(all(items, Value::as_integer)?),
                Value::Float(_) => Param::DoubleArray(all(items, Value::as_float)?),
                Value::String(_) => {
                    Param::StringArray(all(items, |v| v.as_str().map(String::from))?)
                }
                _ => return None,
            },
            _ => return None,
        })
    }
}

/// Parameters as a TOML table, to deserialise a node's typed settings from.
pub fn to_table(params: &[(String, Param)]) -> toml::Table {
    params
        .iter()
        .map(|(k, v)| (k.clone(), v.to_toml()))
        .collect()
}

/// A settings struct's fields as the parameters a node declares.
pub fn declared(settings: &impl serde::Serialize) -> Result<Vec<(String, Param)>> {
    let table = toml::Table::try_from(settings).context("settings are a table")?;
    Ok(table
        .iter()
        .filter_map(|(k, v)| Some((k.clone(), Param::from_toml(v)?)))
        .collect())
}

#[derive(Debug, Clone, PartialEq)]
enum ParamSource {
    Assignment {
        node: Option<String>,
        name: String,
        value: Param,
    },
    File(PathBuf),
}

/// What a remap rule renames (rcl's `rcl_remap_type_t`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RemapKind {
    /// `from:=to`: topics and services.
    Name,
    /// `rostopic://from:=to`.
    Topic,
    /// `rosservice://from:=to`.
    Service,
    /// `__node:=name` / `__name:=name`.
    NodeName,
    /// `__ns:=/namespace`.
    Namespace,
}

#[derive(Debug, Clone, PartialEq)]
struct Remap {
    node: Option<String>,
    kind: RemapKind,
    from: String,
    to: String,
}

/// A log severity as rcutils names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// No level of its own: the logger's ancestors' level, else the default level, applies.
    Unset,
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl Severity {
    /// rcutils' names, in any case (`rcutils_logging_severity_level_from_string`).
    fn parse(text: &str) -> Option<Self> {
        Some(match text.to_ascii_uppercase().as_str() {
            "UNSET" => Severity::Unset,
            "DEBUG" => Severity::Debug,
            "INFO" => Severity::Info,
            "WARN" => Severity::Warn,
            "ERROR" => Severity::Error,
            "FATAL" => Severity::Fatal,
            _ => return None,
        })
    }
}

/// The `--ros-args` sections of a command line.
#[derive(Debug, Clone, PartialEq)]
pub struct RosArgs {
    remaps: Vec<Remap>,
    params: Vec<ParamSource>,
    /// `--log-level level`: the last one given.
    default_level: Option<Severity>,
    /// `--log-level name:=level`, one per name (the last one given).
    logger_levels: Vec<(String, Severity)>,
    rosout_logs: bool,
    stdout_logs: bool,
    /// `-e` / `--enclave`: the security enclave (the last one given), resolved in
    /// `super::security`.
    enclave: Option<String>,
    ignored: Vec<String>,
}

impl Default for RosArgs {
    fn default() -> Self {
        Self {
            remaps: Vec::new(),
            params: Vec::new(),
            default_level: None,
            logger_levels: Vec::new(),
            rosout_logs: true,
            stdout_logs: true,
            enclave: None,
            ignored: Vec::new(),
        }
    }
}

/// Splits a command line into the program's own arguments and its ROS arguments.
pub fn split(args: &[String]) -> (Vec<String>, Vec<String>) {
    let (mut own, mut ros) = (Vec::new(), Vec::new());
    let mut in_ros = false;
    for arg in args {
        match arg.as_str() {
            "--ros-args" => in_ros = true,
            "--" if in_ros => in_ros = false,
            _ if in_ros => ros.push(arg.clone()),
            _ => own.push(arg.clone()),
        }
    }
    (own, ros)
}

impl RosArgs {
    /// Parses the arguments of the `--ros-args` sections (as [`split`] returns them).
    pub fn parse(args: &[String]) -> Result<Self> {
        let mut parsed = Self::default();
        let mut args = args.iter();
        while let Some(flag) = args.next() {
            let mut operand = |what: &str| {
                args.next()
                    .with_context(|| format!("--ros-args: {flag} needs {what}"))
            };
            match flag.as_str() {
                "-r" | "--remap" => {
                    let rule = operand("a remap rule ([node:]from:=to)")?;
                    let remap = parse_remap(rule)
                        .map_err(|e| anyhow::anyhow!("--ros-args: {flag} '{rule}': {e}"))?;
                    parsed.remaps.push(remap);
                }
                "-p" | "--param" => {
                    let rule = operand("a parameter assignment ([node:]name:=value)")?;
                    let (node, name, text) = parse_param_rule(rule)
                        .map_err(|e| anyhow::anyhow!("--ros-args: {flag} '{rule}': {e}"))?;
                    let value = parse_value(text)
                        .with_context(|| format!("--ros-args: {flag} '{rule}'"))?;
                    parsed
                        .params
                        .push(ParamSource::Assignment { node, name, value });
                }
                "--params-file" => {
                    let path = operand("a file path")?;
                    parsed.params.push(ParamSource::File(PathBuf::from(path)));
                }
                "--log-level" => {
                    let rule = operand("a log level ([logger:=]level)")?;
                    match parse_log_level(rule)
                        .map_err(|e| anyhow::anyhow!("--ros-args: {flag} '{rule}': {e}"))?
                    {
                        (None, level) => parsed.default_level = Some(level),
                        (Some(name), level) => {
                            parsed.logger_levels.retain(|(n, _)| *n != name);
                            parsed.logger_levels.push((name, level));
                        }
                    }
                }
                "--log-file-name" | "--log-config-file" => {
                    operand(if flag == "--log-file-name" {
                        "a file name prefix"
                    } else {
                        "a file path"
                    })?;
                    parsed.ignore(format!("{flag}: these nodes write no log files"));
                }
                "-e" | "--enclave" => {
                    parsed.enclave = Some(operand("an enclave path")?.clone());
                }
                "--enable-rosout-logs" => parsed.rosout_logs = true,
                "--disable-rosout-logs" => parsed.rosout_logs = false,
                "--enable-stdout-logs" => parsed.stdout_logs = true,
                "--disable-stdout-logs" => parsed.stdout_logs = false,
                "--enable-external-lib-logs" | "--disable-external-lib-logs" => {
                    parsed.ignore(format!("{flag}: these nodes write no log files"));
                }
                other => bail!(
                    "--ros-args: unknown argument '{other}' (known: -r/--remap, -p/--param, \
                     --params-file, --log-level, --enable-/--disable-rosout-logs, \
                     --enable-/--disable-stdout-logs, and rcl's log-file and enclave flags)"
                ),
            }
        }
        Ok(parsed)
    }

    fn ignore(&mut self, why: String) {
        if !self.ignored.contains(&why) {
            self.ignored.push(why);
        }
    }

    /// The node's name and namespace after the `__node` and `__ns` rules: for each, the first
    /// rule for every node or for a node of `default_name`.
    pub fn node_identity(&self, default_name: &str, default_namespace: &str) -> (String, String) {
        let first = |kind: RemapKind| {
            self.remaps
                .iter()
                .find(|r| r.kind == kind && r.node.as_deref().is_none_or(|n| n == default_name))
                .map(|r| r.to.clone())
        };
        (
            first(RemapKind::NodeName).unwrap_or_else(|| default_name.to_string()),
            first(RemapKind::Namespace).unwrap_or_else(|| default_namespace.to_string()),
        )
    }

    /// The fully qualified name of the topic `topic` of the node `node` in `namespace` (both
    /// after [`Self::node_identity`]): expanded, then renamed by the first rule that matches.
    pub fn remap_topic(&self, node: &str, namespace: &str, topic: &str) -> String {
        self.remap_name(RemapKind::Topic, node, namespace, topic)
    }

    /// A service's fully qualified name likewise (`rosservice://` rules and unprefixed ones).
    pub fn remap_service(&self, node: &str, namespace: &str, service: &str) -> String {
        self.remap_name(RemapKind::Service, node, namespace, service)
    }

    fn remap_name(&self, kind: RemapKind, node: &str, namespace: &str, name: &str) -> String {
        let name = expand_name(name, node, namespace);
        let rule = self.remaps.iter().find(|r| {
            (r.kind == kind || r.kind == RemapKind::Name)
                && r.node.as_deref().is_none_or(|n| n == node)
                && expand_name(&r.from, node, namespace) == name
        });
        match rule {
            Some(rule) => expand_name(&rule.to, node, namespace),
            None => name,
        }
    }

    /// The level `--log-level` sets for `logger` (rcutils' hierarchy: the logger's own, else
    /// its nearest dotted ancestor's, else the default one), if any.
    pub fn log_level(&self, logger: &str) -> Option<Severity> {
        let set = |name: &str| {
            self.logger_levels
                .iter()
                .find(|(n, l)| n == name && *l != Severity::Unset)
                .map(|&(_, l)| l)
        };
        let mut name = logger;
        loop {
            if let Some(level) = set(name) {
                return Some(level);
            }
            match name.rfind('.') {
                Some(dot) => name = &name[..dot],
                None => break,
            }
        }
        self.default_level.filter(|&l| l != Severity::Unset)
    }

    /// `--log-level level`, unless it was `unset`.
    pub fn default_log_level(&self) -> Option<Severity> {
        self.default_level.filter(|&l| l != Severity::Unset)
    }

    /// The `--log-level name:=level` settings, in order (one per name).
    pub fn logger_levels(&self) -> &[(String, Severity)] {
        &self.logger_levels
    }

    /// Whether the node publishes its log on /rosout (`--disable-rosout-logs` says not).
    pub fn rosout_logs(&self) -> bool {
        self.rosout_logs
    }

    /// Whether log lines go to the console (`--disable-stdout-logs` says not; they go to
    /// standard error, as rcutils' console output does).
    pub fn stdout_logs(&self) -> bool {
        self.stdout_logs
    }

    /// `--enclave`, if given (rcl's default, when not, is `/`).
    pub fn enclave(&self) -> Option<&str> {
        self.enclave.as_deref()
    }

    /// The rcl flags that were accepted but change nothing here, each with the reason.
    pub fn ignored(&self) -> &[String] {
        &self.ignored
    }

    /// The parameters that apply to the node `/namespace/name`, in command-line order
    /// (files read now; a later value for the same name wins).
    pub fn parameters(&self, name: &str, namespace: &str) -> Result<Vec<(String, Param)>> {
        let fully_qualified = format!("{}/{name}", namespace.trim_end_matches('/'));
        let mut out: Vec<(String, Param)> = Vec::new();
        let mut set = |key: String, value: Param| match out.iter_mut().find(|(k, _)| *k == key) {
            Some(slot) => slot.1 = value,
            None => out.push((key, value)),
        };
        for source in &self.params {
            match source {
                ParamSource::Assignment {
                    node,
                    name: key,
                    value,
                } => {
                    if node.as_deref().is_none_or(|n| n == name) {
                        set(key.clone(), value.clone());
                    }
                }
                ParamSource::File(path) => {
                    let text = std::fs::read_to_string(path).with_context(|| {
                        format!("cannot read parameters file {}", path.display())
                    })?;
                    for (key, value) in params_file(&text, &fully_qualified)
                        .with_context(|| format!("parameters file {}", path.display()))?
                    {
                        set(key, value);
                    }
                }
            }
        }
        Ok(out)
    }
}

/// A name as `rcl_expand_topic_name` makes it fully qualified for the node `node` in
/// `namespace`: `/a` stays, `~` is the node's own name `/ns/node`, `~/a` lies under it, and a
/// relative `a` lies in the namespace.
fn expand_name(name: &str, node: &str, namespace: &str) -> String {
    let namespace = namespace.trim_end_matches('/');
    if name.starts_with('/') {
        name.to_string()
    } else if name == "~" {
        format!("{namespace}/{node}")
    } else if let Some(private) = name.strip_prefix("~/") {
        format!("{namespace}/{node}/{private}")
    } else {
        format!("{namespace}/{name}")
    }
}

/// rcl's lexemes (rcl/lexer.h); the backreferences `\1`..`\9` are one here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lexeme {
    /// Not a lexeme: a character rcl's grammar has no place for.
    None,
    Eof,
    TildeSlash,
    UrlService,
    UrlTopic,
    Colon,
    /// `__node` or `__name`.
    Node,
    /// `__ns`.
    Ns,
    /// `:=`.
    Separator,
    Backreference,
    /// A name between slashes: `(([a-zA-Z](_)?)|_)([0-9a-zA-Z](_)?)*`.
    Token,
    ForwardSlash,
    WildOne,
    WildMulti,
    Dot,
}

/// The lexeme `text` starts with and its length in bytes, as rcl's lexer finds it (also the
/// length of a [`Lexeme::None`]: what the lexer read up to the character it had no place
/// for, that one included).
fn lex(text: &[u8]) -> (Lexeme, usize) {
    use Lexeme::*;
    let at = |i: usize| text.get(i).copied();
    // A lexeme that needs `rest` after `text[0]`: the one matched, or `None` past the first
    // byte that differs (the lexer stops on it).
    let spelled = |rest: &[u8], lexeme: Lexeme| -> (Lexeme, usize) {
        match rest
            .iter()
            .enumerate()
            .find(|&(i, &c)| at(i + 1) != Some(c))
        {
            Option::None => (lexeme, rest.len() + 1),
            Some((i, _)) => (None, (i + 2).min(text.len())),
        }
    };
    match at(0) {
        Option::None => (Eof, 0),
        Some(b'/') => (ForwardSlash, 1),
        Some(b'.') => (Dot, 1),
        Some(b'*') if at(1) == Some(b'*') => (WildMulti, 2),
        Some(b'*') => (WildOne, 1),
        Some(b':') if at(1) == Some(b'=') => (Separator, 2),
        Some(b':') => (Colon, 1),
        Some(b'~') => spelled(b"/", TildeSlash),
        Some(b'\\') => match at(1) {
            Some(b'1'..=b'9') => (Backreference, 2),
            _ => (None, text.len().min(2)),
        },
        Some(b'_') if at(1) == Some(b'_') => match at(2) {
            Some(b'n') => match (at(3), at(4)) {
                (Some(b's'), _) => (Ns, 4),
                (Some(b'o'), _) => spelled(b"_node", Node),
                (Some(b'a'), _) => spelled(b"_name", Node),
                _ => (None, text.len().min(4)),
            },
            _ => (None, text.len().min(3)),
        },
        _ if text.starts_with(b"rostopic://") => (UrlTopic, 11),
        _ if text.starts_with(b"rosservice://") => (UrlService, 13),
        Some(c) if c.is_ascii_alphabetic() || c == b'_' => {
            // No two underscores in a row: a second one ends the token.
            let mut length = 1;
            let mut underscore = c == b'_';
            while let Some(c) = at(length) {
                if c.is_ascii_alphanumeric() {
                    underscore = false;
                } else if c == b'_' && !underscore {
                    underscore = true;
                } else {
                    break;
                }
                length += 1;
            }
            (Token, length)
        }
        Some(_) => (None, 1),
    }
}

/// rcl's two-lexeme lookahead over a rule.
struct Lexer<'a> {
    text: &'a str,
    at: usize,
}

type Parsed<T> = std::result::Result<T, String>;

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Self {
        Self { text, at: 0 }
    }

    fn peek(&self) -> Lexeme {
        lex(&self.text.as_bytes()[self.at..]).0
    }

    fn peek2(&self) -> (Lexeme, Lexeme) {
        let (first, length) = lex(&self.text.as_bytes()[self.at..]);
        (first, lex(&self.text.as_bytes()[self.at + length..]).0)
    }

    /// Takes the next lexeme, whatever it is, and returns its text.
    fn accept(&mut self) -> &'a str {
        let (_, length) = lex(&self.text.as_bytes()[self.at..]);
        let start = self.at;
        self.at += length;
        self.text.get(start..self.at).unwrap_or("")
    }

    /// Takes the next lexeme if it is `lexeme`, else says what is there instead.
    fn expect(&mut self, lexeme: Lexeme, wanted: &str) -> Parsed<&'a str> {
        if self.peek() == lexeme {
            Ok(self.accept())
        } else {
            Err(self.unexpected(wanted))
        }
    }

    fn unexpected(&self, wanted: &str) -> String {
        let rest = self.text.get(self.at..).unwrap_or("");
        match self.peek() {
            Lexeme::Eof => format!("expected {wanted} at the end"),
            _ => format!("expected {wanted} at '{rest}'"),
        }
    }

    fn rest(&self) -> &'a str {
        self.text.get(self.at..).unwrap_or("")
    }

    /// An optional `node:` prefix (a token and a colon).
    fn node_prefix(&mut self) -> Option<String> {
        (self.peek2() == (Lexeme::Token, Lexeme::Colon)).then(|| {
            let node = self.accept().to_string();
            self.accept();
            node
        })
    }
}

/// A name token, refusing the wildcards rcl does not implement in remap rules either.
fn name_token(lexer: &mut Lexer) -> Parsed<()> {
    match lexer.peek() {
        Lexeme::Token => {
            lexer.accept();
            Ok(())
        }
        Lexeme::WildOne | Lexeme::WildMulti => {
            Err("the wildcards '*' and '**' are not implemented (nor are they in rcl)".into())
        }
        Lexeme::Backreference => {
            Err("backreferences are not implemented (nor are they in rcl)".into())
        }
        _ => Err(lexer.unexpected("a name")),
    }
}

/// A remap rule as `_rcl_parse_remap_rule` reads it.
fn parse_remap(rule: &str) -> Parsed<Remap> {
    let mut lexer = Lexer::new(rule);
    let node = lexer.node_prefix();
    let (kind, from, to) = match lexer.peek() {
        Lexeme::Node => {
            lexer.accept();
            lexer.expect(Lexeme::Separator, "':='")?;
            let name = lexer.expect(
                Lexeme::Token,
                "a node name (letters, digits and single underscores)",
            )?;
            (RemapKind::NodeName, "__node".to_string(), name.to_string())
        }
        Lexeme::Ns => {
            lexer.accept();
            lexer.expect(Lexeme::Separator, "':='")?;
            let start = lexer.at;
            lexer.expect(Lexeme::ForwardSlash, "a fully qualified namespace (/name)")?;
            while lexer.peek() == Lexeme::Token {
                lexer.accept();
                if lexer.peek() != Lexeme::ForwardSlash {
                    break;
                }
                lexer.accept();
            }
            (
                RemapKind::Namespace,
                "__ns".to_string(),
                rule[start..lexer.at].to_string(),
            )
        }
        _ => {
            let kind = match lexer.peek() {
                Lexeme::UrlTopic => RemapKind::Topic,
                Lexeme::UrlService => RemapKind::Service,
                _ => RemapKind::Name,
            };
            if kind != RemapKind::Name {
                lexer.accept();
            }
            // The match: [~/ or /] token (/ token)* up to ':='.
            let start = lexer.at;
            if matches!(lexer.peek(), Lexeme::TildeSlash | Lexeme::ForwardSlash) {
                lexer.accept();
            }
            name_token(&mut lexer)?;
            while lexer.peek() != Lexeme::Separator {
                lexer.expect(Lexeme::ForwardSlash, "'/' or ':='")?;
                name_token(&mut lexer)?;
            }
            let from = rule[start..lexer.at].to_string();
            lexer.accept();
            // The replacement: [~/ or /] token (/ token)* to the end.
            let start = lexer.at;
            if matches!(lexer.peek(), Lexeme::TildeSlash | Lexeme::ForwardSlash) {
                lexer.accept();
            }
            name_token(&mut lexer)?;
            while lexer.peek() != Lexeme::Eof {
                lexer.expect(Lexeme::ForwardSlash, "'/'")?;
                name_token(&mut lexer)?;
            }
            (kind, from, rule[start..lexer.at].to_string())
        }
    };
    if lexer.peek() != Lexeme::Eof {
        return Err(format!("unexpected '{}' after the rule", lexer.rest()));
    }
    Ok(Remap {
        node,
        kind,
        from,
        to,
    })
}

/// A parameter assignment as `_rcl_parse_param_rule` reads it: `[node:]name:=value`, the name
/// tokens and slashes joined by dots, the value the rest (not empty).
fn parse_param_rule(rule: &str) -> Parsed<(Option<String>, String, &str)> {
    let mut lexer = Lexer::new(rule);
    let node = lexer.node_prefix();
    let start = lexer.at;
    loop {
        match lexer.peek() {
            Lexeme::Token | Lexeme::ForwardSlash => {}
            Lexeme::WildOne | Lexeme::WildMulti => {
                return Err("wildcards in parameter names are not implemented (nor in rcl)".into());
            }
            _ => return Err(lexer.unexpected("a parameter name")),
        }
        while matches!(lexer.peek(), Lexeme::Token | Lexeme::ForwardSlash) {
            lexer.accept();
        }
        if lexer.peek() == Lexeme::Separator {
            break;
        }
        lexer.expect(Lexeme::Dot, "'.' or ':='")?;
    }
    let name = rule[start..lexer.at].to_string();
    lexer.accept();
    let value = lexer.rest();
    if value.is_empty() {
        return Err("no value after ':='".into());
    }
    Ok((node, name, value))
}

/// A `--log-level` operand as `_rcl_parse_log_level` reads it: `level`, or `logger:=level`
/// where the logger name is anything up to the first `:=`.
fn parse_log_level(rule: &str) -> Parsed<(Option<String>, Severity)> {
    let level = |text: &str| {
        Severity::parse(text).ok_or_else(|| {
            format!(
                "'{text}' is not a log level (debug, info, warn, error, fatal or unset, any case)"
            )
        })
    };
    let mut lexer = Lexer::new(rule);
    while !matches!(lexer.peek(), Lexeme::Separator | Lexeme::Eof) {
        lexer.accept();
    }
    if lexer.peek() == Lexeme::Eof {
        return Ok((None, level(rule)?));
    }
    let name = &rule[..lexer.at];
    if name.is_empty() {
        return Err("the logger name before ':=' is empty".into());
    }
    lexer.accept();
    let text = lexer.expect(Lexeme::Token, "a log level")?;
    if lexer.peek() != Lexeme::Eof {
        return Err(format!("unexpected '{}' after the level", lexer.rest()));
    }
    Ok((Some(name.to_string()), level(text)?))
}

/// A parameter value as rcl reads one: YAML.
pub fn parse_value(text: &str) -> Result<Param> {
    let docs = YamlLoader::load_from_str(text)
        .map_err(|e| anyhow::anyhow!("'{text}' is not a YAML value: {e}"))?;
    match docs.as_slice() {
        [] => Ok(Param::String(String::new())),
        [value] => from_yaml(value),
        _ => bail!("'{text}' holds several YAML documents"),
    }
}

fn from_yaml(value: &Yaml) -> Result<Param> {
    let scalar = |v: &Yaml| -> Result<Param> {
        Ok(match v {
            Yaml::Boolean(b) => Param::Bool(*b),
            Yaml::Integer(i) => Param::Integer(*i),
            Yaml::Real(r) => Param::Double(
                r.parse()
                    .with_context(|| format!("'{r}' is not a number"))?,
            ),
            Yaml::String(s) => Param::String(s.clone()),
            other => bail!("{other:?} is not a parameter value"),
        })
    };
    let Yaml::Array(items) = value else {
        return scalar(value);
    };
    let items: Vec<Param> = items.iter().map(scalar).collect::<Result<_>>()?;
    let all = |f: fn(&Param) -> bool| items.iter().all(f);
    Ok(if all(|p| matches!(p, Param::Bool(_))) {
        Param::BoolArray(
            items
                .into_iter()
                .map(|p| matches!(p, Param::Bool(true)))
                .collect(),
        )
    } else if all(|p| matches!(p, Param::Integer(_))) {
        Param::IntegerArray(
            items
                .into_iter()
                .map(|p| {
                    if let Param::Integer(i) = p {
                        i
                    } else {
                        unreachable!()
                    }
                })
                .collect(),
        )
    } else if all(|p| matches!(p, Param::Integer(_) | Param::Double(_))) {
        let double = |p: Param| match p {
            Param::Integer(i) => i as f64,
            Param::Double(d) => d,
            _ => unreachable!(),
        };
        Param::DoubleArray(items.into_iter().map(double).collect())
    } else if all(|p| matches!(p, Param::String(_))) {
        Param::StringArray(
            items
                .into_iter()
                .map(|p| {
                    if let Param::String(s) = p {
                        s
                    } else {
                        unreachable!()
                    }
                })
                .collect(),
        )
    } else {
        bail!("an array's items must all be of one type")
    })
}

/// The parameters a ROS 2 parameters file gives the node `fully_qualified` (`/ns/name`), in
/// file order.
fn params_file(text: &str, fully_qualified: &str) -> Result<Vec<(String, Param)>> {
    let docs = YamlLoader::load_from_str(text).map_err(|e| anyhow::anyhow!("not YAML: {e}"))?;
    let Some(Yaml::Hash(nodes)) = docs.first() else {
        bail!("expected a mapping of node names")
    };
    let mut out = Vec::new();
    for (node, body) in nodes {
        let node = node.as_str().context("node names must be strings")?;
        let Yaml::Hash(body) = body else {
            bail!("{node}: expected ros__parameters")
        };
        let params = body
            .get(&Yaml::String("ros__parameters".into()))
            .with_context(|| format!("{node}: no ros__parameters"))?;
        if node_matches(node, fully_qualified) {
            flatten(params, "", &mut out).with_context(|| node.to_string())?;
        }
    }
    Ok(out)
}

fn flatten(value: &Yaml, prefix: &str, out: &mut Vec<(String, Param)>) -> Result<()> {
    match value {
        Yaml::Hash(map) => {
            for (key, value) in map {
                let key = key.as_str().context("parameter names must be strings")?;
                let name = if prefix.is_empty() {
                    key.to_string()
                } else {
                    format!("{prefix}.{key}")
                };
                flatten(value, &name, out)?;
            }
            Ok(())
        }
        value => {
            out.push((
                prefix.to_string(),
                from_yaml(value).with_context(|| format!("parameter {prefix}"))?,
            ));
            Ok(())
        }
    }
}

/// rcl's node-name patterns: `/`-separated tokens, `*` one token, `**` any number; a key
/// without a leading `/` is taken from the root.
fn node_matches(pattern: &str, fully_qualified: &str) -> bool {
    fn tokens(s: &str) -> Vec<&str> {
        s.split('/').filter(|t| !t.is_empty()).collect()
    }
    fn matches(pattern: &[&str], name: &[&str]) -> bool {
        match (pattern.first(), name.first()) {
            (None, None) => true,
            (Some(&"**"), _) => {
                matches(&pattern[1..], name) || (!name.is_empty() && matches(pattern, &name[1..]))
            }
            (Some(&p), Some(&n)) if p == "*" || p == n => matches(&pattern[1..], &name[1..]),
            _ => false,
        }
    }
    matches(&tokens(pattern), &tokens(fully_qualified))
}

/// An optional setting as a parameter: "" while it is not given, so that the node still
/// declares it (and `ros2 param list` shows it).
pub mod empty_is_none {
    use serde::{Deserialize, Deserializer, Serialize, Serializer, de::DeserializeOwned};

    pub fn serialize<T: Serialize, S: Serializer>(
        value: &Option<T>,
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        match value {
            Some(value) => value.serialize(serializer),
            None => serializer.serialize_str(""),
        }
    }

    pub fn deserialize<'de, T: DeserializeOwned, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<Option<T>, D::Error> {
        let value = toml::Value::deserialize(deserializer)?;
        if value.as_str() == Some("") {
            return Ok(None);
        }
        value.try_into().map(Some).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(args: &[&str]) -> Vec<String> {
        args.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_ros_section_is_split_off_and_ends_at_a_lone_dash_dash() {
        let (own, ros) = split(&strings(&[
            "--config",
            "a.toml",
            "--ros-args",
            "-p",
            "seed:=3",
            "--",
            "--json",
            "--ros-args",
            "-r",
            "__ns:=/x",
        ]));
        assert_eq!(own, strings(&["--config", "a.toml", "--json"]));
        assert_eq!(ros, strings(&["-p", "seed:=3", "-r", "__ns:=/x"]));
    }

    #[test]
    fn values_are_typed_as_yaml() {
        assert_eq!(parse_value("3").unwrap(), Param::Integer(3));
        assert_eq!(parse_value("0.5").unwrap(), Param::Double(0.5));
        assert_eq!(parse_value("true").unwrap(), Param::Bool(true));
        assert_eq!(
            parse_value("Hopper-v5").unwrap(),
            Param::String("Hopper-v5".into())
        );
        assert_eq!(parse_value("'3'").unwrap(), Param::String("3".into()));
        assert_eq!(
            parse_value("[256, 256]").unwrap(),
            Param::IntegerArray(vec![256, 256])
        );
        assert_eq!(
            parse_value("[1, 2.5]").unwrap(),
            Param::DoubleArray(vec![1.0, 2.5])
        );
        assert_eq!(
            parse_value("[a, b]").unwrap(),
            Param::StringArray(vec!["a".into(), "b".into()])
        );
        assert!(parse_value("[1, a]").is_err());
    }

    #[test]
    fn parameters_from_files_and_assignments_apply_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("params.yaml");
        std::fs::write(
            &file,
            "/**:\n  ros__parameters:\n    seed: 1\n    gamma: 0.98\n/dac/dac_learner:\n  ros__parameters:\n    task: Hopper-v5\n    hidden: [64, 64]\n    nested:\n      key: true\n/dac/dac_sim:\n  ros__parameters:\n    task: Ant-v5\n",
        )
        .unwrap();
        let args = RosArgs::parse(&strings(&[
            "-p",
            "seed:=0",
            "--params-file",
            file.to_str().unwrap(),
            "-p",
            "dac_learner:seed:=7",
            "-p",
            "dac_sim:seed:=9",
        ]))
        .unwrap();
        let params = args.parameters("dac_learner", "/dac").unwrap();
        assert_eq!(
            params,
            vec![
                ("seed".into(), Param::Integer(7)),
                ("gamma".into(), Param::Double(0.98)),
                ("task".into(), Param::String("Hopper-v5".into())),
                ("hidden".into(), Param::IntegerArray(vec![64, 64])),
                ("nested.key".into(), Param::Bool(true)),
            ]
        );
        let sim = args.parameters("dac_sim", "/dac").unwrap();
        assert_eq!(
            sim.iter().find(|(k, _)| k == "task").unwrap().1,
            Param::String("Ant-v5".into())
        );
        assert_eq!(
            sim.iter().find(|(k, _)| k == "seed").unwrap().1,
            Param::Integer(9)
        );
    }

    #[test]
    fn node_patterns_follow_rcl() {
        assert!(node_matches("/**", "/dac/dac_learner"));
        assert!(node_matches("/**/dac_learner", "/dac/dac_learner"));
        assert!(node_matches("/**/dac_learner", "/dac_learner"));
        assert!(node_matches("/*/dac_learner", "/dac/dac_learner"));
        assert!(!node_matches("/*/dac_learner", "/a/b/dac_learner"));
        assert!(node_matches("dac_learner", "/dac_learner"));
        assert!(!node_matches("/dac/dac_sim", "/dac/dac_learner"));
    }

    #[test]
    fn bad_input_is_a_clear_error() {
        let err = |args: &[&str]| RosArgs::parse(&strings(args)).unwrap_err().to_string();
        assert_eq!(
            err(&["-p"]),
            "--ros-args: -p needs a parameter assignment ([node:]name:=value)"
        );
        assert_eq!(
            err(&["-p", "seed"]),
            "--ros-args: -p 'seed': expected '.' or ':=' at the end"
        );
        assert_eq!(
            err(&["-p", "seed:="]),
            "--ros-args: -p 'seed:=': no value after ':='"
        );
        assert!(err(&["-p", "seed:=[1, a]"]).starts_with("--ros-args: -p 'seed:=[1, a]'"));
        assert!(err(&["--bogus"]).contains("unknown argument '--bogus'"));
        let missing = RosArgs::parse(&strings(&["--params-file", "/nonexistent/p.yaml"])).unwrap();
        assert!(
            missing
                .parameters("n", "/")
                .unwrap_err()
                .to_string()
                .contains("cannot read parameters file")
        );
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.yaml");
        std::fs::write(&bad, "/**:\n  not_params: 1\n").unwrap();
        let args = RosArgs::parse(&strings(&["--params-file", bad.to_str().unwrap()])).unwrap();
        assert!(
            format!("{:#}", args.parameters("n", "/").unwrap_err()).contains("no ros__parameters")
        );
    }

    /// Parses one `--ros-args` section given as rcl's tests give argv (`process_name
    /// --ros-args ...`): the whole command line goes through [`split`] first.
    fn ros(argv: &[&str]) -> Result<RosArgs> {
        let (_, ros) = split(&strings(argv));
        RosArgs::parse(&ros)
    }

    // rcl/test/rcl/test_arguments.cpp, check_known_vs_unknown_args: the arguments rcl knows
    // parse; those it leaves unparsed are errors here, as rclcpp makes them
    // (UnknownROSArgsError).
    #[test]
    fn rcl_known_and_unknown_arguments() {
        let known: &[&[&str]] = &[
            &["-r", "__node:=node_name"],
            &["-r", "old_name:__node:=node_name"],
            &["-r", "old_name:__node:=nodename123"],
            &["-r", "__node:=nodename123"],
            &["-r", "__ns:=/foo/bar"],
            &["-r", "__ns:=/"],
            &["-r", "_:=kq"],
            &["-r", "nodename:__ns:=/foobar"],
            &["-r", "foo:=bar"],
            &["-r", "~/foo:=~/bar"],
            &["-r", "/foo/bar:=bar"],
            &["-r", "foo:=/bar"],
            &["-r", "/foo123:=/bar123"],
            &["-r", "node:/foo123:=/bar123"],
            &["-r", "rostopic:=/foo/bar"],
            &["-r", "rosservice:=baz"],
            &["-r", "rostopic://rostopic:=rosservice"],
            &["-r", "rostopic:///rosservice:=rostopic"],
            &["-r", "rostopic:///foo/bar:=baz"],
            &["-p", "foo:=bar"],
            &["-p", "qos_overrides./foo/bar.publisher.history:=keep_last"],
            &["-p", "foo.bar:=bar"],
            &["-p", "node:foo:=bar"],
            &["-p", "fizz123:=buzz456"],
            &["--params-file", "test_parameters.1.yaml"],
            &["--log-config-file", "file.config"],
            &["--log-level", "UNSET"],
            &["--log-level", "DEBUG"],
            &["--log-level", "INFO"],
            &["--log-level", "WARN"],
            &["--log-level", "ERROR"],
            &["--log-level", "FATAL"],
            &["--log-level", "debug"],
            &["--log-level", "Info"],
            &["--log-file-name", "filename"],
            &["--enable-rosout-logs"],
            &["--disable-rosout-logs"],
            &["--enable-stdout-logs"],
            &["--disable-stdout-logs"],
            &["--enable-external-lib-logs"],
            &["--disable-external-lib-logs"],
        ];
        let unknown: &[&[&str]] = &[
            &["--custom-ros-arg"],
            &["__node:=node_name"],
            &["old_name:__node:=node_name"],
            &["/foo/bar:=bar"],
            &["foo:=/bar"],
            &["file_name.yaml"],
            &["--log", "foo"],
            &["--loglevel", "foo"],
            &["--logfile-name", "filename"],
            &["--log-filename", "filename"],
            &["stdout-logs"],
            &["external-lib-logs"],
        ];
        for args in known {
            let argv = [&["process_name", "--ros-args"], *args].concat();
            assert!(
                ros(&argv).is_ok(),
                "{args:?}: {:#}",
                ros(&argv).unwrap_err()
            );
        }
        for args in unknown {
            let argv = [&["process_name", "--ros-args"], *args].concat();
            let error = ros(&argv).unwrap_err().to_string();
            assert!(error.contains("unknown argument"), "{args:?}: {error}");
        }
    }

    // test_arguments.cpp, check_valid_vs_invalid_args (`--custom-ros-arg`, valid to rcl but
    // unknown, is refused above), and test_log_level.cpp, error_log_level.
    #[test]
    fn rcl_valid_and_invalid_arguments() {
        let valid = [
            "process_name",
            "--ros-args",
            "-p",
            "foo:=bar",
            "-r",
            "__node:=node_name",
            "--params-file",
            "test_parameters.1.yaml",
            "--log-level",
            "INFO",
            "--log-config-file",
            "file.config",
            "--log-file-name",
            "filename",
        ];
        ros(&valid).unwrap();
        let invalid: &[&[&str]] = &[
            &["-r"],
            &["--remap"],
            &["-r", ":"],
            &["-r", "1"],
            &["-r", "~"],
            &["-r", ":="],
            &["-r", "foo:="],
            &["-r", ":=bar"],
            &["-r", "::="],
            &["-r", "1:="],
            &["-r", "~:="],
            &["-r", "__node:="],
            &["-r", "__node:=/foo/bar"],
            &["-r", "__ns:="],
            &["-r", "__ns:=foo"],
            &["-r", ":__node:=nodename"],
            &["-r", "~:__node:=nodename"],
            &["-r", "}foo:=/bar"],
            &["-r", "f oo:=/bar"],
            &["-r", "foo:=/b ar"],
            &["-r", "f{oo:=/bar"],
            &["-r", "foo:=/b}ar"],
            &["-r", "rostopic://:=rosservice"],
            &["-r", "rostopic::=rosservice"],
            &["-p"],
            &["-p", ":="],
            &["-p", "foo:="],
            &["-p", ":=bar"],
            &["-p", ":"],
            &["-p", "1"],
            &["-p", "~"],
            &["-p", "::="],
            &["-p", "1:="],
            &["-p", "~:="],
            &["-p", "__node:="],
            &["-p", "__node:=/foo/bar"],
            &["-p", "__ns:=foo"],
            &["-p", ":__node:=nodename"],
            &["-p", "~:__node:=nodename"],
            &["-p", "}foo:=/bar"],
            &["--param", "}foo:=/bar"],
            &["-p", "f oo:=/bar"],
            &["--param", "f oo:=/bar"],
            &["-e"],
            &["--enclave"],
            &["--params-file"],
            &["--log-config-file"],
            &["--log-level"],
            &["--log-level", "foo"],
            &["--log-file-name"],
            // test_log_level.cpp, error_log_level.
            &["--log-level", ":=debug"],
            &["--log-level", "debug,"],
            &["--log-level", "rcl:=debug,"],
            &["--log-level", "rcl:=debug,,"],
            &["--log-level", "rcl:="],
            &["--log-level", "rcl:=,"],
            &["--log-level", ":"],
            &["--log-level", ":="],
            &["--log-level", "rcl:"],
            &["--log-level", "rcl="],
            &["--log-level", "rcl=debug"],
            &["--log-level", "rcl:=:="],
            &["--log-level", "rcl=debug,"],
            &["--log-level", "rcl:,"],
        ];
        for args in invalid {
            let argv = [&["process_name", "--ros-args"], *args].concat();
            let error = ros(&argv).map(|_| ()).unwrap_err().to_string();
            assert!(error.starts_with("--ros-args: "), "{args:?}: {error}");
            assert!(!error.contains("unknown argument"), "{args:?}: {error}");
        }
    }

    // test_arguments.cpp: where the ROS sections end, which arguments stay the program's
    // (test_zero_ros_args_w_trailing_dashes, test_one_remap_two_ros_args,
    // test_one_remap_w_two_trailing_dashes, test_remove_ros_args, test_copy_no_ros_args,
    // test_remove_ros_args_if_ros_only), and rules outside `-r`/`-p` being refused
    // (test_mix_valid_invalid_rules, test_param_argument_zero: rcl leaves them unparsed).
    #[test]
    fn rcl_ros_sections_and_remaining_arguments() {
        let cases: &[(&[&str], &[&str], &[&str])] = &[
            (
                &["process_name", "--ros-args", "--"],
                &["process_name"],
                &[],
            ),
            (
                &[
                    "process_name",
                    "--ros-args",
                    "--ros-args",
                    "-r",
                    "/foo/bar:=/fiz/buz",
                ],
                &["process_name"],
                &["-r", "/foo/bar:=/fiz/buz"],
            ),
            (
                &[
                    "process_name",
                    "--ros-args",
                    "-r",
                    "/foo/bar:=/fiz/buz",
                    "--",
                    "--",
                ],
                &["process_name", "--"],
                &["-r", "/foo/bar:=/fiz/buz"],
            ),
            (
                &[
                    "process_name",
                    "-d",
                    "--ros-args",
                    "-r",
                    "__ns:=/foo/bar",
                    "-r",
                    "__ns:=/fiz/buz",
                    "--",
                    "--foo=bar",
                    "--baz",
                    "--ros-args",
                    "--ros-args",
                    "-p",
                    "bar:=baz",
                    "--",
                    "--",
                    "arg",
                ],
                &["process_name", "-d", "--foo=bar", "--baz", "--", "arg"],
                &[
                    "-r",
                    "__ns:=/foo/bar",
                    "-r",
                    "__ns:=/fiz/buz",
                    "-p",
                    "bar:=baz",
                ],
            ),
            (
                &["process_name", "--ros-args", "--", "arg", "--ros-args"],
                &["process_name", "arg"],
                &[],
            ),
            (
                &["--ros-args", "--disable-rosout-logs"],
                &[],
                &["--disable-rosout-logs"],
            ),
        ];
        for (argv, own, ros_part) in cases {
            assert_eq!(
                split(&strings(argv)),
                (strings(own), strings(ros_part)),
                "{argv:?}"
            );
            ros(argv).unwrap();
        }
        assert!(
            ros(&[
                "p",
                "--ros-args",
                "-r",
                "/foo/bar:=/fiz/buz",
                "--remap",
                "foo:=/baz"
            ])
            .is_ok()
        );
        assert!(
            ros(&[
                "p",
                "--ros-args",
                "-r",
                "__ns:=/foo/bar",
                "-r",
                "__ns:=/fiz/buz"
            ])
            .is_ok()
        );
        for argv in [
            &[
                "process_name",
                "--ros-args",
                "/foo/bar:=",
                "-r",
                "bar:=/fiz/buz",
                "}bar:=fiz",
                "--",
                "arg",
            ][..],
            &[
                "process_name",
                "--ros-args",
                "-r",
                "__ns:=/namespace",
                "random:=arg",
            ][..],
        ] {
            assert!(
                ros(argv)
                    .unwrap_err()
                    .to_string()
                    .contains("unknown argument"),
                "{argv:?}"
            );
        }
    }

    /// What a remap query asks: a node's namespace or name (of the node named so before
    /// remapping), or a topic's or service's name (of the node `node` in `namespace`).
    enum Query<'a> {
        Namespace(&'a str),
        NodeName(&'a str),
        Topic(&'a str, &'a str, &'a str),
        Service(&'a str, &'a str, &'a str),
    }

    /// Runs remap queries; `None` expects the name left as it was.
    fn check_remaps(rules: &[&str], queries: &[(Query, Option<&str>)]) {
        let mut argv = vec!["process_name", "--ros-args"];
        for rule in rules {
            argv.extend(["-r", rule]);
        }
        let args = ros(&argv).unwrap();
        for (query, expected) in queries {
            let (asked, got, unchanged) = match *query {
                Query::Namespace(node) => (
                    format!("namespace of {node}"),
                    args.node_identity(node, "/default").1,
                    "/default".to_string(),
                ),
                Query::NodeName(node) => (
                    format!("name of {node}"),
                    args.node_identity(node, "/default").0,
                    node.to_string(),
                ),
                Query::Topic(name, node, ns) => (
                    format!("topic {name} of {ns} {node}"),
                    args.remap_topic(node, ns, name),
                    expand_name(name, node, ns),
                ),
                Query::Service(name, node, ns) => (
                    format!("service {name} of {ns} {node}"),
                    args.remap_service(node, ns, name),
                    expand_name(name, node, ns),
                ),
            };
            let expected = expected.map_or(unchanged, str::to_string);
            assert_eq!(got, expected, "rules {rules:?}: {asked}");
        }
    }

    // rcl/test/rcl/test_remap.cpp (every test but the local-before-global ones and those of
    // rcl's C API: the nodes here have the process's arguments only).
    #[test]
    fn rcl_remap_vectors() {
        use Query::*;
        check_remaps(
            &["__ns:=/foo/bar"],
            &[(Namespace("NodeName"), Some("/foo/bar"))],
        );
        check_remaps(
            &[
                "Node1:__ns:=/foo/bar",
                "Node2:__ns:=/this_one",
                "Node3:__ns:=/bar/foo",
            ],
            &[
                (Namespace("Node1"), Some("/foo/bar")),
                (Namespace("Node2"), Some("/this_one")),
                (Namespace("Node3"), Some("/bar/foo")),
            ],
        );
        check_remaps(
            &[],
            &[(Namespace("NodeName"), None), (NodeName("NodeName"), None)],
        );
        check_remaps(
            &["/foobar:=/foo/bar", "__ns:=/namespace", "__node:=new_name"],
            &[(Namespace("NodeName"), Some("/namespace"))],
        );
        check_remaps(
            &["/bar/foo:=/foo/bar"],
            &[
                (Topic("/bar/foo", "NodeName", "/"), Some("/foo/bar")),
                (Topic("/foo/bar", "NodeName", "/"), None),
                (Service("/bar/foo", "NodeName", "/"), Some("/foo/bar")),
                (Service("/foobar", "NodeName", "/"), None),
            ],
        );
        check_remaps(
            &["foo:=bar"],
            &[
                (Topic("/ns/foo", "NodeName", "/ns"), Some("/ns/bar")),
                (Service("/ns/foo", "NodeName", "/ns"), Some("/ns/bar")),
            ],
        );
        check_remaps(
            &[
                "Node1:/foo:=/foo/bar",
                "Node2:/foo:=/this_one",
                "Node3:/foo:=/bar/foo",
            ],
            &[
                (Topic("/foo", "Node1", "/"), Some("/foo/bar")),
                (Topic("/foo", "Node2", "/"), Some("/this_one")),
                (Topic("/foo", "Node3", "/"), Some("/bar/foo")),
                (Service("/foo", "Node1", "/"), Some("/foo/bar")),
                (Service("/foo", "Node2", "/"), Some("/this_one")),
                (Service("/foo", "Node3", "/"), Some("/bar/foo")),
            ],
        );
        check_remaps(
            &[],
            &[
                (Topic("/bar/foo", "NodeName", "/"), None),
                (Service("/bar/foo", "NodeName", "/"), None),
            ],
        );
        check_remaps(
            &[
                "__ns:=/namespace",
                "__node:=remap_name",
                "/foobar:=/foo/bar",
            ],
            &[
                (Topic("/foobar", "NodeName", "/"), Some("/foo/bar")),
                (Service("/foobar", "NodeName", "/"), Some("/foo/bar")),
            ],
        );
        check_remaps(
            &["__node:=globalname"],
            &[(NodeName("NodeName"), Some("globalname"))],
        );
        check_remaps(
            &["__node:=firstname", "__node:=secondname"],
            &[(NodeName("NodeName"), Some("firstname"))],
        );
        check_remaps(
            &["/foobar:=/foo", "__ns:=/namespace", "__node:=remap_name"],
            &[(NodeName("NodeName"), Some("remap_name"))],
        );
        check_remaps(
            &["rosservice://foo:=bar"],
            &[
                (Service("/ns/foo", "NodeName", "/ns"), Some("/ns/bar")),
                (Topic("/ns/foo", "NodeName", "/ns"), None),
            ],
        );
        check_remaps(
            &["rostopic://foo:=bar"],
            &[
                (Topic("/ns/foo", "NodeName", "/ns"), Some("/ns/bar")),
                (Service("/ns/foo", "NodeName", "/ns"), None),
            ],
        );
    }

    // rcl/test/rcl/test_remap_integration.cpp: remap_using_global_rule, remap_relative_topic
    // and remap_using_node_rules (the node's identity first, then its topics and services
    // with the name and namespace it got; the logger name is checked in ros::logging).
    #[test]
    fn rcl_remap_integration_vectors() {
        let args = ros(&[
            "p",
            "--ros-args",
            "-r",
            "__node:=new_name",
            "-r",
            "__ns:=/new_ns",
            "-r",
            "/foo/bar:=/bar/foo",
        ])
        .unwrap();
        let (name, namespace) = args.node_identity("original_name", "/original_ns");
        assert_eq!((name.as_str(), namespace.as_str()), ("new_name", "/new_ns"));
        assert_eq!(args.remap_topic(&name, &namespace, "/foo/bar"), "/bar/foo");
        assert_eq!(
            args.remap_service(&name, &namespace, "/foo/bar"),
            "/bar/foo"
        );

        let args = ros(&["p", "--ros-args", "-r", "/foo/bar:=remap/global"]).unwrap();
        assert_eq!(
            args.remap_topic("original_name", "/foo", "bar"),
            "/foo/remap/global"
        );
        assert_eq!(
            args.remap_service("original_name", "/foo", "bar"),
            "/foo/remap/global"
        );

        let args = ros(&["p", "--ros-args", "-r", "original_name:__ns:=/new_ns"]).unwrap();
        assert_eq!(args.node_identity("original_name", "/").1, "/new_ns");
        assert_eq!(args.node_identity("other_name", "/").1, "/");
    }

    #[test]
    fn remaps_match_fully_qualified_names_first_rule_wins_and_rules_do_not_chain() {
        use Query::*;
        let learner = |name| Topic(name, "dac_learner", "/dac");
        check_remaps(
            &["/dac/observation:=/x", "observation:=/y"],
            &[
                (learner("observation"), Some("/x")),
                (learner("/dac/observation"), Some("/x")),
            ],
        );
        check_remaps(
            &["a:=b", "b:=c"],
            &[
                (learner("a"), Some("/dac/b")),
                (learner("b"), Some("/dac/c")),
                (learner("c"), None),
            ],
        );
        check_remaps(
            &["~/foo:=~/bar", "/dac/dac_learner:=/me"],
            &[
                (learner("~/foo"), Some("/dac/dac_learner/bar")),
                (learner("~"), Some("/me")),
                (
                    learner("/dac/dac_learner/foo"),
                    Some("/dac/dac_learner/bar"),
                ),
            ],
        );
        check_remaps(
            &["other_node:reward:=/nope", "dac_learner:action:=/cmd"],
            &[
                (learner("reward"), None),
                (learner("action"), Some("/cmd")),
                (Topic("reward", "other_node", "/dac"), Some("/nope")),
            ],
        );
        check_remaps(&["/observation:=/x"], &[(learner("observation"), None)]);
        // Topic rules name the node as it is called after the `__node` rules; `__ns` and
        // `__node` rules, as it was called before.
        let args = ros(&[
            "p",
            "--ros-args",
            "-r",
            "__node:=learner_2",
            "-r",
            "__ns:=/robot",
            "-r",
            "learner_2:observation:=/sensors/obs",
            "-r",
            "learner_2:__ns:=/nope",
            "-r",
            "dac_learner:reward:=/nope",
        ])
        .unwrap();
        let (name, namespace) = args.node_identity("dac_learner", "/dac");
        assert_eq!((name.as_str(), namespace.as_str()), ("learner_2", "/robot"));
        assert_eq!(
            args.remap_topic(&name, &namespace, "observation"),
            "/sensors/obs"
        );
        assert_eq!(
            args.remap_topic(&name, &namespace, "reward"),
            "/robot/reward"
        );
        // The first `__ns` and `__node` rules win too, a node's own or one for all.
        let args = ros(&[
            "p",
            "--ros-args",
            "-r",
            "dac_sim:__ns:=/sims",
            "-r",
            "__ns:=/all",
            "-r",
            "dac_learner:__ns:=/late",
        ])
        .unwrap();
        assert_eq!(args.node_identity("dac_sim", "/dac").1, "/sims");
        assert_eq!(args.node_identity("dac_learner", "/dac").1, "/all");
    }

    #[test]
    fn remap_rules_say_what_is_wrong() {
        let error = |rule: &str| {
            ros(&["p", "--ros-args", "-r", rule])
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            error("a=b"),
            "--ros-args: -r 'a=b': expected '/' or ':=' at '=b'"
        );
        assert_eq!(
            error("__ns:=robot"),
            "--ros-args: -r '__ns:=robot': expected a fully qualified namespace (/name) at 'robot'"
        );
        assert_eq!(
            error("foo:="),
            "--ros-args: -r 'foo:=': expected a name at the end"
        );
        assert!(error("/foo/*:=/bar").contains("wildcards '*' and '**' are not implemented"));
        assert!(error("/foo/**:=/bar").contains("wildcards '*' and '**' are not implemented"));
        assert!(error("/foo/bar:=/x/\\1").contains("backreferences are not implemented"));
        assert!(error("__ns:=/a//b").contains("unexpected '/b' after the rule"));
        assert!(error("__node:=a-b").contains("unexpected '-b' after the rule"));
        assert_eq!(
            error("~:=/me"),
            "--ros-args: -r '~:=/me': expected a name at '~:=/me'"
        );
    }

    // rcl/test/rcl/test_arguments.cpp, test_param_overrides and test_param_argument_multiple
    // (with rcl's test_parameters.1.yaml and .2.yaml): assignments for every node and for one
    // node, files in order, later values winning.
    #[test]
    fn rcl_parameter_vectors() {
        let dir = tempfile::tempdir().unwrap();
        let (one, two) = (
            dir.path().join("test_parameters.1.yaml"),
            dir.path().join("test_parameters.2.yaml"),
        );
        std::fs::write(&one, "some_node:\n  ros__parameters:\n    int_param: 1\n    param_group:\n      string_param: foo\n").unwrap();
        std::fs::write(&two, "some_node:\n  ros__parameters:\n    int_param: 3\nanother_node:\n  ros__parameters:\n    double_param: 1.0\n    param_group:\n      bool_array_param: [true, false, false]\n").unwrap();
        let (one, two) = (one.to_str().unwrap(), two.to_str().unwrap());
        let get = |params: &[(String, Param)], key: &str| {
            params
                .iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| v.clone())
        };

        let args = ros(&[
            "p",
            "--ros-args",
            "--params-file",
            one,
            "--param",
            "string_param:=bar",
            "-p",
            "some.bool_param:=false",
            "-p",
            "some_node:int_param:=4",
        ])
        .unwrap();
        let some_node = args.parameters("some_node", "/").unwrap();
        assert_eq!(
            get(&some_node, "string_param"),
            Some(Param::String("bar".into()))
        );
        assert_eq!(get(&some_node, "some.bool_param"), Some(Param::Bool(false)));
        assert_eq!(get(&some_node, "int_param"), Some(Param::Integer(4)));
        assert_eq!(
            get(&some_node, "param_group.string_param"),
            Some(Param::String("foo".into()))
        );
        let other = args.parameters("other_node", "/").unwrap();
        assert_eq!(get(&other, "int_param"), None);
        assert_eq!(
            get(&other, "string_param"),
            Some(Param::String("bar".into()))
        );

        let args = ros(&[
            "p",
            "--ros-args",
            "--params-file",
            one,
            "-r",
            "__ns:=/namespace",
            "--params-file",
            two,
        ])
        .unwrap();
        let some_node = args.parameters("some_node", "/").unwrap();
        assert_eq!(get(&some_node, "int_param"), Some(Param::Integer(3)));
        assert_eq!(
            get(&some_node, "param_group.string_param"),
            Some(Param::String("foo".into()))
        );
        let another = args.parameters("another_node", "/").unwrap();
        assert_eq!(get(&another, "double_param"), Some(Param::Double(1.0)));
        assert_eq!(
            get(&another, "param_group.bool_array_param"),
            Some(Param::BoolArray(vec![true, false, false]))
        );

        // Parameter names as rcl's grammar takes them: tokens and slashes joined by dots.
        let args = ros(&[
            "p",
            "--ros-args",
            "-p",
            "qos_overrides./foo/bar.publisher.history:=keep_last",
            "-p",
            "node:foo:=bar",
            "-p",
            "v:=a:=b",
        ])
        .unwrap();
        let node = args.parameters("node", "/").unwrap();
        assert_eq!(
            get(&node, "qos_overrides./foo/bar.publisher.history"),
            Some(Param::String("keep_last".into()))
        );
        assert_eq!(get(&node, "foo"), Some(Param::String("bar".into())));
        assert_eq!(get(&node, "v"), Some(Param::String("a:=b".into())));
    }

    // rcl/test/rcl/test_log_level.cpp: the default level and the loggers' levels, the last
    // one given winning for each.
    #[test]
    fn rcl_log_level_vectors() {
        let levels = |args: &[&str]| {
            let argv = [&["process_name", "--ros-args"], args].concat();
            let parsed = ros(&argv).unwrap();
            (parsed.default_level, parsed.logger_levels.clone())
        };
        let named = |pairs: &[(&str, Severity)]| {
            pairs
                .iter()
                .map(|&(n, l)| (n.to_string(), l))
                .collect::<Vec<_>>()
        };
        use Severity::*;
        assert_eq!(levels(&[]), (None, vec![]));
        assert_eq!(levels(&["--log-level", "debug"]), (Some(Debug), vec![]));
        assert_eq!(
            levels(&["--log-level", "rcl:=debug"]),
            (None, named(&[("rcl", Debug)]))
        );
        assert_eq!(
            levels(&["--log-level", "rcl:=info"]),
            (None, named(&[("rcl", Info)]))
        );
        assert_eq!(
            levels(&["--log-level", "debug", "--log-level", "rcl:=debug"]),
            (Some(Debug), named(&[("rcl", Debug)]))
        );
        assert_eq!(
            levels(&["--log-level", "rcl:=debug", "--log-level", "debug"]),
            (Some(Debug), named(&[("rcl", Debug)]))
        );
        assert_eq!(
            levels(&[
                "--log-level",
                "debug",
                "--log-level",
                "info",
                "--log-level",
                "rcl:=debug",
                "--log-level",
                "rcl:=info"
            ]),
            (Some(Info), named(&[("rcl", Info)]))
        );
        assert_eq!(
            levels(&[
                "--log-level",
                "debug",
                "--log-level",
                "rcl:=debug",
                "--log-level",
                "test:=info"
            ]),
            (Some(Debug), named(&[("rcl", Debug), ("test", Info)]))
        );
        assert_eq!(
            levels(&["--log-level", "test.abc:=info"]),
            (None, named(&[("test.abc", Info)]))
        );
        assert_eq!(
            levels(&["--log-level", "rcl:=UNSET"]),
            (None, named(&[("rcl", Unset)]))
        );
    }

    #[test]
    fn log_levels_follow_the_logger_hierarchy() {
        let args = ros(&[
            "p",
            "--ros-args",
            "--log-level",
            "warn",
            "--log-level",
            "dac:=debug",
            "--log-level",
            "dac.dac_sim:=error",
            "--log-level",
            "dac.dac_sim_1:=unset",
        ])
        .unwrap();
        assert_eq!(args.log_level("dac.dac_learner"), Some(Severity::Debug));
        assert_eq!(args.log_level("dac.dac_sim"), Some(Severity::Error));
        assert_eq!(
            args.log_level("dac.dac_sim_1"),
            Some(Severity::Debug),
            "unset: the parent's"
        );
        assert_eq!(args.log_level("dac"), Some(Severity::Debug));
        assert_eq!(
            args.log_level("dacx.node"),
            Some(Severity::Warn),
            "a prefix is not a parent"
        );
        assert_eq!(args.log_level("robot.dac_learner"), Some(Severity::Warn));
        assert_eq!(ros(&["p"]).unwrap().log_level("dac.dac_learner"), None);
        assert_eq!(
            ros(&["p", "--ros-args", "--log-level", "unset"])
                .unwrap()
                .default_log_level(),
            None
        );
    }

    #[test]
    fn logging_flags_and_ignored_flags() {
        let args = ros(&[
            "p",
            "--ros-args",
            "--disable-rosout-logs",
            "--disable-stdout-logs",
            "--enable-stdout-logs",
        ])
        .unwrap();
        assert!(!args.rosout_logs());
        assert!(args.stdout_logs(), "the last flag wins");
        let defaults = ros(&["p"]).unwrap();
        assert!(defaults.rosout_logs() && defaults.stdout_logs() && defaults.ignored().is_empty());
        let args = ros(&[
            "p",
            "--ros-args",
            "-e",
            "/a",
            "--enclave",
            "/b",
            "--log-file-name",
            "f",
            "--log-config-file",
            "c",
            "--disable-external-lib-logs",
        ])
        .unwrap();
        assert_eq!(args.ignored().len(), 3, "{:?}", args.ignored());
        assert_eq!(args.enclave(), Some("/b"), "the last enclave wins");
    }

    // rcl/test/rcl/test_lexer.cpp: the first lexeme of each text and its extent.
    #[test]
    fn rcl_lexer_vectors() {
        use Lexeme::*;
        #[rustfmt::skip]
        let vectors = [
        (Token, "foo", "foo"), (Token, "foo", "foo:"), (Token, "foo_", "foo_"),
        (Token, "foo_", "foo_:"), (Token, "a", "a"), (Token, "b", "b"), (Token, "c", "c"),
        (Token, "d", "d"), (Token, "e", "e"), (Token, "f", "f"), (Token, "g", "g"),
        (Token, "h", "h"), (Token, "i", "i"), (Token, "j", "j"), (Token, "k", "k"),
        (Token, "l", "l"), (Token, "m", "m"), (Token, "n", "n"), (Token, "o", "o"),
        (Token, "p", "p"), (Token, "q", "q"), (Token, "r", "r"), (Token, "s", "s"),
        (Token, "t", "t"), (Token, "u", "u"), (Token, "v", "v"), (Token, "w", "w"),
        (Token, "x", "x"), (Token, "y", "y"), (Token, "z", "z"), (Token, "A", "A"),
        (Token, "B", "B"), (Token, "C", "C"), (Token, "D", "D"), (Token, "E", "E"),
        (Token, "F", "F"), (Token, "G", "G"), (Token, "H", "H"), (Token, "I", "I"),
        (Token, "J", "J"), (Token, "K", "K"), (Token, "L", "L"), (Token, "M", "M"),
        (Token, "N", "N"), (Token, "O", "O"), (Token, "P", "P"), (Token, "Q", "Q"),
        (Token, "R", "R"), (Token, "S", "S"), (Token, "T", "T"), (Token, "U", "U"),
        (Token, "V", "V"), (Token, "W", "W"), (Token, "X", "X"), (Token, "Y", "Y"),
        (Token, "Z", "Z"), (Token, "_", "_"), (None, "@", "@"), (None, "[", "["), (None, "`", "`"),
        (None, "{", "{"), (None, "0", "0"), (None, "1", "1"), (None, "2", "2"), (None, "3", "3"),
        (None, "4", "4"), (None, "5", "5"), (None, "6", "6"), (None, "7", "7"), (None, "8", "8"),
        (None, "9", "9"), (Token, "_abcd", "_abcd"), (Token, "abcd_", "abcd_"),
        (Token, "ab_cd", "ab_cd"), (Token, "_a_b_c_d_", "_a_b_c_d_"), (Token, "_a_", "_a__bcd"),
        (Token, "a_", "a__bcd"), (Token, "A_", "A__bcd"), (None, "__a", "__a"),
        (None, "__A", "__A"), (Token, "_0_", "_0_"), (Token, "_1_", "_1_"), (Token, "_2_", "_2_"),
        (Token, "_3_", "_3_"), (Token, "_4_", "_4_"), (Token, "_5_", "_5_"), (Token, "_6_", "_6_"),
        (Token, "_7_", "_7_"), (Token, "_8_", "_8_"), (Token, "_9_", "_9_"), (Token, "a0a", "a0a"),
        (Token, "a1a", "a1a"), (Token, "a2a", "a2a"), (Token, "a3a", "a3a"), (Token, "a4a", "a4a"),
        (Token, "a5a", "a5a"), (Token, "a6a", "a6a"), (Token, "a7a", "a7a"), (Token, "a8a", "a8a"),
        (Token, "a9a", "a9a"), (Token, "_0", "_0"), (Token, "_1", "_1"), (Token, "_2", "_2"),
        (Token, "_3", "_3"), (Token, "_4", "_4"), (Token, "_5", "_5"), (Token, "_6", "_6"),
        (Token, "_7", "_7"), (Token, "_8", "_8"), (Token, "_9", "_9"), (Token, "a0", "a0"),
        (Token, "a1", "a1"), (Token, "a2", "a2"), (Token, "a3", "a3"), (Token, "a4", "a4"),
        (Token, "a5", "a5"), (Token, "a6", "a6"), (Token, "a7", "a7"), (Token, "a8", "a8"),
        (Token, "a9", "a9"), (Token, "ro", "ro"), (Token, "ros", "ros"), (Token, "ross", "ross"),
        (Token, "rosse", "rosse"), (Token, "rosser", "rosser"), (Token, "rosserv", "rosserv"),
        (Token, "rosservi", "rosservi"), (Token, "rosservic", "rosservic"),
        (Token, "rosservice", "rosservice"), (Token, "rosservice", "rosservice:"),
        (Token, "rosservice", "rosservice:="), (Token, "rosservice", "rosservice:/"),
        (Token, "rosservice", "rosservice:/a"), (Token, "rost", "rost"), (Token, "rosto", "rosto"),
        (Token, "rostop", "rostop"), (Token, "rostopi", "rostopi"), (Token, "rostopic", "rostopic"),
        (Token, "rostopic", "rostopic:"), (Token, "rostopic", "rostopic:="),
        (Token, "rostopic", "rostopic:/"), (Token, "rostopic", "rostopic:/a"),
        (Token, "ABC", "ABC"), (Token, "_DEF", "_DEF"), (Token, "_GHI_", "_GHI_"),
        (UrlService, "rosservice://", "rosservice://"), (UrlTopic, "rostopic://", "rostopic://"),
        (UrlService, "rosservice://", "rosservice://abcd"),
        (UrlService, "rosservice://", "rosservice:///"),
        (UrlTopic, "rostopic://", "rostopic://abcd"), (UrlTopic, "rostopic://", "rostopic:///"),
        (Backreference, "\\1", "\\1"), (Backreference, "\\2", "\\2"), (Backreference, "\\3", "\\3"),
        (Backreference, "\\4", "\\4"), (Backreference, "\\5", "\\5"), (Backreference, "\\6", "\\6"),
        (Backreference, "\\7", "\\7"), (Backreference, "\\8", "\\8"), (Backreference, "\\9", "\\9"),
        (Backreference, "\\1", "\\1a"), (Backreference, "\\2", "\\2a"),
        (Backreference, "\\3", "\\3a"), (Backreference, "\\4", "\\4a"),
        (Backreference, "\\5", "\\5a"), (Backreference, "\\6", "\\6a"),
        (Backreference, "\\7", "\\7a"), (Backreference, "\\8", "\\8a"),
        (Backreference, "\\9", "\\9a"), (None, "\\0", "\\0"), (None, "\\a", "\\a"),
        (None, "\\Z", "\\Z"), (None, "\\_", "\\_"), (ForwardSlash, "/", "/"),
        (ForwardSlash, "/", "//"), (ForwardSlash, "/", "/_"), (WildOne, "*", "*"),
        (WildOne, "*", "*/"), (WildMulti, "**", "**"), (WildMulti, "**", "**/"), (Colon, ":", ":"),
        (Colon, ":", ":r"), (Separator, ":=", ":="), (Separator, ":=", ":=0"), (Ns, "__ns", "__ns"),
        (Ns, "__ns", "__nsssss"), (None, "__", "__"), (None, "__n", "__n"), (None, "__n!", "__n!"),
        (Node, "__name", "__name"), (Node, "__name", "__namessss"), (None, "__na", "__na"),
        (None, "__naa", "__naa"), (None, "__nam", "__nam"), (None, "__nama", "__nama"),
        (Node, "__node", "__node"), (Node, "__node", "__nodessss"), (None, "__", "__"),
        (None, "__n", "__n"), (None, "__ne", "__ne"), (None, "__no", "__no"),
        (None, "__noa", "__noa"), (None, "__nod", "__nod"), (None, "__noda", "__noda"),
        (TildeSlash, "~/", "~/"), (TildeSlash, "~/", "~//"), (None, "~", "~"), (None, "~!", "~!"),
        (Eof, "", ""),

        ];
        for (lexeme, extent, text) in vectors {
            let (found, length) = lex(text.as_bytes());
            assert_eq!((found, &text[..length]), (lexeme, extent), "{text:?}");
        }
        fn lexemes(text: &str) -> Vec<(Lexeme, &str)> {
            let mut lexer = Lexer::new(text);
            let mut out = Vec::new();
            while lexer.peek() != Eof {
                out.push((lexer.peek(), lexer.accept()));
            }
            out
        }
        assert_eq!(lexemes("foo__bar"), [(Token, "foo_"), (Token, "_bar")]);
        assert_eq!(
            lexemes("rostopic:/"),
            [(Token, "rostopic"), (Colon, ":"), (ForwardSlash, "/")]
        );
        assert_eq!(
            lexemes("node:/a:=~/b"),
            [
                (Token, "node"),
                (Colon, ":"),
                (ForwardSlash, "/"),
                (Token, "a"),
                (Separator, ":="),
                (TildeSlash, "~/"),
                (Token, "b")
            ]
        );
        assert_eq!(lex("é".as_bytes()).0, None);
    }
}
