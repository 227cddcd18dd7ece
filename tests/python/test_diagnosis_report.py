"""The diagnosis report read at a glance (docs/diagnosis.md, report): its first section says in
plain words how large the gap is (in strain and in mm of the lab specimen), which effect closes
how much of it, and why the others could not be judged; the heat maps of before and after share
one colour scale; the curves are drawn along the protocol, one column per test, residuals below.
On the analytic stand-in, one twin with E1 hidden and the lab specimen's height in its sidecar (a twin
takes it from the test's lab sidecar)."""
import copy
import json
import re

import numpy as np
import pytest
import matplotlib.pyplot as plt
from matplotlib.collections import PolyCollection

from rockfill.diagnosis.model import candidates, designs, stand_in, twin
from rockfill.diagnosis.data import observations
from rockfill.diagnosis import pipeline
from rockfill.diagnosis.report import figures, plain_words, writer

CANDIDATES = ["weakeningLoss=0.8", "corrosionRate=0.01", "sideWallFriction=0.5", "rollingCoefficient=0.5"]
SIZES = designs.DesignSizes(base_train=10, candidate_train=18, holdout=10, replicates=5, paired=False)
HEIGHT_MM = 474


@pytest.fixture(scope="module")
def hidden(tmp_path_factory):
    """(dataset, result, report.json's document, report.md) of a twin with weakeningLoss 0.4 hidden."""
    folder = tmp_path_factory.mktemp("report")
    path = str(folder / "e1.csv")
    twin.make_twin(stand_in.synthetic_evaluator, "DU50.2", path, effect="weakeningLoss", strength=0.4, seed=101,
                   calibration={"test.bond_strength": 5e6}, noise_seed=101)
    assert json.load(open(folder / "e1.json"))["specimen"]["height_mm"] == HEIGHT_MM  # the lab's, data/lab/DU50.2.json
    ds = observations.load_dataset([path])
    space = designs.Space(candidates.parse_calibrations([stand_in.CALIBRATION]),
                          candidates.parse_candidates(CANDIDATES))
    res = pipeline.diagnose(ds, space, stand_in.synthetic_evaluator, pipeline.Options(sizes=SIZES),
                            log=lambda m: None, progress=False)
    writer.write_report(res, ds, str(folder / "rep"))
    doc = json.load(open(folder / "rep" / "report.json"))
    return ds, res, doc, open(folder / "rep" / "report.md").read()


def section(md, heading):
    """The blocks (paragraphs, lists) of a '## ' section."""
    body = md.split(f"\n## {heading}\n\n", 1)[1].split("\n## ", 1)[0]
    return [b for b in body.strip().split("\n\n") if b]


def numbers_before(text, unit):
    return [float(x) for x in re.findall(r"(\d+(?:\.\d+)?(?:e-?\d+)?) " + re.escape(unit), text)]


def test_plain_words_come_first_and_say_the_gap_in_mm_the_effect_and_its_share(hidden):
    _, _, doc, md = hidden
    assert md.index("Status: **done**.") < md.index("## In plain words") < md.index("## Conclusion")
    assert doc["inputs"]["tests"][0]["height_mm"] == HEIGHT_MM  # carried from the sidecar
    first = section(md, "In plain words")[0]
    best = doc["which"]["best"]
    row = next(r for r in doc["which"]["candidates"] if r["candidate"] == best)
    assert best == "weakeningLoss" and row["flagged"] and best in first and f"{row['effect']} (" in first
    a = doc["how_far"]["by_phase"]["all"]
    gap_mm = a["before"]["rmse_strain"] * HEIGHT_MM
    assert any(abs(x - gap_mm) <= 0.05 * gap_mm for x in numbers_before(first, "mm")), (gap_mm, first)
    share = 1 - a["after"]["rmse_strain"] / a["before"]["rmse_strain"]
    assert 0.3 < share < 1 and numbers_before(first, "%") == [round(100 * share)], (share, first)


def test_plain_words_give_the_strength_the_others_and_no_statistics(hidden):
    _, _, doc, md = hidden
    text = "\n\n".join(section(md, "In plain words"))
    row = doc["which"]["candidates"][0]
    assert row["described"] in text and row["ci95_described"] in text
    for name, t in doc["testability"].items():
        if not t["testable"]:
            assert f"{name})** could not be judged with these data" in text and t["why_not"]["text"] in text
    assert "corrosionRate)** also fits better than the base on its own, but adds nothing" in text
    assert "wetting and hold readings of DU50.2 at 750 kPa and above" in text  # where, in words
    for word in ("chi2", "χ²", "Lambda", "Λ", "Holm", "p =", "p-value"):
        assert word not in text


def test_plain_words_without_a_height_and_when_refused(hidden):
    doc = copy.deepcopy(hidden[2])
    doc["inputs"]["tests"][0]["height_mm"] = None
    first = plain_words.plain_words(doc)[0]
    assert "No specimen height is given" in first and " mm" not in first and "in strain" in first
    refused = plain_words.plain_words({"status": "refused", "error": "held-out runs: at least 10"})
    assert len(refused) == 1 and "stopped" in refused[0] and "held-out runs: at least 10" in refused[0]


def test_heat_maps_share_one_colour_scale(hidden, tmp_path):
    ds, res, doc, _ = hidden
    clims = figures.heatmap(res, ds, str(tmp_path / "heatmap.png"))
    zs = [abs(c["z"]) for key in ("where", "where_after") for c in doc[key]["cells"] if c["z"] is not None]
    lim = max(3.0, max(zs))
    assert len(clims) == 2 and clims[0] == clims[1] == pytest.approx((-lim, lim))
    assert max(abs(c["z"]) for c in doc["where_after"]["cells"]) < lim / 2  # a scale of its own would differ


def test_curves_run_along_the_protocol_with_residuals_below(hidden):
    ds, res, _, _ = hidden
    fig, axes = figures.curves_figure(res, ds)
    try:
        assert axes.shape == (2, len(ds.tests))
        for j, t in enumerate(ds.tests):
            top, bottom = axes[0][j], axes[1][j]
            lab = next(c for c in top.containers if c.get_label().startswith("lab"))
            points = lab.lines[0]
            np.testing.assert_array_equal(points.get_xdata(), np.arange(t.n))
            np.testing.assert_allclose(points.get_ydata(), t.value)
            bands = [c for c in top.collections if isinstance(c, PolyCollection)]
            assert bands and all(points.get_zorder() > band.get_zorder() for band in bands)  # points on top
            names = [x.get_text() for x in top.texts]
            assert names == [p for i, p in enumerate(t.phase) if i == 0 or t.phase[i - 1] != p]
            base = next(line for line in bottom.lines if line.get_label() == "base")
            st = res.figures["base"]
            z = (t.value - st.mean[t.test]) / st.marginal_sd[t.test]
            np.testing.assert_allclose(base.get_ydata(), z)
            assert base.get_ydata()[t.phase.index("wetting")] > 2  # the collapse on flooding, unexplained
    finally:
        plt.close(fig)
