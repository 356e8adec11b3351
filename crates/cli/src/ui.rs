//! Messages and progress bars: always on stderr, never mixed with data.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How chatty a run is.
#[derive(Debug, Clone, Copy)]
pub struct Ui {
    /// No progress bars, no informational messages.
    pub quiet: bool,
}

impl Ui {
    /// An informational message (hidden by `--quiet`).
    pub fn info(&self, message: impl AsRef<str>) {
        if !self.quiet {
            eprintln!("{}", message.as_ref());
        }
    }

    /// A warning (always shown).
    pub fn warn(&self, message: impl AsRef<str>) {
        eprintln!("warning: {}", message.as_ref());
    }

    /// The one place that decides whether a progress bar is drawn: on stderr, only when it
    /// is a terminal and the run is not quiet.
    pub fn bar(&self, len: u64, what: &str) -> ProgressBar {
        if self.quiet || !std::io::stderr().is_terminal() {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(
            "{msg:>10} [{bar:36}] {percent:>3}% {human_pos}/{human_len} eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        bar.set_style(style);
        bar.set_message(what.to_string());
        bar
    }
}
