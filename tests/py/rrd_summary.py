"""Summarise a Rerun recording as JSON: per entity path, the rows, whether it
is static, its timelines and its components. Used by tests/tests/recording.rs
to check what `twin run --rrd` wrote, with the Rerun SDK's own reader."""

import json
import sys

import rerun.experimental as rx


def summarise(path):
    out = {}
    for chunk in rx.RrdReader(path).store().stream():
        e = out.setdefault(str(chunk.entity_path), {"rows": 0, "static": False, "timelines": [], "components": []})
        e["rows"] += chunk.num_rows
        e["static"] = e["static"] or bool(chunk.is_static)
        e["timelines"] = sorted(set(e["timelines"]) | set(chunk.timeline_names))
        batch = chunk.to_record_batch()
        names = [f.name for f in batch.schema]
        e["components"] = sorted(set(e["components"]) | {n for n in names if ":" in n})
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: rrd_summary.py FILE.rrd")
    json.dump(summarise(sys.argv[1]), sys.stdout, indent=1, sort_keys=True)
