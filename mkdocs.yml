site_name: uavmesh
site_description: Real-time contaminant mapping for fleets of fixed-wing sensing UAVs over an XBee DigiMesh mesh
docs_dir: docs
strict: true
validation:  # with strict, a broken link or anchor fails the build
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Guide:
      - The mission: mission.md
      - Layout compiler: layout.md
      - Wire format and sessions: wire-format.md
      - Radio and emulator: radio.md
      - On-board runtime: uav.md
      - Ground store: ground.md
      - Planning POMDP: planning.md
      - The hardware path: hardware.md
      - Conventions (contributors): CONVENTIONS.md
  - API reference:
      - Overview: api/index.md
      - uavmesh.msgs: api/msgs.md
      - uavmesh.codec: api/codec.md
      - uavmesh.link: api/link.md
      - uavmesh.radio: api/radio.md
      - uavmesh.radio.emulator: api/radio-emulator.md
      - uavmesh.uav: api/uav.md
      - uavmesh.ground: api/ground.md
      - uavmesh.world: api/world.md
      - uavmesh.plan: api/plan.md
      - uavmesh.sim: api/sim.md
      - uavmesh.mission: api/mission.md
      - uavmesh.clock: api/clock.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: sphinx
            show_if_no_docstring: false
            filters: ["!^_"]
            show_submodules: false
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
