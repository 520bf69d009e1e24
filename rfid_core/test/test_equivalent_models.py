"""The belief's scaled views and equivalents (rfid_core.equivalent_models), by closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.equivalent_models import (
    link_budget_like,
    nominal_read_ranges,
    range_table_like,
    rssi_model_for,
    ScaledModel,
    with_edges,
)
from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel


def test_a_scaled_table_is_the_table_with_its_ranges_scaled():
    table = RangeTableModel(edge_width=0.1)
    scaled = ScaledModel(table, range_scale=1.3)
    longer = RangeTableModel(ranges=tuple(1.3 * r for r in table.ranges), edge_width=0.13)
    rng = np.random.default_rng(2)
    x, y = rng.uniform(-5, 5, 400), rng.uniform(-5, 5, 400)
    np.testing.assert_allclose(scaled.p_found(x, y), longer.p_found(x, y), atol=1e-12)
    np.testing.assert_allclose(nominal_read_ranges(scaled)[:, 0], longer.ranges)
    assert scaled.max_range == pytest.approx(1.3 * table.max_range)


def test_views_merge_and_keep_their_kind_through_an_edge_change():
    table = RangeTableModel()
    a = ScaledModel(ScaledModel(table, range_scale=0.5, p_miss=0.1), level_scale=(1, 2, 3, 4))
    assert a.base is table and a.p_miss == 0.1
    np.testing.assert_allclose(a.scales[:, 0], [0.5, 1.0, 1.5, 2.0])
    soft = with_edges(a, edge_width=0.2)
    assert type(soft) is ScaledModel and soft.base.edge_width == 0.2
    np.testing.assert_array_equal(soft.scales, a.scales)


def test_a_view_refuses_to_hide_a_subclass_that_samples_its_own_way():
    class Faded(ScaledModel):
        pass

    with pytest.raises(ValueError, match='replace'):
        ScaledModel(Faded(RangeTableModel()), range_scale=2.0)
    for bad in ({'range_scale': 0.0}, {'beam_scale': math.nan}, {'level_scale': (1, 2)},
                {'p_miss': 0.6}):
        with pytest.raises(ValueError):
            ScaledModel(RangeTableModel(), **bad)


def test_the_other_kind_of_reader_reaches_as_far_along_the_boresight():
    table = RangeTableModel()  # the paper's 1 / 2 / 3 / 4 m: steps unlike a link budget's
    like = link_budget_like(table)
    assert isinstance(like, ScaledModel) and isinstance(like.base, LinkBudgetModel)
    np.testing.assert_allclose(nominal_read_ranges(like)[:, 1], table.ranges, rtol=1e-9)
    back = range_table_like(like, edge_width=0.0)
    np.testing.assert_allclose(back.ranges, table.ranges, rtol=1e-9)
    assert back.beam_half_width == pytest.approx(table.beam_half_width)


def test_a_tables_rssi_is_its_link_budgets_shifted_by_the_path_both_ways():
    table = RangeTableModel()
    like = link_budget_like(table)
    rm = rssi_model_for(table)
    # a level whose range is s times the link budget's: the path both ways, 40 log10 s dB
    want = 40.0 * np.log10(like.scales[:, 0])
    np.testing.assert_allclose(rm.level_offsets_db, want, atol=1e-12)
    base = rssi_model_for(like.base)
    x, y = np.array([0.7]), np.array([0.0])
    np.testing.assert_allclose(rm.predicted_dbm(x, y) - base.predicted_dbm(x, y),
                               np.broadcast_to(want[:, None], (4, 3))[None], atol=1e-9)
