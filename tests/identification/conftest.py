import pytest


@pytest.fixture(scope="session")
def nominal():
    from softarm.model import nominal_parameters

    return nominal_parameters()


@pytest.fixture(scope="session")
def truth(nominal):
    """Perturbed from nominal by 20-40 % (issue's round trip): k x1.3, alpha, A, beta, gamma, D."""
    return nominal.with_overrides(k=tuple(1.3 * c for c in nominal.k), alpha=0.55, A=0.15 * 1.3,
                                  beta=0.98 * 0.7, gamma=0.25 * 1.35, D=nominal.D * 1.3)
