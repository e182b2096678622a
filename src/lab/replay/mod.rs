//! Replaying a recording: its telemetry and replies re-served on the twins' TCP interfaces
//! at the recorded timing, or faster or slower, from an offset, filtered by topic.
//!
//! A [`Replay`] opens a recording ([`crate::record`]) and puts every instrument it holds on
//! a command port and a telemetry port, as `granlab serve` does for the live twins
//! ([`Replay::listen`], the same [`Endpoint`](super::server::Endpoint)s). Nothing is
//! simulated: what the ports say comes from the file.
//!
//! # The replay clock
//!
//! A replay runs a clock of recorded simulation time ([`ReplayClock`]). It stands at the
//! start time (default: the recording's first message) until [`Replay::run`], then advances
//! `rate` recorded seconds per wall second: recorded instant `t` is reached `(t - start) /
//! rate` after the replay began. It stops at the recording's end (its last message on any
//! topic, so a replay lasts as long as the run it recorded) or, when looping, starts over
//! at the start time, until the future is dropped (Ctrl-C).
//!
//! # Telemetry ports
//!
//! Each connection gets the live format ([`crate::protocol::telemetry`]): the header
//! `# <instrument> telemetry: seq,time[s],<channel>[<unit>],...`, with the units of the
//! recording's `unit.<field>` channel metadata and the channels in the order of the
//! instrument's definition attached to the recording (`instruments/<twin>.toml`; in
//! alphabetical order when there is none), then each recorded sample from the start time on,
//! written when the clock reaches its log time. `seq` and `time` are as recorded and each
//! value comes back bit for bit; a value recorded as `null` (it was not finite) is written
//! `nan`. As live, a viewer sees the samples from the moment it connects, a viewer that
//! falls behind gets `# lost <n> samples`, and the stream ends (EOF) when the replay does.
//! When looping, every pass writes the samples again with their recorded `seq`, so `seq`
//! goes back at the start of a pass.
//!
//! # Command ports
//!
//! SCPI lines, LF-terminated, as the twins take them ([`crate::protocol::server`]): a client
//! such as PyVISA (`TCPIP::host::port::SOCKET`) can sit on the port. A replay cannot execute
//! a command, so it answers from the recorded exchanges (`/<i>/command` joined with
//! `/<i>/reply` by request number), as if querying the instrument at the moment the clock
//! shows ([`Answers`]):
//!
//! - **Recorded lines.** A line is answered with the recorded reply to the most recent
//!   identical line the recorded instrument took up at or before the clock: the same reply
//!   text, or nothing for a recorded command without reply. Lines are compared by
//!   [`line_key`]: headers in any case, compound headers resolved, long and short forms
//!   alike (with the attached definition), parameter tokens in any case and spacing. A whole
//!   line is one entry: `A?;B?` matches only a recorded `A?;B?`.
//! - **Recorded timing.** If the recorded instrument answered that line later than the
//!   clock shows now (a `*OPC?` waiting for a move that is still running in the recording),
//!   the reply is held until the clock gets there, as the live twin would hold it; other
//!   clients' lines are not held up meanwhile.
//! - **Anything else** (a line never recorded, or recorded only after the clock) gets no
//!   reply and queues `-200,"Execution error;replay: <line> not in the recording before t =
//!   <clock> s"` in the replay's error queue. Without the instrument's reply topic (see
//!   `topics`) every line but the four below queues `-200,"...;replay: <line>: /<i>/reply is
//!   not replayed"`.
//! - **Always answered by the replay itself**, on a line of their own: `*IDN?` (the identity
//!   in the attached definition, else the first recorded `*IDN?` reply, else
//!   `granlab,REPLAY,0,<version>`), `SYSTem:ERRor[:NEXT]?` and `SYSTem:ERRor:COUNt?` (the
//!   replay's error queue: the recorded session's own errors are in its recorded
//!   `SYST:ERR?` replies, not here) and `*CLS` (clears it).
//!
//! Several clients may connect to one instrument; they share its error queue, as on a live
//! twin. Why this semantics rather than replaying the recorded client's lines: a client of
//! the replay runs on its own schedule, not the recorded one, so a reply can only depend on
//! the clock and the line; "the last recorded answer to this question" is what a client
//! polling a running instrument would have been told at that moment.
//!
//! # Topics
//!
//! By default every `/<i>/telemetry` and `/<i>/reply` topic is re-served. A list of topics
//! picks some of them; an instrument none of whose topics is listed is not served at all,
//! one with only its telemetry listed answers only the replay's own commands, one with only
//! its replies listed streams only the header. Other topics (`/log`, `/dem/*`, events,
//! rates) are not replayed.
//!
//! ```no_run
//! use granlab::lab::replay::{Replay, ReplayOptions};
//!
//! # #[tokio::main(flavor = "current_thread")]
//! # async fn main() -> Result<(), granlab::lab::replay::ReplayError> {
//! let options = ReplayOptions {
//!     rate: 10.0,
//!     start: Some(2.0),
//!     ..ReplayOptions::default()
//! };
//! let mut replay = Replay::open("run.mcap", &options)?;
//! let any = "127.0.0.1:0".parse().unwrap();
//! for name in ["instron", "shaker", "clamshell"] {
//!     let e = replay.listen(name, any, any).await?;
//!     println!("{} replaying on {} (telemetry on {})", e.name, e.command, e.telemetry);
//! }
//! let summary = replay.run().await?;
//! println!("{} samples", summary.samples);
//! # Ok(())
//! # }
//! ```

pub mod answers;
pub mod clock;
pub mod error;
pub mod plan;
mod samples;
pub mod session;

#[cfg(test)]
mod tests;

pub use answers::{line_key, Answer, Answers};
pub use clock::ReplayClock;
pub use error::ReplayError;
pub use plan::ReplayOptions;
pub use session::{Replay, ReplaySummary};
