"""Shared by M100 and M101: gcode-reshape's streams on LinuxCNC 2.9 (template:
machines/linuxcnc/gr_stream.py, its FIFO depth filled in).

A stream file (JOB.N.stream beside the program JOB.ngc) holds `#` lines, one naming the
columns (`# columns: x y z s active feed d0 a0`), then one row per servo period: each joint's
position in program coordinates (mm), the S in force (`=`: the one in force when the stream
starts), `active` (1: the stream drives the joints and the outputs), `feed` (1: the row
belongs to a feed move of the program), then the value of each output the section sets
(`dP`: digital output P, 0 or 1; `aE`: analog output E; `=`: the one in force when the stream
starts). The streamer plays every output: the joints, S, active, feed, NUM_DIO digital
outputs, NUM_AIO analog ones.
"""
import os
import subprocess
import sys
import time

import hal
import linuxcnc

# Rows the streamer's FIFO holds (`loadrt streamer depth=` of the configuration's HAL file).
STREAM_DEPTH = {{DEPTH}}
# Motion's outputs ([EMCMOT] NUM_DIO, NUM_AIO), each a column of the streamer after `feed`.
NUM_DIO = {{NUM_DIO}}
NUM_AIO = {{NUM_AIO}}
# How far motion may stand from the stream's start or end at a hand-over, mm.
TOL_MM = 1e-6
AXIS_LETTERS = "xyzabcuvw"


LOG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "gr_stream.log")


def say(code, msg):
    """To stderr and to gr_stream.log beside the M-codes (every stream's start, end, refusal)."""
    line = f"{time.strftime('%Y-%m-%d %H:%M:%S')} {code}: {msg}"
    print(line, file=sys.stderr, flush=True)
    try:
        with open(LOG, "a") as f:
            print(line, file=f)
    except OSError:
        pass


def stat():
    s = linuxcnc.stat()
    s.poll()
    return s


_component = []


def get(pin):
    """A pin's or signal's value, a float at full precision (halcmd prints 7 digits)."""
    if not _component:
        # The hal module reads values only from a process with a component of its own.
        _component.append(hal.component(f"gr-m-code-{os.getpid()}"))
    return hal.get_value(pin)


def setp(pin, value):
    subprocess.run(["halcmd", "setp", pin, str(value)], check=True)


def sets(signal, value):
    subprocess.run(["halcmd", "sets", signal, str(value)], check=True)


def stream_path(program, n):
    """The stream file of `M100 P<n>`: beside the program, its name without the extension."""
    stem, _ = os.path.splitext(program)
    return f"{stem}.{n}.stream"


def read_stream(path):
    """(axis letters, quantum of its digits in mm, rows, outputs): each row the axes' floats,
    the S (None for `=`), active, feed and each output's value (None for `=`); outputs the
    (digital, index) of each output column. Refuses a file without its columns line."""
    axes, quantum, rows, outputs = None, 0.0, [], []
    with open(path) as f:
        for line in f:
            if line.startswith("# quantum_mm:"):
                quantum = float(line.split(":", 1)[1])
            elif line.startswith("# columns:"):
                cols = line.split(":", 1)[1].split()
                if "s" not in cols or cols[cols.index("s") : cols.index("s") + 3] != ["s", "active", "feed"]:
                    raise ValueError(f"{path}: unexpected columns {cols}")
                axes = cols[: cols.index("s")]
                for c in cols[len(axes) + 3 :]:
                    digital, count = c[:1] == "d", NUM_DIO if c[:1] == "d" else NUM_AIO
                    if c[:1] not in ("d", "a") or not c[1:].isdigit() or int(c[1:]) >= count:
                        raise ValueError(f"{path}: column {c} is not an output of this configuration")
                    outputs.append((digital, int(c[1:])))
            elif line.strip() and not line.startswith("#"):
                rows.append([None if v == "=" else float(v) for v in line.split()])
    if axes is None:
        raise ValueError(f"{path}: no `# columns:` line (not a gcode-reshape stream)")
    n = len(axes)
    bad = [i for i, r in enumerate(rows) if len(r) != n + 3 + len(outputs) or None in r[:n] + r[n + 1 : n + 3]]
    if bad:
        raise ValueError(f"{path}: row {bad[0] + 1} is not {n} positions, S, active, feed and {len(outputs)} outputs")
    return axes, quantum, rows, outputs


def outputs_in_force():
    """Motion's outputs now: NUM_DIO digital (0/1), then NUM_AIO analog values."""
    return [1.0 if get(f"motion.digital-out-{i:02d}") else 0.0 for i in range(NUM_DIO)] + [
        float(get(f"motion.analog-out-{i:02d}")) for i in range(NUM_AIO)
    ]


def streamed_outputs(joints):
    """The streamer's output pins now (what the stream holds)."""
    return [float(get(f"streamer.0.pin.{joints + 3 + i}")) for i in range(NUM_DIO + NUM_AIO)]


def output_text(values):
    """The outputs as halstreamer takes them: bits 0/1, then floats."""
    return ["%d" % (v != 0) for v in values[:NUM_DIO]] + [repr(float(v)) for v in values[NUM_DIO:]]


def refuse(code, msg):
    """Stops the program before anything is streamed: the drives still follow motion."""
    say(code, msg)
    c = linuxcnc.command()
    c.error_msg(f"{code}: {msg}")
    c.abort()
    sys.exit(1)


def wait_for(pred, timeout_s):
    t = time.time()
    while time.time() - t < timeout_s:
        if pred():
            return True
        time.sleep(0.002)
    return False


def wait_still(joints, timeout_s=5.0):
    """Until motion's command of every joint has stood for 10 ms: LinuxCNC may start a user
    M-code a servo period or two before its last move has quite come to rest."""
    def command():
        return [get(f"joint.{j}.motor-pos-cmd") for j in range(joints)]

    last, since, t = command(), time.time(), time.time()
    while time.time() - t < timeout_s:
        time.sleep(0.002)
        now = command()
        if now != last:
            last, since = now, time.time()
        elif time.time() - since >= 0.01:
            return True
    return False


def push(text):
    """Rows into the streamer's FIFO (it plays them from the next servo period)."""
    subprocess.run(["halstreamer", "-c", "0"], input=text, text=True, check=True)


def hand_back_at_once(code, msg, joints):
    """Stops a stream at once: the rows stop (the drive holds its last one: an instantaneous
    stop), estop through gr-stream-fault (motion disabled, the drive holds the axis position),
    then the FIFO is emptied and one row with active = 0 hands the joints back to motion."""
    say(code, msg)
    setp("streamer.0.enable", 0)
    sets("gr-stream-fault", 1)
    wait_for(lambda: not get("motion.motion-enabled"), 5)
    setp("streamer.0.enable", 1)
    wait_for(lambda: get("streamer.0.curr-depth") == 0, 60)
    push(" ".join(["0"] * (joints + 3 + NUM_DIO + NUM_AIO)) + "\n")
    wait_for(lambda: not get("gr-select.in0"), 2)
    sets("gr-stream-fault", 0)
    try:
        linuxcnc.command().error_msg(f"{code}: {msg}")
    except linuxcnc.error:
        pass
    sys.exit(2)
