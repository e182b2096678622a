//! `granlab replay` as a user runs it: the binary on free ports, a telemetry viewer and a
//! command client over TCP, and the messages it gives for what it cannot replay.

mod cli;
