//! The campaign file: a TOML description of many runs (which procedures, which grid of
//! parameters, what each run may use, which reports to make at the end).
//!
//! ```toml
//! [campaign]
//! name = "shapes"                 # default: the file's name without .toml
//! output = "recordings/shapes"    # default: recordings/<name> (relative to the current folder)
//!
//! [set]                           # --set values of every run
//! rig = "small"
//!
//! [resources]                     # of each run
//! threads = 1                     # DEM threads (default: cpus, else 1)
//! cpus = 1                        # Slurm --cpus-per-task (default: threads)
//! memory = "2 GB"                 # Slurm --mem
//! time = "30 min"                 # Slurm --time
//! partition = "batch"             # Slurm --partition
//!
//! [[study]]                       # a procedure and a grid: one run per point of the grid
//! name = "pull"                   # the run ids' prefix and the reports' group
//! procedure = "pull"              # a shipped procedure, or a .rhai file (relative to this file)
//! set = { pour = "cloud", count = 15 }            # fixed values of this study
//! grid = { shape = ["Z", "U"], seed = { from = 1, to = 3 } }   # every combination
//!
//! [[report]]                      # `granlab report` over some runs, at the end
//! name = "by-shape"
//! studies = ["pull"]              # default: every study
//! by = ["shape"]                  # one report per value (default: one report)
//! ```
//!
//! Values are the `--set` values of `granlab run` written as TOML: numbers, strings and
//! booleans. Every error names the file, line and column, the key path and what is
//! allowed ([`crate::input`] locates them, as it does for scene files).

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::input::{parse_toml, InputError, Source};

/// A campaign file as written (before expansion: see [`super::plan`]).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    /// Name and output folder.
    #[serde(default)]
    pub campaign: CampaignSection,
    /// `--set` values of every run, by parameter name.
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    /// What each run may use.
    #[serde(default)]
    pub resources: Resources,
    /// The studies: a procedure and a grid each.
    #[serde(default)]
    pub study: Vec<Study>,
    /// The reports made at the end.
    #[serde(default)]
    pub report: Vec<ReportSpec>,
}

/// `[campaign]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSection {
    /// The campaign's name (default: the file's stem).
    pub name: Option<String>,
    /// The folder it writes (default: `recordings/<name>`).
    pub output: Option<String>,
}

/// `[resources]`: what one run may use.
#[derive(Clone, Debug, Default, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Resources {
    /// DEM worker threads of a run (default: `cpus`, else 1). Results do not depend on it.
    pub threads: Option<u64>,
    /// CPUs a Slurm task asks for (`--cpus-per-task`; default: `threads`).
    pub cpus: Option<u64>,
    /// Memory a Slurm task asks for, e.g. `"2 GB"` (`--mem`).
    pub memory: Option<String>,
    /// Time limit of a Slurm task, e.g. `"30 min"`, `"2 h"` (`--time`).
    pub time: Option<String>,
    /// Slurm partition (`--partition`).
    pub partition: Option<String>,
}

/// `[[study]]`: one procedure over a grid of parameters.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// Name: the prefix of its run ids, and what reports select (default: `study<k>`).
    pub name: Option<String>,
    /// A shipped procedure or a `.rhai` file (relative to the campaign file).
    pub procedure: String,
    /// Fixed `--set` values of this study's runs (over the file's `[set]`).
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    /// Grid: each key takes each of its values, every combination once (in key order, the
    /// last key fastest). A value is a list, a `{ from, to }` range of integers (both
    /// included), or a single value.
    #[serde(default)]
    pub grid: BTreeMap<String, toml::Value>,
}

/// `[[report]]`: one `granlab report` (or one per group) over some of the runs.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportSpec {
    /// Name: the report's folder under `reports/` (default: `report<k>`).
    pub name: Option<String>,
    /// The studies whose runs it takes (default: all).
    #[serde(default)]
    pub studies: Vec<String>,
    /// Parameters to group by: one report per combination of their values.
    #[serde(default)]
    pub by: Vec<String>,
}

/// A campaign file read and parsed, with its text for locating later errors.
#[derive(Clone, Debug)]
pub struct Parsed {
    /// The file as parsed.
    pub file: CampaignFile,
    /// Its text and key spans.
    pub source: Source,
}

/// Parses a campaign file's text (`name` as the user named the file, for messages).
pub fn parse(name: &str, text: &str) -> Result<Parsed, InputError> {
    let (file, source) = parse_toml::<CampaignFile>(name, text)?;
    Ok(Parsed { file, source })
}

/// A TOML value as a `--set` value's text: `0.03`, `Z`, `true`; `None` for a table, list or
/// date.
pub fn value_text(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(x) if x.is_finite() => Some(format!("{x}")),
        toml::Value::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

/// The largest number of values one grid key may list (a typo in a range is refused
/// before it makes millions of runs).
pub const MAX_GRID_VALUES: i64 = 100_000;

/// A grid entry's values as `--set` texts, or a message saying what is allowed.
pub fn grid_values(v: &toml::Value) -> Result<Vec<String>, String> {
    const ALLOWED: &str =
        "a grid value is a list (`[1, 2]`), a range of integers (`{ from = 1, to = 5 }`) or one value";
    match v {
        toml::Value::Array(items) => {
            if items.is_empty() {
                return Err(format!("an empty list; {ALLOWED}"));
            }
            items
                .iter()
                .map(|x| {
                    value_text(x).ok_or_else(|| format!("a list of lists or tables; {ALLOWED}"))
                })
                .collect()
        }
        toml::Value::Table(t) => {
            let int = |key: &str| match t.get(key) {
                Some(toml::Value::Integer(i)) => Ok(*i),
                Some(_) => Err(format!("`{key}` must be an integer; {ALLOWED}")),
                None => Err(format!("`{key}` is missing; {ALLOWED}")),
            };
            if let Some(k) = t.keys().find(|k| *k != "from" && *k != "to") {
                return Err(format!("unknown key `{k}`; a range takes `from` and `to`"));
            }
            let (from, to) = (int("from")?, int("to")?);
            if to < from {
                return Err(format!("the range ends ({to}) before it starts ({from})"));
            }
            if to - from >= MAX_GRID_VALUES {
                return Err(format!(
                    "{} values: at most {MAX_GRID_VALUES} per grid key",
                    to as i128 - from as i128 + 1
                ));
            }
            Ok((from..=to).map(|i| i.to_string()).collect())
        }
        other => value_text(other)
            .map(|t| vec![t])
            .ok_or_else(|| ALLOWED.to_string()),
    }
}

/// Parses a memory size (`"2 GB"`, `"512 MB"`, `"2G"`, `"1.5 GiB"`) into MiB, as Slurm's
/// `--mem` takes it (rounded up).
pub fn memory_mib(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = (t[..split].trim(), t[split..].trim());
    let n: f64 = num
        .parse()
        .map_err(|_| format!("`{text}` is not a size; e.g. \"2 GB\", \"512 MB\""))?;
    let factor = match unit.to_ascii_lowercase().as_str() {
        "k" | "kb" | "kib" => 1.0 / 1024.0,
        "" | "m" | "mb" | "mib" => 1.0,
        "g" | "gb" | "gib" => 1024.0,
        "t" | "tb" | "tib" => 1024.0 * 1024.0,
        _ => {
            return Err(format!(
                "unknown unit `{unit}`; a size is a number with KB, MB, GB or TB"
            ))
        }
    };
    let mib = (n * factor).ceil();
    if !(1.0..1e12).contains(&mib) {
        return Err(format!("`{text}`: a size from 1 MB up"));
    }
    Ok(mib as u64)
}

/// Parses a time limit (`"30 min"`, `"2 h"`, `"90 s"`) into whole minutes, as Slurm's
/// `--time` takes them (rounded up).
pub fn time_minutes(text: &str) -> Result<u64, String> {
    let s = crate::units::parse(text, crate::units::Dimension::Time).map_err(|e| e.to_string())?;
    if !(s > 0.0 && s < 1e9) {
        return Err(format!("`{text}`: a time limit above 0"));
    }
    Ok((s / 60.0).ceil().max(1.0) as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_values_take_lists_ranges_and_single_values() {
        let v = |s: &str| -> toml::Value {
            toml::from_str::<toml::Table>(&format!("x = {s}")).unwrap()["x"].clone()
        };
        assert_eq!(grid_values(&v("[\"Z\", \"U\"]")).unwrap(), ["Z", "U"]);
        assert_eq!(
            grid_values(&v("{ from = 1, to = 3 }")).unwrap(),
            ["1", "2", "3"]
        );
        assert_eq!(grid_values(&v("0.05")).unwrap(), ["0.05"]);
        assert!(grid_values(&v("{ from = 3, to = 1 }"))
            .unwrap_err()
            .contains("before it starts"));
        assert!(grid_values(&v("[]")).unwrap_err().contains("empty"));
        assert!(grid_values(&v("{ from = 1, to = 10000000 }"))
            .unwrap_err()
            .contains("at most"));
    }

    #[test]
    fn sizes_and_times_are_read_with_their_units() {
        assert_eq!(memory_mib("2 GB").unwrap(), 2048);
        assert_eq!(memory_mib("512M").unwrap(), 512);
        assert!(memory_mib("2 parsecs").is_err());
        assert_eq!(time_minutes("30 min").unwrap(), 30);
        assert_eq!(time_minutes("2 h").unwrap(), 120);
        assert_eq!(time_minutes("90 s").unwrap(), 2);
        assert!(time_minutes("-1 s").is_err());
    }
}
