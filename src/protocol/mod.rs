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
//! - **Codec.** The framer behind tokio-util's `Decoder`/`Encoder`: framing errors are items,
//!   not I/O errors; a partial line at end of stream is dropped ([`codec`]).
//! - **Server.** Carries lines between one connection and a device loop, strictly in order,
//!   one reply per query; several TCP clients share one device ([`server`]).
//! - **Listeners.** An accept that fails (out of file descriptors) is reported and retried
//!   with a back-off; a port never closes by itself ([`accept`]).
//! - **Client.** Sends lines and reads query replies over any transport, with an optional
//!   timeout ([`client`]).
//! - **Telemetry.** One header line, then `<seq>,<time>,<v1>,...` sample lines and
//!   `# lost <n> samples` notices; the formatting and the writer ([`telemetry`]).
//! - **Serial link.** A duplex pipe that delivers bytes at a baud rate and after a latency,
//!   on tokio time ([`link`]).
//!
//! The framer, parser and error queue are sans-IO (no tokio, no sockets); the codec, server,
//! client, telemetry writer and serial link are the thin async shells around them, generic
//! over any `AsyncRead + AsyncWrite` (a duplex "serial" link, TCP).

pub mod accept;
pub mod client;
pub mod codec;
pub mod error_queue;
pub mod framer;
pub mod link;
pub mod scpi;
pub mod server;
pub mod telemetry;

pub use accept::{Acceptor, PortHealth, PortLog};
pub use client::{ClientError, ScpiClient};
pub use codec::ScpiLineCodec;
pub use error_queue::{
    esr, stb, ErrorCode, ErrorEntry, ErrorQueue, StatusRegisters, DEFAULT_ERROR_QUEUE_CAPACITY,
};
pub use framer::{FrameError, LineFramer, DEFAULT_MAX_LINE_LENGTH};
pub use link::{serial_link, LinkParams, SerialEnd};
pub use scpi::{
    parse, parse_number, parse_program_message, CommonCommand, Header, HeaderMatch, HeaderPattern,
    HeaderTable, Parameter, PatternError, ProgramUnit, ScpiError,
};
pub use server::{
    listen_tcp, serve_accepted, serve_connection, ClientId, ConnectionWatch, DeviceHandle,
    DeviceRequest, ServeError, DEVICE_CLEAR,
};
pub use telemetry::{
    listen_telemetry_tcp, lost_notice, parse_lost_notice, parse_sample_line, serve_telemetry,
    serve_viewers, TelemetryFormat, TelemetryParseError,
};
