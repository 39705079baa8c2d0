# Sourced by tests/linuxcnc/play and record, with $work, $ini and die() set: takes the
# machine's LinuxCNC lock (fd 9, held until the script exits) and sets `run`, the command that
# runs LinuxCNC on $ini in $work/config, as the plain user gr-lcnc where the script runs as root
# (rtapi_app refuses root).

# One LinuxCNC at a time on this machine (its HAL and NML are system-wide).
exec 9>/tmp/gr-linuxcnc.lock
flock 9
run=(sh -c "cd '$work/config' && exec linuxcnc '$ini'")
if [ "$(id -u)" = 0 ]; then
  # Under the lock: two useradds at once (tests play in parallel) left the user's home owned by
  # another uid, where rtapi_app could not bind its socket and LinuxCNC exited with 255.
  id gr-lcnc >/dev/null 2>&1 || useradd -m -s /bin/sh gr-lcnc || die "cannot create the plain user gr-lcnc"
  home=$(getent passwd gr-lcnc | cut -d: -f6)
  [ ! -d "$home" ] || [ "$(stat -c %u "$home")" = "$(id -u gr-lcnc)" ] || chown -R gr-lcnc: "$home"
  chown -R gr-lcnc "$work"
  run=(su -s /bin/sh gr-lcnc -c "cd '$work/config' && exec linuxcnc '$ini'")
fi
