"""Batched and out= forms of the Arm dynamics calls."""

import multiprocessing
import os
import sys
import threading

import numpy as np
import pytest

import softtouch

# Enough states for every core to get a share (split across threads), and an odd count.
LARGE = 2 * softtouch.Arm.PARALLEL_MIN_ROWS * max(2, os.cpu_count() or 1) + 17


@pytest.fixture(scope="module")
def arm():
    return softtouch.Arm.default()


def states(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-2, 2, (n, 3)), rng.uniform(-3, 3, (n, 3)), rng.uniform(-5, 5, (n, 3))


# name, arguments used from (q, qd, qdd), shape of one result
CALLS = [
    ("mass_matrix", 1, (3, 3)),
    ("gravity", 1, (3,)),
    ("bias", 2, (3,)),
    ("inverse_dynamics", 3, (3,)),
]


def call(arm, name, k, *args, **kw):
    return getattr(arm, name)(*args[:k], **kw)


@pytest.mark.parametrize("name, k, shape", CALLS)
# 2-5: a batch is computed 4 states at a time, the last group padded.
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, LARGE])
def test_batched_equals_loop_exactly(arm, name, k, shape, n):
    q, qd, qdd = states(n)
    out = call(arm, name, k, q, qd, qdd)
    assert out.shape == (n,) + shape and out.dtype == np.float64 and out.flags.c_contiguous
    loop = np.stack([call(arm, name, k, q[i], qd[i], qdd[i]) for i in range(n)])
    np.testing.assert_array_equal(out, loop)


@pytest.mark.parametrize("name, k, shape", CALLS)
def test_batched_accepts_lists_views_and_other_dtypes(arm, name, k, shape):
    q, qd, qdd = states(5)
    ref = call(arm, name, k, q, qd, qdd)
    # Nested lists, a Fortran-ordered copy, a strided view, float32 (converted).
    np.testing.assert_array_equal(call(arm, name, k, q.tolist(), qd.tolist(), qdd.tolist()), ref)
    np.testing.assert_array_equal(call(arm, name, k, np.asfortranarray(q), np.asfortranarray(qd), np.asfortranarray(qdd)), ref)
    big = np.zeros((10, 6))
    big[::2, ::2] = q
    big[1::2, 1::2] = qd
    np.testing.assert_array_equal(call(arm, name, k, big[::2, ::2], big[1::2, 1::2], qdd)[: 5], ref)
    q32 = q.astype(np.float32)
    np.testing.assert_array_equal(
        call(arm, name, k, q32, qd, qdd), call(arm, name, k, q32.astype(np.float64), qd, qdd)
    )


@pytest.mark.parametrize("name, k, shape", CALLS)
def test_empty_batch(arm, name, k, shape):
    q = np.zeros((0, 3))
    assert call(arm, name, k, q, q, q).shape == (0,) + shape


@pytest.mark.parametrize("name, k, shape", CALLS)
@pytest.mark.parametrize("n", [None, 4, LARGE])
def test_out_written_in_place_and_returned(arm, name, k, shape, n):
    if n is None:
        q, qd, qdd = (a[0] for a in states(1))
        full = shape
    else:
        q, qd, qdd = states(n)
        full = (n,) + shape
    ref = call(arm, name, k, q, qd, qdd)
    out = np.full(full, np.nan)
    got = call(arm, name, k, q, qd, qdd, out=out)
    assert got is out
    np.testing.assert_array_equal(out, ref)


@pytest.mark.parametrize("name, k, shape", CALLS)
def test_out_wrong_shape_dtype_layout(arm, name, k, shape):
    q, qd, qdd = states(4)
    full = (4,) + shape
    expected = "out must be a writeable C-contiguous float64 numpy array of shape (4, "
    bad = [
        (np.zeros((5,) + shape), "got shape (5, "),
        (np.zeros(shape), "got shape ("),
        (np.zeros(full, dtype=np.float32), "got dtype float32"),
        (np.zeros(full, dtype=np.int64), "got dtype int64"),
        (np.asfortranarray(np.zeros(full)) if len(full) > 1 and full[0] > 1 else np.zeros(full)[..., ::-1], "non-contiguous"),
        (np.zeros((8,) + shape)[::2], "non-contiguous"),
        ([[0.0] * 3] * 4, "got list"),
    ]
    ro = np.zeros(full)
    ro.flags.writeable = False
    bad.append((ro, "read-only"))
    for out, msg in bad:
        with pytest.raises(ValueError) as info:
            call(arm, name, k, q, qd, qdd, out=out)
        assert expected in str(info.value) and msg in str(info.value), str(info.value)
    # A single state wants a single result.
    with pytest.raises(ValueError, match=r"of shape \(3"):
        call(arm, name, k, q[0], qd[0], qdd[0], out=np.zeros(full))


def test_out_sharing_memory_with_a_batched_input_is_refused(arm):
    q, qd, qdd = states(4)
    with pytest.raises(ValueError, match="shares memory with an input"):
        arm.inverse_dynamics(q, qd, qdd, out=q)
    # A single state is copied before the call: out may be an input.
    x = q[0].copy()
    ref = arm.gravity(x)
    assert arm.gravity(x, out=x) is x
    np.testing.assert_array_equal(x, ref)


@pytest.mark.parametrize("name, k, shape", CALLS)
@pytest.mark.parametrize("n", [6, LARGE])
def test_non_finite_row_named(arm, name, k, shape, n):
    q, qd, qdd = states(n)
    row = n - 2
    for which in range(k):
        args = [q.copy(), qd.copy(), qdd.copy()]
        args[which][row, 1] = np.nan
        arg = ["q", "qd", "qdd"][which]
        out = np.full((n,) + shape, 7.0)
        with pytest.raises(ValueError) as info:
            call(arm, name, k, *args, out=out)
        msg = str(info.value)
        assert f"{arg}[{row}, 1] must be finite (got NaN): row {row} of the batch" == msg, msg
        # Nothing written.
        assert np.all(out == 7.0)


def test_mismatched_batches(arm):
    q, qd, qdd = states(4)
    with pytest.raises(ValueError, match=r"qd must have shape \(4, 3\) like q, got \(3, 3\)"):
        arm.bias(q, qd[:3])
    with pytest.raises(ValueError, match=r"qdd must have shape \(4, 3\) like q, got \(3,\)"):
        arm.inverse_dynamics(q, qd, qdd[0])
    with pytest.raises(ValueError, match=r"qd must have shape \(3,\) like q, got \(4, 3\)"):
        arm.bias(q[0], qd)
    with pytest.raises(ValueError, match=r"q must have shape \(N, 3\) for a batch of N states, got \(4, 2\)"):
        arm.gravity(q[:, :2])


def test_single_state_fast_path_and_fallbacks_agree(arm):
    q, qd, qdd = (a[3] for a in states(5))
    ref = arm.inverse_dynamics(q, qd, qdd)
    strided = np.zeros(6)
    strided[::2] = q
    for variant in (q.tolist(), tuple(q), strided[::2], q.copy(order="F")):
        np.testing.assert_array_equal(arm.inverse_dynamics(variant, qd, qdd), ref)


def test_batched_calls_from_threads(arm):
    # The GIL is released during a batch: concurrent calls give the same answers.
    q, qd, qdd = states(3000)
    ref = arm.inverse_dynamics(q, qd, qdd)
    results = [None] * 4

    def work(i):
        results[i] = arm.inverse_dynamics(q, qd, qdd)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, ref)


def test_batched_calls_of_mixed_sizes_from_threads_share_the_helpers(arm):
    # Callers racing for the helper threads (a helper busy with one caller's batch is
    # not offered another's): every result still equals the single-state loop.
    sizes = [LARGE, 3, softtouch.Arm.PARALLEL_MIN_ROWS, 2 * LARGE + 5, 1000, 64]
    data = [states(n, seed=n) for n in sizes]
    refs = [np.stack([arm.mass_matrix(q[i]) for i in range(len(q))]) for q, _, _ in data]
    errors = []

    def work(k):
        try:
            for _ in range(5):
                for (q, _, _), ref in zip(data, refs):
                    np.testing.assert_array_equal(arm.mass_matrix(q), ref)
        except AssertionError as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors[0]


def _batched_gravity_in_child(q, conn):
    conn.send(softtouch.Arm.default().gravity(q))
    conn.close()


@pytest.mark.skipif(sys.platform != "linux", reason="fork start method")
def test_batched_call_in_a_forked_child(arm):
    # The helper threads do not survive fork: a child starts its own (no hang, same result).
    q, _, _ = states(LARGE)
    ref = arm.gravity(q)  # the parent's helpers exist now
    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe()
    p = ctx.Process(target=_batched_gravity_in_child, args=(q, child))
    p.start()
    assert parent.poll(60), "no answer from the forked child"
    np.testing.assert_array_equal(parent.recv(), ref)
    p.join(60)
    assert p.exitcode == 0


@pytest.mark.parametrize("n", [1, LARGE])
def test_gravity_is_inverse_dynamics_at_rest(arm, n):
    # gravity() leaves out the terms that vanish at rest: equal values, not merely close.
    q, _, _ = states(n)
    z = np.zeros_like(q)
    np.testing.assert_array_equal(arm.gravity(q), arm.inverse_dynamics(q, z, z))
    np.testing.assert_array_equal(arm.gravity(q[0]), arm.inverse_dynamics(q[0], z[0], z[0]))


def unaligned(shape):
    """A float64 array whose data is not 8-byte aligned."""
    n = int(np.prod(shape))
    buf = np.zeros(8 * n + 1, dtype=np.uint8)
    a = np.frombuffer(buf.data, dtype=np.float64, count=n, offset=1).reshape(shape)
    assert not a.flags.aligned
    return a


def test_unaligned_inputs_are_copied_and_unaligned_out_refused(arm):
    q, qd, qdd = states(5)
    for shape, args in (((3,), (q[0], qd[0], qdd[0])), ((5, 3), (q, qd, qdd))):
        ref = arm.inverse_dynamics(*args)
        moved = []
        for a in args:
            u = unaligned(shape)
            u[...] = a
            moved.append(u)
        np.testing.assert_array_equal(arm.inverse_dynamics(*moved), ref)
        with pytest.raises(ValueError, match="got an unaligned array"):
            arm.inverse_dynamics(*args, out=unaligned(shape))


def test_arguments_by_keyword(arm):
    q, qd, qdd = states(3)
    out = np.empty((3, 3))
    assert arm.inverse_dynamics(q=q, qd=qd, qdd=qdd, out=out) is out
    np.testing.assert_array_equal(out, arm.inverse_dynamics(q, qd, qdd))
    with pytest.raises(TypeError):
        arm.gravity(q[0], np.empty(3))  # out is keyword-only
