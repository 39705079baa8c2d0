"""tests/linuxcnc/play's last step: halsampler's rows to CAPTURE.csv (SPEC.md "LinuxCNC").

usage: capture.py DRIVER.out.json CAPTURE.raw "x y z" PERIOD_NS OUT.csv ["SIGNAL ..."]
The raw rows are `n`, each joint's drive command, the spindle speed, the cut flag, each extra
signal (GR_PLAY_PINS), halui's program-is-running;
the CSV holds the rows from the first with the program running to the last with it running or,
where later, the drives' last move after it (halui sees the interpreter idle on its own cycle,
which may come before the joints' last period of motion), t = k * period:
`t,x,y,z,feed`, then one column per extra signal, as halsampler printed it.
"""
import json
import sys

out_json, raw, coords, period_ns, csv = sys.argv[1:6]
extra = sys.argv[6].split() if len(sys.argv) > 6 else []
r = json.load(open(out_json))
coords = coords.split()
problems = []
stopped = r.get("event", {}).get("kind") in ("abort", "estop")
if r.get("event"):
    print("play: event " + json.dumps(r["event"]) + "; LinuxCNC said: " + " | ".join(r["errors"]), file=sys.stderr)
    if stopped:
        r["errors"], r["done"] = [], True
if r.get("failure"):
    problems.append(r["failure"])
if r["errors"]:
    problems.append("LinuxCNC reported: " + " | ".join(r["errors"]))
if not r.get("done"):
    problems.append("the machine was not on at the program's end (estop or fault)")
if r.get("overruns", 0) != 0:
    problems.append(f"the capture lost rows (sampler overruns {r['overruns']})")
rows = [line.split() for line in open(raw) if line.strip()]
if not rows:
    problems.append("no row captured")
if problems:
    sys.exit("play: " + "; ".join(problems))
n = [int(x[0]) for x in rows]
gaps = [i for i in range(1, len(n)) if n[i] != n[i - 1] + 1]
if gaps:
    sys.exit(f"play: the capture has a gap after sample {n[gaps[0] - 1]}")
running = [i for i, x in enumerate(rows) if x[-1] == "1"]
if not running:
    sys.exit("play: the program never ran in the capture")
period_s = int(period_ns) * 1e-9


def mm(text):
    """A position as halsampler printed it (%f), a value that rounds to zero written 0."""
    return "0.000000" if text == "-0.000000" else text


cut = 1 + len(coords) + 1
# The end: the last row running, or the last that moved a drive after it (the last MDI step after
# an abort, on a fast machine, came a period after halui's program-is-running fell).
end = running[-1]
moves = [i for i in range(end + 1, len(rows)) if rows[i][1 : 1 + len(coords)] != rows[i - 1][1 : 1 + len(coords)]]
if moves:
    end = moves[-1]
with open(csv, "w") as f:
    f.write(",".join(["t,x,y,z,feed"] + extra) + "\n")
    for k, x in enumerate(rows[running[0] : end + 1]):
        pos = {c: mm(x[1 + j]) for j, c in enumerate(coords)}
        more = "".join("," + v for v in x[cut + 1 : cut + 1 + len(extra)])
        f.write("%.6f,%s,%s,%s,%s%s\n" % (k * period_s, pos.get("x", "0.000000"), pos.get("y", "0.000000"), pos.get("z", "0.000000"), x[cut], more))
