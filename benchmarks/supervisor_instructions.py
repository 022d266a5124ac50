"""The supervisor check's cost in instructions, for comparing builds on a machine whose timings swing
between processes (issue 12's latency target; docs/results.md, "The rollout's own cost").

    valgrind --tool=callgrind --instr-atstart=no --callgrind-out-file=OUT \\
        "$(python3 -c 'import sys; print(sys.executable)')" benchmarks/supervisor_instructions.py \\
        [--map lab17] [--max-speed 2] [--modes 9] [--calls 4096]
    callgrind_annotate OUT | grep -E 'supsafe|libm|/math/'

Run it under callgrind with the interpreter's own path (a pyenv shim is a shell script: callgrind
would measure the shell). The script builds (or loads from the kernel cache) the speed kernel, makes
the inputs (a supervised random agent's decisions, as `supsafe bench supervisor`), then switches
callgrind's instrumentation on for itself (`callgrind_control -i on PID`) and runs the timed calls
only; without callgrind it just runs them. Sum the Ir of the supsafe and libm functions for the
figure of one build.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys

from supsafe import _core
from supsafe.bench.supervisor import supervised_drive
from supsafe.rl.train_config import speed_kernel_params
from supsafe.safety.kernel_cache import get_kernel
from supsafe.track.maps import load_map


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", default="lab17")
    parser.add_argument("--max-speed", type=float, default=2.0)
    parser.add_argument("--modes", type=int, default=9)
    parser.add_argument("--calls", type=int, default=4096)
    args = parser.parse_args(argv)
    track = load_map(args.map, require_centerline=True)
    kernel, _ = get_kernel(track, speed_kernel_params(args.max_speed, None, None, modes=args.modes),
                           say=lambda line: print(line, file=sys.stderr, flush=True))
    supervisor = _core.Supervisor(kernel, track.centerline)
    states, actions = supervised_drive(track, supervisor, 4096, 0)
    control = shutil.which("callgrind_control")
    if control is not None:
        # Prints an error and changes nothing when this process does not run under callgrind.
        subprocess.run([control, "-i", "on", str(os.getpid())], check=False, capture_output=True)
    result = _core.time_supervisor(supervisor, states, actions, args.calls)
    print(f"{result['calls']} calls, {result['intervened']} interventions")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
