//! Two streams of messages, each in its own arrival order, taken as one in the order they
//! arrived: a look-ahead of one message per stream, the earlier one first. The learner reads
//! observations and rewards from two DDS readers; when it falls behind, taking one reader's
//! backlog whole before the other's would put each step's reward behind its env's later
//! observations, past the join's window, and turn a stall into drops.

/// One message of either stream.
#[derive(Debug, Clone, PartialEq)]
pub enum Arrived<A, B> {
    First(A),
    Second(B),
}

/// The look-ahead: at most one message of each stream, with when it arrived.
#[derive(Debug)]
pub struct ArrivalOrder<A, B, T> {
    first: Option<(A, T)>,
    second: Option<(B, T)>,
}

impl<A, B, T> Default for ArrivalOrder<A, B, T> {
    fn default() -> Self {
        Self {
            first: None,
            second: None,
        }
    }
}

impl<A, B, T: Ord> ArrivalOrder<A, B, T> {
    /// The earliest message of the two streams (`take_first` and `take_second` are asked for
    /// the next one where none is held); the first stream's on a tie. None when both are empty.
    pub fn next(
        &mut self,
        take_first: impl FnOnce() -> Option<(A, T)>,
        take_second: impl FnOnce() -> Option<(B, T)>,
    ) -> Option<Arrived<A, B>> {
        if self.first.is_none() {
            self.first = take_first();
        }
        if self.second.is_none() {
            self.second = take_second();
        }
        match (self.first.take(), self.second.take()) {
            (None, None) => None,
            (Some(first), Some((second, at))) if at < first.1 => {
                self.first = Some(first);
                Some(Arrived::Second(second))
            }
            (Some((first, _)), second) => {
                self.second = second;
                Some(Arrived::First(first))
            }
            (None, Some((second, _))) => Some(Arrived::Second(second)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::join::{DropCounts, Joiner};
    use crate::protocol::msgs::{Observation, Reward};
    use std::collections::VecDeque;

    /// Messages with the order of their arrival as their time.
    type Queue<M> = VecDeque<(M, u32)>;

    /// A sim's 40 steps as they arrive: observation, then its reward, step after step.
    fn backlog() -> (Queue<Observation>, Queue<Reward>) {
        let observation = |step: u32| Observation {
            step,
            data: vec![0.1; 4],
            applied_action: if step == 0 { vec![] } else { vec![0.5] },
            ..Observation::default()
        };
        let reward = |step: u32| Reward {
            step,
            reward: 1.0,
            ..Reward::default()
        };
        let observations = (0..=40).map(|s| (observation(s), 2 * s)).collect();
        let rewards = (1..=40).map(|s| (reward(s), 2 * s + 1)).collect();
        (observations, rewards)
    }

    #[test]
    fn messages_come_out_in_the_order_they_arrived() {
        let (mut a, mut b) = (
            VecDeque::from([(1, 1), (3, 3), (4, 4)]),
            VecDeque::from([(2, 2), (5, 5)]),
        );
        let mut order = ArrivalOrder::default();
        let mut out = Vec::new();
        while let Some(next) = order.next(|| a.pop_front(), || b.pop_front()) {
            out.push(next);
        }
        use Arrived::{First, Second};
        assert_eq!(out, [First(1), Second(2), First(3), First(4), Second(5)]);
    }

    #[test]
    fn a_backlog_taken_in_arrival_order_joins_whole_and_one_topic_first_does_not() {
        let (mut observations, mut rewards) = backlog();
        let mut joiner = Joiner::new(4, 1);
        let mut order = ArrivalOrder::default();
        let mut stored = 0;
        while let Some(next) = order.next(|| observations.pop_front(), || rewards.pop_front()) {
            let joined = match next {
                Arrived::First(obs) => joiner.on_observation(&obs),
                Arrived::Second(reward) => joiner.on_reward(&reward),
            };
            stored += usize::from(joined.transition().is_some());
        }
        assert_eq!((stored, joiner.drops.clone()), (40, DropCounts::default()));

        // The whole backlog of observations, then the rewards': past the window, lost and late.
        let (observations, rewards) = backlog();
        let mut joiner = Joiner::new(4, 1);
        let mut stored = 0;
        for (obs, _) in &observations {
            stored += usize::from(joiner.on_observation(obs).transition().is_some());
        }
        for (reward, _) in &rewards {
            stored += usize::from(joiner.on_reward(reward).transition().is_some());
        }
        assert!(
            stored < 40 && joiner.drops.lost > 0,
            "{stored} {:?}",
            joiner.drops
        );
    }
}
