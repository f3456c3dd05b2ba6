"""Sensor trajectories along scan passes: :func:`plan_passes`, the straight baseline, the
closed loop of a policy with the batched scan, and the pitch smoothing."""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .control import recovery_action
from .errors import PassError, PolicyRangeWarning
from .part import Part
from .passes import Pass, strip_heights
from .plan import Plan, SensorTrajectory
from .policy import PolicyError, load_policy, policy_name, with_roll
from .scan import BatchScan, EnvConfig, action_dim, obs_dim, obs_names, roll_about_line, rot_x
from .scan.batch import housing_low_z
from .scan.config import FLOOR_MARGIN_M, HOLD_SLACK_M, HOUSING_LIFT_M, HOUSING_MARGIN_M
from .sensor import SensorSpec

log = logging.getLogger(__name__)


#: plan_passes' default pitch smoothing, σ in profiles (chosen on the held-out
#: procedural surfaces, ``benchmarks/smoothing.py``).
PITCH_SMOOTHING = 1.0
#: With ``roll="each"``, a pass keeps its plan without the roll only where that plan's scan
#: covers this share more of the surface that no other pass covers than the rolled plan's,
#: and a band as long as the laser line and as wide as the coverage radius more at the least.
ROLL_EACH_GAIN = 0.02
#: The statuses of a pass whose planner made no headway (its step cap, or stalled):
#: :func:`choose_plans` keeps such a pass only where no plan of it ran in full.
NO_HEADWAY = ("step_cap", "stalled")
#: ``choose_plans``: of the candidates that cover about as much as the one its coverage rule
#: picks (as little less as that rule asks more), one whose noise-free scan's mean distance
#: error ``|z_s - W_d|`` is at most this share of the pick's, and :data:`DISTANCE_LEAST_M`
#: smaller, is taken instead (of several, the nearest the standoff).
DISTANCE_SHARE = 0.5
DISTANCE_LEAST_M = 1e-4


def pose(position: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform from a (3,) position and a (3, 3) rotation."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, position
    return T


def check_pitch_smoothing(sigma: float) -> None:
    """Raise ValueError unless ``sigma`` (``pitch_smoothing``) is a number of profiles >= 0."""
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"pitch_smoothing={sigma!r}: use a number of profiles >= 0")


def smooth_pitch(
    traj: SensorTrajectory, sigma: float, working_distance_m: float | None = None
) -> SensorTrajectory:
    """``traj`` with its pitch (and roll) smoothed along the pass: a Gaussian over ``sigma``
    profiles (edges held), each pose turned about its own x_s so the sensor's origin stays
    where the policy put it, and the roll about the laser line's centre
    (:func:`~inspectsdk.scan.roll_about_line`; a rolled trajectory needs the sensor's
    ``working_distance_m``). A closed-loop pitch chases each profile's view of the surface
    and zig-zags about the path it follows, and the robot's motion pays for every zig-zag.
    ``sigma`` 0 returns ``traj`` itself."""
    check_pitch_smoothing(sigma)
    if sigma == 0 or len(traj) < 3:
        return traj
    from scipy.ndimage import gaussian_filter1d

    pitch = gaussian_filter1d(traj.pitch_rad, sigma, mode="nearest")
    T = traj.T_part_sensor.copy()
    rolled = bool(np.any(traj.roll_rad != 0))
    if rolled:
        if working_distance_m is None:
            raise ValueError("smooth_pitch: a rolled trajectory needs working_distance_m")
        T = T @ np.linalg.inv(roll_about_line(traj.roll_rad, working_distance_m))
    # poses are R_pass·Rx(θ) (then rolled), and Rx(θ)·Rx(Δ) = Rx(θ + Δ)
    T[:, :3, :3] = T[:, :3, :3] @ rot_x(pitch - traj.pitch_rad)
    if not rolled:
        return replace(traj, T_part_sensor=T, pitch_rad=pitch)
    roll = gaussian_filter1d(traj.roll_rad, sigma, mode="nearest")
    T = T @ roll_about_line(roll, working_distance_m)  # type: ignore[arg-type]
    return replace(traj, T_part_sensor=T, pitch_rad=pitch, roll_rad=roll)


def straight_trajectory(
    part: Part, scan_pass: Pass, sensor: SensorSpec, index: int = 0
) -> SensorTrajectory:
    """The paper's straight baseline on one pass: fixed height and pitch (0), W_d above the
    highest point under the pass, one profile every ``sensor.profile_spacing_m`` in the air."""
    _, h = strip_heights(part, scan_pass, sensor)
    if not np.isfinite(h).any():
        raise PassError(index, f"from {scan_pass.start} to {scan_pass.end} does not cross the part")
    a, d = scan_pass.approach_unit, scan_pass.direction
    height = float(np.nanmax(h)) + sensor.working_distance_m
    n = int(np.floor(scan_pass.length_m / sensor.profile_spacing_m + 1e-9)) + 1
    s = np.arange(n) * sensor.profile_spacing_m
    start = np.asarray(scan_pass.start)
    up = -a
    base = start - up * (start @ up) + height * up
    T = np.repeat(pose(base, scan_pass.R_part_sensor)[None], n, axis=0)
    T[:, :3, 3] += s[:, None] * d
    return SensorTrajectory(T, np.zeros(n), np.arange(n), scan_pass)


def plan_passes(
    part: Part,
    passes: Sequence[Pass],
    sensor: SensorSpec | None = None,
    policy: str | Path | Callable[[np.ndarray], np.ndarray] = "default",
    backend: str = "embree",
    config: EnvConfig | None = None,
    seed: int = 0,
    noise: bool = False,
    blind_fallback: bool = True,
    pitch_smoothing: float = PITCH_SMOOTHING,
    progress: bool = False,
    roll: bool | str | None = None,
    way: str = "given",
    housing_margin_m: float | None = HOUSING_MARGIN_M,
    housing_lift_m: float = HOUSING_LIFT_M,
    floor_z_m: float | None = None,
    floor_margin_m: float | None = FLOOR_MARGIN_M,
    robot: Any = None,
    T_base_part: np.ndarray | None = None,
) -> Plan:
    """Plan sensor trajectories along each pass.

    Args:
        part: The part.
        passes: The scan passes, in the part frame.
        sensor: The sensor; ``SensorSpec()`` by default.
        policy: "default" (the shipped ONNX policy), "feedback" (the proportional
            controller), "preview" (that controller looking 5 mm ahead at the mesh, holding
            the median depth, :func:`~inspectsdk.control.preview`), "paper" (the shipped policy
            in the paper's two-DOF task: height and pitch, no roll), "straight" (fixed height
            and pitch, the paper's baseline), a path to an ``.onnx`` or SB3 ``.zip`` policy,
            or a callable (n, k) observations → (n, 3) actions ((n, 4) for a policy trained
            with the roll).
        backend: Ray caster used in the loop.
        config: The environment settings the policy runs under; by default those a policy
            file was trained with (its JSON; for a callable, its ``env_config`` attribute if
            it has one), else ``EnvConfig()``.
        seed: Seed of the observation noise.
        noise: Simulate sensor noise in the observations while planning (off: the policies
            act on a profile's mean depth, normal and centroid, which 10 µm of noise barely
            moves; ``benchmarks/planning.py`` measures it).
        blind_fallback: While the last profile saw no points, act with
            :func:`~inspectsdk.control.recovery_action` instead of the policy: advance and
            approach as the controller does (back away where the part lies nearer than the
            measuring range), and pitch back towards the nominal orientation (a blind state
            says nothing about the surface). Applies to every closed-loop
            policy; each trajectory counts its ``fallback_steps``.
        pitch_smoothing: σ, in profiles, of the Gaussian that smooths each closed-loop
            pass's pitch once it is planned (:func:`smooth_pitch`; 0: the policy's own
            pitch). :data:`PITCH_SMOOTHING` by default.
        progress: Show a progress bar (tqdm) over the profiles planned.
        roll: Roll the sensor about its scan direction too (:attr:`EnvConfig.roll`; it
            decides the config's ``roll``): a controller gains its roll law, a policy of the
            two-DOF task keeps its actions and rolls by the controller's law
            (:class:`~inspectsdk.policy.RolledPolicy`), a policy trained with the roll rolls
            itself. None (the default): every closed-loop planner rolls but ``"paper"``, the
            shipped policy in the paper's two-DOF task; False: none rolls. "straight" never
            rolls. ``"each"``: every pass is planned with the roll and without it, and keeps
            the plan whose noise-free scan covers more of the part's surface that the other
            passes do not (without the roll only where that covers clearly more,
            :data:`ROLL_EACH_GAIN`): where a rolled line levels on one face of a corner and
            leaves the other beyond the incidence limit, the level one sees both
            (:func:`choose_plans`).
        way: ``"given"``: each pass is travelled from its ``start`` to its ``end``.
            ``"each"``: each pass is planned that way and reversed too (:meth:`Pass.reversed`:
            the camera, behind the laser plane, on the other side of the line), and keeps
            the way whose noise-free scan covers more of the part's surface that the other
            passes do not (the given way unless the other covers clearly more,
            :func:`choose_plans`); with ``roll="each"`` the four plans of a pass are chosen
            among together; a pass that runs one way (``Pass.one_way``) is planned as given.
            A trajectory's ``scan_pass`` is the pass the way it travels.
        housing_margin_m: The closed-loop planners hold their pitch and roll back towards
            the pass's nominal orientation wherever the sensor housing
            (:attr:`SensorSpec.housing_box`) would come closer than this to the part; a
            pass stops (status "housing") at the first pose at which it still would, as
            over a feature taller than the depth of field. None: no check.
        housing_lift_m: Where turning back does not keep the housing that far from the
            part, the closed-loop planners back the sensor away along the pass's approach by
            the least lift up to this [m] that does (:data:`HOUSING_LIFT_M` by default:
            within the depth of field; over a cup's floor the housing has no room at the
            working distance). 0: they do not.
        floor_z_m: The floor the part stands on (the table), as a part-frame height [m]; the
            part's lowest point by default.
        floor_margin_m: The closed-loop planners hold their pitch and roll back towards the
            pass's nominal orientation wherever the housing would come closer than this to
            the floor (rolling to face a wall that rises from the table would put it below
            the table top); a pass stops (status "floor") at the first pose at which it
            still comes within ``housing_margin_m`` (or ``floor_margin_m``, where that is
            less) of the floor, as a pass laid too low. None: the floor is not watched.
        robot: Plan for this :class:`~inspectsdk.robot.Robot` (kinematics-aware): the plan is
            fitted to it with :func:`~inspectsdk.robot_fit.fit_to_robot` (poses it cannot
            take kept out, status "unreachable"; each pass smoothed until its motion is
            near the sensor's time, within the scan's error bounds). None: the plan knows
            no robot.
        T_base_part: The part's pose in the robot's base frame; the description's default
            by default.

    The closed-loop planners run all passes together, one simulator call per step.

    Raises:
        PassError: a pass does not cross the part.
        PolicyError: the policy cannot be loaded, or returned NaN or a wrong shape.
    """
    sensor = sensor or SensorSpec()
    if len(passes) == 0:
        raise PassError(None, "no passes given")
    check_pitch_smoothing(pitch_smoothing)  # before any planning
    if way not in ("given", "each"):
        raise ValueError(f"way must be 'given' or 'each', got {way!r}")
    if isinstance(roll, str) or way == "each":
        return _fitted(
            _plan_each(
                part, passes, sensor, roll, way, backend,
                dict(
                    policy=policy, config=config, seed=seed, noise=noise,
                    blind_fallback=blind_fallback, pitch_smoothing=pitch_smoothing,
                    progress=progress, housing_margin_m=housing_margin_m,
                    housing_lift_m=housing_lift_m,
                    floor_z_m=floor_z_m, floor_margin_m=floor_margin_m,
                ),
            ),
            robot, part, T_base_part,
        )  # fmt: skip
    if floor_margin_m is not None and not (math.isfinite(floor_margin_m) and floor_margin_m >= 0):
        raise ValueError(
            f"floor_margin_m must be a distance >= 0 [m] or None, got {floor_margin_m!r}"
        )
    if not (
        isinstance(housing_lift_m, int | float)
        and math.isfinite(housing_lift_m)
        and housing_lift_m >= 0
    ):
        raise ValueError(f"housing_lift_m must be a distance >= 0 [m], got {housing_lift_m!r}")
    if floor_z_m is not None and not math.isfinite(floor_z_m):
        raise ValueError(f"floor_z_m must be a finite height [m] or None, got {floor_z_m!r}")
    # the part's housing check, one for the planning and the stops after it
    check = None if housing_margin_m is None else _housing_check(part, sensor)
    if isinstance(policy, str) and policy == "straight":
        trajs = tuple(straight_trajectory(part, p, sensor, i) for i, p in enumerate(passes))
        name = "straight"
    else:
        fn, cfg = _policy_and_config(policy, sensor, config, roll)
        cfg = replace(cfg, noise=noise)
        fallback = partial(recovery_action, sensor=sensor, cfg=cfg) if blind_fallback else None
        floor = None
        if floor_margin_m is not None:
            floor = (
                float(part.bounds[0, 2]) if floor_z_m is None else float(floor_z_m),
                float(floor_margin_m),
            )
        trajs = _closed_loop(
            part, passes, sensor, fn, backend, cfg, seed, fallback, progress, floor,
            None
            if housing_margin_m is None
            else (check, housing_margin_m + HOLD_SLACK_M, float(housing_lift_m)),
        )  # fmt: skip
        W_d = sensor.working_distance_m
        trajs = tuple(smooth_pitch(t, pitch_smoothing, W_d) for t in trajs)
        # the default, rolling, unmarked; a planner that would roll, told not to, marked
        name = policy_name(policy)
        if not cfg.roll and name != "paper":
            name += " (no roll)"
    if housing_margin_m is not None:
        trajs = tuple(
            _housing_stop(part, t, k, sensor, housing_margin_m, check) for k, t in enumerate(trajs)
        )
    if floor_margin_m is not None and name != "straight":
        z = float(part.bounds[0, 2]) if floor_z_m is None else float(floor_z_m)
        near = floor_margin_m if housing_margin_m is None else min(floor_margin_m, housing_margin_m)
        trajs = tuple(_floor_stop(t, k, sensor, z, near) for k, t in enumerate(trajs))
    log.info("planned %d passes, %d profiles (%s)", len(trajs), sum(map(len, trajs)), name)
    return _fitted(Plan(trajs, sensor, str(name)), robot, part, T_base_part)


def _plan_each(
    part: Part,
    passes: Sequence[Pass],
    sensor: SensorSpec,
    roll: bool | str | None,
    way: str,
    backend: str,
    kwargs: dict[str, Any],
) -> Plan:
    """``plan_passes`` with ``roll="each"`` or ``way="each"``: the candidate plans (with the
    roll and without it, ``passes`` and each reversed but those that run one way,
    ``Pass.one_way``), chosen per pass by :func:`choose_plans`."""
    name = policy_name(kwargs["policy"])
    if isinstance(roll, str):
        if roll != "each":
            raise ValueError(f"roll must be True, False, None or 'each', got {roll!r}")
        if not rolls(kwargs["policy"], None):
            raise PolicyError(name, "does not roll: roll='each' needs a planner that rolls")
    # the other way: every pass but those that run one way only (their own way stands in)
    back = [k for k, p in enumerate(passes) if not p.one_way] if way == "each" else []
    ways = [list(passes)] + ([[passes[k].reversed() for k in back]] if back else [])
    quiet = _AsInfo()  # a candidate's stops are told only where the chosen plan keeps them
    log.addFilter(quiet)
    try:
        candidates = _candidates(part, ways, back, sensor, roll, backend, kwargs, name)
    finally:
        log.removeFilter(quiet)
    what = " and ".join(w for w, each in (("roll", roll == "each"), ("way", way == "each")) if each)
    plan = choose_plans(part, candidates, backend)
    for k, t in enumerate(plan):
        if t.status != "complete":
            log.warning(
                "pass %d: stopped early (%s) after %d profiles (the plan kept of its %d)",
                k, t.status, len(t), len(candidates),
            )  # fmt: skip
    return Plan(plan.trajectories, plan.sensor, f"{plan.planner} ({what} per pass)")


class _AsInfo(logging.Filter):
    """Tells a logger's warnings as info."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno == logging.WARNING:
            record.levelno, record.levelname = logging.INFO, "INFO"
        return True


def _candidates(
    part: Part,
    ways: list[list[Pass]],
    back: list[int],
    sensor: SensorSpec,
    roll: bool | str | None,
    backend: str,
    kwargs: dict[str, Any],
    name: str,
) -> list[Plan]:
    """:func:`_plan_each`'s candidate plans: each of ``ways`` (the passes as given, then
    those of ``back`` reversed, the others standing in as given) with each roll."""
    n = len(ways[0])
    candidates = []
    given: dict[Any, Plan] = {}  # the passes as given, per roll
    for w, ps in enumerate(ways):
        for r in (True, False) if roll == "each" else (roll,):
            try:
                plan = plan_passes(part, ps, sensor, backend=backend, roll=r, **kwargs)
            except PolicyError as e:
                if r is not False or roll != "each":
                    raise
                raise PolicyError(
                    name, f"cannot plan without the roll ({e}): not roll='each'"
                ) from e
            if w == 0:
                given[r] = plan
            elif len(back) < n:
                trajs = list(given[r].trajectories)
                for j, k in enumerate(back):
                    trajs[k] = plan[j]
                plan = Plan(tuple(trajs), plan.sensor, plan.planner)
            candidates.append(plan)
    return candidates


def _fitted(plan: Plan, robot: Any, part: Part, T_base_part: np.ndarray | None) -> Plan:
    """``plan`` fitted to ``robot`` (:func:`~inspectsdk.robot_fit.fit_to_robot`), the part
    at ``T_base_part`` (the description's default by default); ``plan`` where no robot."""
    if robot is None:
        return plan
    from .robot_fit import fit_to_robot

    T_bp = robot.description.T_base_part if T_base_part is None else T_base_part
    return fit_to_robot(plan, robot, part, T_bp)


def choose_plans(part: Part, candidates: Sequence[Plan], backend: str = "embree") -> Plan:
    """Per pass, the trajectory of one of ``candidates`` (plans of the same passes: with the
    roll and without it, each way): the one whose noise-free scan covers most of the part's
    surface that the passes chosen so far do not, the first candidate's unless another
    covers :data:`ROLL_EACH_GAIN` more, and the laser line's width times the coverage radius
    more at the least (1.5 cm² with the default sensor); passes taken in order, then each
    decided once more against all the others. Where the first candidate's pass stopped
    (its status not "complete") and another's ran in full, the first that did takes the
    first candidate's place: a pass that stopped is kept only where it covers that much
    more, or where no plan of it ran in full; one whose planner made no headway
    (:data:`NO_HEADWAY`: its step cap, stalled) only where none ran in full. Of the
    candidates that cover about as much as the one so picked (as little less as it asks
    more) and ran in full if it did, one whose scan keeps the sensor's points clearly
    nearer the standoff takes its place (:data:`DISTANCE_SHARE`: a rolled line square to a
    wall beside a level one across it). Surface samples
    (:func:`~inspectsdk.coverage.sample_surface`) at the coverage radius; a sample is
    covered within that radius of a scan point (:func:`~inspectsdk.coverage.pass_coverage`).
    The plan's name is the first candidate's."""
    from .coverage import coverage_radius_m, pass_coverage, sample_surface

    if not candidates:
        raise ValueError("choose_plans: no candidate plans")
    n = len(candidates[0])
    if any(len(c) != n for c in candidates):
        sizes = ", ".join(str(len(c)) for c in candidates)
        raise ValueError(f"choose_plans: the candidate plans have {sizes} passes, not the same")
    sensor = candidates[0].sensor
    radius = coverage_radius_m(sensor)
    least = sensor.line_width_m * radius  # [m²]
    samples = sample_surface(part, None, radius)
    w = samples.area_m2
    cov = np.zeros((len(candidates), n, len(samples)), dtype=bool)
    error = np.full((len(candidates), n), np.nan)  # mean |z_s - W_d| of each scan [m]
    for c, plan in enumerate(candidates):
        # a pass planned the same as by a candidate before (a pass the roll left level) is
        # scanned once
        same = {}
        for i in range(n):
            for b in range(c):
                if np.array_equal(candidates[b][i].T_part_sensor, plan[i].T_part_sensor):
                    same[i] = b
                    break
        scan = [i for i in range(n) if i not in same]
        if scan:
            cov[c, scan], error[c, scan] = pass_coverage(
                part,
                [plan[i].T_part_sensor for i in scan],
                samples,
                sensor,
                backend=backend,
                distance=True,
            )
        for i, b in same.items():
            cov[c, i], error[c, i] = cov[b, i], error[b, i]
    # per pass, the candidate in the first one's place: the first that ran in full
    status = np.array([[plan[i].status for plan in candidates] for i in range(n)])
    done = status == "complete"
    first = np.argmax(done, axis=1)  # 0 where none did
    # a pass whose planner made no headway is not kept where another ran in full
    headless = np.isin(status, NO_HEADWAY) & done.any(axis=1, keepdims=True)
    pick = first.copy()
    count = np.zeros(len(samples), dtype=np.int64)  # passes, as chosen, covering each sample
    for sweep in range(2):
        for i in range(n):
            if sweep:
                count -= cov[pick[i], i]
            free = count == 0
            gain = np.array([float(w[cov[c, i] & free].sum()) for c in range(len(candidates))])
            gain[headless[i]] = -1.0  # never above the first's
            g0 = gain[first[i]]
            bar = max(g0 * (1.0 + ROLL_EACH_GAIN), g0 + least)
            best = int(np.argmax(gain))
            p = best if gain[best] > bar else int(first[i])
            # of those covering about as much, one clearly nearer the standoff
            floor = min(gain[p] * (1.0 - ROLL_EACH_GAIN), gain[p] - least)
            nearer = (gain >= floor) & (done[i] | ~done[i, p])
            nearer &= error[:, i] <= np.minimum(
                DISTANCE_SHARE * error[p, i], error[p, i] - DISTANCE_LEAST_M
            )
            if nearer.any():
                p = int(np.flatnonzero(nearer)[np.argmin(error[nearer, i])])
            pick[i] = p
            count += cov[pick[i], i]
    trajs = tuple(candidates[int(pick[i])][i] for i in range(n))
    log.info(
        "%d passes: %s of each candidate plan",
        n,
        "/".join(str(int((pick == c).sum())) for c in range(len(candidates))),
    )
    return Plan(trajs, sensor, candidates[0].planner)


def _housing_check(part: Part, sensor: SensorSpec):
    """The part's :class:`~inspectsdk._coal.HousingCheck`."""
    from ._coal import HousingCheck

    return HousingCheck(part, sensor)


def _housing_stop(
    part: Part, traj: SensorTrajectory, k: int, sensor: SensorSpec, margin_m: float, check
) -> SensorTrajectory:
    """The trajectory up to the first pose at which the housing would touch the part."""
    from ._coal import housing_hit

    first = housing_hit(part, traj.T_part_sensor, sensor, margin_m, check=check)
    if first is None:
        return traj
    log.warning(
        "pass %d: the sensor housing would come within %.0f mm of the part at profile %d: "
        "stopped there",
        k,
        1e3 * margin_m,
        first,
    )
    return traj.take(slice(0, first), status="housing")


def _floor_stop(
    traj: SensorTrajectory, k: int, sensor: SensorSpec, floor_z_m: float, margin_m: float
) -> SensorTrajectory:
    """The trajectory up to the first pose at which the housing comes within ``margin_m``
    of the floor."""
    T = traj.T_part_sensor
    if len(T) == 0:
        return traj
    below = np.flatnonzero(housing_low_z(sensor, T) < floor_z_m + margin_m)
    if below.size == 0:
        return traj
    first = int(below[0])
    log.warning(
        "pass %d: the sensor housing would come within %.0f mm of the floor at profile %d: "
        "stopped there",
        k,
        1e3 * margin_m,
        first,
    )
    return traj.take(slice(0, first), status="floor")


def rolls(policy: object, roll: bool | None = None) -> bool:
    """Whether :func:`plan_passes` with this ``policy`` and ``roll`` rolls the sensor: every
    closed-loop planner unless ``roll`` is False, but ``"paper"`` (the paper's two-DOF
    task) and ``"straight"``."""
    return roll is not False and not (isinstance(policy, str) and policy in ("paper", "straight"))


def _policy_and_config(
    policy: str | Path | Callable[[np.ndarray], np.ndarray],
    sensor: SensorSpec,
    config: EnvConfig | None,
    roll: bool | None,
) -> tuple[Callable[[np.ndarray], np.ndarray], EnvConfig]:
    """The policy to run and the task settings to run it in (see :func:`plan_passes`)."""
    paper = isinstance(policy, str) and policy == "paper"
    if paper and roll:
        raise PolicyError("paper", "is the paper's two-DOF task: it has no roll (use 'default')")
    want_roll = rolls(policy, roll)
    base = replace(config, roll=False) if config is not None and config.roll else config
    fn = load_policy(policy, sensor, base)
    trained = getattr(fn, "env_config", None)  # a policy file's environment
    name = policy_name(policy)
    if trained is not None and trained.roll:  # trained with the roll: it rolls itself
        if roll is False:
            raise PolicyError(name, "was trained with the roll; it cannot plan with roll=False")
        cfg = trained if base is None else replace(base, roll=True)
        _check_state(name, cfg, trained)
        return fn, cfg
    if base is not None and trained is not None:
        _check_state(name, base, trained)
    cfg = base or trained or EnvConfig()
    if not want_roll:
        return fn, cfg
    rolled = with_roll(fn, sensor, cfg)
    return rolled, rolled.env_config


def _check_state(name: str, cfg: EnvConfig, trained: EnvConfig) -> None:
    """Raise PolicyError if ``cfg`` gives a state of another size than a policy was trained on."""
    if obs_dim(cfg) != obs_dim(trained):
        raise PolicyError(
            name,
            f"was trained with {obs_dim(trained)} state entries "
            f"({', '.join(obs_names(trained))}); config gives {obs_dim(cfg)}",
        )


def _closed_loop(
    part: Part,
    passes: Sequence[Pass],
    sensor: SensorSpec,
    policy: Callable[[np.ndarray], np.ndarray],
    backend: str,
    config: EnvConfig,
    seed: int,
    fallback: Callable[..., np.ndarray] | None = None,
    progress: bool = False,
    floor: tuple[float, float] | None = None,
    housing: tuple[Any, float, float] | None = None,
) -> tuple[SensorTrajectory, ...]:
    from tqdm import tqdm

    name = policy_name(policy)
    # a pass may start where the camera cannot see its line yet (behind a pocket's rim):
    # up to half a line width without a point before its first one
    first_sight = math.ceil(0.5 * sensor.line_width_m / sensor.profile_spacing_m)
    first_sight = max(first_sight, config.max_blind_steps)
    floor_z, floor_margin = (None, 0.0) if floor is None else floor
    check, margin, lift = (None, 0.0, 0.0) if housing is None else housing
    scan = BatchScan(
        part, passes, sensor, config, backend, seed, first_sight, floor_z, floor_margin,
        check, margin, lift,
    )  # fmt: skip
    # a pass laid over a patch (ends "strip", plan_coverage) crosses the patch's gaps up to
    # half a line width long (its default gap_m) blind, at its height
    strip = np.array([p.ends == "strip" for p in passes])
    known = np.array([p.surface_m is not None for p in passes])
    obs = scan.reset()  # (n, 7), kept for all passes; rows of finished passes go stale
    # per step: which passes moved, their new poses and pitches (assembled per pass at the end)
    log_idx, log_T = [np.arange(len(passes))], [scan.poses()]
    log_theta, log_phi = [np.zeros(len(passes))], [scan.phi.copy()]
    m = action_dim(config)
    status = ["step_cap"] * len(passes)
    fallback_steps = np.zeros(len(passes), dtype=np.int64)
    active = np.arange(len(passes))
    step = 0
    warned_range = False
    # profiles along each pass at the nominal spacing: the bar's total, an estimate
    expected = sum(int(p.length_m / sensor.profile_spacing_m) + 1 for p in passes)
    bar = tqdm(total=expected, unit="profile", desc="plan", disable=not progress, leave=False)
    while active.size:
        raw = policy(obs[active])
        try:
            action = np.array(raw, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise PolicyError(name, f"returned something that is not an array: {exc}") from exc
        if action.shape != (active.size, m):
            raise PolicyError(
                name,
                f"returned shape {action.shape} for "
                f"{active.size} observations; expected ({active.size}, {m})",
            )
        bad = ~np.isfinite(action).all(axis=1)
        if bad.any():
            raise PolicyError(
                name, f"returned NaN or inf on pass {int(active[bad][0])} at step {step}"
            )
        if not warned_range and np.abs(action).max() > 1.0 + 1e-6:
            warnings.warn(
                f"Policy {name!r} returned actions outside [-1, 1] (largest |a| "
                f"{np.abs(action).max():.3g}, at step {step}); they are clipped to [-1, 1]",
                PolicyRangeWarning,
                stacklevel=3,
            )
            warned_range = True
        if fallback is not None:
            blind = ~scan.seen[active]
            if blind.any():
                ids = active[blind]
                hold = known[ids] & ~scan.sighted[ids]
                hold |= strip[ids] & scan.sighted[ids] & ~scan.near[ids]
                action[blind] = fallback(obs[ids], near=scan.near[ids], hold=hold)
                fallback_steps[ids] += 1
        obs[active], _, term, trunc, info = scan.step(action, active)
        log_idx.append(active)
        log_T.append(scan.last_poses)  # step() simulated exactly these poses
        log_theta.append(scan.theta[active])
        log_phi.append(scan.phi[active])
        done = term | trunc
        for j in np.flatnonzero(done):
            status[active[j]] = (
                "complete"
                if info["success"][j]
                else "out_of_workspace"
                if info["out_of_workspace"][j]
                else "blind"
                if info["blind"][j]
                else "stalled"
                if info["stalled"][j]
                else "step_cap"
            )
        bar.update(min(active.size, max(0, expected - bar.n)))
        active = active[~done]
        step += 1
    bar.close()
    idx, T_all, th_all = np.concatenate(log_idx), np.concatenate(log_T), np.concatenate(log_theta)
    phi_all = np.concatenate(log_phi)
    order = np.argsort(idx, kind="stable")  # by pass, in step order within each
    bounds = np.searchsorted(idx[order], np.arange(len(passes) + 1))
    out = []
    for k, p in enumerate(passes):
        rows = order[bounds[k] : bounds[k + 1]]
        if status[k] != "complete":
            log.warning(
                "pass %d: planning stopped early (%s) after %d profiles",
                k,
                status[k],
                len(rows),
            )
        out.append(
            SensorTrajectory(
                T_all[rows],
                th_all[rows],
                np.arange(len(rows)),
                p,
                status[k],
                int(fallback_steps[k]),
                phi_all[rows],
            )
        )
    return tuple(out)
