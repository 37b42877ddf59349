//! The nodes' logging as rcl sets it up from `--ros-args`: log records (the node's own, and
//! those of RustDDS, ros2-client and MuJoCo, which log through the `log` facade) go to
//! standard error through `env_logger`, in rcutils' console format
//! (`[INFO] [1700000000.123456789] [dac.dac_learner]: message`), and the node's own messages
//! also go to /rosout as rcl_interfaces/Log under rcl's logger name for the node
//! (`<namespace>.<node>`, dots for slashes, no leading one) with rcl's /rosout QoS.
//!
//! Levels: the node's logger and this crate's modules log at `info`, the dependencies at
//! `warn`, but for RustDDS and ros2-client, which are off: on loopback they warn many times a
//! second about locators and multicast, and report the /clock type clash ros2-client's own
//! spinner causes as an error. `--log-level LEVEL` sets ours to LEVEL and the dependencies to
//! LEVEL or `warn`, whichever shows less (RustDDS and ros2-client stay off);
//! `--log-level NAME:=LEVEL` sets the loggers whose names start with NAME: the node's logger
//! and its dotted descendants as in rcutils (`dac:=debug` reaches `dac.dac_learner`), or a
//! crate or module of a dependency (`rustdds:=warn`, `ros2_client::node:=info`,
//! `mujoco:=error`). `fatal` silences a logger (nothing here logs at a fatal level).
//! `--disable-stdout-logs` installs no console logger at all; `--disable-rosout-logs`
//! publishes nothing on /rosout.

use super::args::{RosArgs, Severity};
use anyhow::Result;
use log::{Level, LevelFilter};
use ros2_client::log::Log;
use ros2_client::qos::{Durability, History};
use ros2_client::{Context, Node, Publisher, QosProfile};
use std::io::Write as _;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// The level of the loggers of this crate and of the node unless `--log-level` sets one.
const OWN_DEFAULT: LevelFilter = LevelFilter::Info;
/// The most verbose level the dependencies' loggers get from `--log-level LEVEL` alone.
const DEPENDENCIES_DEFAULT: LevelFilter = LevelFilter::Warn;
/// The dependencies off unless `--log-level NAME:=LEVEL` names them (see the module's doc).
const QUIET_DEPENDENCIES: [&str; 2] = ["rustdds", "ros2_client"];

/// rcl's logger name for the node `name` in `namespace` (`rcl_create_node_logger_name`):
/// `ns.sub.name`, or `name` alone in the root namespace.
pub fn logger_name(name: &str, namespace: &str) -> String {
    let namespace = namespace.trim_matches('/');
    if namespace.is_empty() {
        name.to_string()
    } else {
        format!("{}.{name}", namespace.replace('/', "."))
    }
}

fn filter(level: Severity) -> LevelFilter {
    match level {
        Severity::Unset | Severity::Info => LevelFilter::Info,
        Severity::Debug => LevelFilter::Debug,
        Severity::Warn => LevelFilter::Warn,
        Severity::Error => LevelFilter::Error,
        Severity::Fatal => LevelFilter::Off,
    }
}

/// The level the node's logger `logger` logs at.
pub fn node_level(args: &RosArgs, logger: &str) -> LevelFilter {
    args.log_level(logger).map_or(OWN_DEFAULT, filter)
}

/// The console logger's filters, as (log-target prefix, level): `None` for every target no
/// other one matches; the longest matching prefix wins. The node's own records pass (their
/// [`NodeLog`] filters them by rcutils' hierarchy, which prefixes do not follow: `dac.dac_sim`
/// is a prefix of `dac.dac_sim_2` but not its ancestor).
pub fn filters(args: &RosArgs, node_logger: &str) -> Vec<(Option<String>, LevelFilter)> {
    let default = args.default_log_level().map(filter);
    let mut out = vec![
        (
            None,
            default.map_or(DEPENDENCIES_DEFAULT, |l| l.min(DEPENDENCIES_DEFAULT)),
        ),
        (Some("dac".to_string()), default.unwrap_or(OWN_DEFAULT)),
    ];
    out.extend(QUIET_DEPENDENCIES.map(|name| (Some(name.to_string()), LevelFilter::Off)));
    for (name, level) in args.logger_levels() {
        out.retain(|(n, _)| n.as_deref() != Some(name.as_str()));
        if *level != Severity::Unset {
            out.push((Some(name.clone()), filter(*level)));
        }
    }
    out.retain(|(n, _)| n.as_deref() != Some(node_logger));
    out.push((Some(node_logger.to_string()), LevelFilter::Trace));
    out
}

/// Installs the console logger for the process, unless `--disable-stdout-logs` (or another
/// logger is installed already: the first one stays). `node_logger` is the logger name of the
/// node the process opens.
pub fn install(args: &RosArgs, node_logger: &str) {
    if !args.stdout_logs() {
        return;
    }
    let mut builder = env_logger::Builder::new();
    for (name, level) in filters(args, node_logger) {
        builder.filter(name.as_deref(), level);
    }
    builder
        .target(env_logger::Target::Stderr)
        .format(|out, record| {
            let now = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap_or_default();
            writeln!(
                out,
                "[{}] [{}.{:09}] [{}]: {}",
                record.level(),
                now.as_secs(),
                now.subsec_nanos(),
                record.target(),
                record.args()
            )
        });
    let _ = builder.try_init();
}

/// rcl's /rosout QoS (`rcl_qos_profile_rosout_default`): reliable, transient-local, keep-last
/// 1000, lifespan 10 s.
pub fn rosout_qos() -> QosProfile {
    QosProfile::publisher_default()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1000 })
        .lifespan(Some(Duration::from_secs(10)))
}

/// A node's log: the console (through `log`, target the logger name) and /rosout.
pub struct NodeLog {
    /// rcl's logger name for the node.
    pub name: String,
    level: LevelFilter,
    rosout: Option<Publisher<Log>>,
}

impl NodeLog {
    /// The log of `node` (named `logger` as [`logger_name`] makes it), with a /rosout writer
    /// unless `--disable-rosout-logs`. Says which flags it ignores.
    pub fn open(
        node: &mut Node,
        context: &Context,
        args: &RosArgs,
        logger: String,
    ) -> Result<Self> {
        let rosout = match args.rosout_logs() {
            true => Some(
                node.create_publisher(&context.get_rosout_topic(), Some(rosout_qos()))
                    .map_err(|e| anyhow::anyhow!("cannot create the /rosout writer: {e:?}"))?,
            ),
            false => None,
        };
        let log = Self {
            level: node_level(args, &logger),
            name: logger,
            rosout,
        };
        for why in args.ignored() {
            log.log(Level::Info, &format!("ignored {why}"));
        }
        Ok(log)
    }

    /// Logs `message` at `level` if the node's level lets it through: to the console logger,
    /// and as a rcl_interfaces/Log on /rosout (file and line: the caller's).
    #[track_caller]
    pub fn log(&self, level: Level, message: &str) {
        if level > self.level {
            return;
        }
        log::log!(target: &self.name, level, "{message}");
        if let Some(rosout) = &self.rosout {
            let caller = std::panic::Location::caller();
            let record = Log {
                // rcl stamps a record with the system clock, as rcutils times the log call.
                stamp: ros2_client::builtin_interfaces::Time::now(),
                level: match level {
                    Level::Error => Log::ERROR,
                    Level::Warn => Log::WARN,
                    Level::Info => Log::INFO,
                    Level::Debug | Level::Trace => Log::DEBUG,
                },
                name: self.name.clone(),
                msg: message.to_string(),
                file: caller.file().to_string(),
                function: String::new(),
                line: caller.line(),
            };
            let _ = rosout.publish(record);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(ros: &[&str]) -> RosArgs {
        RosArgs::parse(&ros.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap()
    }

    // rcl/test/rcl/test_remap_integration.cpp: the logger names of remap_using_global_rule and
    // ignore_global_rules; rcl/src/rcl/node.c for the root namespace.
    #[test]
    fn logger_names_are_rcls() {
        assert_eq!(logger_name("new_name", "/new_ns"), "new_ns.new_name");
        assert_eq!(
            logger_name("original_name", "/original_ns"),
            "original_ns.original_name"
        );
        assert_eq!(logger_name("dac_learner", "/dac"), "dac.dac_learner");
        assert_eq!(
            logger_name("dac_sim_2", "/robots/one"),
            "robots.one.dac_sim_2"
        );
        assert_eq!(logger_name("node", "/"), "node");
    }

    #[test]
    fn levels_default_to_info_for_ours_and_warn_for_dependencies() {
        let own = |f: &[(Option<String>, LevelFilter)], name: Option<&str>| {
            f.iter()
                .find(|(n, _)| n.as_deref() == name)
                .map(|&(_, l)| l)
        };
        let f = filters(&args(&[]), "dac.dac_learner");
        assert_eq!(own(&f, None), Some(LevelFilter::Warn));
        assert_eq!(own(&f, Some("dac")), Some(LevelFilter::Info));
        assert_eq!(own(&f, Some("rustdds")), Some(LevelFilter::Off));
        assert_eq!(own(&f, Some("ros2_client")), Some(LevelFilter::Off));
        assert_eq!(
            own(&f, Some("dac.dac_learner")),
            Some(LevelFilter::Trace),
            "NodeLog filters"
        );

        let f = filters(&args(&["--log-level", "debug"]), "robot.dac_learner");
        assert_eq!(
            own(&f, None),
            Some(LevelFilter::Warn),
            "debug does not reach the dependencies"
        );
        assert_eq!(own(&f, Some("dac")), Some(LevelFilter::Debug));
        assert_eq!(
            node_level(&args(&["--log-level", "debug"]), "robot.dac_learner"),
            LevelFilter::Debug
        );

        let f = filters(
            &args(&[
                "--log-level",
                "error",
                "--log-level",
                "rustdds:=debug",
                "--log-level",
                "robot:=warn",
            ]),
            "robot.dac_learner",
        );
        assert_eq!(own(&f, None), Some(LevelFilter::Error));
        assert_eq!(own(&f, Some("rustdds")), Some(LevelFilter::Debug));
        assert_eq!(own(&f, Some("robot")), Some(LevelFilter::Warn));
        let levels = args(&[
            "--log-level",
            "error",
            "--log-level",
            "robot:=warn",
            "--log-level",
            "robot.dac:=debug",
        ]);
        assert_eq!(
            node_level(&levels, "robot.dac_learner"),
            LevelFilter::Warn,
            "an ancestor's level"
        );
        assert_eq!(node_level(&levels, "other.dac_learner"), LevelFilter::Error);

        assert_eq!(
            node_level(&args(&["--log-level", "dac.dac_sim:=fatal"]), "dac.dac_sim"),
            LevelFilter::Off
        );
        assert_eq!(
            node_level(&args(&["--log-level", "dac:=debug"]), "dac.dac_sim"),
            LevelFilter::Debug
        );
        assert_eq!(node_level(&args(&[]), "dac.dac_sim"), LevelFilter::Info);
    }

    #[test]
    fn rosout_qos_is_rcls() {
        let qos = rosout_qos();
        assert!(matches!(
            qos.reliability,
            ros2_client::qos::Reliability::Reliable { .. }
        ));
        assert_eq!(qos.durability, Durability::TransientLocal);
        assert_eq!(qos.history, History::KeepLast { depth: 1000 });
        assert_eq!(qos.lifespan, Some(Duration::from_secs(10)));
    }
}
