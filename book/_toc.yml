# Table of contents (Jupyter Book 1, jb-book format).
# Every .ipynb listed here is executed by `make book` (tools/run_notebooks.py) and checked by
# `make test` (nbval). Files not listed here are not built (only_build_toc_files: true).
format: jb-book
root: intro
parts:
  - caption: The model
    chapters:
      - file: 01_model
  - caption: Measurements
    chapters:
      - file: 02_inertia
      - file: 03_bar
      - file: 04_shoulder
      - file: 05_torque
  - caption: What the simulation gets wrong
    chapters:
      - file: 06_swing
      - file: 07_diagnosis
      - file: 08_kip
  - caption: Methods
    chapters:
      - file: 09_methods
  - caption: Your own data
    chapters:
      - file: 10_own_data
  - caption: Appendix
    chapters:
      - file: session_format
