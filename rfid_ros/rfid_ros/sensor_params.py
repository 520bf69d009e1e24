"""The sensor model as ROS parameters (``sensor.*``), shared by the reader and the localizer.

The simulated reader uses these values as the truth, the localizer as its belief, the
planner its read ranges straight ahead as its probe edges; giving them different values is how
model mismatch is tested. The localizer's belief differs from the others' in one default:
``sensor.p_false`` is :data:`rfid_core.sensor_model.BELIEF_P_FALSE` (``BELIEF_SENSOR_PARAMS``).

``sensor.reader`` names a preset of :mod:`rfid_core.readers` (``default``, ``paper``): the
model is then that reader's range table, with its own levels, and this node's
``sensor.p_miss``, ``sensor.p_false`` and ``sensor.edge_width``; the other shape parameters
(``sensor.levels`` included) are not used. Empty (the default) builds the model from the
``sensor.*`` values.

``sensor.levels`` picks a level set (:func:`rfid_core.sensor_model.level_set`): ``N > 0``
replaces ``sensor.intensities_db`` (and, for the range table, ``sensor.ranges``) with the
set's N levels (4: the paper's 3/6/9/12 dB at 1/2/3/4 m; 6 and 8 add levels below 3 dB down
to a 0.25 m read range; the default is :data:`rfid_core.sensor_model.DEFAULT_LEVELS`, 8); 0
takes the two lists as given.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
import math
from typing import Any

from rfid_core.readers import reader_model, READERS
from rfid_core.sensor_model import (
    BELIEF_P_FALSE,
    DEFAULT_LEVELS,
    level_set,
    LinkBudgetModel,
    MAX_LEVELS,
    model_from_params,
    RangeTableModel,
    SensorModel,
)
from rfid_ros.params import Param

PREFIX = 'sensor.'

READER = PREFIX + 'reader'

_SENSOR_PARAMS = (
    Param(READER, '', 'A reader preset (' + ', '.join(READERS) + ') instead of the sensor.* '
          'shape; empty: the sensor.* values.', choices=('', *READERS)),
    Param(PREFIX + 'model', 'range_table', 'Sensor model: range_table or link_budget.',
          choices=('range_table', 'link_budget')),
    Param(PREFIX + 'levels', DEFAULT_LEVELS,
          'Power levels of a scan from the level set (rfid_core.sensor_model.level_set; 4: '
          "the paper's, 6 and 8 add levels down to a 0.25 m read range), replacing "
          'intensities_db and, for range_table, ranges; 0: those lists as given. Not used '
          'with sensor.reader (a preset has its own levels).',
          0, MAX_LEVELS),
    Param(PREFIX + 'intensities_db', (3.0, 6.0, 9.0, 12.0),
          'Relative transmit intensities of a scan (dB), ascending.', -60.0, 60.0),
    Param(PREFIX + 'angles', (-math.pi / 4.0, 0.0, math.pi / 4.0),
          'Antenna angles of a scan in the base frame (rad), ascending.', -math.pi, math.pi),
    Param(PREFIX + 'ranges', (1.0, 2.0, 3.0, 4.0),
          'range_table: read range per intensity (m).', 0.01, 100.0),
    Param(PREFIX + 'beam_half_width', math.pi / 4.0,
          'range_table: half-width of each antenna beam (rad).', 0.01, math.pi),
    Param(PREFIX + 'edge_width', 0.0,
          'range_table: width of a soft range edge (m); 0 for hard edges.', 0.0, 10.0),
    Param(PREFIX + 'p_miss', 0.0, 'Probability that a tag in range is not read.', 0.0, 0.49),
    Param(PREFIX + 'p_false', 0.0, 'Probability of a read with no tag in range.', 0.0, 0.49),
    Param(PREFIX + 'offset_dbm', 5.5,
          'link_budget: transmit power (dBm) at relative intensity 0 dB.', -100.0, 100.0),
    Param(PREFIX + 'antenna_gain_dbi', 6.0, 'link_budget: reader antenna gain (dBi).',
          -100.0, 100.0),
    Param(PREFIX + 'beamwidth', math.radians(70.0),
          'link_budget: -3 dB beamwidth of the reader antenna (rad).', 0.01, 2.0 * math.pi),
    Param(PREFIX + 'front_to_back_db', 20.0, 'link_budget: antenna front-to-back ratio (dB).',
          0.0, 100.0),
    Param(PREFIX + 'tag_gain_dbi', 2.0, 'link_budget: tag antenna gain (dBi).', -100.0, 100.0),
    Param(PREFIX + 'tag_sensitivity_dbm', -18.0, 'link_budget: tag chip sensitivity (dBm).',
          -100.0, 100.0),
    Param(PREFIX + 'frequency_hz', 915e6, 'link_budget: carrier frequency (Hz).', 1e6, 1e11),
    Param(PREFIX + 'softness_db', 1.0,
          'link_budget: width of the read-probability edge in link margin (dB).', 0.01, 100.0),
)


def sensor_params(**defaults: Any) -> tuple[Param, ...]:
    """The ``sensor.*`` parameters with some defaults of one node's own (keys without the
    prefix); ValueError for a name that is not one of them."""
    names = {p.name for p in _SENSOR_PARAMS}
    unknown = sorted(PREFIX + k for k in defaults if PREFIX + k not in names)
    if unknown:
        raise ValueError(f'unknown sensor parameter(s) {unknown}')
    return tuple(replace(p, default=defaults[p.name[len(PREFIX):]])
                 if p.name[len(PREFIX):] in defaults else p for p in _SENSOR_PARAMS)


# The reader's and the planner's: the reader as it is (the simulated one's truth).
SENSOR_PARAMS = sensor_params()
# The localizer's belief of the reader: the same, allowing for false reads.
BELIEF_SENSOR_PARAMS = sensor_params(p_false=BELIEF_P_FALSE)

_KEYS = {
    'range_table': tuple(RangeTableModel().to_params()),
    'link_budget': tuple(LinkBudgetModel().to_params()),
}


def sensor_model_from(values: Mapping[str, Any]) -> SensorModel:
    """Build the sensor model from a node's parameter values; ValueError with the reason."""
    preset = values.get(READER, '')
    if preset:
        return reader_model(str(preset), values.get(PREFIX + 'p_miss', 0.0),
                            values.get(PREFIX + 'p_false', 0.0),
                            values.get(PREFIX + 'edge_width', 0.0))
    kind = values[PREFIX + 'model']
    if kind not in _KEYS:
        raise ValueError(f'sensor.model must be one of {sorted(_KEYS)}, got {kind!r}')
    params = {k: values[PREFIX + k] for k in _KEYS[kind] if PREFIX + k in values}
    params['model'] = kind
    levels = values.get(PREFIX + 'levels', 0)
    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 0:
        raise ValueError(f'sensor.levels must be an integer >= 0, got {levels!r}')
    if levels:
        # The lists a level set replaces must still be sound: a bad value is refused, not
        # kept silently for the day sensor.levels goes to 0.
        model_from_params(params)
        intensities, ranges = level_set(levels)
        params['intensities_db'] = list(intensities)
        if kind == 'range_table':
            params['ranges'] = list(ranges)
    return model_from_params(params)


def check_sensor(values: Mapping[str, Any]) -> str | None:
    """Cross-field check for Parameters: why the sensor parameters are refused, or None."""
    try:
        sensor_model_from(values)
    except ValueError as err:
        return f'sensor: {err}'
    return None
