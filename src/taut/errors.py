"""Every error taut raises on purpose: one base class, one subclass per kind of failure.

Catch :class:`TautError` for anything taut refuses; catch a subclass for one
kind.  Errors about bad input also subclass the built-in type they always
were (``ValueError``, ``TypeError``, ``ImportError``), so ``except ValueError``
in existing code keeps working.  Every message names the argument, the
option or the config key it is about.

The hierarchy::

    TautError
    ├── ProblemError (ValueError)           an AllocationProblem cannot be built from the input
    │   ├── ProblemTypeError (TypeError)    ... because an argument has the wrong type
    │   └── RankDeficientError              ... because W has rank < m (a singular pose)
    ├── UnsupportedProblemError (ValueError) a back-end cannot solve this kind of problem
    ├── BackendError                        about a back-end as such
    │   ├── UnknownBackendError (ValueError)    no back-end of that name
    │   ├── BackendUnavailable (ImportError)    its package is not installed
    │   └── BackendOptionError (ValueError)     an option it does not take, or a bad value
    ├── MissingDependencyError (ImportError) an optional package is missing (names the extra)
    ├── ConfigError (ValueError)            a settings file or table is invalid (names the key path)
    ├── RobotModelError (ValueError)        a robot description (or a pose of it) is inconsistent
    ├── KinematicsError (ValueError)        lengths, a guess or a covariance given to kinematics are invalid
    ├── CableModelError (ValueError)        a cable model's input is invalid, or its equations have no solution
    ├── WorkspaceError (ValueError)         a workspace request is invalid (grid, wrench, limits, method)
    ├── InfeasibleTrajectoryError (ValueError) a run's trajectory leaves the robot's wrench-feasible workspace
    ├── WorkBudgetError (ValueError)        a request's estimated memory or time is beyond its budget
    ├── DivergenceError (RuntimeError)      a closed-loop run left its workspace or became non-finite
    ├── ClusterError (RuntimeError)         a Dask cluster cannot be started or reached, or cannot run taut
    ├── RunLogError (ValueError)            a run's log on disk is unreadable and nothing of it can be recovered
    ├── ViewError (ValueError)              a folder ``taut view`` cannot draw (names the folder and what it lacks)
    └── ServiceError                        about talking to a ``taut serve`` server
        ├── ServiceUnavailable (ConnectionError)  no reply in time: server gone, hung, or it needs keys
        └── RequestRefused (ValueError)           the server answered with an error code
"""

from __future__ import annotations

from collections.abc import Iterable


class TautError(Exception):
    """Base class of every error taut raises on purpose."""


class ProblemError(TautError, ValueError):
    """The input does not describe a valid allocation problem (shape, NaN, bound order, weights)."""


class ProblemTypeError(ProblemError, TypeError):
    """An argument of an allocation problem has the wrong type (complex, text, masked, None)."""


class RankDeficientError(ProblemError):
    """W has rank < m: no tensions can produce an arbitrary wrench (a singular pose)."""


class UnsupportedProblemError(TautError, ValueError):
    """A back-end cannot solve this kind of problem (e.g. redundancy 2 for an r <= 1 method)."""


class BackendError(TautError):
    """Base class of the errors about a back-end as such."""


class UnknownBackendError(BackendError, ValueError):
    """No back-end has that name (or that solver variant is not offered here)."""


class BackendUnavailable(BackendError, ImportError):
    """A back-end's package is not installed; the message names the extra to install."""


class BackendOptionError(BackendError, ValueError):
    """An option given to a back-end is unknown or has a wrong value."""


class MissingDependencyError(TautError, ImportError):
    """An optional package is not installed; the message names the extra to install."""


class ConfigError(TautError, ValueError):
    """Invalid settings; the message names the source and the key path (``allocation.max_rate``)."""


class RobotModelError(TautError, ValueError):
    """A robot description is inconsistent (geometry, inertia, cable set), or a pose of it (NaN, a rotation
    that is not orthonormal); the message names the field."""


class KinematicsError(TautError, ValueError):
    """Cable lengths, a guess or a covariance given to the kinematics (forward kinematics, sensitivity) are
    invalid (shape, NaN, negative length); the message names the argument."""


class RobotTypeError(RobotModelError, TypeError):
    """An argument that stands for a robot's pose is of the wrong kind (not a ``Pose``, or one pose where a
    batch is needed)."""


class CableModelError(TautError, ValueError):
    """A cable model cannot give what was asked: invalid properties or end points, a tension or length out of its
    range, or an equilibrium its solver did not find; the message names the argument and the cable."""


class WorkspaceError(TautError, ValueError):
    """A workspace request is invalid (grid bounds or step, wrench, wrench box, limits, method); the message
    names the argument."""


class InfeasibleTrajectoryError(TautError, ValueError):
    """Before a run: at some instant of the desired trajectory no tensions within the robot's limits give the
    wrench it needs; the message names the first such time and pose."""


class WorkBudgetError(TautError, ValueError):
    """A request whose estimated memory or time is beyond the budget; the message gives the estimate and the
    option that runs it anyway."""


class DivergenceError(TautError, RuntimeError):
    """A closed-loop run left its workspace box or its state became non-finite."""


class SolverError(TautError, RuntimeError):
    """A solver returned neither an answer nor a proof where taut needs one (an LP that gives no verdict)."""


class ClusterError(TautError, RuntimeError):
    """A sweep's Dask cluster cannot be started or reached, has no workers, or its workers cannot run this
    taut; the message names the option (``--scheduler``, ``--workers``)."""


class RunLogError(TautError, ValueError):
    """A run's log cannot be written as asked (a closed writer, fields that change between ticks) or, on disk,
    cannot be read (damaged ``log.npz`` and no complete chunk); the message names the file."""


class ViewError(TautError, ValueError):
    """A folder ``taut view`` cannot draw: neither a closed-loop run nor a workspace, or one without the
    robot's geometry; the message names the folder and the file or key it lacks."""


class ServiceError(TautError):
    """Base class of the errors of the allocation service (:mod:`taut.service`)."""


class ServiceUnavailable(ServiceError, ConnectionError):
    """No reply from the server within the timeout (server gone, hung, or it requires CURVE keys)."""


class ServiceEncodingError(ServiceError, TypeError):
    """A value the service's protocol cannot carry (it carries numbers, text, bytes, lists and maps)."""


class RequestRefused(ServiceError, ValueError):
    """The server refused a request; ``code`` is the protocol's error code (docs/service.md).

    The server's request decoder raises it too, and turns it into the error reply.

    Parameters
    ----------
    code : str
        Error code of the protocol, e.g. ``"bad-field"`` or ``"unknown-session"``.
    message : str
        One line naming the field or the session it is about.
    """

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        return type(self), (self.code, self.message)


def closest_match(word: str, choices: Iterable[str]) -> str | None:
    """The choice closest to ``word`` (difflib's ratio of at least 0.6, case-insensitive), or None.

    Parameters
    ----------
    word : str
        What was given.
    choices : iterable of str
        What would have been understood.

    Returns
    -------
    str or None
    """
    import difflib

    by_folded: dict[str, str] = {}
    for choice in choices:
        by_folded.setdefault(choice.casefold(), choice)
    match = difflib.get_close_matches(word.casefold(), list(by_folded), n=1)
    return by_folded[match[0]] if match else None


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """``", did you mean 'x'?"`` for the choice closest to ``word`` (:func:`closest_match`), or ``""``.

    The suffix of a message about an unknown key or name: ``f"{key}: unknown
    key{did_you_mean(key, known)}"``.

    Parameters
    ----------
    word, choices
        As for :func:`closest_match`.

    Returns
    -------
    str
    """
    match = closest_match(word, choices)
    return f", did you mean {match!r}?" if match is not None else ""


__all__ = [
    "BackendError",
    "BackendOptionError",
    "BackendUnavailable",
    "CableModelError",
    "ClusterError",
    "ConfigError",
    "DivergenceError",
    "InfeasibleTrajectoryError",
    "KinematicsError",
    "MissingDependencyError",
    "ProblemError",
    "ProblemTypeError",
    "RankDeficientError",
    "RequestRefused",
    "RobotModelError",
    "RobotTypeError",
    "RunLogError",
    "ServiceEncodingError",
    "ServiceError",
    "ServiceUnavailable",
    "SolverError",
    "TautError",
    "UnknownBackendError",
    "UnsupportedProblemError",
    "ViewError",
    "WorkBudgetError",
    "WorkspaceError",
    "closest_match",
    "did_you_mean",
]
