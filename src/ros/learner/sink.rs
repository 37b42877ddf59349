//! Where both learner modes put a transition: to training, into the bag and, on request, onto
//! the live `transitions` topic, stamped with its step's time; or, where the learner cannot take
//! it (its reward overflows once scaled), nowhere, counted as not finite. And the end of it all:
//! training's last checkpoint and the bag finished.

use super::agent::Agent;
use super::bag_writer::Recording;
use super::options::{LearnerOptions, LearnerSummary, finish_recording};
use crate::protocol::join::{DropCounts, DropReason};
use crate::protocol::msgs::{self, Header};
use crate::ros::node::{RosNode, publish, reliable};
use crate::transition::Transition;
use anyhow::{Result, anyhow};
use ros2_client::Publisher;

/// `first`, then `then`: two steps of a stopping node that both ran, `first`'s error if it
/// failed. Should both fail, the error says both: a writer blocked at the end must not hide a
/// final checkpoint that was not written.
pub(super) fn both<U, T>(first: Result<U>, then: Result<T>) -> Result<T> {
    match (first, then) {
        (Err(a), Err(b)) => Err(anyhow!("{a:#}; and then: {b:#}")),
        (first, then) => first.and(then),
    }
}

pub(super) struct Sink {
    pub agent: Agent,
    pub recording: Option<Recording>,
    live: Option<Publisher<msgs::TransitionMsg>>,
    /// Transitions stored in this start (what the run indices of the bag count on from).
    stored: u64,
}

impl Sink {
    /// The sink of a node that acts and learns with `policy`: its bag (unless recording is off
    /// or the node evaluates) and its live topic (on request).
    pub fn open(agent: Agent, options: &LearnerOptions, node: &mut RosNode) -> Result<Self> {
        let live = if options.node.publish_transitions {
            Some(node.publisher("transitions", "dac_msgs/Transition", reliable(100))?)
        } else {
            None
        };
        Ok(Self {
            agent,
            recording: options.start_recording(node)?,
            live,
            stored: 0,
        })
    }

    /// Stores `transition`, stamped with `header` (the message that completed it); false if it
    /// was dropped (counted in `drops`).
    pub fn store(
        &mut self,
        transition: Transition,
        header: Header,
        drops: &mut DropCounts,
    ) -> Result<bool> {
        if !self.agent.accepts(&transition) {
            drops.count(DropReason::NotFinite);
            return Ok(false);
        }
        if let Some(recording) = &self.recording {
            let index = self.agent.run_index(self.stored);
            recording.transition(&transition, header.clone(), index);
        }
        if let Some(live) = &self.live {
            publish(live, crate::record::transition_message(&transition, header))?;
        }
        self.stored += 1;
        self.agent.store(transition)?;
        Ok(true)
    }

    /// Transitions stored in this start.
    pub fn stored(&self) -> u64 {
        self.stored
    }

    /// LearnerThread stopped after its final checkpoint and the bag finished, into `summary` (with
    /// the transitions stored).
    pub fn finish(self, summary: &mut LearnerSummary) -> Result<()> {
        summary.transitions = self.stored;
        let faults = self.agent.faults();
        (summary.training_dropped, summary.checkpoints_failed) =
            (faults.dropped, faults.checkpoints_failed);
        let trained = self
            .agent
            .finish()
            .map(|(updates, stats)| (summary.updates, summary.last_stats) = (updates, stats));
        let recorded = finish_recording(self.recording).map(|(bag, recorded)| {
            summary.bag = bag;
            summary.recorded = recorded.messages;
            summary.recording_dropped = recorded.dropped;
            summary.recording_failure = recorded.failure;
        });
        both(trained, recorded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_keeps_the_first_error_and_says_the_second() {
        let failed = |what: &str| -> Result<()> { Err(anyhow!("{what}")) };
        assert_eq!(both(Ok(1), Ok(2)).unwrap(), 2);
        assert_eq!(
            both(failed("blocked"), Ok(2)).unwrap_err().to_string(),
            "blocked"
        );
        assert_eq!(
            both(Ok(1), failed("disk full")).unwrap_err().to_string(),
            "disk full"
        );
        assert_eq!(
            both(failed("blocked"), failed("disk full"))
                .unwrap_err()
                .to_string(),
            "blocked; and then: disk full"
        );
    }
}
