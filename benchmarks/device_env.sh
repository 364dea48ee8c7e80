# Source on the GPU machine (device tool) after the four wheel calls of shared/device/README.md:
# lays out tame_warp as the installed package would be (kernels/ -> tame_warp.kernels,
# scenarios/ -> tame_warp.scenarios_data) without pip, since that machine reaches no registry.
rm -rf /tmp/pkg && mkdir -p /tmp/pkg && cp -r tame_warp /tmp/pkg/ && cp -r kernels /tmp/pkg/tame_warp/kernels \
  && cp -r scenarios /tmp/pkg/tame_warp/scenarios_data && export PYTHONPATH=/tmp/site:/tmp/pkg
