"""What the sub-commands share: the parser class (one help layout, usage errors in one line), the
options that mean the same thing everywhere (each defined once here: one spelling, one help text),
the check that refuses to replace an output without --force, and one message format for every bad
value."""

from __future__ import annotations

import argparse
import copy
import os
import sys
from pathlib import Path

from ..errors import SupsafeError
from ..output_dir import check_output_location
from ..safety.kernel import load_kernel

KERNEL_PROFILES = ("robust", "paper")

#: old spellings that still work, are left out of the help, and print a note when used
DEPRECATED_ALIASES = {"--profile": "--kernel-profile", "--output": "--out"}

# The help text of each shared option, written once.
MAP_HELP = "shipped map name or map_server yaml"
KERNEL_PROFILE_HELP = "viability-kernel profile, robust: sound, paper: the authors' choices"
KERNEL_FILE_HELP = "use this kernel file (built for the map) instead of building or reusing the cached one"
MAX_SPEED_HELP = ("the agent chooses its speed in [0, M_PER_S] (a 2-D action, the speed in the observation) and the "
                  "supervisor checks it with a kernel of (steering, speed) modes up to M_PER_S, built once per map and "
                  "parameters (default: the paper's constant 2 m/s)")
SPEEDS_HELP = "with --max-speed: speed levels of the kernel up to it (default: one per 0.5 m/s, at least 2)"
MU_HELP = "with --max-speed: friction of the floor the speed kernel assumes (default: the vehicle model's)"
MODES_HELP = "steering levels of the kernel (with --max-speed: per speed level)"
#: what an absent --modes means where the command builds the kernel it trains with (train, demo)
TRAINED_MODES_DEFAULT = "the profile's; robust at constant speed: chosen for the map; with --kernel: the file's"
#: --max-speed where the agent steers only (the online loop: the ROS 2 node, `bench online`)
CAR_MAX_SPEED_HELP = ("supervise over a kernel of (steering, speed) modes up to M_PER_S: the car drives at M_PER_S "
                      "and the supervisor slows it down where it must, stops it and moves it off again (the online "
                      "agent steers only)")
SEED_HELP = "random seed"
JSON_HELP = "end with one JSON object of the figures"
FORCE_HELP = "replace an existing output (in a folder: only the files supsafe writes there)"
EXTRACT_CENTERLINE_HELP = ("for a map without a centerline csv: extract one from its free space (as `supsafe map "
                           "centerline` does) and keep it in the cache, beside the kernels (the map folder may be "
                           "read-only); later commands on the map find it there")
DESPECKLE_HELP = ("treat isolated blobs of at most CELLS non-drivable cells in the map's free space (not touching a "
                  "wall, unknown space or the image edge) as SLAM noise and make them drivable; walls and larger "
                  "obstacles stay exactly as they are. Such a blob may be a real thin obstacle (a chair leg) that "
                  "the supervisor then ignores (default: the map yaml's despeckle, else 0: off)")


class HelpFormatter(argparse.HelpFormatter):
    """argparse's layout, leaving out the deprecated aliases."""

    def _format_action_invocation(self, action: argparse.Action) -> str:
        if not any(s in DEPRECATED_ALIASES for s in action.option_strings):
            return super()._format_action_invocation(action)
        shown = copy.copy(action)
        shown.option_strings = [s for s in action.option_strings if s not in DEPRECATED_ALIASES]
        return super()._format_action_invocation(shown)


class CommandParser(argparse.ArgumentParser):
    """The parser of `supsafe` and of every sub-command: a usage error is one line on stderr and exit
    status 2, like every other supsafe error (argparse would print the whole usage first)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Store(argparse.Action):
    """argparse's plain store, with a note on stderr when a deprecated alias was typed."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if option_string in DEPRECATED_ALIASES:
            print(f"supsafe: note: {option_string} is deprecated; use {DEPRECATED_ALIASES[option_string]}",
                  file=sys.stderr)
        setattr(namespace, self.dest, values)


def _default_text(default_text: str | None) -> str:
    return " (default: %(default)s)" if default_text is None else f" (default: {default_text})"


# ---- the shared options


def add_map(parser: argparse.ArgumentParser, *, positional: bool = False, required: bool = False,
            default: str | None = None, default_text: str | None = None, help: str = MAP_HELP) -> None:
    """``MAP`` (positional) or ``--map MAP``. ``default_text`` says what an absent option means when
    the default is computed later (None: the parser's default is shown)."""
    if positional:
        parser.add_argument("map", metavar="MAP", help=help)
    elif required:
        parser.add_argument("--map", required=True, metavar="MAP", help=help)
    else:
        parser.add_argument("--map", default=default, metavar="MAP", help=help + _default_text(default_text))


def add_kernel_options(parser: argparse.ArgumentParser, *, profile_default: str | None = "robust",
                       profile_default_text: str | None = None, kernel_file: bool = True,
                       profile_aliases: tuple = ()) -> None:
    """``--kernel-profile {robust,paper}`` and, where the command uses a kernel, ``--kernel FILE``."""
    parser.add_argument("--kernel-profile", *profile_aliases, dest="kernel_profile", action=_Store,
                        type=kernel_profile_option, choices=KERNEL_PROFILES, default=profile_default,
                        help=KERNEL_PROFILE_HELP + _default_text(profile_default_text))
    if kernel_file:
        parser.add_argument("--kernel", metavar="FILE", default=None, help=KERNEL_FILE_HELP)


def add_speed_options(parser: argparse.ArgumentParser, *, default_text: str | None = None,
                      help: str = MAX_SPEED_HELP) -> None:
    """``--max-speed M_PER_S [--speeds N] [--mu MU]``: an agent that chooses its speed and its speed kernel
    (checked by :func:`speed_options`). ``default_text`` says what an absent --max-speed means; ``help``
    replaces what --max-speed does where the command's agent does not choose its speed."""
    parser.add_argument("--max-speed", default=None, metavar="M_PER_S",
                        help=help if default_text is None else help.rsplit(" (default", 1)[0]
                        + f" (default: {default_text})")
    parser.add_argument("--speeds", default=None, metavar="N", help=SPEEDS_HELP)
    parser.add_argument("--mu", default=None, metavar="MU", help=MU_HELP)


def add_modes(parser: argparse.ArgumentParser, *, default_text: str = "the profile's") -> None:
    """``--modes N``: the kernel's steering levels (checked by :func:`modes_option`)."""
    parser.add_argument("--modes", default=None, metavar="N", help=MODES_HELP + _default_text(default_text))


def add_out(parser: argparse.ArgumentParser, what: str, *, metavar: str = "DIR", required: bool = True,
            default: str | None = None, default_text: str | None = None) -> None:
    """``-o/--out``: where the command writes (``what`` says what that is); ``--output`` is the old
    spelling of some commands."""
    help_text = what if required else what + _default_text(default_text)
    parser.add_argument("-o", "--out", "--output", dest="out", action=_Store, required=required, default=default,
                        metavar=metavar, help=help_text)


def add_seed(parser: argparse.ArgumentParser, default="0", default_text: str | None = None, type=None) -> None:
    """``--seed N``; the value is checked by the command (:func:`int_option`) unless ``type`` is given."""
    parser.add_argument("--seed", default=default, type=type, metavar="N", help=SEED_HELP + _default_text(default_text))


def add_steps(parser: argparse.ArgumentParser, what: str, default=None, default_text: str | None = None,
              type=None) -> None:
    """``--steps N``: how many steps of ``what`` (checked by the command unless ``type`` is given)."""
    parser.add_argument("--steps", default=default, type=type, metavar="N", help=what + _default_text(default_text))


def add_json(parser: argparse.ArgumentParser, help: str = JSON_HELP) -> None:
    parser.add_argument("--json", action="store_true", help=help)


def add_force(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", action="store_true", help=FORCE_HELP)


def add_extract_centerline(parser: argparse.ArgumentParser) -> None:
    """``--extract-centerline``, on the commands that need a centerline; the command calls
    :func:`extract_centerline_if_asked` before it loads the map."""
    parser.add_argument("--extract-centerline", action="store_true", help=EXTRACT_CENTERLINE_HELP)


def add_despeckle(parser: argparse.ArgumentParser) -> None:
    """``--despeckle CELLS``, on the commands that load a map for a kernel or a centerline; the value
    (:func:`despeckle_option`) goes to load_map's ``despeckle``."""
    parser.add_argument("--despeckle", default=None, metavar="CELLS", help=DESPECKLE_HELP)


# ---- checks


def kernel_profile_option(text: str) -> str:
    """``--kernel-profile``: one of KERNEL_PROFILES (the message names the choices)."""
    if text not in KERNEL_PROFILES:
        raise argparse.ArgumentTypeError(f"unknown kernel profile '{text}' (expected robust or paper)")
    return text


def load_kernel_option(path, track_map, profile: str | None):
    """``--kernel FILE``: the kernel in FILE, which must have been built for ``track_map`` (and, when
    ``--kernel-profile`` is given too, with that profile)."""
    kernel = load_kernel(path, track_map)
    found = kernel.params.to_dict()["profile"]
    if profile is not None and profile != found:
        raise SupsafeError(f"{path}: a {found} kernel, not {profile} (--kernel-profile)")
    return kernel


def kernel_max_speed(path, kernel, max_speed: float | None) -> float | None:
    """The agent's top speed with ``--kernel FILE``: a kernel of speed modes gives its top speed (``--max-speed``,
    when given, must be it); a constant-speed kernel refuses ``--max-speed``."""
    if kernel.params.speeds >= 2:
        top = float(kernel.params.speed)
        if max_speed is not None and abs(max_speed - top) > 1e-9:
            raise SupsafeError(f"{path}: a kernel of speed modes up to {top:g} m/s, not {max_speed:g} (--max-speed)")
        return top
    if max_speed is not None:
        raise SupsafeError(f"{path}: a constant-speed kernel ({kernel.params.speed:g} m/s): --max-speed needs a "
                           "kernel of speed modes (supsafe kernel build --max-speed)")
    return None


def refuse_modes_with_kernel_file(kernel_file, modes: int | None) -> None:
    """``--modes`` builds a kernel: refused with ``--kernel FILE``, which holds its own (as on ros2 and bench)."""
    if kernel_file is not None and modes is not None:
        raise SupsafeError("--modes: a kernel file (--kernel) holds its own parameters")


def refuse_to_replace(path, force: bool) -> None:
    """Raise unless writing ``path`` replaces nothing or ``force`` is given: an existing file, or a
    folder that is not empty; and unless ``path`` can be written at all (output_dir.check_output_location).
    Commands call it before any work."""
    if path is None:
        return
    p = Path(os.fspath(path))
    if not force:
        if p.is_dir():
            if any(p.iterdir()):
                raise SupsafeError(f"{p}: exists and is not empty; use --force to replace it")
        elif p.exists():
            raise SupsafeError(f"{p}: exists; use --force to replace it")
    check_output_location(p)


def extract_centerline_if_asked(args: argparse.Namespace, map_name_or_path, *, despeckle: int | None = None) -> None:
    """With ``--extract-centerline`` and a map without a centerline: extract it into the cache (one
    line on stderr says where), so the command's own load_map finds it; from the map loaded with
    ``despeckle`` (default: ``--despeckle``), as the command loads it."""
    if not getattr(args, "extract_centerline", False):
        return
    from ..track.centerline_cache import ensure_centerline  # scipy and scikit-image: only when asked

    if despeckle is None:
        despeckle = despeckle_option(args)
    path, made = ensure_centerline(map_name_or_path, despeckle=despeckle)
    if made:
        print(f"supsafe: extracted the centerline of {map_name_or_path} into {path}", file=sys.stderr, flush=True)


def despeckle_option(args: argparse.Namespace) -> int | None:
    """``--despeckle``: a number of cells >= 0, or None when not given (the map yaml's then)."""
    return optional_int_option("despeckle", getattr(args, "despeckle", None), minimum=0)


def speed_options(args: argparse.Namespace) -> tuple:
    """``(max_speed, speeds, mu)`` of :func:`add_speed_options` (None where not given); --speeds and --mu
    need --max-speed."""
    max_speed = positive_float_option("max-speed", args.max_speed)
    speeds = optional_int_option("speeds", args.speeds, minimum=2)
    mu = positive_float_option("mu", args.mu)
    if max_speed is None and (speeds is not None or mu is not None):
        given = "--speeds" if speeds is not None else "--mu"
        raise SupsafeError(f"{given} is the speed kernel's: give --max-speed too")
    return max_speed, speeds, mu


def modes_option(args: argparse.Namespace) -> int | None:
    """``--modes``: a positive number of steering levels, or None when not given (the kernel checks the rest)."""
    return optional_int_option("modes", getattr(args, "modes", None))


def kernel_settings(args: argparse.Namespace) -> dict:
    """``max_speed``, ``speeds``, ``mu`` (:func:`speed_options`) and ``modes`` (:func:`modes_option`), None
    where not given: the keyword arguments of :func:`supsafe.online.car.car_kernel_params`."""
    max_speed, speeds, mu = speed_options(args)
    return {"max_speed": max_speed, "speeds": speeds, "mu": mu, "modes": modes_option(args)}


def _number_option(name: str, text, in_range, wanted: str) -> float | None:
    """``text`` as a finite number for which ``in_range`` holds, None when not given, or a SupsafeError
    naming ``--name`` and what it must be."""
    if text is None:
        return None
    try:
        value = float(text)
    except (TypeError, ValueError):
        value = float("nan")
    if not (value < float("inf") and in_range(value)):
        raise SupsafeError(f"--{name} must be {wanted}, got {text!r}")
    return value


def non_negative_float_option(name: str, text) -> float | None:
    """``text`` as a finite number >= 0, None when not given, or a SupsafeError naming ``--name``."""
    return _number_option(name, text, lambda v: v >= 0.0, "a number >= 0")


def positive_float_option(name: str, text) -> float | None:
    """``text`` as a finite number > 0, None when not given, or a SupsafeError naming ``--name``."""
    return _number_option(name, text, lambda v: v > 0.0, "a positive number")


def int_option(name: str, text, minimum: int = 1) -> int:
    """`text` as an integer ≥ `minimum`, or a SupsafeError naming the option `--name`."""
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise SupsafeError(f"--{name} must be an integer, got {text!r}") from None
    if value < minimum:
        wanted = {1: "a positive integer", 0: "a non-negative integer"}.get(minimum, f">= {minimum}")
        raise SupsafeError(f"--{name} must be {wanted}, got {value}")
    return value


def optional_int_option(name: str, text, minimum: int = 1) -> int | None:
    """int_option, or None when the option was not given."""
    return None if text is None else int_option(name, text, minimum)
