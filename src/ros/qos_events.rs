//! Matches DDS refused for incompatible QoS: a peer's publisher or subscription on one of our
//! topics whose QoS cannot serve ours (a best-effort publisher for a reliable subscription, a
//! volatile one for a transient-local subscription), which would otherwise never match, silently.
//! Each is logged at warn once per remote endpoint and policy, naming the topic and both sides.

use super::node::RosNode;
use ros2_client::{Publisher, Subscription};
use rustdds::qos::QosPolicyId;
use rustdds::{DataReaderStatus, DataWriterStatus, GUID, QosPolicies};
use serde::Serialize;
use std::collections::BTreeSet;

/// The refusals warned of so far. `subscription` and `publisher` drain an endpoint's status
/// queue: call them often, after [`IncompatibleQos::due`] (RustDDS keeps a few statuses and drops
/// newer ones while full).
#[derive(Default)]
pub struct IncompatibleQos {
    warned: BTreeSet<(GUID, QosPolicyId)>,
    last_drained: Option<std::time::Instant>,
}

/// How often the status queues are drained: often enough that they do not fill, rarely enough
/// that a node's busy loop does not pay for it on every turn.
const DRAIN_EVERY: std::time::Duration = std::time::Duration::from_millis(20);

impl IncompatibleQos {
    /// Runs `drain` (this log's `subscription` and `publisher` calls for a node's endpoints)
    /// when the queues are due to be drained: at most every DRAIN_EVERY.
    pub fn when_due(&mut self, drain: impl FnOnce(&mut Self)) {
        if self.due() {
            drain(self);
        }
    }

    fn due(&mut self) -> bool {
        let now = std::time::Instant::now();
        let due = self.last_drained.is_none_or(|t| now - t >= DRAIN_EVERY);
        if due {
            self.last_drained = Some(now);
        }
        due
    }

    /// Remote publishers refused by our subscription on `topic` (its name before remapping).
    pub fn subscription<M: 'static>(
        &mut self,
        node: &RosNode,
        topic: &str,
        ours: &Subscription<M>,
    ) {
        while let Some(status) = ours.try_recv_status() {
            if let DataReaderStatus::RequestedIncompatibleQos {
                last_policy_id,
                writer,
                requested_qos,
                offered_qos,
                ..
            } = status
            {
                let refusal = Refusal {
                    topic,
                    remote: "publisher",
                    guid: writer,
                    policy: last_policy_id,
                    ours: &requested_qos,
                    theirs: &offered_qos,
                };
                self.warn(node, refusal);
            }
        }
    }

    /// Remote subscriptions refused by our publisher on `topic` (its name before remapping).
    pub fn publisher<M: Serialize>(&mut self, node: &RosNode, topic: &str, ours: &Publisher<M>) {
        while let Some(status) = ours.try_recv_status() {
            if let DataWriterStatus::OfferedIncompatibleQos {
                last_policy_id,
                reader,
                requested_qos,
                offered_qos,
                ..
            } = status
            {
                let refusal = Refusal {
                    topic,
                    remote: "subscription",
                    guid: reader,
                    policy: last_policy_id,
                    ours: &offered_qos,
                    theirs: &requested_qos,
                };
                self.warn(node, refusal);
            }
        }
    }

    fn warn(&mut self, node: &RosNode, refusal: Refusal) {
        if self.warned.insert((refusal.guid, refusal.policy)) {
            node.warn(&refusal.message(&node.topic_name(refusal.topic)));
        }
    }
}

struct Refusal<'a> {
    topic: &'a str,
    remote: &'static str,
    guid: GUID,
    policy: QosPolicyId,
    ours: &'a QosPolicies,
    theirs: &'a QosPolicies,
}

impl Refusal<'_> {
    fn message(&self, topic: &str) -> String {
        format!(
            "a {} on {topic} ({:?}) is not matched: incompatible {:?} QoS (ours {}, theirs {})",
            self.remote,
            self.guid,
            self.policy,
            policy_value(self.ours, self.policy),
            policy_value(self.theirs, self.policy)
        )
    }
}

/// One policy of `qos`, as RustDDS holds it ("unset" where the DDS default applies).
fn policy_value(qos: &QosPolicies, policy: QosPolicyId) -> String {
    fn shown<T: std::fmt::Debug>(value: Option<T>) -> String {
        value.map_or_else(|| "unset".to_string(), |v| format!("{v:?}"))
    }
    match policy {
        QosPolicyId::Reliability => shown(qos.reliability()),
        QosPolicyId::Durability => shown(qos.durability()),
        QosPolicyId::Deadline => shown(qos.deadline()),
        QosPolicyId::Liveliness => shown(qos.liveliness()),
        QosPolicyId::LatencyBudget => shown(qos.latency_budget()),
        QosPolicyId::Ownership => shown(qos.ownership()),
        QosPolicyId::Presentation => shown(qos.presentation()),
        _ => format!("{qos:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustdds::policy::{Durability, Reliability};

    #[test]
    fn a_refusal_names_the_topic_the_remote_and_both_sides_of_the_policy() {
        let ours = QosPolicies::builder()
            .reliability(Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(100),
            })
            .build();
        let theirs = QosPolicies::builder()
            .reliability(Reliability::BestEffort)
            .durability(Durability::Volatile)
            .build();
        let refusal = Refusal {
            topic: "robot_reward",
            remote: "publisher",
            guid: GUID::default(),
            policy: QosPolicyId::Reliability,
            ours: &ours,
            theirs: &theirs,
        };
        let message = refusal.message("/dac/robot_reward");
        assert!(
            message.starts_with("a publisher on /dac/robot_reward ("),
            "{message}"
        );
        assert!(
            message.contains("incompatible Reliability QoS (ours Reliable")
                && message.ends_with("theirs BestEffort)"),
            "{message}"
        );
        assert_eq!(policy_value(&ours, QosPolicyId::Durability), "unset");
        assert_eq!(policy_value(&theirs, QosPolicyId::Durability), "Volatile");
    }
}
