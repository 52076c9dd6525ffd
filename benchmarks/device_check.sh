#!/usr/bin/env bash
# The GPU figures of issues 3 and 4 in one call on a machine whose Python has a CUDA jaxlib,
# NumPy and SciPy (and pytest for step 3); nothing is installed, nothing is fetched:
#
#     bash benchmarks/device_check.sh [OUT_DIR]        # from the repository root
#     QUICK=1 bash benchmarks/device_check.sh dc-quick  # the same at CI sizes, to try it on a CPU
#
# Each step is time-boxed (about 9 minutes in all, less on a fast GPU); its output goes to the
# screen and to OUT_DIR (default ./device-check):
#   1. devices.txt        the JAX version and the devices it sees
#   2. fluid_step.jsonl   fluid step cost, ns/cell/step and bytes/cell, default step and the
#                         one-projection step, 2D 1024^2 (walls, periodic), 3D walls 128^3 and
#                         256^3 (issue 3: under 1 ns/cell/step in 3D at 256^3 or more on one GPU),
#                         and the floor of the exact solves (benchmarks/fluid_step.py --perf)
#   3. tests.txt          the Poisson and flow tests on that device (discrete divergence at
#                         round-off in float32 after each projection, orders of accuracy)
#   4. coupled_step.txt   the coupled step against the bare fluid step, 10-body eel in 2D and 3D
#                         and a body with a fin-ray fin (issue 4: at most 1.3x)
# The finray package is read from src/ (PYTHONPATH): its fluid and coupling need only JAX, NumPy
# and SciPy; the case-file layer (pydantic) and the mesh reader (trimesh) are not imported.
set -u
out=${1:-device-check}
mkdir -p "$out"
export PYTHONPATH="src${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
py=${PYTHON:-python3}
if [ "${QUICK:-0}" = 1 ]; then
  sizes=(--quick --size3d 16 24); cquick=(--quick); limit=(120 180 200)
else
  sizes=(--size3d 128 256); cquick=(); limit=(150 150 240)
fi
echo "== 1. devices" | tee "$out/devices.txt"
$py -c "import jax; print('jax', jax.__version__, jax.devices())" 2>&1 | tee -a "$out/devices.txt"
echo "== 2. fluid step cost (limit ${limit[0]} s)"
timeout "${limit[0]}" $py benchmarks/fluid_step.py --perf --no-icofoam --configs default one_projection "${sizes[@]}" \
  2>&1 | tee "$out/fluid_step.jsonl"
echo "== 3. Poisson and flow tests (limit ${limit[1]} s)"
FINRAY_TEST_OPTIMIZE=1 timeout "${limit[1]}" $py -m pytest -q -p no:cacheprovider -n "${NPROC:-4}" tests/fluid/test_poisson.py \
  tests/fluid/test_flow.py 2>&1 | tail -25 | tee "$out/tests.txt"
echo "== 4. coupled step against the bare fluid step (limit ${limit[2]} s)"
timeout "${limit[2]}" $py benchmarks/coupled_step.py --repeats 3 "${cquick[@]}" 2>&1 | tee "$out/coupled_step.txt"
echo "== done: $out"
