#!/usr/bin/env bash
# The last of shared/device/README.md's wheel calls, on the GPU machine (carry [".wD", ".whl"]; RAY=1
# after the .wE/.wF calls too): join warp's parts, install every wheel into /tmp/site, lay out
# tame_warp as installed (benchmarks/device_env.sh). Source it: `. benchmarks/device_install.sh`.
cp .wD/warp.part.* /tmp/stash/ && cat /tmp/stash/warp.part.* > "/tmp/stash/$(cat .wD/WHEEL_NAME)" && rm /tmp/stash/warp.part.*
if [ "${RAY:-0}" = 1 ]; then (cd /tmp/stash && cat ray.part.* > "$(cat RAY_WHEEL_NAME)" && rm ray.part.*); fi
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site /tmp/stash/*.whl .whl/*.whl
. benchmarks/device_env.sh
