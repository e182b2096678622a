"""A real instrument client on a replayed Instron: PyVISA on `granlab replay`'s command port.

Run by tests/clients/replay.rs against a replay of a recording it wrote, on a free port:
    python pyvisa_replay.py INSTRON_PORT
The recording holds, at 0 s: *IDN?, CROS:SPE? -> 5, MEAS:LOAD? -> 12.5, TEST:STAR (no reply)
and an *OPC? answered at 0.5 s. The replay answers each recorded line with its recorded
reply (in the long form too), holds the *OPC? reply until its recorded time, and refuses a
line that was never recorded with -200 in the error queue. Prints one JSON object with what
it read; exits non-zero on the first check that fails.
"""

import json
import sys

import pyvisa


def main():
    port = int(sys.argv[1])
    rm = pyvisa.ResourceManager("@py")
    utm = rm.open_resource(
        f"TCPIP::127.0.0.1::{port}::SOCKET",
        read_termination="\n",
        write_termination="\n",
        timeout=60_000,
    )
    out = {}
    out["idn"] = utm.query("*IDN?")
    assert out["idn"] == "granlab,INSTRON-5800-TWIN,5800-0001,0.1.0", out["idn"]
    out["speed"] = utm.query("CROSshead:SPEed?")
    assert out["speed"] == "5", out
    assert utm.query("cros:spe?") == "5"
    out["load_N"] = float(utm.query("MEAS:LOAD?"))
    assert out["load_N"] == 12.5, out
    utm.write("TEST:STAR")
    assert utm.query("SYST:ERR?") == '0,"No error"'
    out["opc"] = utm.query("*OPC?")
    assert out["opc"] == "1", out

    utm.write("CROS:WARP 9")
    out["error"] = utm.query("SYST:ERR?")
    expected = '-200,"Execution error;replay: CROS:WARP 9 not in the recording before t = '
    assert out["error"].startswith(expected), out["error"]
    assert utm.query("SYST:ERR?") == '0,"No error"'
    utm.close()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
