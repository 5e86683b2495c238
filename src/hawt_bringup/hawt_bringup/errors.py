"""The error classes of every subsystem whose messages are meant for the user."""

from __future__ import annotations


def user_errors() -> tuple[type[Exception], ...]:
    """The exception classes whose message the CLI prints as a one-line error (installed ones)."""
    from hawt_analysis.preflight import PreflightError
    from hawt_common.config import ConfigError
    from hawt_plant_sim.model import ModelError
    from hawt_plant_sim.wind import WindError

    from hawt_bringup.launch import LaunchError

    out: list[type[Exception]] = [ConfigError, ModelError, WindError, LaunchError, PreflightError]
    try:
        from hawt_bag import BagError

        out.append(BagError)
    except ImportError:
        pass
    try:
        from hawt_analysis.closed_loop_analysis import AnalysisError
        from hawt_analysis.experiments import ExperimentError
        from hawt_analysis.identify import IdentifyError
        from hawt_analysis.replay import ReplayError

        out += [ReplayError, ExperimentError, IdentifyError, AnalysisError]
    except ImportError:
        pass
    return tuple(out)
