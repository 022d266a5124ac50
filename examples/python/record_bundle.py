"""Make a driver bundle: a short supervised drive recorded on a map, with the map as PGM + yaml, its
centerline and the kernel file — the input of examples/cpp/kernel_driver.cpp and of its Python twin
examples/python/kernel_driver.py.

    python examples/python/record_bundle.py OUT_DIR [--map lab17] [--ticks 200] [--profile paper] [--seed 0]

The drive: a fresh (untrained) TD3 agent proposes the steering, the supervisor (the kernel's
profile, f1tenth_gym's vehicle parameters) checks it, the nominal simulator runs it, at 10 Hz of
simulated time (nothing waits). The recording holds what the supervisor saw and decided, so a
driver that loads the same map and kernel reproduces every decision.
"""

import argparse

from supsafe import _core
from supsafe.online.config import OnlineConfig
from supsafe.online.driver import SimulatedClock
from supsafe.online.recording import export_driver_bundle
from supsafe.online.trainer import OnlineTrainer
from supsafe.rl.td3 import TD3, TD3Config
from supsafe.safety.kernel import kernel_params
from supsafe.sim.env import F1TenthEnv
from supsafe.track.maps import load_map


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out_dir")
    ap.add_argument("--map", default="lab17")
    ap.add_argument("--ticks", type=int, default=200)
    ap.add_argument("--profile", choices=("paper", "robust"), default="paper")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    track = load_map(args.map, require_centerline=True)
    kernel = _core.ViabilityKernel.build(track.grid, kernel_params(args.profile))
    supervisor = _core.Supervisor(kernel, track.centerline)
    agent = TD3(20, 1, TD3Config.car(learning_starts=0, seed=args.seed))
    clock = SimulatedClock()
    trainer = OnlineTrainer(agent, supervisor, track.centerline, OnlineConfig(train=False), clock=clock)
    env = F1TenthEnv(track_map=track, time_limit=None)
    obs, _ = env.reset(seed=args.seed, options={"speed": 2.0})
    for _ in range(args.ticks):
        trainer.observe_scan(obs, clock())
        trainer.observe_state(env.vehicle_state(), clock())
        cmd = trainer.tick()
        obs, _, crashed, _, _ = env.step_command(cmd.steer, cmd.speed)
        if crashed:
            raise SystemExit("the supervised car crashed: this would be a supervisor bug")
        clock.sleep(0.1)
    paths = export_driver_bundle(track, args.out_dir, kernel=kernel, step_log=trainer.step_log())
    s = trainer.summary()
    print(f"{s['steps']} ticks, {s['interventions']} interventions; wrote " + ", ".join(str(p) for p in paths.values()))


if __name__ == "__main__":
    main()
