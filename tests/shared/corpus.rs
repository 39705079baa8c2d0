//! The shared corpus of real G-code programs (../shared/corpus), for the tests that read it.

use std::path::{Path, PathBuf};

/// The corpus folder, or `None` (with a printed note) where ../shared is absent. In CI
/// (`CI=true`) its absence is a failure: a green run must have read the corpus.
pub fn corpus() -> Option<PathBuf> {
    let p = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/corpus"));
    if p.is_dir() {
        Some(p)
    } else {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "{} is absent, and CI=true: the corpus tests must run in CI",
            p.display()
        );
        println!("note: {} is absent; corpus tests skipped", p.display());
        None
    }
}

/// Every file under `dir`, recursively, in sorted order.
pub fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

/// The corpus files that only define a subroutine: LinuxCNC refuses to run one as a program
/// (and the front end runs nothing of it), so no test compares their motion.
#[allow(dead_code)]
pub const SUBROUTINE_FILES: &[&str] = &[
    "data/_linuxcnc_dot.ngc",
    "nc_files/increment.ngc",
    "ngcgui_lib/arc1.ngc",
    "ngcgui_lib/helix.ngc",
    "ngcgui_lib/qpocket.ngc",
];
