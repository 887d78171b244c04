#!/usr/bin/env python3
"""One sample's way through the tunnels, per cycle, from `perf trace -T` of both tunnels
(scripts/run_two_hosts.sh --tunnel-wrap "perf trace -T -o DIR/ptrace-{host}.txt -e
epoll_wait,write,sendto,recvfrom --"). Both hosts share this machine's clock, so the stamps of
A and B compare directly.

  hops.py DIR [A_TCP A_WAKE A_PUT A_DELIVER A_EPOLL B_TCP B_WAKE B_PUT B_DELIVER B_EPOLL]
  (DIR/ptrace-A.txt[.xz], DIR/ptrace-B.txt[.xz]; the file descriptors, read off the trace as
  README.md says; without them only the spins are printed, which needs epoll_wait alone)
  hops.py DIR --phases A_EPOLL A_DRAIN_FDS A_BRIDGE_FDS B_EPOLL B_DRAIN_FDS B_BRIDGE_FDS
  (each spin of the main thread split at its first receive on an event bridge's listener:
  from the wake listeners' drain to it, discover() and the sample bridges' propagation, which
  makes no system call but the put's wake; from it to the next wait, the event bridges'
  propagation; FDS comma-separated)

Prints, per hop, the median/min/max over the cycles, in ms, and the tunnels' spins (main
thread: from an epoll_wait's return to the next epoll_wait's entry)."""
import lzma, os, re, statistics, sys

line_re = re.compile(r"^\s*([0-9.]+) \(\s*([0-9.]*)(?: ms)?\s*\): ([A-Za-z0-9_-]+)/(\d+) +(\.\.\. \[continued\]: )?([a-z_0-9]+)\((.*?)\)\s+(?:\.\.\.|= (-?\d+))")

def load(path):
    ev = []
    pending = {}
    if not os.path.exists(path) and os.path.exists(path + ".xz"):
        path += ".xz"
    f = lzma.open(path, "rt") if path.endswith(".xz") else open(path)
    for l in f:
        m = line_re.match(l)
        if not m:
            continue
        ts, dur, comm, tid, cont, call, args, ret = m.groups()
        if dur == "":
            pending[tid] = (call, args)  # unfinished: its [continued] line carries the duration
            continue
        if cont:
            # the continued line has the start time and the duration, the entry line the arguments
            c, a = pending.pop(tid, (call, ""))
            args = a if c == call else ""
        ts, dur = float(ts), float(dur)
        fd = re.search(r"(?:fd|epfd): (\d+)", args or "")
        ln = re.search(r"len: (\d+)", args or "")
        ev.append(dict(t=ts, end=ts + dur, dur=dur, comm=comm, tid=int(tid), call=call,
                       fd=int(fd.group(1)) if fd else None, ret=int(ret) if ret else None,
                       len=int(ln.group(1)) if ln else None))
    ev.sort(key=lambda e: e["t"])
    return ev

def main():
    d = sys.argv[1]
    # fds: A: tcp, wake-notifier (rx -> main), put-waker (main -> tx), deliver (main -> plant),
    #      main epoll; B likewise
    A, B = load(f"{d}/ptrace-A.txt"), load(f"{d}/ptrace-B.txt")
    a_main = min(e["tid"] for e in A if e["comm"].startswith("iox2"))
    b_main = min(e["tid"] for e in B if e["comm"].startswith("iox2"))
    if len(sys.argv) > 2 and sys.argv[2] == "--phases":
        a = sys.argv[3:9]
        fds = lambda x: {int(v) for v in x.split(",")}
        for name, ev, main_tid, ep, drain, bridge in (("A", A, a_main, int(a[0]), fds(a[1]), fds(a[2])),
                                                     ("B", B, b_main, int(a[3]), fds(a[4]), fds(a[5]))):
            phases(name, ev, main_tid, ep, drain, bridge)
        return
    if len(sys.argv) < 12:
        spins(A, a_main, B, b_main, None, None)
        return
    (a_tcp, a_wake, a_put, a_deliver, a_ep, b_tcp, b_wake, b_put, b_deliver, b_ep) = map(int, sys.argv[2:12])

    def pick(ev, pred):
        return [e for e in ev if pred(e)]
    a_epoll = pick(A, lambda e: e["tid"] == a_main and e["call"] == "epoll_wait" and e["fd"] == a_ep)
    b_epoll = pick(B, lambda e: e["tid"] == b_main and e["call"] == "epoll_wait" and e["fd"] == b_ep)
    a_put_ev = pick(A, lambda e: e["tid"] == a_main and e["call"] == "write" and e["fd"] == a_put)
    a_tx = pick(A, lambda e: e["call"] == "sendto" and e["fd"] == a_tcp and (e["len"] or 0) >= 60)
    b_rx = pick(B, lambda e: e["call"] == "recvfrom" and e["fd"] == b_tcp and (e["ret"] or 0) >= 60)
    b_sig = pick(B, lambda e: e["call"] == "sendto" and e["fd"] == b_wake)
    b_del = pick(B, lambda e: e["tid"] == b_main and e["call"] == "sendto" and e["fd"] == b_deliver)
    b_put_ev = pick(B, lambda e: e["tid"] == b_main and e["call"] == "write" and e["fd"] == b_put)
    b_tx = pick(B, lambda e: e["call"] == "sendto" and e["fd"] == b_tcp and (e["len"] or 0) >= 60)
    a_rx = pick(A, lambda e: e["call"] == "recvfrom" and e["fd"] == a_tcp and (e["ret"] or 0) >= 60)
    a_sig = pick(A, lambda e: e["call"] == "sendto" and e["fd"] == a_wake)
    a_del = pick(A, lambda e: e["tid"] == a_main and e["call"] == "sendto" and e["fd"] == a_deliver)

    def first_after(lst, t, key="t"):
        for e in lst:
            if e[key] >= t:
                return e
        return None
    def last_before(lst, t, key="end"):
        best = None
        for e in lst:
            if e[key] <= t:
                best = e
            else:
                break
        return best

    hops = {k: [] for k in ["A: wake -> put (spin: discover + propagate)", "A: put -> on the wire (zenoh tx)",
                            "A->B: tcp (send -> recv)", "B: recv -> wake signal (zenoh rx, callback)",
                            "B: signal -> main thread awake (the spin in progress, or the poll)",
                            "B: awake -> state delivered (spin: discover + propagate)",
                            "B: delivered -> torque put (controller + B's next wake and spin)",
                            "B: put -> on the wire (zenoh tx)", "B->A: tcp (send -> recv)",
                            "A: recv -> wake signal (zenoh rx, callback)",
                            "A: signal -> main thread awake (the spin in progress, or the poll)",
                            "A: awake -> torque delivered (spin: discover + propagate)",
                            "total: A wake -> torque delivered"]}
    n = 0
    for d_ev in a_del:
        # walk back from the torque delivered to the plant
        t_adel = d_ev["t"]
        asig = last_before(a_sig, t_adel, "t"); arx = asig and last_before(a_rx, asig["t"], "t")
        btx = arx and last_before(b_tx, arx["t"], "t"); bput = btx and last_before(b_put_ev, btx["t"], "t")
        bdel = bput and last_before(b_del, bput["t"], "t"); bsig = bdel and last_before(b_sig, bdel["t"], "t")
        brx = bsig and last_before(b_rx, bsig["t"], "t"); atx = brx and last_before(a_tx, brx["t"], "t")
        aput = atx and last_before(a_put_ev, atx["t"], "t")
        awake = aput and last_before(a_epoll, aput["t"], "end")
        if not all([asig, arx, btx, bput, bdel, bsig, brx, atx, aput, awake]):
            continue
        if t_adel - awake["end"] > 80:  # not one cycle's chain
            continue
        bawake = first_after(b_epoll, bsig["t"], "end")
        aawake = first_after(a_epoll, asig["t"], "end")
        if bawake is None or aawake is None or bawake["end"] > bdel["t"] or aawake["end"] > t_adel:
            continue
        vals = [aput["t"] - awake["end"], atx["t"] - aput["t"], brx["t"] - atx["t"], bsig["t"] - brx["t"],
                bawake["end"] - bsig["t"], bdel["t"] - bawake["end"], bput["t"] - bdel["t"], btx["t"] - bput["t"],
                arx["t"] - btx["t"], asig["t"] - arx["t"], aawake["end"] - asig["t"], t_adel - aawake["end"],
                t_adel - awake["end"]]
        for k, v in zip(hops, vals):
            hops[k].append(v)
        n += 1
    print(f"cycles with a complete chain: {n} of {len(a_del)} torque deliveries on A\n")
    print("| hop | median ms | min ms | max ms |\n|---|---|---|---|")
    for k, v in hops.items():
        if v:
            print(f"| {k} | {statistics.median(v):.3f} | {min(v):.3f} | {max(v):.3f} |")
    spins(A, a_main, B, b_main, a_ep, b_ep)

def phases(name, ev, main_tid, ep, drain, bridge):
    m = [e for e in ev if e["tid"] == main_tid]
    waits = [j for j, e in enumerate(m) if e["call"] == "epoll_wait" and e["fd"] == ep]
    disc, prop = [], []
    for j, k in zip(waits, waits[1:]):
        seg = m[j + 1:k]
        dr = [x for x in seg if x["call"] == "recvfrom" and x["fd"] in drain]
        br = [x for x in seg if x["call"] == "recvfrom" and x["fd"] in bridge]
        if dr and br and br[0]["t"] > dr[-1]["end"]:
            disc.append(br[0]["t"] - dr[-1]["end"])
            prop.append(m[k]["t"] - br[0]["t"])
    q = lambda v, p: sorted(v)[int(p * len(v))]
    print(f"tunnel {name}: {len(disc)} spins split; drain -> first event-bridge receive (discover() + sample bridges) median {statistics.median(disc):.3f} ms "
          f"(p10 {q(disc, 0.1):.3f}, p90 {q(disc, 0.9):.3f}); then the event bridges, median {statistics.median(prop):.3f} ms "
          f"(p10 {q(prop, 0.1):.3f}, p90 {q(prop, 0.9):.3f})\n")

def spins(A, a_main, B, b_main, a_ep, b_ep):
    """The main thread's spins: from an epoll_wait's return to its next epoll_wait (the
    waitset's; with a_ep/b_ep None, every epoll_wait of the main thread)."""
    for name, ev, main_tid, epfd in (("A", A, a_main, a_ep), ("B", B, b_main, b_ep)):
        ep = [e for e in ev if e["tid"] == main_tid and e["call"] == "epoll_wait" and (epfd is None or e["fd"] == epfd)]
        spins = [b["t"] - a["end"] for a, b in zip(ep, ep[1:])]
        span_s = (ep[-1]["end"] - ep[0]["t"]) / 1e3
        busy = sum(spins) / 1e3
        print(f"\ntunnel {name}: {len(spins)} spins in {span_s:.1f} s ({len(spins) / span_s:.0f}/s); spin median "
              f"{statistics.median(spins):.3f} ms, p90 {sorted(spins)[int(0.9 * len(spins))]:.3f} ms, max {max(spins):.3f} ms; "
              f"main thread busy {100 * busy / span_s:.1f} % of the span")
main()
