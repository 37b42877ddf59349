//! A ROS 2 node over ros2-client as the product's nodes open one: the domain from ROS_DOMAIN_ID,
//! DDS on loopback unless ROS_AUTOMATIC_DISCOVERY_RANGE or ROS_STATIC_PEERS opens it,
//! the name and namespace after `--ros-args` remaps, topics after remap rules, /rosout, the
//! node's settings declared as typed parameters (served to `ros2 param`; only the run-time ones
//! may change while it runs), time from /clock under `use_sim_time`, and the spinner (graph,
//! parameter services) on a thread of its own.

use super::args::{Param, RosArgs};
use super::logging::{NodeLog, logger_name};
use super::security::Security;
use super::type_description::{NodeTypes, TypeDescriptionService};
use crate::protocol::msgs::{Clock, Header, Time};
use anyhow::{Context as _, Result, bail};
use log::Level;
use ros2_client::qos::{Durability, History};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher,
    QosProfile, Subscription,
};
use rustdds::DomainParticipantBuilder;
use serde::{Serialize, de::DeserializeOwned};
use std::cell::RefCell;
use std::net::{IpAddr, Ipv4Addr, ToSocketAddrs};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// The namespace the nodes live in unless remapped.
pub const DEFAULT_NAMESPACE: &str = "/dac";

/// How long a closing node keeps its writers alive for their last samples.
const LINGER: Duration = Duration::from_millis(300);

/// Parameters that may change while a node runs; the others are read at start.
const RUN_TIME_PARAMETERS: [&str; 3] = ["use_sim_time", "pause_learning", "enable_commands"];

/// The prefix of rclcpp's QoS override parameters:
/// `qos_overrides.<fully qualified topic>.<publisher|subscription>.<policy>`.
pub const QOS_OVERRIDES: &str = "qos_overrides.";

pub struct RosNode {
    pub node: Node,
    pub name: String,
    args: RosArgs,
    /// The console and /rosout, under rcl's logger name for the node.
    log: NodeLog,
    clock: Option<Subscription<Clock>>,
    sim_time: RefCell<Time>,
    /// Whether the parameter services refuse changes to start-time parameters.
    running: std::sync::Arc<std::sync::atomic::AtomicBool>,
    spinner: Option<std::thread::JoinHandle<()>>,
    /// The types the node uses, served by ~/get_type_description (src/ros/type_description.rs).
    types: NodeTypes,
    _type_description: TypeDescriptionService,
    // Dropped last (fields drop in order): the node leaves the graph, then the participant.
    _context: Context,
}

/// Reliable, volatile, keep-last `depth`.
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth })
}

/// /clock's QoS, as rclcpp's and rclpy's time sources subscribe (and ros2-client's spinner,
/// whose /clock reader is best effort too): best effort, keep-last 1.
pub fn clock_qos() -> QosProfile {
    reliable(1).reliability_best_effort()
}

/// Reliable, transient-local keep-last 1: late joiners get the last sample.
pub fn latched() -> QosProfile {
    reliable(1).durability(Durability::TransientLocal)
}

/// How far a node looks for peers by itself: ROS_AUTOMATIC_DISCOVERY_RANGE, as rcl reads it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// No discovery at all, not even on this host; static peers are ignored.
    Off,
    /// This host only, over loopback (the default when unset, where rcl's is SUBNET).
    Localhost,
    /// Every host multicast reaches.
    Subnet,
    /// RustDDS's own settings, which are those of Subnet.
    SystemDefault,
}

/// Where a node's DDS participant talks, as rcl reads it from the environment: the domain from
/// ROS_DOMAIN_ID (0 when unset), the range from ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST when
/// unset) and the hosts of ROS_STATIC_PEERS (`;`-separated addresses or host names).
#[derive(Clone, Debug, PartialEq)]
pub struct Discovery {
    pub domain_id: u16,
    pub range: DiscoveryRange,
    /// Hosts announced to by unicast besides automatic discovery: they find this node, and it
    /// them, whatever their own range (but OFF).
    pub static_peers: Vec<IpAddr>,
}

impl Discovery {
    pub fn from_env() -> Result<Self> {
        Self::from_vars(|name| std::env::var(name).unwrap_or_default())
    }

    /// As `from_env`, with the variables from `var` (unset reads as empty, as rcl treats it).
    pub fn from_vars(var: impl Fn(&str) -> String) -> Result<Self> {
        let domain_id = match var("ROS_DOMAIN_ID") {
            text if text.is_empty() => 0,
            text => text
                .parse::<u16>()
                .with_context(|| format!("ROS_DOMAIN_ID '{text}' is not a domain id"))?,
        };
        let range = match var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_str() {
            "OFF" => DiscoveryRange::Off,
            "LOCALHOST" | "" => DiscoveryRange::Localhost,
            "SUBNET" => DiscoveryRange::Subnet,
            "SYSTEM_DEFAULT" => DiscoveryRange::SystemDefault,
            other => bail!(
                "ROS_AUTOMATIC_DISCOVERY_RANGE '{other}': expected OFF, LOCALHOST, SUBNET or SYSTEM_DEFAULT"
            ),
        };
        let static_peers = parse_static_peers(&var("ROS_STATIC_PEERS"))?;
        if range == DiscoveryRange::Off && !static_peers.is_empty() {
            log::warn!("ROS_STATIC_PEERS is ignored: ROS_AUTOMATIC_DISCOVERY_RANGE is OFF");
        }
        Ok(Self {
            domain_id,
            range,
            static_peers,
        })
    }

    /// `domain_id` over loopback only.
    pub fn localhost(domain_id: u16) -> Self {
        Self {
            domain_id,
            range: DiscoveryRange::Localhost,
            static_peers: Vec::new(),
        }
    }

    /// The DDS participant this says, secured as `security` says. LOCALHOST with static peers
    /// announces itself on every interface, as rcl's does; without them it is loopback only,
    /// so no other host can reach it even by naming it (rcl's would answer a remote static
    /// peer).
    pub fn participant(&self, security: &Security) -> DomainParticipantBuilder {
        let mut builder = DomainParticipantBuilder::new(self.domain_id);
        #[cfg(feature = "security")]
        if let Security::Enclave(dir) = security {
            let files = rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                dir,
                String::new(),
            );
            builder = builder.builtin_security(files);
        }
        #[cfg(not(feature = "security"))]
        let _ = security; // Security::from_env gives Off without the feature
        match self.range {
            DiscoveryRange::Off => builder
                .with_only_networks(Vec::<IpAddr>::new())
                .same_host_loopback(false),
            DiscoveryRange::Localhost if self.static_peers.is_empty() => {
                builder.with_only_networks([Ipv4Addr::LOCALHOST])
            }
            _ => builder.static_peers(self.static_peers.clone()),
        }
    }
}

/// ROS_STATIC_PEERS: addresses or host names separated by `;` (empty entries skipped). A name
/// that does not resolve is an error, not a peer silently missing.
fn parse_static_peers(text: &str) -> Result<Vec<IpAddr>> {
    let mut peers: Vec<IpAddr> = Vec::new();
    for entry in text.split(';').map(str::trim).filter(|e| !e.is_empty()) {
        let addresses: Vec<IpAddr> = match entry.parse::<IpAddr>() {
            Ok(address) => vec![address],
            Err(_) => (entry, 0)
                .to_socket_addrs()
                .with_context(|| format!("ROS_STATIC_PEERS: cannot resolve '{entry}'"))?
                .map(|a| a.ip())
                .filter(IpAddr::is_ipv4)
                .collect(),
        };
        if addresses.is_empty() {
            bail!("ROS_STATIC_PEERS: '{entry}' has no IPv4 address");
        }
        for address in addresses {
            if !peers.contains(&address) {
                peers.push(address);
            }
        }
    }
    Ok(peers)
}

impl RosNode {
    /// Opens the node with its settings `declared` as parameters, where the environment says.
    pub fn open(default_name: &str, args: RosArgs, declared: &[(String, Param)]) -> Result<Self> {
        let security = Security::from_env(args.enclave())?;
        Self::open_with(
            &Discovery::from_env()?,
            &security,
            default_name,
            args,
            declared,
        )
    }

    /// Opens the node where `discovery` says, secured as `security` says (a process that runs
    /// nodes in several domains).
    pub fn open_with(
        discovery: &Discovery,
        security: &Security,
        default_name: &str,
        args: RosArgs,
        declared: &[(String, Param)],
    ) -> Result<Self> {
        let participant = discovery.participant(security).build();
        let participant = participant.with_context(|| match security {
            Security::Off => "cannot start DDS".to_string(),
            Security::Enclave(dir) => format!(
                "cannot start DDS with the security files of {} (a certificate or signature \
                 of another CA, or permissions that do not grant this node?)",
                dir.display()
            ),
        })?;
        let context =
            Context::from_domain_participant(participant).context("cannot start ROS 2")?;
        let (name, namespace) = args.node_identity(default_name, DEFAULT_NAMESPACE);
        let node_name = NodeName::new(&namespace, &name)
            .map_err(|e| anyhow::anyhow!("node name {namespace}/{name}: {e:?}"))?;
        // /rosout is written by our own logger (super::logging), as rcl names and QoS it.
        let options = declared.iter().fold(
            NodeOptions::new().enable_rosout(false),
            |o, (key, value)| {
                let o = o.declare_parameter(key, parameter_value(value));
                if RUN_TIME_PARAMETERS.contains(&key.as_str()) {
                    o
                } else {
                    o.read_only_parameter(key)
                }
            },
        );
        // Declaring goes through the validator too: it refuses only once the node runs.
        let running = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let validator_running = running.clone();
        let options = options.parameter_validator(Box::new(move |name, _| {
            if !validator_running.load(std::sync::atomic::Ordering::SeqCst)
                || RUN_TIME_PARAMETERS.contains(&name)
            {
                Ok(())
            } else {
                Err(format!(
                    "'{name}' is read when the node starts; restart it to change it"
                ))
            }
        }));
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| anyhow::anyhow!("cannot create node {name}: {e:?}"))?;
        // Our own /rosout writer (ros2-client's keeps 1 sample and names the node without its
        // namespace): rcl's QoS and logger name.
        let log = NodeLog::open(&mut node, &context, &args, logger_name(&name, &namespace))?;
        running.store(true, std::sync::atomic::Ordering::SeqCst);
        let types = NodeTypes::new();
        let type_description = TypeDescriptionService::serve(&mut node, types.clone())?;
        let spinner = node
            .spinner()
            .map_err(|e| anyhow::anyhow!("cannot start the spinner: {e:?}"))?;
        let spinner = std::thread::Builder::new()
            .name("ros-spinner".into())
            .spawn(move || {
                let _ = futures::executor::block_on(spinner.spin());
            })?;
        let mut ros_node = Self {
            node,
            name,
            args,
            log,
            clock: None,
            sim_time: RefCell::new(Time::default()),
            running,
            spinner: Some(spinner),
            types,
            _type_description: type_description,
            _context: context,
        };
        ros_node.clock =
            Some(ros_node.subscription("/clock", "rosgraph_msgs/Clock", clock_qos())?);
        Ok(ros_node)
    }

    /// Gives the declared parameters new values (settings resolved again after the node
    /// started, e.g. for the task a sim announced).
    pub fn redeclare(&self, params: &[(String, Param)]) {
        self.running
            .store(false, std::sync::atomic::Ordering::SeqCst);
        for (key, value) in params {
            if let Err(e) = self.node.set_parameter(key, parameter_value(value)) {
                self.warn(&format!("cannot set parameter {key}: {e}"));
            }
        }
        self.running
            .store(true, std::sync::atomic::Ordering::SeqCst);
    }

    /// A parameter's current value (set at start or since through the parameter services).
    pub fn parameter(&self, name: &str) -> Option<Param> {
        self.node.get_parameter(name).and_then(|v| param(&v))
    }

    /// The node's time: the latest /clock under `use_sim_time` (zero before the first), else
    /// the wall clock.
    pub fn now(&self) -> Time {
        if !self.uses_sim_time() {
            return wall_time();
        }
        while let Some(Ok(Some((clock, _)))) = self.clock.as_ref().map(|c| c.take()) {
            *self.sim_time.borrow_mut() = clock.clock;
        }
        self.sim_time.borrow().clone()
    }

    /// Makes `events` wake on each /clock message (a loop that ticks on sim time).
    pub fn watch_clock(&mut self, events: &mut super::reader_events::ReaderEvents) -> Result<()> {
        match self.clock.as_mut() {
            Some(clock) => events.watch(clock),
            None => Ok(()),
        }
    }

    /// Whether the node runs on /clock's time (`use_sim_time`, which may change at run time).
    pub fn uses_sim_time(&self) -> bool {
        self.parameter("use_sim_time") == Some(Param::Bool(true))
    }

    /// A header stamped with the node's time.
    pub fn header(&self) -> Header {
        stamped(self.now())
    }

    /// Logs to standard error and /rosout, at the levels `--log-level` sets (ros::logging).
    #[track_caller]
    pub fn info(&self, message: &str) {
        self.log.log(Level::Info, message);
    }

    #[track_caller]
    pub fn warn(&self, message: &str) {
        self.log.log(Level::Warn, message);
    }

    #[track_caller]
    pub fn error(&self, message: &str) {
        self.log.log(Level::Error, message);
    }

    /// The fully qualified name a topic of this node has, after the remap rules (as rcl
    /// applies them: see `RosArgs::remap_topic`).
    pub fn topic_name(&self, name: &str) -> String {
        self.args
            .remap_topic(&self.name, self.node.namespace(), name)
    }

    fn topic(&mut self, name: &str, type_name: &str, qos: &QosProfile) -> Result<rustdds::Topic> {
        let remapped = self.topic_name(name);
        let (namespace, base) = remapped.rsplit_once('/').expect("fully qualified");
        let topic_name = Name::new(if namespace.is_empty() { "/" } else { namespace }, base)
            .map_err(|e| anyhow::anyhow!("topic name '{remapped}': {e:?}"))?;
        let (package, ty) = type_name.split_once('/').expect("types are package/Name");
        self.types.register(type_name);
        self.node
            .create_topic(&topic_name, MessageTypeName::new(package, ty), qos)
            .map_err(|e| anyhow::anyhow!("topic {remapped}: {e:?}"))
    }

    /// A publisher with `qos`, or what the node's `qos_overrides.<topic>.publisher.*`
    /// parameters make of it.
    pub fn publisher<M: Serialize>(
        &mut self,
        name: &str,
        type_name: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>> {
        let qos = self.overridden(name, "publisher", qos)?;
        let topic = self.topic(name, type_name, &qos)?;
        self.node
            .create_publisher(&topic, Some(qos))
            .map_err(|e| anyhow::anyhow!("publisher {name}: {e:?}"))
    }

    /// A subscription likewise (`qos_overrides.<topic>.subscription.*`).
    pub fn subscription<M: DeserializeOwned + 'static>(
        &mut self,
        name: &str,
        type_name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>> {
        let qos = self.overridden(name, "subscription", qos)?;
        let topic = self.topic(name, type_name, &qos)?;
        self.node
            .create_subscription(&topic, Some(qos))
            .map_err(|e| anyhow::anyhow!("subscription {name}: {e:?}"))
    }

    /// `qos` after the override parameters of the topic `name` (fully qualified, as rclcpp
    /// names them) for `endpoint` ("publisher" or "subscription").
    fn overridden(&self, name: &str, endpoint: &str, mut qos: QosProfile) -> Result<QosProfile> {
        let prefix = format!("{QOS_OVERRIDES}{}.{endpoint}.", self.topic_name(name));
        for policy in QOS_POLICIES {
            if let Some(value) = self.parameter(&format!("{prefix}{policy}")) {
                qos = apply_qos(qos, policy, &value)
                    .with_context(|| format!("parameter {prefix}{policy}"))?;
            }
        }
        Ok(qos)
    }
}

impl Drop for RosNode {
    /// Stops the spinner and waits for it (it holds the DDS participant too), so that the
    /// participant is disposed before the process ends and peers see the node leave at once
    /// rather than when its lease runs out. First it lingers a moment so that the reliable
    /// writers can deliver (and re-send) their last samples: ros2-client offers no wait for
    /// acknowledgements, and a sim's last observation must not die with the process.
    fn drop(&mut self) {
        std::thread::sleep(LINGER);
        self.node.stop_spinner();
        if let Some(spinner) = self.spinner.take() {
            let _ = spinner.join();
        }
    }
}

/// Publishes, retrying while the writer is still discovering its readers (or, reliable, while
/// its send window is full of samples some reader has not acknowledged).
pub fn publish<M: Serialize + Clone>(publisher: &Publisher<M>, message: M) -> Result<()> {
    let mut last_error = String::new();
    for _ in 0..100 {
        match publisher.publish(message.clone()) {
            Ok(()) => return Ok(()),
            Err(e) => {
                last_error = e.to_string();
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
    anyhow::bail!("cannot publish: the DDS writer stays blocked ({last_error}, 100 tries)")
}

/// How long a closing node waits for its last messages to be acknowledged.
pub const FLUSH_WAIT: Duration = Duration::from_secs(1);

/// Waits (at most FLUSH_WAIT) until every matched reliable subscription has acknowledged what
/// `publisher` sent, so that the last messages of a closing node (the sim's last observation,
/// the robot's safe command) are not lost with it: DDS sends and resends from a thread of its
/// own, which ends with the process. Warns if some were not acknowledged in time.
pub fn flush<M: Serialize>(node: &RosNode, topic: &str, publisher: &Publisher<M>) {
    if !publisher.wait_for_acknowledgments(FLUSH_WAIT) {
        node.warn(&format!(
            "closing with messages on {} not acknowledged after {} s",
            node.topic_name(topic),
            FLUSH_WAIT.as_secs_f64()
        ));
    }
}

/// The policies a QoS override may set.
const QOS_POLICIES: [&str; 4] = ["reliability", "durability", "history", "depth"];

/// Whether `key` names a QoS override rclcpp would read: `qos_overrides.<topic>.<publisher |
/// subscription>.<policy>`, with a value that policy takes.
pub fn check_qos_override(key: &str, value: &Param) -> Result<()> {
    let rest = key
        .strip_prefix(QOS_OVERRIDES)
        .context("not a QoS override")?;
    let (topic_and_endpoint, policy) = rest.rsplit_once('.').with_context(|| {
        format!("{key}: expected {QOS_OVERRIDES}<topic>.<publisher|subscription>.<policy>")
    })?;
    let endpoint_ok =
        topic_and_endpoint.ends_with(".publisher") || topic_and_endpoint.ends_with(".subscription");
    if !endpoint_ok || !topic_and_endpoint.starts_with('/') {
        bail!(
            "{key}: expected {QOS_OVERRIDES}</fully/qualified/topic>.<publisher|subscription>.<policy>"
        );
    }
    if !QOS_POLICIES.contains(&policy) {
        bail!(
            "{key}: the policies that can be overridden are {}",
            QOS_POLICIES.join(", ")
        );
    }
    apply_qos(reliable(10), policy, value)
        .with_context(|| key.to_string())
        .map(|_| ())
}

fn apply_qos(qos: QosProfile, policy: &str, value: &Param) -> Result<QosProfile> {
    use ros2_client::qos::WhenFull;
    Ok(match (policy, value) {
        ("reliability", Param::String(v)) if v == "reliable" => {
            qos.reliability_reliable(WhenFull::DEFAULT)
        }
        ("reliability", Param::String(v)) if v == "best_effort" => qos.reliability_best_effort(),
        ("durability", Param::String(v)) if v == "volatile" => qos.durability(Durability::Volatile),
        ("durability", Param::String(v)) if v == "transient_local" => {
            qos.durability(Durability::TransientLocal)
        }
        ("history", Param::String(v)) if v == "keep_all" => qos.history(History::KeepAll),
        ("history", Param::String(v)) if v == "keep_last" => {
            let depth = match qos.history {
                History::KeepLast { depth } => depth,
                History::KeepAll => 10,
            };
            qos.history(History::KeepLast { depth })
        }
        ("depth", Param::Integer(d)) if *d > 0 => {
            qos.history(History::KeepLast { depth: *d as usize })
        }
        ("reliability", _) => bail!("reliability takes reliable or best_effort"),
        ("durability", _) => bail!("durability takes volatile or transient_local"),
        ("history", _) => bail!("history takes keep_last or keep_all"),
        _ => bail!("depth takes a positive integer"),
    })
}

fn wall_time() -> Time {
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Time {
        sec: now.as_secs() as i32,
        nanosec: now.subsec_nanos(),
    }
}

pub fn stamped(stamp: Time) -> Header {
    Header {
        stamp,
        frame_id: String::new(),
    }
}

fn parameter_value(value: &Param) -> ParameterValue {
    match value.clone() {
        Param::Bool(b) => ParameterValue::Boolean(b),
        Param::Integer(i) => ParameterValue::Integer(i),
        Param::Double(d) => ParameterValue::Double(d),
        Param::String(s) => ParameterValue::String(s),
        Param::BoolArray(v) => ParameterValue::BooleanArray(v),
        Param::IntegerArray(v) => ParameterValue::IntegerArray(v),
        Param::DoubleArray(v) => ParameterValue::DoubleArray(v),
        Param::StringArray(v) => ParameterValue::StringArray(v),
    }
}

fn param(value: &ParameterValue) -> Option<Param> {
    Some(match value.clone() {
        ParameterValue::Boolean(b) => Param::Bool(b),
        ParameterValue::Integer(i) => Param::Integer(i),
        ParameterValue::Double(d) => Param::Double(d),
        ParameterValue::String(s) => Param::String(s),
        ParameterValue::BooleanArray(v) => Param::BoolArray(v),
        ParameterValue::IntegerArray(v) => Param::IntegerArray(v),
        ParameterValue::DoubleArray(v) => Param::DoubleArray(v),
        ParameterValue::StringArray(v) => Param::StringArray(v),
        ParameterValue::NotSet | ParameterValue::ByteArray(_) => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn discovery(vars: &[(&str, &str)]) -> Result<Discovery> {
        Discovery::from_vars(|name| {
            let value = vars.iter().find(|(key, _)| *key == name);
            value.map_or(String::new(), |(_, value)| value.to_string())
        })
    }

    #[test]
    fn unset_is_domain_0_on_loopback_without_peers() {
        assert_eq!(discovery(&[]).unwrap(), Discovery::localhost(0));
    }

    #[test]
    fn ranges_are_read_as_rcl_spells_them() {
        for (text, range) in [
            ("OFF", DiscoveryRange::Off),
            ("LOCALHOST", DiscoveryRange::Localhost),
            ("SUBNET", DiscoveryRange::Subnet),
            ("SYSTEM_DEFAULT", DiscoveryRange::SystemDefault),
        ] {
            let read = discovery(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", text)]).unwrap();
            assert_eq!(read.range, range);
        }
        // Case-sensitive, as rcl's strcmp.
        let error = discovery(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "subnet")]).unwrap_err();
        assert!(error.to_string().contains("'subnet'"), "{error}");
    }

    #[test]
    fn static_peers_are_addresses_and_names_separated_by_semicolons() {
        let read = discovery(&[("ROS_STATIC_PEERS", " 10.1.2.3;;localhost; 10.1.2.3 ")]).unwrap();
        let localhost = IpAddr::from(Ipv4Addr::LOCALHOST);
        assert_eq!(read.static_peers, [IpAddr::from([10, 1, 2, 3]), localhost]);
        let error = discovery(&[("ROS_STATIC_PEERS", "no-such-host.invalid")]).unwrap_err();
        assert!(
            error.to_string().contains("no-such-host.invalid"),
            "{error:#}"
        );
    }

    #[test]
    fn a_bad_domain_is_an_error() {
        let error = discovery(&[("ROS_DOMAIN_ID", "forty")]).unwrap_err();
        assert!(error.to_string().contains("'forty'"), "{error}");
    }
}
