//! `--engine local`: the runs on this machine, `jobs` at once, each with its share of the
//! cores as DEM threads (results do not depend on the number of threads, so the share is a
//! matter of speed only). Each run is a [`task::execute`](super::task::execute) on a worker
//! thread, as a Slurm task would make it.
//!
//! Progress: on a terminal, one line per running run (its id, wall time, simulation time
//! and latest log entry) and one for the campaign; elsewhere (a log file, CI), one line
//! when a run starts and one when it ends, with the campaign's count.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::layout::Layout;
use super::manifest::{RunResult, Status};
use super::plan::RunSpec;
use super::task::{self, TaskOptions};
use super::CampaignError;

/// How many runs at once with how many threads each: `jobs` and `threads` as given, or
/// derived from the machine's cores (`cores / threads` runs; at least one).
pub fn share(cores: usize, jobs: Option<usize>, threads: usize) -> usize {
    jobs.unwrap_or_else(|| (cores / threads.max(1)).max(1))
        .max(1)
}

/// A run's progress, from the end of its log: `t = 1.2340 s: message`.
fn latest(layout: &Layout, id: &str) -> String {
    let text = task::tail(&layout.log(id), 2048);
    text.lines()
        .rev()
        .find_map(|l| {
            let rest = l.strip_prefix("[t = ")?;
            let (t, msg) = rest.split_once("] ")?;
            let msg = msg.split_once(": ").map_or(msg, |(_, m)| m);
            let msg: String = msg.chars().take(60).collect();
            Some(format!("t = {t}: {msg}"))
        })
        .unwrap_or_default()
}

enum Event {
    Started(usize),
    Finished(usize, Box<Result<RunResult, CampaignError>>),
}

/// Runs `todo` (indices into `runs`), `jobs` at once; `finished` is called on this thread
/// as each ends. A stop ends the running runs (their recordings finished) and starts no
/// more. Returns the results in `todo`'s order (`None` for runs never started).
pub fn run(
    layout: &Layout,
    runs: &[RunSpec],
    todo: &[usize],
    jobs: usize,
    options: &TaskOptions,
    stop: &Arc<AtomicBool>,
    mut finished: impl FnMut(&RunSpec, &Result<RunResult, CampaignError>),
) -> Vec<Option<Result<RunResult, CampaignError>>> {
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<Event>();
    let mut results: Vec<Option<Result<RunResult, CampaignError>>> =
        todo.iter().map(|_| None).collect();
    let total = todo.len();
    let mp = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
    let plain = mp.is_hidden();
    let campaign = mp.add(ProgressBar::new(total as u64));
    campaign.set_style(
        ProgressStyle::with_template("{bar:30.cyan/blue} {pos}/{len} runs {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let started = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(total) {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= total {
                    break;
                }
                let _ = tx.send(Event::Started(k));
                let r = task::execute(layout, &runs[todo[k]], options, stop);
                let _ = tx.send(Event::Finished(k, Box::new(r)));
            });
        }
        drop(tx);
        let mut bars: Vec<Option<(ProgressBar, Instant)>> = todo.iter().map(|_| None).collect();
        let (mut done, mut running) = (0usize, 0usize);
        let mut counts: std::collections::BTreeMap<&'static str, usize> = Default::default();
        let line = |done: usize,
                    running: usize,
                    counts: &std::collections::BTreeMap<&'static str, usize>| {
            let c: Vec<String> = counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
            format!(
                "{done} of {total} done{}{}, {running} running, {:.0} s",
                if c.is_empty() { "" } else { ": " },
                c.join(", "),
                started.elapsed().as_secs_f64()
            )
        };
        loop {
            match rx.recv_timeout(Duration::from_millis(250)) {
                Ok(Event::Started(k)) => {
                    running += 1;
                    let id = &runs[todo[k]].id;
                    if plain {
                        eprintln!("campaign: {id} started ({})", line(done, running, &counts));
                    } else {
                        let bar = mp.insert_before(&campaign, ProgressBar::new_spinner());
                        bar.set_style(
                            ProgressStyle::with_template("  {spinner} {msg}")
                                .expect("a valid template"),
                        );
                        bar.set_message(id.clone());
                        bars[k] = Some((bar, Instant::now()));
                    }
                }
                Ok(Event::Finished(k, r)) => {
                    let r = *r;
                    running -= 1;
                    done += 1;
                    let spec = &runs[todo[k]];
                    let word = match &r {
                        Ok(res) => res.status.map_or("?", Status::word),
                        Err(CampaignError::Busy { .. }) => "running elsewhere",
                        Err(_) => "failed to start",
                    };
                    *counts.entry(word).or_insert(0) += 1;
                    let what = match &r {
                        Ok(res) => format!(
                            "{} {word} in {:.1} s{}",
                            spec.id,
                            res.wall_s,
                            res.reason
                                .as_ref()
                                .map(|w| format!(": {w}"))
                                .unwrap_or_default()
                        ),
                        Err(e) => format!("{} {word}: {e}", spec.id),
                    };
                    if let Some((bar, _)) = bars[k].take() {
                        bar.finish_and_clear();
                        mp.remove(&bar);
                    }
                    campaign.inc(1);
                    if plain {
                        eprintln!("campaign: {what} ({})", line(done, running, &counts));
                    } else {
                        let _ = mp.println(format!("  {what}"));
                    }
                    finished(spec, &r);
                    results[k] = Some(r);
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if !plain {
                for (k, b) in bars.iter().enumerate() {
                    if let Some((bar, t0)) = b {
                        let id = &runs[todo[k]].id;
                        bar.set_message(format!(
                            "{id}  {:.0} s  {}",
                            t0.elapsed().as_secs_f64(),
                            latest(layout, id)
                        ));
                        bar.tick();
                    }
                }
                campaign.set_message(line(done, running, &counts));
            }
        }
        campaign.finish_and_clear();
    });
    results
}
