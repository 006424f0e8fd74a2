# The documentation site: the guides in docs/ and the API reference in docs/api/, generated from the
# docstrings.  `mkdocs build --strict` (tests/test_api_reference.py) fails on a broken reference.
site_name: deskorg
docs_dir: docs
site_dir: site
repo_url: ""
theme:
  name: mkdocs
nav:
  - Guides:
      - Scene files: format.md
      - Catalogue: catalogue.md
      - Simulated people: simulate.md
      - Decoding: decoding.md
      - Model files: model-format.md
      - MLN files: mln-format.md
      - Results: results.md
      - Semantic modality: semantic.md
      - Haptics: haptics.md
      - Perception: perception.md
      - Robot plans: plan.md
      - Study app: study-app.md
  - API reference:
      - api/index.md
      - deskorg: api/deskorg.md
      - core: api/core.md
      - organize: api/organize.md
      - datasets: api/datasets.md
      - semantic: api/semantic.md
      - mln: api/mln.md
      - models: api/models.md
      - experiments: api/experiments.md
      - render: api/render.md
      - perceive: api/perceive.md
      - robot: api/robot.md
      - web: api/web.md
validation:
  # the guides link to the README and the sources beside docs/, which the site does not hold
  links:
    not_found: info
    unrecognized_links: info
    anchors: info
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            show_signature_annotations: false
