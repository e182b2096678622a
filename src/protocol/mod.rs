//! The instrument command protocol, sans-IO: bytes in, program units and replies out.
//!
//! Wire format (SCPI / IEEE 488.2 style, SPEC §3):
//!
//! - **Lines.** 7-bit ASCII, terminated by LF; a CR before the LF is stripped; empty lines are
//!   ignored; a line longer than the maximum (default 1024 bytes) is refused with
//!   `-363,"Input buffer overrun"` and the link carries on at the next LF ([`framer`]).
//! - **Program messages.** One line holds program units separated by `;`. Each unit is a
//!   header (`SOURce:FREQuency`, short form `SOUR:FREQ`, any case; `*IDN` for common
//!   commands), a `?` if it is a query, then optional comma-separated parameters: numbers
//!   with explicit units (`5 MM/MIN`), keywords, quoted strings ([`scpi`]).
//! - **Replies.** Only queries reply, one line each. A command that cannot be obeyed
//!   produces no reply: it queues an error read with `SYSTem:ERRor[:NEXT]?` as
//!   `-113,"Undefined header"` ... `0,"No error"`, and sets the matching Standard Event
//!   Status bit ([`error_queue`]).
//!
//! No tokio and no sockets here: codecs and servers wrap these types.

pub mod error_queue;
pub mod framer;
pub mod scpi;

pub use error_queue::{
    esr, stb, ErrorCode, ErrorEntry, ErrorQueue, StatusRegisters, DEFAULT_ERROR_QUEUE_CAPACITY,
};
pub use framer::{FrameError, LineFramer, DEFAULT_MAX_LINE_LENGTH};
pub use scpi::{
    parse, parse_number, parse_program_message, CommonCommand, Header, HeaderMatch, HeaderPattern,
    HeaderTable, Parameter, PatternError, ProgramUnit, ScpiError,
};
