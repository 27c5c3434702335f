import numpy as np

from btfquilt._blas import blas_threads, one_blas_thread, single_threaded


def test_one_blas_thread_sets_and_restores_the_thread_count():
    before = blas_threads()
    with one_blas_thread():
        assert blas_threads() == 1
        np.linalg.eigh(np.eye(50))
    assert blas_threads() == before


def test_single_threaded_holds_while_the_function_runs():
    seen = []
    single_threaded(lambda: seen.append(blas_threads()))()
    assert seen == [1]
