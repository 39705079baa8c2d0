//! Glue shared by the subcommands: reading inputs, printing diagnostics, writing outputs
//! whole or not at all.

pub mod batch;
pub mod check;
pub mod expand;
pub mod linuxcnc;
pub mod post;
pub mod simulate;
pub mod train;

use std::collections::BTreeSet;
use std::io::{IsTerminal as _, Write as _};
use std::path::Path;
use std::sync::Mutex;
use std::time::Duration;

use gcode_reshape::diag::{self, Diagnostic};
use gcode_reshape::interp::{Dialect, Options, Rapids, ToolTable};
use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::post::PostOptions;
use gcode_reshape::reshape::Method;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::{FrictionArg, MethodArg, PausesArg, PostArgs, RapidsArg, ShapeArgs, StartArg};

/// A job failed; its diagnostics have been printed to stderr.
#[derive(Debug)]
pub struct Failed;

pub type CmdResult = Result<(), Failed>;

/// Prints diagnostics of `file` (whose text is `src`) to stderr.
pub fn print_diags(file: &Path, src: &str, diags: &[Diagnostic]) {
    render(&file.display().to_string(), src, diags).print();
}

/// Diagnostics rendered to be printed later, in order (batch renders in parallel): each one's
/// line with its hints.
#[derive(Debug, Default)]
pub struct Rendered(Vec<(String, Vec<String>)>);

/// Renders `diags` of `file` (text `src`).
pub fn render(file: &str, src: &str, diags: &[Diagnostic]) -> Rendered {
    let bare: Vec<Diagnostic> = diags.iter().map(|d| Diagnostic { hints: Vec::new(), ..d.clone() }).collect();
    let text = diag::render_all(file, src, &bare);
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    if lines.len() != diags.len() {
        // A message of several lines: printed whole, hints and all.
        return Rendered(vec![(diag::render_all(file, src, diags), Vec::new())]);
    }
    Rendered(lines.iter().zip(diags).map(|(l, d)| (l.to_string(), d.hints.clone())).collect())
}

impl Rendered {
    /// To stderr; each hint only the first time this run prints it (the warnings that many
    /// jobs share would otherwise repeat the same advice).
    pub fn print(&self) {
        static SHOWN: Mutex<BTreeSet<String>> = Mutex::new(BTreeSet::new());
        let mut shown = SHOWN.lock().unwrap_or_else(|e| e.into_inner());
        let mut out = String::new();
        for (line, hints) in &self.0 {
            out.push_str(line);
            for h in hints {
                if shown.insert(h.clone()) {
                    out.push_str(&format!("  = hint: {h}\n"));
                }
            }
        }
        eprint!("{out}");
    }
}

/// A one-line error about a file as a whole (cannot read, cannot write).
pub fn file_error(file: &Path, message: impl std::fmt::Display) -> Failed {
    eprintln!("{}: error: {message}", file.display());
    Failed
}

/// Reads a whole text file. Binary input is refused at its first bad byte, located like
/// every other diagnostic: a byte that is not UTF-8, or a NUL (a G-code text never holds one).
pub fn read_text(path: &Path) -> Result<String, Failed> {
    let bytes = std::fs::read(path).map_err(|e| file_error(path, format!("cannot read: {e}")))?;
    let located = |at: usize, what: String, hint: &str| {
        let good = String::from_utf8_lossy(&bytes[..at]);
        let line = good.matches('\n').count() + 1;
        let col = good.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        eprintln!("{}:{line}:{col}: error: {what}\n  = hint: {hint}", path.display());
        Failed
    };
    let bad_utf8 = std::str::from_utf8(&bytes).err().map(|e| e.valid_up_to());
    if let Some(at) = bytes.iter().position(|&b| b == 0).filter(|&nul| bad_utf8.is_none_or(|u| nul < u)) {
        return Err(located(
            at,
            "binary input: byte 0x00 (NUL) in a program text".into(),
            "this is not a G-code text file",
        ));
    }
    String::from_utf8(bytes.clone()).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        located(
            at,
            format!("not UTF-8 text: byte 0x{:02X} is not valid UTF-8", bytes[at]),
            "save the program as UTF-8 (or ASCII); a Latin-1 accent in a comment is the usual cause",
        )
    })
}

/// Reads and validates a machine profile; prints its diagnostics on failure.
/// The subroutine files of the program at `program`: `o<name> call` reads `name.ngc` from the
/// program's folder.
pub fn sub_files(program: &Path) -> impl Fn(&str) -> Option<String> + use<> {
    let dir = program.parent().map(Path::to_path_buf).unwrap_or_default();
    move |name: &str| {
        if name.contains(['/', '\\']) || name.starts_with('.') {
            return None;
        }
        std::fs::read_to_string(dir.join(format!("{name}.ngc"))).ok()
    }
}

pub fn load_profile(path: &Path) -> Result<(String, Profile), Failed> {
    let src = read_text(path)?;
    match machine::load(&src) {
        Ok(p) => Ok((src, p)),
        Err(diags) => {
            print_diags(path, &src, &diags);
            Err(Failed)
        }
    }
}

/// The interpreter's options of `check` and `expand` (SPEC.md "Dialect and tools"): the
/// profile's dialect, iteration bound and tool table (read relative to the profile), when a
/// profile is given; `--dialect` overrides the profile's.
pub fn read_options(machine: Option<&Path>, dialect: Option<crate::DialectArg>) -> Result<Options, Failed> {
    let profile = machine.map(load_profile).transpose()?.map(|p| p.1);
    let dialect = match (dialect, &profile) {
        (Some(d), _) => d.into(),
        (None, Some(p)) => p.dialect,
        (None, None) => Dialect::default(),
    };
    let tools = match (machine, &profile) {
        (Some(path), Some(p)) => tool_table(path, p)?,
        _ => None,
    };
    Ok(Options {
        dialect,
        max_iterations: profile.as_ref().and_then(|p| p.max_iterations),
        tools,
        ..Options::default()
    })
}

/// The profile's tool table (key `tool_table`, relative to the profile at `machine`), read and
/// parsed; `None` without the key.
pub fn tool_table(machine: &Path, profile: &Profile) -> Result<Option<std::sync::Arc<ToolTable>>, Failed> {
    let Some(table) = &profile.tool_table else { return Ok(None) };
    let file = machine.parent().unwrap_or(Path::new("")).join(table);
    let text = read_text(&file)?;
    match ToolTable::parse(&text) {
        Ok(t) => Ok(Some(std::sync::Arc::new(t))),
        Err(d) => {
            print_diags(&file, &text, &[d]);
            Err(Failed)
        }
    }
}

/// Writes `content` to `path` whole or not at all: a temporary file beside it, then a rename.
/// `None` or `-` writes to stdout.
pub fn write_output(path: Option<&Path>, content: &[u8]) -> CmdResult {
    match path {
        None => write_stdout(content),
        Some(p) if p.as_os_str() == "-" => write_stdout(content),
        Some(p) => write_atomic(p, content),
    }
}

fn write_stdout(content: &[u8]) -> CmdResult {
    let mut out = std::io::stdout().lock();
    out.write_all(content).and_then(|_| out.flush()).map_err(|e| file_error(Path::new("<stdout>"), e))
}

/// Temporary file in the same folder, then rename over the target.
pub fn write_atomic(path: &Path, content: &[u8]) -> CmdResult {
    write_all_atomic(&[(path, content)])
}

/// Several files, all or none: every one is written to a temporary file beside its target
/// first, and only when all are written are they renamed over their targets.
pub fn write_all_atomic(files: &[(&Path, &[u8])]) -> CmdResult {
    let mut temps: Vec<std::path::PathBuf> = Vec::new();
    let cleanup = |temps: &[std::path::PathBuf]| {
        for t in temps {
            let _ = std::fs::remove_file(t);
        }
    };
    for &(path, content) in files {
        if is_special(path) {
            continue;
        }
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let Some(name) = path.file_name() else {
            cleanup(&temps);
            return Err(file_error(path, "not a file name"));
        };
        let tmp = dir.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
        let written = std::fs::File::create(&tmp).and_then(|mut f| f.write_all(content).and_then(|_| f.sync_all()));
        temps.push(tmp);
        if let Err(e) = written {
            cleanup(&temps);
            return Err(file_error(path, format!("cannot write: {e}")));
        }
    }
    let regular = files.iter().filter(|(path, _)| !is_special(path));
    for (i, (&(path, _), tmp)) in regular.zip(&temps).enumerate() {
        if let Err(e) = std::fs::rename(tmp, path) {
            cleanup(&temps[i..]);
            return Err(file_error(path, format!("cannot write: {e}")));
        }
    }
    // A device or a pipe (`-o /dev/null`) is written in place: renaming over it would
    // replace the device with a plain file.
    for &(path, content) in files.iter().filter(|(path, _)| is_special(path)) {
        std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .and_then(|mut f| f.write_all(content))
            .map_err(|e| file_error(path, format!("cannot write: {e}")))?;
    }
    Ok(())
}

/// An existing target that is neither a regular file nor a folder: a device, a pipe, a socket.
fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// The library's options for `post` from the command line (shared by `post` and `batch`, so
/// that a batch job writes the same bytes as a single run).
pub fn post_options(args: &PostArgs, profile: &Profile) -> Result<PostOptions, Failed> {
    Ok(PostOptions { no_reshape: args.no_reshape, ..shape_options(&args.shape, &args.machine, profile)? })
}

/// The reshaping options alone (`simulate --reshape` takes these too); programs are read in
/// the profile's dialect, with its tool table (the profile at `machine`).
pub fn shape_options(shape: &ShapeArgs, machine: &Path, profile: &Profile) -> Result<PostOptions, Failed> {
    let tools = tool_table(machine, profile)?;
    Ok(PostOptions {
        no_reshape: false,
        method: match shape.method {
            MethodArg::Exact => Method::Exact,
            MethodArg::Paper => Method::Paper,
        },
        friction_none: shape.friction == Some(FrictionArg::None),
        interp: gcode_reshape::interp::Options {
            block_delete: shape.block_delete,
            dialect: profile.dialect,
            max_iterations: profile.max_iterations,
            rapids: match shape.rapids {
                RapidsArg::Dense => Rapids::Dense,
                RapidsArg::Controller => Rapids::Controller,
            },
            tools,
            start: shape.start.map(|s| {
                let [x, y, z] = match s {
                    StartArg::At(p) => p,
                    StartArg::Home => gcode_reshape::linuxcnc::home(profile),
                };
                gcode_reshape::geometry::Vec3::new(x, y, z)
            }),
            pauses_hold: shape.pauses == PausesArg::Hold,
            ..Default::default()
        },
        subs: Default::default(),
    })
}

/// A progress bar by motion time for one long job: drawn on stderr only when it is a terminal
/// and only once the job has taken more than a second, so short jobs print nothing.
pub struct MotionProgress {
    bar: ProgressBar,
    terminal: bool,
    shown: bool,
}

impl MotionProgress {
    pub fn new(prefix: &'static str) -> Self {
        let bar = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{prefix:>8} [{bar:30}] {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_prefix(prefix);
        MotionProgress { bar, terminal: std::io::stderr().is_terminal(), shown: false }
    }

    /// A bar that never shows (`-q`).
    pub fn hidden(mut self, hidden: bool) -> Self {
        self.terminal &= !hidden;
        self
    }

    /// The library's progress callback: `done` of `total` seconds of motion.
    pub fn update(&mut self, done: f64, total: f64) {
        if self.terminal && !self.shown && self.bar.elapsed() > Duration::from_secs(1) {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            // Redrawn now and then: a draw that falls within the target's rate limit is
            // dropped, and the next update may be seconds away.
            self.bar.enable_steady_tick(Duration::from_millis(250));
            self.shown = true;
        }
        if total > 0.0 {
            self.bar.set_position((1000.0 * done / total) as u64);
            self.bar.set_message(format!("{done:.1} / {total:.1} s of motion"));
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
