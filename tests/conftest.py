import pytest


@pytest.fixture(autouse=True, scope="session")
def _single_threaded_blas():
    # as in a real run (fpd_fv.simulation.run_case): BLAS thread pools spin-wait
    # between the small dot products of CG and slow it down several times
    from fpd_fv.simulation import single_threaded_blas

    with single_threaded_blas():
        yield
