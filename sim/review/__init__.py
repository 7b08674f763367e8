"""The design-review page of a results folder.

- page: `write_report(DIR)` reads a `coverage`, `sweep` or `phantom` folder (its JSON,
  maps and anatomy) and writes DIR/report.html, one self-contained page;
- browser: headless Chromium over the DevTools protocol, to check and time the page.

Reads folders, runs no simulation; the writers (coverage, studies) call it as their last
step, so it sits below them. Imports `scene` (to load an anatomy) and `analysis`.
"""
