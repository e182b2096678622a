//! Every command each twin's definition lists is understood on the wire: its query form
//! answers with exactly one line and leaves no error, and its set form with a valid argument
//! is either obeyed or refused for the instrument's state or a limit (-221, -222, -200), never
//! as a command error (-1xx: a header or parameter the twin does not know). The exchanges go
//! byte for byte over the mock serial link (tokio duplex streams) to the standard lab running
//! unpaced. Also: input fed one byte at a time at 9600 baud gets the exact reply bytes; an
//! over-long line leaves -363 and the link stays usable; instruments/README.md is exactly the
//! reference `granlab instruments` writes from the shipped definitions.

use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};

use granlab::lab::server::{Lab, LabOptions, Pace};
use granlab::lab::setup::{definitions, standard_bench, InstrumentFiles};
use granlab::lab::{BenchParams, RigParams};
use granlab::protocol::client::ScpiClient;
use granlab::protocol::link::LinkParams;
use granlab::twin::{reference, InstrumentDefinition, ParamKind};

fn lab() -> Lab {
    let bench = standard_bench(
        &RigParams::small(),
        BenchParams::default(),
        &InstrumentFiles::default(),
    )
    .unwrap();
    Lab::start(
        bench,
        LabOptions {
            pace: Pace::Free,
            report_every: Duration::from_secs(3600),
            stop_after: None,
            record: None,
            ..LabOptions::default()
        },
    )
    .unwrap()
}

/// A valid argument for each parameter of a set command, in wire form.
fn arguments(def: &granlab::twin::CommandDef) -> String {
    let args: Vec<String> = def
        .params
        .iter()
        .filter(|p| !p.optional)
        .map(|p| match &p.kind {
            ParamKind::Number {
                default: Some(_), ..
            } => "DEF".to_string(),
            ParamKind::Number { min, factor, .. } => format!("{}", min / factor),
            ParamKind::Integer { min, .. } => min.to_string(),
            ParamKind::Keyword { choices } => choices[0].as_str().to_string(),
            ParamKind::Bool => "OFF".to_string(),
            ParamKind::Text => "\"x\"".to_string(),
        })
        .collect();
    args.join(",")
}

/// The long and short forms of a header pattern, optional nodes left out:
/// `INITiate[:IMMediate]` gives `INITIATE` and `INIT`.
fn spellings(pattern: &str) -> [String; 2] {
    let mut plain = String::new();
    let mut depth = 0;
    for ch in pattern.chars() {
        match ch {
            '[' => depth += 1,
            ']' => depth -= 1,
            '#' => {}
            c if depth == 0 => plain.push(c),
            _ => {}
        }
    }
    let short: Vec<String> = plain
        .split(':')
        .map(|n| n.chars().take_while(|c| !c.is_ascii_lowercase()).collect())
        .collect();
    [plain.to_ascii_uppercase(), short.join(":")]
}

fn sweep(lab: &Lab, name: &str, def: &InstrumentDefinition) {
    let end = lab.connect(name, LinkParams::default()).unwrap();
    lab.runtime().block_on(async {
        let mut c = ScpiClient::new(end).with_timeout(Duration::from_secs(120));
        for (k, command) in def.commands.iter().enumerate() {
            // Alternate the long and the short form.
            let header = spellings(command.header.as_str())[k % 2].clone();
            if command.query {
                let reply = c.query(&format!("{header}?")).await.unwrap();
                assert!(!reply.is_empty(), "{name} {header}?: empty reply");
                let error = c.query("SYST:ERR?").await.unwrap();
                assert_eq!(error, "0,\"No error\"", "{name} {header}? left an error");
            }
            if command.set {
                let line = format!("{header} {}", arguments(command))
                    .trim()
                    .to_string();
                c.send(&line).await.unwrap();
                let error = c.query("SYST:ERR?").await.unwrap();
                let code: i32 = error.split(',').next().unwrap().parse().unwrap();
                assert!(
                    code == 0 || code <= -200,
                    "{name} `{line}` was not understood: {error}"
                );
                c.send("*RST;*CLS").await.unwrap();
            }
        }
    });
}

#[test]
fn every_command_of_every_twin_is_understood_over_the_serial_link() {
    let lab = lab();
    let defs = definitions(&InstrumentFiles::default()).unwrap();
    for (name, def) in ["instron", "shaker", "clamshell"].iter().zip(&defs) {
        sweep(&lab, name, def);
    }
    lab.stop().unwrap();
}

#[test]
fn byte_level_exchanges_with_the_real_twins() {
    let lab = lab();
    let defs = definitions(&InstrumentFiles::default()).unwrap();
    let link = LinkParams {
        baud: Some(9600),
        ..LinkParams::default()
    };
    let mut end = lab.connect("clamshell", link).unwrap();
    lab.runtime().block_on(async {
        let read_line = async |end: &mut granlab::protocol::link::SerialEnd| {
            let mut out = Vec::new();
            let mut byte = [0u8; 1];
            while out.last() != Some(&b'\n') {
                end.read_exact(&mut byte).await.unwrap();
                out.push(byte[0]);
            }
            out
        };
        // One byte at a time, CRLF: the reply is the identity and LF, nothing more.
        for b in b"*idn?\r\n" {
            end.write_all(&[*b]).await.unwrap();
        }
        let idn = format!("{}\n", defs[2].identity.idn());
        assert_eq!(read_line(&mut end).await, idn.as_bytes());
        // An over-long line: -363 in the queue, and the link carries on.
        let long = vec![b'A'; 2000];
        end.write_all(&long).await.unwrap();
        end.write_all(b"\nSYST:ERR?\n").await.unwrap();
        let error = read_line(&mut end).await;
        assert!(
            error.starts_with(b"-363,\"Input buffer overrun"),
            "{error:?}"
        );
        // A malformed line: a syntax error, and still usable.
        end.write_all(b"MOUL:STAT?;;\nSYST:ERR?\n").await.unwrap();
        let state = read_line(&mut end).await;
        assert_eq!(state, b"CLOSED\n");
        let error = read_line(&mut end).await;
        assert!(
            error.starts_with(b"-102,"),
            "{}",
            String::from_utf8_lossy(&error)
        );
        end.write_all(b"SYST:ERR?\n").await.unwrap();
        assert_eq!(read_line(&mut end).await, b"0,\"No error\"\n");
    });
    lab.stop().unwrap();
}

#[test]
fn the_shipped_definitions_load_and_the_reference_is_up_to_date() {
    let defs = definitions(&InstrumentFiles::default()).unwrap();
    let refs: Vec<&InstrumentDefinition> = defs.iter().collect();
    let written = reference::document(&refs);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/instruments/README.md");
    let shipped = std::fs::read_to_string(path).unwrap();
    assert!(
        shipped == written,
        "instruments/README.md is out of date: regenerate it with \
         `cargo run --release -- instruments > instruments/README.md`"
    );
    // The built-in definitions are the shipped files, byte for byte.
    for (def, file) in defs
        .iter()
        .zip(["instron-5800.toml", "vg-100.toml", "clamshell.toml"])
    {
        let text =
            std::fs::read_to_string(format!("{}/instruments/{file}", env!("CARGO_MANIFEST_DIR")))
                .unwrap();
        assert_eq!(def.text, text, "{file}");
    }
}

#[test]
fn telemetry_streams_at_the_acquisition_rate_in_simulation_time() {
    let lab = lab();
    let (header, mut rx) = lab.telemetry("instron").unwrap();
    assert_eq!(
        header,
        "# instron telemetry: seq,time[s],extension[mm],load[N],strain[%],stress[kPa],contact[1]"
    );
    let format = granlab::protocol::telemetry::TelemetryFormat::parse_header(&header).unwrap();
    let samples: Vec<(u64, f64, Vec<f64>)> = lab.runtime().block_on(async {
        let mut out = Vec::new();
        while out.len() < 50 {
            let line = rx.recv().await.unwrap();
            out.push(granlab::protocol::telemetry::parse_sample_line(&line).unwrap());
        }
        out
    });
    lab.stop().unwrap();
    // 100 Hz by default: consecutive sequence numbers 10 ms apart, to within half a DEM step.
    for pair in samples.windows(2) {
        assert_eq!(pair[1].0, pair[0].0 + 1);
        assert!((pair[1].1 - pair[0].1 - 0.01).abs() < 2.6e-6, "{pair:?}");
        assert_eq!(pair[1].2.len(), format.channels.len());
    }
}
