site_name: heli-mj
site_description: A MuJoCo-hosted small-scale helicopter, a dm_control domain, and TorchRL SAC.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
nav:
  - Home: index.md
  - Environment: environment.md
  - Evaluation: evaluation.md
  - Training: training.md
  - Accelerator (MuJoCo Warp): accelerator.md
  - Viewing flights: viewing.md
  - From flight logs to a model: identification.md
  - Results: results.md
  - How each preset was found: history.md
  - Your own helicopter: airframes.md
  - Model: MODEL.md
  - Design: DESIGN.md
  - API reference: api.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - tables
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # Types live in the signatures, and `u_r, v_r, w_r: ...` documents grouped parameters: griffe
            # would warn on both. Broken links, anchors and references still fail the strict build.
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            members_order: source
            show_root_heading: true
            heading_level: 3
