//! Recording a bench: the [`BenchObserver`] that writes every command, reply, telemetry
//! sample, event and rate change to a [`Recorder`] (one MCAP file, see [`crate::record`]),
//! and the run's description (version, rig, instrument definitions) as its metadata and
//! attachments.

use std::collections::BTreeMap;

use crate::math::Real;
use crate::record::{Attachment, InstrumentInfo, RecordError, RecordOptions, Recorder, RunInfo};
use crate::twin::TwinEvent;

use super::bench::{Bench, BenchObserver, InstrumentId, RequestId};

/// The recorder's view of an instrument called `name` with `definition`: its telemetry
/// channels with their units, at `rate` [Hz].
pub fn instrument_info(
    name: &str,
    definition: &crate::twin::InstrumentDefinition,
    rate: Real,
) -> InstrumentInfo {
    InstrumentInfo {
        name: name.to_string(),
        channels: definition
            .telemetry
            .channels
            .iter()
            .map(|c| (c.name.clone(), c.unit.clone()))
            .collect(),
        rate,
    }
}

/// A definition file as a recording's attachment, `instruments/<twin>.toml`.
pub fn definition_attachment(definition: &crate::twin::InstrumentDefinition) -> Attachment {
    Attachment {
        name: format!("instruments/{}.toml", definition.twin),
        media_type: "application/toml".into(),
        data: definition.text.clone().into_bytes(),
    }
}

/// The recorder's view of each instrument on `bench`: names, channels with units, rates.
pub fn instruments(bench: &Bench) -> Vec<InstrumentInfo> {
    bench
        .names()
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let twin = bench.device(InstrumentId(k)).twin();
            instrument_info(name, twin.definition(), twin.sample_rate())
        })
        .collect()
}

/// The run's description: a `run` metadata record (`extra` plus the granlab version and the
/// DEM time step) and each instrument's definition file as an attachment
/// (`instruments/<twin>.toml`).
pub fn run_info(bench: &Bench, extra: &[(&str, String)]) -> RunInfo {
    let mut run = BTreeMap::new();
    run.insert("granlab".to_string(), env!("CARGO_PKG_VERSION").to_string());
    run.insert("dt".to_string(), format!("{}", bench.world.dt()));
    run.insert("control_dt".to_string(), format!("{}", bench.control_dt()));
    for (k, v) in extra {
        run.insert(k.to_string(), v.clone());
    }
    let attachments = (0..bench.names().len())
        .map(|k| definition_attachment(bench.device(InstrumentId(k)).twin().definition()))
        .collect();
    RunInfo {
        metadata: vec![("run".to_string(), run)],
        attachments,
    }
}

/// Opens a recording of `bench`.
pub fn create(
    bench: &Bench,
    options: RecordOptions,
    extra: &[(&str, String)],
) -> Result<Recorder, RecordError> {
    Recorder::create(options, run_info(bench, extra), &instruments(bench))
}

impl BenchObserver for Recorder {
    fn sample(&mut self, instrument: InstrumentId, seq: u64, time: Real, values: &[Real]) {
        Recorder::sample(self, instrument.0, seq, time, values);
    }

    fn event(&mut self, instrument: InstrumentId, event: &TwinEvent) {
        Recorder::event(self, instrument.0, event.time, &event.message);
    }

    fn exchange(
        &mut self,
        instrument: InstrumentId,
        request: RequestId,
        line: &str,
        received: Real,
        answered: Real,
        reply: Option<&str>,
    ) {
        Recorder::command(self, instrument.0, request.0, 0, received, line);
        Recorder::reply(self, instrument.0, request.0, received, answered, reply);
    }

    fn rate(&mut self, instrument: InstrumentId, time: Real, rate: Real) {
        Recorder::rate_changed(self, instrument.0, time, rate);
    }
}
