"""Coverage, the main job: how much tissue each instrument's laser reaches while the
endoscope sees it (paper section IV; facts.md), and the phantom experiment.

From Python (what `larynx-sim coverage` does):

    from larynx_sim.sim.coverage import CoverageBatch, CoverageJob, CoverageParams, SceneDescription

    jobs = [CoverageJob(SceneDescription("phantom-1", fiber), CoverageParams(configs=2_000, rays=300))
            for fiber in ("traditional", "steerable")]
    batch = CoverageBatch.run(jobs, workers=2)
    batch.summary            # per anatomy, fiber and region: mean and std over seeds [cm2]
    batch.records[0]         # one run: areas per measure and region, rejections, timings
    batch.runs[0].covered    # (F,) bool over the scored surface's faces
    batch.write("results/x") # the CLI's folder: coverage.json, CSVs, PLY maps, pictures, report.html

Modules, in the order a run passes through them:
- sampler / rrt / validity: valid configurations by the lab's plain RRT and each
  protocol's validity test;
- laser / ray_stage / camera_pass / depth_check: the laser cone from every tip and the
  camera's checks;
- run: `CoverageParams`, `CoverageJob`, `CoverageRun`, `run_coverage(job)`;
- batch: `run_coverage_batch` on any `concurrent.futures.Executor`;
- outputs: `CoverageBatch`, the output folder;
- phantom_experiment: tissue reached from tracked tip poses.

Imports `scene`, `render` (pictures, the depth check) and `review` (the page).
"""

from larynx_sim.sim.coverage.batch import run_coverage_batch
from larynx_sim.sim.coverage.outputs import CoverageBatch
from larynx_sim.sim.coverage.run import PROTOCOLS, CoverageJob, CoverageParams, CoverageRun, run_coverage
from larynx_sim.sim.scene.builder import SceneDescription

__all__ = ["PROTOCOLS", "CoverageBatch", "CoverageJob", "CoverageParams", "CoverageRun", "SceneDescription",
           "run_coverage", "run_coverage_batch"]
