"""mlsr: provably correct control of linear stochastic systems.

Multi-layered simulation relations (van Huijgevoort & Haesaert): from a problem (an LTI model
with Gaussian noise, state and input boxes, a grid, an scLTL formula over box regions, layers
ε_1 > ε_2 > …) mlsr builds a finite abstraction and a controller with a guaranteed lower bound
on the probability that the real system satisfies the formula.

    import mlsr
    problem = mlsr.Problem.from_file("experiments/carpark1d.toml")
    policy = mlsr.synthesize(problem)
    policy.bound_at_initial_state            # the guarantee at [synthesis] initial_state
    controller = mlsr.Controller(policy, x0=[-8.0])
    u = controller.input(); controller.observe(x_next)

Every function validates as the command line does; bad input raises InputError with the
command line's message (key, value, what is accepted). docs/python.md has the whole API.
"""

from ._core import (  # noqa: F401
    Controller,
    InputError,
    InternalError,
    Policy,
    Problem,
    __version__,
    load_policy,
    quantify,
    synthesize,
    tune,
    verify,
)
from ._toml import DictError, dict_to_toml


def _problem_from_dict(d, source="<dict>"):
    """A problem from a dict shaped like the TOML file (SPEC §10): {"model": {"A": [[0.9]], ...},
    "layers": [{"epsilon": 0.5}, ...], ...}; numpy arrays are accepted. Validated as a file."""
    if not isinstance(d, dict):
        raise InputError(f"{source}: Problem.from_dict takes a dict, got {type(d).__name__}")
    try:
        text = dict_to_toml(d)
    except DictError as e:
        raise InputError(f"{source}: {e}") from None
    return Problem.from_toml(text, source)


Problem.from_dict = staticmethod(_problem_from_dict)

__all__ = [
    "Controller",
    "InputError",
    "InternalError",
    "Policy",
    "Problem",
    "__version__",
    "load_policy",
    "quantify",
    "synthesize",
    "tune",
    "verify",
]
