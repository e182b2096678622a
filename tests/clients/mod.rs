//! Real clients against the twins: PyVISA (the Python instrument library labs use) drives
//! the Instron twin over TCP exactly as it would drive hardware, and queries a replay of a
//! recording the same way; raw sockets and PyVISA drive `granlab serve` into the faults a
//! lab's clients cause, and it survives them ([`faults`]).
//!
//! These tests need a Python with `pyvisa` and `pyvisa-py`: `GRANLAB_PYTHON` names it, else
//! `.venv/bin/python` in the repository is tried (`.ci/run` creates that environment). When
//! `GRANLAB_REQUIRE_CLIENTS` is set (as `.ci/run` sets it), a missing client is a failure;
//! otherwise the test says it was skipped.

mod faults;
mod pyvisa;
mod replay;
