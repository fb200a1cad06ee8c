"""The raw-address contract of kinematics.io.rawmem: a table keeps alive what it points at,
and a kernel reading through it gets the values numpy indexing gives."""

from __future__ import annotations

import gc
import weakref

import numba
import numpy as np
import pytest

from kinematics.io.rawmem import BlockTable, load_byte, load_float


@numba.njit
def _read(layout, b, rows, out):  # type: ignore[no-untyped-def]
    """Rows ``rows`` of block ``b`` read at their addresses, as float64, into ``out``."""
    for k in range(rows.size):
        at = layout[b, 0] + rows[k] * layout[b, 1]
        for c in range(layout[b, 3]):
            if layout[b, 4] == 1:
                out[k, c] = load_byte(at) != 0
            else:
                out[k, c] = load_float(at)
            at += layout[b, 2]


def _read_block(table: BlockTable, b: int, rows: np.ndarray) -> np.ndarray:
    out = np.empty((rows.size, table.layout[b, 3]))
    _read(table.layout, b, rows.astype(np.int64), out)
    return out


def test_a_table_keeps_its_blocks_alive_until_it_goes() -> None:
    block = np.arange(12.0).reshape(4, 3)
    alive = weakref.ref(block)
    table = BlockTable([block], [2])
    del block
    gc.collect()
    assert alive() is not None, "the table must hold the arrays it has the addresses of"
    np.testing.assert_array_equal(
        _read_block(table, 0, np.arange(4)), np.arange(12.0).reshape(4, 3)
    )
    del table
    gc.collect()
    assert alive() is None  # the check above can fail: nothing else held the block


def test_a_staged_block_keeps_its_buffer_alive_until_staged_again() -> None:
    block = np.asfortranarray(np.arange(20.0).reshape(10, 2))
    table = BlockTable([block], [0])
    buffer = np.ascontiguousarray(block[6:10])
    alive = weakref.ref(buffer)
    table.stage(0, buffer, 6)
    del buffer
    gc.collect()
    assert alive() is not None
    np.testing.assert_array_equal(_read_block(table, 0, np.arange(6, 10)), block[6:10])
    table.stage(0, np.ascontiguousarray(block[0:4]), 0)
    gc.collect()
    assert alive() is None
    np.testing.assert_array_equal(_read_block(table, 0, np.arange(4)), block[0:4])


def test_reads_through_a_table_give_every_value_of_every_layout() -> None:
    rng = np.random.default_rng(3)
    base = rng.normal(size=(9, 8))
    flags = rng.random((9, 5)) < 0.5
    blocks = [
        base,  # row-major
        np.asfortranarray(base),  # column-major
        base[::2, 1::3],  # strided both ways
        base[::-1, ::-1],  # negative strides
        base[:, 4:5],  # one column of a wider array
        flags,
        flags.T.copy().T,  # bool, column-major
    ]
    table = BlockTable(blocks, [3] * len(blocks))
    for b, m in enumerate(blocks):
        np.testing.assert_array_equal(_read_block(table, b, np.arange(m.shape[0])), m)


def test_it_refuses_arrays_it_cannot_describe() -> None:
    with pytest.raises(ValueError, match="2-D float64 or bool"):
        BlockTable([np.zeros(3)], [0])
    with pytest.raises(ValueError, match="2-D float64 or bool"):
        BlockTable([np.zeros((3, 2), np.int64)], [0])
    table = BlockTable([np.zeros((3, 2))], [0])
    with pytest.raises(ValueError, match="cannot be staged"):
        table.stage(0, np.zeros((3, 3)), 0)
