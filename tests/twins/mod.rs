//! The twins through their wire protocol, as a client sees them: every command of every
//! definition over the mock serial link, byte-level exchanges with the real twins, the
//! shipped definition files and the command reference generated from them.

mod conformance;
