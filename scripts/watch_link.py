#!/usr/bin/env python3
"""Watch the loop across pendulum-link from any host with zenoh's Python binding.

    python3 scripts/watch_link.py --connect tcp/HOST:7447 [--domain D | --key-prefix P]
                                  [--count N] [--timeout-s S] [--csv FILE] [--quiet]

Subscribes to <prefix>/state and <prefix>/torque (prefix: pendulum-rt/<domain>, as
pendulum-link's --key-prefix) and decodes each payload in the byte form of common::linkwire
(docs/TWO_HOSTS.md, "The payload"): a state is 88 bytes, struct "<4Q5d4I"; a torque 96 bytes,
struct "<6Q3d6I"; layout_version must be 5. A payload of another length or version is counted
as refused, never decoded. It prints one line per sample (unless --quiet), and at the end one
summary line and, with --csv, every sample it decoded (kind, seq, the fields). It stops after
--count samples of each kind (0: until SIGINT or --timeout-s), or after --timeout-s seconds.
Exit status: 0 when it decoded at least one state and one torque and refused nothing, 1
otherwise, 2 on a bad argument or a missing zenoh module (pip install eclipse-zenoh==1.10.2;
the version pendulum-link is built with).

Needs a zenoh peer or router to connect to: pendulum-link on the plant's host (--listen
tcp/0.0.0.0:7447) forwards what it publishes and what it receives to the sessions connected
to it. Nothing here is in the loop's path: a slow watcher cannot delay a sample.
"""

import argparse
import json
import signal
import struct
import sys
import threading
import time

WIRE_VERSION = 5
STATE = struct.Struct("<4Q5d4I")
TORQUE = struct.Struct("<6Q3d6I")
STATE_FIELDS = ("seq", "publish_ns", "period_ns", "incarnation", "theta", "theta_dot", "y",
                "omega0", "u_applied", "model", "layout_version", "flags", "skipped_periods")
TORQUE_FIELDS = ("seq", "session", "incarnation", "state_recv_ns", "publish_ns", "compute_ns",
                 "u", "r", "du", "qp_sweeps", "flags", "layout_version", "refusal", "skipped",
                 "_reserved")
assert STATE.size == 88 and TORQUE.size == 96


def decode(kind, payload):
    """The sample as a dict, or the reason it is refused."""
    layout, names = (STATE, STATE_FIELDS) if kind == "state" else (TORQUE, TORQUE_FIELDS)
    if len(payload) != layout.size:
        return None, f"{kind} payload of {len(payload)} bytes, the layout has {layout.size}"
    sample = dict(zip(names, layout.unpack(payload)))
    if sample["layout_version"] != WIRE_VERSION:
        return None, f"{kind} layout version {sample['layout_version']}, this watcher reads {WIRE_VERSION}"
    return sample, None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                    help="zenoh endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--domain", help="the loop's domain (prefix pendulum-rt/<domain>)")
    ap.add_argument("--key-prefix", help="the links' --key-prefix instead of --domain")
    ap.add_argument("--count", type=int, default=0,
                    help="stop after this many samples of each kind (0: no limit)")
    ap.add_argument("--timeout-s", type=float, default=0.0, help="stop after this long (0: never)")
    ap.add_argument("--csv", metavar="FILE", help="write every decoded sample here")
    ap.add_argument("--quiet", action="store_true", help="no line per sample")
    a = ap.parse_args()
    if bool(a.domain) == bool(a.key_prefix):
        ap.error("give exactly one of --domain and --key-prefix")
    if a.count < 0 or a.timeout_s < 0:
        ap.error("--count and --timeout-s must be >= 0")
    try:
        import zenoh
    except ImportError as e:
        print(f"watch_link.py: error: zenoh's Python binding is not installed ({e}): "
              "pip install eclipse-zenoh==1.10.2", file=sys.stderr)
        return 2
    prefix = a.key_prefix or f"pendulum-rt/{a.domain}"

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps(a.connect))
    conf.insert_json5("scouting/multicast/enabled", "false")

    lock = threading.Lock()
    done = threading.Event()
    seen = {"state": [], "torque": []}
    refused = []

    def on_sample(sample):
        kind = str(sample.key_expr).rsplit("/", 1)[-1]
        if kind not in seen:
            return
        s, why = decode(kind, sample.payload.to_bytes())
        with lock:
            if why is not None:
                refused.append(why)
                print(f"watch_link.py: refused: {why}", file=sys.stderr)
                return
            seen[kind].append(s)
            if not a.quiet:
                if kind == "state":
                    print(f"state  seq {s['seq']:>6}  theta {s['theta']:+.6f} rad  "
                          f"u_applied {s['u_applied']:+.4f} N·m  flags {s['flags']}", flush=True)
                else:
                    print(f"torque seq {s['seq']:>6}  u {s['u']:+.6f} N·m  r {s['r']:+.4f}  "
                          f"compute {s['compute_ns']} ns  flags {s['flags']}", flush=True)
            if a.count and all(len(v) >= a.count for v in seen.values()):
                done.set()

    signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    started = time.monotonic()
    with zenoh.open(conf) as session:
        subs = [session.declare_subscriber(f"{prefix}/{k}", on_sample) for k in ("state", "torque")]
        print(f"watch_link.py: watching {prefix}/state and {prefix}/torque via "
              f"{', '.join(a.connect)}", file=sys.stderr, flush=True)
        done.wait(a.timeout_s if a.timeout_s > 0 else None)
        for sub in subs:
            sub.undeclare()
    with lock:
        ns, nt, nr = len(seen["state"]), len(seen["torque"]), len(refused)
        if a.csv:
            with open(a.csv, "w") as f:
                f.write("kind,seq,theta,u_applied,u,r,flags\n")
                for s in seen["state"]:
                    f.write(f"state,{s['seq']},{s['theta']!r},{s['u_applied']!r},,,{s['flags']}\n")
                for s in seen["torque"]:
                    f.write(f"torque,{s['seq']},,,{s['u']!r},{s['r']!r},{s['flags']}\n")
    print(f"watch_link.py: {ns} states and {nt} torques decoded, {nr} refused, in "
          f"{time.monotonic() - started:.1f} s", file=sys.stderr)
    return 0 if ns > 0 and nt > 0 and nr == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
