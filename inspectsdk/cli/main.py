"""The ``inspectsdk`` command line: ``inspectsdk plan pen_holder``, ``inspectsdk parts list``.

Every argument is checked before any heavy work. Exit codes:

- 0: done.
- 1: an internal error (a bug: please report it; ``-v`` prints the traceback).
- 2: bad input, or a failure the message explains; nothing is written.
- 3: the plan is incomplete (a pass stopped early) or its scan has no valid point: the
  metrics, the scan and the report are written for inspection, no robot program.
- 130: interrupted (Ctrl-C); 143: terminated (SIGTERM). Temporary files are removed and no
  output is changed.

``plan --out DIR`` writes into DIR file by file and never deletes or overwrites a file that
inspectsdk did not write there (:class:`~inspectsdk.outputs.OutputFolder`).
"""

from __future__ import annotations

import argparse
import logging
import re
import signal
import sys
import traceback
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

from ..errors import InspectError
from ..part import FORMATS, UNITS_M
from ..planner import PITCH_SMOOTHING
from .commands import cmd_batch, cmd_evaluate, cmd_parts, cmd_robots, cmd_train
from .common import (
    EXIT_ERROR,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    MAX_PROFILES,
    count,
    seed_list,
    sigma,
)
from .place import cmd_place
from .plan import cmd_plan

log = logging.getLogger("inspectsdk.cli")


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` runs."""


def _passes_argument(parser: argparse.ArgumentParser) -> None:
    """``--passes``: how plan and place lay the scan passes."""
    parser.add_argument(
        "--passes",
        choices=["coverage", "default", "boustrophedon", "centre"],
        default="coverage",
        help="how to lay the scan passes: coverage (default), views and rasters planned from "
        "the mesh to cover what the sensor can see; default, the paper's (a raster from above "
        "where the part is wider than two laser lines, else one centre pass); boustrophedon, "
        "a raster from above; centre, one pass",
    )


def _robot_arguments(p: argparse.ArgumentParser) -> None:
    """The robot's kinematics, the part's placement and the table, for plan and place."""
    p.add_argument(
        "--kinematics",
        help="kinematics plugin (default: the robot's own choice, ur-analytic for UR arms)",
    )
    p.add_argument(
        "--part-pose",
        help="part in the robot base frame: x,y,z[,r,p,y] m, deg (default: the best placement "
        "that a search finds)",
    )
    p.add_argument(
        "--table-z",
        type=float,
        default=0.0,
        help="height of the table top in the robot base frame [m], an obstacle (default 0); "
        "the planner keeps the sensor housing above it (under an upright --part-pose; else "
        "above the part's lowest point)",
    )
    p.add_argument(
        "--setups",
        type=int,
        choices=(1, 2, 3, 4),
        default=None,
        help="with a robot: where no one placement lets it scan the whole plan, split the "
        "passes in up to this many setups, the part moved between them (the passes the "
        "closest placement reaches, then the rest; else either side along the part; else by "
        "view), each with its own placement (plan: and robot program, "
        "setup1_program.script, …; default 4, or 1 with --part-pose; 1: one placement or "
        "none)",
    )


def _part_arguments(p: argparse.ArgumentParser) -> None:
    """The part and scan-sampling arguments that plan and evaluate share."""
    p.add_argument("part", help="a mesh file (STL, OBJ, PLY) or a built-in part name")
    p.add_argument(
        "--units",
        choices=list(UNITS_M),
        help="units of a mesh file (default mm); a part outside 5 mm..5 m is refused unless "
        "--units is given with --force-size",
    )
    p.add_argument(
        "--force-size", action="store_true", help="accept a part outside 5 mm..5 m (with --units)"
    )
    p.add_argument("--n-points", type=count(2), help="rays per profile (default 2048)")
    p.add_argument("--seed", type=count(0), default=0, help="noise seed (an integer >= 0)")
    p.add_argument(
        "--pitch-smoothing",
        type=sigma,
        default=PITCH_SMOOTHING,
        help="sigma in profiles of the Gaussian that smooths each closed-loop pass's pitch "
        f"(default {PITCH_SMOOTHING:g}; 0: the policy's own pitch)",
    )
    p.add_argument(
        "--no-roll",
        action="store_true",
        help="do not roll the sensor about its scan direction (the paper's two-DOF task: "
        "height and pitch only; --policy paper is the shipped policy so)",
    )
    p.add_argument(
        "--max-profiles",
        type=count(1),
        default=MAX_PROFILES,
        help=f"refuse passes that add up to more profiles (default {MAX_PROFILES:,})",
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="inspectsdk", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = p.add_subparsers(dest="command", required=True)
    plan = sub.add_parser("plan", help="plan and evaluate a scan of a part")
    _part_arguments(plan)
    plan.add_argument(
        "--policy",
        default="default",
        help="default (shipped RL policy, with the roll), paper (the same in the paper's "
        "two-DOF task), feedback, preview (feedback looking 5 mm ahead, on the median depth, "
        "its advance making up for pitch steps), straight, or a .onnx/.zip",
    )
    plan.add_argument(
        "--backend",
        default="embree",
        help="the ray caster that plans and scores: embree (built in) or an installed "
        "inspectsdk.simulators plugin (pybullet)",
    )
    plan.add_argument("--robot", default="ur3e", help="robot name, or none (default ur3e)")
    _robot_arguments(plan)
    _passes_argument(plan)
    plan.add_argument(
        "--direction",
        help="scan direction of a boustrophedon or centre pass: x, y or dx,dy,dz (part frame;"
        " default: the raster's raster_direction, X for a centre pass)",
    )
    plan.add_argument("--overlap", type=float, default=0.2, help="raster overlap, 0..1")
    plan.add_argument(
        "--fill",
        type=count(0),
        default=0,
        metavar="ROUNDS",
        help="with --passes coverage: rounds of fill passes over what the plan's scan leaves "
        "uncovered, each along a view and turn one sensor pose sees it from (3 is a good "
        "start; default 0: none)",
    )
    plan.add_argument(
        "--out",
        help="output folder (default out/PART): new, empty, or an earlier inspectsdk output; "
        "files inspectsdk did not write are never deleted or overwritten",
    )
    plan.add_argument(
        "--force",
        action="store_true",
        help="write into a folder that holds other files (still never replacing them)",
    )
    plan.add_argument(
        "--ply-stride",
        type=count(1),
        default=1,
        help="keep the points of every k-th ray in scan.ply (default 1: every valid point)",
    )
    plan.add_argument(
        "--cloud",
        default="ply",
        help="the scan's cloud formats, comma-separated: ply (default), pcd, e57 (one scan per "
        "pass with its pose; needs inspectsdk[formats])",
    )
    plan.add_argument(
        "--step-tolerance",
        type=float,
        default=0.01,
        help="a STEP part's tessellation tolerance [mm] (default 0.01)",
    )
    plan.add_argument("--no-report", action="store_true", help="skip the figures and HTML")
    plan.add_argument(
        "--allow-collisions",
        action="store_true",
        help="write the robot program even where the collision check finds a hit (the "
        "program then starts with a warning)",
    )
    plan.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="with --robot: place, solve, check and write the robot program even where a pass "
        "stopped early (it scans each pass up to where it stopped; the program then starts "
        "with a warning; exit 3); where no placement lets the robot scan the whole plan, the "
        "closest is taken, the poses the robot cannot take kept out",
    )
    plan.add_argument(
        "--no-robot-fit",
        action="store_true",
        help="with --robot: keep the plan as the planner made it (by default it is fitted to "
        "the robot: poses it cannot take kept out, each pass smoothed until the motion "
        "takes at most --time-factor × the sensor's time, within the scan's error bounds)",
    )
    plan.add_argument(
        "--time-factor",
        type=float,
        default=2.0,
        help="the robot fit's aim: each pass's motion at most this × the sensor's time "
        "(its profiles at the maximum profile rate; default 2)",
    )
    plan.add_argument(
        "--no-compare",
        action="store_true",
        help="the fast path: score the chosen policy only (the feedback and straight "
        "baselines are each a full noisy scan of the part, as long as the plan's own)",
    )
    plan.set_defaults(func=cmd_plan)
    pl = sub.add_parser(
        "place", help="search where a part goes on the table for a robot (reachability map)"
    )
    _part_arguments(pl)
    pl.add_argument("--robot", default="ur3e", help="robot name (default ur3e)")
    _robot_arguments(pl)
    pl.add_argument(
        "--policy", default="default", help="planner whose plan is placed (as for plan)"
    )
    _passes_argument(pl)
    pl.add_argument("--direction", help="as for plan")
    pl.add_argument("--overlap", type=float, default=0.2, help="raster overlap, 0..1")
    pl.add_argument("--out", help="output folder (default out/PART-place)")
    pl.add_argument("--force", action="store_true", help="as for plan")
    pl.add_argument("--top", type=count(1), default=3, help="working placements to find")
    pl.add_argument("--yaws", type=count(1), default=4, help="turns about z to try")
    pl.set_defaults(func=cmd_place)
    ev = sub.add_parser("evaluate", help="score planners on a part (full-resolution noisy scan)")
    _part_arguments(ev)
    ev.add_argument(
        "--policy",
        action="append",
        help="planner to score; repeat for several (default: default, feedback, preview, straight)",
    )
    ev.add_argument(
        "--backend",
        default="embree",
        help="the ray caster that plans and scores: embree (built in) or an installed "
        "inspectsdk.simulators plugin (pybullet)",
    )
    ev.add_argument("--json", help="also write the figures to this JSON file (strict JSON)")
    ev.set_defaults(func=cmd_evaluate)
    rb = sub.add_parser("robots", help="list installed robots, kinematics and simulators")
    rb.set_defaults(func=cmd_robots)
    tr = sub.add_parser("train", help="train a PPO policy with the shipped config")
    tr.add_argument("--out", default="runs/default", help="run folder (default runs/default)")
    tr.add_argument("--timesteps", type=count(1), help="override total timesteps")
    seeds = tr.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=count(0), default=None, help="override the seed (>= 0)")
    seeds.add_argument(
        "--seeds",
        type=seed_list,
        help="train once per seed (0,1,2) into OUT/seed<k>/, as Ray tasks where Ray is "
        "installed, and copy the run the held-out selection rule picks to OUT/",
    )
    tr.add_argument(
        "--selection",
        help="override how the exported checkpoint is chosen on held-out surfaces: metrics, "
        "reward or none",
    )
    tr.add_argument(
        "--roll",
        action="store_true",
        help="train with the roll: actions (dy, dz, dtheta, dphi), surfaces shaped across too",
    )
    tr.add_argument(
        "--backend",
        default="embree",
        help="the ray caster the training and its checkpoint selection scan with: embree "
        "(built in) or an installed inspectsdk.simulators plugin (pybullet)",
    )
    tr.add_argument("--no-eval", action="store_true", help="skip measuring the built-in parts")
    tr.add_argument(
        "--address",
        help="with --seeds: the Ray cluster to join (default: RAY_ADDRESS, else a local Ray)",
    )
    tr.add_argument("--no-ray", action="store_true", help="with --seeds: one run after another")
    tr.set_defaults(func=cmd_train)
    pp = sub.add_parser("parts", help="list or export the built-in parts")
    pp.add_argument("action", choices=["list", "export"])
    pp.add_argument("name", nargs="?")
    pp.add_argument("file", nargs="?", help=f"a {', '.join(FORMATS)} file (millimetres)")
    pp.set_defaults(func=cmd_parts)
    bt = sub.add_parser(
        "batch",
        help="plan many parts: each as `plan` would, into OUT/<name>/, as Ray tasks where Ray "
        "is installed",
    )
    bt.add_argument("parts", nargs="+", help="built-in part names or mesh files")
    bt.add_argument("--out", required=True, help="the batch's folder")
    bt.add_argument(
        "--plan-args",
        default="",
        help='arguments for each part\'s plan, quoted: "--robot none --no-compare"',
    )
    bt.add_argument(
        "--address", help="the Ray cluster to join (default: RAY_ADDRESS, else a local Ray)"
    )
    bt.add_argument("--workers", type=count(1), help="a local Ray's CPUs (default: all)")
    bt.add_argument("--no-ray", action="store_true", help="one part after another, here")
    bt.set_defaults(func=cmd_batch)
    return p


@contextmanager
def _cli_signals_and_warnings(verbose: bool) -> Iterator[None]:
    """SIGTERM raised as :class:`_Terminated` (so every cleanup runs), and warnings printed
    as one ``inspectsdk: warning:`` line each; both restored on exit."""

    def on_term(signum: int, frame: object) -> None:
        raise _Terminated

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        where = f" ({category.__name__}, {filename}:{lineno})" if verbose else ""
        print(f"inspectsdk: warning: {message}{where}", file=sys.stderr)

    in_main = _is_main_thread()
    old_term = signal.signal(signal.SIGTERM, on_term) if in_main else None
    old_show = warnings.showwarning
    warnings.showwarning = show
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.filterwarnings("ignore", category=DeprecationWarning, module="hppfcl")
            yield
    finally:
        warnings.showwarning = old_show
        if in_main:
            signal.signal(signal.SIGTERM, old_term)


def _signal_cause(exc: BaseException) -> BaseException | None:
    """The KeyboardInterrupt or :class:`_Terminated` that ``exc`` was raised from, if any:
    a signal that lands while a compiled (numba) loop runs comes out of its call as a
    SystemError ("returned a result with an exception set") caused by it."""
    seen = set()
    at: BaseException | None = exc
    while at is not None and id(at) not in seen:
        if isinstance(at, KeyboardInterrupt | _Terminated):
            return at
        seen.add(id(at))
        at = at.__cause__ or at.__context__
    return None


def _signalled_exit(exc: BaseException) -> int:
    """The exit of a run that a signal (``exc``) ended."""
    if isinstance(exc, _Terminated):
        print("inspectsdk: terminated; no output was changed", file=sys.stderr)
        return EXIT_TERMINATED
    print("inspectsdk: interrupted; no output was changed", file=sys.stderr)
    return EXIT_INTERRUPTED


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


#: Options whose value may start with a minus sign and hold commas (``--part-pose
#: -0.22,0.07,0``, as the CLI prints it), which argparse would take for an option.
SIGNED_LISTS = ("--part-pose", "--direction")


def _join_signed_lists(argv: list[str]) -> list[str]:
    """``argv`` with each of :data:`SIGNED_LISTS` followed by a value that starts with a
    minus sign joined into ``OPTION=VALUE``."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in SIGNED_LISTS and i + 1 < len(argv) and re.match(r"-[\d.]", argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(_join_signed_lists(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        with _cli_signals_and_warnings(args.verbose):
            return int(args.func(args))
    except InspectError as exc:
        print(f"inspectsdk: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except OSError as exc:  # a disk that fills up, a folder removed under us
        print(f"inspectsdk: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except (KeyboardInterrupt, _Terminated) as exc:
        return _signalled_exit(exc)
    except Exception as exc:
        signalled = _signal_cause(exc)
        if signalled is not None:
            return _signalled_exit(signalled)
        if args.verbose:
            traceback.print_exc()
        print(
            f"inspectsdk: internal error: {type(exc).__name__}: {exc} (a bug: please report "
            "it, with the output of -v)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
