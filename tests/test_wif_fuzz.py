"""No byte sequence makes the reader fail other than with InputError (hypothesis, ~200 examples)."""

from __future__ import annotations

import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import SAMPLES, SHARED_DATA
from weave.analysis import minimal_repeat, weave_class
from weave.draft import Draft
from weave.errors import InputError
from weave.wif import parse_wif, write_wif

SHARED_WIF = SHARED_DATA / "wif"
# the real files when ../shared is there (CI), the samples always
SEEDS = [p.read_bytes() for folder in (SHARED_WIF, SAMPLES) for p in sorted(folder.glob("*.wif"))]
FUZZ = dict(deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
                derandomize=True)

# Bytes that matter to the format, to make mutations land on structure more often than chance would.
TOKENS = [b"=", b",", b";", b"[", b"]", b"\r", b"\n", b"0", b"-1", b"99999", b"1e400", b"nan", b"\xff", b"\x00",
          b"\xef\xbb\xbf", b"[TREADLING]", b"[LIFTPLAN]", b"Threads=", b"Color=", b"Units=inches"]


def outcome(data: bytes) -> None:
    """Parse; a draft must then survive the analysis and a rewrite. Anything but InputError fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            draft = parse_wif(data, source="fuzz.wif")
        except InputError as err:
            assert str(err).startswith("fuzz.wif") and "\n" not in str(err)
            return
        assert isinstance(draft, Draft)
        if draft.ends * draft.picks <= 200_000:
            weave = draft.interlacement()
            ends, picks = minimal_repeat(draft)
            weave_class(weave[:picks, :ends])
            parse_wif(write_wif(draft))


@st.composite
def mutated(draw):
    data = bytearray(draw(st.sampled_from(SEEDS)))
    for _ in range(draw(st.integers(1, 8))):
        at = draw(st.integers(0, len(data)))
        kind = draw(st.sampled_from(["replace", "insert", "delete", "token", "cut_line"]))
        if kind == "replace" and at < len(data):
            data[at] = draw(st.integers(0, 255))
        elif kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=4))
        elif kind == "delete":
            del data[at:at + draw(st.integers(1, 40))]
        elif kind == "token":
            data[at:at] = draw(st.sampled_from(TOKENS))
        else:  # drop the rest of a line: values, '=' or a section's closing ']' go missing
            end = data.find(b"\n", at)
            del data[at:end if end >= 0 else len(data)]
    return bytes(data)


@settings(max_examples=150, **FUZZ)
@given(mutated())
def test_mutated_files_give_a_draft_or_input_error(data):
    outcome(data)


@settings(max_examples=50, **FUZZ)
@given(st.binary(max_size=3000))
def test_random_bytes_give_a_draft_or_input_error(data):
    outcome(data)


@pytest.mark.parametrize("data", [b"", b"\x00" * 10, b"[", b"[]", b"[WIF]\n", b"[THREADING]\n1=1\n",
                                  b"[WARP]\nThreads=1\n[WEFT]\nThreads=1\n[THREADING]\n1=1\n[LIFTPLAN]\n1=1\n"])
def test_edge_inputs(data):
    outcome(data)
