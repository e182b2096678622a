//! The reports at the end of a campaign: `granlab report` over the runs each `[[report]]`
//! selects (one report per group of its `by` values), into `reports/NAME/`.
//!
//! A report takes the runs that ended `ok` or `specimen-failed` with a whole recording. It
//! is made again only when its runs' recordings changed (their hashes are kept in
//! `reports/NAME/campaign-inputs.txt`), so a campaign run again after it finished costs
//! nothing.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};

use super::layout::Layout;
use super::manifest::{Manifest, Status};
use super::plan::Plan;

/// Makes the plan's reports; returns name -> `ok`, `unchanged` or why not.
pub fn make(
    layout: &Layout,
    plan: &Plan,
    manifest: &Manifest,
    exe: &Path,
) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for r in &plan.reports {
        let mut files = Vec::new();
        let mut inputs = String::new();
        for id in &r.runs {
            let Some(m) = manifest.runs.iter().find(|m| &m.id == id) else {
                continue;
            };
            if !matches!(m.status, Status::Ok | Status::SpecimenFailed) {
                continue;
            }
            let Some(res) = &m.result else { continue };
            files.push(layout.recording(id));
            inputs += &format!("{id} {}\n", res.recording_hash.clone().unwrap_or_default());
        }
        if files.is_empty() {
            out.insert(r.name.clone(), "no finished runs to report on".into());
            continue;
        }
        let dir = layout.report(&r.name);
        let stamp = dir.join("campaign-inputs.txt");
        if dir.join("index.html").exists()
            && std::fs::read_to_string(&stamp).is_ok_and(|t| t == inputs)
        {
            out.insert(r.name.clone(), "unchanged".into());
            continue;
        }
        let log_path = layout.report_log(&r.name);
        let log = std::fs::File::create(&log_path);
        let status = match log {
            Ok(log) => {
                let err = log.try_clone();
                let mut cmd = Command::new(exe);
                cmd.arg("report")
                    .args(&files)
                    .arg("-o")
                    .arg(&dir)
                    .stdin(Stdio::null())
                    .stdout(log);
                if let Ok(err) = err {
                    cmd.stderr(err);
                }
                cmd.status().map_err(|e| e.to_string())
            }
            Err(e) => Err(e.to_string()),
        };
        let word = match status {
            Ok(s) if s.success() => {
                let _ = std::fs::write(&stamp, &inputs);
                "ok".to_string()
            }
            Ok(s) => {
                let text = super::task::tail(&log_path, 4096);
                let why = text
                    .lines()
                    .rev()
                    .find_map(|l| l.strip_prefix("granlab: "))
                    .unwrap_or("see its log")
                    .to_string();
                format!("granlab report exited {}: {why}", s.code().unwrap_or(-1))
            }
            Err(e) => format!("granlab report could not be run: {e}"),
        };
        out.insert(r.name.clone(), word);
    }
    out
}
