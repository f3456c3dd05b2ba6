"""Exceptions and warnings of inspectsdk.

Every error derives from :class:`InspectError` and keeps the failing values as attributes, so a
caller can act on them and the message says them.
"""

from __future__ import annotations

from collections.abc import Sequence


class InspectError(Exception):
    """Base class of every error raised by inspectsdk."""


class InspectWarning(UserWarning):
    """Base class of every warning issued by inspectsdk."""


class UnitsWarning(InspectWarning):
    """A part's size suggests it was loaded with the wrong units."""


class NotWatertightWarning(InspectWarning):
    """A part mesh is not closed; inside/outside and camera occlusion may be unreliable."""


class DegenerateFacesWarning(InspectWarning):
    """Zero-area or repeated faces were dropped from a part mesh."""


class MultipleBodiesWarning(InspectWarning):
    """A part mesh holds several separate bodies, scanned as one part."""


class FacesTurnedWarning(InspectWarning):
    """Faces of a part mesh wound against their neighbours, or a closed body whose normals
    pointed into it, were turned: the simulator sees a face only from its front."""


class PolicyRangeWarning(InspectWarning):
    """A policy returned actions outside [-1, 1]; they were clipped."""


class SubjectError(InspectError):
    """An error about one named input: keeps ``subject`` (also under the subclass's
    ``subject_attr``: ``source``, ``path``, ``robot``) and ``problem``, and says
    ``<label> 'subject': problem``."""

    label = "Input"
    subject_attr = "subject"

    def __init__(self, subject: str, problem: str):
        self.subject = subject
        self.problem = problem
        setattr(self, self.subject_attr, subject)
        super().__init__(f"{self.label} {subject!r}: {problem}")

    def __reduce__(self):  # picklable: errors cross process pools
        return (type(self), (self.subject, self.problem))


class MeshError(SubjectError, ValueError):
    """A mesh could not be used: the source and what is wrong with it."""

    label, subject_attr = "Mesh", "source"


class UnsupportedFormatError(MeshError):
    """The file's format is not one inspectsdk reads."""


class EmptyMeshError(MeshError):
    """The file is empty or holds no faces."""


class NonFiniteMeshError(MeshError):
    """Vertices hold NaN or infinite coordinates."""


class DegenerateMeshError(MeshError):
    """Faces of zero area, repeated vertices or out-of-range vertex indices."""


class SensorSpecError(InspectError, ValueError):
    """A SensorSpec field is out of its valid range."""

    def __init__(self, field: str, value: object, requirement: str):
        self.field = field
        self.value = value
        self.requirement = requirement
        super().__init__(f"SensorSpec.{field} = {value!r} is invalid: {requirement}")

    def __reduce__(self):
        return (type(self), (self.field, self.value, self.requirement))


class PassError(InspectError, ValueError):
    """A scan pass is malformed or does not cross the part."""

    def __init__(self, pass_index: int | None, problem: str):
        self.pass_index = pass_index
        self.problem = problem
        where = "Pass" if pass_index is None else f"Pass {pass_index}"
        super().__init__(f"{where}: {problem}")

    def __reduce__(self):
        return (type(self), (self.pass_index, self.problem))


class PoseError(InspectError, ValueError):
    """Sensor poses are malformed (shape, NaN, not a rigid transform)."""

    def __init__(self, name: str, problem: str):
        self.name = name
        self.problem = problem
        super().__init__(f"{name}: {problem}")

    def __reduce__(self):
        return (type(self), (self.name, self.problem))


class PluginNotFoundError(InspectError, LookupError):
    """No plugin of that name is installed in an entry-point group."""

    def __init__(
        self, group: str, name: str, available: Sequence[str], hint: str = "", what: str = ""
    ):
        import difflib

        self.group = group
        self.name = name
        self.available = tuple(available)
        close = difflib.get_close_matches(name, self.available, n=3)
        what = what or f"{group!r} plugin"
        msg = f"No {what} named {name!r}. Installed: {', '.join(self.available) or 'none'}."
        if close:
            msg += f" Did you mean: {', '.join(close)}?"
        if hint:
            msg += f" {hint}"
        self._init = (group, name, self.available, hint, what)
        super().__init__(msg)

    def __reduce__(self):
        return (type(self), self._init)
