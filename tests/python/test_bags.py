"""Bags against independent MCAP readers and writers.

`dac env play --record` writes a bag the way a sim and a learner exchange messages (env_info,
observation, action, reward, transitions); rosbags (0.11.9) must open the bag folder and decode
every message with types registered from msg/, mcap-ros2-support (0.6.0) must decode every
message of every file to the same values, and both must agree with what `dac` says it wrote.
The other way round, a bag written by rosbags' own writer (storage mcap) holding only the raw
topics, with a duplicate, log times out of file order, a missing reward and an observation
with both flags set, must rebuild (`dac bag rebuild --from-topics`) into exactly the transitions
computed here from the step protocol.
"""

import json
import subprocess

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from conftest import ROOT, dac_binary

MSG_DIR = ROOT / "msg" / "msg"
TASK = "InvertedPendulum-v5"


def typestore():
    """ROS 2 Humble's standard types plus dac_msgs from msg/."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    for path in sorted(MSG_DIR.glob("*.msg")):
        store.register(get_types_from_msg(path.read_text(), f"dac_msgs/msg/{path.stem}"))
    return store


def dac(*args):
    out = subprocess.run([dac_binary(), *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A bag of 4 random-action episodes and what `dac env play` says it played."""
    bag = tmp_path_factory.mktemp("play") / "pendulum"
    report = json.loads(dac("env", "play", "--task", TASK, "--episodes", "4", "--seed", "3", "--record", str(bag), "--json"))
    return bag, report["episodes"]


def rosbags_messages(bag):
    """(topic, log time, decoded message) of every message, through rosbags' reader."""
    store = typestore()
    with Reader(bag) as reader:
        return [(c.topic, t, store.deserialize_cdr(raw, c.msgtype)) for c, t, raw in reader.messages()], list(reader.connections)


def floats(values):
    return np.asarray(values, dtype=np.float32).tobytes()


def test_rosbags_opens_the_bag_and_decodes_every_message(played):
    bag, episodes = played
    messages, connections = rosbags_messages(bag)
    counts = {c.topic: c.msgcount for c in connections}
    steps = sum(e["steps"] for e in episodes)
    assert counts == {"/dac/env_info": 1, "/dac/observation": steps + len(episodes), "/dac/action": steps, "/dac/reward": steps, "/dac/transitions": steps}
    assert len(messages) == sum(counts.values())
    qos = {c.topic: c.ext.offered_qos_profiles[0] for c in connections}
    assert (qos["/dac/transitions"].reliability.name, qos["/dac/transitions"].durability.name, qos["/dac/transitions"].depth) == ("RELIABLE", "VOLATILE", 10)
    assert qos["/dac/env_info"].durability.name == "TRANSIENT_LOCAL"

    info = next(m for topic, _, m in messages if topic == "/dac/env_info")
    assert (info.task, info.observation_size, info.action_size) == (TASK, 4, 1)
    # The transitions are the step protocol's join of the raw topics, field for field.
    observations = {(m.episode, m.step): m for topic, _, m in messages if topic == "/dac/observation"}
    rewards = {(m.episode, m.step): m.reward for topic, _, m in messages if topic == "/dac/reward"}
    transitions = [m for topic, _, m in messages if topic == "/dac/transitions"]
    for t in transitions:
        before, after = observations[(t.episode, t.step)], observations[(t.episode, t.step + 1)]
        assert floats(t.observation) == floats(before.data) and floats(t.next_observation) == floats(after.data)
        assert floats(t.action) == floats(after.applied_action) and np.all(np.abs(t.action) <= 1)
        assert (t.reward, t.terminated, t.truncated) == (rewards[(t.episode, t.step + 1)], after.terminated, after.truncated)
    # And they are what `dac env play` played: lengths and returns, summed in step order.
    for index, episode in enumerate(episodes):
        mine = [t for t in transitions if t.episode == index]
        assert len(mine) == episode["steps"]
        assert sum((t.reward for t in mine), 0.0) == episode["episode_return"]
        assert mine[-1].terminated == episode["terminated"]


def test_mcap_ros2_support_decodes_every_message_to_the_same_values(played):
    bag, _ = played
    via_rosbags, _ = rosbags_messages(bag)
    via_mcap = []
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                assert (schema.encoding, channel.message_encoding, message.data[:4]) == ("ros2msg", "cdr", b"\x00\x01\x00\x00")
                assert message.publish_time == decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
                via_mcap.append((channel.topic, message.log_time, decoded))
    assert len(via_mcap) == len(via_rosbags)
    by_topic = lambda ms: {topic: [(t, m) for tp, t, m in ms if tp == topic] for topic in {tp for tp, _, _ in ms}}
    rosbags_by_topic, mcap_by_topic = by_topic(via_rosbags), by_topic(via_mcap)
    assert rosbags_by_topic.keys() == mcap_by_topic.keys()
    for topic, expected in rosbags_by_topic.items():
        for (t1, a), (t2, b) in zip(expected, mcap_by_topic[topic], strict=True):
            assert t1 == t2
            for name in a.__dataclass_fields__:
                if name == "__msgtype__":
                    continue
                x, y = getattr(a, name), getattr(b, name)
                if name == "header":
                    assert (x.stamp.sec, x.stamp.nanosec, x.frame_id) == (y.stamp.sec, y.stamp.nanosec, y.frame_id)
                elif isinstance(x, np.ndarray):
                    assert x.tobytes() == np.asarray(y, dtype=x.dtype).tobytes(), f"{topic}.{name}"
                else:
                    assert x == y, f"{topic}.{name}"


def test_dac_replay_and_bag_info_agree_with_rosbags(played):
    bag, episodes = played
    returns = [e["episode_return"] for e in episodes]
    for extra in ([], ["--from-topics"]):
        summary = json.loads(dac("bag", "rebuild", str(bag), "--json", *extra))
        assert summary["transitions"] == sum(e["steps"] for e in episodes)
        assert (summary["episodes"], summary["episode_returns"]["0"], summary["return_last"]) == (4, returns, returns[-1])
        assert all(v == 0 for v in summary["drops"].values()) and summary["files"][0]["truncation"] is None
    text = dac("bag", "rebuild", str(bag))
    assert f"{summary['transitions']} transitions, 4 episodes" in text
    _, connections = rosbags_messages(bag)
    info = json.loads(dac("bag", "info", str(bag), "--json"))
    assert {t["name"]: t["messages"] for t in info["topics"]} == {c.topic: c.msgcount for c in connections}
    assert {t["type_name"] for t in info["topics"]} == {c.msgtype for c in connections}
    assert info["truncated"] is False


def step_messages(store):
    """A sim's raw messages as (log time, topic, message), in the order a recorder might hold
    them, and the transitions the step protocol makes of them, in the order they complete."""
    types = store.types
    header = lambda t: types["std_msgs/msg/Header"](types["builtin_interfaces/msg/Time"](t // 10**9, t % 10**9), "")
    obs_data = lambda e, s: np.array([e + 0.5, s * 0.1, -s / 3.0], dtype=np.float32)
    action = lambda e, s: np.array([np.float32(s) / 17, -0.5], dtype=np.float32)
    reward = lambda e, s: 1.0 / (s + 7 * e + 1)
    lengths = [14, 3]
    missing_reward = (0, 2)
    both_flags = 0
    messages, expected = [], []
    t = 1_000_000_000
    for e, length in enumerate(lengths):
        for s in range(length + 1):
            t += 1000
            ended = s == length
            term, trunc = (True, True) if ended and e == both_flags else (False, ended)
            applied = action(e, s) if s > 0 else np.array([], dtype=np.float32)
            obs = types["dac_msgs/msg/Observation"](header(t), 0, e, s, obs_data(e, s), applied, term, trunc)
            messages.append((t, "/sim/observation", obs))
            if s > 0:
                # Even steps' rewards arrive just before their observation, odd ones just after.
                rt = t - 10 if s % 2 == 0 else t + 10
                if (e, s) != missing_reward:
                    messages.append((rt, "/sim/reward", types["dac_msgs/msg/Reward"](header(t), 0, e, s, reward(e, s))))
                    done = max(t, rt)
                    expected.append((done, (0, e, s - 1, obs_data(e, s - 1), action(e, s), reward(e, s), obs_data(e, s), term, trunc)))
                messages.append((t - 500, "/sim/action", types["dac_msgs/msg/Action"](header(t), 0, e, s - 1, action(e, s))))
    # A duplicate of one observation, received again later.
    dup_time, _, dup = next(m for m in messages if m[1] == "/sim/observation" and m[2].step == 5)
    messages.append((dup_time + 200, "/sim/observation", dup))
    # The recorder holds the messages out of log-time order.
    order = np.random.default_rng(11).permutation(len(messages))
    return [messages[i] for i in order], [x for _, x in sorted(expected, key=lambda p: p[0])]


def test_a_bag_written_by_rosbags_rebuilds_into_the_transitions_computed_here(tmp_path):
    store = typestore()
    messages, expected = step_messages(store)
    bag = tmp_path / "foreign"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for topic, msgtype in [("/sim/observation", "dac_msgs/msg/Observation"), ("/sim/reward", "dac_msgs/msg/Reward"), ("/sim/action", "dac_msgs/msg/Action")]:
            connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
        for t, topic, message in messages:
            writer.write(connections[topic], t, store.serialize_cdr(message, message.__msgtype__))
    out = json.loads(dac("bag", "rebuild", str(bag), "--from-topics", "--json", "--transitions"))
    got = [
        (t["env_id"], t["episode"], t["step"], floats(t["observation"]), floats(t["action"]), t["reward"], floats(t["next_observation"]), t["terminated"], t["truncated"])
        for t in out["transition_list"]
    ]
    want = [(env, e, s, floats(o), floats(a), r, floats(n), term, trunc) for env, e, s, o, a, r, n, term, trunc in expected]
    assert got == want
    assert out["drops"] == {"lost": 1, "late": 0, "duplicate": 1, "stale": 0, "wrong_size": 0, "not_finite": 0, "malformed": 0}
    # Episode 0 lost a step but started and ended in the bag; its return sums what was stored.
    assert out["episodes"] == 2
    assert out["time_range"] == [min(m[0] for m in messages), max(m[0] for m in messages)]


def test_bad_input_is_a_clear_error(tmp_path):
    (tmp_path / "notes.txt").write_text("not a bag")
    for args, message in [
        (["bag", "rebuild", str(tmp_path / "missing")], "does not exist"),
        (["bag", "rebuild", str(tmp_path / "notes.txt")], "not an MCAP file"),
        (["bag", "info", str(tmp_path)], "holds no .mcap file"),
    ]:
        out = subprocess.run([dac_binary(), *args], capture_output=True, text=True, timeout=60)
        assert out.returncode != 0 and message in out.stderr, (args, out.stderr)
        assert "panicked" not in out.stderr


def test_the_sample_bag_opens_in_rosbags():
    messages, connections = rosbags_messages(ROOT / "bags" / "pendulum_random")
    assert {c.topic for c in connections} == {"/dac/env_info", "/dac/observation", "/dac/action", "/dac/reward", "/dac/transitions"}
    assert len(messages) == 94


def test_the_learner_sample_bag_opens_in_both_readers_and_replays_from_either_source():
    """bags/learner_pendulum is what `dac learner` records (bags/make_samples.sh): rosbags
    and mcap-ros2-support decode every message of it, and its transitions topic and the join of
    its raw topics give the same 300 transitions."""
    bag = ROOT / "bags" / "learner_pendulum"
    messages, connections = rosbags_messages(bag)
    counts = {c.topic: c.msgcount for c in connections}
    assert {"/dac/transitions", "/dac/stats", "/dac/env_info", "/dac/observation", "/dac/reward", "/dac/action"} <= counts.keys(), counts
    assert counts["/dac/transitions"] == 300 and len(messages) == sum(counts.values())
    decoded = 0
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            decoded += sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert decoded == len(messages)
    recorded = json.loads(dac("bag", "rebuild", str(bag), "--json", "--transitions"))
    joined = json.loads(dac("bag", "rebuild", str(bag), "--from-topics", "--json", "--transitions"))
    assert recorded["transitions"] == 300 and recorded["transition_list"] == joined["transition_list"]
    stored = [m for topic, _, m in messages if topic == "/dac/transitions"]
    assert [floats(t.observation) for t in stored] == [floats(t["observation"]) for t in recorded["transition_list"]]


def test_bench_record_reads_back_what_it_wrote_in_both_readers():
    """`dac bench record` fails unless its bag rebuilds into exactly the transitions it wrote and
    mcap-ros2-support (its reference, run as the bench runs it) decodes every message; and the
    hand-over it times is the learner's recording thread writing every transition."""
    report = json.loads(dac("bench", "record", "--pairs", "0", "--transitions", "3000", "--rounds", "1", "--json"))
    assert report["bench"] == "record" and report["transitions"] == 3000
    assert report["python_note"] is None and report["python_per_s"] > 0 and report["rebuild_vs_python"] > 0
    assert report["handover"]["queued"]["count"] == report["handover"]["made_only"]["count"] == 3000
    assert report["act_path"] is None and report["targets"]["act_path_p99_increase"] is None
    # A Transition of these sizes is ~215 bytes of CDR; zstd keeps about 60% of random floats.
    assert 100 < report["bytes_per_transition"] < 200, report["bytes_per_transition"]


def test_the_npz_export_holds_every_value_of_the_rebuild(played, tmp_path):
    bag, _ = played
    out = tmp_path / "played.npz"
    dac("bag", "export", str(bag), "--format", "npz", "--out", str(out))
    rebuilt = json.loads(dac("bag", "rebuild", str(bag), "--json", "--transitions"))["transition_list"]
    d = np.load(out)
    assert sorted(d.files) == sorted(["observations", "actions", "rewards", "next_observations", "terminals", "timeouts", "env_ids", "episodes", "steps"])
    f32 = lambda key: np.asarray([t[key] for t in rebuilt], dtype=np.float32)
    for name, key in [("observations", "observation"), ("actions", "action"), ("next_observations", "next_observation")]:
        assert d[name].dtype == np.float32 and d[name].tobytes() == f32(key).tobytes(), name
    assert d["rewards"].dtype == np.float64 and d["rewards"].tolist() == [t["reward"] for t in rebuilt]
    for name, key in [("terminals", "terminated"), ("timeouts", "truncated"), ("env_ids", "env_id"), ("episodes", "episode"), ("steps", "step")]:
        assert d[name].tolist() == [int(t[key]) for t in rebuilt], name
    assert d["terminals"].sum() + d["timeouts"].sum() >= 4, "every episode's end is marked"


def test_the_minari_export_loads_in_minari_with_every_value_of_the_rebuild(played, tmp_path, monkeypatch):
    import minari

    bag, _ = played
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dac("bag", "export", str(bag), "--format", "minari", "--out", str(tmp_path), "--dataset-id", "dac/played-v0")
    rebuilt = json.loads(dac("bag", "rebuild", str(bag), "--json", "--transitions"))
    dataset = minari.load_dataset("dac/played-v0")
    assert (dataset.total_episodes, dataset.total_steps) == (rebuilt["episodes"], rebuilt["transitions"])
    assert dataset.observation_space.shape == (4,) and dataset.action_space.shape == (1,)
    assert dataset.action_space.low.tolist() == [-1.0] and dataset.action_space.high.tolist() == [1.0]
    # The played episodes are whole and in order: each is the next run of transitions.
    transitions = iter(rebuilt["transition_list"])
    for episode in dataset.iterate_episodes():
        steps = [next(transitions) for _ in range(len(episode))]
        f32 = lambda key: np.asarray([t[key] for t in steps], dtype=np.float32)
        observations = np.concatenate([f32("observation")[:1], f32("next_observation")])
        assert episode.observations.dtype == np.float32 and episode.observations.tobytes() == observations.tobytes()
        assert episode.actions.tobytes() == f32("action").tobytes()
        assert episode.rewards.tolist() == [t["reward"] for t in steps]
        assert episode.terminations.tolist() == [t["terminated"] for t in steps]
        assert episode.truncations.tolist() == [t["truncated"] for t in steps]
        assert steps[-1]["terminated"] or steps[-1]["truncated"]
    assert next(transitions, None) is None
    # What Minari's own tools build on reads it too.
    assert len(list(dataset.sample_episodes(2))) == 2


def test_a_minari_export_refuses_a_bad_id_and_an_existing_dataset(played, tmp_path):
    bag, _ = played
    args = ["bag", "export", str(bag), "--format", "minari", "--out", str(tmp_path), "--dataset-id"]
    bad = subprocess.run([dac_binary(), *args, "no-version"], capture_output=True, text=True)
    assert bad.returncode != 0 and "name-vN" in bad.stderr, bad.stderr
    dac(*args, "dac/x-v0")
    again = subprocess.run([dac_binary(), *args, "dac/x-v0"], capture_output=True, text=True)
    assert again.returncode != 0 and "exists" in again.stderr, again.stderr
