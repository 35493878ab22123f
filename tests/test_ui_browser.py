"""The MLflow UI that ``make mlflow-ui`` starts, for real: `python -m pipelines.ui` serving a store of trained runs,
its API as the printed page calls it, and its pages in headless Chromium driven by Selenium (Debian's chromium and
chromium-driver: .ci/run installs them; the tests skip, saying so, only when they are not there).

Screenshots of every page are left in the test's tmp folder (QPP_UI_SCREENSHOTS=DIR copies them there).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time

import pytest

from conftest import compose_config, free_port, stop_mlflow_server
from qpp.tracking import ui

pytestmark = pytest.mark.slow

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
WAIT = 240
"""Seconds a page may take to show what a test waits for (a loaded 2-core machine; a safety net only)."""


@pytest.fixture(scope="module")
def ui_server(tmp_path_factory):
    """`python -m pipelines.ui` on a store of real table1 runs: q and q_pathnum seeds 0 and 1, and q with
    alpha 0.25 (another variant); (base URL, {experiment: printed link}, store URI, run ids by name)."""
    import requests

    from qpp import tracking
    from qpp.run import run_job

    tmp = tmp_path_factory.mktemp("ui")
    uri = "sqlite:///" + str(tmp / "mlflow.db")
    ids = {}
    for preset, seed, extra in (("q", 0, []), ("q", 1, []), ("q_pathnum", 0, []), ("q_pathnum", 1, []),
                                ("q", 0, ["algorithm.alpha=0.25"])):
        cfg = compose_config([f"algorithm={preset}", f"seed={seed}", "experiment=table1", f"tracking.uri={uri}",
                              *extra])
        outcome = run_job(cfg, output_dir=tmp / f"{preset}-{seed}-{len(extra)}")
        assert outcome["status"] == "FINISHED"
        ids[outcome["run_name"]] = outcome["run_id"]
    assert {"path.png", "q_values.png"} <= {a.path for a in tracking.client(uri).list_artifacts(ids["q-env1-s0"])}
    port = free_port()
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    server = subprocess.Popen([sys.executable, "-m", "pipelines.ui", "--store", uri, "--port", str(port)], cwd=tmp,
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                              start_new_session=True)
    lines = []
    try:
        while True:  # the links come first, before the server starts
            line = server.stdout.readline()
            assert line, f"pipelines.ui exited early: {lines}"
            lines.append(line)
            if "table1" in line:
                break
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            try:
                if requests.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code == 200:
                    break
            except requests.RequestException:
                pass
            assert server.poll() is None, "the MLflow UI server exited"
            time.sleep(0.5)
        else:
            raise AssertionError("the MLflow UI server did not start")
        urls = dict(re.findall(r"^\s+(\S+)\s+\d+ runs\s+(http://\S+)$", "".join(lines), re.M))
        yield f"http://127.0.0.1:{port}", urls, uri, ids
    finally:
        stop_mlflow_server(server)


def test_real_ui_server_serves_the_runs_table_the_printed_url_asks_for(ui_server):
    """The calls the runs page makes: the experiment (with the saved view the URL names), then runs/search;
    every column of the view and the grouping tag are on every run."""
    import requests

    base, urls, uri, _ = ui_server
    m = re.fullmatch(re.escape(base) + r"/qpp/#/experiments/(\w+)/runs\?viewStateShareKey=(\w+)"
                     r"&workflowType=machine_learning", urls["table1"])
    assert m, urls["table1"]
    eid, key = m.groups()
    listed = requests.post(f"{base}/ajax-api/2.0/mlflow/experiments/search", json={"max_results": 100}, timeout=30)
    assert [e["name"] for e in listed.json()["experiments"]] == ["table1"]  # no empty Default beside it
    exp = requests.get(f"{base}/ajax-api/2.0/mlflow/experiments/get", params={"experiment_id": eid},
                       timeout=30).json()["experiment"]
    tags = {t["key"]: t["value"] for t in exp["tags"]}
    assert tags["mlflow.experimentKind"] == "custom_model_development"
    assert tags["mlflow.note.content"].startswith("Table 1: q vs q_pathnum on env1")
    state = json.loads(json.loads(tags[f"mlflow.sharedViewState.{key}"])["state"])
    group = state["groupBy"]["groupByKeys"][0]["groupByData"]
    assert group == "qpp.variant_label"
    body = {"experiment_ids": [eid], "filter": f"tags.`{group}` = 'q[alpha=0.25]'", "max_results": 100,
            "run_view_type": "ACTIVE_ONLY"}
    runs = requests.post(f"{base}/ajax-api/2.0/mlflow/runs/search", json=body, timeout=30).json()["runs"]
    assert [r["info"]["run_name"] for r in runs] == ["q[alpha=0.25]-env1-s0"]
    for column in state["selectedColumns"]:
        kind, name = re.fullmatch(r"(tags|params|metrics)\.`(.+)`", column).groups()
        assert name in {x["key"] for x in runs[0]["data"][kind]}, column


@pytest.fixture
def browser(tmp_path):
    """Headless Chromium under Selenium, with a fresh profile (no stored UI choices); quits afterwards."""
    if CHROMIUM is None or DRIVER is None:
        pytest.skip("no Chromium: install the Debian packages chromium and chromium-driver (.ci/run does)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1800,1000"):
        options.add_argument(flag)
    driver = webdriver.Chrome(options=options, service=Service(DRIVER))
    driver.set_page_load_timeout(WAIT)
    try:
        yield driver
    finally:
        driver.quit()


def _shot(driver, tmp_path, name: str) -> None:
    path = tmp_path / name
    driver.save_screenshot(str(path))
    assert path.stat().st_size > 10_000
    if os.environ.get("QPP_UI_SCREENSHOTS"):
        os.makedirs(os.environ["QPP_UI_SCREENSHOTS"], exist_ok=True)
        shutil.copyfile(path, os.path.join(os.environ["QPP_UI_SCREENSHOTS"], name))


def _wait_text(driver, *texts: str) -> str:
    """The page's text once it holds every one of `texts` (an AssertionError after WAIT seconds)."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, WAIT, poll_frequency=0.5).until(
        lambda d: all(t in d.find_element(By.TAG_NAME, "body").text for t in texts), f"page without {texts}")
    return driver.find_element(By.TAG_NAME, "body").text


GENAI_NAVIGATION = ("Evaluation runs", "Judges", "Prompts", "Agent versions")
"""Items of the UI's GenAI navigation (sidebar) that its model-training navigation does not have."""


def test_the_printed_link_opens_the_runs_table_grouped_by_variant_label(ui_server, browser, tmp_path):
    """The link goes through the opener to the runs table, model-training navigation, the saved view's groups named
    by label (q, q_pathnum, q[alpha=0.25]) and its label column."""
    _, urls, _, _ = ui_server
    browser.get(urls["table1"])
    text = _wait_text(browser, "Group: q_pathnum", "Group: q[alpha=0.25]", "q_pathnum-env1-s1")
    _shot(browser, tmp_path, "runs.png")
    assert "/qpp/" not in browser.current_url and "viewStateShareKey=qpp" in browser.current_url
    assert ui.VIEW_NAME in text and "Table 1: q vs q_pathnum on env1" in text and "qpp.variant_label" in text
    assert "Group: qpp.preset" not in text and "qpp.variant:" not in text  # never grouped by a bare hash
    assert not [item for item in GENAI_NAVIGATION if item in text]


def test_a_run_clicked_in_the_table_opens_without_the_genai_navigation(ui_server, browser, tmp_path):
    """Clicking a run's name (a link without workflowType) opens its page in the model-training navigation."""
    from selenium.webdriver.common.by import By

    _, urls, _, ids = ui_server
    browser.get(urls["table1"])
    _wait_text(browser, "q-env1-s1")
    browser.find_element(By.LINK_TEXT, "q-env1-s1").click()
    text = _wait_text(browser, "Model metrics", "qpp.variant_label")
    _shot(browser, tmp_path, "run.png")
    assert ids["q-env1-s1"] in browser.current_url and "workflowType" not in browser.current_url
    assert not [item for item in GENAI_NAVIGATION if item in text], text[:800]
    browser.get(browser.current_url.split("#")[0] + "#/experiments")
    text = _wait_text(browser, "table1")
    _shot(browser, tmp_path, "experiments.png")
    assert "Default" not in text.split() and "AI Gateway" not in text  # one experiment, model-training side


def test_a_runs_pictures_show_on_its_artifacts_page(ui_server, browser, tmp_path):
    """The run's path.png and q_values.png are images the artifacts page loads and shows."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    base, urls, _, ids = ui_server
    browser.get(urls["table1"])  # the opener first, as a researcher would
    _wait_text(browser, "q-env1-s0")
    for name in ("path.png", "q_values.png"):
        eid = re.search(r"#/experiments/(\w+)/", urls["table1"]).group(1)
        browser.get("about:blank")  # a whole page load: a URL that differs only after its # would not reload it
        browser.get(f"{base}/#/experiments/{eid}/runs/{ids['q-env1-s0']}/artifacts/{name}")

        def loaded(d):  # the UI shows the file it fetched as a blob: image, under the artifact's path
            if f"/artifacts/{name}" not in d.find_element(By.TAG_NAME, "body").text:
                return False
            widths = [d.execute_script("return arguments[0].complete && arguments[0].naturalWidth", i)
                      for i in d.find_elements(By.TAG_NAME, "img") if (i.get_attribute("src") or "").startswith("blob:")]
            return max(widths, default=0)

        width = WebDriverWait(browser, WAIT, poll_frequency=0.5).until(loaded, f"{name} not shown")
        assert width > 300
        _shot(browser, tmp_path, f"artifact-{name}")
