//! Line framing: a byte stream cut into LF-terminated ASCII lines.
//!
//! The framer is sans-IO: bytes go in with [`LineFramer::push`] as they arrive from any
//! transport (a duplex "serial" link, a TCP socket, a test vector fed one byte at a time),
//! and complete lines come out of [`LineFramer::next_line`]. A partial line is "need more
//! bytes" (`None`), never an error.
//!
//! Two things are errors, each reported once and confined to the offending line, so the
//! link stays usable afterwards (as an instrument's input buffer would recover after
//! `-363,"Input buffer overrun"`):
//!
//! - a line longer than the maximum: one [`FrameError::TooLong`], then every byte up to and
//!   including the next LF is discarded without being buffered;
//! - a line with a byte outside 7-bit ASCII: [`FrameError::NotAscii`].
//!
//! Empty lines (a bare LF or CRLF) are ignored: clients often send a stray terminator, and a
//! real instrument treats an empty program message as nothing to do.

use super::error_queue::ErrorCode;

/// Default maximum line length [bytes, excluding the CR/LF terminator] (default: 1024).
pub const DEFAULT_MAX_LINE_LENGTH: usize = 1024;

/// Why a line could not be delivered. The framer has already recovered when it returns one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The line grew past the maximum length; its remaining bytes up to the next LF are
    /// discarded.
    #[error("line too long: more than {max} bytes ({length_so_far} seen when refused)")]
    TooLong {
        /// Bytes of the line counted when it was refused [bytes]: the point where it passed
        /// the maximum (`max + 1`, or `max + 2` past a CR), whatever the chunking, so the
        /// error is deterministic.
        length_so_far: usize,
        /// The framer's maximum line length [bytes].
        max: usize,
    },
    /// The line holds a byte that is not 7-bit ASCII (e.g. UTF-8 or line noise).
    #[error("non-ASCII byte at position {position} of the line")]
    NotAscii {
        /// Zero-based byte offset of the first offending byte within the line.
        position: usize,
    },
}

impl FrameError {
    /// The SCPI error code an instrument queues for this framing error:
    /// `-363` (input buffer overrun) for an over-long line, `-102` (syntax error) for a
    /// non-ASCII byte.
    pub fn scpi_code(&self) -> ErrorCode {
        match self {
            FrameError::TooLong { .. } => ErrorCode::InputBufferOverrun,
            FrameError::NotAscii { .. } => ErrorCode::SyntaxError,
        }
    }
}

/// Cuts a byte stream into LF-terminated lines, with a trailing CR stripped.
///
/// ```
/// use granlab::protocol::LineFramer;
///
/// let mut framer = LineFramer::new();
/// framer.push(b"*IDN?\r\nSYST:ER");
/// assert_eq!(framer.next_line(), Some(Ok("*IDN?".to_string())));
/// assert_eq!(framer.next_line(), None); // "SYST:ER" is a partial line: need more bytes
/// framer.push(b"R?\n");
/// assert_eq!(framer.next_line(), Some(Ok("SYST:ERR?".to_string())));
/// ```
#[derive(Debug, Clone)]
pub struct LineFramer {
    /// Bytes received but not yet delivered as lines.
    buffer: Vec<u8>,
    /// Prefix of `buffer` already known to hold no LF (saves rescanning on byte-wise input).
    scanned: usize,
    /// Maximum line length [bytes, excluding terminator].
    max_line_length: usize,
    /// True while dropping the rest of an over-long line, up to the next LF.
    discarding: bool,
}

impl Default for LineFramer {
    fn default() -> Self {
        Self::new()
    }
}

impl LineFramer {
    /// A framer with the default maximum line length ([`DEFAULT_MAX_LINE_LENGTH`]).
    pub fn new() -> Self {
        Self::with_max_line_length(DEFAULT_MAX_LINE_LENGTH)
    }

    /// A framer that refuses lines longer than `max_line_length` bytes (terminator excluded).
    pub fn with_max_line_length(max_line_length: usize) -> Self {
        Self {
            buffer: Vec::new(),
            scanned: 0,
            max_line_length,
            discarding: false,
        }
    }

    /// Maximum line length [bytes, excluding the CR/LF terminator].
    pub fn max_line_length(&self) -> usize {
        self.max_line_length
    }

    /// Bytes held that do not yet form a complete line [bytes].
    pub fn buffered_len(&self) -> usize {
        self.buffer.len()
    }

    /// Appends received bytes. Call [`next_line`](Self::next_line) until it returns `None`
    /// after each push; while an over-long line is being discarded its bytes are dropped
    /// here and never buffered.
    pub fn push(&mut self, bytes: &[u8]) {
        let mut bytes = bytes;
        if self.discarding && self.buffer.is_empty() {
            match bytes.iter().position(|&b| b == b'\n') {
                Some(lf) => {
                    self.discarding = false;
                    bytes = &bytes[lf + 1..];
                }
                None => return,
            }
        }
        self.buffer.extend_from_slice(bytes);
    }

    /// The next complete line, `None` if more bytes are needed, or the error for one bad
    /// line. Never panics.
    pub fn next_line(&mut self) -> Option<Result<String, FrameError>> {
        loop {
            if self.discarding {
                match self.buffer.iter().position(|&b| b == b'\n') {
                    Some(lf) => {
                        self.buffer.drain(..=lf);
                        self.scanned = 0;
                        self.discarding = false;
                    }
                    None => {
                        self.buffer.clear();
                        self.scanned = 0;
                        return None;
                    }
                }
            }

            let Some(offset) = self.buffer[self.scanned..].iter().position(|&b| b == b'\n') else {
                self.scanned = self.buffer.len();
                return self.check_partial_length();
            };
            let lf = self.scanned + offset;
            let mut line: Vec<u8> = self.buffer.drain(..=lf).collect();
            self.scanned = 0;
            line.pop(); // the LF
            if let Some(length_so_far) = first_overflow(&line, self.max_line_length) {
                return Some(Err(FrameError::TooLong {
                    length_so_far,
                    max: self.max_line_length,
                }));
            }
            if line.last() == Some(&b'\r') {
                line.pop();
            }
            if line.is_empty() {
                continue;
            }
            if let Some(position) = line.iter().position(|b| !b.is_ascii()) {
                return Some(Err(FrameError::NotAscii { position }));
            }
            // All bytes are ASCII, hence valid UTF-8.
            return Some(Ok(String::from_utf8_lossy(&line).into_owned()));
        }
    }

    /// Refuses a partial line that can no longer fit. A partial line of exactly `max + 1`
    /// bytes ending in CR may still be a maximal line awaiting its LF.
    fn check_partial_length(&mut self) -> Option<Result<String, FrameError>> {
        let max = self.max_line_length;
        let length_so_far = first_overflow(&self.buffer, max)?;
        self.buffer.clear();
        self.scanned = 0;
        self.discarding = true;
        Some(Err(FrameError::TooLong { length_so_far, max }))
    }
}

/// The length of the shortest prefix of `raw` (a line's bytes before its LF) at which the
/// line is known to be too long, or `None` if it still fits. A prefix of `max + 1` bytes
/// ending in CR may still be a maximal line whose CR will be stripped, so it is not yet
/// refused. Reporting this point rather than the whole length keeps
/// [`FrameError::TooLong`] independent of how the bytes were chunked.
fn first_overflow(raw: &[u8], max: usize) -> Option<usize> {
    match raw.get(max) {
        None => None,
        Some(b'\r') if raw.len() == max + 1 => None,
        Some(b'\r') => Some(max + 2),
        Some(_) => Some(max + 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drain(framer: &mut LineFramer) -> Vec<Result<String, FrameError>> {
        std::iter::from_fn(|| framer.next_line()).collect()
    }

    fn ok(s: &str) -> Result<String, FrameError> {
        Ok(s.to_string())
    }

    #[test]
    fn line_fed_one_byte_at_a_time() {
        let mut framer = LineFramer::new();
        let mut lines = Vec::new();
        for &b in b"*IDN?\nSYST:ERR?\r\n" {
            framer.push(&[b]);
            lines.extend(drain(&mut framer));
        }
        assert_eq!(lines, vec![ok("*IDN?"), ok("SYST:ERR?")]);
        assert_eq!(framer.buffered_len(), 0);
    }

    #[test]
    fn several_lines_in_one_push() {
        let mut framer = LineFramer::new();
        framer.push(b"*RST\n*CLS\nMEAS:VOLT?\npartial");
        assert_eq!(
            drain(&mut framer),
            vec![ok("*RST"), ok("*CLS"), ok("MEAS:VOLT?")]
        );
        assert_eq!(framer.buffered_len(), 7);
    }

    #[test]
    fn crlf_and_lone_cr() {
        let mut framer = LineFramer::new();
        framer.push(b"A\r\nB\r\r\nC\rD\n");
        // Only one trailing CR is stripped; an inner CR is kept.
        assert_eq!(drain(&mut framer), vec![ok("A"), ok("B\r"), ok("C\rD")]);
    }

    #[test]
    fn partial_line_is_not_an_error() {
        let mut framer = LineFramer::new();
        framer.push(b"SOUR:FREQ 20 HZ");
        assert_eq!(framer.next_line(), None);
        assert_eq!(framer.next_line(), None);
    }

    #[test]
    fn empty_lines_are_ignored() {
        let mut framer = LineFramer::new();
        framer.push(b"\n\r\n\nX\n\n");
        assert_eq!(drain(&mut framer), vec![ok("X")]);
    }

    #[test]
    fn over_long_line_then_good_line() {
        let mut framer = LineFramer::with_max_line_length(8);
        framer.push(b"0123456789ABCDEF\n*IDN?\n");
        assert_eq!(
            drain(&mut framer),
            vec![
                Err(FrameError::TooLong {
                    length_so_far: 9,
                    max: 8
                }),
                ok("*IDN?")
            ]
        );
    }

    #[test]
    fn over_long_partial_line_reported_once_and_discarded() {
        let mut framer = LineFramer::with_max_line_length(4);
        framer.push(b"0123456");
        assert_eq!(
            drain(&mut framer),
            vec![Err(FrameError::TooLong {
                length_so_far: 5,
                max: 4
            })]
        );
        // The rest of the long line arrives in pieces; it is dropped, not buffered.
        framer.push(b"789");
        assert_eq!(drain(&mut framer), vec![]);
        assert_eq!(framer.buffered_len(), 0);
        framer.push(b"ABC\nOK\n");
        assert_eq!(drain(&mut framer), vec![ok("OK")]);
    }

    #[test]
    fn over_long_line_fed_one_byte_at_a_time() {
        let mut framer = LineFramer::with_max_line_length(4);
        let mut out = Vec::new();
        for &b in b"0123456789\nABCD\r\n" {
            framer.push(&[b]);
            out.extend(drain(&mut framer));
        }
        assert_eq!(
            out,
            vec![
                Err(FrameError::TooLong {
                    length_so_far: 5,
                    max: 4
                }),
                ok("ABCD")
            ]
        );
    }

    #[test]
    fn line_of_exactly_max_length_with_crlf_is_accepted() {
        let mut framer = LineFramer::with_max_line_length(4);
        for &b in b"ABCD\r\n" {
            framer.push(&[b]);
            if let Some(Err(e)) = framer.next_line() {
                panic!("unexpected {e}");
            }
        }
        framer.push(b"ABCD\r\n");
        assert_eq!(drain(&mut framer), vec![ok("ABCD")]);
    }

    #[test]
    fn non_ascii_line_is_refused_alone() {
        let mut framer = LineFramer::new();
        framer.push("SPEED 5 µm\n".as_bytes());
        framer.push(b"\xff\xfe\n*IDN?\n");
        assert_eq!(
            drain(&mut framer),
            vec![
                Err(FrameError::NotAscii { position: 8 }),
                Err(FrameError::NotAscii { position: 0 }),
                ok("*IDN?")
            ]
        );
    }

    #[test]
    fn error_codes() {
        assert_eq!(
            FrameError::TooLong {
                length_so_far: 2,
                max: 1
            }
            .scpi_code()
            .code(),
            -363
        );
        assert_eq!(
            FrameError::NotAscii { position: 0 }.scpi_code().code(),
            -102
        );
    }

    #[test]
    fn zero_max_length_refuses_everything_but_recovers() {
        let mut framer = LineFramer::with_max_line_length(0);
        framer.push(b"\nA\n");
        assert_eq!(
            drain(&mut framer),
            vec![Err(FrameError::TooLong {
                length_so_far: 1,
                max: 0
            })]
        );
    }

    mod props {
        use super::*;
        use proptest::prelude::*;

        /// Feeds `data` cut at `cuts` and collects every result.
        fn frame_chunked(
            data: &[u8],
            cuts: &[usize],
            max: usize,
        ) -> Vec<Result<String, FrameError>> {
            let mut framer = LineFramer::with_max_line_length(max);
            let mut points: Vec<usize> = cuts.iter().map(|c| c % (data.len() + 1)).collect();
            points.push(0);
            points.push(data.len());
            points.sort_unstable();
            let mut out = Vec::new();
            for w in points.windows(2) {
                framer.push(&data[w[0]..w[1]]);
                out.extend(drain(&mut framer));
            }
            out
        }

        fn line_bytes() -> impl Strategy<Value = Vec<u8>> {
            // Biased towards terminators and ASCII so lines actually form.
            prop::collection::vec(
                prop_oneof![
                    4 => 0x20u8..0x7f,
                    1 => Just(b'\n'),
                    1 => Just(b'\r'),
                    1 => any::<u8>(),
                ],
                0..200,
            )
        }

        proptest! {
            #[test]
            fn arbitrary_chunks_never_panic(
                chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..64), 0..16),
                max in 0usize..40,
            ) {
                let mut framer = LineFramer::with_max_line_length(max);
                for chunk in &chunks {
                    framer.push(chunk);
                    while let Some(result) = framer.next_line() {
                        if let Ok(line) = result {
                            prop_assert!(line.len() <= max);
                            prop_assert!(!line.is_empty());
                        }
                    }
                    prop_assert!(framer.buffered_len() <= max + 1);
                }
            }

            #[test]
            fn any_chunking_yields_the_same_lines(
                data in line_bytes(),
                cuts in prop::collection::vec(any::<usize>(), 0..20),
                max in 1usize..30,
            ) {
                let whole = frame_chunked(&data, &[], max);
                let bytewise: Vec<usize> = (0..data.len()).collect();
                prop_assert_eq!(&frame_chunked(&data, &cuts, max), &whole);
                prop_assert_eq!(&frame_chunked(&data, &bytewise, max), &whole);
            }
        }
    }
}
