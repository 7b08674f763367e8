"""The two exception families: bad input (LarynxSimError, exit 2) and larynx-sim's own
failures (InternalError, exit 1), which `except LarynxSimError` never catches."""

import pytest

from larynx_sim.models.errors import (
    InputFileError,
    InternalError,
    LarynxSimError,
    ParameterError,
    PhysicsError,
    RenderError,
    StartCollision,
)


@pytest.mark.parametrize("cls", [ParameterError, InputFileError, StartCollision])
def test_bad_input_is_a_larynx_sim_error(cls):
    assert issubclass(cls, LarynxSimError) and not issubclass(cls, InternalError)


@pytest.mark.parametrize("cls", [PhysicsError, RenderError])
def test_own_failures_are_internal_and_never_bad_input(cls):
    assert issubclass(cls, InternalError) and not issubclass(cls, LarynxSimError)
    with pytest.raises(cls):  # an `except LarynxSimError` lets it through
        try:
            raise cls("diverged")
        except LarynxSimError:
            pytest.fail("an internal failure was caught as bad input")


def test_parameter_error_is_also_a_value_error():
    assert issubclass(ParameterError, ValueError) and issubclass(StartCollision, ParameterError)


@pytest.mark.parametrize("cls, code", [(ParameterError, 2), (InputFileError, 2), (PhysicsError, 1),
                                       (RenderError, 1), (RuntimeError, 1)])
def test_the_cli_exit_code_follows_the_family(capsys, monkeypatch, cls, code):
    import larynx_sim.analysis.kinematics_report as report
    from larynx_sim.sim.cli.main import main

    def fail(*args, **kwargs):
        raise cls("multi\nline message")

    monkeypatch.setattr(report, "kinematics_report", fail)
    assert main(["kinematics"]) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "multi line message" in err
    assert ("internal error" in err) == (code == 1)
