"""mcap-ros2-support decoding a bag, for `dac bench record`.

Runs as a helper process so that its rounds interleave with the Rust rebuild's: it prints
{"ready": true}, then for every "round" line on stdin decodes every message of every .mcap file
of the bag folder (in file order, as `dac bag rebuild` reads them) and prints
{"messages": n, "seconds": s}. Time is the thread's CPU time, as on the Rust side; the decoded
messages are kept until the round ends, as the rebuild keeps its transitions.
"""

import argparse
import json
import sys
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def decode_all(files):
    decoded = []
    for path in files:
        with open(path, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, _channel, _message, ros_msg in reader.iter_decoded_messages(log_time_order=False):
                decoded.append(ros_msg)
    return decoded


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--bag", required=True, help="a bag folder")
    args = parser.parse_args()
    files = sorted(Path(args.bag).glob("*.mcap"))
    if not files:
        sys.exit(f"no .mcap files in {args.bag}")
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        if line.strip() != "round":
            break
        start = time.thread_time()
        decoded = decode_all(files)
        seconds = time.thread_time() - start
        print(json.dumps({"messages": len(decoded), "seconds": seconds}), flush=True)


if __name__ == "__main__":
    main()
