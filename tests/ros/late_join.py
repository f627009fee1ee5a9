#!/usr/bin/env python3
"""Runs inside a private network namespace (tests/ros_node.rs starts it with `unshare -n`
and brings lo up with multicast first): starts `stpr node`, waits until it says it has
published, then runs the peer, so the peer joins late. Prints the peer's JSON line, or a
JSON line saying what went wrong; exits with the peer's code (3 when the node failed).

Usage: late_join.py NODE_ARGV_JSON PEER_ARGV_JSON TIMEOUT_S
"""

import json
import queue
import subprocess
import sys
import threading


def main():
    node_argv = json.loads(sys.argv[1])
    peer_argv = json.loads(sys.argv[2])
    timeout = float(sys.argv[3])
    node = subprocess.Popen(node_argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = queue.Queue()
    err = []

    def pump(stream, sink):
        for line in stream:
            sink(line.rstrip("\n"))
        sink(None)

    threading.Thread(target=pump, args=(node.stdout, lines.put), daemon=True).start()
    threading.Thread(target=pump, args=(node.stderr, lambda l: l is not None and err.append(l)), daemon=True).start()
    said = []
    published = None
    try:
        while True:
            try:
                line = lines.get(timeout=timeout)
            except queue.Empty:
                break
            if line is None:
                break
            said.append(line)
            if line.startswith("stpr node: published"):
                published = line
                break
        if published is None:
            print(json.dumps({"node_failed": True, "stdout": said, "stderr": err[-20:], "exit": node.poll()}))
            return 3
        peer = subprocess.run(peer_argv, capture_output=True, text=True, timeout=timeout)
        sys.stderr.write(peer.stderr)
        out = peer.stdout.strip().splitlines()
        print(out[-1] if out else json.dumps({"peer_said_nothing": True, "exit": peer.returncode}))
        alive = node.poll() is None
        if not alive:
            print(json.dumps({"node_died": True, "stderr": err[-20:]}))
            return 4
        return peer.returncode
    finally:
        if node.poll() is None:
            node.terminate()
            try:
                node.wait(timeout=10)
            except subprocess.TimeoutExpired:
                node.kill()


if __name__ == "__main__":
    sys.exit(main())
