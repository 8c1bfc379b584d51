"""Test helper: parse a tilt scenario in estimation mode ``ekf`` with one extra section."""

from __future__ import annotations

from tiltquad_drake.vehicles import Scenario, parse_scenario


def parse_ekf_scenario(section: str) -> Scenario:
    """``tilt.estimation: {mode: ekf, <section>}`` as a scenario (errors raise ConfigError)."""
    text = f"""
name: bad
tilt:
  estimation:
    mode: ekf
    {section}
"""
    return parse_scenario(text)
