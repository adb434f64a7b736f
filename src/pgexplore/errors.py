"""Errors raised at the library's boundary.

Every error a user can cause derives from :class:`PgexploreError` (a ``ValueError``), so the
CLI can turn it into a one-line message and exit code 2 without a traceback.
"""


class PgexploreError(ValueError):
    """Base class of every input error pgexplore raises on purpose."""


class InvalidMDPError(PgexploreError):
    """An MDP's arrays or metadata are malformed; the message names the offending entry."""


class SpecError(PgexploreError):
    """A spec string (``NAME:key=value,...``) names an unknown MDP, key or a bad value."""


class MDPFileError(PgexploreError):
    """An MDP file is unreadable, truncated or does not follow the documented format."""


class NumericalError(PgexploreError):
    """A run produced a non-finite number (NaN or infinity); the message names run and episode."""


class InvalidArgumentError(PgexploreError):
    """A function or CLI argument (gamma, a policy, a distribution) is out of its domain."""


class DirectoryBusyError(InvalidArgumentError):
    """A results directory is locked by another live pgexplore process (two writers); a lock
    left by a killed process is released by the kernel and never blocks."""


class StorageError(PgexploreError):
    """A result file could not be written (a full disk, a file-size limit, no permission); the
    message names the path and the cause. What was written before stays valid: every file is
    written to a temporary name and renamed, so ``--resume`` continues once space returns.
    The command line exits with ``EXIT_STORAGE`` (3) for it."""


EXIT_STORAGE = 3
