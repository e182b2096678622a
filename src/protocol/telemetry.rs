//! The telemetry stream: a twin's samples as plain text lines, one connection per viewer.
//!
//! Telemetry is one-way: a client connects (for instance to a twin's telemetry TCP port)
//! and only reads. Nothing it sends is looked at. Every line ends with LF (no CR).
//!
//! # Line format
//!
//! The first line of every connection is the **header**, naming the twin and the columns:
//!
//! ```text
//! # <twin> telemetry: seq,time[s],<name>[<unit>],<name>[<unit>],...
//! ```
//!
//! e.g. `# loadframe telemetry: seq,time[s],force[N],position[m]`. Every further line is
//! either a **sample** or a **notice**:
//!
//! - A **sample** is `<seq>,<time>,<v1>,<v2>,...`: comma-separated, no spaces, one value per
//!   channel of the header, in header order.
//!   - `seq` is the sample's sequence number, a decimal `u64` counted by the twin. It rises
//!     by one per sample, so a gap shows samples this viewer did not get.
//!   - `time` is the simulation time of the sample [s] (not wall-clock time), written with
//!     exactly 9 decimals (nanosecond resolution), e.g. `0.012500000`.
//!   - Each value is in its channel's unit, written as Rust's shortest round-trip decimal of
//!     the `f64` (`{}`): never in exponent notation, so `1e-7` is written `0.0000001` and
//!     `2.5e6` is `2500000`. Parsing the text as an `f64` gives back the identical value.
//!     A whole number has no decimal point (`3`, `-0`). Non-finite values are written
//!     `nan`, `inf` and `-inf`.
//! - A **notice** starts with `#`. The only one at present is `# lost <n> samples`: this
//!   viewer fell behind and the `n` oldest samples queued for it were dropped (the next
//!   sample's `seq` shows where the stream resumes). A reader should skip any other line
//!   starting with `#`.
//!
//! A full stream, for a twin with one channel:
//!
//! ```text
//! # oedometer telemetry: seq,time[s],stress[Pa]
//! 0,0.000000000,0
//! 1,0.010000000,1523.75
//! # lost 12 samples
//! 14,0.140000000,20911.5
//! ```
//!
//! # Layers
//!
//! [`TelemetryFormat`] formats the header and sample lines and [`parse_sample_line`] reads
//! a sample back (sans-IO, for twins, clients and tests). The twin publishes each formatted
//! line once on a `tokio::sync::broadcast` channel; [`serve_telemetry`] writes one viewer's
//! stream from its own receiver, and [`listen_telemetry_tcp`] accepts viewers over TCP. A
//! slow viewer never slows the twin: the broadcast channel drops its oldest lines and the
//! viewer gets a `# lost` notice instead.

use std::fmt::Write as _;
use std::io;
use std::sync::Arc;

use tokio::io::{AsyncWrite, AsyncWriteExt, BufWriter};
use tokio::net::TcpListener;
use tokio::sync::broadcast::{
    self,
    error::{RecvError, TryRecvError},
};

use super::accept::{stderr_log, Acceptor, Closing};

/// The documented line format: a header line `# <twin> telemetry: seq,time[s],name[unit],...`
/// once per connection, then one line per sample: `<seq>,<time>,<v1>,<v2>,...` with time in
/// seconds of simulation time (9 decimals) and values with `{:e}`-free plain formatting via
/// Rust's shortest round-trip `{}` of f64; non-finite values as `nan`/`inf`/`-inf`. See the
/// [module docs](self) for the full format.
///
/// ```
/// use granlab::protocol::{parse_sample_line, TelemetryFormat};
///
/// let format = TelemetryFormat {
///     twin: "loadframe".to_string(),
///     channels: vec![("force".into(), "N".into()), ("position".into(), "m".into())],
/// };
/// assert_eq!(format.header(), "# loadframe telemetry: seq,time[s],force[N],position[m]");
/// let line = format.line(7, 0.0125, &[12.5, 1.0e-7]);
/// assert_eq!(line, "7,0.012500000,12.5,0.0000001");
/// assert_eq!(parse_sample_line(&line), Ok((7, 0.0125, vec![12.5, 1.0e-7])));
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TelemetryFormat {
    /// The twin's name, as in its instrument definition (first word of the header).
    pub twin: String,
    /// The channels in column order, each `(name, unit)` as written in the header
    /// (`name[unit]`). Names and units should hold no `,`, `[`, `]` or line break.
    pub channels: Vec<(String, String)>,
}

impl TelemetryFormat {
    /// The header line, without LF: `# <twin> telemetry: seq,time[s],name[unit],...`.
    pub fn header(&self) -> String {
        let mut header = format!("# {} telemetry: seq,time[s]", self.twin);
        for (name, unit) in &self.channels {
            let _ = write!(header, ",{name}[{unit}]");
        }
        header
    }

    /// One sample line, without LF: `<seq>,<time>,<v1>,<v2>,...` with `time` [s] of
    /// simulation time. The caller passes one value per channel; the values are written as
    /// given (no check against the channel count, so formatting never fails).
    pub fn line(&self, seq: u64, time: f64, values: &[f64]) -> String {
        let mut line = String::with_capacity(24 + 12 * values.len());
        let _ = write!(line, "{seq},");
        if time.is_finite() {
            let _ = write!(line, "{time:.9}");
        } else {
            write_value(&mut line, time);
        }
        for &value in values {
            line.push(',');
            write_value(&mut line, value);
        }
        line
    }

    /// Reads a header line back (with or without its LF); the inverse of
    /// [`header`](Self::header) for names and units without `,` `[` `]`.
    pub fn parse_header(line: &str) -> Result<TelemetryFormat, TelemetryParseError> {
        let bad = || TelemetryParseError::BadHeader {
            line: line.to_string(),
        };
        let rest = line.trim_end_matches(['\n', '\r']);
        let rest = rest.strip_prefix("# ").ok_or_else(bad)?;
        let (twin, columns) = rest.split_once(" telemetry: ").ok_or_else(bad)?;
        let columns = columns.strip_prefix("seq,time[s]").ok_or_else(bad)?;
        let mut channels = Vec::new();
        if !columns.is_empty() {
            let columns = columns.strip_prefix(',').ok_or_else(bad)?;
            for column in columns.split(',') {
                let (name, unit) = column
                    .strip_suffix(']')
                    .and_then(|c| c.split_once('['))
                    .ok_or_else(bad)?;
                channels.push((name.to_string(), unit.to_string()));
            }
        }
        Ok(TelemetryFormat {
            twin: twin.to_string(),
            channels,
        })
    }
}

/// Writes one value as the format prescribes: shortest round-trip `{}`, or `nan`/`inf`/`-inf`.
fn write_value(out: &mut String, value: f64) {
    if value.is_nan() {
        out.push_str("nan");
    } else if value.is_infinite() {
        out.push_str(if value > 0.0 { "inf" } else { "-inf" });
    } else {
        let _ = write!(out, "{value}");
    }
}

/// The notice written when a viewer lagged and `lost` samples were dropped for it, without
/// LF: `# lost <n> samples`.
pub fn lost_notice(lost: u64) -> String {
    format!("# lost {lost} samples")
}

/// Reads a `# lost <n> samples` notice back: `Some(n)`, or `None` for any other line.
pub fn parse_lost_notice(line: &str) -> Option<u64> {
    line.trim_end_matches(['\n', '\r'])
        .strip_prefix("# lost ")?
        .strip_suffix(" samples")?
        .parse()
        .ok()
}

/// Why a telemetry line could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TelemetryParseError {
    /// The line starts with `#`: the header or a notice, not a sample.
    #[error("not a sample but a header or notice: {line:?}")]
    NotASample {
        /// The line as given.
        line: String,
    },
    /// The line has fewer than the two leading fields `seq,time`.
    #[error("sample line has no {field} field: {line:?}")]
    MissingField {
        /// The missing field: `"seq"` or `"time"`.
        field: &'static str,
        /// The line as given.
        line: String,
    },
    /// The sequence number is not a decimal `u64`.
    #[error("bad sequence number {text:?}")]
    BadSeq {
        /// The field's text.
        text: String,
    },
    /// The time is not a number.
    #[error("bad time {text:?}")]
    BadTime {
        /// The field's text.
        text: String,
    },
    /// A channel value is not a number.
    #[error("bad value {text:?} in channel column {index}")]
    BadValue {
        /// Zero-based index of the channel (0 is the first column after `time`).
        index: usize,
        /// The field's text.
        text: String,
    },
    /// The line is not a header of the documented form.
    #[error("not a telemetry header: {line:?}")]
    BadHeader {
        /// The line as given.
        line: String,
    },
}

/// A parsed sample line (for clients and tests): inverse of [`TelemetryFormat::line`].
/// Returns `(seq, time [s], values)`; a trailing LF or CRLF is ignored. The values come back
/// bit for bit (NaN as a NaN); the time to the 9 decimals it was written with.
pub fn parse_sample_line(line: &str) -> Result<(u64, f64, Vec<f64>), TelemetryParseError> {
    let text = line.strip_suffix('\n').unwrap_or(line);
    let text = text.strip_suffix('\r').unwrap_or(text);
    if text.starts_with('#') {
        return Err(TelemetryParseError::NotASample {
            line: line.to_string(),
        });
    }
    let mut fields = text.split(',');
    let seq = match fields.next() {
        Some(s) if !s.is_empty() => s,
        _ => {
            return Err(TelemetryParseError::MissingField {
                field: "seq",
                line: line.to_string(),
            })
        }
    };
    let seq: u64 = seq.parse().map_err(|_| TelemetryParseError::BadSeq {
        text: seq.to_string(),
    })?;
    let time = fields
        .next()
        .ok_or_else(|| TelemetryParseError::MissingField {
            field: "time",
            line: line.to_string(),
        })?;
    let time = parse_value(time).ok_or_else(|| TelemetryParseError::BadTime {
        text: time.to_string(),
    })?;
    let values = fields
        .enumerate()
        .map(|(index, text)| {
            parse_value(text).ok_or_else(|| TelemetryParseError::BadValue {
                index,
                text: text.to_string(),
            })
        })
        .collect::<Result<Vec<f64>, _>>()?;
    Ok((seq, time, values))
}

/// Reads one number as written by [`write_value`]: a plain decimal, `nan`, `inf` or `-inf`.
/// Rust's `f64` parser would also take `NaN`, `infinity` or exponents; those are accepted
/// too (being lenient costs nothing and a hand-written line still reads).
fn parse_value(text: &str) -> Option<f64> {
    text.parse().ok()
}

/// Writes one viewer's telemetry stream to `io`: `header` (without LF, as
/// [`TelemetryFormat::header`] gives it) and LF, then every line received on `rx` followed by
/// LF, until the sender side is closed (then `Ok`) or the peer hangs up.
///
/// When the viewer falls behind and the broadcast channel drops lines for it, a
/// [`lost_notice`] (`# lost <n> samples`) takes their place and the stream carries on.
/// Lines are flushed as soon as no further line is ready, so a burst is written in one go.
/// A hang-up (broken pipe, reset or aborted connection) is noticed at the next write and ends
/// the stream with `Ok`; any other write error is returned.
pub async fn serve_telemetry<T: AsyncWrite + Unpin>(
    io: T,
    header: String,
    rx: broadcast::Receiver<Arc<str>>,
) -> io::Result<()> {
    match write_stream(BufWriter::new(io), &header, rx).await {
        Err(e) if is_hang_up(&e) => Ok(()),
        other => other,
    }
}

/// What the broadcast channel gave a viewer next.
enum Next {
    /// A formatted line, without LF.
    Line(Arc<str>),
    /// The viewer lagged: this many lines were dropped for it.
    Lost(u64),
    /// Every sender is gone: the stream is over.
    Closed,
}

/// The body of [`serve_telemetry`], with every write error returned as is.
async fn write_stream<T: AsyncWrite + Unpin>(
    mut out: BufWriter<T>,
    header: &str,
    mut rx: broadcast::Receiver<Arc<str>>,
) -> io::Result<()> {
    out.write_all(header.as_bytes()).await?;
    out.write_all(b"\n").await?;
    out.flush().await?;
    loop {
        let mut next = match rx.recv().await {
            Ok(line) => Next::Line(line),
            Err(RecvError::Lagged(lost)) => Next::Lost(lost),
            Err(RecvError::Closed) => Next::Closed,
        };
        // Write this line and every one already waiting, then flush once.
        loop {
            match next {
                Next::Line(line) => out.write_all(line.as_bytes()).await?,
                Next::Lost(lost) => out.write_all(lost_notice(lost).as_bytes()).await?,
                Next::Closed => {
                    out.flush().await?;
                    return Ok(());
                }
            }
            out.write_all(b"\n").await?;
            next = match rx.try_recv() {
                Ok(line) => Next::Line(line),
                Err(TryRecvError::Lagged(lost)) => Next::Lost(lost),
                Err(TryRecvError::Closed) => Next::Closed,
                Err(TryRecvError::Empty) => break,
            };
        }
        out.flush().await?;
    }
}

/// Whether a write error means the viewer went away (a normal end for a telemetry stream).
fn is_hang_up(error: &io::Error) -> bool {
    matches!(
        error.kind(),
        io::ErrorKind::BrokenPipe
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
    )
}

/// Accepts telemetry viewers over TCP until the twin stops publishing: each connection gets
/// `TCP_NODELAY`, its own receiver subscribed from `tx` at accept time (it sees samples
/// published from then on) and its own [`serve_telemetry`] task.
///
/// The listener keeps only a weak handle on `tx`, so it does not keep the channel open: when
/// every other `Sender` is dropped the open streams end, and the listener returns `Ok` at the
/// next accept (pass a clone and keep the twin's sender elsewhere; passing the only sender
/// makes it return at once). An accept that fails (out of file descriptors) is reported to
/// stderr and retried ([`Acceptor`]): the port never closes by itself while the twin
/// publishes. Same as [`serve_viewers`] with an acceptor named after the address. Must run
/// inside a tokio runtime (it calls `tokio::spawn`).
pub async fn listen_telemetry_tcp(
    listener: TcpListener,
    header: String,
    tx: broadcast::Sender<Arc<str>>,
) -> io::Result<()> {
    let name = match listener.local_addr() {
        Ok(addr) => format!("telemetry port {addr}"),
        Err(_) => "telemetry port".to_string(),
    };
    serve_viewers(Acceptor::new(listener, name, stderr_log()), header, tx).await;
    Ok(())
}

/// Serves every viewer `acceptor` takes (see [`listen_telemetry_tcp`]) until the twin stops
/// publishing.
pub async fn serve_viewers(
    mut acceptor: Acceptor,
    header: String,
    tx: broadcast::Sender<Arc<str>>,
) {
    let weak = tx.downgrade();
    drop(tx);
    let health = acceptor.health();
    loop {
        if weak.strong_count() == 0 {
            return;
        }
        let stream = acceptor.accept().await;
        let Some(tx) = weak.upgrade() else {
            return;
        };
        let rx = tx.subscribe();
        drop(tx);
        let header = header.clone();
        let closing = Closing(health.clone());
        tokio::spawn(async move {
            let _closing = closing;
            let _ = serve_telemetry(stream, header, rx).await;
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::AsyncReadExt;

    fn format() -> TelemetryFormat {
        TelemetryFormat {
            twin: "shear-box".to_string(),
            channels: vec![
                ("force".to_string(), "N".to_string()),
                ("displacement".to_string(), "m".to_string()),
            ],
        }
    }

    #[test]
    fn header_names_twin_and_columns() {
        assert_eq!(
            format().header(),
            "# shear-box telemetry: seq,time[s],force[N],displacement[m]"
        );
        let bare = TelemetryFormat {
            twin: "clock".to_string(),
            channels: vec![],
        };
        assert_eq!(bare.header(), "# clock telemetry: seq,time[s]");
        assert_eq!(TelemetryFormat::parse_header(&bare.header()), Ok(bare));
        assert_eq!(
            TelemetryFormat::parse_header(&format().header()),
            Ok(format())
        );
    }

    #[test]
    fn values_never_use_exponents() {
        let line = format().line(0, 0.0, &[1.0e-7, 2.5e21]);
        assert_eq!(line, "0,0.000000000,0.0000001,2500000000000000000000");
        let line = format().line(3, 1.5, &[-0.0, 0.1 + 0.2]);
        assert_eq!(line, "3,1.500000000,-0,0.30000000000000004");
    }

    #[test]
    fn non_finite_values() {
        let line = format().line(u64::MAX, f64::NAN, &[f64::INFINITY, f64::NEG_INFINITY]);
        assert_eq!(line, "18446744073709551615,nan,inf,-inf");
        let (seq, time, values) = parse_sample_line(&line).unwrap();
        assert_eq!(seq, u64::MAX);
        assert!(time.is_nan());
        assert_eq!(values, vec![f64::INFINITY, f64::NEG_INFINITY]);
        let (_, _, values) = parse_sample_line("1,0.000000000,nan").unwrap();
        assert!(values[0].is_nan());
    }

    #[test]
    fn time_has_nine_decimals() {
        assert_eq!(format().line(1, 12.0, &[]), "1,12.000000000");
        assert_eq!(format().line(1, 1.0e-10, &[]), "1,0.000000000");
        assert_eq!(format().line(1, 0.0123456789, &[]), "1,0.012345679");
    }

    #[test]
    fn parse_errors() {
        use TelemetryParseError as E;
        let header = format().header();
        assert!(matches!(
            parse_sample_line(&header),
            Err(E::NotASample { .. })
        ));
        assert!(matches!(
            parse_sample_line("# lost 3 samples"),
            Err(E::NotASample { .. })
        ));
        assert!(matches!(
            parse_sample_line(""),
            Err(E::MissingField { field: "seq", .. })
        ));
        assert!(matches!(
            parse_sample_line("12"),
            Err(E::MissingField { field: "time", .. })
        ));
        assert_eq!(
            parse_sample_line("-1,0.0"),
            Err(E::BadSeq {
                text: "-1".to_string()
            })
        );
        assert_eq!(
            parse_sample_line("1,soon"),
            Err(E::BadTime {
                text: "soon".to_string()
            })
        );
        assert_eq!(
            parse_sample_line("1,0.5,2,,3"),
            Err(E::BadValue {
                index: 1,
                text: String::new()
            })
        );
        assert_eq!(
            parse_sample_line("1,0.5,2 ").unwrap_err().to_string(),
            "bad value \"2 \" in channel column 0"
        );
        assert!(matches!(
            TelemetryFormat::parse_header("# x telemetry: seq,force[N]"),
            Err(E::BadHeader { .. })
        ));
        assert!(matches!(
            TelemetryFormat::parse_header("# x telemetry: seq,time[s],force"),
            Err(E::BadHeader { .. })
        ));
    }

    #[test]
    fn sample_line_with_terminator_parses() {
        assert_eq!(
            parse_sample_line("4,0.250000000,1.5\r\n"),
            Ok((4, 0.25, vec![1.5]))
        );
    }

    #[test]
    fn lost_notice_round_trips() {
        assert_eq!(lost_notice(6), "# lost 6 samples");
        assert_eq!(parse_lost_notice("# lost 6 samples\n"), Some(6));
        assert_eq!(parse_lost_notice("# lost many samples"), None);
        assert_eq!(parse_lost_notice("1,0.000000000"), None);
    }

    #[tokio::test]
    async fn stream_ends_when_the_sender_closes() {
        let (tx, rx) = broadcast::channel::<Arc<str>>(8);
        let (mut viewer, io) = tokio::io::duplex(256);
        let served = tokio::spawn(serve_telemetry(io, "# t telemetry: seq,time[s]".into(), rx));
        tx.send(Arc::from("0,0.000000000")).unwrap();
        tx.send(Arc::from("1,0.001000000")).unwrap();
        drop(tx);
        let mut text = String::new();
        viewer.read_to_string(&mut text).await.unwrap();
        assert_eq!(
            text,
            "# t telemetry: seq,time[s]\n0,0.000000000\n1,0.001000000\n"
        );
        served.await.unwrap().unwrap();
    }

    #[tokio::test]
    async fn viewer_hang_up_ends_the_stream_cleanly() {
        let (tx, rx) = broadcast::channel::<Arc<str>>(8);
        let (viewer, io) = tokio::io::duplex(256);
        drop(viewer);
        let served = tokio::spawn(serve_telemetry(io, "# t telemetry: seq,time[s]".into(), rx));
        // The hang-up is noticed at the first write; the stream ends with Ok, not an error.
        served.await.unwrap().unwrap();
        assert_eq!(tx.receiver_count(), 0, "the receiver went with the stream");
    }

    mod props {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #[test]
            fn parse_sample_line_round_trips_line(
                seq in any::<u64>(),
                time in prop_oneof![0.0f64..1.0e6, any::<f64>()],
                values in prop::collection::vec(any::<f64>(), 0..8),
            ) {
                let format = TelemetryFormat {
                    twin: "twin".to_string(),
                    channels: vec![("v".to_string(), "1".to_string()); values.len()],
                };
                let line = format.line(seq, time, &values);
                prop_assert!(!line.contains(['e', 'E', ' ', '\n']), "{}", line);
                let (seq2, time2, values2) = parse_sample_line(&line).unwrap();
                prop_assert_eq!(seq2, seq);
                if time.is_finite() {
                    // Exactly what the 9-decimal text says, within half a nanosecond.
                    prop_assert_eq!(format!("{time2:.9}"), format!("{time:.9}"));
                    prop_assert!((time2 - time).abs() <= 0.5e-9 + time.abs() * 1.0e-15);
                } else {
                    prop_assert_eq!(time2.is_nan(), time.is_nan());
                    if !time.is_nan() {
                        prop_assert_eq!(time2, time);
                    }
                }
                prop_assert_eq!(values2.len(), values.len());
                for (a, b) in values.iter().zip(&values2) {
                    if a.is_nan() {
                        prop_assert!(b.is_nan());
                    } else {
                        prop_assert_eq!(a.to_bits(), b.to_bits());
                    }
                }
            }
        }
    }
}
