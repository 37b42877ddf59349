//! The standard ROS 2 command-line section, read as rcl reads it: everything after `--ros-args`
//! up to a lone `--` (several sections may appear), with
//! - `-r` / `--remap from:=to`, where `__ns:=/ns` sets the namespace and `__node:=name` the
//!   node name (a `node_name:` prefix limits a rule to that node);
//! - `-p` / `--param name:=value`, the value read as YAML, so typed (`3` an integer, `0.5` a
//!   double, `true` a bool, `[1, 2]` an integer array, anything else a string);
//! - `--params-file FILE`: the ROS 2 parameters YAML (`<node>: {ros__parameters: {...}}`, node
//!   keys fully qualified or with `*` / `**` wildcards, nested keys joined with `.`).
//!
//! Parameters apply in command-line order, later ones winning, files included.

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

#[derive(Debug, Clone, PartialEq)]
struct Remap {
    node: Option<String>,
    from: String,
    to: String,
}

/// The `--ros-args` sections of a command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    remaps: Vec<Remap>,
    params: Vec<ParamSource>,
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
            let mut operand = || {
                args.next()
                    .with_context(|| format!("--ros-args: {flag} needs an argument"))
            };
            match flag.as_str() {
                "-r" | "--remap" => {
                    let (node, rule) = node_prefix(operand()?);
                    let (from, to) = rule
                        .split_once(":=")
                        .with_context(|| format!("--ros-args: remap '{rule}' is not from:=to"))?;
                    parsed.remaps.push(Remap {
                        node,
                        from: from.to_string(),
                        to: to.to_string(),
                    });
                }
                "-p" | "--param" => {
                    let (node, rule) = node_prefix(operand()?);
                    let (name, text) = rule.split_once(":=").with_context(|| {
                        format!("--ros-args: parameter '{rule}' is not name:=value")
                    })?;
                    let value = parse_value(text)
                        .with_context(|| format!("--ros-args: parameter {name}"))?;
                    parsed.params.push(ParamSource::Assignment {
                        node,
                        name: name.to_string(),
                        value,
                    });
                }
                "--params-file" => parsed
                    .params
                    .push(ParamSource::File(PathBuf::from(operand()?))),
                "--log-level" | "--enclave" => {
                    operand()?;
                }
                "--disable-rosout-logs"
                | "--disable-stdout-logs"
                | "--enable-rosout-logs"
                | "--enable-stdout-logs" => {}
                other => bail!("--ros-args: unknown argument '{other}'"),
            }
        }
        Ok(parsed)
    }

    /// The node's name and namespace after `__node` and `__ns` remaps.
    pub fn node_identity(&self, default_name: &str, default_namespace: &str) -> (String, String) {
        let (mut name, mut namespace) = (default_name.to_string(), default_namespace.to_string());
        for remap in self
            .remaps
            .iter()
            .filter(|r| r.node.as_deref().is_none_or(|n| n == default_name))
        {
            match remap.from.as_str() {
                "__node" | "__name" => name = remap.to.clone(),
                "__ns" => namespace = remap.to.clone(),
                _ => {}
            }
        }
        (name, namespace)
    }

    /// A topic name after the remap rules for `node` (its name after `__node` remaps).
    pub fn remap_topic(&self, node: &str, topic: &str) -> String {
        self.remaps
            .iter()
            .filter(|r| !r.from.starts_with("__") && r.node.as_deref().is_none_or(|n| n == node))
            .fold(topic.to_string(), |name, r| {
                if name == r.from { r.to.clone() } else { name }
            })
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

/// Splits an optional `node:` prefix off a rule (`node:from:=to`). A `:=` comes later.
fn node_prefix(rule: &str) -> (Option<String>, &str) {
    match (rule.find(':'), rule.find(":=")) {
        (Some(colon), Some(assign)) if colon < assign => {
            (Some(rule[..colon].to_string()), &rule[colon + 1..])
        }
        _ => (None, rule),
    }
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
    fn remaps_set_name_namespace_and_topics() {
        let args = RosArgs::parse(&strings(&[
            "-r",
            "__ns:=/robot",
            "-r",
            "__node:=learner_2",
            "-r",
            "observation:=/sensors/obs",
            "-r",
            "other_node:reward:=/nope",
        ]))
        .unwrap();
        assert_eq!(
            args.node_identity("dac_learner", "/dac"),
            ("learner_2".into(), "/robot".into())
        );
        assert_eq!(
            args.remap_topic("dac_learner", "observation"),
            "/sensors/obs"
        );
        assert_eq!(
            args.remap_topic("dac_learner", "reward"),
            "reward",
            "a rule for another node does not apply"
        );
        assert_eq!(args.remap_topic("other_node", "reward"), "/nope");
    }

    #[test]
    fn parameters_from_files_and_assignments_apply_in_order() {
        let dir = std::env::temp_dir().join(format!("dac-ros-args-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("params.yaml");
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
        assert!(err(&["-p"]).contains("-p needs an argument"));
        assert!(err(&["-p", "seed"]).contains("not name:=value"));
        assert!(err(&["-r", "a=b"]).contains("not from:=to"));
        assert!(err(&["--bogus"]).contains("unknown argument '--bogus'"));
        let missing = RosArgs::parse(&strings(&["--params-file", "/nonexistent/p.yaml"])).unwrap();
        assert!(
            missing
                .parameters("n", "/")
                .unwrap_err()
                .to_string()
                .contains("cannot read parameters file")
        );
        let dir = std::env::temp_dir().join(format!("dac-ros-args-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.yaml");
        std::fs::write(&bad, "/**:\n  not_params: 1\n").unwrap();
        let args = RosArgs::parse(&strings(&["--params-file", bad.to_str().unwrap()])).unwrap();
        assert!(
            format!("{:#}", args.parameters("n", "/").unwrap_err()).contains("no ros__parameters")
        );
    }
}
