"""The restructured controller and the shipped policy act as the release before it did:
actions on a fixed set of states, recorded with that release (tests/data/policy_actions.npz:
256 random states, half of them with a gently curved preview)."""

from pathlib import Path

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.control import recovery_action
from inspectsdk.policy import load_policy
from inspectsdk.scan import EnvConfig

DATA = np.load(Path(__file__).parent / "data" / "policy_actions.npz")
S = isk.SensorSpec()


@pytest.mark.parametrize(
    ("name", "act"),
    [
        ("default", lambda: load_policy("default")(DATA["obs9"])),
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
def test_actions_are_those_of_the_release_before(name, act):
    np.testing.assert_allclose(act(), DATA[name], rtol=0, atol=1e-6)
