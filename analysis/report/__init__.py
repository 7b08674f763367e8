"""The design-review page from plain data: no simulator, no MuJoCo.

- page: the self-contained HTML with its own plotly.js build (`plotly_bundle`);
- sections: the sections of each kind of results folder;
- figures: the plotly figures; mesh: tissue maps made small enough for the page;
- params: the page's file name and limits (light: the CLI imports it at start-up).

sim.review reads a folder and calls these.
"""
