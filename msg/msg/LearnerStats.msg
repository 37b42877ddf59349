# The learner's counters and learning figures, published once a second.
std_msgs/Header header
uint64 env_steps
uint64 updates
uint64 episodes
float64 last_episode_return
float64 q1_loss
float64 q2_loss
float64 v_loss
float64 policy_loss
float64 ratio_loss
float64 alpha_loss
float64 alpha
# The alpha-skew Jensen-Shannon divergence estimate between the policy and the buffer.
float64 js_divergence
float64 policy_entropy
float64 updates_per_s
# Messages that could not be joined, one counter per reason; none of them was stored.
uint64 dropped_lost
uint64 dropped_late
uint64 dropped_duplicate
uint64 dropped_stale
uint64 dropped_wrong_size
uint64 dropped_not_finite
# Updates refused because their results were not finite (they changed nothing), the
# transitions removed from the replay buffer for causing them, and whether learning has
# stopped after too many refusals in a row (acting goes on with the last finite policy).
uint64 updates_discarded
uint64 transitions_removed
bool learning_halted
# Robot-stack mode: an observation's arrival to the command it led to going out, over the run
# so far, in microseconds (0 on the dac_msgs side and before the first command).
float64 command_latency_p50_us
float64 command_latency_p99_us
# What the node could not keep, and goes on without: messages the bag did not get (its queue
# full, or the recording stopped), whether the recording stopped on a failed write (a full
# disk), transitions training could not take in real time (its queue full; the bag has them),
# and checkpoints that could not be written (the previous one stays loadable).
uint64 recording_dropped
bool recording_stopped
uint64 training_dropped
uint64 checkpoints_failed
# Messages that did not decode as their type (or EnvInfos the learner refused), not stored:
# counted apart from dropped_wrong_size since this field came, last, so that a reader built from
# the earlier definition still reads every field before it.
uint64 dropped_malformed
