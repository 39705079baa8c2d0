//! Whether LinuxCNC is here to run a test on, for tests/linuxcnc.rs and tests/linuxcnc_log.rs:
//! CI installs it, so with `CI=true` its absence fails the test; elsewhere the test is skipped
//! with a note.

use std::process::Command;

/// LinuxCNC's tools that the harnesses need, or why they are not there.
pub fn linuxcnc_missing() -> Option<String> {
    for tool in ["linuxcnc", "halcmd", "halstreamer", "halsampler"] {
        let found = Command::new("sh").args(["-c", &format!("command -v {tool}")]).output();
        if !found.is_ok_and(|o| o.status.success()) {
            return Some(format!("{tool} is not installed"));
        }
    }
    None
}

/// True where LinuxCNC runs; false (with a note) where it is missing and CI is not set.
pub fn linuxcnc_here() -> bool {
    let Some(why) = linuxcnc_missing() else { return true };
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "CI=true but LinuxCNC is missing ({why}): .ci/run installs linuxcnc-uspace"
    );
    eprintln!("note: LinuxCNC not played ({why}); install linuxcnc-uspace to run this test");
    false
}
