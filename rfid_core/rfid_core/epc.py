"""EPCs (tag identities) as the system takes them from goals, parameters and reads (ROS-free).

An EPC is hex, whole bytes, written with or without separators (spaces, ``:``, ``-``) in any
case; the system keeps it upper-case without separators. Gen2 allows at most 496 bits, so a
longer one is no tag's and is refused, as is text that holds separators only (which would
otherwise normalise to '' and mean "any tag").
"""

from __future__ import annotations

# The longest EPC (hex characters): Gen2's 496 bits.
MAX_EPC_CHARS = 124
_SEPARATORS = (':', '-')


def _shown(text: str, limit: int = 40) -> str:
    """``text`` for a message: a hostile one must not become a megabyte log line."""
    return repr(text) if len(text) <= limit else f'{text[:limit]!r}... ({len(text)} characters)'


def normalise_epc(epc: str) -> str:
    """Upper-case hex without separators ('' for '' or blanks: any tag); ValueError (with
    the reason) when it is not whole bytes of hex, holds separators only or is longer than
    an EPC can be."""
    if not isinstance(epc, str):
        raise ValueError(f'EPC must be a string, got {type(epc).__name__}')
    if len(epc) > 4 * MAX_EPC_CHARS:  # even one separator per digit would not make it one
        raise ValueError(f'EPC is at most {MAX_EPC_CHARS} hex characters (496 bits), got '
                         f'{_shown(epc)}')
    text = ''.join(epc.split())
    if not text:
        return ''
    for sep in _SEPARATORS:
        text = text.replace(sep, '')
    if not text:
        raise ValueError(f'EPC holds separators only, no hex digit: {_shown(epc)} '
                         "(use '' for any tag)")
    text = text.upper()
    if len(text) > MAX_EPC_CHARS:
        raise ValueError(f'EPC is at most {MAX_EPC_CHARS} hex characters (496 bits), got '
                         f'{len(text)}')
    try:
        bytes.fromhex(text)
    except ValueError:
        raise ValueError(f'EPC must be hex, whole bytes, got {_shown(epc)}') from None
    return text
