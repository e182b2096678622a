//! `granlab campaign status DIR`: where a campaign stands, from its folder alone (and from
//! `squeue`, for the runs its latest Slurm job still holds).

use super::layout::Layout;
use super::manifest::{Manifest, Status};
use super::run::{read_plan, run_line};
use super::slurm;
use super::CampaignError;

/// The manifest of a campaign folder as it stands now (nothing is written); runs still
/// waiting in the latest Slurm job's queue are `pending`.
pub fn status(layout: &Layout) -> Result<Manifest, CampaignError> {
    let plan = read_plan(layout)?;
    let mut m = Manifest::gather(layout, &plan);
    if let Some(job) = slurm::jobs(layout).pop() {
        if let Some(states) = slurm::queue_states(&job.id) {
            for (k, st) in states {
                let Some(id) = job.ids.get(k) else { continue };
                if let Some(run) = m.runs.iter_mut().find(|r| &r.id == id) {
                    if st == "PENDING" && !run.status.is_done() && run.status != Status::Running {
                        run.status = Status::Pending;
                    }
                }
            }
            let runs = std::mem::take(&mut m.runs);
            let reports = std::mem::take(&mut m.reports);
            m = Manifest::of(&plan, runs);
            m.reports = reports;
        }
    }
    if let Some(old) = Manifest::read(layout) {
        m.reports = old.reports;
    }
    Ok(m)
}

/// The status as text: a header, one line per run, the reports.
pub fn render(layout: &Layout, m: &Manifest) -> String {
    let mut s = format!(
        "campaign {} ({}) in {}: {}\n",
        m.campaign,
        m.file,
        layout.root.display(),
        m.summary()
    );
    s += &format!(
        "  {:<44} {:<16} {:>9}  {:<16}  reason\n",
        "run", "status", "wall", "state hash"
    );
    for r in &m.runs {
        s += &format!(
            "  {}\n",
            run_line(&r.id, r.status, r.result.as_ref()).trim_end()
        );
        if let Some(res) = &r.result {
            if !res.lost.is_empty() {
                s += &format!(
                    "    a killed attempt's recording, recovered: {}\n",
                    res.lost.join("; ")
                );
            }
        }
    }
    for (name, word) in &m.reports {
        s += &format!("  report {name}: {word}\n");
    }
    s
}
