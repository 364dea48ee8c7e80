"""The TAME classifier q_phi(a_j | s_T, m) (SPEC section 4): data buffer, models, training.

Samples are stored as pre-collated tensors padded to Jmax joints, so that a minibatch is a
handful of ``index_select`` calls (no per-batch Python collation). q_phi computes on the batch
*packed* (its graphs end to end, only their real joints; GraphConv's sum one sparse product over
their edges: no work on padding, which is most of a collapsed population's buffer) or *padded* (batched
matmuls at fixed shapes, what a captured CUDA-graph step needs); `config.packs` picks (`config.step_layout` for a training step), the numbers
are the same to float rounding:

- `config`: `ClassifierConfig` and the constants (4 classes, -100 = no label).
- `buffer`: `ClassifierBuffer`, every (body, episode) sample ever collected, as pre-collated
  padded tensors; state noise per batch; `pack` / `PackedEdges`, a batch without its padding.
- `models`: `GraphClassifier` (3 x GraphConv 192, = PyG's GraphConv, sum over the line graph's
  doubled edges), `MLPClassifier` (the cheetah), `make_model`, the fp32 / bf16 precision.
- `trainer`: `Trainer` (model, Adam, captured CUDA step or compiled forward; `reset` is SPEC 4's
  re-initialisation) and `train_step`, the one step of the eager and the graphed paths.
- `inference`: `predict`, per-joint cross entropy and correctness (what fitness is made of).
"""

from .buffer import BUFFER_VERSION, ClassifierBuffer, PackedEdges, pack, state_slots, unpack
from .config import (
    AGGRS,
    IGNORE_INDEX,
    LAYOUTS,
    MODELS,
    NUM_CLASSES,
    PRECISIONS,
    STATE_DIM,
    ClassifierConfig,
    packs,
    resolve_model_kind,
    step_layout,
)
from .inference import predict
from .models import (
    DenseGraphConv,
    GraphClassifier,
    MLPClassifier,
    PygGraphClassifier,
    bf16_supported,
    make_model,
    resolve_precision,
)
from .trainer import Trainer, TrainStats, as_generator, train_step

__all__ = [
    "AGGRS",
    "BUFFER_VERSION",
    "IGNORE_INDEX",
    "LAYOUTS",
    "MODELS",
    "NUM_CLASSES",
    "PRECISIONS",
    "STATE_DIM",
    "ClassifierBuffer",
    "ClassifierConfig",
    "DenseGraphConv",
    "GraphClassifier",
    "MLPClassifier",
    "PackedEdges",
    "PygGraphClassifier",
    "TrainStats",
    "Trainer",
    "as_generator",
    "bf16_supported",
    "make_model",
    "pack",
    "packs",
    "step_layout",
    "predict",
    "resolve_model_kind",
    "resolve_precision",
    "state_slots",
    "train_step",
    "unpack",
]
