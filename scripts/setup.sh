#!/usr/bin/env bash
# One-step, idempotent set-up of a fresh Debian 12 / Python 3.11 machine from the registries alone:
#   .venv with the ROS 2 Kilted wheels + the numeric stack, then colcon builds the ament_cmake package feed_axis_sim (its interfaces
#   from msg_defs/ with the real rosidl generators, the Python package, the executables) into the venv prefix,
#   and the numba kernels are compiled into their caches (feed_axis_sim/sim/warm_kernels.py).
# A second run only re-does what changed (stamps under .venv/.stamps).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
PY=${PYTHON:-python3}
VENV=$ROOT/.venv
STAMPS=$VENV/.stamps

if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup] creating $VENV"
  "$PY" -m venv "$VENV"
fi
mkdir -p "$STAMPS"
export VIRTUAL_ENV=$VENV PATH=$VENV/bin:$PATH

req=scripts/requirements.txt
req_hash=$(sha256sum "$req" | cut -c1-16)
if [ ! -f "$STAMPS/pip-$req_hash" ]; then
  echo "[setup] installing Python packages (ROS 2 Kilted wheels, numpy, scipy, mcap, rosbags, colcon, dask ...)"
  # pip warns about local mirror locations it ignores; keep the output readable.
  python -m pip install -q -r "$req" 2>&1 | grep -v "is ignored: it is neither a file nor a directory" || true
  python -c "import rclpy, numpy, scipy, mcap, mcap_ros2, rosbags, matplotlib, colcon_core, dask, distributed, pyarrow" \
    || { echo "[setup] package install failed" >&2; exit 1; }
  rm -f "$STAMPS"/pip-* "$STAMPS"/cmake-paths
  touch "$STAMPS/pip-$req_hash"
fi

# The wheels' exported CMake files carry the build farm's interpreter paths
# (/opt/python/cpXY-cpXY/include/pythonX.Y and its numpy include dir); CMake refuses a
# non-existent include directory, so rewrite them to this interpreter's paths, once.
if [ ! -f "$STAMPS/cmake-paths" ]; then
  python - <<'PY'
import pathlib, re, sys, sysconfig
import numpy
prefix = pathlib.Path(sys.prefix)
inc = sysconfig.get_paths()["include"]
np_inc = numpy.get_include()
pat_np = re.compile(r"/opt/python/cp\d+-cp\d+/lib/python\d+\.\d+/site-packages/numpy/_core/include")
pat_inc = re.compile(r"/opt/python/cp\d+-cp\d+/include/python\d+\.\d+")
n = 0
for f in (prefix / "share").glob("*/cmake/*.cmake"):
    text = f.read_text()
    new = pat_inc.sub(inc, pat_np.sub(np_inc, text))
    if new != text:
        f.write_text(new)
        n += 1
print(f"[setup] rewrote build-farm paths in {n} CMake files")
PY
  touch "$STAMPS/cmake-paths"
fi

# colcon builds the package (its interfaces with the real rosidl generators, the Python package
# and its executables) into the venv prefix, as it builds it in a ROS workspace: the ament layout
# (lib/feed_axis_sim/<node>, share/feed_axis_sim/...) lands in .venv. The symlink install keeps the
# sources live (edit, rerun); a new or removed source file, or a change to the build files, rebuilds.
src_hash=$( (echo CMakeLists.txt package.xml setup.cfg setup.py scripts/setup.sh; find msg_defs config launch urdf rviz foxglove -type f) \
  | sort | xargs cat | cat - <(find feed_axis_sim -name '*.py' | sort) | sha256sum | cut -c1-16)
if [ ! -f "$STAMPS/colcon-$src_hash" ]; then
  echo "[setup] colcon build (feed_axis_sim: interfaces, Python package, executables)"
  mkdir -p build
  export AMENT_PREFIX_PATH=$VENV CMAKE_PREFIX_PATH=$VENV
  colcon --log-base build/log build --build-base build --install-base "$VENV" \
    --merge-install --symlink-install --event-handlers console_cohesion- summary- status- \
    --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF >build/colcon.log 2>&1 \
    || { tail -n 40 build/colcon.log >&2; echo "[setup] colcon build failed, full log: build/colcon.log" >&2; exit 1; }
  # a venv set up when the package was ament_python carries its develop links: drop them
  site=$(python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
  rm -f "$site/feed_axis_sim-develop.pth" "$site/feed-axis-sim.egg-link"
  # a symlink install keeps the links of source files since removed or moved: drop the dangling ones
  find "$site/feed_axis_sim" "$VENV/lib/feed_axis_sim" "$VENV/share/feed_axis_sim" -xtype l -delete 2>/dev/null || true
  # numba compiles each kernel on its first call and caches it beside the module it was imported
  # from: the source tree (tests, make demo) and the install (ros2 run / launch, the installed
  # command) are two paths, so both are warmed; a kernel whose source did not change loads from
  # its cache in milliseconds
  echo "[setup] compiling the numba kernels into their caches"
  configs=("$ROOT"/config/servo_axis.yaml "$ROOT"/config/stepper_stage.yaml "$ROOT"/config/gantry.yaml)
  python -m feed_axis_sim.sim.warm_kernels "${configs[@]}" >build/warm_kernels.log 2>&1 \
    && (cd "$VENV" && python -m feed_axis_sim.sim.warm_kernels "${configs[@]}") >>build/warm_kernels.log 2>&1 \
    || { tail -n 40 build/warm_kernels.log >&2; echo "[setup] kernel warm-up failed, full log: build/warm_kernels.log" >&2; exit 1; }
  rm -f "$STAMPS"/colcon-*
  touch "$STAMPS/colcon-$src_hash"
fi
echo "[setup] ready: $VENV (source scripts/env.sh for a shell with this environment)"
