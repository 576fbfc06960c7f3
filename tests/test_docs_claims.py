"""What the documentation says about the code is what the code does: the session settings' defaults in
docs/service.md, and the distance cogiro-pick carries its payload in its own description and in the README."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from taut.allocation.allocator import AllocatorConfig
from taut.config import load_config
from taut.sim.closed_loop import build_scenario

ROOT = Path(__file__).resolve().parents[1]


#: The default docs/service.md gives where a session takes the server's limit instead of the allocator's.
SERVER_MAXIMUM = "the server's maximum"


def _documented_session_defaults() -> dict[str, object]:
    """The `open` request's settings table of docs/service.md: key -> its default, as data (or
    :data:`SERVER_MAXIMUM`)."""
    defaults: dict[str, object] = {}
    for line in (ROOT / "docs" / "service.md").read_text().splitlines():
        if not line.startswith("| ↳ "):
            continue
        keys, _, default = (cell.strip() for cell in line.strip("|").split("|")[:3])
        text = default.strip("`")
        literal = {"nil": None, "true": True, "false": False}
        value = text if text == SERVER_MAXIMUM else literal[text] if text in literal else json.loads(text)
        for key in re.findall(r"`([a-z_]+)`", keys):
            defaults[key] = value
    return defaults


def test_the_session_defaults_in_docs_service_are_the_allocators():
    """Every default of the `open` table is the allocator's, but those it calls the server's maximum, which
    are what the server's policy sets for a session that gives none (for every back-end it offers)."""
    from taut.service.config import LimitsConfig
    from taut.service.policy import Policy, taut_policy

    documented = _documented_session_defaults()
    assert set(documented) == set(AllocatorConfig.model_fields)
    actual = AllocatorConfig().model_dump()
    limits = LimitsConfig()
    policy = Policy(taut_policy(), limits.deadline, limits.time_limit, limits.rtol)
    for key, value in documented.items():
        if value == SERVER_MAXIMUM:
            for backend in policy.config.backends:
                settings, _ = policy.settings({"backend": backend})
                assert settings[key] == policy.limits_of(backend)[1], (key, backend)
        else:
            assert actual[key] == value, key


def _carried_distance_claims(text: str) -> list[float]:
    return [float(value) for value in re.findall(r"carr(?:y|ies) it (\d+(?:\.\d+)?) m", text)]


def test_cogiro_pick_carries_its_payload_the_distance_its_description_and_the_readme_give():
    """The payload is picked at 3 s at (-2, -1.5) and placed at 12 s at (2.5, 1.5): 5.41 m across (its path, up
    1.5 m, across and down 1.5 m, is 8.41 m).  Every "carries it X m" of the description, the README and
    docs/spatial.md says 5.4."""
    config = load_config("cogiro-pick")
    scenario = build_scenario(config)
    pick, place = (scenario.trajectory(t).position for t in (config.payload.pick, config.payload.place))
    across = float(np.hypot(*(place - pick)[:2]))
    assert across == pytest.approx(5.408, abs=1e-3) and place[2] == pick[2]
    path = sum(np.linalg.norm(scenario.trajectory(t + 0.01).position - scenario.trajectory(t).position)
               for t in np.arange(config.payload.pick, config.payload.place, 0.01))
    assert path == pytest.approx(1.5 + across + 1.5, abs=1e-3)
    claims = (_carried_distance_claims(config.description) + _carried_distance_claims((ROOT / "README.md").read_text())
              + _carried_distance_claims((ROOT / "docs" / "spatial.md").read_text()))
    assert len(claims) == 3 and all(claim == round(across, 1) for claim in claims), claims
