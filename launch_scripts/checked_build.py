"""Reads `cargo test --no-run --message-format=json-diagnostic-rendered-ansi` on stdin: shows
this package's diagnostics (rustc's and, under clippy-driver, clippy's) on stderr and fails if
there is any, so that a warning fails the test command as `-D warnings` would; prints the path of
the test executable named by the argument (e.g. `learning`) on stdout."""

import json
import sys

PACKAGE = "dac"


def ours(message: dict) -> bool:
    # "path+file:///work/main#dac@0.1.0"; the vendored crates are other packages.
    return message.get("package_id", "").split("#")[-1].split("@")[0] == PACKAGE


def main() -> int:
    wanted = sys.argv[1]
    diagnostics = 0
    executable = None
    for line in sys.stdin:
        message = json.loads(line)
        reason = message.get("reason")
        if reason == "compiler-message" and ours(message):
            rendered = message["message"].get("rendered") or ""
            # The summary line ("N warnings emitted") is a message of its own, with no code.
            if message["message"].get("level") in ("warning", "error") and message["message"].get("spans"):
                diagnostics += 1
            sys.stderr.write(rendered)
        elif reason == "compiler-artifact" and message["target"]["name"] == wanted and message.get("executable"):
            executable = message["executable"]
    if diagnostics:
        print(f"test: {diagnostics} warnings or errors in {PACKAGE} (warnings fail the test command)", file=sys.stderr)
        return 1
    if executable is None:
        print(f"test: no test executable named {wanted!r} was built", file=sys.stderr)
        return 1
    print(executable)
    return 0


if __name__ == "__main__":
    sys.exit(main())
