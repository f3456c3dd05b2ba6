"""The restructured controller and the shipped policy act as the release before it did:
actions on a fixed set of states, recorded with that release (tests/data/policy_actions.npz:
256 random states, half of them with a gently curved preview; ``default`` is what the ONNX
file of that release returned, ``default_float64`` that release's policy, the same PPO
weights and controller, evaluated in float64)."""

from pathlib import Path

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.control import recovery_action
from inspectsdk.policy import load_policy
from inspectsdk.scan import EnvConfig

DATA = np.load(Path(__file__).parent / "data" / "policy_actions.npz")
S = isk.SensorSpec()


def test_the_shipped_policy_acts_as_before():
    """ONNX Runtime's kernels are accurate to about 1e-6 of the action range: the file of the
    release before was 8.3e-7 from its float64 evaluation; the file shipped now, traced from
    the same weights and controller code, is within 2e-6 of both."""
    got = load_policy("default")(DATA["obs9"])
    np.testing.assert_allclose(got, DATA["default_float64"], rtol=0, atol=2e-6)
    np.testing.assert_allclose(got, DATA["default"], rtol=0, atol=2e-6)


@pytest.mark.parametrize(
    ("name", "act"),
    [
        ("preview", lambda: load_policy("preview")(DATA["obs9"].astype(np.float64))),
        ("feedback", lambda: load_policy("feedback")(DATA["obs7"].astype(np.float64))),
        (
            "feedback_preview_config",
            lambda: load_policy("feedback", S, EnvConfig(preview_m=0.005))(
                DATA["obs9"].astype(np.float64)
            ),
        ),
        ("recovery", lambda: recovery_action(DATA["obs7"].astype(np.float64), S, EnvConfig())),
    ],
)
def test_the_controllers_act_exactly_as_before(name, act):
    np.testing.assert_array_equal(act(), DATA[name])
