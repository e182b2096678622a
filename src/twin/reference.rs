//! The command reference of a twin, written from its definition: every command in its wire
//! form, with parameters, units, ranges and what it replies. `instruments/README.md` is this
//! reference for the shipped definitions (a test keeps it in step with the files), and
//! `granlab instruments` prints it.

use std::fmt::Write as _;

use super::definition::{InstrumentDefinition, ParamKind};
use super::device::fmt_number;

/// The commands every twin answers itself (see [`crate::twin::device`]), in wire form.
pub const COMMON: &[(&str, &str)] = &[
    ("*IDN?", "identity: `manufacturer,model,serial,firmware`"),
    (
        "*RST",
        "power-on settings (the error queue and ESR are kept)",
    ),
    ("*CLS", "clears the error queue and the ESR"),
    ("*OPC", "sets ESR bit 0 once no operation is pending"),
    (
        "*OPC?",
        "`1` once no operation is pending (waits in simulation time; holds only the client that asked)",
    ),
    ("*WAI", "this client's later commands wait until no operation is pending"),
    (
        "*DCL",
        "device clear for this connection (granlab's in-band stand-in for IEEE 488.1 DCL): taken at once, even while the client's `*OPC?` or `*WAI` waits, which is let go unanswered, with the lines read after it; the instrument's operations go on; no reply",
    ),
    (
        "*ESR?",
        "standard event status register (decimal), then clears it",
    ),
    (
        "*ESE <0..255>",
        "event status enable mask; `*ESE?` reads it",
    ),
    (
        "*SRE <0..255>",
        "service request enable mask; `*SRE?` reads it",
    ),
    (
        "*STB?",
        "status byte (bit 2: error queue not empty, bit 5: ESB, bit 6: MSS)",
    ),
    ("*TST?", "`0`: self-test passed"),
    (
        "SYSTem:ERRor[:NEXT]?",
        "oldest error `<code>,\"<message>;<detail>\"`, or `0,\"No error\"`",
    ),
    ("SYSTem:ERRor:COUNt?", "number of queued errors"),
    ("SYSTem:VERSion?", "`1999.0`, the SCPI version followed"),
];

/// The reference of one twin as Markdown.
pub fn markdown(def: &InstrumentDefinition) -> String {
    let mut s = String::new();
    let id = &def.identity;
    let _ = writeln!(s, "## {} (`{}`)\n", id.model, def.twin);
    let _ = writeln!(
        s,
        "`*IDN?` replies `{}`. Telemetry: {} Hz by default ({} to {} Hz, `DATA:RATE`), \
         channels in this order:\n",
        id.idn(),
        fmt_number(def.telemetry.rate),
        fmt_number(def.telemetry.min_rate),
        fmt_number(def.telemetry.max_rate)
    );
    let _ = writeln!(s, "| channel | unit | meaning |\n|---|---|---|");
    for c in &def.telemetry.channels {
        let _ = writeln!(s, "| `{}` | {} | {} |", c.name, c.unit, c.doc);
    }
    let _ = writeln!(
        s,
        "\n| command | parameters | reply | what it does |\n|---|---|---|---|"
    );
    for c in &def.commands {
        let mut forms = Vec::new();
        if c.set {
            let params: Vec<String> = c
                .params
                .iter()
                .map(|p| {
                    if p.optional {
                        format!("[<{}>]", p.name)
                    } else {
                        format!("<{}>", p.name)
                    }
                })
                .collect();
            if params.is_empty() {
                forms.push(format!("`{}`", c.header.as_str()));
            } else {
                forms.push(format!("`{} {}`", c.header.as_str(), params.join(",")));
            }
        }
        if c.query {
            forms.push(format!("`{}?`", c.header.as_str()));
        }
        let params: Vec<String> = c
            .params
            .iter()
            .map(|p| {
                let what = match &p.kind {
                    ParamKind::Number {
                        unit,
                        factor,
                        min,
                        max,
                        default,
                        ..
                    } => {
                        let unit = if unit == "1" { "" } else { unit.as_str() };
                        let mut t = format!(
                            "number, {} to {} {unit}",
                            fmt_number(min / factor),
                            fmt_number(max / factor)
                        )
                        .trim_end()
                        .to_string();
                        if let Some(d) = default {
                            let _ = write!(t, ", DEF {}", fmt_number(d / factor));
                        }
                        t
                    }
                    ParamKind::Integer { min, max } => format!("integer, {min} to {max}"),
                    ParamKind::Keyword { choices } => {
                        let names: Vec<&str> = choices.iter().map(|c| c.as_str()).collect();
                        names.join("\\|")
                    }
                    ParamKind::Bool => "ON\\|OFF".to_string(),
                    ParamKind::Text => "quoted string".to_string(),
                };
                format!("<{}>: {what}", p.name)
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            forms.join("<br>"),
            if params.is_empty() {
                "-".to_string()
            } else {
                params.join("<br>")
            },
            c.reply.as_deref().unwrap_or("-"),
            c.doc.replace('\n', " ")
        );
    }
    s
}

/// The whole reference: the common commands, then each twin.
pub fn document(defs: &[&InstrumentDefinition]) -> String {
    let mut s = String::from(
        "# Instrument command reference\n\n\
         Generated from the definition files in this folder by `granlab instruments` \
         (a test fails when this file and the definitions disagree). The wire format: \
         LF-terminated ASCII lines of at most 1024 bytes; headers in the short (capitals) or \
         long form, any case; `;` separates commands on one line; numbers take an explicit \
         unit suffix (`5 MM/MIN`) or are read in the unit shown; `MIN`, `MAX` and `DEF` \
         stand for a number's limits and default. Only queries reply. Errors go to the \
         queue read with `SYST:ERR?`.\n\n\
         ## Common to every twin\n\n| command | what it does |\n|---|---|\n",
    );
    for (form, what) in COMMON {
        let _ = writeln!(s, "| `{form}` | {what} |");
    }
    s.push_str(
        "\nSeveral clients may talk to one twin at once. They share its state, its error \
         queue and its status registers, as on a real instrument; each client's `*OPC?` or \
         `*WAI` holds only that client's lines, and another client may end the operation \
         waited for (`TEST:STOP`, `ABORt`). A client that hangs up holds nothing.\n\n\
         **Interlock.** A command that drives the simulation where it cannot follow (the \
         DEM's overlap or energy guard trips: the crosshead driven into a bed at full speed \
         with no end criterion) does not end the lab: the simulation is rolled back to the \
         start of that control tick and every twin stops what it drives (the crosshead \
         holds, the table stops, the hopper closes), queues `-200,\"Execution \
         error;INTERLOCK: ...\"` with the guard's finding, and reports an event; the \
         Instron's `TEST:REASon?` and the shaker's `ABORt:REASon?` say `INTERLOCK`, the \
         clamshell's `POUR:STATe?` `ABORTED`. Commands are taken as before.\n",
    );
    for d in defs {
        s.push('\n');
        s.push_str(&markdown(d));
    }
    s
}
