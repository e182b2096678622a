#!/usr/bin/env python3
"""Fault injection: a lab's clients doing what takes a fragile instrument server down.

Run by tests/clients/faults.rs against `granlab serve --rig small --pace free`:

    faults.py CASE INSTRON_PORT SHAKER_PORT CLAMSHELL_PORT

CASE is one of:

    commands   a cloud pour into the platen (refused with -222), hopper heights past the
               frame (refused), a bed poured, then the crosshead driven into it at
               1000 mm/min with no end criterion: the lab's interlock stops it (-200
               INTERLOCK on every twin's queue, TEST:REASon? INTERLOCK), through PyVISA
    opc        client A waits in *OPC? on a test with no end; B's *IDN? is answered at
               once, B's TEST:STOP ends A's wait at once; 20 more clients are served while
               A waits; a device clear (*DCL) lets A's wait go unanswered; a client that
               hangs up in *OPC? holds nothing
    fds        120 connections to the Instron port (the server runs with 64 file
               descriptors: most are refused or wait in the backlog), all closed again;
               then every port answers

Every case ends by checking that all three ports answer *IDN? (on new connections).

    faults.py soak INSTRON_PORT SHAKER_PORT CLAMSHELL_PORT SECONDS

8 threads open short-lived connections to random ports and send random valid and invalid
lines (queries, settings, unknown headers, bad values, binary garbage, over-long lines,
*OPC?, *DCL), some hanging up abruptly; every connection must be served.

Prints one JSON object with what it saw; exits non-zero on the first check that fails.
"""

import json
import socket
import sys
import threading
import time

OUT = {}


def connect(port, timeout=120.0):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.settimeout(timeout)
    return s


class Link:
    """A raw SCPI socket: LF-terminated lines."""

    def __init__(self, port, timeout=120.0):
        self.sock = connect(port, timeout)
        self.buf = b""

    def send(self, line):
        self.sock.sendall((line + "\n").encode())

    def read(self):
        while b"\n" not in self.buf:
            data = self.sock.recv(4096)
            if not data:
                raise EOFError("the server closed the connection")
            self.buf += data
        line, self.buf = self.buf.split(b"\n", 1)
        return line.decode()

    def query(self, line):
        self.send(line)
        return self.read()

    def pending(self, wait):
        """Whether a reply arrives within `wait` seconds (without consuming it)."""
        self.sock.settimeout(wait)
        try:
            data = self.sock.recv(4096, socket.MSG_PEEK)
            return bool(data) or b"\n" in self.buf
        except socket.timeout:
            return b"\n" in self.buf
        finally:
            self.sock.settimeout(120.0)

    def close(self):
        self.sock.close()


def check(cond, what):
    if not cond:
        OUT["failed"] = what
        print(json.dumps(OUT))
        sys.exit(1)


def errors(link):
    """Every queued error, oldest first."""
    out = []
    while True:
        e = link.query("SYST:ERR?")
        if e.startswith("0,"):
            return out
        out.append(e)


def all_answer(ports):
    idn = {}
    for name, port in ports.items():
        link = Link(port, timeout=30.0)
        idn[name] = link.query("*IDN?")
        link.close()
        check(len(idn[name].split(",")) == 4, f"{name} answers *IDN?: {idn[name]!r}")
    OUT["idn_after"] = idn


def case_commands(ports):
    import pyvisa

    rm = pyvisa.ResourceManager("@py")

    def open_twin(port):
        return rm.open_resource(
            f"TCPIP::127.0.0.1::{port}::SOCKET",
            read_termination="\n",
            write_termination="\n",
            timeout=120_000,
        )

    utm, mould = open_twin(ports["instron"]), open_twin(ports["clamshell"])
    # The hopper region would reach the platen (90 mm): refused ahead, nothing poured.
    mould.write("POUR:METH CLO;COUN 5;HEIG 200 MM")
    mould.write("POUR:STAR")
    check(mould.query("*OPC?") == "1", "the refused pour ends at once")
    e = mould.query("SYST:ERR?")
    OUT["pour_into_platen"] = e
    check(e.startswith("-222,") and "platen" in e, f"a pour into the platen is refused: {e}")
    check(int(mould.query("MEAS:COUN?")) == 0, "nothing was poured")
    # A hopper taller than the frame is out of range.
    mould.write("POUR:HEIG 5000 MM")
    e = mould.query("SYST:ERR?")
    OUT["hopper_5000mm"] = e
    check(e.startswith("-222,"), f"a 5 m hopper is out of range: {e}")
    # A bed, then the crosshead into it at full speed with no end criterion.
    height = pour_bed_visa(mould)
    OUT["bed_mm"] = height
    utm.write("CROS:SPE 1000 MM/MIN;DIR DOWN")
    utm.write("FRAM:UNL;:TEST:STAR")
    t0 = time.time()
    check(utm.query("*OPC?") == "1", "the test ends")
    OUT["crash_wall_s"] = round(time.time() - t0, 3)
    OUT["reason"] = utm.query("TEST:REAS?")
    OUT["state"] = utm.query("FRAM:STAT?")
    OUT["position_mm"] = float(utm.query("CROS:POS?"))
    instron_errors = [utm.query("SYST:ERR?")]
    mould_errors = [mould.query("SYST:ERR?")]
    OUT["instron_error"] = instron_errors[0]
    OUT["clamshell_error"] = mould_errors[0]
    check(OUT["reason"] == "INTERLOCK", f"the interlock stopped the test: {OUT}")
    check(OUT["state"] == "STOPPED", f"the frame is STOPPED: {OUT}")
    check(instron_errors[0].startswith("-200,") and "INTERLOCK" in instron_errors[0], OUT)
    check(mould_errors[0].startswith("-200,") and "INTERLOCK" in mould_errors[0], OUT)
    check(0.0 < OUT["position_mm"] < height + 1.0, f"the platen stopped in the bed: {OUT}")
    # The lab goes on: the crosshead returns to where the test started, and jogs.
    utm.write("FRAM:RET")
    check(utm.query("*OPC?") == "1", "the crosshead returns after the interlock")
    utm.write("CROS:MOVE:ABS 60 MM")
    check(utm.query("*OPC?") == "1", "and jogs")
    OUT["after_move"] = [utm.query("CROS:POS?"), utm.query("SYST:ERR?"), utm.query("FRAM:STAT?")]
    check(abs(float(OUT["after_move"][0]) - 60.0) < 1e-6, f"it went up to 60 mm: {OUT}")
    check(OUT["after_move"][1:] == ['0,"No error"', "SETUP"], f"no further error: {OUT}")
    utm.close()
    mould.close()


def pour_bed_visa(mould):
    mould.write("POUR:SHAP Z;METH CLO;COUN 30;SEED 7;HEIG 25 MM")
    mould.write("POUR:STAR")
    check(mould.query("*OPC?") == "1", "the bed's pour ends")
    check(mould.query("SYST:ERR?") == '0,"No error"', "the bed pours without error")
    return float(mould.query("MEAS:HEIG?"))


def endless_test(link):
    """A test that only the travel limit would end, far away: 1 mm/min up."""
    link.send("CROS:SPE 1 MM/MIN;DIR UP")
    link.send("TEST:END:CLE;:LIM:CLE")
    link.send("FRAM:UNL;:TEST:STAR")
    check(link.query("FRAM:STAT?") == "TESTING", "the endless test runs")


def case_opc(ports):
    a, b = Link(ports["instron"]), Link(ports["instron"])
    # 1. B is served while A waits; B's TEST:STOP ends A's wait at once.
    endless_test(a)
    a.send("*OPC?")
    check(not a.pending(0.5), "A's *OPC? waits while the test runs")
    t0 = time.time()
    check(b.query("*IDN?").startswith("granlab,"), "B is answered while A waits")
    OUT["b_idn_wall_s"] = round(time.time() - t0, 3)
    # 20 clients at once, each a few queries, while A still waits.
    replies, lock = [], threading.Lock()

    def client(k):
        link = Link(ports["instron"], timeout=30.0)
        got = [link.query("*IDN?"), link.query(f"CROS:SPE?"), link.query("FRAM:STAT?")]
        link.close()
        with lock:
            replies.append(got)

    threads = [threading.Thread(target=client, args=(k,)) for k in range(20)]
    t0 = time.time()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    OUT["crowd_wall_s"] = round(time.time() - t0, 3)
    check(len(replies) == 20, f"20 clients answered while A waits: {len(replies)}")
    check(all(r[2] == "TESTING" for r in replies), "they saw the test running")
    check(not a.pending(0.1), "A still waits")
    t0 = time.time()
    b.send("TEST:STOP")
    check(a.read() == "1", "A's *OPC? answers 1 once B stops the test")
    OUT["stop_to_opc_wall_s"] = round(time.time() - t0, 3)
    check(OUT["stop_to_opc_wall_s"] < 5.0, f"A's wait ended at once: {OUT}")
    check(a.query("TEST:REAS?") == "STOP", "the test stopped on STOP")

    # 2. Device clear: A's wait is let go unanswered; A's next query gets its own reply.
    endless_test(a)
    a.send("*OPC?")
    check(not a.pending(0.3), "A waits again")
    a.send("*DCL")
    idn = a.query("*IDN?")
    OUT["after_dcl"] = idn
    check(idn.startswith("granlab,"), f"after *DCL, A's next reply is its own: {idn!r}")
    check(a.query("FRAM:STAT?") == "TESTING", "a device clear leaves the test running")

    # 3. A hangs up in *OPC?: nothing stays held; a new client waits and is answered.
    a.send("*OPC?")
    time.sleep(0.2)
    a.close()
    c = Link(ports["instron"])
    check(c.query("FRAM:STAT?") == "TESTING", "the lab goes on after A hangs up")
    c.send("*OPC?")
    b.send("TEST:STOP")
    check(c.read() == "1", "a new client's *OPC? ends with the test")
    check(errors(b) == [], "no error left in the queue")
    b.close()
    c.close()


def case_fds(ports):
    socks, refused = [], 0
    for _ in range(120):
        try:
            socks.append(connect(ports["instron"], timeout=2.0))
        except OSError:
            refused += 1
    OUT["opened"] = len(socks)
    OUT["refused"] = refused
    for s in socks:
        s.close()
    # The server takes the backlog as descriptors come free, then answers new clients.
    deadline = time.time() + 30.0
    while True:
        try:
            link = Link(ports["instron"], timeout=5.0)
            OUT["idn"] = link.query("*IDN?")
            link.close()
            break
        except (OSError, EOFError) as e:
            check(time.time() < deadline, f"the Instron port answers again: {e}")
            time.sleep(0.2)


# Queries every twin answers, and lines whose replies (if any) the soak does not wait for:
# settings, queries of another twin's commands and bad lines (errors are queued, never
# replied), over-long lines, device clears.
SOAK_QUERIES = ["*IDN?", "*ESR?", "*STB?", "SYST:ERR?", "SYST:ERR:COUN?", "*OPC?",
                "*OPC?;*IDN?;SYST:ERR?", "DATA:RATE?"]
SOAK_LINES = [
    "*CLS", "*DCL", "FRAM:STAT?", "CROS:POS?", "MEAS:LOAD?", "CROS:SPE 5 MM/MIN",
    "SHAK:STAT?", "SOUR:FREQ 20 HZ", "POUR:STAT?", "MOUL:STAT?", "DATA:RATE 100 HZ", "*IDN",
    "FOO:BAR?", "CROS:SPE 1e9 MM/MIN", "SOUR:FREQ banana", "POUR:COUN -3", ":::", "x" * 2000,
]


def case_soak(ports, seconds):
    """Short-lived connections with random valid and invalid lines, from 8 threads."""
    import random

    stop = time.time() + seconds
    counts, lock = {"connections": 0, "lines": 0, "replies": 0, "errors": []}, threading.Lock()

    def worker(seed):
        rng = random.Random(seed)
        while time.time() < stop:
            port = rng.choice(list(ports.values()))
            try:
                s = connect(port, timeout=10.0)
                sent = replied = 0
                for _ in range(rng.randint(1, 12)):
                    r = rng.random()
                    if r < 0.05:
                        s.sendall(bytes(rng.randrange(256) for _ in range(rng.randint(1, 200))))
                        s.sendall(b"\n")
                        continue
                    if rng.random() < 0.5:
                        s.sendall((rng.choice(SOAK_LINES) + "\n").encode())
                        sent += 1
                        continue
                    # A query every twin answers: read its reply (any earlier replies
                    # first: the lines before it may have had queries of their own).
                    s.sendall(b"*DCL\n" if rng.random() < 0.1 else b"")
                    s.sendall((rng.choice(SOAK_QUERIES) + "\n").encode())
                    s.sendall(b"*IDN?\n")
                    sent += 2
                    buf = b""
                    while b"granlab," not in buf or not buf.endswith(b"\n"):
                        data = s.recv(4096)
                        if not data:
                            raise EOFError("closed by the server")
                        buf += data
                    replied += 1
                if rng.random() < 0.3:
                    # Hang up abruptly (RST), maybe with a reply or an *OPC? pending.
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
                s.close()
                with lock:
                    counts["connections"] += 1
                    counts["lines"] += sent
                    counts["replies"] += replied
            except (OSError, EOFError) as e:
                with lock:
                    if len(counts["errors"]) < 10:
                        counts["errors"].append(repr(e))

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    OUT.update(counts)
    check(not counts["errors"], f"every connection was served: {counts['errors']}")


def main():
    case = sys.argv[1]
    if case == "soak":
        ports = dict(zip(["instron", "shaker", "clamshell"], map(int, sys.argv[2:5])))
        case_soak(ports, float(sys.argv[5]))
        all_answer(ports)
        OUT["ok"] = True
        print(json.dumps(OUT))
        return
    ports = {
        "instron": int(sys.argv[2]),
        "shaker": int(sys.argv[3]),
        "clamshell": int(sys.argv[4]),
    }
    {"commands": case_commands, "opc": case_opc, "fds": case_fds}[case](ports)
    all_answer(ports)
    OUT["ok"] = True
    print(json.dumps(OUT))


if __name__ == "__main__":
    main()
