//! The standard lab: the rig with the three twins on a bench.
//!
//! | instrument | twin | acts on |
//! |---|---|---|
//! | `instron` | [`Instron`] (Instron 5800 frame) | the platen (compression), the indenter (bending) |
//! | `shaker` | [`Shaker`] (VG-100) | the floor and the platen along x (the column's end caps); the platen is its top-cap contact sensor |
//! | `clamshell` | [`Clamshell`] | the two mould halves; pours into the mould |
//!
//! Each twin's definition is its built-in `instruments/*.toml` unless [`InstrumentFiles`]
//! names a replacement.

use std::path::PathBuf;

use crate::math::vector;
use crate::twin::clamshell::{Clamshell, MouldRig};
use crate::twin::instron::{FrameConfig, FrameRig, Instron};
use crate::twin::shaker::{Shaker, TableRig};
use crate::twin::{DefinitionError, InstrumentDefinition};

use super::bench::{Bench, BenchParams};
use super::rig::{self, Rig, RigParams};

/// Replacement definition files, by twin.
#[derive(Clone, Debug, Default)]
pub struct InstrumentFiles {
    files: Vec<(String, PathBuf, String)>,
}

/// Why the lab could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// A definition file could not be read.
    #[error("{file}: {error}")]
    Read {
        /// The file.
        file: String,
        /// The system's message.
        error: String,
    },
    /// A definition file is not valid.
    #[error(transparent)]
    Definition(#[from] DefinitionError),
    /// Two files for one twin.
    #[error("{file}: a second definition for the {twin} twin (the first was {first})")]
    Twice {
        /// The twin.
        twin: String,
        /// The second file.
        file: String,
        /// The first file.
        first: String,
    },
    /// A twin cannot run with this definition or rig.
    #[error("{0}")]
    Twin(String),
    /// The rig's materials are invalid.
    #[error(transparent)]
    Material(#[from] crate::dem::material::MaterialError),
}

impl InstrumentFiles {
    /// Reads each file and notes which twin it is for (its `twin = ...` key).
    pub fn read(paths: &[PathBuf]) -> Result<InstrumentFiles, SetupError> {
        let mut texts = Vec::new();
        for path in paths {
            let text = std::fs::read_to_string(path).map_err(|e| SetupError::Read {
                file: path.display().to_string(),
                error: e.to_string(),
            })?;
            texts.push((path.clone(), text));
        }
        InstrumentFiles::from_texts(texts)
    }

    /// Definition files given as (name for messages, text), e.g. a recording's attachments.
    pub fn from_texts(texts: Vec<(PathBuf, String)>) -> Result<InstrumentFiles, SetupError> {
        let mut files: Vec<(String, PathBuf, String)> = Vec::new();
        for (path, text) in texts {
            let name = path.display().to_string();
            // Only the twin key here; the full check happens when the twin's spec is known.
            let twin = match toml::from_str::<toml::Table>(&text) {
                Ok(table) => table
                    .get("twin")
                    .and_then(|v| v.as_str())
                    .map(str::to_string)
                    .unwrap_or_default(),
                Err(_) => String::new(),
            };
            if let Some(first) = files.iter().find(|f| f.0 == twin && !twin.is_empty()) {
                return Err(SetupError::Twice {
                    twin,
                    file: name,
                    first: first.1.display().to_string(),
                });
            }
            files.push((twin, path, text));
        }
        Ok(InstrumentFiles { files })
    }

    /// The definition for the twin of `spec`: the replacement file if one is for it, else
    /// the built-in one.
    fn definition(
        &self,
        spec: &crate::twin::TwinSpec,
        builtin: impl FnOnce() -> Result<InstrumentDefinition, DefinitionError>,
    ) -> Result<InstrumentDefinition, SetupError> {
        match self.files.iter().find(|f| f.0 == spec.twin) {
            Some((_, path, text)) => Ok(InstrumentDefinition::parse(
                &path.display().to_string(),
                text,
                spec,
            )?),
            None => Ok(builtin()?),
        }
    }

    /// Files whose `twin` key names none of the twins (a file that cannot be used).
    fn check_all_used(&self) -> Result<(), SetupError> {
        let known = [
            crate::twin::instron::SPEC.twin,
            crate::twin::shaker::SPEC.twin,
            crate::twin::clamshell::SPEC.twin,
        ];
        for (twin, path, text) in &self.files {
            if !known.contains(&twin.as_str()) {
                // Parse against a spec to get a located message about the twin key.
                let e = InstrumentDefinition::parse(
                    &path.display().to_string(),
                    text,
                    &crate::twin::instron::SPEC,
                )
                .err();
                return Err(match e {
                    Some(e) if !twin.is_empty() => SetupError::Definition(DefinitionError {
                        message: format!(
                            "no twin called `{twin}`; the twins are: {}",
                            known.join(", ")
                        ),
                        ..e
                    }),
                    Some(e) => SetupError::Definition(e),
                    None => unreachable!("a file for no known twin cannot pass a twin's spec"),
                });
            }
        }
        Ok(())
    }
}

/// The three definitions in bench order (instron, shaker, clamshell): built-in, or from
/// the replacement files.
pub fn definitions(files: &InstrumentFiles) -> Result<[InstrumentDefinition; 3], SetupError> {
    files.check_all_used()?;
    Ok([
        files.definition(&crate::twin::instron::SPEC, Instron::builtin_definition)?,
        files.definition(&crate::twin::shaker::SPEC, Shaker::builtin_definition)?,
        files.definition(&crate::twin::clamshell::SPEC, Clamshell::builtin_definition)?,
    ])
}

/// The rig with the three twins on a bench (instruments `instron`, `shaker`, `clamshell`).
pub fn standard_bench(
    params: &RigParams,
    bench: BenchParams,
    files: &InstrumentFiles,
) -> Result<Bench, SetupError> {
    let [instron, shaker, clamshell] = definitions(files)?;
    let rig = rig::build(params)?;
    let Rig {
        params: rp,
        world,
        grain,
        floor,
        mould,
        platen,
        indenter,
        shapes,
        ..
    } = rig;
    let mut frame = FrameRig::compression(platen, rp.platen_start);
    frame.indenter = Some(indenter);
    let table = TableRig {
        table: vec![floor, platen],
        axis: vector(1.0, 0.0, 0.0),
        top_cap: platen,
        payload_mass: 2.0,
    };
    let mould_rig = MouldRig::new(
        mould,
        rp.mould_radius,
        rp.mould_height,
        vector(0.0, 0.0, 0.0),
        shapes,
        grain,
    );
    FrameConfig::check(&instron).map_err(|e| SetupError::Twin(e.to_string()))?;
    frame
        .check(&world)
        .map_err(|e| SetupError::Twin(e.to_string()))?;
    mould_rig
        .check(&world)
        .map_err(|e| SetupError::Twin(e.to_string()))?;
    // The pull hook's wire is the world's first tether, placed by the pull-test procedure
    // on an as-poured bed; until then FIXTure HOOK is refused.
    frame.hook = Some(0);
    let mut bench = Bench::new(world, bench);
    bench.add("instron", Box::new(Instron::new(instron, frame)));
    bench.add("shaker", Box::new(Shaker::new(shaker, table)));
    bench.add("clamshell", Box::new(Clamshell::new(clamshell, mould_rig)));
    Ok(bench)
}
