import numpy as np
import pytest
from threadpoolctl import ThreadpoolController

from btfquilt._blas import blas_threads, one_blas_thread, single_threaded


@pytest.fixture
def two_blas_threads():
    """Two BLAS threads while the test runs, whatever the suite's count (one in pytest-xdist's
    workers, see conftest.py): a count that :func:`one_blas_thread` changes and restores."""
    with ThreadpoolController().limit(limits=2, user_api="blas"):
        assert blas_threads() == 2
        yield


@pytest.mark.usefixtures("two_blas_threads")
def test_one_blas_thread_sets_and_restores_the_thread_count():
    before = blas_threads()
    with one_blas_thread():
        assert blas_threads() == 1
        np.linalg.eigh(np.eye(50))
    assert blas_threads() == before


@pytest.mark.usefixtures("two_blas_threads")
def test_single_threaded_holds_while_the_function_runs():
    seen = []
    single_threaded(lambda: seen.append(blas_threads()))()
    assert seen == [1]
