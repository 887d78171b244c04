#!/usr/bin/env bash
# pendulum-rt: the tables of docs/results/two-hosts/engine/README.md, generated from the run
# directories committed there (issue 22: zenoh alone beside the loop's two-host runs).
#
#   scripts/engine_table.sh [DIR]        (default docs/results/two-hosts/engine)
#   scripts/engine_table.sh --into FILE [DIR]   replace FILE's block between the lines
#                                 <!-- engine_table --> and <!-- /engine_table --> with it
#   scripts/engine_table.sh --check FILE [DIR]  exit 1 if that block is not what it prints
#
# Every subdirectory of DIR with a ping.json (scripts/zenoh_pingpong.sh) is a row of the zenoh
# table: its settings, round trip min/p50/p90/p99/max in µs, lost pings, the CPU share of ping
# and pong (the last line of ping.log / pong.log), its time. Every subdirectory with a
# report.json and a link.txt (scripts/run_two_hosts.sh) is a row of the loop table: the tunnel's
# flags and wrap (link.txt), period, cycles, deadline misses, lost, controller losses, round
# trip (the plant's round_trip_ns) p50/p99/max and the count it has, each tunnel's CPU share
# (link.txt), the plant's wake probe's largest lateness (a machine stall shows there), final
# tracking error, whether the pendulum held (max |e| <= 1 rad, as
# pendulum-analyze's Run::fell), max |e| and its start time. Then a summary per setting (the
# run's name without its -N: ranges over its runs, fallen runs left out; the loop's round trip
# p50 over zenoh's), and the timeline's figures (timeline/*/hops.txt, phases.txt, spins.txt, as
# timeline/hops.py wrote them). Markdown on stdout.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
mode=print file=""
case "${1:-}" in
  -h|--help) sed -n '2,21p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  --into|--check)
    [ $# -ge 2 ] || { echo "engine_table.sh: error: $1 needs a FILE (e.g. docs/results/two-hosts/engine/README.md)" >&2; exit 2; }
    mode=${1#--}; file=$2; shift 2 ;;
esac
dir=${1:-$here/docs/results/two-hosts/engine}
exec python3 - "$dir" "$mode" "$file" <<'EOF'
import io, json, os, re, sys
root, mode, file = sys.argv[1], sys.argv[2], sys.argv[3]
out = io.StringIO()
def print(*a):
    out.write(" ".join(str(x) for x in a) + "\n")
subs = sorted(d for d in os.listdir(root) if os.path.isdir(os.path.join(root, d)))

def cpu_line(path):
    try:
        lines = [l for l in open(path) if "% of one CPU" in l]
    except OSError:
        return "—"
    m = re.search(r"([0-9.]+) % of one CPU", lines[-1]) if lines else None
    return f"{m.group(1)} %" if m else "—"

def ms(ns):
    return f"{ns / 1e6:.2f}"

print("### zenoh alone (`scripts/zenoh_pingpong.sh`), round trip in µs\n")
print("| run | publisher | lowlatency | pings | min | p50 | p90 | p99 | max | lost | CPU ping; pong | time (UTC) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for d in subs:
    p = os.path.join(root, d)
    f = os.path.join(p, "ping.json")
    if not os.path.isfile(f):
        continue
    j = json.load(open(f))
    rt = j["round_trip_us"]
    t = ""
    for l in open(os.path.join(p, "run.txt")):
        if l.startswith("time: "):
            t = l[6:].strip()
    print(f"| `{d}` | {j['publisher'].split(' ')[0]} | {str(j['lowlatency']).lower()} | {j['count']} | "
          f"{rt['min']:.0f} | {rt['p50']:.0f} | {rt['p90']:.0f} | {rt['p99']:.0f} | {rt['max']:.0f} | {j['lost']} | "
          f"{cpu_line(os.path.join(p, 'ping.log'))}; {cpu_line(os.path.join(p, 'pong.log'))} | {t} |")

print("\n### the loop across the tunnel (`scripts/run_two_hosts.sh --law ppid`), round trip in ms\n")
print("| run | tunnel flags | wrap | period | cycles | deadline misses | lost | controller losses | round trip p50 / p99 / max (count) | tunnel CPU A; B | probe wake max | final e | max \\|e\\| | pendulum | start (UTC) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for d in subs:
    p = os.path.join(root, d)
    rj, lt = os.path.join(p, "report.json"), os.path.join(p, "link.txt")
    if not (os.path.isfile(rj) and os.path.isfile(lt)):
        continue
    r = json.load(open(rj))
    link = open(lt).read()
    flags = re.search(r"^tunnel: \S+ (.*) \(reactive=\d\)$", link, re.M)
    wrap = re.search(r"^tunnel wrap: (.*)$", link, re.M)
    cpu = dict(re.findall(r"^tunnel ([AB]): .*?([0-9.]+) % of one CPU$", link, re.M))
    rt = r["histograms"]["round_trip_ns"]
    e = r["metrics"]["max_abs_e"]
    held = "held" if e is not None and e == e and abs(e) <= 1.0 else "**fell**: no result"
    sup = r.get("supervisor") or {}
    pr = r["histograms"].get("probe_wake_lateness_ns")
    probe = f"{pr['max'] / 1e6:.2f} ms" if pr else "—"
    print(f"| `{d}` | `{flags.group(1) if flags else '?'}` | {('`' + wrap.group(1) + '`') if wrap else '—'} | "
          f"{r['period_ns'] / 1e6:g} ms | {r['cycles']} | {r['deadline_misses']} | {r['lost_samples']} | "
          f"{sup.get('controller_losses', '—')} | {ms(rt['p50'])} / {ms(rt['p99'])} / {ms(rt['max'])} ({rt['count']}) | "
          f"{cpu.get('A', '—')} %; {cpu.get('B', '—')} % | {probe} | {r['metrics']['final_e']:.1e} | {e:.2f} | {held} | {r['start_time']} |")

# a summary per setting (the run's name without its trailing -N), ranges over its runs
groups = {}
for d in subs:
    g = re.sub(r"-\d+$", "", d)
    groups.setdefault(g, []).append(d)
print("\n### summary per setting (ranges over its runs)\n")
print("| setting | runs | round trip p50 | round trip p99 | deadline misses | tunnel CPU (each) | pendulums |")
print("|---|---|---|---|---|---|---|")
zen_p50 = {}
loop_p50 = {}
for g, ds in groups.items():
    p50, p99, miss, cpus, fell = [], [], [], [], 0
    kind = None
    for d in ds:
        p = os.path.join(root, d)
        if os.path.isfile(os.path.join(p, "ping.json")):
            kind = "zenoh"
            rt = json.load(open(os.path.join(p, "ping.json")))["round_trip_us"]
            p50.append(rt["p50"] / 1e3); p99.append(rt["p99"] / 1e3)
        elif os.path.isfile(os.path.join(p, "report.json")):
            kind = "loop"
            r = json.load(open(os.path.join(p, "report.json")))
            rt = r["histograms"]["round_trip_ns"]
            e = r["metrics"]["max_abs_e"]
            if not (e == e and abs(e) <= 1.0):
                fell += 1
                continue
            p50.append(rt["p50"] / 1e6); p99.append(rt["p99"] / 1e6); miss.append(r["deadline_misses"])
            cpus += [float(c) for c in re.findall(r"^tunnel [AB]: .*?([0-9.]+) % of one CPU$", open(os.path.join(p, "link.txt")).read(), re.M)]
    if kind is None:
        continue
    rng = lambda v, f: (f"{f(min(v))}–{f(max(v))}" if min(v) != max(v) else f(v[0])) if v else "—"
    msf = lambda x: f"{x:.2f} ms"
    if kind == "zenoh":
        zen_p50[g] = p50
    else:
        loop_p50[g] = p50
    held = f"{len(ds) - fell} of {len(ds)} held" if kind == "loop" else "—"
    print(f"| `{g}` | {len(ds)} | {rng(p50, msf)} | {rng(p99, msf)} | {rng(miss, str)} | {rng(cpus, lambda x: f'{x:.1f} %')} | {held} |")
print("\nLoop runs whose pendulum fell are left out of their ranges (no result).  ")
zd = zen_p50.get("zenoh-default", [])
for g in ("loop-100ms", "loop-10ms"):
    lp = loop_p50.get(g, [])
    if zd and lp:
        print(f"`{g}` round trip p50 / `zenoh-default` p50: {min(lp) / max(zd):.0f}–{max(lp) / min(zd):.0f}× "
              f"(the issue's goal: ≤ 2×).  ")

# the timeline's figures, as hops.py wrote them (timeline/*/hops.txt, spins.txt)
tl = os.path.join(root, "timeline")
if os.path.isdir(tl):
    for d in sorted(os.listdir(tl)):
        for f in ("hops.txt", "phases.txt", "spins.txt"):
            fp = os.path.join(tl, d, f)
            if os.path.isfile(fp):
                print(f"\n### timeline `{d}` (`{f}`, written by `timeline/hops.py`)\n")
                for l in open(fp).read().strip().splitlines():
                    print(l if l.startswith("|") or not l.strip() else l + "  ")
table = out.getvalue()
if mode == "print":
    sys.stdout.write(table)
    sys.exit(0)
text = open(file).read()
m = re.search(r"(<!-- engine_table -->\n)(.*?)(<!-- /engine_table -->)", text, re.S)
if not m:
    sys.exit(f"engine_table.sh: {file} has no <!-- engine_table --> ... <!-- /engine_table --> block")
new = text[:m.start(2)] + "\n" + table + "\n" + text[m.end(2):]
if mode == "check":
    if new != text:
        sys.exit(f"engine_table.sh: {file}'s table is not what the run directories give (run with --into)")
    sys.exit(0)
open(file, "w").write(new)
EOF
