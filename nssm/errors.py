"""The exception hierarchy of nssm.

Every error a user can cause (bad mesh, bad config, bad or foreign artifact)
derives from :class:`NssmError`; stage CLIs catch it, print its message and
exit non-zero without a traceback. Anything else is a bug and keeps its traceback.
"""


class NssmError(Exception):
    """Base class of all user-facing errors."""


class ConfigError(NssmError):
    """The configuration is invalid (wrong key, wrong type, inconsistent values)."""


class InputMeshError(NssmError):
    """An input mesh cannot be read or is refused by intake.

    The message names the file, the defect and what to do about it.
    """

    def __init__(self, path, defect, hint=""):
        self.path = str(path)
        self.defect = defect
        self.hint = hint
        message = f"{self.path}: {defect}"
        if hint:
            message += f" -- {hint}"
        super().__init__(message)


class ArtifactError(NssmError):
    """An artifact is missing, foreign, from an older layout, truncated or incomplete."""


class DatasetError(NssmError):
    """A dataset, pair list or ground-truth file is missing or inconsistent."""


class StageNotImplementedError(NssmError):
    """The stage exists in the DAG but its implementation has not landed yet."""
