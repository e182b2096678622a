//! A campaign file expanded into runs: each study's grid multiplied out, every value checked
//! against its procedure's declared parameters, and each run given a stable id.
//!
//! A run's id is a readable prefix (the study's name and the grid's values) and a hash of
//! what makes the run: the procedure as the file names it and its `--set` values, sorted by
//! key, each as the procedure reads it (`eps0 = 0.030` and `eps0 = 0.03` are the same run).
//! Threads are not part of it: they change nothing in a run's results. The same run in a
//! campaign file edited later (more seeds, another study) keeps its id, so its recording is
//! kept.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::file::{self, grid_values, value_text, Parsed};
use super::layout::{fnv1a, FNV_OFFSET};
use crate::input::InputError;
use crate::procedure::{self, params, Procedure};

/// The most runs one campaign may expand into.
pub const MAX_RUNS: usize = 100_000;

/// One run of a campaign.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunSpec {
    /// Stable id: `<study>-<grid key and value>...-<hash>` (`pull-seed1-shapeZ-1a2b3c4d`; the
    /// key left out where the study is named after it: `eps0-0.01-...`).
    pub id: String,
    /// The study it belongs to.
    pub study: String,
    /// What `granlab run` is given: a shipped procedure's name or a `.rhai` file's path.
    pub procedure: String,
    /// The `--set` values, `key=value`, sorted by key (as the procedure reads them).
    pub sets: Vec<String>,
    /// Every parameter's value, the defaults included (for grouping reports).
    pub values: BTreeMap<String, String>,
    /// DEM threads.
    pub threads: usize,
}

impl RunSpec {
    /// The `--set` values as a map.
    pub fn params(&self) -> BTreeMap<String, String> {
        self.sets
            .iter()
            .filter_map(|s| s.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }
}

/// Resources of each run, resolved (file, then flags).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct RunResources {
    /// DEM threads of a run.
    pub threads: usize,
    /// CPUs of a Slurm task.
    pub cpus: usize,
    /// Memory of a Slurm task [MiB].
    pub memory_mib: Option<u64>,
    /// Time limit of a Slurm task [min].
    pub time_min: Option<u64>,
    /// Slurm partition.
    pub partition: Option<String>,
}

/// Flags that replace the file's resources.
#[derive(Clone, Debug, Default)]
pub struct ResourceFlags {
    /// `--threads`.
    pub threads: Option<usize>,
    /// `--cpus`.
    pub cpus: Option<usize>,
    /// `--memory`.
    pub memory: Option<String>,
    /// `--time`.
    pub time: Option<String>,
    /// `--partition`.
    pub partition: Option<String>,
}

/// One report to make: a folder under `reports/` and the runs it takes.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ReportPlan {
    /// Folder name: the report's name, and its group's values when it groups by some.
    pub name: String,
    /// The runs, in plan order.
    pub runs: Vec<String>,
}

/// A campaign expanded.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Plan {
    /// The campaign's name.
    pub name: String,
    /// The campaign file as the user named it.
    pub file: String,
    /// The folder the file asks for (`[campaign] output`), if it does.
    pub output: Option<String>,
    /// Every run, in file order (studies in order, each grid's last key fastest).
    pub runs: Vec<RunSpec>,
    /// The reports.
    pub reports: Vec<ReportPlan>,
    /// What each run may use.
    pub resources: RunResources,
}

/// Whether a name may be a file name: letters, digits, `.`, `_`, `-`, not starting with `.`.
fn plain_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name.len() <= 80
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
}

/// A value as an id part: letters, digits and `.`, `-`, other characters as `_`.
fn id_part(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The `--set` error's reason, without the `--set key=value: ` it starts with.
fn reason(message: &str) -> String {
    match message.split_once(": ") {
        Some((head, rest)) if head.starts_with("--set ") => rest.to_string(),
        _ => message.to_string(),
    }
}

/// One study's procedure, loaded and compiled.
struct Loaded {
    /// What `granlab run` is given.
    arg: String,
    procedure: Procedure,
    specs: Vec<params::ParamSpec>,
}

/// Loads a study's procedure: a shipped one by name, else a file relative to the campaign
/// file's folder.
fn load(name: &str, base: &Path) -> Result<Loaded, String> {
    if let Some(p) = Procedure::builtin(name) {
        let compiled = procedure::compile(&p).map_err(|e| e.to_string())?;
        return Ok(Loaded {
            arg: name.to_string(),
            procedure: p,
            specs: compiled.params,
        });
    }
    let path = if Path::new(name).is_absolute() {
        PathBuf::from(name)
    } else {
        base.join(name)
    };
    if !path.is_file() {
        let names: Vec<&str> = procedure::runner::BUILTIN.iter().map(|b| b.0).collect();
        return Err(format!(
            "neither a shipped procedure ({}) nor a file ({} does not exist)",
            names.join(", "),
            path.display()
        ));
    }
    let abs = std::fs::canonicalize(&path).unwrap_or(path);
    let arg = abs.to_string_lossy().into_owned();
    let p = Procedure::load(&arg).map_err(|e| e.to_string())?;
    let compiled = procedure::compile(&p).map_err(|e| e.to_string())?;
    Ok(Loaded {
        arg,
        procedure: p,
        specs: compiled.params,
    })
}

/// Checks one value against a procedure's parameters; `Ok` with the value as the procedure
/// reads it.
fn check(l: &Loaded, key: &str, text: &str) -> Result<String, String> {
    if key == "trials" {
        return Err(
            "a campaign makes one recording per run: give a range of seeds in the study's grid instead"
                .into(),
        );
    }
    let values = params::resolve(&l.specs, &l.procedure.name, &[format!("{key}={text}")])
        .map_err(|e| reason(&e))?;
    Ok(values.get(key).map(|v| v.to_string()).unwrap_or_default())
}

/// Expands a parsed campaign file (`path` as the user named it) with the resource flags.
pub fn expand(parsed: &Parsed, path: &Path, flags: &ResourceFlags) -> Result<Plan, InputError> {
    let f = &parsed.file;
    let src = &parsed.source;
    let err = |at: &str, msg: String| src.error(at, msg);
    let name = match &f.campaign.name {
        Some(n) => n.clone(),
        None => path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "campaign".into()),
    };
    if !plain_name(&name) {
        return Err(err(
            "campaign.name",
            "a name of letters, digits, `.`, `_` and `-` (at most 80)".into(),
        ));
    }
    let resources = resources(parsed, flags)?;
    if f.study.is_empty() {
        return Err(err(
            "study",
            "no [[study]]: a campaign needs at least one".into(),
        ));
    }
    let base = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let base = if base.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        base
    };
    let mut runs: Vec<RunSpec> = Vec::new();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut study_names: Vec<String> = Vec::new();
    for (k, study) in f.study.iter().enumerate() {
        let at = format!("study[{k}]");
        let sname = study
            .name
            .clone()
            .unwrap_or_else(|| format!("study{}", k + 1));
        if !plain_name(&sname) {
            return Err(err(
                &format!("{at}.name"),
                "a name of letters, digits, `.`, `_` and `-` (at most 80)".into(),
            ));
        }
        if study_names.contains(&sname) {
            return Err(err(
                &format!("{at}.name"),
                "another study has this name".into(),
            ));
        }
        study_names.push(sname.clone());
        let l = load(&study.procedure, &base).map_err(|e| err(&format!("{at}.procedure"), e))?;
        // The fixed values: the file's [set], then the study's own.
        let mut fixed: BTreeMap<String, String> = BTreeMap::new();
        for (scope, table) in [
            ("set".to_string(), &f.set),
            (format!("{at}.set"), &study.set),
        ] {
            for (key, v) in table {
                let kp = format!("{scope}.{key}");
                let text = value_text(v)
                    .ok_or_else(|| err(&kp, "expected a number, a string or true/false".into()))?;
                let canon = check(&l, key, &text).map_err(|e| {
                    let e = if scope == "set" {
                        format!("{e} (in study `{sname}`, procedure {})", l.procedure.name)
                    } else {
                        e
                    };
                    err(&kp, e)
                })?;
                fixed.insert(key.clone(), canon);
            }
        }
        let mut axes: Vec<(String, Vec<String>)> = Vec::new();
        let mut count: usize = 1;
        for (key, v) in &study.grid {
            let kp = format!("{at}.grid.{key}");
            if study.set.contains_key(key) {
                return Err(err(
                    &kp,
                    format!("`{key}` is also in this study's `set`: give it in one place"),
                ));
            }
            let texts = grid_values(v).map_err(|e| err(&kp, e))?;
            let mut canon = Vec::new();
            for t in &texts {
                let c = check(&l, key, t).map_err(|e| err(&kp, format!("{t}: {e}")))?;
                if canon.contains(&c) {
                    return Err(err(&kp, format!("{t}: listed twice")));
                }
                canon.push(c);
            }
            count = count.saturating_mul(canon.len());
            axes.push((key.clone(), canon));
        }
        if count.saturating_add(runs.len()) > MAX_RUNS {
            return Err(err(
                &format!("{at}.grid"),
                format!("{count} runs: a campaign makes at most {MAX_RUNS}"),
            ));
        }
        // Every combination, the last key fastest.
        for n in 0..count {
            let mut sets = fixed.clone();
            let mut prefix = sname.clone();
            let mut rest = n;
            let mut picked = vec![0; axes.len()];
            for (i, (_, vals)) in axes.iter().enumerate().rev() {
                picked[i] = rest % vals.len();
                rest /= vals.len();
            }
            for (i, (key, vals)) in axes.iter().enumerate() {
                let v = &vals[picked[i]];
                sets.insert(key.clone(), v.clone());
                prefix.push('-');
                // `eps0-0.01` in a study named after its one key, else `seed1`.
                if *key != sname {
                    prefix.push_str(&id_part(key));
                }
                prefix.push_str(&id_part(v));
            }
            let sets: Vec<String> = sets.iter().map(|(k, v)| format!("{k}={v}")).collect();
            let values = params::resolve(&l.specs, &l.procedure.name, &sets)
                .map_err(|e| err(&at, e))?
                .into_iter()
                .map(|(k, v)| (k, v.to_string()))
                .collect();
            let id = run_id(&prefix, &study.procedure, &sets);
            if let Some(&j) = seen.get(&id) {
                return Err(err(
                    &at,
                    format!(
                        "run {id} ({}) is also a run of study `{}`: two runs would write the same recording",
                        sets.join(" "),
                        runs[j].study
                    ),
                ));
            }
            seen.insert(id.clone(), runs.len());
            runs.push(RunSpec {
                id,
                study: sname.clone(),
                procedure: l.arg.clone(),
                sets,
                values,
                threads: resources.threads,
            });
        }
    }
    let reports = reports(parsed, &runs, &study_names)?;
    Ok(Plan {
        name,
        file: path.display().to_string(),
        output: f.campaign.output.clone(),
        runs,
        reports,
        resources,
    })
}

/// The id of a run: `prefix` (cut to 80 characters), then 8 hex digits of the FNV-1a hash
/// of the procedure and the sorted `--set` values.
pub fn run_id(prefix: &str, procedure: &str, sets: &[String]) -> String {
    let mut h = fnv1a(FNV_OFFSET, procedure.as_bytes());
    for s in sets {
        h = fnv1a(h, b"\n");
        h = fnv1a(h, s.as_bytes());
    }
    // A finishing mix (MurmurHash3's), so that runs that differ in one digit differ in
    // every digit of the id.
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    let prefix: String = prefix.chars().take(80).collect();
    format!("{prefix}-{:08x}", h >> 32)
}

fn resources(parsed: &Parsed, flags: &ResourceFlags) -> Result<RunResources, InputError> {
    let r = &parsed.file.resources;
    let src = &parsed.source;
    let count = |key: &str, v: Option<u64>| -> Result<Option<usize>, InputError> {
        match v {
            Some(n) if (1..=1024).contains(&n) => Ok(Some(n as usize)),
            Some(_) => Err(src.error(&format!("resources.{key}"), "an integer from 1 to 1024")),
            None => Ok(None),
        }
    };
    let threads = flags.threads.or(count("threads", r.threads)?);
    let cpus = flags.cpus.or(count("cpus", r.cpus)?);
    let threads = threads.or(cpus).unwrap_or(1);
    let cpus = cpus.unwrap_or(threads);
    let memory_mib = match (&flags.memory, &r.memory) {
        (Some(m), _) => Some(file::memory_mib(m).map_err(|e| InputError {
            file: "--memory".into(),
            location: None,
            path: String::new(),
            value: None,
            message: e,
        })?),
        (None, Some(m)) => Some(file::memory_mib(m).map_err(|e| src.error("resources.memory", e))?),
        (None, None) => None,
    };
    let time_min = match (&flags.time, &r.time) {
        (Some(t), _) => Some(file::time_minutes(t).map_err(|e| InputError {
            file: "--time".into(),
            location: None,
            path: String::new(),
            value: None,
            message: e,
        })?),
        (None, Some(t)) => Some(file::time_minutes(t).map_err(|e| src.error("resources.time", e))?),
        (None, None) => None,
    };
    Ok(RunResources {
        threads,
        cpus,
        memory_mib,
        time_min,
        partition: flags.partition.clone().or(r.partition.clone()),
    })
}

fn reports(
    parsed: &Parsed,
    runs: &[RunSpec],
    studies: &[String],
) -> Result<Vec<ReportPlan>, InputError> {
    let src = &parsed.source;
    let mut out: Vec<ReportPlan> = Vec::new();
    for (k, r) in parsed.file.report.iter().enumerate() {
        let at = format!("report[{k}]");
        let name = r.name.clone().unwrap_or_else(|| format!("report{}", k + 1));
        if !plain_name(&name) {
            return Err(src.error(
                &format!("{at}.name"),
                "a name of letters, digits, `.`, `_` and `-` (at most 80)",
            ));
        }
        for (i, s) in r.studies.iter().enumerate() {
            if !studies.contains(s) {
                return Err(src.error(
                    &format!("{at}.studies[{i}]"),
                    format!(
                        "no study of that name; the studies are: {}",
                        studies.join(", ")
                    ),
                ));
            }
        }
        let chosen: Vec<&RunSpec> = runs
            .iter()
            .filter(|run| r.studies.is_empty() || r.studies.contains(&run.study))
            .collect();
        for (i, key) in r.by.iter().enumerate() {
            if !chosen.iter().any(|run| run.values.contains_key(key)) {
                return Err(src.error(
                    &format!("{at}.by[{i}]"),
                    "no run of this report has a parameter of that name",
                ));
            }
        }
        let mut groups: BTreeMap<Vec<String>, Vec<String>> = BTreeMap::new();
        let mut order: Vec<Vec<String>> = Vec::new();
        for run in chosen {
            let key: Vec<String> =
                r.by.iter()
                    .map(|b| run.values.get(b).cloned().unwrap_or_else(|| "none".into()))
                    .collect();
            if !groups.contains_key(&key) {
                order.push(key.clone());
            }
            groups.entry(key).or_default().push(run.id.clone());
        }
        for key in order {
            let mut folder = name.clone();
            for (b, v) in r.by.iter().zip(&key) {
                folder.push('-');
                folder.push_str(&id_part(b));
                folder.push_str(&id_part(v));
            }
            if out.iter().any(|o| o.name == folder) {
                return Err(src.error(
                    &format!("{at}.name"),
                    format!("report `{folder}` is made twice"),
                ));
            }
            out.push(ReportPlan {
                name: folder,
                runs: groups.remove(&key).unwrap_or_default(),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Result<Plan, String> {
        let parsed = file::parse("c.toml", text).map_err(|e| e.to_string())?;
        expand(&parsed, Path::new("c.toml"), &ResourceFlags::default()).map_err(|e| e.to_string())
    }

    #[test]
    fn a_grid_is_multiplied_out_with_stable_ids() {
        let p = plan(
            "[set]\nrig = \"small\"\n[[study]]\nname = \"p\"\nprocedure = \"pull\"\nset = { count = 15 }\ngrid = { shape = [\"Z\", \"U\"], seed = { from = 1, to = 3 } }\n",
        )
        .unwrap();
        assert_eq!(p.runs.len(), 6);
        assert!(
            p.runs[0].id.starts_with("p-seed1-shapeZ-"),
            "{}",
            p.runs[0].id
        );
        assert!(
            p.runs[1].id.starts_with("p-seed1-shapeU-"),
            "{}",
            p.runs[1].id
        );
        assert_eq!(
            p.runs[0].sets,
            ["count=15", "rig=small", "seed=1", "shape=Z"]
        );
        // The same values written otherwise are the same run.
        let q = plan(
            "[[study]]\nname = \"p\"\nprocedure = \"pull\"\nset = { count = \"15\", rig = \"small\" }\ngrid = { seed = [1, 2, 3], shape = [\"Z\", \"U\"] }\n",
        )
        .unwrap();
        assert_eq!(p.runs[0].id, q.runs[0].id);
        assert_eq!(p.resources.threads, 1);
    }

    #[test]
    fn bad_values_are_located_with_what_is_allowed() {
        let e =
            plan("[[study]]\nprocedure = \"pull\"\ngrid = { lift = [10, 5000] }\n").unwrap_err();
        assert_eq!(
            e,
            "c.toml:3:17: study[0].grid.lift = [10, 5000]: 5000: 5000 is out of range: a number from 1 to 500 (`lift` is a number from 1 to 500; default 30)"
        );
        let e = plan("[[study]]\nprocedure = \"pull\"\nset = { trials = 3 }\n").unwrap_err();
        assert!(
            e.starts_with(
                "c.toml:3:18: study[0].set.trials = 3: a campaign makes one recording per run"
            ),
            "{e}"
        );
        let e = plan("[[study]]\nprocedure = \"pul\"\n").unwrap_err();
        assert!(
            e.starts_with("c.toml:2:13: study[0].procedure = \"pul\": neither a shipped procedure"),
            "{e}"
        );
        let e = plan("[resources]\nmemory = \"2 parsecs\"\n[[study]]\nprocedure = \"pull\"\n")
            .unwrap_err();
        assert!(
            e.starts_with("c.toml:2:10: resources.memory = \"2 parsecs\": unknown unit"),
            "{e}"
        );
        let e = plan("[[study]]\nprocedure = \"pull\"\ncolour = 1\n").unwrap_err();
        assert!(e.starts_with("c.toml:3:1: study[0].colour: unknown key; allowed keys: name, procedure, set, grid"), "{e}");
        let e = plan("[[study]]\nname = \"a\"\nprocedure = \"pull\"\n[[study]]\nname = \"b\"\nprocedure = \"pull\"\n[[report]]\nstudies = [\"c\"]\n").unwrap_err();
        assert!(
            e.contains(
                "report[0].studies[0] = \"c\": no study of that name; the studies are: a, b"
            ),
            "{e}"
        );
    }

    #[test]
    fn two_studies_with_the_same_run_are_refused() {
        let e = plan("[[study]]\nname = \"a\"\nprocedure = \"pull\"\n[[study]]\nname = \"a2\"\nprocedure = \"pull\"\n");
        // Different names give different ids: both run (the prefix is part of the id).
        assert!(e.is_ok());
        let e = plan("[[study]]\nname = \"a\"\nprocedure = \"pull\"\ngrid = { seed = [1, 1] }\n")
            .unwrap_err();
        assert!(e.contains("1: listed twice"), "{e}");
    }

    #[test]
    fn reports_group_by_parameters() {
        let p = plan(
            "[[study]]\nname = \"p\"\nprocedure = \"pull\"\ngrid = { shape = [\"Z\", \"U\"], seed = [1, 2] }\n[[report]]\nname = \"r\"\nby = [\"shape\"]\n[[report]]\nname = \"all\"\n",
        )
        .unwrap();
        let names: Vec<&str> = p.reports.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["r-shapeZ", "r-shapeU", "all"]);
        assert_eq!(p.reports[0].runs.len(), 2);
        assert_eq!(p.reports[2].runs.len(), 4);
    }
}
