site_name: omniwmr-opt
site_description: Trajectory optimization for a SCORBOT ER-IV welding arm on a Mecanum platform
docs_dir: docs
site_dir: site
exclude_docs: |
  hooks.py
hooks:
  - docs/hooks.py
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_if_no_docstring: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Problem files: problem-files.md
  - Outputs: outputs.md
  - The model: model.md
  - The optimizer: optimizer.md
  - Studies: studies.md
  - Weld jobs: jobs.md
  - Closed loop: simulation.md
  - Validation: validation.md
  - Benchmarks: benchmarks.md
  - Design decisions:
      - decisions/index.md
      - decisions/0001-structured-nlp-derivatives.md
      - decisions/0002-smoothness-weight.md
      - decisions/0003-objective-scaling.md
      - decisions/0004-no-rolling-resistance-homotopy.md
      - decisions/0005-warm-start-adaptive-barrier.md
      - decisions/0006-cold-start-barrier.md
      - decisions/0007-linear-solver-mumps-amf.md
      - decisions/0008-barrier-settings-not-kept.md
      - decisions/0009-multi-start-screen.md
      - decisions/0010-propagation-seeds.md
      - decisions/0011-free-mount-polish.md
      - decisions/0012-job-start-rates.md
      - decisions/0013-transit-limits-over-intervals.md
      - decisions/0014-optimizer-speed-targets.md
      - decisions/0015-animation-encoding.md
      - decisions/0016-viewer-plotly.md
      - decisions/0017-batch-evaluation.md
      - decisions/0018-speed-study-limit-tolerance.md
      - decisions/0019-ci-suite-duration.md
      - decisions/0020-speed-study-findings.md
      - decisions/0021-smoothness-share.md
      - decisions/0022-urdf-arms.md
      - decisions/0023-compiled-derivatives-and-solvers.md
      - decisions/0024-one-pipeline.md
      - decisions/0025-wheel-peak-either-sign.md
      - decisions/0026-urdf-arm-placement.md
      - decisions/0027-whole-command-speed.md
      - decisions/0028-smoothness-window.md
      - decisions/0029-fatrop-trial.md
      - decisions/0030-heap-kept-for-reuse.md
      - decisions/0031-background-compile-priority-first.md
      - decisions/0032-evaluation-compiled-when-it-pays.md
      - decisions/0033-one-blas-thread-compile-in-the-command.md
      - decisions/0034-cached-labels-deferred-store.md
      - decisions/0035-heap-frozen-gif-deltas.md
      - decisions/0036-constant-arrays-as-binary.md
  - API reference:
      - reference/index.md
      - reference/model.md
      - reference/dynamics.md
      - reference/paths.md
      - reference/problem.md
      - reference/planners.md
      - reference/plan.md
      - reference/report.md
      - reference/studies.md
      - reference/simulation.md
      - reference/errors.md
