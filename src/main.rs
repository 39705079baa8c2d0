//! The binary: command line, files, progress bars and exit codes. All the work is in the
//! library; each subcommand's glue is in src/cli/.

mod cli;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

#[derive(Parser)]
#[command(
    name = "gcode-reshape",
    version,
    about = "G-code post-processor that removes the tracking error of PID-driven CNC axes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Post-process a program: the reshaped dense program to OUT (stdout by default).
    Post {
        /// The G-code program.
        input: PathBuf,
        #[command(flatten)]
        post: PostArgs,
        /// Output file; `-` or absent: stdout.
        #[arg(short = 'o', long = "output")]
        output: Option<PathBuf>,
    },
    /// Post-process every .nc .ngc .tap .gcode file under DIR into OUTDIR.
    Batch {
        dir: PathBuf,
        #[command(flatten)]
        post: PostArgs,
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        /// Parallel jobs (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Run a program through the machine model and print the tracking error per axis.
    Simulate {
        input: PathBuf,
        #[arg(long = "machine", value_name = "M.toml")]
        machine: PathBuf,
        /// Post-process (reshape) first.
        #[arg(long)]
        reshape: bool,
        /// Write the sensor log (CSV) here.
        #[arg(long, value_name = "LOG.csv")]
        log: Option<PathBuf>,
        /// Draw the tracking error over time (SVG).
        #[arg(long, value_name = "P.svg")]
        plot: Option<PathBuf>,
        #[command(flatten)]
        shape: ShapeArgs,
    },
    /// Learn each logged axis's friction from a sensor log into the profile.
    Train {
        #[arg(long = "machine", value_name = "M.toml")]
        machine: PathBuf,
        #[arg(long, value_name = "LOG.csv")]
        log: PathBuf,
        /// What the log is: SPEC.md's CSV, or halsampler's capture of the LinuxCNC recipe
        /// (`linuxcnc-config --drives pid`: NAME-log.hal).
        #[arg(long, value_enum, default_value_t = LogFormat::Csv)]
        log_format: LogFormat,
        /// Write the trained profile here (default: M.toml itself).
        #[arg(short = 'o', long = "output")]
        output: Option<PathBuf>,
        /// Also estimate each axis's J and B from the log.
        #[arg(long)]
        identify_dynamics: bool,
        /// Draw the friction fit (SVG).
        #[arg(long, value_name = "friction.svg")]
        plot: Option<PathBuf>,
    },
    /// Post-process a program into a job for LinuxCNC: the program, each dense section a
    /// stream file beside it (JOB.N.stream) that M100 plays into the joints.
    Linuxcnc {
        /// The G-code program.
        input: PathBuf,
        #[command(flatten)]
        post: PostArgs,
        /// The job's program (its streams are written beside it).
        #[arg(short = 'o', long = "output", value_name = "JOB.ngc")]
        output: PathBuf,
    },
    /// Write the LinuxCNC 2.9 configuration of a profile (INI, HAL, M100, M101) into DIR.
    LinuxcncConfig {
        #[arg(long = "machine", value_name = "M.toml")]
        machine: PathBuf,
        #[arg(short = 'o', long = "output", value_name = "DIR")]
        output: PathBuf,
        /// `simulated`: the drive command looped back as the position; `pid`: LinuxCNC's pid
        /// with the profile's gains drives each joint (its output the drive's torque or current
        /// command, u in V), with the sensor-log recipe NAME-log.hal.
        #[arg(long, value_enum, default_value_t = DrivesArg::Simulated)]
        drives: DrivesArg,
    },
    /// The program as the interpreter understands it: one block per motion in absolute
    /// machine coordinates (mm), offsets, cycles, parameters and control flow resolved.
    Expand {
        input: PathBuf,
        /// Output file (stdout when absent or `-`).
        #[arg(short, long, value_name = "OUT")]
        output: Option<PathBuf>,
        /// Read the program in this profile's dialect, with its tool table.
        #[arg(long = "machine", value_name = "M.toml")]
        machine: Option<PathBuf>,
        /// The controller the program is written for (overrides the profile's).
        #[arg(long, value_enum)]
        dialect: Option<DialectArg>,
    },
    /// Parse and interpret only; print every diagnostic.
    Check {
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Skip blocks that start with `/`.
        #[arg(long)]
        block_delete: bool,
        /// Read the programs in this profile's dialect.
        #[arg(long = "machine", value_name = "M.toml")]
        machine: Option<PathBuf>,
        /// The controller the programs are written for (overrides the profile's).
        #[arg(long, value_enum)]
        dialect: Option<DialectArg>,
    },
}

/// The options of `post`, shared with `batch`.
#[derive(Args, Clone)]
pub struct PostArgs {
    #[arg(long = "machine", value_name = "M.toml")]
    pub machine: PathBuf,
    /// Write the planned trajectory without compensation.
    #[arg(long)]
    pub no_reshape: bool,
    /// Write a report of the job (.svg or .json).
    #[arg(long, value_name = "R.svg|R.json")]
    pub report: Option<PathBuf>,
    /// No progress bars and no summary line (warnings and errors still show).
    #[arg(short, long)]
    pub quiet: bool,
    #[command(flatten)]
    pub shape: ShapeArgs,
}

/// How to reshape, shared by `post`, `batch` and `simulate --reshape`.
#[derive(Args, Clone)]
pub struct ShapeArgs {
    /// Inversion method.
    #[arg(long, value_enum, default_value_t = MethodArg::Exact)]
    pub method: MethodArg,
    /// `none`: reshape for inertia and damping alone, without a trained friction.
    #[arg(long, value_enum)]
    pub friction: Option<FrictionArg>,
    /// Skip blocks that start with `/`.
    #[arg(long)]
    pub block_delete: bool,
    /// `dense`: each G0 from a known start planned at the axes' limits, reshaped and written
    /// as dense blocks; `controller`: G0 passes through, the post starts the next cut from the
    /// state it leaves (with a settling dwell where needed).
    #[arg(long, value_enum, default_value_t = RapidsArg::Dense)]
    pub rapids: RapidsArg,
    /// Where the machine stands at rest when the program starts (mm, machine coordinates;
    /// `home`: where `linuxcnc-config`'s configuration homes it): the first rapid is then
    /// dense too, from there (a LinuxCNC job checks the machine stands there before it plays).
    #[arg(long, value_name = "X,Y,Z|home", value_parser = parse_start)]
    pub start: Option<StartArg>,
    /// `hold`: tool changes and pauses (T, M6, M0, M1, M60) leave the machine where it
    /// stands, its drives holding, so the post goes on from the state before them (a machine
    /// whose tool change does not move the axes, as `linuxcnc-config` writes it); `unknown`:
    /// the state after them is not known and the next rapid is the controller's.
    #[arg(long, value_enum, default_value_t = PausesArg::Unknown)]
    pub pauses: PausesArg,
}

#[derive(ValueEnum, Clone, Copy, PartialEq, Eq)]
pub enum PausesArg {
    Unknown,
    Hold,
}

#[derive(Clone, Copy)]
pub enum StartArg {
    At([f64; 3]),
    Home,
}

/// `--start X,Y,Z` (three finite numbers, mm) or `--start home`.
fn parse_start(s: &str) -> Result<StartArg, String> {
    if s == "home" {
        return Ok(StartArg::Home);
    }
    let v: Vec<Option<f64>> = s.split(',').map(|p| p.trim().parse::<f64>().ok().filter(|x| x.is_finite())).collect();
    match v[..] {
        [Some(x), Some(y), Some(z)] => Ok(StartArg::At([x, y, z])),
        _ => Err(format!("`{s}`: expected three numbers X,Y,Z in mm (machine coordinates), e.g. 0,0,50, or `home`")),
    }
}

#[derive(ValueEnum, Clone, Copy, PartialEq, Eq)]
pub enum RapidsArg {
    Dense,
    Controller,
}

#[derive(ValueEnum, Clone, Copy, PartialEq, Eq)]
pub enum MethodArg {
    Exact,
    Paper,
}

#[derive(ValueEnum, Clone, Copy, PartialEq, Eq)]
pub enum FrictionArg {
    None,
}

#[derive(ValueEnum, Clone, Copy, PartialEq, Eq)]
pub enum DialectArg {
    Linuxcnc,
    Grbl,
    Fanuc,
}

impl From<DialectArg> for gcode_reshape::interp::Dialect {
    fn from(d: DialectArg) -> Self {
        match d {
            DialectArg::Linuxcnc => Self::Linuxcnc,
            DialectArg::Grbl => Self::Grbl,
            DialectArg::Fanuc => Self::Fanuc,
        }
    }
}

/// `train --log-format`.
#[derive(ValueEnum, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// SPEC.md's sensor log: `t,x_cmd,x_pos,x_u,...`.
    Csv,
    /// halsampler's rows of the LinuxCNC recipe NAME-log.hal (with or without -t).
    Halsampler,
}

#[derive(ValueEnum, Clone, Copy, PartialEq, Eq)]
pub enum DrivesArg {
    Simulated,
    Pid,
}

impl From<DrivesArg> for gcode_reshape::linuxcnc::Drives {
    fn from(d: DrivesArg) -> Self {
        match d {
            DrivesArg::Simulated => Self::Simulated,
            DrivesArg::Pid => Self::Pid,
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Post { input, post, output } => cli::post::run(&input, &post, output.as_deref()),
        Command::Batch { dir, post, output, jobs } => cli::batch::run(&dir, &post, &output, jobs),
        Command::Simulate { input, machine, reshape, log, plot, shape } => {
            cli::simulate::run(&input, &machine, &shape, reshape, log.as_deref(), plot.as_deref())
        }
        Command::Train { machine, log, log_format, output, identify_dynamics, plot } => {
            cli::train::run(&machine, &log, log_format, output.as_deref(), identify_dynamics, plot.as_deref())
        }
        Command::Linuxcnc { input, post, output } => cli::linuxcnc::job(&input, &post, &output),
        Command::LinuxcncConfig { machine, output, drives } => cli::linuxcnc::config(&machine, &output, drives.into()),
        Command::Expand { input, output, machine, dialect } => {
            cli::expand::run(&input, output.as_deref(), machine.as_deref(), dialect)
        }
        Command::Check { inputs, block_delete, machine, dialect } => {
            cli::check::run(&inputs, block_delete, machine.as_deref(), dialect)
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(cli::Failed) => ExitCode::from(1),
    }
}
