//! Procedures: lab sessions written as scripts, run against the twins in simulation time.
//!
//! A procedure is a [Rhai](https://rhai.rs) script. It talks to the instruments the way an
//! external client does, with SCPI lines (see `instruments/README.md` for every command),
//! and the lab runs it on a [`Bench`](crate::lab::bench::Bench) whose clock only moves
//! while the script waits for something. Every run is recorded ([`crate::record`]).
//!
//! # The sandbox
//!
//! Scripts get Rhai's standard library (arithmetic, strings, arrays, maps, closures) and
//! the functions below, nothing else: no files, no network, no processes, no `eval`, and
//! no wall clock (`sleep` and `timestamp` are refused: time is simulation time). Times and
//! numbers may be written as integers (`wait(1)`).
//! `import "column" as column;` loads a module of the shipped library
//! (`procedures/lib/`), never a file. Strings, arrays, maps and call depth are bounded.
//! Ctrl-C stops a script even in a loop that never waits.
//!
//! # Functions
//!
//! Instruments are named `instron`, `shaker` and `clamshell`. Times are seconds of
//! simulation time.
//!
//! | Function | What it does |
//! |---|---|
//! | `send(inst, line)` | sends a line and waits until the instrument has taken it up (a line held by `*OPC?` or `*WAI` waits for the operation) |
//! | `query(inst, line) -> string` | sends a line with a query and returns the reply |
//! | `query_num(inst, line) -> float` | the same, the reply read as a number |
//! | `command(inst, line)` | `send`, then reads `SYST:ERR?`: an error the line caused ends the script with the instrument's message |
//! | `check(inst)` | reads the error queue; any entry ends the script |
//! | `wait(t)` | lets `t` seconds pass |
//! | `wait_until(\|\| cond, timeout[, every]) -> bool` | evaluates `cond` after every control tick (or every `every` seconds) until it is true (returns `true`) or `timeout` has passed (`false`) |
//! | `telemetry(inst) -> map` | the latest telemetry sample: `seq`, `time` and one entry per channel, in the definition's units; `()` before the first |
//! | `now() -> float` | simulation time |
//! | `fixed(x, n) -> string` | `x` with `n` decimals, for messages |
//! | `log(x)`, `warn(x)`, `log_debug(x)`, `debug(x)` | the procedure's log (`/log`, with file and line); `print(x)` logs without them |
//! | `stage(name)` | names the stage the run is in (log and progress bar) |
//! | `plan(t)`, `plan([[t1, c1], [t2, c2], ...])` | the simulated time still to be stepped from now on, not counting time the world rests (for the progress bar and its ETA), as parts one after another, each `t` seconds at cost `c` per simulated second (any unit; `plan(t)` is one part); plan again once you know more, e.g. after a pour |
//! | `specimen_failed(reason)` | the specimen failed (a column that collapsed, a fixture that lost contact): marked (`specimen`), logged, and the run's result and exit code say so; the script goes on (usually to `return`) |
//! | `set_calm(rate)` | the viscous damping [1/s] with which a calm world that may rest is brought to rest (default 20; 0: never), see [`crate::dem::rest`]: turn it off where stability is what the test asks |
//! | `set_young(mpa) -> map` | stiffens (or softens) the grains and every material to `mpa` MPa, with the time step of a rig built so (the same fraction of the Rayleigh time); `energy_uj`: the elastic energy this adds to the contacts as they stand [uJ], `dt_us`: the new step [us]. Do it at rest |
//! | `set_gravity(fraction)` | gravity to `fraction` (0 to 10) of the standard 9.81 m/s^2, downwards: a soft model's weight kept in the lab's proportion to its stiffness (`sigma / E`; `procedures/lib/column.rhai`, `lighten`) |
//! | `make_flexible() -> int` | makes every chain-shaped particle (Z, U, Z90, rod) flexible from now on, those in the world included: beads held by bonds at the grains' modulus, nothing moved ([`crate::dem::flex`]); the count turned |
//! | `mark(name, #{...})` | a procedure mark on `/procedure/mark`: what the validator and the analyses read (e.g. `prestrain`, `test_end`) |
//! | `snapshot()` | a DEM snapshot now (besides the periodic ones) |
//! | `set_timeout(t)` | longest a `send`/`query` waits for its answer (default 3600 s) |
//! | `turn_onto_supports() -> map` | by hand: turns the column onto the bending supports ([`hands::turn_onto_supports`]); `length_mm`, `top_mm`, `axis_mm`, `tilt_deg` (laid on both supports, the +x end lower for a positive tilt) |
//! | `place_hook(shape, k) -> map` | by hand: lays a hook particle on the bed, on a wire of stiffness `k` [N/m] to the crosshead ([`hands::place_hook`]); `z_mm`, `bed_top_mm`, `particle` (its index among the particles) |
//! | `count_above(z_mm) -> int` | bodies whose centre is above `z_mm` |
//! | `count_beyond(r_mm) -> int` | bodies whose centre is farther than `r_mm` from the mould's axis |
//! | `rig() -> map` | the rig's dimensions: `mould_diameter_mm`, `mould_height_mm`, `platen_start_mm`, `span_mm`, `d_mm` (the particles' sphere diameter) |
//!
//! `throw "message"` ends the script with an error. Every error names its file, line and
//! column, and the calls it went through; the recording keeps everything up to it, and the
//! error itself is the last entry of `/log` (level fatal).
//!
//! # Parameters
//!
//! A procedure declares its parameters in `fn params()` ([`params`]); the runner reads
//! them without running the script, applies `--set key=value` overrides, checks them, and
//! hands the values to the script as the constant map `PARAMS`. A parameter named `rig`
//! (`small` or `full`) chooses the rig ([`crate::lab::rig::RigParams`]); one named
//! `time_scale` is recorded in the `procedure` metadata for the validator. Everything
//! needed to run it again is recorded: the script and the library as attachments
//! (`procedure/<name>.rhai`, `procedure/lib/<module>.rhai`), the values as the `params`
//! metadata record, the instrument files and the version (`run`).
//!
//! ```no_run
//! use granlab::procedure::{self, Procedure, RunOptions};
//!
//! let p = Procedure::load("compression").unwrap();
//! let compiled = procedure::compile(&p).unwrap();
//! let values = procedure::params::resolve(&compiled.params, &p.name, &["eps0=0.05".into()]).unwrap();
//! let outcome = procedure::run(&p, &compiled, &values, &RunOptions::new("run.mcap")).unwrap();
//! assert!(outcome.error.is_none());
//! ```

mod api;
pub mod hands;
pub mod params;
pub mod rerun;
pub mod runner;
mod session;

pub use runner::{compile, run, Compiled, Procedure, ProcedureError, RunOptions, RunOutcome};
