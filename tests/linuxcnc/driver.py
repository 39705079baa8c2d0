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


c.state(linuxcnc.STATE_ESTOP_RESET)
c.wait_complete()
c.state(linuxcnc.STATE_ON)
c.wait_complete()
wait_until(lambda: s.task_state == linuxcnc.STATE_ON, 10, "machine on")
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
wait_until(
    lambda: s.interp_state == linuxcnc.INTERP_IDLE and s.queue == 0 and s.exec_state == linuxcnc.EXEC_DONE,
    cfg["timeout_s"],
    "the program to end",
)
wall_s = time.time() - t0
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
