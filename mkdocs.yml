# The documentation: docs/ and an API reference built from the docstrings.
#   pip install -e ".[docs]" && mkdocs build --strict     (tests/test_docs.py runs this)
site_name: fdc_jax
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
nav:
  - Home: index.md
  - The paper, reproduced: paper.md
  - Your own arm: arms.md
  - Your arm's gain study: study.md
  - Gain studies: studies.md
  - Trade-off fronts, measured: studies_frontier.md
  - Design: design.md
  - Testing: testing.md
  - Command line: cli.md
  - API reference:
      - fdc_jax.common.scalarize: api/common.md
      - fdc_jax.model: api/model.md
      - fdc_jax.control: api/control.md
      - fdc_jax.sim: api/sim.md
      - fdc_jax.studies: api/studies.md
      - fdc_jax.paper: api/paper.md
      - fdc_jax.cli: api/cli.md
# Pages link to files of the repository outside docs/ (results, configs, benchmarks); mkdocs
# cannot resolve those, so a missing link target is reported at "info" and tests/test_docs.py
# checks that every relative link of README.md and docs/ exists.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  links:
    not_found: info
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_submodules: true
            show_source: false
            show_root_heading: false
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            docstring_style: google
            # Args are typed in the signatures, not repeated in the docstrings, and several
            # parameters may share one entry ("Ka, Kp, Ki: ..."), which griffe cannot match
            # to the signature; every other docstring warning fails the strict build.
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
markdown_extensions:
  - toc:
      permalink: true
