"""Export of a trained actor, with the controller it corrects, to ONNX."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..control import ADVANCE_FLOOR, HOLD_ITERATIONS, LEVER_BOUNDS, Controller


def export_onnx(
    model: Any,
    path: str | Path,
    residual_on: Controller | None = None,
    obs_mask: np.ndarray | None = None,
) -> None:
    """Write the deterministic actor of an SB3 PPO MlpPolicy (Tanh) as ONNX: obs → action,
    clipped to [-1, 1] as SB3's predict does. ``residual_on``: the base controller the
    actor corrects (a :class:`~inspectsdk.control.Controller`): the graph then outputs
    clip(base(obs) + clip(actor(obs))), as the training env executes, with the lever pitch
    (:func:`~inspectsdk.control.lever_pitch`) and the held advance
    (:func:`~inspectsdk.control.hold_advance`) in the graph where the law has them.
    ``obs_mask`` (k,) (:func:`~inspectsdk.scan.observation_mask`) multiplies the observation
    first, so the file gives the trained actions when fed the full state of docs/method.md §5
    (and the preview after it, for a run with ``EnvConfig.preview_m``)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    policy = model.policy
    size = int(model.observation_space.shape[0])
    layers = [m for m in policy.mlp_extractor.policy_net if hasattr(m, "weight")]
    layers.append(policy.action_net)
    nodes, inits = [], []
    x = "obs"
    if obs_mask is not None:
        inits.append(numpy_helper.from_array(np.asarray(obs_mask, np.float32), "obs_mask"))
        nodes.append(helper.make_node("Mul", ["obs", "obs_mask"], ["obs_seen"]))
        x = "obs_seen"
    obs_in = x
    for k, lin in enumerate(layers):
        w = lin.weight.detach().cpu().numpy().astype(np.float32)
        b = lin.bias.detach().cpu().numpy().astype(np.float32)
        inits += [numpy_helper.from_array(w, f"W{k}"), numpy_helper.from_array(b, f"b{k}")]
        nodes.append(helper.make_node("Gemm", [x, f"W{k}", f"b{k}"], [f"z{k}"], transB=1))
        x = f"z{k}"
        if k < len(layers) - 1:
            nodes.append(helper.make_node("Tanh", [x], [f"h{k}"]))
            x = f"h{k}"
    inits += [
        numpy_helper.from_array(np.array(-1.0, np.float32), "lo"),
        numpy_helper.from_array(np.array(1.0, np.float32), "hi"),
    ]
    if residual_on is None:
        nodes.append(helper.make_node("Clip", [x, "lo", "hi"], ["action"]))
    else:
        inits += [
            numpy_helper.from_array(np.asarray(residual_on.W, np.float32), "W_fb"),
            numpy_helper.from_array(np.asarray(residual_on.b, np.float32), "b_fb"),
        ]
        nodes += [
            helper.make_node("Clip", [x, "lo", "hi"], ["residual"]),
            helper.make_node("Gemm", [obs_in, "W_fb", "b_fb"], ["fb_raw"], transB=1),
            helper.make_node("Clip", ["fb_raw", "lo", "hi"], ["feedback"]),
        ]
        fb = "feedback"
        if residual_on.uses_lever or residual_on.hold > 0:
            base_nodes, base_inits = _base_graph(residual_on, obs_in, fb, size)
            nodes += base_nodes
            inits += base_inits
            fb = "feedback_base"
        nodes += [
            helper.make_node("Add", [fb, "residual"], ["sum"]),
            helper.make_node("Clip", ["sum", "lo", "hi"], ["action"]),
        ]
    graph = helper.make_graph(
        nodes,
        "inspectsdk_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", size])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 3])],
        inits,
    )
    m = helper.make_model(
        graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="inspectsdk"
    )
    m.ir_version = 8
    onnx.checker.check_model(m)
    tmp = Path(str(path) + ".tmp")
    onnx.save(m, str(tmp))
    tmp.replace(path)


def _base_graph(law: Controller, obs: str, feedback: str, size: int):
    """ONNX nodes and initialisers that turn the linear law's actions ``feedback`` (n, 3)
    into ``law``'s, "feedback_base": the pitch (column 2) by
    :func:`~inspectsdk.control.lever_pitch` of ``obs`` (n, size) where the law has the lever,
    and Δy and the pitch by :func:`~inspectsdk.control.hold_advance` where it has a
    ``hold``."""
    from onnx import helper, numpy_helper

    cfg, s = law.config, law.sensor
    lim = cfg.step_limits
    # columns of obs @ M + c: g_alpha·α, κ = (α_ahead - α) / L, D
    an, L = cfg.alpha_norm_rad, cfg.preview_m
    M = np.zeros((size, 3))
    if law.uses_lever:
        M[5, 0] = law.g_alpha * an
        M[5, 1], M[7, 1] = -an / L, an / L
    M[4, 2] = s.measuring_range_m / 2
    c = np.array([0.0, 0.0, s.working_distance_m])

    def const(name: str, v: Any) -> Any:
        return numpy_helper.from_array(np.asarray(v, np.float32), name)

    ints = [("c0", 0), ("c1", 1), ("c2", 2), ("c3", 3), ("ax1", 1)]
    if law.hold > 0:
        ints += [("c5", 5), ("c6", 6)]
    inits = [
        const("lev_M", M),
        const("lev_c", c),
        const("lev_one", 1.0),
        *(numpy_helper.from_array(np.array([v], np.int64), name) for name, v in ints),
    ]
    n = helper.make_node
    nodes = [
        n("Gemm", [obs, "lev_M", "lev_c"], ["lev_z"]),
        n("Slice", ["lev_z", "c2", "c3", "ax1"], ["lev_D"]),
        n("Slice", [feedback, "c0", "c1", "ax1"], ["lev_a0"]),
        n("Slice", [feedback, "c1", "c2", "ax1"], ["lev_a1"]),
        n("Slice", [feedback, "c2", "c3", "ax1"], ["lev_a2"]),
    ]
    if law.uses_lever and law.lever is not None:
        inits += [
            const("lev_ff_dy", law.lever * lim[0]),
            const("lev_lo", LEVER_BOUNDS[0]),
            const("lev_hi", LEVER_BOUNDS[1]),
            const("lev_inv_lim", 1.0 / lim[2]),
            const("lev_lo1", -1.0),
            const("lev_hi1", 1.0),
        ]
        nodes += [
            n("Slice", ["lev_z", "c0", "c1", "ax1"], ["lev_ga"]),
            n("Slice", ["lev_z", "c1", "c2", "ax1"], ["lev_kappa"]),
            n("Mul", ["lev_kappa", "lev_D"], ["lev_kD"]),
            n("Add", ["lev_kD", "lev_one"], ["lev_1kD"]),
            n("Clip", ["lev_1kD", "lev_lo", "lev_hi"], ["lev_den"]),
        ]
    if law.hold > 0:
        inits += [
            const("lev_zero", 0.0),
            const("hold_gain", law.hold * lim[2] / lim[0]),
            const("hold_floor", ADVANCE_FLOOR),
        ]

    def pitch(advance: str, tag: str) -> str:
        """The pitch column for the Δy column ``advance`` (action units)."""
        if not law.uses_lever:
            return "lev_a2"
        nodes.extend(  # (g_alpha·α + feedforward·κ·Δy) / clip(1 + κ·D), to action units
            [
                n("Mul", ["lev_kappa", advance], [f"lev_ka{tag}"]),
                n("Mul", [f"lev_ka{tag}", "lev_ff_dy"], [f"lev_ff{tag}"]),
                n("Add", ["lev_ga", f"lev_ff{tag}"], [f"lev_num{tag}"]),
                n("Div", [f"lev_num{tag}", "lev_den"], [f"lev_dth{tag}"]),
                n("Mul", [f"lev_dth{tag}", "lev_inv_lim"], [f"lev_raw{tag}"]),
                n("Clip", [f"lev_raw{tag}", "lev_lo1", "lev_hi1"], [f"lev_pitch{tag}"]),
            ]
        )
        return f"lev_pitch{tag}"

    th, dy = pitch("lev_a0", "0"), "lev_a0"
    if law.hold > 0:
        nodes += [
            n("Slice", [obs, "c5", "c6", "ax1"], ["hold_alpha"]),
            n("Greater", ["hold_alpha", "lev_zero"], ["hold_pos"]),
            n("Less", ["hold_alpha", "lev_zero"], ["hold_neg"]),
            n("Mul", ["lev_D", "hold_gain"], ["hold_k"]),
            n("Mul", ["lev_a0", "hold_floor"], ["hold_least"]),
        ]
        for it in range(1, HOLD_ITERATIONS + 1):
            t = str(it)
            nodes += [  # the pitch as the dynamic clipping lets it act, then Δy = s + k·D·Δθ
                n("Max", [th, "lev_zero"], [f"hold_up{t}"]),
                n("Where", ["hold_pos", f"hold_up{t}", th], [f"hold_p{t}"]),
                n("Min", [f"hold_p{t}", "lev_zero"], [f"hold_dn{t}"]),
                n("Where", ["hold_neg", f"hold_dn{t}", f"hold_p{t}"], [f"hold_acts{t}"]),
                n("Mul", ["hold_k", f"hold_acts{t}"], [f"hold_shift{t}"]),
                n("Add", ["lev_a0", f"hold_shift{t}"], [f"hold_sum{t}"]),
                n("Max", [f"hold_sum{t}", "hold_least"], [f"hold_fl{t}"]),
                n("Min", [f"hold_fl{t}", "lev_one"], [f"hold_dy{t}"]),
            ]
            dy = f"hold_dy{t}"
            th = pitch(dy, t)
    nodes.append(n("Concat", [dy, "lev_a1", th], ["feedback_base"], axis=1))
    return nodes, inits
