#!/usr/bin/env bash
# Regenerates the LAMMPS reference data in this folder. Needs a LAMMPS binary: Debian's `lammps`
# package (lmp) or the PyPI wheel (python3 -m venv v && v/bin/pip install lammps mpich; LMP=v/bin/lmp).
# The built-in potential is first written as a setfl file by nanoindent itself, so that LAMMPS sees
# exactly our tables.
set -euo pipefail
cd "$(dirname "$0")"
LMP=${LMP:-lmp}
NANOINDENT=${NANOINDENT:-../../../target/release/nanoindent}
"$NANOINDENT" potential --write Cu_zjw04_builtin.eam.alloy
run() { "$LMP" -log none -screen none "$@"; }
# tag  pair_style  file  relaxed 2D r0 (nanoindent lattice)
while read -r tag style pot r0; do
  for config in perturbed surface vacancy cluster compressed; do
    run -in in.configs -var style "$style" -var pot "$pot" -var r0 "$r0" -var tag "$tag" -var config "$config"
  done
  run -in in.dimer -var style "$style" -var pot "$pot" -var tag "$tag"
  run -in in.scale -var style "$style" -var pot "$pot" -var tag "$tag"
done <<LIST
u3 eam ../potentials/Cu_u3.eam 2.4605203392310324
mishin eam/alloy ../potentials/Cu_mishin1.eam.alloy 2.4602343002754328
zjw04 eam/alloy Cu_zjw04_builtin.eam.alloy 2.4479300383650386
LIST
ls
