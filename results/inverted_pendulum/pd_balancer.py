"""A scripted controller of a robot stack, and what `ros2 bag record` would keep of it.

An rclpy node balances InvertedPendulum-v5 served by the robot-stack sim (`dac sim --task
InvertedPendulum-v5 -p interface:=joint_state`): on each sensor_msgs/JointState it sends the
effort command (std_msgs/Float64MultiArray) of a PD law on the cart and the pole,

    u = clip(1 x + 10 theta + 1 x' + 1 theta' + noise, -3, 3),   noise ~ N(0, sigma^2),

which with sigma = 0.8 N keeps the pole up for 580 steps an episode on average (from 209 to
1000): a fair controller, with falls. With `--random P` a share P of the commands is drawn
uniformly in [-3, 3] instead, so that the log also shows what other actions do (the runs of
pretrain_runs.sh use 0.3: trained on offline, a log of the PD law alone leads DAC to actions it
never saw; measured on seed 0, 5000 steps, 5000 updates: evaluation 24.4 -> 2.0 without the
random share, 24.4 -> 791 with it). It logs the states, the task's rewards and done
flags and its own commands into a rosbag2 MCAP bag with rosbags' writer, each at the time it
saw it, the CDR bytes as they came: a robot stack's log for `dac bag ... --robot` and
`dac learner --pretrain ... --pretrain-from robot`.

Run with the rclpy environment (tests/python/rclpy_helpers.py):
    .venv/bin/python tests/python/rclpy_helpers.py run -- .venv/bin/python \\
        results/inverted_pendulum/pd_balancer.py --out BAG --steps 5000 --seed 0
"""

import argparse
import time

import numpy as np
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray

GAINS = np.array([1.0, 10.0, 1.0, 1.0])  # x, theta, x', theta'
LIMIT = 3.0
TOPICS = {
    "state": ("/dac/joint_states", JointState, "sensor_msgs/msg/JointState"),
    "reward": ("/dac/robot_reward", Float64, "std_msgs/msg/Float64"),
    "done": ("/dac/robot_done", Bool, "std_msgs/msg/Bool"),
    "command": ("/dac/forward_effort_controller/commands", Float64MultiArray, "std_msgs/msg/Float64MultiArray"),
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the bag folder to write (must not exist)")
    parser.add_argument("--steps", type=int, default=5000, help="commands to send")
    parser.add_argument("--sigma", type=float, default=0.8, help="the command noise's deviation, N")
    parser.add_argument("--random", type=float, default=0.0, help="the share of commands drawn uniformly in [-3, 3] instead")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    store = get_typestore(Stores.ROS2_HUMBLE)
    rclpy.init()
    node = rclpy.create_node("pd_balancer", namespace="/dac")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    with Writer(args.out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {k: writer.add_connection(topic, name, typestore=store) for k, (topic, _, name) in TOPICS.items()}

        def log(kind, message):
            writer.write(connections[kind], time.time_ns(), serialize_message(message))

        commands = node.create_publisher(Float64MultiArray, TOPICS["command"][0], qos)
        sent = [0]

        def on_state(state):
            log("state", state)
            at = {name: i for i, name in enumerate(state.name)}
            x, theta = (state.position[at[j]] for j in ("slider", "hinge"))
            xd, thetad = (state.velocity[at[j]] for j in ("slider", "hinge"))
            u = float(np.clip(GAINS @ [x, theta, xd, thetad] + args.sigma * rng.normal(), -LIMIT, LIMIT))
            if rng.random() < args.random:
                u = float(rng.uniform(-LIMIT, LIMIT))
            command = Float64MultiArray(data=[u])
            commands.publish(command)
            log("command", command)
            sent[0] += 1

        # Rewards and done flags subscribed first: when they and a state are both waiting, the
        # executor takes them first, in the order the sim sent them.
        node.create_subscription(Float64, TOPICS["reward"][0], lambda m: log("reward", m), qos)
        node.create_subscription(Bool, TOPICS["done"][0], lambda m: log("done", m), qos)
        node.create_subscription(JointState, TOPICS["state"][0], on_state, qos)
        deadline = time.monotonic() + 30 + args.steps / 20
        while sent[0] < args.steps and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.5)
    node.destroy_node()
    rclpy.shutdown()
    print(f"{sent[0]} commands sent; bag in {args.out}")
    if sent[0] < args.steps:
        raise SystemExit("the robot did not answer in time")


if __name__ == "__main__":
    main()
