//! The SCPI line codec: [`LineFramer`] behind tokio-util's [`Decoder`] and [`Encoder`].
//!
//! This is the only place where the sans-IO framer meets `tokio_util::codec`, so any
//! transport wrapped in a [`Framed`](tokio_util::codec::Framed) (a duplex "serial" link, a
//! TCP socket) reads and writes exactly the lines the framer defines:
//!
//! - **Decoding.** Each item is one line (`Ok`, terminator stripped) or one framing error
//!   (`Err(FrameError)`: over-long or non-ASCII line). A framing error is an ordinary item,
//!   never an `io::Error`: the stream carries on with the next line, as an instrument's input
//!   buffer recovers after `-363,"Input buffer overrun"`. A partial line is "need more
//!   bytes". At end of stream a trailing partial line without its LF is **dropped**: SCPI
//!   only acts on terminated program messages, and a half-received command must not be
//!   executed because the cable was pulled.
//! - **Encoding.** A line is written as its text followed by one LF. Text that itself holds
//!   an LF is refused (`io::ErrorKind::InvalidInput`), since it would reach the other end as
//!   several lines and desynchronise queries from replies.

use std::io;

use bytes::{BufMut, BytesMut};
use tokio_util::codec::{Decoder, Encoder};

use super::framer::{FrameError, LineFramer, DEFAULT_MAX_LINE_LENGTH};

/// Line codec for SCPI traffic: decodes LF-terminated ASCII lines (a CR before the LF
/// stripped), encodes a line as its text plus LF.
///
/// ```
/// use bytes::BytesMut;
/// use granlab::protocol::ScpiLineCodec;
/// use tokio_util::codec::{Decoder, Encoder};
///
/// let mut codec = ScpiLineCodec::new();
/// let mut input = BytesMut::from(&b"*IDN?\r\nSYST:ER"[..]);
/// assert_eq!(codec.decode(&mut input).unwrap(), Some(Ok("*IDN?".to_string())));
/// assert_eq!(codec.decode(&mut input).unwrap(), None); // partial line: need more bytes
///
/// let mut output = BytesMut::new();
/// codec.encode("0,\"No error\"", &mut output).unwrap();
/// assert_eq!(&output[..], b"0,\"No error\"\n");
/// ```
#[derive(Debug, Clone, Default)]
pub struct ScpiLineCodec {
    /// The sans-IO framer that holds every received byte not yet delivered as a line.
    framer: LineFramer,
}

impl ScpiLineCodec {
    /// A codec with the default maximum line length ([`DEFAULT_MAX_LINE_LENGTH`], 1024 bytes).
    pub fn new() -> Self {
        Self::with_max_line_length(DEFAULT_MAX_LINE_LENGTH)
    }

    /// A codec whose decoder refuses lines longer than `max_line_length` bytes (terminator
    /// excluded) with [`FrameError::TooLong`]. The encoder does not check the length.
    pub fn with_max_line_length(max_line_length: usize) -> Self {
        Self {
            framer: LineFramer::with_max_line_length(max_line_length),
        }
    }

    /// Maximum decoded line length [bytes, excluding the CR/LF terminator].
    pub fn max_line_length(&self) -> usize {
        self.framer.max_line_length()
    }

    /// Bytes received that do not yet form a complete line [bytes].
    pub fn buffered_len(&self) -> usize {
        self.framer.buffered_len()
    }
}

impl Decoder for ScpiLineCodec {
    type Item = Result<String, FrameError>;
    type Error = io::Error;

    /// Moves every byte of `src` into the framer (which bounds what it keeps, see
    /// [`LineFramer::push`]) and returns its next line or framing error; `Ok(None)` means
    /// more bytes are needed. Never returns `Err`.
    fn decode(&mut self, src: &mut BytesMut) -> io::Result<Option<Self::Item>> {
        if !src.is_empty() {
            self.framer.push(src);
            src.clear();
        }
        Ok(self.framer.next_line())
    }

    /// Delivers the lines still held at end of stream, then drops a trailing partial line
    /// that never got its LF (SCPI acts only on terminated messages), so the stream ends
    /// cleanly instead of with tokio-util's "bytes remaining on stream" error.
    fn decode_eof(&mut self, src: &mut BytesMut) -> io::Result<Option<Self::Item>> {
        match self.decode(src)? {
            Some(item) => Ok(Some(item)),
            None => {
                let max = self.framer.max_line_length();
                self.framer = LineFramer::with_max_line_length(max);
                Ok(None)
            }
        }
    }
}

impl Encoder<&str> for ScpiLineCodec {
    type Error = io::Error;

    /// Appends `line` and an LF to `dst`; refuses a line holding an LF with
    /// `io::ErrorKind::InvalidInput` (nothing is written then).
    fn encode(&mut self, line: &str, dst: &mut BytesMut) -> io::Result<()> {
        if line.contains('\n') {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("an SCPI line cannot hold a line feed: {line:?}"),
            ));
        }
        dst.reserve(line.len() + 1);
        dst.put_slice(line.as_bytes());
        dst.put_u8(b'\n');
        Ok(())
    }
}

impl Encoder<String> for ScpiLineCodec {
    type Error = io::Error;

    /// As `Encoder<&str>`: appends the line and an LF, refusing a line that holds an LF.
    fn encode(&mut self, line: String, dst: &mut BytesMut) -> io::Result<()> {
        Encoder::<&str>::encode(self, &line, dst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok(s: &str) -> Result<String, FrameError> {
        Ok(s.to_string())
    }

    /// Decodes everything `codec` can deliver from `input`, ending as a stream would at EOF.
    fn decode_all(codec: &mut ScpiLineCodec, input: &[u8]) -> Vec<Result<String, FrameError>> {
        let mut buf = BytesMut::from(input);
        let mut out = Vec::new();
        while let Some(item) = codec.decode(&mut buf).expect("decode never fails") {
            out.push(item);
        }
        while let Some(item) = codec.decode_eof(&mut buf).expect("decode_eof never fails") {
            out.push(item);
        }
        out
    }

    #[test]
    fn partial_line_needs_more_bytes() {
        let mut codec = ScpiLineCodec::new();
        let mut buf = BytesMut::from(&b"MEAS:FOR"[..]);
        assert_eq!(codec.decode(&mut buf).unwrap(), None);
        assert!(buf.is_empty(), "the framer owns the bytes now");
        assert_eq!(codec.buffered_len(), 8);
        buf.extend_from_slice(b"CE?\r\n");
        assert_eq!(codec.decode(&mut buf).unwrap(), Some(ok("MEAS:FORCE?")));
        assert_eq!(codec.decode(&mut buf).unwrap(), None);
    }

    #[test]
    fn framing_errors_are_items_and_the_stream_carries_on() {
        let mut codec = ScpiLineCodec::with_max_line_length(4);
        assert_eq!(
            decode_all(&mut codec, b"TOO LONG\n\xc2\xb5\nOK\n"),
            vec![
                Err(FrameError::TooLong {
                    length_so_far: 5,
                    max: 4
                }),
                Err(FrameError::NotAscii { position: 0 }),
                ok("OK")
            ]
        );
    }

    #[test]
    fn trailing_partial_line_is_dropped_at_eof() {
        let mut codec = ScpiLineCodec::new();
        assert_eq!(decode_all(&mut codec, b"*RST\n*IDN"), vec![ok("*RST")]);
        assert_eq!(codec.buffered_len(), 0);
        // The codec is reusable after EOF: the dropped fragment does not prefix new input.
        assert_eq!(decode_all(&mut codec, b"?\n"), vec![ok("?")]);
    }

    #[test]
    fn eof_after_complete_lines_delivers_them_all() {
        let mut codec = ScpiLineCodec::new();
        let mut buf = BytesMut::from(&b"A\nB\n"[..]);
        assert_eq!(codec.decode_eof(&mut buf).unwrap(), Some(ok("A")));
        assert_eq!(codec.decode_eof(&mut buf).unwrap(), Some(ok("B")));
        assert_eq!(codec.decode_eof(&mut buf).unwrap(), None);
    }

    #[test]
    fn encoder_appends_lf_for_str_and_string() {
        let mut codec = ScpiLineCodec::new();
        let mut out = BytesMut::new();
        codec.encode("*IDN?", &mut out).unwrap();
        codec.encode(String::from("*RST;*CLS"), &mut out).unwrap();
        codec.encode("", &mut out).unwrap();
        assert_eq!(&out[..], b"*IDN?\n*RST;*CLS\n\n");
    }

    #[test]
    fn encoder_refuses_embedded_line_feed() {
        let mut codec = ScpiLineCodec::new();
        let mut out = BytesMut::from(&b"X\n"[..]);
        let err = codec.encode("*RST\n*IDN?", &mut out).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        assert_eq!(&out[..], b"X\n", "nothing written on refusal");
    }

    mod props {
        use super::*;
        use proptest::prelude::*;

        /// Lines the decoder delivers unchanged: non-empty printable ASCII (no CR, no LF),
        /// at most `max` bytes.
        fn valid_line(max: usize) -> impl Strategy<Value = String> {
            prop::collection::vec(0x20u8..0x7f, 1..=max)
                .prop_map(|bytes| String::from_utf8(bytes).expect("ASCII"))
        }

        /// Splits `data` at the cut points (taken modulo its length).
        fn chunks<'a>(data: &'a [u8], cuts: &[usize]) -> Vec<&'a [u8]> {
            let mut points: Vec<usize> = cuts.iter().map(|c| c % (data.len() + 1)).collect();
            points.push(0);
            points.push(data.len());
            points.sort_unstable();
            points.windows(2).map(|w| &data[w[0]..w[1]]).collect()
        }

        proptest! {
            #[test]
            fn no_byte_sequence_makes_the_codec_panic(
                input in prop::collection::vec(
                    prop::collection::vec(
                        prop_oneof![3 => any::<u8>(), 1 => Just(b'\n'), 1 => Just(b'\r')],
                        0..300,
                    ),
                    0..12,
                ),
                max in 0usize..64,
            ) {
                let mut codec = ScpiLineCodec::with_max_line_length(max);
                let mut buf = BytesMut::new();
                for chunk in &input {
                    buf.extend_from_slice(chunk);
                    while let Some(item) = codec.decode(&mut buf).unwrap() {
                        if let Ok(line) = item {
                            prop_assert!(!line.is_empty() && line.len() <= max);
                            prop_assert!(line.is_ascii() && !line.contains('\n'));
                        }
                    }
                }
                while codec.decode_eof(&mut buf).unwrap().is_some() {}
                prop_assert_eq!(codec.buffered_len(), 0);
            }

            #[test]
            fn valid_lines_round_trip_in_any_chunking(
                lines in prop::collection::vec(valid_line(40), 0..20),
                crlf in any::<bool>(),
                cuts in prop::collection::vec(any::<usize>(), 0..30),
            ) {
                let mut codec = ScpiLineCodec::with_max_line_length(40);
                let mut wire = BytesMut::new();
                for line in &lines {
                    if crlf {
                        codec.encode(format!("{line}\r"), &mut wire).unwrap();
                    } else {
                        codec.encode(line.as_str(), &mut wire).unwrap();
                    }
                }
                let mut decoded = Vec::new();
                let mut buf = BytesMut::new();
                for chunk in chunks(&wire, &cuts) {
                    buf.extend_from_slice(chunk);
                    while let Some(item) = codec.decode(&mut buf).unwrap() {
                        decoded.push(item);
                    }
                }
                while let Some(item) = codec.decode_eof(&mut buf).unwrap() {
                    decoded.push(item);
                }
                let expected: Vec<Result<String, FrameError>> =
                    lines.iter().cloned().map(Ok).collect();
                prop_assert_eq!(decoded, expected);
            }
        }
    }
}
