import pytest

from tests.conftest import require
from vdub_studio.bench.footage import cut_detected

pytestmark = pytest.mark.integration


def test_cut_detected_finds_the_joined_clips_cut_and_dub_refuses_it(testdata, tmp_path):
    require(testdata / "video" / "grid_bbaf2n.mpg")
    fig = cut_detected(testdata, tmp_path)
    assert fig == {"cut_detected": True, "cuts_found": [40], "cut_refused": True}
