//! Loading, checking and running a procedure: the sandboxed engine, the script's errors
//! with their file, line and column, and the recording around the run.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use rhai::module_resolvers::StaticModuleResolver;
use rhai::{CallFnOptions, Engine, EvalAltResult, Map, Module, Position, Scope, AST};

use crate::lab::bench::BenchParams;
use crate::lab::recording;
use crate::lab::rig::{self, RigParams};
use crate::lab::setup::{standard_bench, InstrumentFiles};
use crate::math::Real;
use crate::record::{Attachment, LogLevel, RecordOptions, RecordSummary, Recorder};

use super::params::{self, ParamSpec, Value};
use super::session::{Halt, Progress, Session};

/// The shipped procedures: (name, file in the repository, text).
pub const BUILTIN: &[(&str, &str, &str)] = &[
    (
        "compression",
        "procedures/compression.rhai",
        include_str!("../../procedures/compression.rhai"),
    ),
    (
        "column",
        "procedures/column.rhai",
        include_str!("../../procedures/column.rhai"),
    ),
    (
        "bending",
        "procedures/bending.rhai",
        include_str!("../../procedures/bending.rhai"),
    ),
    (
        "vibration",
        "procedures/vibration.rhai",
        include_str!("../../procedures/vibration.rhai"),
    ),
    (
        "pull",
        "procedures/pull.rhai",
        include_str!("../../procedures/pull.rhai"),
    ),
];

/// The shipped library modules a procedure may `import` (by name): (name, file, text).
pub const LIBRARY: &[(&str, &str, &str)] = &[(
    "column",
    "procedures/lib/column.rhai",
    include_str!("../../procedures/lib/column.rhai"),
)];

/// The default procedure of `granlab run`.
pub const DEFAULT: &str = "compression";

/// Why a procedure could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum ProcedureError {
    /// The file could not be read.
    #[error("{file}: {error}")]
    Read {
        /// The file.
        file: String,
        /// The system's message.
        error: String,
    },
    /// The script is not valid Rhai, or it ended with an error; located in the file.
    #[error("{file}:{line}:{column}: {message}{}", trace_text(.trace))]
    Script {
        /// The file the error is in.
        file: String,
        /// Line (1-based; 0 when unknown).
        line: usize,
        /// Column (1-based; 0 when unknown).
        column: usize,
        /// What was wrong.
        message: String,
        /// The calls it went through, outermost first: `in build, called at
        /// procedures/x.rhai:3:5`.
        trace: Vec<String>,
    },
    /// The `params()` declaration is wrong.
    #[error("{file}: params(): {message}")]
    Declaration {
        /// The file.
        file: String,
        /// What was wrong.
        message: String,
    },
    /// A `--set` override is wrong.
    #[error("{0}")]
    Param(String),
    /// The lab could not be set up.
    #[error("{0}")]
    Setup(String),
    /// The recording could not be written.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// The simulation stopped under the script (Ctrl-C).
    #[error("{0}")]
    Halted(String),
    /// A blow-up guard of the DEM stopped the simulation (an overlap, a displacement or an
    /// energy beyond its bound): the run's state can no longer be trusted.
    #[error("{0}")]
    Guard(String),
}

fn trace_text(trace: &[String]) -> String {
    trace.iter().map(|t| format!("\n    {t}")).collect()
}

impl ProcedureError {
    /// Whether the error is in the user's input (the script text, its parameters), as
    /// opposed to the run failing.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            ProcedureError::Read { .. }
                | ProcedureError::Declaration { .. }
                | ProcedureError::Param(_)
        )
    }
}

/// A procedure's text and the library modules it can import.
#[derive(Clone, Debug, PartialEq)]
pub struct Procedure {
    /// Name: the file stem (`compression`).
    pub name: String,
    /// The file it came from, as messages name it (`procedures/compression.rhai`).
    pub file: String,
    /// The script.
    pub text: String,
    /// Importable modules: (name, file, text); the shipped [`LIBRARY`] by default.
    pub library: Vec<(String, String, String)>,
}

impl Procedure {
    /// A shipped procedure by name.
    pub fn builtin(name: &str) -> Option<Procedure> {
        BUILTIN
            .iter()
            .find(|(n, _, _)| *n == name)
            .map(|(n, file, text)| Procedure::new(n, file, text))
    }

    /// A procedure from its text, with the shipped library.
    pub fn new(name: &str, file: &str, text: &str) -> Procedure {
        Procedure {
            name: name.to_string(),
            file: file.to_string(),
            text: text.to_string(),
            library: LIBRARY
                .iter()
                .map(|(n, f, t)| (n.to_string(), f.to_string(), t.to_string()))
                .collect(),
        }
    }

    /// A shipped procedure's name, or a file path.
    pub fn load(which: &str) -> Result<Procedure, ProcedureError> {
        if let Some(p) = Procedure::builtin(which) {
            return Ok(p);
        }
        let path = Path::new(which);
        let text = std::fs::read_to_string(path).map_err(|e| ProcedureError::Read {
            file: which.to_string(),
            error: if path.extension().is_none() && !which.contains('/') {
                let names: Vec<&str> = BUILTIN.iter().map(|b| b.0).collect();
                format!(
                    "no shipped procedure of that name ({}) and no such file ({e})",
                    names.join(", ")
                )
            } else {
                e.to_string()
            },
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| which.to_string());
        Ok(Procedure::new(&name, which, &text))
    }
}

/// A procedure, parsed, with its declared parameters.
pub struct Compiled {
    ast: AST,
    /// The parameters `params()` declares (none without a `params()`).
    pub params: Vec<ParamSpec>,
}

/// The sandboxed engine: Rhai's standard library (no file, network or process access is
/// in it), no `eval`, imports only from the procedure's library, bounded sizes and depths.
fn sandbox() -> Engine {
    let mut engine = Engine::new();
    // No file resolver, not even while the library itself is compiled.
    engine.set_module_resolver(rhai::module_resolvers::DummyModuleResolver::new());
    engine.disable_symbol("eval");
    // The standard library's wall-clock functions: `sleep` would block outside simulation
    // time (and past Ctrl-C), `timestamp` would make a run depend on the wall clock.
    let refused = || -> Result<(), Box<EvalAltResult>> {
        Err("sleep() is not available in a procedure: it would wait in wall-clock time; use wait(t), which waits in simulation time".into())
    };
    // Both overloads, so they replace the standard library's (an exact type wins).
    engine.register_fn("sleep", move |_: i64| refused());
    engine.register_fn("sleep", move |_: f64| refused());
    engine.register_fn("timestamp", || -> Result<(), Box<EvalAltResult>> {
        Err("timestamp() is not available in a procedure: it would read the wall clock; use now(), the simulation time".into())
    });
    engine.set_max_call_levels(64);
    engine.set_max_expr_depths(128, 64);
    engine.set_max_string_size(1 << 20);
    engine.set_max_array_size(1 << 20);
    engine.set_max_map_size(1 << 16);
    engine.set_max_modules(16);
    engine
}

/// Turns a Rhai error into one located in its file, with the chain of calls it went
/// through.
fn located(file: &str, error: &EvalAltResult) -> ProcedureError {
    let mut trace = Vec::new();
    let mut current = error;
    let mut file = file.to_string();
    loop {
        match current {
            EvalAltResult::ErrorInFunctionCall(name, source, inner, pos) => {
                trace.push(format!("in {name}, called at {}", at(&file, *pos)));
                if !source.is_empty() {
                    file = source.clone();
                }
                current = inner;
            }
            EvalAltResult::ErrorInModule(name, inner, pos) => {
                trace.push(format!(
                    "in module `{name}`, imported at {}",
                    at(&file, *pos)
                ));
                current = inner;
            }
            other => {
                let pos = other.position();
                let message = match other {
                    EvalAltResult::ErrorRuntime(v, _) => {
                        let text = v.to_string();
                        if v.is_string() {
                            text
                        } else {
                            format!("thrown: {text}")
                        }
                    }
                    EvalAltResult::ErrorTerminated(v, _) => v.to_string(),
                    _ => {
                        // Rhai appends the position, which the location already gives.
                        let text = other.to_string();
                        match text.rfind(" (line ") {
                            Some(k) if text.ends_with(')') && !pos.is_none() => {
                                text[..k].to_string()
                            }
                            _ => text,
                        }
                    }
                };
                return ProcedureError::Script {
                    file,
                    line: pos.line().unwrap_or(0),
                    column: pos.position().unwrap_or(0),
                    message,
                    trace,
                };
            }
        }
    }
}

fn at(file: &str, pos: Position) -> String {
    format!(
        "{file}:{}:{}",
        pos.line().unwrap_or(0),
        pos.position().unwrap_or(0)
    )
}

fn parse_error(file: &str, e: &rhai::ParseError) -> ProcedureError {
    ProcedureError::Script {
        file: file.to_string(),
        line: e.1.line().unwrap_or(0),
        column: e.1.position().unwrap_or(0),
        message: format!("syntax error: {}", e.0),
        trace: Vec::new(),
    }
}

/// Compiles the library modules with `engine` into a resolver.
fn resolver(
    engine: &Engine,
    procedure: &Procedure,
) -> Result<StaticModuleResolver, ProcedureError> {
    let mut resolver = StaticModuleResolver::new();
    for (name, file, text) in &procedure.library {
        let mut ast = engine.compile(text).map_err(|e| parse_error(file, &e))?;
        ast.set_source(file.as_str());
        let module =
            Module::eval_ast_as_new(Scope::new(), &ast, engine).map_err(|e| located(file, &e))?;
        resolver.insert(name.as_str(), module);
    }
    Ok(resolver)
}

/// Parses the procedure and reads its `params()` (without running anything else).
pub fn compile(procedure: &Procedure) -> Result<Compiled, ProcedureError> {
    let mut engine = sandbox();
    // params() only builds a map: a bound on its work keeps a runaway one from hanging.
    engine.set_max_operations(1_000_000);
    let resolver = resolver(&engine, procedure)?;
    engine.set_module_resolver(resolver);
    let mut ast = engine
        .compile(&procedure.text)
        .map_err(|e| parse_error(&procedure.file, &e))?;
    ast.set_source(procedure.file.as_str());
    let declares = ast.iter_functions().any(|f| f.name == "params");
    let params = if declares {
        let options = CallFnOptions::new().eval_ast(false);
        let map: Map = engine
            .call_fn_with_options(options, &mut Scope::new(), &ast, "params", ())
            .map_err(|e| match *e {
                EvalAltResult::ErrorMismatchOutputType(_, ref got, _) => {
                    ProcedureError::Declaration {
                        file: procedure.file.clone(),
                        message: format!("must return a map of parameters, not {got}"),
                    }
                }
                ref other => located(&procedure.file, other),
            })?;
        params::declared(&map).map_err(|message| ProcedureError::Declaration {
            file: procedure.file.clone(),
            message,
        })?
    } else {
        Vec::new()
    };
    Ok(Compiled { ast, params })
}

/// How a procedure runs.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The recording to write.
    pub output: PathBuf,
    /// DEM worker threads (default: 2).
    pub threads: usize,
    /// `/dem/stats` rate [Hz of simulation time] (default: 100; 0: off).
    pub stats_rate: Real,
    /// DEM snapshot rate [Hz of simulation time] (default: 10; 0: only those the script
    /// takes).
    pub snapshot_rate: Real,
    /// Show a progress bar on a terminal (default: false).
    pub progress: bool,
    /// Echo the procedure's log on stderr (default: false).
    pub echo: bool,
    /// Replacement instrument definition files.
    pub instruments: InstrumentFiles,
    /// Set to stop the run (Ctrl-C); the recording is finished.
    pub stop: Arc<AtomicBool>,
    /// Wall-clock flush interval of the recording (default: 1 s).
    pub flush_every: std::time::Duration,
    /// The most script operations (Rhai's count: each expression, statement and call) the
    /// procedure may take (default: [`MAX_OPERATIONS`]); past it the run ends with an error
    /// at the line it reached. Waiting in simulation time costs one call, however long.
    pub max_operations: u64,
    /// The most wall-clock time the run may take (default: [`MAX_WALL`]; `None`: no
    /// limit); past it the run ends with an error at the line it reached, its recording
    /// finished.
    pub max_wall: Option<std::time::Duration>,
}

/// The default budget of script operations: a shipped procedure takes well under a
/// thousandth of it (the default compression run about 10^5), a `loop {}` reaches it in
/// tens of seconds.
pub const MAX_OPERATIONS: u64 = 1_000_000_000;

/// The default wall-time budget: a day (the longest shipped procedure on defaults, bending,
/// takes about 20 minutes on 2 cores).
pub const MAX_WALL: std::time::Duration = std::time::Duration::from_secs(24 * 3600);

impl RunOptions {
    /// Defaults, writing to `output`.
    pub fn new(output: impl Into<PathBuf>) -> RunOptions {
        RunOptions {
            output: output.into(),
            threads: 2,
            stats_rate: 100.0,
            snapshot_rate: 10.0,
            progress: false,
            echo: false,
            instruments: InstrumentFiles::default(),
            stop: Arc::new(AtomicBool::new(false)),
            flush_every: std::time::Duration::from_secs(1),
            max_operations: MAX_OPERATIONS,
            max_wall: Some(MAX_WALL),
        }
    }
}

/// How a run went.
#[derive(Debug)]
pub struct RunOutcome {
    /// The recording, finished (also after an error: it holds everything up to it).
    pub recording: RecordSummary,
    /// Simulation time reached [s].
    pub sim_time: Real,
    /// Wall time [s].
    pub wall_s: f64,
    /// DEM steps taken.
    pub steps: u64,
    /// DEM steps skipped while the world rested ([`crate::dem::rest`]).
    pub skipped: u64,
    /// The error the script ended with, if any.
    pub error: Option<ProcedureError>,
    /// Why the specimen failed, if the script said so (`specimen_failed`): the procedure
    /// ran to its end, but the test has no result (a column that collapsed, a fixture that
    /// lost contact).
    pub specimen: Option<String>,
    /// The log: (time [s], level, message).
    pub log: Vec<(Real, LogLevel, String)>,
    /// Script operations taken (Rhai's count, to within 4096), against
    /// [`RunOptions::max_operations`].
    pub operations: u64,
    /// The DEM state's hash at the end ([`crate::dem::World::state_hash`]), also recorded as
    /// the last mark, `final` (`state_hash`: 16 hex digits): the same run gives the same
    /// hash alone, in a campaign or as a Slurm task, with any number of threads.
    pub state_hash: u64,
}

/// The rig a procedure asks for with its `rig` parameter (`full`, the default, or `small`),
/// with grains of its `young_build` parameter [MPa] when it has one above 0 (the grains are
/// stiffened to `young` once the pour is at rest: `set_young`), else of its `young`
/// parameter when it has one ([`RigParams::with_young`]: the time step shrinks as
/// 1/sqrt(E)), and of its `friction` parameter (the grains' friction coefficient, grain on
/// grain and grain on the steel fixtures) when it has one.
fn rig_params(values: &BTreeMap<String, Value>) -> Result<RigParams, ProcedureError> {
    let rig = rig_size(values)?;
    let mpa = |key: &str| match values.get(key) {
        Some(Value::Number(mpa)) if *mpa > 0.0 => Some(*mpa),
        Some(Value::Int(mpa)) if *mpa > 0 => Some(*mpa as f64),
        _ => None,
    };
    let mut rig = match mpa("young_build").or_else(|| mpa("young")) {
        Some(mpa) => rig.with_young(mpa * 1e6),
        None => rig,
    };
    match values.get("friction") {
        Some(Value::Number(mu)) if (0.0..=2.0).contains(mu) => rig.grain.friction = *mu,
        Some(Value::Int(mu)) if (0..=2).contains(mu) => rig.grain.friction = *mu as Real,
        None => {}
        Some(other) => {
            return Err(ProcedureError::Param(format!(
                "friction = {other}: the grains' friction coefficient is a number from 0 to 2"
            )))
        }
    }
    Ok(rig)
}

/// The rig of the `rig` parameter, with the default grains (`set_young` derives a
/// stiffened rig's time step from it, so that a stiffened rig steps exactly as one built
/// stiff).
fn rig_size(values: &BTreeMap<String, Value>) -> Result<RigParams, ProcedureError> {
    match values.get("rig") {
        None => Ok(RigParams::default()),
        Some(Value::Text(t)) if t.eq_ignore_ascii_case("small") => Ok(RigParams::small()),
        Some(Value::Text(t)) if t.eq_ignore_ascii_case("full") => Ok(RigParams::default()),
        Some(other) => Err(ProcedureError::Param(format!(
            "rig = {other}: the rig is `small` (30 x 60 mm mould) or `full` (50 x 100 mm)"
        ))),
    }
}

/// Runs a compiled procedure with resolved parameter values (see [`params::resolve`]):
/// builds the standard lab on the rig it asks for, records to `options.output`, and runs
/// the script to its end, an error, a blow-up or Ctrl-C. The recording is finished in
/// every case; `Err` only when the run could not start.
pub fn run(
    procedure: &Procedure,
    compiled: &Compiled,
    values: &BTreeMap<String, Value>,
    options: &RunOptions,
) -> Result<RunOutcome, ProcedureError> {
    let started = Instant::now();
    let rig = rig_params(values)?;
    let shapes = rig::build(&rig)
        .map_err(|e| ProcedureError::Setup(e.to_string()))?
        .shapes;
    let bench = standard_bench(
        &rig,
        BenchParams {
            threads: options.threads,
            ..BenchParams::default()
        },
        &options.instruments,
    )
    .map_err(|e| ProcedureError::Setup(e.to_string()))?;

    let mut info = recording::run_info(
        &bench,
        &[
            ("procedure", procedure.name.clone()),
            ("threads", options.threads.to_string()),
            ("stats_rate", options.stats_rate.to_string()),
            ("snapshot_rate", options.snapshot_rate.to_string()),
        ],
    );
    let mut meta = BTreeMap::new();
    meta.insert("name".to_string(), procedure.name.clone());
    meta.insert("file".to_string(), procedure.file.clone());
    if let Some(v) = values.get("time_scale") {
        meta.insert("time_scale".to_string(), v.to_string());
    }
    info.metadata.push(("procedure".to_string(), meta));
    info.metadata.push((
        "params".to_string(),
        values
            .iter()
            .map(|(k, v)| (k.clone(), v.to_string()))
            .collect(),
    ));
    info.attachments.push(Attachment {
        name: format!("procedure/{}.rhai", procedure.name),
        media_type: "text/x-rhai".into(),
        data: procedure.text.clone().into_bytes(),
    });
    for (name, _, text) in &procedure.library {
        info.attachments.push(Attachment {
            name: format!("procedure/lib/{name}.rhai"),
            media_type: "text/x-rhai".into(),
            data: text.clone().into_bytes(),
        });
    }
    if let Some(dir) = options.output.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| ProcedureError::Read {
                file: dir.display().to_string(),
                error: e.to_string(),
            })?;
        }
    }
    let mut record = RecordOptions::new(&options.output);
    record.flush_every = options.flush_every;
    let recorder = Recorder::create(record, info, &recording::instruments(&bench))?;

    let session = Rc::new(RefCell::new(Session::new(
        bench,
        Some(recorder),
        options.stats_rate,
        options.snapshot_rate,
        Progress::new(options.progress),
        options.stop.clone(),
        options.echo,
    )));
    let mut engine = sandbox();
    super::api::register(&mut engine, &session, &rig, &rig_size(values)?, shapes);
    let s = session.clone();
    engine.on_print(move |text| {
        s.borrow_mut().log(LogLevel::Info, text, "", 0);
    });
    let s = session.clone();
    engine.on_debug(move |text, source, pos| {
        s.borrow_mut().log(
            LogLevel::Debug,
            text,
            source.unwrap_or(""),
            pos.line().unwrap_or(0) as u32,
        );
    });
    // The wall-time budget is checked between script operations here and between control
    // ticks by the session (a long `wait` takes no script operations).
    let deadline = options.max_wall.map(|budget| (started + budget, budget));
    session.borrow_mut().deadline = deadline;
    engine.set_max_operations(options.max_operations);
    let stop = options.stop.clone();
    let operations = Rc::new(std::cell::Cell::new(0u64));
    let counted = operations.clone();
    engine.on_progress(move |ops| {
        if ops % 4096 != 0 {
            return None;
        }
        counted.set(ops);
        if stop.load(Ordering::Relaxed) {
            return Some(rhai::Dynamic::from("stopped by the user".to_string()));
        }
        match deadline {
            Some((end, budget)) if Instant::now() >= end => {
                Some(rhai::Dynamic::from(super::session::out_of_time(budget)))
            }
            _ => None,
        }
    });
    let result = resolver(&engine, procedure).and_then(|r| {
        engine.set_module_resolver(r);
        let mut scope = Scope::new();
        let map: Map = values
            .iter()
            .map(|(k, v)| (k.as_str().into(), v.to_dynamic()))
            .collect();
        scope.push_constant("PARAMS", map);
        engine
            .run_ast_with_scope(&mut scope, &compiled.ast)
            .map_err(|e| located(&procedure.file, &e))
    });
    let result = result.map_err(|e| over_budget(e, options.max_operations));
    drop(engine);
    let session = Rc::try_unwrap(session)
        .ok()
        .expect("the engine that held the session is gone")
        .into_inner();
    finish(session, result.err(), started, operations.get())
}

/// Says what Rhai's "Too many operations" means here: the procedure's budget.
fn over_budget(error: ProcedureError, budget: u64) -> ProcedureError {
    match error {
        ProcedureError::Script {
            file,
            line,
            column,
            message,
            trace,
        } if message.starts_with("Too many operations") => ProcedureError::Script {
            file,
            line,
            column,
            message: format!(
                "the procedure ran past its budget of {budget} script operations \
                 (granlab run --max-operations): a loop that never ends?"
            ),
            trace,
        },
        other => other,
    }
}

/// Closes the run: the error (if any) on the log, the last statistics and snapshot, the
/// recording finished.
fn finish(
    mut session: Session,
    error: Option<ProcedureError>,
    started: Instant,
    operations: u64,
) -> Result<RunOutcome, ProcedureError> {
    let error = match (session.halt.take(), error) {
        (Some(Halt::BlowUp(e)), _) => Some(ProcedureError::Guard(format!(
            "the simulation stopped: {e}"
        ))),
        // The script's error is located at the line the run had reached.
        (Some(Halt::OutOfTime(_)), Some(e)) => Some(e),
        (Some(Halt::OutOfTime(why)), None) => Some(ProcedureError::Halted(why)),
        (Some(Halt::Stopped), _) => Some(ProcedureError::Halted(format!(
            "stopped by the user at t = {:.4} s",
            session.bench.time()
        ))),
        (None, Some(ProcedureError::Script { message, .. }))
            if message == "stopped by the user" =>
        {
            Some(ProcedureError::Halted(format!(
                "stopped by the user at t = {:.4} s",
                session.bench.time()
            )))
        }
        (None, e) => e,
    };
    if let Some(e) = &error {
        // The log entry carries the location in its own fields.
        let (file, line, text) = match e {
            ProcedureError::Script {
                file,
                line,
                message,
                trace,
                ..
            } => (
                file.clone(),
                *line as u32,
                format!("{message}{}", trace_text(trace)),
            ),
            other => (String::new(), 0, other.to_string()),
        };
        session.log(LogLevel::Fatal, &text, &file, line);
    }
    session.write_stats();
    session.write_snapshot();
    session.progress.finish();
    let sim_time = session.bench.time();
    let steps = session.bench.world.step;
    let state_hash = session.bench.world.state_hash();
    if let Some(r) = &session.observer.recorder {
        let mut values = serde_json::Map::new();
        values.insert("state_hash".into(), format!("{state_hash:016x}").into());
        values.insert("steps".into(), steps.into());
        r.mark(sim_time, "final", &values);
    }
    let skipped = session.bench.rest().skipped;
    let specimen = session.specimen.take();
    let log = std::mem::take(&mut session.log);
    let recorder = session
        .observer
        .recorder
        .take()
        .expect("a run always records");
    let recording = recorder.finish()?;
    Ok(RunOutcome {
        recording,
        sim_time,
        wall_s: started.elapsed().as_secs_f64(),
        steps,
        skipped,
        error,
        specimen,
        log,
        operations,
        state_hash,
    })
}
