"""Tabulates and plots the stand map from the recordings of scripts/stand-map.sh, or of
the campaign campaigns/stand-map.toml.

    python3 scripts/stand_map.py OUT_DIR TABLE.md PLOT.png

OUT_DIR is the script's folder (NAME.mcap and NAME.log side by side) or the campaign's
(its manifest.json names the runs: recordings/ID.mcap, logs/ID.log). For every recording:
the procedure's marks (pour: shape and count; prestrain: the
pre-strain; unmould: particles lost, particles beyond the mould's radius, whether the column
stood, how far the platen came down to re-seat) read with the official `mcap` reader, and
from NAME.log the run's last line (wall time, result). Writes the table between the markers
`<!-- stand-map -->` and `<!-- /stand-map -->` of TABLE.md (the rest of the file is kept),
and a bar plot of the share of particles lost per run.

The table accumulates: a row already in TABLE.md whose run has no recording in OUT_DIR (one
made in an earlier session, whose recording is gone) is kept, and a run recorded in OUT_DIR
replaces its row; the rows are in the order of the runs' names.
"""

import json
import pathlib
import re
import sys

from mcap.reader import make_reader


def marks(path):
    """The procedure's marks of a recording, by name (the last of each)."""
    found = {}
    with open(path, "rb") as f:
        for _, _, msg in make_reader(f).iter_messages(topics=["/procedure/mark"]):
            m = json.loads(msg.data)
            found[m.get("name")] = m.get("values", m)
    return found


def last_line(log):
    """wall_s and result of the run's final line (empty when the log has none)."""
    if not log.exists():
        return {}
    lines = [l for l in log.read_text(errors="replace").splitlines() if l.startswith("procedure=")]
    if not lines:
        return {}
    return dict(re.findall(r"(\w+)=(\S+)", lines[-1]))


def recordings(out):
    """(recording, log) of every run in OUT_DIR: a campaign's, in its manifest's order, or
    the script's, by name."""
    out = pathlib.Path(out)
    manifest = out / "manifest.json"
    if manifest.exists():
        for run in json.loads(manifest.read_text())["runs"]:
            rec = out / "recordings" / f"{run['id']}.mcap"
            if rec.exists():
                yield rec, out / "logs" / f"{run['id']}.log"
        return
    for path in sorted(out.glob("*.mcap")):
        yield path, path.with_suffix(".log")


COLUMNS = ["run", "shape", "count", "eps0", "lost", "pct", "spread", "standing", "sag", "wall_s", "result"]
START, STOP = "<!-- stand-map -->", "<!-- /stand-map -->"


def table_rows(text):
    """The rows of the table between the markers of TABLE.md's text, as main makes them."""
    if START not in text or STOP not in text:
        return []
    rows = []
    for line in text[text.index(START) + len(START):text.index(STOP)].splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != len(COLUMNS) or cells[0] in ("run", "") or set(cells[0]) <= set("-"):
            continue
        r = dict(zip(COLUMNS, cells))
        r["share"] = float(r["pct"]) / 100 if r["pct"] else None
        rows.append(r)
    return rows


def main(out, table, plot):
    rows = []
    for path, log in recordings(out):
        try:
            m = marks(path)
        except Exception as e:  # a damaged recording: say so, keep the others
            print(f"{path}: not readable ({e}); run `granlab recover` on it", file=sys.stderr)
            continue
        pour, un = m.get("pour", {}), m.get("unmould")
        end = last_line(log)
        count = int(pour.get("count", 0))
        row = {
            "run": path.stem,
            "shape": pour.get("shape", "?"),
            "count": count,
            "eps0": m.get("prestrain", {}).get("target", ""),
            "wall_s": end.get("wall_s", ""),
            "result": end.get("result", "?"),
        }
        if un is None:
            row.update(lost="", share=None, spread="", standing="not reached", sag="")
        else:
            lost = int(un["lost"])
            row.update(
                lost=lost,
                share=lost / count if count else None,
                spread=un.get("spread", ""),
                standing="yes" if un["standing"] else "no",
                sag=f"{float(un['sag_mm']):.2f}",
            )
        rows.append(row)
    text = pathlib.Path(table).read_text() if pathlib.Path(table).exists() else f"{START}\n{STOP}\n"
    made = {r["run"] for r in rows}
    rows += [r for r in table_rows(text) if r["run"] not in made]
    rows.sort(key=lambda r: r["run"])
    head = "| run | shape | particles | pre-strain | lost | lost % | beyond R | stands | re-seat [mm] | wall [s] | result |\n"
    head += "|---|---|---|---|---|---|---|---|---|---|---|\n"
    for r in rows:
        if "pct" not in r:
            r["pct"] = "" if r["share"] is None else f"{100 * r['share']:.1f}"
    body = "".join(
        f"| {r['run']} | {r['shape']} | {r['count']} | {r['eps0']} | {r['lost']} | "
        f"{r['pct']} | {r['spread']} | "
        f"{r['standing']} | {r['sag']} | {r['wall_s']} | {r['result']} |\n"
        for r in rows
    )
    a, b = text.index(START) + len(START), text.index(STOP)
    pathlib.Path(table).write_text(text[:a] + "\n" + head + body + text[b:])

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(6, 0.55 * len(rows)), 4))
    xs = range(len(rows))
    share = [100 * (r["share"] or 0) for r in rows]
    colours = ["tab:green" if r["standing"] == "yes" else "tab:red" for r in rows]
    ax.bar(xs, share, color=colours)
    for x, r in zip(xs, rows):
        if r["standing"] == "not reached":
            # The run ended before un-moulding: say how.
            ax.text(x, 1, r["result"], rotation=90, ha="center", va="bottom", color="tab:gray")
    ax.set_xticks(list(xs), [r["run"] for r in rows], rotation=60, ha="right")
    ax.set_ylabel("particles lost at un-moulding [%]")
    ax.set_title("Full rig (50 x 100 mm): green stands, red does not, grey text: ended before un-moulding")
    fig.tight_layout()
    fig.savefig(plot, dpi=100)
    print(f"{len(rows)} runs: {table}, {plot}")


if __name__ == "__main__":
    main(*sys.argv[1:4])
