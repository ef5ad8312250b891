//! Progress bars of a run's jobs on stderr (hidden when stderr is not a terminal).

use std::path::{Path, PathBuf};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::Failure;
use crate::run::folder::{JobDir, RunDir, config_digest};
use crate::run::tensorboard::EventWriter;

/// Where one job of a run writes besides its results.
#[derive(Clone, Debug, Default)]
pub struct JobOutputs {
    /// The folder of its TensorBoard event file.
    pub events: Option<PathBuf>,
    /// Its resumable state.
    pub job: Option<JobDir>,
}

impl JobOutputs {
    /// A new event file in [`JobOutputs::events`], if any.
    ///
    /// # Errors
    /// An I/O failure naming the path.
    pub fn event_writer(&self) -> Result<Option<EventWriter>, Failure> {
        self.events.as_deref().map(EventWriter::create).transpose()
    }
}

/// Progress bars for a run (hidden when stderr is not a terminal), and where its jobs' live
/// TensorBoard event files go.
pub struct Bars {
    multi: MultiProgress,
    /// The run folder (or panel folder) the jobs write into.
    folder: Option<RunDir>,
    /// The digest of the configuration the jobs run under (their state files name it).
    config: String,
}

impl Bars {
    /// A set of bars drawn on stderr, with no event files.
    pub fn new() -> Bars {
        Bars {
            multi: MultiProgress::with_draw_target(ProgressDrawTarget::stderr()),
            folder: None,
            config: String::new(),
        }
    }

    /// The same bars, with the jobs' live TensorBoard event files in `folder`
    /// ([`RunDir::job_events`]: `tensorboard --logdir <run folder>` shows them while the run
    /// goes) and their resumable state there too ([`RunDir::job`]), each job's files naming the
    /// job and `config`, the configuration they run under.
    pub fn in_folder<C: serde::Serialize + ?Sized>(&self, folder: &Path, config: &C) -> Bars {
        Bars {
            multi: self.multi.clone(),
            folder: Some(RunDir::open(folder)),
            config: config_digest(config),
        }
    }

    /// Where the job `label` writes its event files and keeps its state (checkpointing every
    /// `every` steps); nothing when the bars have no run folder. Spaces and other characters
    /// outside `[A-Za-z0-9._-]` in `label` become `-`.
    pub fn outputs(&self, label: &str, every: usize) -> JobOutputs {
        JobOutputs {
            events: self.folder.as_ref().map(|f| f.job_events(label)),
            job: self
                .folder
                .as_ref()
                .map(|f| f.job(label, &self.config, every)),
        }
    }

    /// A new bar of `len` steps.
    pub fn bar(&self, len: u64, prefix: &str) -> ProgressBar {
        let pb = self.multi.add(ProgressBar::new(len));
        pb.set_style(
            ProgressStyle::with_template(
                "{prefix:>16} [{elapsed_precise}] {wide_bar} {pos}/{len} (ETA {eta}) {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        pb.set_prefix(prefix.to_string());
        pb
    }
}
