//! The command port of a replayed instrument, sans-IO: recorded exchanges looked up by line
//! and by time, the few commands the replay answers itself, and its error queue.
//!
//! [`Answers`] holds every recorded exchange of one instrument (a command line, when it was
//! taken up, when it was answered, its reply or none) and answers a client's line at a
//! recorded time `now`:
//!
//! 1. `*IDN?`, `SYSTem:ERRor[:NEXT]?`, `SYSTem:ERRor:COUNt?` and `*CLS`, alone on a line,
//!    are answered by the replay itself (the identity from the recording, the replay's own
//!    error queue).
//! 2. Any other line is matched against the recorded lines by its [`line_key`]: the most
//!    recent recorded exchange of that line taken up at or before `now` gives the reply (or
//!    none, for a recorded command without reply), due when the recording answered it, or
//!    at once if that is already past.
//! 3. A line with no such exchange (never recorded, or recorded only after `now`) gets no
//!    reply and queues `-200,"Execution error;replay: <line> not in the recording before
//!    t = <now> s"`. A line that could not be framed (over-long, not ASCII) queues the
//!    error the twins queue for it (`-363`, `-102`).

use std::collections::HashMap;

use crate::protocol::{
    parse_program_message, CommonCommand, ErrorCode, ErrorEntry, ErrorQueue, FrameError, Header,
    HeaderPattern, Parameter, ProgramUnit,
};
use crate::record::ns_to_seconds;
use crate::twin::InstrumentDefinition;

/// One recorded exchange: when its line was taken up and answered, and the reply.
#[derive(Clone, Debug, PartialEq)]
struct Exchange {
    received_ns: u64,
    answered_ns: u64,
    reply: Option<String>,
}

/// What a line gets: `reply` (or nothing, for `None`) at recorded time `at_ns`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Answer {
    /// The reply line without LF, or `None`: nothing is written back.
    pub reply: Option<String>,
    /// Recorded time the answer is due [ns]: the time it was asked, or later when the
    /// recorded instrument took longer (a `*OPC?` waiting for a move).
    pub at_ns: u64,
}

/// The recorded exchanges of one instrument and the replay's error queue. See the
/// [module docs](self).
#[derive(Debug)]
pub struct Answers {
    topic: String,
    replies: bool,
    definition: Option<InstrumentDefinition>,
    identity: Option<String>,
    recorded: HashMap<String, Vec<Exchange>>,
    errors: ErrorQueue,
    system: [HeaderPattern; 2],
}

impl Answers {
    /// Answers for the instrument whose reply topic is `topic`; `replies` says whether that
    /// topic is replayed (if not, every recorded line is treated as unknown). `definition`
    /// (from the recording's attachments) gives `*IDN?` and the long and short header
    /// forms; without it `*IDN?` answers the first recorded `*IDN?` reply, or
    /// `granlab,REPLAY,0,<version>`.
    pub fn new(topic: &str, replies: bool, definition: Option<InstrumentDefinition>) -> Answers {
        let pattern = |p| HeaderPattern::new(p).expect("valid pattern");
        Answers {
            topic: topic.to_string(),
            replies,
            identity: definition.as_ref().map(|d| d.identity.idn()),
            definition,
            recorded: HashMap::new(),
            errors: ErrorQueue::new(),
            system: [
                pattern("SYSTem:ERRor[:NEXT]"),
                pattern("SYSTem:ERRor:COUNt"),
            ],
        }
    }

    /// Adds a recorded exchange: `line` taken up at `received_ns`, answered at
    /// `answered_ns` [ns] with `reply` (`None`: a command without reply). Exchanges may come
    /// in any order.
    pub fn record(&mut self, line: &str, received_ns: u64, answered_ns: u64, reply: Option<&str>) {
        let key = line_key(line, self.definition.as_ref());
        if self.identity.is_none() && key == "*IDN?" {
            self.identity = reply.map(str::to_string);
        }
        let list = self.recorded.entry(key).or_default();
        // Kept sorted by the time taken up; a recording comes almost in order, so this
        // inserts at or near the end.
        let at = list.partition_point(|e| e.received_ns <= received_ns);
        list.insert(
            at,
            Exchange {
                received_ns,
                answered_ns: answered_ns.max(received_ns),
                reply: reply.map(str::to_string),
            },
        );
    }

    /// Recorded exchanges held.
    pub fn len(&self) -> usize {
        self.recorded.values().map(Vec::len).sum()
    }

    /// Whether no exchange is held.
    pub fn is_empty(&self) -> bool {
        self.recorded.is_empty()
    }

    /// The `*IDN?` reply.
    pub fn identity(&self) -> String {
        self.identity
            .clone()
            .unwrap_or_else(|| format!("granlab,REPLAY,0,{}", env!("CARGO_PKG_VERSION")))
    }

    /// Answers `line` (or the framing error that replaced it) at recorded time `now_ns`.
    pub fn answer(&mut self, line: Result<&str, &FrameError>, now_ns: u64) -> Answer {
        let now = |reply: Option<String>| Answer {
            reply,
            at_ns: now_ns,
        };
        let line = match line {
            Ok(line) => line,
            Err(e) => {
                self.errors
                    .push(ErrorEntry::with_detail(e.scpi_code(), e.to_string()));
                return now(None);
            }
        };
        let (units, error) = parse_program_message(line);
        if error.is_none() {
            if let [unit] = units.as_slice() {
                if let Some(reply) = self.local(unit) {
                    return now(reply);
                }
            }
        }
        let found = if self.replies {
            self.recorded
                .get(&line_key(line, self.definition.as_ref()))
                .and_then(|list| {
                    let after = list.partition_point(|e| e.received_ns <= now_ns);
                    after.checked_sub(1).map(|k| &list[k])
                })
        } else {
            None
        };
        match found {
            Some(e) => Answer {
                reply: e.reply.clone(),
                at_ns: e.answered_ns.max(now_ns),
            },
            None => {
                let detail = if self.replies {
                    format!(
                        "replay: {line} not in the recording before t = {:.6} s",
                        ns_to_seconds(now_ns)
                    )
                } else {
                    format!("replay: {line}: {} is not replayed", self.topic)
                };
                self.errors
                    .push(ErrorEntry::with_detail(ErrorCode::ExecutionError, detail));
                now(None)
            }
        }
    }

    /// A command the replay answers itself: `Some(reply)` (`Some(None)`: done, no reply).
    fn local(&mut self, unit: &ProgramUnit) -> Option<Option<String>> {
        match (unit.common(), unit.query, unit.params.is_empty()) {
            (Some(CommonCommand::Idn), true, true) => return Some(Some(self.identity())),
            (Some(CommonCommand::Cls), false, true) => {
                self.errors.clear();
                return Some(None);
            }
            (Some(_), _, _) => return None,
            (None, _, _) => {}
        }
        if !unit.query || !unit.params.is_empty() {
            return None;
        }
        let [next, count] = &self.system;
        if next.match_path(unit.path()).is_some() {
            Some(Some(self.errors.pop().to_string()))
        } else if count.match_path(unit.path()).is_some() {
            Some(Some(self.errors.len().to_string()))
        } else {
            None
        }
    }
}

/// The form a line is matched in: each program unit's header in capitals, resolved to its
/// full path (`SOUR:FREQ 20;VOLT 1` is `:SOUR:FREQ 20;:SOUR:VOLT 1`) and, with the
/// instrument's definition, named by its command (so the long and short forms of a header
/// are one line), `?` for a query, then its parameters: tokens in capitals without
/// whitespace (`5 mm/min` is `5MM/MIN`), quoted strings as written. A line that does not
/// parse is matched as written, trimmed.
///
/// ```
/// use granlab::lab::replay::line_key;
///
/// assert_eq!(line_key("sour:freq 20 hz;volt?", None), ":SOUR:FREQ 20HZ;:SOUR:VOLT?");
/// assert_eq!(line_key("*idn?", None), "*IDN?");
/// ```
pub fn line_key(line: &str, definition: Option<&InstrumentDefinition>) -> String {
    let (units, error) = parse_program_message(line);
    if error.is_some() || units.is_empty() {
        return line.trim().to_string();
    }
    let mut key = String::with_capacity(line.len());
    for (k, unit) in units.iter().enumerate() {
        if k > 0 {
            key.push(';');
        }
        match &unit.header {
            Header::Common(mnemonic) => {
                key.push('*');
                key.push_str(mnemonic);
            }
            Header::Path(nodes) => {
                let command = definition.and_then(|d| {
                    let c = d.lookup(unit).ok()?;
                    Some((c, c.header.match_path(nodes)?))
                });
                match command {
                    // A command of the definition, with its numeric suffixes (1 when left
                    // out, as SCPI reads them).
                    Some((c, m)) => {
                        key.push('<');
                        key.push_str(&c.id);
                        for s in m.suffixes {
                            key.push_str(&format!("#{}", s.unwrap_or(1)));
                        }
                        key.push('>');
                    }
                    None => {
                        for node in nodes {
                            key.push(':');
                            key.push_str(&node.to_ascii_uppercase());
                        }
                    }
                }
            }
        }
        if unit.query {
            key.push('?');
        }
        for (p, param) in unit.params.iter().enumerate() {
            key.push(if p == 0 { ' ' } else { ',' });
            match param {
                Parameter::Token(t) => key.extend(
                    t.chars()
                        .filter(|c| !c.is_whitespace())
                        .map(|c| c.to_ascii_uppercase()),
                ),
                Parameter::Quoted(s) => {
                    key.push('"');
                    key.push_str(&s.replace('"', "\"\""));
                    key.push('"');
                }
            }
        }
    }
    key
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::twin::Instron;

    const MS: u64 = 1_000_000;

    fn answers() -> Answers {
        let mut a = Answers::new("/press/reply", true, None);
        a.record("MEAS:LOAD?", 10 * MS, 11 * MS, Some("1.5"));
        a.record("MEAS:LOAD?", 30 * MS, 31 * MS, Some("2.5"));
        a.record("*OPC?", 40 * MS, 90 * MS, Some("1"));
        a.record("TEST:STAR", 20 * MS, 21 * MS, None);
        a
    }

    fn reply(a: &mut Answers, line: &str, now: u64) -> Answer {
        a.answer(Ok(line), now)
    }

    #[test]
    fn the_most_recent_recorded_reply_at_or_before_now() {
        let mut a = answers();
        assert_eq!(a.len(), 4);
        let at = |r: &str, at_ns| Answer {
            reply: Some(r.to_string()),
            at_ns,
        };
        assert_eq!(reply(&mut a, "MEAS:LOAD?", 10 * MS), at("1.5", 11 * MS));
        assert_eq!(reply(&mut a, "MEAS:LOAD?", 25 * MS), at("1.5", 25 * MS));
        assert_eq!(reply(&mut a, "meas:load?", 30 * MS), at("2.5", 31 * MS));
        assert_eq!(reply(&mut a, " MEAS:LOAD? ", 99 * MS), at("2.5", 99 * MS));
        // A reply that took the recorded instrument 50 ms is due 50 ms later.
        assert_eq!(reply(&mut a, "*OPC?", 45 * MS), at("1", 90 * MS));
        // A recorded command without reply.
        assert_eq!(
            reply(&mut a, "test:star", 50 * MS),
            Answer {
                reply: None,
                at_ns: 50 * MS
            }
        );
        assert_eq!(
            reply(&mut a, "SYST:ERR?", 50 * MS),
            at(r#"0,"No error""#, 50 * MS)
        );
    }

    #[test]
    fn a_line_not_recorded_before_now_queues_minus_200() {
        let mut a = answers();
        let nothing = |at_ns| Answer { reply: None, at_ns };
        assert_eq!(reply(&mut a, "MEAS:LOAD?", 9 * MS), nothing(9 * MS));
        assert_eq!(reply(&mut a, "MEAS:POS?", 50 * MS), nothing(50 * MS));
        assert_eq!(
            reply(&mut a, "SYST:ERR:COUN?", 50 * MS).reply.as_deref(),
            Some("2")
        );
        assert_eq!(
            reply(&mut a, "SYST:ERR?", 50 * MS).reply.as_deref(),
            Some(
                r#"-200,"Execution error;replay: MEAS:LOAD? not in the recording before t = 0.009000 s""#
            )
        );
        assert_eq!(
            reply(&mut a, "system:error:next?", 50 * MS)
                .reply
                .as_deref(),
            Some(
                r#"-200,"Execution error;replay: MEAS:POS? not in the recording before t = 0.050000 s""#
            )
        );
        assert_eq!(
            reply(&mut a, "SYST:ERR?", 50 * MS).reply.as_deref(),
            Some(r#"0,"No error""#)
        );
        reply(&mut a, "NOPE", 50 * MS);
        assert_eq!(reply(&mut a, "*CLS", 50 * MS).reply, None);
        assert_eq!(
            reply(&mut a, "SYST:ERR:COUN?", 50 * MS).reply.as_deref(),
            Some("0")
        );
        let long = FrameError::TooLong {
            length_so_far: 1025,
            max: 1024,
        };
        assert_eq!(a.answer(Err(&long), 0).reply, None);
        assert!(reply(&mut a, "SYST:ERR?", 0)
            .reply
            .unwrap()
            .starts_with("-363,"));
    }

    #[test]
    fn without_the_reply_topic_only_the_replay_s_own_commands_answer() {
        let mut a = Answers::new("/press/reply", false, None);
        a.record("MEAS:LOAD?", 10 * MS, 11 * MS, Some("1.5"));
        assert_eq!(reply(&mut a, "MEAS:LOAD?", 50 * MS).reply, None);
        assert_eq!(
            reply(&mut a, "SYST:ERR?", 50 * MS).reply.as_deref(),
            Some(r#"-200,"Execution error;replay: MEAS:LOAD?: /press/reply is not replayed""#)
        );
    }

    #[test]
    fn idn_comes_from_the_definition_else_the_recording() {
        let definition = Instron::builtin_definition().unwrap();
        let mut a = Answers::new("/instron/reply", true, Some(definition));
        a.record("*IDN?", 10 * MS, 11 * MS, Some("someone,else,0,0"));
        assert_eq!(
            reply(&mut a, "*idn?", 0).reply.as_deref(),
            Some("granlab,INSTRON-5800-TWIN,5800-0001,0.1.0")
        );
        let mut b = Answers::new("/press/reply", true, None);
        assert!(b.identity().starts_with("granlab,REPLAY,0,"));
        b.record("*IDN?", 10 * MS, 11 * MS, Some("ACME,PRESS,1,2"));
        assert_eq!(
            reply(&mut b, "*IDN?", 0).reply.as_deref(),
            Some("ACME,PRESS,1,2")
        );
    }

    #[test]
    fn keys_unify_case_compound_headers_and_with_a_definition_long_and_short_forms() {
        assert_eq!(line_key("CROS:SPE 5 mm/min", None), ":CROS:SPE 5MM/MIN");
        assert_eq!(
            line_key("sour:freq 20;:sour:volt 'a b'", None),
            line_key("SOUR:FREQ 20;VOLT \"a b\"", None)
        );
        assert_ne!(
            line_key("MEAS:LOAD?", None),
            line_key("MEASure:LOAD?", None)
        );
        assert_eq!(line_key("  not ; ; parsable", None), "not ; ; parsable");
        let definition = Instron::builtin_definition().unwrap();
        let d = Some(&definition);
        assert_eq!(line_key("CROS:SPE 5", d), line_key("crosshead:speed 5", d));
        assert_ne!(line_key("CROS:SPE 5", d), line_key("CROS:SPE 6", d));
        assert_ne!(line_key("CROS:SPE?", d), line_key("CROS:SPE 5", d));
        // The definition-based and plain keys differ, but each is used consistently.
        let mut a = Answers::new("/instron/reply", true, Some(definition.clone()));
        a.record("CROSshead:SPEed?", 10 * MS, 11 * MS, Some("5"));
        assert_eq!(
            reply(&mut a, "cros:spe?", 20 * MS).reply.as_deref(),
            Some("5")
        );
    }
}
