//! Progress of the runtime's passes, for `islc verify`.
//!
//! The runtime knows nothing of terminals: `hj::solve` calls a closure with an `hj::Progress`
//! once per output time sample it has finished. The executor (`Context::solve`, in
//! `verify/exec.rs`) makes one [`PassProgress`] per pass from a [`Progress`] and forwards each call to
//! [`PassProgress::update`]. ([`SampleProgress`] is that `(done, total)` interface as a trait,
//! which any `FnMut(done, total)` and [`PassProgress`] implement; [`PassProgress::callback`]
//! gives it as a closure.) What the user sees depends on the [`ProgressMode`]:
//!
//! - [`ProgressMode::Bars`] (stderr is a terminal): an indicatif bar per pass with samples done,
//!   elapsed time and ETA, left on screen when the pass ends;
//! - [`ProgressMode::Lines`] (stderr is not a terminal, e.g. CI logs): plain lines
//!   `V2 online: 10/31 samples, 3.1 s, ETA 6.5 s`, at most about ten per pass (the first
//!   sample and each further tenth), and a closing `V2 online: 31 samples in 9.6 s`;
//! - [`ProgressMode::Quiet`] (`--quiet`): nothing.

use std::io::{self, IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::results::PassKind;

/// Anything the runtime can report finished output samples to.
pub trait SampleProgress {
    /// `done` of `total` output samples are finished (`1 ≤ done ≤ total`).
    fn sample_done(&mut self, done: usize, total: usize);
}

impl<F: FnMut(usize, usize)> SampleProgress for F {
    fn sample_done(&mut self, done: usize, total: usize) {
        self(done, total)
    }
}

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    Bars,
    Lines,
    Quiet,
}

impl ProgressMode {
    /// `Quiet` when `quiet`, else `Bars` when stderr is a terminal, else `Lines`.
    pub fn auto(quiet: bool) -> ProgressMode {
        if quiet {
            ProgressMode::Quiet
        } else if io::stderr().is_terminal() {
            ProgressMode::Bars
        } else {
            ProgressMode::Lines
        }
    }
}

type Sink = Arc<Mutex<Box<dyn Write + Send>>>;

/// Makes one [`PassProgress`] per pass.
#[derive(Clone)]
pub struct Progress {
    mode: ProgressMode,
    sink: Sink,
    /// Set from outside (an embedder's Ctrl-C) to stop the run at the next pass.
    interrupt: Option<Arc<AtomicBool>>,
}

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Progress").field("mode", &self.mode).finish_non_exhaustive()
    }
}

impl Progress {
    /// Progress on stderr.
    pub fn new(mode: ProgressMode) -> Progress {
        Progress { mode, sink: Arc::new(Mutex::new(Box::new(io::stderr()))), interrupt: None }
    }

    /// The run stops with [`crate::verify::VerifyError::Interrupted`] before the next pass once
    /// `flag` is set (a pass under way runs to its end).
    pub fn with_interrupt(mut self, flag: Arc<AtomicBool>) -> Progress {
        self.interrupt = Some(flag);
        self
    }

    /// Whether the run was asked to stop.
    pub fn interrupted(&self) -> bool {
        self.interrupt.as_ref().is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// Plain lines (`Lines` mode) or nothing (`Quiet`) written to `sink` instead of stderr; in
    /// `Bars` mode the bars still draw on stderr, and `sink` receives nothing.
    pub fn with_sink(mode: ProgressMode, sink: Box<dyn Write + Send>) -> Progress {
        Progress { mode, sink: Arc::new(Mutex::new(sink)), interrupt: None }
    }

    pub fn mode(&self) -> ProgressMode {
        self.mode
    }

    /// Starts reporting a pass of `total` output samples, labelled `<vehicle> <kind>`.
    pub fn pass(&self, vehicle: &str, kind: PassKind, total: usize) -> PassProgress {
        let label = format!("{vehicle} {kind}");
        let inner = match self.mode {
            ProgressMode::Quiet => Inner::Quiet,
            ProgressMode::Lines => Inner::Lines { sink: self.sink.clone(), printed_tenths: None },
            ProgressMode::Bars => {
                let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
                let style = ProgressStyle::with_template(
                    "{prefix:>12} [{bar:30.cyan/blue}] {pos:>3}/{len} samples  {elapsed:>4}  ETA {eta:>4}",
                )
                .expect("invariant: the template is valid")
                .progress_chars("=> ");
                bar.set_style(style);
                bar.set_prefix(label.clone());
                Inner::Bar(bar)
            }
        };
        PassProgress { label, total, done: 0, started: Instant::now(), inner, finished: false }
    }

    /// The run as a whole after one more vehicle: `done` of `total` planned passes (weighted),
    /// `elapsed` since the run began, and what is left at this run's pace so far. One line, in
    /// both `Lines` and `Bars` mode.
    pub fn overall(&self, vehicle: &str, vehicles: [usize; 2], done: usize, total: usize, elapsed: Duration) {
        if let Some(line) = overall_line(vehicle, vehicles, done, total, elapsed) {
            self.say(line);
        }
    }

    /// Reports a pass that was not run because its result came from the offline cache.
    pub fn cached(&self, vehicle: &str, kind: PassKind, load_time: Duration) {
        self.say(format!("{vehicle} {kind}: from cache in {:.2} s", load_time.as_secs_f64()));
    }

    /// One line outside the bars: to the sink in `Lines` mode, above the bars in `Bars` mode.
    fn say(&self, line: String) {
        match self.mode {
            ProgressMode::Quiet => {}
            ProgressMode::Lines => write_line(&self.sink, &line),
            ProgressMode::Bars => {
                let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
                bar.println(line);
            }
        }
    }
}

/// `overall: V1 done (1/3 vehicles), 12.3 s, about 25 s left`; `None` after the last vehicle
/// (the summary follows) or when nothing is planned.
fn overall_line(
    vehicle: &str,
    [k, n]: [usize; 2],
    done: usize,
    total: usize,
    elapsed: Duration,
) -> Option<String> {
    if k >= n || total == 0 {
        return None;
    }
    let secs = elapsed.as_secs_f64();
    let left = if done == 0 { None } else { Some(secs / done as f64 * total.saturating_sub(done) as f64) };
    Some(match left {
        Some(l) => format!("overall: {vehicle} done ({k}/{n} vehicles), {secs:.1} s, about {l:.0} s left"),
        None => format!("overall: {vehicle} done ({k}/{n} vehicles), {secs:.1} s"),
    })
}

fn write_line(sink: &Sink, line: &str) {
    // A closed or failing stderr must not stop the computation: progress is best-effort.
    if let Ok(mut w) = sink.lock() {
        let _ = writeln!(w, "{line}");
        let _ = w.flush();
    }
}

enum Inner {
    Quiet,
    Lines { sink: Sink, printed_tenths: Option<usize> },
    Bar(ProgressBar),
}

/// Progress of one pass; feed it with [`update`](Self::update) (or the runtime with
/// [`callback`](Self::callback)) and close it with [`finish`](Self::finish).
pub struct PassProgress {
    label: String,
    total: usize,
    done: usize,
    started: Instant,
    inner: Inner,
    finished: bool,
}

impl std::fmt::Debug for PassProgress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PassProgress").field("label", &self.label).field("done", &self.done).finish()
    }
}

impl PassProgress {
    /// `done` of `total` samples are finished. `total` may differ from the one given at the
    /// start (a pass that learns its length late); `done` is clamped to `total`.
    pub fn update(&mut self, done: usize, total: usize) {
        self.total = total;
        self.done = done.min(total);
        match &mut self.inner {
            Inner::Quiet => {}
            Inner::Bar(bar) => {
                bar.set_length(total as u64);
                bar.set_position(self.done as u64);
            }
            Inner::Lines { sink, printed_tenths } => {
                if total == 0 || self.done == 0 {
                    return;
                }
                let tenths = self.done * 10 / total;
                if printed_tenths.is_none_or(|p| tenths > p) && self.done < total {
                    *printed_tenths = Some(tenths);
                    let elapsed = self.started.elapsed().as_secs_f64();
                    let eta = elapsed / self.done as f64 * (total - self.done) as f64;
                    let line = format!(
                        "{}: {}/{} samples, {elapsed:.1} s, ETA {eta:.1} s",
                        self.label, self.done, total
                    );
                    write_line(sink, &line);
                }
            }
        }
    }

    /// The closure to hand to the runtime.
    pub fn callback(&mut self) -> impl FnMut(usize, usize) + '_ {
        move |done, total| self.update(done, total)
    }

    /// Samples reported so far.
    pub fn done(&self) -> usize {
        self.done
    }

    /// Ends the pass and returns its wall-clock time since [`Progress::pass`].
    pub fn finish(mut self) -> Duration {
        self.finished = true;
        let elapsed = self.started.elapsed();
        let line = format!("{}: {} samples in {:.2} s", self.label, self.done, elapsed.as_secs_f64());
        match &self.inner {
            Inner::Quiet => {}
            Inner::Lines { sink, .. } => write_line(sink, &line),
            Inner::Bar(bar) => bar.finish(),
        }
        elapsed
    }
}

impl SampleProgress for PassProgress {
    fn sample_done(&mut self, done: usize, total: usize) {
        self.update(done, total)
    }
}

impl Drop for PassProgress {
    fn drop(&mut self) {
        // A pass that ends without `finish` (an error) leaves its bar where it stopped.
        if !self.finished
            && let Inner::Bar(bar) = &self.inner
        {
            bar.abandon();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_overall_line_extrapolates_the_weighted_pace_and_ends_before_the_summary() {
        let line = overall_line("V1", [1, 3], 2, 6, Duration::from_secs(10)).expect("a line");
        assert_eq!(line, "overall: V1 done (1/3 vehicles), 10.0 s, about 20 s left");
        assert_eq!(overall_line("V3", [3, 3], 6, 6, Duration::from_secs(30)), None);
        assert_eq!(
            overall_line("V1", [1, 2], 0, 4, Duration::from_secs(1)).as_deref(),
            Some("overall: V1 done (1/2 vehicles), 1.0 s")
        );
    }

    /// A `Write` whose contents the test can read afterwards.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl Write for Shared {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Shared {
        fn text(&self) -> String {
            String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
        }
    }

    /// What a runtime does: report each finished sample through a generic callback.
    fn fake_runtime(total: usize, progress: &mut impl SampleProgress) {
        for k in 1..=total {
            progress.sample_done(k, total);
        }
    }

    #[test]
    fn lines_mode_prints_about_ten_lines_and_a_closing_one() {
        let out = Shared::default();
        let p = Progress::with_sink(ProgressMode::Lines, Box::new(out.clone()));
        let mut pass = p.pass("V2", PassKind::Online, 31);
        fake_runtime(31, &mut pass.callback());
        assert_eq!(pass.done(), 31);
        pass.finish();
        let text = out.text();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("V2 online: 1/31 samples, "), "{text}");
        assert!(lines[1].starts_with("V2 online: 4/31 samples, "), "{text}");
        assert!(lines.len() >= 10 && lines.len() <= 11, "{text}");
        assert!(lines.iter().all(|l| l.starts_with("V2 online: ")));
        assert!(lines.last().unwrap().starts_with("V2 online: 31 samples in "), "{text}");
        assert!(lines[..lines.len() - 1].iter().all(|l| l.contains("ETA")));
    }

    #[test]
    fn short_passes_print_every_sample() {
        let out = Shared::default();
        let p = Progress::with_sink(ProgressMode::Lines, Box::new(out.clone()));
        let mut pass = p.pass("V1", PassKind::Offline, 3);
        fake_runtime(3, &mut |d, t| pass.update(d, t));
        pass.finish();
        let text = out.text();
        assert_eq!(text.lines().count(), 3, "{text}");
        assert!(text.contains("V1 offline: 2/3 samples"));
        p.cached("V1", PassKind::Offline, Duration::from_millis(250));
        assert!(out.text().ends_with("V1 offline: from cache in 0.25 s\n"));
    }

    #[test]
    fn quiet_mode_prints_nothing() {
        let out = Shared::default();
        let p = Progress::with_sink(ProgressMode::Quiet, Box::new(out.clone()));
        let mut pass = p.pass("V3", PassKind::Corridor, 51);
        fake_runtime(51, &mut pass);
        pass.finish();
        p.cached("V3", PassKind::Offline, Duration::ZERO);
        assert_eq!(out.text(), "");
    }

    #[test]
    fn bars_mode_tracks_position_and_never_writes_the_sink() {
        let out = Shared::default();
        let p = Progress::with_sink(ProgressMode::Bars, Box::new(out.clone()));
        let mut pass = p.pass("V1", PassKind::Offline, 10);
        fake_runtime(7, &mut pass);
        assert_eq!(pass.done(), 7);
        pass.update(12, 10);
        assert_eq!(pass.done(), 10, "done is clamped to total");
        let t = pass.finish();
        assert!(t < Duration::from_secs(60));
        assert_eq!(out.text(), "");
    }

    #[test]
    fn progress_can_move_to_the_runtimes_threads() {
        fn is_send<T: Send>(_: &T) {}
        let p = Progress::with_sink(ProgressMode::Quiet, Box::new(io::sink()));
        let mut pass = p.pass("V1", PassKind::Online, 2);
        is_send(&pass);
        let cb = pass.callback();
        is_send(&cb);
        std::thread::scope(|s| {
            s.spawn(move || {
                let mut cb = cb;
                cb(1, 2);
            });
        });
        assert_eq!(pass.done(), 1);
    }

    #[test]
    fn auto_mode_respects_quiet() {
        assert_eq!(ProgressMode::auto(true), ProgressMode::Quiet);
        assert_ne!(ProgressMode::auto(false), ProgressMode::Quiet);
    }
}
