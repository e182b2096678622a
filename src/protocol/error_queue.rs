//! The SCPI error queue and the IEEE 488.2 status registers.
//!
//! An instrument that cannot obey a command (unknown header, value over a limit, wrong
//! state) does not crash and does not reply: it queues an entry, read back oldest first with
//! `SYSTem:ERRor[:NEXT]?` as `<code>,"<message>[;<detail>]"`, until `0,"No error"`. Each
//! entry also sets a bit of the Standard Event Status Register (ESR) by its class, and the
//! Status Byte (STB) summarises the queue and the ESR (IEEE 488.2 §11, SCPI-99 §21.8).

use std::collections::VecDeque;
use std::fmt;

/// Default error-queue capacity [entries] (default: 16).
pub const DEFAULT_ERROR_QUEUE_CAPACITY: usize = 16;

/// A standard SCPI error code with its standard message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorCode {
    /// `0,"No error"`.
    NoError,
    /// `-100,"Command error"`: generic command error.
    CommandError,
    /// `-101,"Invalid character"`.
    InvalidCharacter,
    /// `-102,"Syntax error"`.
    SyntaxError,
    /// `-103,"Invalid separator"`.
    InvalidSeparator,
    /// `-104,"Data type error"`: e.g. text where a number is required.
    DataTypeError,
    /// `-108,"Parameter not allowed"`: more parameters than the header takes.
    ParameterNotAllowed,
    /// `-109,"Missing parameter"`: fewer parameters than the header requires.
    MissingParameter,
    /// `-113,"Undefined header"`.
    UndefinedHeader,
    /// `-114,"Header suffix out of range"`.
    HeaderSuffixOutOfRange,
    /// `-120,"Numeric data error"`.
    NumericDataError,
    /// `-131,"Invalid suffix"`: a unit that is not understood.
    InvalidSuffix,
    /// `-150,"String data error"`: e.g. an unterminated quoted string.
    StringDataError,
    /// `-200,"Execution error"`: generic execution error.
    ExecutionError,
    /// `-221,"Settings conflict"`: valid, but not in the current state.
    SettingsConflict,
    /// `-222,"Data out of range"`.
    DataOutOfRange,
    /// `-224,"Illegal parameter value"`.
    IllegalParameterValue,
    /// `-350,"Queue overflow"`.
    QueueOverflow,
    /// `-363,"Input buffer overrun"`: an over-long line.
    InputBufferOverrun,
    /// `-410,"Query INTERRUPTED"`.
    QueryInterrupted,
    /// `-420,"Query UNTERMINATED"`.
    QueryUnterminated,
}

impl ErrorCode {
    /// Every code, in numeric order from 0 downwards.
    pub const ALL: [ErrorCode; 21] = [
        ErrorCode::NoError,
        ErrorCode::CommandError,
        ErrorCode::InvalidCharacter,
        ErrorCode::SyntaxError,
        ErrorCode::InvalidSeparator,
        ErrorCode::DataTypeError,
        ErrorCode::ParameterNotAllowed,
        ErrorCode::MissingParameter,
        ErrorCode::UndefinedHeader,
        ErrorCode::HeaderSuffixOutOfRange,
        ErrorCode::NumericDataError,
        ErrorCode::InvalidSuffix,
        ErrorCode::StringDataError,
        ErrorCode::ExecutionError,
        ErrorCode::SettingsConflict,
        ErrorCode::DataOutOfRange,
        ErrorCode::IllegalParameterValue,
        ErrorCode::QueueOverflow,
        ErrorCode::InputBufferOverrun,
        ErrorCode::QueryInterrupted,
        ErrorCode::QueryUnterminated,
    ];

    /// The numeric code, e.g. `-113`.
    pub const fn code(self) -> i16 {
        match self {
            ErrorCode::NoError => 0,
            ErrorCode::CommandError => -100,
            ErrorCode::InvalidCharacter => -101,
            ErrorCode::SyntaxError => -102,
            ErrorCode::InvalidSeparator => -103,
            ErrorCode::DataTypeError => -104,
            ErrorCode::ParameterNotAllowed => -108,
            ErrorCode::MissingParameter => -109,
            ErrorCode::UndefinedHeader => -113,
            ErrorCode::HeaderSuffixOutOfRange => -114,
            ErrorCode::NumericDataError => -120,
            ErrorCode::InvalidSuffix => -131,
            ErrorCode::StringDataError => -150,
            ErrorCode::ExecutionError => -200,
            ErrorCode::SettingsConflict => -221,
            ErrorCode::DataOutOfRange => -222,
            ErrorCode::IllegalParameterValue => -224,
            ErrorCode::QueueOverflow => -350,
            ErrorCode::InputBufferOverrun => -363,
            ErrorCode::QueryInterrupted => -410,
            ErrorCode::QueryUnterminated => -420,
        }
    }

    /// The standard message, e.g. `"Undefined header"`.
    pub const fn message(self) -> &'static str {
        match self {
            ErrorCode::NoError => "No error",
            ErrorCode::CommandError => "Command error",
            ErrorCode::InvalidCharacter => "Invalid character",
            ErrorCode::SyntaxError => "Syntax error",
            ErrorCode::InvalidSeparator => "Invalid separator",
            ErrorCode::DataTypeError => "Data type error",
            ErrorCode::ParameterNotAllowed => "Parameter not allowed",
            ErrorCode::MissingParameter => "Missing parameter",
            ErrorCode::UndefinedHeader => "Undefined header",
            ErrorCode::HeaderSuffixOutOfRange => "Header suffix out of range",
            ErrorCode::NumericDataError => "Numeric data error",
            ErrorCode::InvalidSuffix => "Invalid suffix",
            ErrorCode::StringDataError => "String data error",
            ErrorCode::ExecutionError => "Execution error",
            ErrorCode::SettingsConflict => "Settings conflict",
            ErrorCode::DataOutOfRange => "Data out of range",
            ErrorCode::IllegalParameterValue => "Illegal parameter value",
            ErrorCode::QueueOverflow => "Queue overflow",
            ErrorCode::InputBufferOverrun => "Input buffer overrun",
            ErrorCode::QueryInterrupted => "Query INTERRUPTED",
            ErrorCode::QueryUnterminated => "Query UNTERMINATED",
        }
    }

    /// The code with this number, if it is one of [`ErrorCode::ALL`].
    pub fn from_code(code: i16) -> Option<ErrorCode> {
        ErrorCode::ALL.into_iter().find(|c| c.code() == code)
    }

    /// The ESR bit this code's class sets: -1xx [`esr::CME`], -2xx [`esr::EXE`],
    /// -3xx [`esr::DDE`], -4xx [`esr::QYE`]; 0 for "No error".
    pub const fn esr_bit(self) -> u8 {
        match self.code() {
            -199..=-100 => esr::CME,
            -299..=-200 => esr::EXE,
            -399..=-300 => esr::DDE,
            -499..=-400 => esr::QYE,
            _ => 0,
        }
    }
}

impl fmt::Display for ErrorCode {
    /// `-113,"Undefined header"`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},\"{}\"", self.code(), self.message())
    }
}

/// One error-queue entry: a code and an optional context detail.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ErrorEntry {
    /// The standard code.
    pub code: ErrorCode,
    /// Context appended after a semicolon inside the quotes, e.g.
    /// `SPEED 900 MM/MIN above 500`.
    pub detail: Option<String>,
}

impl ErrorEntry {
    /// An entry with no detail.
    pub fn new(code: ErrorCode) -> Self {
        Self { code, detail: None }
    }

    /// An entry with a context detail.
    pub fn with_detail(code: ErrorCode, detail: impl Into<String>) -> Self {
        Self {
            code,
            detail: Some(detail.into()),
        }
    }
}

impl From<ErrorCode> for ErrorEntry {
    fn from(code: ErrorCode) -> Self {
        Self::new(code)
    }
}

impl fmt::Display for ErrorEntry {
    /// `-222,"Data out of range;SPEED 900 MM/MIN above 500"`; a `"` in the detail is doubled,
    /// as in any SCPI string.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},\"{}", self.code.code(), self.code.message())?;
        if let Some(detail) = &self.detail {
            write!(f, ";{}", detail.replace('"', "\"\""))?;
        }
        f.write_str("\"")
    }
}

/// The SCPI error queue: FIFO, bounded; on overflow the newest entry becomes
/// `-350,"Queue overflow"` and further errors are lost until the queue is read.
///
/// ```
/// use granlab::protocol::{ErrorCode, ErrorQueue};
///
/// let mut queue = ErrorQueue::new();
/// queue.push(ErrorCode::UndefinedHeader);
/// assert_eq!(queue.pop().to_string(), r#"-113,"Undefined header""#);
/// assert_eq!(queue.pop().to_string(), r#"0,"No error""#);
/// ```
#[derive(Debug, Clone)]
pub struct ErrorQueue {
    entries: VecDeque<ErrorEntry>,
    capacity: usize,
}

impl Default for ErrorQueue {
    fn default() -> Self {
        Self::new()
    }
}

impl ErrorQueue {
    /// A queue of [`DEFAULT_ERROR_QUEUE_CAPACITY`] entries.
    pub fn new() -> Self {
        Self::with_capacity(DEFAULT_ERROR_QUEUE_CAPACITY)
    }

    /// A queue of `capacity` entries (at least 1, so that an overflow can be recorded).
    pub fn with_capacity(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            entries: VecDeque::with_capacity(capacity),
            capacity,
        }
    }

    /// Capacity [entries], the overflow entry included.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Entries waiting to be read.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when a read would give `0,"No error"`.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Queues an entry. `0,"No error"` is not queued. When full, the newest entry is replaced
    /// by `-350,"Queue overflow"` (once; later errors are dropped).
    pub fn push(&mut self, entry: impl Into<ErrorEntry>) {
        let entry = entry.into();
        if entry.code == ErrorCode::NoError {
            return;
        }
        if self.entries.len() < self.capacity {
            self.entries.push_back(entry);
        } else if let Some(newest) = self.entries.back_mut() {
            *newest = ErrorEntry::new(ErrorCode::QueueOverflow);
        }
    }

    /// Removes and returns the oldest entry, or `0,"No error"` when empty.
    pub fn pop(&mut self) -> ErrorEntry {
        self.entries
            .pop_front()
            .unwrap_or_else(|| ErrorEntry::new(ErrorCode::NoError))
    }

    /// The oldest entry without removing it.
    pub fn peek(&self) -> Option<&ErrorEntry> {
        self.entries.front()
    }

    /// Empties the queue (`*CLS`).
    pub fn clear(&mut self) {
        self.entries.clear();
    }
}

/// Standard Event Status Register bits (IEEE 488.2 §11.5.1).
pub mod esr {
    /// Operation complete (set by `*OPC`).
    pub const OPC: u8 = 0x01;
    /// Query error (-4xx).
    pub const QYE: u8 = 0x04;
    /// Device-dependent error (-3xx).
    pub const DDE: u8 = 0x08;
    /// Execution error (-2xx).
    pub const EXE: u8 = 0x10;
    /// Command error (-1xx).
    pub const CME: u8 = 0x20;
    /// Power on.
    pub const PON: u8 = 0x80;
}

/// Status Byte bits (IEEE 488.2 §11.2, SCPI-99 §9).
pub mod stb {
    /// Error/event queue not empty.
    pub const EAV: u8 = 0x04;
    /// Message available (a reply waits in the output queue).
    pub const MAV: u8 = 0x10;
    /// Standard event summary: `ESR & ESE != 0`.
    pub const ESB: u8 = 0x20;
    /// Request for service / master summary: `STB & SRE != 0` (bit 6 itself excluded).
    pub const MSS: u8 = 0x40;
}

/// The IEEE 488.2 status registers: ESR, its enable mask ESE, and the service request enable
/// mask SRE. The STB is computed, not stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatusRegisters {
    esr: u8,
    ese: u8,
    sre: u8,
}

impl Default for StatusRegisters {
    /// Same as [`StatusRegisters::power_on`].
    fn default() -> Self {
        Self::power_on()
    }
}

impl StatusRegisters {
    /// Registers as after power-on: ESR = PON, ESE = SRE = 0.
    pub fn power_on() -> Self {
        Self {
            esr: esr::PON,
            ese: 0,
            sre: 0,
        }
    }

    /// Sets the ESR bit of the error's class (no change for "No error").
    pub fn record_error(&mut self, code: ErrorCode) {
        self.esr |= code.esr_bit();
    }

    /// Queues an error and sets its ESR bit: what an instrument does on any refusal.
    pub fn report(&mut self, queue: &mut ErrorQueue, entry: impl Into<ErrorEntry>) {
        let entry = entry.into();
        self.record_error(entry.code);
        queue.push(entry);
    }

    /// Sets OPC (`*OPC` once pending operations are done).
    pub fn set_operation_complete(&mut self) {
        self.esr |= esr::OPC;
    }

    /// The ESR without clearing it.
    pub fn esr(&self) -> u8 {
        self.esr
    }

    /// `*ESR?`: returns the ESR and clears it.
    pub fn read_and_clear_esr(&mut self) -> u8 {
        std::mem::take(&mut self.esr)
    }

    /// `*ESE?`.
    pub fn ese(&self) -> u8 {
        self.ese
    }

    /// `*ESE <mask>`.
    pub fn set_ese(&mut self, mask: u8) {
        self.ese = mask;
    }

    /// `*SRE?`.
    pub fn sre(&self) -> u8 {
        self.sre
    }

    /// `*SRE <mask>`; bit 6 (MSS) cannot be enabled and is ignored.
    pub fn set_sre(&mut self, mask: u8) {
        self.sre = mask & !stb::MSS;
    }

    /// `*CLS`: clears the ESR (the caller clears the error queue); the masks are kept.
    pub fn clear(&mut self) {
        self.esr = 0;
    }

    /// `*STB?`: EAV if the error queue is not empty, MAV if a reply is waiting, ESB if
    /// `ESR & ESE != 0`, and MSS if any other set bit is enabled in SRE.
    pub fn stb(&self, error_queue_not_empty: bool, message_available: bool) -> u8 {
        let mut stb = 0;
        if error_queue_not_empty {
            stb |= stb::EAV;
        }
        if message_available {
            stb |= stb::MAV;
        }
        if self.esr & self.ese != 0 {
            stb |= stb::ESB;
        }
        if stb & self.sre != 0 {
            stb |= stb::MSS;
        }
        stb
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_formatting() {
        assert_eq!(
            ErrorEntry::new(ErrorCode::UndefinedHeader).to_string(),
            r#"-113,"Undefined header""#
        );
        assert_eq!(ErrorCode::NoError.to_string(), r#"0,"No error""#);
        assert_eq!(
            ErrorEntry::with_detail(ErrorCode::DataOutOfRange, "SPEED 900 MM/MIN above 500")
                .to_string(),
            r#"-222,"Data out of range;SPEED 900 MM/MIN above 500""#
        );
        assert_eq!(
            ErrorEntry::with_detail(ErrorCode::SyntaxError, r#"near "X""#).to_string(),
            r#"-102,"Syntax error;near ""X""""#
        );
    }

    #[test]
    fn code_table() {
        let table = [
            (0, "No error"),
            (-100, "Command error"),
            (-102, "Syntax error"),
            (-104, "Data type error"),
            (-108, "Parameter not allowed"),
            (-109, "Missing parameter"),
            (-113, "Undefined header"),
            (-114, "Header suffix out of range"),
            (-200, "Execution error"),
            (-221, "Settings conflict"),
            (-222, "Data out of range"),
            (-224, "Illegal parameter value"),
            (-350, "Queue overflow"),
            (-363, "Input buffer overrun"),
            (-410, "Query INTERRUPTED"),
            (-420, "Query UNTERMINATED"),
        ];
        for (code, message) in table {
            let c = ErrorCode::from_code(code).expect("known code");
            assert_eq!(c.code(), code);
            assert_eq!(c.message(), message);
        }
        assert_eq!(ErrorCode::from_code(-999), None);
        for c in ErrorCode::ALL {
            assert_eq!(ErrorCode::from_code(c.code()), Some(c));
        }
    }

    #[test]
    fn fifo_order_and_empty_reply() {
        let mut q = ErrorQueue::new();
        assert!(q.is_empty());
        q.push(ErrorCode::UndefinedHeader);
        q.push(ErrorEntry::with_detail(ErrorCode::DataOutOfRange, "SPEED"));
        q.push(ErrorCode::NoError); // not queued
        q.push(ErrorCode::QueryInterrupted);
        assert_eq!(q.len(), 3);
        assert_eq!(q.pop().code, ErrorCode::UndefinedHeader);
        assert_eq!(q.pop().to_string(), r#"-222,"Data out of range;SPEED""#);
        assert_eq!(q.pop().code, ErrorCode::QueryInterrupted);
        assert_eq!(q.pop().to_string(), r#"0,"No error""#);
        assert_eq!(q.pop().to_string(), r#"0,"No error""#);
    }

    #[test]
    fn overflow_replaces_newest_with_350() {
        let mut q = ErrorQueue::new();
        assert_eq!(q.capacity(), 16);
        for _ in 0..15 {
            q.push(ErrorCode::SyntaxError);
        }
        q.push(ErrorCode::DataOutOfRange); // 16th fits
        assert_eq!(q.len(), 16);
        q.push(ErrorCode::UndefinedHeader); // overflow
        q.push(ErrorCode::ExecutionError); // lost
        assert_eq!(q.len(), 16);
        let all: Vec<ErrorEntry> = (0..16).map(|_| q.pop()).collect();
        assert!(all[..15].iter().all(|e| e.code == ErrorCode::SyntaxError));
        assert_eq!(all[15].to_string(), r#"-350,"Queue overflow""#);
        assert_eq!(q.pop().code, ErrorCode::NoError);
    }

    #[test]
    fn clear_and_tiny_capacity() {
        let mut q = ErrorQueue::with_capacity(0);
        assert_eq!(q.capacity(), 1);
        q.push(ErrorCode::SyntaxError);
        q.push(ErrorCode::SyntaxError);
        assert_eq!(q.peek().map(|e| e.code), Some(ErrorCode::QueueOverflow));
        q.clear();
        assert!(q.is_empty());
        assert_eq!(q.pop().code, ErrorCode::NoError);
    }

    #[test]
    fn esr_bits_by_class_and_read_clears() {
        let mut s = StatusRegisters::power_on();
        assert_eq!(s.read_and_clear_esr(), esr::PON);
        assert_eq!(s.read_and_clear_esr(), 0);
        for (code, bit) in [
            (ErrorCode::UndefinedHeader, esr::CME),
            (ErrorCode::SyntaxError, esr::CME),
            (ErrorCode::DataOutOfRange, esr::EXE),
            (ErrorCode::QueueOverflow, esr::DDE),
            (ErrorCode::InputBufferOverrun, esr::DDE),
            (ErrorCode::QueryUnterminated, esr::QYE),
            (ErrorCode::NoError, 0),
        ] {
            s.record_error(code);
            assert_eq!(s.read_and_clear_esr(), bit, "{code}");
        }
        s.set_operation_complete();
        s.record_error(ErrorCode::ExecutionError);
        assert_eq!(s.esr(), esr::OPC | esr::EXE);
        s.clear();
        assert_eq!(s.esr(), 0);
    }

    #[test]
    fn stb_summary_bits() {
        let mut s = StatusRegisters::power_on();
        s.read_and_clear_esr();
        let mut q = ErrorQueue::new();
        assert_eq!(s.stb(!q.is_empty(), false), 0);
        assert_eq!(s.stb(false, true), stb::MAV);

        s.report(&mut q, ErrorCode::UndefinedHeader);
        assert_eq!(s.esr(), esr::CME);
        // ESE masks CME off: no summary yet.
        assert_eq!(s.stb(!q.is_empty(), false), stb::EAV);
        s.set_ese(esr::CME | esr::EXE);
        assert_eq!(s.stb(!q.is_empty(), false), stb::EAV | stb::ESB);
        // SRE enables MSS on ESB.
        s.set_sre(stb::ESB | stb::MSS);
        assert_eq!(s.sre(), stb::ESB);
        assert_eq!(
            s.stb(!q.is_empty(), true),
            stb::EAV | stb::MAV | stb::ESB | stb::MSS
        );
        // Reading the ESR clears the summary; the queue bit stays until the queue is read.
        s.read_and_clear_esr();
        assert_eq!(s.stb(!q.is_empty(), false), stb::EAV);
        q.pop();
        assert_eq!(s.stb(!q.is_empty(), false), 0);
    }
}
