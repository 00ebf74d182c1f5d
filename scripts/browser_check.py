"""Browser checks against a running swayfit service, in Debian's Chromium.

1. The upload page: choose a real recording, fit it, and the report appears
   in the page with its figures.
2. The report on its own: every figure has labelled axes and drawn data;
   with the subject's age, sex, vision and surface from the form, the
   report places them against their group (percentiles and the band figure).
3. A bad file: the problem is shown beside it; its remove button takes it
   out, and a cm file without units fits once the units field says cm.
4. Two visits compared (POST /v1/comparisons, format=html): the page shows
   each condition's table and its figure of changes with labelled axes.
5. Swagger UI at /docs loads the document and lists every operation.

With --api-key TOKEN (a service run with --api-key-file), instead: without
the key the page says the key is needed; with it the fit runs and the
report (fetched with the key) appears with its figures.

With --person-page PAGE (a page `swayfit batch --session-dir` wrote, with
--report-dir), instead: the subject, one section per condition with its
trials linked to reports that open, the figures with labelled axes and
drawn data, the quotients, and each condition on one printed A4 page.

usage: browser_check.py BASE_URL RECORDING [--screenshot PNG | --api-key TOKEN]
       browser_check.py --person-page PAGE [--conditions N] [--screenshot PNG]
"""

import sys

from playwright.sync_api import sync_playwright

CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]

# Each figure's id and the axis titles it must show.
FIGURES = {
    "figure-cop": ["time (s)", "AP COP"],
    "figure-spectrum": ["frequency (Hz)", "PSD"],
    "figure-diffusion": ["lag (s)", "mean squared displacement"],
    "figure-residuals": ["measure", "ln(model / target)"],
}
# Drawn when the form gives the subject's age, vision and surface.
NORMS_FIGURE = {"figure-norms": ["quantity", "relative to the group's median"]}


def check_figures(frame, norms=False):
    """Every expected figure is an SVG with its axis titles, tick labels and data."""
    expected = {**FIGURES, **(NORMS_FIGURE if norms else {})}
    for fid, titles in expected.items():
        fig = frame.locator(f"figure#{fid} svg")
        assert fig.count() == 1, f"{fid}: no SVG"
        texts = fig.locator("text").all_text_contents()
        for t in titles:
            assert any(t in x for x in texts), f"{fid}: no axis title '{t}' in {texts[:12]}"
        numeric = [x for x in texts if x.strip().replace(".", "", 1).replace("-", "", 1).isdigit()]
        assert len(numeric) >= 2, f"{fid}: fewer than 2 numeric tick labels"
        marks = fig.locator("polyline, path, circle, rect").count()
        assert marks >= 5, f"{fid}: only {marks} drawn elements"
        # Data, not just axes: some element with many points, or many marks.
        points = frame.evaluate(
            """(sel) => Math.max(0, ...Array.from(document.querySelectorAll(sel + ' polyline'))
                 .map(p => (p.getAttribute('points') || '').trim().split(/\\s+/).length))""",
            f"figure#{fid} svg",
        )
        circles = fig.locator("circle, rect").count()
        assert points >= 20 or circles >= 8, f"{fid}: no data drawn ({points} points, {circles} marks)"
        print(f"  {fid}: {len(texts)} labels, longest line {points} points, {circles} marks")


def launch(p):
    """Debian's Chromium and a page the size of a laptop screen."""
    browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
    return browser, browser.new_page(viewport={"width": 1100, "height": 900})


def fit_until_report(page, label):
    """Submits the upload form with `label` and waits for that fit's report in the page."""
    page.fill("#label", label)
    page.click("#submit")
    page.wait_for_selector("#report:not([hidden])", timeout=120_000)
    frame = page.frame_locator("#report")
    frame.locator("figure#figure-spectrum svg").wait_for(timeout=60_000)
    assert label in frame.locator("h1").inner_text()


def keyed(base, recording, token):
    """The upload page on a service with API keys."""
    with sync_playwright() as p:
        browser, page = launch(p)
        print("upload page without a key: refused, and told what to do")
        page.goto(base + "/")
        page.set_input_files("#file-input", recording)
        page.click("#submit")
        page.wait_for_function("document.getElementById('status').textContent.includes('Refused')", timeout=30_000)
        status = page.inner_text("#status")
        assert "401" in status and "API key" in status, status
        print("  " + status[:100])
        print("upload page with the lab's key: the report appears")
        page.fill("#api-key", token)
        page.dispatch_event("#api-key", "change")
        fit_until_report(page, "keyed check")
        # The frame shows the report from memory (a blob: URL), not the route.
        shown = next(f for f in page.frames if f.url.startswith("blob:"))
        check_figures(shown)
        browser.close()
    print("browser with keys: 2 passed, 0 failed")


# A4 less the pages' 15-mm margins, in CSS px (96 per inch).
A4_PRINTABLE_PX = (round((210 - 30) / 25.4 * 96), round((297 - 30) / 25.4 * 96))
# Each figure of a person's condition and the axis titles it must show.
PERSON_FIGURES = [
    ["time (s)", "AP COP"],
    ["frequency (Hz)", "PSD"],
    ["quantity", "relative to the group's median"],
]


def person_page(path, conditions, screenshot):
    """A person's page from the file system, on screen and as printed."""
    from pathlib import Path
    url = Path(path).resolve().as_uri()
    with sync_playwright() as p:
        browser, page = launch(p)
        print("a person's page: the subject, the conditions, the quotients")
        page.goto(url)
        assert page.locator("h1").inner_text().startswith("Session of subject"), page.locator("h1").inner_text()
        meta = page.locator("dl.meta").inner_text()
        for field in ("Age", "Sex", "Height, mass", "Body"):
            assert field in meta, f"no {field} in {meta}"
        sections = page.locator("section.condition")
        assert sections.count() == conditions, f"{sections.count()} condition sections, not {conditions}"
        columns = page.locator("table#conditions thead th").count()
        assert columns == conditions + 1, f"{columns} columns side by side"
        quotients = page.locator("table#quotients tbody tr").count()
        assert quotients >= 6, f"{quotients} quantities in the quotients"
        print(f"  {conditions} conditions, {quotients} quotient rows")
        for i in range(conditions):
            sec = sections.nth(i)
            name = sec.locator("h2").inner_text()
            trials = sec.locator("table.trials tbody tr").count()
            assert trials >= 1, f"{name}: no trials"
            figures = sec.locator("figure")
            assert figures.count() == len(PERSON_FIGURES), f"{name}: {figures.count()} figures"
            for f, wanted in enumerate(PERSON_FIGURES):
                svg = figures.nth(f).locator("svg")
                texts = svg.locator("text").all_text_contents()
                for t in wanted:
                    assert any(t in x for x in texts), f"{name} figure {f + 1}: no '{t}' in {texts[:12]}"
                marks = svg.locator("polyline, circle, rect").count()
                assert marks >= 8, f"{name} figure {f + 1}: nothing drawn ({marks} marks)"
            print(f"  {name}: {trials} trial(s), {figures.count()} figures with labelled axes")
        link = sections.nth(0).locator("table.trials a").first
        href = link.get_attribute("href")
        report = browser.new_page()
        report.goto(url.rsplit("/", 1)[0] + "/" + href)
        assert report.locator("table#parameters tbody tr").count() > 0, f"the trial's report {href} did not open"
        print(f"  the first trial's link opens its report ({href})")
        if screenshot:
            page.screenshot(path=screenshot, full_page=True)
            print(f"  screenshot: {screenshot}")

        print("printed: each condition on one A4 page")
        printed = browser.new_page(viewport={"width": A4_PRINTABLE_PX[0], "height": A4_PRINTABLE_PX[1]})
        printed.emulate_media(media="print")
        printed.goto(url)
        for i in range(conditions):
            sec = printed.locator("section.condition").nth(i)
            height = sec.bounding_box()["height"]
            assert height <= A4_PRINTABLE_PX[1], f"condition {i + 1} is {height:.0f} px, taller than A4's {A4_PRINTABLE_PX[1]}"
            breaks = sec.evaluate("el => getComputedStyle(el).breakBefore")
            assert breaks == "page", f"condition {i + 1} does not start a printed page ({breaks})"
            print(f"  condition {i + 1}: {height:.0f} of {A4_PRINTABLE_PX[1]} px")
        browser.close()
    print("person's page: 2 passed, 0 failed")


def main():
    if "--person-page" in sys.argv:
        conditions = int(sys.argv[sys.argv.index("--conditions") + 1]) if "--conditions" in sys.argv else 3
        screenshot = sys.argv[sys.argv.index("--screenshot") + 1] if "--screenshot" in sys.argv else None
        person_page(sys.argv[sys.argv.index("--person-page") + 1], conditions, screenshot)
        return
    base, recording = sys.argv[1].rstrip("/"), sys.argv[2]
    screenshot = sys.argv[sys.argv.index("--screenshot") + 1] if "--screenshot" in sys.argv else None
    if "--api-key" in sys.argv:
        keyed(base, recording, sys.argv[sys.argv.index("--api-key") + 1])
        return
    with sync_playwright() as p:
        browser, page = launch(p)

        print("upload page: fit a real recording")
        page.goto(base + "/")
        page.set_input_files("#file-input", recording)
        page.fill("#height", "1.75")
        page.fill("#mass", "72")
        page.fill("#age", "33")
        page.select_option("#sex", "female")
        page.select_option("#vision", "open")
        page.select_option("#surface", "firm")
        fit_until_report(page, "browser check")
        status = page.inner_text("#status")
        assert "succeeded" in status, status
        print("  " + status)

        print("the report on its own page")
        url = page.get_attribute("#report-href", "href")
        report = browser.new_page(viewport={"width": 1000, "height": 1400})
        report.goto(base + url)
        check_figures(report, norms=True)
        placed = report.locator("table#norms tbody tr").count()
        assert placed == 6, f"{placed} rows placed against the norms"
        group = report.locator("body").inner_text()
        assert "young adults (18–59 y), women, eyes open, firm surface" in group, "no group named"
        rows = report.locator("table#parameters tbody tr").count()
        assert rows == 7, f"{rows} parameter rows"
        panel = report.locator("table#planar-measures tbody tr").count()
        assert panel == 8, f"{panel} rows in the 2-D panel"
        axis = report.locator("dl.meta").inner_text()
        assert "anterior–posterior — column COPx[cm]" in axis, axis
        if screenshot:
            report.screenshot(path=screenshot, full_page=True)
            print(f"  screenshot: {screenshot}")

        print("the medio-lateral axis from the form: the report says so")
        page.goto(base + "/")
        page.set_input_files("#file-input", recording)
        page.select_option("#axis", "ml")
        fit_until_report(page, "medio-lateral check")
        frame = page.frame_locator("#report")
        meta = frame.locator("dl.meta").inner_text()
        assert "medio-lateral — column COPy[cm]" in meta, meta
        notes = frame.locator("body").inner_text()
        assert "frontal plane" in notes, "no note that the ML fit is descriptive"
        print("  " + meta.split("Axis")[1].split("\n")[1][:90])

        print("a bad file: the problem is shown beside it, and it can be removed")
        page.goto(base + "/")
        page.set_input_files("#file-input", files=[{"name": "bad.csv", "mimeType": "text/csv",
                                                     "buffer": b"time_s,cop_ap_mm\n0.00,1.0\n0.01,oops\n"}])
        page.click("#submit")
        page.wait_for_selector("#files .problem", timeout=30_000)
        problem = page.inner_text("#files .problem")
        assert "line 3" in problem, problem
        print("  " + problem[:100])
        page.click("#files li button.remove")
        assert page.locator("#files li").count() == 0, "the refused file is still listed"
        # A BDS file's AP column in cm, under a header without units.
        lines = open(recording, encoding="utf-8").read().splitlines()[1:]
        cm = "time,ap\n" + "\n".join(f"{l.split()[0]},{l.split()[7]}" for l in lines if l.strip())
        page.set_input_files("#file-input", files=[{"name": "no-units.csv", "mimeType": "text/csv",
                                                     "buffer": cm.encode()}])
        page.click("#submit")
        page.wait_for_selector("#files .problem", timeout=30_000)
        problem = page.inner_text("#files .problem")
        assert "units" in problem, problem
        print("  " + problem[:100])
        page.select_option("#units", "cm")
        fit_until_report(page, "units from the form")
        print("  with units cm: " + page.inner_text("#status"))

        page.fill("#height", "1.575")
        page.fill("#mass", "")
        page.click("#submit")
        page.wait_for_function("document.getElementById('status').textContent.includes('height and mass')", timeout=10_000)
        print("  a height without a mass: " + page.inner_text("#status"))

        print("two visits compared: the comparison's page")
        first_id = url.split("/")[3]
        body = open(recording, "rb").read().decode("utf-8", "replace")
        second_id = page.evaluate(
            """async (body) => {
                 const r = await fetch('/v1/fits?vision=open&surface=firm&height_m=1.75&mass_kg=72',
                   {method: 'POST', headers: {'content-type': 'text/csv'}, body});
                 const id = (await r.json()).id;
                 for (let i = 0; i < 600; i++) {
                   const f = await (await fetch('/v1/fits/' + id)).json();
                   if (f.status === 'succeeded') return id;
                   if (f.status === 'failed') throw new Error(JSON.stringify(f));
                   await new Promise(ok => setTimeout(ok, 100));
                 }
                 throw new Error('the second fit did not finish');
               }""",
            body,
        )
        html = page.evaluate(
            """async ([a, b]) => (await fetch('/v1/comparisons?format=html', {method: 'POST',
                 headers: {'content-type': 'application/json'},
                 body: JSON.stringify({first: [a], second: [b], first_label: 'visit 1', second_label: 'visit 2'})})).text()""",
            [first_id, second_id],
        )
        compared = browser.new_page(viewport={"width": 1000, "height": 1400})
        compared.set_content(html)
        assert compared.locator("section.condition").count() == 1, "one condition compared"
        assert "eyes open, firm" in compared.locator("section.condition h2").inner_text()
        rows = compared.locator("table.changes tbody tr").count()
        assert rows >= 6, f"{rows} changes in the table"
        texts = compared.locator("figure svg text").all_text_contents()
        for t in ("quantity", "second visit / first", "K_P/mgh"):
            assert any(t in x for x in texts), f"comparison figure: no '{t}' in {texts[:12]}"
        assert compared.locator("figure svg circle").count() >= rows, "no changes drawn"
        print(f"  {rows} changes, one condition, figure drawn")

        print("Swagger UI lists every operation of the document")
        doc = page.evaluate("fetch('/openapi.json').then(r => r.json())")
        operations = sum(len([m for m in ops if m in ("get", "post", "put", "delete", "patch")])
                         for ops in doc["paths"].values())
        page.goto(base + "/docs/")
        page.wait_for_selector(".opblock", timeout=30_000)
        shown = page.locator(".opblock").count()
        assert shown == operations, f"Swagger UI shows {shown} operations, the document has {operations}"
        print(f"  {shown} operations")
        browser.close()
    print("browser: 6 passed, 0 failed")


if __name__ == "__main__":
    main()
