//! Progress bars of a run's jobs on stderr (hidden when stderr is not a terminal).

use std::path::{Path, PathBuf};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::Failure;
use crate::tensorboard::EventWriter;

/// Progress bars for a run (hidden when stderr is not a terminal), and where its jobs' live
/// TensorBoard event files go.
pub struct Bars {
    multi: MultiProgress,
    events: Option<PathBuf>,
}

impl Bars {
    /// A set of bars drawn on stderr, with no event files.
    pub fn new() -> Bars {
        Bars {
            multi: MultiProgress::with_draw_target(ProgressDrawTarget::stderr()),
            events: None,
        }
    }

    /// The same bars, with the jobs' live TensorBoard event files in `folder/events/<job>/`
    /// (`tensorboard --logdir <run folder>` shows them while the run goes).
    pub fn in_folder(&self, folder: &Path) -> Bars {
        Bars {
            multi: self.multi.clone(),
            events: Some(folder.join("events")),
        }
    }

    /// A new event file for the job `label` (spaces and other characters outside
    /// `[A-Za-z0-9._-]` become `-`), or `None` when the bars have no run folder.
    ///
    /// # Errors
    /// An I/O failure naming the path.
    pub fn events(&self, label: &str) -> Result<Option<EventWriter>, Failure> {
        let Some(root) = &self.events else {
            return Ok(None);
        };
        let name: String = label
            .trim()
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "._-".contains(c) {
                    c
                } else {
                    '-'
                }
            })
            .collect();
        EventWriter::create(&root.join(name)).map(Some)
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
