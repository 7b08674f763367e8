// Builds ../../analysis/assets/plotly-report.min.js, the plotly.js the design-review page
// inlines: plotly.js's core (which holds the scatter trace) with only the trace types the
// page draws, minified with the settings of plotly.js's own esbuild-config.js; beside it
// plotly-report.json (version, traces, size, sha256), which the page's Python checks, and
// plotly.js's licence. `npm ci && npm run build`: the versions are pinned in
// package-lock.json, and nothing depends on where the folder is, so the same bytes come out.
'use strict';
const crypto = require('crypto');
const fs = require('fs');
const path = require('path');
const esbuild = require('esbuild');
const { environmentPlugin } = require('esbuild-plugin-environment');
const { glsl } = require('esbuild-plugin-glsl');

const TRACES = ['scatter', 'bar', 'mesh3d'];  // analysis/report_figures.py draws these only
const ASSETS = path.join(__dirname, '..', '..', 'analysis', 'assets');
const version = require('plotly.js/package.json').version;
// The only stylesheet plotly.js's core pulls in is maplibre's, for map traces this build
// leaves out; plotly.js inlines it (esbuild-plugin-inline-css, which names it by its
// absolute path, so the bytes would depend on the folder): here it is an empty module.
const noStylesheets = {
    name: 'no-stylesheets',
    setup(build) { build.onLoad({ filter: /\.css$/ }, () => ({ contents: '', loader: 'js' })); },
};
const entry = "'use strict';\nvar Plotly = require('plotly.js/lib/core');\n" +
    `Plotly.register([${TRACES.filter(t => t !== 'scatter').map(t => `require('plotly.js/lib/${t}')`).join(', ')}]);\n` +
    'module.exports = Plotly;\n';
const banner = `/**\n* plotly.js (larynx-sim design-review page: ${TRACES.join(', ')} - minified) v${version}\n` +
    '* Copyright 2012-2026, Plotly, Inc.\n* All rights reserved.\n* Licensed under the MIT license\n' +
    '* Built by larynx-sim tools/plotly-bundle/build.js\n*/';

esbuild.build({
    stdin: { contents: entry, resolveDir: __dirname, sourcefile: 'plotly-report-entry.js' },
    write: false, format: 'iife', globalName: 'Plotly', bundle: true, minify: true, sourcemap: false,
    legalComments: 'eof', banner: { js: banner },
    plugins: [noStylesheets, glsl({ minify: true }), environmentPlugin({ NODE_DEBUG: false })],
    alias: { regl: '@plotly/regl', stream: 'stream-browserify' },
    define: { global: 'window', 'define.amd': 'false' },
    target: 'es2016', logLevel: 'warning',
}).then(result => {
    const code = Buffer.from(result.outputFiles[0].contents);
    if (/<\/script|<!--/i.test(code.toString('latin1'))) {
        throw new Error('the bundle holds "</script" or "<!--": it cannot be inlined in a <script>');
    }
    fs.mkdirSync(ASSETS, { recursive: true });
    fs.writeFileSync(path.join(ASSETS, 'plotly-report.min.js'), code);
    fs.copyFileSync(require.resolve('plotly.js/LICENSE'), path.join(ASSETS, 'plotly-report.LICENSE'));
    const manifest = {
        plotly_js: version, traces: TRACES, bytes: code.length,
        sha256: crypto.createHash('sha256').update(code).digest('hex'),
    };
    fs.writeFileSync(path.join(ASSETS, 'plotly-report.json'), JSON.stringify(manifest, null, 2) + '\n');
    console.log(`wrote analysis/assets/plotly-report.min.js: plotly.js ${version}, ${TRACES.join(', ')}, ` +
                `${code.length} bytes, sha256 ${manifest.sha256}`);
}).catch(error => { console.error(error.message || error); process.exit(1); });
