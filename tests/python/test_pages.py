"""The pages (index.html) of a run, a study and a diagnosis (docs/run-outputs.md), rendered by
headless Chromium (Debian's chromium and chromium-driver, driven through python3-selenium, all
installed by scripts/install.sh): each page renders to a screenshot that is not blank, every image
it names (in its HTML or in its stage viewer's list) exists and decodes, and stepping the stage
control changes the force-chain image shown. The run is tiny (scale 0.03, a four-stage protocol
with a wetting and a hold, a few thousand steps a stage): the numbers are not physics."""
import io
import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from rockfill.common import html_page
from rockfill.protocol import run_page
from rockfill.study import runner

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(REPO, "scripts")
CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
STEPS = 3000
TINY = {"format": "rockfill-protocol/1", "name": "tiny", "initial": {"relative_humidity": 0.5, "stress": 5e3},
        "stages": [{"phase": "loading", "stress": 50e3}, {"phase": "loading", "stress": 100e3},
                   {"phase": "wetting", "relative_humidity": 1.0},
                   {"phase": "hold", "hours": 24},
                   {"phase": "unloading", "stress": 50e3}]}


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium through chromedriver; the suite installs both (scripts/install.sh)."""
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not os.path.exists(p)]
    assert not missing, f"{', '.join(missing)} missing: run bash scripts/install.sh (apt-get install chromium chromium-driver)"
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    opts = webdriver.ChromeOptions()
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1200,1400", "--hide-scrollbars"):
        opts.add_argument(a)
    opts.binary_location = CHROMIUM
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The tests' folder, with the tiny protocol in it."""
    protocol = tmp_path_factory.mktemp("pages") / "tiny.json"
    protocol.write_text(json.dumps(TINY))
    return protocol.parent


@pytest.fixture(scope="module")
def run_dir(folder):
    """A run through the main job's script, a snapshot at every stage: it prints its page."""
    out = folder / "run"
    r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "oedometer.py"), "--test", str(folder / "tiny.json"),
                        "--scale", "0.03", "--seed", "1", "--max-stage-steps", str(STEPS), "--snapshots", "1,2,3,4,5",
                        "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"page: {out / 'index.html'}" in r.stdout
    return out


@pytest.fixture(scope="module")
def study_dir(folder, run_dir):
    table = folder / "two.table"
    table.write_text("test.friction test scale seed\n0.4 'tiny.json' 0.03 1\n-1 'tiny.json' 0.03 1\n")
    out = folder / "study"
    runner.run_study(str(table), str(out), workers=1, max_stage_steps=STEPS, progress=False, log=lambda m: None,
                     specimens=str(folder / "specimens"))
    return out


@pytest.fixture(scope="module")
def diagnosis_dir(folder):
    """A stand-in diagnosis (the analytic model in place of the DEM: seconds) of a twin with E1
    hidden, through the command line."""
    from rockfill.diagnosis.model import stand_in, twin
    path = str(folder / "e1.csv")
    twin.make_twin(stand_in.synthetic_evaluator, "DU50.2", path, effect="weakeningLoss", strength=0.4, seed=101,
                   calibration={"test.bond_strength": 5e6}, noise_seed=101)
    out = folder / "diagnosis"
    r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "diagnose.py"), "--stand-in", path, "--out", str(out),
                        "--candidate", "weakeningLoss=0.8", "--candidate", "corrosionRate=0.01",
                        "--train-candidate", "18", "--null-runs", "6", "--power-runs", "3"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"page: {out / 'index.html'}" in r.stdout
    return out


def images_named(page):
    """Every image path a page names: its <img> sources and the stage viewer's list."""
    text = page.read_text()
    names = set(re.findall(r"<img[^>]*\ssrc='([^']+)'", text))
    for m in re.finditer(r"stageViewer\([^,]+, (\[.*?\])\);", text, re.S):
        names |= {src for stage in json.loads(m.group(1)) for src in stage["images"].values()}
    return names


def screenshot_pixels(png):
    import matplotlib.image as mpimg
    return mpimg.imread(io.BytesIO(png), format="png")[..., :3]


def check_renders(browser, page):
    """The page loads, every image it names exists and decodes, and its screenshot is not blank."""
    names = images_named(page)
    assert names, f"{page} names no image"
    missing = [n for n in names if not (page.parent / n).is_file()]
    assert not missing, f"{page}: images named but missing: {missing}"
    browser.get(page.as_uri())
    broken = browser.execute_script("return Array.from(document.images).filter("
                                    "i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)")
    assert broken == [], f"images that did not load: {broken}"
    px = screenshot_pixels(browser.get_screenshot_as_png())
    not_white = (px.min(axis=2) < 0.9).mean()
    assert not_white > 0.02 and px.std() > 0.05, f"{page}: the screenshot is blank ({not_white:.1%} not white)"
    return browser


def test_run_page_renders_with_every_figure_and_the_manifest(browser, run_dir):
    page = run_dir / "index.html"
    check_renders(browser, page)
    names = images_named(page)
    assert {"curve.png", run_page.BREAKAGE_PNG} <= names
    stages = sorted(n for n in os.listdir(run_dir / "forcechains") if re.fullmatch(r"stage_\d\d\.png", n))
    assert len(stages) == 5 and {f"forcechains/{s}" for s in stages} <= names
    assert {f"forcechains/{s[:-4]}_top.png" for s in stages} <= names
    text = page.read_text()
    manifest = json.load(open(run_dir / "manifest.json"))
    assert f"<td>code_version</td><td>{manifest['code_version']}</td>" in text
    assert "<td>parameters.test.friction</td>" in text


def test_stepping_the_stage_control_changes_the_force_chain_image(browser, run_dir):
    from selenium.webdriver.common.by import By
    browser.get((run_dir / "index.html").as_uri())
    viewer = browser.find_element(By.ID, "chains")
    image = viewer.find_element(By.CSS_SELECTOR, "img[data-key=whole]")
    label = viewer.find_element(By.CLASS_NAME, "stage-label")
    before = (image.get_attribute("src"), label.text, screenshot_pixels(image.screenshot_as_png))
    assert before[0].endswith("forcechains/stage_01.png") and before[1].startswith("stage 1 (loading")
    viewer.find_element(By.CLASS_NAME, "next").click()
    after = (image.get_attribute("src"), label.text, screenshot_pixels(image.screenshot_as_png))
    assert after[0].endswith("forcechains/stage_02.png") and after[1].startswith("stage 2 (loading")
    assert before[2].shape != after[2].shape or np.abs(before[2] - after[2]).max() > 0.1
    browser.execute_script("var s = arguments[0]; s.value = 4; s.dispatchEvent(new Event('input'));",
                           viewer.find_element(By.CSS_SELECTOR, "input[type=range]"))
    assert image.get_attribute("src").endswith("forcechains/stage_05.png") and "unloading" in label.text
    viewer.find_element(By.CLASS_NAME, "next").click()  # at the last stage: stays
    assert image.get_attribute("src").endswith("forcechains/stage_05.png")


def test_study_page_links_each_row_to_its_run_page(browser, study_dir):
    page = study_dir / "index.html"
    check_renders(browser, page)
    text = page.read_text()
    results = runner.read_results(study_dir / "results.csv")
    ok = [r for r in results if r["status"] == "ok"]
    assert len(ok) == 1 and len(results) == 2
    assert f"href='runs/{ok[0]['key']}/index.html'" in text and (study_dir / "runs" / ok[0]["key"] / "index.html").is_file()
    assert "failed" in text and "test.friction" in text


def test_diagnosis_page_opens_in_plain_words_with_its_figures(browser, diagnosis_dir):
    from selenium.webdriver.common.by import By
    page = diagnosis_dir / "index.html"
    check_renders(browser, page)
    assert {"figures/curves.png", "figures/heatmap.png", "figures/ranking.png"} <= images_named(page)
    headings = [h.text for h in browser.find_elements(By.TAG_NAME, "h2")]
    assert headings[:2] == ["In plain words", "Conclusion"], headings
    assert browser.find_element(By.TAG_NAME, "h1").text == "Sim-to-real gap diagnosis"


def test_pages_script_makes_the_same_pages_again(run_dir, study_dir, diagnosis_dir, tmp_path):
    copies = []
    for made in (run_dir, study_dir, diagnosis_dir):
        copy = tmp_path / made.name
        shutil.copytree(made, copy)
        os.remove(copy / "index.html")
        copies.append((made, copy))
    r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "pages.py"), *(str(c) for _, c in copies)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    for made, copy in copies:
        assert (copy / "index.html").read_text() == (made / "index.html").read_text(), made.name
    bad = subprocess.run([sys.executable, os.path.join(SCRIPTS, "pages.py"), str(tmp_path / "nothing")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "not a run" in bad.stderr and "Traceback" not in bad.stderr


def test_markdown_conversion_of_the_reports():
    parts = html_page.markdown_html("## Where\n\nA **bold** and *italic* word, `code`.\n\n| a | b |\n|---|---|\n"
                                    "| 1 | x <y> |\n\n- one\n- two\n\n![fig](figures/f.png)")
    text = "\n".join(parts)
    assert "<h2>Where</h2>" in text and "<b>bold</b>" in text and "<i>italic</i>" in text
    assert "<code>code</code>" in text and "<th>a</th><th>b</th>" in text and "<td>x &lt;y&gt;</td>" in text
    assert "<ul><li>one</li><li>two</li></ul>" in text and "<img alt='fig' src='figures/f.png'>" in text
