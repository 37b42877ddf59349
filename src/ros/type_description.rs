//! `~/get_type_description` (type_description_interfaces/srv/GetTypeDescription), as rcl
//! serves it for every node: given a type hash, the full description of that type, if the
//! node uses it, and optionally its sources. The node's types are those of its topics (added
//! as it opens them) and what ros2-client opens for it: /rosout, /parameter_events, the
//! /clock reader of its spinner, the parameter services and this service.

use super::type_hash::{
    KeyValue, Registry, TypeDescription, TypeSource, parse_type_hash, type_hash,
};
use futures::{FutureExt as _, StreamExt as _};
use ros2_client::service::{Server, ServiceMapping};
use ros2_client::{Name, Node, QosProfile, ServiceTypeName};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// type_description_interfaces/srv/GetTypeDescription_Request.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetTypeDescriptionRequest {
    pub type_name: String,
    pub type_hash: String,
    pub include_type_sources: bool,
}

/// type_description_interfaces/srv/GetTypeDescription_Response.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetTypeDescriptionResponse {
    pub successful: bool,
    pub failure_reason: String,
    pub type_description: TypeDescription,
    pub type_sources: Vec<TypeSource>,
    pub extra_information: Vec<KeyValue>,
}

impl ros2_client::Message for GetTypeDescriptionRequest {}
impl ros2_client::Message for GetTypeDescriptionResponse {}

/// The types ros2-client uses on every node the project opens (rosout enabled, parameter
/// services started).
pub const ROS2_CLIENT_TYPES: [&str; 10] = [
    "rcl_interfaces/msg/Log",
    "rcl_interfaces/msg/ParameterEvent",
    "rosgraph_msgs/msg/Clock",
    "rcl_interfaces/srv/GetParameters",
    "rcl_interfaces/srv/GetParameterTypes",
    "rcl_interfaces/srv/SetParameters",
    "rcl_interfaces/srv/SetParametersAtomically",
    "rcl_interfaces/srv/ListParameters",
    "rcl_interfaces/srv/DescribeParameters",
    "type_description_interfaces/srv/GetTypeDescription",
];

struct Known {
    description: TypeDescription,
    sources: Vec<TypeSource>,
}

/// The types one node uses, by hash (rcl's node type cache).
#[derive(Clone)]
pub struct NodeTypes {
    registry: Arc<Registry>,
    by_hash: Arc<Mutex<BTreeMap<[u8; 32], Known>>>,
}

impl NodeTypes {
    /// ros2-client's own types already in.
    pub fn new() -> Self {
        let types = Self {
            registry: Arc::new(Registry::new()),
            by_hash: Arc::default(),
        };
        for name in ROS2_CLIENT_TYPES {
            types
                .register(name)
                .expect("ros2-client's types are described");
        }
        types
    }

    /// Adds a type (`pkg/Type` or `pkg/msg/Type`); its hash, or None for a type that cannot
    /// be described (it is then not served).
    pub fn register(&self, type_name: &str) -> Option<String> {
        let description = self.registry.describe(type_name)?;
        let hash = type_hash(&description);
        let key = parse_type_hash(&hash).expect("a hash this module made");
        let sources = self.registry.sources(&description);
        self.by_hash.lock().unwrap().entry(key).or_insert(Known {
            description,
            sources,
        });
        Some(hash)
    }

    /// rcl's answer (rcl_node_type_description_service_handle_request): the type is looked
    /// up by its hash (the name is not checked, as in rcl); sources only when asked for.
    pub fn answer(&self, request: &GetTypeDescriptionRequest) -> GetTypeDescriptionResponse {
        let failure = |reason: &str| GetTypeDescriptionResponse {
            failure_reason: reason.to_string(),
            ..Default::default()
        };
        let Ok(key) = parse_type_hash(&request.type_hash) else {
            return failure("Failed to parse type hash");
        };
        let by_hash = self.by_hash.lock().unwrap();
        let Some(known) = by_hash.get(&key) else {
            return failure("Type not currently in use by this node");
        };
        GetTypeDescriptionResponse {
            successful: true,
            failure_reason: String::new(),
            type_description: known.description.clone(),
            type_sources: if request.include_type_sources {
                known.sources.clone()
            } else {
                Vec::new()
            },
            extra_information: Vec::new(),
        }
    }
}

impl Default for NodeTypes {
    fn default() -> Self {
        Self::new()
    }
}

/// The service, answered on a thread of its own until dropped.
pub struct TypeDescriptionService {
    stop: Option<futures::channel::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl TypeDescriptionService {
    /// Serves `<node>/get_type_description` with the request-id mapping of the parameter
    /// services (ServiceMapping::Enhanced) and their QoS.
    pub fn serve(node: &mut Node, types: NodeTypes) -> anyhow::Result<Self> {
        let qos = QosProfile::publisher_default()
            .history(ros2_client::qos::History::KeepLast { depth: 1 });
        let name = Name::new(&node.fully_qualified_name(), "get_type_description")
            .map_err(|e| anyhow::anyhow!("service name: {e:?}"))?;
        let server: Server<GetTypeDescriptionRequest, GetTypeDescriptionResponse> = node
            .create_server(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("type_description_interfaces", "GetTypeDescription"),
                qos.clone(),
                qos,
            )
            .map_err(|e| anyhow::anyhow!("~/get_type_description: {e:?}"))?;
        let (stop, stopped) = futures::channel::oneshot::channel::<()>();
        let thread = std::thread::Builder::new().name("ros-type-descr".into()).spawn(move || {
            futures::executor::block_on(async {
                let requests = server.receive_request_stream();
                futures::pin_mut!(requests);
                let mut stopped = stopped.fuse();
                loop {
                    futures::select! {
                        request = requests.next() => match request {
                            Some(Ok((id, request))) => {
                                let _ = server.async_send_response(id, types.answer(&request)).await;
                            }
                            Some(Err(_)) => {} // an undecodable request: nothing to answer
                            None => break,
                        },
                        _ = stopped => break,
                    }
                }
            })
        })?;
        Ok(Self {
            stop: Some(stop),
            thread: Some(thread),
        })
    }
}

impl Drop for TypeDescriptionService {
    fn drop(&mut self) {
        self.stop.take().map(|s| s.send(()));
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ask(
        types: &NodeTypes,
        type_name: &str,
        type_hash: &str,
        include_type_sources: bool,
    ) -> GetTypeDescriptionResponse {
        types.answer(&GetTypeDescriptionRequest {
            type_name: type_name.into(),
            type_hash: type_hash.into(),
            include_type_sources,
        })
    }

    #[test]
    fn answers_as_rcl_does() {
        let types = NodeTypes::new();
        let hash = types.register("dac_msgs/Observation").unwrap();
        let answer = ask(&types, "dac_msgs/msg/Observation", &hash, true);
        assert!(answer.successful, "{}", answer.failure_reason);
        assert_eq!(
            answer.type_description.type_description.type_name,
            "dac_msgs/msg/Observation"
        );
        let referenced: Vec<_> = answer
            .type_description
            .referenced_type_descriptions
            .iter()
            .map(|d| d.type_name.as_str())
            .collect();
        assert_eq!(
            referenced,
            ["builtin_interfaces/msg/Time", "std_msgs/msg/Header"]
        );
        let sources: Vec<_> = answer
            .type_sources
            .iter()
            .map(|s| (s.type_name.as_str(), s.encoding.as_str()))
            .collect();
        assert_eq!(
            sources,
            [
                ("dac_msgs/msg/Observation", "msg"),
                ("builtin_interfaces/msg/Time", "msg"),
                ("std_msgs/msg/Header", "msg")
            ]
        );
        assert!(
            answer.type_sources[0]
                .raw_file_contents
                .ends_with("bool truncated")
        );
        assert!(
            ask(&types, "dac_msgs/msg/Observation", &hash, false)
                .type_sources
                .is_empty()
        );
        // Upper-case hex digits parse as in rcl.
        assert!(ask(&types, "", &hash.replace('a', "A"), false).successful);

        let unused =
            crate::ros::type_hash::type_hash(&Registry::new().describe("dac_msgs/Reward").unwrap());
        let answer = ask(&types, "dac_msgs/msg/Reward", &unused, true);
        assert!(!answer.successful);
        assert_eq!(
            answer.failure_reason,
            "Type not currently in use by this node"
        );
        assert_eq!(answer.type_description, TypeDescription::default());
        let mut wrong = hash.clone();
        wrong.replace_range(
            wrong.len() - 1..,
            if hash.ends_with('0') { "1" } else { "0" },
        );
        assert_eq!(
            ask(&types, "dac_msgs/msg/Observation", &wrong, true).failure_reason,
            "Type not currently in use by this node"
        );
        for bad in ["", "RIHS02_00", "RIHS01_abc", "sha256_0"] {
            assert_eq!(
                ask(&types, "dac_msgs/msg/Observation", bad, true).failure_reason,
                "Failed to parse type hash"
            );
        }
        // ros2-client's own types are served too.
        let log = type_hash(&Registry::new().describe("rcl_interfaces/msg/Log").unwrap());
        assert!(ask(&types, "rcl_interfaces/msg/Log", &log, false).successful);
    }
}
