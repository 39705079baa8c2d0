"""The headless DISPLAY of tests/linuxcnc/play: LinuxCNC runs it as `driver.sh -ini FILE`.

Reads driver.json beside it (program, samples file, timeout): machine on, home, AUTO, opens
the program, starts halsampler on the capture's sampler, runs the program, waits until
LinuxCNC is idle, stops the capture and writes driver.out.json (done, errors, overruns).
LinuxCNC shuts down when this program exits.
"""
import json
import os
import subprocess
import sys
import time

import linuxcnc

here = os.path.dirname(os.path.abspath(__file__))
cfg = json.load(open(os.path.join(here, "driver.json")))
summary = {"done": False, "errors": []}


def halcmd(*args):
    return subprocess.run(["halcmd", *args], capture_output=True, text=True).stdout.strip()


def finish(**more):
    summary.update(more)
    with open(os.path.join(here, "driver.out.json.tmp"), "w") as f:
        json.dump(summary, f, indent=1)
    os.rename(os.path.join(here, "driver.out.json.tmp"), os.path.join(here, "driver.out.json"))
    sys.exit(0)


s = linuxcnc.stat()
c = linuxcnc.command()
e = linuxcnc.error_channel()
t = time.time()
while True:
    try:
        s.poll()
        break
    except linuxcnc.error:
        if time.time() - t > 30:
            finish(failure="LinuxCNC's status channel did not come up within 30 s")
        time.sleep(0.1)


def drain():
    while True:
        m = e.poll()
        if not m:
            return
        summary["errors"].append(m[1])


def wait_until(pred, timeout_s, what):
    t = time.time()
    while time.time() - t < timeout_s:
        s.poll()
        drain()
        if pred():
            return
        time.sleep(0.005)
    finish(failure=f"timeout ({timeout_s} s) waiting for {what}")


def machine_on(what):
    c.state(linuxcnc.STATE_ESTOP_RESET)
    c.wait_complete()
    c.state(linuxcnc.STATE_ON)
    c.wait_complete()
    wait_until(lambda: s.task_state == linuxcnc.STATE_ON, 10, what)


machine_on("machine on")
c.mode(linuxcnc.MODE_MANUAL)
c.wait_complete()
c.home(-1)
c.wait_complete()
wait_until(lambda: all(s.homed[: s.joints]), 20, "homing")
c.mode(linuxcnc.MODE_AUTO)
c.wait_complete()
c.program_open(cfg["program"])
c.wait_complete()
drain()
if summary["errors"]:
    finish(failure="LinuxCNC refused the program")
samples = open(cfg["samples"], "w")
sampler = subprocess.Popen(["halsampler", "-c", "0", "-t"], stdout=samples, stderr=subprocess.DEVNULL)
time.sleep(0.2)
halcmd("setp", "sampler.0.enable", "1")
t0 = time.time()
c.auto(linuxcnc.AUTO_RUN, 0)
wait_until(lambda: s.interp_state != linuxcnc.INTERP_IDLE, 10, "the program to start")
event = cfg.get("event")
if event:
    # GR_PLAY_EVENT=abort|estop|pause:SECONDS, counted from the first cut's start (a stream
    # of a feed move: the rapid from home may play before it).
    kind, after_s = event.split(":")
    wait_until(lambda: halcmd("getp", "gr-feed.out") == "TRUE", cfg["timeout_s"], "a cut to play")
    time.sleep(float(after_s))
    summary["event"] = {"kind": kind, "at_s": time.time() - t0}
    if kind == "abort":
        c.abort()
    elif kind == "estop":
        c.state(linuxcnc.STATE_ESTOP)
    elif kind == "pause":
        c.auto(linuxcnc.AUTO_PAUSE)
        time.sleep(1.0)
        summary["event"]["selected_while_paused"] = halcmd("getp", "gr-select.out")
        c.auto(linuxcnc.AUTO_RESUME)


def ended():
    # The operator: a program stop (M0, or M1 with the optional stop on) is resumed at once,
    # as cycle start pressed (a pause of the event above has been resumed already).
    if s.interp_state == linuxcnc.INTERP_PAUSED or s.paused:
        summary["resumed"] = summary.get("resumed", 0) + 1
        time.sleep(0.05)
        c.auto(linuxcnc.AUTO_RESUME)
        return False
    return s.interp_state == linuxcnc.INTERP_IDLE and s.queue == 0 and s.exec_state == linuxcnc.EXEC_DONE


wait_until(ended, cfg["timeout_s"], "the program to end")
wall_s = time.time() - t0
if event and kind in ("abort", "estop"):
    # After the stop: the M-code hands the drives back; then the machine on again and a small
    # MDI move show that LinuxCNC's planner drives the joints again.
    wait_until(lambda: halcmd("getp", "gr-select.in0") == "FALSE", 30, "the stream to be handed back")
    time.sleep(0.5)
    summary["event"]["task_state_after"] = s.task_state
    machine_on("machine on after the stop")
    c.mode(linuxcnc.MODE_MDI)
    c.wait_complete()
    before = list(s.joint_actual_position[: s.joints])
    c.mdi("G91 G1 X1 F600")
    c.wait_complete()
    wait_until(lambda: s.interp_state == linuxcnc.INTERP_IDLE and s.queue == 0, 10, "the MDI move")
    time.sleep(0.2)
    s.poll()
    summary["event"]["mdi_moved_mm"] = [b - a for a, b in zip(before, s.joint_actual_position[: s.joints])]
time.sleep(0.1)
halcmd("setp", "sampler.0.enable", "0")
t = time.time()
while halcmd("getp", "sampler.0.curr-depth") != "0" and time.time() - t < 30:
    time.sleep(0.02)
time.sleep(0.2)
sampler.terminate()
sampler.wait()
samples.close()
s.poll()
drain()
finish(
    done=s.task_state == linuxcnc.STATE_ON,
    wall_s=wall_s,
    overruns=int(halcmd("getp", "sampler.0.overruns") or -1),
    underruns=int(halcmd("getp", "streamer.0.underruns") or -1),
)
