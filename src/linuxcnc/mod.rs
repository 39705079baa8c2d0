//! LinuxCNC 2.9 as the controller: its configuration made from a profile (`config`), and a job
//! that plays each dense section as a HAL stream into the joints, sample for sample (`job`),
//! its S and its digital and analog outputs along the cut with it (`outputs`), with everything
//! else of the program run by LinuxCNC's interpreter in order; on pid drives, the sensor log it
//! records (`capture`).

pub mod capture;
pub mod config;
pub mod job;
pub mod outputs;

use crate::diag::Diagnostic;
use crate::interp::{Item, Section};
use crate::machine::Profile;
use crate::pipeline::post::{Keep, PostOptions, PostOutput, post_with};
use crate::pipeline::{Progress, front_end};

pub use config::{ConfigError, ConfigFile, Drives, config, config_with, home};
pub use job::{Job, Stream, stream_name};

/// `post` for LinuxCNC: the post's job (its sections kept) and the job made of it, written to
/// the file named `program`.
pub fn post_job(
    src: &str,
    profile: &Profile,
    options: &PostOptions,
    program: &str,
    progress: Progress,
) -> Result<(PostOutput, Job), Vec<Diagnostic>> {
    let out = post_with(src, profile, options, Keep::Sections, progress)?;
    // The post keeps its sections' samples, not the interpreter's view of them: read it again.
    let (toolpath, _) = front_end(src, &options.interp);
    let sections: Vec<&Section> =
        toolpath.items.iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None }).collect();
    let job = job::job(&out.text, &sections, &out.sections, profile, program)?;
    Ok((out, job))
}
