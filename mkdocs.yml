site_name: ik-viewer
site_description: Inverse kinematics, motion editing and a viewer for ASF/AMC and BVH motion-capture skeletons
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Command line: cli.md
  - Python API: api.md
  - IK: ik.md
  - Viewer: viewer.md
  - Motion editing: editing.md
  - Retargeting: retargeting.md
  - Batch jobs: batch.md
  - File formats: formats.md
  - "Files: nothing lost": files.md
  - Tests and CI: testing.md
  - Benchmarks: benchmarks.md
  - Architecture: ARCHITECTURE.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - scripts/griffe_sphinx_roles.py:SphinxRoles
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
