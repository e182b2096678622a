//! SCPI program messages: one line parsed into program units, and header patterns that
//! match long and short mnemonic forms.
//!
//! A program message is one framed line (see [`super::LineFramer`]). It holds program units
//! separated by `;` outside quotes. A unit is a header, then optionally whitespace and
//! parameters separated by `,` outside quotes:
//!
//! ```text
//! SOUR:FREQ 20 HZ;VOLT 1.5;:SYST:ERR?;*OPC?
//! ```
//!
//! - A header ending in `?` is a query (only queries reply).
//! - `*XXX` headers are IEEE 488.2 common commands ([`CommonCommand`]); they do not change
//!   the current path.
//! - After `;`, a header without a leading `:` is resolved at the previous unit's level
//!   (`SOUR:FREQ 20;VOLT 1` means `SOUR:VOLT 1`); a leading `:` starts again at the root.
//! - Parameters are kept as text: unquoted tokens trimmed of whitespace, or quoted strings
//!   (`"..."` or `'...'`, with the quote doubled inside to escape it). Numbers with units are
//!   interpreted by the twin, using [`parse_number`] and the crate's unit parsing.
//!
//! A malformed unit stops the parse ([`parse_program_message`] gives the units before it and
//! the error), as IEEE 488.2 §6.1.6 discards the rest of a message after a parse error.
//! [`HeaderPattern`] and [`HeaderTable`] resolve a header to a command, reporting `-113`
//! for an unknown one.

use std::fmt;

use super::error_queue::{ErrorCode, ErrorEntry};

/// Why a program message, a parameter or a header could not be understood. Each maps to a
/// SCPI error code ([`ScpiError::code`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ScpiError {
    /// Malformed message structure (-102), e.g. an empty unit between `;;`.
    #[error("syntax error: {reason}")]
    Syntax {
        /// What was wrong, for the error-queue detail.
        reason: String,
    },
    /// A character that cannot appear in a header (-101).
    #[error("invalid character {character:?} in header {header:?}")]
    InvalidCharacter {
        /// The offending character.
        character: char,
        /// The header as written.
        header: String,
    },
    /// A quoted string without its closing quote (-150).
    #[error("unterminated string")]
    UnterminatedString,
    /// A parameter that is not a number where one is required (-104).
    #[error("not a number: {token:?}")]
    NotANumber {
        /// The parameter as written.
        token: String,
    },
    /// A number that overflows an `f64` (-120).
    #[error("numeric value out of range: {token:?}")]
    NumericOverflow {
        /// The parameter as written.
        token: String,
    },
    /// A unit suffix that is not well formed (-131).
    #[error("invalid suffix {suffix:?}")]
    InvalidSuffix {
        /// The suffix as written.
        suffix: String,
    },
    /// No command matches the header (-113).
    #[error("undefined header {header:?}")]
    UndefinedHeader {
        /// The header as written, resolved to its full path.
        header: String,
    },
}

impl ScpiError {
    /// The SCPI error code to queue.
    pub fn code(&self) -> ErrorCode {
        match self {
            ScpiError::Syntax { .. } => ErrorCode::SyntaxError,
            ScpiError::InvalidCharacter { .. } => ErrorCode::InvalidCharacter,
            ScpiError::UnterminatedString => ErrorCode::StringDataError,
            ScpiError::NotANumber { .. } => ErrorCode::DataTypeError,
            ScpiError::NumericOverflow { .. } => ErrorCode::NumericDataError,
            ScpiError::InvalidSuffix { .. } => ErrorCode::InvalidSuffix,
            ScpiError::UndefinedHeader { .. } => ErrorCode::UndefinedHeader,
        }
    }

    /// The error-queue entry: the code with this error as detail.
    pub fn to_entry(&self) -> ErrorEntry {
        ErrorEntry::with_detail(self.code(), self.to_string())
    }

    fn syntax(reason: impl Into<String>) -> Self {
        ScpiError::Syntax {
            reason: reason.into(),
        }
    }
}

/// The IEEE 488.2 mandatory common commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommonCommand {
    /// `*CLS`: clear status.
    Cls,
    /// `*ESE` / `*ESE?`: event status enable.
    Ese,
    /// `*ESR?`: event status register.
    Esr,
    /// `*IDN?`: identification.
    Idn,
    /// `*OPC` / `*OPC?`: operation complete.
    Opc,
    /// `*RST`: reset.
    Rst,
    /// `*SRE` / `*SRE?`: service request enable.
    Sre,
    /// `*STB?`: status byte.
    Stb,
    /// `*TST?`: self-test.
    Tst,
    /// `*WAI`: wait to continue.
    Wai,
}

impl CommonCommand {
    /// The command for a mnemonic without `*` or `?` (case-insensitive), e.g. `"idn"`.
    pub fn from_mnemonic(mnemonic: &str) -> Option<Self> {
        let all = [
            ("CLS", CommonCommand::Cls),
            ("ESE", CommonCommand::Ese),
            ("ESR", CommonCommand::Esr),
            ("IDN", CommonCommand::Idn),
            ("OPC", CommonCommand::Opc),
            ("RST", CommonCommand::Rst),
            ("SRE", CommonCommand::Sre),
            ("STB", CommonCommand::Stb),
            ("TST", CommonCommand::Tst),
            ("WAI", CommonCommand::Wai),
        ];
        all.into_iter()
            .find(|(m, _)| m.eq_ignore_ascii_case(mnemonic))
            .map(|(_, c)| c)
    }

    /// Whether the command exists in this form (e.g. `*IDN?` but not `*IDN`, `*RST` but not
    /// `*RST?`). A form that does not exist is an undefined header.
    pub fn accepts(self, query: bool) -> bool {
        use CommonCommand::*;
        match self {
            Ese | Opc | Sre => true,
            Esr | Idn | Stb | Tst => query,
            Cls | Rst | Wai => !query,
        }
    }
}

/// A unit's header, resolved by the compound-header rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Header {
    /// A common command, `*` + mnemonic; the mnemonic is stored uppercase without `*`.
    Common(String),
    /// A path of mnemonics from the root, as written (case kept, numeric suffixes kept),
    /// e.g. `["SOUR", "FREQ"]`.
    Path(Vec<String>),
}

impl fmt::Display for Header {
    /// `*IDN` or `:SOUR:FREQ`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Header::Common(m) => write!(f, "*{m}"),
            Header::Path(nodes) => {
                for node in nodes {
                    write!(f, ":{node}")?;
                }
                Ok(())
            }
        }
    }
}

/// One parameter, kept as text for the twin to interpret.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Parameter {
    /// An unquoted token, whitespace-trimmed: a number with optional unit (`5 MM/MIN`), a
    /// keyword (`ON`, `MAX`), etc.
    Token(String),
    /// A quoted string, quotes removed and doubled quotes unescaped.
    Quoted(String),
}

impl Parameter {
    /// The text: the token, or the string's contents.
    pub fn as_str(&self) -> &str {
        match self {
            Parameter::Token(s) | Parameter::Quoted(s) => s,
        }
    }

    /// The parameter as a number with optional unit (see [`parse_number`]); a quoted string
    /// is a data type error.
    pub fn to_number(&self) -> Result<(f64, Option<String>), ScpiError> {
        match self {
            Parameter::Token(t) => parse_number(t),
            Parameter::Quoted(s) => Err(ScpiError::NotANumber { token: s.clone() }),
        }
    }
}

/// One program unit: a header, query flag and parameters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProgramUnit {
    /// The header, resolved to a full path.
    pub header: Header,
    /// True if the header ended in `?`.
    pub query: bool,
    /// Parameters in order.
    pub params: Vec<Parameter>,
}

impl ProgramUnit {
    /// The common command, if this is a known `*XXX` header.
    pub fn common(&self) -> Option<CommonCommand> {
        match &self.header {
            Header::Common(m) => CommonCommand::from_mnemonic(m),
            Header::Path(_) => None,
        }
    }

    /// The header's path nodes (empty for a common command).
    pub fn path(&self) -> &[String] {
        match &self.header {
            Header::Common(_) => &[],
            Header::Path(nodes) => nodes,
        }
    }
}

/// Parses a program message (one line, terminator removed). Stops at the first malformed
/// unit: the units before it, then the error.
///
/// ```
/// use granlab::protocol::{parse_program_message, Header};
///
/// let (units, error) = parse_program_message("SOUR:FREQ 20 HZ;VOLT? ;:SYST:ERR?");
/// assert!(error.is_none());
/// assert_eq!(units[1].header, Header::Path(vec!["SOUR".into(), "VOLT".into()]));
/// assert!(units[1].query);
/// ```
pub fn parse_program_message(line: &str) -> (Vec<ProgramUnit>, Option<ScpiError>) {
    let mut units = Vec::new();
    let pieces = match split_outside_quotes(line, ';') {
        Ok(p) => p,
        Err(e) => return (units, Some(e)),
    };
    if pieces.len() == 1 && pieces[0].trim().is_empty() {
        return (units, None);
    }
    let mut level: Vec<String> = Vec::new();
    for piece in pieces {
        match parse_unit(piece, &mut level) {
            Ok(unit) => units.push(unit),
            Err(e) => return (units, Some(e)),
        }
    }
    (units, None)
}

/// Parses a whole program message, or fails on the first malformed unit.
pub fn parse(line: &str) -> Result<Vec<ProgramUnit>, ScpiError> {
    match parse_program_message(line) {
        (units, None) => Ok(units),
        (_, Some(e)) => Err(e),
    }
}

/// Splits at `separator` outside `"..."` / `'...'` strings. A doubled quote inside a string
/// toggles out and back in, so it needs no special case here.
fn split_outside_quotes(text: &str, separator: char) -> Result<Vec<&str>, ScpiError> {
    let mut pieces = Vec::new();
    let mut quote: Option<char> = None;
    let mut start = 0;
    for (i, c) in text.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == separator => {
                pieces.push(&text[start..i]);
                start = i + c.len_utf8();
            }
            None => {}
        }
    }
    if quote.is_some() {
        return Err(ScpiError::UnterminatedString);
    }
    pieces.push(&text[start..]);
    Ok(pieces)
}

/// Parses one unit; `level` is the current path level, updated by the compound rule.
fn parse_unit(text: &str, level: &mut Vec<String>) -> Result<ProgramUnit, ScpiError> {
    let text = text.trim();
    if text.is_empty() {
        return Err(ScpiError::syntax("empty program unit"));
    }
    let (header_text, rest) = match text.find(|c: char| c.is_whitespace()) {
        Some(i) => (&text[..i], text[i..].trim()),
        None => (text, ""),
    };
    let (header_text, query) = match header_text.strip_suffix('?') {
        Some(h) => (h, true),
        None => (header_text, false),
    };
    let header = if let Some(mnemonic) = header_text.strip_prefix('*') {
        check_mnemonic(mnemonic, header_text)?;
        Header::Common(mnemonic.to_ascii_uppercase())
    } else {
        let (absolute, path_text) = match header_text.strip_prefix(':') {
            Some(p) => (true, p),
            None => (false, header_text),
        };
        let mut nodes: Vec<String> = if absolute { Vec::new() } else { level.clone() };
        for node in path_text.split(':') {
            check_mnemonic(node, header_text)?;
            nodes.push(node.to_string());
        }
        level.clear();
        level.extend_from_slice(&nodes[..nodes.len() - 1]);
        Header::Path(nodes)
    };
    let params = if rest.is_empty() {
        Vec::new()
    } else {
        split_outside_quotes(rest, ',')?
            .into_iter()
            .map(parse_parameter)
            .collect::<Result<_, _>>()?
    };
    Ok(ProgramUnit {
        header,
        query,
        params,
    })
}

/// A mnemonic: a letter, then letters, digits or `_`.
fn check_mnemonic(mnemonic: &str, header: &str) -> Result<(), ScpiError> {
    let mut chars = mnemonic.chars();
    match chars.next() {
        None => Err(ScpiError::syntax(format!("empty mnemonic in {header:?}"))),
        Some(c) if !c.is_ascii_alphabetic() => Err(ScpiError::InvalidCharacter {
            character: c,
            header: header.to_string(),
        }),
        Some(_) => match chars.find(|c| !(c.is_ascii_alphanumeric() || *c == '_')) {
            Some(c) => Err(ScpiError::InvalidCharacter {
                character: c,
                header: header.to_string(),
            }),
            None => Ok(()),
        },
    }
}

fn parse_parameter(text: &str) -> Result<Parameter, ScpiError> {
    let text = text.trim();
    let mut chars = text.chars();
    match chars.next() {
        None => Err(ScpiError::syntax("empty parameter")),
        Some(q @ ('"' | '\'')) => {
            let mut value = String::new();
            let mut rest = chars.peekable();
            loop {
                match rest.next() {
                    None => return Err(ScpiError::UnterminatedString),
                    Some(c) if c == q => {
                        if rest.peek() == Some(&q) {
                            rest.next();
                            value.push(q);
                        } else {
                            break;
                        }
                    }
                    Some(c) => value.push(c),
                }
            }
            if rest.next().is_some() {
                return Err(ScpiError::syntax(format!(
                    "text after closing quote in {text:?}"
                )));
            }
            Ok(Parameter::Quoted(value))
        }
        Some(_) => {
            if text.contains(['"', '\'']) {
                return Err(ScpiError::syntax(format!("stray quote in {text:?}")));
            }
            Ok(Parameter::Token(text.to_string()))
        }
    }
}

/// Parses a decimal numeric parameter with an optional unit suffix: `"5 MM/MIN"`,
/// `"5MM/MIN"`, `"1.5e-3"`, `"-.5"`. The suffix is returned as written (case kept) for the
/// crate's unit parsing; keywords such as `MAX` or `DEF` are the twin's to handle first.
///
/// ```
/// use granlab::protocol::parse_number;
///
/// assert_eq!(parse_number("5 MM/MIN").unwrap(), (5.0, Some("MM/MIN".to_string())));
/// assert_eq!(parse_number("1.5e-3").unwrap(), (1.5e-3, None));
/// ```
pub fn parse_number(token: &str) -> Result<(f64, Option<String>), ScpiError> {
    let token = token.trim();
    let bytes = token.as_bytes();
    let mut i = 0;
    if matches!(bytes.first(), Some(b'+' | b'-')) {
        i += 1;
    }
    let int_start = i;
    while bytes.get(i).is_some_and(u8::is_ascii_digit) {
        i += 1;
    }
    let mut digits = i - int_start;
    if bytes.get(i) == Some(&b'.') {
        i += 1;
        let frac_start = i;
        while bytes.get(i).is_some_and(u8::is_ascii_digit) {
            i += 1;
        }
        digits += i - frac_start;
    }
    if digits == 0 {
        return Err(ScpiError::NotANumber {
            token: token.to_string(),
        });
    }
    // An exponent only if digits follow: "5E" alone is 5 with unit "E" (unlikely, but not a
    // malformed number), while "5E3" is 5000.
    if matches!(bytes.get(i), Some(b'e' | b'E')) {
        let mut j = i + 1;
        if matches!(bytes.get(j), Some(b'+' | b'-')) {
            j += 1;
        }
        let exp_start = j;
        while bytes.get(j).is_some_and(u8::is_ascii_digit) {
            j += 1;
        }
        if j > exp_start {
            i = j;
        }
    }
    // Everything up to `i` is ASCII, so `i` is a char boundary.
    let (number, suffix) = token.split_at(i);
    let value: f64 = number.parse().map_err(|_| ScpiError::NotANumber {
        token: token.to_string(),
    })?;
    if !value.is_finite() {
        return Err(ScpiError::NumericOverflow {
            token: token.to_string(),
        });
    }
    let suffix = suffix.trim();
    if suffix.is_empty() {
        return Ok((value, None));
    }
    let well_formed = suffix.starts_with(|c: char| c.is_ascii_alphabetic() || c == '%')
        && suffix
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '/' | '%' | '.' | '^' | '-' | '_'));
    if !well_formed {
        return Err(ScpiError::InvalidSuffix {
            suffix: suffix.to_string(),
        });
    }
    Ok((value, Some(suffix.to_string())))
}

/// One node of a [`HeaderPattern`].
#[derive(Debug, Clone, PartialEq, Eq)]
struct PatternNode {
    /// Long form, uppercase.
    long: String,
    /// Short form: the uppercase part of the pattern as written.
    short: String,
    /// Written in brackets: may be left out.
    optional: bool,
    /// Written with a trailing `#`: a numeric suffix (e.g. `OUTP2`) is allowed.
    suffix_allowed: bool,
}

/// A malformed pattern: a programming error in a command table, not a client's mistake.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid header pattern {pattern:?}: {reason}")]
pub struct PatternError {
    /// The pattern as written.
    pub pattern: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

/// What a successful match captured.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct HeaderMatch {
    /// For each pattern node with `#`, the numeric suffix given (`None` if left out, which
    /// SCPI reads as 1); in pattern order, matched or skipped optional nodes included.
    pub suffixes: Vec<Option<u32>>,
}

/// A SCPI header pattern, written in the standard notation: `SOURce:FREQuency`, where the
/// uppercase part is the short form and the whole word the long form; `[...]` marks an
/// optional node (`SYSTem:ERRor[:NEXT]`); a trailing `#` allows a numeric suffix
/// (`OUTPut#:STATe` matches `OUTP2:STAT`). Matching is case-insensitive and accepts only
/// the short or the long form, never another abbreviation (`MEAS` or `MEASURE`, not
/// `MEASU`). Query-ness is not part of the pattern.
///
/// ```
/// use granlab::protocol::HeaderPattern;
///
/// let p = HeaderPattern::new("SYSTem:ERRor[:NEXT]").unwrap();
/// assert!(p.matches(":syst:err?"));
/// assert!(p.matches("SYSTEM:ERROR:NEXT?"));
/// assert!(!p.matches("SYSTE:ERR?"));
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HeaderPattern {
    nodes: Vec<PatternNode>,
    text: String,
}

impl HeaderPattern {
    /// Parses a pattern.
    pub fn new(pattern: &str) -> Result<Self, PatternError> {
        let err = |reason| PatternError {
            pattern: pattern.to_string(),
            reason,
        };
        let mut nodes = Vec::new();
        let body = pattern.strip_prefix(':').unwrap_or(pattern);
        let mut in_brackets = false;
        let mut current = String::new();
        let mut suffix_allowed = false;
        let mut flush = |current: &mut String,
                         suffix_allowed: &mut bool,
                         optional: bool|
         -> Result<(), PatternError> {
            if current.is_empty() {
                return if *suffix_allowed {
                    Err(err("'#' without a mnemonic"))
                } else {
                    Ok(())
                };
            }
            let short: String = current
                .chars()
                .filter(|c| c.is_ascii_uppercase() || c.is_ascii_digit())
                .collect();
            if short.is_empty() {
                return Err(err("a node without an uppercase short form"));
            }
            nodes.push(PatternNode {
                long: current.to_ascii_uppercase(),
                short,
                optional,
                suffix_allowed: *suffix_allowed,
            });
            current.clear();
            *suffix_allowed = false;
            Ok(())
        };
        for c in body.chars() {
            match c {
                '[' if !in_brackets => {
                    flush(&mut current, &mut suffix_allowed, false)?;
                    in_brackets = true;
                }
                ']' if in_brackets => {
                    if current.is_empty() {
                        return Err(err("empty brackets"));
                    }
                    flush(&mut current, &mut suffix_allowed, true)?;
                    in_brackets = false;
                }
                ':' => {
                    flush(&mut current, &mut suffix_allowed, in_brackets)?;
                }
                '#' if !current.is_empty() && !suffix_allowed => suffix_allowed = true,
                c if (c.is_ascii_alphanumeric() || c == '_') && !suffix_allowed => {
                    if current.is_empty() && !c.is_ascii_alphabetic() {
                        return Err(err("a mnemonic must start with a letter"));
                    }
                    current.push(c);
                }
                _ => return Err(err("unexpected character")),
            }
        }
        if in_brackets {
            return Err(err("unclosed bracket"));
        }
        flush(&mut current, &mut suffix_allowed, false)?;
        if nodes.is_empty() {
            return Err(err("no mnemonic"));
        }
        if nodes.iter().all(|n| n.optional) {
            return Err(err("every node is optional"));
        }
        Ok(Self {
            nodes,
            text: pattern.to_string(),
        })
    }

    /// The pattern as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Matches a resolved header path (see [`ProgramUnit::path`]).
    pub fn match_path<S: AsRef<str>>(&self, path: &[S]) -> Option<HeaderMatch> {
        let mut suffixes = Vec::new();
        if self.match_from(0, path, &mut suffixes) {
            Some(HeaderMatch { suffixes })
        } else {
            None
        }
    }

    /// Matches a header written as text, e.g. `":SOUR:FREQ"` or `"sour:freq?"` (a leading
    /// `:` and a trailing `?` are ignored).
    pub fn matches(&self, header: &str) -> bool {
        let header = header.strip_suffix('?').unwrap_or(header);
        let header = header.strip_prefix(':').unwrap_or(header);
        let nodes: Vec<&str> = header.split(':').collect();
        self.match_path(&nodes).is_some()
    }

    /// Backtracking match of pattern nodes `from..` against `path`; at most one branch per
    /// optional node, and patterns are short.
    fn match_from<S: AsRef<str>>(
        &self,
        from: usize,
        path: &[S],
        suffixes: &mut Vec<Option<u32>>,
    ) -> bool {
        let Some(node) = self.nodes.get(from) else {
            return path.is_empty();
        };
        let mark = suffixes.len();
        if let Some((first, rest)) = path.split_first() {
            if let Some(suffix) = match_node(node, first.as_ref()) {
                if node.suffix_allowed {
                    suffixes.push(suffix);
                }
                if self.match_from(from + 1, rest, suffixes) {
                    return true;
                }
                suffixes.truncate(mark);
            }
        }
        if node.optional {
            if node.suffix_allowed {
                suffixes.push(None);
            }
            if self.match_from(from + 1, path, suffixes) {
                return true;
            }
            suffixes.truncate(mark);
        }
        false
    }
}

/// Matches one written mnemonic against a node: `Some(suffix)` on a match.
fn match_node(node: &PatternNode, written: &str) -> Option<Option<u32>> {
    let is_form =
        |m: &str| m.eq_ignore_ascii_case(&node.short) || m.eq_ignore_ascii_case(&node.long);
    if is_form(written) {
        return Some(None);
    }
    if !node.suffix_allowed {
        return None;
    }
    let digits_at = written.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    let (mnemonic, digits) = written.split_at(digits_at);
    if digits.is_empty() || !is_form(mnemonic) {
        return None;
    }
    digits.parse::<u32>().ok().map(Some)
}

/// A command table: header patterns with a value each (a command id, a handler), looked up
/// in insertion order.
#[derive(Debug, Clone)]
pub struct HeaderTable<T> {
    entries: Vec<(HeaderPattern, T)>,
}

impl<T> Default for HeaderTable<T> {
    fn default() -> Self {
        Self {
            entries: Vec::new(),
        }
    }
}

impl<T> HeaderTable<T> {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a pattern.
    pub fn insert(&mut self, pattern: HeaderPattern, value: T) {
        self.entries.push((pattern, value));
    }

    /// The first entry matching the unit's path, or `-113` ([`ScpiError::UndefinedHeader`]).
    /// Common commands are not looked up here (see [`ProgramUnit::common`]).
    pub fn lookup(&self, unit: &ProgramUnit) -> Result<(&T, HeaderMatch), ScpiError> {
        let path = unit.path();
        self.entries
            .iter()
            .find_map(|(p, v)| p.match_path(path).map(|m| (v, m)))
            .ok_or_else(|| ScpiError::UndefinedHeader {
                header: unit.header.to_string(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(nodes: &[&str]) -> Header {
        Header::Path(nodes.iter().map(|s| s.to_string()).collect())
    }

    fn tok(s: &str) -> Parameter {
        Parameter::Token(s.to_string())
    }

    #[test]
    fn common_commands() {
        let units = parse("*IDN?;*rst;*ESE 32").unwrap();
        assert_eq!(units.len(), 3);
        assert_eq!(units[0].common(), Some(CommonCommand::Idn));
        assert!(units[0].query);
        assert_eq!(units[1].common(), Some(CommonCommand::Rst));
        assert!(!units[1].query);
        assert_eq!(units[2].params, vec![tok("32")]);
        assert!(CommonCommand::Idn.accepts(true) && !CommonCommand::Idn.accepts(false));
        assert!(CommonCommand::Rst.accepts(false) && !CommonCommand::Rst.accepts(true));
        let unknown = parse("*FOO").unwrap();
        assert_eq!(unknown[0].header, Header::Common("FOO".into()));
        assert_eq!(unknown[0].common(), None);
    }

    #[test]
    fn compound_headers_stay_at_previous_level() {
        let units = parse("SOUR:FREQ 20 HZ;VOLT 1.5;:SYST:ERR?;*OPC?;VERS?").unwrap();
        assert_eq!(units[0].header, path(&["SOUR", "FREQ"]));
        assert_eq!(units[1].header, path(&["SOUR", "VOLT"]));
        assert_eq!(units[2].header, path(&["SYST", "ERR"]));
        assert_eq!(units[3].common(), Some(CommonCommand::Opc));
        // A common command does not change the level.
        assert_eq!(units[4].header, path(&["SYST", "VERS"]));
        // The documented client pitfall: the second header is resolved under MEAS.
        let units = parse("MEAS:VOLT?;MEAS:CURR?").unwrap();
        assert_eq!(units[1].header, path(&["MEAS", "MEAS", "CURR"]));
        let units = parse("MEAS:VOLT?;:MEAS:CURR?").unwrap();
        assert_eq!(units[1].header, path(&["MEAS", "CURR"]));
    }

    #[test]
    fn parameters_split_and_trimmed() {
        let units = parse("CONF:LIM   500 N , 2.5 MM,ON  ").unwrap();
        assert_eq!(
            units[0].params,
            vec![tok("500 N"), tok("2.5 MM"), tok("ON")]
        );
        assert!(parse("A").unwrap()[0].params.is_empty());
    }

    #[test]
    fn quoted_strings_with_separators_and_escapes() {
        let units = parse(r#"DISP:TEXT "a;b,c", 'it''s' ; :MEM:NAME "say ""hi""""#).unwrap();
        assert_eq!(units.len(), 2);
        assert_eq!(
            units[0].params,
            vec![
                Parameter::Quoted("a;b,c".into()),
                Parameter::Quoted("it's".into())
            ]
        );
        assert_eq!(
            units[1].params,
            vec![Parameter::Quoted(r#"say "hi""#.into())]
        );
        assert_eq!(units[0].params[0].as_str(), "a;b,c");
    }

    #[test]
    fn syntax_errors_map_to_codes() {
        let code = |line: &str| parse(line).unwrap_err().code().code();
        assert_eq!(code(r#"DISP:TEXT "open"#), -150);
        assert_eq!(code("*RST;;*CLS"), -102);
        assert_eq!(code("*RST;"), -102);
        assert_eq!(code("SOUR::FREQ 1"), -102);
        assert_eq!(code("SOUR:FREQ:"), -102);
        assert_eq!(code("A 1,,2"), -102);
        assert_eq!(code("A 1,"), -102);
        assert_eq!(code(r#"A "x"y"#), -102);
        assert_eq!(code(r#"A x"y""#), -102);
        assert_eq!(code("SOUR:FR?EQ"), -101);
        assert_eq!(code("1ABC"), -101);
        assert_eq!(code("A-B 1"), -101);
        assert_eq!(code("*"), -102);
    }

    #[test]
    fn units_before_an_error_are_kept() {
        let (units, error) = parse_program_message("*RST;SOUR:FREQ 5;;*CLS");
        assert_eq!(units.len(), 2);
        assert_eq!(error.map(|e| e.code()), Some(ErrorCode::SyntaxError));
    }

    #[test]
    fn empty_message_is_nothing_to_do() {
        assert_eq!(parse("").unwrap(), vec![]);
        assert_eq!(parse("   \t").unwrap(), vec![]);
    }

    #[test]
    fn numbers_with_units() {
        let n = |s: &str| parse_number(s).unwrap();
        assert_eq!(n("5 MM/MIN"), (5.0, Some("MM/MIN".into())));
        assert_eq!(n("5MM/MIN"), (5.0, Some("MM/MIN".into())));
        assert_eq!(n("1.5e-3"), (1.5e-3, None));
        assert_eq!(n("  -.5  "), (-0.5, None));
        assert_eq!(n("+2."), (2.0, None));
        assert_eq!(n("20 Hz"), (20.0, Some("Hz".into())));
        assert_eq!(n("0.1g"), (0.1, Some("g".into())));
        assert_eq!(n("3E"), (3.0, Some("E".into())));
        assert_eq!(n("2e3 N"), (2000.0, Some("N".into())));
        assert_eq!(n("50 %"), (50.0, Some("%".into())));
        let code = |s: &str| parse_number(s).unwrap_err().code().code();
        assert_eq!(code("MAX"), -104);
        assert_eq!(code(""), -104);
        assert_eq!(code("-"), -104);
        assert_eq!(code("."), -104);
        assert_eq!(code("1e999"), -120);
        assert_eq!(code("5 @@"), -131);
        assert_eq!(code("5 MM MIN"), -131);
        assert_eq!(
            Parameter::Quoted("5".into())
                .to_number()
                .unwrap_err()
                .code()
                .code(),
            -104
        );
        assert_eq!(tok("5 MM").to_number().unwrap(), (5.0, Some("MM".into())));
    }

    #[test]
    fn header_pattern_table() {
        let cases: &[(&str, &str, bool)] = &[
            ("SOURce:FREQuency", "SOUR:FREQ", true),
            ("SOURce:FREQuency", "source:frequency", true),
            ("SOURce:FREQuency", ":SOUR:FREQ", true),
            ("SOURce:FREQuency", "Sour:Frequency?", true),
            ("SOURce:FREQuency", "SOURC:FREQ", false),
            ("SOURce:FREQuency", "SOU:FREQ", false),
            ("SOURce:FREQuency", "SOUR", false),
            ("SOURce:FREQuency", "SOUR:FREQ:EXTRA", false),
            ("SOURce:FREQuency", "SOUR2:FREQ", false),
            ("MEASure:VOLTage", "MEAS:VOLT", true),
            ("MEASure:VOLTage", "MEASURE:VOLTAGE", true),
            ("MEASure:VOLTage", "MEASU:VOLT", false),
            ("SYSTem:ERRor[:NEXT]", "SYST:ERR", true),
            ("SYSTem:ERRor[:NEXT]", "SYST:ERR:NEXT", true),
            ("SYSTem:ERRor[:NEXT]", "system:error:next", true),
            ("SYSTem:ERRor[:NEXT]", "SYST:ERR:NEX", false),
            ("SYSTem:ERRor[:NEXT]", "SYST", false),
            ("[SOURce]:FREQuency", "FREQ", true),
            ("[SOURce]:FREQuency", "SOUR:FREQ", true),
            ("OUTPut#:STATe", "OUTP2:STAT", true),
            ("OUTPut#:STATe", "OUTPUT12:STATE", true),
            ("OUTPut#:STATe", "OUTP:STAT", true),
            ("OUTPut#:STATe", "OUTPU2:STAT", false),
            ("OUTPut#:STATe", "OUTP:STAT2", false),
            ("NEXT", "next", true),
            ("NEXT", "NEX", false),
        ];
        for &(pattern, header, expected) in cases {
            let p = HeaderPattern::new(pattern).unwrap();
            assert_eq!(p.matches(header), expected, "{pattern} vs {header}");
        }
    }

    #[test]
    fn header_pattern_captures_suffixes() {
        let p = HeaderPattern::new("[SOURce#]:OUTPut#:STATe").unwrap();
        assert_eq!(
            p.match_path(&["OUTP3", "STAT"]).unwrap().suffixes,
            vec![None, Some(3)]
        );
        assert_eq!(
            p.match_path(&["SOUR2", "OUTP", "STAT"]).unwrap().suffixes,
            vec![Some(2), None]
        );
    }

    #[test]
    fn bad_patterns_are_refused() {
        for bad in [
            "", "[", "[]", "sour", "A[:B", "A:?", "[A]", "#A", "A##", "1A",
        ] {
            assert!(HeaderPattern::new(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn table_lookup_reports_undefined_header() {
        let mut table = HeaderTable::new();
        table.insert(HeaderPattern::new("SYSTem:ERRor[:NEXT]").unwrap(), 1);
        table.insert(HeaderPattern::new("SOURce:FREQuency").unwrap(), 2);
        let units = parse("SYST:ERR?;:SOUR:FREQ 5;BOGUS").unwrap();
        assert_eq!(*table.lookup(&units[0]).unwrap().0, 1);
        assert_eq!(*table.lookup(&units[1]).unwrap().0, 2);
        let err = table.lookup(&units[2]).unwrap_err();
        assert_eq!(err.code(), ErrorCode::UndefinedHeader);
        assert_eq!(
            err.to_entry().to_string(),
            r#"-113,"Undefined header;undefined header "":SOUR:BOGUS""""#
        );
    }

    mod props {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #[test]
            fn parse_never_panics(line in any::<String>()) {
                let _ = parse_program_message(&line);
                let _ = parse_number(&line);
                let _ = HeaderPattern::new(&line).map(|p| p.matches(&line));
            }

            #[test]
            fn parse_never_panics_on_scpi_like_text(line in "[A-Za-z0-9:;,*?\"' .#\\[\\]-]{0,60}") {
                let (units, _) = parse_program_message(&line);
                for u in &units {
                    for p in &u.params {
                        let _ = p.to_number();
                    }
                }
                let _ = HeaderPattern::new(&line).map(|p| p.matches(&line));
            }
        }
    }
}
