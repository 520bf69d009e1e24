"""EPC validation shared by goals, the reader's parameters and its backends."""

from __future__ import annotations

import pytest

from rfid_core.epc import MAX_EPC_CHARS, normalise_epc


def test_an_epc_is_kept_upper_case_without_separators():
    assert normalise_epc('e2 80:11-70') == 'E2801170'
    assert normalise_epc('') == '' and normalise_epc('  ') == ''  # any tag
    assert normalise_epc('ab' * (MAX_EPC_CHARS // 2)) == 'AB' * (MAX_EPC_CHARS // 2)


@pytest.mark.parametrize('epc, says', [
    ('-', 'separators only'), ('::--', 'separators only'), (' - : ', 'separators only'),
    ('AB' * 63, 'at most 124 hex characters'), ('A' * 1_000_000, 'at most 124'),
    ('-' * 1_000_000, 'at most 124'), ('ABC', 'whole bytes'), ('xyz0', 'must be hex'),
])
def test_what_names_no_tag_is_refused_with_a_short_reason(epc, says):
    with pytest.raises(ValueError, match=says) as err:
        normalise_epc(epc)
    assert len(str(err.value)) < 200


def test_a_non_string_is_refused():
    with pytest.raises(ValueError, match='must be a string'):
        normalise_epc(12)
