"""Lazy lookup of plugins by name in inspectsdk's entry-point groups."""

from __future__ import annotations

from functools import cache
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from .errors import PluginNotFoundError

#: What to install for plugins that inspectsdk knows of, by group and name.
_INSTALL_HINTS = {
    (
        "inspectsdk.simulators",
        "pybullet",
    ): "Install it with: pip install plugins/inspectsdk-pybullet",
}


@cache
def _group(group: str) -> tuple[EntryPoint, ...]:
    """The entry points of ``group``, read from the installed packages' metadata once a
    process (a read takes ~15 ms: every ray caster a training reset builds asks)."""
    return tuple(entry_points(group=group))


def available(group: str) -> list[str]:
    """Names registered in an entry-point group, sorted."""
    return sorted({ep.name for ep in _group(group)})


def require(group: str, name: str, what: str = "") -> None:
    """Raise :class:`PluginNotFoundError` (with close matches) unless ``name`` is registered
    in ``group``; imports nothing."""
    if name not in available(group):
        hint = _INSTALL_HINTS.get((group, name), "")
        raise PluginNotFoundError(group, name, available(group), hint, what)


def load(group: str, name: str) -> Any:
    """Load the object that plugin ``name`` registers in ``group`` (imports it on first use)."""
    for ep in _group(group):
        if ep.name == name:
            return ep.load()
    raise PluginNotFoundError(group, name, available(group), _INSTALL_HINTS.get((group, name), ""))
