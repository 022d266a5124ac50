"""Counts of a training run's bag (``supsafe train --log-format mcap``) read with the mcap reader's
ROS 2 decoder, against the run's own summary and, with ``--log``, the per-step log of the same run
logged as CSV: messages per topic, whether every step has its scan, pose, command and decision once,
interventions, updates, episodes. Prints one JSON object.

    python3 benchmarks/bag_counts.py RUN_DIR [--log CSV_RUN_DIR]
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from supsafe.rl.step_log import LOG_COLUMNS, read_log

STEP_TOPICS = ("/scan", "/odom", "/drive", "/supsafe/decision")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--log", type=Path, default=None, help="the same run logged as CSV, to compare with")
    args = parser.parse_args()
    summary = json.loads((args.run / "summary.json").read_text())
    counts: collections.Counter = collections.Counter()
    steps = collections.defaultdict(list)
    events: collections.Counter = collections.Counter()
    interventions = 0
    with open(args.run / "log.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic in STEP_TOPICS:
                steps[channel.topic].append(message.sequence)
            if channel.topic == "/supsafe/decision":
                interventions += bool(decoded.intervened)
            elif channel.topic == "/supsafe/events":
                events[decoded.kind] += decoded.count
    n = summary["steps"]
    out = {
        "steps": n, "messages": dict(counts), "mcap_bytes": (args.run / "log.mcap").stat().st_size,
        "every_step_once": all(sorted(steps[t]) == list(range(n)) for t in STEP_TOPICS),
        "interventions": {"decisions": interventions, "events": events["intervention"],
                          "summary": summary["interventions"]},
        "updates": {"events": events["update"], "summary": summary["updates"]},
        "episodes": {"events": events["episode_end"], "summary": summary["episodes"]},
    }
    if args.log is not None:
        bag, csv = read_log(args.run), read_log(args.log)
        out["log_columns_equal"] = bool(len(bag["step"]) == len(csv["step"]) and all(
            np.array_equal(bag[c], csv[c]) if c == "status" else np.allclose(bag[c], csv[c], atol=1e-6, equal_nan=True)
            for c in LOG_COLUMNS))
        out["csv_interventions"] = int(csv["intervened"].sum())
    print(json.dumps(out))


if __name__ == "__main__":
    main()
