# Software of every rule, for `snakemake --software-deployment-method conda`.
# Without conda, `pip install -e .` of this repository provides the same (README).
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - numpy>=1.26
      - scipy>=1.11
      - pymeshlab>=2023.12
      - pytetwild==0.2.3
      - OpenImageIO>=3.0
      - opencv-contrib-python-headless>=4.8
      - h5py>=3.9
      - pyyaml>=6
      - jsonschema>=4.18
      - matplotlib>=3.8
      - cholespy>=2.0
      - usd-core>=24.0
