//! The transports end to end: bytes written by a client, through the line server, to a
//! fake device and back.
//!
//! The fake device answers `*IDN?` with a fixed identity, answers any other line ending in
//! `?` with `echo <line>`, replies nothing to other lines, and records every request it gets
//! (framing errors included) with the client it came from. Each exchange checks the exact
//! bytes that come back and the exact lines the device saw: a query gets its reply followed
//! by one LF; a command gets no bytes at all (a following query proves the order); input fed
//! one byte at a time, CRLF terminators and compound lines arrive as whole, unchanged lines;
//! an over-long (2000-byte) or non-ASCII line reaches the device as one framing error and
//! the next line still works; a line cut off by EOF is dropped; two TCP clients sharing one
//! device each get their own replies; a vanished device ends the connection with
//! `DeviceGone`. The telemetry stream is checked byte for byte (header, samples, a lagging
//! viewer's `# lost <n> samples`), and the emulated serial link under paused time: at 10000
//! baud every byte takes exactly 1 ms, so a query's round trip time is exact.

use std::sync::Arc;
use std::time::Duration;

use granlab::protocol::{
    listen_tcp, listen_telemetry_tcp, parse_lost_notice, parse_sample_line, serial_link,
    serve_connection, serve_telemetry, ClientError, ClientId, DeviceHandle, DeviceRequest,
    FrameError, LinkParams, ScpiClient, ServeError, TelemetryFormat,
};
use tokio::io::{AsyncBufReadExt, AsyncRead, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, mpsc};
use tokio::task::JoinHandle;

/// The fake device's answer to `*IDN?`.
const IDN: &str = "GRANLAB,FAKE-1,0,0.1";

/// One request as the fake device saw it.
type Seen = (ClientId, Result<String, FrameError>);

/// Starts the fake device; its task returns everything it saw once every handle is gone.
fn fake_device() -> (DeviceHandle, JoinHandle<Vec<Seen>>) {
    let (handle, mut requests) = mpsc::channel::<DeviceRequest>(8);
    let task = tokio::spawn(async move {
        let mut seen = Vec::new();
        while let Some(request) = requests.recv().await {
            let reply = match &request.line {
                Ok(line) if line == "*IDN?" => Some(IDN.to_string()),
                Ok(line) if line.ends_with('?') => Some(format!("echo {line}")),
                _ => None,
            };
            seen.push((request.client, request.line));
            let _ = request.reply.send(reply);
        }
        seen
    });
    (handle, task)
}

/// What one connection produced.
struct Exchange {
    /// Every byte the client read back, until the server closed.
    replies: Vec<u8>,
    /// The lines the device saw, in order.
    seen: Vec<Result<String, FrameError>>,
    /// How the connection ended.
    outcome: Result<(), ServeError>,
}

/// Serves one duplex connection: writes `chunks` (yielding after each, so the server sees
/// every partial state), then EOF, while reading replies.
async fn exchange(chunks: &[&[u8]]) -> Exchange {
    let (device, log) = fake_device();
    let (client, server) = tokio::io::duplex(64);
    let served = tokio::spawn(serve_connection(server, ClientId(1), device));
    let (mut rd, mut wr) = tokio::io::split(client);
    let write = async {
        for chunk in chunks {
            wr.write_all(chunk).await.unwrap();
            tokio::task::yield_now().await;
        }
        wr.shutdown().await.unwrap();
    };
    let mut replies = Vec::new();
    let (_, read) = tokio::join!(write, rd.read_to_end(&mut replies));
    read.unwrap();
    let outcome = served.await.unwrap();
    let seen = log.await.unwrap();
    assert!(seen.iter().all(|(client, _)| *client == ClientId(1)));
    Exchange {
        replies,
        seen: seen.into_iter().map(|(_, line)| line).collect(),
        outcome,
    }
}

fn ok(line: &str) -> Result<String, FrameError> {
    Ok(line.to_string())
}

fn idn_reply() -> Vec<u8> {
    format!("{IDN}\n").into_bytes()
}

#[tokio::test]
async fn query_gets_its_exact_reply_bytes() {
    let run = exchange(&[b"*IDN?\n"]).await;
    assert_eq!(run.replies, b"GRANLAB,FAKE-1,0,0.1\n");
    assert_eq!(run.seen, vec![ok("*IDN?")]);
    run.outcome.unwrap();
}

#[tokio::test]
async fn command_gets_no_bytes_and_the_next_query_its_reply() {
    let run = exchange(&[b"*RST\n", b"SOUR:FREQ 20 HZ\n", b"*IDN?\n"]).await;
    assert_eq!(run.replies, idn_reply());
    assert_eq!(
        run.seen,
        vec![ok("*RST"), ok("SOUR:FREQ 20 HZ"), ok("*IDN?")]
    );
    run.outcome.unwrap();
}

#[tokio::test]
async fn live_connection_answers_in_order_and_commands_stay_silent() {
    let (device, _log) = fake_device();
    let (mut client, server) = tokio::io::duplex(64);
    tokio::spawn(serve_connection(server, ClientId(1), device));
    client.write_all(b"*CLS\n*IDN?\n").await.unwrap();
    let mut reply = vec![0; IDN.len() + 1];
    client.read_exact(&mut reply).await.unwrap();
    assert_eq!(reply, idn_reply());
    client.write_all(b"A?\n*RST\nB?\n").await.unwrap();
    let mut reply = vec![0; b"echo A?\necho B?\n".len()];
    client.read_exact(&mut reply).await.unwrap();
    assert_eq!(reply, b"echo A?\necho B?\n");
}

#[tokio::test]
async fn input_fed_one_byte_at_a_time() {
    let input = b"*RST\n*IDN?\r\nMEAS:FORC?\n";
    let chunks: Vec<&[u8]> = input.chunks(1).collect();
    let run = exchange(&chunks).await;
    assert_eq!(run.replies, b"GRANLAB,FAKE-1,0,0.1\necho MEAS:FORC?\n");
    assert_eq!(run.seen, vec![ok("*RST"), ok("*IDN?"), ok("MEAS:FORC?")]);
    run.outcome.unwrap();
}

#[tokio::test]
async fn crlf_is_stripped_and_replies_end_in_lf_only() {
    let run = exchange(&[b"*IDN?\r\n", b"SYST:ERR?\r\n"]).await;
    assert_eq!(run.replies, b"GRANLAB,FAKE-1,0,0.1\necho SYST:ERR?\n");
    assert_eq!(run.seen, vec![ok("*IDN?"), ok("SYST:ERR?")]);
}

#[tokio::test]
async fn compound_line_passes_through_unchanged() {
    let line = "*RST;SOUR:FREQ 20 HZ;:MEAS:FORC?;*IDN?";
    let run = exchange(&[format!("{line}\n").as_bytes()]).await;
    assert_eq!(run.seen, vec![ok(line)]);
    assert_eq!(run.replies, format!("echo {line}\n").into_bytes());
}

#[tokio::test]
async fn over_long_line_is_one_frame_error_and_the_link_recovers() {
    let mut input = vec![b'A'; 2000];
    input.extend_from_slice(b"\n*IDN?\n");
    let run = exchange(&[&input]).await;
    assert_eq!(
        run.seen,
        vec![
            Err(FrameError::TooLong {
                length_so_far: 1025,
                max: 1024
            }),
            ok("*IDN?")
        ]
    );
    assert_eq!(run.replies, idn_reply());
    run.outcome.unwrap();
}

#[tokio::test]
async fn over_long_line_in_small_chunks() {
    let mut input = vec![b'9'; 2000];
    input.extend_from_slice(b"\r\n*IDN?\n");
    let chunks: Vec<&[u8]> = input.chunks(7).collect();
    let run = exchange(&chunks).await;
    assert_eq!(
        run.seen,
        vec![
            Err(FrameError::TooLong {
                length_so_far: 1025,
                max: 1024
            }),
            ok("*IDN?")
        ]
    );
    assert_eq!(run.replies, idn_reply());
}

#[tokio::test]
async fn non_ascii_line_is_a_frame_error_alone() {
    let mut input = "SOUR:FREQ 5 µHZ\n".as_bytes().to_vec();
    input.extend_from_slice(b"\xff?\n*IDN?\n");
    let run = exchange(&[&input]).await;
    assert_eq!(
        run.seen,
        vec![
            Err(FrameError::NotAscii { position: 12 }),
            Err(FrameError::NotAscii { position: 0 }),
            ok("*IDN?")
        ]
    );
    assert_eq!(run.replies, idn_reply());
}

#[tokio::test]
async fn eof_mid_line_drops_the_fragment_and_ends_cleanly() {
    let run = exchange(&[b"*IDN?\n*IDN"]).await;
    assert_eq!(run.replies, idn_reply());
    assert_eq!(run.seen, vec![ok("*IDN?")]);
    run.outcome.unwrap();
}

#[tokio::test]
async fn empty_lines_reach_no_one() {
    let run = exchange(&[b"\n\r\n*IDN?\n\n"]).await;
    assert_eq!(run.seen, vec![ok("*IDN?")]);
    assert_eq!(run.replies, idn_reply());
}

#[tokio::test]
async fn device_gone_ends_the_connection() {
    let (device, requests) = mpsc::channel::<DeviceRequest>(1);
    drop(requests);
    let (mut client, server) = tokio::io::duplex(64);
    let served = tokio::spawn(serve_connection(server, ClientId(9), device));
    client.write_all(b"*IDN?\n").await.unwrap();
    let err = served.await.unwrap().unwrap_err();
    assert!(
        matches!(
            err,
            ServeError::DeviceGone {
                client: ClientId(9)
            }
        ),
        "{err:?}"
    );
    // The client sees the connection close without a reply.
    let mut rest = Vec::new();
    client.read_to_end(&mut rest).await.unwrap();
    assert!(rest.is_empty());
}

#[tokio::test]
async fn device_stopping_mid_session_is_device_gone() {
    let (device, mut requests) = mpsc::channel::<DeviceRequest>(1);
    tokio::spawn(async move {
        // Answers one query, then stops.
        let request = requests.recv().await.unwrap();
        let _ = request.reply.send(Some(IDN.to_string()));
    });
    let (client, server) = tokio::io::duplex(64);
    let served = tokio::spawn(serve_connection(server, ClientId(2), device));
    let mut client = ScpiClient::new(client);
    assert_eq!(client.query("*IDN?").await.unwrap(), IDN);
    client.send("*IDN?").await.unwrap();
    assert!(matches!(
        served.await.unwrap(),
        Err(ServeError::DeviceGone {
            client: ClientId(2)
        })
    ));
    assert!(matches!(client.read_line().await, Err(ClientError::Closed)));
}

/// Connects to `addr` and returns a line client over TCP.
async fn connect(addr: std::net::SocketAddr) -> ScpiClient<TcpStream> {
    ScpiClient::new(TcpStream::connect(addr).await.unwrap()).with_timeout(Duration::from_secs(10))
}

#[tokio::test]
async fn two_tcp_clients_share_one_device_and_get_their_own_replies() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (device, log) = fake_device();
    let server = tokio::spawn(listen_tcp(listener, device));

    let mut first = connect(addr).await;
    // A full round trip before the second connects fixes the accept order, hence the ids.
    assert_eq!(first.query("*IDN?").await.unwrap(), IDN);
    let mut second = connect(addr).await;

    // Pipeline on both connections before reading either.
    first.send("FIRST:A?").await.unwrap();
    second.send("SECOND:A?").await.unwrap();
    second.send("*RST").await.unwrap();
    first.send("FIRST:B?").await.unwrap();
    second.send("SECOND:B?").await.unwrap();
    assert_eq!(second.read_line().await.unwrap(), "echo SECOND:A?");
    assert_eq!(second.read_line().await.unwrap(), "echo SECOND:B?");
    assert_eq!(first.read_line().await.unwrap(), "echo FIRST:A?");
    assert_eq!(first.read_line().await.unwrap(), "echo FIRST:B?");
    assert_eq!(second.query("*IDN?").await.unwrap(), IDN);

    drop((first, second));
    server.abort();
    let seen = log.await.unwrap();
    let by_client = |id: u64| -> Vec<String> {
        seen.iter()
            .filter(|(client, _)| *client == ClientId(id))
            .map(|(_, line)| line.clone().unwrap())
            .collect()
    };
    assert_eq!(by_client(1), ["*IDN?", "FIRST:A?", "FIRST:B?"]);
    assert_eq!(by_client(2), ["SECOND:A?", "*RST", "SECOND:B?", "*IDN?"]);
    assert_eq!(seen.len(), 7);
}

/// Serves one connection to the fake device over an emulated serial cable.
fn serial_bench(params: LinkParams) -> ScpiClient<granlab::protocol::SerialEnd> {
    let (host, instrument) = serial_link(params);
    let (device, _log) = fake_device();
    tokio::spawn(serve_connection(instrument, ClientId(1), device));
    ScpiClient::new(host)
}

#[tokio::test(start_paused = true)]
async fn query_over_serial_link_takes_exactly_its_wire_time() {
    // 10000 baud, 8N1: one byte per millisecond. 6 bytes out ("*IDN?\n"), 21 back.
    let mut client = serial_bench(LinkParams {
        baud: Some(10_000),
        ..LinkParams::default()
    });
    let start = tokio::time::Instant::now();
    assert_eq!(client.query("*IDN?").await.unwrap(), IDN);
    assert_eq!(start.elapsed(), Duration::from_millis(6 + 21));

    // Latency adds exactly its value in each direction.
    let mut client = serial_bench(LinkParams {
        baud: Some(10_000),
        latency: Duration::from_millis(5),
        ..LinkParams::default()
    });
    let start = tokio::time::Instant::now();
    assert_eq!(client.query("*IDN?").await.unwrap(), IDN);
    assert_eq!(start.elapsed(), Duration::from_millis(6 + 5 + 21 + 5));
}

#[tokio::test(start_paused = true)]
async fn serial_link_at_9600_baud_96_bytes_take_a_tenth_of_a_second() {
    let (mut host, mut instrument) = serial_link(LinkParams {
        baud: Some(9600),
        ..LinkParams::default()
    });
    let start = tokio::time::Instant::now();
    host.write_all(&[b'#'; 96]).await.unwrap();
    let mut got = [0; 96];
    instrument.read_exact(&mut got).await.unwrap();
    assert_eq!(start.elapsed(), Duration::from_millis(100));

    let (mut host, mut instrument) = serial_link(LinkParams {
        baud: Some(9600),
        latency: Duration::from_millis(30),
        ..LinkParams::default()
    });
    let start = tokio::time::Instant::now();
    host.write_all(&[b'#'; 96]).await.unwrap();
    instrument.read_exact(&mut got).await.unwrap();
    assert_eq!(start.elapsed(), Duration::from_millis(130));
}

#[tokio::test(start_paused = true)]
async fn client_timeout_names_the_command() {
    // A device that takes requests and never answers them.
    let (device, mut requests) = mpsc::channel::<DeviceRequest>(1);
    tokio::spawn(async move {
        let mut held = Vec::new();
        while let Some(request) = requests.recv().await {
            held.push(request);
        }
    });
    let (client, server) = tokio::io::duplex(64);
    tokio::spawn(serve_connection(server, ClientId(1), device));
    let mut client = ScpiClient::new(client).with_timeout(Duration::from_secs(2));
    let err = client.query("MEAS:FORC?").await.unwrap_err();
    assert_eq!(err.to_string(), "no reply to `MEAS:FORC?` within 2s");
}

/// Reads every line until EOF.
async fn read_lines<R: AsyncRead + Unpin>(io: R) -> Vec<String> {
    let mut lines = BufReader::new(io).lines();
    let mut out = Vec::new();
    while let Some(line) = lines.next_line().await.unwrap() {
        out.push(line);
    }
    out
}

fn loadframe() -> TelemetryFormat {
    TelemetryFormat {
        twin: "loadframe".to_string(),
        channels: vec![
            ("force".to_string(), "N".to_string()),
            ("position".to_string(), "m".to_string()),
        ],
    }
}

#[tokio::test]
async fn telemetry_stream_is_header_then_one_line_per_sample() {
    let format = loadframe();
    let (tx, rx) = broadcast::channel::<Arc<str>>(16);
    let (viewer, io) = tokio::io::duplex(1024);
    let served = tokio::spawn(serve_telemetry(io, format.header(), rx));
    tx.send(Arc::from(format.line(0, 0.0, &[0.0, 0.01])))
        .unwrap();
    tx.send(Arc::from(format.line(1, 0.001, &[12.5, 0.009999])))
        .unwrap();
    tx.send(Arc::from(format.line(2, 0.002, &[f64::NAN, -1.0e-9])))
        .unwrap();
    drop(tx);

    let mut bytes = Vec::new();
    BufReader::new(viewer)
        .read_to_end(&mut bytes)
        .await
        .unwrap();
    assert_eq!(
        String::from_utf8(bytes).unwrap(),
        "# loadframe telemetry: seq,time[s],force[N],position[m]\n\
         0,0.000000000,0,0.01\n\
         1,0.001000000,12.5,0.009999\n\
         2,0.002000000,nan,-0.000000001\n"
    );
    served.await.unwrap().unwrap();
}

#[tokio::test]
async fn lagging_viewer_is_told_how_many_samples_it_lost() {
    let format = loadframe();
    let (tx, rx) = broadcast::channel::<Arc<str>>(4);
    // Ten samples are published before the viewer's stream starts: only the last 4 fit.
    for seq in 0..10u64 {
        let time = seq as f64 * 0.01;
        tx.send(Arc::from(format.line(seq, time, &[seq as f64, 0.0])))
            .unwrap();
    }
    drop(tx);
    let (viewer, io) = tokio::io::duplex(1024);
    let served = tokio::spawn(serve_telemetry(io, format.header(), rx));
    let lines = read_lines(viewer).await;
    served.await.unwrap().unwrap();

    assert_eq!(lines[0], format.header());
    assert_eq!(lines[1], "# lost 6 samples");
    assert_eq!(parse_lost_notice(&lines[1]), Some(6));
    let seqs: Vec<u64> = lines[2..]
        .iter()
        .map(|line| parse_sample_line(line).unwrap().0)
        .collect();
    assert_eq!(seqs, [6, 7, 8, 9]);
    assert_eq!(
        parse_sample_line(&lines[5]).unwrap(),
        (9, 0.09, vec![9.0, 0.0])
    );
}

#[tokio::test]
async fn telemetry_over_tcp_ends_when_the_twin_stops_publishing() {
    let format = loadframe();
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, _unused) = broadcast::channel::<Arc<str>>(16);
    let listening = tokio::spawn(listen_telemetry_tcp(listener, format.header(), tx.clone()));

    let mut viewer = BufReader::new(TcpStream::connect(addr).await.unwrap());
    let mut header = String::new();
    viewer.read_line(&mut header).await.unwrap();
    // The header is written after the viewer's receiver subscribed: no sample is missed.
    assert_eq!(header, format!("{}\n", format.header()));
    assert_eq!(TelemetryFormat::parse_header(&header), Ok(format.clone()));
    for seq in 0..3u64 {
        tx.send(Arc::from(format.line(seq, seq as f64, &[1.0, 2.0])))
            .unwrap();
    }
    drop(tx);
    let lines = read_lines(viewer).await;
    assert_eq!(
        lines,
        [
            "0,0.000000000,1,2",
            "1,1.000000000,1,2",
            "2,2.000000000,1,2"
        ]
    );

    // The listener holds no sender of its own: it returns at its next accept.
    let _late = TcpStream::connect(addr).await.unwrap();
    listening.await.unwrap().unwrap();
}

mod props {
    use super::*;
    use granlab::protocol::LineFramer;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Whatever the bytes and however they are cut, the device sees exactly the lines
        /// and framing errors the sans-IO framer finds in them, and the client reads exactly
        /// the replies to the queries among them.
        #[test]
        fn server_carries_what_the_framer_frames(
            data in prop::collection::vec(
                prop_oneof![
                    6 => prop::sample::select(b"*IDN?:;ABC 1".to_vec()),
                    2 => Just(b'\n'),
                    1 => Just(b'\r'),
                    1 => any::<u8>(),
                ],
                0..400,
            ),
            cuts in prop::collection::vec(any::<usize>(), 0..12),
        ) {
            let mut framer = LineFramer::new();
            framer.push(&data);
            let expected: Vec<_> = std::iter::from_fn(|| framer.next_line()).collect();
            let expected_replies: String = expected
                .iter()
                .filter_map(|line| match line {
                    Ok(l) if l == "*IDN?" => Some(format!("{IDN}\n")),
                    Ok(l) if l.ends_with('?') => Some(format!("echo {l}\n")),
                    _ => None,
                })
                .collect();

            let mut points: Vec<usize> = cuts.iter().map(|c| c % (data.len() + 1)).collect();
            points.extend([0, data.len()]);
            points.sort_unstable();
            let chunks: Vec<&[u8]> = points.windows(2).map(|w| &data[w[0]..w[1]]).collect();

            let runtime = tokio::runtime::Builder::new_current_thread().build().unwrap();
            let run = runtime.block_on(exchange(&chunks));
            prop_assert!(run.outcome.is_ok());
            prop_assert_eq!(run.seen, expected);
            prop_assert_eq!(String::from_utf8(run.replies).unwrap(), expected_replies);
        }
    }
}
