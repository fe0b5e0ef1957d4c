# Conda environment for `snakemake --use-conda` users; it defers to requirements.txt so the
# pins live in one place. torch must come from the CPU wheel before the rest (see Makefile).
name: nssm
channels: [conda-forge]
dependencies:
  - python=3.11
  - pip
  - pip:
      - torch==2.13.0
      - -r requirements.txt
